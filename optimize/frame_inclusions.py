"""The shear-frame half of the preprint's inclusions study (study (e), its Fig. 23).

``jaxtex study inclusions-frame --out DIR [--seeds 3] [--element 5mm]``: the picture
frame (:func:`jaxtex.scenes.shear_frame.shear_frame`, 400 mm, sample A's unit-cell shear
law and homogenised A and D) with 0, 1 x 1, 2 x 2 and 3 x 3 stiff square inclusions (A, D
and the shear law x 10 over half the tile side, the drape study's mosaic,
:func:`jaxtex.sheet.material.mosaic`), sheared to 40 deg in 8 steps, ``seeds`` random
out-of-plane imperfections (amplitude 1e-4 of the side) per cell.

Per member, on the final state (x (n, 3) deformed, m):

* ``fold_count``: the connected regions (over mesh edges) of nodes where s z > 1/2
  max |z|, s = +1 and -1: every crest and every trough that rises above half the
  largest deflection is one fold;
* ``dominant_fold_share``: the largest region's share of sum_i A_i z_i^2 over all
  regions (1: one fold carries all the deflection);
* ``amplitude_m``: max |z|;
* ``crest_angle_deg``: the direction of the folds' crests, the per-triangle direction
  normal to grad z in the deformed plane, as its angle to the pulled (tensile) diagonal
  folded into [0, 90] deg, weighted median over triangles with weight area |grad z|^2.
  The tension-field wrinkles of a uniform sheet lie along the pulled diagonal (0 deg);
  folds that follow the inclusions lie in the compliant ligaments between them, along
  the yarns, at ``yarn_angle_deg`` = the angle of the deformed warp to that diagonal
  (45 - gamma / 2 deg);
* ``yarn_aligned_share``: the weight share of triangles whose crest direction is nearer
  the yarns' angle than both 0 and 90 deg;
* ``wavelength_m``: the dominant wavelength of z across the pulled diagonal through the
  centre (:func:`across_crest_wavelength`), to hold against the tension-field estimate
  lambda = (8 L^2 D / T)^(1/4) of a sheared panel (Wong and Pellegrino 2006, with
  Poisson's ratio 0; L the side, T the diagonal tension);
* ``force_N``: the crosshead force at every step; ``unconverged_steps`` and
  ``max_residual_N`` (steps Newton left above its tolerance, the largest force left).

Resumable: each member writes ``DIR/members/n<N>_seed<k>.json`` (and its final state,
``.npz``) when done; a rerun with the same options skips it. ``DIR/study.json`` has the
members and per cell the statistics (n, mean, sd, se); ``DIR/study.png`` the final
height maps (first seed per cell, one colour scale) over the force-angle curves.
"""

from __future__ import annotations

import json
import math
import time
from pathlib import Path

import numpy as np

INCLUSIONS = (0, 1, 2, 3)
FRAME_SIDE_M = 0.400
GAMMA_MAX_DEG = 40.0
N_STEPS = 8
FOLD_FRACTION = 0.5
#: full Newton iterations per pass (the frame's default is 30): the wrinkled sheet at
#: 5 and 10 mm needs more (measured at 10 mm, uniform sheet: 30 left all 8 steps short
#: of the tolerance, 150 left 2, and the fold count moved from 8 to 4)
NEWTON_MAX_ITER = 150


def frame_inputs(sample: str = "A"):
    """(ShearLaw, SheetProperties) of a built-in sample: its unit cell's shear law and its
    homogenised membrane, bending and areal density."""
    from jaxtex.fabric import preset
    from jaxtex.scenes.shear_frame import SheetProperties
    from jaxtex.sheet.handover import fabric_areal_density
    from jaxtex.unitcell import homogenize, homogenized_dict
    from jaxtex.unitcell import shear as sl

    fab = preset(sample)
    h = homogenized_dict(homogenize(fab))
    props = SheetProperties(h["a1111_N_per_m"], h["a2222_N_per_m"], h["a1122_N_per_m"],
                            h["d11_N_m"], h["d22_N_m"], float(fabric_areal_density(fab)))
    return sl.shear_law(fab), props


def fold_regions(x, tris, fraction: float = FOLD_FRACTION) -> list[float]:
    """Per fold (module docstring) its sum of A_i z_i^2 (m^4, A_i a third of the adjacent
    triangles' deformed area), largest first; [] for a flat sheet."""
    import scipy.sparse as sp
    from scipy.sparse.csgraph import connected_components

    x, tris = np.asarray(x, float), np.asarray(tris, int)
    z = x[:, 2]
    zmax = float(np.max(np.abs(z)))
    if zmax <= 0.0:
        return []
    e1, e2 = x[tris[:, 1]] - x[tris[:, 0]], x[tris[:, 2]] - x[tris[:, 0]]
    area = 0.5 * np.linalg.norm(np.cross(e1, e2), axis=1)
    node_area = np.bincount(tris.ravel(), np.repeat(area / 3.0, 3), minlength=len(z))
    edges = np.concatenate([tris[:, [0, 1]], tris[:, [1, 2]], tris[:, [2, 0]]])
    out = []
    for s in (1.0, -1.0):
        on = s * z > fraction * zmax
        keep = on[edges[:, 0]] & on[edges[:, 1]]
        g = sp.coo_matrix((np.ones(int(keep.sum())), (edges[keep, 0], edges[keep, 1])),
                          shape=(len(z), len(z)))
        _, lab = connected_components(g, directed=False)
        lab = lab[on]
        w = node_area[on] * z[on] ** 2
        out += list(np.bincount(np.unique(lab, return_inverse=True)[1], w))
    return sorted((float(v) for v in out), reverse=True)


def _weighted_median(v, w) -> float:
    order = np.argsort(v)
    c = np.cumsum(w[order])
    return float(v[order][np.searchsorted(c, 0.5 * c[-1])])


def crest_statistics(x, tris, F) -> dict:
    """``crest_angle_deg``, ``yarn_angle_deg`` and ``yarn_aligned_share`` (module
    docstring) of the deformed sheet ``x`` (n, 3) whose in-plane frame map is F (2, 2)."""
    x, tris = np.asarray(x, float), np.asarray(tris, int)
    p = x[tris]                                          # (t, 3, 3)
    d = np.stack([p[:, 1, :2] - p[:, 0, :2], p[:, 2, :2] - p[:, 0, :2]], axis=1)
    dz = np.stack([p[:, 1, 2] - p[:, 0, 2], p[:, 2, 2] - p[:, 0, 2]], axis=1)
    grad = np.linalg.solve(d, dz[..., None])[..., 0]     # (t, 2) dz/dx, dz/dy
    area = 0.5 * np.abs(np.linalg.det(d))
    w = area * np.sum(grad**2, axis=1)
    # the pulled diagonal: the principal direction of the larger stretch of F
    vals, vecs = np.linalg.eigh(F @ F.T)
    pull = vecs[:, np.argmax(vals)]
    crest = np.stack([-grad[:, 1], grad[:, 0]], axis=1)
    cos = np.abs(crest @ pull) / np.maximum(np.linalg.norm(crest, axis=1), 1e-300)
    ang = np.degrees(np.arccos(np.clip(cos, 0.0, 1.0)))  # in [0, 90]
    warp = F[:, 0] / np.linalg.norm(F[:, 0])
    yarn = math.degrees(math.acos(min(1.0, abs(float(warp @ pull)))))
    if float(w.sum()) <= 0.0:
        return {"crest_angle_deg": None, "yarn_angle_deg": yarn, "yarn_aligned_share": None}
    near_yarn = (np.abs(ang - yarn) < ang) & (np.abs(ang - yarn) < 90.0 - ang)
    return {"crest_angle_deg": _weighted_median(ang, w), "yarn_angle_deg": yarn,
            "yarn_aligned_share": float(w[near_yarn].sum() / w.sum())}


def across_crest_wavelength(x, X, tris, F, n: int = 512) -> float | None:
    """The dominant wavelength (m) of z along the line through the centre normal to the
    pulled diagonal (across the crests of tension-field wrinkles), over the middle half
    of the sheet: the peak of the periodogram of z at ``n`` points, mean removed; None
    for a flat sheet. The points lie on the deformed line; z is interpolated linearly on
    the reference mesh ``X`` (n, 2) at F^-1 of them (a folded sheet's top view is no
    valid triangulation)."""
    from matplotlib.tri import LinearTriInterpolator, Triangulation

    x, X = np.asarray(x, float), np.asarray(X, float)[:, :2]
    vals, vecs = np.linalg.eigh(F @ F.T)
    pull = vecs[:, np.argmax(vals)]
    across = np.array([-pull[1], pull[0]])
    c = x[:, :2].mean(axis=0)
    half = 0.25 * float(np.ptp(x[:, :2] @ across))
    s = np.linspace(-half, half, n)
    ref = (c + s[:, None] * across) @ np.linalg.inv(F).T
    z = LinearTriInterpolator(Triangulation(X[:, 0], X[:, 1], np.asarray(tris)),
                              x[:, 2])(ref[:, 0], ref[:, 1])
    z = np.asarray(np.ma.filled(z, np.nan))
    ok = np.isfinite(z)
    if ok.sum() < 8 or float(np.ptp(z[ok])) == 0.0:
        return None
    z = np.where(ok, z - z[ok].mean(), 0.0)
    power = np.abs(np.fft.rfft(z * np.hanning(n), 8 * n)) ** 2
    freq = np.fft.rfftfreq(8 * n, d=float(s[1] - s[0]))
    k = 1 + int(np.argmax(power[1:]))
    return float(1.0 / freq[k])


def member_metrics(x, X, tris, gamma_rad: float) -> dict:
    """The fold statistics of one final state x (n, 3) (module docstring); X (n, 2) the
    reference positions."""
    from jaxtex.scenes.shear_frame import _frame_F

    regions = fold_regions(x, tris)
    total = sum(regions)
    F = _frame_F(gamma_rad)
    return {"fold_count": len(regions),
            "dominant_fold_share": regions[0] / total if total > 0 else None,
            "amplitude_m": float(np.max(np.abs(np.asarray(x)[:, 2]))),
            "wavelength_m": across_crest_wavelength(x, X, tris, F),
            **crest_statistics(x, tris, F)}


def _options(sample, element_m, gamma_max_deg, n_steps) -> dict:
    from jaxtex.cli.drape import INCLUSION_STIFF_FACTOR, INCLUSION_TILE_FRACTION

    return {"sample": sample, "element_m": float(element_m), "frame_side_m": FRAME_SIDE_M,
            "gamma_max_deg": float(gamma_max_deg), "n_steps": int(n_steps),
            "stiff_factor": INCLUSION_STIFF_FACTOR, "tile_fraction": INCLUSION_TILE_FRACTION,
            "soft_factor": 1.0, "newton_max_iter": NEWTON_MAX_ITER}


def run_member(n: int, seed: int, options: dict, law, props, state_path) -> dict:
    """One frame with n x n inclusions and imperfection ``seed``: its record; the final
    state (x (n, 3) m, reference X (n, 2), triangles) saved to ``state_path`` (.npz)."""
    from jaxtex.scenes.shear_frame import shear_frame

    mosaic = None if n == 0 else {"n_tiles": n, "tile_fraction": options["tile_fraction"],
                                  "stiff_factor": options["stiff_factor"],
                                  "soft_factor": options["soft_factor"]}
    t0 = time.perf_counter()
    r = shear_frame(law, props, frame_side=options["frame_side_m"],
                    element_m=options["element_m"], gamma_max_deg=options["gamma_max_deg"],
                    n_steps=options["n_steps"], seed=seed, mosaic=mosaic, eig_check=False,
                    newton_max_iter=options["newton_max_iter"])
    x = r.states[len(r.gamma_rad) - 1]
    X, tris = np.asarray(r.mesh.X)[:, :2], np.asarray(r.mesh.tris)
    # the solved state first, so that a failing statistic loses no solve
    np.savez(state_path, x=x, X=X, tris=tris)
    rec = {"inclusions": n, "seed": seed, "options": options, "status": "completed",
           **member_metrics(x, X, tris, float(r.gamma_rad[-1])),
           "gamma_deg": np.degrees(r.gamma_rad).tolist(), "force_N": r.force_N.tolist(),
           "onset_gamma_growth_deg": (None if r.onset_gamma_growth_rad is None
                                      else math.degrees(r.onset_gamma_growth_rad)),
           "newton_iterations": r.newton_iterations,
           "unconverged_steps": r.unconverged_steps, "max_residual_N": r.max_residual_N,
           "triangles": int(r.mesh.n_tris), "seconds": time.perf_counter() - t0}
    return rec


METRIC_KEYS = ("fold_count", "dominant_fold_share", "amplitude_m", "wavelength_m",
               "crest_angle_deg", "yarn_angle_deg", "yarn_aligned_share")
STAT_KEYS = ("fold_count", "dominant_fold_share", "amplitude_m", "wavelength_m",
             "crest_angle_deg", "yarn_aligned_share", "onset_gamma_growth_deg")


def run_frame_study(out, *, inclusions=INCLUSIONS, seeds: int = 3, sample: str = "A",
                    element_m: float = 0.005, gamma_max_deg: float = GAMMA_MAX_DEG,
                    n_steps: int = N_STEPS, retry_failed: bool = False,
                    progress: bool = True, plot: bool = True) -> dict:
    """Run the study (module docstring) into ``out``; returns (and writes) study.json.
    Members already in ``out`` with the same options are kept (failed ones rerun with
    ``retry_failed``)."""
    from jaxtex.errors import JaxtexError
    from optimize.ensemble import statistics
    from optimize.sweep import write_json_atomic

    if not isinstance(seeds, int) or seeds < 1:
        raise JaxtexError(f"--seeds must be an integer >= 1, got {seeds!r}")
    if any(int(n) != n or n < 0 for n in inclusions):
        raise JaxtexError(f"inclusions must be integers >= 0, got {list(inclusions)}")
    out = Path(out)
    (out / "members").mkdir(parents=True, exist_ok=True)
    options = _options(sample, element_m, gamma_max_deg, n_steps)
    law = props = None
    cells, t_run, ran = [], 0.0, 0
    for n in inclusions:
        members = []
        for s in range(seeds):
            path = out / "members" / f"n{n}_seed{s}.json"
            rec = json.loads(path.read_text()) if path.exists() else None
            if rec is None or rec.get("options") != options or (
                    rec.get("status") != "completed" and retry_failed):
                if law is None:
                    law, props = frame_inputs(sample)
                t0 = time.perf_counter()
                try:
                    rec = run_member(n, s, options, law, props, path.with_suffix(".npz"))
                except JaxtexError as e:  # a failed solve: recorded, the others go on
                    rec = {"inclusions": n, "seed": s, "options": options,
                           "status": "failed", "error": str(e),
                           "seconds": time.perf_counter() - t0}
                write_json_atomic(path, rec)
                t_run += rec["seconds"]
                ran += 1
                if progress:
                    print(f"  inclusions {n} x {n}, seed {s}: " + (
                        f"{rec['fold_count']} folds, dominant share "
                        f"{rec['dominant_fold_share']:.2f}, crest {rec['crest_angle_deg']:.1f}"
                        " deg" if rec["status"] == "completed" else rec["error"])
                        + f" ({rec['seconds']:.0f} s)", flush=True)
            if rec["status"] == "completed" and any(k not in rec for k in METRIC_KEYS):
                # a member run before a metric existed: from its saved final state
                d = np.load(path.with_suffix(".npz"))
                X = d["X"] if "X" in d else _frame_mesh_X(options)
                rec.update(member_metrics(d["x"], X, d["tris"], math.radians(
                    options["gamma_max_deg"])))
                write_json_atomic(path, rec)
            members.append(rec)
        done = [m for m in members if m["status"] == "completed"]
        cells.append({"inclusions": n, "members": members, "completed": len(done),
                      "statistics": {k: statistics([m.get(k) for m in done])
                                     for k in STAT_KEYS}})
    report = {"study": "inclusions-frame",
              "description": "N x N stiff square inclusions (A, D and the shear law x 10) "
                             "in the 400 mm picture frame, sheared to "
                             f"{gamma_max_deg:g} deg",
              "options": options, "seeds": seeds, "cells": cells, "ran": ran,
              "failed": sum(c["completed"] < seeds for c in cells),
              "member_seconds": sum(m["seconds"] for c in cells for m in c["members"]),
              "seconds_this_run": t_run}
    write_json_atomic(out / "study.json", report)
    if plot:
        frame_study_figure(report, out)
    return report


def _frame_mesh_X(options) -> np.ndarray:
    """Reference positions (n, 2) of the frame's mesh (no pretension: the grid itself)."""
    from jaxtex.sheet.mesh import square_mesh

    return np.asarray(square_mesh(options["frame_side_m"], options["element_m"]).X)[:, :2]


def frame_study_figure(report: dict, out: Path) -> str | None:
    """``out/study.png`` (:func:`jaxtex.plot.curves.plot_frame_study`): the final height
    maps of the first completed seed per cell over the force against shear angle of every
    completed member; None when no member completed."""
    from jaxtex.plot.curves import plot_frame_study

    panels, curves = [], []
    for k, c in enumerate(report["cells"]):
        st = c["statistics"]
        n = c["inclusions"]
        first = next((m for m in c["members"] if m["status"] == "completed"), None)
        if first is None:
            continue
        d = np.load(out / "members" / f"n{n}_seed{first['seed']}.npz")
        panels.append((d["x"], d["tris"],
                       f"{n} x {n} inclusions\nfolds {st['fold_count']['mean']:.1f}, dominant "
                       f"{st['dominant_fold_share']['mean']:.2f}\ncrest "
                       f"{st['crest_angle_deg']['mean']:.0f} deg to the pulled diagonal"))
        curves += [(m["gamma_deg"], m["force_N"], k, f"{n} x {n}" if j == 0 else None)
                   for j, m in enumerate(c["members"]) if m["status"] == "completed"]
    if not panels:
        return None
    return str(plot_frame_study(out / "study.png", panels, curves, title=(
        report["description"] + f" ({report['seeds']} seeds)")))


def study_table(report: dict) -> tuple[list[str], list[list]]:
    """Header and rows (one per cell: mean +- se of the fold statistics)."""
    def ms(st, scale=1.0, fmt="{:.3g}"):
        if st["mean"] is None:
            return None
        text = fmt.format(st["mean"] * scale)
        return text if st["se"] is None else f"{text} +- {st['se'] * scale:.2g}"

    rows = []
    for c in report["cells"]:
        s = c["statistics"]
        f = [m["force_N"][-1] for m in c["members"] if m["status"] == "completed"]
        rows.append([f"{c['inclusions']} x {c['inclusions']}", c["completed"],
                     ms(s["fold_count"]), ms(s["dominant_fold_share"]),
                     ms(s["amplitude_m"], 1e3), ms(s["crest_angle_deg"]),
                     ms(s["yarn_aligned_share"]), f"{np.mean(f):.4g}" if f else None])
    return (["inclusions", "n", "folds", "dominant share", "max |z| mm", "crest deg",
             "yarn-aligned share", "final force N"], rows)
