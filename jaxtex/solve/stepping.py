"""Load stepping with the BDF1 incremental potential and adaptive cut-back.

Step k minimises ``Phi_k(x) = sum_i m_i/(2 dt_k^2) |x_i - xhat_i|^2 + E(x, params, t_k)``
with ``xhat = x_{k-1} + dt_k v_{k-1}``, ``v_{k-1} = (x_{k-1} - x_{k-2}) / dt_{k-1}``
(backward Euler; ``v_0`` given, default 0). Without inertia it is quasi-static. A failed
step is retried from the last accepted state with the load increment (and dt) halved,
up to ``options.max_cutbacks`` times. States computed so far are never lost: on failure or
KeyboardInterrupt the :class:`Trajectory` is returned with ``status`` saying why.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from jaxtex.errors import JaxtexError
from jaxtex.solve.loadstep import step_loads
from jaxtex.solve.newton import NewtonOptions, minimize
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
    free = np.ones_like(x0, bool) if fm is None else ~fm
    # the load parameter tau = k + s runs through segment k (load k-1 -> load k) with s
    st = {"x": x0, "v": v, "last_dx": None}  # last_dx: (x_k - x_{k-1}, its fraction)

    def segment(tau):
        k = min(int(math.floor(tau - 1e-12)), len(loads) - 1)
        return k, tau - k

    def load_at(tau):
        k, s = segment(tau)
        start = prev_load if k == 0 else loads[k - 1]
        return loads[k] if s >= 1.0 - 1e-12 else _lerp(start, loads[k], s)

    def attempt(t_prev, t_try, final):
        h = t_try - t_prev
        x, ld = st["x"], load_at(t_try)
        xg = x.copy()
        if fm is not None and problem.prescribed is not None:
            xp = np.asarray(problem.prescribed(ld, x))
            xg[fm] = xp[fm]
        inert, dts = None, 0.0
        if mass is not None:
            dts = dt * h
            xhat = x + dts * st["v"]
            inert = (mass / dts**2, xhat)
            xg[free] = xhat[free]  # predictor: the free DOFs start at xhat (inertial guess)
        res = None
        if mass is None and predictor == "extrapolate" and st["last_dx"] is not None:
            dx, hl = st["last_dx"]
            xe = xg.copy()
            xe[free] += (dx * (h / hl))[free]
            res = minimize(problem, xe, params, fixed_mask=fm, options=opts, load=ld)
            if not res.converged:
                res = None
        if res is None:
            res = minimize(problem, xg, params, fixed_mask=fm, options=opts, load=ld,
                           inertia=inert)
        return bool(res.converged), (res, ld, dts, h)

    def accept(t_prev, t_try, payload, cut, reached):
        res, ld, dts, h = payload
        x = st["x"]
        if mass is not None:
            st["v"] = (res.x - x) / dts
        st["last_dx"] = (res.x - x, h)
        st["x"] = res.x
        traj.xs.append(res.x)
        traj.loads.append(ld)
        traj.dts.append(dts)
        traj.results.append(res)
        k, s = segment(t_try)
        info = dict(step=k, state=len(traj.xs) - 1, fraction=1.0 if reached else s,
                    depth=cut, iterations=res.iterations, residual=res.residual_norm,
                    energy=res.energy, time_s=res.time_s)
        traj.info.append(info)
        if callback is not None:
            callback(info)
        if reached:
            traj.requested.append(len(traj.xs) - 1)

    code, failed = step_loads([float(k + 1) for k in range(len(loads))], attempt, accept,
                              max_cutbacks=opts.max_cutbacks, regrow=2.0)
    traj.result = code
    if code == RESULTS.load_step_failed:
        traj.status = f"failed: {failed[0].message}"
        traj.message = (f"load step {len(traj.requested)} failed after {opts.max_cutbacks} "
                        f"cut-backs: {failed[0].message}")
    elif code == RESULTS.interrupted:
        traj.status = "interrupted"
        traj.message = f"interrupted after {len(traj.xs) - 1} accepted states"
    traj.time_s = time.perf_counter() - t_start
    return traj
