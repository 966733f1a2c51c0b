"""Projected Newton minimisation of element-structured energies (host loop, jitted kernels).

Each iteration: energy and gradient (one jit), element Hessians summed into a fixed sparse
pattern (one jit per term; exact, or with per-element PSD projection when the exact one is
not positive definite), a diagonal shift ``mu * mean(diag)`` (Levenberg-style, grown on
failure), a sparse Cholesky of the free-DOF block (:mod:`jaxtex.solve.linsolve`: CHOLMOD or
SuperLU, symbolic analysis once per pattern; a failed factorisation means "not positive
definite"), and an Armijo backtracking line search on the energy.
The energy decreases monotonically. Optional inertia (BDF1) adds
``sum c_i/2 |x_i - xhat_i|^2`` with ``c = m / dt^2``.
"""

from __future__ import annotations

import dataclasses
import time
import warnings
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from jaxtex.errors import JaxtexError
from jaxtex.kernel_cache import kernel
from jaxtex.solve.host_terms import (
    host_energy,
    host_gradient,
    host_step_bound,
    host_sweep,
    union_for,
)
from jaxtex.solve.problem import Problem, callable_problem
from jaxtex.solve.sparse import assemble_pair_blocks, pattern_for


class NewtonOptions(eqx.Module):
    """Settings of :func:`minimize` (host-side, static).

    Converged when ``max|g_free| <= atol + rtol * max|g_free(x0)|`` or when the last
    full Newton step moved no DOF more than ``xtol`` (m).

    ``hessian``: 'auto' (default) uses the exact Hessian when it is positive definite
    (checked from the factorisation's pivots) and otherwise the Hessian assembled from
    per-element PSD-projected Hessians (eigenvalues replaced by their absolute values,
    Chen et al., "Stabler Neo-Hookean simulation", 2024) plus a diagonal shift
    ``mu * mean(diag)`` grown by 100x until the line search succeeds; 'projected' always
    projects; 'exact' never projects (shift until positive definite). ``project=False``
    means 'exact'. In 'auto', after the exact Hessian was found indefinite it is skipped
    for 2, 4, ... up to ``max_exact_skip`` iterations (a buckling transient), and tried
    again after that. 'shifted' is 'auto' with one more try before projecting: the exact
    Hessian plus ``mu * mean(diag)``, mu from the last shift that worked (a decade lower
    after three iterations in which it worked at once; at least ``min_exact_shift``) up
    by 10x to ``max_exact_shift`` (Newton with a multiple of the identity added, Nocedal
    & Wright sec. 3.4); measured on drapes in the README. Why: the element-wise
    projection drops the compressive geometric stiffness that balances bending in a
    fold, so its steps along fold modes are far too short (Longva et al., "Pitfalls of
    projection", arXiv:2311.14526, measure the slower convergence of projected Newton);
    a small global shift keeps that stiffness. A shifted factorisation never counts as
    "positive definite" for ``check_stability``.

    ``max_step`` (m) caps the largest DOF change of a Newton direction (a trust region
    against floppy fold modes); with ``extrapolate`` a full step that lowered the energy
    is doubled while the energy keeps falling (up to ``max_step``): the projected Hessian
    over-estimates the curvature along buckling modes.

    ``check_stability``: on convergence, say whether the exact Hessian at the solution is
    positive definite (a stable equilibrium, ``StepResult.stable``; one more factorisation
    unless the last Newton step already factored the exact Hessian). ``escape_saddles``
    (implies the check): up to that many times, a solution that is a saddle is left along
    its most negative curvature direction (LOBPCG on the exact Hessian, preconditioned by
    the factored PSD one), by the amplitude of lowest energy among 2^-k ``max_step``,
    k = -1..24, and minimised again (same force tolerance). A failed escape returns
    the saddle with ``stable=False``.

    ``reuse_factor`` (default 0: off): up to that many consecutive iterations after a
    fresh factorisation take their direction from that factorisation (the chord /
    "frozen Hessian" Newton method, Kelley 2003 sec. 5.4): no Hessian assembly, no
    factorisation. It is still a descent direction (the factor is positive definite), so
    the energy still decreases; a reused direction whose line search fails or halves
    below ``reuse_min_alpha`` is discarded and the iteration factors afresh, and a reused
    step that left the residual above ``reuse_max_ratio`` times its value before ends
    the reuse. Why try it: in the creeping fold solves the steps are short whatever the
    Hessian, so a fresh assembly and factorisation might buy little there. Measured on
    the 10 mm drape of A it does not pay (more iterations than factorisations saved;
    README, speed), so it stays off.
    """

    rtol: float = 1e-9
    atol: float = 1e-12
    xtol: float = 1e-12
    max_iter: int = 60
    max_line_search: int = 30
    armijo: float = 1e-4
    regularization: float = 1e-10
    max_regularization: float = 1e2
    project: bool = True
    hessian: str = "auto"
    max_cutbacks: int = 8
    max_step: float = float("inf")
    max_exact_skip: int = 8
    min_exact_shift: float = 1e-9
    max_exact_shift: float = 1e-3
    reuse_factor: int = 0
    reuse_min_alpha: float = 1.0
    reuse_max_ratio: float = 0.5
    extrapolate: bool = False
    check_stability: bool = False
    escape_saddles: int = 0
    verbose: bool = False


@dataclass
class StepResult:
    """Outcome of :func:`minimize` (host data)."""

    x: np.ndarray
    converged: bool
    iterations: int
    residual_norm: float
    energy: float
    message: str
    energies: list = field(default_factory=list)
    residuals: list = field(default_factory=list)
    time_s: float = 0.0
    projected_iterations: int = 0
    factorizations: int = 0
    failed_line_searches: int = 0
    stable: bool | None = None  # exact Hessian PD at x (with check_stability), else None
    saddle_escapes: int = 0
    reused_iterations: int = 0  # directions from an earlier factorisation (reuse_factor)


def _inertia_energy(x, c, xhat):
    if c is None:
        return 0.0
    d = x - xhat
    return 0.5 * jnp.sum(c * d * d)


@kernel
def _energy(problem, x, params, load, c, xhat):
    return problem.energy(x, params, load) + _inertia_energy(x, c, xhat)


@kernel
def _energy_grad(problem, x, params, load, c, xhat):
    return jax.value_and_grad(lambda y: problem.energy(y, params, load)
                              + _inertia_energy(y, c, xhat))(x)


def energy_and_grad(problem: Problem, x, params, load=None):
    """(E (J), dE/dx (n, 3)) of a problem at x, jit-compiled (the kernel minimize uses)."""
    return _energy_grad(problem, jnp.asarray(x), params, load, None, None)


def warm_up(problem: Problem, x, params, load=None, *, hessian: str = "auto") -> None:
    """Compile every kernel one Newton iteration of :func:`minimize` can call on this
    problem (energy, gradient, the element Hessians it may assemble), so that a caller
    can report compile time apart from solve time."""
    xj = jnp.asarray(x)
    _energy(problem, xj, params, load, None, None).block_until_ready()
    _energy_grad(problem, xj, params, load, None, None)[1].block_until_ready()
    pat = pattern_for(problem)
    for project in ((True,) if hessian == "projected" else (True, False)):
        assemble_pair_blocks(problem, pat, xj, params, load, project)


def hessian_matrix(problem: Problem, x, params, load=None, *, fixed_mask=None, c=None,
                   project: bool = False):
    """Free-DOF Hessian (scipy CSC) at x; exact unless ``project``. Returns (K, reduced)."""
    pat = pattern_for(problem)
    red = pat.reduced(fixed_mask)
    return _free_hessian(problem, pat, red, x, params, load, project, c), red


def _free_hessian(problem, pat, red, x, params, load, project: bool, c=None, cache=None):
    """Free-DOF Hessian (scipy CSC) on the reduced pattern ``red``, plus the inertia
    diagonal ``c`` (n,) or (n, 3) when given; ``cache`` as in assemble_pair_blocks."""
    K = red.matrix(assemble_pair_blocks(problem, pat, jnp.asarray(x), params, load, project,
                                        cache))
    if c is not None:
        K.data[red.diag_pos] += np.broadcast_to(
            np.asarray(c, float).reshape(len(x), -1), np.shape(x)).reshape(-1)[red.free_dofs]
    return K


def minimize(energy_fn: Problem | Callable, x0, params, *, fixed_mask=None,
             options: NewtonOptions | None = None, load=None, inertia=None,
             callback: Callable[[dict], Any] | None = None,
             admissible: Callable[[np.ndarray, np.ndarray], bool] | None = None,
             host_terms=None) -> StepResult:
    """Minimise ``E(x, params, load)`` (+ inertia) over the free DOFs, starting at x0 (n,3).

    ``energy_fn``: a :class:`Problem` (sparse element assembly) or a plain callable
    ``f(x, params)`` (dense Hessian; small problems only). ``fixed_mask`` (n,3) bool: DOFs
    held at their x0 values (defaults to ``problem.fixed_mask``). ``inertia``: None or
    ``(c (n,) or (n,3), xhat (n,3))`` adding ``sum c/2 |x - xhat|^2``.
    ``admissible(x, x_trial) -> bool``: the line search rejects (halves) trial points for
    which it is False (e.g. a node passing through the sheet, which an energy band
    cannot stop within one step). ``callback(info: dict)`` after every iteration; when it
    returns True the solve stops there (not converged, message "stopped by the callback").
    ``host_terms``: host-side terms (:mod:`jaxtex.solve.host_terms`: ``energy``,
    ``gradient``, ``hessian(x, project)``, ``step_bound``) added to the energy, the
    gradient and the free-DOF Hessian (factored on the union pattern of the element and
    host Hessians); every line search starts at ``min(1, 0.8 * step_bound)`` (IPC's
    safety factor on the CCD bound) and a doubled step must be wholly admissible, so no
    trial state leaves the admissible set (a self-contact barrier: no trial crosses).
    """
    opts = options or NewtonOptions()
    t0 = time.perf_counter()
    x = np.array(x0, dtype=np.float64)
    if x.ndim != 2 or x.shape[1] != 3:
        raise JaxtexError(f"x0 must have shape (n, 3), got {x.shape}")
    problem = energy_fn if isinstance(energy_fn, Problem) else callable_problem(
        energy_fn, x.shape[0])
    if problem.n_nodes != x.shape[0]:
        raise JaxtexError(f"x0 has {x.shape[0]} nodes, the problem {problem.n_nodes}")
    if fixed_mask is None:
        fixed_mask = problem.fixed_mask
    fm = np.zeros(x.shape, bool) if fixed_mask is None else np.asarray(fixed_mask, bool)
    if fm.shape != x.shape:
        raise JaxtexError(f"fixed_mask must have shape {x.shape}, got {fm.shape}")
    c = xhat = None
    if inertia is not None:
        c = np.broadcast_to(np.asarray(inertia[0], float).reshape(x.shape[0], -1), x.shape)
        c = jnp.asarray(np.ascontiguousarray(c))
        xhat = jnp.asarray(inertia[1])
    host = tuple(host_terms or ())
    for h in host:
        if not all(callable(getattr(h, m, None))
                   for m in ("energy", "gradient", "hessian", "step_bound")):
            raise JaxtexError(f"host term {h!r} must have energy, gradient, hessian and "
                              "step_bound methods")
    pat = pattern_for(problem)
    red = pat.reduced(fm)
    free = red.free_dofs
    if free.size == 0:
        E = float(_energy(problem, jnp.asarray(x), params, load, c, xhat))
        E += host_energy(host, x) if host else 0.0
        return StepResult(x, True, 0, 0.0, E, "no free DOFs", [E], [0.0])

    # the kernels with everything but x bound once per solve (no per-call flattening)
    xb = jnp.asarray(x)
    energy_k = _energy.bind((1,), problem, xb, params, load, c, xhat)
    energy_grad_k = _energy_grad.bind((1,), problem, xb, params, load, c, xhat)

    def eg(y):
        E, g = energy_grad_k(y)
        if host:
            return (float(E) + host_energy(host, y),
                    (np.asarray(g) + host_gradient(host, y)).reshape(-1)[free])
        return float(E), np.asarray(g).reshape(-1)[free]

    E, g = eg(x)
    g0 = float(np.max(np.abs(g)))
    gtol = opts.atol + opts.rtol * g0
    energies, residuals = [E], [g0]
    mu = opts.regularization
    msg = "max_iter reached"
    converged = False
    it = 0
    if not np.isfinite(E) or not np.all(np.isfinite(g)):
        return StepResult(x, False, 0, float("nan"), E, "non-finite energy at x0",
                          energies, residuals, time.perf_counter() - t0)
    if g0 <= opts.atol:
        converged, msg = True, "converged (initial)"
    mode = opts.hessian if opts.project else "exact"
    if mode not in ("auto", "exact", "projected", "shifted"):
        raise JaxtexError("NewtonOptions.hessian must be auto/exact/projected/shifted, "
                          f"got {mode!r}")
    solver = red.solver()
    union = union_for(red) if host else None
    hess_cache: dict = {}
    n_projected = 0
    stats = {"factor": 0, "ls_fail": 0, "reused": 0}
    skip_exact, skip_next = 0, 2
    mu_exact, streak = 0.0, 0
    hybrid = mode in ("auto", "shifted")  # exact first, projected as the fallback
    last_kind = None
    if (opts.reuse_factor < 0 or not 0.0 < opts.reuse_min_alpha <= 1.0
            or not opts.reuse_max_ratio > 0.0):
        raise JaxtexError("NewtonOptions.reuse_factor must be >= 0, reuse_min_alpha in "
                          f"(0, 1] and reuse_max_ratio > 0, got {opts.reuse_factor}, "
                          f"{opts.reuse_min_alpha} and {opts.reuse_max_ratio}")
    held = None  # the solver holding the last fresh positive-definite factorisation
    reuse_left = 0

    def energy(y):
        if host:
            return float(energy_k(y)) + host_energy(host, y)
        return float(energy_k(y))

    def free_hessian(kind):
        """(K, diagonal positions, solver) of the free-DOF Hessian of ``kind``."""
        K = _free_hessian(problem, pat, red, x, params, load, kind == "projected", c,
                          hess_cache)
        if not host:
            return K, red.diag_pos, solver
        K = union.add(K, [h.hessian(x, kind == "projected") for h in host])
        return K, union.diag_pos, union.solver()

    def finish(dx):
        big = float(np.max(np.abs(dx)))
        if big > opts.max_step:
            dx = dx * (opts.max_step / big)
        slope = float(g @ dx)
        return (dx, slope) if np.all(np.isfinite(dx)) and slope < 0 else None

    def direction(kind, mu_start):
        """(dx, slope, mu) of a descent direction from the ``kind`` Hessian, or None."""
        K, diag_pos, slv = free_hessian(kind)
        dscale = float(np.mean(np.abs(K.data[diag_pos]))) or 1.0
        mu_k = mu_start
        while mu_k <= opts.max_regularization:
            data = K.data.copy()
            data[diag_pos] += mu_k * dscale
            stats["factor"] += 1
            if slv.factor(data):
                d = finish(-slv.solve(g))
                if d is not None:
                    return d[0], d[1], mu_k, slv
            if mode == "auto" and kind == "exact":
                return None  # indefinite: use the projected Hessian instead of shifting
            if mode == "shifted" and kind == "exact":
                if mu_k >= opts.max_exact_shift:
                    return None
                mu_k = min(max(mu_k * 10.0, opts.min_exact_shift), opts.max_exact_shift)
                continue
            mu_k = max(mu_k * 100.0, 1e-8)
        return None

    def line_search(dx, slope, alpha_min=0.0):
        """(alpha, x_new, E_new) by Armijo backtracking, then doubling; or None (also when
        alpha would fall below ``alpha_min``)."""
        alpha = 1.0
        if host:
            xf = x.copy()
            xf.reshape(-1)[free] += dx
            # the trials of this search lie on x -> x + far dx, up to two doublings (a
            # longer sweep finds more candidates than the rare third doubling saves)
            far = min(4.0, opts.max_step / float(np.max(np.abs(dx)))) \
                if opts.extrapolate else 1.0
            xfar = x.copy()
            xfar.reshape(-1)[free] += far * dx
            host_sweep(host, x, xfar)
            bound = host_step_bound(host, x, xf)
            alpha = 1.0 if bound >= 1.0 else 0.8 * bound
            if not alpha > 0:
                return None
        alpha_max = alpha
        for _ in range(opts.max_line_search):
            if alpha < alpha_min:
                return None
            xt = x.copy()
            xt.reshape(-1)[free] += alpha * dx
            if admissible is not None and not admissible(x, xt):
                alpha *= 0.5
                continue
            Et = energy(xt)
            if np.isfinite(Et) and (Et <= E + opts.armijo * alpha * slope
                                    # at round-off level the energy cannot resolve the
                                    # decrease: the gradient judges the step afterwards
                                    or (alpha == alpha_max
                                        and abs(Et - E) <= 1e-13 * abs(E))):
                break
            alpha *= 0.5
        else:
            return None
        if alpha == 1.0 and opts.extrapolate:
            big = float(np.max(np.abs(dx)))
            while 2.0 * alpha * big <= opts.max_step:
                xe = x.copy()
                xe.reshape(-1)[free] += 2.0 * alpha * dx
                if host and host_step_bound(host, x, xe) < 1.0:
                    break  # the doubled step would reach the host terms' bound
                Ee = energy(xe) if admissible is None or admissible(x, xe) else np.inf
                if not (np.isfinite(Ee) and Ee < Et):
                    break
                xt, Et, alpha = xe, Ee, 2.0 * alpha
        return alpha, xt, Et

    for it in range(1, 0 if converged else opts.max_iter + 1):
        step = None
        if reuse_left > 0 and held is not None:
            reuse_left -= 1
            d = finish(-held.solve(g))
            if d is not None:
                dx, slope = d
                step = line_search(dx, slope, opts.reuse_min_alpha)
            if step is None:
                reuse_left = 0
        if step is not None:
            kind, kinds = "reused", []
            stats["reused"] += 1
        else:
            kinds = ["exact", "projected"] if hybrid else [mode]
            if hybrid and skip_exact > 0:
                kinds = ["projected"]
                skip_exact -= 1
        for kind in kinds:
            mu_start = (opts.regularization if (mode == "auto" and kind == "exact")
                        else mu_exact if kind == "exact" and mode == "shifted" else mu)
            while step is None and mu_start <= opts.max_regularization:
                d = direction(kind, mu_start)
                if d is None:
                    break
                dx, slope, mu_k, slv_k = d
                step = line_search(dx, slope)
                if step is None:
                    stats["ls_fail"] += 1
                    if hybrid and kind == "exact":
                        break
                    mu_start = max(mu_k * 100.0, 1e-8)
            if step is not None:
                held, reuse_left = slv_k, opts.reuse_factor
                if kind == "projected":
                    n_projected += 1
                    mu = mu_k
                    if hybrid and len(kinds) == 2:
                        skip_exact, skip_next = skip_next, min(2 * skip_next,
                                                                opts.max_exact_skip)
                elif hybrid:
                    skip_next = 2
                    if mode == "shifted":
                        # start the next iteration at the shift that worked, a decade
                        # lower after 3 first-try successes (each failed try costs a
                        # factorisation)
                        streak = streak + 1 if mu_k == mu_start else 0
                        mu_exact = mu_k
                        if streak >= 3:
                            mu_exact, streak = (0.0 if mu_k < opts.min_exact_shift
                                                else mu_k / 10.0), 0
                break
        if step is None:
            if residuals[-1] <= 1e-8 * g0:
                converged, msg = True, "converged (round-off limit of the energy)"
            else:
                msg = "line search failed at maximum regularisation"
            break
        alpha, x, E_new = step
        # "exact" only where the factored matrix was the (unshifted) exact Hessian at the
        # step's start
        last_kind = kind if kind != "exact" or mu_k <= opts.regularization else "shifted"
        moved = alpha * float(np.max(np.abs(dx)))
        E_old = E
        E, g = eg(x)
        gn = float(np.max(np.abs(g)))
        if kind == "reused" and gn > opts.reuse_max_ratio * residuals[-1]:
            reuse_left = 0  # the chord step did not contract: factor afresh next
        energies.append(E)
        residuals.append(gn)
        if alpha >= 1.0:
            mu = max(mu / 10.0, opts.regularization)
        if opts.verbose:
            print(f"  newton {it}: E={E:.12e} |g|={gn:.3e} alpha={alpha:g} mu={mu:.1e}")
        if callback is not None and callback(dict(iteration=it, energy=E, residual=gn,
                                                  alpha=alpha, mu=mu, kind=last_kind, shift=mu_k,
                                                  x=x, grad=g)):
            msg = "stopped by the callback"
            break
        if not np.isfinite(gn):
            msg = "non-finite gradient"
            break
        if gn <= gtol:
            converged, msg = True, "converged (gradient)"
            break
        if abs(E - E_old) <= 1e-14 * abs(E_old) and gn <= 1e-7 * g0:
            converged, msg = True, "converged (round-off limit of the energy)"
            break
        if moved <= opts.xtol and alpha == 1.0:
            converged, msg = True, "converged (step)"
            break
    stable = K = None
    if (opts.check_stability or opts.escape_saddles > 0) and converged:
        if hybrid and last_kind == "exact":
            stable = True  # factored positive definite one step before x
        else:
            K, _, slv = free_hessian("exact")
            stats["factor"] += 1
            stable = bool(slv.factor(K.data))
    res = StepResult(x=x, converged=converged, iterations=it, residual_norm=residuals[-1],
                     energy=E, message=msg, energies=energies, residuals=residuals,
                     time_s=time.perf_counter() - t0, projected_iterations=n_projected,
                     factorizations=stats["factor"], failed_line_searches=stats["ls_fail"],
                     stable=stable, reused_iterations=stats["reused"])
    if stable is False and opts.escape_saddles > 0:
        d = _negative_curvature(problem, pat, red, K, x, params, load, c, hess_cache)
        if d is not None:
            res = _escape(problem, res, d, params, load, inertia, fm, opts, gtol,
                          energy, admissible, host)
    return res


def _negative_curvature(problem, pat, red, K, x, params, load, c, cache):
    """Unit (max-norm) direction (n, 3) of the most negative curvature of the free-DOF
    Hessian K at x (LOBPCG, preconditioned by the factored PSD Hessian), or None."""
    import scipy.sparse.linalg as spla

    if K.shape[0] <= 64:
        w, V = np.linalg.eigh(K.toarray())
    else:
        P = _free_hessian(problem, pat, red, x, params, load, True, c, cache)
        P.data[red.diag_pos] += 1e-8 * float(np.mean(np.abs(P.data[red.diag_pos])))
        solver = red.solver()
        M = (spla.LinearOperator(K.shape, matvec=lambda b: solver.solve(np.ravel(b)),
                                 dtype=np.float64) if solver.factor(P.data) else None)
        X0 = np.random.default_rng(0).standard_normal((K.shape[0], 3))
        with warnings.catch_warnings():
            # a direction of negative Rayleigh quotient is all the escape needs
            warnings.simplefilter("ignore", UserWarning)
            w, V = spla.lobpcg(K, X0, M=M, largest=False, tol=1e-4, maxiter=200)
    j = int(np.argmin(w))
    if not w[j] < 0:
        return None
    v = np.zeros(x.size)
    v[red.free_dofs] = V[:, j]
    return (v / np.max(np.abs(v))).reshape(x.shape)


def _escape(problem, res: StepResult, v, params, load, inertia, fm, opts, gtol, energy,
            admissible=None, host=()):
    """Leave the saddle ``res.x`` along ``v`` and minimise again (see NewtonOptions)."""
    scale = opts.max_step if np.isfinite(opts.max_step) else 1e-2 * float(np.ptp(res.x))
    # the negative curvature may hold over a tiny range only (a node on a mould edge,
    # within the contact smoothing width): the lowest energy on a geometric grid of
    # amplitudes from 2 max_step down to 2^-24 of it, both signs
    trials = [(s * f * scale) for f in 2.0 ** -np.arange(-1, 25) for s in (1.0, -1.0)]
    E_try, a = min(((energy(res.x + a * v), a) for a in trials
                    if (admissible is None or admissible(res.x, res.x + a * v))
                    and (not host or host_step_bound(host, res.x, res.x + a * v) >= 1.0)),
                   default=(np.inf, 0.0))
    if not E_try < res.energy:
        return res
    sub = eqx.tree_at(lambda o: (o.rtol, o.atol, o.escape_saddles), opts,
                      (0.0, gtol, opts.escape_saddles - 1))
    r2 = minimize(problem, res.x + a * v, params, fixed_mask=fm, options=sub, load=load,
                  inertia=inertia, admissible=admissible, host_terms=host)
    if not r2.converged:
        res.message += f"; a saddle escape did not converge ({r2.message})"
        return res
    return dataclasses.replace(
        r2, iterations=res.iterations + r2.iterations,
        energies=res.energies + r2.energies, residuals=res.residuals + r2.residuals,
        time_s=res.time_s + r2.time_s,
        projected_iterations=res.projected_iterations + r2.projected_iterations,
        factorizations=res.factorizations + r2.factorizations,
        failed_line_searches=res.failed_line_searches + r2.failed_line_searches,
        saddle_escapes=1 + r2.saddle_escapes,
        reused_iterations=res.reused_iterations + r2.reused_iterations)
