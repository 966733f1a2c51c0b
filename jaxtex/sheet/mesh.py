"""Flat reference triangle meshes of the fabric sheet, with the static topology the
energies need.

A :class:`SheetMesh` holds the reference (undeformed, flat) node coordinates ``X`` in m,
centred at the origin, counter-clockwise triangles ``tris`` and, precomputed once on the
host, the topology of the Crouzeix-Raviart (edge-midpoint) bending element:

* ``tri_opp[t, i]``: the vertex of the neighbouring triangle across the edge opposite
  local vertex ``i`` of triangle ``t`` (``-1`` on the boundary);
* ``edges``/``edge_tris``: unique edges and their one or two triangles (``-1``);
* ``Dm_inv`` (t,2,2): inverse of the reference edge matrix ``[X1-X0, X2-X0]``;
* ``area`` (t,): reference areas in m^2;
* ``bend_conn`` (t,6), ``bend_G`` (t,3,6): stencils and second-derivative operators of the bending
  element (:func:`jaxtex.sheet.bending.patch_stencil`).

The square and rectangle meshes split every grid cell along the same diagonal: invariant
under central inversion about the centre (DESIGN.md section 3), all interior nodes of
valence 6. The "union jack" pattern (a centre node per cell, all square symmetries) is
available but softens the bending element (see :func:`rect_mesh`).
"""

from __future__ import annotations

import math

import equinox as eqx
import jax.numpy as jnp
import numpy as np

from jaxtex._types import Array, Float, Int
from jaxtex.errors import JaxtexError, require_positive
from jaxtex.sheet.bending import patch_stencil


class SheetMesh(eqx.Module):
    """Reference triangle mesh of a flat sheet (SI units, coordinates in m)."""

    X: Float[Array, "n 2"]
    tris: Int[Array, "t 3"]
    tri_opp: Int[Array, "t 3"]
    edges: Int[Array, "e 2"]
    edge_tris: Int[Array, "e 2"]
    Dm_inv: Float[Array, "t 2 2"]
    area: Float[Array, " t"]
    bend_conn: Int[Array, "t 6"]
    bend_G: Float[Array, "t 3 6"]

    @property
    def n_nodes(self) -> int:
        return int(self.X.shape[0])

    @property
    def n_tris(self) -> int:
        return int(self.tris.shape[0])

    def reference_positions(self) -> Float[Array, "n 3"]:
        """Flat reference configuration embedded in 3-D (z = 0), shape (n, 3), m."""
        return jnp.concatenate([self.X, jnp.zeros((self.X.shape[0], 1), self.X.dtype)], axis=1)

    def boundary_nodes(self) -> np.ndarray:
        """Indices of nodes on boundary edges (host numpy array)."""
        et = np.asarray(self.edge_tris)
        e = np.asarray(self.edges)[et[:, 1] < 0]
        return np.unique(e.ravel())


def mesh_from_arrays(X, tris) -> SheetMesh:
    """Build a :class:`SheetMesh` (topology included) from nodes (n,2) and triangles (t,3).

    Triangles are re-oriented counter-clockwise; degenerate triangles raise.
    """
    X = np.asarray(X, dtype=np.float64)
    tris = np.asarray(tris, dtype=np.int64).copy()
    if X.ndim != 2 or X.shape[1] != 2:
        raise JaxtexError(f"mesh nodes must have shape (n, 2), got {X.shape}")
    if tris.ndim != 2 or tris.shape[1] != 3 or tris.shape[0] == 0:
        raise JaxtexError(f"mesh triangles must have shape (t, 3) with t > 0, got {tris.shape}")
    if tris.min() < 0 or tris.max() >= X.shape[0]:
        raise JaxtexError("mesh triangles index nodes outside 0..n-1")
    P = X[tris]
    d1 = P[:, 1] - P[:, 0]
    d2 = P[:, 2] - P[:, 0]
    det = d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0]
    flip = det < 0
    tris[flip] = tris[flip][:, [0, 2, 1]]
    det = np.abs(det)
    scale = max(np.ptp(X[:, 0]), np.ptp(X[:, 1])) ** 2
    if np.any(det <= 1e-14 * scale):
        raise JaxtexError("mesh has degenerate (zero-area) triangles")
    P = X[tris]
    Dm = np.stack([P[:, 1] - P[:, 0], P[:, 2] - P[:, 0]], axis=2)  # (t,2,2) columns
    Dm_inv = np.linalg.inv(Dm)
    area = 0.5 * det

    t = tris.shape[0]
    # Edge opposite local vertex i: (v[i+1], v[i+2]).
    a = tris[:, [1, 2, 0]]
    b = tris[:, [2, 0, 1]]
    lo = np.minimum(a, b).ravel()
    hi = np.maximum(a, b).ravel()
    key = lo * X.shape[0] + hi
    order = np.argsort(key, kind="stable")
    ks = key[order]
    uniq, start, counts = np.unique(ks, return_index=True, return_counts=True)
    if counts.max() > 2:
        raise JaxtexError("mesh is not a manifold: an edge is shared by more than 2 triangles")
    half_tri = np.repeat(np.arange(t), 3)
    half_loc = np.tile(np.arange(3), t)
    edges = np.stack([uniq // X.shape[0], uniq % X.shape[0]], axis=1)
    edge_tris = -np.ones((uniq.size, 2), dtype=np.int64)
    edge_tris[:, 0] = half_tri[order[start]]
    two = counts == 2
    edge_tris[two, 1] = half_tri[order[start[two] + 1]]
    tri_opp = -np.ones((t, 3), dtype=np.int64)
    h0 = order[start[two]]
    h1 = order[start[two] + 1]
    # Opposite vertex across the edge = the local vertex of the other half-edge's triangle.
    tri_opp[half_tri[h0], half_loc[h0]] = tris[half_tri[h1], half_loc[h1]]
    tri_opp[half_tri[h1], half_loc[h1]] = tris[half_tri[h0], half_loc[h0]]
    try:
        bconn, bG = patch_stencil(X, tris, tri_opp)
    except ValueError:
        raise JaxtexError(
            "mesh is too small for the bending element (a triangle's 6-node patch is "
            "degenerate); use a finer element_m"
        ) from None
    return SheetMesh(
        X=jnp.asarray(X),
        tris=jnp.asarray(tris),
        tri_opp=jnp.asarray(tri_opp),
        edges=jnp.asarray(edges),
        edge_tris=jnp.asarray(edge_tris),
        Dm_inv=jnp.asarray(Dm_inv),
        area=jnp.asarray(area),
        bend_conn=jnp.asarray(bconn),
        bend_G=jnp.asarray(bG),
    )


def _check_size(name: str, value: float, element_m: float) -> None:
    require_positive(name, value, "m")
    require_positive("element_m", element_m, "m")
    if element_m > value * (1 + 1e-12):
        raise JaxtexError(
            f"element_m must be <= {name} ({value!r} m), got {element_m!r} m"
        )


def rect_mesh(width_m: float, height_m: float, element_m: float,
              pattern: str = "diagonal") -> SheetMesh:
    """Structured mesh of a ``width_m`` x ``height_m`` rectangle centred at the origin.

    ``round(width/element)`` x ``round(height/element)`` grid cells (at least 1).
    ``pattern='diagonal'`` (default): every cell split along the same diagonal (2*nx*ny
    triangles, all nodes of valence 6). It is centrally symmetric about the centre
    (x -> -x, y -> -y maps the mesh onto itself) though not mirror symmetric.
    ``pattern='union_jack'``: each cell split into 4 triangles by a centre node (4*nx*ny
    triangles), symmetric under all square symmetries; its bending energy is exactly
    invariant under them (the boundary stencils are chosen per symmetry orbit, see
    :func:`jaxtex.sheet.bending.patch_stencil`).

    Why diagonal by default: the bending element (6-node patch, exact for quadratic
    surfaces) is too soft on the union-jack mesh, and the error does not shrink under
    refinement. The cause is interior, not the boundary: the mesh has two kinds of node
    (corners and centres), and raising all centres by c above a smooth surface adds a
    curvature -8 c / h^2 along the cell edge in every triangle's patch, which the
    minimisation uses to cancel part of the true curvature. For a uniform curvature kappa
    (and D11 = D22, D1122 = 0) the best c = kappa h^2 / 16 (cylinder) or kappa h^2 / 8
    (sphere) lowers the energy to 3/4 or 1/2 (measured: relaxing the interior centres of a
    square at 10 mm takes 14 % / 29 % off, growing towards 25 % / 50 % as the interior
    share grows). Measured: a cantilever's tip deflection 1.08, 1.12, 1.14x the elastica
    at 10, 5, 2.5 mm (diagonal: 1.026, 1.012, 1.005), a simply supported square plate's
    centre deflection 1.75, 1.74, 1.73x Kirchhoff at 20, 10, 5 mm (diagonal: 1.007, 1.003,
    1.001). (An earlier measurement found alternating diagonals, valences 4 and 8, 1.46x
    too soft as well.) Prescribed smooth states (the cylinder tests) are exact to O(h^2)
    on both patterns.
    """
    _check_size("width_m", width_m, element_m)
    _check_size("height_m", height_m, element_m)
    if pattern not in ("diagonal", "union_jack"):
        raise JaxtexError(f"pattern must be 'diagonal' or 'union_jack', got {pattern!r}")
    nx = max(1, int(round(width_m / element_m)))
    ny = max(1, int(round(height_m / element_m)))
    xs = np.linspace(-width_m / 2, width_m / 2, nx + 1)
    ys = np.linspace(-height_m / 2, height_m / 2, ny + 1)
    gx, gy = np.meshgrid(xs, ys, indexing="ij")
    corners = np.stack([gx.ravel(), gy.ravel()], axis=1)
    i, j = np.meshgrid(np.arange(nx), np.arange(ny), indexing="ij")
    i = i.ravel()
    j = j.ravel()
    c00 = i * (ny + 1) + j
    c10 = (i + 1) * (ny + 1) + j
    c11 = (i + 1) * (ny + 1) + j + 1
    c01 = i * (ny + 1) + j + 1
    if pattern == "diagonal":
        tris = np.concatenate([np.stack([c00, c10, c11], 1), np.stack([c00, c11, c01], 1)])
        return mesh_from_arrays(corners, tris)
    cx = 0.5 * (xs[:-1] + xs[1:])
    cy = 0.5 * (ys[:-1] + ys[1:])
    mx, my = np.meshgrid(cx, cy, indexing="ij")
    centres = np.stack([mx.ravel(), my.ravel()], axis=1)
    X = np.concatenate([corners, centres], axis=0)
    m = corners.shape[0] + i * ny + j
    tris = np.concatenate(
        [
            np.stack([c00, c10, m], 1),
            np.stack([c10, c11, m], 1),
            np.stack([c11, c01, m], 1),
            np.stack([c01, c00, m], 1),
        ],
        axis=0,
    )
    return mesh_from_arrays(X, tris)


def square_mesh(side_m: float, element_m: float, pattern: str = "diagonal") -> SheetMesh:
    """Mesh of a square of side ``side_m`` (m) centred at the origin, centrally symmetric
    about its centre (see :func:`rect_mesh` for the patterns)."""
    _check_size("side_m", side_m, element_m)
    return rect_mesh(side_m, side_m, element_m, pattern)


def circle_mesh(radius_m: float, element_m: float) -> SheetMesh:
    """Mesh of a disc of radius ``radius_m`` centred at the origin.

    Nodes on concentric rings (spacing ~``element_m``), connected by a Delaunay
    triangulation (scipy).
    """
    from scipy.spatial import Delaunay

    _check_size("radius_m", radius_m, element_m)
    nr = max(1, int(round(radius_m / element_m)))
    pts = [np.zeros((1, 2))]
    for k in range(1, nr + 1):
        r = radius_m * k / nr
        nk = max(6, int(round(2 * math.pi * r / element_m)))
        phi = 2 * math.pi * (np.arange(nk) + 0.5 * (k % 2)) / nk
        pts.append(np.stack([r * np.cos(phi), r * np.sin(phi)], 1))
    X = np.concatenate(pts, 0)
    tri = Delaunay(X)
    tris = tri.simplices
    # Drop slivers Delaunay may add along the (convex) outer ring.
    P = X[tris]
    d1 = P[:, 1] - P[:, 0]
    d2 = P[:, 2] - P[:, 0]
    det = np.abs(d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0])
    tris = tris[det > 1e-6 * element_m**2]
    return mesh_from_arrays(X, tris)
