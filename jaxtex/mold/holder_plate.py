"""A blank holder as a rigid plate pressed with a force: the plate's height is an unknown.

The plate is flat, horizontal and covers the flange (plan radius r >= R, the holder's
inner radius), pressed down with the total force F = p * A_0 (N): the holder pressure p
(Pa) times the flat specimen's area beyond R, A_0 (the press applies a force; the plate
then rests on whatever it touches: the fold crests, or a flat flange). Each node i
(lumped area A_i, mid-surface height z_i) meets the plate's underside at height z_p
through the one contact law of the moulds (:func:`jaxtex.mold.contact.penalty_density`,
offset g = half the fabric thickness, smoothing delta):

    Pi(x, z_p) = F z_p + kappa sum_i A_i w(r_i) phi(z_i + g - z_p),   z_p >= z_min,

with w(r) a smooth step in r of width ``width_m`` at R (a node drawing in past the
holder's edge leaves the plate gradually) and z_min a lowest plate position (the die
carries the fabric, the fabric the plate: z_min only matters when nothing is under the
plate). The plate is in equilibrium, z_p* = argmin Pi: the
contact force of the fabric on it equals F, or it rests on the die. The term the sheet
feels is the reduced potential Pi*(x) = Pi(x, z_p*(x)) (J); by the envelope theorem its
gradient is dPi/dx at z_p*, and its exact Hessian is the Schur complement

    H* = H_xx - b b^T / c,   b = d2Pi/dx dz_p,   c = d2Pi/dz_p^2

(no coupling while the plate rests on the die): a rank-one coupling of the nodes that
touch the plate, which share its height. Per-node 4 x 4 blocks (x_i, z_p) projected
positive semi-definite give a PSD Newton Hessian. Host-side numpy: a host term of
:func:`jaxtex.solve.newton.minimize` (:mod:`jaxtex.solve.host_terms`).
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from jaxtyping import Float

from jaxtex.errors import JaxtexError


def _phi(p, delta):
    """phi, phi', phi'' of the smoothed penalty (:func:`jaxtex.mold.contact.smooth_penalty`
    / plain quadratic at delta = 0), numpy."""
    if delta > 0:
        q = np.clip(p, 0.0, delta)
        below = p < delta
        f = np.where(below, q ** 3 / (6 * delta), 0.5 * p * p - 0.5 * delta * p
                     + delta * delta / 6)
        f1 = np.where(below, q * q / (2 * delta), p - 0.5 * delta)
        f2 = np.where(below, q / delta, 1.0)
        return f, f1, f2
    q = np.maximum(p, 0.0)
    return 0.5 * q * q, q, (p > 0).astype(float)


class PlateHolder:
    """The rigid-plate blank holder (module docstring), a host term.

    ``node_area`` (n,) m^2, ``kappa_N_per_m3`` the contact penalty, ``gap_m`` the contact
    offset, ``delta_m`` the penalty smoothing, ``inner_radius_m`` R, ``force_N`` F,
    ``z_min_m`` the lowest plate height, ``width_m`` the edge step width,
    ``pressure_area_m2`` A_0 when F = p A_0 (the drape's pressure derivative).
    Methods take positions x (n, 3) m: :meth:`plate_height` (m), :meth:`energy` (J),
    :meth:`gradient` (n, 3) N, :meth:`hessian` (3n x 3n CSC), :meth:`force_partials`
    (d gradient / dF, (n, 3)), :meth:`step_bound` (always 1: a penalty)."""

    def __init__(self, node_area: Float[np.ndarray, " n"], *, kappa_N_per_m3: float,
                 gap_m: float, delta_m: float, inner_radius_m: float, force_N: float,
                 z_min_m: float = 0.0, width_m: float = 2e-3,
                 pressure_area_m2: float | None = None):
        self.area = np.asarray(node_area, float)
        for name, v in (("kappa_N_per_m3", kappa_N_per_m3), ("force_N", force_N),
                        ("inner_radius_m", inner_radius_m), ("width_m", width_m)):
            if not (np.isfinite(v) and v > 0):
                raise JaxtexError(f"plate holder: {name} must be > 0, got {v!r}")
        for name, v in (("gap_m", gap_m), ("delta_m", delta_m)):
            if not (np.isfinite(v) and v >= 0):
                raise JaxtexError(f"plate holder: {name} must be >= 0, got {v!r}")
        self.kappa, self.gap, self.delta = float(kappa_N_per_m3), float(gap_m), float(delta_m)
        self.R, self.F, self.z_min = float(inner_radius_m), float(force_N), float(z_min_m)
        self.width = float(width_m)
        # the area the holder pressure acts on (F = p A_0), for d/dp = A_0 d/dF
        self.pressure_area_m2 = None if pressure_area_m2 is None else float(pressure_area_m2)
        self.n_nodes = len(self.area)

    def _geometry(self, x):
        x = np.asarray(x, float)
        if x.shape != (self.n_nodes, 3):
            raise JaxtexError(f"positions must have shape ({self.n_nodes}, 3), got {x.shape}")
        r = np.sqrt(x[:, 0] ** 2 + x[:, 1] ** 2 + 1e-30)
        s = 1.0 / (1.0 + np.exp(-(r - self.R) / self.width))
        w1 = s * (1 - s) / self.width
        w2 = w1 * (1 - 2 * s) / self.width
        rhat = np.c_[x[:, 0] / r, x[:, 1] / r, np.zeros(len(r))]
        k = self.kappa * self.area
        return x, r, s, w1, w2, rhat, k

    def _force_on_plate(self, z, x, s, k):
        return float(np.sum(k * s * _phi(x[:, 2] + self.gap - z, self.delta)[1]))

    def plate_height(self, x) -> float:
        """z_p* (m): the plate height at which the fabric carries F, or z_min."""
        x, r, s, *_, k = self._geometry(x)
        lo = self.z_min
        if self._force_on_plate(lo, x, s, k) <= self.F:
            return lo
        hi = max(lo, float(np.max(x[:, 2] + self.gap)))
        for _ in range(200):  # bisection on the monotone contact force, then exact
            mid = 0.5 * (lo + hi)
            if self._force_on_plate(mid, x, s, k) > self.F:
                lo = mid
            else:
                hi = mid
            if hi - lo < 1e-15 * max(1.0, abs(hi)):
                break
        z = 0.5 * (lo + hi)
        for _ in range(3):  # Newton polish: d force / dz = -c
            u = x[:, 2] + self.gap - z
            c = float(np.sum(k * s * _phi(u, self.delta)[2]))
            if c <= 0:
                break
            z_new = z + (self._force_on_plate(z, x, s, k) - self.F) / c
            if not lo - 1e-12 <= z_new <= hi + 1e-12:
                break
            z = z_new
        return z

    def _state(self, x):
        x, r, s, w1, w2, rhat, k = self._geometry(x)
        z = self.plate_height(x)
        u = x[:, 2] + self.gap - z
        f, f1, f2 = _phi(u, self.delta)
        return dict(x=x, r=r, s=s, w1=w1, w2=w2, rhat=rhat, k=k, z=z, f=f, f1=f1, f2=f2,
                    resting=z <= self.z_min)

    def energy(self, x) -> float:
        """Pi*(x) (J)."""
        st = self._state(x)
        return float(self.F * st["z"] + np.sum(st["k"] * st["s"] * st["f"]))

    def gradient(self, x) -> np.ndarray:
        """dPi*/dx (n, 3) in N (the plate height held at its equilibrium)."""
        st = self._state(x)
        g = (st["k"] * st["w1"] * st["f"])[:, None] * st["rhat"]
        g[:, 2] += st["k"] * st["s"] * st["f1"]
        return g

    def _coupling(self, st) -> np.ndarray:
        """b (n, 3) = d2 Pi / dx dz_p."""
        b = -(st["k"] * st["w1"] * st["f1"])[:, None] * st["rhat"]
        b[:, 2] -= st["k"] * st["s"] * st["f2"]
        return b

    def hessian(self, x, project: bool = True) -> sp.csc_matrix:
        """d2Pi*/dx2 (3n x 3n CSC, N/m): the exact Schur complement, or (``project``)
        that of the per-node (x_i, z_p) blocks made positive semi-definite."""
        st = self._state(x)
        n, k, rh = self.n_nodes, st["k"], st["rhat"]
        ez = np.array([0.0, 0.0, 1.0])
        # per node: the 3x3 x-block, the x-z_p column b_i and the z_p-z_p entry c_i
        H = (k * st["s"] * st["f2"])[:, None, None] * np.outer(ez, ez)[None]
        rz = np.einsum("ni,j->nij", rh, ez)
        H += (k * st["w1"] * st["f1"])[:, None, None] * (rz + rz.transpose(0, 2, 1))
        Pxy = np.eye(3)[None] * np.array([1.0, 1.0, 0.0])[None, :, None] - np.einsum(
            "ni,nj->nij", rh, rh)
        H += (k * st["f"])[:, None, None] * (st["w2"][:, None, None] * np.einsum(
            "ni,nj->nij", rh, rh) + (st["w1"] / st["r"])[:, None, None] * Pxy)
        b = self._coupling(st)
        c = k * st["s"] * st["f2"]
        if project:
            blk = np.zeros((n, 4, 4))
            blk[:, :3, :3], blk[:, :3, 3], blk[:, 3, :3], blk[:, 3, 3] = H, b, b, c
            lam, V = np.linalg.eigh(blk)
            blk = np.einsum("nij,nj,nkj->nik", V, np.maximum(lam, 0.0), V)
            H, b, c = blk[:, :3, :3], blk[:, :3, 3], blk[:, 3, 3]
        rows = (3 * np.arange(n)[:, None, None] + np.arange(3)[None, :, None]).repeat(3, 2)
        cols = rows.transpose(0, 2, 1)
        M = sp.coo_matrix((H.ravel(), (rows.ravel(), cols.ravel())), shape=(3 * n, 3 * n))
        ctot = float(np.sum(c))
        if not st["resting"] and ctot > 0:
            on = np.nonzero(np.any(b != 0, axis=1))[0]
            bv = b[on].ravel()
            idx = (3 * on[:, None] + np.arange(3)[None]).ravel()
            M = M - sp.coo_matrix((np.outer(bv, bv).ravel() / ctot,
                                   (np.repeat(idx, len(idx)), np.tile(idx, len(idx)))),
                                  shape=(3 * n, 3 * n))
        return sp.csc_matrix(M)

    def force_partials(self, x) -> np.ndarray:
        """d(dPi*/dx)/dF (n, 3), dimensionless (N of nodal force per N of press force):
        through the plate height, dz_p*/dF = -1/c while the plate floats, 0 resting on
        the die. For the adjoint with respect to the holder pressure."""
        st = self._state(x)
        c = float(np.sum(st["k"] * st["s"] * st["f2"]))
        if st["resting"] or c <= 0:
            return np.zeros((self.n_nodes, 3))
        return -self._coupling(st) / c

    def step_bound(self, x, x_trial) -> float:
        """1.0: a penalty term restricts no step."""
        return 1.0
