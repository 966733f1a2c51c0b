"""Recount the fold statistics of a finished ``jaxtex ensemble`` with the current metrics.

    python benchmarks/recount_ensemble.py DIR [--out JSON]

Reads DIR/ensemble.json and every completed member's final state (DIR/seed_NNNN/
states.npz), recomputes the member metrics of :mod:`optimize.ensemble` (fold counts and
amplitude by :func:`jaxtex.metrics.wrinkle_metrics` at the member's element size, the
fold spectrum by :func:`optimize.ensemble.member_spectrum`) and writes the ensemble
report again (default DIR/ensemble.json) with ``recounted`` and, per member, the
counts its drape's summary.json had (``summary_fold_count``, ...). For results that a
change of the counting code made stale without changing any drape.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

import jaxtex  # noqa: F401  (x64)
from jaxtex.cli import build_parser
from jaxtex.cli.drape import scene_inputs
from jaxtex.io.states import load_states
from jaxtex.metrics import wrinkle_metrics
from optimize.ensemble import METRICS, SUMMARY_KEYS, member_spectrum, statistics
from optimize.sweep import drape_argv, write_json_atomic


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("dir")
    ap.add_argument("--out", default=None)
    a = ap.parse_args()
    root = Path(a.dir)
    rep = json.loads((root / "ensemble.json").read_text())
    for m in rep["members"]:
        if m["status"] != "completed":
            continue
        folder = root / m["folder"]
        args = build_parser().parse_args(["drape", *drape_argv(
            {**rep["options"], "seed": m["seed"]}), "--out", str(folder)])
        mold = scene_inputs(args)["mold"]
        st = load_states(folder / "states.npz")
        summary = json.loads((folder / "summary.json").read_text())
        w = wrinkle_metrics(np.asarray(st["states"][-1]), mold, t=float(st["loads"][-1]),
                            element_m=summary["element_m"])
        for k in SUMMARY_KEYS:
            m[f"summary_{k}"] = summary.get(k)
            m[k] = w[k]
        m.update({k: v for k, v in member_spectrum(str(folder), args).items()
                  if k in METRICS})
    done = [m for m in rep["members"] if m["status"] == "completed"]
    rep["statistics"] = {k: statistics([m[k] for m in done]) for k in METRICS}
    rep["recounted"] = True
    out = Path(a.out) if a.out else root / "ensemble.json"
    write_json_atomic(out, rep)
    for k, s in rep["statistics"].items():
        print(f"{k:32s} n={s['n']} mean={s['mean']} se={s['se']}")
    print(f"-> {out}")


if __name__ == "__main__":
    main()
