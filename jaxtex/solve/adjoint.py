"""Implicit adjoint of solved load steps (no unrolling of Newton iterations).

Step k solves ``R_k(x_k) = c_k (x_k - xhat_k) + grad_x E(x_k, params, t_k) = 0`` on the free
DOFs, with ``c_k = m/dt_k^2`` and ``xhat_k = (1 + r_k) x_{k-1} - r_k x_{k-2}``,
``r_k = dt_k/dt_{k-1}`` (``r_1 = 0`` for zero initial velocity). Backwards over k with the
accumulated cotangent ``a_k = dL/dx_k``:

    H_k lam_k = a_k (free DOFs; H_k the exact, unprojected Hessian of Phi_k at x_k)
    dL/dparams -= lam_k . d(grad_x E)/dparams        (one VJP)
    a_{k-1} += c_k (1 + r_k) lam_k,   a_{k-2} -= c_k r_k lam_k

Quasi-static steps are independent (c_k = 0). Prescribed (Dirichlet) values are treated
as constants (not functions of params).
"""

from __future__ import annotations

from collections.abc import Callable

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from jaxtex.errors import JaxtexError
from jaxtex.solve.linsolve import solve_hessian
from jaxtex.solve.newton import NewtonOptions, hessian_matrix
from jaxtex.solve.problem import Problem
from jaxtex.solve.results import RESULTS
from jaxtex.solve.stepping import Trajectory, solve_steps


@eqx.filter_jit
def _param_vjp(problem, x, params, load, lam):
    def s(p):
        g = jax.grad(lambda y: problem.energy(y, p, load))(x)
        return jnp.sum(g * lam)

    return eqx.filter_grad(s)(params)


def _tree_add(a, b):
    if a is None:
        return b
    return jax.tree_util.tree_map(lambda u, v: u + v, a, b)


def trajectory_vjp(problem: Problem, trajectory: Trajectory, params, dloss_dx):
    """dL/dparams (pytree like params; None for non-array leaves).

    ``dloss_dx``: an (n,3) array (cotangent of the final state), a list aligned with
    ``trajectory.xs`` (entries may be None) or a dict {state index: (n,3)}.
    """
    K = len(trajectory.xs) - 1
    if K < 1:
        raise JaxtexError("trajectory has no solved states to differentiate")
    n = trajectory.xs[0].shape[0]
    a = [np.zeros((n, 3)) for _ in range(K + 1)]
    if isinstance(dloss_dx, dict):
        for j, v in dloss_dx.items():
            a[j] += np.asarray(v, float)
    elif isinstance(dloss_dx, (list, tuple)):
        if len(dloss_dx) != K + 1:
            raise JaxtexError(f"dloss_dx list must have {K + 1} entries (one per state)")
        for j, v in enumerate(dloss_dx):
            if v is not None:
                a[j] += np.asarray(v, float)
    else:
        a[K] += np.asarray(dloss_dx, float)
    fm = trajectory.fixed_mask
    mass = trajectory.mass
    dts = trajectory.dts
    grad = None
    for k in range(K, 0, -1):
        xk = trajectory.xs[k]
        load = trajectory.loads[k]
        c = None
        if mass is not None:
            c = np.broadcast_to((mass / dts[k] ** 2)[:, None], (n, 3))
        Kmat, red = hessian_matrix(problem, xk, params, load, fixed_mask=fm, c=c,
                                   project=False)
        rhs = a[k].reshape(-1)[red.free_dofs]
        lam = np.zeros(3 * n)
        if np.any(rhs != 0):
            lam[red.free_dofs] = solve_hessian(Kmat, red, rhs)
        lam = lam.reshape(n, 3)
        if np.any(lam != 0):
            g = _param_vjp(problem, jnp.asarray(xk), params, load, jnp.asarray(lam))
            g = jax.tree_util.tree_map(lambda u: -u, g)
            grad = _tree_add(grad, g)
            if mass is not None:
                ck = (mass / dts[k] ** 2)[:, None]
                r = dts[k] / dts[k - 1] if k >= 2 else 0.0
                a[k - 1] += ck * (1.0 + r) * lam
                if k >= 2:
                    a[k - 2] -= ck * r * lam
    if grad is None:
        grad = jax.tree_util.tree_map(jnp.zeros_like, eqx.filter(params, eqx.is_array))
    return grad


def value_and_grad_of(loss: Callable, problem: Problem, x0, params, loads, *,
                      inertia=None, options: NewtonOptions | None = None, fixed_mask=None,
                      callback=None):
    """Solve, then return ``(loss(x_final), dloss/dparams, trajectory)``.

    ``loss(x_final (n,3) jax array) -> scalar`` must be JAX-differentiable.
    """
    traj = solve_steps(problem, x0, params, loads, inertia=inertia, options=options,
                       fixed_mask=fixed_mask, callback=callback)
    if traj.result != RESULTS.successful:
        raise JaxtexError(f"forward solve did not finish: {traj.message}")
    xf = jnp.asarray(traj.x_final)
    val, dldx = jax.value_and_grad(loss)(xf)
    return float(val), trajectory_vjp(problem, traj, params, np.asarray(dldx)), traj


__all__ = ["trajectory_vjp", "value_and_grad_of", "NewtonOptions"]
