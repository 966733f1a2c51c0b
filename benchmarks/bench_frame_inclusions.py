"""The inclusions study's shear-frame half (optimize/frame_inclusions.py) at one element
size, with two independent yardsticks for its numbers.

Runs (or resumes) ``jaxtex study inclusions-frame`` into ``benchmarks/runs/
frame_inclusions_<element>`` and writes ``benchmarks/results/studies/
inclusions-frame_<element>.json`` (+ ``.png``): the study, plus

* ``tension_field``: the uniform sheet's wrinkle wavelength against the tension-field
  estimate lambda = (8 L^2 D / T)^(1/4) of a sheared square panel (Wong and Pellegrino
  2006, Poisson's ratio 0), with D the bending stiffness across the pulled diagonal
  (d11 = d22 and d1212 = (d11 - d1122) / 2 give D(45 deg) = d11) and T between the
  shear stress tau = F / (2 cos theta) / L (theta = 45 deg - gamma / 2) and 2 tau (the
  tension of a fully developed tension field);
* ``stiffening``: the final force with inclusions over the uniform sheet's, against the
  Voigt and Reuss means of the element stiffness factor (area-weighted; the bounds of a
  linear composite, here a yardstick at 40 deg of a nonlinear law).

    python benchmarks/bench_frame_inclusions.py [--element 10mm] [--steps 16] [--seeds 3]
"""

from __future__ import annotations

import argparse
import json
import math
import os
import shutil
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)


def yardsticks(rep: dict) -> dict:
    import numpy as np

    from jaxtex.sheet.material import from_entries
    from jaxtex.sheet.material import mosaic as apply_mosaic
    from jaxtex.sheet.mesh import square_mesh
    from optimize.frame_inclusions import frame_inputs

    o = rep["options"]
    L, g = o["frame_side_m"], math.radians(o["gamma_max_deg"])
    _, props = frame_inputs(o["sample"])
    cells = {c["inclusions"]: c for c in rep["cells"]}
    done = [m for m in cells[0]["members"] if m["status"] == "completed"]
    force = float(np.mean([m["force_N"][-1] for m in done]))
    tau = force / (2.0 * math.cos(0.25 * math.pi - 0.5 * g)) / L

    def estimate(T):
        return (8.0 * L**2 * props.d11 / T) ** 0.25

    out = {"tension_field": {
        "D_N_m": props.d11, "shear_stress_N_per_m": tau,
        "estimate_m": {"T_tau": estimate(tau), "T_2tau": estimate(2.0 * tau)},
        "measured_m": cells[0]["statistics"]["wavelength_m"],
        "element_m": o["element_m"]}, "stiffening": []}
    mesh = square_mesh(L, o["element_m"])
    a = np.asarray(mesh.area)
    for n, c in cells.items():
        if n == 0:
            continue
        mat = apply_mosaic(from_entries(mesh, 1.0, 1.0, 1.0, 0.0, 1.0, 1.0, 1.0), mesh, n,
                           o["tile_fraction"], o["stiff_factor"], o["soft_factor"])
        f = np.asarray(mat.shear_scale)
        fn = [m["force_N"][-1] for m in c["members"] if m["status"] == "completed"]
        out["stiffening"].append({
            "inclusions": n, "force_ratio": float(np.mean(fn)) / force,
            "voigt": float(np.sum(a * f) / a.sum()), "reuss": float(a.sum() / np.sum(a / f))})
    return out


def main(argv=None) -> int:
    from jaxtex.cli import main as cli
    from jaxtex.units import parse_length

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--element", default="10mm")
    ap.add_argument("--steps", type=int, default=16)
    ap.add_argument("--seeds", type=int, default=3)
    args = ap.parse_args(argv)
    tag = f"{parse_length(args.element) * 1e3:g}mm"
    run = os.path.join(ROOT, "benchmarks", "runs", f"frame_inclusions_{tag}")
    rc = cli(["study", "inclusions-frame", "--out", run, "--seeds", str(args.seeds),
              "--element", args.element, "--steps", str(args.steps), "--quiet"])
    rep = json.load(open(os.path.join(run, "study.json")))
    rep.update(yardsticks(rep))
    res = os.path.join(ROOT, "benchmarks", "results", "studies")
    with open(os.path.join(res, f"inclusions-frame_{tag}.json"), "w") as fh:
        json.dump(rep, fh, indent=1)
    shutil.copy(os.path.join(run, "study.png"), os.path.join(res, f"inclusions-frame_{tag}.png"))
    tf = rep["tension_field"]
    print(f"uniform sheet: wavelength {tf['measured_m']['mean'] * 1e3:.1f} mm, tension-field "
          f"estimate {tf['estimate_m']['T_2tau'] * 1e3:.1f}-{tf['estimate_m']['T_tau'] * 1e3:.1f}"
          " mm")
    for s in rep["stiffening"]:
        print(f"{s['inclusions']} x {s['inclusions']}: force x {s['force_ratio']:.2f} "
              f"(Reuss {s['reuss']:.2f}, Voigt {s['voigt']:.2f})")
    return rc


if __name__ == "__main__":
    raise SystemExit(main())
