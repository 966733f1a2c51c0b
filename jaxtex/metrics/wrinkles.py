"""Wrinkle (fold) metrics of a formed sheet, in the mould frame (m).

Definitions (all lengths in m, plan radius r = sqrt(x^2 + y^2) of the *formed* node):

* **deviation** delta_i = signed distance of node i from the mould's reference surface
  (the die for ``punch_die``, the ball for ``sphere``), ``Mold.reference_sdf``: 0 where
  the fabric lies on the tool, > 0 where it stands off it (a fold crest).
* **ring baseline** b(r): the deviation the sheet has without folds at radius r. The
  differentiable version is a Gaussian-kernel (width ``sigma``) area-weighted ring mean
  of delta, evaluated on a grid of ``RING_GRID`` radii uniform in u = r / (r + L),
  L = ``RING_GRID_L_M``, so that its cost is linear in the node count (no n x n kernel):
  nodal w_i and w_i delta_i are spread onto the grid with cubic B-spline weights in u,
  smoothed there by the Gaussian in r, and read back with the same weights. The transfer
  widens the kernel's variance by about 2 dr^2 / 3, dr = (r + L)^2 / (L (RING_GRID - 4))
  the local grid step (0.66 mm at r = 0.32 m: 0.3 % of sigma^2 = (10 mm)^2); the grid is
  fixed, so the baseline is C2 in the node positions and its gradient exact. The
  counting version (host, numpy) is the 20th percentile of delta in radial
  bins one element wide, linearly interpolated in r (the flush level, robust to a few
  tall crests).
* **fold_measure** (differentiable, JAX): sqrt( sum_i A_i (delta_i - b(r_i))^2 / sum A_i )
  over the wall and flange, the RMS out-of-surface deviation left after removing the
  axisymmetric part. Zero for a perfectly axisymmetric drape.
* **fold_bending_energy** (differentiable, J): the bending energy stored in folds,
  sum_T m_T A_T 1/2 k'_T . D_T k'_T over the triangles of the wall and flange (smooth
  mask m_T of the centroid's plan radius, as in fold_measure; A_T the area), where k'_T
  is the Voigt vector, in material axes, of the curvature-change tensor
  (:func:`jaxtex.sheet.bending.curvature`, Lagrangian) less its axisymmetric part: the
  tensor is written in the reference polar frame (radial, hoop) at the triangle's
  reference centroid, its three components' Gaussian ring means over the reference
  radius (width ``sigma``, area weights, on the radial grid of the ring baseline) are
  removed, and the rest is turned back. Zero for an axisymmetric drape (and a sheet
  flush on the tool), never negative, independent of where the folds sit.
* **fold_count** (integer, host): on rings of width ``ring_width`` in the flange
  (r >= die_radius + die_fillet) and in the wall (0.5 punch_radius <= r < die_radius +
  die_fillet), bin the ring's nodes by angle (``n_bins`` bins; each bin keeps the largest
  amplitude delta - b(r)) and count the distinct runs of bins above ``threshold_m`` (hysteresis: a
  run ends below threshold/2; runs are counted only over angular arcs the material
  covers; a full ring wraps around). The flange count and the wall count are the
  medians over their rings; ``fold_count`` is the larger of the two.
* **max_fold_amplitude_m**: max over wall+flange nodes of delta - b (counting baseline).
* **sector_amplitude_m**: the same maximum within each of ``n_sectors`` equal angular
  sectors centred on the angles 2 pi k / n_sectors (k = 0: the +x axis).
* **ring profile**: mean height z of the formed surface against plan radius (host: bins;
  :func:`ring_profile_smooth` differentiable).
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np

from jaxtex.sheet.bending import curvature
from jaxtex.sheet.membrane import rotation


def region_radii(mold) -> tuple[float, float]:
    """(r_pole, r_flange): wall is r_pole <= r < r_flange (spec/measurement-case.md)."""
    rp = mold.punch_radius if math.isfinite(mold.punch_radius) else 0.1
    rd = mold.die_radius if math.isfinite(mold.die_radius) else rp
    rf = mold.die_fillet if math.isfinite(mold.die_fillet) else 0.0
    return 0.5 * rp, rd + rf


def surface_deviation(x, mold, t=1.0):
    """delta (n,) m: signed distance of nodes ``x`` (n, 3) from the reference surface."""
    return mold.reference_sdf(x, t)


def _plan_r(x):
    return jnp.sqrt(x[..., 0] ** 2 + x[..., 1] ** 2 + 1e-30)


def ring_profile_smooth(x, values, radii, sigma, weights=None):
    """Gaussian-kernel ring mean of ``values`` (n,) at plan ``radii`` (k,); JAX, m units.

    profile(r_k) = sum_i w_i K(r_i - r_k) v_i / sum_i w_i K(r_i - r_k),
    K(s) = exp(-s^2 / (2 sigma^2)); ``weights`` default 1 (use nodal areas).
    """
    r = _plan_r(x)
    w = jnp.ones_like(r) if weights is None else weights
    K = jnp.exp(-0.5 * ((r[None, :] - jnp.asarray(radii)[:, None]) / sigma) ** 2) * w[None, :]
    return jnp.sum(K * values[None, :], axis=1) / (jnp.sum(K, axis=1) + 1e-300)


#: the differentiable ring baseline's grid: RING_GRID points uniform in u = r / (r + L)
RING_GRID = 2048
RING_GRID_L_M = 0.2


def _bspline_weights(c):
    """Cubic B-spline weights (n, 4) and first grid index (n,) at grid coordinates ``c``."""
    i = jnp.floor(c)
    f = c - i
    w = jnp.stack([(1 - f) ** 3, 3 * f ** 3 - 6 * f ** 2 + 4,
                   -3 * f ** 3 + 3 * f ** 2 + 3 * f + 1, f ** 3], axis=-1) / 6.0
    return w, i.astype(jnp.int32) - 1


def _baseline_at_nodes(r, delta, w, sigma):
    """Gaussian ring mean of ``delta`` (n,) or (n, k) (weights ``w`` (n,)) at the nodes'
    radii ``r`` (n,), same shape as ``delta``; O(n + grid^2)."""
    L, du = RING_GRID_L_M, 1.0 / (RING_GRID - 4)
    # grid coordinate; two points below u = 0, so that every node's 4 weights fall on it
    bw, i0 = _bspline_weights(r / (r + L) / du + 2.0)
    idx = i0[:, None] + jnp.arange(4)[None, :]
    v = delta.reshape(delta.shape[0], -1)
    grid_w = jnp.zeros(RING_GRID).at[idx].add(bw * w[:, None])
    grid_wd = jnp.zeros((RING_GRID, v.shape[1])).at[idx].add(
        (bw * w[:, None])[:, :, None] * v[:, None, :])
    u = (np.arange(RING_GRID) - 2.0) * du
    g = jnp.asarray(np.where(u < 1.0, L * u / np.maximum(1.0 - u, 1e-12), 1e3))
    G = jnp.exp(-0.5 * ((g[:, None] - g[None, :]) / sigma) ** 2)
    num, den = G @ grid_wd, G @ grid_w
    mean = jnp.einsum("nj,njk->nk", bw, num[idx]) / jnp.sum(bw * den[idx], axis=1)[:, None]
    return mean.reshape(delta.shape)


def fold_measure(x, mold, node_area, sigma: float = 0.01, t=1.0):
    """Differentiable RMS out-of-surface deviation (m) of wall+flange nodes (see module).

    ``x`` (n, 3), ``node_area`` (n,) m^2, ``sigma`` the ring-kernel width (m). Cost and
    memory linear in n (the ring mean is taken on a radial grid, see the module).
    """
    r = _plan_r(x)
    delta = surface_deviation(x, mold, t)
    r_pole, _ = region_radii(mold)
    # smooth mask of the wall+flange (r >= r_pole), 2 mm transition
    m = 1.0 / (1.0 + jnp.exp(-(r - r_pole) / 2e-3))
    w = node_area * m
    b = _baseline_at_nodes(r, delta, w, sigma)
    return jnp.sqrt(jnp.sum(w * (delta - b) ** 2) / jnp.sum(w))


def fold_bending_energy(x, mold, mesh, material, t=1.0, sigma: float = 0.01):
    """Bending energy (J) stored in the folds of wall and flange (see module); scalar.

    ``x`` (n, 3) m in the mould frame, ``mesh`` a :class:`~jaxtex.sheet.mesh.SheetMesh`,
    ``material`` its :class:`~jaxtex.sheet.material.SheetMaterial` (D in N*m; a scalar
    yarn angle), ``sigma`` the width (m) of the ring means, as in :func:`fold_measure`.
    """
    eye = jnp.eye(2)
    K = jax.vmap(curvature, in_axes=(0, 0, None))(x[mesh.bend_conn], mesh.bend_G, eye)
    Xc = jnp.mean(mesh.X[mesh.tris], axis=1)
    R0 = jnp.sqrt(jnp.sum(Xc ** 2, axis=1) + 1e-30)
    c, s = Xc[:, 0] / R0, Xc[:, 1] / R0
    Q = jnp.stack([jnp.stack([c, -s], -1), jnp.stack([s, c], -1)], -2)  # (t, 2, 2) [e_r e_t]
    P = jnp.einsum("tji,tjk,tkl->til", Q, K, Q)  # polar components
    w = mesh.area
    # the three components' ring means in one pass
    dP = P - _baseline_at_nodes(R0, P.reshape(-1, 4), w, sigma).reshape(P.shape)
    Rm = rotation(material.cut_angle_rad)
    dK = jnp.einsum("ij,tjk,tkl,tml,mn->tin", Rm.T, Q, dP, Q, Rm)  # material axes
    k = jnp.stack([dK[:, 0, 0], dK[:, 1, 1], 2.0 * dK[:, 0, 1]], -1)
    r = _plan_r(jnp.mean(x[mesh.tris], axis=1))
    r_pole, _ = region_radii(mold)
    m = 1.0 / (1.0 + jnp.exp(-(r - r_pole) / 2e-3))
    return jnp.sum(m * w * 0.5 * jnp.einsum("ti,tij,tj->t", k, material.D, k))


def ring_profile(x, *, bin_m: float = 0.005, r_max: float | None = None):
    """Host ring-averaged height: (r_centres (k,), mean z (k,), count (k,)); NaN if empty."""
    x = np.asarray(x)
    r = np.hypot(x[:, 0], x[:, 1])
    rm = float(r.max()) if r_max is None else r_max
    edges = np.arange(0.0, rm + bin_m, bin_m)
    idx = np.clip(np.digitize(r, edges) - 1, 0, len(edges) - 2)
    cnt = np.bincount(idx, minlength=len(edges) - 1)
    s = np.bincount(idx, weights=x[:, 2], minlength=len(edges) - 1)
    with np.errstate(invalid="ignore", divide="ignore"):
        z = np.where(cnt > 0, s / np.maximum(cnt, 1), np.nan)
    return 0.5 * (edges[:-1] + edges[1:]), z, cnt


def _runs(sig, covered, thr, wrap):
    """Runs of ``sig`` above thr (hysteresis thr/2) over covered bins: lists of bins."""
    n = len(sig)
    if not covered.any():
        return []
    if wrap:
        # start the scan at a bin that is covered and below thr/2 (if any)
        low = np.where(covered & (sig < 0.5 * thr))[0]
        start = int(low[0]) if len(low) else 0
    else:
        # start at an uncovered bin, so that an arc across theta = +-pi stays one arc
        start = int(np.where(~covered)[0][0])
    order = (np.arange(n) + start) % n
    runs, current = [], None
    for k in order:
        if not covered[k]:
            current = None
            continue
        if current is None and sig[k] > thr:
            current = [int(k)]
            runs.append(current)
        elif current is not None:
            if sig[k] < 0.5 * thr:
                current = None
            else:
                current.append(int(k))
    return runs


def _ring_signal(r, theta, dev, rk, width, n_bins):
    """(selection, bin of each selected node, per-bin max amplitude, covered, wrap) of the
    ring at radius ``rk``, or None where it holds fewer than 8 nodes."""
    sel = np.abs(r - rk) <= 0.5 * width
    if sel.sum() < 8:
        return None
    bins = ((theta[sel] + np.pi) / (2 * np.pi) * n_bins).astype(int) % n_bins
    sig = np.full(n_bins, -np.inf)
    np.maximum.at(sig, bins, dev[sel])  # dev: the amplitude above the ring baseline
    covered = np.isfinite(sig)
    # single empty bins inside covered arcs: fill from neighbours (uneven density)
    gap = ~covered & np.roll(covered, 1) & np.roll(covered, -1)
    sig[gap] = np.maximum(np.roll(sig, 1)[gap], np.roll(sig, -1)[gap])
    covered = covered | gap
    return sel, bins, np.where(covered, sig, 0.0), covered, bool(covered.all())


def _ring_counts(r, theta, dev, radii, width, n_bins, thr):
    counts = []
    for rk in radii:
        ring = _ring_signal(r, theta, dev, rk, width, n_bins)
        counts.append(0 if ring is None else len(_runs(ring[2], ring[3], thr, ring[4])))
    return counts


def _fold_field(x, mold, t, element_m, ring_width, n_bins, n_rings) -> dict:
    """Per-node plan radius, azimuth, deviation and fold amplitude (deviation above the
    counting baseline), the regions' radii and the counting rings of ``x`` (n, 3)."""
    dev = np.asarray(surface_deviation(jnp.asarray(x), mold, t))
    r = np.hypot(x[:, 0], x[:, 1])
    theta = np.arctan2(x[:, 1], x[:, 0])
    r_pole, r_fl = region_radii(mold)
    h = element_m if element_m is not None else _typical_spacing(x)
    width = ring_width if ring_width is not None else max(1.5 * h, 0.004)
    # counting baseline per node: 20th percentile of delta in radial bins of one element,
    # linearly interpolated in r (removes the axisymmetric part, incl. radial gradients)
    bw = max(h, 1e-3)
    rb = np.arange(0.0, r.max() + bw, bw)
    idx = np.clip(np.digitize(r, rb) - 1, 0, len(rb) - 1)
    cen, val = [], []
    for k in np.unique(idx):
        s = idx == k
        cen.append(float(np.mean(r[s])))
        val.append(float(np.percentile(dev[s], 20.0)))
    base = np.interp(r, np.asarray(cen), np.asarray(val))
    # flange rings: from just outside the fillet to where the material covers <half a ring
    r_edge = _coverage_radius(r, theta, n_bins, 0.5)
    lo_f = r_fl + width
    fl_radii = (np.linspace(lo_f, r_edge - width, n_rings) if r_edge - width > lo_f
                else np.array([]))
    wall_radii = np.linspace(r_pole + width, r_fl - width, n_rings) if r_fl - width > r_pole \
        + width else np.array([])
    return {"r": r, "theta": theta, "dev": dev, "amp": dev - base, "h": h, "width": width,
            "r_pole": r_pole, "r_flange": r_fl, "r_edge": r_edge, "flange_radii": fl_radii,
            "wall_radii": wall_radii}


def _crest_azimuth(theta, amp, floor):
    """Amplitude-weighted circular mean azimuth (rad) of nodes above ``floor``."""
    w = np.maximum(amp - floor, 0.0)
    return float(np.angle(np.sum(w * np.exp(1j * theta))))


def fold_list(x, mold, *, t: float = 1.0, threshold_m: float = 1e-3,
              ring_width: float | None = None, n_rings: int = 5, n_bins: int = 120,
              element_m: float | None = None) -> list[dict]:
    """Each fold as an engineer would measure it on a scan (host; ``x`` (n, 3) m).

    The folds are the runs above ``threshold_m`` (hysteresis threshold/2) on one counting
    ring (rings as in :func:`wrinkle_metrics`): in the region whose median count is
    ``fold_count``, the ring with that count nearest the region's middle. Per fold:
    ``region`` and ``ring_radius_m``;
    ``azimuth_deg`` of its crest (amplitude-weighted circular mean of the run's nodes
    above threshold/2; 0 = +x, counter-clockwise); ``amplitude_m`` (largest amplitude
    above the counting baseline); ``width_m`` (arc length of the run on the ring);
    ``wavelength_m`` (mean crest-to-crest arc length to its neighbours on the ring; None
    for a lone fold); ``orientation_deg``, the angle of the crest line to the radial
    direction in plan, atan(r dtheta/dr) of a straight-line fit of the crest azimuth
    over the rings where the fold is found (0 = a radial fold, > 0 leaning
    counter-clockwise outward; None where it is found on one ring only).
    """
    x = np.asarray(x, dtype=np.float64)
    f = _fold_field(x, mold, t, element_m, ring_width, n_bins, n_rings)
    r, theta, amp = f["r"], f["theta"], f["amp"]
    # the region and ring that fold_count reports: the region with more folds (median
    # over its rings), the ring with the median count nearest the region's middle
    best = None
    for region, radii in (("flange", f["flange_radii"]), ("wall", f["wall_radii"])):
        if len(radii):
            counts = _ring_counts(r, theta, amp, radii, f["width"], n_bins, threshold_m)
            med = int(np.median(counts))
            if best is None or med > best[2]:
                best = (region, radii, med, counts)
    if best is None:
        return []
    region, radii, med, counts = best

    def crests(rk):
        ring = _ring_signal(r, theta, amp, rk, f["width"], n_bins)
        if ring is None:
            return []
        sel, bins, sig, covered, wrap = ring
        out = []
        for run in _runs(sig, covered, threshold_m, wrap):
            on = sel.copy()
            on[sel] = np.isin(bins, run)
            # every run holds a bin with nodes above threshold (a gap-filled bin copies
            # a neighbour of the same arc, which the scan keeps in the same run)
            out.append({"azimuth": _crest_azimuth(theta[on], amp[on], 0.5 * threshold_m),
                        "amplitude_m": float(amp[on].max()),
                        "width_m": float(len(run) * 2 * np.pi / n_bins * rk)})
        return out

    at_median = [k for k, c in enumerate(counts) if c == med] or [len(radii) // 2]
    mid = min(at_median, key=lambda k: abs(k - (len(radii) - 1) / 2))
    r_mid = float(radii[mid])
    folds = crests(r_mid)
    others = [(float(rk), crests(rk)) for k, rk in enumerate(radii) if k != mid]
    az = np.array([c["azimuth"] for c in folds])
    out = []
    for i, c in enumerate(folds):
        if len(folds) > 1:
            gaps = np.abs(np.angle(np.exp(1j * (np.delete(az, i) - az[i]))))
            near = np.sort(gaps)[:2]
            wavelength = float(np.mean(near) * r_mid)
            half = 0.5 * float(near[0])
        else:
            wavelength, half = None, np.pi / 2
        # the same crest on the other rings: the nearest one within half the spacing
        pts = [(r_mid, 0.0)]
        for rk, cs in others:
            if cs:
                d = [float(np.angle(np.exp(1j * (o["azimuth"] - c["azimuth"])))) for o in cs]
                k = int(np.argmin(np.abs(d)))
                if abs(d[k]) < half:
                    pts.append((rk, d[k]))
        orientation = None
        if len(pts) >= 2:
            rr, dth = np.array(pts).T
            slope = np.polyfit(rr, dth, 1)[0]
            orientation = float(np.degrees(np.arctan(r_mid * slope)))
        out.append({"region": region, "ring_radius_m": r_mid,
                    "azimuth_deg": float(np.degrees(c["azimuth"])),
                    "amplitude_m": c["amplitude_m"], "width_m": c["width_m"],
                    "wavelength_m": wavelength, "orientation_deg": orientation})
    return out


def wrinkle_metrics(x, mold, *, t: float = 1.0, threshold_m: float = 1e-3,
                    ring_width: float | None = None, n_rings: int = 5, n_bins: int = 120,
                    n_sectors: int = 8, element_m: float | None = None) -> dict:
    """Host-side fold statistics of a formed state ``x`` (n, 3) in m (see module docstring).

    Returns a dict: fold_count, fold_count_flange, fold_count_wall, ring counts and radii,
    max_fold_amplitude_m, sector_amplitude_m (n_sectors,), region amplitudes, and the
    ring-averaged height profile.
    """
    x = np.asarray(x, dtype=np.float64)
    f = _fold_field(x, mold, t, element_m, ring_width, n_bins, n_rings)
    r, theta, amp, dev, h = f["r"], f["theta"], f["amp"], f["dev"], f["h"]
    r_pole, r_fl, width, r_edge = f["r_pole"], f["r_flange"], f["width"], f["r_edge"]
    fl_radii, wall_radii = f["flange_radii"], f["wall_radii"]
    c_fl = _ring_counts(r, theta, amp, fl_radii, width, n_bins, threshold_m)
    c_wall = _ring_counts(r, theta, amp, wall_radii, width, n_bins, threshold_m)
    n_fl = int(np.median(c_fl)) if len(c_fl) else 0
    n_wall = int(np.median(c_wall)) if len(c_wall) else 0
    outer = r >= r_pole
    wall = outer & (r < r_fl)
    flange = r >= r_fl
    sec_w = 2 * np.pi / n_sectors
    sec = np.floor(((theta + 0.5 * sec_w) % (2 * np.pi)) / sec_w).astype(int) % n_sectors
    sector_amp = [float(amp[outer & (sec == k)].max()) if np.any(outer & (sec == k)) else 0.0
                  for k in range(n_sectors)]
    rc, zc, cnt = ring_profile(x, bin_m=max(h, 0.005))
    return {
        "fold_count": int(max(n_fl, n_wall)),
        "fold_count_flange": n_fl,
        "fold_count_wall": n_wall,
        "ring_counts_flange": [int(c) for c in c_fl],
        "ring_radii_flange_m": [float(v) for v in fl_radii],
        "ring_counts_wall": [int(c) for c in c_wall],
        "ring_radii_wall_m": [float(v) for v in wall_radii],
        "threshold_m": float(threshold_m),
        "max_fold_amplitude_m": float(amp[outer].max()) if outer.any() else 0.0,
        "max_fold_amplitude_flange_m": float(amp[flange].max()) if flange.any() else 0.0,
        "max_fold_amplitude_wall_m": float(amp[wall].max()) if wall.any() else 0.0,
        "sector_amplitude_m": sector_amp,
        "max_deviation_m": float(dev[outer].max()) if outer.any() else 0.0,
        "draw_in_radius_min_m": float(r_edge),
        "ring_profile": {"r_m": [float(v) for v in rc],
                         "mean_z_m": [None if not np.isfinite(v) else float(v) for v in zc],
                         "count": [int(v) for v in cnt]},
    }


def _typical_spacing(x):
    n = x.shape[0]
    span = max(np.ptp(x[:, 0]), np.ptp(x[:, 1]), 1e-6)
    return span / max(math.sqrt(n) - 1, 1.0)


def _coverage_radius(r, theta, n_bins, frac):
    """Largest radius at which the material still covers ``frac`` of the angles."""
    bins = ((theta + np.pi) / (2 * np.pi) * n_bins).astype(int) % n_bins
    rmax = np.zeros(n_bins)
    np.maximum.at(rmax, bins, r)
    return float(np.quantile(rmax, 1.0 - frac))
