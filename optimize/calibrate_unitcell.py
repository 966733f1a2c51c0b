"""Calibrate the unit-cell model constants once on sample A's published A_hom.

Run: ``python -m optimize.calibrate_unitcell [--iterations N] [--out PATH] [--dry-run]
[--fit-normal-stiffness]``.

Fitted (log space, optax L-BFGS through :func:`jaxtex.unitcell.homogenize`):

* ``modulus_factor``: effective yarn EA in the fabric / roving EA (sets a1111, a2222);
* ``friction``: the crossover friction parameter (sets a1212).

Held fixed:

* ``normal_stiffness_factor = 1e-3`` (through-thickness contact modulus about 1e-3 of
  the solid-equivalent axial modulus, i.e. tens of MPa for a dry roving). It is not
  identifiable from sample A alone: a1212 depends on the product friction x normal
  stiffness.
* ``bending_coupling = 0.15``: the filament coupling of the yarn bundle's bending and
  torsion stiffness (:mod:`jaxtex.unitcell.bundle`, ``EI = EI_0 + c (EI_1 - EI_0)``
  between the independent-filament and solid-section bounds). No published measured
  bending rigidity of a comparable dry glass woven was found to set it, so it is an
  assumption: with no evidence for where between the two bounds a sized, woven roving
  lies (their ratio is ``(2 b / d_f)^2``, 35.3 for sample A), the log-uniform prior
  between them has its median at the geometric mean,
  ``c = 1 / (1 + sqrt(35.3)) = 0.144`` for sample A's section, taken as 0.15. The
  constant is the same for B-G (the partial-interaction efficiency depends on the
  filaments and the sizing, which A-G share, not on the section), so their bounds'
  ratio, not ``c``, changes.

Not fitted, reported: ``a1122``. It used to be fitted through a bending factor
(the yarn treated as a solid glass rod of modulus ``1.17 E_solid``), but a1122 of the
published A_hom is an output of the authors' own yarn model, not a measurement, and in
this model it is set almost entirely by the yarn bending stiffness (the crimp
interchange): it is reproduced only near the solid-section bound. The record states
the predicted a1122, its error, a1122 at the two bending bounds and the coupling that
a1122 alone would imply (``a1122_at_bending_bounds``), so the conflict stays visible.

``--fit-normal-stiffness`` (the alternative, not the package's calibration; written to
``benchmarks/results/calibration_normal_stiffness.json`` unless ``--out`` says
otherwise): the normal stiffness is fitted as well, on all four entries. a1122 falls with
a softer crossover (the crimp interchange goes through the contact), and a1212 depends
on friction x normal stiffness, so the fit softens the contact and raises the friction
parameter by the same factor; the record carries samples B-G under both sets of
constants (``predictions``).

Misfit: ``sum_k log(a_k / a_k,ref)^2`` over a1111, a2222, a1212 (and a1122). The result, the
relative errors of all four entries, sample A's bending entries, the optimizer, the
iterations and the date go to ``jaxtex/data/unitcell_calibration.json``, which
:func:`jaxtex.fabric.preset` reads. Samples B-G are then predictions.
"""

from __future__ import annotations

import argparse
import datetime
import json
from pathlib import Path

import equinox as eqx
import jax
import jax.numpy as jnp
import optax

import jaxtex  # noqa: F401  (x64)
from jaxtex.fabric.presets import preset, reference_A
from jaxtex.unitcell import homogenize

FIXED = {"normal_stiffness_factor": 1e-3, "bending_coupling": 0.15}
KEYS = ("a1111", "a2222", "a1212", "a1122")
FITTED_KEYS = ("a1111", "a2222", "a1212")
START = {"modulus_factor": 1.0 / 139.0, "friction": 0.05}
#: the alternative's start: near the four-entry optimum found by a scan of the normal
#: stiffness (a1122 = 12.5 N/m at 5e-7, 23.9 at 1e-6)
START_NORMAL = {"modulus_factor": 0.0078, "friction": 100.0, "normal_stiffness_factor": 5e-7}
ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "jaxtex" / "data" / "unitcell_calibration.json"
OUT_NORMAL = ROOT / "benchmarks" / "results" / "calibration_normal_stiffness.json"
CONSTANTS = ("modulus_factor", "friction", "normal_stiffness_factor")


def _entries(h):
    A = h.A
    return jnp.stack([A[0, 0, 0, 0], A[1, 1, 1, 1], A[0, 1, 0, 1], A[0, 0, 1, 1]])


def _with(base, logp, coupling=FIXED["bending_coupling"]):
    p = {k: jnp.exp(v) for k, v in logp.items()}
    k_n = p.get("normal_stiffness_factor", jnp.float64(FIXED["normal_stiffness_factor"]))
    return eqx.tree_at(
        lambda f: (f.modulus_factor, f.friction, f.normal_stiffness_factor, f.bending_coupling),
        base, (p["modulus_factor"], p["friction"], k_n, jnp.float64(coupling)))


def predictions(constants: dict) -> dict:
    """A_hom entries (N/m) and d11 (N*m) of samples B-G at ``constants`` (the fields of
    :data:`CONSTANTS`)."""
    out = {}
    for s in "BCDEFG":
        fab = eqx.tree_at(lambda f: tuple(getattr(f, k) for k in CONSTANTS), preset(s),
                          tuple(jnp.float64(constants[k]) for k in CONSTANTS))
        h = homogenize(fab)
        out[s] = {**{k: float(v) for k, v in zip(KEYS, _entries(h), strict=True)},
                  "d11": float(h.D[0, 0, 0, 0])}
    return out


def a1122_vs_coupling(fab, target, iterations=40) -> dict:
    """a1122 (N/m) of ``fab`` at the two bending bounds (coupling 0 and 1), and the
    coupling at which a1122 equals ``target`` (bisection; a1122 falls as the yarns
    stiffen in bending), or None when ``target`` lies outside the bounds' range."""
    def a1122(c):
        return float(homogenize(eqx.tree_at(lambda f: f.bending_coupling, fab,
                                            jnp.float64(c))).A[0, 0, 1, 1])

    lo_val, hi_val = a1122(0.0), a1122(1.0)
    implied = None
    if hi_val <= target <= lo_val:
        lo, up = 0.0, 1.0
        for _ in range(iterations):
            mid = 0.5 * (lo + up)
            lo, up = (mid, up) if a1122(mid) > target else (lo, mid)
        implied = 0.5 * (lo + up)
    return {"independent_N_per_m": lo_val, "solid_N_per_m": hi_val,
            "implied_bending_coupling": implied}


def calibrate(iterations: int = 60, tol: float = 1e-12, verbose: bool = True,
              fit_normal_stiffness: bool = False) -> dict:
    """Fit the constants; returns the JSON-ready record (does not write it). With
    ``fit_normal_stiffness`` the normal stiffness is fitted too, on all four entries
    (module docstring)."""
    base = preset("A")
    ref = reference_A()
    target = jnp.array([ref[f"{k}_N_per_m"] for k in KEYS])
    fitted_keys = KEYS if fit_normal_stiffness else FITTED_KEYS
    fit = jnp.array([k in fitted_keys for k in KEYS])
    fixed = ({"bending_coupling": FIXED["bending_coupling"]} if fit_normal_stiffness
             else FIXED)
    start = START_NORMAL if fit_normal_stiffness else START

    def loss(logp):
        r = jnp.log(_entries(homogenize(_with(base, logp))) / target)
        return jnp.sum(jnp.where(fit, r, 0.0) ** 2)

    logp = {k: jnp.log(jnp.float64(v)) for k, v in start.items()}
    opt = optax.lbfgs()
    state = opt.init(logp)
    vg = optax.value_and_grad_from_state(loss)
    it = 0
    value = loss(logp)
    for it in range(1, iterations + 1):
        value, grad = vg(logp, state=state)
        updates, state = opt.update(grad, state, logp, value=value, grad=grad, value_fn=loss)
        logp = optax.apply_updates(logp, updates)
        if verbose:
            print(f"iter {it:3d}  misfit {float(value):.3e}")
        if float(value) < tol:
            break
    value = float(loss(logp))
    fab = _with(base, logp)
    h = homogenize(fab)
    got = _entries(h)
    values = {k: float(jnp.exp(v)) for k, v in logp.items()}
    values.update(fixed)
    rec = {
        "values": values,
        "fixed": sorted(fixed),
        "fitted_entries": list(fitted_keys),
        "bending_coupling_basis": (
            "assumed, not fitted: no published measured bending rigidity of a comparable "
            "dry glass woven was found; the median of a log-uniform prior between the "
            "independent-filament and solid-section bounds of sample A's yarn "
            "(1 / (1 + sqrt(35.3)) = 0.144, taken as 0.15); the same for B-G"),
        "filament": {"diameter_um": float(base.warp.filament_diameter_m) * 1e6,
                     "modulus_GPa": float(base.warp.filament_modulus_Pa) * 1e-9},
        "target_sample": "A",
        "target_N_per_m": {k: float(t) for k, t in zip(KEYS, target, strict=True)},
        "model_N_per_m": {k: float(g) for k, g in zip(KEYS, got, strict=True)},
        "relative_error": {
            k: float(g / t - 1.0) for k, g, t in zip(KEYS, got, target, strict=True)
        },
        "a1122_at_bending_bounds": a1122_vs_coupling(fab, float(target[3])),
        "bending_N_m": {"d11": float(h.D[0, 0, 0, 0]), "d22": float(h.D[1, 1, 1, 1])},
        "misfit_sum_log_ratio_sq": value,
        "optimizer": "optax.lbfgs (zoom linesearch) on log-parameters",
        "iterations": it,
        "elements_per_interval": base.elements_per_interval,
        "date_utc": datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ"),
        "jax_version": jax.__version__,
    }
    if fit_normal_stiffness:
        from jaxtex.unitcell.homogenize import cell_sections

        sec = cell_sections(fab)
        e_solid = 0.5 * float(sec["warp"]["E_solid"] + sec["weft"]["E_solid"])
        rec["contact_modulus_Pa"] = {
            "fitted": values["normal_stiffness_factor"] * e_solid,
            "package": FIXED["normal_stiffness_factor"] * e_solid,
            "basis": "normal_stiffness_factor x E_solid, the yarns' solid-equivalent "
                     "axial modulus (roving EA / section area) that scales the crossing's "
                     "normal spring (jaxtex/unitcell/contact.py)"}
        package = json.loads(OUT.read_text())["values"]
        rec["predictions"] = {"package_constants": predictions(package),
                              "these_constants": predictions(values)}
    return rec


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--iterations", type=int, default=60)
    ap.add_argument("--out", type=Path, default=None,
                    help=f"default {OUT.relative_to(ROOT)} ({OUT_NORMAL.relative_to(ROOT)} "
                    "with --fit-normal-stiffness)")
    ap.add_argument("--dry-run", action="store_true", help="print, do not write the JSON")
    ap.add_argument("--fit-normal-stiffness", action="store_true",
                    help="the alternative: fit the normal stiffness too, on all 4 entries")
    args = ap.parse_args(argv)
    rec = calibrate(args.iterations, fit_normal_stiffness=args.fit_normal_stiffness)
    text = json.dumps(rec, indent=2)
    print(text)
    out = args.out or (OUT_NORMAL if args.fit_normal_stiffness else OUT)
    if not args.dry_run:
        out.write_text(text + "\n")
        print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
