"""Benchmark: the drape diagnosis' adjoint screen (jaxtex/gap/drape_screen.py) against
central differences across solves, where the drape is smooth in the effect and where
it is not.

1. **smooth**: a 60 mm drape (punch 30 mm, 10 mm stroke, 3 mm elements) with tool
   friction 0.2 and gravity, experiment physics: d chi2 / dz of friction and gravity by
   the screen (one forward, one adjoint) and by central differences of chi2 across
   solves (the features frozen the same way);
2. **frictionless**: the drape self-test's setup (300 mm, no friction or gravity stated,
   10 mm, seed 0): the screen's d chi2 / dz of every effect, and one-sided secants of
   chi2 in mu for steps 1e-4, 1e-3 and 1e-2 with the largest node move each causes.

chi2 is taken against a synthetic centre (the member's own features plus a seeded
offset of one spread), with a diagonal spread of 1 mm (lengths) and 0.5 folds per turn.
Prints a table and writes benchmarks/results/adjoint_screen.json.

    python benchmarks/bench_adjoint_screen.py
"""

from __future__ import annotations

import dataclasses
import json
import os
import sys
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def _chi2_of(f, v, L, centre):
    import jax.numpy as jnp
    import numpy as np

    def chi2(x):
        r = np.asarray(f(jnp.asarray(x)))[v] - centre
        w = np.linalg.solve(L, np.where(np.isfinite(r), r, 0.0))
        return float(w @ w)
    return chi2


def _setup(dm, effects, grid_kw):
    import numpy as np

    from jaxtex.gap.drape_features import feature_grid, feature_layout, mesh_cloud
    from jaxtex.gap.drape_screen import feature_function, screen_scene
    from jaxtex.metrics.outline import outline_by_azimuth
    from jaxtex.scenes.drape import DrapeOptions, solve_drape

    sc = screen_scene(dm, 0, effects)
    x0 = solve_drape(sc, DrapeOptions(progress=False)).final
    tris = np.asarray(sc.mesh.tris)
    _, r_out = outline_by_azimuth(mesh_cloud(x0, tris).points, 36)
    grid = feature_grid(dm.mold, dm.side_m, float(np.nanmedian(r_out)), **grid_kw)
    f0, f = feature_function(x0, tris, grid, dm.mold)
    v = np.isfinite(f0)
    unit = np.array(feature_layout(grid, r_out).unit)[v]
    L = np.diag(np.where(unit == "m", 1e-3, 0.5))
    centre = f0[v] + L @ np.random.default_rng(0).standard_normal(v.sum())
    return sc, x0, grid, f, v, L, centre


def main() -> None:
    sys.path.insert(0, ROOT)
    import equinox as eqx
    import jax.numpy as jnp
    import numpy as np

    from jaxtex.gap.drape import DrapeModel
    from jaxtex.gap.drape_screen import adjoint_screen
    from jaxtex.gap.selftest_drape import generator_model
    from jaxtex.parallel import deterministic_blas
    from jaxtex.scenes.drape import DrapeOptions, solve_drape

    deterministic_blas()
    out = {"machine": "2-core CPU shared with other work (loaded)"}
    fab = {"a1111": 8559.0, "a2222": 8559.0, "a1212": 311.2, "a1122": 14.2,
           "d11": 5e-6, "d22": 5e-6, "areal_density": 0.08}
    # 1. smooth in the parameters
    dm = DrapeModel(fabric=fab, mold_dims=(0.03, 0.031, 0.003, 0.01, 0.0), side_m=0.06,
                    element_m=0.003, gravity=9.81, tool_friction=0.2, physics="experiment")
    effects = ("tool_friction", "gravity")
    sc, x0, grid, f, v, L, centre = _setup(dm, effects, {"ring_m": 0.003})
    t0 = time.perf_counter()
    scr = adjoint_screen(dm, 0, grid, v, L, centre, effects)
    t_screen = time.perf_counter() - t0
    chi2 = _chi2_of(f, v, L, centre)
    rows = []
    for name, key, path, h, scale in (
            ("tool_friction", "mu", lambda s: s.process.tool_friction, 1e-3, 0.2),
            ("gravity", "g", lambda s: s.process.gravity_m_per_s2, 1e-2, 9.81)):
        p0 = float(path(sc))
        cp, cm = (chi2(solve_drape(eqx.tree_at(path, sc, jnp.asarray(p0 + d)),
                                   DrapeOptions(progress=False)).final) for d in (h, -h))
        fd = (cp - cm) / (2 * h) * scale
        ad = scr["effects"][name][key]
        rows.append({"effect": name, "adjoint": ad, "central_difference": fd,
                     "relative_error": abs(ad - fd) / abs(fd), "step": h})
    out["smooth"] = {"setup": "60 mm square, punch 30 mm, 10 mm stroke, 3 mm elements, "
                     "tool friction 0.2, gravity 9.81, experiment physics",
                     "rows": rows, "screen_seconds": t_screen, "chi2": scr["chi2"]}
    # 2. the frictionless, weightless self-test setup
    dm = dataclasses.replace(generator_model(), element_m=0.01)
    all_fx = ("tool_friction", "gravity", "cut_rotation", "placement_offset", "anisotropy")
    sc, x0, grid, f, v, L, centre = _setup(dm, all_fx, {})
    t0 = time.perf_counter()
    scr = adjoint_screen(dm, 0, grid, v, L, centre, all_fx)
    t_screen = time.perf_counter() - t0
    chi2 = _chi2_of(f, v, L, centre)
    c0 = chi2(x0)
    secants = []
    for mu in (1e-4, 1e-3, 1e-2):
        x1 = solve_drape(eqx.tree_at(lambda s: s.process.tool_friction, sc, jnp.asarray(mu)),
                         DrapeOptions(progress=False)).final
        secants.append({"mu": mu, "secant_dchi2_dz": (chi2(x1) - c0) / mu * 0.2,
                        "max_node_move_mm": 1e3 * float(np.abs(x1 - x0).max())})
    out["frictionless"] = {"setup": "the drape self-test's setup (300 mm, punch 100 mm, "
                           "50 mm stroke, no friction or gravity stated), 10 mm, seed 0",
                           "screen": scr, "screen_seconds": t_screen,
                           "friction_secants": secants}
    print(f"{'case':14s} {'effect':14s} {'adjoint':>12s} {'difference':>12s} {'rel err':>8s}")
    for r in out["smooth"]["rows"]:
        print(f"{'smooth':14s} {r['effect']:14s} {r['adjoint']:12.4g} "
              f"{r['central_difference']:12.4g} {r['relative_error']:8.2e}")
    for e, g in scr["effects"].items():
        lr = scr["linear_range_z"][e]
        print(f"{'frictionless':14s} {e:14s} {list(g.values())[0]:12.4g} (linear range z "
              f"{'-' if lr is None else f'{lr:.2g}'})")
    for s in secants:
        print(f"{'frictionless':14s} mu step {s['mu']:<8g} secant {s['secant_dchi2_dz']:10.4g}"
              f", largest node move {s['max_node_move_mm']:.1f} mm")
    path = os.path.join(ROOT, "benchmarks", "results", "adjoint_screen.json")
    with open(path, "w") as fh:
        json.dump(out, fh, indent=1, default=lambda o: None)
    print(f"-> {path}")


if __name__ == "__main__":
    main()
