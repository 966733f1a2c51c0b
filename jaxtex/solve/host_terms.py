"""Host-side energy terms next to the jitted element terms (self-contact barriers).

A host term is any object with

* ``energy(x (n, 3)) -> float`` (J; +inf where the state is not admissible),
* ``gradient(x) -> (n, 3)`` (N),
* ``hessian(x, project: bool) -> (3n x 3n) scipy sparse`` (N/m, node-major DOFs as
  ``x.reshape(-1)``; positive semi-definite when ``project``, exact otherwise),
* ``step_bound(x, x_trial) -> float`` in [0, 1]: the fraction of the straight path
  x -> x_trial that stays admissible (1 = all of it);

and optionally

* ``sweep(x0, x1)``: a hint that the next evaluations lie on the straight path
  x0 -> x1 (a line search), so that the term can find its contact candidates for the
  whole path at once.

Its Hessian pattern changes from state to state (contact pairs come and go), while the
element Hessian's pattern is fixed and its symbolic factorisation cached
(:meth:`jaxtex.solve.sparse.ReducedPattern.solver`). :class:`UnionPattern` factors
``K_elem + K_host`` on the union of the element pattern and every host entry seen so far
on that element pattern: the symbolic analysis is redone only when a host entry falls
outside the union (the union only grows, so a contact pair that opens and closes again
costs nothing; unused slots hold explicit zeros).
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from jaxtex.solve.linsolve import SymmetricSolver, backend_name


class UnionPattern:
    """Free-DOF CSC pattern: a reduced element pattern ``red`` plus host entries.

    ``free_dofs``, ``n_free`` as in ``red``; ``indptr``/``indices``/``diag_pos`` of the
    union; :meth:`solver` its cached SymmetricSolver; ``analyses`` how many symbolic
    analyses (pattern growths) it has done."""

    def __init__(self, red):
        self.red = red
        self.n_free = int(red.n_free)
        self.free_dofs = red.free_dofs
        nf = self.n_free
        cols = np.repeat(np.arange(nf, dtype=np.int64), np.diff(red.indptr))
        self._base_keys = cols * nf + np.asarray(red.indices, np.int64)  # sorted (CSC)
        self.analyses = 0
        self._set_keys(self._base_keys)

    def _set_keys(self, keys: np.ndarray) -> None:
        nf = self.n_free
        self.keys = keys
        cols, rows = keys // nf, keys % nf
        self.indices = rows.astype(np.int32)
        self.indptr = np.zeros(nf + 1, np.int64)
        np.cumsum(np.bincount(cols, minlength=nf), out=self.indptr[1:])
        self.indptr = self.indptr.astype(np.int32)
        self.diag_pos = np.nonzero(rows == cols)[0]
        self.base_pos = np.searchsorted(keys, self._base_keys)
        self._solver = None

    def solver(self) -> SymmetricSolver:
        """The SymmetricSolver of the current union (symbolic analysis once per union)."""
        if self._solver is None or self._solver.backend != backend_name():
            self._solver = SymmetricSolver(self.indptr, self.indices, self.n_free)
            self.analyses += 1
        return self._solver

    def restrict(self, H) -> sp.csc_matrix:
        """Host Hessian (3n x 3n) restricted to the free DOFs, CSC, duplicates summed."""
        f = self.free_dofs
        H = sp.csc_matrix(H)
        # no DOF held (the punch-and-die drape): no slicing copy
        Hf = H.copy() if f.size == H.shape[0] else sp.csc_matrix(H[f][:, f])
        Hf.sum_duplicates()
        return Hf

    def add(self, K: sp.csc_matrix, host_hessians) -> sp.csc_matrix:
        """``K`` (on ``red``'s pattern) plus the host Hessians (3n x 3n each), as a CSC
        matrix on the union pattern (grown first when a host entry lies outside it)."""
        nf = self.n_free
        parts = []
        for H in host_hessians:
            Hf = self.restrict(H)
            if Hf.nnz:
                cols = np.repeat(np.arange(nf, dtype=np.int64), np.diff(Hf.indptr))
                parts.append((cols * nf + Hf.indices.astype(np.int64), Hf.data))
        if parts:
            allk = np.concatenate([k for k, _ in parts])
            pos = np.searchsorted(self.keys, allk)
            inside = pos < self.keys.size
            inside[inside] = self.keys[pos[inside]] == allk[inside]
            if not inside.all():
                # merge the few new keys into the sorted union (np.union1d re-sorts the
                # whole pattern: 0.65 s a growth on A's 10 mm drape, 14% of its solve)
                new = np.unique(allk[~inside])
                self._set_keys(np.insert(self.keys, np.searchsorted(self.keys, new), new))
        data = np.zeros(self.keys.size)
        data[self.base_pos] = K.data
        for k, v in parts:
            np.add.at(data, np.searchsorted(self.keys, k), v)
        return sp.csc_matrix((data, self.indices, self.indptr), shape=(nf, nf))


_UNIONS: dict = {}


def union_for(red) -> UnionPattern:
    """The UnionPattern grown on ``red`` (kept between solves on the same pattern)."""
    hit = _UNIONS.get(id(red))
    if hit is not None and hit[0] is red:
        return hit[1]
    if len(_UNIONS) > 8:
        _UNIONS.clear()
    u = UnionPattern(red)
    _UNIONS[id(red)] = (red, u)
    return u


def host_energy(host_terms, x) -> float:
    """Sum of the host terms' energies (J) at x (n, 3)."""
    return float(sum(h.energy(x) for h in host_terms))


def host_gradient(host_terms, x) -> np.ndarray:
    """Sum of the host terms' gradients (n, 3) N at x."""
    return sum(np.asarray(h.gradient(x), float).reshape(np.shape(x)) for h in host_terms)


def host_step_bound(host_terms, x, x_trial) -> float:
    """The smallest step bound of the host terms on x -> x_trial (1.0 with none)."""
    return min((float(h.step_bound(x, x_trial)) for h in host_terms), default=1.0)


def host_sweep(host_terms, x0, x1) -> None:
    """Tell the host terms that have a ``sweep`` method that the next trials lie on
    x0 -> x1."""
    for h in host_terms:
        sweep = getattr(h, "sweep", None)
        if sweep is not None:
            sweep(x0, x1)


def hessian_with_host(problem, x, params, load=None, *, fixed_mask=None, c=None,
                      host_terms=(), project: bool = False):
    """Free-DOF Hessian (element terms + inertia ``c`` + host terms) at x: returns
    (K scipy CSC, pattern) where the pattern has ``free_dofs`` and ``solver()`` (what
    :func:`jaxtex.solve.linsolve.solve_hessian` needs); exact unless ``project``."""
    from jaxtex.solve.newton import hessian_matrix

    K, red = hessian_matrix(problem, x, params, load, fixed_mask=fixed_mask, c=c,
                            project=project)
    if not host_terms:
        return K, red
    u = union_for(red)
    return u.add(K, [h.hessian(np.asarray(x), project) for h in host_terms]), u
