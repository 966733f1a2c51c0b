"""The fabric -> sheet hand-over (jaxtex.sheet.handover) and per-element material fields."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxtex.errors import JaxtexError
from jaxtex.sheet.energy import sheet_problem
from jaxtex.sheet.handover import (
    fabric_areal_density,
    resolve_stiffness,
    sheet_fields,
    stiffness_from_entries,
    uniform_material,
)
from jaxtex.sheet.mesh import square_mesh

ENTRIES = dict(a1111=8559.0, a2222=6000.0, a1212=311.2, a1122=14.2, d11=2e-4, d22=1.5e-4,
               areal_density=0.08)


def test_sheet_fields_of_a_preset_match_the_host_resolution():
    from jaxtex.fabric import preset

    spec = preset("A")
    A, D, rho = sheet_fields(spec)
    st, got = resolve_stiffness("A")
    assert got is not None
    np.testing.assert_allclose(np.asarray(A), st.A, rtol=1e-12)
    np.testing.assert_allclose(np.asarray(D), st.D, rtol=1e-12)
    # areal density: titer x thread density summed over warp and weft (80 g/m^2 sample)
    assert float(rho) == pytest.approx(float(fabric_areal_density(spec)))
    assert 0.07 < float(rho) < 0.09


def test_entries_are_differentiable():
    # traced entries skip the host validation and give the Voigt matrix entry itself
    def a1212_of(x):
        return stiffness_from_entries(**dict(ENTRIES, a1212=x)).A[2, 2]

    assert float(jax.grad(a1212_of)(311.2)) == 1.0
    with pytest.raises(JaxtexError, match="a1212"):
        stiffness_from_entries(**dict(ENTRIES, a1212=-1.0))


def test_per_element_yarn_angle_field_equals_the_scalar_angle():
    mesh = square_mesh(0.06, 0.01)
    st = stiffness_from_entries(**ENTRIES)
    prob = sheet_problem(mesh)
    x = mesh.reference_positions() + 1e-3 * jnp.sin(mesh.reference_positions() * 40.0)
    scalar = uniform_material(mesh.n_tris, st.A, st.D, 0.08, 0.3)
    field = uniform_material(mesh.n_tris, st.A, st.D, 0.08, jnp.full(mesh.n_tris, 0.3))
    e_s, e_f = (float(prob.energy(x, m)) for m in (scalar, field))
    assert e_f == pytest.approx(e_s, rel=1e-13)
    # a misalignment field (one element's yarns turned) changes the energy
    turned = uniform_material(mesh.n_tris, st.A, st.D, 0.08,
                              jnp.full(mesh.n_tris, 0.3).at[7].set(0.8))
    assert abs(float(prob.energy(x, turned)) - e_s) > 1e-9 * abs(e_s)
