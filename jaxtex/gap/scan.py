"""The measurement model of a drape scan: outliers out, registration to the simulation
in the mould frame, density weights, a noise estimate from the scan itself.

1. **Outliers** (:func:`reject_outliers`): a point is an outlier when its height differs
   from the median height of its 16 nearest neighbours in plan by more than
   ``max(6 * 1.4826 * median|d|, 1.5 mm)`` (plan neighbours: in 3-D a tall spike's
   nearest points can be other spikes) or has fewer than 4 other points
   within 5 mm in plan (a stray return beyond the edge, which would fake the outline).
   Holes are left as holes: nothing is filled or resampled.
2. **Registration** (:func:`jaxtex.gap.register.register_scan`, point-to-plane ICP with
   Tukey weights and density weights) onto the simulated nominal surface where it lies
   on a tool whatever the folds (:func:`registration_regions`: the pole on the punch,
   the flange on the die top; the wall's folds are the imperfection's and would pull
   the scan by millimetres and the limit's degree: measured on a generated case), with the
   correction limited to 1 deg and 2 mm (twice what the spec says a scan may carry) and
   the rotation about the mould axis held at 0: the punch and die are axisymmetric, so
   nothing in the scan fixes its azimuth except the fold pattern, which an imperfection
   sets -- a rotation found from folds would erase a real ``cut_rotation``. The
   uncorrected azimuth (up to 0.5 deg) is carried in the spread instead
   (:mod:`jaxtex.gap.drape`).
3. **Density**: the features weigh each point by the plan area it stands for
   (:func:`jaxtex.gap.drape_features.scan_cloud`).
4. **Noise** (:func:`feature_noise`): the scan's points split at random into two halves,
   the features of each; per feature block the variance of the full scan's feature is
   estimated as median((f_a - f_b)^2) / 4 / 0.455 (0.455 the median of chi-square with
   one degree of freedom), robust to a few features that a hole makes jump.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from jaxtex._types import Array, Float
from jaxtex.gap.drape_features import (
    BLOCKS,
    Cloud,
    FeatureGrid,
    drape_features,
    scan_cloud,
)
from jaxtex.gap.register import Registration, register_scan

OUTLIER_FLOOR_M = 1.5e-3
ANCHOR_RMS_M = 1e-3


def reject_outliers(points: Float[Array, "m 3"], *, k: int = 16,
                    isolation_m: float = 5e-3) -> np.ndarray:
    """(m,) bool, True for the points kept (module docstring)."""
    from scipy.spatial import cKDTree

    p = np.asarray(points, float)
    # plan neighbours: in 3-D a tall spike's nearest points can be other spikes
    _, idx = cKDTree(p[:, :2]).query(p[:, :2], k=min(k + 1, len(p)))
    res = np.abs(p[:, 2] - np.median(p[idx[:, 1:], 2], axis=1))
    s = 1.4826 * np.median(res)
    keep = res <= max(6.0 * s, OUTLIER_FLOOR_M)
    cnt = cKDTree(p[:, :2]).query_ball_point(p[:, :2], isolation_m, return_length=True)
    return keep & (np.asarray(cnt) >= 5)


@dataclasses.dataclass(frozen=True)
class ScanMeasurement:
    """A scan after the measurement model: the kept, registered points (m, 3) m, their
    cloud, what was done (registration, outlier count) and the features' noise."""

    points: np.ndarray
    cloud: Cloud
    registration: Registration
    n_raw: int
    n_outliers: int
    applied: bool = True

    def summary(self) -> dict:
        r = self.registration
        return {"points": int(self.n_raw), "outliers_rejected": int(self.n_outliers),
                "registration": {"rotation_deg": r.rotation_deg,
                                 "translation_m": [float(v) for v in r.t],
                                 "rms_m": r.rms_m, "inlier_fraction": r.inlier_fraction,
                                 "at_limit": bool(r.at_limit),
                                 "applied": bool(self.applied),
                                 "rotation": "none: translation only (rotations up "
                                             "to 0.5 deg are in the spread)"}}


def registration_regions(points, mold, *, on_die_m: float = 5e-4) -> np.ndarray:
    """(m,) bool: points where the formed fabric lies on a tool whatever its folds: the
    pole (plan radius < 0.9 x half the punch radius: on the punch) and the flange beyond
    5 mm outside the fillet lying within ``on_die_m`` of the die top."""
    from jaxtex.metrics.wrinkles import region_radii

    p = np.asarray(points, float)
    r = np.hypot(p[:, 0], p[:, 1])
    r_pole, r_fl = region_radii(mold)
    return (r < 0.9 * r_pole) | ((r > r_fl + 5e-3) & (np.abs(p[:, 2]) < on_die_m))


def measure_scan(points: Float[Array, "m 3"], ref: Cloud, mold) -> ScanMeasurement:
    """Outliers out, registration onto the reference cloud ``ref`` (simulated nominal
    surface with its normals) where it lies on the tools, density weights (module
    docstring)."""
    from jaxtex.metrics.wrinkles import region_radii

    p = np.asarray(points, float)
    keep = reject_outliers(p)
    q = p[keep]
    sel = registration_regions(ref.points, mold)
    # the reference thinned to ~40k points: the ICP's nearest neighbours need no more
    step = max(1, int(sel.sum()) // 40000)
    r_pole, r_fl = region_radii(mold)
    rq = np.hypot(q[:, 0], q[:, 1])
    # scan points of the same regions: the pole, and the flange within 3 mm of the die
    # top (what a 1 mm / 0.5 deg misregistration can move it by; the lower flanks of
    # folds that pass drop out by Tukey)
    use = (rq < 0.9 * r_pole) | ((rq > r_fl + 5e-3) & (np.abs(q[:, 2]) < 3e-3))
    reg = register_scan(q[use], ref.points[sel][::step], ref.normals[sel][::step],
                        fix_rotation=True)
    applied = bool(reg.rms_m < ANCHOR_RMS_M and not reg.at_limit)
    if applied:
        q = reg.apply(q)
    return ScanMeasurement(q, scan_cloud(q), reg, len(p), int((~keep).sum()), applied)


def feature_noise(points: Float[Array, "m 3"], grid: FeatureGrid, mold, *,
                  seed: int = 0) -> dict:
    """Per feature block, the variance (unit^2) of the scan's features from a random
    split into halves (module docstring)."""
    p = np.asarray(points, float)
    half = np.random.default_rng(seed).uniform(size=len(p)) < 0.5
    fa = drape_features(scan_cloud(p[half]), grid, mold)
    fb = drape_features(scan_cloud(p[~half]), grid, mold)
    out = {}
    for b in BLOCKS:
        d = (fa[b] - fb[b])[np.isfinite(fa[b] - fb[b])]
        out[b] = float(np.median(d * d) / 4.0 / 0.455) if d.size else 0.0
    return out
