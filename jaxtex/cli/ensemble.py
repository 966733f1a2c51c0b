"""``jaxtex ensemble``: one drape per imperfection seed, with fold statistics.

    jaxtex ensemble --sample A --element 10mm --seeds 8 --out DIR [--workers N]
                    [--scheduler ADDR] [--first-seed S] [--report-only] [drape options...]

Every other option is a ``jaxtex drape`` option (except --out and --seed) and is passed
to each member unchanged. Members run on the sweep runner (optimize/sweep.py: parallel,
resumable, single-threaded workers) into DIR/seed_NNNN; DIR/ensemble.json holds each
member's fold statistics (count, amplitude, fold spectrum by region) and their mean,
standard deviation and standard error (optimize/ensemble.py). Exit 1 if a member did
not complete. ``--report-only`` runs nothing and reports the members done so far (an
ensemble that outlasts a session: rerun the command later to finish it).
"""

from __future__ import annotations

import argparse

from jaxtex.cli.sweep import add_runner_options


def register(subparsers) -> None:
    p = subparsers.add_parser("ensemble", help="drapes over imperfection seeds, with fold "
                              "statistics", description=__doc__, allow_abbrev=False,
                              formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--seeds", required=True, metavar="N", help="number of members")
    p.add_argument("--first-seed", default="0", metavar="S",
                   help="seed of the first member (default 0; members S..S+N-1)")
    p.add_argument("--report-only", action="store_true",
                   help="run nothing: write DIR/ensemble.json of the members already done")
    add_runner_options(p)
    # options this parser does not know go to jaxtex drape (jaxtex.cli.main)
    p.set_defaults(func=run, pass_through=True)


def run(args) -> int:
    from jaxtex.cli._common import integer, print_table
    from optimize.ensemble import METRICS, run_ensemble
    from optimize.sweep import options_from_argv

    n = integer("--seeds", args.seeds)
    first = integer("--first-seed", args.first_seed, minimum=0)
    options = options_from_argv(getattr(args, "extra", []) or [])
    rep = run_ensemble(options, range(first, first + n), args.out,
                       workers=integer("--workers", args.workers), scheduler=args.scheduler,
                       retry_failed=args.retry_failed, progress=not args.quiet,
                       report_only=args.report_only)
    rows = [[k, s["n"], s["mean"], s["sd"], s["se"]]
            for k, s in rep["statistics"].items() if k in METRICS]
    print_table(["metric", "n", "mean", "sd", "se"], rows)
    for m in rep["members"]:
        if m["status"] != "completed":
            print(f"seed {m['seed']}: {m['status']}" + (f": {m['error']}" if m["error"] else ""))
    print(f"{rep['completed']} of {len(rep['members'])} members completed "
          f"({rep['ran']} run, {rep['skipped']} already done) -> {args.out}/ensemble.json")
    return 1 if rep["failed"] else 0
