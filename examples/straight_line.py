"""Write a straight joint-space line from a plan's θ_s to a goal configuration, as a path file.

The line is what a failure-unaware planner might do: it is collision free (certified at the
scenario's margin) but ends on another self-motion manifold of the goal pose, so some locked
joints strand the arm. ``fttestbed audit --path`` shows where (README, "Auditing an existing path")::

    python examples/straight_line.py scenarios/paper_a.toml /tmp/line.csv
    fttestbed audit scenarios/paper_a.toml --path /tmp/line.csv --instants 25 -o /tmp/audit.json --plot map.png

Writes (49, dof) joint positions [rad] as CSV rows (one header line q1..qn).
"""

from __future__ import annotations

import sys

import numpy as np

import fttestbed as ft
from fttestbed.collision.certify import certified_polyline
from fttestbed.kinematics.ik import ik_solutions


def straight_line(scenario: ft.Scenario, rng: np.random.Generator, rows: int = 49) -> np.ndarray:
    """(rows, dof) certified-free straight line from θ_s to the goal solution that moves joint 1 most."""
    plan = ft.plan(scenario)
    robot, scene, ts = scenario.robot, scenario.scene(), plan.theta_s
    sols = ik_solutions(robot, scenario.goal_pose, rng, n_seeds=32)
    sols.sort(key=lambda s: -abs(robot.wrap_delta(s.q - ts)[0]))
    for s in sols:
        goal = ts + robot.wrap_delta(s.q - ts)
        line = ts + np.linspace(0.0, 1.0, rows)[:, None] * (goal - ts)
        if certified_polyline(scene, line, scene.margin)[1].all():
            return line
    raise ft.PlanningError("no certified-free straight line from θ_s to a goal configuration")


def main(argv: list[str]) -> int:
    if len(argv) != 2:
        print(__doc__.strip().splitlines()[0], file=sys.stderr)
        print("usage: python examples/straight_line.py SCENARIO OUT.csv", file=sys.stderr)
        return 2
    scenario = ft.load_scenario(argv[0])
    line = straight_line(scenario, np.random.default_rng(3))
    header = ",".join(f"q{i + 1}" for i in range(line.shape[1]))
    np.savetxt(argv[1], line, delimiter=",", header=header, comments="")
    print(f"wrote {argv[1]}: {line.shape[0]} rows")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
