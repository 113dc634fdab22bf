"""Plan time from a start pose, this checkout against a git revision, side by side in one run.

Cases (the hidden benchmark's kind): ``random_scenario(seed)`` for seeds ``--first``..:
a random PA-10 start configuration, a goal configuration a joint-space step of at most
+-0.6 rad per joint away, their tool poses as start and goal *poses* (so θ_s is searched
on M_s), ten spheres of 0.254 m sparing the arm at both. Each case is written once as a
plain scenario dict (poses as quaternions, explicit spheres) that both code versions load.

Every version plans every case in its own subprocess (``PYTHONPATH`` = its tree; the
revision is checked out once with ``git worktree add``), one after the other (never two
at once on the shared cores):

* ``current``: this checkout with default planner options except ``fallback = false``
  (a success tolerates every non-critical joint, as in v0.1.0),
* ``base``: the revision (default c2f98eb = v0.1.0) with default options,
* ``base400`` (``--base400``): the revision with start_candidates = 400, max_pairs = 200
  (the setting under which v0.1.0 plans most of these cases).

Printed: per case the plan time [s] and result of each version, then per version the
success count, median and max plan time, and the ratios median(base) / median(current)
(floor: >= 4) and the success comparison current vs base400 (target: at least as many).

    python bench/plan.py [--cases 24] [--first 1000] [--rev c2f98eb] [--base400]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))  # run from a checkout

from revisions import tree_of  # noqa: E402  (bench/, the script's folder)

#: Floor: median plan time of the revision / of this checkout, measured in one run.
FLOOR_RATIO = 4.0
DEFAULT_REV = "c2f98eb"

#: Runs inside each version's subprocess: plan every case, print one JSON line per case.
WORKER = r"""
import json, os, sys, time
import fttestbed
# the layout of the tree on PYTHONPATH decides (an editable install of another tree may
# otherwise serve subpackages the tree does not have)
if os.path.exists(os.path.join(os.path.dirname(fttestbed.__file__), "planner.py")):  # v0.1.0: flat
    from fttestbed.planner import plan
    from fttestbed.scenario import scenario_from_dict
else:
    from fttestbed.planning.planner import plan
    from fttestbed.scenario.format import scenario_from_dict
from fttestbed.errors import FTError
cases = json.load(open(sys.argv[1]))
overrides = json.loads(sys.argv[2])
warm = dict(cases[0]); warm["obstacles"] = []
scenario_from_dict(warm, where="warm-up").scene()  # imports and one model compilation, untimed
for d in cases:
    d = {**d, "planner": {**d.get("planner", {}), **overrides}}
    sc = scenario_from_dict(d, where=d["name"])
    t0 = time.perf_counter()
    try:
        p = plan(sc)
        row = {"name": d["name"], "ok": True, "why": "ok", "pairs": int(p.pairs_tried)}
    except FTError as exc:
        row = {"name": d["name"], "ok": False, "why": str(exc)}
    row["time"] = time.perf_counter() - t0
    print(json.dumps(row), flush=True)
"""


def make_cases(n: int, first: int) -> list[dict]:
    """``n`` hidden-like cases as scenario dicts both versions load (see module docstring)."""
    from fttestbed.scenario.random import random_scenario

    out = []
    for seed in range(first, first + n):
        s = random_scenario(seed)
        out.append({
            "name": f"close_{seed}",
            "robot": "pa10",
            "start": {"position": s.start_pose.position.tolist(),
                      "quaternion_wxyz": s.start_pose.quaternion_wxyz().tolist()},
            "goal": {"position": s.goal_pose.position.tolist(),
                     "quaternion_wxyz": s.goal_pose.quaternion_wxyz().tolist()},
            "obstacles": [o.to_dict() for o in s.obstacles],
        })
    return out


def run_version(tree: Path, cases_file: Path, overrides: dict, label: str) -> list[dict]:
    env = {**os.environ, "PYTHONPATH": str(tree), "MUJOCO_GL": "egl"}
    proc = subprocess.run([sys.executable, "-c", WORKER, str(cases_file), json.dumps(overrides)],
                          env=env, capture_output=True, text=True, cwd=str(tree))
    if proc.returncode != 0:
        raise SystemExit(f"{label}: worker failed:\n{proc.stderr[-2000:]}")
    return [json.loads(line) for line in proc.stdout.splitlines() if line.startswith("{")]


def short(why: str) -> str:
    for key, tag in (("time budget", "budget"), ("necessary condition", "necessary"),
                     ("sufficient condition", "sufficient"), ("goal: no obstacle-free", "goal blocked"),
                     ("start:", "start"), ("unreachable", "unreachable")):
        if key in why:
            return tag
    return "ok" if why == "ok" else why[:12]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", type=int, default=24, help="number of cases (default 24)")
    ap.add_argument("--first", type=int, default=1000, help="first random_scenario seed (default 1000)")
    ap.add_argument("--rev", default=DEFAULT_REV, help=f"git revision to compare with (default {DEFAULT_REV} = v0.1.0)")
    ap.add_argument("--base400", action="store_true",
                    help="also run the revision with start_candidates = 400, max_pairs = 200")
    args = ap.parse_args()
    cases = make_cases(args.cases, args.first)
    with tempfile.TemporaryDirectory() as tmp:
        cf = Path(tmp) / "cases.json"
        cf.write_text(json.dumps(cases))
        base = tree_of(args.rev)
        versions = [("current", ROOT, {"fallback": False}), ("base", base, {})]
        if args.base400:
            versions.append(("base400", base, {"start_candidates": 400, "max_pairs": 200}))
        rows = {}
        for label, tree, ov in versions:
            print(f"running {label} ({tree}{', ' + json.dumps(ov) if ov else ''}) ...", file=sys.stderr, flush=True)
            rows[label] = run_version(tree, cf, ov, label)
    labels = [v[0] for v in versions]
    head = f"{'case':<11}" + "".join(f" {lab + ' [s]':>13} {'result':<11}" for lab in labels)
    print(head)
    print("-" * len(head))
    for k, c in enumerate(cases):
        print(f"{c['name']:<11}" + "".join(
            f" {rows[lab][k]['time']:13.2f} {short(rows[lab][k]['why']):<11}" for lab in labels))
    print("-" * len(head))
    med = {}
    for lab in labels:
        t = np.array([r["time"] for r in rows[lab]])
        ok = sum(r["ok"] for r in rows[lab])
        med[lab] = float(np.median(t))
        print(f"{lab:<8} successes {ok:2d} / {len(t)}; median plan time {med[lab]:.2f} s; max {t.max():.2f} s")
    ratio = med["base"] / med["current"]
    print(f"ratio median(base) / median(current) = {ratio:.1f}x (floor {FLOOR_RATIO:g}x): "
          f"{'PASS' if ratio >= FLOOR_RATIO else 'FAIL'}")
    verdict = ratio >= FLOOR_RATIO
    if "base400" in rows:
        n_cur = sum(r["ok"] for r in rows["current"])
        n_400 = sum(r["ok"] for r in rows["base400"])
        r4 = med["base400"] / med["current"]
        print(f"successes current {n_cur} vs base400 {n_400} ({'PASS' if n_cur >= n_400 else 'FAIL'}); "
              f"median(base400) / median(current) = {r4:.1f}x")
        verdict = verdict and n_cur >= n_400
    return 0 if verdict else 1


if __name__ == "__main__":
    raise SystemExit(main())
