"""Benchmark: gradient-based design optimisation against CMA-ES on the same problem.

One run, one robust objective (:class:`optimize.robust.RobustObjective`: sample A,
punch and die, the ensemble mean of the fold measure over E members, design variables
spacing, radius, friction, cut angle from the start design of ``jaxtex optimize``):

1. **cost**: after a warm-up (compilation), the seconds of one ensemble value (E forward
   drapes) and of one ensemble value-and-gradient (E forward drapes + E adjoints) at the
   start design; the gradient's cost relative to a forward drape is their ratio minus 1.
2. **gradient optimiser** (:func:`optimize.optimizer.optimize_design`, the command's
   defaults): ``--iterations`` trials; time per iteration with its ensemble size; its
   final J is the target.
3. **CMA-ES** (:mod:`optimize.cmaes`, popsize 8 = 4 + 3 ln 4, sigma0 0.4 in the same
   dimensionless coordinates, the same start): forward drapes only, with a budget of
   as many forward-drape equivalents as the gradient run used (an adjoint counted at its
   measured cost); the drapes it needs to reach the gradient run's final J (None: not
   reached within the budget).

Prints a table and writes benchmarks/results/optimize.json. The problem is smaller
than the command's default (``--side``, ``--ensemble``; stated in the JSON) so that
both optimisers fit in one run on this 2-core CPU; the machine's load is recorded.

    python benchmarks/bench_optimize.py [--side 200mm] [--stroke 40mm] [--ensemble 2]
                                        [--iterations 4] [--physics seed]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def main() -> None:
    sys.path.insert(0, ROOT)
    import numpy as np

    from jaxtex.cli._common import jsonable, print_table
    from jaxtex.fabric import preset
    from jaxtex.gradcheck import explicit_yarn_axes
    from jaxtex.mold import punch_die
    from jaxtex.scenes import Process
    from jaxtex.scenes.physics import physics_preset
    from jaxtex.units import parse_length
    from optimize.cmaes import minimize as cma_minimize
    from optimize.design import VARIABLES, start_design, to_unit
    from optimize.optimizer import optimize_design
    from optimize.robust import RobustObjective, draw_members

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--side", default="200mm")
    ap.add_argument("--stroke", default="40mm")
    ap.add_argument("--element", default="10mm")
    ap.add_argument("--ensemble", type=int, default=2)
    ap.add_argument("--iterations", type=int, default=4)
    ap.add_argument("--physics", default="seed", choices=["seed", "experiment"])
    ap.add_argument("--out", default=os.path.join(ROOT, "benchmarks", "results",
                                                   "optimize.json"))
    a = ap.parse_args()
    load0 = os.getloadavg()
    t_start = time.perf_counter()
    names = list(VARIABLES)
    stroke = parse_length(a.stroke, "--stroke")
    ph = physics_preset(a.physics)
    mold = punch_die(stroke=stroke)
    proc = Process(cut_angle_deg=15.0, stroke_m=stroke, gravity_m_per_s2=ph.gravity_m_per_s2,
                   tool_friction=ph.tool_friction)
    fab = explicit_yarn_axes(preset("A"))
    u0 = np.asarray(to_unit(names, start_design(names, fab, proc, {"cut_angle": 15.0})))
    kw = dict(side_m=parse_length(a.side, "--side"), element_m=parse_length(a.element,
              "--element"), physics=a.physics)
    members = draw_members(a.ensemble)
    obj = RobustObjective(fab, proc, mold, names, members, kw, u0)
    say = lambda s: print(s, file=sys.stderr, flush=True)  # noqa: E731

    # 1. cost (warm-up compiles both the value and the value-and-gradient functions)
    obj.value(u0)
    obj.value_and_grad(u0)
    t = time.perf_counter()
    v = obj.value(u0)
    t_value = time.perf_counter() - t
    t = time.perf_counter()
    start = obj.value_and_grad(u0)
    t_vg = time.perf_counter() - t
    E = len(members)
    ratio = t_vg / t_value - 1.0  # one adjoint in forward drapes
    say(f"bench: E = {E}: value {t_value:.1f} s, value+gradient {t_vg:.1f} s "
        f"(adjoint = {ratio:.2f} forward drapes)")
    assert abs(v["J"] - start["J"]) <= 1e-12 * abs(v["J"]), "value and gradient runs differ"

    # 2. gradient optimiser
    obj.n_forward = obj.n_adjoint = 0
    t = time.perf_counter()
    res = optimize_design(obj, u0, iterations=a.iterations, lr=0.4, start=start, log=say)
    t_grad = time.perf_counter() - t
    hist = res["history"]
    n_fwd_g, n_adj_g = obj.n_forward + E, obj.n_adjoint + E  # + the start evaluation
    equiv = n_fwd_g + ratio * n_adj_g
    target = res["best"]["J"]
    # forward-drape equivalents spent when the gradient run first reached each best value
    grad_curve = []
    best, spent = np.inf, 0.0
    for h in hist:
        if h["kind"] == "cmaes":  # the fallback: forward drapes, then a gradient if it moved
            spent += len(h["candidates"]) * E + (E * (1.0 + ratio) if h["moved"] else 0.0)
        else:
            spent += E * (1.0 + ratio)
        best = min(best, h["J"]) if h["kind"] in ("start", "accepted", "cmaes") else best
        grad_curve.append({"equivalents": spent, "best_mm": 1e3 * best, "kind": h["kind"]})

    # 3. CMA-ES with the same budget in forward-drape equivalents
    budget_evals = max(1, int(equiv // E))
    cma_trace = []

    def f(u):
        J = obj.value(u)["J"]
        cma_trace.append(J)
        say(f"bench: CMA-ES evaluation {len(cma_trace)}/{budget_evals}: J = {J * 1e3:.4f} mm")
        return J

    t = time.perf_counter()
    cres = cma_minimize(f, u0, 0.4, max_evals=budget_evals, popsize=8, seed=0)
    t_cma = time.perf_counter() - t
    best_c = np.minimum.accumulate(cma_trace)
    hit = np.nonzero(best_c <= target)[0]
    cma_reach = None if len(hit) == 0 else int(hit[0] + 1) * E
    grad_reach = next(c["equivalents"] for c in grad_curve if c["best_mm"] <= 1e3 * target)
    iters = [h for h in hist if h["kind"] != "start"]
    out = {
        "machine": {"platform": platform.platform(), "cpus": os.cpu_count(),
                    "loadavg_before": load0, "loadavg_after": os.getloadavg()},
        "problem": {"sample": "A", "mold": "punch_die", "side_m": kw["side_m"],
                    "element_m": kw["element_m"], "stroke_m": stroke, "physics": a.physics,
                    "nodes": obj.n_nodes, "vars": names, "ensemble": E,
                    "start": start_design(names, fab, proc, {"cut_angle": 15.0})},
        "seconds_ensemble_value": t_value, "seconds_ensemble_value_and_gradient": t_vg,
        "seconds_forward_drape": t_value / E,
        "gradient_cost_in_forward_drapes": ratio,
        "gradient": {"iterations": len(iters), "seconds": t_grad,
                     "seconds_per_iteration": t_grad / max(len(iters), 1),
                     "ensemble_per_iteration": E, "baseline_mm": 1e3 * start["J"],
                     "final_mm": 1e3 * target, "forward_drapes": n_fwd_g, "adjoints": n_adj_g,
                     "forward_equivalents": equiv,
                     "forward_equivalents_to_target": grad_reach,
                     "curve": grad_curve, "kinds": [h["kind"] for h in iters],
                     "rho": [h.get("rho") for h in iters]},
        "cmaes": {"popsize": 8, "sigma0": 0.4, "evaluations": cres["evals"],
                  "forward_drapes": cres["evals"] * E, "seconds": t_cma,
                  "final_mm": 1e3 * cres["f"],
                  "forward_drapes_to_target": cma_reach,
                  "best_mm_by_evaluation": (1e3 * best_c).tolist()},
        "target_mm": 1e3 * target, "seconds": time.perf_counter() - t_start,
    }
    rows = [["forward drape (s)", t_value / E], ["adjoint / forward drape", ratio],
            [f"gradient: s per iteration (E = {E})", out["gradient"]["seconds_per_iteration"]],
            ["baseline J (mm)", 1e3 * start["J"]],
            ["gradient: final J (mm)", 1e3 * target],
            ["gradient: forward equivalents to it", grad_reach],
            ["CMA-ES: final J (mm), same budget", 1e3 * cres["f"]],
            ["CMA-ES: forward drapes to the target", cma_reach]]
    print_table(["quantity", "value"], rows)
    os.makedirs(os.path.dirname(a.out), exist_ok=True)
    with open(a.out, "w") as fh:
        json.dump(jsonable(out), fh, indent=1)
    print(f"wrote {a.out}")


if __name__ == "__main__":
    main()
