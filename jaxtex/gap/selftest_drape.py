"""``jaxtex gap-selftest --test drape``: the drape diagnosis, run blind on scans with a
hidden effect.

**Generator** (no inverse crime): the measured specimen is a drape on a *finer mesh with
another element size* (:data:`GEN_ELEMENT_M`, 8.33 mm = side / 36, against the
diagnosis' 10 mm) and *its own imperfection seed* (1000 + case; the diagnosis' ensemble
uses seeds 0..7), with the hidden effect applied by the effect library (the physics, not
the discretisation). The scan is synthesised from its final surface, never from nodes:

* points drawn on the formed triangles (uniform within a triangle) at an uneven density,
  0.2-1.0 points per mm^2 of plan area following a random smooth field;
* sensor noise along z, normal, 0.1-0.4 mm;
* outliers 1-3 %: half spikes 3-30 mm above the surface, half stray points anywhere in the
  scanner's box (some beyond the cut edge);
* 2-4 holes, discs of 8-20 mm radius anywhere on the specimen (points removed);
* a residual misregistration: a rotation of up to 0.5 deg about a random axis and a
  translation of up to 1 mm in a random direction.

**Cases** (the ``preprint`` setup, stated: a balanced fabric a1111 = a2222 = 8559 N/m, a1212 =
311.2 N/m, a1122 = 14.2 N/m, bending 5e-6 N m, 0.08 kg/m^2; a 300 mm square at 0 deg (a 250 mm one
slides off the die into the cavity under its own weight when frictionless);
punch radius 100 mm, die 103 mm, fillet 10 mm, stroke 50 mm; no gravity, no tool friction
stated). Hidden effect drawn in turn among ``none`` (the controls), ``tool_friction``
(mu 0.1-0.4), ``gravity`` (9.81 m/s^2: a real specimen has its weight), ``cut_rotation``
(1-6 deg, random sign), ``placement_offset`` (2-8 mm in a random direction) and
``anisotropy`` (a1111/a2222 0.6-0.8 or 1.25-1.6). Each case has a sibling (same effect and
parameters, imperfection seed 2000 + case, its own scan artefacts), its ``--holdout``.

The ``experiment`` setup (``--setup experiment``) states ``[process] gravity = 9.81,
tool_friction = 0.2``, as an engineer who knows the specimen has weight and guesses its
friction would, and the specimens carry both plus the hidden effect (``tool_friction``
then replaces the stated 0.2 by its drawn value; ``gravity`` is not planted, since there
is no realistic weight to add). Why a second setup: on the weightless, frictionless
``preprint`` setup the drape has two near-zero-energy modes, a free turn about the axis
and a free slide on the die top (measured on a gravity case: the 10 mm members' median
draw-in drift with gravity on was 12.6 mm, the finer generator specimens' 0.4 mm), and
the scatter they leave hides most effects (10 of 15 planted effects not identifiable).

**Identifiable** (known to the generator): the planted effect's shift of the clean
features (with minus without the effect, same seed, fine mesh; the median over the
case's specimen, its sibling's and one more, since one specimen's shift carries its own
fold-branch change; d^2 net of that median's own noise) under the diagnosis' spread:
beyond the 99 % point of chi-square with n features (the diagnosis' rule for a nominal
gap) and
:func:`jaxtex.gap.shear.is_identifiable` with the Occam factor of the diagnosis' fit of
that effect (the candidates' rule). A ``cut_rotation``'s shift is exact, from the
generator's turned nominal drapes (the physics is equivariant, :func:`jaxtex.gap.drape.
rotated_state`), so it is judged by the candidates' rule only.

**Scores**: :func:`jaxtex.gap.selftest.score` (confusion matrix, top-1/top-2, controls
"none", non-identifiable called "none", median shrink, holdout, one-sigma coverage) into
``DIR/selftest.json`` and ``DIR/selftest.png``. Resumable: a case folder with truth.json
and report.json is skipped; a case being run holds a lock file with its process id (a
second process running the same DIR skips it). Nominal solves are cached under
``DIR/cache`` (keyed by every input of the solve: the diagnosis of one case never sees
another case's measurement), so cases that share a nominal setup share its ensemble.
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path

import numpy as np

from jaxtex.errors import JaxtexError

EFFECTS = ("none", "tool_friction", "gravity", "cut_rotation", "placement_offset",
           "anisotropy")
#: the ``[process]`` each setup states (module docstring) and the hidden effects drawn in
#: turn: where gravity is stated there is no realistic gravity to plant
PROCESS = {"preprint": {}, "experiment": {"gravity": 9.81, "tool_friction": 0.2}}
SETUP_EFFECTS = {"preprint": EFFECTS,
                 "experiment": tuple(e for e in EFFECTS if e != "gravity")}
GEN_ELEMENT_M = 0.30 / 36
SETUP = {"fabric": {"a1111": 8559.0, "a2222": 8559.0, "a1212": 311.2, "a1122": 14.2,
                    "bending": [5e-6, 5e-6], "areal_density": 0.08},
         "side": 0.30, "cut_angle_deg": 0.0,
         "mold": {"punch_radius": 0.1, "die_radius": 0.103, "die_fillet": 0.01,
                  "stroke": 0.05}}


def draw_effect(rng: np.random.Generator, effect: str) -> dict:
    """Parameters (spec keys) of a planted ``effect`` (module docstring ranges)."""
    if effect == "tool_friction":
        return {"mu": float(rng.uniform(0.1, 0.4))}
    if effect == "gravity":
        return {"g": 9.81}
    if effect == "cut_rotation":
        return {"angle_deg": float(rng.uniform(1.0, 6.0) * rng.choice([-1, 1]))}
    if effect == "placement_offset":
        a, r = rng.uniform(0, 2 * math.pi), rng.uniform(2e-3, 8e-3)
        return {"dx": float(r * math.cos(a)), "dy": float(r * math.sin(a))}
    if effect == "anisotropy":
        lo, hi = (0.6, 0.8) if rng.uniform() < 0.5 else (1.25, 1.6)
        return {"ratio": float(rng.uniform(lo, hi))}
    return {}


def _setup_name(setup: str) -> str:
    if setup not in PROCESS:
        raise JaxtexError(f"self-test setup {setup!r}: expected one of {sorted(PROCESS)}")
    return setup


def generator_model(cache_dir=None, workers: int = 1, setup: str = "preprint"):
    """The generator's drape model (finer mesh, other element size) of ``setup``'s
    stated process, to which the hidden effect is added."""
    from jaxtex.gap.drape import DrapeModel

    proc = PROCESS[_setup_name(setup)]
    m = SETUP["mold"]
    fab = dict(SETUP["fabric"])
    fab["d11"], fab["d22"] = fab.pop("bending")
    return DrapeModel(fabric=fab, mold_dims=(m["punch_radius"], m["die_radius"],
                                             m["die_fillet"], m["stroke"], 0.0),
                      side_m=SETUP["side"], cut_angle_deg=SETUP["cut_angle_deg"],
                      gravity=float(proc.get("gravity", 0.0)),
                      tool_friction=float(proc.get("tool_friction", 0.0)),
                      element_m=GEN_ELEMENT_M, cache_dir=cache_dir, workers=int(workers))


def synth_scan(state, rng: np.random.Generator) -> np.ndarray:
    """A scan (m, 3) m of a formed surface ``state`` = (x, tris) (module docstring)."""
    x, tris = state
    a, b, c = x[tris[:, 0]], x[tris[:, 1]], x[tris[:, 2]]
    e1, e2 = b - a, c - a
    plan = 0.5 * np.abs(e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0])
    cen = (a + b + c) / 3.0
    k = rng.uniform(10, 40, (3, 2))
    ph = rng.uniform(0, 2 * math.pi, 3)
    field = np.mean([np.sin(cen[:, 0] * k[i, 0] + cen[:, 1] * k[i, 1] + ph[i])
                     for i in range(3)], axis=0)
    dens = 1e6 * (0.6 + 0.4 * field / max(1e-9, np.abs(field).max()))  # per m^2
    n = rng.poisson(plan * dens)
    t = np.repeat(np.arange(len(tris)), n)
    u, v = rng.uniform(size=(2, len(t)))
    flip = u + v > 1
    u[flip], v[flip] = 1 - u[flip], 1 - v[flip]
    p = a[t] + u[:, None] * e1[t] + v[:, None] * e2[t]
    p[:, 2] += rng.uniform(1e-4, 4e-4) * rng.standard_normal(len(p))
    for _ in range(int(rng.integers(2, 5))):
        c0 = p[rng.integers(len(p)), :2]
        p = p[np.hypot(*(p[:, :2] - c0).T) > rng.uniform(8e-3, 20e-3)]
    n_out = int(rng.uniform(0.01, 0.03) * len(p))
    spikes = p[rng.integers(len(p), size=n_out // 2)].copy()
    spikes[:, 2] += rng.uniform(3e-3, 30e-3, len(spikes))
    lo, hi = p.min(axis=0) - 0.01, p.max(axis=0) + 0.01
    strays = rng.uniform(lo, hi, (n_out - n_out // 2, 3))
    p = np.concatenate([p, spikes, strays])
    from jaxtex.gap.register import rotation_matrix

    axis = rng.standard_normal(3)
    R = rotation_matrix(math.radians(rng.uniform(0, 0.5)) * axis / np.linalg.norm(axis))
    d = rng.standard_normal(3)
    return rng.permutation(p @ R.T + rng.uniform(0, 1e-3) * d / np.linalg.norm(d))


def write_case(folder: Path, points, name: str, process: dict | None = None) -> Path:
    """The case folder (case.toml + scan.ply) in the public format; ``process``: its
    ``[process]`` table (none if empty)."""
    from jaxtex.io.ply import write_ply

    folder.mkdir(parents=True, exist_ok=True)
    f, m = SETUP["fabric"], SETUP["mold"]
    lines = [f'name = "{name}"', 'test = "drape"', "", "[fabric]"]
    lines += [f"{k} = {v!r}" for k, v in f.items()]
    lines += ["", "[specimen]", f"side = {SETUP['side']!r}",
              f"cut_angle_deg = {SETUP['cut_angle_deg']!r}", "", "[mold]",
              'type = "punch_die"'] + [f"{k} = {v!r}" for k, v in m.items()]
    if process:
        lines += ["", "[process]"] + [f"{k} = {v!r}" for k, v in process.items()]
    lines += ["", "[measurement]", 'scan = "scan.ply"', ""]
    (folder / "case.toml").write_text("\n".join(lines))
    write_ply(folder / "scan.ply", points, dtype="float32")
    return folder


def _lock(folder: Path) -> bool:
    folder.mkdir(parents=True, exist_ok=True)
    lock = folder / ".lock"
    if lock.is_file():
        try:
            os.kill(int(lock.read_text()), 0)
            return False  # another live process runs this case
        except (ValueError, ProcessLookupError, PermissionError):
            pass
    lock.write_text(str(os.getpid()))
    return True


#: generator seeds beyond the case's own whose with-minus-without shifts enter the
#: planted effect's median shift (the case's sibling is one of them)
TRUTH_SEEDS = (2000, 3000)


def planted_identifiable(diag, gen, seed, effect, params, grid_feats) -> tuple[bool, float]:
    """(identifiable, d^2): whether the planted effect moves the generator's specimens'
    clean features beyond the diagnosis' spread (module docstring), and the Mahalanobis
    d^2 of that shift. The shift is the median over three generator specimens (seed
    ``seed`` and ``seed`` + 1000, + 2000: the case's, its sibling's and one more) of each
    one's features with minus without the effect: one specimen's shift carries its own
    fold-branch change (on a frictionless sheet, its free drift), which is not the
    effect, and d^2 is net of the median's own noise (its variance's trace, as the
    diagnosis counts an effect's "moved"). Beyond the spread means both the diagnosis'
    rule for a nominal gap (d^2 above the 99 % point of chi-square with n features) and
    the candidates' rule (:func:`jaxtex.gap.shear.is_identifiable` with the Occam factor
    of the diagnosis' fit of that effect)."""
    from jaxtex.gap.drape import SYMMETRIC, member_shift, rotated_state, shift_noise
    from jaxtex.gap.shear import is_identifiable

    if effect == "none":
        return False, 0.0
    v = diag.spread.valid
    symmetric = effect in SYMMETRIC
    per = []
    seeds = (seed, *(seed - 1000 + t for t in TRUTH_SEEDS))
    gen.prefetch([(s, None, None) for s in seeds]
                 + ([] if symmetric else [(s, effect, params) for s in seeds]))
    for s in seeds:
        s0 = gen.solve(s)
        s1 = (None if s0 is None else rotated_state(s0, params["angle_deg"])) if symmetric \
            else gen.solve(s, effect, params)
        per.append(None if s0 is None or s1 is None
                   else grid_feats(s1)[v] - grid_feats(s0)[v])
    d = member_shift(per)
    if d is None:
        return False, float("nan")
    L = diag.spread.L
    w = np.linalg.solve(L, d)
    # net of the median's own fold-branch noise (its variance's trace under the spread),
    # as the diagnosis counts an effect's "moved"
    Linv = np.linalg.solve(L, np.eye(len(d)))
    d2 = max(0.0, float(w @ w) - float(np.sum(Linv * Linv, axis=0) @ shift_noise(per)))
    n = int(v.sum())
    fit = next(f for f in diag.fits if f.effect == effect)
    # a turn's shift is exact (the turned drapes, no fold-branch change in it), so only
    # the candidates' rule applies to it
    beyond = symmetric or d2 > n + 2.33 * math.sqrt(2.0 * n)
    return bool(beyond and is_identifiable(d2, fit.occam)), d2


def finished_rows(out) -> list:
    """(truth, report) of every finished case under ``out`` (the case folders' files)."""
    rows = []
    for folder in sorted((Path(out) / "cases").glob("case_*")):
        t, r = folder / "truth.json", folder / "report.json"
        if t.is_file() and r.is_file():
            rows.append((json.loads(t.read_text()), json.loads(r.read_text())))
    return rows


def case_row(truth: dict, report: dict) -> dict:
    """One case of the summary: what was planted and what the diagnosis said."""
    best = next((c for c in report["candidates"] if c["effect"] == report["diagnosis"]),
                None)
    return {"case": report["case"], "planted": truth["effect"], "params": truth["params"],
            "identifiable": truth["identifiable"], "shift_d2": truth.get("shift_d2"),
            "diagnosis": report["diagnosis"],
            "fitted": None if best is None else best["params"],
            "uncertainty": None if best is None else best.get("uncertainty"),
            "shrink": None if best is None else best["shrink"],
            "evidence": None if best is None else best["evidence"],
            "gap_nominal_m": report["gap_nominal"], "spread_m": report["spread"],
            "holdout": report["holdout"], "seconds": truth.get("seconds"),
            "screen_points_to_truth": screen_points_to_truth(truth, report),
            "screen": {k: (report.get("screen") or {}).get(k)
                       for k in ("effects", "linear_range_z")}}


def screen_points_to_truth(truth: dict, report: dict) -> bool | None:
    """Whether the report's adjoint screen of the planted effect points from the nominal
    value towards the planted one (-grad_z . (p_true - p_nominal) > 0; the nominal of
    this setup: no friction, no gravity, no turn or offset, ratio 1); None for a
    control, a case without a screen or a zero gradient."""
    g = ((report.get("screen") or {}).get("effects") or {}).get(truth["effect"])
    if not g:
        return None
    from jaxtex.gap.drape_screen import descent_sign

    proc = PROCESS[truth.get("setup", "preprint")]
    nominal = {"ratio": 1.0, "mu": proc.get("tool_friction", 0.0),
               "g": proc.get("gravity", 0.0)}
    return descent_sign(g, {k: float(v) - nominal.get(k, 0.0)
                            for k, v in truth["params"].items()})


def write_summary(out, rows, setup: str = "preprint", **extra) -> dict:
    """Score ``rows`` and write ``out/selftest.json`` and ``out/selftest.png``."""
    from jaxtex.gap.selftest import score

    summary = score(rows, effects=EFFECTS)
    summary.update(test="drape", generator={"element_m": GEN_ELEMENT_M, "setup": SETUP,
                                            "setup_name": setup,
                                            "process": PROCESS[setup]}, **extra)
    summary["cases"] = [case_row(t, r) for t, r in rows]
    pts = [c["screen_points_to_truth"] for c in summary["cases"]
           if c["screen_points_to_truth"] is not None]
    # how often one member's adjoint gradient points towards the planted value (the
    # screen reports; the trial secants decide)
    summary["screen_points_to_truth"] = {"cases": len(pts), "fraction": (
        sum(pts) / len(pts) if pts else None)}
    (Path(out) / "selftest.json").write_text(json.dumps(summary, indent=1))
    if rows:
        from jaxtex.plot.gap import plot_selftest

        plot_selftest(summary, Path(out) / "selftest.png")
    return summary


def selftest_drape(out, *, n: int = 12, seed: int = 0, log=None, ensemble_size=None,
                   iterations: int = 2, workers: int = 1, setup: str = "preprint") -> dict:
    """Generate ``n`` drape cases and siblings under ``out``, diagnose each blind, score,
    write ``out/selftest.json`` and ``out/selftest.png``. Returns the summary.
    ``workers``: processes for independent drape solves (:meth:`jaxtex.gap.drape.
    DrapeModel.prefetch`); ``setup``: the stated process (:data:`PROCESS`)."""
    import time

    from jaxtex.gap.drape import features_with
    from jaxtex.gap.drape_case import run_drape_gap
    from jaxtex.gap.selftest import pending_cases
    say = log or (lambda s: None)
    out = Path(out)
    cache = str(out / "cache")
    process = PROCESS[_setup_name(setup)]
    effects = SETUP_EFFECTS[setup]
    for t, _ in finished_rows(out):  # one setup per folder: a resumed run must match
        if t.get("setup", "preprint") != setup:
            raise JaxtexError(f"{out}: holds self-test cases of setup "
                              f"{t.get('setup', 'preprint')!r}, not {setup!r}: use "
                              "another --out")
    gen = generator_model(cache_dir=cache, workers=workers, setup=setup)
    rows = []
    t_all = time.perf_counter()
    for i, folder, truth_p, rep_p in pending_cases(out, n, rows):
        if not _lock(folder):
            say(f"selftest {i + 1}/{n}: running in another process, skipped")
            continue
        rng = np.random.default_rng([seed, i])
        effect = effects[i % len(effects)]
        params = draw_effect(rng, effect)
        g_seed = 1000 + i
        gen.prefetch([(s_, effect if params else None, params or None)
                      for s_ in (g_seed, 2000 + i)])
        st = gen.solve(g_seed, effect if params else None, params or None)
        sib = gen.solve(2000 + i, effect if params else None, params or None)
        if st is None or sib is None:
            say(f"selftest {i + 1}/{n}: the generator's drape did not converge, skipped")
            continue
        write_case(folder / "main", synth_scan(st, rng), f"selftest_drape_{i:03d}", process)
        write_case(folder / "sibling", synth_scan(sib, rng), f"selftest_drape_{i:03d}_sib",
                   process)
        t0 = time.perf_counter()
        rep, diag = run_drape_gap(folder / "main", rep_p, holdout=[folder / "sibling"],
                                  plot=True, log=say, cache_dir=cache,
                                  ensemble_size=ensemble_size, iterations=iterations,
                                  workers=workers)
        truth = {"effect": effect, "params": params, "generator_seed": g_seed,
                 "generator_element_m": GEN_ELEMENT_M, "setup": setup,
                 "seconds": time.perf_counter() - t0}
        truth["identifiable"], truth["shift_d2"] = planted_identifiable(
            diag, gen, g_seed, effect, params, features_with(diag.grid, gen.mold))
        truth["n_features"] = diag.n_features
        truth_p.write_text(json.dumps(truth, indent=1))
        (folder / ".lock").unlink(missing_ok=True)
        say(f"selftest {i + 1}/{n}: planted {effect} {params} (identifiable "
            f"{truth['identifiable']}) -> {rep['diagnosis']} ({truth['seconds']:.0f} s)")
        rows.append((truth, rep))
    return write_summary(out, rows, setup=setup, seconds_total=time.perf_counter() - t_all,
                         seed=seed, n_requested=n)
