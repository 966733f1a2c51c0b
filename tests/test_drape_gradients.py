"""jax.grad through the drape (custom_vjp + trajectory adjoint) vs central differences.

Small mesh (60 mm square, 10 mm grid, 85 nodes) on a rising ball under gravity, with
tool friction and contact active and the specimen placed off the pole and at a cut angle
(no symmetry makes a derivative vanish). One ``jax.grad`` gives every derivative; each
is checked against a central difference that holds the solver constants of the base
scene (``constants=``). Solved to a tight force tolerance (rtol 1e-9), the FD step
h = 1e-3 x the value (1e-4 for the friction coefficient, 1e-2 deg for angles, 1e-4 m for
offsets) leaves a truncation error far below the asserted 1e-4 relative.
"""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from drape_setup import BAL, KW, MOLD, PROC, TIGHT, draw_in

from jaxtex.scenes import drape_scene, drape_states


def material_of(entries, base):
    """The base scene's material with uniform A, D from ``entries`` (a jnp function)."""
    A = jnp.array([[entries["a1111"], entries["a1122"], 0.0],
                   [entries["a1122"], entries["a2222"], 0.0], [0.0, 0.0, entries["a1212"]]])
    D = jnp.diag(jnp.array([entries["d11"], entries["d22"], 1e-4]))
    t = base.material.A.shape[0]
    return eqx.tree_at(lambda m: (m.A, m.D), base.material,
                       (jnp.broadcast_to(A, (t, 3, 3)), jnp.broadcast_to(D, (t, 3, 3))))


@pytest.fixture(scope="module")
def base():
    return drape_scene(BAL, PROC, MOLD, **TIGHT)


def _loss(base):
    def f(entries, proc):
        s = eqx.tree_at(lambda q: (q.material, q.process), base,
                        (material_of(entries, base), proc))
        return draw_in(drape_states(s))
    return f


@pytest.fixture(scope="module")
def grads(base):
    entries = {k: jnp.asarray(v) for k, v in BAL.items() if k != "areal_density"}
    val, g = jax.value_and_grad(_loss(base), argnums=(0, 1))(entries, PROC)
    return entries, float(val), g


def _central(f, h):
    return (float(f(h)) - float(f(-h))) / (2 * h)


@pytest.mark.parametrize("name, rel_h", [("a1111", 1e-3), ("a1212", 1e-3), ("a2222", 1e-3),
                                         ("d11", 1e-3)])
def test_material_gradient(base, grads, name, rel_h):
    entries, _, (g_e, _) = grads
    loss = _loss(base)
    h = rel_h * float(entries[name])
    fd = _central(lambda d: loss(dict(entries, **{name: entries[name] + d}), PROC), h)
    assert abs(fd) > 0
    assert float(g_e[name]) == pytest.approx(fd, rel=1e-4)


@pytest.mark.parametrize("field, index, h", [("cut_angle_deg", None, 1e-2),
                                             ("tool_friction", None, 1e-4),
                                             ("gravity_m_per_s2", None, 1e-2),
                                             ("offset_m", 0, 1e-4), ("offset_m", 1, 1e-4),
                                             ("rotation_deg", None, 1e-2)])
def test_process_gradient(base, grads, field, index, h):
    entries, _, (_, g_p) = grads
    loss = _loss(base)

    def shifted(d):
        v = getattr(PROC, field)
        v = v + d if index is None else v.at[index].add(d)
        return loss(entries, eqx.tree_at(lambda p: getattr(p, field), PROC, v))

    fd = _central(shifted, h)
    ad = getattr(g_p, field) if index is None else getattr(g_p, field)[index]
    assert abs(fd) > 0
    assert float(ad) == pytest.approx(fd, rel=1e-4)


def test_gradient_of_the_imperfection_and_mould(base):
    # the imperfection amplitude (through the flat start) and the ball radius (through
    # the contact law) are scene leaves too
    def f(amp, radius):
        mold = eqx.tree_at(lambda m: m.bodies[0].radius, base.mold, radius)
        s = eqx.tree_at(lambda q: (q.imperfection_m, q.mold), base, (amp, mold))
        return draw_in(drape_states(s))

    r0 = base.mold.bodies[0].radius
    ga, gr = jax.grad(f, argnums=(0, 1))(base.imperfection_m, r0)
    fa = _central(lambda d: f(base.imperfection_m + d, r0), 1e-6)
    fr = _central(lambda d: f(base.imperfection_m, r0 + d), 1e-5)
    assert float(ga) == pytest.approx(fa, rel=1e-4)
    assert float(gr) == pytest.approx(fr, rel=1e-4)


def test_fabric_spec_gradient_through_the_unit_cell():
    # jax.grad w.r.t. FabricSpec leaves: drape adjoint -> homogenisation's implicit VJP.
    # The yarn semi-width is derived when 0, so it is given explicitly here.
    from jaxtex.fabric import preset
    from jaxtex.unitcell.geometry import yarn_section

    spec = preset("A")
    a, b = (float(v) for v in yarn_section(spec.warp, 1.0 / spec.warp.density_per_m))
    spec = eqx.tree_at(lambda f: (f.warp.semi_width_m, f.warp.semi_thickness_m), spec,
                       (jnp.asarray(a), jnp.asarray(b)))
    base = drape_scene(spec, PROC, MOLD, **TIGHT)

    def f(s):
        return draw_in(drape_states(drape_scene(s, PROC, MOLD, constants=base.constants,
                                                **TIGHT)))

    g = jax.grad(f)(spec)
    for get in (lambda q: q.friction, lambda q: q.warp.density_per_m,
                lambda q: q.warp.semi_width_m, lambda q: q.warp.tensile_stiffness_N):
        x0 = float(get(spec))
        h = 1e-3 * x0
        fd = _central(lambda d, get=get, x0=x0: f(eqx.tree_at(get, spec, jnp.asarray(x0 + d))),
                      h)
        assert abs(fd) > 0
        assert float(get(g)) == pytest.approx(fd, rel=1e-3)


def test_default_tolerance_gradient_error():
    # what a user gets at the default force tolerance (rtol 1e-4 of a_max h per node):
    # measured 1.8e-3 relative on d/d tool_friction against the rtol 1e-9 gradient
    # (README); asserted below 1e-2
    base = drape_scene(BAL, PROC, MOLD, **KW)

    def f(mu):
        s = eqx.tree_at(lambda q: q.process.tool_friction, base, mu)
        return draw_in(drape_states(s))

    g = float(jax.grad(f)(PROC.tool_friction))
    tight = drape_scene(BAL, PROC, MOLD, **TIGHT)

    def f_tight(mu):
        return draw_in(drape_states(eqx.tree_at(lambda q: q.process.tool_friction, tight,
                                                mu)))

    ref = float(jax.grad(f_tight)(PROC.tool_friction))
    err = abs(g - ref) / abs(ref)
    print(f"default-tolerance gradient error d/d tool_friction: {err:.2e}")
    assert err < 1e-2


def test_vmap_and_jit_compose(base):
    # a batch of two frictions solved sequentially, under jit, equals two separate solves
    def f(mu):
        return draw_in(drape_states(eqx.tree_at(lambda q: q.process.tool_friction, base, mu)))

    mus = jnp.array([0.1, 0.3])
    batched = jax.jit(jax.vmap(f))(mus)
    single = np.array([float(f(m)) for m in mus])
    np.testing.assert_allclose(np.asarray(batched), single, rtol=1e-12)
    gb = jax.vmap(jax.grad(f))(mus)
    assert np.all(np.isfinite(np.asarray(gb))) and float(gb[0]) != float(gb[1])
