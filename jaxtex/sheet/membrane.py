"""Orthotropic St. Venant-Kirchhoff membrane on P1 triangles.

Per triangle with reference edge matrix ``Dm = [X1-X0, X2-X0]`` (2x2) and deformed
``Ds = [x1-x0, x2-x0]`` (3x2): deformation gradient ``F = Ds Dm^-1`` (3x2), planar
Green-Lagrange strain ``E = (F^T F - I)/2`` in mesh axes, rotated to material axes
``E_m = R^T E R`` with ``R = [[c, -s], [s, c]]``, ``c, s = cos, sin(cut angle)`` (columns:
warp, weft), and energy ``area * 1/2 e . A e``, ``e = [E11, E22, 2 E12]`` (J).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp


def rotation(cut_angle_rad):
    """2x2 rotation whose columns are the warp and weft directions in mesh axes."""
    c = jnp.cos(cut_angle_rad)
    s = jnp.sin(cut_angle_rad)
    return jnp.array([[c, -s], [s, c]])


def green_strain(xl, Dm_inv):
    """Green-Lagrange strain (2,2) in mesh axes of one triangle, xl (3,3), Dm_inv (2,2)."""
    Ds = jnp.stack([xl[1] - xl[0], xl[2] - xl[0]], axis=1)
    F = Ds @ Dm_inv
    return 0.5 * (F.T @ F - jnp.eye(2))


def to_voigt(S):
    """Symmetric 2x2 -> [S11, S22, 2 S12]."""
    return jnp.array([S[0, 0], S[1, 1], S[0, 1] + S[1, 0]])


def membrane_element_energy(xl, Dm_inv, area, A, R):
    """Membrane energy (J) of one triangle; A (3,3) Voigt in material axes, R rotation."""
    E = R.T @ green_strain(xl, Dm_inv) @ R
    e = to_voigt(E)
    return 0.5 * area * (e @ (A @ e))


def positive_part_2x2(S):
    """Positive semi-definite part (2,2) of a symmetric 2x2 matrix (closed form, no eigh):
    eigenvalues below zero are set to zero, eigenvectors kept."""
    m = 0.5 * (S[0, 0] + S[1, 1])
    r = jnp.sqrt(0.25 * (S[0, 0] - S[1, 1]) ** 2 + S[0, 1] ** 2)
    lo, hi = m - r, m + r
    mixed = (lo < 0.0) & (hi > 0.0)
    # for mixed signs: hi * (S - lo I) / (hi - lo) is the projector on the positive pair
    safe = jnp.where(mixed, hi - lo, 1.0)
    P = hi * (S - lo * jnp.eye(2)) / safe
    return jnp.where(mixed, P, jnp.where(lo >= 0.0, S, jnp.zeros_like(S)))


def membrane_psd_hessian(xl, Dm_inv, area, A, R):
    """Positive semi-definite Hessian (9,9) of :func:`membrane_element_energy` (J/m^2).

    The exact Hessian is ``area (J^T A J + (b S b^T) kron I3)`` with J = d e / d x (3, 9),
    S the second Piola-Kirchhoff stress (2,2, mesh axes) and b (3,2) the P1 shape-function
    gradients; here S is replaced by its positive part, so the result is exact for an
    element in tension and drops only the destabilising (compressive) geometric
    stiffness, which is what buckles. Node-major ordering, like ``xl.reshape(9)``.
    """
    def strain(y):
        return to_voigt(R.T @ green_strain(y, Dm_inv) @ R)

    J = jax.jacfwd(strain)(xl).reshape(3, 9)
    s = A @ strain(xl)
    S = R @ jnp.array([[s[0], s[2]], [s[2], s[1]]]) @ R.T
    b = jnp.concatenate([-jnp.sum(Dm_inv, axis=0, keepdims=True), Dm_inv], axis=0)
    geo = b @ positive_part_2x2(S) @ b.T
    return area * (J.T @ A @ J + jnp.kron(geo, jnp.eye(3)))
