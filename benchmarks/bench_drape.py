"""Benchmark: the seed's drape (450 mm square of sample A into the punch_die, full
100 mm stroke) at 10 mm and 5 mm elements; wall time, compile time, peak memory, fold
count, penetration, and one adjoint gradient relative to the forward solve.

    python benchmarks/bench_drape.py [--only-10mm] [--steps N] [--no-grad] [--repeat N]

Every run uses :func:`jaxtex.scenes.drape.drape_scene`'s defaults (what ``jaxtex drape`` does)
unless ``--steps`` overrides the number of load steps.

Writes benchmarks/results/drape.json and prints a table. Sample A's stiffness is the
homogenised preset when jaxtex.unitcell is available, else the published A entries with
the case-file example bending (5e-6 N*m) and 0.080 kg/m^2.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import time

import numpy as np

import jaxtex  # noqa: F401
from jaxtex.metrics import self_intersections, wrinkle_metrics
from jaxtex.mold import punch_die
from jaxtex.scenes.drape import DrapeOptions, drape_scene, scene_vjp, solve_drape
from jaxtex.sheet.handover import resolve_stiffness

FALLBACK_A = dict(a1111=8559.0, a2222=8559.0, a1212=311.2, a1122=14.2, d11=5e-6, d22=5e-6,
                  areal_density=0.080)


def sample_a():
    try:
        st, _ = resolve_stiffness("A")
        return st, "preset A (homogenised)"
    except Exception as exc:  # noqa: BLE001 - the benchmark must run without H1's code
        return resolve_stiffness(FALLBACK_A)[0], f"published A entries ({exc})"


def peak_rss_gb():
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024**2


def run(element_m, n_steps, grad, stiff):
    mold = punch_die()
    t0 = time.perf_counter()
    kw = {} if n_steps is None else dict(n_steps=n_steps)
    scene = drape_scene(stiff, None, mold, element_m=element_m, **kw)
    res = solve_drape(scene, DrapeOptions(progress=False))
    wall = time.perf_counter() - t0
    w = wrinkle_metrics(res.final, mold, element_m=element_m)
    its = int(sum(s["newton_iterations"] for s in res.step_stats))
    row = dict(element_m=element_m, n_steps=res.settings["n_steps"], nodes=res.mesh.n_nodes,
               elements=res.mesh.n_tris, status=res.status, wall_s=wall,
               compile_s=res.timings["compile_s"], solve_s=res.timings["solve_s"],
               newton_iterations=its,
               factorizations=int(sum(s.get("factorizations", 0) for s in res.step_stats)),
               ms_per_iteration=1e3 * res.timings["solve_s"] / max(its, 1),
               cutbacks=int(sum(s["cutbacks"] for s in res.step_stats)),
               fold_count=w["fold_count"], fold_count_flange=w["fold_count_flange"],
               fold_count_wall=w["fold_count_wall"],
               max_fold_amplitude_m=w["max_fold_amplitude_m"],
               max_penetration_m=float(np.max(res.max_penetration_m)),
               stroke_reached_m=float(res.stroke_m[-1]) if len(res.stroke_m) else 0.0,
               self_intersecting_triangle_pairs=self_intersections(
                   res.final, np.asarray(res.mesh.tris))["count"],
               final_state_stable=res.step_stats[-1].get("stable") if res.step_stats else None,
               saddle_escapes=int(sum(s.get("saddle_escapes", 0) for s in res.step_stats)),
               iterations_per_step=[int(s["newton_iterations"]) for s in res.step_stats],
               peak_rss_gb=peak_rss_gb())
    if grad and res.completed:
        # one adjoint gradient of the mean final height (the scene cotangent: every
        # material, process and mould leaf) against the forward solve it reuses
        ct = np.zeros((len(res.requested),) + res.final.shape)
        ct[-1, :, 2] = 1.0 / res.final.shape[0]
        t1 = time.perf_counter()
        g = scene_vjp(res, ct)
        row["adjoint_s"] = time.perf_counter() - t1
        row["adjoint_over_forward"] = row["adjoint_s"] / max(res.timings["solve_s"], 1e-9)
        row["grad_mean_z_d_a1212"] = float(np.sum(np.asarray(g.material.A)[:, 2, 2]))
    return row


def _cvxopt_openblas_core():
    """The kernel family of cvxopt's bundled OpenBLAS (what CHOLMOD's BLAS runs)."""
    try:
        import ctypes
        import glob

        import cvxopt

        libs = glob.glob(os.path.join(os.path.dirname(cvxopt.__file__), os.pardir,
                                      "cvxopt.libs", "libopenblas*"))
        lib = ctypes.CDLL(libs[0])
        lib.openblas_get_corename.restype = ctypes.c_char_p
        return lib.openblas_get_corename().decode()
    except Exception:  # noqa: BLE001 - informational only
        return None


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--only-10mm", action="store_true")
    ap.add_argument("--steps", type=int, default=None, help="load steps (default: drape's)")
    ap.add_argument("--no-grad", action="store_true")
    ap.add_argument("--repeat", type=int, default=1,
                    help="runs per element size (the spread of the wall time)")
    ap.add_argument("--out", default=os.path.join(os.path.dirname(__file__), "results",
                                                  "drape.json"))
    a = ap.parse_args(argv)
    stiff, src = sample_a()
    rows = [run(0.010, a.steps, not a.no_grad and i == 0, stiff) for i in range(a.repeat)]
    if not a.only_10mm:
        rows += [run(0.005, a.steps, False, stiff) for _ in range(a.repeat)]
    targets = {"10mm_wall_s": 30.0, "5mm_wall_s": 180.0, "peak_rss_gb": 4.0,
               "adjoint_over_forward": 3.0}
    from jaxtex.solve.linsolve import backend_name

    out = dict(case="450 mm sample A into punch_die, 100 mm stroke", stiffness=src,
               cpu_count=os.cpu_count(), load_average=os.getloadavg(), targets=targets,
               linear_solver=backend_name(), openblas_coretype=_cvxopt_openblas_core(),
               runs=rows)
    os.makedirs(os.path.dirname(a.out), exist_ok=True)
    with open(a.out, "w") as fh:
        json.dump(out, fh, indent=2)
    keys = ["element_m", "nodes", "status", "solve_s", "compile_s", "newton_iterations",
            "ms_per_iteration", "final_state_stable",
            "fold_count", "max_fold_amplitude_m", "max_penetration_m", "peak_rss_gb",
            "adjoint_over_forward"]
    print(" | ".join(keys))
    for r in rows:
        print(" | ".join(f"{r.get(k):.4g}" if isinstance(r.get(k), float) else str(r.get(k))
                         for k in keys))
    print(f"wrote {a.out}")


if __name__ == "__main__":
    main()
