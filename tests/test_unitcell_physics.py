"""Unit-cell homogenisation against closed forms, limits, symmetries and published trends."""

import equinox as eqx
import jax.numpy as jnp
import numpy as np
import pytest

from jaxtex.fabric import preset
from jaxtex.fabric.presets import reference_A
from jaxtex.unitcell import (
    abd_matrix,
    directional_stiffness,
    homogenize,
    homogenized_dict,
    perturb,
)
from jaxtex.unitcell.homogenize import cell_sections


def _set(f, **kw):
    for k, v in kw.items():
        f = eqx.tree_at(lambda x, k=k: getattr(x, k), f, jnp.float64(v))
    return f


@pytest.fixture(scope="module")
def hA():
    return homogenized_dict(homogenize(preset("A")))


@pytest.fixture(scope="module")
def hB():
    return homogenized_dict(homogenize(preset("B")))


@pytest.mark.parametrize("name", ["A", "B"])
def test_straight_glued_limit_closed_form(name):
    """No crimp, glued crossings: every yarn is a straight beam under the affine field, so
    a1111 = EA_warp * warp threads per metre, a2222 = EA_weft * weft threads per metre,
    D11 = EI_out,warp * warp threads per metre (closed form, rel 1e-6)."""
    f = _set(preset(name), crimp_factor=0.0, friction=1e6)
    h = homogenized_dict(homogenize(f))
    g = cell_sections(f)
    n_wp, n_wf = float(f.warp.density_per_m), float(f.weft.density_per_m)
    assert h["a1111_N_per_m"] == pytest.approx(float(g["warp"]["EA"]) * n_wp, rel=1e-6)
    assert h["a2222_N_per_m"] == pytest.approx(float(g["weft"]["EA"]) * n_wf, rel=1e-6)
    assert h["d11_N_m"] == pytest.approx(float(g["warp"]["EI_out"]) * n_wp, rel=1e-6)
    assert h["d22_N_m"] == pytest.approx(float(g["weft"]["EI_out"]) * n_wf, rel=1e-6)
    # straight beams carry no Poisson coupling
    assert abs(h["a1122_N_per_m"]) < 1e-8 * h["a1111_N_per_m"]


@pytest.mark.parametrize("name", ["A", "B", "G"])
def test_tensor_symmetries_and_definiteness(name):
    h = homogenize(preset(name))
    for T in (h.A, h.B, h.D):  # minor symmetries (B couples strain to curvature: no major)
        T = np.asarray(T)
        np.testing.assert_allclose(T, T.transpose(1, 0, 2, 3), rtol=0, atol=0)
        np.testing.assert_allclose(T, T.transpose(0, 1, 3, 2), rtol=0, atol=0)
    for T in (h.A, h.D):  # major symmetry: a_ijkl = a_klij
        T = np.asarray(T)
        np.testing.assert_allclose(T, T.transpose(2, 3, 0, 1), rtol=1e-12,
                                   atol=1e-12 * abs(T).max())
    M = np.asarray(abd_matrix(preset(name)))
    assert np.linalg.eigvalsh(M[:3, :3]).min() > 0
    assert np.linalg.eigvalsh(M[3:, 3:]).min() > 0
    # the full ABD (energy per area) is positive definite too
    s = 1.0 / np.sqrt(np.diag(M))
    assert np.linalg.eigvalsh(M * s[:, None] * s[None, :]).min() > 0


def test_plain_orthotropic_and_uncoupled(hA):
    A = np.asarray(hA["A_N_per_m"])
    B = np.asarray(hA["B_N"])
    a = A[0, 0, 0, 0]
    for idx in [(0, 0, 0, 1), (1, 1, 0, 1)]:
        assert abs(A[idx]) < 1e-8 * a
    D = np.asarray(hA["D_N_m"])
    for idx in [(0, 0, 0, 1), (1, 1, 0, 1)]:
        assert abs(D[idx]) < 1e-8 * D[0, 0, 0, 0]
    # mid-plane symmetric weave: no membrane-bending coupling
    assert abs(B).max() < 1e-8 * np.sqrt(a * D[0, 0, 0, 0])


def test_satin_is_coupled():
    """The 1/7 satin is warp-faced on one side and weft-faced on the other: B != 0."""
    h = homogenized_dict(homogenize(preset("G")))
    A, B, D = (np.asarray(h[k]) for k in ("A_N_per_m", "B_N", "D_N_m"))
    assert abs(B).max() > 1e-3 * np.sqrt(A[0, 0, 0, 0] * D[0, 0, 0, 0])


def test_calibration_reproduces_sample_A(hA):
    """The fitted entries (a1111, a2222, a1212) within 2 %. a1122 is not fitted: the
    published value is an output of the authors' yarn model, whose yarns bend like solid
    rods. With the filament-bundle yarns the crimp interchange gives a larger coupling,
    still small as published (a1122 < 5 % of a1111), and the solid-section bound
    (coupling 1) comes back to the published a1122 within a factor 2."""
    ref = reference_A()
    for k in ("a1111", "a2222", "a1212"):
        assert hA[f"{k}_N_per_m"] == pytest.approx(ref[f"{k}_N_per_m"], rel=0.02), k
    assert hA["a1111_Pa_mm"] == pytest.approx(1e3 * hA["a1111_N_per_m"])
    assert ref["a1122_N_per_m"] < hA["a1122_N_per_m"] < 0.05 * hA["a1111_N_per_m"]
    solid = homogenized_dict(homogenize(_set(preset("A"), bending_coupling=1.0)))
    assert 0.5 < solid["a1122_N_per_m"] / ref["a1122_N_per_m"] < 2.0


def test_friction_monotone_saturating_and_trellising():
    base = preset("A")
    fr = np.array([1e-6, 1e-3, 1e-2, 1e-1, 1.0, 1e1, 1e2, 1e3, 1e4, 1e5, 1e6])
    M = [np.asarray(abd_matrix(_set(base, friction=x))) for x in fr]
    a1212 = np.array([m[2, 2] for m in M])
    a1111 = np.array([m[0, 0] for m in M])
    assert (np.diff(a1212) > 0).all()                      # monotone in friction
    assert a1212[-1] / a1212[-2] - 1 < 0.03                 # saturates: last decade < 3 %
    ref = float(abd_matrix(base)[2, 2])
    assert a1212[0] < 1e-2 * ref                            # trellising: >= 2 orders lower
    assert np.abs(a1111 / a1111[4] - 1).max() < 0.01        # tensile stiffness unchanged


def test_twill_vs_plain_published_trend(hA, hB):
    """Same yarns, plain (A) vs 2/2 twill (B): axial within 1 %, twill lower shear and
    higher normal coupling (published yarn-scale study; B is a prediction)."""
    for k in ("a1111", "a2222"):
        assert hB[f"{k}_N_per_m"] == pytest.approx(hA[f"{k}_N_per_m"], rel=0.01)
    assert hB["a1212_N_per_m"] < hA["a1212_N_per_m"]
    assert hB["a1122_N_per_m"] > hA["a1122_N_per_m"]


def test_anisotropy_follows_density_ratio():
    """Samples C and D (12 vs 11.5 threads/cm, same yarns): a1111/a2222 ~ 12/11.5."""
    for n in ("C", "D"):
        h = homogenized_dict(homogenize(preset(n)))
        assert h["a1111_N_per_m"] / h["a2222_N_per_m"] == pytest.approx(12 / 11.5, rel=0.03)


@pytest.mark.parametrize("name,increasing", [("modulus", True), ("weave_distance", False),
                                             ("friction", None)])
def test_sensitivity_monotone(name, increasing):
    base = preset("A")
    factors = [0.5, 0.75, 1.0, 1.25, 1.5]
    a = np.array([float(abd_matrix(perturb(base, name, s))[0, 0]) for s in factors])
    if increasing is None:  # friction leaves tensile stiffness unchanged
        assert np.abs(a / a[2] - 1).max() < 1e-3
    elif increasing:
        assert (np.diff(a) > 0).all()
    else:
        assert (np.diff(a) < 0).all()


def test_perturb_factor_one_is_identity_and_scales():
    base = preset("A")
    M0 = np.asarray(abd_matrix(base))
    s = 1.0 / np.sqrt(np.diag(M0))
    for name in ("weave_distance", "yarn_radius", "modulus", "friction"):
        M1 = np.asarray(abd_matrix(perturb(base, name, 1.0)))
        # compared in the scaled (unit-diagonal) form so tiny off-diagonals count fairly
        np.testing.assert_allclose(M1 * s[:, None] * s, M0 * s[:, None] * s, rtol=0, atol=1e-10)
    f = perturb(base, "weave_distance", 1.5)
    assert float(f.warp.density_per_m) == pytest.approx(1200 / 1.5)
    g0, g1 = cell_sections(base), cell_sections(perturb(base, "yarn_radius", 0.5))
    assert float(g1["warp"]["a"]) == pytest.approx(0.5 * float(g0["warp"]["a"]))
    assert float(g1["weft"]["b"]) == pytest.approx(0.5 * float(g0["weft"]["b"]))


def test_thicker_warp_lowers_weft_stiffness():
    """Published coupling: a thicker warp undulates the weft more -> lower a2222."""
    base = preset("A")
    g = cell_sections(base)
    thick = eqx.tree_at(lambda f: (f.warp.semi_width_m, f.warp.semi_thickness_m), base,
                        (g["warp"]["a"], 1.3 * g["warp"]["b"]))
    same = eqx.tree_at(lambda f: (f.warp.semi_width_m, f.warp.semi_thickness_m), base,
                       (g["warp"]["a"], g["warp"]["b"]))
    assert float(abd_matrix(thick)[1, 1]) < float(abd_matrix(same)[1, 1])


def test_directional_stiffness_closed_form(hA):
    A = jnp.asarray(hA["A_N_per_m"])
    a11, a22, a66, a12 = (hA[k] for k in ("a1111_N_per_m", "a2222_N_per_m", "a1212_N_per_m",
                                          "a1122_N_per_m"))
    S = np.linalg.inv(np.array([[a11, a12, 0], [a12, a22, 0], [0, 0, a66]]))  # engineering shear
    t = np.linspace(0, np.pi, 13)
    c, s = np.cos(t), np.sin(t)
    expect = 1.0 / (S[0, 0] * c**4 + S[1, 1] * s**4 + (2 * S[0, 1] + S[2, 2]) * c**2 * s**2)
    np.testing.assert_allclose(directional_stiffness(A, t), expect, rtol=1e-10)
    # petal shape: 45 deg far below the axes because shear is far below tension
    assert float(directional_stiffness(A, np.pi / 4)) < 0.2 * a11


def test_a1122_goes_through_the_contact_and_a1212_through_friction_times_stiffness():
    """The crossover's tangential springs are friction x normal stiffness (Robin
    regularisation), so a1212 stays put when the normal stiffness falls by 1000x and the
    friction parameter rises by as much; the crimp interchange that sets a1122 goes
    through the normal spring, so a1122 falls with it (the reason the four-entry fit of
    optimize/calibrate_unitcell.py --fit-normal-stiffness softens the contact)."""
    base = preset("A")
    k, mu = float(base.normal_stiffness_factor), float(base.friction)
    h0 = homogenized_dict(homogenize(base))
    h1 = homogenized_dict(homogenize(_set(base, normal_stiffness_factor=k * 1e-3,
                                          friction=mu * 1e3)))
    assert h1["a1212_N_per_m"] == pytest.approx(h0["a1212_N_per_m"], rel=1e-2)
    assert h1["a1122_N_per_m"] < 0.1 * h0["a1122_N_per_m"]
    # the yarns' own stretch barely notices the contact (within 4 %)
    assert h1["a1111_N_per_m"] == pytest.approx(h0["a1111_N_per_m"], rel=4e-2)
