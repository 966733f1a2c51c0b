"""``jaxtex gradcheck``: check the adjoint gradients of your own drape setup.

    jaxtex gradcheck --sample A --mold punch_die --element 10mm --side 250mm --stroke 50mm
    jaxtex gradcheck --sample A ... --wrt fabric.friction,process.tool_friction --json

Compares ``jax.grad`` of a smooth wrinkle metric (the fold measure: RMS out-of-surface
deviation of wall and flange, axisymmetric part removed) with central finite differences
along each named input and along the gradient direction itself (module
:mod:`jaxtex.gradcheck`). The options of ``jaxtex drape``, same names; the base point
defaults to cut angle 15 deg, offset (10, 5) mm, tool friction 0.2, gravity 9.81 m/s^2
(so that no symmetry makes a derivative vanish), every load step with the quasi-static
inertia 1.0 d_max/h^2 per node (``--qs-inertia``; why: :mod:`jaxtex.gradcheck`). With
``--json`` stdout is exactly one JSON document; progress goes to stderr. Exit status 1 if
a check fails ``--tolerance``.
"""

from __future__ import annotations

import argparse
import json
import sys


def register(subparsers) -> None:
    from jaxtex.cli.drape import add_scene_options
    from jaxtex.gradcheck import DEFAULT_WRT

    p = subparsers.add_parser("gradcheck", help="adjoint gradients vs finite differences",
                              description=__doc__,
                              formatter_class=argparse.RawDescriptionHelpFormatter)
    add_scene_options(p, cut=15.0, tool_friction=0.2, gravity=9.81, offset="10mm,5mm",
                      physics="seed")
    p.add_argument("--wrt", default=None,
                   help="comma-separated parameter paths (default: "
                   + ",".join(DEFAULT_WRT) + ")")
    p.add_argument("--rtol", type=float, default=1e-11,
                   help="force tolerance of every solve, times a_max*h (default 1e-11)")
    p.add_argument("--step", type=float, default=1e-4,
                   help="relative finite-difference step (default 1e-4)")
    p.add_argument("--tolerance", type=float, default=1e-3,
                   help="relative error above which a check fails (default 1e-3)")
    p.add_argument("--no-refine", action="store_true",
                   help="report two-point differences only (no least-squares refit of a "
                        "check above --tolerance)")
    p.add_argument("--qs-inertia", type=float, default=None,
                   help="quasi-static inertia of every step, times d_max/h^2 per node "
                        "(default 1.0: fold snap-through spread over steps, so that the "
                        "drape is a smooth function of its inputs; the drape's own "
                        "default is 0.01)")
    p.add_argument("--json", action="store_true", help="print the report as JSON")
    p.set_defaults(func=run)


def run(args) -> int:
    from jaxtex.cli.drape import scene_inputs, with_qs_inertia
    from jaxtex.errors import JaxtexError
    from jaxtex.gradcheck import DEFAULT_WRT, gradcheck

    if not (0 < args.rtol < 1e-2) or not (0 < args.step < 0.1):
        raise JaxtexError("--rtol must be in (0, 0.01) and --step in (0, 0.1)")
    d = with_qs_inertia(scene_inputs(args), args)
    fabric = d["fabric"]
    if isinstance(fabric, str):
        from jaxtex.fabric import preset

        fabric = preset(fabric)
    wrt = DEFAULT_WRT if args.wrt is None else [w.strip() for w in args.wrt.split(",")
                                                 if w.strip()]
    if not hasattr(fabric, "warp") and args.wrt is None:
        wrt = [w for w in wrt if not w.startswith("fabric.")]
    log = (lambda s: print(s, file=sys.stderr, flush=True)) if not args.quiet else (
        lambda s: None)
    rep = gradcheck(fabric, d["process"], d["mold"], wrt=wrt, rel_step=args.step,
                    rtol=args.rtol, refine_above=None if args.no_refine else args.tolerance,
                    log=log, **d["scene_kw"])
    bad = [c for c in rep["checks"] if c["relative_error"] is not None
           and c["relative_error"] > args.tolerance]
    if args.json:
        print(json.dumps(rep, indent=1))
    else:
        print(f"{rep['metric']}\nvalue {rep['value']:.6e}; {rep['fd_step_rule']}; "
              f"rtol {rep['rtol']:g}")
        print(f"{'parameter':34s} {'analytic':>14s} {'finite diff':>14s} {'rel. error':>10s}")
        for c in rep["checks"]:
            err = ("branch changed" if c["branch_changed"] else
                   f"{c['relative_error']:.2e}" if c["relative_error"] is not None else "-")
            print(f"{c['parameter']:34s} {c['analytic']:14.6e} {c['finite_difference']:14.6e} "
                  f"{err:>10s}")
        print(f"{rep['seconds']:.1f} s; {len(bad)} check(s) above {args.tolerance:g}")
    return 1 if bad else 0
