"""Every Newton iteration of one drape of sample A (450 mm, 10 mm, experiment preset unless
options say otherwise): residual (N), step fraction alpha, Hessian kind, largest node
move (m), wall time, shift mu and energy per iteration, then per solve how many
iterations it took to reach residuals of 1, 1e-2, 1e-4 and 1e-6 N.

    python benchmarks/trace_newton_iterations.py --tag NAME [--scene-kw "{'friction_eps_m': 1e-3}"]
        [drape options, e.g. --tool-friction 0]

Appends the per-solve summary to benchmarks/results/newton_creep.json (the full trace
goes to benchmarks/runs/, which is not kept).
"""

from __future__ import annotations

import argparse
import ast
import json
import os
import time

HERE = os.path.dirname(os.path.abspath(__file__))
OUT = os.path.join(HERE, "results", "newton_creep.json")


def summarise(rec: list) -> list[dict]:
    """Per solve: iterations, iterations to reach residual thresholds, alpha counts."""
    from bench_newton_trace import split_solves

    out = []
    for s in split_solves(rec):
        res = [r["residual"] for r in s]

        def first(th, res=res):
            return next((i + 1 for i, v in enumerate(res) if v < th), None)

        out.append(dict(
            iterations=len(s), exact=sum(r["kind"] == "exact" for r in s),
            residual_first=res[0], residual_last=res[-1],
            **{f"to_{th:g}_N": first(th) for th in (1.0, 1e-2, 1e-4, 1e-6)},
            alpha_below_1=sum(r["alpha"] < 1 for r in s),
            alpha_above_1=sum(r["alpha"] > 1 for r in s)))
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--tag", required=True)
    ap.add_argument("--scene-kw", default="{}", help="extra drape_scene keywords (a dict)")
    a, rest = ap.parse_known_args()
    import numpy as np

    from jaxtex.cli import build_parser
    from jaxtex.cli.drape import scene_inputs
    from jaxtex.scenes.drape import DrapeOptions, drape_scene, solve_drape

    argv = ["drape", "--sample", "A", "--element", "10mm", "--out", "unused"] + rest
    d = scene_inputs(build_parser().parse_args(argv))
    kw = dict(d["scene_kw"], **ast.literal_eval(a.scene_kw))
    scene = drape_scene(d["fabric"], d["process"], d["mold"], **kw)
    rec, last = [], {"t": time.perf_counter(), "x": None}

    def cb(info):
        now = time.perf_counter()
        x = np.asarray(info["x"])
        moved = 0.0 if info["iteration"] == 1 or last["x"] is None else float(
            np.max(np.abs(x - last["x"])))
        rec.append(dict(it=info["iteration"], residual=float(info["residual"]),
                        alpha=float(info["alpha"]), kind=info["kind"], moved_m=moved,
                        dt_s=now - last["t"], mu=float(info["mu"]),
                        energy_J=float(info["energy"])))
        last.update(t=now, x=x.copy())

    res = solve_drape(scene, DrapeOptions(progress=False, newton_callback=cb))
    runs = os.path.join(HERE, "runs")
    os.makedirs(runs, exist_ok=True)
    with open(os.path.join(runs, f"newton_trace_{a.tag}.json"), "w") as fh:
        json.dump(rec, fh)
    entry = dict(tag=a.tag, argv=argv, scene_kw=a.scene_kw, status=res.status,
                 solve_s=res.timings["solve_s"], iterations=len(rec),
                 loadavg=os.getloadavg(), solves=summarise(rec))
    doc = json.load(open(OUT)) if os.path.exists(OUT) else {"runs": []}
    doc["runs"].append(entry)
    with open(OUT, "w") as fh:
        json.dump(doc, fh, indent=1)
    print(f"{a.tag}: {res.status}, {len(rec)} iterations, {entry['solve_s']:.1f} s")
    for s in entry["solves"]:
        print("  ", s)


if __name__ == "__main__":
    main()
