"""Robust point-to-plane registration of a scan (jaxtex.gap.register) on a surface with
folds: a known misregistration is recovered through noise, outliers, a hole and uneven
density."""

import math

import numpy as np

from jaxtex.gap.register import _rotvec_matrix, register_scan


def _surface(x, y):
    """A formed shape with folds: a cap plus azimuthal waves and a tilted ridge."""
    r = np.hypot(x, y)
    th = np.arctan2(y, x)
    return (-0.05 * np.exp(-(r / 0.08) ** 2) + 0.004 * np.sin(9 * th) * (r / 0.2) ** 2
            + 0.002 * np.sin(40 * x + 10 * y))


def _normals(x, y, h=1e-6):
    zx = (_surface(x + h, y) - _surface(x - h, y)) / (2 * h)
    zy = (_surface(x, y + h) - _surface(x, y - h)) / (2 * h)
    n = np.stack([-zx, -zy, np.ones_like(x)], axis=1)
    return n / np.linalg.norm(n, axis=1, keepdims=True)


def test_known_misregistration_recovered_through_scan_artefacts():
    rng = np.random.default_rng(0)
    g = np.linspace(-0.2, 0.2, 161)
    X, Y = (a.ravel() for a in np.meshgrid(g, g))
    ref = np.stack([X, Y, _surface(X, Y)], axis=1)
    nrm = _normals(X, Y)
    # the scan: other sample points, denser on one side, a hole, noise 0.2 mm, 3 % outliers
    m = 30000
    xs = rng.uniform(-0.18, 0.18, m)
    xs = np.where(rng.uniform(size=m) < 0.4, np.abs(xs), xs)  # uneven density
    ys = rng.uniform(-0.18, 0.18, m)
    keep = np.hypot(xs - 0.05, ys + 0.06) > 0.03  # a hole
    xs, ys = xs[keep], ys[keep]
    truth = np.stack([xs, ys, _surface(xs, ys)], axis=1)
    truth += 2e-4 * rng.standard_normal(truth.shape) * np.array([0, 0, 1])
    out = rng.uniform(size=len(truth)) < 0.03
    truth[out, 2] += rng.uniform(0.005, 0.03, out.sum())
    # misregistration: 0.45 deg about a tilted axis, (0.7, -0.5, 0.3) mm
    R0 = _rotvec_matrix(math.radians(0.45) * np.array([0.3, -0.5, 0.81]) / np.linalg.norm(
        [0.3, -0.5, 0.81]))
    t0 = np.array([7e-4, -5e-4, 3e-4])
    scan = truth @ R0.T + t0
    reg = register_scan(scan, ref, nrm)
    back = reg.apply(scan)
    err = np.linalg.norm(back[~out] - truth[~out], axis=1)
    assert np.median(err) < 1e-4 and np.percentile(err, 95) < 2e-4
    assert not reg.at_limit
    assert reg.rms_m < 3e-4  # the sensor noise, not the misregistration
    assert 0.9 < reg.inlier_fraction < 0.99  # the outliers are out


def test_correction_is_limited_to_what_a_scan_may_carry():
    g = np.linspace(-0.2, 0.2, 81)
    X, Y = (a.ravel() for a in np.meshgrid(g, g))
    ref = np.stack([X, Y, _surface(X, Y)], axis=1)
    scan = ref + np.array([0.0, 0.0, 0.01])  # 10 mm off: not a registration error
    reg = register_scan(scan, ref, _normals(X, Y))
    assert reg.at_limit and np.linalg.norm(reg.t) <= 2e-3 + 1e-12
