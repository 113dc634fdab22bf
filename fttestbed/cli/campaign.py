"""``fttestbed campaign``: a randomized failure-injection campaign (JSON lines, resumable)."""

from __future__ import annotations

from .common import EXIT_OK


def _setup_campaign(sub) -> None:
    p = sub.add_parser("campaign", help="randomized failure-injection campaign (JSON lines, resumable)")
    p.add_argument("scenarios", nargs="+", metavar="SCENARIO")
    p.add_argument("--trials", type=int, required=True, help="trials per scenario")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--joints", choices=("tolerant", "all"), default="tolerant")
    p.add_argument("--mode", choices=("dynamic", "kinematic"), default="dynamic")
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--resume", action="store_true", help="skip trials already in the output file")
    p.add_argument("-o", "--output", required=True, metavar="JSONL")
    p.set_defaults(func=_cmd_campaign)


def _cmd_campaign(args) -> int:
    from ..experiments.campaign import run_campaign, summarize

    recs = run_campaign(args.scenarios, args.trials, args.seed, args.output, joints=args.joints,
                        mode=args.mode, workers=args.workers, resume=args.resume)
    print(summarize(recs))
    bad = [r for r in recs if r["expected_tolerant"] and (not r["reached"] or r["obstacle_contact_steps"])]
    for r in bad[:10]:
        print(f"FAILED trial: {r['replay']}")
    return EXIT_OK


COMMANDS = [_setup_campaign]
