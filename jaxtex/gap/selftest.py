"""``jaxtex gap-selftest``: the diagnosis, run blind on shear-frame cases with a hidden effect.

**Generator** (:func:`synth_curve`, independent of the diagnosis' model code so that the
test is not an inverse crime): the yarn strains of the misaligned yarns are computed in
numpy from the frame kinematics, the force is the *finite-difference* derivative of the
energy over a fine travel grid (2001 points, interpolated to the samples), compaction is
the hard ramp 1/2 k max(gamma_y - onset, 0)^2 and clamp slip the hard min(F, F_lim)
(the diagnosis uses forward-mode derivatives and C-infinity smoothings of both), and every
specimen carries its own yarn-angle imperfection (normal, 0.5 deg sd, the generator's
seed). Only the unit-cell shear law W_law is shared: it is the physics, not the
discretisation.

**Cases** (seeded; ranges stated so that they can be judged): frame side 0.15-0.40 m,
fabric side 0.75-1.0 of it; fabric a1111 = a2222 in 4-20 kN/m, a1212 in 80-600 N/m,
a1122 1e-3 a1111, either a built-in preset's unit-cell law (A-G, with its locking) or
none (linear law); test to 45-62 deg. Hidden effect, one per case, drawn evenly among
none (the controls), ``misalignment`` (|angle| 0.3-6 deg, random sign: careful clamping
leaves well under 1 deg, a sloppy one several), ``compaction`` (onset 25-55 deg,
stiffness log-uniform 5-3000 N/m per rad^2, from negligible to several times a1212) and
``clamp_slip`` (limit 0.35-1.05 of the nominal curve's maximum: above 1 it never
slips). The low ends are meant to be inside the spread (not identifiable).
Artefacts: load-cell noise (normal, 0.3-2 % of the maximum force), 150-500 samples
unevenly spaced in travel (a random density profile). Each case has a sibling (the
same fabric, frame and hidden effect; its own imperfection, noise and sampling) used
as its ``--holdout``.

**Identifiable** (known to the generator): the planted effect moves the noise-free curve
beyond the nominal spread by enough to be named
(:func:`jaxtex.gap.shear.planted_identifiable`: d^2 of the shift between the specimen as
tested, with its own yarn-angle error, and the same specimen without the effect, for
the case's noise level and sampling, and the Occam factor at the planted parameters):
the rule the diagnosis applies to its candidates. (A planted 1.5 deg misalignment on a
specimen whose own error is -0.8 deg leaves a 0.7 deg specimen: not identifiable.) For
a planted effect that is not identifiable the right answer is ``"none"``.

**Scores** (``DIR/selftest.json``): the confusion matrix (rows: planted effect, split
identifiable / not; columns: diagnosis), top-1 and top-2 accuracy over identifiable
planted effects, the fraction of controls called ``"none"``, the fraction of
non-identifiable planted effects called ``"none"``, the median shrink of the correct
effect, the fraction of holdout pairs whose gap the fitted effect reduces, and the
coverage of the one-sigma uncertainty. Resumable: each case folder keeps its truth.json
and report.json; a rerun skips finished cases.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from jaxtex.gap.measure import GRID_DEG

EFFECTS = ("none", "misalignment", "compaction", "clamp_slip")
PRESETS = ("A", "B", "C", "D", "E", "F", "G")


# ----------------------------------------------------------------- generator physics


def _frame_gamma(d, L):
    c = (math.sqrt(2.0) * L + d) / (2.0 * L)
    return 0.5 * math.pi - 2.0 * np.arccos(c)


def _yarn_strains(gamma, alpha):
    """(gamma_y, E11, E22, 2E12) of yarns at angle alpha to the bars, frame angle gamma."""
    c, s = np.cos(0.5 * gamma), np.sin(0.5 * gamma)
    F = np.stack([np.stack([c, s], -1), np.stack([s, c], -1)], -2)  # (..., 2, 2)
    R = np.array([[math.cos(alpha), -math.sin(alpha)], [math.sin(alpha), math.cos(alpha)]])
    a = F @ R
    Cg = np.swapaxes(a, -1, -2) @ a
    gy = np.arcsin(np.clip(Cg[..., 0, 1] / np.sqrt(Cg[..., 0, 0] * Cg[..., 1, 1]), -1, 1))
    return gy, 0.5 * (Cg[..., 0, 0] - 1), 0.5 * (Cg[..., 1, 1] - 1), Cg[..., 0, 1]


def synth_force(spec: dict, travel: np.ndarray, *, alpha_imperfection: float) -> np.ndarray:
    """Crosshead force (N) at ``travel`` (m) of the generator's frame model (module
    docstring); ``spec`` the case description of :func:`draw_case`."""
    from jaxtex.unitcell import shear as sl

    L, Lf = spec["frame_side"], spec["fabric_side"]
    law = _law(spec)
    eff = spec["effect"]
    p = spec["params"]
    alpha = alpha_imperfection + (math.radians(p["angle_deg"]) if eff == "misalignment" else 0)
    dmax = float(travel.max()) * 1.02 + 1e-6
    d = np.linspace(0.0, dmax, 2001)
    g = _frame_gamma(d, L)
    gy, e11, e22, e12 = _yarn_strains(g, alpha)
    a11, a12 = spec["a1111"], spec["a1122"]
    w = (np.asarray(sl.energy_density(law, gy)) + 0.5 * a11 * e11**2 + 0.5 * a11 * e22**2
         + a12 * e11 * e22)
    if eff == "compaction":
        x = np.maximum(gy - math.radians(p["onset_deg"]), 0.0)
        w = w + 0.5 * p["stiffness"] * x**2
    f = Lf**2 * np.gradient(w, d)
    if eff == "clamp_slip":
        f = np.minimum(f, p["force_limit"])
    return np.interp(travel, d, f)


def _law(spec):
    from jaxtex.unitcell import shear as sl

    if spec.get("preset"):
        from jaxtex.fabric import preset

        return sl.shear_law(preset(spec["preset"]), a1212=spec["a1212"])
    return sl.make_law(spec["a1212"])


# ----------------------------------------------------------------- cases


def draw_case(rng: np.random.Generator, effect: str) -> dict:
    """A random case description with hidden ``effect`` (module docstring ranges)."""
    L = float(rng.uniform(0.15, 0.40))
    a11 = float(rng.uniform(4e3, 2e4))
    spec = {"frame_side": L, "fabric_side": L * float(rng.uniform(0.75, 1.0)),
            "a1111": a11, "a1122": 1e-3 * a11, "a1212": float(rng.uniform(80.0, 600.0)),
            "preset": (str(rng.choice(PRESETS)) if rng.uniform() < 0.5 else None),
            "gamma_max_deg": float(rng.uniform(45.0, 62.0)), "effect": effect, "params": {}}
    if effect == "misalignment":
        spec["params"] = {"angle_deg": float(rng.uniform(0.3, 6.0) * rng.choice([-1, 1]))}
    elif effect == "compaction":
        spec["params"] = {"onset_deg": float(rng.uniform(25.0, 55.0)),
                          "stiffness": float(math.exp(rng.uniform(math.log(5.0),
                                                                  math.log(3000.0))))}
    elif effect == "clamp_slip":
        nominal = dict(spec, effect="none", params={})
        dmax = _travel(spec["gamma_max_deg"], L)
        fmax = float(synth_force(nominal, np.array([dmax]), alpha_imperfection=0.0)[0])
        spec["params"] = {"force_limit": float(rng.uniform(0.35, 1.05)) * fmax}
    return spec


def _travel(gamma_deg, L):
    return 2.0 * L * math.cos(0.25 * math.pi - 0.5 * math.radians(gamma_deg)) - math.sqrt(2) * L


def sample_curve(spec: dict, rng: np.random.Generator):
    """(travel m, noisy force N, noise sd N, yarn-angle error rad) of one specimen: uneven
    sampling, its own imperfection, load-cell noise."""
    dmax = _travel(spec["gamma_max_deg"], spec["frame_side"])
    n = int(rng.integers(150, 501))
    # uneven sampling: a random smooth density over the travel
    u = np.sort(rng.uniform(0.0, 1.0, n))
    bend = rng.uniform(-0.6, 0.6)
    u = u + bend * u * (1.0 - u)
    travel = np.unique(np.clip(u, 0.0, 1.0)) * dmax
    alpha = math.radians(0.5) * float(rng.standard_normal())
    f = synth_force(spec, travel, alpha_imperfection=alpha)
    sd = float(rng.uniform(0.003, 0.02)) * float(np.max(np.abs(f)))
    return travel, f + sd * rng.standard_normal(f.size), sd, alpha


def write_case(folder: Path, spec: dict, travel, force, name: str) -> Path:
    """The case folder (case.toml + shear.csv) in the public format."""
    from jaxtex.io.curve import write_shear_csv

    folder.mkdir(parents=True, exist_ok=True)
    lines = [f'name = "{name}"', 'test = "shear_frame"', "", "[fabric]",
             f"a1111 = {spec['a1111']!r}", f"a2222 = {spec['a1111']!r}",
             f"a1212 = {spec['a1212']!r}", f"a1122 = {spec['a1122']!r}",
             "bending = [5.0e-6, 5.0e-6]", "areal_density = 0.5"]
    if spec["preset"]:
        lines.append(f'preset = "{spec["preset"]}"')
    lines += ["", "[specimen]", f"side = {spec['fabric_side']!r}", "cut_angle_deg = 0.0", "",
              "[frame]", f"side = {spec['frame_side']!r}",
              f"fabric_side = {spec['fabric_side']!r}", "",
              "[measurement]", 'curve = "shear.csv"', ""]
    (folder / "case.toml").write_text("\n".join(lines))
    write_shear_csv(folder / "shear.csv", travel, force)
    return folder


def planted_identifiable(spec: dict, travel, sd, alpha: float = 0.0) -> bool:
    """Whether the planted effect moves the noise-free curve beyond the spread
    (:func:`jaxtex.gap.shear.planted_identifiable`; module docstring)."""
    from jaxtex.gap import shear
    from jaxtex.gap.case import frame_scene_of
    from jaxtex.gap.measure import bin_curve
    from jaxtex.io.case import FabricEntries, FrameSpec

    if spec["effect"] == "none":
        return False
    L = spec["frame_side"]
    g = _frame_gamma(travel, L)
    # the specimen as tested (its own yarn-angle error alpha) with and without the effect
    v1, s1, m, _ = bin_curve(g, synth_force(spec, travel, alpha_imperfection=alpha),
                             noise=sd)
    v0, _, _, _ = bin_curve(g, synth_force(dict(spec, effect="none", params={}), travel,
                                           alpha_imperfection=alpha), noise=sd)
    data = shear.ShearData(np.radians(GRID_DEG), v1, s1, m, sd, L, spec["fabric_side"])
    fabric = FabricEntries(spec["a1111"], spec["a1111"], spec["a1212"], spec["a1122"],
                           5e-6, 5e-6, 0.5, preset=spec["preset"])
    scene = frame_scene_of(fabric, FrameSpec(L, spec["fabric_side"]))
    return shear.planted_identifiable(spec["effect"], spec["params"], scene, data, v1 - v0)


# ----------------------------------------------------------------- the run


def _param_errors(spec, cand):
    """(|fit - true| / sd) per parameter, None where the sd is missing."""
    out = []
    for k, true in spec["params"].items():
        fit = cand["params"].get(k)
        sd = (cand.get("uncertainty") or {}).get(k)
        if fit is None or not sd:
            out.append(None)
            continue
        if k == "angle_deg":
            fit, true = abs(fit), abs(true)
        out.append(abs(fit - true) / sd)
    return out


def finished_case(folder: Path) -> tuple[dict, dict] | None:
    """(truth, report) of a self-test case folder whose both files are written (a
    resumed self-test skips it), else None."""
    truth_p, rep_p = folder / "truth.json", folder / "report.json"
    if truth_p.is_file() and rep_p.is_file():
        return json.loads(truth_p.read_text()), json.loads(rep_p.read_text())
    return None


def pending_cases(out: Path, n: int, rows: list):
    """(i, folder, truth path, report path) of the first ``n`` self-test cases under
    ``out`` that are still to run; finished ones are appended to ``rows`` and skipped
    (a resumed self-test)."""
    for i in range(n):
        folder = Path(out) / "cases" / f"case_{i:03d}"
        done = finished_case(folder)
        if done is not None:
            rows.append(done)
            continue
        yield i, folder, folder / "truth.json", folder / "report.json"


def selftest(out, *, n: int = 60, seed: int = 0, log=None) -> dict:
    """Generate ``n`` cases (and their holdout siblings) under ``out``, diagnose each
    blind with :func:`jaxtex.gap.case.run_gap`, score, write ``out/selftest.json`` and
    ``out/selftest.png``. Returns the summary."""
    import time

    from jaxtex.gap.case import run_gap

    say = log or (lambda s: None)
    out = Path(out)
    rows = []
    t_all = time.perf_counter()
    for i, folder, truth_p, rep_p in pending_cases(out, n, rows):
        rng = np.random.default_rng([seed, i])
        effect = EFFECTS[i % len(EFFECTS)]
        spec = draw_case(rng, effect)
        travel, force, sd, alpha = sample_curve(spec, rng)
        write_case(folder / "main", spec, travel, force, f"selftest_{i:03d}")
        t2, f2, _, _ = sample_curve(spec, rng)
        write_case(folder / "sibling", spec, t2, f2, f"selftest_{i:03d}_sibling")
        truth = {"effect": effect, "params": spec["params"], "noise_N": sd,
                 "imperfection_deg": math.degrees(alpha),
                 "identifiable": planted_identifiable(spec, travel, sd, alpha), "spec": spec}
        t0 = time.perf_counter()
        rep = run_gap(folder / "main", rep_p, holdout=[folder / "sibling"], plot=(i < 8))
        truth["seconds"] = time.perf_counter() - t0
        truth_p.write_text(json.dumps(truth, indent=1))
        say(f"selftest {i + 1}/{n}: planted {effect} (identifiable {truth['identifiable']}) "
            f"-> {rep['diagnosis']} ({truth['seconds']:.1f} s)")
        rows.append((truth, rep))
    summary = score(rows)
    summary["seconds_total"] = time.perf_counter() - t_all
    summary["seed"] = seed
    (out / "selftest.json").write_text(json.dumps(summary, indent=1))
    from jaxtex.plot.gap import plot_selftest

    plot_selftest(summary, out / "selftest.png")
    return summary


def score(rows, effects=EFFECTS) -> dict:
    """The self-test scores of (truth, report) pairs (module docstring); ``effects`` the
    planted-effect vocabulary, "none" first."""
    cols = list(effects)
    labels = ["none"] + [f"{e} ({tag})" for e in effects[1:] for tag in ("identifiable",
                                                                         "not identifiable")]
    matrix = {lab: dict.fromkeys(cols, 0) for lab in labels}
    top1 = top2 = n_id = ctrl = ctrl_none = n_nid = nid_none = 0
    shrinks, holdout_ok, holdout_n, cover, cover_n, secs = [], 0, 0, 0, 0, []
    for truth, rep in rows:
        e = truth["effect"]
        diag = rep["diagnosis"]
        secs.append(truth.get("seconds", 0.0))
        if e == "none":
            lab = "none"
            ctrl += 1
            ctrl_none += diag == "none"
        else:
            lab = f"{e} ({'identifiable' if truth['identifiable'] else 'not identifiable'})"
        matrix[lab][diag] += 1
        cands = rep["candidates"]
        if e != "none" and truth["identifiable"]:
            n_id += 1
            top1 += diag == e
            ranked = [c["effect"] for c in cands if c["identifiable"]]
            top2 += e in ranked[:2]
            mine = next(c for c in cands if c["effect"] == e)
            shrinks.append(mine["shrink"])
            if diag == e:
                for err in _param_errors(truth, mine):
                    if err is not None:
                        cover_n += 1
                        cover += err <= 1.0
        elif e != "none":
            n_nid += 1
            nid_none += diag == "none"
        if diag != "none" and rep.get("holdout"):
            for h in rep["holdout"]:
                holdout_n += 1
                holdout_ok += h["gap_with_effect"] < h["gap_nominal"]

    def frac(a, b):
        return None if b == 0 else a / b

    return {"n_cases": len(rows), "confusion": matrix,
            "identifiable_planted": n_id, "top1_identifiable": frac(top1, n_id),
            "top2_identifiable": frac(top2, n_id), "controls": ctrl,
            "controls_none": frac(ctrl_none, ctrl), "not_identifiable_planted": n_nid,
            "not_identifiable_called_none": frac(nid_none, n_nid),
            "median_shrink_correct": float(np.median(shrinks)) if shrinks else None,
            "holdout_pairs": holdout_n, "holdout_reduced": frac(holdout_ok, holdout_n),
            "one_sigma_coverage": frac(cover, cover_n), "coverage_parameters": cover_n,
            "seconds_per_case_median": float(np.median(secs)) if secs else None,
            "seconds_per_case_max": float(np.max(secs)) if secs else None}
