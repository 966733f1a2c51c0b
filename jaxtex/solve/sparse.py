"""Fixed sparsity pattern of element-assembled Hessians, built once on the host.

Node-pair level: every element of k nodes touches k*k node pairs (I, J); the unique
pairs of all terms form the pattern, each carrying a 3x3 block. Element Hessians are
summed into the (P, 9) pair blocks on the device (one scatter-add per term), then mapped
by a precomputed permutation straight into the CSC arrays of the free-DOF matrix (no
per-iteration COO conversion).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import jax
import jax.numpy as jnp
import numpy as np
import scipy.sparse as sp

from jaxtex.kernel_cache import kernel
from jaxtex.solve.problem import ElementTerm, Problem


@dataclass
class ReducedPattern:
    """CSC structure of the Hessian restricted to the free DOFs."""

    n_free: int
    free_dofs: np.ndarray  # (n_free,) indices into the flattened (3n,) DOFs
    indices: np.ndarray
    indptr: np.ndarray
    perm: np.ndarray  # (nnz,) slots into the flattened (P*9,) pair blocks
    diag_pos: np.ndarray  # (n_free,) positions of the diagonal in the CSC data
    _solver: object = None

    def solver(self):
        """The cached :class:`jaxtex.solve.linsolve.SymmetricSolver` of this pattern
        (symbolic analysis once)."""
        from jaxtex.solve.linsolve import SymmetricSolver, backend_name

        if self._solver is None or self._solver.backend != backend_name():
            self._solver = SymmetricSolver(self.indptr, self.indices, self.n_free)
        return self._solver

    def matrix(self, pair_blocks_flat: np.ndarray) -> sp.csc_matrix:
        data = pair_blocks_flat[self.perm]
        return sp.csc_matrix((data, self.indices, self.indptr), shape=(self.n_free,) * 2)


@dataclass
class Pattern:
    n_nodes: int
    n_pairs: int
    n_slots: int  # n_pairs rounded up (the jitted block kernels' static shape)
    pair_I: np.ndarray
    pair_J: np.ndarray
    term_pair_index: list  # per term: (t*k*k,) int32 device array, or None
    _reduced: dict = field(default_factory=dict)

    def reduced(self, fixed_mask) -> ReducedPattern:
        fm = np.zeros((self.n_nodes, 3), bool) if fixed_mask is None else np.asarray(
            fixed_mask, bool)
        key = fm.tobytes()
        if key not in self._reduced:
            if len(self._reduced) > 8:
                self._reduced.clear()
            self._reduced[key] = _reduce(self, fm.reshape(-1))
        return self._reduced[key]


def _reduce(pat: Pattern, fixed: np.ndarray) -> ReducedPattern:
    free = ~fixed
    free_dofs = np.nonzero(free)[0]
    new_index = -np.ones(fixed.size, np.int64)
    new_index[free_dofs] = np.arange(free_dofs.size)
    ab = np.arange(9)
    a, b = ab // 3, ab % 3
    rows = (3 * pat.pair_I[:, None] + a[None, :]).ravel()
    cols = (3 * pat.pair_J[:, None] + b[None, :]).ravel()
    slots = np.arange(pat.n_pairs * 9)
    keep = free[rows] & free[cols]
    r = new_index[rows[keep]]
    c = new_index[cols[keep]]
    s = slots[keep]
    order = np.lexsort((r, c))
    r, c, s = r[order], c[order], s[order]
    nf = free_dofs.size
    indptr = np.zeros(nf + 1, np.int64)
    np.cumsum(np.bincount(c, minlength=nf), out=indptr[1:])
    diag_pos = np.nonzero(r == c)[0]
    if diag_pos.size != nf:
        raise RuntimeError("Hessian pattern lacks diagonal entries")
    return ReducedPattern(n_free=nf, free_dofs=free_dofs, indices=r.astype(np.int32),
                          indptr=indptr.astype(np.int32), perm=s, diag_pos=diag_pos)


_PATTERNS: dict = {}


def pattern_for(problem: Problem) -> Pattern:
    """Pattern of ``problem`` (cached by the identity of its connectivity arrays)."""
    key = (problem.n_nodes,) + tuple(
        (id(t.conn), t.conn.shape, t.has_hessian) for t in problem.terms)
    hit = _PATTERNS.get(key)
    if hit is not None:
        return hit[0]
    n = problem.n_nodes
    keys = []
    for t in problem.terms:
        if not t.has_hessian:
            keys.append(None)
            continue
        conn = np.asarray(t.conn, np.int64)
        Ii = np.broadcast_to(conn[:, :, None], conn.shape + (conn.shape[1],))
        Jj = np.broadcast_to(conn[:, None, :], conn.shape + (conn.shape[1],))
        keys.append((Ii * n + Jj).ravel())
    # Always include the diagonal so shifts and inertia have a slot.
    diag = np.arange(n, dtype=np.int64) * (n + 1)
    allk = np.concatenate([k for k in keys if k is not None] + [diag])
    uniq, inv = np.unique(allk, return_inverse=True)
    term_idx = []
    off = 0
    for k in keys:
        if k is None:
            term_idx.append(None)
        else:
            term_idx.append(jnp.asarray(inv[off:off + k.size].astype(np.int32)))
            off += k.size
    # patterns that differ by a few pairs (self-contact pairs found between solves) share
    # the compiled kernels: their static block count is rounded up to 4096 pairs
    n_slots = -(-int(uniq.size) // 4096) * 4096
    pat = Pattern(n_nodes=n, n_pairs=int(uniq.size), n_slots=n_slots,
                  pair_I=uniq // n, pair_J=uniq % n,
                  term_pair_index=term_idx)
    if len(_PATTERNS) > 16:
        _PATTERNS.clear()
    # Keep the conn arrays alive so their ids are not reused while cached.
    _PATTERNS[key] = (pat, [t.conn for t in problem.terms])
    return pat


def _project_psd(H):
    w, V = jnp.linalg.eigh(H)
    return jnp.einsum("...ij,...j,...kj->...ik", V, jnp.abs(w), V)


@kernel
def term_pair_blocks(term: ElementTerm, x, params, load, pair_index, n_pairs: int,
                     project: bool):
    """Element Hessians of ``term`` at x summed into (n_pairs, 9) node-pair blocks.

    With ``project`` each element Hessian is replaced by the term's closed-form
    ``psd_hessian`` when it has one, else by its PSD part (one batched eigh; one per jit,
    since two batched eigh calls in one jit deadlocked on CPU).
    """
    xl = x[term.conn]
    t, k = term.conn.shape
    if project and term.project and term.psd_hessian is not None:
        H = jax.vmap(term.psd_hessian, in_axes=(0, 0, None, None))(xl, term.data, params, load)
    else:
        hfn = term.hessian_fn if term.hessian_fn is not None else jax.hessian(term.fn)
        H = jax.vmap(hfn, in_axes=(0, 0, None, None))(
            xl, term.data, params, load).reshape(t, 3 * k, 3 * k)
        if project and term.project:
            H = _project_psd(0.5 * (H + jnp.swapaxes(H, 1, 2)))
    H = H.reshape(t, k, 3, k, 3).transpose(0, 1, 3, 2, 4).reshape(t * k * k, 9)
    return jnp.zeros((n_pairs, 9), H.dtype).at[pair_index].add(H)


def assemble_pair_blocks(problem: Problem, pat: Pattern, x, params, load,
                         project: bool, cache: dict | None = None) -> np.ndarray:
    """Host (P*9,) array of the summed Hessian blocks of all terms.

    With a ``cache`` dict (one per Newton solve: fixed params and load), the blocks of the
    terms with ``constant_hessian`` are computed on the first call and reused, and each
    term's kernel is bound to the problem, params and load once (``kernel.bind``).
    """
    def add(a, b):
        return b if a is None else a + b

    key = ("constant", project)
    cached = cache is not None and key in cache
    total = const = None
    for term, idx in zip(problem.terms, pat.term_pair_index, strict=True):
        if idx is None or (cached and term.constant_hessian):
            continue
        # a term that is never projected has one kernel for both Hessian kinds
        proj = project and term.project
        if cache is None:
            blk = term_pair_blocks(term, x, params, load, idx, pat.n_slots, proj)
        else:
            # bound once per solve: only x changes between its calls
            bkey = ("bound", id(term), proj)
            if bkey not in cache:
                cache[bkey] = term_pair_blocks.bind((1,), term, x, params, load, idx,
                                                    pat.n_slots, proj)
            blk = cache[bkey](x)
        if cache is not None and term.constant_hessian:
            const = add(const, blk)
        else:
            total = add(total, blk)
    if cache is not None:
        if not cached:
            cache[key] = const
        if cache[key] is not None:
            total = add(total, cache[key])
    if total is None:
        return np.zeros(pat.n_slots * 9)
    return np.asarray(total).reshape(-1)
