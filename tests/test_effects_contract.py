"""The contract of every switchable effect (jaxtex.effects), one test per effect:

1. at its nominal value ``apply`` leaves the scene unchanged and the solved result equals
   the nominal one;
2. away from nominal the solved result moves;
3. the gradient of a scalar of the solved result with respect to each effect parameter
   matches a central finite difference.

Drape effects on a small drape (60 mm square on a rising ball under gravity, tool
friction 0.2, off the pole at a 15 deg cut); shear-frame effects on the fast path.
"""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from drape_setup import BAL, MOLD, PROC, TIGHT
from drape_setup import draw_in as metric

from jaxtex.effects import apply_effects
from jaxtex.effects.drape import DRAPE_EFFECTS
from jaxtex.effects.shear_frame import SHEAR_FRAME_EFFECTS
from jaxtex.scenes import drape_scene, drape_states

# away-from-nominal parameters of each drape effect
AWAY = {"tool_friction": {"mu": 0.3}, "gravity": {"g": 12.0},
        # 5 mm on the 10 mm grid: every vertex and the far edges of its one-ring are in
        # the band (7.07 mm < t + dhat = 7.5 mm), 132 barrier pairs act on the flat sheet
        "self_contact": {"thickness_m": 5e-3},
        "cut_rotation": {"angle_deg": 2.0}, "placement_offset": {"dx": 1e-3, "dy": 5e-4},
        "anisotropy": {"ratio": 1.3}}


@pytest.fixture(scope="module")
def scene():
    return drape_scene(BAL, PROC, MOLD, **TIGHT)


@pytest.fixture(scope="module")
def nominal_states(scene):
    return np.asarray(drape_states(scene))


def _leaves_equal(a, b):
    la, lb = jax.tree_util.tree_leaves(a), jax.tree_util.tree_leaves(b)
    return (jax.tree_util.tree_structure(a) == jax.tree_util.tree_structure(b)
            and all(np.array_equal(np.asarray(x), np.asarray(y))
                    for x, y in zip(la, lb, strict=True)))


def test_every_spec_effect_is_in_the_library():
    spec_drape = {"tool_friction", "gravity", "cut_rotation", "placement_offset",
                  "anisotropy"}
    spec_frame = {"misalignment", "compaction", "clamp_slip"}
    assert spec_drape <= set(DRAPE_EFFECTS)
    assert spec_frame <= set(SHEAR_FRAME_EFFECTS)


@pytest.mark.parametrize("name", sorted(DRAPE_EFFECTS))
def test_drape_effect_nominal_is_identity(scene, nominal_states, name):
    eff = DRAPE_EFFECTS[name]().nominal(scene)
    changed = eff.apply(scene)
    assert _leaves_equal(changed, scene)
    np.testing.assert_array_equal(np.asarray(drape_states(changed)), nominal_states)


@pytest.mark.parametrize("name", sorted(AWAY))
def test_drape_effect_moves_and_its_gradient_matches_fd(scene, nominal_states, name):
    cls = DRAPE_EFFECTS[name]
    away = AWAY[name]
    base_eff = cls(**away)

    def f(values):
        return metric(drape_states(base_eff.with_params(**values).apply(scene)))

    moved = np.asarray(drape_states(base_eff.apply(scene)))
    assert np.max(np.abs(moved - nominal_states)) > 1e-7
    vals = {k: jnp.asarray(v) for k, v in away.items()}
    g = jax.grad(f)(vals)
    scale = base_eff.scale()
    for k, v in away.items():
        h = 1e-3 * scale[k]
        fd = (float(f(dict(vals, **{k: v + h}))) - float(f(dict(vals, **{k: v - h})))) / (2 * h)
        assert abs(fd) > 0, k
        assert float(g[k]) == pytest.approx(fd, rel=1e-4), (name, k)


def test_drape_effects_compose(scene):
    # two effects that touch different fields commute
    a = DRAPE_EFFECTS["gravity"](12.0)
    b = DRAPE_EFFECTS["anisotropy"](1.3)
    ab, ba = apply_effects(scene, [a, b]), apply_effects(scene, [b, a])
    assert _leaves_equal(ab, ba)
    assert float(ab.process.gravity_m_per_s2) == 12.0
    np.testing.assert_allclose(np.asarray(ab.material.A[:, 0, 0] / ab.material.A[:, 1, 1]),
                               1.3 * BAL["a1111"] / BAL["a2222"], rtol=1e-12)


@pytest.fixture(scope="module")
def frame_scene():
    from jaxtex.scenes import shear_frame_scene
    from jaxtex.unitcell.shear import make_law

    law = make_law(311.2, jam_stiffness=(2e3, 2e3), cover=(0.7, 0.7))
    A = jnp.array([[8559.0, 14.2, 0.0], [14.2, 8559.0, 0.0], [0.0, 0.0, 311.2]])
    return shear_frame_scene(law, A)


FRAME_AWAY = {"misalignment": {"angle_deg": 2.0},
              "compaction": {"onset_deg": 35.0, "stiffness": 50.0},
              "clamp_slip": {"force_limit": 40.0}}


@pytest.mark.parametrize("name", sorted(SHEAR_FRAME_EFFECTS))
def test_shear_frame_effect_contract(frame_scene, name):
    from jaxtex.scenes import frame_force
    from jaxtex.scenes.shear_frame import travel_of_angle

    travel = travel_of_angle(jnp.deg2rad(jnp.linspace(1.0, 50.0, 12)), 0.4)
    nominal = np.asarray(frame_force(frame_scene, travel))
    cls = SHEAR_FRAME_EFFECTS[name]
    eff = cls(**FRAME_AWAY[name])
    same = eff.nominal().apply(frame_scene)
    np.testing.assert_array_equal(np.asarray(frame_force(same, travel)), nominal)
    assert np.max(np.abs(np.asarray(frame_force(eff.apply(frame_scene), travel))
                         - nominal)) > 1e-6 * np.max(np.abs(nominal))

    def f(values):
        return jnp.sum(frame_force(eff.with_params(**values).apply(frame_scene), travel))

    vals = {k: jnp.asarray(v) for k, v in FRAME_AWAY[name].items()}
    g = jax.grad(f)(vals)
    for k, v in FRAME_AWAY[name].items():
        h = 1e-4 * abs(v)
        fd = (float(f(dict(vals, **{k: v + h}))) - float(f(dict(vals, **{k: v - h})))) / (2 * h)
        assert abs(fd) > 0, k
        assert float(g[k]) == pytest.approx(fd, rel=1e-5), (name, k)


def test_effect_bad_parameter_one_line():
    from jaxtex.errors import JaxtexError

    with pytest.raises(JaxtexError, match="tool_friction mu") as ei:
        DRAPE_EFFECTS["tool_friction"](-0.1)
    assert "\n" not in str(ei.value)
    with pytest.raises(KeyError, match="has no parameter"):
        DRAPE_EFFECTS["gravity"](9.81).with_params(mu=0.1)


def test_effect_scene_kind_is_checked(scene, frame_scene):
    from jaxtex.errors import JaxtexError

    with pytest.raises(JaxtexError, match="drape scene"):
        DRAPE_EFFECTS["gravity"](9.81).apply(frame_scene)
    with pytest.raises(JaxtexError, match="shear-frame scene"):
        SHEAR_FRAME_EFFECTS["misalignment"](1.0).apply(scene)


def test_process_is_held_by_tree_at(scene):
    # effects change leaves only: the static structure of the scene is that of the nominal
    e = DRAPE_EFFECTS["placement_offset"](1e-3, 0.0).apply(scene)
    assert jax.tree_util.tree_structure(e) == jax.tree_util.tree_structure(scene)
    assert float(e.process.offset_m[0]) == pytest.approx(0.005)
    assert eqx.tree_equal(e.mesh, scene.mesh)


def test_gradient_with_barrier_pairs_active_holds_the_barrier_stiffness(scene):
    # 132 self-contact pairs act (AWAY's thickness); the membrane stiffness moves the
    # solve, while the barrier's stiffness, a solver constant of the scene, stays put in
    # the differences as in the adjoint (before it was a_max of the perturbed material:
    # the two disagreed)
    sc = DRAPE_EFFECTS["self_contact"](**AWAY["self_contact"]).apply(scene)

    def f(s):
        return metric(drape_states(eqx.tree_at(lambda q: q.material.A, sc,
                                               sc.material.A * s)))

    g = float(jax.grad(f)(jnp.asarray(1.0)))
    h = 1e-4
    fd = (float(f(1.0 + h)) - float(f(1.0 - h))) / (2 * h)
    assert abs(fd) > 0 and g == pytest.approx(fd, rel=1e-4)
