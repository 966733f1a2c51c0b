"""A drape measurement case folder to a gap report (``jaxtex gap CASE`` on a drape case).

The case is read and validated (:func:`jaxtex.io.case.read_case`), its scan read
(:func:`jaxtex.io.ply.read_ply`: an empty or corrupt PLY is one line naming the file;
fewer than :data:`MIN_POINTS` points too), every ``--holdout`` case likewise, all before
any simulation; then the nominal model (:func:`jaxtex.gap.drape.model_of_case`) and the
diagnosis (:func:`jaxtex.gap.drape.diagnose_drape`). A holdout case gets the diagnosed
effect with the parameters fitted on the main case, unchanged: its gap before and after
is the rms length-feature difference between its scan and its own nominal drape (seed 0)
and the same drape with the effect. The report, ``nominal.ply``, ``best.ply`` (final
simulated node positions, m, mould frame) and ``report.png`` are written only at the end.
"""

from __future__ import annotations

import json
from pathlib import Path

from jaxtex.errors import JaxtexError

MIN_POINTS = 1000


def load_drape_case(path):
    """(case, scan points (m, 3) m) of a drape case folder or case.toml."""
    from jaxtex.io.case import read_case
    from jaxtex.io.ply import read_ply

    case = read_case(path)
    if case.test != "drape":
        raise JaxtexError(f"{case.path}: test = {case.test!r}, expected a drape case")
    try:
        pts = read_ply(case.scan)
    except FileNotFoundError:
        raise JaxtexError(f"{case.path}: [measurement] scan: file {case.scan} does not "
                          "exist") from None
    except OSError as exc:
        raise JaxtexError(f"{case.scan}: cannot read the scan ({exc.strerror or exc})") from None
    if len(pts) < MIN_POINTS:
        raise JaxtexError(f"{case.scan}: the scan has {len(pts)} points, expected at least "
                          f"{MIN_POINTS} (a laser scan of the formed specimen)")
    return case, pts


def holdout_entry(diag, model_main, other, *, cache_dir=None, element_m=None,
                  ensemble_size=None, workers: int = 1) -> dict:
    """Gap on another drape case before and after the diagnosed effect, unchanged: the
    other case's scan against the median features of its own nominal ensemble, and
    against those plus the effect's median shift over the three members nearest to that
    scan (the diagnosis' effect shift), both as the diagnosis' gap
    (:func:`jaxtex.gap.drape.whitened_gap` under that case's own spread)."""
    from jaxtex.gap.drape import (
        ELEMENT_M,
        ENSEMBLE_SIZE,
        SHIFT_MEMBERS,
        SYMMETRIC,
        compare_nominal,
        features_with,
        member_shift,
        model_of_case,
        nearest_members,
        rotated_state,
        whitened_gap,
    )

    case, pts = other
    model = model_of_case(case, element_m=element_m or ELEMENT_M, cache_dir=cache_dir,
                          workers=workers)
    cmp = compare_nominal(model, pts, ensemble_size=ensemble_size or ENSEMBLE_SIZE)
    sp, v = cmp.spread, cmp.spread.valid
    length = cmp.layout.length_mask[v]
    Fv = cmp.members[:, v]
    centre = member_shift(list(Fv))  # the members' median, 0 where none has a feature
    r = cmp.y[v] - centre
    best = diag.best()
    r1 = r
    if best is not None:
        feats = features_with(cmp.grid, model.mold)

        per = []
        for i in nearest_members(sp.L, cmp.y[v], Fv, (), SHIFT_MEMBERS):
            st = model.solve(sp.seeds[i])
            if st is None:
                continue
            st1 = (rotated_state(st, best.params["angle_deg"]) if best.effect in SYMMETRIC
                   else model.solve(sp.seeds[i], best.effect, best.params))
            per.append(None if st1 is None else feats(st1)[v] - Fv[i])
        shift = member_shift(per)
        if shift is None:
            raise JaxtexError(f"{case.name}: the drape with {best.effect} did not converge")
        r1 = r - shift
    return {"case": case.name, "gap_nominal": whitened_gap(r, sp.L, length),
            "gap_with_effect": whitened_gap(r1, sp.L, length)}


def run_drape_gap(case_path, out, *, holdout=(), plot: bool = True, log=None,
                  cache_dir=None, ensemble_size=None, iterations: int = 2,
                  element_m=None, effects=None, workers: int = 1) -> tuple[dict, object]:
    """Diagnose one drape case and write ``out`` (report.json), nominal.ply, best.ply and
    report.png beside it. ``effects``: the effect names to try (default every drape
    effect of the spec). Returns (report dict, diagnosis)."""
    import time

    from jaxtex.gap.case import json_safe
    from jaxtex.gap.drape import EFFECTS, ELEMENT_M, ENSEMBLE_SIZE, diagnose_drape, model_of_case
    from jaxtex.io.ply import write_ply

    say = log or (lambda s: None)
    out = Path(out)
    t0 = time.perf_counter()
    case, pts = load_drape_case(case_path)
    others = [load_drape_case(h) for h in holdout]  # every input validated before work
    model = model_of_case(case, element_m=element_m or ELEMENT_M, cache_dir=cache_dir,
                          workers=workers)
    say(f"gap: {case.name}: drape scan of {len(pts)} points")
    K = ensemble_size or ENSEMBLE_SIZE
    diag, meas = diagnose_drape(model, pts, name=case.name, ensemble_size=K,
                                iterations=iterations, log=say,
                                effects=EFFECTS if effects is None else tuple(effects))
    rep = diag.report()
    best = diag.best()
    rep["simulated"] = {"nominal": "nominal.ply",
                        "best": "best.ply" if best is not None and best.state is not None
                        else None}
    rep["holdout"] = [holdout_entry(diag, model, o, cache_dir=cache_dir,
                                    element_m=element_m, ensemble_size=K, workers=workers)
                       for o in others]
    rep["measurement"] = meas.summary()
    rep["nominal_model"] = {"physics": model.physics, "element_m": model.element_m,
                            "imperfection_m": model.imperfection_m,
                            "process": {"gravity": model.gravity,
                                        "tool_friction": model.tool_friction},
                            "spread_ensemble": {"members": K,
                                                "calibration": diag.spread.calibration},
                            "features": diag.n_features,
                            "chi2_nominal": diag.chi2_nominal,
                            "solves": model.solves,
                            "solve_seconds": model.solve_seconds,
                            "sensitivities": "finite differences across solves (trial "
                                             "value, then Broyden secant updates)"}
    rep["seconds"] = time.perf_counter() - t0
    rep = json_safe(rep)
    out.parent.mkdir(parents=True, exist_ok=True)
    write_ply(out.parent / "nominal.ply", diag.nominal_state[0])
    if rep["simulated"]["best"]:
        write_ply(out.parent / "best.ply", best.state[0])
    if plot:
        from jaxtex.plot.gap import plot_drape_gap

        plot_drape_gap(diag, meas, out.with_suffix(".png"))
    out.write_text(json.dumps(rep, indent=1))
    say(f"gap: diagnosis {rep['diagnosis']}; report {out} ({rep['seconds']:.0f} s)")
    return rep, diag
