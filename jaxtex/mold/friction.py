"""Smoothed Coulomb tool friction as a lagged dissipative potential (IPC-style).

Within one incremental (BDF1 / quasi-static) step from x_prev (load t_prev) to x (load t),
the friction potential of node i against body b is

    D_bi = mu * lambda_bi^prev * f0(|T_bi (dx_i - dX_b)|)                        [J]

where dx_i = x_i - x_prev_i is the node's step displacement, dX_b the body's rigid
translation over the step, T_bi = I - n_bi n_bi^T the tangent projector with the body
normal at the *previous* state, lambda^prev the normal contact force (N) of the previous
state, and f0 the C1 smoothing of |u| of Li et al., "Incremental Potential Contact"
(ACM TOG 2020), eq. (15):

    f0(y) = -y^3 / (3 eps^2) + y^2 / eps + eps / 3   for y < eps,   f0(y) = y otherwise.

Its gradient is a Coulomb force mu * lambda of direction -u/|u| once the slip exceeds
``eps`` (m) and a linear (sticking) spring below it. Lagging lambda and n keeps the
step a minimisation. mu = 0 gives exactly zero (frictionless).
"""

from __future__ import annotations

import jax.numpy as jnp


def f0(y, eps):
    """IPC friction smoothing of |u| (m); C1, f0(y) = y for y >= eps."""
    inner = -(y**3) / (3.0 * eps * eps) + y * y / eps + eps / 3.0
    return jnp.where(y < eps, inner, y)


def friction_energy(x, x_prev, t, t_prev, mold, mu, lam_prev, normals_prev, eps: float = 1e-4):
    """Lagged smoothed-Coulomb dissipation potential (J) of one step.

    ``x``, ``x_prev``: (n, 3) positions; ``lam_prev``: (n_bodies, n) normal forces in N;
    ``normals_prev``: (n_bodies, n, 3) unit normals; ``eps``: slip velocity*dt (m) below
    which friction is regularised to a spring.
    """
    dX = mold.displacement(t) - mold.displacement(t_prev)  # (nb, 3)
    u = (x - x_prev)[None, :, :] - dX[:, None, :]
    un = jnp.sum(u * normals_prev, axis=-1, keepdims=True)
    ut = u - un * normals_prev
    y = jnp.sqrt(jnp.sum(ut * ut, axis=-1) + 1e-30)
    return mu * jnp.sum(lam_prev * f0(y, eps))


def nodal_friction_energy(x, x_prev, t, t_prev, mold, mu, lam_prev, normals_prev, eps):
    """:func:`friction_energy` of one node: ``x``, ``x_prev`` (3,), ``lam_prev`` (nb,),
    ``normals_prev`` (nb, 3); the nodal friction term of the drape scenes (J)."""
    return friction_energy(x[None], x_prev[None], t, t_prev, mold, mu, lam_prev[:, None],
                           normals_prev[:, None, :], eps)
