"""Load stepping with the BDF1 incremental potential and adaptive cut-back.

Step k minimises ``Phi_k(x) = sum_i m_i/(2 dt_k^2) |x_i - xhat_i|^2 + E(x, params, t_k)``
with ``xhat = x_{k-1} + dt_k v_{k-1}``, ``v_{k-1} = (x_{k-1} - x_{k-2}) / dt_{k-1}``
(backward Euler; ``v_0`` given, default 0). Without inertia it is quasi-static. A failed
step is retried from the last accepted state with the load increment (and dt) halved,
up to ``options.max_cutbacks`` times. States computed so far are never lost: on failure or
KeyboardInterrupt the :class:`Trajectory` is returned with ``status`` saying why.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from jaxtex.errors import JaxtexError
from jaxtex.solve.newton import NewtonOptions, StepResult, minimize
from jaxtex.solve.problem import Problem
from jaxtex.solve.results import RESULTS


@dataclass
class Trajectory:
    """Accepted states. ``xs[0]`` is x0; state j >= 1 solved at ``loads[j]`` with ``dts[j]``.

    ``requested[i]`` is the state index that reached the i-th requested load (the last
    cut-back sub-step); ``result`` a :class:`~jaxtex.solve.results.RESULTS` code and
    ``status`` its words ('completed', 'failed: ...', 'interrupted'), as for the drape.
    """

    xs: list
    loads: list
    dts: list
    results: list
    requested: list
    result: int = RESULTS.successful
    status: str = "completed"
    message: str = ""
    mass: Any = None
    fixed_mask: Any = None
    v0: Any = None
    time_s: float = 0.0
    info: list = field(default_factory=list)

    @property
    def x_final(self) -> np.ndarray:
        return self.xs[-1]

    @property
    def n_states(self) -> int:
        return len(self.xs)


def _lerp(a, b, s):
    return jax.tree_util.tree_map(lambda u, v: u + s * (v - u), a, b)


def _as_load(load):
    return jax.tree_util.tree_map(lambda v: jnp.asarray(v, dtype=jnp.float64), load)


def solve_steps(problem: Problem, x0, params, loads: Sequence, *, inertia=None,
                options: NewtonOptions | None = None, callback: Callable | None = None,
                fixed_mask=None, v0=None, load0=None,
                predictor: str = "extrapolate") -> Trajectory:
    """Solve the load sequence ``loads`` (pytrees of floats) from x0 (n,3).

    ``inertia``: None (quasi-static) or ``(mass (n,) kg, dt s)`` with dt the time per load
    increment. ``fixed_mask`` (n,3) bool (default ``problem.fixed_mask``): Dirichlet DOFs,
    set each step to ``problem.prescribed(load, x_prev)`` when given, otherwise held at x0.
    ``load0`` is the load of x0 (for cut-back interpolation of the first step; defaults to
    the first load). ``callback(info: dict)`` is called after every accepted state.
    ``predictor`` (quasi-static only): 'extrapolate' starts each step from the linear
    extrapolation of the last two states (scaled by the load fraction), falling back to the
    previous state when that fails; 'previous' always starts from the previous state.
    """
    if predictor not in ("extrapolate", "previous"):
        raise JaxtexError(f"predictor must be 'extrapolate' or 'previous', got {predictor!r}")
    opts = options or NewtonOptions()
    t_start = time.perf_counter()
    x0 = np.array(x0, dtype=np.float64)
    n = x0.shape[0]
    if fixed_mask is None:
        fixed_mask = problem.fixed_mask
    fm = None if fixed_mask is None else np.asarray(fixed_mask, bool)
    mass = dt = None
    if inertia is not None:
        mass, dt = inertia
        mass = np.asarray(mass, float).reshape(n)
        if not (float(dt) > 0):
            raise JaxtexError(f"inertia dt must be > 0 s, got {dt!r}")
        if np.any(mass <= 0):
            raise JaxtexError("inertia mass must be positive at every node")
        dt = float(dt)
    loads = [_as_load(ld) for ld in loads]
    if len(loads) == 0:
        raise JaxtexError("loads must be a non-empty sequence")
    prev_load = _as_load(load0) if load0 is not None else loads[0]
    v = np.zeros_like(x0) if v0 is None else np.array(v0, float)
    traj = Trajectory(xs=[x0], loads=[prev_load], dts=[0.0], results=[None], requested=[],
                      mass=mass, fixed_mask=fm, v0=v.copy())
    x = x0
    last_dx = None  # (x_k - x_{k-1}, its load-fraction length) for the predictor
    try:
        for k, target in enumerate(loads):
            frac_done = 0.0  # fraction of this increment already accepted
            start_load = prev_load
            h = 1.0
            depth = 0
            while frac_done < 1.0 - 1e-12:
                h = min(h, 1.0 - frac_done)
                s_new = frac_done + h
                ld = _lerp(start_load, target, s_new) if s_new < 1.0 - 1e-12 else target
                xg = x.copy()
                if fm is not None and problem.prescribed is not None:
                    xp = np.asarray(problem.prescribed(ld, x))
                    xg[fm] = xp[fm]
                inert = None
                dts = 0.0
                if mass is not None:
                    dts = dt * h
                    xhat = x + dts * v
                    inert = (mass / dts**2, xhat)
                    # predictor: the free DOFs start at xhat (inertial guess)
                    free = np.ones_like(x, bool) if fm is None else ~fm
                    xg[free] = xhat[free]
                res: StepResult | None = None
                if mass is None and predictor == "extrapolate" and last_dx is not None:
                    free = np.ones_like(x, bool) if fm is None else ~fm
                    xe = xg.copy()
                    xe[free] += (last_dx[0] * (h / last_dx[1]))[free]
                    res = minimize(problem, xe, params, fixed_mask=fm, options=opts, load=ld)
                    if not res.converged:
                        res = None
                if res is None:
                    res = minimize(problem, xg, params, fixed_mask=fm, options=opts, load=ld,
                                   inertia=inert)
                if res.converged:
                    if mass is not None:
                        v = (res.x - x) / dts
                    last_dx = (res.x - x, h)
                    x = res.x
                    traj.xs.append(x)
                    traj.loads.append(ld)
                    traj.dts.append(dts)
                    traj.results.append(res)
                    frac_done = s_new
                    info = dict(step=k, state=len(traj.xs) - 1, fraction=frac_done,
                                depth=depth, iterations=res.iterations,
                                residual=res.residual_norm, energy=res.energy,
                                time_s=res.time_s)
                    traj.info.append(info)
                    if callback is not None:
                        callback(info)
                    if depth > 0 and h < 1.0:
                        h *= 2.0  # try to grow back
                        depth = max(depth - 1, 0)
                else:
                    depth += 1
                    if depth > opts.max_cutbacks:
                        traj.result = RESULTS.load_step_failed
                        traj.status = f"failed: {res.message}"
                        traj.message = (f"load step {k} failed after {opts.max_cutbacks} "
                                        f"cut-backs: {res.message}")
                        traj.time_s = time.perf_counter() - t_start
                        return traj
                    h *= 0.5
            traj.requested.append(len(traj.xs) - 1)
            prev_load = target
    except KeyboardInterrupt:
        traj.result = RESULTS.interrupted
        traj.status = "interrupted"
        traj.message = f"interrupted after {len(traj.xs) - 1} accepted states"
    traj.time_s = time.perf_counter() - t_start
    return traj
