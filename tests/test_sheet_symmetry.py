"""Square symmetries of the sheet model: the union-jack mesh's bending energy is exactly
invariant under all 8 symmetries of the square (the diagonal mesh's under its own 4), its
boundary patches stay exact for quadratic surfaces, and drapes of a balanced fabric on the
union-jack mesh have the four-fold symmetry of the square; rotating the cut by 90 degrees
rotates the drape.

Independent references: the symmetry group itself (a node permutation g with
E(g x) = E(x) for a material with the same symmetry), closed-form second derivatives of
quadratic surfaces, and the closed-form cylinder energy D kappa^2 / 2 per area.
"""

import jax.numpy as jnp
import numpy as np
import pytest

from jaxtex.mold import punch_die, sphere
from jaxtex.scenes.drape import drape
from jaxtex.sheet import bending_energy, from_entries, rect_mesh, square_mesh

# the symmetries of the square as 2x2 maps of the (centred) reference plane
SQUARE = {
    "rot90": np.array([[0.0, -1.0], [1.0, 0.0]]),
    "rot180": -np.eye(2),
    "rot270": np.array([[0.0, 1.0], [-1.0, 0.0]]),
    "mirror_x": np.diag([-1.0, 1.0]),
    "mirror_y": np.diag([1.0, -1.0]),
    "mirror_diag": np.array([[0.0, 1.0], [1.0, 0.0]]),
    "mirror_antidiag": np.array([[0.0, -1.0], [-1.0, 0.0]]),
}
DIAGONAL_SYMS = ("rot180", "mirror_diag", "mirror_antidiag")


def _node_map(mesh, A):
    """p with X[p[i]] = A X[i] if A maps the mesh (nodes and triangles) onto itself, else
    None."""
    X = np.asarray(mesh.X)
    d = np.linalg.norm((X @ A.T)[:, None, :] - X[None, :, :], axis=2)
    p = d.argmin(axis=1)
    if not np.all(d[np.arange(len(p)), p] < 1e-12):
        return None
    tris = np.asarray(mesh.tris)
    ref = {tuple(r) for r in np.sort(tris, axis=1)}
    img = {tuple(r) for r in np.sort(p[tris], axis=1)}
    return p if img == ref else None


def _apply(x, p, A):
    """The state g x: node i's position, transformed by A (in-plane), moves to node p[i]."""
    A3 = np.eye(3)
    A3[:2, :2] = A
    y = np.empty_like(x)
    y[p] = x @ A3.T
    return y


def _smooth_state(X, seed=0, amp=0.004):
    """A random smooth deformation (in-plane and out-of-plane) of the flat sheet."""
    rng = np.random.default_rng(seed)
    L = np.ptp(X[:, 0])
    x = np.zeros((len(X), 3))
    x[:, :2] = X
    for c in range(3):
        for _ in range(4):
            k = rng.uniform(-8.0, 8.0, 2) / L
            x[:, c] += amp * rng.standard_normal() * np.sin(X @ k + rng.uniform(0, 2 * np.pi))
    return x


def _balanced(mesh, cut=0.0):
    # D11 = D22, no D13/D23: invariant under the square group at cut angle 0
    return from_entries(mesh, 1e4, 1e4, 1e3, 0.0, 2e-4, 2e-4, 0.3, cut_angle_rad=cut,
                        d1212=0.4e-4, d1122=0.1e-4)


@pytest.mark.parametrize(
    "side, pattern, syms",
    [(0.06, "union_jack", tuple(SQUARE)),   # 6 x 6 cells
     (0.07, "union_jack", tuple(SQUARE)),   # odd: boundary triangles fixed by mirrors
     (0.07, "diagonal", DIAGONAL_SYMS)],
)
def test_bending_energy_invariant_under_mesh_symmetries(side, pattern, syms):
    mesh = square_mesh(side, 0.01, pattern)
    mat = _balanced(mesh)
    X = np.asarray(mesh.X)
    x = _smooth_state(X)
    e0 = float(bending_energy(jnp.asarray(x), mesh, mat))
    assert e0 > 0
    for name in syms:
        p = _node_map(mesh, SQUARE[name])
        assert p is not None, name
        e1 = float(bending_energy(jnp.asarray(_apply(x, p, SQUARE[name])), mesh, mat))
        assert abs(e1 / e0 - 1) < 1e-12, (name, e1 / e0 - 1)
    if pattern == "diagonal":  # the quarter turn is not a symmetry of the diagonal mesh
        assert _node_map(mesh, SQUARE["rot90"]) is None


@pytest.mark.parametrize("side", [0.06, 0.07])
def test_union_jack_patches_exact_for_quadratics(side):
    """Every patch (boundary ones with their substitute nodes included) reproduces the
    constant second derivatives of a quadratic position field exactly."""
    mesh = square_mesh(side, 0.01, "union_jack")
    X = np.asarray(mesh.X)
    H = np.array([[3.0, -1.0, 0.5], [0.2, 2.0, -0.7], [1.5, 4.0, 2.5]])  # rows: d11, d22, d12
    x = np.zeros((len(X), 3))
    x[:, :2] = X + 0.1 * X[:, ::-1]  # an affine part, which the patch ignores
    x += (0.5 * X[:, :1] ** 2 * H[0] + 0.5 * X[:, 1:] ** 2 * H[1]
          + X[:, :1] * X[:, 1:] * H[2])
    got = np.einsum("tij,tjc->tic", np.asarray(mesh.bend_G), x[np.asarray(mesh.bend_conn)])
    np.testing.assert_allclose(got, np.broadcast_to(H, got.shape), rtol=0, atol=1e-8)


def _cylinder(X, R, d):
    d = np.asarray(d, float)
    q = np.array([-d[1], d[0]])
    s, t = X @ d, X @ q
    x = np.outer(R * np.sin(s / R), np.r_[d, 0.0]) + np.outer(t, np.r_[q, 0.0])
    x[:, 2] = R * (1 - np.cos(s / R))
    return x


@pytest.mark.parametrize("direction", [(1.0, 0.0), (0.0, 1.0)])
def test_union_jack_cylinder_energy_converges(direction):
    """Isometric cylinder on the union-jack mesh (odd cell counts at 20 mm): energy ->
    D kappa^2 / 2 * area, error decreasing under refinement, < 0.1 % on the finest
    (measured -7.3e-5 and +5.5e-5 at 5 mm)."""
    L, W, R, D11, D22 = 0.2, 0.1, 0.15, 2.0e-4, 0.5e-4
    want = 0.5 * (D11 if direction[0] else D22) / R**2 * L * W
    errs = []
    for h in (0.02, 0.01, 0.005):
        mesh = rect_mesh(L, W, h, "union_jack")
        mat = from_entries(mesh, 1e4, 1e4, 1e3, 0.0, D11, D22, 0.3, d1212=0.4e-4,
                           d1122=0.1e-4)
        x = _cylinder(np.asarray(mesh.X), R, direction)
        errs.append(abs(float(bending_energy(jnp.asarray(x), mesh, mat)) / want - 1))
    assert errs[0] > errs[1] > errs[2]
    assert errs[2] < 1e-3


# -- drapes -------------------------------------------------------------------------------

BAL = dict(a1111=8559.0, a2222=8559.0, a1212=311.2, a1122=14.2, d11=2e-4, d22=2e-4,
           areal_density=0.08)
KW = dict(side_m=0.06, element_m=0.01, n_steps=2, progress=False, g=9.81, qs_inertia=1e-4,
          imperfection_m=0.0, rtol=1e-9, mesh_pattern="union_jack")
MOLD = sphere(radius=0.1, stroke=0.004, below=True)


def test_union_jack_drape_has_square_symmetry():
    res = drape(BAL, MOLD, **KW)
    assert res.completed
    x = res.final
    scale = np.max(np.abs(x - res.x0))
    assert scale > 1e-3  # it did deform (the edges sag by millimetres)
    for name, A in SQUARE.items():
        p = _node_map(res.mesh, A)
        assert p is not None, name
        err = np.max(np.abs(_apply(x, p, A) - x))
        assert err < 1e-6 * scale, (name, err / scale)


def test_rotated_cut_rotates_the_drape():
    # anisotropic fabric: the warp at 110 degrees is the warp at 20 degrees turned by a
    # quarter turn, so the drapes are related by that turn of the mesh
    ani = dict(BAL, a2222=0.5 * BAL["a1111"], d22=0.5 * BAL["d11"])
    r1 = drape(ani, MOLD, cut_angle_deg=20.0, **KW)
    r2 = drape(ani, MOLD, cut_angle_deg=110.0, **KW)
    A = SQUARE["rot90"]
    p = _node_map(r1.mesh, A)
    x1, x2 = r1.final, r2.final
    scale = np.max(np.abs(x1 - r1.x0))
    assert np.max(np.abs(_apply(x1, p, A) - x2)) < 1e-6 * scale
    # not a trivial pass: the anisotropic drape is not itself four-fold symmetric
    assert np.max(np.abs(_apply(x1, p, A) - x1)) > 1e-3 * scale


@pytest.mark.slow
def test_union_jack_punch_die_drape_has_square_symmetry():
    # a small punch and die (3 mm elements: 841 nodes); ~50 s, so marked slow
    mold = punch_die(punch_radius=0.03, die_radius=0.033, die_fillet=0.004, stroke=0.005)
    res = drape(BAL, mold, **dict(KW, element_m=0.003, g=9.81))
    assert res.completed
    x = res.final
    scale = np.max(np.abs(x - res.x0))
    assert scale > 4e-3  # the punch pushed the centre down by its stroke
    for name, A in SQUARE.items():
        err = np.max(np.abs(_apply(x, _node_map(res.mesh, A), A) - x))
        assert err < 1e-6 * scale, (name, err / scale)
