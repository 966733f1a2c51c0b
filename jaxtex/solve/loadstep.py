"""The one load stepper: reach a sequence of load targets by accepted steps, with cut-back.

The scene supplies what a step is (``attempt``: build the step's load from the previous
state -- BDF1 inertia, data lagged from the previous state such as friction normals --,
predict a start, minimise) and what to keep of it (``accept``); this loop only decides
which load to try next:

* a step from the last accepted load ``t_prev`` to ``t_try = t_prev + delta`` starts with
  ``delta`` the whole remaining increment to the next target;
* a failed attempt halves ``delta`` (a cut-back); the run fails when more than
  ``max_cutbacks`` halvings are in effect (each regrow undoes one);
* after an accepted sub-step ``delta`` grows by ``regrow`` (default: back to the whole
  remaining increment), never past the target.

It never raises for a diverging solve: it returns a :data:`~jaxtex.solve.results.RESULTS`
code (and catches Ctrl-C as ``interrupted``), so everything accepted so far is kept.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import Any

from jaxtex.solve.results import RESULTS


def step_loads(targets: Sequence[float], attempt: Callable[[float, float, bool], tuple[bool, Any]],
               accept: Callable[[float, float, Any, int, bool], None], *, t0: float = 0.0,
               max_cutbacks: int = 6, regrow: float = math.inf,
               reach_tol: float = 1e-12) -> tuple[RESULTS, Any]:
    """Step from load ``t0`` through ``targets`` (increasing floats).

    ``attempt(t_prev, t_try, final) -> (ok, payload)`` solves one step (``final``: t_try is
    the last target); ``accept(t_prev, t_try, payload, cutbacks, reached)`` keeps an
    accepted one (``reached``: t_try is a target). Returns (code, payload of the last
    failed attempt or None).
    """
    t_prev, k, delta, depth = float(t0), 0, None, 0
    try:
        while k < len(targets):
            t_goal = float(targets[k])
            remaining = t_goal - t_prev
            delta = remaining if delta is None else min(delta, remaining)
            cut = 0
            while True:
                t_try = t_prev + delta
                ok, payload = attempt(t_prev, t_try, abs(t_try - float(targets[-1])) < reach_tol)
                if ok:
                    break
                cut += 1
                depth += 1
                if depth > max_cutbacks:
                    return RESULTS.load_step_failed, payload
                delta *= 0.5
            reached = abs(t_try - t_goal) < reach_tol
            accept(t_prev, t_try, payload, cut, reached)
            t_prev = t_try
            if reached:
                k += 1
                delta, depth = None, 0
            elif math.isinf(regrow):
                delta, depth = None, 0
            elif depth > 0:
                delta, depth = delta * regrow, depth - 1
    except KeyboardInterrupt:
        return RESULTS.interrupted, None
    return RESULTS.successful, None
