"""Membrane: patch test (affine deformation -> exact energy) and uniaxial off-axis stiffness."""

import jax.numpy as jnp
import numpy as np
import pytest

from jaxtex.sheet import from_entries, membrane_energy, rect_mesh, sheet_problem, square_mesh
from jaxtex.sheet.material import voigt_to_tensor
from jaxtex.solve import NewtonOptions, minimize

A_ENTRIES = dict(a1111=3.0e4, a2222=1.2e4, a1212=2.0e3, a1122=4.0e3)


def _material(mesh, cut):
    return from_entries(mesh, **A_ENTRIES, d11=1e-4, d22=5e-5, areal_density=0.3,
                        cut_angle_rad=cut)


@pytest.mark.parametrize("cut_deg", [0.0, 17.0, 45.0, 90.0, 123.0])
def test_patch_affine_energy_exact(cut_deg):
    """Any affine map gives uniform Green strain; energy = 1/2 E:C:E * area with the stiffness
    tensor rotated to mesh axes as a 4th-order tensor (independent of the code's Voigt path)."""
    mesh = square_mesh(0.1, 0.02)
    cut = np.deg2rad(cut_deg)
    mat = _material(mesh, cut)
    rng = np.random.default_rng(int(cut_deg))
    F = np.eye(3, 2) + 0.05 * rng.standard_normal((3, 2))
    X = np.asarray(mesh.X)
    x = X @ F.T + np.array([0.3, -0.2, 0.1])
    E = 0.5 * (F.T @ F - np.eye(2))
    C = np.asarray(voigt_to_tensor(np.asarray(mat.A[0])))
    c, s = np.cos(cut), np.sin(cut)
    R = np.array([[c, -s], [s, c]])  # columns: warp, weft in mesh axes
    Cm = np.einsum("ia,jb,kc,ld,abcd->ijkl", R, R, R, R, C)
    expected = 0.5 * np.einsum("ij,ijkl,kl->", E, Cm, E) * 0.1 * 0.1
    got = float(membrane_energy(jnp.asarray(x), mesh, mat))
    assert got == pytest.approx(expected, rel=1e-10)
    # uniform strain: every element has the same energy density
    from jaxtex.sheet.membrane import green_strain
    Es = np.array([np.asarray(green_strain(jnp.asarray(x[t]), mesh.Dm_inv[i]))
                   for i, t in enumerate(np.asarray(mesh.tris)[:20])])
    assert np.allclose(Es, E[None], atol=1e-13)


def _directional_stiffness(A, theta):
    """a(theta) = 1 / ((eta x eta) : A^-1 : (eta x eta)), eta = load direction in material
    axes (mesh x is at angle -theta from the warp)."""
    e1, e2 = np.cos(theta), -np.sin(theta)
    v = np.array([e1 * e1, e2 * e2, e1 * e2])
    return 1.0 / (v @ np.linalg.solve(A, v))


@pytest.mark.parametrize("cut_deg", [0.0, 30.0, 45.0, 90.0])
def test_uniaxial_off_axis_stiffness(cut_deg):
    """Strip stretched along x with free lateral edges and free end shear: the energy per
    area, 1/2 a(theta) E_xx^2, gives the closed-form directional stiffness."""
    L, W, h = 0.1, 0.02, 0.005
    mesh = rect_mesh(L, W, h)
    mat = _material(mesh, np.deg2rad(cut_deg))
    X = np.asarray(mesh.X)
    x0 = np.array(mesh.reference_positions())
    strain = 1e-3
    fixed = np.zeros_like(x0, bool)
    left = np.isclose(X[:, 0], -L / 2)
    right = np.isclose(X[:, 0], L / 2)
    fixed[left | right, 0] = True
    fixed[:, 2] = True
    fixed[np.argmin(np.abs(X[:, 0] + L / 2) + np.abs(X[:, 1])), 1] = True
    x0[right, 0] += strain * L
    prob = sheet_problem(mesh, bending=False)
    res = minimize(prob, x0, mat, fixed_mask=fixed, options=NewtonOptions(rtol=1e-12))
    assert res.converged
    Exx = 0.5 * ((1 + strain) ** 2 - 1)
    a_num = 2 * res.energy / (Exx**2 * L * W)
    a_ref = _directional_stiffness(np.asarray(mat.A[0]), np.deg2rad(cut_deg))
    assert a_num == pytest.approx(a_ref, rel=1e-2)
    # the free lateral edges really are free: the mid-section contracted (Poisson effect)
    mid = np.isclose(X[:, 0], 0.0)
    assert np.ptp(res.x[mid, 1]) < W * (1 - 1e-5)
