"""Gradient-based design optimisation of a robust wrinkle objective, with a branch check.

**Iteration** (:func:`optimize_design`): at the current design u (dimensionless
coordinates of :mod:`optimize.design`) the ensemble objective J(u) and its gradient g
(:class:`optimize.robust.RobustObjective`: E forward drapes and E adjoints) give a step
du, by ``method``:

* ``"gd"`` (default): normalised gradient descent with a trust radius, du = -r g / |g|
  (optax ``sgd`` on the normalised gradient), r = ``lr`` at the start, times 1.5 after
  an accepted step whose rho (below) is in [0.75, 1.33], halved after a rejected one.
  The step length is set by the trust radius, not by |g|, which spans decades between
  a smooth and a nearly flat design.
* ``"adam"``: optax Adam with learning rate ``lr`` (its first step is lr per
  coordinate, whatever the gradient's size; halved after a rejected step).

The trial point u + du is evaluated (value and gradient).

**Branch-change detection**: the finite difference of the ensemble objective along the
step, dJ = J(u + du) - J(u), against the derivative the gradient predicts, g . du. On
one smooth fold branch their ratio rho = dJ / (g . du) is ~1 for a small step; rho < 0.25
or rho > 4 flags ``branch_change`` (the folds of some member jumped to another pattern,
or the step is far outside the region where the gradient describes J).

**Acceptance and fallback**: a trial with dJ < 0 is accepted (J never rises: the
current design is always the best so far). A rejected trial (J rose, or a member's
drape failed) halves the learning rate and keeps the current design. After
``fallback_after`` consecutive rejections (default 2: the gradient is not a design
signal here) the documented fallback is one derivative-free CMA-ES generation
(:mod:`optimize.cmaes`, population ``fallback_popsize``, default 4, centred on the
current design with sigma = the last step's length / sqrt(k)), forward drapes only; its
best candidate is taken if it lowers J (then its gradient is evaluated) and the
learning rate is restored.

**Time cap** ``max_seconds``: before a trial the run stops when the elapsed time plus
the last iteration's duration plus ``reserve_s`` (the caller's estimate of what it
still has to do afterwards, e.g. the fine-mesh re-simulation) would exceed the cap; the
best design so far is returned (and ``on_iteration`` has been called after every
iteration, so a caller can write it out).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable

import numpy as np

from jaxtex.errors import JaxtexError
from optimize.cmaes import CMAES

RHO_LOW, RHO_HIGH = 0.25, 4.0
METHODS = ("gd", "adam")


def _record(it, ev, u, kind, **extra) -> dict:
    gs = ev.get("gradient_statistics") or {}
    return {"iteration": it, "kind": kind, "J": ev["J"], "se": ev["se"],
            "values": np.asarray(ev["values"]).tolist(), "u": np.asarray(u).tolist(),
            "grad": None if ev.get("grad") is None else np.asarray(ev["grad"]).tolist(),
            "cosine_single": gs.get("cosine_single"), "cosine_loo": gs.get("cosine_loo"),
            "gradient_variance": gs.get("variance"),
            "ensemble_for_cosine": gs.get("ensemble_for_cosine"), **extra}


def optimize_design(objective, u0, *, iterations: int = 6, lr: float = 0.4,
                    max_seconds: float | None = None, reserve_s: float | Callable = 0.0,
                    fallback_after: int = 2, fallback_popsize: int = 4, seed: int = 0,
                    log: Callable[[str], None] | None = None,
                    on_iteration: Callable[[dict], None] | None = None,
                    start: dict | None = None, t0: float | None = None,
                    method: str = "gd") -> dict:
    """Minimise ``objective`` (a :class:`~optimize.robust.RobustObjective` or anything
    with ``value(u)`` and ``value_and_grad(u)`` returning its dicts) from ``u0`` (module
    docstring). ``start``: the evaluation at ``u0`` if already made. Returns ``{"u",
    "best", "baseline", "history", "iterations", "stopped", "seconds"}``: ``best`` and
    ``baseline`` the objective dicts at the final and start designs, ``history`` one
    record per evaluation (``kind``: start / accepted / rejected / failed / cmaes),
    ``iterations`` the number of trials made, ``stopped`` why the loop ended."""
    import optax

    t0 = time.perf_counter() if t0 is None else t0
    say = log or (lambda s: None)
    if int(iterations) != iterations or iterations < 0:
        raise JaxtexError(f"--iterations must be an integer >= 0, got {iterations!r}")
    if not (math.isfinite(lr) and lr > 0):
        raise JaxtexError(f"--lr must be a number > 0, got {lr!r}")
    if method not in METHODS:
        raise JaxtexError(f"--method must be one of {', '.join(METHODS)}, got {method!r}")
    u = np.asarray(u0, float)
    ev = start if start is not None else objective.value_and_grad(u)
    baseline = ev
    history = [_record(0, ev, u, "start", seconds=time.perf_counter() - t0)]
    say(f"optimize: start J = {ev['J'] * 1e3:.4f} mm (se {_mm(ev['se'])})")
    if on_iteration:
        on_iteration({"u": u, "best": ev, "baseline": baseline, "history": history})
    opt = optax.inject_hyperparams(optax.adam if method == "adam" else optax.sgd)(
        learning_rate=lr)
    state = opt.init(u)
    rejections, last_step, stopped = 0, lr, "iterations"
    t_iter = time.perf_counter() - t0
    it = 0
    for it in range(1, int(iterations) + 1):
        reserve = reserve_s() if callable(reserve_s) else reserve_s
        elapsed = time.perf_counter() - t0
        if max_seconds is not None and elapsed + t_iter + reserve > max_seconds:
            stopped = (f"max_seconds: {elapsed:.0f} s elapsed + {t_iter:.0f} s per iteration "
                       f"+ {reserve:.0f} s reserved > {max_seconds:.0f} s")
            it -= 1
            break
        ti = time.perf_counter()
        g = np.asarray(ev["grad"], float)
        gn = float(np.linalg.norm(g))
        if gn == 0:
            stopped = "zero gradient"
            break
        updates, new_state = opt.update(g / gn if method == "gd" else g, state, u)
        du = np.asarray(updates, float)
        predicted = float(np.asarray(ev["grad"]) @ du)
        try:
            trial = objective.value_and_grad(u + du)
        except JaxtexError as exc:
            trial, err = None, str(exc)
        if trial is None:
            rho, kind = None, "failed"
        else:
            dJ = trial["J"] - ev["J"]
            rho = dJ / predicted if predicted != 0 else None
            kind = "accepted" if dJ < 0 else "rejected"
        branch = rho is None or not (RHO_LOW <= rho <= RHO_HIGH)
        rec = _record(it, trial if trial is not None else ev, u + du, kind, rho=rho,
                      predicted_dJ=predicted, branch_change=branch,
                      lr=float(state.hyperparams["learning_rate"]),
                      error=None if trial is not None else err)
        if kind == "accepted":
            u, ev, state, rejections = u + du, trial, new_state, 0
            last_step = float(np.linalg.norm(du))
            if method == "gd" and rho is not None and 0.75 <= rho <= 1.0 / 0.75:
                state.hyperparams["learning_rate"] = 1.5 * state.hyperparams["learning_rate"]
        else:
            rejections += 1
            state.hyperparams["learning_rate"] = 0.5 * state.hyperparams["learning_rate"]
        history.append({**rec, "seconds": time.perf_counter() - t0})
        say(f"optimize: iteration {it}: {kind}, J = {rec['J'] * 1e3:.4f} mm "
            f"(best {ev['J'] * 1e3:.4f}), rho = {_fmt(rho)}"
            + (" [branch change]" if branch else "") + f", |du| = {np.linalg.norm(du):.3f}")
        if rejections >= fallback_after:
            reserve = reserve_s() if callable(reserve_s) else reserve_s
            est = fallback_popsize * t_iter / 2 + t_iter
            if max_seconds is None or time.perf_counter() - t0 + est + reserve <= max_seconds:
                u, ev, moved = _cmaes_step(objective, u, ev, last_step, fallback_popsize,
                                           seed + it, history, it, t0, say)
                if moved:
                    state = opt.init(u)
                    state.hyperparams["learning_rate"] = lr
                rejections = 0
        if on_iteration:
            on_iteration({"u": u, "best": ev, "baseline": baseline, "history": history})
        t_iter = time.perf_counter() - ti
    return {"u": u, "best": ev, "baseline": baseline, "history": history,
            "iterations": it, "stopped": stopped, "seconds": time.perf_counter() - t0}


def _cmaes_step(objective, u, ev, step, popsize, seed, history, it, t0, say):
    """One derivative-free CMA-ES generation around ``u`` (module docstring); returns
    (u, evaluation, moved)."""
    es = CMAES(u, max(step, 1e-3) / math.sqrt(u.size), popsize=popsize, seed=seed)
    X = es.ask()
    vals = []
    for x in X:
        try:
            vals.append(objective.value(x)["J"])
        except JaxtexError:
            vals.append(math.inf)
    k = int(np.argmin(vals))
    say(f"optimize: fallback CMA-ES generation ({popsize} designs): best J = "
        f"{vals[k] * 1e3:.4f} mm against {ev['J'] * 1e3:.4f}")
    moved = vals[k] < ev["J"]
    if moved:
        u, ev = X[k], objective.value_and_grad(X[k])
    history.append(_record(it, ev, u, "cmaes", candidates=[float(v) for v in vals],
                           moved=bool(moved), seconds=time.perf_counter() - t0))
    return u, ev, moved


def _mm(v):
    return "-" if v is None else f"{v * 1e3:.4f} mm"


def _fmt(v):
    return "-" if v is None else f"{v:.3g}"


__all__ = ["METHODS", "RHO_HIGH", "RHO_LOW", "optimize_design", "run_study"]


# ----------------------------------------------------------------------------- the study

FINE_COST_FACTOR = 6.0  # fine (half element) forward drape / coarse one, for the time cap


def _mm_or_none(v):
    return None if v is None else 1e3 * float(v)


def run_study(fabric, process, mold, names, out, *, scene_kw: dict, ensemble: int = 4,
              first_seed: int = 0, cut_sd_deg: float = 1.0, offset_sd_m: float = 2e-3,
              iterations: int = 6, lr: float = 0.4, max_seconds: float | None = None,
              areal_weight: str = "free", cvar: float | None = None, fine: bool = True,
              method: str = "gd", smooth_inertia: float | None = None,
              log: Callable[[str], None] | None = None) -> dict:
    """The ``jaxtex optimize`` study: the robust objective of ``ensemble`` members on the
    mesh of ``scene_kw`` (:class:`~optimize.robust.RobustObjective`), optimised from the
    start design (:func:`optimize.design.start_design`, cut angle from ``process``) by
    :func:`optimize_design`; then (``fine``) the baseline and the optimised design
    re-simulated at half the element size with the same members. Writes into ``out``:
    ``summary.json`` (after every iteration, the best design so far; module docstring of
    the CLI for its keys), ``convergence.png``, ``height_before.png`` /
    ``height_after.png`` (member 0, coarse mesh; ``_fine`` for the fine mesh). Returns
    the summary dict (metric values in mm).

    ``smooth_inertia``: optimise on the drape with this quasi-static inertia factor
    (``drape_scene(qs_inertia=...)``; 1.0 spreads the snap-through of folds over load
    steps, so every member is a smooth function of the design and single-member
    gradients agree: ``benchmarks/bench_gradient_coherence.py``), then evaluate the
    baseline and the optimum on the drape of ``scene_kw`` itself with the same members
    (``*_physical`` entries); the fine re-simulation is of that drape too."""
    from pathlib import Path

    from jaxtex.gradcheck import explicit_yarn_axes
    from optimize.design import describe, from_unit, start_design, to_unit
    from optimize.robust import METRIC, RobustObjective, draw_members, standard_error
    from optimize.sweep import write_json_atomic

    t0 = time.perf_counter()
    say = log or (lambda s: None)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    if max_seconds is not None and not (math.isfinite(max_seconds) and max_seconds > 0):
        raise JaxtexError(f"--max-seconds must be a number > 0, got {max_seconds!r}")
    fabric = explicit_yarn_axes(fabric)
    d0 = start_design(names, fabric, process,
                      {"cut_angle": float(process.cut_angle_deg)} if "cut_angle" in names
                      else None)
    u0 = np.asarray(to_unit(names, d0))
    members = draw_members(ensemble, first_seed=first_seed, cut_sd_deg=cut_sd_deg,
                           offset_sd_m=offset_sd_m)
    say(f"optimize: {len(members)} members, variables {', '.join(names)}; start "
        + ", ".join(f"{k} = {v:g}" for k, v in d0.items()))
    if smooth_inertia is not None and not (math.isfinite(smooth_inertia)
                                           and smooth_inertia > 0):
        raise JaxtexError(f"--smooth-inertia must be a factor > 0, got {smooth_inertia!r}")
    opt_kw = scene_kw if smooth_inertia is None else {**scene_kw,
                                                      "qs_inertia": smooth_inertia}
    obj = RobustObjective(fabric, process, mold, names, members, opt_kw, u0,
                          areal_weight=areal_weight, cvar=cvar)

    def forward_seconds():
        """Measured seconds of one coarse forward drape (a gradient ~ 2 forwards)."""
        if obj.n_adjoint:
            return obj.seconds_gradient / obj.n_adjoint / 2.0
        return obj.seconds_forward / max(obj.n_forward, 1)

    def reserve():
        return 2 * len(members) * forward_seconds() * FINE_COST_FACTOR if fine else 0.0

    settings = {"element_m": scene_kw.get("element_m"), "side_m": scene_kw.get("side_m"),
                "stroke_m": float(process.stroke_m), "physics": scene_kw.get("physics"),
                "n_steps": scene_kw.get("n_steps", 5), "nodes": obj.n_nodes, "lr": lr,
                "method": method, "smooth_inertia": smooth_inertia,
                "qs_inertia": scene_kw.get("qs_inertia", 1e-2),
                "iterations_max": iterations, "max_seconds": max_seconds,
                "areal_weight": areal_weight, "vars": list(names),
                "branch_check": {"rho_low": RHO_LOW, "rho_high": RHO_HIGH}}
    base = {"metric": {**METRIC}, "settings": settings,
            "ensemble": {"size": len(members), "cut_sd_deg": cut_sd_deg,
                         "offset_sd_mm": 1e3 * offset_sd_m, "cvar": cvar,
                         "objective": "mean" if cvar is None else f"CVaR_{cvar:g}",
                         "members": [{"seed": m.seed, "dcut_deg": m.dcut_deg,
                                      "offset_mm": [1e3 * v for v in m.offset_m]}
                                     for m in members]},
            "design_before": describe(names, d0, fabric, areal_weight)}
    summary: dict = {}

    def write(res, **extra):
        best, bl = res["best"], res["baseline"]
        d1 = {k: float(v) for k, v in from_unit(names, res["u"]).items()}
        paired = standard_error(np.asarray(bl["values"]) - np.asarray(best["values"]))
        summary.clear()
        summary.update(base, **{
            "baseline": 1e3 * bl["J"], "optimized": 1e3 * best["J"],
            "spread": _mm_or_none(bl["se"]), "spread_optimized": _mm_or_none(best["se"]),
            "spread_paired": _mm_or_none(paired),
            "improvement": 1.0 - best["J"] / bl["J"] if bl["J"] > 0 else None,
            "significant": bool(bl["se"] is not None
                                and bl["J"] - best["J"] > 2 * bl["se"]),
            "design_after": describe(names, d1, fabric, areal_weight),
            "u_before": u0.tolist(), "u_after": np.asarray(res["u"]).tolist(),
            "members_baseline": (1e3 * np.asarray(bl["values"])).tolist(),
            "members_optimized": (1e3 * np.asarray(best["values"])).tolist(),
            "gradient_statistics_baseline": bl.get("gradient_statistics"),
            "iterations": sum(h["kind"] in ("accepted", "rejected", "failed")
                              for h in res["history"]),
            "fallbacks": sum(h["kind"] == "cmaes" for h in res["history"]),
            "history": [{**h, "J_mm": 1e3 * h["J"]} for h in res["history"]],
            "forward_drapes": obj.n_forward, "adjoints": obj.n_adjoint,
            "seconds_forward_drape": forward_seconds(),
            "seconds": time.perf_counter() - t0, "baseline_fine": None,
            "optimized_fine": None, "fine": "not run", **extra})
        write_json_atomic(out / "summary.json", summary)

    res = optimize_design(obj, u0, iterations=iterations, lr=lr, max_seconds=max_seconds,
                          reserve_s=reserve, log=say, t0=t0, method=method,
                          on_iteration=lambda r: write({**r, "history": r["history"]}))
    write(res, stopped=res["stopped"])
    _plot_convergence(out / "convergence.png", summary)
    _heights(out, "", obj.tris, res["baseline"]["states"][0], res["best"]["states"][0])
    phys_info: dict = {}
    if smooth_inertia is not None:
        say("optimize: baseline and optimum on the drape's own inertia "
            f"{scene_kw.get('qs_inertia', 1e-2):g}")
        phys_info = _reevaluate("physical", fabric, process, mold, names, members,
                                scene_kw, u0, res["u"], areal_weight, cvar)[0]
        write(res, stopped=res["stopped"], **phys_info)
    fine_info: dict = {"fine": "skipped (--no-fine)"}
    if fine:
        est = reserve()
        if max_seconds is not None and time.perf_counter() - t0 + est > max_seconds:
            fine_info = {"fine": f"skipped: the estimated {est:.0f} s would pass "
                                 f"--max-seconds {max_seconds:g}"}
        else:
            kw = {**scene_kw, "element_m": 0.5 * scene_kw["element_m"]}
            say(f"optimize: re-simulating baseline and optimum at {kw['element_m'] * 1e3:g} "
                "mm elements")
            fine_info, fobj, b, o = _reevaluate("fine", fabric, process, mold, names,
                                                members, kw, u0, res["u"], areal_weight,
                                                cvar)
            fine_info.update(fine="completed", fine_nodes=fobj.n_nodes,
                             element_fine_m=kw["element_m"])
            _heights(out, "_fine", fobj.tris, b["states"][0], o["states"][0])
    write(res, stopped=res["stopped"], **phys_info, **fine_info)
    return summary


def _reevaluate(tag, fabric, process, mold, names, members, scene_kw, u0, u1,
                areal_weight, cvar):
    """Baseline ``u0`` and optimum ``u1`` on another drape (``scene_kw``) with the same
    members: (summary entries suffixed ``_tag``, the objective, both evaluations)."""
    from optimize.robust import RobustObjective, standard_error

    obj = RobustObjective(fabric, process, mold, names, members, scene_kw, u0,
                          areal_weight=areal_weight, cvar=cvar)
    t = time.perf_counter()
    b, o = obj.value(u0), obj.value(u1)
    paired = standard_error(b["values"] - o["values"])
    info = {f"baseline_{tag}": 1e3 * b["J"], f"optimized_{tag}": 1e3 * o["J"],
            f"spread_{tag}": _mm_or_none(b["se"]),
            f"spread_{tag}_optimized": _mm_or_none(o["se"]),
            f"spread_{tag}_paired": _mm_or_none(paired),
            f"improvement_{tag}": 1.0 - o["J"] / b["J"] if b["J"] > 0 else None,
            f"significant_{tag}": bool(b["se"] is not None
                                       and b["J"] - o["J"] > 2 * b["se"]),
            f"members_baseline_{tag}": (1e3 * b["values"]).tolist(),
            f"members_optimized_{tag}": (1e3 * o["values"]).tolist(),
            f"seconds_{tag}": time.perf_counter() - t}
    return info, obj, b, o


def _heights(out, suffix, tris, before, after):
    from jaxtex.plot.drape import height_map_png

    for name, x in (("before", before), ("after", after)):
        if x is not None:
            height_map_png(out / f"height_{name}{suffix}.png", x, tris,
                           title=f"member 0, {name} optimisation{suffix.replace('_', ', ')}")


def _plot_convergence(path, summary):
    """Ensemble objective (mm) per evaluation with +-2 se, members as dots."""
    from jaxtex.plot.style import new_figure, save

    fig = new_figure(6.0, 4.0)
    ax = fig.add_subplot()
    h = summary["history"]
    it = np.arange(len(h))
    J = np.array([r["J_mm"] for r in h])
    se = np.array([1e3 * (r["se"] or 0.0) for r in h])
    ax.fill_between(it, J - 2 * se, J + 2 * se, color="0.85", label="+- 2 standard errors")
    for i, r in enumerate(h):
        ax.plot([i] * len(r["values"]), 1e3 * np.asarray(r["values"]), ".", color="0.5",
                ms=3)
        mark = {"accepted": "o", "start": "s", "cmaes": "^"}.get(r["kind"], "x")
        ax.plot(i, r["J_mm"], mark, color="#0072B2")
    best = np.minimum.accumulate(J)
    ax.plot(it, best, "-", color="#D55E00", label="best so far")
    ax.set_xlabel("evaluation (s: start, o: accepted, x: rejected, ^: CMA-ES)")
    ax.set_ylabel(f"{summary['metric']['name']} ({summary['metric']['unit']})")
    ax.legend()
    save(fig, path)
