"""Validation against the Cao et al. 2008 inter-laboratory benchmark (Composites A 39).

From scratch: build the three commingled glass/PP Twintex fabrics of
``jaxtex/data/cao2008_fabrics.toml`` as unit cells, calibrate the crossover friction and
the lateral compaction modulus on the MEDIAN picture-frame curve of the plain weave
(normalised shear force vs shear angle, window 2..40 deg), check that the calibrated
model lies inside the labs' low..high band from 10 to 40 deg, then with those two
parameters only predict: the plain weave's bias-extension normalised curve (in-plane
sheet simulation + Eq. 18) and the picture-frame curves of the balanced and unbalanced
twills (fast path, their own unit cells).

Fabric assumptions (stated because the table does not give them):
* glass/PP mass split unknown: 60 wt% E-glass assumed (the usual Twintex grade); only the
  glass carries axial load: EA = E_glass * (0.6 * titer) / rho_glass with E = 75 GPa,
  rho = 2.6 g/cm^3 (the toml's values);
* yarn width: the table's width; yarn thickness: half the fabric thickness (two yarn
  layers at a crossing);
* the other unit-cell constants (modulus, bending and normal-stiffness factors) are the
  ones calibrated on sample A (glass rovings), not refitted.
"""

from __future__ import annotations

import json
import math
import sys
import time
from importlib import resources
from pathlib import Path

import numpy as np

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

GLASS_MASS_FRACTION = 0.60
E_GLASS_GPA = 75.0
RHO_GLASS_G_CM3 = 2.6
GAMMA_OUT_DEG = np.arange(5.0, 50.0 + 1e-9, 5.0)
BAND_CHECK_DEG = (10.0, 40.0)
BE_WIDTH_M, BE_HEIGHT_M = 0.1, 0.2
CSV_HEADER = "gamma_deg,pf_plain,be_plain,pf_twill_balanced,pf_twill_unbalanced"


def cao2008_records() -> dict:
    text = resources.files("jaxtex.data").joinpath("cao2008_fabrics.toml").read_text()
    return tomllib.loads(text)["samples"]


def cao2008_fabric(key: str):
    """FabricSpec of ``twintex_plain``, ``twintex_twill_balanced`` or
    ``twintex_twill_unbalanced`` (assumptions in the module docstring)."""
    from jaxtex.errors import JaxtexError
    from jaxtex.fabric.spec import FabricSpec, YarnSpec

    recs = cao2008_records()
    if key not in recs:
        raise JaxtexError(f"Cao 2008 fabric {key!r} unknown; expected one of {', '.join(recs)}")
    r = recs[key]
    th = 0.5 * float(r["thickness_mm"])

    def yarn(side):
        return YarnSpec.from_textile(
            titer_tex=float(r[f"titer_{side}"]), density_per_cm=float(r[f"density_{side}"]),
            tensile_modulus_GPa=E_GLASS_GPA * GLASS_MASS_FRACTION,
            fibre_density_g_per_cm3=RHO_GLASS_G_CM3, width_mm=float(r[f"yarn_width_{side}_mm"]),
            thickness_mm=th)

    return FabricSpec(weave=r["weave"], warp=yarn("warp"), weft=yarn("weft"))


def run(out_dir: str | Path, *, window_deg=(2.0, 40.0), plot=True, verbose=False) -> dict:
    """The whole validation; writes ``out_dir/cao2008.csv``, ``.json`` and ``.png``."""
    from jaxtex.io.curve import read_cao2008_band
    from jaxtex.scenes.bias_extension import bias_extension
    from jaxtex.unitcell import homogenize, homogenized_dict
    from jaxtex.unitcell import shear as sl
    from optimize.calibrate_friction import calibrate, target_from_normalised

    t0 = time.perf_counter()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    band = read_cao2008_band()
    plain = cao2008_fabric("twintex_plain")
    target = target_from_normalised(band.gamma_deg, band.median_N_per_m, window_deg=window_deg)
    cal = calibrate(plain, target, params=("friction", "jam_modulus"))
    mu = cal.params["friction"]
    ej = cal.params["jam_modulus"]
    if verbose:
        print(f"calibrated: friction {mu:.5g}, jam_modulus {ej:.4g} Pa, "
              f"rms {cal.rms:.3g} N/m, {cal.seconds:.1f} s")
    g = np.radians(GAMMA_OUT_DEG)
    import equinox as eqx

    def law_of(fab):
        fab = eqx.tree_at(lambda f: f.friction, fab, mu)
        return fab, sl.shear_law(fab, jam_modulus=ej)

    plain_c, law_plain = law_of(plain)
    pf_plain = np.asarray(sl.normalised_force(law_plain, g))
    # band check on the benchmark's own angles 10..40 deg
    bg = band.gamma_deg
    m = (bg >= BAND_CHECK_DEG[0]) & (bg <= BAND_CHECK_DEG[1])
    model_b = np.asarray(sl.normalised_force(law_plain, np.radians(bg[m])))
    inside = (model_b >= band.low_N_per_m[m]) & (model_b <= band.high_N_per_m[m])
    # bias extension of the plain weave: in-plane sheet with the unit cell's yarn stiffness
    h = homogenized_dict(homogenize(plain_c))
    be = bias_extension(law_plain, a1111=h["a1111_N_per_m"], a2222=h["a2222_N_per_m"],
                        a1122=h["a1122_N_per_m"], width=BE_WIDTH_M, height=BE_HEIGHT_M,
                        gamma_max_deg=52.0, n_steps=26)
    be_plain = np.interp(g, be.gamma_rad, be.normalised_N_per_m)
    preds = {}
    laws = {"plain": law_plain}
    for key, name in (("twintex_twill_balanced", "pf_twill_balanced"),
                      ("twintex_twill_unbalanced", "pf_twill_unbalanced")):
        _, law = law_of(cao2008_fabric(key))
        laws[key] = law
        preds[name] = np.asarray(sl.normalised_force(law, g))
    # onset of wrinkling of the flat clamped plain specimen (linear buckling of the sheet
    # with the unit cell's D and the calibrated law; no Newton solve): the 400 mm frame of
    # the issue and a 200 mm frame (Cao's labs used 145-250 mm)
    from jaxtex.scenes import shear_frame as sf

    props = sf.SheetProperties(h["a1111_N_per_m"], h["a2222_N_per_m"], h["a1122_N_per_m"],
                               h["d11_N_m"], h["d22_N_m"], 0.743)
    onset = {}
    for side in (0.4, 0.2):
        g_on = sf.onset_angle(law_plain, props, frame_side=side, gamma_max_deg=60.0, n=25)
        onset[f"{side:g}"] = None if g_on is None else {
            "gamma_deg": math.degrees(g_on), "travel_m": float(sf.travel_of_angle(g_on, side))}
    table = {"gamma_deg": GAMMA_OUT_DEG, "pf_plain": pf_plain / 1e3, "be_plain": be_plain / 1e3,
             "pf_twill_balanced": preds["pf_twill_balanced"] / 1e3,
             "pf_twill_unbalanced": preds["pf_twill_unbalanced"] / 1e3}
    with (out / "cao2008.csv").open("w") as fh:
        fh.write(CSV_HEADER + "\n")
        for i in range(len(GAMMA_OUT_DEG)):
            fh.write(",".join(f"{table[k][i]:.6g}" for k in CSV_HEADER.split(",")) + "\n")
    summary = {
        "calibration": cal.to_json(),
        "assumptions": {"glass_mass_fraction": GLASS_MASS_FRACTION, "E_glass_GPa": E_GLASS_GPA,
                        "yarn_thickness": "half the fabric thickness",
                        "bias_extension_specimen_m": [BE_WIDTH_M, BE_HEIGHT_M]},
        "a1212_N_per_m": {k: float(v.a1212) for k, v in laws.items()},
        "locking_angle_deg": {k: math.degrees(float(sl.locking_angle(v)))
                              for k, v in laws.items()},
        "band_check": {"gamma_deg": bg[m].tolist(), "model_N_per_mm": (model_b / 1e3).tolist(),
                       "low_N_per_mm": (band.low_N_per_m[m] / 1e3).tolist(),
                       "high_N_per_mm": (band.high_N_per_m[m] / 1e3).tolist(),
                       "inside": inside.tolist(), "all_inside": bool(inside.all())},
        "wrinkle_onset_plain_by_frame_side_m": onset,
        "bending_plain_N_m": [h["d11_N_m"], h["d22_N_m"]],
        "units": "normalised shear force N/mm (csv, band_check); N/m elsewhere",
        "not_modelled": ["compaction", "intra_ply_slip", "wrinkling (fast path)"],
        "seconds": time.perf_counter() - t0,
    }
    (out / "cao2008.json").write_text(json.dumps(summary, indent=2))
    if plot:
        from jaxtex.plot.curves import plot_cao2008

        plot_cao2008(table, band, out / "cao2008.png")
    summary["table"] = {k: np.asarray(v).tolist() for k, v in table.items()}
    return summary


if __name__ == "__main__":  # python -m optimize.validate_cao2008 OUT_DIR
    import jaxtex  # noqa: F401

    s = run(sys.argv[1] if len(sys.argv) > 1 else "cao2008_out", verbose=True)
    print(json.dumps({k: s[k] for k in ("calibration", "band_check", "seconds")}, indent=1))
