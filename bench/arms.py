"""Plan time and tolerated joints per arm over random close-goal tasks, optionally against a git revision.

Arms (``ARMS``): the bundled ``pa10`` and ``panda``, ``tests/data/iiwa14.xml`` and the Menagerie
files of ``tests/data/menagerie`` (FR3, Kinova Gen3, Sawyer, the xArm 7 with its gripper held at
home (kinematics.arm), and the Panda with its hand, which has no tool site and is refused: an arm
that cannot be loaded or planned for is reported as ``unsupported: <reason>``, never a crash).

Tasks (the hidden checks' kind), ``--tasks N`` per arm, task ``k`` drawn from
``numpy.random.default_rng(FIRST_SEED + k)`` (the same seeds on every arm, so runs repeat):

* start: a uniform random configuration q_s inside the limits shrunk by ``SHRINK_RAD`` (joints
  without enforced limits: [-pi, pi]) with the tool above ``MIN_TOOL_Z``, given as a start
  POSE (position + quaternion), so the planner searches θ_s on M_s;
* goal: the pose of q_s + U(-0.6, 0.6) per joint, clipped to the enforced limits;
* ten random spheres of diameter 0.2 m from ``[obstacles_random]`` with the task's seed (a task
  whose spheres do not fit, or whose start IK fails, is redrawn from the same generator).

The tasks are made once with this checkout's public API (a scenario TOML with
``[obstacles_random]`` read by ``fttestbed.load_scenario``) and then written with the spheres
explicit, so every code version plans the very same tasks. Each version plans in its own
subprocess (``PYTHONPATH`` = its tree; ``--rev`` is checked out once with ``git worktree add``,
as bench/plan.py does), one after the other, never two at once. Only ``fttestbed.plan`` is
timed (loading and one warm-up compilation are not); default planner options, except
``time_budget_s = --budget``.

Printed: per task each version's plan time [s], tolerated joints and result; per arm and
version: plans made / tasks, median and worst plan time over all tasks [s] (failed ones
included), mean tolerated joints over the plans made (and how many tolerate all 7), mean
(θ_s, γ_g) pairs tried, the median share of plan time spent discovering the manifolds
(``disc%``, from ``Plan.timing_s``), the planner's failure reasons counted, and how often each
joint was dropped or critical in the plans made. ``--profile DIR`` writes one cProfile file per task
(``DIR/<version>_<arm>_<k>.prof``; read with ``python -m pstats``).

    python bench/arms.py [--tasks 12] [--robot iiwa14 --robot fr3] [--budget 60] [--rev 72ffd67]
                         [--first 1000] [--profile DIR] [--verbose]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from collections import Counter
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))  # run from a checkout

import fttestbed as ft  # noqa: E402
from revisions import tree_of  # noqa: E402  (bench/, the script's folder)

DATA = ROOT / "tests" / "data"
#: (label, bundled name or MJCF path, tool site). The Menagerie Panda has no site at all (its
#: tool is the body ``hand``); ``hand`` is passed as the tool site so the refusal is reported.
ARMS: tuple[tuple[str, str, str], ...] = (
    ("pa10", "pa10", "tool"),
    ("panda", "panda", "tool"),
    ("iiwa14", str(DATA / "iiwa14.xml"), "attachment_site"),
    ("fr3", str(DATA / "menagerie" / "fr3.xml"), "attachment_site"),
    ("gen3", str(DATA / "menagerie" / "gen3.xml"), "pinch_site"),
    ("sawyer", str(DATA / "menagerie" / "sawyer.xml"), "attachment_site"),
    ("xarm7", str(DATA / "menagerie" / "xarm7.xml"), "link_tcp"),
    ("panda_hand", str(DATA / "menagerie" / "panda.xml"), "hand"),
)
FIRST_SEED = 1000
SHRINK_RAD = 0.2
MIN_TOOL_Z = 0.1
STEP_RAD = 0.6
SPHERES = {"count": 10, "diameter": 0.2}
#: Draws per task before it is given up (start below the floor, unreachable, spheres do not fit).
MAX_DRAWS = 200

#: Runs inside each version's subprocess: plan every task file, print one JSON line per task.
WORKER = r"""
import cProfile, json, sys, time
import fttestbed as ft
load_scenario = getattr(ft, "load_scenario", None)
if load_scenario is None:  # older layouts
    from fttestbed.scenario import load_scenario
plan = ft.plan
cases = json.load(open(sys.argv[1]))
profile_dir = sys.argv[2]
label = sys.argv[3]
warmed = set()
for c in cases:
    row = {"arm": c["arm"], "k": c["k"]}
    try:
        sc = load_scenario(c["file"])
        if c["arm"] not in warmed:  # one model compilation and the imports, untimed
            sc.scene()
            warmed.add(c["arm"])
    except Exception as exc:
        row.update(ok=False, kind="load", why=f"{type(exc).__name__}: {exc}".splitlines()[0], time=0.0)
        print(json.dumps(row), flush=True)
        continue
    prof = cProfile.Profile() if profile_dir else None
    t0 = time.perf_counter()
    try:
        if prof is not None:
            prof.enable()
        p = plan(sc)
        row.update(ok=True, kind="ok", why="ok", tolerated=len(p.tolerant_joints),
                   pairs=int(getattr(p, "pairs_tried", -1)),
                   dropped=[int(j) for j, _ in getattr(p, "dropped_joints", ())],
                   critical=[int(j) for j in getattr(p, "critical_joints", ())],
                   timing={k: round(float(v), 4) for k, v in getattr(p, "timing_s", {}).items()})
    except Exception as exc:
        kind = "planning" if type(exc).__name__ == "PlanningError" else "refused"
        row.update(ok=False, kind=kind, why=f"{type(exc).__name__}: {exc}".splitlines()[0])
    finally:
        row["time"] = time.perf_counter() - t0
        if prof is not None:
            prof.disable()
            prof.dump_stats(f"{profile_dir}/{label}_{c['arm']}_{c['k']}.prof")
    print(json.dumps(row), flush=True)
"""


# ------------------------------------------------------------------ TOML (the few types needed)
def _toml_value(v: object) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    if isinstance(v, (float, np.floating)):
        return repr(float(v))
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, (list, tuple, np.ndarray)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    raise TypeError(f"no TOML for {type(v).__name__}")


def to_toml(d: dict) -> str:
    """TOML text of a scenario dict: scalars, then tables, then arrays of tables."""
    lines = [f"{k} = {_toml_value(v)}" for k, v in d.items() if not isinstance(v, (dict, list))]
    for k, v in d.items():
        if isinstance(v, dict):
            lines += ["", f"[{k}]"] + [f"{kk} = {_toml_value(vv)}" for kk, vv in v.items()]
    for k, v in d.items():
        if isinstance(v, list):
            for t in v:
                lines += ["", f"[[{k}]]"] + [f"{kk} = {_toml_value(vv)}" for kk, vv in t.items()]
    return "\n".join(lines) + "\n"


# ------------------------------------------------------------------ tasks
def robot_table(ref: str, site: str) -> dict:
    return {"name": ref, "tool_site": site} if "/" not in ref else {"path": ref, "tool_site": site}


def _pose(p: ft.Pose) -> dict:
    return {"position": [float(x) for x in p.position],
            "quaternion_wxyz": [float(x) for x in p.quaternion_wxyz()]}


def make_task(robot: ft.Robot, ref: str, site: str, seed: int, budget: float, tmp: Path, name: str) -> dict:
    """One task as a scenario dict with explicit spheres (see the module docstring).

    Raises the last FTError if MAX_DRAWS draws give no valid task."""
    rng = np.random.default_rng(seed)
    lim = np.asarray(robot.limits, dtype=float)
    on = np.asarray(robot.enforced, dtype=bool)
    lo = np.where(on, lim[:, 0] + SHRINK_RAD, -np.pi)
    hi = np.where(on, lim[:, 1] - SHRINK_RAD, np.pi)
    narrow = hi < lo  # a range narrower than 2 SHRINK_RAD: its midpoint
    lo = np.where(narrow, 0.5 * (lim[:, 0] + lim[:, 1]), lo)
    hi = np.where(narrow, lo, hi)
    last: Exception | None = None
    for draw in range(MAX_DRAWS):
        qs = rng.uniform(lo, hi)
        ps = robot.forward(qs)
        if ps.position[2] < MIN_TOOL_Z:
            continue
        qg = qs + rng.uniform(-STEP_RAD, STEP_RAD, robot.dof)
        qg = np.where(on, np.clip(qg, lim[:, 0], lim[:, 1]), qg)
        d = {
            "name": name,
            "robot": robot_table(ref, site),
            "start": _pose(ps),
            "goal": _pose(robot.forward(qg)),
            "obstacles_random": {**SPHERES, "seed": seed},
            "planner": {"time_budget_s": float(budget)},
        }
        f = tmp / f"{name}_draw.toml"
        f.write_text(to_toml(d))
        try:
            sc = ft.load_scenario(f)
        except ft.ScenarioError as exc:  # spheres do not fit, start IK fails: redraw
            last = exc
            continue
        d.pop("obstacles_random")
        d["obstacles"] = [{"center": [float(x) for x in o.center], "radius": float(o.radius)}
                          for o in sc.obstacles]
        d["_draws"] = draw + 1
        return d
    raise last if last is not None else ft.ScenarioError(f"{name}: no start above z = {MIN_TOOL_Z} m")


def make_cases(arms, n: int, first: int, budget: float, tmp: Path) -> tuple[list[dict], dict[str, str]]:
    """(cases for the workers, {arm: why} for arms whose tasks cannot be made)."""
    cases, unsupported = [], {}
    for label, ref, site in arms:
        try:
            robot = ft.load_robot(ref, tool_site=site)
        except ft.FTError as exc:
            unsupported[label] = str(exc).splitlines()[0]
            continue
        for k in range(n):
            name = f"{label}_{k}"
            try:
                d = make_task(robot, ref, site, first + k, budget, tmp, name)
            except ft.FTError as exc:
                unsupported.setdefault(label, f"task {k}: {str(exc).splitlines()[0]}")
                continue
            f = tmp / f"{name}.toml"
            f.write_text(to_toml({k2: v for k2, v in d.items() if not k2.startswith("_")}))
            cases.append({"arm": label, "k": k, "file": str(f)})
    return cases, unsupported


# ------------------------------------------------------------------ versions
def run_version(tree: Path, cases_file: Path, label: str, profile: str) -> list[dict]:
    env = {**os.environ, "PYTHONPATH": str(tree), "MUJOCO_GL": "egl"}
    proc = subprocess.Popen([sys.executable, "-c", WORKER, str(cases_file), profile, label], env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=str(tree))
    rows = []
    assert proc.stdout is not None
    for line in proc.stdout:
        if line.startswith("{"):
            rows.append(json.loads(line))
            r = rows[-1]
            print(f"  {label} {r['arm']} task {r['k']}: {r['time']:.2f} s {short(r)}", file=sys.stderr, flush=True)
    err = proc.stderr.read() if proc.stderr is not None else ""
    if proc.wait() != 0:
        raise SystemExit(f"{label}: worker failed:\n{err[-2000:]}")
    return rows


# ------------------------------------------------------------------ report
def short(row: dict) -> str:
    """A reason tag: ok, or the planner's stage (budget, necessary, sufficient, ...)."""
    if row["ok"]:
        return "ok"
    why = row["why"]
    if row["kind"] == "planning":
        for key, tag in (("time budget", "budget"), ("necessary condition", "necessary"),
                         ("sufficient condition", "sufficient"), ("goal: no obstacle-free", "goal blocked"),
                         ("start: no obstacle-free", "start blocked"), ("start:", "start"),
                         ("critical", "critical")):
            if key in why:
                if tag == "budget" and "stage '" in why:
                    return "budget in " + why.split("stage '")[1].split("'")[0]
                return tag
        return why.split(": ", 1)[-1][:40]
    return f"{row['kind']}: {why[:60]}"


def arm_summary(rows: list[dict]) -> dict:
    t = np.array([r["time"] for r in rows]) if rows else np.zeros(0)
    made = [r for r in rows if r["ok"]]
    refused = [r for r in rows if r["kind"] in ("refused", "load")]
    return {
        "made": len(made), "tasks": len(rows),
        "median": float(np.median(t)) if len(t) else float("nan"),
        "worst": float(t.max()) if len(t) else float("nan"),
        "tol": float(np.mean([r["tolerated"] for r in made])) if made else float("nan"),
        "all7": sum(r["tolerated"] == 7 for r in made),
        "pairs": float(np.mean([r["pairs"] for r in made])) if made else float("nan"),
        "disc": (float(np.median([r["timing"].get("manifolds", np.nan) / max(r["timing"].get("total", r["time"]), 1e-9)
                                  for r in made])) if made and all("timing" in r for r in made) else float("nan")),
        "dropped": Counter(j for r in made for j in r.get("dropped", [])),
        "critical": Counter(j for r in made for j in r.get("critical", [])),
        "reasons": Counter(short(r) for r in rows if not r["ok"]),
        "unsupported": (refused[0]["why"] if refused and len(refused) == len(rows) else None),
    }


def main() -> int:
    names = [a[0] for a in ARMS]
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--tasks", type=int, default=12, help="tasks per arm (default 12)")
    ap.add_argument("--robot", action="append", choices=names, help="arm(s) to run (repeatable; default all)")
    ap.add_argument("--budget", type=float, default=60.0, help="time budget per plan [s] (default 60)")
    ap.add_argument("--rev", default=None, help="also run the same tasks on this git revision, side by side")
    ap.add_argument("--first", type=int, default=FIRST_SEED, help=f"seed of task 0 (default {FIRST_SEED})")
    ap.add_argument("--profile", default="", help="write a cProfile file per task into this folder")
    ap.add_argument("--verbose", action="store_true", help="print each failure's full message")
    args = ap.parse_args()
    arms = [a for a in ARMS if args.robot is None or a[0] in args.robot]
    if args.profile:
        Path(args.profile).mkdir(parents=True, exist_ok=True)
        args.profile = str(Path(args.profile).resolve())
    with tempfile.TemporaryDirectory() as tmpd:
        tmp = Path(tmpd)
        cases, unsupported = make_cases(arms, args.tasks, args.first, args.budget, tmp)
        cf = tmp / "cases.json"
        cf.write_text(json.dumps(cases))
        versions = [("current", ROOT)] + ([(f"rev {args.rev}", tree_of(args.rev))] if args.rev else [])
        rows: dict[str, list[dict]] = {}
        for label, tree in versions:
            print(f"running {label} ({tree}) on {len(cases)} tasks ...", file=sys.stderr, flush=True)
            rows[label] = run_version(tree, cf, label.replace(" ", "_"), args.profile) if cases else []
    labels = [v[0] for v in versions]
    # per task
    head = f"{'task':<14}" + "".join(f" {lab[:12] + ' [s]':>16} {'tol':>3} {'result':<22}" for lab in labels)
    print(head)
    print("-" * len(head))
    for i, c in enumerate(cases):
        line = f"{c['arm'] + ' ' + str(c['k']):<14}"
        for lab in labels:
            r = rows[lab][i]
            tol = str(r["tolerated"]) if r["ok"] else "-"
            line += f" {r['time']:16.2f} {tol:>3} {short(r)[:22]:<22}"
        print(line)
        if args.verbose:
            for lab in labels:
                if not rows[lab][i]["ok"]:
                    print(f"    {lab}: {rows[lab][i]['why']}")
    print()
    # per arm
    head = (f"{'arm':<11} {'version':<14} {'plans':>7} {'median[s]':>9} {'worst[s]':>9} {'mean tol':>8} "
            f"{'all 7':>5} {'pairs':>5} {'disc%':>5}  failures; joints dropped / critical (counted)")
    print(head)
    print("-" * len(head))
    for label, _, _ in arms:
        if label in unsupported and not any(c["arm"] == label for c in cases):
            print(f"{label:<11} {'all':<14} unsupported: {unsupported[label]}")
            continue
        for lab in labels:
            s = arm_summary([r for r in rows[lab] if r["arm"] == label])
            if s["unsupported"] is not None:
                print(f"{label:<11} {lab[:14]:<14} unsupported: {s['unsupported']}")
                continue
            why = ", ".join(f"{k} x{n}" for k, n in s["reasons"].most_common()) or "-"
            unt = "; ".join(f"{what} " + ", ".join(f"j{j} x{n}" for j, n in sorted(s[what].items()))
                            for what in ("dropped", "critical") if s[what]) or "all tolerated"
            print(f"{label:<11} {lab[:14]:<14} {s['made']:>3} / {s['tasks']:<2} {s['median']:9.2f} {s['worst']:9.2f} "
                  f"{s['tol']:8.2f} {s['all7']:>5} {s['pairs']:5.1f} {100 * s['disc']:5.0f}  {why}; {unt}")
        if label in unsupported:
            print(f"{'':<11} note: {unsupported[label]}")
    if len(labels) == 2:
        print()
        for label, _, _ in arms:
            a = [r for r in rows[labels[0]] if r["arm"] == label]
            b = [r for r in rows[labels[1]] if r["arm"] == label]
            if a and b and not arm_summary(a)["unsupported"] and not arm_summary(b)["unsupported"]:
                ratio = arm_summary(b)["median"] / max(arm_summary(a)["median"], 1e-9)
                print(f"{label:<11} median({labels[1]}) / median({labels[0]}) = {ratio:.1f}x")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
