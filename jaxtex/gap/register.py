"""Robust rigid registration of a measured scan to a simulated surface (point-to-plane ICP).

A laser scan of a draped specimen is in the mould frame up to a residual misregistration
(spec/measurement-case.md: about 1 mm and 0.5 deg), with sensor noise, a few percent
outliers, holes and uneven density. :func:`register_scan` finds the small rigid motion
(R, t) that puts the scan onto the reference surface (points Q with unit normals N, e.g.
the simulated nodes):

* each iteration pairs every moved scan point p' = R p + t with its nearest reference
  point q (``scipy.spatial.cKDTree``) and takes the point-to-plane residual
  r = n . (p' - q);
* robust weights: Tukey's biweight with the scale 4.685 x 1.4826 median|r| (a point beyond
  it has weight 0: outliers drop out, holes simply have no points), times a density
  weight 1 / (number of scan points within ``density_radius_m``) so that densely scanned
  patches do not outvote sparse ones;
* optionally no rotation about the z axis (``fix_axis_rotation``) or none at all
  (``fix_rotation``: a translation only);
* the linearised 6x6 least-squares step in (rotation vector w, translation d), rows
  [(p' x n)^T, n^T]; the accumulated correction is limited to ``max_rotation_deg`` and
  ``max_translation_m`` (defaults 2x what the spec says a scan may carry), and a result
  at the limit says so (``at_limit``).

Returns the motion, the robust rms of the residuals and the inlier fraction; the scan
itself is never resampled or filled.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

TUKEY_C = 4.685


@dataclasses.dataclass(frozen=True)
class Registration:
    """R (3, 3), t (3,) m with p_registered = R p + t; rms (m) of the inlier residuals;
    inlier fraction; iterations; whether a correction limit was reached."""

    R: np.ndarray
    t: np.ndarray
    rms_m: float
    inlier_fraction: float
    iterations: int
    at_limit: bool

    def apply(self, points) -> np.ndarray:
        return np.asarray(points) @ self.R.T + self.t

    @property
    def rotation_deg(self) -> float:
        c = (np.trace(self.R) - 1.0) / 2.0
        return math.degrees(math.acos(min(1.0, max(-1.0, c))))


def rotation_matrix(w) -> np.ndarray:
    """The rotation (3, 3) of rotation vector ``w`` (3,) rad (Rodrigues)."""
    th = float(np.linalg.norm(w))
    if th < 1e-15:
        return np.eye(3)
    k = np.asarray(w) / th
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + math.sin(th) * K + (1 - math.cos(th)) * K @ K


_rotvec_matrix = rotation_matrix


def _matrix_rotvec(R) -> np.ndarray:
    th = math.acos(min(1.0, max(-1.0, (np.trace(R) - 1.0) / 2.0)))
    if th < 1e-15:
        return np.zeros(3)
    v = np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    return th * v / (2.0 * math.sin(th))


def register_scan(scan, ref_points, ref_normals, *, max_rotation_deg: float = 1.0,
                  max_translation_m: float = 2e-3, density_radius_m: float = 5e-3,
                  iterations: int = 50, tol: float = 1e-9,
                  fix_axis_rotation: bool = False,
                  fix_rotation: bool = False) -> Registration:
    """Point-to-plane ICP with Tukey weights and density weighting (module docstring).

    ``scan`` (m, 3), ``ref_points`` (n, 3), ``ref_normals`` (n, 3) unit, all in m.
    ``fix_axis_rotation``: no rotation about the mould (z) axis (an axisymmetric mould
    gives the scan no azimuth reference); ``fix_rotation``: a translation only."""
    from scipy.spatial import cKDTree

    P = np.asarray(scan, float)
    Q = np.asarray(ref_points, float)
    Nr = np.asarray(ref_normals, float)
    tree = cKDTree(Q)
    counts = np.array([len(v) for v in cKDTree(P).query_ball_point(P, density_radius_m)])
    w_density = 1.0 / np.maximum(counts, 1)
    R, t = np.eye(3), np.zeros(3)
    at_limit = False
    done = 0
    inl = np.ones(len(P), bool)
    r = np.zeros(len(P))
    for _ in range(iterations):
        done += 1
        Pm = P @ R.T + t
        _, j = tree.query(Pm)
        n = Nr[j]
        r = np.sum(n * (Pm - Q[j]), axis=1)
        # about 0, not the median: a common offset is misregistration, not noise
        s = 1.4826 * np.median(np.abs(r)) + 1e-12
        u = r / (TUKEY_C * s)
        inl = np.abs(u) < 1.0
        w = np.where(inl, (1.0 - u**2) ** 2, 0.0) * w_density
        J = np.concatenate([np.cross(Pm, n), n], axis=1)  # d r / d(w, d)
        if fix_axis_rotation:
            J[:, 2] = 0.0
        if fix_rotation:
            J[:, :3] = 0.0
        A = (J * w[:, None]).T @ J
        b = -(J * w[:, None]).T @ r
        step = np.linalg.lstsq(A + 1e-12 * np.trace(A) * np.eye(6), b, rcond=None)[0]
        dR = _rotvec_matrix(step[:3])
        R_new, t_new = dR @ R, dR @ t + step[3:]
        # limit the accumulated correction to what a scan may carry
        rv = _matrix_rotvec(R_new)
        lim_r = math.radians(max_rotation_deg)
        if np.linalg.norm(rv) > lim_r:
            R_new = _rotvec_matrix(rv * lim_r / np.linalg.norm(rv))
            at_limit = True
        if np.linalg.norm(t_new) > max_translation_m:
            t_new = t_new * max_translation_m / np.linalg.norm(t_new)
            at_limit = True
        moved = float(np.linalg.norm(step))
        R, t = R_new, t_new
        if moved < tol:
            break
    rms = float(np.sqrt(np.average(r[inl] ** 2))) if inl.any() else float("nan")
    return Registration(R, t, rms, float(inl.mean()), done, at_limit)
