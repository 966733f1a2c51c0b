"""Wrinkle metrics on synthetic formed surfaces with a known number and height of folds."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxtex.metrics import fold_measure, ring_profile, ring_profile_smooth, wrinkle_metrics
from jaxtex.mold import punch_die

MOLD = punch_die()


def _flange(n_folds, amp, phase=0.0, noise=0.0, seed=0):
    r = np.linspace(0.125, 0.30, 70)
    th = np.linspace(-np.pi, np.pi, 720, endpoint=False)
    R, T = np.meshgrid(r, th)
    z = amp * np.maximum(np.cos(n_folds * (T - phase)), 0.0) ** 8
    z = z + noise * np.random.default_rng(seed).normal(size=z.shape)
    return np.stack([R.ravel() * np.cos(T.ravel()), R.ravel() * np.sin(T.ravel()), z.ravel()], 1)


@pytest.mark.parametrize("n", [0, 5, 8, 13])
def test_fold_count_and_amplitude(n):
    w = wrinkle_metrics(_flange(n, 0.004 if n else 0.0, noise=5e-5), MOLD, element_m=0.005)
    assert w["fold_count"] == n
    if n:
        assert w["max_fold_amplitude_m"] == pytest.approx(0.004, abs=3e-4)
    else:
        assert w["max_fold_amplitude_m"] < 3e-4


def test_sector_amplitudes_locate_a_single_fold():
    x = _flange(1, 0.006, phase=np.pi / 2)  # one fold on the +y axis
    w = wrinkle_metrics(x, MOLD, element_m=0.005, n_sectors=4)
    s = np.asarray(w["sector_amplitude_m"])  # sectors centred on +x, +y, -x, -y
    assert s.argmax() == 1 and s[1] == pytest.approx(0.006, abs=3e-4) and s[3] < 1e-4


def test_below_threshold_not_counted():
    w = wrinkle_metrics(_flange(6, 0.0005), MOLD, element_m=0.005, threshold_m=1e-3)
    assert w["fold_count"] == 0


def test_ring_profiles_of_a_cone():
    x = _flange(0, 0.0)
    x[:, 2] = -0.1 * np.hypot(x[:, 0], x[:, 1])  # z = -0.1 r
    rc, z, cnt = ring_profile(x, bin_m=0.01)
    ok = cnt > 0
    np.testing.assert_allclose(z[ok], -0.1 * rc[ok], atol=0.1 * 0.005 + 1e-4)
    zs = ring_profile_smooth(jnp.asarray(x), x[:, 2], jnp.array([0.2]), 0.005)
    assert float(zs[0]) == pytest.approx(-0.02, rel=1e-3)


def test_fold_measure_zero_when_axisymmetric_and_differentiable():
    xa = _flange(0, 0.0)[::7]
    xa[:, 2] = 0.002 * np.hypot(xa[:, 0], xa[:, 1])
    area = jnp.full(xa.shape[0], 1e-5)
    # a ring-wise smooth ramp leaves only the kernel edge bias (< 1e-5 m, 1/50 of a fold)
    assert float(fold_measure(jnp.asarray(xa), MOLD, area)) < 1e-5
    xf = _flange(8, 0.004)[::7]
    m = float(fold_measure(jnp.asarray(xf), MOLD, area))
    assert 5e-4 < m < 4e-3
    g = jax.grad(lambda y: fold_measure(y, MOLD, area))(jnp.asarray(xf))
    assert bool(jnp.all(jnp.isfinite(g))) and float(jnp.max(jnp.abs(g))) > 0


def test_fold_measure_ring_baseline_matches_the_dense_kernel_and_its_gradient():
    # the ring baseline is taken on a radial grid (linear in n): against the direct
    # n x n Gaussian sum, and its gradient against central differences
    from jaxtex.metrics.wrinkles import _baseline_at_nodes

    rng = np.random.default_rng(0)
    n = 2000
    r = jnp.asarray(rng.uniform(0.0, 0.32, n))
    d = jnp.asarray(3e-3 * np.sin(8 * rng.uniform(0, 2 * np.pi, n)) + 0.01 * np.asarray(r))
    w = jnp.asarray(rng.uniform(0.5, 1.5, n) * 1e-4)
    K = jnp.exp(-0.5 * ((r[None, :] - r[:, None]) / 0.01) ** 2) * w[None, :]
    dense = jnp.sum(K * d[None, :], axis=1) / jnp.sum(K, axis=1)
    grid = _baseline_at_nodes(r, d, w, 0.01)
    assert float(jnp.max(jnp.abs(grid - dense))) < 1e-4 * float(jnp.max(jnp.abs(d)))

    def f(rr):
        return jnp.sum(w * (d - _baseline_at_nodes(rr, d, w, 0.01)) ** 2)

    v = jnp.asarray(rng.normal(size=n))
    h = 1e-7
    fd = (float(f(r + h * v)) - float(f(r - h * v))) / (2 * h)
    assert float(jax.grad(f)(r) @ v) == pytest.approx(fd, rel=1e-6)


def _folded_plate_sheet(n_folds, amp, phase=0.0, lift=1e-3):
    """A sheet over a flat tool with N azimuthal folds z = lift + h cos(N (theta - phase))."""
    from jaxtex.sheet.handover import uniform_material
    from jaxtex.sheet.mesh import square_mesh

    mesh = square_mesh(0.3, 0.005)
    x = np.asarray(mesh.reference_positions()).copy()
    theta = np.arctan2(x[:, 1], x[:, 0])
    x[:, 2] = lift + amp * np.cos(n_folds * (theta - phase))
    # isotropic, Poisson 0: W = D0/2 (K11^2 + K22^2 + 2 K12^2)
    D0 = 2e-5
    mat = uniform_material(mesh.n_tris, 1e3 * np.eye(3), np.diag([D0, D0, D0 / 2]), 0.2)
    return mesh, mat, jnp.asarray(x), D0


def test_fold_bending_energy_of_azimuthal_folds_on_a_plate():
    # z = h cos(N theta) over a flat tool: kappa_tt = -h N^2 cos / r^2, kappa_rt =
    # h N sin / r^2, so the ring-averaged density is D0 h^2 (N^4 + 2 N^2) / (4 r^4),
    # summed here over the masked triangles; a turned pattern stores the same, and a
    # sheet lifted off the tool without folds stores nothing
    from jaxtex.metrics import fold_bending_energy
    from jaxtex.metrics.wrinkles import _plan_r
    from jaxtex.mold import plate

    tool = plate()
    n, h = 6, 1e-3
    mesh, mat, x, D0 = _folded_plate_sheet(n, h)
    rc = np.asarray(_plan_r(jnp.mean(jnp.asarray(mesh.reference_positions())[mesh.tris], 1)))
    mask = 1.0 / (1.0 + np.exp(-(rc - 0.05) / 2e-3))
    expected = float(np.sum(np.asarray(mesh.area) * mask * D0 * h ** 2 * (n ** 4 + 2 * n ** 2)
                            / (4 * rc ** 4)))
    e = float(fold_bending_energy(x, tool, mesh, mat))
    assert e == pytest.approx(expected, rel=0.05)
    turned = float(fold_bending_energy(_folded_plate_sheet(n, h, phase=0.2)[2], tool, mesh,
                                       mat))
    assert turned == pytest.approx(e, rel=0.01)  # measured 0.18 %
    lifted = float(fold_bending_energy(_folded_plate_sheet(n, 0.0)[2], tool, mesh, mat))
    assert abs(lifted) < 1e-9 * e


def test_fold_bending_energy_gradient_matches_central_differences():
    from jaxtex.metrics import fold_bending_energy
    from jaxtex.sheet.handover import uniform_material
    from jaxtex.sheet.mesh import square_mesh

    mesh = square_mesh(0.3, 0.03)  # the punch and die's wall and flange, coarse
    rng = np.random.default_rng(1)
    X = np.asarray(mesh.reference_positions())
    x = jnp.asarray(X + rng.normal(scale=2e-3, size=X.shape) + [0.0, 0.0, 3e-3])
    mat = uniform_material(mesh.n_tris, np.eye(3), np.diag([2e-5, 1e-5, 5e-6]), 0.2, 0.3)

    def f(y):
        return fold_bending_energy(y, MOLD, mesh, mat)

    v = jnp.asarray(rng.normal(size=X.shape))
    h = 1e-6
    fd = (float(f(x + h * v)) - float(f(x - h * v))) / (2 * h)
    assert float(jnp.sum(jax.grad(f)(x) * v)) == pytest.approx(fd, rel=1e-5)


def _spiral_flange(n_folds, amp, lean_per_m):
    # crest azimuth theta_k(r) = 2 pi k / n + lean_per_m * r: crest lines at
    # atan(r * lean_per_m) to the radial direction
    r = np.linspace(0.125, 0.30, 70)
    th = np.linspace(-np.pi, np.pi, 720, endpoint=False)
    R, T = np.meshgrid(r, th)
    z = amp * np.maximum(np.cos(n_folds * (T - lean_per_m * R)), 0.0) ** 8
    return np.stack([R.ravel() * np.cos(T.ravel()), R.ravel() * np.sin(T.ravel()), z.ravel()], 1)


def test_fold_list_gives_each_folds_azimuth_amplitude_wavelength_and_orientation():
    from jaxtex.metrics import fold_list

    folds = fold_list(_flange(8, 0.004), MOLD, element_m=0.005)
    assert len(folds) == 8
    r = folds[0]["ring_radius_m"]
    az = np.sort(np.mod([f["azimuth_deg"] for f in folds], 360.0))
    np.testing.assert_allclose(az, 45.0 * np.arange(8), atol=0.5)
    for f in folds:
        assert f["region"] == "flange"
        assert f["amplitude_m"] == pytest.approx(0.004, abs=3e-4)
        assert f["wavelength_m"] == pytest.approx(2 * np.pi * r / 8, rel=0.02)
        assert abs(f["orientation_deg"]) < 1.0
    # folds leaning 25 deg at the ring: the crest-line fit recovers the lean
    lean = np.tan(np.radians(25.0)) / r
    spiral = fold_list(_spiral_flange(6, 0.004, lean), MOLD, element_m=0.005)
    assert len(spiral) == 6
    for f in spiral:
        assert f["orientation_deg"] == pytest.approx(25.0, abs=0.5)
    assert fold_list(_flange(0, 0.0), MOLD, element_m=0.005) == []


def test_a_fold_across_the_seam_of_a_partly_covered_ring_counts_once():
    # the ring's material covers azimuths -150..150 deg through 180 (a gap at 0): one
    # fold centred on theta = 180 deg must count once, not as two runs at +-180
    r = np.linspace(0.125, 0.30, 70)
    th = np.radians(np.linspace(30.0, 330.0, 601))
    R, T = np.meshgrid(r, th)
    z = 0.004 * np.maximum(np.cos(T - np.pi), 0.0) ** 8
    x = np.stack([R.ravel() * np.cos(T.ravel()), R.ravel() * np.sin(T.ravel()), z.ravel()], 1)
    from jaxtex.metrics import fold_list

    assert wrinkle_metrics(x, MOLD, element_m=0.005)["fold_count_flange"] == 1
    folds = fold_list(x, MOLD, element_m=0.005)
    assert len(folds) == 1 and abs(abs(folds[0]["azimuth_deg"]) - 180.0) < 0.5
