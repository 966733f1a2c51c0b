"""Benchmark: the shear-frame gap diagnosis, blind self-test and a real measurement.

Runs ``jaxtex gap-selftest --test shear_frame --n N`` (default 200 cases, each with its
holdout sibling) into a scratch folder and the Cao et al. 2008 laboratories through the
Python API (optimize/gap_cao2008.py). Prints a table and writes
benchmarks/results/gap_selftest_shear.json (+ .png) and gap_cao2008_labs.json (+ one
figure per laboratory). Times are wall seconds on this machine; the per-case figure is
the diagnosis of one case (its holdout included), ensemble size 32.

    python benchmarks/bench_gap.py [--n 200] [--work DIR]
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
    args = ap.parse_args(argv)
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


if __name__ == "__main__":
    main()
