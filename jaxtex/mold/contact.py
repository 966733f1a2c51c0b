"""Nodal quadratic-penalty contact of a sheet with the rigid bodies of a mould.

For every node i (lumped area A_i, m^2) and body b with signed distance d_bi (m, > 0 in
air), the penalty energy is

    E_c = 1/2 * kappa * sum_b sum_i A_i * max(g - d_bi, 0)^2        [J]

with ``kappa`` a stiffness per unit area per unit penetration (N/m^3) and ``g`` an
optional contact offset (m, e.g. half the fabric thickness; 0 by default). The normal
contact force on node i from body b is lambda_bi = kappa * A_i * max(g - d_bi, 0) (N),
directed along the SDF gradient.

Penalty choice (:func:`penalty_stiffness`): the nodal penalty spring k_i = kappa * A_i
is set to ``factor`` times the largest membrane stiffness a_max (N/m), which is the
in-plane spring of one element patch, so k_i / a_max does not depend on the element
size (good conditioning). The resulting penetration is delta = f_i / k_i with f_i the
nodal contact force; the driver reports the maximum penetration of every step.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp


def penalty_stiffness(a_max, element_m, factor: float = 20.0):
    """Penalty ``kappa`` (N/m^3) such that kappa * h^2 = factor * a_max.

    ``a_max``: largest membrane stiffness entry (N/m); ``element_m``: element size h (m).
    """
    return factor * a_max / (element_m * element_m)


def smooth_penalty(p, delta):
    """C2 quadratic penalty of a penetration p (m): 0 for p <= 0, p^3/(6 delta) up to
    ``delta``, then p^2/2 - delta p/2 + delta^2/6; its stiffness ramps linearly from 0
    to 1 over ``delta`` instead of jumping (robust Newton on the contact kink)."""
    q = jnp.clip(p, 0.0, delta)
    return jnp.where(p < delta, q**3 / (6.0 * delta),
                     0.5 * p * p - 0.5 * delta * p + delta * delta / 6.0)


def penalty_density(p, delta):
    """Penalty energy per unit kappa*area of a penetration p (m): the smoothed law
    :func:`smooth_penalty` for ``delta`` > 0, the plain quadratic max(p, 0)^2 / 2 at
    ``delta`` = 0 (its limit). The one contact law of every scene."""
    q = jnp.maximum(p, 0.0)
    d = jnp.maximum(delta, 1e-300)
    return jnp.where(delta > 0, smooth_penalty(p, d), 0.5 * q * q)


def penalty_force_density(p, delta):
    """d :func:`penalty_density` / dp (m): the normal force per unit kappa*area."""
    q = jnp.clip(p, 0.0, jnp.maximum(delta, 0.0))
    d = jnp.maximum(delta, 1e-300)
    smooth = jnp.where(p < delta, q * q / (2.0 * d), p - 0.5 * delta)
    return jnp.where(delta > 0, smooth, jnp.maximum(p, 0.0))


def penetration(x, t, mold, gap: float = 0.0):
    """Penetrations max(g - d, 0) (n_bodies, n) in m of nodes ``x`` (n, 3) at load t."""
    return jnp.maximum(gap - mold.sdf(x, t), 0.0)


def penalty_energy(x, t, mold, node_area, kappa, gap: float = 0.0, delta: float = 0.0):
    """Penalty energy (J) of nodes ``x`` (n, 3) against all bodies of ``mold``
    (:func:`penalty_density`, smoothing width ``delta`` m; 0 = plain quadratic)."""
    p = gap - mold.sdf(x, t)
    return kappa * jnp.sum(node_area[None, :] * penalty_density(p, delta))


def normal_forces(x, t, mold, node_area, kappa, gap: float = 0.0, delta: float = 0.0):
    """Contact force magnitudes lambda (n_bodies, n) in N: kappa * A_i * dphi/dp."""
    p = gap - mold.sdf(x, t)
    return kappa * node_area[None, :] * penalty_force_density(p, delta)


def contact_normals(x, t, mold):
    """Unit air-side normals (n_bodies, n, 3): gradients of each body's SDF at ``x``."""

    def one(body):
        g = jax.vmap(jax.grad(lambda p: body.sdf(p, t)))(x)
        return g / jnp.sqrt(jnp.sum(g * g, axis=-1, keepdims=True) + 1e-30)

    return jnp.stack([one(b) for b in mold.bodies])


def contact_force_vectors(x, t, mold, node_area, kappa, gap: float = 0.0, delta: float = 0.0):
    """Total contact force on each body (n_bodies, 3) in N: the reaction of the sheet.

    The force *on the sheet* from body b is sum_i lambda_bi n_bi; the body feels minus it.
    """
    lam = normal_forces(x, t, mold, node_area, kappa, gap, delta)
    n = contact_normals(x, t, mold)
    return -jnp.sum(lam[..., None] * n, axis=1)


def push_out(x, t, mold, gap):
    """Nodes inside a body at load t moved out along its SDF gradient (a predictor's
    contact correction); others unchanged. (n, 3) m."""
    d = mold.sdf(x, t)  # (nb, n)
    nrm = contact_normals(x, t, mold)
    push = jnp.maximum(gap - d, 0.0)
    return x + jnp.sum(push[..., None] * nrm, axis=0)


def nodal_contact_energy(x, area, t, mold, kappa, gap, delta):
    """Contact energy (J) of one node ``x`` (3,) of lumped area ``area`` against every
    body (:func:`penalty_density`) plus the blank-holder pressure work (a dead-load
    holder; a rigid-plate holder is a host term, :mod:`jaxtex.mold.holder_plate`): the
    nodal term of the drape scenes."""
    dist = mold.sdf(x, t)  # (nb,)
    E = kappa * area * jnp.sum(penalty_density(gap - dist, delta))
    if mold.has_blank_holder and not mold.holder_plate:
        r = jnp.sqrt(x[0] ** 2 + x[1] ** 2 + 1e-30)
        s = jax.nn.sigmoid((r - mold.holder_inner_radius) / 2e-3)
        E = E + mold.blank_holder_pressure * area * s * x[2]
    return E


def blank_holder_energy(x, mold, node_area, width: float | None = None):
    """Work potential (J) of a uniform blank-holder pressure on the flange.

    Nodes with plan radius r >= ``mold.holder_inner_radius`` feel a downward force
    p * A_i; a smooth step of ``width`` m (default 2 mm) in r avoids a jump when a node
    draws in past the holder edge. Returns 0 for moulds without a holder.
    """
    if not mold.has_blank_holder:
        return jnp.asarray(0.0)
    w = 2e-3 if width is None else width
    r = jnp.sqrt(x[:, 0] ** 2 + x[:, 1] ** 2 + 1e-30)
    s = jax.nn.sigmoid((r - mold.holder_inner_radius) / w)
    return mold.blank_holder_pressure * jnp.sum(node_area * s * x[:, 2])
