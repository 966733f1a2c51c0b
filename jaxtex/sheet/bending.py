"""Anisotropic discrete quadratic bending energy with edge-midpoint slopes.

Discretisation (a rotation-free, Morley-type element on the 6-node patch of each
triangle; in the spirit of Wardetzky, Bergou, Harmon, Zorin, Grinspun, "Discrete quadratic
curvature energies", CAGD 24 (2007) 499-518, who build curvature energies from the
non-conforming Crouzeix-Raviart / Morley spaces whose degrees of freedom live at edge
midpoints; the patch form is that of the EBST shell element, Flores & Onate, CMAME 194
(2005) 907-932):

1. Positions are P1 (nodes). The stencil of triangle T is its vertices q0, q1, q2 and the
   vertices o0, o1, o2 of the neighbours across the edges opposite q0, q1, q2.
2. A quadratic ``x(xi) = a + B xi + 1/2 xi.H.xi`` (each coordinate of the position) in
   the flat *reference* coordinates xi of the patch interpolates the six stencil nodes
   (reference = material coordinates: Lagrangian curvature). Its constant second
   derivatives ``H = [x_,11, x_,22, x_,12]`` (three 3-vectors) are linear in the
   positions: ``H = G_T x_patch`` with a (3, 6) matrix G_T per triangle, precomputed on the
   host (``G_T = M_T [-L_T | I]``: L_T the barycentric coordinates of o_j in T, M_T the
   inverse of the scaled quadratic interpolation). H vanishes for every affine map; it
   fixes the slopes normal to each edge at the edge midpoints (the Morley / CR degrees of
   freedom).
3. For an isometric deformation of the flat sheet ``x_,ij = b_ij n`` (the Christoffel
   symbols vanish), so ``|k|_D^2`` of the vector-valued ``k = [K11, K22, 2 K12]`` (``K = R^T
   H R`` in material axes, per coordinate) is the anisotropic curvature energy density
   exactly. The energy ``sum_T area_T * 1/2 sum_c k_c . D k_c`` is therefore *quadratic in
   the positions*, as in Wardetzky et al. and Bergou et al., "A quadratic bending model for
   inextensible surfaces" (SGP 2006): its Hessian ``K kron I3`` is constant and positive
   semi-definite, which is what makes the Newton solver cheap and robust in folding. The
   price, stated: in-plane strain gradients also store ``D |grad F|^2 / 2``, which is
   ``D / (A l^2)`` ~ 1e-6 of the membrane energy at the strain-gradient length l of a
   drape (10 mm) and sample A's stiffness.
   :func:`curvature` gives the normal component (the curvature-change tensor) for output.
4. Across a boundary edge (no neighbour) the missing opposite vertex is replaced by a nearby
   node (chosen on the host for the best-conditioned interpolation): the quadratic patch is
   exact for quadratic surfaces whichever six unisolvent nodes carry it, so boundary
   triangles are as accurate as interior ones and the free-edge (moment-free) condition is
   left to the energy minimisation.
5. D (3,3) is Voigt in N*m, in material axes (warp at the cut angle).

Why not the mid-edge-average normal (the normalised mean of the two face normals as the CR
normal): on union-jack meshes it is inconsistent; a cylinder's energy came out 27-70 % high
and grew under refinement. The patch interpolation is exact for a quadratic surface, and
the cylinder test converges (tests/test_sheet_bending.py).
"""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np


def _rows(xi):
    x1, x2 = xi[..., 0], xi[..., 1]
    one = np.ones_like(x1)
    return np.stack([one, x1, x2, 0.5 * x1 * x1, 0.5 * x2 * x2, x1 * x2], axis=-1)


def _scaled_q(P, Op, h):
    """Scaled 6x6 interpolation matrices (..,6,6) of vertices P (..,3,2), others O (..,3,2)."""
    c = P.mean(axis=-2, keepdims=True)
    Q = np.concatenate([_rows(P - c), _rows(Op - c)], axis=-2)
    s = np.stack([np.ones_like(h), 1 / h, 1 / h, 1 / h**2, 1 / h**2, 1 / h**2], -1)
    return Q * s[..., None, :], s


# The symmetries of the square (about the centre of the bounding box), identity first:
# rotations by 90, 180, 270 degrees, mirrors x -> -x, y -> -y, and across y = x, y = -x.
_SQUARE_GROUP = np.array([
    [[1, 0], [0, 1]], [[0, -1], [1, 0]], [[-1, 0], [0, -1]], [[0, 1], [-1, 0]],
    [[-1, 0], [0, 1]], [[1, 0], [0, -1]], [[0, 1], [1, 0]], [[0, -1], [-1, 0]],
], dtype=np.float64)


def _mesh_symmetries(X: np.ndarray, tris: np.ndarray):
    """Node and triangle permutations of the square symmetries that map the mesh onto
    itself (nodes to nodes within 1e-6 of the shortest edge, triangles to triangles),
    identity first: lists of (n,) and (t,) index maps ``v -> g(v)``, ``T -> g(T)``."""
    from scipy.spatial import cKDTree

    n, t = X.shape[0], tris.shape[0]
    Y = X - 0.5 * (X.min(axis=0) + X.max(axis=0))
    e = X[tris] - X[np.roll(tris, 1, axis=1)]
    tol = 1e-6 * np.sqrt((e * e).sum(-1)).min()
    perms, tperms = [np.arange(n)], [np.arange(t)]
    if n >= 2_000_000:  # the int64 keys below would overflow; no symmetry used
        return perms, tperms
    tree = cKDTree(Y)

    def keys(T):  # one integer per triangle's vertex set
        S = np.sort(T, axis=1)
        return (S[:, 0] * n + S[:, 1]) * n + S[:, 2]

    k0 = keys(tris)
    order = np.argsort(k0)
    ks = k0[order]
    for A in _SQUARE_GROUP[1:]:
        d, j = tree.query(Y @ A.T, distance_upper_bound=tol)
        if not np.all(np.isfinite(d)) or np.unique(j).size != n:
            continue
        k1 = keys(j[tris])
        pos = np.minimum(np.searchsorted(ks, k1), t - 1)
        if not np.array_equal(ks[pos], k1):  # an image triangle is not in the mesh
            continue
        perms.append(j)
        tperms.append(order[pos])
    return perms, tperms


def _score(P, h, trial, X):
    """Conditioning (smallest / largest singular value) of the scaled interpolation of
    the stencil ``trial`` (6,), its still-open slots (< 0) left out."""
    others = np.where(trial[3:] >= 0, trial[3:], trial[:3])
    Qs, _ = _scaled_q(P, X[others], h)
    open_ = trial[3:] < 0
    if open_.any():
        Qs = np.delete(Qs, 3 + np.nonzero(open_)[0], axis=0)
    sv = np.linalg.svd(Qs, compute_uv=False)
    return sv[-1] / sv[0]


def _greedy_fill(P, h, row, cand1, cand2, X):
    """Fill the open slots of one stencil ``row`` one at a time with the candidate (of the
    first ring ``cand1``, else the second ``cand2`` too) that conditions it best; ties go
    to the lowest node index."""
    row = row.copy()
    cand1, cand2 = set(cand1), set(cand2)
    for slot in range(3, 6):
        if row[slot] >= 0:
            continue
        best, best_s = -1, 0.0
        for cand in (cand1, cand2):
            for v in sorted(cand):
                trial = row.copy()
                trial[slot] = v
                score = _score(P, h, trial, X)
                if score > best_s * (1 + 1e-9):
                    best, best_s = v, score
            if best >= 0 and best_s > 1e-3:
                break
        if best < 0:
            raise ValueError("mesh too small for the bending patch")
        row[slot] = best
        cand1.discard(best)
        cand2.discard(best)
    return row


def _invariant_fill(P, h, row, pools, X, stab):
    """Fill the k open slots of ``row`` with a node set invariant under the node maps
    ``stab`` (the symmetries that map this triangle onto itself): unions of whole orbits
    of candidates, best conditioned, from the first of the growing candidate ``pools``
    that conditions it (as in :func:`_greedy_fill`)."""
    slots = 3 + np.nonzero(row[3:] < 0)[0]
    k = slots.size

    def orbits(cands):
        out, seen = [], set()
        for v in sorted(cands):
            if v in seen:
                continue
            orb = sorted({int(p[v]) for p in stab})
            seen.update(orb)
            if len(orb) <= k and set(orb) <= cands:
                out.append(orb)
        return out

    def fills(units, need, i0=0):
        if need == 0:
            yield []
            return
        for i in range(i0, len(units)):
            if len(units[i]) <= need:
                for rest in fills(units, need - len(units[i]), i + 1):
                    yield units[i] + rest

    best, best_s = None, 0.0
    for cands in pools:
        for f in fills(orbits(cands), k):
            trial = row.copy()
            trial[slots] = f
            score = _score(P, h, trial, X)
            if score > best_s * (1 + 1e-9):
                best, best_s = trial, score
        if best is not None and best_s > 1e-3:
            break
    if best is None:
        raise ValueError("mesh too small for the bending patch")
    return best


def patch_stencil(X: np.ndarray, tris: np.ndarray, tri_opp: np.ndarray):
    """Host precompute of the 6-node stencils conn (t,6) and operators G (t,3,6).

    ``[H11, H22, H12] = G_T @ x_patch``. Interior triangles use the three opposite
    vertices; across a boundary edge the missing vertex is replaced by the nearby node (of
    the triangles around T's vertices, then one ring further) that makes the
    interpolation best conditioned.

    The choice respects the symmetries of the mesh: the square symmetries (rotations by
    multiples of 90 degrees, mirrors in the axes and diagonals, about the centre of the
    bounding box) that map the mesh onto itself are found first; the stencil is chosen for
    one triangle of each symmetry orbit (the lowest index) and mapped to the others, and a
    triangle that a symmetry maps onto itself gets a substitute set that the symmetry maps
    onto itself. The bending energy of a symmetric mesh is then exactly invariant under its
    symmetries (for a material with the same symmetry); a best-conditioned choice with
    ties broken by node index would not be.
    """
    n = X.shape[0]
    conn = np.concatenate([tris, np.where(tri_opp >= 0, tri_opp, -1)], axis=1)
    P = X[tris]
    h = np.sqrt(np.abs(np.linalg.det(np.stack([P[:, 1] - P[:, 0], P[:, 2] - P[:, 0]], 2))))
    bad = np.nonzero((conn[:, 3:] < 0).any(axis=1))[0]
    if bad.size:
        # vertex -> incident triangles (CSR)
        order = np.argsort(tris.ravel(), kind="stable")
        vt_ptr = np.zeros(n + 1, np.int64)
        np.cumsum(np.bincount(tris.ravel(), minlength=n), out=vt_ptr[1:])
        vt = order // 3

        def ring(nodes):
            out = set()
            for v in nodes:
                for tt in vt[vt_ptr[v]:vt_ptr[v + 1]]:
                    out.update(tris[tt].tolist())
            return out

        perms, tperms = _mesh_symmetries(X, tris)
        done = np.zeros(tris.shape[0], bool)
        for tt in bad:
            if done[tt]:
                continue
            used = {int(v) for v in conn[tt] if v >= 0}
            cand1 = ring(tris[tt]) - used
            cand2 = ring(cand1 | set(tris[tt].tolist())) - used - cand1
            stab = [p for p, tp in zip(perms, tperms, strict=True) if tp[tt] == tt]
            if len(stab) == 1:
                row = _greedy_fill(P[tt], h[tt], conn[tt], cand1, cand2, X)
            else:
                # a symmetric choice may need a node on the mirror line: also offer the
                # ring around the interior opposite vertices
                cand3 = ring(used) - used - cand1 - cand2
                pools = (cand1, cand1 | cand2, cand1 | cand2 | cand3)
                row = _invariant_fill(P[tt], h[tt], conn[tt], pools, X, stab)
            open_ = np.nonzero(conn[tt, 3:] < 0)[0]
            for p, tp in zip(perms, tperms, strict=True):
                t2 = tp[tt]
                if not done[t2]:
                    # slot 3 + i sits across the edge opposite vertex i: map it with that
                    # vertex
                    loc = np.nonzero(tris[t2][None, :] == p[tris[tt, open_]][:, None])[1]
                    conn[t2, 3 + loc] = p[row[3 + open_]]
                    done[t2] = True
    Qs, s = _scaled_q(P, X[conn[:, 3:]], h)
    Qi = np.linalg.inv(Qs) * s[:, :, None]
    M = Qi[:, 3:, 3:]
    # barycentric coordinates L (t,3,3) of the opposite nodes in the reference triangle:
    # the affine interpolant of the vertices at o_j is sum_i L[j, i] q_i
    Dm = np.stack([P[:, 1] - P[:, 0], P[:, 2] - P[:, 0]], axis=2)
    beta = np.linalg.solve(Dm[:, None], (X[conn[:, 3:]] - P[:, :1])[..., None])[..., 0]
    L = np.concatenate([1.0 - beta.sum(-1, keepdims=True), beta], axis=-1)
    G = np.concatenate([-M @ L, M], axis=2)
    return conn, G


def hessian_vectors(xl, G):
    """Second derivatives (3, 3) of the position field: rows [x_,11, x_,22, x_,12] (m^-1)
    in the reference (mesh) axes of one patch, ``xl`` (6, 3), ``G`` (3, 6). Linear in xl;
    zero for any affine map (rigid motions, uniform stretch)."""
    return G @ xl


def curvature(xl, G, R):
    """Curvature-change tensor (2,2) in material axes (1/m) of one triangle's patch: the
    component of :func:`hessian_vectors` along the deformed face normal."""
    q0, q1, q2 = xl[0], xl[1], xl[2]
    n = jnp.cross(q1 - q0, q2 - q0)
    h11, h22, h12 = hessian_vectors(xl, G) @ (n / jnp.sqrt(jnp.sum(n * n)))
    H = jnp.array([[h11, h12], [h12, h22]])
    return R.T @ H @ R


def bending_operator(G, R):
    """(3, 6) map from the patch positions (one coordinate) to ``k = [K11, K22, 2 K12]``
    in material axes."""
    c, s = R[0, 0], R[1, 0]
    # K = R^T H R for symmetric H = [[h11, h12], [h12, h22]], in Voigt form
    T = jnp.array([[c * c, s * s, 2 * c * s],
                   [s * s, c * c, -2 * c * s],
                   [-2 * c * s, 2 * c * s, 2 * (c * c - s * s)]])
    return T @ G


def bending_element_matrix(G, area, D, R):
    """Element stiffness (6, 6) in N*m: the energy is ``1/2 sum_c x_c . K x_c`` over the
    three coordinates c of the patch positions (so the 18x18 Hessian is ``K kron I3``)."""
    B = bending_operator(G, R)
    return area * (B.T @ D @ B)


def bending_element_energy(xl, G, area, D, R):
    """Bending energy (J) of one triangle's patch; D (3,3) Voigt in material axes."""
    k = bending_operator(G, R) @ xl  # (3 Voigt, 3 coordinates)
    return 0.5 * area * jnp.sum(k * (D @ k))
