r"""Fold spectrum by ring: the azimuthal power of the height deviation, phase-free.

Folds of a formed sheet sit where an imperfection put them; their number and size per
ring do not. For rings of plan radius r_k (Gaussian radial weight of width ``width_m``)
the azimuthal Fourier coefficients of the deviation delta from the ideal formed surface
(:func:`jaxtex.metrics.wrinkles.surface_deviation`, m) are

    c_km = sum_i a_i K_k(r_i) delta_i exp(-i m theta_i) / sum_i a_i K_k(r_i),
    K_k(r) = exp(-(r - r_k)^2 / (2 width^2)),   m = 0 .. m_max,

with a_i the nodal areas (an area-weighted ring average; O(n k m) work, no n x n kernel).
From the power P_km = |c_km|^2 (m^2):

* ``amplitude_m`` A_k = 2 sqrt(sum_{m>=1} P_km): the amplitude of the equivalent sinusoid
  (delta = h sin(N theta) gives A = h);
* ``fold_number`` N_k = sum_{m>=1} m P_km / sum_{m>=1} P_km, the spectrum's centroid
  (N for N sinusoidal folds; folds are counted as full waves);
* ``mean_m`` c_k0, the ring-mean deviation (the axisymmetric part, not a fold).

A rotation of the pattern (theta -> theta + phi) multiplies c_km by exp(-i m phi): the
power, and so every output, is unchanged. Smooth in the node positions (differentiable
by ``jax.grad``) wherever a ring holds nodes; on a ring with folds of several numbers
the centroid is their power-weighted mean.
"""

from __future__ import annotations

import jax.numpy as jnp

from jaxtex._types import Array, Float


def azimuthal_spectrum(x: Float[Array, "n 3"], delta: Float[Array, " n"],
                       weight: Float[Array, " n"], radii_m, *, width_m: float = 0.01,
                       m_max: int = 40) -> Float[Array, "k m"]:
    """|c_km|^2 (k, m_max + 1) in m^2 of ``delta`` (n,) at nodes ``x`` (n, 3) with
    weights ``weight`` (n,), rings at ``radii_m`` (k,) (module docstring)."""
    r = jnp.sqrt(x[:, 0] ** 2 + x[:, 1] ** 2 + 1e-30)
    theta = jnp.arctan2(x[:, 1], x[:, 0])
    K = jnp.exp(-0.5 * ((r[None, :] - jnp.asarray(radii_m)[:, None]) / width_m) ** 2)
    K = K * weight[None, :]
    K = K / (jnp.sum(K, axis=1, keepdims=True) + 1e-300)                  # (k, n)
    m = jnp.arange(m_max + 1)
    phase = m[:, None] * theta[None, :]                                   # (m, n)
    re = (K * delta[None, :]) @ jnp.cos(phase).T                          # (k, m)
    im = -(K * delta[None, :]) @ jnp.sin(phase).T
    return re**2 + im**2


def fold_spectrum(x: Float[Array, "n 3"], mold, node_area: Float[Array, " n"], radii_m, *,
                  width_m: float = 0.01, m_max: int = 40, t=1.0) -> dict:
    """Per ring (k,): ``fold_number``, ``amplitude_m``, ``mean_m`` and the ``power``
    (k, m_max + 1) in m^2 of the deviation of ``x`` from the ideal formed surface of
    ``mold`` at load ``t`` (module docstring). Pure JAX."""
    from jaxtex.metrics.wrinkles import surface_deviation

    P = azimuthal_spectrum(x, surface_deviation(x, mold, t), node_area, radii_m,
                           width_m=width_m, m_max=m_max)
    return spectrum_summary(P)


def spectrum_summary(P) -> dict:
    """fold_number, amplitude_m, mean_m of a power array P (k, m_max + 1) (m^2)."""
    m = jnp.arange(P.shape[1])
    folds = P[:, 1:]
    total = jnp.sum(folds, axis=1)
    return {"power": P, "mean_m": jnp.sqrt(P[:, 0]),
            "amplitude_m": 2.0 * jnp.sqrt(total),
            "fold_number": jnp.sum(m[1:] * folds, axis=1) / (total + 1e-300)}
