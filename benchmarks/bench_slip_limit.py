"""The cost of holding the tool friction's lag to a slip limit (issue 10: "no node slides
frictionless through a load step"), on the full drape of sample A (experiment preset,
10 mm, 450 mm, 100 mm stroke).

Two runs of ``jaxtex drape --sample A --element 10mm``: the default (any slip accepted)
and ``--max-frictionless-slip LIMIT`` (a press step whose new tool contacts slide farther
than LIMIT without friction is cut back, down to 1/32 of a load increment). Runs that
exist under ``benchmarks/runs/slip_limit_*`` are read, not rerun. Prints a table and
writes ``benchmarks/results/friction_slip_limit.json``.

    python benchmarks/bench_slip_limit.py [--limit 2mm]
"""

from __future__ import annotations

import argparse
import json
import os
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)
KEYS = ("status", "solve_seconds", "newton_iterations", "steps", "fold_count",
        "max_fold_amplitude_m", "rotation_about_axis_deg", "self_intersecting_triangle_pairs",
        "max_frictionless_slip_m", "max_friction_normal_force_change")


def main(argv=None) -> int:
    from jaxtex.cli import main as cli
    from jaxtex.cli._common import print_table

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--limit", default="2mm")
    args = ap.parse_args(argv)
    runs = {"none": [], args.limit: ["--max-frictionless-slip", args.limit]}
    out = {"what": __doc__.splitlines()[0], "machine": "2-core CPU, shared with 1-2 other "
           "heavy jobs during both runs (loaded)", "runs": {}}
    for tag, extra in runs.items():
        folder = os.path.join(ROOT, "benchmarks", "runs", f"slip_limit_{tag}")
        if not os.path.exists(os.path.join(folder, "summary.json")):
            cli(["drape", "--sample", "A", "--element", "10mm", "--out", folder, "--quiet",
                 "--no-vtu", *extra])
        s = json.load(open(os.path.join(folder, "summary.json")))
        out["runs"][tag] = {k: s.get(k) for k in KEYS}
    base, lim = out["runs"]["none"], out["runs"][args.limit]
    out["solve_ratio"] = lim["solve_seconds"] / base["solve_seconds"]
    out["iteration_ratio"] = lim["newton_iterations"] / base["newton_iterations"]
    with open(os.path.join(ROOT, "benchmarks", "results", "friction_slip_limit.json"),
              "w") as fh:
        json.dump(out, fh, indent=1)
    print_table(["limit", *KEYS], [[t, *(r[k] for k in KEYS)] for t, r in out["runs"].items()])
    print(f"solve x {out['solve_ratio']:.1f}, Newton iterations x {out['iteration_ratio']:.1f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
