"""Why the twills B and F turn on the die in the experiment physics (issue 10: the sheet
may not rotate about the mould axis by more than 1 deg; A turns -0.02 deg, B 1.20, F
1.82 in benchmarks/results/presets.json).

Hypothesis: the turn is the twill's chirality, not a free rigid rotation. A 2/2 twill's
unit cell is not mirror symmetric: its homogenised bending-twist couplings D16, D26 are
-1.4 % (B) / -0.8 % (F) of D11, D22 and its membrane A16 / A66 is ~1e-3; the plain
weave A has none (1e-14). A bent twill twists, so folds lean one way round the axis.

Test (one sample, one imperfection seed, the drape of `jaxtex drape --sample S` in the
experiment preset): the same scene solved with (1) its couplings as homogenised, (2)
A16 = A26 = D16 = D26 = 0 (an achiral twill), (3) the couplings negated (the mirror
twill, an S twill for a Z twill). If chirality drives the turn, (2) turns by about as
little as the plain weave and (3) turns the other way.

    python benchmarks/bench_twill_rotation.py [--sample B] [--element 10mm]
        [--variants nominal,achiral,mirror] [--side 250mm --stroke 50mm] [--seeds 0-7]

One imperfection seed decides little: the turn varies from seed to seed by more than
the chirality could explain (the 8-seed experiment ensembles). ``--seeds a-b`` runs
each variant for those seeds and reports the mean turn and its standard error per
variant; the nominal variant equals ``jaxtex drape --seed k``, so an ensemble's members
can stand for it.

Resumable: each variant's record is written to
benchmarks/results/twill_rotation/<sample>_<variant>.json when done; the table and
benchmarks/results/twill_rotation.json are rewritten at the end.
"""

from __future__ import annotations

import argparse
import json
import os
import time

HERE = os.path.dirname(os.path.abspath(__file__))
VARIANTS = {"nominal": 1.0, "achiral": 0.0, "mirror": -1.0}


def couplings_scaled(scene, factor: float):
    """The scene with its A16, A26, D16, D26 (every element) times ``factor``."""
    import equinox as eqx
    import jax.numpy as jnp

    m = jnp.ones((3, 3)).at[0, 2].set(factor).at[2, 0].set(factor)
    m = m.at[1, 2].set(factor).at[2, 1].set(factor)
    mat = scene.material
    mat = eqx.tree_at(lambda q: (q.A, q.D), mat, (mat.A * m[None], mat.D * m[None]))
    return eqx.tree_at(lambda s: s.material, scene, mat)


def run_variant(sample: str, element: str, variant: str, extra=()) -> dict:
    import numpy as np

    from jaxtex.cli import build_parser
    from jaxtex.cli.drape import scene_inputs
    from jaxtex.metrics import wrinkle_metrics
    from jaxtex.metrics.outline import median_azimuth_change_deg, plan_rotation_deg
    from jaxtex.scenes.drape import DrapeOptions, drape_scene, solve_drape

    args = build_parser().parse_args(["drape", "--sample", sample, "--element", element,
                                       "--out", "unused", *extra])
    d = scene_inputs(args)
    scene = couplings_scaled(drape_scene(d["fabric"], d["process"], d["mold"],
                                         **d["scene_kw"]), VARIANTS[variant])
    A, D = np.asarray(scene.material.A[0]), np.asarray(scene.material.D[0])
    # with the unit cell's shear law the membrane's a1212 is 0: the law carries the shear
    law = scene.material.shear_law
    a66 = float(A[2, 2]) if law is None else float(np.ravel(np.asarray(law.a1212))[0])
    t0 = time.perf_counter()
    res = solve_drape(scene, DrapeOptions(progress=False))
    x, X0 = np.asarray(res.states[-1]), np.asarray(res.x0)
    w = wrinkle_metrics(x, res.mold, t=float(res.stroke_m[-1] / res.mold.stroke),
                        element_m=res.settings["h_m"])
    return {"sample": sample, "variant": variant, "coupling_factor": VARIANTS[variant],
            "A16_over_A66": float(A[0, 2] / a66), "D16_over_D11": float(D[0, 2] / D[0, 0]),
            "status": res.status, "seconds": time.perf_counter() - t0,
            "rotation_about_axis_deg": median_azimuth_change_deg(X0, x),
            "plan_rotation_least_squares_deg": plan_rotation_deg(X0, x),
            "fold_count": w["fold_count"], "max_fold_amplitude_m": w["max_fold_amplitude_m"]}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--sample", default="B")
    ap.add_argument("--element", default="10mm")
    ap.add_argument("--side", default=None, help="specimen side (default: the drape's)")
    ap.add_argument("--stroke", default=None, help="punch stroke (default: the drape's)")
    ap.add_argument("--variants", default="achiral,mirror,nominal")
    ap.add_argument("--seeds", default=None, help="seed range a-b (default: the drape's seed)")
    ap.add_argument("--out", default=os.path.join(HERE, "results"))
    a = ap.parse_args(argv)
    extra = [f for k in ("side", "stroke") if getattr(a, k) for f in (f"--{k}", getattr(a, k))]
    tag = "".join(f"_{getattr(a, k)}" for k in ("side", "stroke") if getattr(a, k))
    folder = os.path.join(a.out, "twill_rotation")
    os.makedirs(folder, exist_ok=True)
    if a.seeds:
        lo, _, hi = a.seeds.partition("-")
        seeds = list(range(int(lo), int(hi or lo) + 1))
    else:
        seeds = [None]
    rows = []
    for v in a.variants.split(","):
        if v not in VARIANTS:
            raise SystemExit(f"--variants: {v!r} is not one of {', '.join(VARIANTS)}")
        for k in seeds:
            sk = "" if k is None else f"_seed{k}"
            f = os.path.join(folder, f"{a.sample}{tag}_{v}{sk}.json")
            if not os.path.exists(f):
                print(f"{a.sample} {v}{sk} ...", flush=True)
                ex = extra + ([] if k is None else ["--seed", str(k)])
                rec = run_variant(a.sample, a.element, v, ex)
                rec.update(options=ex, seed=k)
                with open(f, "w") as fh:
                    json.dump(rec, fh, indent=1)
            with open(f) as fh:
                rows.append(json.load(fh))
    print(f"{'sample':>6} {'variant':>8} {'D16/D11':>9} {'rot deg':>8} {'lsq deg':>8} "
          f"{'folds':>5} {'s':>6}")
    for r in rows:
        print(f"{r['sample']:>6} {r['variant']:>8} {r['D16_over_D11']:>9.4f} "
              f"{r['rotation_about_axis_deg']:>8.2f} "
              f"{r['plan_rotation_least_squares_deg']:>8.2f} {r['fold_count']:>5} "
              f"{r['seconds']:>6.0f}")
    import numpy as np

    stats = {}
    for v in dict.fromkeys(r["variant"] for r in rows):
        rot = np.array([r["rotation_about_axis_deg"] for r in rows if r["variant"] == v])
        se = float(rot.std(ddof=1) / np.sqrt(rot.size)) if rot.size > 1 else None
        stats[v] = dict(n=int(rot.size), mean_deg=float(rot.mean()), se_deg=se)
        print(f"{v:>8}: turn {rot.mean():.2f} deg" + (f" +- {se:.2f} (n = {rot.size})"
                                                      if se is not None else ""))
    name = f"twill_rotation{tag}" + (f"_seeds{a.seeds}" if a.seeds else "")
    with open(os.path.join(a.out, f"{name}.json"), "w") as fh:
        json.dump({"element": a.element, "runs": rows, "statistics": stats, "machine":
                   "2-core CPU shared with other jobs (timings are loaded)"}, fh, indent=1)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
