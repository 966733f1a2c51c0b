"""The unit cell's finite-shear law on a sheet: the element term that replaces the linear
St. Venant-Kirchhoff a1212 term of the membrane.

A :class:`~jaxtex.sheet.material.SheetMaterial` whose ``shear_law`` is a
:class:`~jaxtex.unitcell.shear.ShearLaw` carries its in-plane shear by that law: per
triangle the energy area * W(gamma) (J), gamma the change of the angle between the
deformed warp and weft tangents a_i = F R e_i, sin gamma = a1.a2 / (|a1| |a2|)
(:func:`jaxtex.unitcell.shear.energy_density`: crossover friction, slip, jamming with
locking from the yarn geometry). :func:`with_shear_law` sets the law and zeroes the
membrane's A[2, 2] (a1212) so that the shear is not counted twice; the other entries of A
(yarn stretch, coupling) stay in the membrane term. Used by every scene that carries the
law: the 3-D shear frame, the bias extension and the drape.
"""

from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp

from jaxtex.sheet.material import SheetMaterial, element_field
from jaxtex.unitcell import shear as sl


def with_shear_law(material: SheetMaterial, law: sl.ShearLaw) -> SheetMaterial:
    """``material`` with ``shear_law = law`` and its linear a1212 (A[:, 2, 2]) set to 0."""
    mat = eqx.tree_at(lambda m: m.A, material, material.A.at[:, 2, 2].set(0.0))
    return eqx.tree_at(lambda m: m.shear_law, mat, law,
                       is_leaf=lambda x: x is None)


#: |sin gamma| is clipped below 1 so that arcsin and 1 / cos gamma stay finite.
_SIN_CLIP = 0.999999


def _angle_of(a1, a2):
    """gamma (rad) between the deformed warp and weft tangents a1, a2 (3,):
    sin gamma = a1.a2 / (|a1| |a2|)."""
    s = jnp.dot(a1, a2) / jnp.sqrt(jnp.dot(a1, a1) * jnp.dot(a2, a2))
    return jnp.arcsin(jnp.clip(s, -_SIN_CLIP, _SIN_CLIP))


def shear_angle(xl, Dm_inv, cut_angle_rad):
    """gamma (rad) of one triangle: nodes ``xl`` (3, 3), reference inverse ``Dm_inv``
    (2, 2), warp at ``cut_angle_rad`` to the mesh x axis."""
    from jaxtex.sheet.membrane import rotation

    R = rotation(cut_angle_rad)
    Ds = jnp.stack([xl[1] - xl[0], xl[2] - xl[0]], axis=1)
    a = Ds @ Dm_inv @ R
    return _angle_of(a[:, 0], a[:, 1])


def _shear_law_fn(xl, d, params, load):
    """area * s * W(gamma) of one triangle (J), the law of the params' material, s its
    ``shear_scale`` on the element."""
    from jaxtex.sheet.energy import material_of

    mat = material_of(params)
    ang = element_field(mat.cut_angle_rad, d["eid"])
    area = d["area"] * element_field(mat.shear_scale, d["eid"])
    return area * sl.energy_density(mat.shear_law, shear_angle(xl, d["Dm_inv"], ang))


def _shear_law_hessian(xl, d, params, load):
    """Exact Hessian (9, 9) of :func:`_shear_law_fn` in closed form (J/m^2; node-major):
    B M B^T in the frame of the yarn tangents (:func:`angle_frame_hessian`), assembled
    from 3 x 3 blocks without forming the 9 x 6 map (:func:`_node_blocks`). Tested
    against forward-over-reverse products of the energy; measured on sample A's 10 mm
    drape (4050 triangles): see ``benchmarks/results/shear_law_projection.json``."""
    return _closed_form_hessian(xl, d, params, _exact_coefficients)


def tangent_space_hessian(xl, d, params):
    """(K (9, 6), H_a (6, 6)): the shear law's element Hessian factored through the
    deformed warp and weft tangents. gamma depends on the nodes only through
    a = B^T x (2 x 3; B = E Dm_inv R, E = [[-1, -1], [1, 0], [0, 1]]), a linear map, so
    the exact element Hessian is K H_a K^T with K = B kron I3 and H_a the Hessian of
    area * W(gamma(a)) in the six tangent components (J/m^2; by autodiff: the reference
    the closed forms below are tested against)."""
    K, a, law, area = _tangent_map(xl, d, params)

    def w(a6):
        return area * sl.energy_density(law, _angle_of(a6[:3], a6[3:]))

    return K, jax.hessian(w)(a)


def _mm(a, b):
    """a @ b for small matrices as a broadcast product and a sum over the shared index:
    XLA's CPU matmul splits its sums across threads by the thread count, so a batched
    ``@`` gave Hessians that differ in the last bits between 1 and 2 threads (and a drape
    another path); this sum has one order whatever the threads."""
    return jnp.sum(a[..., :, :, None] * b[..., None, :, :], axis=-2)


def _abs_sym2(a, b, d):
    """|M| (eigenvalues replaced by their absolute values) of the symmetric 2 x 2
    M = [[a, b], [b, d]], elementwise over arrays: (a', b', d'). With M = l1 P1 + l2 P2,
    P1 = (M - l2 I) / (l1 - l2): |M| = (|l1| - |l2|) P1 + |l2| I."""
    m, r = 0.5 * (a + d), jnp.sqrt(0.25 * (a - d) ** 2 + b * b)
    l1, l2 = m + r, m - r
    close = 2.0 * r <= 1e-12 * (jnp.abs(l1) + jnp.abs(l2)) + 1e-300
    f = jnp.where(close, 0.0, (jnp.abs(l1) - jnp.abs(l2)) / jnp.where(close, 1.0, 2.0 * r))
    diag = jnp.where(close, jnp.abs(m), jnp.abs(l2) - f * l2)
    return diag + f * a, f * b, diag + f * d


def _frame_vectors(a6):
    """(u, p1, v, p2, n, r1, r2, c, cg) of :func:`angle_frame`."""
    a1, a2 = a6[:3], a6[3:]
    r1, r2 = jnp.linalg.norm(a1), jnp.linalg.norm(a2)
    u, v = a1 / r1, a2 / r2
    c = jnp.clip(jnp.dot(u, v), -_SIN_CLIP, _SIN_CLIP)
    cg = jnp.sqrt(1.0 - c * c)
    p1, p2 = (v - c * u) / cg, (u - c * v) / cg
    n = jnp.cross(u, v) / cg
    return u, p1, v, p2, n, r1, r2, c, cg


def angle_frame(a6):
    """(Q (6, 6) orthogonal, r1, r2, c, cg): the frame in which the Hessian of the shear
    angle gamma(a1, a2) (sin gamma = a1.a2 / (|a1| |a2|), a6 = (a1, a2)) is block diagonal.
    Columns: (u, 0), (p1, 0), (0, v), (0, p2), (n, 0), (0, n) with u, v the unit tangents,
    p1 the unit vector in their plane normal to u toward v, p2 likewise, n = u x v /
    |u x v|; c = sin gamma, cg = cos gamma."""
    u, p1, v, p2, n, r1, r2, c, cg = _frame_vectors(a6)
    z = jnp.zeros(3)
    cols = [jnp.concatenate(q) for q in ((u, z), (p1, z), (z, v), (z, p2), (n, z), (z, n))]
    return jnp.stack(cols, axis=1), r1, r2, c, cg


def angle_frame_hessian(a6, w1, w2):
    """(Q, M): the Hessian of area * W(gamma(a)) in the six tangent components is
    Q M Q^T, with w1 = area W'(gamma), w2 = area W''(gamma) (J). In the frame of
    :func:`angle_frame` (grad gamma = (p1 / r1, p2 / r2)) M has an in-plane block on
    (u, p1, v, p2), w2 g g^T + w1 [[0, -1], [-1, 0]] / r_i^2 per vector, and an
    out-of-plane block on (n, n): w1 [[-tan(gamma) / r1^2, 1 / (r1 r2 cos gamma)],
    [1 / (r1 r2 cos gamma), -tan(gamma) / r2^2]]."""
    Q, r1, r2, c, cg = angle_frame(a6)
    tg = c / cg
    g = jnp.array([0.0, 1.0 / r1, 0.0, 1.0 / r2])
    inp = w2 * jnp.outer(g, g) + w1 * jnp.array(
        [[0.0, -1.0 / r1**2, 0.0, 0.0], [-1.0 / r1**2, 0.0, 0.0, 0.0],
         [0.0, 0.0, 0.0, -1.0 / r2**2], [0.0, 0.0, -1.0 / r2**2, 0.0]])
    out = w1 * jnp.array([[-tg / r1**2, 1.0 / (r1 * r2 * cg)],
                          [1.0 / (r1 * r2 * cg), -tg / r2**2]])
    M = jnp.zeros((6, 6)).at[:4, :4].set(inp).at[4:, 4:].set(out)
    return Q, M


def angle_frame_abs_hessian(a6, w1, w2):
    """A positive semi-definite substitute (6, 6) for the Hessian of area * W(gamma(a)),
    in closed form (no eigen-solver): Q |M| Q^T with M of :func:`angle_frame_hessian`.
    The out-of-plane 2 x 2 block is replaced by its absolute value exactly. The in-plane
    4 x 4 block is D Mt D with D = diag(1/r1, 1/r1, 1/r2, 1/r2); Mt splits into the sums
    and differences of the two tangents' (radial, normal) pairs, two 2 x 2 blocks
    [[0, -w1], [-w1, 2 w2]] and [[0, -w1], [-w1, 0]], each replaced by its absolute value:
    D |Mt| D, exactly the absolute value of the block when r1 = r2 (yarn stretches are
    1e-3 or less in a drape) and positive semi-definite always."""
    vec = _frame_vectors(a6)
    A4 = _frame_blocks(vec, _abs_coefficients(vec, w1, w2))
    return A4.transpose(0, 2, 1, 3).reshape(6, 6)


def _exact_coefficients(vec, w1, w2):
    """The nonzero entries of M (:func:`angle_frame_hessian`) as a dict {(k, l): value},
    k <= l, frame columns 0..5 = u, p1, v, p2, n1, n2."""
    r1, r2, c, cg = vec[5:]
    tg = c / cg
    return {(0, 1): -w1 / r1**2, (1, 1): w2 / r1**2, (1, 3): w2 / (r1 * r2),
            (2, 3): -w1 / r2**2, (3, 3): w2 / r2**2, (4, 4): -w1 * tg / r1**2,
            (4, 5): w1 / (r1 * r2 * cg), (5, 5): -w1 * tg / r2**2}


def _abs_coefficients(vec, w1, w2):
    """The entries of |M| (:func:`angle_frame_abs_hessian`) as in
    :func:`_exact_coefficients`."""
    r1, r2, c, cg = vec[5:]
    tg = c / cg
    sa, sb, sd = _abs_sym2(0.0 * w1, -w1, 2.0 * w2)   # sum pair: radial, normal
    da = jnp.abs(w1)                                 # difference pair: |w1| I
    # back from (sum, difference) to (tangent 1, tangent 2), scaled by D
    s11, s12, s22 = 0.5 / r1**2, 0.5 / (r1 * r2), 0.5 / r2**2
    oa, ob, od = _abs_sym2(-w1 * tg / r1**2, w1 / (r1 * r2 * cg), -w1 * tg / r2**2)
    return {(0, 0): s11 * (sa + da), (0, 1): s11 * sb, (1, 1): s11 * (sd + da),
            (0, 2): s12 * (sa - da), (0, 3): s12 * sb, (1, 2): s12 * sb,
            (1, 3): s12 * (sd - da), (2, 2): s22 * (sa + da), (2, 3): s22 * sb,
            (3, 3): s22 * (sd + da), (4, 4): oa, (4, 5): ob, (5, 5): od}


#: which tangent (0: warp a1, 1: weft a2) each frame column belongs to
_COLUMN_SIDE = (0, 0, 1, 1, 0, 1)


def _frame_blocks(vec, coef):
    """Q M Q^T (symmetric M given by ``coef`` {(k, l): value}, k <= l) as 3 x 3 blocks
    (2, 2, 3, 3) over (warp, weft) tangents: a sum of outer products of the frame
    vectors, elementwise only (no small matmuls: their sums are thread-dependent on
    XLA's CPU backend, and they are slow when vmapped)."""
    u, p1, v, p2, n = vec[:5]
    cols = (u, p1, v, p2, n, n)
    blk = [[jnp.zeros((3, 3)) for _ in range(2)] for _ in range(2)]
    for (k, m), val in coef.items():
        sk, sm = _COLUMN_SIDE[k], _COLUMN_SIDE[m]
        o = val * (cols[k][:, None] * cols[m][None, :])
        blk[sk][sm] = blk[sk][sm] + o
        if k != m:
            blk[sm][sk] = blk[sm][sk] + o.T
    return jnp.stack([jnp.stack(row) for row in blk])


def _materialized(B, vec, coef):
    """(B, Q M Q^T in blocks) with B, the frame vectors and M's entries first packed into
    one array behind an optimisation barrier. Without it XLA's CPU fusion recomputes the
    entries (square roots, divisions) inside every one of the 81 outputs: 30.6 ms against
    3.1 ms per projected assembly of A's 10 mm drape (4050 triangles)."""
    keys = list(coef)
    packed = jax.lax.optimization_barrier(jnp.concatenate(
        [B.reshape(-1), jnp.concatenate(vec[:5]), jnp.stack([coef[k] for k in keys])]))
    frame = tuple(packed[6 + 3 * i:9 + 3 * i] for i in range(5))
    return packed[:6].reshape(3, 2), _frame_blocks(frame, dict(zip(keys, packed[21:],
                                                                   strict=True)))


def _node_blocks(B, A4):
    """K A K^T (9, 9), node-major, for K = B kron I3 (B (3, 2)) and A in blocks (2, 2,
    3, 3): block (i, j) = sum_kl B_ik B_jl A_kl."""
    H = jnp.sum(B[:, None, :, None, None, None] * B[None, :, None, :, None, None]
                * A4[None, None], axis=(2, 3))
    return H.transpose(0, 2, 1, 3).reshape(9, 9)


def _law_slopes(law, area, g):
    """(area W'(g), area W''(g)) (J)."""
    def w(t):
        return area * sl.energy_density(law, t)

    w1 = jax.grad(w)
    return w1(g), jax.grad(w1)(g)


def _tangent_basis(xl, d, params):
    """(B (3, 2), a (6,), law, area): the tangents a = B^T x of one triangle
    (:func:`tangent_space_hessian`)."""
    from jaxtex.sheet.energy import material_of
    from jaxtex.sheet.membrane import rotation

    mat = material_of(params)
    ang = element_field(mat.cut_angle_rad, d["eid"])
    E = jnp.array([[-1.0, -1.0], [1.0, 0.0], [0.0, 1.0]])
    B = _mm(_mm(E, d["Dm_inv"]), rotation(ang))
    area = d["area"] * element_field(mat.shear_scale, d["eid"])
    return B, _mm(B.T, xl).reshape(6), mat.shear_law, area


def _tangent_map(xl, d, params):
    """(K (9, 6), a (6,), law, area): the linear map of the nodes to the tangents,
    a = B^T x, K = B kron I3 (:func:`tangent_space_hessian`)."""
    B, a, law, area = _tangent_basis(xl, d, params)
    return jnp.kron(B, jnp.eye(3)), a, law, area


def _shear_law_psd_hessian(xl, d, params, load):
    """A positive semi-definite element Hessian (9, 9) for the projected Newton step,
    in closed form: K A K^T with A = :func:`angle_frame_abs_hessian` of the tangents
    (no eigen-decomposition, no small matmuls; measured on sample A's 10 mm drape, 4050
    triangles: see ``benchmarks/results/shear_law_projection.json``)."""
    return _closed_form_hessian(xl, d, params, _abs_coefficients)


def _closed_form_hessian(xl, d, params, coefficients):
    """B M B^T (9, 9) of one triangle with M's frame entries from ``coefficients(frame
    vectors, area W', area W'')``: :func:`_exact_coefficients` or
    :func:`_abs_coefficients`."""
    B, a, law, area = _tangent_basis(xl, d, params)
    vec = _frame_vectors(a)
    w1, w2 = _law_slopes(law, area, jnp.arcsin(vec[7]))
    return _node_blocks(*_materialized(B, vec, coefficients(vec, w1, w2)))


def shear_law_term(mesh):
    """The :class:`~jaxtex.solve.problem.ElementTerm` of the material's shear law (the
    params' material must have a ``shear_law``)."""
    from jaxtex.solve.problem import ElementTerm

    d = dict(Dm_inv=mesh.Dm_inv, area=mesh.area, eid=jnp.arange(mesh.n_tris))
    return ElementTerm(conn=mesh.tris, fn=_shear_law_fn, data=d, name="shear_law",
                       hessian_fn=_shear_law_hessian, psd_hessian=_shear_law_psd_hessian)
