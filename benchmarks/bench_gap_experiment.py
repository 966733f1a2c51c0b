"""Benchmark: the drape gap diagnosis of one case at the experiment's scale.

The self-test (``bench_gap.py --test drape``) runs on a 300 mm, weightless, frictionless
setup. This is the case the issue's speed target is about: sample A (``[fabric] preset =
"A"``), the 450 mm square, the 200 mm punch and die at 100 mm stroke, and a ``[process]``
that states gravity 9.81 m/s^2 and tool friction 0.2, diagnosed at the default
resolution (10 mm, 8 nominal members, every drape effect, the adjoint screen) with
``--workers`` processes. The "measurement" is a drape on another mesh (9 mm) and another
imperfection seed (1000) with the tool friction at 0.3 (the stated 0.2 is wrong), scanned
by the self-test's scan synthesiser (noise, outliers, holes, uneven density,
misregistration).

Writes benchmarks/results/gap_drape_experiment_450mm.json: wall seconds of the
diagnosis (and of the measured drape), the solves and their seconds, the diagnosis and
its candidates. Resumable: the solves are cached under ``--work`` (the case's own
cache), so a rerun after an interruption redoes only the missing ones.

    python benchmarks/bench_gap_experiment.py --work DIR [--workers 2]
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)

GEN_ELEMENT_M = 0.009
MU_STATED, MU_TRUE, G = 0.2, 0.3, 9.81
MOLD = {"punch_radius": 0.1, "die_radius": 0.103, "die_fillet": 0.01, "stroke": 0.1}


def case_toml(name: str) -> str:
    lines = [f'name = "{name}"', 'test = "drape"', "", "[fabric]", 'preset = "A"', "",
             "[specimen]", "side = 0.45", "cut_angle_deg = 0.0", "", "[mold]",
             'type = "punch_die"'] + [f"{k} = {v!r}" for k, v in MOLD.items()]
    lines += ["", "[process]", f"gravity = {G!r}", f"tool_friction = {MU_STATED!r}", "",
              "[measurement]", 'scan = "scan.ply"', ""]
    return "\n".join(lines)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--work", required=True, help="scratch folder (resumable)")
    ap.add_argument("--workers", type=int, default=2)
    args = ap.parse_args(argv)
    import numpy as np

    from jaxtex.gap.drape import model_of_case
    from jaxtex.gap.drape_case import run_drape_gap
    from jaxtex.gap.selftest_drape import synth_scan
    from jaxtex.io.case import read_case
    from jaxtex.io.ply import write_ply

    work = Path(args.work)
    folder = work / "case"
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "case.toml").write_text(case_toml("experiment_A_450mm_mu0.3"))
    cache = str(work / "cache")
    t0 = time.perf_counter()
    if not (folder / "scan.ply").is_file():
        case = read_case(folder)
        gen = model_of_case(case, element_m=GEN_ELEMENT_M, cache_dir=cache)
        st = gen.solve(1000, "tool_friction", {"mu": MU_TRUE})
        if st is None:
            sys.exit("the measured drape (9 mm, mu 0.3) did not converge")
        write_ply(folder / "scan.ply", synth_scan(st, np.random.default_rng(1000)),
                  dtype="float32")
    t_meas = time.perf_counter() - t0
    t1 = time.perf_counter()
    rep, diag = run_drape_gap(folder, work / "report.json", plot=True, cache_dir=cache,
                              workers=args.workers, log=lambda m: print(m, flush=True))
    wall = time.perf_counter() - t1
    out = {"case": "sample A, 450 mm, punch 100 mm, stroke 100 mm, [process] gravity 9.81, "
                   "tool_friction 0.2 stated; measured: 9 mm mesh, seed 1000, mu 0.3",
           "element_m": rep["nominal_model"]["element_m"],
           "ensemble": rep["nominal_model"]["spread_ensemble"]["members"],
           "workers": args.workers, "cpu_count": os.cpu_count(),
           "diagnosis_wall_s": wall, "measured_drape_s": t_meas,
           "solves_this_run": rep["nominal_model"]["solves"],
           "solve_seconds_this_run": rep["nominal_model"]["solve_seconds"],
           "diagnosis": rep["diagnosis"], "candidates": rep["candidates"],
           "gap_nominal_m": rep["gap_nominal"], "spread_m": rep["spread"],
           "target_s": 900, "note": "solves cached on disk: a resumed run's wall time "
                                    "counts only what it solved"}
    res = Path(ROOT) / "benchmarks" / "results" / "gap_drape_experiment_450mm.json"
    res.write_text(json.dumps(out, indent=1))
    print(f"diagnosis {rep['diagnosis']} in {wall:.0f} s wall ({args.workers} workers, "
          f"{out['solves_this_run']} solves, {out['solve_seconds_this_run']:.0f} s of "
          f"solve), target 900 s -> {res}")


if __name__ == "__main__":
    main()
