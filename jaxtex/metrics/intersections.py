"""Self-intersection of a deformed triangle mesh (folds passing through each other).

The sheet model has no self-contact, so a fold may pass through a neighbouring fold.
This module counts where that happened in a solved state: a triangle mesh intersects
itself exactly where an edge of one triangle crosses another triangle that shares no
vertex with it (in general position), so every edge is tested against the triangles
near it (a k-d tree on triangle centroids) with the Moller-Trumbore segment test.
Host-side numpy; a diagnostic of results, not part of the differentiable model.
"""

from __future__ import annotations

import numpy as np
from jaxtyping import Float, Int
from scipy.spatial import cKDTree


def mesh_edges(tris: Int[np.ndarray, "t 3"]) -> tuple[np.ndarray, np.ndarray]:
    """Unique undirected edges (e, 2) of a triangle list (t, 3), and the edge index of
    each triangle side (t, 3) (sides 01, 12, 20)."""
    t = len(tris)
    e = np.sort(np.concatenate([tris[:, [0, 1]], tris[:, [1, 2]], tris[:, [2, 0]]]), axis=1)
    edges, side = np.unique(e, axis=0, return_inverse=True)
    return edges, side.reshape(3, t).T


def _segment_hits(p0, p1, a, b, c, eps):
    """Whether segments p0-p1 cross triangles abc (all (m, 3)), excluding grazing hits
    within ``eps`` (relative barycentric / segment-parameter margin)."""
    d = p1 - p0
    e1, e2 = b - a, c - a
    h = np.cross(d, e2)
    det = np.einsum("ij,ij->i", e1, h)
    ok = np.abs(det) > 1e-30
    inv = np.where(ok, 1.0 / np.where(ok, det, 1.0), 0.0)
    s = p0 - a
    u = inv * np.einsum("ij,ij->i", s, h)
    q = np.cross(s, e1)
    v = inv * np.einsum("ij,ij->i", d, q)
    t = inv * np.einsum("ij,ij->i", e2, q)
    return ok & (u > eps) & (v > eps) & (u + v < 1 - eps) & (t > eps) & (t < 1 - eps)


def self_intersections(x: Float[np.ndarray, "n 3"], tris: Int[np.ndarray, "t 3"], *,
                       eps: float = 1e-9) -> dict:
    """Pairs of non-adjacent triangles of the mesh (x (n, 3) m, tris (t, 3)) that
    intersect: an edge of one crosses the other.

    Returns dict(``pairs`` (k, 2) int triangle indices, ``count`` k, ``triangles`` the
    number of distinct triangles involved, ``points`` (m, 3) m crossing points of the
    edges). An edge is not tested against a triangle it shares a vertex with (they
    meet there); grazing contacts within a relative margin ``eps`` do not count.
    """
    x = np.asarray(x, dtype=np.float64)
    tris = np.asarray(tris, dtype=np.int64)
    edges, side = mesh_edges(tris)
    cen = x[tris].mean(axis=1)
    rad = np.max(np.linalg.norm(x[tris] - cen[:, None, :], axis=2), axis=1)
    mid = 0.5 * (x[edges[:, 0]] + x[edges[:, 1]])
    half = 0.5 * np.linalg.norm(x[edges[:, 1]] - x[edges[:, 0]], axis=1)
    # every triangle within reach of an edge: centroid closer than half the edge plus
    # the largest triangle radius
    reach = float(half.max() + rad.max()) if len(tris) else 0.0
    cand = cKDTree(cen).query_ball_point(mid, reach)
    ei = np.repeat(np.arange(len(edges)), [len(c) for c in cand])
    ti = np.fromiter((j for c in cand for j in c), dtype=np.int64, count=len(ei))
    shares = np.any(tris[ti][:, :, None] == edges[ei][:, None, :], axis=(1, 2))
    ei, ti = ei[~shares], ti[~shares]
    p0, p1 = x[edges[ei, 0]], x[edges[ei, 1]]
    tri = x[tris[ti]]
    hit = _segment_hits(p0, p1, tri[:, 0], tri[:, 1], tri[:, 2], eps)
    ei, ti = ei[hit], ti[hit]
    # the (one or two) triangles owning each edge, paired with the triangle it crosses
    se = side.reshape(-1)
    order = np.argsort(se, kind="stable")
    se, st = se[order], np.repeat(np.arange(len(tris)), 3)[order]
    first = np.r_[True, se[1:] != se[:-1]]
    own = -np.ones((len(edges), 2), np.int64)
    own[se[first], 0] = st[first]
    own[se[~first], 1] = st[~first]
    owned = np.c_[own[ei].reshape(-1), np.repeat(ti, 2)]
    owned = owned[owned[:, 0] >= 0]
    pairs_arr = np.unique(np.sort(owned, axis=1), axis=0).reshape(-1, 2)
    d = p1[hit] - p0[hit]
    e1 = tri[hit, 1] - tri[hit, 0]
    e2 = tri[hit, 2] - tri[hit, 0]
    nrm = np.cross(e1, e2)
    tt = (np.einsum("ij,ij->i", tri[hit, 0] - p0[hit], nrm)
          / np.einsum("ij,ij->i", d, nrm)) if hit.any() else np.zeros(0)
    return {"pairs": pairs_arr, "count": int(len(pairs_arr)),
            "triangles": int(np.unique(pairs_arr).size),
            "points": p0[hit] + tt[:, None] * d}

