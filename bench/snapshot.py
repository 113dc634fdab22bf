"""Behaviour snapshot for refactors: plan bytes and 756 trial outcomes, bit for bit.

``python bench/snapshot.py OUT.json`` plans six bundled scenarios (paper_a/b/c, planar3r_a,
panda_a, panda_b), records each plan's JSON digest, and runs 63 seeded random failures per
scenario in each mode (6 x 2 x 63 = 756 trials) through the public API, recording every
outcome's JSON and a digest of its executed trajectory (plans: their content without the absolute
robot path, the digests, the legacy robot fields and the format tag). ``python bench/snapshot.py --compare
A.json B.json [--ignore KEY,...]`` prints the number of differing plans and trials (exit 1 if any differ), so a
refactor can show that results did not change. Uses only ``fttestbed``'s flat API.
"""

from __future__ import annotations

import hashlib
import json
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

import fttestbed as ft  # noqa: E402

NAMES = ("paper_a", "paper_b", "paper_c", "planar3r_a", "panda_a", "panda_b")
TRIALS = 63


def _digest(a: np.ndarray) -> str:
    return hashlib.sha256(np.ascontiguousarray(a, dtype=np.float64).tobytes()).hexdigest()


def snapshot() -> dict:
    out: dict = {"plans": {}, "trials": {}}
    for k, name in enumerate(NAMES):
        scenario = ft.load_scenario(ROOT / "scenarios" / f"{name}.toml")
        p = ft.plan(scenario)
        d = json.loads(p.to_json())
        # path- and digest-free content: the numbers and lists a refactor must not change
        # (robot_path is absolute, and the content digest hashes it)
        for key in ("robot_path", "content_digest", "robot", "joint_limits", "format"):
            d.pop(key, None)
        spec = d.get("robot_spec")
        if isinstance(spec, dict):
            for key in ("ref", "path"):
                if isinstance(spec.get(key), str):
                    spec[key] = Path(spec[key]).name
        out["plans"][name] = hashlib.sha256(json.dumps(d, sort_keys=True).encode()).hexdigest()
        for mode in ("kinematic", "dynamic"):
            rng = np.random.default_rng([20261218, k])
            for t in range(TRIALS):
                failure = ft.LockedJointFailure.random(p, rng)
                o = ft.simulate(scenario, p, failure=failure, mode=mode)
                rec = o.to_dict()
                rec["_qpos"] = _digest(o.qpos)
                rec["_time"] = _digest(o.time)
                out["trials"][f"{name}/{mode}/{t}"] = json.dumps(rec, sort_keys=True, default=str)
    return out


def _strip(record: str | None, keys: set[str]) -> object:
    """The outcome record with ``keys`` removed at any depth (an added field is a named change)."""
    if record is None or not keys:
        return record

    def drop(x: object) -> object:
        if isinstance(x, dict):
            return {k: drop(v) for k, v in x.items() if k not in keys}
        if isinstance(x, list):
            return [drop(v) for v in x]
        return x

    return drop(json.loads(record))


def main(argv: list[str]) -> int:
    if argv[:1] == ["--compare"]:
        a, b = (json.loads(Path(x).read_text()) for x in argv[1:3])
        ignore = set(argv[argv.index("--ignore") + 1].split(",")) if "--ignore" in argv else set()
        dp = [n for n in a["plans"] if a["plans"][n] != b["plans"].get(n)]
        dt = [k for k in a["trials"] if _strip(a["trials"][k], ignore) != _strip(b["trials"].get(k), ignore)]
        if ignore:
            print(f"ignoring keys {sorted(ignore)} at any depth of the outcome records")
        print(f"plans: {len(a['plans'])} compared, {len(dp)} differ {dp}")
        print(f"trials: {len(a['trials'])} compared, {len(dt)} differ {dt[:10]}")
        return 1 if dp or dt else 0
    Path(argv[0]).write_text(json.dumps(snapshot(), indent=0, sort_keys=True))
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
