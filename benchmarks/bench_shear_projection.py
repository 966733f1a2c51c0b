"""Cost of the shear law's projected element Hessian on sample A's 10 mm experiment
drape (4050 triangles, one state of an experiment drape): the 9 x 9 eigen-projection of
the node-space Hessian (the path before the closed form), the 6 x 6 eigen-projection in
the tangent space, and the closed form of
:func:`jaxtex.sheet.shear_law.angle_frame_abs_hessian` assembled from 3 x 3 blocks (the
solver's path), with the exact Hessian (also closed-form blocks) for scale. One process,
each kernel compiled first, median of 20 calls; how far each projection is from the 9 x 9 one.

    python benchmarks/bench_shear_projection.py [--state benchmarks/runs/.../states.npz]

Writes benchmarks/results/shear_law_projection.json.
"""

from __future__ import annotations

import argparse
import json
import os
import time

HERE = os.path.dirname(os.path.abspath(__file__))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--state", default=None, help="states.npz of an A 10 mm drape (else the "
                    "flat start sheared by 20 deg with a 1 mm random field)")
    ap.add_argument("--repeats", type=int, default=20)
    a = ap.parse_args()
    import jax
    import jax.numpy as jnp
    import numpy as np

    from jaxtex.cli import build_parser
    from jaxtex.cli.drape import scene_inputs
    from jaxtex.scenes.drape import drape_scene, scene_params
    from jaxtex.sheet.shear_law import (
        _shear_law_hessian,
        _shear_law_psd_hessian,
        shear_law_term,
        tangent_space_hessian,
    )
    from jaxtex.solve.sparse import _project_psd

    d = scene_inputs(build_parser().parse_args(["drape", "--sample", "A", "--element",
                                                "10mm", "--out", "unused"]))
    scene = drape_scene(d["fabric"], d["process"], d["mold"], **d["scene_kw"])
    p = scene_params(scene)
    if a.state:
        x = np.load(a.state)["states"][-1]
        src = a.state
    else:
        X = np.asarray(scene.mesh.reference_positions())
        x = X + np.c_[np.tan(np.radians(20)) * X[:, 1], 0 * X[:, 1], 0 * X[:, 1]]
        x = x + 1e-3 * np.random.default_rng(0).standard_normal(x.shape)
        src = "flat start sheared 20 deg + 1 mm noise"
    term = shear_law_term(scene.mesh)
    xl = jnp.asarray(x)[term.conn]
    vm = dict(in_axes=(0, 0, None, None))

    def tangent6(xe, de, q, _):
        K, Ha = tangent_space_hessian(xe, de, q)
        ev, V = jnp.linalg.eigh(Ha)
        return K @ ((V * jnp.abs(ev)) @ V.T) @ K.T

    kernels = {
        "exact (closed-form blocks, no projection)": jax.jit(lambda y: jax.vmap(
            _shear_law_hessian, **vm)(y, term.data, p, None)),
        "eigh 9x9 of the node-space Hessian": jax.jit(lambda y: _project_psd(jax.vmap(
            _shear_law_hessian, **vm)(y, term.data, p, None).reshape(-1, 9, 9))),
        "eigh 6x6 in the tangent space": jax.jit(lambda y: jax.vmap(tangent6, **vm)(
            y, term.data, p, None)),
        "projected, closed-form blocks (the solver)": jax.jit(lambda y: jax.vmap(
            _shear_law_psd_hessian, **vm)(y, term.data, p, None)),
    }
    rows, out = [], {}
    for name, f in kernels.items():
        out[name] = np.asarray(f(xl)).reshape(-1, 9, 9)
        ts = []
        for _ in range(a.repeats):
            t = time.perf_counter()
            f(xl).block_until_ready()
            ts.append(time.perf_counter() - t)
        rows.append(dict(kernel=name, median_ms=1e3 * float(np.median(ts))))
    ref = out["eigh 9x9 of the node-space Hessian"]
    for r in rows:
        r["rel_diff_to_eigh9"] = float(np.linalg.norm(out[r["kernel"]] - ref)
                                       / np.linalg.norm(ref))
        r["min_eigenvalue_rel"] = float(np.min(np.linalg.eigvalsh(out[r["kernel"]]))
                                        / np.abs(ref).max())
    base = rows[1]["median_ms"]
    print(f"{'kernel':40s} {'ms':>8s} {'x faster':>9s} {'rel diff':>9s} {'min eig':>9s}")
    for r in rows:
        r["speedup_vs_eigh9"] = base / r["median_ms"]
        print(f"{r['kernel']:40s} {r['median_ms']:8.2f} {r['speedup_vs_eigh9']:9.2f} "
              f"{r['rel_diff_to_eigh9']:9.1e} {r['min_eigenvalue_rel']:9.1e}")
    os.makedirs(os.path.join(HERE, "results"), exist_ok=True)
    with open(os.path.join(HERE, "results", "shear_law_projection.json"), "w") as fh:
        json.dump(dict(what=__doc__.splitlines()[0], state=src, triangles=int(xl.shape[0]),
                       loadavg=os.getloadavg(), rows=rows), fh, indent=1)


if __name__ == "__main__":
    main()
