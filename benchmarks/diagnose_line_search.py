"""Which energy term makes the Newton line search of a drape halve its steps?

One press solve of ``jaxtex drape --sample A --element 10mm`` (experiment preset; the
solve ``--call`` of the run, 2 = the first press step after the two settle solves) is
solved as the drape solves it, every iterate kept. At a dozen iterations spread over
the solve, the accepted step's full Newton direction dx = (x_k+1 - x_k) / alpha is taken
apart by term: the actual change of each term's energy along alpha dx against its own
exact quadratic model alpha g.dx + alpha^2/2 dx.H.dx (H by forward-over-reverse), at
alpha = 1 and at the accepted alpha.

    python benchmarks/diagnose_line_search.py [--call 2]

Writes benchmarks/results/line_search_terms.json and prints one line per sampled
iteration: the term with the largest excess of actual over model at alpha = 1.
"""

from __future__ import annotations

import argparse
import importlib
import json
import os
import time

HERE = os.path.dirname(os.path.abspath(__file__))
OUT = os.path.join(HERE, "results", "line_search_terms.json")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--call", type=int, default=2, help="which Newton solve of the run")
    ap.add_argument("--samples", type=int, default=12)
    a = ap.parse_args(argv)
    import jax
    import jax.numpy as jnp
    import numpy as np

    from jaxtex.cli import build_parser
    from jaxtex.cli.drape import scene_inputs

    dr = importlib.import_module("jaxtex.scenes.drape")
    argv_d = ["drape", "--sample", "A", "--element", "10mm", "--out", "unused"]
    d = scene_inputs(build_parser().parse_args(argv_d))
    scene = dr.drape_scene(d["fabric"], d["process"], d["mold"], **d["scene_kw"])
    real, cap = dr._newton, {"n": -1}

    def wrapped(problem, x0, params, load, **kw):
        cap["n"] += 1
        if cap["n"] != a.call:
            return real(problem, x0, params, load, **kw)
        xs, alphas = [np.array(x0)], []

        def cb(info):
            xs.append(np.array(info["x"]))
            alphas.append(float(info["alpha"]))

        t0 = time.perf_counter()
        res = real(problem, x0, params, load, **dict(kw, callback=cb))
        cap.update(problem=problem, params=params, load=load, xs=xs, alphas=alphas,
                   hosts=kw.get("host_terms") or (), res=res, s=time.perf_counter() - t0)
        raise KeyboardInterrupt  # solve_drape keeps what it has and returns

    dr._newton = wrapped
    dr.solve_drape(scene, dr.DrapeOptions(progress=False))
    problem, params, load, hosts = cap["problem"], cap["params"], cap["load"], cap["hosts"]
    xs, alphas = cap["xs"], cap["alphas"]
    names = [t.name for t in problem.terms] + [type(h).__name__ for h in hosts]

    def parts(x):
        e = [float(t.energy(jnp.asarray(x), params, load)) for t in problem.terms]
        return np.array(e + [float(h.energy(x)) for h in hosts])

    def model(x, dx):
        lin, quad = [], []
        for t in problem.terms:
            def f(y, t=t):
                return t.energy(y, params, load)
            g, hv = jax.jvp(jax.grad(f), (jnp.asarray(x),), (jnp.asarray(dx),))
            lin.append(float(jnp.sum(g * dx)))
            quad.append(float(jnp.sum(hv * dx)))
        for h in hosts:
            v = dx.reshape(-1)
            lin.append(float(np.asarray(h.gradient(x)).reshape(-1) @ v))
            quad.append(float(v @ (h.hessian(x, False) @ v)))
        return np.array(lin), np.array(quad)

    rows = []
    step = max(1, len(alphas) // a.samples)
    for k in range(min(5, len(alphas) - 1), len(alphas), step):
        x0, al = xs[k], alphas[k]
        dx = (xs[k + 1] - x0) / al
        lin, quad = model(x0, dx)
        e0 = parts(x0)
        row = dict(iteration=k + 1, alpha=al, max_dx_m=float(np.max(np.abs(dx))))
        for tag, s in (("full", 1.0), ("accepted", al)):
            act = parts(x0 + s * dx) - e0
            mod = s * lin + 0.5 * s * s * quad
            row[tag] = {n: dict(actual_J=float(act[i]), model_J=float(mod[i]))
                        for i, n in enumerate(names)}
        excess = {n: v["actual_J"] - v["model_J"] for n, v in row["full"].items()}
        row["worst_term_full"] = max(excess, key=excess.get)
        # each term's excess over its model, in units of the step's summed modelled change
        scale = sum(abs(v["model_J"]) for v in row["full"].values()) or 1.0
        row["excess_full_rel"] = {n: e / scale for n, e in excess.items()}
        rows.append(row)
        w = row["worst_term_full"]
        print(f"it {k + 1:4d} alpha {al:<6g} |dx| {row['max_dx_m']:.1e} m  worst at alpha 1: "
              f"{w} {row['full'][w]['actual_J']:+.2e} J vs model {row['full'][w]['model_J']:+.2e}")
    halved = [r for r in rows if r["alpha"] < 1.0]
    doc = dict(
        what="actual vs exact quadratic model of each energy term along sampled Newton "
             "directions of one press solve (A, 10 mm, experiment preset)",
        call=a.call, iterations=int(cap["res"].iterations),
        converged=bool(cap["res"].converged), solve_s=cap["s"],
        iterations_alpha_below_1=int(sum(v < 1.0 for v in alphas)),
        sampled=len(rows), sampled_halved=len(halved),
        halved_worst_terms=sorted({r["worst_term_full"] for r in halved}),
        max_abs_excess_rel={n: max(abs(r["excess_full_rel"][n]) for r in rows)
                            for n in names},
        loadavg=os.getloadavg(), rows=rows)
    with open(OUT, "w") as fh:
        json.dump(doc, fh, indent=1)
    print(f"{doc['iterations']} iterations, {doc['iterations_alpha_below_1']} with alpha < 1; "
          f"worst term where sampled steps were halved: {doc['halved_worst_terms']}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
