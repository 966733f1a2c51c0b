"""``jaxtex optimize``: design optimisation against wrinkling, robust to fold chaos.

    jaxtex optimize --sample A --vars spacing,radius,friction,cut_angle --out DIR
                    [--max-seconds S] [--ensemble E] [--iterations N] [--no-fine] ...

Minimises the ensemble mean (``--cvar ALPHA``: the CVaR) of the fold measure (RMS
out-of-surface deviation of wall and flange, axisymmetric part removed, mm) over E
specimens (imperfection seeds, yarn-angle and placement errors) with respect to the
design variables (optimize/design.py: spacing, radius -- factors on the nominal --,
crossover friction, cut angle in deg, each within manufacturable bounds), by
normalised gradient steps with a trust radius (``--method adam``: optax Adam) on
gradients through the drape and the unit cell, with a branch-change check and a CMA-ES
fallback (optimize/optimizer.py), in the experiment physics by default. Progress to
stderr; DIR/summary.json (written after every iteration: the best design so far),
DIR/convergence.png,
DIR/height_{before,after}[_fine].png; a table of the design change on stdout. Then the
baseline and the optimum are re-simulated at half the element size (skipped with
--no-fine or when the time cap would be passed). The drape options are those of
``jaxtex drape``; the defaults here are the problem sized to finish within 45 min on
a 2-core CPU (README: design optimisation).
"""

from __future__ import annotations

import argparse
import math
import sys

DEFAULTS = dict(side="250mm", stroke="50mm", element="10mm", physics="experiment", cut=15.0,
                max_seconds="2700")


def register(subparsers) -> None:
    from jaxtex.cli.drape import add_scene_options

    p = subparsers.add_parser("optimize", help="optimise a design against wrinkling",
                              description=__doc__,
                              formatter_class=argparse.RawDescriptionHelpFormatter)
    add_scene_options(p, cut=DEFAULTS["cut"], physics=DEFAULTS["physics"])
    p.set_defaults(side=DEFAULTS["side"], stroke=DEFAULTS["stroke"])
    p.add_argument("--vars", default="spacing,radius,friction,cut_angle",
                   help="design variables (default spacing,radius,friction,cut_angle)")
    p.add_argument("--out", required=True, help="output folder")
    p.add_argument("--ensemble", default="4", help="ensemble size E (default 4)")
    p.add_argument("--iterations", default="6", help="optimiser trials (default 6)")
    p.add_argument("--method", default="gd", choices=["gd", "adam"],
                   help="gd: normalised gradient descent with a trust radius; adam: optax "
                   "Adam (default gd)")
    p.add_argument("--lr", default="0.4",
                   help="start trust radius (gd) or learning rate (adam) in the "
                   "dimensionless coordinates (default 0.4)")
    p.add_argument("--max-seconds", default=DEFAULTS["max_seconds"],
                   help="cap on the run's wall time (s; default 2700, the 45 minutes the "
                   "defaults are sized for); the best design so far is kept")
    p.add_argument("--cvar", default=None,
                   help="optimise the CVaR at this level in (0, 1) instead of the mean")
    p.add_argument("--areal-weight", default="free", choices=["free", "fixed"],
                   help="free: titer fixed, areal weight moves with the spacing; fixed: "
                   "the titer scales with the spacing (default free)")
    p.add_argument("--cut-sd", default="1.0",
                   help="yarn-angle error sd of the members, deg (default 1)")
    p.add_argument("--offset-sd", default="2mm",
                   help="placement error sd of the members per axis (default 2mm)")
    p.add_argument("--smooth-inertia", default=None,
                   help="optimise on the drape with this quasi-static inertia factor (e.g. "
                   "1.0: fold snaps spread over load steps, coherent gradients), then "
                   "evaluate baseline and optimum on the drape's own (0.01)")
    p.add_argument("--no-fine", action="store_true",
                   help="skip the re-simulation at half the element size")
    p.set_defaults(func=run)


def _number(name, text, *, lo=None, hi=None, open_lo=True):
    from jaxtex.errors import JaxtexError

    try:
        v = float(text)
    except (TypeError, ValueError):
        v = math.nan
    ok = math.isfinite(v) and (lo is None or (v > lo if open_lo else v >= lo)) and (
        hi is None or v < hi)
    if not ok:
        rng = (f"> {lo:g}" if open_lo else f">= {lo:g}") if lo is not None else "a number"
        if hi is not None:
            rng = f"in ({lo:g}, {hi:g})"
        raise JaxtexError(f"{name} must be a number {rng}, got {text!r}")
    return v


def run(args) -> int:
    from jaxtex.cli._common import integer, print_table
    from jaxtex.cli.drape import scene_inputs
    from jaxtex.errors import JaxtexError
    from jaxtex.units import parse_length
    from optimize.design import parse_vars
    from optimize.optimizer import run_study

    names = parse_vars(args.vars)
    ensemble = integer("--ensemble", args.ensemble)
    iterations = integer("--iterations", args.iterations, minimum=0)
    lr = _number("--lr", args.lr, lo=0.0)
    max_s = None if args.max_seconds is None else _number("--max-seconds", args.max_seconds,
                                                          lo=0.0)
    cvar = None if args.cvar is None else _number("--cvar", args.cvar, lo=0.0, hi=1.0)
    cut_sd = _number("--cut-sd", args.cut_sd, lo=0.0, open_lo=False)
    smooth = None if args.smooth_inertia is None else _number("--smooth-inertia",
                                                              args.smooth_inertia, lo=0.0)
    offset_sd = parse_length(args.offset_sd, "--offset-sd") if str(
        args.offset_sd).strip() not in ("0", "0mm") else 0.0
    d = scene_inputs(args)
    fabric = d["fabric"]
    if isinstance(fabric, str):
        from jaxtex.fabric import preset

        fabric = preset(fabric)
    if not hasattr(fabric, "warp"):
        raise JaxtexError("optimize needs a woven FabricSpec (--sample, or a case whose "
                          "fabric has yarns), not stiffness entries")
    kw = {k: v for k, v in d["scene_kw"].items() if k != "seed"}
    quiet = args.quiet
    log = (lambda s: None) if quiet else (lambda s: print(s, file=sys.stderr, flush=True))
    s = run_study(fabric, d["process"], d["mold"], names, args.out, scene_kw=kw,
                  ensemble=ensemble, first_seed=args.seed, cut_sd_deg=cut_sd,
                  offset_sd_m=offset_sd, iterations=iterations, lr=lr, max_seconds=max_s,
                  areal_weight=args.areal_weight, cvar=cvar, fine=not args.no_fine,
                  method=args.method, smooth_inertia=smooth, log=log)
    before, after = s["design_before"], s["design_after"]
    rows = [[k, before[k], after[k]] for k in before if k != "on_bound"]
    rows.append([f"{s['metric']['name']} ({s['metric']['unit']})", s["baseline"],
                 s["optimized"]])
    if s.get("baseline_physical") is not None:
        rows.append(["  on the drape's own inertia", s["baseline_physical"],
                     s["optimized_physical"]])
    if s.get("baseline_fine") is not None:
        rows.append(["  at half the element size", s["baseline_fine"], s["optimized_fine"]])
    rows.append(["standard error (mm)", s["spread"], s["spread_optimized"]])
    print_table(["quantity", "before", "after"], rows)
    imp = "-" if s["improvement"] is None else f"{100 * s['improvement']:.1f} %"
    print(f"improvement {imp} "
          f"({'beyond' if s['significant'] else 'within'} twice the spread), "
          f"{s['iterations']} gradient trials, {s['fallbacks']} CMA-ES fallbacks, "
          f"{s['forward_drapes']} forward drapes, "
          f"{s['seconds']:.0f} s; {args.out}/summary.json")
    return 0
