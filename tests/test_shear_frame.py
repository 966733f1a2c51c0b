"""Shear-frame simulation: pure-shear closed form (fast path and sheet), wrinkle onset."""

import math

import numpy as np
import pytest

from jaxtex.errors import JaxtexError
from jaxtex.scenes import shear_frame as sf
from jaxtex.unitcell import shear as sl

L = 0.4
A1212 = 60.0
PROPS = sf.SheetProperties(a1111=2e4, a2222=2e4, a1122=20.0, d11=2e-3, d22=2e-3,
                           areal_density=0.5)


def closed_form(gamma, a=A1212, lf=L):
    """Constant shear stiffness, trellising, SVK-free: W = a gamma^2 / 2 per area,
    F = L_f^2 a gamma / (L sin(pi/4 - gamma/2))."""
    return lf**2 * a * gamma / (L * np.sin(np.pi / 4 - gamma / 2))


def test_fast_path_closed_form():
    law = sl.make_law(A1212)  # no jamming: constant shear stiffness
    r = sf.shear_frame_fast(law, gamma_max_deg=55.0, n=12)
    np.testing.assert_allclose(r.force_N[1:], closed_form(r.gamma_rad[1:]), rtol=1e-12)
    np.testing.assert_allclose(r.normalised_N_per_m[1:],
                               A1212 * r.gamma_rad[1:] / np.cos(r.gamma_rad[1:]), rtol=1e-12)
    assert r.not_modelled[0] == "compaction"


def test_sheet_without_wrinkling_matches_closed_form():
    law = sl.make_law(A1212)
    r = sf.shear_frame(law, PROPS, element_m=L / 4, gamma_max_deg=40.0, n_steps=4,
                       out_of_plane=False, eig_check=False)
    # reaction-force virtual power of the clamped nodes vs the closed form, within 1 %
    np.testing.assert_allclose(r.force_N[1:], closed_form(r.gamma_rad[1:]), rtol=1e-2)
    assert np.max(r.amplitude_m) == 0.0
    assert "compaction" in r.summary()["not_modelled"]


def test_onset_scaling_with_bending_and_shear_stiffness():
    """Linear buckling of the clamped flat state in shear: the critical shear torque
    a1212 * gamma_cr ~ k_s pi^2 D / L^2. The sheet's bending energy leaves the edge
    rotation free (the clamps hold positions, not slopes), so the continuum reference is
    the simply supported square in shear, k_s = 9.34; the non-conforming CR element on
    this coarse 6x6 grid converges from below (measured k_s = 8.4; 8.9 on 10x10).
    So gamma_cr ~ D / a1212: later with
    stiffer bending, and (at fixed angle) a lower shear stiffness carries less shear stress, so
    it buckles LATER in angle, while the critical stress itself does not change."""
    def onset(a, d):
        props = sf.SheetProperties(2e4, 2e4, 20.0, d, d, 0.5)
        return sf.onset_angle(sl.make_law(a), props, element_m=L / 6, gamma_max_deg=10.0,
                              n=11)

    g0 = onset(100.0, 1e-3)
    g_stiff_bend = onset(100.0, 2e-3)
    g_soft_shear = onset(50.0, 1e-3)
    assert g0 is not None and g_stiff_bend > g0 and g_soft_shear > g0
    assert g_stiff_bend / g0 == pytest.approx(2.0, rel=0.03)
    assert g_soft_shear / g0 == pytest.approx(2.0, rel=0.03)
    ks = 100.0 * g0 * L**2 / (math.pi**2 * 1e-3)
    assert 7.5 < ks < 9.5, ks


def test_bad_inputs():
    law = sl.make_law(A1212)
    with pytest.raises(JaxtexError, match="gamma_max_deg"):
        sf.shear_frame_fast(law, gamma_max_deg=95.0)
    with pytest.raises(JaxtexError, match="fabric_side"):
        sf.shear_frame_fast(law, frame_side=0.2, fabric_side=0.3)


@pytest.mark.slow
def test_wrinkled_plateau_below_homogeneous_path():
    """Post-buckling: once wrinkled, the force falls below the homogeneous (fast) path."""
    law = sl.make_law(A1212, jam_stiffness=(300.0, 300.0), cover=(0.8, 0.8))
    r = sf.shear_frame(law, PROPS, gamma_max_deg=55.0, n_steps=11)
    assert r.onset_gamma_rad is not None and r.onset_gamma_rad < math.radians(10)
    assert r.force_N[-1] < 0.9 * r.fast_force_N[-1]
    assert r.amplitude_m[-1] > 100 * r.amplitude_m[0]


def test_cli_fast_json_and_errors(capsys):
    import json

    from jaxtex.cli import main

    rc = main(["shear-frame", "--a1212", "50", "--fast", "--json", "--gamma-max", "40"])
    out = json.loads(capsys.readouterr().out)
    assert rc == 0 and "compaction" in out["not_modelled"]
    # closed form at 40 deg: F = L^2 a gamma / (L sin(pi/4 - gamma/2))
    g = math.radians(40)
    assert out["force_max_N"] == pytest.approx(0.4 * 50 * g / math.sin(math.pi / 4 - g / 2))
    rc = main(["shear-frame", "--fast"])
    err = capsys.readouterr().err
    assert rc == 2 and err.count("\n") == 1 and "--a1212" in err
    rc = main(["shear-frame", "--a1212", "-3", "--fast"])
    err = capsys.readouterr().err
    assert rc == 2 and err.count("\n") == 1 and "--a1212" in err
