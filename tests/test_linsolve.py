"""Sparse symmetric factorisation backends: same solutions, same positive-definiteness test."""

import numpy as np
import pytest
import scipy.sparse as sp

from jaxtex.errors import JaxtexError
from jaxtex.solve.linsolve import SymmetricSolver, backend_name

BACKENDS = ["superlu"] + (["cholmod"] if backend_name() == "cholmod" else [])


def _laplacian(m, shift):
    """2-D grid Laplacian (m^2 x m^2, SPD for shift > -lambda_min) in CSC, sorted."""
    T = sp.diags([-1.0, 2.0, -1.0], [-1, 0, 1], shape=(m, m))
    K = sp.kron(T, sp.eye(m)) + sp.kron(sp.eye(m), T) + shift * sp.eye(m * m)
    K = sp.csc_matrix(K)
    K.sort_indices()
    return K


@pytest.mark.parametrize("backend", BACKENDS)
def test_solution_matches_dense(backend):
    K = _laplacian(12, 0.1)
    b = np.random.default_rng(0).normal(size=K.shape[0])
    s = SymmetricSolver(K.indptr, K.indices, K.shape[0], backend=backend)
    assert s.factor(K.data)
    x = s.solve(b)
    np.testing.assert_allclose(x, np.linalg.solve(K.toarray(), b), rtol=1e-10, atol=1e-12)
    # refactor on the same pattern with new values (symbolic analysis reused)
    K2 = _laplacian(12, 3.0)
    assert s.factor(K2.data)
    np.testing.assert_allclose(K2 @ s.solve(b), b, rtol=1e-10, atol=1e-10)


@pytest.mark.parametrize("backend", BACKENDS)
def test_indefinite_is_reported(backend):
    # the grid Laplacian's smallest eigenvalue is 4 - 4 cos(pi/13) ~ 0.116 at m = 12
    K = _laplacian(12, -0.5)
    s = SymmetricSolver(K.indptr, K.indices, K.shape[0], backend=backend)
    assert not s.factor(K.data)
    assert not s.factor(np.full_like(K.data, np.nan))


def test_unknown_backend_is_one_line(monkeypatch):
    monkeypatch.setenv("JAXTEX_LINSOLVE", "mumps")
    with pytest.raises(JaxtexError, match="JAXTEX_LINSOLVE must be auto, cholmod or superlu"):
        backend_name()
