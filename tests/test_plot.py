"""Failure-surface (paper Figs. 1, 4) and manifold plots from synthetic plans."""

from __future__ import annotations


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
    pose = {"position": [0.3, 0.0, 0.5], "rotation": np.eye(3).tolist()}
    return {
        "format": "fttestbed.plan/1",
        "start_pose": pose,
        "goal_pose": pose,
        "obstacles": [],
        "nominal_index": 0,
        "margin_m": 0.01,
        "resolution_rad": 0.05,
        "collision_checks": 0,
        "timing_s": {},
        "measures": {},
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


def test_plan_record_object(tmp_path):
    # a PlanRecord (what Plan is built on) draws like its plan.json dict
    from fttestbed.planning.plan_record import PlanRecord

    rec = PlanRecord.from_dict(synthetic_plan())
    a = plot.plot_failure_surface(rec, tmp_path / "obj.png")
    b = plot.plot_failure_surface(synthetic_plan(), tmp_path / "dict.png")
    png_size(a)
    assert open(a, "rb").read() == open(b, "rb").read()


def test_planar3r_3d(tmp_path):
    out = plot.plot_failure_surface(synthetic_plan("planar3r", 3), tmp_path / "fig1.png")
    w, h = png_size(out)
    assert 0.8 < w / h < 1.4  # one 3-D view, not a row of panels


def test_custom_pairs(tmp_path):
    w3, _ = png_size(plot.plot_failure_surface(synthetic_plan(), tmp_path / "a.png"))
    w2, _ = png_size(plot.plot_failure_surface(synthetic_plan(), tmp_path / "b.png", pairs=[(1, 2), (4, 7)]))
    assert w2 < w3
    # pairs for a 3-DOF plan give 2-D projections instead of the 3-D picture
    w, h = png_size(plot.plot_failure_surface(synthetic_plan("planar3r", 3), tmp_path / "c.png",
                                              pairs=[(1, 2), (2, 3)]))
    assert w > 1.5 * h


@pytest.mark.parametrize("pairs, bad", [([(0, 3)], "joint 0"), ([(1, 3), (2, 9)], "joint 9"),
                                        ([(2, 2)], "joint 2 twice")])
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


def test_not_a_plan(tmp_path):
    with pytest.raises(ft.InputError, match="plan: expected a Plan, a PlanRecord or a plan.json dict, got list"):
        plot.plot_failure_surface([1, 2], tmp_path / "x.png")
    d = synthetic_plan()
    del d["goal_pose"]
    with pytest.raises(ft.InputError, match="goal_pose"):
        plot.plot_failure_surface(d, tmp_path / "x.png")
    assert list(tmp_path.iterdir()) == []


def synthetic_trajectory(d: dict, joint: int = 2, lock: int = 4) -> dict:
    """A trial over the synthetic plan: nominal path up to sample ``lock``, then joint fixed."""
    nominal = np.asarray(d["surface_paths"][d["nominal_index"]])
    q = np.vstack([nominal[: lock + 1],
                   nominal[lock] + np.outer(np.linspace(0, 1, 6)[1:], nominal[-1] - nominal[lock])])
    q[lock:, joint - 1] = nominal[lock, joint - 1]
    t = np.linspace(0.0, 1.0, len(q))
    return dict(time=t, qpos=q, fail_joint=np.int64(joint), fail_time=np.float64(t[lock]))


def test_trajectory_overlay_from_npz(tmp_path):
    d = synthetic_plan()
    np.savez(tmp_path / "traj.npz", **synthetic_trajectory(d))
    base = plot.plot_failure_surface(d, tmp_path / "plain.png")
    over = plot.plot_failure_surface(d, tmp_path / "over.png", trajectory=tmp_path / "traj.npz")
    a, b = imageio.imread(base)[..., :3].astype(int), imageio.imread(over)[..., :3].astype(int)
    magenta = lambda img: int(np.sum((img[..., 0] > 200) & (img[..., 1] < 60) & (img[..., 2] > 200)))  # noqa: E731
    assert magenta(b) > 200 and magenta(a) == 0  # the escape is drawn (magenta), only with the trajectory
    tr = plot.load_trajectory(tmp_path / "traj.npz")
    assert tr.fail_joint == 2 and tr.lock_index == 4


def test_trajectory_errors(tmp_path):
    d = synthetic_plan()
    with pytest.raises(ft.InputError, match="trajectory: no such file"):
        plot.plot_failure_surface(d, tmp_path / "x.png", trajectory=tmp_path / "none.npz")
    np.savez(tmp_path / "bad.npz", time=np.zeros(3))
    with pytest.raises(ft.InputError, match=r"trajectory: .* is not a trajectory .npz "
                                            r"\(needs time, qpos, fail_joint, fail_time; has time\)"):
        plot.plot_failure_surface(d, tmp_path / "x.png", trajectory=tmp_path / "bad.npz")
    t = synthetic_trajectory(d)
    t["qpos"] = t["qpos"][:, :5]
    np.savez(tmp_path / "dof.npz", **t)
    with pytest.raises(ft.InputError, match="trajectory: qpos has 5 joints, the plan 7"):
        plot.plot_failure_surface(d, tmp_path / "x.png", trajectory=tmp_path / "dof.npz")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.npz", "dof.npz"]


@pytest.mark.parametrize("suffix", [".png", ".svg", ".pdf"])
def test_plots_are_deterministic(tmp_path, suffix):
    d = synthetic_plan()
    a = plot.plot_failure_surface(d, tmp_path / f"a{suffix}")
    b = plot.plot_failure_surface(d, tmp_path / f"b{suffix}")
    assert open(a, "rb").read() == open(b, "rb").read()


#: The synthetic campaign's header data: one scenario "syn", joints 1-4 drawn, joint 4 critical.
SYN_SCENARIO = {"name": "syn", "path": "syn.toml", "scenario_digest": "sha256:0", "plan_digest": "sha256:0",
                "draw_joints": [1, 2, 3, 4], "tolerant_joints": [1, 2, 3], "nominal_duration_s": 1.0}


def campaign_records() -> list[dict]:
    """Synthetic records whose joint and time are the campaign's own draw (a file of them passes
    the campaign reader's checks against its header)."""
    from fttestbed.experiments.campaign import trial_draw

    rng = np.random.default_rng(3)
    recs = []
    for k in range(24):
        joint, time_s = trial_draw(SYN_SCENARIO["draw_joints"], 1.0, 0, 0, k)
        critical = joint == 4
        reached = not critical or k % 3 == 0
        recs.append({"scenario": "syn", "trial": k, "seed": 0, "mode": "kinematic", "joint": joint,
                     "time_s": time_s,
                     "reached": reached, "position_error_m": 0.0 if reached else 0.14,
                     "min_clearance_m": float(rng.uniform(-0.01, 0.3)), "obstacle_contact_steps": int(k == 5),
                     "expected_tolerant": not critical})
    return recs


def campaign_lines(recs: list[dict]) -> bytes:
    """A campaign file (sealed header and lines) holding ``recs`` of :func:`campaign_records`."""
    from fttestbed.experiments import campaign_file as cfile

    head = cfile.make_header(ft.__version__, 0, "all", "kinematic", 24, [SYN_SCENARIO])
    return b"".join(cfile.sealed_line(r) for r in [head, *recs])


def test_campaign_plot_from_jsonl(tmp_path):
    from fttestbed.viz import campaign_plot

    recs = campaign_records()
    path = tmp_path / "c.jsonl"
    path.write_bytes(campaign_lines(recs))
    a = campaign_plot.plot_campaign(path, tmp_path / "a.png")
    b = campaign_plot.plot_campaign(recs, tmp_path / "b.png")
    assert open(a, "rb").read() == open(b, "rb").read()  # header skipped; deterministic bytes
    img = imageio.imread(a)[..., :3].astype(int)
    red = np.sum((img[..., 0] > 180) & (img[..., 1] < 80) & (img[..., 2] < 80))
    assert red > 50  # misses drawn in red
    reached = sum(r["reached"] for r in recs)
    touched = sum(r["obstacle_contact_steps"] > 0 for r in recs)
    assert campaign_plot.summary_line(recs) == f"syn (kinematic): 24 trials, {reached} reached, {touched} with contact"


def test_campaign_plot_errors(tmp_path):
    from fttestbed.viz import campaign_plot

    with pytest.raises(ft.InputError, match="campaign: no such file"):
        campaign_plot.plot_campaign(tmp_path / "none.jsonl", tmp_path / "x.png")
    (tmp_path / "bad.jsonl").write_text('{"joint": 1}\nnot json\n')  # no header line
    with pytest.raises(ft.InputError, match=r"campaign: '.*bad.jsonl' is not a campaign file"):
        campaign_plot.plot_campaign(tmp_path / "bad.jsonl", tmp_path / "x.png")
    good = campaign_lines(campaign_records()).splitlines(keepends=True)
    (tmp_path / "bad.jsonl").write_bytes(b"".join(good[:2]) + b"not json\n" + good[2])  # a broken line inside
    with pytest.raises(ft.InputError, match=r"campaign: '.*bad.jsonl' line 3: not a trial record"):
        campaign_plot.plot_campaign(tmp_path / "bad.jsonl", tmp_path / "x.png")
    with pytest.raises(ft.InputError,
                       match="campaign: record 0 has no field 'time_s'; needs joint, time_s, reached, min_clearance_m"):
        campaign_plot.plot_campaign([{"joint": 1}], tmp_path / "x.png")
    with pytest.raises(ft.InputError, match="campaign: no trial records to plot"):
        campaign_plot.plot_campaign([], tmp_path / "x.png")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.jsonl"]


def _margin_gray_pixels(png) -> int:
    """Pixels of the dashed margin line's colour (matplotlib gray "0.4" = 102)."""
    img = imageio.imread(png)[..., :3].astype(int)
    return int(np.sum((np.abs(img - 102) <= 6).all(axis=-1)))


def test_campaign_plot_draws_the_certified_margin_of_real_records(tmp_path):
    """The margin line comes from the records' ``certified_margin_m`` (a real campaign file's
    field; the picture used to read ``margin_m``, which no record carries, and drew no line)."""
    from fttestbed.experiments.campaign import run_campaign
    from fttestbed.resources import SCENARIOS_DIR
    from fttestbed.viz import campaign_plot

    path = tmp_path / "c.jsonl"
    run_campaign([str(SCENARIOS_DIR / "planar3r_a.toml")], 3, 0, path, mode="kinematic", workers=1, progress=False)
    recs = campaign_plot.read_records(path)
    assert len(recs) == 3 and all(r[campaign_plot.MARGIN_FIELD] > 0 for r in recs)
    with_line = campaign_plot.plot_campaign(path, tmp_path / "a.png")
    bare = [{k: v for k, v in r.items() if k != campaign_plot.MARGIN_FIELD} for r in recs]
    without = campaign_plot.plot_campaign(bare, tmp_path / "b.png")
    assert _margin_gray_pixels(with_line) > _margin_gray_pixels(without) + 100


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
    from fttestbed.scenario.random import random_scenario

    p = planner.plan(random_scenario(0, "planar3r"))
    w, h = png_size(plot.plot_failure_surface(p, tmp_path / "plan.png"))
    assert 0.8 < w / h < 1.4
    d = json.loads(json.dumps(p.to_dict()))
    png_size(plot.plot_failure_surface(d, tmp_path / "plan_json.png"))
    png_size(plot.plot_manifolds(d["manifold_start"] + d["manifold_goal"], tmp_path / "manifolds.png"))


def test_limits_enforced_of_a_model_mode_spec_loads_the_model():
    """A plan whose robot spec says joint_limits = "model" is drawn with the model's limits
    (panda: all enforced; pa10: none), not a removed Robot attribute (found by mypy)."""
    from fttestbed.kinematics.robot import RobotSpec
    from fttestbed.viz.plot import _limits_enforced

    assert _limits_enforced(RobotSpec("panda", joint_limits="model")) is True
    assert _limits_enforced(RobotSpec("pa10", joint_limits="model")) is False
    assert _limits_enforced(RobotSpec("pa10", joint_limits=True)) is True
