"""Side-by-side CPU benchmark: jaxtex vs NVIDIA Warp 1.9 (warp.sim VBD), sheet over a sphere.

Both solvers drape the same square sheet (same triangles:
``jaxtex.sheet.mesh.square_mesh``, ``--mesh-pattern``, default uniform diagonal) of fabric
sample A (a1111 = a2222 = 8559 N/m, a1212 = 311 N/m, bending D = 5e-6 N*m, 0.08 kg/m^2)
over a rigid frictionless sphere under gravity, integrating in time from the flat sheet
towards rest. Warp holds the centre node at the sphere's pole (VBD, ``--warp-dt``,
``--warp-iterations`` Gauss-Seidel sweeps per step, membrane drag ``tri_kd`` and a
velocity decay per step); jaxtex runs its BDF1 drape (``jaxtex.scenes.drape.drape``,
``--jaxtex-steps`` implicit steps over ``--jaxtex-duration``, the sphere rising
``--stroke``) with the centre node's x and y held (z rests on the pole): with a free
centre the frictionless sheet slides off the ball within 3 s.

At rest: the largest node speed is below ``--rest-speed`` (m/s). Warp checks it every
25 steps and stops there (else after ``--warp-steps``); jaxtex's speed is the BDF1
backward difference of its last step. Both flags and final speeds are reported.
Folds are counted on both results with the same metric,
``jaxtex.metrics.wrinkle_metrics`` with the same ``jaxtex.mold.sphere`` mould (Warp's
result is translated into the mould frame).

Run (needs the ``peers`` extra, ``pip install "warp-lang>=1.9,<1.10"``)::

    python benchmarks/bench_peer_sphere.py                 # 8192 triangles (7 mm), ~10 min
    python benchmarks/bench_peer_sphere.py --element 0.00978 --out \
        benchmarks/results/peer_sphere_4232.json            # 4232 triangles (9.8 mm)
    python benchmarks/bench_peer_sphere.py --side 0.2 --element 0.01 --warp-steps 100 \
        --jaxtex-steps 5 --jaxtex-duration 0.5 --out /tmp/smoke.json   # smoke test, ~1 min

Writes ``benchmarks/results/peer_sphere.json``, ``.png`` (height-coloured top view and
side view of both results) and ``.npz`` (final states). Wall times are of the solve
loops only (Warp's kernel compilation and warm-up step, jaxtex's jit warm-up drape and
compile step are excluded and reported separately), on a CPU shared with other
processes (the load average is recorded).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

import peer_warp  # noqa: E402

RESULTS = HERE / "results"
A1122_N_PER_M = 14.2  # sample A, jaxtex/data/fabrics.toml [reference.A]


def sheet_mesh(side_m: float, element_m: float, pattern: str = "diagonal"):
    """(SheetMesh or None, vertices (n,3), triangles (t,3)) of the shared flat sheet."""
    try:
        from jaxtex.sheet.mesh import square_mesh
    except ImportError:  # the jaxtex mesh module is not there yet: same-size own grid
        v, t = peer_warp.grid_square_mesh(side_m, int(round(side_m / element_m)))
        return None, v, t
    mesh = square_mesh(side_m, element_m, pattern)
    X = np.asarray(mesh.X)
    v = np.concatenate([X, np.zeros((X.shape[0], 1))], axis=1)
    return mesh, v, np.asarray(mesh.tris)


def sphere_mould(radius_m: float, stroke_m: float):
    """jaxtex's sphere mould: pole at z=0 at t=0, rising ``stroke_m`` to t=1 (centre -R+stroke)."""
    from jaxtex.mold import sphere

    return sphere(radius=radius_m, stroke=stroke_m, below=True)


def fold_metrics(x_mould_frame: np.ndarray, mould, element_m: float, threshold_m: float,
                 tris: np.ndarray) -> dict:
    """Fold count / amplitude by jaxtex.metrics.wrinkle_metrics and the number of
    self-intersecting triangle pairs (jaxtex.metrics.self_intersections), the same for
    both solvers."""
    from jaxtex.metrics import self_intersections, wrinkle_metrics

    m = wrinkle_metrics(x_mould_frame, mould, t=1.0, threshold_m=threshold_m,
                        element_m=element_m)
    keep = ["fold_count", "fold_count_flange", "fold_count_wall", "ring_counts_flange",
            "ring_radii_flange_m", "ring_counts_wall", "max_fold_amplitude_m",
            "max_fold_amplitude_flange_m", "max_fold_amplitude_wall_m", "sector_amplitude_m",
            "threshold_m"]
    out = {k: m[k] for k in keep}
    out["self_intersecting_triangle_pairs"] = self_intersections(x_mould_frame, tris)["count"]
    return out


def centre_xy_mask(X: np.ndarray) -> np.ndarray:
    """``drape(fixed_mask=...)``: hold the centre node's x and y (not z).

    Warp holds the centre node at the sphere's pole; without that, a frictionless sheet
    on a sphere is not stable (a 3 s BDF1 drape with a free centre slid off the ball).
    The centre node's z rests on the pole through the contact, which is the same state at
    rest.
    """
    c = int(np.argmin(np.linalg.norm(X, axis=1)))
    mask = np.zeros((X.shape[0], 3), bool)
    mask[c, :2] = True
    return mask


def bdf1_speeds(states: np.ndarray, loads: np.ndarray, duration_s: float) -> list[float]:
    """Largest node speed (m/s) of each BDF1 step, ``|x_k - x_{k-1}| / dt_k``."""
    out = []
    for k in range(1, len(states)):
        dt = (loads[k] - loads[k - 1]) * duration_s
        out.append(float(np.max(np.linalg.norm(states[k] - states[k - 1], axis=1)) / dt))
    return out


def run_jaxtex_side(mould, args) -> dict:
    """jaxtex's BDF1 drape (``jaxtex.scenes.drape.drape``) of the same sheet, centre x-y held."""
    try:
        import importlib

        # the module, not the function jaxtex.scenes.drape that the package exports
        drape_mod = importlib.import_module("jaxtex.scenes.drape")
    except ImportError as e:
        return {"status": f"not available: {e}"}
    stiffness = {"a1111": peer_warp.A1111_N_PER_M, "a2222": peer_warp.A1111_N_PER_M,
                 "a1212": peer_warp.A1212_N_PER_M, "a1122": A1122_N_PER_M,
                 "d11": peer_warp.BENDING_N_M, "d22": peer_warp.BENDING_N_M,
                 "areal_density": peer_warp.AREAL_DENSITY_KG_M2}
    common = dict(g=9.81, tool_friction=0.0, quasi_static=False, imperfection_m=args.imperfection,
                  seed=0, progress=False, mesh_pattern=args.mesh_pattern,
                  penalty_smoothing_m=args.jaxtex_smoothing, fixed_mask=centre_xy_mask)
    if args.jaxtex_path_rtol > 0:
        # BDF1: the path is the dynamics, so every step to the same tolerance by default
        common["path_rtol"] = args.jaxtex_path_rtol
    warm = float("nan")
    if args.jaxtex_warmup:
        # jit warm-up on the same mesh (same shapes): one step, 10 Newton iterations, no
        # cut-backs; drape's own compile_s covers only one Newton iteration's kernels
        tw = time.perf_counter()
        drape_mod.drape(stiffness, mould, side_m=args.side, element_m=args.element,
                        n_steps=1, duration_s=args.jaxtex_duration / args.jaxtex_steps,
                        max_newton=10, max_cutbacks=0, **common)
        warm = time.perf_counter() - tw
        print(f"  jaxtex jit warm-up: {warm:.1f} s", flush=True)
    t0 = time.perf_counter()
    res = drape_mod.drape(
        stiffness, mould, side_m=args.side, element_m=args.element,
        n_steps=args.jaxtex_steps, duration_s=args.jaxtex_duration, callback=_log_step,
        max_newton=args.jaxtex_max_newton, **common)
    total = time.perf_counter() - t0
    x = np.asarray(res.final)
    stats = res.step_stats
    speeds = bdf1_speeds(np.asarray(res.states), np.asarray(res.loads), args.jaxtex_duration)
    vmax = speeds[-1] if speeds else float("nan")
    return {
        "status": res.status,
        "positions": x,
        "triangles": np.asarray(res.mesh.tris),
        "seconds": float(res.timings["solve_s"]),
        "compile_seconds": float(res.timings["compile_s"]) + (0.0 if warm != warm else warm),
        "compile_seconds_parts": {"warmup_drape_s": warm,
                                  "drape_compile_s": float(res.timings["compile_s"])},
        "step_seconds": [float(st["seconds"]) for st in stats],
        "total_seconds_with_setup": total,
        "steps": len(stats),
        "dt_s": args.jaxtex_duration / args.jaxtex_steps,
        "sim_time_s": float(res.loads[-1]) * args.jaxtex_duration if len(stats) else 0.0,
        "newton_iterations": int(sum(s["newton_iterations"] for s in stats)),
        "cutbacks": int(sum(s["cutbacks"] for s in stats)),
        "max_speed_m_s": vmax,
        "max_speed_per_step_m_s": speeds,
        "median_speed_m_s": float(np.median(np.linalg.norm(
            np.asarray(res.states[-1]) - np.asarray(res.states[-2]), axis=1))
            / ((res.loads[-1] - res.loads[-2]) * args.jaxtex_duration))
        if len(stats) > 1 else float("nan"),
        "rest_speed_m_s": args.rest_speed,
        "at_rest": bool(vmax < args.rest_speed),
        "max_penetration_m": float(res.max_penetration_m[-1]) if len(stats) else None,
        "max_edge_strain": _max_edge_strain(np.asarray(res.x0), x, np.asarray(res.mesh.tris)),
        "centre_node": "x, y held (Dirichlet), z free on the pole",
        "settings": {k: v for k, v in res.settings.items()
                     if k not in ("A_voigt_N_per_m", "D_voigt_N_m")},
        "drape_options": {k: (f"{v.__name__} (function)" if callable(v) else v)
                          for k, v in common.items() if k != "progress"}
        | {"max_newton": args.jaxtex_max_newton},
        "n_triangles": int(res.mesh.n_tris),
    }


def _log_step(k, x, st) -> None:
    print(f"  jaxtex step {k}: t={st['t']:.4f} newton={st['newton_iterations']} "
          f"cutbacks={st['cutbacks']} {st['seconds']:.1f} s", flush=True)


def _max_edge_strain(x0, x, tris) -> float:
    e = np.concatenate([tris[:, [0, 1]], tris[:, [1, 2]], tris[:, [2, 0]]])
    X = np.array(x0, dtype=float)
    X[:, 2] = 0.0
    l0 = np.linalg.norm(X[e[:, 1]] - X[e[:, 0]], axis=1)
    l1 = np.linalg.norm(x[e[:, 1]] - x[e[:, 0]], axis=1)
    return float(np.max(np.abs(l1 / l0 - 1.0)))


def _plot(results: dict, path: Path, radius_m: float, centre_z_m: float) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.tri import Triangulation

    names = [k for k in ("jaxtex", "warp") if "positions" in results[k]]
    fig, axes = plt.subplots(2, max(len(names), 1), figsize=(5.2 * max(len(names), 1), 9.0),
                             squeeze=False)
    zs = np.concatenate([results[k]["positions"][:, 2] for k in names])
    vmin, vmax = float(zs.min()), float(zs.max())
    th = np.linspace(0, 2 * np.pi, 200)
    for j, k in enumerate(names):
        r = results[k]
        x, tri = r["positions"], r["triangles"]
        T = Triangulation(x[:, 0], x[:, 1], tri)
        ax = axes[0, j]
        pc = ax.tripcolor(T, x[:, 2], shading="gouraud", cmap="viridis", vmin=vmin, vmax=vmax)
        ax.plot(radius_m * np.cos(th), radius_m * np.sin(th), "w--", lw=0.8)
        ax.set_aspect("equal")
        f = r.get("folds", {})
        rest = "at rest" if r.get("at_rest") else "NOT at rest"
        ax.set_title(f"{r['label']}: top view, {r['seconds']:.0f} s wall\n"
                     f"folds {f.get('fold_count', '?')}, max amplitude "
                     f"{1e3 * f.get('max_fold_amplitude_m', float('nan')):.1f} mm; "
                     f"{rest} (v_max {r.get('max_speed_m_s', float('nan')):.3f} m/s)",
                     fontsize=9)
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
        fig.colorbar(pc, ax=ax, shrink=0.8, label="z (m)")
        ax = axes[1, j]
        ax.scatter(x[:, 0], x[:, 2], s=0.5, c=x[:, 2], cmap="viridis", vmin=vmin, vmax=vmax)
        ax.plot(radius_m * np.cos(th), centre_z_m + radius_m * np.sin(th), "k-", lw=0.8)
        ax.set_aspect("equal")
        ax.set_title(f"{r['label']}: side view (all nodes, x-z)")
        ax.set_xlabel("x (m)")
        ax.set_ylabel("z (m)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _jsonable(d: dict) -> dict:
    return {k: v for k, v in d.items()
            if k not in ("positions", "rest_vertices", "triangles", "history")}


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--side", type=float, default=0.45, help="sheet side (m)")
    ap.add_argument("--element", type=float, default=0.45 / 64,
                    help="grid cell size (m); 0.45/64 with 'diagonal' gives 8192 triangles, "
                         "0.45/46 4232 (use an even number of cells: a node at the centre)")
    ap.add_argument("--mesh-pattern", default="diagonal", choices=["diagonal", "union_jack"],
                    help="jaxtex.sheet.mesh.square_mesh pattern, used by both solvers")
    ap.add_argument("--radius", type=float, default=0.10, help="sphere radius (m)")
    ap.add_argument("--warp-dt", type=float, default=2e-3, help="Warp VBD time step (s)")
    ap.add_argument("--warp-steps", type=int, default=1500,
                    help="Warp VBD steps at most (stops earlier when at rest)")
    ap.add_argument("--warp-iterations", type=int, default=10, help="VBD sweeps per step")
    ap.add_argument("--warp-damping", type=float, default=5e-5,
                    help="Warp tri_kd (s); smaller values blew up on this stiff fabric")
    ap.add_argument("--reuse-warp", type=Path, default=None,
                    help="load the Warp side from a previous run's .npz instead of running it")
    ap.add_argument("--warp-velocity-decay", type=float, default=0.99,
                    help="velocity factor after each Warp step (numerical damping to rest; "
                         "0.98 and 0.95 did not bring the largest speed below 0.05 m/s)")
    ap.add_argument("--warp-late-damping", type=float, default=-1.0,
                    help="Warp tri_kd (s) after --warp-late-after s (<0: keep --warp-damping;"
                         " 1e-5 after 0.3 s blew up on 2048 triangles)")
    ap.add_argument("--warp-late-after", type=float, default=0.3,
                    help="simulated time (s) at which Warp's tri_kd is lowered")
    ap.add_argument("--rest-speed", type=float, default=0.01,
                    help="at rest: largest node speed below this (m/s), both solvers")
    ap.add_argument("--stroke", type=float, default=0.01,
                    help="jaxtex: sphere rise over the load steps (m)")
    ap.add_argument("--jaxtex-steps", type=int, default=30, help="jaxtex BDF1 (load) steps")
    ap.add_argument("--jaxtex-duration", type=float, default=3.0,
                    help="jaxtex BDF1 duration (s)")
    ap.add_argument("--jaxtex-smoothing", type=float, default=5e-4,
                    help="jaxtex contact penalty smoothing (m)")
    ap.add_argument("--jaxtex-path-rtol", type=float, default=1e-4,
                    help="jaxtex force tolerance of the intermediate BDF1 steps (drape's "
                         "path_rtol; default = its rtol 1e-4; <= 0: drape's own default)")
    ap.add_argument("--jaxtex-max-newton", type=int, default=150,
                    help="jaxtex Newton iterations per step at most")
    ap.add_argument("--reuse-jaxtex", type=Path, default=None,
                    help="load the jaxtex side from a previous run's .npz")
    ap.add_argument("--imperfection", type=float, default=2e-4,
                    help="jaxtex seeded imperfection amplitude (m)")
    ap.add_argument("--fold-threshold", type=float, default=1e-3, help="fold threshold (m)")
    ap.add_argument("--no-jaxtex-warmup", dest="jaxtex_warmup", action="store_false",
                    help="skip jaxtex's untimed jit warm-up drape (1 step) on the same mesh")
    ap.add_argument("--skip-jaxtex", action="store_true")
    ap.add_argument("--skip-warp", action="store_true")
    ap.add_argument("--note", default="", help="free text stored in the JSON")
    ap.add_argument("--out", type=Path, default=RESULTS / "peer_sphere.json")
    args = ap.parse_args(argv)

    load0 = os.getloadavg()
    mesh, verts, tris = sheet_mesh(args.side, args.element, args.mesh_pattern)
    R = args.radius
    mould = sphere_mould(R, args.stroke)
    # Warp's sphere centre is the origin; the mould's at t=1 is (0, 0, -R + stroke).
    shift = np.array([0.0, 0.0, -R + args.stroke])

    results: dict = {}
    if args.skip_warp:
        w = {"status": "skipped", "positions": None, "seconds": float("nan"),
             "warp_version": "-", "history": []}
    elif args.reuse_warp is not None:
        z = np.load(args.reuse_warp, allow_pickle=True)
        w = json.loads(str(z["warp_json"]))
        w.update(positions=z["warp_positions"], triangles=z["triangles"], history=[],
                 reused_from=str(args.reuse_warp))
    else:
        w = peer_warp.run_warp_sphere_drape(
            sphere_radius_m=R, vertices=verts, triangles=tris, dt_s=args.warp_dt,
            n_steps=args.warp_steps, iterations=args.warp_iterations, gap_m=0.0,
            damping_s=args.warp_damping, velocity_decay=args.warp_velocity_decay,
            record_every=25, rest_speed_m_s=args.rest_speed,
            late_damping_s=None if args.warp_late_damping < 0 else args.warp_late_damping,
            late_after_s=args.warp_late_after,
            on_record=lambda k, v: print(f"  warp step {k}: max speed {v:.4f} m/s", flush=True)
            if k % 250 == 0 else None,
        )
        w["positions"] = w["positions"] + shift
        w["max_edge_strain"] = _max_edge_strain(verts, w["positions"], tris)
    w["label"] = f"Warp {w['warp_version']} VBD"
    if w["positions"] is None:
        w.pop("positions")
    if "positions" in w:
        w["folds"] = fold_metrics(w["positions"], mould, args.element, args.fold_threshold,
                                  tris)
    results["warp"] = w

    if args.reuse_jaxtex is not None:
        z = np.load(args.reuse_jaxtex, allow_pickle=True)
        j = json.loads(str(z["jaxtex_json"]))
        j.update(positions=z["jaxtex_positions"], triangles=z["triangles"],
                 reused_from=str(args.reuse_jaxtex))
    elif args.skip_jaxtex:
        j = {"status": "skipped"}
    else:
        j = run_jaxtex_side(mould, args)
    j.setdefault("label", "jaxtex")
    if "positions" in j:
        j["folds"] = fold_metrics(j["positions"], mould, args.element, args.fold_threshold,
                                  tris)
    results["jaxtex"] = j

    ratio = (w["seconds"] / j["seconds"]) if ("seconds" in j and "positions" in w) else None
    out = {
        "benchmark": "peer_sphere",
        "setup": {
            "side_m": args.side, "element_m": args.element, "sphere_radius_m": R,
            "n_triangles": int(len(tris)), "n_nodes": int(len(verts)),
            "mesh": f"jaxtex.sheet.mesh.square_mesh ({args.mesh_pattern})" if mesh is not None
            else "peer_warp.grid_square_mesh",
            "material": {"a1111_N_per_m": peer_warp.A1111_N_PER_M,
                         "a1212_N_per_m": peer_warp.A1212_N_PER_M,
                         "bending_N_m": peer_warp.BENDING_N_M,
                         "areal_density_kg_m2": peer_warp.AREAL_DENSITY_KG_M2},
            "gravity_m_s2": 9.81, "friction": "none (mu = 0) on both",
            "centre_node": "Warp: held at the sphere's pole; jaxtex: x, y held, z on the pole",
            "rest_criterion": f"largest node speed < {args.rest_speed} m/s (Warp: its "
                              "velocities, checked every 25 steps, the run stops there; "
                              "jaxtex: BDF1 |x_k - x_(k-1)|/dt of the last step)",
            "fold_metric": "jaxtex.metrics.wrinkle_metrics, mould jaxtex.mold.sphere",
        },
        "warp": _jsonable(w),
        "warp_max_speed_history": w["history"],
        "jaxtex": _jsonable(j),
        "time_ratio_warp_over_jaxtex": ratio,
        "both_at_rest": bool(w.get("at_rest")) and bool(j.get("at_rest")),
        "machine": {
            "cpu_count": os.cpu_count(), "platform": platform.platform(),
            "python": platform.python_version(),
            "load_average_start": load0, "load_average_end": os.getloadavg(),
            "note": "2-core CPU shared with other developers' processes during the run; "
                    "wall times are indicative",
            "run_note": args.note,
        },
        "date_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
    }
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(out, indent=2, default=float))
    states = {"triangles": tris}
    if "positions" in w:
        states["warp_positions"] = w["positions"]
        states["warp_json"] = json.dumps(_jsonable(w), default=float)
    if "positions" in j:
        states["jaxtex_positions"] = j["positions"]
        states["jaxtex_json"] = json.dumps(_jsonable(j), default=float)
    np.savez_compressed(args.out.with_suffix(".npz"), **states)
    png = args.out.with_suffix(".png")
    _plot(results, png, R, -R + args.stroke)

    rows = [("solve wall time (s)", "seconds", "{:.2f}"),
            ("compile / warm-up (s)", "compile_seconds", "{:.2f}"),
            ("time steps", "steps", "{}"),
            ("simulated time (s)", "sim_time_s", "{:.2f}"),
            ("final max node speed (m/s)", "max_speed_m_s", "{:.4f}"),
            ("final median node speed (m/s)", "median_speed_m_s", "{:.4f}"),
            (f"at rest (< {args.rest_speed} m/s)", "at_rest", "{}"),
            ("fold count", ("folds", "fold_count"), "{}"),
            ("max fold amplitude (mm)", ("folds", "max_fold_amplitude_m"), "{:.2f}", 1e3),
            ("max penetration (mm)", "max_penetration_m", "{:.3f}", 1e3),
            ("self-intersecting triangle pairs",
             ("folds", "self_intersecting_triangle_pairs"), "{}")]
    print(f"sheet {args.side} m, {len(tris)} triangles, sphere R = {R} m")
    print(f"{'':30s}{'jaxtex':>14s}{'Warp VBD':>14s}")
    for row in rows:
        label, key, fmt = row[:3]
        scale = row[3] if len(row) > 3 else 1.0
        cells = []
        for d in (j, w):
            v = d.get(key[0], {}).get(key[1]) if isinstance(key, tuple) else d.get(key)
            if isinstance(v, float):
                v = v * scale
            cells.append(fmt.format(v) if v is not None else "-")
        print(f"{label:30s}{cells[0]:>14s}{cells[1]:>14s}")
    print(f"time ratio Warp/jaxtex: {ratio:.2f}" if ratio else
          f"time ratio: n/a (jaxtex: {j.get('status')})")
    print(f"wrote {args.out}, {png} and {args.out.with_suffix('.npz')}")
    return out


if __name__ == "__main__":
    main()
