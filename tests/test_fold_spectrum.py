"""The phase-free fold spectrum (jaxtex.metrics.spectrum) on surfaces with known answers."""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxtex.metrics import fold_spectrum
from jaxtex.mold import punch_die

MOLD = punch_die(punch_radius=0.1, die_radius=0.103, die_fillet=0.01, stroke=0.1)


def _flange(z_of, n_r=40, n_t=720, r0=0.13, r1=0.22):
    """Nodes of a polar grid on the flange (die top z = 0) at heights z_of(r, theta),
    with their areas r dr dtheta."""
    r, t = np.meshgrid(np.linspace(r0, r1, n_r), np.linspace(0, 2 * math.pi, n_t,
                                                              endpoint=False))
    r, t = r.ravel(), t.ravel()
    x = np.stack([r * np.cos(t), r * np.sin(t), z_of(r, t)], axis=1)
    area = r * ((r1 - r0) / (n_r - 1)) * (2 * math.pi / n_t)
    return jnp.asarray(x), jnp.asarray(area)


RADII = jnp.array([0.15, 0.18, 0.20])


@pytest.mark.parametrize("n_folds, h", [(6, 0.004), (13, 0.010), (22, 0.002)])
def test_n_sinusoidal_folds_give_n_and_h(n_folds, h):
    x, a = _flange(lambda r, t: h * (1 + np.sin(n_folds * t)))  # folds stand on the die
    s = fold_spectrum(x, MOLD, a, RADII)
    np.testing.assert_allclose(np.asarray(s["fold_number"]), n_folds, rtol=0.05)
    np.testing.assert_allclose(np.asarray(s["amplitude_m"]), h, rtol=0.05)
    np.testing.assert_allclose(np.asarray(s["mean_m"]), h, rtol=0.05)


def test_fold_free_formed_shape_gives_zero():
    x, a = _flange(lambda r, t: np.zeros_like(r))
    s = fold_spectrum(x, MOLD, a, RADII)
    assert float(jnp.max(s["amplitude_m"])) < 1e-12


def test_rotated_pattern_gives_the_same_spectrum_and_it_is_differentiable():
    def z(phi):
        return lambda r, t: 0.003 * np.sin(9 * (t + phi)) + 0.001 * np.cos(4 * t + 2 * phi)

    x0, a = _flange(z(0.0))
    x1, _ = _flange(z(0.37))
    p0 = fold_spectrum(x0, MOLD, a, RADII)["power"]
    p1 = fold_spectrum(x1, MOLD, a, RADII)["power"]
    np.testing.assert_allclose(np.asarray(p1), np.asarray(p0), rtol=1e-9, atol=1e-18)

    def amp(s):
        return jnp.sum(fold_spectrum(x0.at[:, 2].multiply(s), MOLD, a, RADII)["amplitude_m"])

    g = jax.grad(amp)(1.0)
    fd = (float(amp(1.0 + 1e-6)) - float(amp(1.0 - 1e-6))) / 2e-6
    assert float(g) == pytest.approx(fd, rel=1e-6)
