"""``fttestbed campaign``: a randomized failure-injection campaign (JSON lines, resumable).

Runs ``--trials`` locked-joint trials per scenario (:func:`fttestbed.experiments.campaign.run_campaign`)
on a local process pool (default), a Dask ``LocalCluster`` (``--scheduler local``) or an
existing Dask cluster (``--scheduler tcp://HOST:PORT``), writing one JSON line per trial to
``-o`` in trial order (the same inputs give the same bytes on any executor); ``--resume``
continues a file, ``--plot`` draws the campaign picture (:mod:`fttestbed.viz.campaign_plot`).

Why: the campaign is the statistical check of the guarantee -- every expected-tolerant trial
must reach the goal without contact. Exit 0 if every such trial did, 1 if any did not (they
are listed with their replay commands), 2 on bad input, 130 on Ctrl-C (finished trials are
in the file; ``--resume`` continues).
"""

from __future__ import annotations


from .common import EXIT_FAILED, EXIT_OK, positive_int, seed_int
from ..experiments.campaign import run_campaign
from ..io import staged_outputs
from ..viz.campaign_plot import plot_campaign
from ..viz.plot import check_output_path

#: Failed expected-tolerant trials listed with their replay command (the count is always printed).
MAX_LISTED = 20


def _setup_campaign(sub) -> None:
    p = sub.add_parser(
        "campaign", help="randomized failure-injection campaign (JSON lines, resumable)",
        description="Plan each scenario once, then run TRIALS random locked-joint failures per scenario "
                    "(trial k of scenario s draws from default_rng([seed, s, k])) and write one JSON line per "
                    "trial after a header line. Exit 0: every expected-tolerant trial reached the goal without "
                    "contact; 1: some did not (listed with replay commands); 2: bad input; 130: interrupted.")
    p.add_argument("scenarios", nargs="+", metavar="SCENARIO", help="scenario TOML files (unique names)")
    p.add_argument("--trials", type=positive_int, required=True, help="trials per scenario (>= 1; streamed lazily)")
    p.add_argument("--seed", type=seed_int, default=0, help="campaign seed, integer >= 0 (default: 0)")
    p.add_argument("--joints", choices=("tolerant", "all"), default="tolerant",
                   help="pool the failed joint is drawn from (default: tolerant)")
    p.add_argument("--mode", choices=("dynamic", "kinematic"), default="dynamic",
                   help="simulation mode (default: dynamic)")
    p.add_argument("--workers", type=positive_int, default=2,
                   help="local worker processes, or LocalCluster workers with --scheduler local (default: 2; "
                        "ignored with a scheduler address)")
    p.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="run on Dask: 'local' starts a LocalCluster of --workers processes; tcp://HOST:PORT uses "
                        "a running scheduler (default: a local process pool)")
    p.add_argument("--batch", type=positive_int, default=None,
                   help="trials per task (default: 8, or 32 for kinematic trials, on the local pool and on Dask; "
                        "1 with --workers 1)")
    p.add_argument("--limit", type=positive_int, default=None,
                   help="stop after this many new trials (continue later with --resume)")
    p.add_argument("--timing", action="store_true",
                   help="keep each trial's wall_time_s [s] in its line (lines are then not byte-reproducible)")
    p.add_argument("--resume", action="store_true",
                   help="continue the output file: its header must match this campaign; a torn last line is "
                        "removed; trials already in it are skipped")
    p.add_argument("--no-progress", dest="progress", action="store_false", help="no progress bar on stderr")
    p.add_argument("-o", "--output", required=True, metavar="JSONL", help="campaign file (JSON lines) to write")
    p.add_argument("--plot", metavar="FILE", default=None,
                   help="also draw the campaign picture of the whole file (.png, .pdf or .svg): per joint, each "
                        "trial's outcome and smallest clearance [mm] against its failure time [s], misses in red")
    p.set_defaults(func=_cmd_campaign)


def _cmd_campaign(args) -> int:
    if args.plot:
        check_output_path(args.plot)
    with staged_outputs() as stage:  # the picture appears only if the campaign ran to its end
        plot_tmp = stage(args.plot) if args.plot else None
        code = _run(args)
        if plot_tmp is not None:
            plot_campaign(args.output, plot_tmp)
            print(f"wrote {args.plot}")
    return code


def _run(args) -> int:
    res = run_campaign(args.scenarios, args.trials, args.seed, args.output, joints=args.joints, mode=args.mode,
                       workers=args.workers, resume=args.resume, progress=args.progress, scheduler=args.scheduler,
                       batch=args.batch, limit=args.limit, timing=args.timing)
    print(res.table)
    print(f"{res.total} trials in {res.path} ({res.written} new, {res.skipped} already there); "
          f"{res.n_failed_tolerant} expected-tolerant trials failed, {res.n_errors} raised")
    for r in res.failed_tolerant[:MAX_LISTED]:
        why = f"raised {r['error']}" if r.get("error") else (
            "goal missed" if not r.get("reached") else f"{r.get('obstacle_contact_steps')} contact steps")
        print(f"FAILED trial {r['scenario']} #{r['trial']} (joint {r['joint']}, {why}): {r['replay']}")
    if res.n_failed_tolerant > MAX_LISTED:
        print(f"... and {res.n_failed_tolerant - MAX_LISTED} more: the lines of {res.path} with "
              f"expected_tolerant true and reached false, contact steps > 0 or an error")
    return EXIT_FAILED if res.n_failed_tolerant else EXIT_OK


COMMANDS = [_setup_campaign]
