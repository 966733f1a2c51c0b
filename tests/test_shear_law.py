"""Unit-cell finite-shear law and picture-frame kinematics."""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxtex.fabric import preset
from jaxtex.scenes import shear_frame as sf
from jaxtex.unitcell import homogenize
from jaxtex.unitcell import shear as sl


def test_torque_is_energy_derivative():
    for slip in (None, 3.0):
        law = sl.make_law(120.0, slip_angle_deg=slip, jam_stiffness=(300.0, 500.0),
                          cover=(0.8, 0.6), softness=0.05)
        g = jnp.linspace(-1.0, 1.0, 21)
        ad = jax.vmap(jax.grad(lambda t, lw=law: sl.energy_density(lw, t)))(g)
        np.testing.assert_allclose(sl.torque(law, g), ad, rtol=1e-10, atol=1e-10)


def test_small_strain_matches_linear_unit_cell():
    fab = preset("B")
    law = sl.shear_law(fab)
    a_cell = float(homogenize(fab).A[0, 1, 0, 1])
    # the law's tangent at gamma -> 0 is the linear cell's a1212 (jamming adds nothing)
    assert float(sl.tangent(law, 0.0)) == pytest.approx(a_cell, rel=1e-9)
    assert float(sl.energy_density(law, 1e-3)) == pytest.approx(0.5 * a_cell * 1e-6, rel=1e-6)


def test_locking_geometry():
    r = 0.81
    law = sl.make_law(100.0, jam_stiffness=(200.0, 200.0), cover=(r, r))
    lock = math.acos(r)
    assert float(sl.locking_angle(law)) == pytest.approx(lock)
    # before the lock (by more than the contact smoothing): linear crossover springs
    g = lock - 0.15
    assert float(sl.torque(law, g)) == pytest.approx(100.0 * g, rel=1e-3)
    # 10 deg past it the lateral contact dominates: k * eps * sin(g) / r * 2 (both families)
    g = lock + math.radians(10)
    eps = 1 - math.cos(g) / r
    expect = 100.0 * g + 2 * 200.0 * eps * math.sin(g) / r
    assert float(sl.torque(law, g)) == pytest.approx(expect, rel=0.02)


def test_friction_root_inverts_unit_cell():
    fab = preset("B")
    mu, slope = sl.friction_for_a1212(fab, 500.0)
    a, _ = sl.a1212_of_friction(fab, mu)
    assert a == pytest.approx(500.0, rel=1e-9)
    # slope by central finite difference of the unit cell
    h = 1e-4 * mu
    fd = (sl.a1212_of_friction(fab, mu + h)[0] - sl.a1212_of_friction(fab, mu - h)[0]) / (2 * h)
    assert slope == pytest.approx(fd, rel=1e-5)


def test_frame_kinematics():
    L = 0.4
    g = np.radians(np.array([0.0, 10.0, 30.0, 55.0]))
    d = np.asarray(sf.travel_of_angle(g, L))
    np.testing.assert_allclose(np.asarray(sf.shear_angle(d, L)), g, atol=1e-12)
    # closed form at gamma = 90 deg: d = (2 - sqrt 2) L
    assert float(sf.travel_of_angle(math.pi / 2, L)) == pytest.approx((2 - math.sqrt(2)) * L)
    h = 1e-7
    fd = (sf.shear_angle(d + h, L) - sf.shear_angle(d - h, L)) / (2 * h)
    np.testing.assert_allclose(np.asarray(sf.dgamma_dtravel(g, L)), np.asarray(fd), rtol=1e-6)
    # the frame's deformation gradient: bar length kept, diagonal elongation = travel
    F = np.asarray(sf.deformation_gradient(g[2]))
    assert np.linalg.norm(F[:, 0]) == pytest.approx(1.0)
    diag = F @ np.array([L, L])
    assert np.linalg.norm(diag) - math.sqrt(2) * L == pytest.approx(d[2], rel=1e-12)
    # normalisation: F_norm = C / cos(gamma) for F = L_f^2 C dgamma/dd
    law = sl.make_law(80.0)
    fn = sf.normalise(sf.fast_force(law, d, L, 0.3), d, L, 0.3)
    np.testing.assert_allclose(np.asarray(fn), np.asarray(sl.normalised_force(law, g)),
                               rtol=1e-12, atol=1e-12)
