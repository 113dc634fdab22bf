"""A pinned start on an arm whose joints all have enforced limits (issue 22, item 1).

On such an arm most self-motion manifolds are open arcs (ending at limits); ``trace_many`` lists an arc's starts
from its backward end, so the arc through a pinned start used to be dropped when a jump start
came first (IndexError in ``trace_manifold``, a traceback from ``plan``).
"""

from __future__ import annotations

import numpy as np
import pytest

import fttestbed as ft
from fttestbed.planning.manifolds import trace_manifold


@pytest.fixture(scope="module")
def panda():
    return ft.load_robot("panda", joint_limits=True)


def test_trace_manifold_through_any_configuration_inside_limits(panda):
    lo, hi = panda.model.jnt_range[:7, 0] + 0.2, panda.model.jnt_range[:7, 1] - 0.2
    rng = np.random.default_rng(0)
    for _ in range(6):
        q = rng.uniform(lo, hi)
        pose = panda.forward(q)
        mf = trace_manifold(panda, pose, q)
        # the manifold passes through q (up to the projection) and stays on the pose
        assert np.abs(mf.configs - q).max(axis=1).min() < 1e-6
        for row in mf.configs[:: max(1, len(mf.configs) // 20)]:
            pos, rot = panda.pose_errors(row, pose)
            assert pos < 1e-6 and rot < 1e-6


PINNED = """robot = "panda"
joint_limits = true
[start]
configuration_deg = [11.8, -28.07, -40.47, -108.71, 150.66, 132.63, 53.88]
[goal]
configuration_deg = [0.11, -15.7, -66.39, -139.53, 154.54, 98.87, 86.8]
[obstacles_random]
count = 4
diameter = 0.2
seed = 6
"""


def test_plan_with_a_pinned_start_on_the_panda(tmp_path):
    path = tmp_path / "pinned.toml"
    path.write_text(PINNED)
    p = ft.plan(ft.load_scenario(path))
    q_s = np.radians([11.8, -28.07, -40.47, -108.71, 150.66, 132.63, 53.88])
    assert np.abs(p.theta_s - q_s).max() < 1e-9
    assert np.abs(p.surface_paths[:, 0, :] - p.theta_s).max() < 1e-9
    assert len(p.tolerant_joints) >= 5
