"""The unit cell's finite-shear law in the drape (jaxtex.sheet.shear_law): its limit at
small shear, its gradient through the adjoint, its energy against the closed form."""

import math

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from drape_setup import BAL, MOLD, PROC, TIGHT, draw_in

from jaxtex.scenes import drape_scene, drape_states
from jaxtex.unitcell.shear import energy_density, make_law


def test_triangle_energy_is_area_times_the_law_under_pure_shear():
    from jaxtex.sheet.energy import sheet_problem
    from jaxtex.sheet.handover import uniform_material
    from jaxtex.sheet.mesh import square_mesh
    from jaxtex.sheet.shear_law import shear_law_term, with_shear_law
    from jaxtex.solve.newton import energy_and_grad

    mesh = square_mesh(0.04, 0.01)
    A = jnp.array([[8559.0, 14.2, 0.0], [14.2, 8559.0, 0.0], [0.0, 0.0, 311.2]])
    law = make_law(311.2, jam_stiffness=(2e3, 2e3), cover=(0.7, 0.7))
    mat = with_shear_law(uniform_material(mesh.n_tris, A, 1e-4 * jnp.eye(3), 0.1), law)
    assert float(mat.A[0, 2, 2]) == 0.0 and float(mat.A[0, 0, 0]) == 8559.0
    problem = sheet_problem(mesh, bending=False).with_terms(shear_law_term(mesh))
    g = math.radians(40.0)
    # the frame's pure shear: yarns stay inextensible, their angle changes by gamma
    F = jnp.array([[math.cos(g / 2), math.sin(g / 2)], [math.sin(g / 2), math.cos(g / 2)]])
    X = mesh.reference_positions()
    x = jnp.concatenate([X[:, :2] @ F.T, X[:, 2:]], axis=1)
    E, _ = energy_and_grad(problem, x, {"material": mat})
    assert float(E) == pytest.approx(0.04**2 * float(energy_density(law, g)), rel=1e-9)


@pytest.fixture(scope="module")
def scenes():
    lin = drape_scene(BAL, PROC, MOLD, **TIGHT)
    law = make_law(BAL["a1212"])  # no jamming: 1/2 a1212 gamma^2
    return lin, drape_scene(BAL, PROC, MOLD, shear_law=law, **TIGHT)


def test_law_without_jamming_is_the_linear_membrane_at_small_shear(scenes):
    lin, withlaw = scenes
    x0 = np.asarray(drape_states(lin))[-1]
    x1 = np.asarray(drape_states(withlaw))[-1]
    moved = np.max(np.abs(x0 - np.asarray(lin.mesh.reference_positions())))
    # SVK: 1/2 a1212 sin^2 gamma (and stretch coupling), law: 1/2 a1212 gamma^2; at the
    # small shear of this drape they differ at fourth order
    assert np.max(np.abs(x1 - x0)) < 1e-3 * moved
    assert np.max(np.abs(x1 - x0)) > 0  # a different term, not the same one


def test_gradient_through_the_law_matches_central_differences(scenes):
    _, withlaw = scenes

    def f(a1212, k):
        law = make_law(a1212, jam_stiffness=(k, k), cover=(0.9, 0.9))
        s = eqx.tree_at(lambda q: q.material.shear_law, withlaw, law)
        return draw_in(drape_states(s))

    a, k = jnp.asarray(311.2), jnp.asarray(2e4)
    ga, gk = jax.grad(f, argnums=(0, 1))(a, k)
    for g, v, which in ((ga, a, 0), (gk, k, 1)):
        h = 1e-3 * float(v)
        args_p = [a, k]
        args_m = [a, k]
        args_p[which] = v + h
        args_m[which] = v - h
        fd = (float(f(*args_p)) - float(f(*args_m))) / (2 * h)
        assert abs(fd) > 0
        assert float(g) == pytest.approx(fd, rel=1e-4)


def test_unit_cell_law_needs_a_fabric_spec():
    from jaxtex.errors import JaxtexError

    with pytest.raises(JaxtexError, match="unit_cell"):
        drape_scene(BAL, PROC, MOLD, shear_law="unit_cell", **TIGHT)


def test_mosaic_scales_the_law_per_element_and_keeps_it():
    """A mosaic keeps the material's shear law and scales its energy per element as it
    scales A: the sheared sheet's law energy is sum_e f_e area_e W(gamma) (f_e the
    mosaic factor), and its gradient matches the element-wise closed-form Hessian."""
    from jaxtex.sheet.handover import uniform_material
    from jaxtex.sheet.material import mosaic_material
    from jaxtex.sheet.mesh import square_mesh
    from jaxtex.sheet.shear_law import (
        _shear_law_fn,
        _shear_law_hessian,
        shear_law_term,
        with_shear_law,
    )

    mesh = square_mesh(0.08, 0.01)
    A = jnp.array([[8559.0, 14.2, 0.0], [14.2, 8559.0, 0.0], [0.0, 0.0, 311.2]])
    law = make_law(311.2, jam_stiffness=(2e3, 2e3), cover=(0.7, 0.7))
    mat = with_shear_law(uniform_material(mesh.n_tris, A, 1e-4 * jnp.eye(3), 0.1), law)
    mos = mosaic_material(mat, mesh, {"n_tiles": 2, "tile_fraction": 0.5,
                                      "stiff_factor": 10.0, "soft_factor": 1.0})
    assert mos.shear_law is mat.shear_law
    fac = np.asarray(mos.A[:, 0, 0]) / 8559.0
    np.testing.assert_allclose(np.asarray(mos.shear_scale), fac, rtol=1e-14)
    assert set(np.round(fac, 12)) == {1.0, 10.0}
    term = shear_law_term(mesh)
    g = math.radians(30.0)
    F = jnp.array([[math.cos(g / 2), math.sin(g / 2)], [math.sin(g / 2), math.cos(g / 2)]])
    X = mesh.reference_positions()
    x = jnp.concatenate([X[:, :2] @ F.T, X[:, 2:]], axis=1)
    xl = x[term.conn]
    E = jax.vmap(_shear_law_fn, in_axes=(0, 0, None, None))(xl, term.data, mos, None)
    np.testing.assert_allclose(np.asarray(E), fac * np.asarray(mesh.area)
                               * float(energy_density(law, g)), rtol=1e-9)
    # the closed-form element Hessian carries the factor: it equals autodiff's
    xp = xl + 1e-3 * jax.random.normal(jax.random.PRNGKey(0), xl.shape)
    H = jax.vmap(_shear_law_hessian, in_axes=(0, 0, None, None))(xp, term.data, mos, None)
    Had = jax.vmap(lambda a, d: jax.hessian(lambda y: _shear_law_fn(y, d, mos, None))(a)
                   .reshape(9, 9))(xp, term.data)
    np.testing.assert_allclose(np.asarray(H), np.asarray(Had), rtol=1e-7,
                               atol=1e-9 * float(jnp.abs(Had).max()))
