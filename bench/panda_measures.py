"""The Franka Emika Panda's global failure-tolerance facts, next to the PA-10's (paper Section V).

Run from the repository root: ``python bench/panda_measures.py [--samples 300] [--seed 0]``.

For each arm variant, ``estimate_robot_measures`` traces the self-motion manifold through
N random configurations and prints per-joint excursions (min / mean / max over the poses
[deg]), the measures of eqs. 10-13 of the mean excursion and their means over the poses,
and the critical joints (excursion < 1e-6 rad on every pose):

* ``pa10``: the bundled PA-10, limits off (the paper's setting; joint 4 is critical).
* ``panda, limits off``: models/panda.xml with every joint's ``limited`` cleared, so every
  hinge wraps (a torus coordinate) and each manifold is a closed loop.
* ``panda, limits on``: the published limits enforced; manifolds end at the limits (arcs).

The Panda's link offsets (a4 = 0.0825 m, a5 = -0.0825 m, a7 = 0.088 m) give joint 4 a small
but non-zero excursion, unlike the PA-10 whose joint 4 is exactly 0 on every manifold.

Last, a termination check of the case of issue 9 item 2: the MJCF as published (ranges
declared ``limited``) loaded with ``joint_limits=False``. That used to leave the joints
neither wrapping nor limited (the tracer ran to its sample budget); now False clears
``limited`` on every joint, so every hinge wraps and the trace ends by closing its loop. The
check traces one pose with a bounded budget and prints how it ended and the time taken.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import mujoco  # noqa: E402
import numpy as np  # noqa: E402

import fttestbed as ft  # noqa: E402
from fttestbed.kinematics.ik import random_configuration  # noqa: E402
from fttestbed.kinematics.robot import Robot  # noqa: E402
from fttestbed.planning.manifolds import MAX_SAMPLES, trace_manifold  # noqa: E402
from fttestbed.planning.measures import estimate_robot_measures  # noqa: E402

PANDA_XML = Path(__file__).resolve().parent.parent / "models" / "panda.xml"
#: Sample budget of the termination check (MAX_SAMPLES is 200 000).
CHECK_SAMPLES = 3000


def panda(limits: bool) -> Robot:
    """models/panda.xml with its limits enforced, or with every joint's ``limited`` cleared."""
    spec = mujoco.MjSpec.from_file(str(PANDA_XML))
    if not limits:
        for j in spec.joints:
            j.limited = mujoco.mjtLimited.mjLIMITED_FALSE
    return Robot(spec, "panda", str(PANDA_XML), joint_limits=limits)


def report(label: str, robot: Robot, samples: int, seed: int) -> None:
    t0 = time.perf_counter()
    r = estimate_robot_measures(robot, samples, np.random.default_rng(seed), progress=False)
    dt = time.perf_counter() - t0
    print(f"\n== {label}: {r.samples} poses, seed {seed}, {dt:.1f} s ({dt / r.samples * 1e3:.0f} ms/pose)")
    print(f"  {'joint':>5} {'min [deg]':>10} {'mean [deg]':>10} {'max [deg]':>10}")
    for j in range(robot.dof):
        print(f"  {j + 1:>5} {np.degrees(r.excursion_min[j]):>10.3f} "
              f"{np.degrees(r.mean.excursion[j]):>10.3f} {np.degrees(r.excursion_max[j]):>10.3f}")
    m = r.mean
    print(f"  mean excursion: tau_min {m.tau_min:.4g} rad, tau_ave {m.tau_ave:.4g} rad, "
          f"tau_ratio {m.tau_ratio:.4g}, tau_prod {m.tau_prod:.4g} rad^{robot.dof}")
    print(f"  mean over poses: tau_min {r.tau_min_mean:.4g} rad, tau_ave {r.tau_ave_mean:.4g} rad, "
          f"tau_ratio {r.tau_ratio_mean:.4g}, tau_prod {r.tau_prod_mean:.4g} rad^{robot.dof}")
    print(f"  critical joints (1-based): {', '.join(map(str, r.critical_joints)) or 'none'}")


def termination_check(seed: int) -> None:
    robot = ft.load_robot(str(PANDA_XML), joint_limits=False)  # ranges declared limited, not enforced
    q = random_configuration(robot, np.random.default_rng(seed))
    t0 = time.perf_counter()
    m = trace_manifold(robot, robot.forward(q), q, max_samples=CHECK_SAMPLES)
    dt = time.perf_counter() - t0
    per = dt / max(len(m.configs), 1)
    print(f"\n== termination check: load_robot(panda.xml) (joint_limits={robot.joint_limits_mode}, "
          f"enforced={robot.enforced.any()}, wraps={robot.wraps.all()}), budget {CHECK_SAMPLES}")
    print(f"  end reasons {m.end_reasons}, {len(m.configs)} samples in {dt:.2f} s; "
          f"joint range swept {np.round(np.degrees(m.configs.max(0) - m.configs.min(0)), 0).tolist()} deg; "
          f"at MAX_SAMPLES = {MAX_SAMPLES} per direction: ~{2 * MAX_SAMPLES * per:.0f} s per pose")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=300, help="random poses per variant (default 300)")
    ap.add_argument("--seed", type=int, default=0, help="numpy.random.default_rng seed (default 0)")
    ap.add_argument("--skip-check", action="store_true", help="skip the termination check")
    a = ap.parse_args()
    report("pa10, limits off", ft.load_robot("pa10"), a.samples, a.seed)
    report("panda, limits off", panda(limits=False), a.samples, a.seed)
    report("panda, limits on", panda(limits=True), a.samples, a.seed)
    if not a.skip_check:
        termination_check(a.seed)


if __name__ == "__main__":
    main()
