"""Benchmark: the shear-frame gap diagnosis, blind self-test and a real measurement.

Runs ``jaxtex gap-selftest --test shear_frame --n N`` (default 200 cases, each with its
holdout sibling) into a scratch folder and the Cao et al. 2008 laboratories through the
Python API (optimize/gap_cao2008.py). Prints a table and writes
benchmarks/results/gap_selftest_shear.json (+ .png) and gap_cao2008_labs.json (+ one
figure per laboratory). Times are wall seconds on this machine; the per-case figure is
the diagnosis of one case (its holdout included), ensemble size 32.

    python benchmarks/bench_gap.py [--n 200] [--work DIR]

Drape half (``--test drape``): ``jaxtex gap-selftest --test drape --n N`` (default 12)
into ``--work`` (resumable: rerun to finish it), writes
benchmarks/results/gap_selftest_drape.json (+ .png) with the per-case seconds (cold
cache for the first case: its nominal ensemble of 8 drapes; later cases reuse the
ensemble of the shared nominal setup from the solve cache), the ensemble size and the
resolution.

    python benchmarks/bench_gap.py --test drape [--n 12] --work DIR
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import sys
import tempfile
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--n", type=int, default=200)
    ap.add_argument("--work", default=None, help="scratch folder (default: a temp dir)")
    ap.add_argument("--test", choices=["shear_frame", "drape"], default="shear_frame")
    ap.add_argument("--workers", type=int, default=1,
                    help="drape: independent solves in N single-threaded processes")
    ap.add_argument("--setup", choices=["preprint", "experiment"], default="preprint",
                    help="drape: the stated process (results: gap_selftest_drape.json, "
                         "gap_selftest_drape_experiment.json)")
    ap.add_argument("--score-only", action="store_true",
                    help="drape: score the finished cases in --work, run nothing")
    args = ap.parse_args(argv)
    if args.test == "drape":
        return drape(args)
    from jaxtex.gap.selftest import selftest
    from optimize.gap_cao2008 import diagnose_labs

    res = os.path.join(ROOT, "benchmarks", "results")
    work = args.work or tempfile.mkdtemp(prefix="jaxtex_gap_")
    t0 = time.perf_counter()
    s = selftest(work, n=args.n, seed=0)
    s["wall_seconds"] = time.perf_counter() - t0
    s["ensemble_size"] = 32
    s["cpu_count"] = os.cpu_count()
    with open(os.path.join(res, "gap_selftest_shear.json"), "w") as fh:
        json.dump(s, fh, indent=1)
    shutil.copy(os.path.join(work, "selftest.png"), os.path.join(res, "gap_selftest_shear.png"))
    labs = diagnose_labs(os.path.join(res, "gap_cao2008_labs.json"))
    print(f"{'score':32s} {'value':>8s} target")
    for k, target in (("top1_identifiable", ">= 0.90"), ("top2_identifiable", ">= 0.98"),
                      ("controls_none", ">= 0.90"), ("not_identifiable_called_none", ">= 0.90"),
                      ("median_shrink_correct", ">= 0.60"), ("holdout_reduced", ">= 0.80"),
                      ("one_sigma_coverage", "0.60-0.75"), ("seconds_per_case_median", "<= 60"),
                      ("seconds_per_case_max", "<= 60")):
        print(f"{k:32s} {s[k]:8.3f} {target}")
    print(f"{s['n_cases']} cases ({s['identifiable_planted']} identifiable planted, "
          f"{s['not_identifiable_planted']} not, {s['controls']} controls), "
          f"{s['wall_seconds']:.0f} s")
    for lab, rep in labs["labs"].items():
        best = rep["candidates"][0]
        print(f"{lab:16s} gap {rep['gap_nominal']:6.2f} spread {rep['spread']:5.2f} N/m -> "
              f"{rep['diagnosis']} (best {best['effect']}, shrink {best['shrink']:.2f}, "
              f"evidence {best['evidence']:.1f})")
    if not args.work:
        shutil.rmtree(work, ignore_errors=True)


def drape(args):
    """The drape self-test (module docstring)."""
    from jaxtex.gap import drape as gd  # jaxtex first: x64, and XLA's C++ log level
    from jaxtex.gap.selftest_drape import GEN_ELEMENT_M, selftest_drape

    res = os.path.join(ROOT, "benchmarks", "results")
    work = args.work or tempfile.mkdtemp(prefix="jaxtex_gap_drape_")
    n = 12 if args.n == 200 else args.n
    t0 = time.perf_counter()
    if args.score_only:
        from jaxtex.gap.selftest_drape import finished_rows, write_summary

        s = write_summary(work, finished_rows(work), setup=args.setup, n_requested=n)
    else:
        s = selftest_drape(work, n=n, seed=0, log=lambda m: print(m, flush=True),
                           workers=args.workers, setup=args.setup)
    stem = "gap_selftest_drape" + ("" if args.setup == "preprint" else f"_{args.setup}")
    s.update(wall_seconds_this_run=time.perf_counter() - t0, cpu_count=os.cpu_count(),
             ensemble_size=gd.ENSEMBLE_SIZE, element_m=gd.ELEMENT_M,
             generator_element_m=GEN_ELEMENT_M, physics=gd.PHYSICS,
             fit_iterations=2, machine="2-core CPU shared with other work (loaded)")
    with open(os.path.join(res, f"{stem}.json"), "w") as fh:
        json.dump(s, fh, indent=1)
    if os.path.isfile(os.path.join(work, "selftest.png")):
        shutil.copy(os.path.join(work, "selftest.png"), os.path.join(res, f"{stem}.png"))
    print(f"{'score':32s} {'value':>8s} target")
    for k, target in (("top1_identifiable", ">= 0.90"), ("top2_identifiable", ">= 0.98"),
                      ("controls_none", ">= 0.90"), ("not_identifiable_called_none", ">= 0.90"),
                      ("median_shrink_correct", ">= 0.60"), ("holdout_reduced", ">= 0.80"),
                      ("one_sigma_coverage", "0.60-0.75"),
                      ("seconds_per_case_median", "<= 900"), ("seconds_per_case_max", "<= 900")):
        v = s.get(k)
        print(f"{k:32s} {'-' if v is None else f'{v:8.3f}':>8s} {target}")
    print(f"{s['n_cases']} of {n} drape cases done ({s['identifiable_planted']} identifiable "
          f"planted, {s['not_identifiable_planted']} not, {s['controls']} controls)")
    sc = s.get("screen_points_to_truth") or {}
    if sc.get("cases"):
        print(f"adjoint screen points to the planted value in {sc['fraction']:.2f} of "
              f"{sc['cases']} planted cases (reported; the trials decide)")


if __name__ == "__main__":
    main()
