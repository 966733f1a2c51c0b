"""Draw-in of the cut edge: the plan outline of a formed specimen by azimuth.

How far the edge is drawn in towards the mould axis is a fold-phase-robust feature of a
drape (the folds move, the outline barely does). For azimuth bins of width 2 pi / n the
outline radius is the median of the ``top`` (default 5) largest plan radii
r = sqrt(x^2 + y^2) of the points in the bin (robust to fewer than ``top``/2 outlier
points beyond the edge; biased inwards by about one point spacing); the draw-in is the
flat specimen's outline (the largest radius of the square within the bin) minus the
formed one. Works on a scan's point cloud and on the
simulated nodes alike (host numpy; bins without points are NaN: holes stay holes, but a
bin that a hole covers in part reads the outline of what is left).
"""

from __future__ import annotations

import math

import numpy as np


def outline_by_azimuth(points, n_bins: int = 72, top: int = 5):
    """(azimuth bin centres (n,) rad, outline radius (n,) m) of ``points`` (m, >=2)."""
    p = np.asarray(points, float)
    r = np.hypot(p[:, 0], p[:, 1])
    th = np.mod(np.arctan2(p[:, 1], p[:, 0]), 2 * math.pi)
    idx = np.minimum((th / (2 * math.pi) * n_bins).astype(int), n_bins - 1)
    out = np.full(n_bins, np.nan)
    for b in range(n_bins):
        rb = r[idx == b]
        if rb.size:
            out[b] = float(np.median(np.sort(rb)[-top:]))
    return (np.arange(n_bins) + 0.5) * 2 * math.pi / n_bins, out


def square_outline(side_m: float, azimuth, rotation_rad: float = 0.0, xp=np):
    """Outline radius (m) of a flat square of side ``side_m`` centred on the axis, its
    edges at ``rotation_rad`` to x: s/2 / max(|cos|, |sin|) of the azimuth to its edge.
    ``xp``: the array namespace (numpy, or jax.numpy to differentiate it)."""
    a = xp.asarray(azimuth) - rotation_rad
    return 0.5 * side_m / xp.maximum(xp.abs(xp.cos(a)), xp.abs(xp.sin(a)))


def draw_in(points, side_m: float, n_bins: int = 72, rotation_rad: float = 0.0,
            top: int = 5):
    """(azimuth (n,) rad, draw-in (n,) m): flat outline minus formed outline per bin."""
    az, r = outline_by_azimuth(points, n_bins, top)
    fine = np.linspace(0, 2 * math.pi, 64 * n_bins, endpoint=False)
    flat = square_outline(side_m, fine, rotation_rad).reshape(n_bins, 64).max(axis=1)
    return az, flat - r


def plan_rotation_deg(X, x, weights=None) -> float:
    """Rigid rotation (deg, counter-clockwise seen from +z) of a formed sheet about the
    mould axis: the angle of the weighted least-squares (Procrustes) rotation that maps
    the flat reference plan positions ``X[:, :2]`` onto the formed ``x[:, :2]`` (both
    (n, 2+) m, about the origin). A radially symmetric draw-in adds no rotation: for
    x_xy = s(r) R(phi) X_xy the estimate is phi exactly. ``weights`` (n,) default uniform.
    """
    X = np.asarray(X, float)[:, :2]
    x = np.asarray(x, float)[:, :2]
    w = np.ones(len(X)) if weights is None else np.asarray(weights, float)
    # sum w (X cross x) and sum w (X . x): the angle maximising sum w x . R X
    s = float(np.sum(w * (X[:, 0] * x[:, 1] - X[:, 1] * x[:, 0])))
    c = float(np.sum(w * (X[:, 0] * x[:, 0] + X[:, 1] * x[:, 1])))
    return math.degrees(math.atan2(s, c))


def median_azimuth_change_deg(X, x, r_min: float | None = None) -> float:
    """Rigid turn (deg, counter-clockwise from +z) of a formed sheet about the mould
    axis, robust to folds: the median over the nodes of the change of their plan azimuth
    from the flat reference ``X`` to the formed ``x`` (both (n, 2+) m). A rigid rotation
    by phi changes every azimuth by phi, a radial draw-in none, and a fold moves nodes
    tangentially both ways (the median ignores them, unlike the least-squares
    :func:`plan_rotation_deg`). Nodes within ``r_min`` (default a tenth of the largest
    reference radius) of the axis, where the azimuth is ill-defined, are left out."""
    X = np.asarray(X, float)[:, :2]
    x = np.asarray(x, float)[:, :2]
    r0 = np.hypot(X[:, 0], X[:, 1])
    keep = r0 > (0.1 * float(r0.max()) if r_min is None else float(r_min))
    d = np.arctan2(x[keep, 1], x[keep, 0]) - np.arctan2(X[keep, 1], X[keep, 0])
    return math.degrees(float(np.median(np.angle(np.exp(1j * d)))))
