"""Exact θ_s search (eq. 6 as intervals along M_s), the time budget, and tolerate/fallback."""

from __future__ import annotations

import dataclasses
import re
import time
from pathlib import Path

import numpy as np
import pytest

import fttestbed as ft
from fttestbed.kinematics.angles import TWO_PI
from fttestbed.planning import necessary as nec
from fttestbed.planning.options import MSG_BUDGET, PlannerOptions
from fttestbed.planning.planner import (
    MSG_TOLERATE_CRITICAL,
    WHY_CRITICAL,
    plan,
)
from fttestbed.scenario.format import load_scenario
from fttestbed.scenario.random import random_scenario

SCENARIOS = Path(__file__).resolve().parent.parent / "scenarios"


def _with(sc, **kw):
    return dataclasses.replace(sc, planner=dataclasses.replace(sc.planner, **kw))


# ------------------------------------------------------------------ intervals
def test_hyperplane_slack_wraps_and_limits():
    r = nec.JointRanges(lo=np.array([1.0, 1.0]), hi=np.array([2.0, 2.0]), full=np.array([False, False]),
                        wraps=np.array([True, False]))
    X = np.array([[1.5, 1.5], [1.5 + TWO_PI, 1.5 + TWO_PI], [0.5, 0.5], [2.2 - TWO_PI, 2.2]])
    S = nec.hyperplane_slack(r, X)
    np.testing.assert_allclose(S[0], [0.5, 0.5])
    assert S[1, 0] == pytest.approx(0.5) and S[1, 1] == pytest.approx(-(1.5 + TWO_PI - 2.0))
    np.testing.assert_allclose(S[2], [-0.5, -0.5])
    assert S[3, 0] == pytest.approx(-0.2) and S[3, 1] == pytest.approx(-0.2)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_feasible_intervals_match_dense_membership(seed):
    """The intervals are exactly where every joint of the interpolated polyline is in range."""
    rng = np.random.default_rng(seed)
    K, dof = 80, 3
    steps = rng.uniform(-0.02, 0.02, (K - 1, dof)) + np.array([0.01, -0.004, 0.006])
    S = np.vstack([rng.uniform(-np.pi, np.pi, dof), np.zeros((K - 1, dof))])
    S[1:] = S[0] + np.cumsum(steps, axis=0)
    mid = S[K // 2]  # every range holds the middle sample, none the whole polyline
    lo = mid - rng.uniform(0.05, 0.2, dof)
    hi = mid + rng.uniform(0.05, 0.2, dof)
    shift = TWO_PI * np.array([1, -1, 0])  # the wrapping joints' ranges given 2 pi away
    r = nec.JointRanges(lo + shift, hi + shift, np.zeros(dof, bool), np.array([True, True, False]))
    iv = nec.feasible_intervals(r, S, [0, 1, 2])
    t = np.linspace(0, K - 1, 40001)
    k = np.minimum(t.astype(int), K - 2)
    X = S[k] + (t - k)[:, None] * (S[k + 1] - S[k])
    member = (nec.hyperplane_slack(r, X) >= 0).all(axis=1)
    inside = np.zeros_like(member)
    for t0, t1 in iv:
        inside |= (t >= t0) & (t <= t1)
    near = np.zeros_like(member)
    for t0, t1 in iv:
        near |= (np.abs(t - t0) < 1e-3) | (np.abs(t - t1) < 1e-3)
    assert member.any() and (~member).any()  # a real test: some of each
    np.testing.assert_array_equal(member[~near], inside[~near])


def test_start_candidates_complete_and_on_start_pose():
    """For every goal arc: candidates exist iff some start sample meets eq. 6 for every
    tolerant joint; every candidate is on the start pose with non-negative slack."""
    sc = random_scenario(1000)
    robot, scene = sc.robot, sc.scene()
    rng = np.random.default_rng(0)
    mg = ft.self_motion_manifolds(robot, sc.goal_pose, rng)
    ms = ft.self_motion_manifolds(robot, sc.start_pose, rng)
    goal_arcs = [a for m in mg for a in m.free_arcs(scene)]
    start_arcs = [a for m in ms for a in m.free_arcs(scene)]
    S = np.vstack(start_arcs)
    n_with = n_without = 0
    for tol in ([0, 1, 2, 4, 5, 6], [2, 4, 5, 6], [4, 6]):
        for a in goal_arcs:
            cands, short = nec.start_candidates(robot, None, start_arcs, a, tol, 24, 0.05)
            r = nec.joint_ranges(robot, a)
            any_sample = bool((nec.hyperplane_slack(r, S)[:, tol] >= 0).all(axis=1).any())
            assert bool(cands) == any_sample  # no projection: candidates are samples
            if not cands:
                n_without += 1
                assert short is not None and short.deficit > 0 and short.joint in tol
                assert set(short.violated) <= set(tol) and short.deficits[short.joint] == short.deficit
                continue
            n_with += 1
            assert len(cands) <= 24
            for c in cands:
                assert c.slack >= 0
                assert (nec.hyperplane_slack(r, c.theta_s)[tol] >= 0).all()
                pe, oe = robot.pose_errors(c.theta_s, sc.start_pose)
                assert pe < 1e-9 and oe < 1e-9
    assert n_with > 0 and n_without > 0


# ------------------------------------------------------------------ planner errors
def test_necessary_error_names_joint_and_degrees_and_fallback_drops_it():
    sc = random_scenario(8, far=True)  # a far goal: eq. 6 cannot hold for every joint
    with pytest.raises(ft.PlanningError) as ei:
        plan(_with(sc, fallback=False, time_budget_s=30.0))
    msg = str(ei.value)
    m = re.match(r"necessary condition \(eq\. 6\) fails: H_(\d)\(θ_s\) crosses no obstacle-free arc of M_g "
                 r"for any θ_s on M_s \(closest: θ_s(\d) is (\d+\.\d\d)° outside the arc's θ_(\d) range", msg)
    assert m, msg
    joint = int(m.group(1))
    assert m.group(2) == m.group(4) == str(joint) and float(m.group(3)) > 0
    p = plan(_with(sc, time_budget_s=30.0))  # fallback (default): plan for the other joints
    dropped = dict(p.dropped_joints)
    assert dropped and joint in dropped and joint not in p.tolerant_joints
    assert "necessary condition (eq. 6)" in dropped[joint] and "°" in dropped[joint]
    assert set(dropped) | set(p.tolerant_joints) | set(p.critical_joints) == set(range(1, 8))
    assert p.hyperplane_hits[joint - 1] is None
    assert f"dropped joint {joint}:" in p.table()
    with pytest.raises(ft.PlanningError):
        p.escape_path(joint, p.theta_s)  # treated like a critical joint
    j = p.tolerant_joints[0]
    E = p.escape_path(j, p.nominal_path[len(p.nominal_path) // 2])
    assert np.abs(E[:, j - 1] - E[0, j - 1]).max() == 0.0
    back = ft.Plan.from_dict(p.to_dict())
    assert back.dropped_joints == p.dropped_joints and back.tolerant_joints == p.tolerant_joints


def test_tolerate_subset_and_critical():
    sc = load_scenario(SCENARIOS / "paper_a.toml")
    p = plan(_with(sc, tolerate=(1, 2, 3)))
    assert p.tolerant_joints == (1, 2, 3) and p.dropped_joints == ()
    assert [h is None for h in p.hyperplane_hits] == [False, False, False, True, True, True, True]
    assert "tolerated joints: 1, 2, 3" in p.table()
    with pytest.raises(ft.PlanningError) as ei:
        plan(_with(sc, tolerate=(1, 4), fallback=False))
    assert str(ei.value) == f"{sc.path}: {MSG_TOLERATE_CRITICAL.format(joint=4)}"  # prefixed with the file
    p = plan(_with(sc, tolerate=(1, 4)))
    assert p.tolerant_joints == (1,) and p.dropped_joints == ((4, WHY_CRITICAL),)
    for k in (0, 10, 30):  # one tolerated joint: γ_g is a strip around its hit; escapes reach the goal
        E = p.escape_path(1, p.nominal_path[k])
        pe, oe = p.robot.pose_errors(E[-1], p.goal_pose)
        assert pe < 1e-9 and oe < 1e-9 and np.all(E[:, 0] == E[0, 0])
    with pytest.raises(ft.InputError, match=r"planner\.tolerate: must be joints in 1\.\.7, got \[8\]"):
        plan(_with(sc, tolerate=(8,)))


def test_options_validate_tolerate_fallback_budget():
    o = PlannerOptions.from_dict({"tolerate": [3, 1], "fallback": False, "time_budget_s": 5})
    assert o.tolerate == (3, 1) and o.fallback is False and o.time_budget_s == 5.0 and o.tolerated(7) == (0, 2)
    assert PlannerOptions().to_dict()["tolerate"] == "all" and PlannerOptions().time_budget_s == 60.0
    for bad, text in [({"tolerate": []}, "tolerate"), ({"tolerate": [0]}, "tolerate"),
                      ({"tolerate": "some"}, "tolerate"),
                      ({"tolerate": [2, 2]}, "tolerate"), ({"fallback": 1}, "fallback"),
                      ({"time_budget_s": 0}, "time_budget_s"), ({"time_budget_s": float("inf")}, "time_budget_s")]:
        with pytest.raises(ft.ScenarioError, match=rf"^x\.toml: planner\.{text}: "):
            PlannerOptions.from_dict(bad, "x.toml")


# ------------------------------------------------------------------ time budget
def test_time_budget_stops_with_stage_and_within_a_second():
    """random_scenario(6, far=True) took 73 s in v0.1.0 (bisection near obstacles)."""
    sc = random_scenario(6, far=True)
    t0 = time.perf_counter()
    with pytest.raises(ft.PlanningError) as ei:
        plan(sc, time_budget_s=2.5)
    dt = time.perf_counter() - t0
    msg = str(ei.value)
    prefix = MSG_BUDGET.split("{stage}")[0].format(budget=2.5)
    assert msg.startswith(prefix), msg
    assert re.search(r"in stage '(manifolds|candidates|necessary|surface)' after \d+\.\d s \(.+\)", msg), msg
    assert dt < 2.5 + 1.0 or "stage 'manifolds'" in msg, dt  # manifold tracing is not interruptible


def test_search_context_is_frozen_and_progress_names_the_stage(monkeypatch):
    """planner._search takes a frozen SearchContext (its inputs) and an explicit mutable
    SearchProgress; the budget error names the progress's current stage and what it tried."""
    import fttestbed.planning.planner as planner_mod
    from fttestbed.planning.options import Deadline
    from fttestbed.planning.planner import SearchContext, SearchProgress
    from fttestbed.resources import SCENARIOS_DIR

    progress = SearchProgress(Deadline(1.0, time.perf_counter()))
    progress.at("necessary", "θ_s feasible sets of 3 goal arcs")
    progress.check()  # within the budget: nothing
    spent = SearchProgress(Deadline(1e-9, time.perf_counter() - 1.0))
    spent.at("surface", "2 of up to 8 pairs tried")
    with pytest.raises(ft.PlanningError, match=r"stage 'surface' after .* \(2 of up to 8 pairs tried\)"):
        spent.check()
    seen = []
    real = planner_mod._search

    def spy(ctx, prog):
        seen.append((ctx, prog.stage))
        return real(ctx, prog)

    monkeypatch.setattr(planner_mod, "_search", spy)
    sc = load_scenario(SCENARIOS_DIR / "planar3r_a.toml")
    p = plan(sc)
    ((ctx, stage),) = seen
    assert isinstance(ctx, SearchContext) and stage == "candidates"
    assert ctx.robot is sc.robot and ctx.requested == frozenset(range(3))
    assert (ctx.theta_s is None) == (sc.start_config is None)
    with pytest.raises(dataclasses.FrozenInstanceError):
        ctx.theta_s = np.zeros(3)  # type: ignore[misc]
    assert p.tolerant_joints
