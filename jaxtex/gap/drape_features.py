r"""Fold-phase-robust features of a formed drape, from a point cloud in the mould frame.

Fold *positions* are set by imperfections (two nominal drapes a 0.2 mm imperfection
apart differ point by point as much as a real effect); what an effect changes, and an
imperfection barely does, is computed here the same way from a simulated state and from
a scan: no mesh correspondence, holes left as holes, uneven density weighted out.

**Clouds** (:class:`Cloud`): points (m, 3) in m with a weight per point, the plan area
(m^2) the point stands for. A simulated state becomes a cloud by sampling every formed
triangle on a regular barycentric lattice (:func:`mesh_cloud`, weight = the triangle's
plan area over its points); a scan by its points with weight pi rho^2 / (points within
plan radius rho), the inverse local density (:func:`scan_cloud`): a patch scanned twice
as densely has twice the points at half the weight each.

**Features** on a :class:`FeatureGrid` (fixed per case by the mould, the specimen side and
the nominal drape, then used unchanged for every cloud):

* the draw-in by azimuth bin (n_azimuth bins), the smallest over the bin's points of the
  flat square's outline radius at the point's azimuth
  (:func:`jaxtex.metrics.outline.square_outline`) minus the point's plan radius: the
  draw-in of the outermost point. Per point, because within a bin the square's edge
  slopes (the bin's largest radius would be a corner statistic that depends on the
  point density, which differs between a scan and a simulation); no median of the k
  outermost, for the same reason (a scan's stray points beyond the edge are removed
  before, :func:`jaxtex.gap.scan.reject_outliers`). An isolated spike against its
  neighbours (a hole at the edge) is dropped (NaN). The least-squares mean and first
  harmonic a + b cos + c sin are split off: ``draw_in_mean`` (1,) m = a,
  ``draw_in_drift`` (1,) m = sqrt(b^2 + c^2) (phase-free: on a spherical punch in a
  concentric cavity a frictionless sheet's sideways drift is a near-zero-energy mode,
  set by the imperfection: two nominal seeds drifted 20 mm apart), and of the rest only
  ``draw_in_harmonics`` (6,) m, the cos and sin coefficients of orders
  :data:`DRAW_IN_ORDERS` = 2 (warp against weft), 4 (the corners; a turn moves them into
  the sine) and 8: the higher orders follow where the folds meet the cut edge (measured:
  +-10 mm per bin between nominal seeds at 10 mm elements), which is fold phase, not an
  effect;
* ``height`` (k,) m: the weighted mean height z on rings of plan radius (boxcar rings,
  width = spacing), the ring-averaged profile;
* ``fold_amplitude`` (f,) m and ``fold_number`` (f,) folds per turn: on rings of the wall
  and flange, the deviation delta from the die surface (``mold.reference_sdf``) minus its
  ring mean, Fourier-analysed in azimuth with the weights
  (:func:`jaxtex.metrics.spectrum.azimuthal_spectrum`, m = 0..40): the equivalent
  sinusoid's amplitude 2 sqrt(sum_{m>=1} P_m) and the power centroid sum m P_m / sum P_m
  (N sinusoidal folds of height h give N and h; a rotation of the pattern changes
  neither);
* ``spectrum_m1``, ``spectrum_m2``, ``spectrum_m4`` (f,) m: 2 sqrt(P_m) of the same rings,
  the low orders an off-centre placement (m = 1), a warp/weft imbalance (m = 2) and the
  square's corners (m = 4) drive, phase-free.

A ring whose points cover fewer than :data:`MIN_COVERAGE` (half) of 36 azimuth sectors
(the corners beyond the drawn-in edge, a large hole) gives NaN for that ring: a hole stays a
hole and is never filled. The features flatten into one vector (:func:`feature_vector`)
with a name, a unit and a region (spec: pole / wall / flange by the feature's radius)
per entry.
"""

from __future__ import annotations

import dataclasses
import math

import jax.numpy as jnp
import numpy as np

from jaxtex._types import Array, Float
from jaxtex.metrics.outline import square_outline
from jaxtex.metrics.spectrum import spectrum_summary
from jaxtex.metrics.wrinkles import region_radii

MIN_COVERAGE = 0.5
N_SECTORS = 36
M_MAX = 40
#: azimuthal orders of the draw-in kept as features (cos, sin each): m = 2 the warp / weft
#: difference, m = 4 the square's corners (its sine: a turn), m = 8 their shape
DRAW_IN_ORDERS = (2, 4, 8)
BLOCKS = ("draw_in_harmonics", "draw_in_mean", "draw_in_drift", "height",
          "fold_amplitude",
          "fold_number", "spectrum_m1", "spectrum_m2", "spectrum_m4")
UNITS = {"fold_number": "folds per turn"}


@dataclasses.dataclass(frozen=True)
class Cloud:
    """Points (m, 3) m in the mould frame, the plan area (m,) m^2 each stands for and,
    for a simulated surface, unit normals (m, 3) (None for a scan)."""

    points: np.ndarray
    weight: np.ndarray
    normals: np.ndarray | None = None


@dataclasses.dataclass(frozen=True)
class FeatureGrid:
    """Where the features are taken (m): specimen side, the region radii of the spec,
    azimuth bins, the height rings and the fold rings (centres; width = spacing)."""

    side_m: float
    r_pole_m: float
    r_flange_m: float
    n_azimuth: int
    height_radii_m: np.ndarray
    fold_radii_m: np.ndarray
    ring_width_m: float

    def region_of(self, r: float) -> str:
        return "pole" if r < self.r_pole_m else ("wall" if r < self.r_flange_m else "flange")


def feature_grid(mold, side_m: float, r_out_m: float, *, ring_m: float = 0.01,
                 n_azimuth: int = 36) -> FeatureGrid:
    """The grid of a case: height rings every ``ring_m`` from the axis and fold rings
    every ``ring_m`` from the wall (0.5 punch radius) out to ``r_out_m`` (m; the
    smallest formed outline radius of the nominal drape, so every ring is covered all
    the way round by a nominal specimen)."""
    r_pole, r_fl = region_radii(mold)
    hr = np.arange(0.5 * ring_m, r_out_m - 0.5 * ring_m + 1e-12, ring_m)
    fr = np.arange(r_pole + 0.5 * ring_m, r_out_m - 0.5 * ring_m + 1e-12, ring_m)
    return FeatureGrid(float(side_m), float(r_pole), float(r_fl), int(n_azimuth),
                       hr, fr, float(ring_m))


# ----------------------------------------------------------------- clouds


def barycentric_lattice(x, tris, spacing_m: float) -> np.ndarray:
    """Barycentric coordinates (p, 3) of the points :func:`mesh_cloud` samples on every
    triangle: a regular lattice with about ``spacing_m`` between points along the
    median edge of the mesh ``x`` (n, 3) m, ``tris`` (t, 3)."""
    x, tris = np.asarray(x, float), np.asarray(tris, int)
    edge = float(np.median(np.linalg.norm(x[tris[:, 1]] - x[tris[:, 0]], axis=1)))
    n = max(1, math.ceil(edge / spacing_m))
    return np.array([(i, j, n - i - j) for i in range(n + 1) for j in range(n + 1 - i)],
                    float) / n


def mesh_cloud(x: Float[Array, "n 3"], tris, *, spacing_m: float = 2e-3) -> Cloud:
    """A formed triangle mesh ``x`` (n, 3) m, ``tris`` (t, 3) as a cloud: each triangle
    sampled on a barycentric lattice with about ``spacing_m`` between points, each point
    weighted by the triangle's plan area over its points."""
    x = np.asarray(x, float)
    tris = np.asarray(tris, int)
    a, b, c = x[tris[:, 0]], x[tris[:, 1]], x[tris[:, 2]]
    lam = barycentric_lattice(x, tris, spacing_m)                        # (p, 3)
    pts = (lam[:, 0, None, None] * a[None] + lam[:, 1, None, None] * b[None]
           + lam[:, 2, None, None] * c[None])                            # (p, t, 3)
    e1, e2 = b - a, c - a
    plan = 0.5 * np.abs(e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0])
    w = np.broadcast_to(plan[None] / len(lam), pts.shape[:2])
    nrm = np.cross(e1, e2)
    nrm = nrm / np.maximum(np.linalg.norm(nrm, axis=1, keepdims=True), 1e-300)
    nrm = np.where(nrm[:, 2:3] < 0, -nrm, nrm)  # upward: the side a scanner sees
    return Cloud(pts.reshape(-1, 3), np.ascontiguousarray(w).reshape(-1),
                 np.broadcast_to(nrm[None], pts.shape).reshape(-1, 3))


def scan_cloud(points: Float[Array, "m 3"], *, cell_m: float = 5e-3) -> Cloud:
    """A scan's points (m, 3) m with inverse-density weights: the plan area of a
    ``cell_m`` square cell over the number of points in it (module docstring)."""
    p = np.asarray(points, float)
    ij = np.floor(p[:, :2] / cell_m).astype(np.int64)
    _, inv, cnt = np.unique(ij, axis=0, return_inverse=True, return_counts=True)
    return Cloud(p, cell_m**2 / cnt[inv.reshape(-1)].astype(float))


# ----------------------------------------------------------------- features


def _coverage(theta, w) -> float:
    if theta.size == 0:
        return 0.0
    s = np.floor(np.mod(theta, 2 * math.pi) / (2 * math.pi) * N_SECTORS).astype(int)
    covered = np.bincount(s % N_SECTORS, weights=w, minlength=N_SECTORS) > 0
    return float(covered.mean())


def _despike(v: np.ndarray, k: float = 5.0) -> np.ndarray:
    """NaN where a periodic profile jumps from the median of its 4 neighbours by more
    than k robust scales (and 2 mm): a hole at the edge, not a draw-in."""
    nb = np.stack([np.roll(v, s) for s in (-2, -1, 1, 2)])
    med = np.nanmedian(nb, axis=0)
    d = v - med
    s = 1.4826 * np.nanmedian(np.abs(d - np.nanmedian(d))) + 1e-12
    out = v.copy()
    out[np.abs(d) > max(k * s, 2e-3)] = np.nan
    return out


def drape_features(cloud: Cloud, grid: FeatureGrid, mold) -> dict:
    """The feature blocks of ``cloud`` on ``grid`` (module docstring): dict block ->
    (len,) array, NaN where a ring or bin has no (or too little) data. Host numpy."""
    p, w = cloud.points, cloud.weight
    r = np.hypot(p[:, 0], p[:, 1])
    th = np.arctan2(p[:, 1], p[:, 0])
    # each point's draw-in against the flat square along its own azimuth; a bin's is
    # its outermost point's (the square's edge slopes within a bin: the bin's largest
    # radius would be a corner statistic that depends on the point density)
    d_pt = square_outline(grid.side_m, th) - r
    b = np.minimum((np.mod(th, 2 * math.pi) / (2 * math.pi) * grid.n_azimuth).astype(int),
                   grid.n_azimuth - 1)
    din = np.full(grid.n_azimuth, np.inf)
    np.minimum.at(din, b, d_pt)
    din[~np.isfinite(din)] = np.nan
    din = _despike(din)
    # split off the mean and the first harmonic (a drift of the whole sheet): on a
    # spherical punch in a concentric cavity a frictionless sheet's sideways drift is a
    # near-zero-energy mode that an imperfection sets; the rest of the outline is not
    az = (np.arange(grid.n_azimuth) + 0.5) * 2 * math.pi / grid.n_azimuth
    ok = np.isfinite(din)
    B = np.stack([np.ones_like(az), np.cos(az), np.sin(az)], axis=1)
    coef = np.linalg.lstsq(B[ok], din[ok], rcond=None)[0] if ok.sum() >= 6 else \
        np.full(3, np.nan)
    # the rest by its low orders only: above m = 8 the outline follows where the folds
    # meet the edge (measured: +-10 mm per bin between nominal seeds), not the effect
    H = np.stack([f(m * az) for m in DRAW_IN_ORDERS for f in (np.cos, np.sin)], axis=1)
    if ok.sum() >= 6 + H.shape[1]:
        harm = np.linalg.lstsq(np.concatenate([B, H], axis=1)[ok], din[ok],
                               rcond=None)[0][3:]
    else:
        harm = np.full(H.shape[1], np.nan)
    out = {"draw_in_harmonics": harm, "draw_in_mean": np.array([coef[0]]),
           "draw_in_drift": np.array([math.hypot(coef[1], coef[2])])}
    half = 0.5 * grid.ring_width_m
    hz = np.full(len(grid.height_radii_m), np.nan)
    for k, rk in enumerate(grid.height_radii_m):
        sel = np.abs(r - rk) < half
        if _coverage(th[sel], w[sel]) >= MIN_COVERAGE:
            hz[k] = float(np.sum(w[sel] * p[sel, 2]) / np.sum(w[sel]))
    out["height"] = hz
    delta = np.asarray(mold.reference_sdf(jnp.asarray(p), 1.0))
    nf = len(grid.fold_radii_m)
    blocks = {b: np.full(nf, np.nan) for b in BLOCKS[4:]}  # the fold blocks
    for k, rk in enumerate(grid.fold_radii_m):
        sel = np.abs(r - rk) < half
        if _coverage(th[sel], w[sel]) < MIN_COVERAGE:
            continue
        d = delta[sel]
        ws = w[sel]
        d = d - np.sum(ws * d) / np.sum(ws)  # the ring mean is the profile, not a fold
        # the weighted azimuthal Fourier coefficients of azimuthal_spectrum, in numpy
        c = (ws * d) @ np.exp(-1j * np.outer(th[sel], np.arange(M_MAX + 1))) / np.sum(ws)
        Pn = np.abs(c) ** 2
        s = spectrum_summary(Pn[None])
        blocks["fold_amplitude"][k] = float(s["amplitude_m"][0])
        blocks["fold_number"][k] = float(s["fold_number"][0])
        for m in (1, 2, 4):
            blocks[f"spectrum_m{m}"][k] = 2.0 * math.sqrt(float(Pn[m]))
    out.update(blocks)
    return out


@dataclasses.dataclass(frozen=True)
class FeatureLayout:
    """Per entry of the flat feature vector: block name, unit, radius (m), region."""

    block: tuple
    unit: tuple
    radius_m: np.ndarray
    region: tuple

    @property
    def length_mask(self) -> np.ndarray:
        """Entries in m (the gap measure's units)."""
        return np.array([u == "m" for u in self.unit])


def feature_layout(grid: FeatureGrid, r_outline_m: np.ndarray) -> FeatureLayout:
    """The layout of :func:`feature_vector` on ``grid``; ``r_outline_m`` (n_azimuth,) the
    nominal outline radius of each draw-in bin (its region)."""
    block, radius = [], []
    for b in BLOCKS:
        r_med = float(np.nanmedian(r_outline_m))
        rr = ([r_med] * 2 * len(DRAW_IN_ORDERS) if b == "draw_in_harmonics" else
              [r_med] if b.startswith("draw_in_") else
              grid.height_radii_m if b == "height" else grid.fold_radii_m)
        block += [b] * len(rr)
        radius += list(np.asarray(rr, float))
    radius = np.asarray(radius)
    return FeatureLayout(tuple(block), tuple(UNITS.get(b, "m") for b in block), radius,
                         tuple(grid.region_of(float(v)) for v in radius))


def feature_vector(features: dict) -> np.ndarray:
    """The blocks of :func:`drape_features` concatenated in :data:`BLOCKS` order."""
    return np.concatenate([np.asarray(features[b], float) for b in BLOCKS])
