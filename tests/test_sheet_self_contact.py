"""Self-contact of the sheet: distance, candidate pairs, crossing test, a closed-form
resting height, and the reduction to the nominal drape when no fold closes."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxtex.sheet.mesh import square_mesh
from jaxtex.sheet.self_contact import (
    candidate_pairs,
    crossings,
    point_triangle_distance,
    self_contact_fn,
)
from jaxtex.solve import NewtonOptions, minimize
from jaxtex.solve.problem import ElementTerm, Problem, nodal_term

TRI = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])


def test_point_triangle_distance_matches_brute_force():
    rng = np.random.default_rng(0)
    tri = TRI + rng.normal(scale=0.1, size=(3, 3))
    u, v = np.meshgrid(np.linspace(0, 1, 401), np.linspace(0, 1, 401))
    keep = u + v <= 1
    pts = (tri[0] + u[keep, None] * (tri[1] - tri[0]) + v[keep, None] * (tri[2] - tri[0]))
    dist = jax.jit(jax.vmap(point_triangle_distance, in_axes=(0, None, None, None)))
    P = rng.uniform(-0.8, 1.6, size=(200, 3))  # inside, edge and vertex regions
    exact = np.asarray(dist(jnp.asarray(P), *map(jnp.asarray, tri)))
    brute = np.min(np.linalg.norm(P[:, None, :] - pts[None], axis=2), axis=1)
    # the sampled minimum is above the exact one by at most the grid spacing
    assert np.all(exact <= brute + 1e-12)
    assert np.max(brute - exact) < 5e-3


def test_candidate_pairs_only_across_a_fold():
    m = square_mesh(0.1, 0.01, "diagonal")
    X, t = np.asarray(m.X), np.asarray(m.tris)
    flat = np.c_[X, np.zeros(len(X))]
    assert len(candidate_pairs(flat, X, t, reach_m=0.02, exclude_m=0.03)) == 0
    # fold the half x > 0 back over the other, 8 mm above it
    folded = flat.copy()
    right = X[:, 0] > 0
    folded[right, 0] = -X[right, 0]
    folded[right, 2] = 0.008
    pairs = candidate_pairs(folded, X, t, reach_m=0.02, exclude_m=0.03)
    assert len(pairs) > 0
    node_right = right[pairs[:, 0]]
    tri_right = np.all(right[pairs[:, 1:]], axis=1)
    tri_left = np.all(~right[pairs[:, 1:]], axis=1)
    # every pair joins the two layers (a node of one, a triangle of the other), apart
    # from triangles that straddle the crease
    assert np.all((node_right & ~tri_right) | (~node_right & ~tri_left))


def test_crossings_counts_a_node_through_the_triangle_only():
    x0 = np.vstack([TRI, [0.2, 0.2, 0.1]])
    pair = np.array([[3, 0, 1, 2]])
    through = x0.copy()
    through[3, 2] = -0.1
    beside = x0.copy()
    beside[3] = [2.0, 2.0, -0.1]  # through the plane, outside the triangle
    along = x0.copy()
    along[3, :2] += 0.05
    assert crossings(x0, through, pair) == 1
    assert crossings(x0, beside, pair) == 0
    assert crossings(x0, along, pair) == 0


def _falling_node(force, kappa, area, thick, delta):
    """A node pushed by ``force`` (N, -z) onto a fixed triangle, 0.5 mm above it."""
    x0 = np.vstack([TRI * 0.01, [0.002, 0.002, 5e-4]])
    sc = ElementTerm(conn=jnp.asarray([[3, 0, 1, 2]]), fn=self_contact_fn,
                     data={"area": jnp.asarray([area]), "thickness": jnp.asarray([thick]),
                           "w": jnp.asarray([1.0])}, name="self_contact")
    push = nodal_term(lambda xl, d, p, ld: force * xl[0, 2], 4, name="push",
                      nodes=[3])
    fixed = np.zeros((4, 3), bool)
    fixed[:3] = True
    fixed[3, :2] = True
    prob = Problem(terms=(sc, push), n_nodes=4).with_dirichlet(fixed)
    params = {"kappa": jnp.asarray(kappa), "delta": jnp.asarray(delta)}
    return prob, x0, params


@pytest.mark.parametrize("force", [1e-3, 0.5])  # penetration inside / beyond the ramp
def test_node_rests_on_the_sheet_at_the_closed_form_height(force):
    kappa, area, thick, delta = 1e9, 1e-4, 2e-4, 2e-4
    prob, x0, params = _falling_node(force, kappa, area, thick, delta)
    opts = NewtonOptions(rtol=0.0, atol=1e-12, max_step=1e-3, max_iter=100)
    r = minimize(prob, x0, params, options=opts,
                 admissible=lambda a, b: crossings(a, b, np.array([[3, 0, 1, 2]])) == 0)
    assert r.converged
    # force balance kappa A phi'(p) = F with phi' = p^2 / (2 delta) (p < delta), else
    # p - delta / 2
    k = force / (kappa * area)
    p = np.sqrt(2 * delta * k) if k < delta / 2 else k + delta / 2
    assert r.x[3, 2] == pytest.approx(thick - p, rel=1e-9, abs=1e-12)
    # the 1 mm Newton steps would carry it through the sheet without the crossing test
    r2 = minimize(prob, x0, params, options=opts)
    assert r2.x[3, 2] < 0


def test_drape_without_closing_folds_equals_the_nominal_model():
    from jaxtex.mold import sphere
    from jaxtex.scenes.drape import drape

    fab = dict(a1111=8559.0, a2222=8559.0, a1212=311.2, a1122=14.2, d11=2e-4, d22=2e-4,
               areal_density=0.08)
    kw = dict(side_m=0.06, element_m=0.01, n_steps=2, progress=False, g=9.81,
              qs_inertia=1e-4, imperfection_m=2e-4, escape_saddles=0)
    mold = sphere(radius=0.1, stroke=0.004, below=True)
    a = drape(fab, mold, **kw)
    b = drape(fab, mold, self_contact_m=5e-4, **kw)
    assert all(s["self_contact_pairs"] == 0 for s in b.step_stats)
    # the zero term changes the floating-point summation order only
    np.testing.assert_allclose(b.final, a.final, atol=1e-9)
