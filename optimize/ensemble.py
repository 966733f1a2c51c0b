"""Imperfection ensembles: one drape per imperfection seed on the sweep runner
(:func:`optimize.sweep.run_sweep`: parallel, resumable, thread-count independent), and
the fold statistics of the members with their mean, sample standard deviation and the
standard error of the mean.

Per member (from its summary.json, :mod:`jaxtex.metrics.wrinkles`): ``fold_count``,
``fold_count_flange``, ``fold_count_wall`` (folds, integers) and
``max_fold_amplitude_m`` (m); and from the fold spectrum of the final state
(:mod:`jaxtex.metrics.spectrum`, computed in the worker by :func:`member_spectrum`) on
those rings of fold_count's that the material covers all the way round (a partial ring
leaks its mean height into every fold number: on a synthetic flange 10% too much
amplitude), averaged over the rings of a region:
``spectrum_amplitude_flange_m`` / ``spectrum_amplitude_wall_m`` (m, the equivalent
sinusoid's amplitude) and ``spectrum_fold_number_flange`` / ``spectrum_fold_number_wall``
(the spectrum's centroid, folds per turn); None where a region has no ring.

Over the completed members with a value: ``n``, ``mean``, ``sd`` (ddof 1; None for
n < 2) and ``se = sd / sqrt(n)``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from optimize.sweep import SweepResult, canonical, read_record, run_sweep, write_json_atomic

SUMMARY_KEYS = ("fold_count", "fold_count_flange", "fold_count_wall", "max_fold_amplitude_m")
SPECTRUM_KEYS = ("spectrum_amplitude_flange_m", "spectrum_amplitude_wall_m",
                 "spectrum_fold_number_flange", "spectrum_fold_number_wall")
METRICS = SUMMARY_KEYS + SPECTRUM_KEYS


def member_spectrum(folder: str, args) -> dict:
    """The fold spectrum of a finished drape in ``folder`` (its states.npz; ``args`` the
    drape's parsed options, for the mould): per region, the ring-mean amplitude (m) and
    fold number on the rings of ``wrinkle_metrics`` (module docstring)."""
    import jax.numpy as jnp
    import numpy as np

    from jaxtex.cli.drape import scene_inputs
    from jaxtex.io.states import load_states
    from jaxtex.metrics import fold_spectrum, wrinkle_metrics
    from jaxtex.scenes.drape import node_areas
    from jaxtex.sheet.mesh import mesh_from_arrays

    st = load_states(Path(folder) / "states.npz")
    X, tris, x = st["X"], st["tris"].astype(int), st["states"][-1]
    t = float(st["loads"][-1])
    mold = scene_inputs(args)["mold"]
    # lumped nodal areas of the flat reference mesh (the drape's own)
    area = np.asarray(node_areas(mesh_from_arrays(X[:, :2], tris)))
    e1 = X[tris[:, 1]] - X[tris[:, 0]]
    w = wrinkle_metrics(x, mold, t=t)
    spacing = float(np.median(np.hypot(e1[:, 0], e1[:, 1])))
    out: dict[str, Any] = {}
    for region in ("flange", "wall"):
        radii = [rk for rk in w[f"ring_radii_{region}_m"]
                 if ring_coverage(x, rk, spacing) == 1.0]
        if not radii:
            out[f"spectrum_amplitude_{region}_m"] = None
            out[f"spectrum_fold_number_{region}"] = None
            continue
        s = fold_spectrum(jnp.asarray(x), mold, jnp.asarray(area), jnp.asarray(radii), t=t)
        out[f"spectrum_amplitude_{region}_m"] = float(np.mean(np.asarray(s["amplitude_m"])))
        out[f"spectrum_fold_number_{region}"] = float(np.mean(np.asarray(s["fold_number"])))
        out[f"ring_radii_{region}_m"] = list(radii)
    return out


def ring_coverage(x, radius: float, half_width: float, n_bins: int = 36) -> float:
    """Fraction of ``n_bins`` equal angular sectors holding a node of ``x`` (n, 3) within
    ``half_width`` (m) of plan radius ``radius`` (m)."""
    import numpy as np

    r = np.hypot(x[:, 0], x[:, 1])
    theta = np.arctan2(x[:, 1], x[:, 0])[np.abs(r - radius) <= half_width]
    bins = np.floor((theta + np.pi) / (2 * np.pi) * n_bins).astype(int) % n_bins
    return len(np.unique(bins)) / n_bins


def statistics(values: Sequence[float | None]) -> dict:
    """``{"n", "mean", "sd", "se"}`` of the non-None ``values`` (sd with ddof 1; sd and se
    None for n < 2; everything None for n = 0)."""
    v = [float(x) for x in values if x is not None and math.isfinite(float(x))]
    n = len(v)
    if n == 0:
        return {"n": 0, "mean": None, "sd": None, "se": None}
    mean = math.fsum(v) / n
    if n < 2:
        return {"n": n, "mean": mean, "sd": None, "se": None}
    sd = math.sqrt(math.fsum((x - mean) ** 2 for x in v) / (n - 1))
    return {"n": n, "mean": mean, "sd": sd, "se": sd / math.sqrt(n)}


def member_metrics(record: dict) -> dict:
    """The :data:`METRICS` of one member's sweep record (None where missing)."""
    post = record.get("post") or {}
    return {**{k: record.get(k) for k in SUMMARY_KEYS},
            **{k: post.get(k) for k in SPECTRUM_KEYS}}


def finished_members(points, out: str | Path, names) -> SweepResult:
    """The sweep records of ``points`` already in ``out/<name>`` (None where a member has
    not run or ran other options), as a :class:`~optimize.sweep.SweepResult` that ran
    nothing."""
    folders = [Path(out) / n for n in names]
    recs = []
    for p, f in zip(points, folders, strict=True):
        rec = read_record(f)
        recs.append(rec if rec is not None and rec["sweep"].get("point") == canonical(p)
                    else None)
    return SweepResult(records=recs, folders=folders,
                       skipped=[i for i, r in enumerate(recs) if r is not None])


def run_ensemble(options: dict, seeds: Sequence[int], out: str | Path, *, workers: int = 1,
                 scheduler: str | None = None, retry_failed: bool = False,
                 progress: bool = True, report_only: bool = False) -> dict:
    """Drape ``options`` (a point dict of ``jaxtex drape`` options, without ``seed``)
    once per imperfection seed into ``out/seed_NNNN`` (resumable) and write
    ``out/ensemble.json``: ``options``, ``seeds``, ``members`` (seed, folder, status,
    error, metrics), ``statistics`` (metric -> n, mean, sd, se over completed members),
    ``completed``, ``failed``. Returns that dict. ``report_only``: run nothing, report
    the members already done (the others are "not run"): the statistics so far of an
    ensemble that outlasts a session."""
    from jaxtex.errors import JaxtexError

    if any(str(k).replace("_", "-") == "seed" for k in options):
        raise JaxtexError("ensemble: --seed is set per member (use --seeds N and "
                          "--first-seed S)")
    seeds = [int(s) for s in seeds]
    if not seeds:
        raise JaxtexError("ensemble: --seeds must be at least 1")
    points = [{**options, "seed": s} for s in seeds]
    names = [f"seed_{s:04d}" for s in seeds]
    if report_only:
        res = finished_members(points, out, names)
    else:
        res = run_sweep(points, out, workers=workers, scheduler=scheduler, names=names,
                        retry_failed=retry_failed, progress=progress, post=member_spectrum)
    members = []
    for s, f, rec in zip(seeds, res.folders, res.records, strict=True):
        status = rec["sweep"]["status"] if rec else "not run"
        members.append({"seed": s, "folder": f.name, "status": status,
                        "error": rec["sweep"].get("error") if rec else None,
                        **(member_metrics(rec) if status == "completed" else {})})
    done = [m for m in members if m["status"] == "completed"]
    report = {"options": options, "seeds": seeds, "members": members,
              "statistics": {k: statistics([m[k] for m in done]) for k in METRICS},
              "completed": len(done), "failed": len(members) - len(done),
              "ran": len(res.ran), "skipped": len(res.skipped)}
    write_json_atomic(Path(out) / "ensemble.json", report)
    return report
