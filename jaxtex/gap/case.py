"""A measurement case folder to a gap report (``jaxtex gap CASE --out report.json``).

Shear-frame cases: the case is read and validated (:func:`jaxtex.io.case.read_case`, the
curve by :func:`jaxtex.io.curve.read_case_curve`: a malformed file is one line and
nothing is written), its nominal model built (:func:`nominal_frame_scene`), the curve
put on the angle grid (:func:`jaxtex.gap.measure.shear_data_from_curve`) and diagnosed
(:func:`jaxtex.gap.shear.diagnose_shear`). Holdout cases get the diagnosed effect with
the parameters fitted on the main case, unchanged. The report and the files it names
are written only at the end, so a failure leaves nothing half-written.

**Nominal model of a shear-frame case**: the frame and specimen sides of ``[frame]``; the
membrane A of ``[fabric]`` (a1111, a2222, a1122; a1212 enters through the law); the
shear law: with ``[fabric] preset`` the unit-cell law of that sample (crossover friction,
locking from the yarn geometry, :func:`jaxtex.unitcell.shear.shear_law`) at the case's
a1212, otherwise the law without jamming at the case's a1212 (no locking: the case
states none); the yarns at ``[specimen] cut_angle_deg`` to the bars (0: aligned).
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import jax.numpy as jnp
import numpy as np

from jaxtex.errors import JaxtexError


def nominal_frame_scene(case):
    """The nominal :class:`~jaxtex.scenes.frame_scene.ShearFrameScene` of a shear-frame
    case (module docstring)."""
    return frame_scene_of(case.fabric, case.frame, case.cut_angle_deg)


def frame_scene_of(fabric, frame, cut_angle_deg: float = 0.0):
    """The nominal frame scene of [fabric] entries (:class:`~jaxtex.io.case.FabricEntries`)
    and a [frame] (:class:`~jaxtex.io.case.FrameSpec`), yarns at ``cut_angle_deg``."""
    import equinox as eqx

    from jaxtex.scenes import shear_frame_scene
    from jaxtex.unitcell import shear as sl

    f = fabric
    if f.preset:
        from jaxtex.fabric import preset

        law = sl.shear_law(preset(f.preset), a1212=f.a1212)
    else:
        law = sl.make_law(f.a1212)
    A = jnp.array([[f.a1111, f.a1122, 0.0], [f.a1122, f.a2222, 0.0], [0.0, 0.0, f.a1212]])
    scene = shear_frame_scene(law, A, frame_side_m=frame.side,
                              fabric_side_m=frame.fabric_side)
    return eqx.tree_at(lambda s: s.misalignment_rad, scene,
                       jnp.asarray(math.radians(cut_angle_deg)))


def load_shear_case(path):
    """(case, nominal scene, ShearData) of a shear-frame case folder or case.toml."""
    from jaxtex.gap.measure import shear_data_from_curve
    from jaxtex.io.case import read_case
    from jaxtex.io.curve import read_case_curve

    case = read_case(path)
    if case.test != "shear_frame":
        raise JaxtexError(f"{case.path}: test = {case.test!r}, expected a shear_frame case "
                          "(the main case and every holdout are of one test)")
    curve = read_case_curve(case)
    data = shear_data_from_curve(curve, case.frame.side, case.frame.fabric_side, case.name)
    return case, nominal_frame_scene(case), data


def holdout_entry(diag, other) -> dict:
    """Gap on another case (``other``: (case, scene, data) of :func:`load_shear_case`)
    before and after the effect fitted on the main case, its parameters unchanged."""
    from jaxtex.gap.shear import apply_fit, predict, rms_gap

    case, scene, data = other
    before = rms_gap(data, np.asarray(predict(scene, data)))
    best = diag.best()
    if best is None:
        after = before
    else:
        fmax = float(np.max(np.abs(diag.data.value[diag.data.mask])))
        after = rms_gap(data, np.asarray(predict(apply_fit(scene, best.effect, best.z, fmax),
                                                 data)))
    return {"case": case.name, "gap_nominal": before, "gap_with_effect": after}


def simulated_csv(path: Path, scene, data, curve_on_grid) -> None:
    """A simulated curve as a shear.csv (crosshead travel m, force N) at the grid angles
    the measurement covers."""
    from jaxtex.io.curve import write_shear_csv
    from jaxtex.scenes.shear_frame import travel_of_angle

    m = np.asarray(data.mask)
    d = np.asarray(travel_of_angle(jnp.asarray(data.gamma_rad[m]), data.frame_side_m))
    write_shear_csv(path, d, np.asarray(curve_on_grid)[m])


def json_safe(obj):
    """JSON-safe copy: non-finite floats become None (JSON has no inf or NaN)."""
    if isinstance(obj, dict):
        return {k: json_safe(v) for k, v in obj.items()}
    if isinstance(obj, list):
        return [json_safe(v) for v in obj]
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj


def run_gap(case_path, out, *, holdout=(), plot: bool = True, log=None,
            workers: int = 1) -> dict:
    """Diagnose one case and write ``out`` (report.json), ``nominal.csv``, ``best.csv``
    and ``report.png`` beside it (drape cases: :func:`jaxtex.gap.drape_case.
    run_drape_gap`, PLY files). Returns the report dict."""
    from jaxtex.gap.shear import IMPERFECTION_DEG, diagnose_shear
    from jaxtex.io.case import read_case

    if read_case(case_path).test == "drape":
        from jaxtex.gap.drape_case import run_drape_gap

        return run_drape_gap(case_path, out, holdout=holdout, plot=plot, log=log,
                             workers=workers)[0]
    say = log or (lambda s: None)
    out = Path(out)
    case, scene, data = load_shear_case(case_path)
    others = [load_shear_case(h) for h in holdout]  # every input validated before work
    say(f"gap: {case.name}: {int(data.mask.sum())} bins, noise {data.noise:.3g} N")
    diag = diagnose_shear(scene, data)
    rep = diag.report()
    best = diag.best()
    rep["simulated"] = {"nominal": "nominal.csv", "best": "best.csv" if best else None}
    rep["holdout"] = [holdout_entry(diag, o) for o in others]
    rep["nominal_model"] = {"frame_side_m": case.frame.side,
                            "fabric_side_m": case.frame.fabric_side,
                            "shear_law": (f"unit cell of preset {case.fabric.preset}"
                                          if case.fabric.preset else
                                          "a1212 without jamming"),
                            "spread_ensemble": {"members": int(diag.spread_curves.shape[0]),
                                                "yarn_angle_sd_deg": IMPERFECTION_DEG},
                            "noise_N": data.noise}
    rep = json_safe(rep)
    out.parent.mkdir(parents=True, exist_ok=True)
    simulated_csv(out.parent / "nominal.csv", scene, data, diag.nominal)
    if best is not None:
        simulated_csv(out.parent / "best.csv", scene, data, best.curve)
    if plot:
        from jaxtex.plot.gap import plot_shear_gap

        plot_shear_gap(diag, out.with_suffix(".png"))
    out.write_text(json.dumps(rep, indent=1))
    say(f"gap: diagnosis {rep['diagnosis']}; report {out}")
    return rep
