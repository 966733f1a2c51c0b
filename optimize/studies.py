"""The preprint's design studies (its Figs. 18-23) as ensemble grids of drapes.

Each study is a grid of ``jaxtex drape`` design options (:data:`STUDIES`), every cell an
ensemble of imperfection seeds, run on the sweep runner (:func:`optimize.sweep.run_sweep`:
parallel, resumable, single-threaded workers; folders ``OUT/<cell>_seed<k>``):

(a) ``shear``: a1212/a1111 (reference 3/1000, decreasing) x cut angle 0/10/20/30 deg,
    punch and die;
(b) ``anisotropy``: a1111/a2222 x cut angle, punch and die;
(c) ``sphere``: the sheet draped over a rigid sphere (``jaxtex drape --mold sphere``: a
    440 mm sheet on the pole of a fixed 100 mm ball hangs down over it under gravity, a
    BDF1 drape of 30 steps over 3 s, the in-plane rigid motion held at the centre) with
    decreasing shear stiffness a1212/a1111 3/1000, 1/1000, 3/10000; and
    ``sphere-bending``: the same drape with bending stiffness D x 1, 4, 16 (the
    preprint's fewer, larger, smoother folds over the sphere). Measured (3 seeds, 10 mm,
    sample A, seed physics with gravity; benchmarks/results/studies/sphere.json,
    sphere-bending.json): the largest fold 52.3 +- 0.7, 54.4 +- 0.3, 59.8 +- 0.0 mm for
    a1212/a1111 3/1000, 1/1000, 3/10000 -- it rises, the published trend is reversed --
    at 9.0, 8.3, 9.0 folds, while the folds on the ball (the wall's spectrum
    amplitude) fall 9.0, 5.9, 4.1 mm; D x 1, 4, 16: 9.7, 8.0, 8.0 folds (fewer: holds),
    the largest 41.4, 38.1, 36.4 mm (not larger: reversed);
(d) ``bending``: bending stiffness D x 1, 4, 16, 64;
(e) ``inclusions``: 0, 1 x 1, 2 x 2, 3 x 3 stiff square inclusions (A and D x 10, half the
    tile side) in sample A (the drape half of the preprint's study; its shear-frame half
    is :mod:`optimize.frame_inclusions`, ``jaxtex study inclusions-frame``).

The fabric is sample A's homogenised sheet in the ``seed`` physics (the preprint's model:
the linear a1212 membrane, no gravity, no tool friction, no self-contact), so the studies
compare with the preprint's. Per member (in the worker, :func:`member_post`): the fold
statistics of :mod:`optimize.ensemble` plus ``fold_orientation_deg``, the orientation of
the 4-fold (yarn-symmetric) part of the flange's height deviation: arg(c_4) / 4 folded
into [-45, 45) deg, c_m = sum_i A_i (delta_i - mean delta) exp(-m i theta_i) over flange
nodes (theta the azimuth, delta the deviation from the ideal formed surface, its
area-weighted mean removed, A_i the nodal area); and ``fold_orientation_2_deg``, arg(c_2) /
2 folded into [-90, 90) deg: the 2-fold part, which the square blank (4-fold) cannot
make, so only an anisotropic sheet (a1111 != a2222) or an imperfection gives it a phase.
(Members whose worker record lacks it, run before it existed, get it from their states.)

``OUT/study.json``: the study, its axes, per cell the options, the members' records and
the statistics (n, mean, sd, se; the orientation's as a circular mean with period 90 deg);
``OUT/study.png``: the grid of height maps (the first seed of each cell) with each cell's
fold count and flange spectrum amplitude (ensemble means).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from optimize.ensemble import METRICS, member_metrics, member_spectrum, statistics
from optimize.sweep import check_point, drape_argv, run_sweep, write_json_atomic

#: name -> (axes: option -> values, base options, one-line description)
STUDIES: dict[str, dict[str, Any]] = {
    "shear": {"axes": {"shear-ratio": [3e-3, 1e-3, 3e-4], "cut-angle": [0, 10, 20, 30]},
              "base": {"mold": "punch_die"},
              "doc": "a1212/a1111 (reference 3/1000, decreasing) x cut angle, punch and die"},
    "anisotropy": {"axes": {"anisotropy": [1.0, 2.0, 4.0], "cut-angle": [0, 10, 20, 30]},
                   "base": {"mold": "punch_die"},
                   "doc": "a1111/a2222 x cut angle, punch and die"},
    "bending": {"axes": {"bending-scale": [1.0, 4.0, 16.0, 64.0]},
                "base": {"mold": "punch_die"}, "doc": "bending stiffness D x factor"},
    "inclusions": {"axes": {"inclusions": [0, 1, 2, 3]}, "base": {"mold": "punch_die"},
                   "doc": "N x N stiff square inclusions (A, D x 10)"},
    # a 440 mm sheet: a node on the pole at 10 mm (and 5, 8, 11 mm) elements
    "sphere": {"axes": {"shear-ratio": [3e-3, 1e-3, 3e-4]},
               "base": {"mold": "sphere", "side": "440mm"},
               "doc": "a1212/a1111 (reference 3/1000, decreasing), sheet draped over a sphere"},
    "sphere-bending": {"axes": {"bending-scale": [1.0, 4.0, 16.0]},
                       "base": {"mold": "sphere", "side": "440mm"},
                       "doc": "bending stiffness D x factor, sheet draped over a sphere"},
}
#: orientation statistics -> the harmonic m whose phase they are (period 360 / m deg)
ORIENTATIONS = {"fold_orientation_deg": 4, "fold_orientation_2_deg": 2}


def _error(message: str):
    from jaxtex.errors import JaxtexError

    return JaxtexError(message)


def study_axes(name: str, axes: dict | None = None) -> dict:
    """The axes (option -> values) of study ``name``, or ``axes`` where given: values of
    the study's own options (a subset of the grid, e.g. one shear ratio)."""
    if name not in STUDIES:
        raise _error(f"study {name!r}: expected one of {', '.join(STUDIES)}")
    own = STUDIES[name]["axes"]
    if axes is None:
        return dict(own)
    extra = [k for k in axes if k not in own]
    if extra:
        raise _error(f"study {name}: axes {extra} are not its own ({', '.join(own)})")
    return {**own, **{k: list(v) for k, v in axes.items()}}


def cells(name: str, axes: dict | None = None) -> list[dict]:
    """The grid cells of study ``name`` (on ``axes``, :func:`study_axes`): dicts of its
    axis options (cartesian product, the first axis slowest)."""
    axes = study_axes(name, axes)
    return [dict(zip(axes, v, strict=True)) for v in itertools.product(*axes.values())]


def cell_label(cell: dict) -> str:
    """A folder-safe label of a cell, e.g. ``shear-ratio=0.001_cut-angle=10``."""
    return "_".join(f"{k}={v:g}" if isinstance(v, float) else f"{k}={v}"
                    for k, v in cell.items())


def fold_orientation_deg(x, mold, node_area, t: float = 1.0, m: int = 4) -> float:
    """Orientation (deg, in [-180/m, 180/m)) of the m-fold part of the flange's deviation
    from the ideal formed surface (module docstring; m = 4 by default); nan without
    flange nodes."""
    import jax.numpy as jnp
    import numpy as np

    from jaxtex.metrics.wrinkles import region_radii, surface_deviation

    x = np.asarray(x)
    r_flange = region_radii(mold)[1]
    r = np.hypot(x[:, 0], x[:, 1])
    sel = r > r_flange
    if not np.any(sel):
        return float("nan")
    delta = np.asarray(surface_deviation(jnp.asarray(x), mold, t))[sel]
    theta = np.arctan2(x[sel, 1], x[sel, 0])
    w = np.asarray(node_area)[sel]
    # the mean lift leaks into c_m where the azimuths are unevenly sampled (the corners)
    cm = np.sum(w * (delta - np.sum(w * delta) / np.sum(w)) * np.exp(-1j * m * theta))
    half = 180.0 / m
    return float(((math.degrees(-np.angle(cm)) / m) + half) % (2 * half) - half)


def member_orientations(folder: str, args) -> dict:
    """:data:`ORIENTATIONS` of the final state in ``folder`` (deg), for the drape options
    ``args`` of that member."""
    import numpy as np

    from jaxtex.cli.drape import scene_inputs
    from jaxtex.io.states import load_states
    from jaxtex.scenes.drape import node_areas
    from jaxtex.sheet.mesh import mesh_from_arrays

    st = load_states(Path(folder) / "states.npz")
    area = np.asarray(node_areas(mesh_from_arrays(st["X"][:, :2], st["tris"].astype(int))))
    mold = scene_inputs(args)["mold"]
    return {k: fold_orientation_deg(st["states"][-1], mold, area, t=float(st["loads"][-1]),
                                    m=m) for k, m in ORIENTATIONS.items()}


def member_post(folder: str, args) -> dict:
    """Worker post-processing of one member: :func:`optimize.ensemble.member_spectrum`
    plus :func:`member_orientations` of its final state."""
    return {**member_spectrum(folder, args), **member_orientations(folder, args)}


def circular_statistics(angles_deg: Sequence[float | None], period: float = 90.0) -> dict:
    """``{"n", "mean", "sd"}`` of angles with the given period (deg): circular mean and
    circular standard deviation sqrt(-2 ln R) scaled to the period; None for n = 0."""
    import numpy as np

    a = np.array([float(v) for v in angles_deg if v is not None and math.isfinite(float(v))])
    if a.size == 0:
        return {"n": 0, "mean": None, "sd": None}
    z = np.mean(np.exp(2j * np.pi * a / period))
    mean = (period * np.angle(z) / (2 * np.pi) + period / 2) % period - period / 2
    R = min(float(abs(z)), 1.0)
    sd = period / (2 * np.pi) * math.sqrt(-2.0 * math.log(R)) if R > 0 else None
    return {"n": int(a.size), "mean": float(mean), "sd": sd}


def run_study(name: str, out: str | Path, *, seeds: int = 3, options: dict | None = None,
              axes: dict | None = None, workers: int = 1, scheduler: str | None = None,
              retry_failed: bool = False, progress: bool = True, plot: bool = True) -> dict:
    """Run study ``name`` (module docstring) into ``out``: every cell of :func:`cells`
    with ``seeds`` imperfection seeds 0..seeds-1, on top of ``options`` (``jaxtex drape``
    options; default sample A, seed physics, 10 mm elements), on ``axes`` (default the
    study's own, :func:`study_axes`). Writes and returns
    ``study.json``; ``study.png`` with ``plot``."""
    if not isinstance(seeds, int) or seeds < 1:
        raise _error(f"--seeds must be an integer >= 1, got {seeds!r}")
    axes = study_axes(name, axes)
    grid = cells(name, axes)
    base = {"sample": "A", "physics": "seed", "element": "10mm", "no-vtu": True,
            **STUDIES[name]["base"], **(options or {})}
    taken = [k for k in axes if k in base or k.replace("-", "_") in base]
    if taken or any(str(k).replace("_", "-") == "seed" for k in base):
        raise _error(f"study {name}: --seed and its axes ({', '.join(axes)}) are set per "
                     "member")
    points, names = [], []
    for c in grid:
        for s in range(seeds):
            points.append({**base, **c, "seed": s})
            names.append(f"{cell_label(c)}_seed{s}")
    res = run_sweep(points, out, workers=workers, scheduler=scheduler, names=names,
                    retry_failed=retry_failed, progress=progress, post=member_post)
    rows = []
    for i, c in enumerate(grid):
        recs = res.records[i * seeds:(i + 1) * seeds]
        members = []
        for s, rec in enumerate(recs):
            status = rec["sweep"]["status"] if rec else "not run"
            m = {"seed": s, "folder": names[i * seeds + s], "status": status}
            if status == "completed":
                m.update(member_metrics(rec))
                post = rec.get("post") or {}
                if any(k not in post for k in ORIENTATIONS):
                    post = member_orientations(str(Path(out) / m["folder"]), check_point(
                        drape_argv(points[i * seeds + s]), m["folder"]))
                m.update({k: post.get(k) for k in ORIENTATIONS})
            members.append(m)
        done = [m for m in members if m["status"] == "completed"]
        st = {k: statistics([m.get(k) for m in done]) for k in METRICS}
        st.update({k: circular_statistics([m.get(k) for m in done], period=360.0 / h)
                   for k, h in ORIENTATIONS.items()})
        rows.append({"cell": c, "label": cell_label(c), "members": members,
                     "statistics": st, "completed": len(done)})
    report = {"study": name, "description": STUDIES[name]["doc"], "options": base,
              "axes": axes, "seeds": seeds, "cells": rows,
              "failed": len(res.failed), "ran": len(res.ran),
              # the members' own wall seconds (each on one worker), however many sittings
              "member_seconds": sum(float((r or {}).get("sweep", {}).get("worker_seconds")
                                          or 0.0) for r in res.records)}
    write_json_atomic(Path(out) / "study.json", report)
    if plot:
        study_figure(report, Path(out))
    return report


def study_figure(report: dict, out: Path) -> Path | None:
    """``out/study.png``: the height map of the first completed member of every cell on
    the study's grid (rows: first axis, columns: second axis; one row for one axis)."""
    import numpy as np

    from jaxtex.io.states import load_states
    from jaxtex.plot.drape import height_map_grid_png

    axes = list(report["axes"].values())
    # a one-axis study reads left to right
    n_rows, n_cols = (len(axes[0]), len(axes[1])) if len(axes) > 1 else (1, len(axes[0]))
    panels = []
    for row in report["cells"]:
        first = next((m for m in row["members"] if m["status"] == "completed"), None)
        st = row["statistics"]
        title = row["label"].replace("_", ", ")
        if first is None:
            panels.append((None, None, title + "\n(no completed member)"))
            continue
        s = load_states(out / first["folder"] / "states.npz")
        fc, amp = st["fold_count"]["mean"], st["spectrum_amplitude_flange_m"]["mean"]
        title += f"\nfolds {fc:.1f}" + ("" if amp is None else f", flange {amp * 1e3:.1f} mm")
        panels.append((np.asarray(s["states"][-1]), s["tris"].astype(int), title))
    if not any(p[0] is not None for p in panels):
        return None
    return Path(height_map_grid_png(out / "study.png", panels, n_rows, n_cols,
                                    suptitle=f"study {report['study']}: "
                                    f"{report['description']} ({report['seeds']} seeds)"))


def study_table(report: dict) -> tuple[list[str], list[list]]:
    """Header and rows (one per cell: mean +- se of the fold count, the flange spectrum
    amplitude (mm) and fold number, the max fold amplitude (mm), the fold orientation)."""
    def ms(st, scale=1.0):
        if st["mean"] is None:
            return None
        se = st.get("se")
        return (f"{st['mean'] * scale:.3g}" if se is None
                else f"{st['mean'] * scale:.3g} +- {se * scale:.2g}")

    rows = []
    for c in report["cells"]:
        s = c["statistics"]
        o = [s[k]["mean"] for k in ORIENTATIONS]
        rows.append([c["label"], c["completed"], ms(s["fold_count"]),
                     ms(s["spectrum_amplitude_flange_m"], 1e3),
                     ms(s["spectrum_fold_number_flange"]),
                     ms(s["max_fold_amplitude_m"], 1e3),
                     *(None if v is None else f"{v:.1f}" for v in o)])
    return (["cell", "n", "folds", "flange amp mm", "flange fold no.", "max amp mm",
             "4-fold orientation deg", "2-fold orientation deg"], rows)
