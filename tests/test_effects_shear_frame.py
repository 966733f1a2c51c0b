"""Shear-frame effects (misalignment, compaction, clamp_slip) on the homogeneous scene:
exact nominal reduction, direction of each effect, gradients vs finite differences,
composition and closed forms."""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxtex.effects import ClampSlip, Compaction, Misalignment, apply_effects
from jaxtex.errors import JaxtexError
from jaxtex.scenes import frame_scene as scn
from jaxtex.scenes import shear_frame as sf
from jaxtex.unitcell import shear as sl

L, LF = 0.4, 0.3
LAW = sl.make_law(80.0, jam_stiffness=(300.0, 300.0), cover=(0.8, 0.8))
# membrane stiffness of sample A (measurement-case.md), N/m; no normal-shear coupling
A = np.array([[8559.0, 14.2, 0.0], [14.2, 8559.0, 0.0], [0.0, 0.0, 311.2]])
SCENE = scn.shear_frame_scene(LAW, A, frame_side_m=L, fabric_side_m=LF)
GAMMA = np.radians(np.linspace(2.0, 55.0, 12))
D = np.asarray(sf.travel_of_angle(jnp.asarray(GAMMA), L))
DGDD = np.asarray(sf.dgamma_dtravel(jnp.asarray(GAMMA), L))
F0 = np.asarray(scn.frame_force(SCENE, D))
FAST = np.asarray(jax.jit(sf.fast_force, static_argnums=(2, 3))(LAW, jnp.asarray(D), L, LF))

EFFECTS = [Misalignment(2.0), Compaction(30.0, 100.0), ClampSlip(30.0)]
IDS = [e.name for e in EFFECTS]


def curve(effect_or_effects, scene=SCENE):
    effects = effect_or_effects if isinstance(effect_or_effects, list) else [effect_or_effects]
    return np.asarray(scn.frame_force(apply_effects(scene, effects), D))


def test_nominal_scene_is_the_fast_path():
    np.testing.assert_allclose(F0, FAST,
                               rtol=1e-13, atol=0)
    assert jax.eval_shape(scn.frame_force, SCENE, 0.01).shape == ()
    assert jax.eval_shape(scn.frame_force, SCENE, D.reshape(3, 4)).shape == (3, 4)


@pytest.mark.parametrize("effect", EFFECTS, ids=IDS)
def test_nominal_effect_reduces_exactly(effect):
    nom = effect.nominal()
    assert nom.name == effect.name and nom.test == "shear_frame"
    assert set(nom.params()) == set(effect.params()) == set(effect.scale())
    assert all(p.dtype == jnp.float64 and p.shape == () for p in effect.params().values())
    f = curve(nom)
    np.testing.assert_array_equal(f, F0)
    np.testing.assert_allclose(f, FAST,
                               rtol=1e-13, atol=0)
    # and away from nominal the curve moves
    assert np.max(np.abs(curve(effect) - F0)) > 1e-2 * np.max(F0)


@pytest.mark.parametrize("effect", EFFECTS, ids=IDS)
def test_grad_matches_central_difference(effect):
    d = jnp.asarray(D)

    def loss(e):
        return jnp.sum(scn.frame_force(e.apply(SCENE), d))

    for k, v in effect.params().items():
        g = jax.grad(lambda p, k=k: loss(effect.with_params(**{k: p})))(v)
        h = 1e-6 * float(effect.scale()[k])
        fd = (float(loss(effect.with_params(**{k: v + h})))
              - float(loss(effect.with_params(**{k: v - h})))) / (2 * h)
        assert abs(float(g)) > 1e-3, (k, float(g))
        assert float(g) == pytest.approx(fd, rel=1e-6), k
    # at nominal (misalignment 0, stiffness 0, force limit inf) the gradient is finite
    nom = effect.nominal()
    for k, v in nom.params().items():
        g = jax.grad(lambda p, k=k: loss(nom.with_params(**{k: p})))(v)
        assert np.isfinite(float(g)), k
    if effect.name == "clamp_slip":
        assert float(jax.grad(lambda p: loss(ClampSlip(p)))(jnp.inf)) == 0.0


def test_misalignment_stretches_yarns_and_raises_force():
    alpha = math.radians(2.0)
    f = curve(Misalignment(2.0))
    assert np.all(f > F0)
    np.testing.assert_allclose(curve(Misalignment(-2.0)), f, rtol=1e-12)  # A13 = A23 = 0
    # yarn Green strains: E11 = -E22 = sin(gamma) sin(2 alpha) / 2; tan gamma_y = tan gamma
    # cos(2 alpha)
    s = Misalignment(2.0).apply(SCENE)
    for g in GAMMA[::3]:
        gy, e = scn.yarn_state(s, jnp.asarray(g))
        assert float(e[0]) == pytest.approx(0.5 * math.sin(g) * math.sin(2 * alpha), rel=1e-12)
        assert float(e[1]) == pytest.approx(-float(e[0]), rel=1e-12)
        assert float(gy) == pytest.approx(math.atan(math.tan(g) * math.cos(2 * alpha)),
                                          rel=1e-12)
    # closed-form force: W = W_law(gamma_y) + 1/8 sin^2 g sin^2 2a (A11 + A22 - 2 A12)
    c2 = math.cos(2 * alpha)
    gy = np.arctan(np.tan(GAMMA) * c2)
    dgy = c2 / (np.cos(GAMMA) ** 2 + np.sin(GAMMA) ** 2 * c2**2)
    kk = A[0, 0] + A[1, 1] - 2 * A[0, 1]
    dws = 0.125 * np.sin(2 * GAMMA) * math.sin(2 * alpha) ** 2 * kk
    closed = LF**2 * (np.asarray(jax.jit(sl.torque)(LAW, gy)) * dgy + dws) * DGDD
    np.testing.assert_allclose(f, closed, rtol=1e-12)
    # small angles: the force increment scales with alpha^2
    r = (curve(Misalignment(0.2)) - F0) / (curve(Misalignment(0.1)) - F0)
    np.testing.assert_allclose(r, 4.0, rtol=1e-3)


def test_compaction_stiffens_above_onset_only():
    k, onset = 100.0, 30.0
    f = curve(Compaction(onset, k))
    df = f - F0
    gdeg = np.degrees(GAMMA)
    below, above = gdeg <= onset - 10.0, gdeg >= onset + 10.0
    assert below.any() and above.any()
    assert np.all(df >= 0.0)
    assert np.all(np.abs(df[below]) <= 1e-8 * F0[below])
    assert np.all(df[above] > 1e-2 * F0[above])
    # closed form: increment L_f^2 k r(x) sigmoid(x / w) dgamma/dd, x = gamma - onset ...
    w = scn.COMPACTION_WIDTH_RAD
    x = GAMMA - math.radians(onset)
    exact = LF**2 * k * w * np.logaddexp(0.0, x / w) / (1 + np.exp(-x / w)) * DGDD
    np.testing.assert_allclose(df, exact, rtol=1e-9, atol=1e-12 * np.max(F0))
    # ... which is L_f^2 k (gamma - onset) dgamma/dd well above the onset
    np.testing.assert_allclose(df[above], (LF**2 * k * x * DGDD)[above], rtol=1e-4)
    # linear in the stiffness
    np.testing.assert_allclose(curve(Compaction(onset, 2 * k)) - F0, 2 * df, rtol=1e-9,
                               atol=1e-12 * np.max(F0))


def test_clamp_slip_caps_the_force():
    lim = 30.0
    f = curve(ClampSlip(lim))
    assert F0.max() > 3 * lim and F0.min() < lim / 2
    assert np.all(f <= np.minimum(F0, lim))
    low, high = F0 <= lim / 2, F0 >= 2 * lim
    np.testing.assert_allclose(f[low], F0[low], rtol=1e-10)
    np.testing.assert_allclose(f[high], lim, rtol=1e-10)
    w = scn.CLAMP_SLIP_WIDTH * lim
    np.testing.assert_allclose(f, F0 - w * np.logaddexp(0.0, (F0 - lim) / w), rtol=1e-13)


def test_composition():
    comp, clamp, mis = Compaction(30.0, 100.0), ClampSlip(60.0), Misalignment(1.0)
    fc = curve(comp)
    both = curve([comp, clamp])
    np.testing.assert_array_equal(both, curve([clamp, comp]))  # different fields: commute
    w = scn.CLAMP_SLIP_WIDTH * 60.0
    np.testing.assert_allclose(both, fc - w * np.logaddexp(0.0, (fc - 60.0) / w), rtol=1e-13)
    s = apply_effects(SCENE, [mis, comp])
    assert float(s.misalignment_rad) == pytest.approx(math.radians(1.0))
    assert float(s.compaction_stiffness_N_per_m) == 100.0
    fmc = curve([mis, comp])
    assert np.all(fmc > curve(mis) - 1e-12) and np.all(fmc > fc)
    # gradient of the compaction stiffness with misalignment and clamp slip on, vs central
    # differences
    d = jnp.asarray(D)

    def loss(k):
        return jnp.sum(scn.frame_force(apply_effects(SCENE, [mis, comp.with_params(
            stiffness=k), clamp]), d))

    g = jax.grad(loss)(jnp.asarray(100.0))
    fd = (float(loss(100.0 + 1e-3)) - float(loss(100.0 - 1e-3))) / 2e-3
    assert float(g) > 0 and float(g) == pytest.approx(fd, rel=1e-6)


def test_vmap_over_effect_parameter():
    angles = jnp.array([0.0, 1.0, 2.0])
    d = jnp.asarray(D)
    fv = jax.vmap(lambda a: scn.frame_force(Misalignment(a).apply(SCENE), d))(angles)
    for i, a in enumerate([0.0, 1.0, 2.0]):
        np.testing.assert_allclose(np.asarray(fv[i]), curve(Misalignment(a)), rtol=1e-13)


@pytest.mark.parametrize("call, words", [
    (lambda: scn.shear_frame_scene(LAW, A[:2, :2]), "(3, 3)"),
    (lambda: scn.shear_frame_scene(LAW, A + np.triu(np.ones((3, 3)), 1)), "symmetric"),
    (lambda: scn.shear_frame_scene(LAW, -A), "positive definite"),
    (lambda: scn.shear_frame_scene(LAW, A * np.nan), "finite"),
    (lambda: scn.shear_frame_scene(LAW, A, frame_side_m=-0.4), "frame_side_m"),
    (lambda: scn.shear_frame_scene(LAW, A, fabric_side_m=0.5), "exceeds"),
    (lambda: scn.shear_frame_scene(80.0, A), "ShearLaw"),
    (lambda: Misalignment(50.0), "angle_deg"),
    (lambda: Compaction(30.0, -1.0), "stiffness"),
    (lambda: Compaction(95.0, 1.0), "onset_deg"),
    (lambda: ClampSlip(0.0), "force_limit"),
    (lambda: ClampSlip(float("nan")), "force_limit"),
    (lambda: ClampSlip(10.0).apply({"not": "a scene"}), "ShearFrameScene"),
])
def test_one_line_errors(call, words):
    with pytest.raises(JaxtexError) as err:
        call()
    assert words in str(err.value) and "\n" not in str(err.value)
