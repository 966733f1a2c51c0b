"""How coherent are single-specimen design gradients, at two quasi-static inertias?

The robust objective of ``jaxtex optimize`` (optimize/robust.py) on its default problem
(sample A, 250 mm, 50 mm stroke, 10 mm elements, seed physics, cut angle 15 deg;
variables spacing, radius, friction, cut angle; E specimens with imperfection seeds,
1 deg yarn-angle and 2 mm placement errors) at the start design: per-member gradients by
the adjoint, their cosine with the ensemble gradient and with the mean of the others,
the noise-to-signal ratio and the ensemble size N_0.9 for a cosine of 0.9
(optimize.robust.gradient_statistics). Once with the drape's default quasi-static
inertia (0.01 d_max/h^2 per node) and once with the gradcheck's (1.0, which spreads the
snap-through of folds over steps: ``jaxtex.gradcheck``).

    python benchmarks/bench_gradient_coherence.py [--ensemble 6] [--inertia 0.01,1.0]

Prints a table; writes benchmarks/results/gradient_coherence.json.
"""

from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path

import numpy as np

import jaxtex  # noqa: F401  (x64)
from jaxtex.fabric import preset
from jaxtex.gradcheck import explicit_yarn_axes
from jaxtex.mold import punch_die
from jaxtex.scenes.process import Process
from optimize.design import start_design, to_unit
from optimize.robust import RobustObjective, draw_members, gradient_statistics

NAMES = ["spacing", "radius", "friction", "cut_angle"]


def coherence(qs_inertia: float, ensemble: int) -> dict:
    fabric = explicit_yarn_axes(preset("A"))
    process = Process(cut_angle_deg=15.0, stroke_m=0.05)
    mold = punch_die(stroke=0.05)
    u0 = np.asarray(to_unit(NAMES, start_design(NAMES, fabric, process,
                                                {"cut_angle": 15.0})))
    kw = dict(side_m=0.25, element_m=0.01, physics="seed", n_steps=5,
              qs_inertia=qs_inertia)
    obj = RobustObjective(fabric, process, mold, NAMES, draw_members(ensemble), kw, u0)
    t0 = time.perf_counter()
    values, grads = obj.member_values_and_grads(u0)
    stats = gradient_statistics(np.asarray(grads))
    return {"qs_inertia": qs_inertia, "ensemble": ensemble,
            "member_metric_mm": [1e3 * float(v) for v in values],
            "member_gradients_mm": (1e3 * np.asarray(grads)).tolist(),
            "statistics": stats, "seconds": time.perf_counter() - t0}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--ensemble", type=int, default=6)
    ap.add_argument("--inertia", default="0.01,1.0")
    ap.add_argument("--out", default=str(Path(__file__).parent / "results"
                                         / "gradient_coherence.json"))
    args = ap.parse_args()
    rows = [coherence(float(q), args.ensemble) for q in args.inertia.split(",")]
    print(f"{'inertia':>8s} {'E':>3s} {'metric mm':>12s} {'cos(g_e, g)':>22s} "
          f"{'cos(g_e, others)':>22s} {'N_0.9':>8s} {'s':>6s}")
    for r in rows:
        st = r["statistics"]
        m = np.asarray(r["member_metric_mm"])
        ce, co = st["cosine_single"], st["cosine_loo"]
        fmt = (lambda c: "-" if not c else f"{min(c):+.2f}..{max(c):+.2f}")
        n09 = (st["ensemble_for_cosine"] or {}).get("n")
        print(f"{r['qs_inertia']:8g} {r['ensemble']:3d} {m.mean():6.3f}+-{m.std(ddof=1):.3f} "
              f"{fmt(ce):>22s} {fmt(co):>22s} "
              f"{'-' if n09 is None else str(n09):>8s} {r['seconds']:6.0f}")
    out = {"benchmark": "gradient_coherence", "machine": f"{os.cpu_count()} CPU cores",
           "loadavg": os.getloadavg(), "problem": "jaxtex optimize defaults (module doc)",
           "variables": NAMES, "runs": rows}
    Path(args.out).write_text(json.dumps(out, indent=1))
    print(f"-> {args.out}")


if __name__ == "__main__":
    main()
