"""Failure-surface (paper Figs. 1, 4) and manifold plots from synthetic plans."""

from __future__ import annotations

from types import SimpleNamespace

import imageio.v2 as imageio
import numpy as np
import pytest

import fttestbed as ft
from fttestbed.viz import plot


def synthetic_plan(robot: str = "pa10", dof: int = 7, paths: int = 7, samples: int = 10, points: int = 30) -> dict:
    """A plan.json-like dict: gamma_g crossing every H_i(theta_s), straight-ish surface paths."""
    rng = np.random.default_rng(1)
    theta_s = rng.uniform(-1.0, 1.0, dof)
    u = np.linspace(0.0, 1.0, points)
    lo = theta_s - rng.uniform(0.2, 0.6, dof)
    hi = theta_s + rng.uniform(0.2, 0.6, dof)
    gamma = lo + np.outer(u, hi - lo) + 0.1 * np.outer(np.sin(np.pi * u), rng.uniform(-1, 1, dof))
    hits = [float(np.interp(theta_s[i], gamma[:, i], u)) for i in range(dof)]
    hits[-1] = None  # a critical joint: its hyperplane misses gamma_g
    su = np.linspace(0.0, 1.0, paths)
    s = np.linspace(0.0, 1.0, samples)[:, None]
    ends = np.array([[np.interp(x, u, gamma[:, i]) for i in range(dof)] for x in su])
    surface = np.stack([theta_s + (e - theta_s) * s**1.5 for e in ends])
    ext = np.linspace(-0.4, 0.0, 12)
    return {
        "robot": robot,
        "dof": dof,
        "theta_s": theta_s.tolist(),
        "gamma_g": gamma.tolist(),
        "gamma_u": u.tolist(),
        "hyperplane_hits": hits,
        "surface_paths": surface.tolist(),
        "surface_u": su[::-1].tolist(),  # any order: drawn sorted by u
        "manifold_start": [(theta_s + np.outer(np.linspace(-0.3, 0.3, 15), rng.uniform(-1, 1, dof))).tolist()],
        "manifold_goal": [(lo + np.outer(ext, hi - lo)).tolist(), gamma.tolist()],
        "critical_joints": [dof],
        "tolerant_joints": list(range(1, dof)),
    }


def png_size(path) -> tuple[int, int]:
    img = imageio.imread(path)
    assert img.ndim == 3 and img.std() > 5  # not blank
    return img.shape[1], img.shape[0]


def test_pa10_three_panels(tmp_path):
    out = plot.plot_failure_surface(synthetic_plan(), tmp_path / "fig4.png")
    assert out == str(tmp_path / "fig4.png")
    w, h = png_size(out)
    assert w > 2.3 * h  # three side-by-side panels
    assert [p.name for p in tmp_path.iterdir()] == ["fig4.png"]  # no temporary left


def test_plan_object_and_numpy_arrays(tmp_path):
    # a Plan-like object: numpy arrays, tuples of joints, a Robot, a nominal path
    d = synthetic_plan()
    obj = SimpleNamespace(**{k: (np.asarray(v) if k not in ("robot", "hyperplane_hits", "manifold_goal", "manifold_start")
                                 else v) for k, v in d.items()})
    obj.manifold_goal = [np.asarray(m) for m in d["manifold_goal"]]
    obj.critical_joints, obj.tolerant_joints = tuple(d["critical_joints"]), tuple(d["tolerant_joints"])
    obj.robot = ft.load_robot("pa10")
    obj.nominal_index = 2
    png_size(plot.plot_failure_surface(obj, tmp_path / "obj.png"))


def test_planar3r_3d(tmp_path):
    out = plot.plot_failure_surface(synthetic_plan("planar3r", 3), tmp_path / "fig1.png")
    w, h = png_size(out)
    assert 0.8 < w / h < 1.4  # one 3-D view, not a row of panels


def test_custom_pairs(tmp_path):
    w3, _ = png_size(plot.plot_failure_surface(synthetic_plan(), tmp_path / "a.png"))
    w2, _ = png_size(plot.plot_failure_surface(synthetic_plan(), tmp_path / "b.png", pairs=[(1, 2), (4, 7)]))
    assert w2 < w3
    # pairs for a 3-DOF plan give 2-D projections instead of the 3-D picture
    w, h = png_size(plot.plot_failure_surface(synthetic_plan("planar3r", 3), tmp_path / "c.png", pairs=[(1, 2), (2, 3)]))
    assert w > 1.5 * h


@pytest.mark.parametrize("pairs, bad", [([(0, 3)], "joint 0"), ([(1, 3), (2, 9)], "joint 9"), ([(2, 2)], "joint 2 twice")])
def test_bad_pairs(tmp_path, pairs, bad):
    with pytest.raises(ft.InputError, match=bad) as info:
        plot.plot_failure_surface(synthetic_plan(), tmp_path / "x.png", pairs=pairs)
    assert "valid joints: 1..7" in str(info.value)
    assert list(tmp_path.iterdir()) == []


def test_bad_plan_fields(tmp_path):
    d = synthetic_plan()
    d["gamma_g"] = np.zeros((5, 6)).tolist()
    with pytest.raises(ft.InputError, match=r"gamma_g\[0\]: expected shape \(N, 7\)"):
        plot.plot_failure_surface(d, tmp_path / "x.png")
    with pytest.raises(ft.InputError, match="theta_s"):
        plot.plot_failure_surface({"robot": "pa10"}, tmp_path / "x.png")
    d = synthetic_plan()
    d["surface_u"] = [0.0, 1.0]
    with pytest.raises(ft.InputError, match="surface_u: expected 7 values"):
        plot.plot_failure_surface(d, tmp_path / "x.png")
    with pytest.raises(ft.InputError, match="out_path: .* must end in one of .png"):
        plot.plot_failure_surface(synthetic_plan(), tmp_path / "x.jpg")
    assert list(tmp_path.iterdir()) == []


def test_minimal_plan(tmp_path):
    # only theta_s: an empty picture with the start point, still a valid figure
    png_size(plot.plot_failure_surface({"theta_s": [0.1] * 7}, tmp_path / "min.png"))


def test_plot_manifolds(tmp_path):
    t = np.linspace(0, 2 * np.pi, 200)
    ring = np.column_stack([np.cos(t), 2.5 * np.sin(t), 3.0 * np.sin(t + 0.5)])  # wraps in joint 3
    w, h = png_size(plot.plot_manifolds([ring, 0.5 * ring], tmp_path / "m3.png", labels=["a", "b"]))
    assert w > 2.3 * h  # three pairs of a 3-DOF arm
    seven = np.column_stack([np.cos(t + k) for k in range(7)])
    png_size(plot.plot_manifolds([seven], tmp_path / "m7.png"))
    with pytest.raises(ft.InputError, match="labels: expected 2 labels"):
        plot.plot_manifolds([ring, ring], tmp_path / "bad.png", labels=["a"])
    with pytest.raises(ft.InputError, match="joint 4"):
        plot.plot_manifolds([ring], tmp_path / "bad.png", pairs=[(1, 4)])


def test_default_pairs():
    assert plot.default_pairs(7) == [(1, 3), (2, 7), (5, 6)]
    assert plot.default_pairs(3) == [(1, 2), (1, 3), (2, 3)]
    assert all(1 <= j <= 6 for p in plot.default_pairs(6) for j in p)


def test_real_planar3r_plan_and_its_json(tmp_path):
    import json

    from fttestbed.planning import planner
    from fttestbed.scenario.format import random_scenario

    p = planner.plan(random_scenario(0, "planar3r"))
    w, h = png_size(plot.plot_failure_surface(p, tmp_path / "plan.png"))
    assert 0.8 < w / h < 1.4
    d = json.loads(json.dumps(p.to_dict()))
    png_size(plot.plot_failure_surface(d, tmp_path / "plan_json.png"))
    png_size(plot.plot_manifolds(d["manifold_start"] + d["manifold_goal"], tmp_path / "manifolds.png"))
