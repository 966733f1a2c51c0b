"""Measurement model of a shear-frame curve: resampling on shear-angle bins and a noise
estimate taken from the curve itself.

A measured ``shear.csv`` has load-cell noise and an uneven sampling rate. The diagnosis
compares simulation and measurement on a fixed grid of frame shear angles
(:data:`GRID_DEG`: bin centres 0.5, 1.5, ..., 69.5 deg, 1 deg wide), so that every
case has the same feature vector and the fit kernels compile once:

* **noise** sigma (in the curve's force unit): every interior sample is compared with the
  straight line through its two neighbours, r_i = y_i - (w y_{i-1} + (1 - w) y_{i+1})
  with w = (x_{i+1} - x_i) / (x_{i+1} - x_{i-1}); for independent noise
  Var r_i = sigma^2 (1 + w^2 + (1 - w)^2), so sigma = 1.4826 MAD(r_i / sqrt(1 + w^2 +
  (1 - w)^2)) (robust to outliers; the curve's own curvature adds ~h^2 y''/8, negligible
  at the sampling of a test machine);
* **bin values**: the least-squares line through the samples of a bin evaluated at its
  centre (a plain mean would be biased by uneven sampling on a sloped curve), with
  standard error sigma sqrt(1/n + (c - xbar)^2 / Sxx); a bin with fewer than 3 samples
  is a hole (masked), unless the curve is sparse (fewer than 3 samples in most bins,
  e.g. a curve read from a figure every 5 deg: then each bin holding a sample gets the
  curve interpolated to its centre, with the full sigma, and the others are masked);
* bins outside the measured range are masked.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from jaxtex.errors import JaxtexError

GRID_DEG = np.arange(0.5, 70.0, 1.0)
"""Centres (deg) of the 1-deg shear-angle bins every curve is compared on."""

MIN_PER_BIN = 3


@dataclasses.dataclass(frozen=True)
class ShearData:
    """A curve on the angle grid: ``gamma_rad`` (k,) bin centres, ``value`` (k,) the
    measured force there (``unit``: "N", crosshead force, or "N/m", the Cao 2008
    normalised shear force), ``sigma`` (k,) its standard error, ``mask`` (k,) bool where
    measured; ``noise`` the per-sample noise estimate; the frame (m) it was measured on;
    ``name`` of the case."""

    gamma_rad: np.ndarray
    value: np.ndarray
    sigma: np.ndarray
    mask: np.ndarray
    noise: float
    frame_side_m: float
    fabric_side_m: float
    unit: str = "N"
    name: str = ""

    @property
    def gamma_deg(self) -> np.ndarray:
        return np.degrees(self.gamma_rad)


def noise_estimate(x, y) -> float:
    """Robust per-sample noise sigma of samples ``y`` at sorted abscissae ``x`` (module
    docstring); 0 for fewer than 3 samples."""
    x, y = np.asarray(x, float), np.asarray(y, float)
    if x.size < 3:
        return 0.0
    dx = x[2:] - x[:-2]
    ok = dx > 0
    w = np.where(ok, (x[2:] - x[1:-1]) / np.where(ok, dx, 1.0), 0.5)
    r = (y[1:-1] - (w * y[:-2] + (1.0 - w) * y[2:])) / np.sqrt(1.0 + w**2 + (1.0 - w)**2)
    r = r[ok]
    if r.size == 0:
        return 0.0
    return float(1.4826 * np.median(np.abs(r - np.median(r))))


def bin_curve(gamma_rad, y, *, noise: float | None = None):
    """(value, sigma, mask, noise) of samples ``y`` at angles ``gamma_rad`` on
    :data:`GRID_DEG` (module docstring)."""
    g = np.degrees(np.asarray(gamma_rad, float))
    y = np.asarray(y, float)
    order = np.argsort(g, kind="stable")
    g, y = g[order], y[order]
    sig = noise_estimate(g, y) if noise is None else float(noise)
    k = GRID_DEG.size
    value, sigma, mask = np.zeros(k), np.ones(k), np.zeros(k, bool)
    idx = np.floor(g).astype(int)
    counts = np.bincount(np.clip(idx, 0, k - 1)[(idx >= 0) & (idx < k)], minlength=k)
    inside = (GRID_DEG >= g.min()) & (GRID_DEG <= g.max())
    sparse = np.median(counts[inside]) < MIN_PER_BIN if inside.any() else True
    if sparse:
        # one feature per sampled bin (interpolated to its centre): interpolating every
        # bin would count each sample several times
        hit = np.unique(idx[(idx >= 0) & (idx < k)])
        value[hit] = np.interp(GRID_DEG[hit], g, y)
        sigma[hit] = sig
        mask[hit] = True
        return value, sigma, mask, sig
    for b in range(k):
        sel = idx == b
        n = int(sel.sum())
        if n < MIN_PER_BIN:
            continue
        xb, yb = g[sel], y[sel]
        xm = xb.mean()
        sxx = float(np.sum((xb - xm) ** 2))
        c = GRID_DEG[b]
        if sxx > 0:
            slope = float(np.sum((xb - xm) * (yb - yb.mean())) / sxx)
            value[b] = yb.mean() + slope * (c - xm)
            sigma[b] = sig * math.sqrt(1.0 / n + (c - xm) ** 2 / sxx)
        else:
            value[b], sigma[b] = yb.mean(), sig / math.sqrt(n)
        mask[b] = True
    return value, sigma, mask, sig


def shear_data_from_curve(curve, frame_side_m: float, fabric_side_m: float,
                          name: str = "") -> ShearData:
    """A measured :class:`~jaxtex.io.curve.ShearCurve` (crosshead travel m, force N) of a
    frame of pin-to-pin side ``frame_side_m`` on the angle grid."""
    from jaxtex.scenes.shear_frame import shear_angle

    d = np.asarray(curve.displacement_m, float)
    c = (math.sqrt(2.0) * frame_side_m + d) / (2.0 * frame_side_m)
    if np.any(c > 1.0) or np.any(c < 0.5):
        src = getattr(curve, "source", "") or "shear.csv"
        raise JaxtexError(f"{src}: displacement_m outside the frame's range (0 <= gamma < 90 "
                          f"deg for a {frame_side_m} m frame): got {d.min():.4g}..{d.max():.4g} m")
    gamma = np.asarray(shear_angle(d, frame_side_m))
    value, sigma, mask, sig = bin_curve(gamma, curve.force_N)
    if mask.sum() < 5:
        raise JaxtexError(f"{curve.source or 'shear.csv'}: the curve covers fewer than 5 "
                          "one-degree bins of shear angle; expected a test to >= 5 deg")
    return ShearData(np.radians(GRID_DEG), value, np.maximum(sigma, 1e-300), mask, sig,
                     float(frame_side_m), float(fabric_side_m), "N", name)


def shear_data_from_angles(gamma_deg, value, *, sigma=None, unit: str = "N/m",
                           frame_side_m: float = 1.0, fabric_side_m: float = 1.0,
                           name: str = "") -> ShearData:
    """Samples ``value`` at frame angles ``gamma_deg`` (deg; NaN = not measured) on the
    grid: e.g. a normalised shear force (N/m) read from a publication. ``sigma``: a given
    noise level (else estimated from the samples)."""
    g = np.asarray(gamma_deg, float)
    v = np.asarray(value, float)
    if g.shape != v.shape or g.ndim != 1:
        raise JaxtexError(f"gamma_deg and value must be 1-D of one length, got {g.shape} "
                          f"and {v.shape}")
    ok = np.isfinite(v) & np.isfinite(g)
    if ok.sum() < 3:
        raise JaxtexError(f"{name or 'curve'}: fewer than 3 finite samples")
    if np.any(np.diff(g[ok]) <= 0):
        raise JaxtexError(f"{name or 'curve'}: gamma_deg must increase")
    value_g, sig_g, mask, sig = bin_curve(np.radians(g[ok]), v[ok], noise=sigma)
    return ShearData(np.radians(GRID_DEG), value_g, np.maximum(sig_g, 1e-300), mask, sig,
                     float(frame_side_m), float(fabric_side_m), unit, name)
