"""The preprint's design studies (`jaxtex study`, optimize/studies.py) and its published
trends, checked on ensembles (issue 12):

1. ``shear``: lower shear stiffness lowers the fold amplitude (the preprint shows it on
   the sphere: ``sphere`` below; checked here on the punch and die at cut angle 0);
2. ``bending``: higher bending stiffness gives fewer, larger folds (fold count falls,
   the largest fold amplitude rises; between the first and the last bending factor);
3. ``shear`` at the reference a1212/a1111 = 3/1000: the cut angle turns the fold pattern
   with the yarns (the 4-fold orientation of the flange follows the cut angle);
4. ``inclusions``: more inclusions lead to one dominant fold (the largest fold's share of
   the flange spectrum power rises) -- measured and reported, the direction is not
   checked;
5. ``sphere`` (the sheet draped over a rigid sphere, ``jaxtex drape --mold sphere``):
   lower shear stiffness lowers the fold amplitude and gives fewer folds;
   ``sphere-bending``: higher bending stiffness gives fewer, larger folds;
6. ``anisotropy`` (a1111/a2222 x cut angle; the preprint states no trend): at
   a1111/a2222 = 4 the cut angle turns the flange's 2-fold pattern with the yarns (the
   square blank is 4-fold and cannot make one), and the fold count and largest fold
   against the ratio at cut 0 are reported.

    python benchmarks/bench_studies.py --studies sphere,sphere-bending --seeds 3

    python benchmarks/bench_studies.py [--studies bending,shear,inclusions]
        [--seeds 3] [--element 10mm] [--workers 1] [--runs DIR] [--inclusions 0,1,2,3]

The member drapes run (resumably) in ``--runs`` (default benchmarks/runs/studies/<name>,
not kept in git: states and pictures of every member); each study's study.json and
study.png are copied to benchmarks/results/studies/<name>.{json,png}, and the trend
verdicts, with their numbers, go to benchmarks/results/studies/trends.json (each trend
is reported whichever way it comes out: a trend is "holds" when the ensemble means move
the published way by more than twice their combined standard error, "reversed" when they
move the other way by as much, else "not resolved").
"""

from __future__ import annotations

import argparse
import json
import math
import os
import shutil
import time

HERE = os.path.dirname(os.path.abspath(__file__))
# the shear study at the reference ratio only: the cut-angle trend
SUBSETS = {"shear": {"shear-ratio": [3e-3, 3e-4]}}


def _stat(report, label_key, metric):
    """[(axis value, mean, se)] of ``metric`` over the cells (first axis)."""
    out = []
    for c in report["cells"]:
        st = c["statistics"][metric]
        out.append((c["cell"][label_key], st["mean"], st.get("se") or 0.0))
    return out


def _verdict(a, b, sign: int) -> str:
    """'holds' if (b - a) * sign > 2 * combined se, 'reversed' if < -2 se, else 'not
    resolved' (a, b: (value, mean, se))."""
    if a[1] is None or b[1] is None:
        return "not resolved"
    d, se = (b[1] - a[1]) * sign, math.hypot(a[2], b[2])
    return "holds" if d > 2 * se else ("reversed" if d < -2 * se else "not resolved")


def _change_in_se(a, b) -> float | None:
    """(b - a) in combined standard errors (a, b: (value, mean, se)); None if undefined."""
    if a[1] is None or b[1] is None:
        return None
    se = math.hypot(a[2], b[2])
    return (b[1] - a[1]) / se if se > 0 else None


def _turn_row(report, key, value, metric, period, trend, study) -> dict:
    """Trend row: does the pattern orientation ``metric`` (period ``period`` deg) turn by
    the cut angle, relative to cut 0, in the cells with ``key`` = ``value``? "holds" when
    every cut's turn is within 10 deg of the cut angle."""
    o = [(c["cell"]["cut-angle"], c["statistics"][metric]["mean"],
          c["statistics"][metric]["sd"]) for c in report["cells"] if c["cell"][key] == value]
    half = period / 2.0
    # the turn of the pattern relative to the 0 deg cut, folded into [-half, half)
    turn = [(v, None if m is None or o[0][1] is None else
             (m - o[0][1] + half) % period - half, sd) for v, m, sd in o]
    err = [abs(t - v) for v, t, _ in turn[1:] if t is not None]
    return {"trend": trend, "study": study, "metric": f"{metric} relative to cut 0",
            "by_value": turn, "max_abs_error_deg": max(err) if err else None,
            "verdict": ("holds" if err and max(err) < 10.0 else "not resolved")}


def trends(reports: dict) -> list[dict]:
    rows = []
    if "shear" in reports:
        s = _stat(reports["shear"], "shear-ratio", "max_fold_amplitude_m")
        cut0 = [v for v, c in zip(s, reports["shear"]["cells"], strict=True)
                if c["cell"]["cut-angle"] == 0]
        rows.append({"trend": "lower shear stiffness lowers fold amplitude (punch and die, "
                     "cut 0)", "study": "shear", "metric": "max_fold_amplitude_m",
                     "by_value": cut0, "verdict": _verdict(cut0[0], cut0[-1], -1)})
    if "bending" in reports:
        # the engineer's counts (defined for every cell; the flange spectrum needs rings
        # the material covers all the way round, which the stiffest sheet does not)
        r = reports["bending"]
        n = _stat(r, "bending-scale", "fold_count")
        a = _stat(r, "bending-scale", "max_fold_amplitude_m")
        rows.append({"trend": "higher bending stiffness gives fewer folds", "study": "bending",
                     "metric": "fold_count", "by_value": n,
                     "verdict": _verdict(n[0], n[-1], -1)})
        rows.append({"trend": "higher bending stiffness gives larger folds",
                     "study": "bending", "metric": "max_fold_amplitude_m",
                     "by_value": a, "verdict": _verdict(a[0], a[-1], +1)})
    if "shear" in reports:
        rows.append(_turn_row(reports["shear"], "shear-ratio", 3e-3, "fold_orientation_deg",
                              90.0, "the cut angle turns the fold pattern with the yarns",
                              "shear (a1212/a1111 = 3/1000)"))
    if "anisotropy" in reports:
        r = reports["anisotropy"]
        # the 2-fold part: the square blank has none, the anisotropic yarns make it
        rows.append(_turn_row(r, "anisotropy", 4.0, "fold_orientation_2_deg", 180.0,
                              "the cut angle turns the 2-fold pattern of an anisotropic "
                              "sheet with the yarns", "anisotropy (a1111/a2222 = 4)"))
        for metric in ("fold_count", "max_fold_amplitude_m"):
            v = [t for t, c in zip(_stat(r, "anisotropy", metric), r["cells"], strict=True)
                 if c["cell"]["cut-angle"] == 0]
            rows.append({"trend": f"anisotropy a1111/a2222 and the folds (reported: {metric} "
                         "at cut 0)", "study": "anisotropy", "metric": metric,
                         "by_value": v, "verdict": "reported",
                         "change_in_se": _change_in_se(v[0], v[-1])})
    if "sphere" in reports:
        s = _stat(reports["sphere"], "shear-ratio", "max_fold_amplitude_m")
        rows.append({"trend": "lower shear stiffness lowers fold amplitude (over a sphere)",
                     "study": "sphere", "metric": "max_fold_amplitude_m", "by_value": s,
                     "verdict": _verdict(s[0], s[-1], -1)})
        n = _stat(reports["sphere"], "shear-ratio", "fold_count")
        rows.append({"trend": "lower shear stiffness gives fewer folds (over a sphere)",
                     "study": "sphere", "metric": "fold_count", "by_value": n,
                     "verdict": _verdict(n[0], n[-1], -1)})
    if "sphere-bending" in reports:
        r = reports["sphere-bending"]
        n = _stat(r, "bending-scale", "fold_count")
        a = _stat(r, "bending-scale", "max_fold_amplitude_m")
        rows.append({"trend": "higher bending stiffness gives fewer folds (over a sphere)",
                     "study": "sphere-bending", "metric": "fold_count", "by_value": n,
                     "verdict": _verdict(n[0], n[-1], -1)})
        rows.append({"trend": "higher bending stiffness gives larger folds (over a sphere)",
                     "study": "sphere-bending", "metric": "max_fold_amplitude_m",
                     "by_value": a, "verdict": _verdict(a[0], a[-1], +1)})
    if "inclusions" in reports:
        a = _stat(reports["inclusions"], "inclusions", "max_fold_amplitude_m")
        rows.append({"trend": "more inclusions lead to one dominant fold (reported: the "
                     "largest fold amplitude by number of inclusions)",
                     "study": "inclusions", "metric": "max_fold_amplitude_m", "by_value": a,
                     "verdict": "reported"})
    return rows


def main(argv=None) -> int:
    from optimize.studies import STUDIES, run_study, study_table

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--studies", default="bending,shear,inclusions")
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--element", default="10mm")
    ap.add_argument("--workers", type=int, default=1)
    ap.add_argument("--runs", default=os.path.join(HERE, "runs", "studies"))
    ap.add_argument("--inclusions", default="0,1,2,3",
                    help="inclusion counts of the inclusions study (default 0,1,2,3)")
    a = ap.parse_args(argv)
    SUBSETS["inclusions"] = {"inclusions": [int(v) for v in a.inclusions.split(",")]}
    res_dir = os.path.join(HERE, "results", "studies")
    os.makedirs(res_dir, exist_ok=True)
    reports, timing = {}, {}
    for name in a.studies.split(","):
        if name not in STUDIES:
            raise SystemExit(f"--studies: {name!r} is not one of {', '.join(STUDIES)}")
        t0 = time.perf_counter()
        rep = run_study(name, os.path.join(a.runs, name), seeds=a.seeds,
                        options={"element": a.element}, axes=SUBSETS.get(name),
                        workers=a.workers)
        if rep["ran"]:  # a run that only resumed finished members keeps the old timing
            timing[name] = {"wall_seconds": time.perf_counter() - t0, "ran": rep["ran"],
                            "workers": a.workers, "member_seconds": rep["member_seconds"]}
        reports[name] = rep
        hdr, rows = study_table(rep)
        print(f"\nstudy {name} ({rep['seeds']} seeds, {rep['member_seconds']:.0f} s of "
              "member solves)")
        print(" | ".join(hdr))
        for r in rows:
            print(" | ".join("-" if v is None else str(v) for v in r))
        shutil.copy(os.path.join(a.runs, name, "study.json"),
                    os.path.join(res_dir, f"{name}.json"))
        png = os.path.join(a.runs, name, "study.png")
        if os.path.exists(png):
            shutil.copy(png, os.path.join(res_dir, f"{name}.png"))
    tr = trends(reports)
    print()
    for t in tr:
        print(f"{t['verdict']:>13}: {t['trend']}")
    path = os.path.join(res_dir, "trends.json")
    old, old_seconds, prev = {}, {}, {}
    if os.path.exists(path):
        with open(path) as fh:
            prev = json.load(fh)
        old = {t["study"] + "|" + t["metric"]: t for t in prev.get("trends", [])}
        old_seconds = prev.get("seconds", {})
    for t in tr:  # a merged file holds runs of different sizes: each trend says its own
        t.update(element=a.element, seeds=a.seeds,
                 side=reports[t["study"].split(" ")[0]]["options"].get("side"))
    merged = {**old, **{t["study"] + "|" + t["metric"]: t for t in tr}}
    with open(path, "w") as fh:
        # the top level keeps the first run's size; a trend with its own says its own
        json.dump({"element": prev.get("element", a.element) if old else a.element,
                   "seeds": prev.get("seeds", a.seeds) if old else a.seeds,
                   "seconds": {**old_seconds, **timing},
                   "trends": list(merged.values()),
                   "machine": "2-core CPU shared with other jobs (timings are loaded)"},
                  fh, indent=1)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
