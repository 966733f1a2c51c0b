"""Self-contact of the sheet with thickness: the codimensional IPC barrier (ipctk).

The fabric's mid-surface is a triangle mesh; two parts of it must stay at least the
fabric thickness ``t`` (m) apart. Following codimensional IPC (Li et al., "Codimensional
incremental potential contact", 2021), every pair of primitives that share no vertex --
point-triangle and edge-edge (with the mollifier of nearly parallel edges), and the
point-edge / point-point pairs their closest points reduce to -- carries the clamped log
barrier of its squared distance d^2, offset by the thickness:

    E = sum_pairs  w_p * (kappa / s_hat) * b(d^2 - t^2, s_hat),
    b(s, s_hat) = -(s - s_hat)^2 ln(s / s_hat)  for 0 < s < s_hat, else 0,
    s_hat = 2 t dhat + dhat^2                                        [J]

so a pair is active for distances in (t, t + dhat) and the energy grows without bound as
d -> t. ``w_p`` is ipctk's multiplicity of a pair reached from several edge-edge /
point-triangle candidates (the original IPC set). Dividing ipctk's stiffness by s_hat
makes ``kappa`` a stiffness in N/m (energy per squared length; ipctk's own stiffness
multiplies a barrier in m^4): a pair at the middle of its band, d = t + dhat/2, pushes
with a force of order ``kappa * t``. :func:`stiffness_for_force` gives the kappa whose
single-pair force at d = t + dhat/2 equals a given force. The drape
(:mod:`jaxtex.scenes.drape`) takes kappa = the sheet's largest membrane stiffness a_max:
scaled to a node's weight instead (0.18 N/m for sample A at 10 mm) the barrier was so
soft that the punch squeezed pairs to 3e-12 m above t and the CCD crawled.

Everything is host-side (numpy / scipy): distances, barrier derivatives, the broad phase
(excluding only primitives that share a vertex) and the continuous collision detection
(additive CCD with the thickness as minimum separation) come from ipctk, the IPC
Toolkit's Python bindings (MIT licence). Every state's collision set holds all its pairs
within the band: from a broad phase of its own, or from candidates that provably cover
it (:meth:`IPCSelfContact.sweep`: a line search's path, or every state within t + dhat
of a reference state). The term plugs into :func:`jaxtex.solve.newton.minimize` as a
``host_terms`` entry.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from jaxtyping import Float, Int

from jaxtex.errors import JaxtexError

try:
    import ipctk
except ImportError:  # pragma: no cover - ipctk is a base dependency
    ipctk = None
else:
    # ipctk sums energies, gradients and Hessians over the collisions with TBB parallel
    # reductions, whose order changes from call to call: with 2 threads, 30 evaluations
    # of one state with 105 active pairs gave 15 different gradients (last bits), enough
    # for a folding drape to take another path from run to run. One thread makes every
    # run of a drape the same (tests/test_ipc_contact.py); the CCD step bound, a minimum
    # over pairs and so independent of their order, keeps all threads (step_bound).
    _CCD_THREADS = ipctk.get_num_threads()
    ipctk.set_num_threads(1)


def _require_ipctk():
    if ipctk is None:  # pragma: no cover
        raise JaxtexError("self-contact needs ipctk (the IPC Toolkit): pip install ipctk")
    return ipctk


def barrier_scale(thickness: float, dhat: float) -> float:
    """s_hat = 2 t dhat + dhat^2 (m^2): the barrier's activation in squared distance."""
    return 2.0 * thickness * dhat + dhat * dhat


def pair_force(d: float, thickness: float, dhat: float, kappa: float) -> float:
    """Repulsive force (N) of one pair at distance d (m): -dE/dd of one barrier term."""
    sh = barrier_scale(thickness, dhat)
    s = d * d - thickness * thickness
    if not 0.0 < s < sh:
        return 0.0 if s >= sh else float("inf")
    return -(kappa / sh) * float(_require_ipctk().barrier_first_derivative(s, sh)) * 2.0 * d


def stiffness_for_force(force_N: float, thickness: float, dhat: float) -> float:
    """kappa (N/m) for which one pair at the middle of its band (d = t + dhat/2) pushes
    with ``force_N`` (N)."""
    if not (np.isfinite(force_N) and force_N > 0):
        raise JaxtexError(f"contact force scale must be a force > 0 in N, got {force_N!r}")
    return force_N / pair_force(thickness + 0.5 * dhat, thickness, dhat, 1.0)


def _check_positive(name: str, v, allow_zero: bool = False) -> float:
    try:
        f = float(v)
    except (TypeError, ValueError):
        raise JaxtexError(f"{name} must be a number, got {v!r}") from None
    if not np.isfinite(f) or f < 0 or (f == 0 and not allow_zero):
        raise JaxtexError(f"{name} must be {'>= 0' if allow_zero else '> 0'}, got {v!r}")
    return f


class IPCSelfContact:
    """Self-contact barrier of a triangle sheet (module docstring), host-side.

    ``X`` (n, 2) or (n, 3) rest positions (m; sets the edge-edge mollifier threshold
    from rest edge lengths), ``tris`` (m, 3) node indices, ``thickness`` t (m, the minimum
    distance between mid-surfaces), ``dhat`` (m, the width of the band (t, t + dhat) where
    the barrier acts), ``kappa`` (N/m, see :func:`stiffness_for_force`).

    Methods take positions x (n, 3) m: :meth:`energy` (J), :meth:`gradient` (n, 3) N,
    :meth:`hessian` (3n x 3n scipy CSC, node-major DOFs as ``x.reshape(-1)``; with
    ``project`` each pair's Hessian is made positive semi-definite by taking absolute
    eigenvalues, for Newton; without it exact, for the adjoint), :meth:`step_bound`,
    :meth:`intersecting_pairs`, :meth:`has_intersections`, :meth:`min_distance`.
    """

    def __init__(self, X: Float[np.ndarray, "n d"], tris: Int[np.ndarray, "m 3"], *,
                 thickness: float, dhat: float, kappa: float):
        ip = _require_ipctk()
        X = np.asarray(X, dtype=np.float64)
        if X.ndim != 2 or X.shape[1] not in (2, 3):
            raise JaxtexError(f"rest positions X must have shape (n, 2) or (n, 3), got "
                              f"{X.shape}")
        tris = np.asarray(tris)
        if tris.ndim != 2 or tris.shape[1] != 3 or len(tris) == 0:
            raise JaxtexError(f"triangles must have shape (m, 3) with m > 0, got {tris.shape}")
        if tris.min() < 0 or tris.max() >= len(X):
            raise JaxtexError(f"triangles must index the {len(X)} nodes, got indices "
                              f"{tris.min()}..{tris.max()}")
        self.thickness = _check_positive("self-contact thickness (m)", thickness,
                                         allow_zero=True)
        self.dhat = _check_positive("self-contact activation distance dhat (m)", dhat)
        self.kappa = _check_positive("self-contact stiffness kappa (N/m)", kappa)
        self.n_nodes = len(X)
        self.tris = tris.astype(np.int64)
        rest = X if X.shape[1] == 3 else np.c_[X, np.zeros(len(X))]
        self.faces = np.asfortranarray(tris.astype(np.int32))
        self.edges = ip.edges(self.faces)
        self.mesh = ip.CollisionMesh(np.asfortranarray(rest), self.edges, self.faces)
        self.s_hat = barrier_scale(self.thickness, self.dhat)
        self.potential = ip.BarrierPotential(self.dhat, self.kappa / self.s_hat)
        self._ccd = ip.AdditiveCCD()
        self._cache: dict = {}
        # candidates kept between states (sweep): (kind, x0, delta or x1 - x0, Candidates)
        self._sweep = None
        self.reuse_margin_m = self.thickness + self.dhat

    # -- candidate pairs kept while the sheet moves little (one broad phase for many states)

    def sweep(self, x0, x1) -> None:
        """Make sure that candidate pairs cover every state on the straight path x0 -> x1
        (a line search: its trials, its CCD bound), found by one broad phase:

        * a short path (every node moves at most ``reuse_margin_m``): candidates found at
          a reference state x_ref with the boxes inflated by (t + dhat) / 2 + delta,
          delta = ``reuse_margin_m``, hold every pair that can be active, or come closer
          than t, at any state whose nodes all lie within delta of x_ref (a pair's
          distance changes by at most the largest node motion of its primitives). They
          are kept, over many line searches, while the paths stay within delta, and found
          again at x0 when a path leaves;
        * a longer path: the swept candidates of x0 -> x1 (boxes of the motion inflated by
          (t + dhat) / 2), for states on that segment only.

        Measured on a folded state of A's 10 mm drape (56 active pairs, 2,562 candidates):
        a collision set 0.3 ms from the candidates against 4.2 ms with its own broad
        phase, the CCD 0.9 ms against 9.2 ms."""
        a, b = self._x(x0), self._x(x1)
        if self._covers(a) and self._covers(b):
            return
        r = 0.5 * (self.dhat + self.thickness)
        cand = ipctk.Candidates()
        if float(np.max(np.abs(b - a))) <= self.reuse_margin_m:
            cand.build(self.mesh, a, r + self.reuse_margin_m)
            self._sweep = ("near", a.copy(order="F"), self.reuse_margin_m, cand)
        else:
            cand.build(self.mesh, a, b, r)
            self._sweep = ("segment", a.copy(order="F"), b - a, cand)

    def _covers(self, y) -> bool:
        """Whether the kept candidates (:meth:`sweep`) hold every pair of state y."""
        if self._sweep is None:
            return False
        kind, a, d, _ = self._sweep
        if kind == "near":
            return float(np.max(np.abs(y - a))) <= d
        # on the segment a -> a + d, to round-off
        scale = float(np.max(np.abs(d)))
        r = y - a
        j = np.unravel_index(int(np.argmax(np.abs(d))), d.shape)
        s = float(r[j] / d[j])
        return (-1e-12 <= s <= 1.0 + 1e-12 and float(np.max(np.abs(r - s * d)))
                <= 1e-12 * (scale + float(np.max(np.abs(a)))))

    def _candidates_for(self, y):
        """The kept candidates when they cover state y, else None."""
        return self._sweep[3] if self._covers(y) else None

    # -- the collision set at x (from the kept candidates when they cover x, else a broad phase)

    def _x(self, x) -> np.ndarray:
        x = np.asarray(x, dtype=np.float64)
        if x.shape != (self.n_nodes, 3):
            raise JaxtexError(f"positions must have shape ({self.n_nodes}, 3), got {x.shape}")
        return np.asfortranarray(x)

    def collisions(self, x):
        """ipctk NormalCollisions active at x (cached for the last few states)."""
        x = self._x(x)
        key = x.tobytes()
        hit = self._cache.get(key)
        if hit is None:
            hit = ipctk.NormalCollisions()
            cand = self._candidates_for(x)
            if cand is None:
                hit.build(self.mesh, x, self.dhat, self.thickness)
            else:
                hit.build(cand, self.mesh, x, self.dhat, self.thickness)
            if len(self._cache) >= 4:
                self._cache.pop(next(iter(self._cache)))
            self._cache[key] = hit
        return x, hit

    def n_active(self, x) -> int:
        """Number of active pairs (distance within (t, t + dhat)) at x."""
        return len(self.collisions(x)[1])

    def energy(self, x) -> float:
        """Barrier energy (J) at x; +inf where a pair is at or below the thickness."""
        x, c = self.collisions(x)
        if len(c) == 0:
            return 0.0
        # ipctk's minimum distance is squared
        if c.compute_minimum_distance(self.mesh, x) <= self.thickness ** 2:
            return float("inf")
        return float(self.potential(c, self.mesh, x))

    def gradient(self, x) -> np.ndarray:
        """dE/dx (n, 3) in N."""
        x, c = self.collisions(x)
        if len(c) == 0:
            return np.zeros((self.n_nodes, 3))
        return np.asarray(self.potential.gradient(c, self.mesh, x)).reshape(self.n_nodes, 3)

    def hessian(self, x, project: bool = True) -> sp.csc_matrix:
        """d2E/dx2 (3n x 3n CSC, N/m): per-pair PSD-projected (``project``) or exact."""
        x, c = self.collisions(x)
        if len(c) == 0:
            return sp.csc_matrix((3 * self.n_nodes, 3 * self.n_nodes))
        how = ipctk.PSDProjectionMethod.ABS if project else ipctk.PSDProjectionMethod.NONE
        return sp.csc_matrix(self.potential.hessian(c, self.mesh, x, how))

    def thickness_partials(self, x, ddhat_dt: float = 0.0) -> tuple[float, np.ndarray]:
        """Partial derivatives with respect to the thickness t at fixed positions x:
        (dE/dt in J/m, d(dE/dx)/dt (n, 3) in N/m), for a band width dhat that moves with
        t at the rate ``ddhat_dt`` (0: fixed dhat; 0.5 for the drape's dhat = t/2).

        Per pair (ipctk's distances, weights and edge-edge mollifiers m(x), squared
        distance D(x)): E_p = w m (kappa / s_hat) b(D - t^2, s_hat) with s_hat(t) =
        2 t dhat + dhat^2, so with f(s, s_hat) = b / s_hat, s' = -2 t and s_hat' =
        2 (dhat + (t + dhat) ddhat_dt):

            dE_p/dt    = w kappa m (f_s s' + f_sh s_hat')
            d g_p / dt = w kappa [(f_s s' + f_sh s_hat') grad m
                                   + m (f_ss s' + f_ssh s_hat') grad D]

        (the closed-form derivatives of the clamped log barrier; the collision set at x
        is the one of the current t). For the adjoint of a drape with respect to the
        thickness (:func:`jaxtex.scenes.drape.trajectory_adjoint`)."""
        x, col = self.collisions(x)
        dg = np.zeros((self.n_nodes, 3))
        if len(col) == 0:
            return 0.0, dg
        t, dh = self.thickness, self.dhat
        ds, dsh = -2.0 * t, 2.0 * (dh + (t + dh) * float(ddhat_dt))
        dE = 0.0
        for i in range(len(col)):
            # ipctk hands out a pair as a reference into ``col``: it lives only inside
            # the call, never beyond the collision set
            hit = self._pair_thickness_partials(col[i], x, ds, dsh)
            if hit is not None:
                ids, gp, dEp = hit
                np.add.at(dg, ids, gp.reshape(len(ids), 3))
                dE += dEp
        return float(dE), dg

    def _pair_thickness_partials(self, p, x, ds: float, dsh: float):
        """(vertex ids, d g_p/dt, dE_p/dt) of one pair (:meth:`thickness_partials`), or
        None outside the band."""
        t, sh, kap = self.thickness, self.s_hat, self.kappa
        v = p.dof(x, self.edges, self.faces)
        s = float(p.compute_distance(v)) - t * t
        if not 0.0 < s < sh:
            return None
        lg, r = np.log(s / sh), s - sh
        b = -r * r * lg
        b_s = -2.0 * r * lg - r * r / s
        b_sh = 2.0 * r * lg + r * r / sh
        b_ss = -2.0 * lg - 4.0 * r / s + r * r / (s * s)
        b_ssh = 2.0 * lg + 2.0 * r / sh + 2.0 * r / s
        f_s, f_sh = b_s / sh, b_sh / sh - b / sh ** 2
        f_ss, f_ssh = b_ss / sh, b_ssh / sh - b_s / sh ** 2
        dfdt = f_s * ds + f_sh * dsh
        if p.is_mollified():
            m, gm = float(p.mollifier(v)), np.asarray(p.mollifier_gradient(v))
        else:
            m, gm = 1.0, 0.0
        gp = p.weight * kap * (dfdt * gm + m * (f_ss * ds + f_ssh * dsh)
                               * np.asarray(p.compute_distance_gradient(v)))
        ids = [k for k in p.vertex_ids(self.edges, self.faces) if k >= 0]
        return ids, gp, p.weight * kap * m * dfdt

    def min_distance(self, x) -> float:
        """Smallest distance (m) between non-adjacent primitives within the band, or inf
        when no pair is closer than t + dhat."""
        x, c = self.collisions(x)
        return float(np.sqrt(c.compute_minimum_distance(self.mesh, x))) if len(c) else \
            float("inf")

    # -- admissibility

    def step_bound(self, x, x_trial) -> float:
        """A fraction in [0, 1] of the straight path x -> x_trial along which no pair
        comes closer than the thickness (1.0 = the whole path): ipctk's additive CCD
        (ACCD, the CCD of codimensional IPC, made for a minimum separation), which
        returns 0.9 of the first time of impact it bounds from below.

        Measured: Tight-Inclusion CCD with the thickness as minimum separation took 80 s
        for one step of two crossed 2 m ribbons (ACCD: 0.1 ms, same bound within 10%)."""
        a, b = self._x(x), self._x(x_trial)
        if np.array_equal(a, b):
            return 1.0
        if self._covers(a) and self._covers(b):
            return float(self._sweep[3].compute_collision_free_stepsize(
                self.mesh, a, b, self.thickness, self._ccd))
        ipctk.set_num_threads(_CCD_THREADS)
        try:
            return float(ipctk.compute_collision_free_stepsize(
                self.mesh, a, b, self.thickness, None, self._ccd))
        finally:
            ipctk.set_num_threads(1)

    def has_intersections(self, x) -> bool:
        """Whether the mesh at x intersects itself (ipctk: an edge through a triangle)."""
        return bool(ipctk.has_intersections(self.mesh, self._x(x)))

    def intersecting_pairs(self, x) -> np.ndarray:
        """Pairs (k, 2) of triangle indices of the mesh at x that intersect
        (:func:`jaxtex.metrics.intersections.self_intersections`, independent of ipctk)."""
        from jaxtex.metrics.intersections import self_intersections

        return self_intersections(self._x(x), self.tris)["pairs"]
