"""Sparse symmetric factorisation with a fixed pattern: CHOLMOD when available, else SuperLU.

The Newton solvers factor one matrix per iteration on a pattern that never changes, so the
fill-reducing ordering and symbolic analysis are done once per pattern and only the
numeric factorisation is repeated.

Backends (``JAXTEX_LINSOLVE`` = ``auto`` | ``cholmod`` | ``superlu`` overrides the choice):

* ``cholmod``: supernodal Cholesky of SuiteSparse through ``cvxopt.cholmod`` (installed by
  the optional ``cholmod`` extra; cvxopt is GPL-3, so it stays optional for this Apache-2.0
  package). Measured on the seed drape's 6,348-DOF Hessian (2-core CPU): numeric
  factorisation 19-30 ms (OpenBLAS kernels forced, :func:`_openblas_coretype`) vs
  102 ms for SuperLU, solve 2 ms vs 4 ms. A failed Cholesky is the
  positive-definiteness test.
* ``superlu``: ``scipy.sparse.linalg.splu`` in symmetric mode (MMD on A^T + A, diagonal
  pivots); positive definite when no off-diagonal pivot was taken and every pivot is
  positive (Sylvester's law of inertia).
"""

from __future__ import annotations

import os
import sys

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from jaxtex.errors import JaxtexError


def _openblas_coretype() -> str | None:
    """The OpenBLAS kernel family this CPU supports (from /proc/cpuinfo), or None.

    cvxopt's wheel bundles OpenBLAS 0.3.15 built DYNAMIC_ARCH, which does not recognise
    recent virtualised Xeons and falls back to its Prescott (SSE3) kernels. Measured on the
    seed drape's 5 mm Hessian (24,843 DOF, 2-core CPU): CHOLMOD numeric factorisation
    0.41-0.42 s with the detected kernels, 0.18-0.21 s with SkylakeX or Haswell forced.
    """
    try:
        with open("/proc/cpuinfo") as fh:
            flags = next((ln.split(":", 1)[1].split() for ln in fh
                          if ln.startswith("flags")), [])
    except OSError:
        return None
    if {"avx512f", "avx512dq", "avx512bw", "avx512vl"} <= set(flags):
        return "SkylakeX"
    if {"avx2", "fma"} <= set(flags):
        return "Haswell"
    return None


def _have_cholmod() -> bool:
    if "cvxopt" not in sys.modules and "OPENBLAS_CORETYPE" not in os.environ:
        # OpenBLAS reads OPENBLAS_CORETYPE once, when its library is loaded: set it only
        # while cvxopt loads its own copy (a user's setting wins; numpy and scipy, which
        # carry their own OpenBLAS, are not affected)
        core = _openblas_coretype()
        if core is not None:
            os.environ["OPENBLAS_CORETYPE"] = core
            try:
                return _import_cholmod()
            finally:
                del os.environ["OPENBLAS_CORETYPE"]
    return _import_cholmod()


def _import_cholmod() -> bool:
    try:
        import cvxopt.cholmod  # noqa: F401
    except ImportError:
        return False
    return True


def backend_name(requested: str | None = None) -> str:
    """The backend that :class:`SymmetricSolver` uses: ``cholmod`` or ``superlu``."""
    req = (requested or os.environ.get("JAXTEX_LINSOLVE", "auto")).lower()
    if req not in ("auto", "cholmod", "superlu"):
        raise JaxtexError(f"JAXTEX_LINSOLVE must be auto, cholmod or superlu, got {req!r}")
    if req == "cholmod" and not _have_cholmod():
        raise JaxtexError("linear solver 'cholmod' needs cvxopt: pip install 'jaxtex[cholmod]'")
    if req == "auto":
        return "cholmod" if _have_cholmod() else "superlu"
    return req


class SymmetricSolver:
    """Factor-and-solve for symmetric matrices on one CSC pattern (n x n, full pattern with
    the diagonal). ``factor(data)`` returns whether the matrix is positive definite (then
    :meth:`solve` may be called)."""

    def __init__(self, indptr: np.ndarray, indices: np.ndarray, n: int,
                 backend: str | None = None):
        self.n = int(n)
        self.indptr = np.asarray(indptr)
        self.indices = np.asarray(indices)
        self.backend = backend_name(backend)
        self._lu = None
        self._F = None
        if self.backend == "cholmod":
            from cvxopt import matrix, spmatrix

            cols = np.repeat(np.arange(self.n), np.diff(self.indptr))
            self._lower = np.nonzero(self.indices >= cols)[0]
            rows = self.indices[self._lower].astype(np.int64)
            self._A = spmatrix(matrix(np.zeros(self._lower.size)), matrix(rows),
                               matrix(cols[self._lower].astype(np.int64)), (self.n, self.n))

    def factor(self, data: np.ndarray) -> bool:
        """Numeric factorisation of the matrix with CSC values ``data``; True if SPD."""
        data = np.asarray(data, dtype=np.float64)
        if not np.all(np.isfinite(data)):
            return False
        if self.backend == "cholmod":
            from cvxopt import cholmod, matrix

            self._A.V = matrix(data[self._lower])
            if self._F is None:
                self._F = cholmod.symbolic(self._A)
            try:
                cholmod.numeric(self._A, self._F)
            except ArithmeticError:
                return False
            return True
        K = sp.csc_matrix((data, self.indices, self.indptr), shape=(self.n, self.n))
        try:
            lu = spla.splu(K, permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0,
                           options=dict(SymmetricMode=True))
        except RuntimeError:
            return False
        if not (np.array_equal(lu.perm_r, lu.perm_c) and np.all(lu.U.diagonal() > 0)):
            return False
        self._lu = lu
        return True

    def solve(self, b: np.ndarray) -> np.ndarray:
        """x with K x = b for the last positive-definite factorisation (b of shape (n,))."""
        if self.backend == "cholmod":
            from cvxopt import cholmod, matrix

            x = matrix(np.asarray(b, dtype=np.float64).copy())
            cholmod.solve(self._F, x)
            return np.asarray(x).reshape(-1)
        return self._lu.solve(np.asarray(b, dtype=np.float64))


def solve_hessian(K: sp.csc_matrix, red, rhs: np.ndarray) -> np.ndarray:
    """Solve ``K x = rhs`` for a free-DOF Hessian ``K`` on the pattern ``red``
    (:class:`jaxtex.solve.sparse.ReducedPattern`): Cholesky when K is positive definite (a
    stable equilibrium), else a pivoting LU (an adjoint at a saddle is still defined when K
    is non-singular). Raises JaxtexError when K is singular."""
    solver = red.solver()
    if solver.factor(K.data):
        return solver.solve(rhs)
    try:
        return spla.splu(K.tocsc()).solve(np.asarray(rhs, dtype=np.float64))
    except RuntimeError:
        raise JaxtexError("the Hessian at a solved state is singular (a bifurcation point); "
                          "no adjoint there") from None
