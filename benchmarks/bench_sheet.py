"""Sheet-core timings: energy+gradient, element-Hessian assembly (exact / PSD-projected),
sparse factorisation + solve (the pattern's SymmetricSolver: CHOLMOD when cvxopt is
installed, else SuperLU; ``JAXTEX_LINSOLVE`` overrides), one full Newton iteration;
~8k and ~32k triangles.

Prints a table and writes benchmarks/results/sheet.json. Compile times are reported
separately (first call minus a warm call). Run: python benchmarks/bench_sheet.py
(``--cells 16`` for a quick check: cells per side of the square mesh, 2 triangles each).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time

# compile times are measured: no persistent compilation cache unless asked for
os.environ.setdefault("JAXTEX_CACHE_DIR", "off")

import jax
import jax.numpy as jnp
import numpy as np

import jaxtex  # noqa: F401  (x64)
from jaxtex.sheet import from_entries, sheet_problem, square_mesh
from jaxtex.solve import NewtonOptions, minimize
from jaxtex.solve.linsolve import backend_name
from jaxtex.solve.newton import energy_and_grad
from jaxtex.solve.sparse import assemble_pair_blocks, pattern_for


def _time(f, repeats=3):
    t = time.perf_counter()
    out = f()
    first = time.perf_counter() - t
    best = float("inf")
    for _ in range(repeats):
        t = time.perf_counter()
        out = f()
        best = min(best, time.perf_counter() - t)
    return first, best, out


def bench(n_cells: int) -> dict:
    side = 0.45
    mesh = square_mesh(side, side / n_cells)
    mat = from_entries(mesh, 5e4, 4e4, 50.0, 2e3, 2e-4, 1e-4, 0.3, cut_angle_rad=0.3)
    prob = sheet_problem(mesh, g=9.81)
    rng = np.random.default_rng(0)
    x = np.array(mesh.reference_positions())
    X = np.asarray(mesh.X)
    x[:, 2] = 0.02 * np.cos(np.pi * X[:, 0] / side) * np.cos(np.pi * X[:, 1] / side)
    x += 1e-4 * rng.standard_normal(x.shape)
    xj = jnp.asarray(x)
    r = {"triangles": mesh.n_tris, "nodes": mesh.n_nodes, "dof": 3 * mesh.n_nodes}
    t = time.perf_counter()
    pat = pattern_for(prob)
    red = pat.reduced(None)
    r["pattern_build_s"] = time.perf_counter() - t
    r["node_pairs"] = pat.n_pairs

    def eg():
        E, g = energy_and_grad(prob, xj, mat)
        return jax.block_until_ready(g)

    first, best, _ = _time(eg, 5)
    r["compile_energy_grad_s"] = first - best
    r["energy_grad_s"] = best
    for proj in (False, True):
        def asm(proj=proj):
            return assemble_pair_blocks(prob, pat, xj, mat, None, proj)

        first, best, blocks = _time(asm, 2)
        key = "projected" if proj else "exact"
        r[f"compile_hessian_{key}_s"] = first - best
        r[f"hessian_{key}_assemble_s"] = best
    K = red.matrix(blocks)
    K.data[red.diag_pos] += 1e-8 * np.mean(np.abs(K.data[red.diag_pos]))
    solver = red.solver()
    r["linsolve_backend"] = solver.backend
    t = time.perf_counter()
    spd = solver.factor(K.data)  # first call includes the symbolic analysis (CHOLMOD)
    r["factorize_first_s"] = time.perf_counter() - t
    t = time.perf_counter()
    spd = solver.factor(K.data)
    r["factorize_s"] = time.perf_counter() - t
    r["spd"] = bool(spd)
    if spd:
        t = time.perf_counter()
        solver.solve(np.ones(K.shape[0]))
        r["solve_s"] = time.perf_counter() - t
    else:
        r["solve_s"] = float("nan")
    if solver._lu is not None:  # SuperLU: fill of the factors
        r["lu_nnz"] = int(solver._lu.L.nnz + solver._lu.U.nnz)
    r["matrix_nnz"] = int(K.nnz)
    minimize(prob, x, mat, options=NewtonOptions(max_iter=1))  # compiles the line search
    t = time.perf_counter()
    res = minimize(prob, x, mat, options=NewtonOptions(max_iter=1))
    r["newton_iteration_s"] = time.perf_counter() - t
    r["newton_iteration_projected"] = res.projected_iterations
    return r


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cells", type=int, nargs="+", default=[64, 128],
                    help="cells per side of the square mesh, one run each (default 64 128)")
    ap.add_argument("--out", default=os.path.join(os.path.dirname(os.path.abspath(__file__)),
                                                  "results", "sheet.json"))
    args = ap.parse_args(argv)
    rows = [bench(n) for n in args.cells]
    keys = ["triangles", "dof", "compile_energy_grad_s", "energy_grad_s",
            "compile_hessian_exact_s", "hessian_exact_assemble_s", "compile_hessian_projected_s",
            "hessian_projected_assemble_s", "factorize_first_s", "factorize_s", "solve_s",
            "newton_iteration_s"]
    print(f"{'quantity':32s}" + "".join(f"{r['triangles']:>14d}" for r in rows))
    for k in keys[1:]:
        print(f"{k:32s}" + "".join(
            f"{r[k]:>14.4f}" if isinstance(r[k], float) else f"{r[k]:>14d}" for r in rows))
    out = {"machine": platform.processor() or platform.machine(), "cpus": os.cpu_count(),
           "jax": jax.__version__, "linsolve_backend": backend_name(),
           "load_average": os.getloadavg(), "cells": args.cells, "results": rows}
    path = args.out
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    with open(path, "w") as f:
        json.dump(out, f, indent=2)
    print("wrote", path)


if __name__ == "__main__":
    main()
