"""The gap diagnosis on a real measurement: the Cao et al. 2008 picture-frame labs.

``jaxtex/data/cao2008_picture_frame_plain_by_lab.csv`` holds the plain Twintex curves of
five laboratories plus the 5th/95th percentiles of a sixth, merged group (normalised
shear force F_norm in N/mm against frame shear angle, every 5 deg). One fabric, one
nominal test: the differences are the labs' frames, clamps and procedures, exactly what
the gap diagnosis is for. Each curve is diagnosed through the Python API
(:func:`jaxtex.gap.diagnose_shear`, no case folder) against one model: the plain weave's
unit-cell shear law with crossover friction and jam modulus calibrated on the labs'
MEDIAN curve (:func:`optimize.validate_cao2008` does the same calibration), a 1 m frame
holding a 1 m square (F_norm does not depend on the sizes), the unit cell's membrane A.
The noise of each curve is estimated from the curve itself (neighbour residuals of 8-10
points 5 deg apart: includes the curve's own curvature, so it is an upper bound).

No answer is known; the report says how sure each diagnosis is (evidence, identifiable,
the one-sigma uncertainty, ties).
"""

from __future__ import annotations

import json
import time
from importlib import resources
from pathlib import Path

import numpy as np

N_PER_MM = 1e3


def read_labs() -> dict:
    """{lab: (gamma_deg (k,), F_norm N/m (k,), NaN where the lab's curve stops)}."""
    text = resources.files("jaxtex.data").joinpath(
        "cao2008_picture_frame_plain_by_lab.csv").read_text()
    rows = [ln for ln in text.splitlines() if ln.strip() and not ln.startswith("#")]
    head = rows[0].split(",")
    vals = [[float(c) if c.strip() else np.nan for c in r.split(",")] for r in rows[1:]]
    a = np.array(vals)
    return {name: (a[:, 0], a[:, j] * N_PER_MM) for j, name in enumerate(head) if j > 0}


def calibrated_scene():
    """(ShearFrameScene of the median-calibrated plain Twintex, calibration dict)."""
    import equinox as eqx
    import jax.numpy as jnp

    from jaxtex.io.curve import read_cao2008_band
    from jaxtex.scenes import shear_frame_scene
    from jaxtex.unitcell import homogenize, homogenized_dict
    from jaxtex.unitcell import shear as sl
    from optimize.calibrate_friction import calibrate, target_from_normalised
    from optimize.validate_cao2008 import cao2008_fabric

    band = read_cao2008_band()
    plain = cao2008_fabric("twintex_plain")
    target = target_from_normalised(band.gamma_deg, band.median_N_per_m, window_deg=(2, 40))
    cal = calibrate(plain, target, params=("friction", "jam_modulus"))
    fab = eqx.tree_at(lambda f: f.friction, plain, cal.params["friction"])
    law = sl.shear_law(fab, jam_modulus=cal.params["jam_modulus"])
    h = homogenized_dict(homogenize(fab))
    A = jnp.array([[h["a1111_N_per_m"], h["a1122_N_per_m"], 0.0],
                   [h["a1122_N_per_m"], h["a2222_N_per_m"], 0.0], [0.0, 0.0, float(law.a1212)]])
    return shear_frame_scene(law, A, frame_side_m=1.0, fabric_side_m=1.0), {
        "friction": float(cal.params["friction"]),
        "jam_modulus_Pa": float(cal.params["jam_modulus"]),
        "a1212_N_per_m": float(law.a1212), "rms_N_per_m": float(cal.rms)}


def diagnose_labs(out: str | Path | None = None) -> dict:
    """Diagnose every lab's curve; write ``out`` (JSON) and a figure per lab beside it."""
    from jaxtex.gap import diagnose_shear, shear_data_from_angles

    t0 = time.perf_counter()
    scene, cal = calibrated_scene()
    labs = {}
    for lab, (g, f) in read_labs().items():
        data = shear_data_from_angles(g, f, unit="N/m", name=lab)
        diag = diagnose_shear(scene, data)
        rep = diag.report()
        rep["noise_N_per_m"] = data.noise
        labs[lab] = rep
        if out is not None:
            from jaxtex.plot.gap import plot_shear_gap

            plot_shear_gap(diag, Path(out).with_name(f"gap_cao2008_{lab}.png"))
    res = {"model": {"fabric": "Twintex plain (cao2008_fabrics.toml)",
                     "calibrated_on": "median of the labs, 2-40 deg", **cal},
           "labs": labs, "seconds": time.perf_counter() - t0}
    if out is not None:
        from jaxtex.gap.case import json_safe

        Path(out).parent.mkdir(parents=True, exist_ok=True)
        Path(out).write_text(json.dumps(json_safe(res), indent=1))
    return res


if __name__ == "__main__":  # pragma: no cover
    r = diagnose_labs(Path(__file__).resolve().parents[1] / "benchmarks" / "results"
                      / "gap_cao2008_labs.json")
    for lab, rep in r["labs"].items():
        best = rep["candidates"][0]
        print(f"{lab:16s} gap {rep['gap_nominal']:7.2f} N/m spread {rep['spread']:6.2f}  "
              f"-> {rep['diagnosis']:12s} (best {best['effect']} {best['params']} shrink "
              f"{best['shrink']:.2f} evidence {best['evidence']:.1f})")
