"""Bias-extension test: kinematics, Eq. 18 consistency, sheet simulation."""

import math

import numpy as np
import pytest

from jaxtex.errors import JaxtexError
from jaxtex.scenes import bias_extension as be
from jaxtex.unitcell import shear as sl

LAW = sl.make_law(82.0, jam_stiffness=(170.0, 170.0), cover=(0.81, 0.81))


def test_kinematics_inverse_and_limits():
    W, H = 0.1, 0.25
    g = np.radians([0.0, 15.0, 40.0, 60.0])
    d = be.elongation_of_angle(g, W, H)
    np.testing.assert_allclose(be.shear_angle(d, W, H), g, atol=1e-12)
    # gamma = 90 deg: zone A's diagonal reaches sqrt(2) D
    assert be.elongation_of_angle(math.pi / 2, W, H) == pytest.approx((math.sqrt(2) - 1) * 0.15)
    with pytest.raises(JaxtexError, match="height/width >= 2"):
        be.normalised_shear_force(d, d, 0.1, 0.15)


def test_eq18_inverts_the_energy_method():
    """Ideal three-zone pull force -> Eq. 18 returns the law's C/cos(gamma) (the same
    normalised shear force as the picture frame), here within 1e-3 (interpolation of the
    half-angle values)."""
    for H in (0.2, 0.3):
        r = be.bias_extension_fast(LAW, width=0.1, height=H, gamma_max_deg=55.0, n=111)
        ref = np.asarray(sl.normalised_force(LAW, r.gamma_rad))
        np.testing.assert_allclose(r.normalised_N_per_m[1:], ref[1:], rtol=1e-3)


def test_sheet_matches_ideal_kinematics_for_stiff_yarns():
    """Nearly inextensible yarns: the centre zone shears at the nominal angle and the
    Eq. 18 curve of the simulated pull force follows the law (within 5 % up to 25 deg)."""
    r = be.bias_extension(LAW, a1111=1e6, a2222=1e6, width=0.1, height=0.2, element_m=0.02,
                          gamma_max_deg=25.0, n_steps=5)
    np.testing.assert_allclose(r.gamma_centre_rad[1:], r.gamma_rad[1:], rtol=0.05)
    ref = np.asarray(sl.normalised_force(LAW, r.gamma_rad))
    np.testing.assert_allclose(r.normalised_N_per_m[1:], ref[1:], rtol=0.05)
