"""``jaxtex gap``: the sim-to-real gap diagnosis of a measurement case.

    jaxtex gap CASE [--holdout OTHER_CASE]... --out report.json
    jaxtex gap-selftest [--n N] [--test drape|shear_frame] --out DIR

CASE and OTHER_CASE are case folders (or their case.toml) in the format of
``docs/measurement-case.md``. The report (report.json) names where the gap lies (band),
every effect tried (fitted parameters, one-sigma uncertainty, shrink, evidence,
identifiable), the diagnosis (or "none"), and the gap on each holdout case before and
after the diagnosed effect; nominal.csv, best.csv (shear frame) or nominal.ply, best.ply
(drape) and report.png are written beside it. A malformed case, curve or scan: one line
naming the file and what is wrong, exit 2, nothing written. Drape cases run an ensemble
of 8 nominal drapes and about 15 more solves (minutes per case, see the README).
"""

from __future__ import annotations

import argparse
import sys


def register(subparsers) -> None:
    p = subparsers.add_parser("gap", help="sim-to-real gap diagnosis of a measurement case",
                              description=__doc__,
                              formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("case", metavar="CASE", help="case folder or its case.toml")
    p.add_argument("--holdout", action="append", default=[], metavar="OTHER_CASE",
                   help="another case to apply the fitted effect to, unchanged (repeatable)")
    p.add_argument("--out", required=True, metavar="report.json", help="report file")
    p.add_argument("--no-plot", action="store_true", help="no report.png")
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")
    p.add_argument("--workers", type=int, default=1, metavar="N",
                   help="drape cases: solve independent drapes (the nominal ensemble, "
                        "trial values) in N single-threaded processes (default 1)")
    p.set_defaults(func=run)

    s = subparsers.add_parser("gap-selftest", help="the diagnosis on cases with a hidden "
                              "effect (confusion matrix, shrink, holdout)",
                              description=__doc__,
                              formatter_class=argparse.RawDescriptionHelpFormatter)
    s.add_argument("--n", type=int, default=None,
                   help="number of cases (default 60 shear_frame, 12 drape)")
    s.add_argument("--test", choices=["shear_frame", "drape"], default="shear_frame",
                   help="which test (default shear_frame)")
    s.add_argument("--seed", type=int, default=0, help="generator seed (default 0)")
    s.add_argument("--out", required=True, metavar="DIR", help="output folder")
    s.add_argument("--quiet", action="store_true", help="no progress on stderr")
    s.add_argument("--workers", type=int, default=1, metavar="N",
                   help="drape test: independent drapes in N single-threaded processes")
    s.add_argument("--setup", choices=["preprint", "experiment"], default="preprint",
                   help="drape test: the stated process, none (preprint, default) or "
                        "gravity 9.81 and tool friction 0.2 (experiment)")
    s.set_defaults(func=run_selftest)


def _log(args):
    return (lambda s: None) if args.quiet else (lambda s: print(s, file=sys.stderr,
                                                               flush=True))


def _workers(args) -> int:
    from jaxtex.errors import JaxtexError

    if args.workers < 1:
        raise JaxtexError(f"--workers must be >= 1, got {args.workers}")
    return args.workers


def run(args) -> int:
    from jaxtex.gap.case import run_gap

    rep = run_gap(args.case, args.out, holdout=args.holdout, plot=not args.no_plot,
                  log=_log(args), workers=_workers(args))
    print(f"{rep['case']}: gap {rep['gap_nominal']:.4g} (spread {rep['spread']:.3g}); "
          f"diagnosis {rep['diagnosis']}")
    return 0


def run_selftest(args) -> int:
    from jaxtex.errors import JaxtexError
    from jaxtex.gap.selftest import selftest

    n = args.n if args.n is not None else (12 if args.test == "drape" else 60)
    if n < 1:
        raise JaxtexError(f"--n must be >= 1, got {n}")
    if args.test == "drape":
        from jaxtex.gap.selftest_drape import selftest_drape

        summary = selftest_drape(args.out, n=n, seed=args.seed, log=_log(args),
                                 workers=_workers(args), setup=args.setup)
    else:
        summary = selftest(args.out, n=n, seed=args.seed, log=_log(args))
    print(f"self-test: {summary['n_cases']} cases; top-1 {summary['top1_identifiable']}, "
          f"controls none {summary['controls_none']}; {args.out}/selftest.json")
    return 0
