"""Where a drape's Newton iterations go: one drape of ``jaxtex drape --sample A``
(experiment preset by default) with a per-iteration record (residual, step length,
Hessian kind, wall time between iterations), summarised per Newton solve (accepted and
failed attempts alike).

    python benchmarks/bench_newton_trace.py --tag NAME [drape options, e.g. --element 10mm]

Appends a record to benchmarks/results/newton_trace.json: solve time, iterations
(accepted steps and all solves), the median and mean time per iteration, and per solve
its iterations, projected iterations and residuals.
"""

from __future__ import annotations

import argparse
import json
import os
import time

HERE = os.path.dirname(os.path.abspath(__file__))
OUT = os.path.join(HERE, "results", "newton_trace.json")


def split_solves(rec: list[dict]) -> list[list[dict]]:
    """Per-iteration records (``it`` counts from 1 in every Newton solve) split by solve."""
    solves, cur = [], []
    for r in rec:
        if r["it"] == 1 and cur:
            solves.append(cur)
            cur = []
        cur.append(r)
    return solves + [cur]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--tag", required=True)
    ap.add_argument("--note", default="")
    a, rest = ap.parse_known_args()
    import numpy as np

    from jaxtex.cli import build_parser
    from jaxtex.cli.drape import scene_inputs
    from jaxtex.scenes.drape import DrapeOptions, drape_scene, solve_drape

    argv = ["drape", "--sample", "A", "--element", "10mm", "--out", "unused"] + rest
    d = scene_inputs(build_parser().parse_args(argv))
    scene = drape_scene(d["fabric"], d["process"], d["mold"], **d["scene_kw"])
    rec, last = [], {"t": time.perf_counter()}

    def cb(info):
        now = time.perf_counter()
        rec.append(dict(it=info["iteration"], r=float(info["residual"]),
                        alpha=float(info["alpha"]), kind=info["kind"], dt=now - last["t"]))
        last["t"] = now

    load0 = os.getloadavg()
    res = solve_drape(scene, DrapeOptions(progress=False, newton_callback=cb))
    solves = split_solves(rec)
    dts = np.array([r["dt"] for r in rec])
    entry = dict(
        tag=a.tag, note=a.note, argv=argv, status=res.status, loadavg_start=load0,
        loadavg_end=os.getloadavg(), solve_s=res.timings["solve_s"],
        accepted_iterations=int(sum(s["newton_iterations"] for s in res.step_stats)),
        all_iterations=len(rec), median_ms_per_iteration=1e3 * float(np.median(dts)),
        mean_ms_per_iteration=1e3 * float(np.mean(dts)),
        steps=[dict(stage=s["stage"], t=s["t"], iterations=s["newton_iterations"],
                    cutbacks=s["cutbacks"]) for s in res.step_stats],
        solves=[dict(iterations=len(s), projected=sum(q["kind"] == "projected" for q in s),
                     residual_first=s[0]["r"], residual_last=s[-1]["r"]) for s in solves])
    doc = json.load(open(OUT)) if os.path.exists(OUT) else {"what": __doc__.splitlines()[0],
                                                              "runs": []}
    doc["runs"].append(entry)
    with open(OUT, "w") as fh:
        json.dump(doc, fh, indent=1)
    print(f"{a.tag}: {res.status}, solve {entry['solve_s']:.1f} s, {entry['all_iterations']} "
          f"iterations ({entry['accepted_iterations']} accepted), "
          f"{entry['median_ms_per_iteration']:.1f} ms per iteration (median)")


if __name__ == "__main__":
    main()
