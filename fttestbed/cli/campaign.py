"""``fttestbed campaign``: a randomized failure-injection campaign (JSON lines, resumable).

Runs ``--trials`` locked-joint trials per scenario (:func:`fttestbed.experiments.campaign.run_campaign`)
on a local process pool (default), a Dask ``LocalCluster`` (``--scheduler local``) or an
existing Dask cluster (``--scheduler tcp://HOST:PORT``), writing one JSON line per trial to
``-o`` in trial order (the same inputs give the same bytes on any executor); ``--resume``
continues a file, ``--plot`` draws the campaign picture (:mod:`fttestbed.viz.campaign_plot`).
``fttestbed campaign verify FILE [--sample N]`` re-runs recorded trials and compares them
byte for byte (:func:`fttestbed.experiments.campaign.verify_campaign`): exit 0 all equal, 1
naming the first difference (line, field, recorded vs re-run), 2 if the file cannot be checked.

Why: the campaign is the statistical check of the guarantee -- every expected-tolerant trial
must reach the goal without contact. Exit 0 if every such trial did, 1 if any did not (they
are listed with their replay commands), 2 on bad input (also an edited or mixed file, named
by its line), 130 on Ctrl-C and 143 on SIGTERM (the finished prefix of trials is in the file;
``--resume`` continues).
"""

from __future__ import annotations

import argparse

from .common import EXIT_FAILED, EXIT_OK, PROG, Parser, seed_int
from ..experiments.campaign import MAX_BATCH, MAX_SEED, MAX_TRIALS, MAX_WORKERS, run_campaign, verify_campaign
from ..io import staged_outputs
from ..viz.campaign_plot import plot_campaign
from ..viz.plot import check_output_path

#: Failed expected-tolerant trials listed with their replay command (the count is always printed).
MAX_LISTED = 20


def _bounded(low: int, high: int):
    """An argparse type: an integer from ``low`` to ``high`` (one-line error otherwise)."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected an integer from {low} to {high}, got {text!r}") from None
        if not low <= value <= high:
            raise argparse.ArgumentTypeError(f"expected an integer from {low} to {high}, got {text!r}")
        return value

    parse.__name__ = "integer"
    return parse


def _seed(text: str) -> int:
    value = seed_int(text)
    if value > MAX_SEED:
        raise argparse.ArgumentTypeError(f"expected a seed from 0 to {MAX_SEED}, got {text!r}")
    return value


def _setup_campaign(sub) -> None:
    p = sub.add_parser(
        "campaign", help="randomized failure-injection campaign (JSON lines, resumable)",
        description="Plan each scenario once, then run TRIALS random locked-joint failures per scenario "
                    "(trial k of scenario s draws from default_rng([seed, s, k])) and write one JSON line per "
                    "trial after a header line. Exit 0: every expected-tolerant trial reached the goal without "
                    "contact; 1: some did not (listed with replay commands); 2: bad input; 130: interrupted; "
                    "143: terminated. 'fttestbed campaign verify FILE [--sample N]' re-runs recorded trials and "
                    "compares them byte for byte.")
    p.add_argument("scenarios", nargs="+", metavar="SCENARIO", help="scenario TOML files (unique names)")
    p.add_argument("--trials", type=_bounded(1, MAX_TRIALS), required=True,
                   help=f"trials per scenario (1 to {MAX_TRIALS}; streamed lazily)")
    p.add_argument("--seed", type=_seed, default=0, help=f"campaign seed, integer from 0 to {MAX_SEED} (default: 0)")
    p.add_argument("--joints", choices=("tolerant", "all"), default="tolerant",
                   help="pool the failed joint is drawn from (default: tolerant)")
    p.add_argument("--mode", choices=("dynamic", "kinematic"), default="dynamic",
                   help="simulation mode (default: dynamic)")
    p.add_argument("--workers", type=_bounded(1, MAX_WORKERS), default=2,
                   help=f"local worker processes (1 to {MAX_WORKERS}), or LocalCluster workers with --scheduler "
                        "local (default: 2; ignored with a scheduler address)")
    p.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="run on Dask: 'local' starts a LocalCluster of --workers processes; tcp://HOST:PORT uses "
                        "a running scheduler (default: a local process pool)")
    p.add_argument("--batch", type=_bounded(1, MAX_BATCH), default=None,
                   help=f"trials per task (1 to {MAX_BATCH}; default: 8, or 32 for kinematic trials, on the local "
                        "pool and on Dask; 1 with --workers 1)")
    p.add_argument("--limit", type=_bounded(1, MAX_TRIALS), default=None,
                   help=f"stop after this many new trials (1 to {MAX_TRIALS}; continue later with --resume)")
    p.add_argument("--timing", action="store_true",
                   help="keep each trial's wall_time_s [s] in its line (lines are then not byte-reproducible; the "
                        "header records it and --resume must match)")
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


def build_verify_parser() -> Parser:
    """The parser of ``fttestbed campaign verify`` (dispatched by :func:`fttestbed.cli.main.main`)."""
    p = Parser(prog=f"{PROG} campaign verify",
               description="Re-run the recorded trials of a campaign file (all, or a seeded sample) and compare "
                           "each re-run line with the recorded one byte for byte (a timing file: without "
                           "wall_time_s). The file is checked first as on --resume (checksums, header, records "
                           "against the failure draw); its scenarios must still give the header's digests. "
                           "Exit 0: all equal; 1: a difference (line, field, recorded vs re-run); 2: bad input.")
    p.add_argument("file", metavar="FILE", help="campaign file (JSON lines)")
    p.add_argument("--sample", type=_bounded(1, MAX_TRIALS), default=None, metavar="N",
                   help="re-run N trials chosen with default_rng(--seed) (default: all)")
    p.add_argument("--seed", type=_seed, default=0, help="seed of the sample (default: 0)")
    p.add_argument("--workers", type=_bounded(1, MAX_WORKERS), default=1,
                   help="local worker processes (default: 1, in process)")
    p.add_argument("--no-progress", dest="progress", action="store_false", help="no progress bar on stderr")
    p.set_defaults(func=_cmd_verify)
    return p


def _cmd_verify(args) -> int:
    res = verify_campaign(args.file, sample=args.sample, seed=args.seed, workers=args.workers,
                          progress=args.progress)
    d = res.difference
    if d is not None:
        print(f"campaign verify: {res.path} line {d.line}: field {d.field!r} is {d.recorded!r} in the file but "
              f"{d.rerun!r} when re-run ({res.checked} of {res.total} trials compared)")
        return EXIT_FAILED
    print(f"campaign verify: {res.path}: {res.checked} of {res.total} trials re-run, every line equal byte for byte")
    return EXIT_OK


COMMANDS = [_setup_campaign]
