"""``jaxtex drape``: drape a square specimen into a mould and write what it looks like.

    jaxtex drape --sample A --mold punch_die --cut-angle 0 --element 5mm --out DIR
    jaxtex drape --case case.toml --out DIR          (the nominal model of a case)
    jaxtex drape --sample A --mold sphere --physics seed --out DIR   (over a sphere)

``--mold sphere``: the sheet draped over a rigid sphere. The flat sheet lies on the pole
of a fixed ball of radius ``--sphere-radius`` (default 0.1 m, the punch radius) under it
and hangs down over it under gravity (9.81 m/s^2 unless ``--gravity`` says otherwise), a
BDF1 (time-dependent) drape of ``--steps`` steps (default 30) over ``--duration`` seconds
(default 3 s), long enough for the sheet to come nearly to rest (summary.json:
``final_max_speed_m_s``, the largest node speed of the last step). The in-plane rigid
motion is held at the centre (x, y of the centre node and y of its +x neighbour:
:func:`jaxtex.scenes.drape.hold_centre_in_plane`): a frictionless sheet otherwise slides
off the ball, or spins about its axis. ``--stroke`` is the ball's rise into
the sheet over the drape (default 0: a fixed ball); the fold metrics take the ball as
the reference surface (wall: plan radius from half the ball radius to the ball radius;
flange: the hanging part beyond it); elements at most a tenth of the radius. No blank
holder, no friction passes.

Writes into DIR: states.npz, a VTU series with a .pvd collection (ParaView), the final
surface as a PLY point cloud in the mould frame, a top-view height map and a side view
(PNG), log.json (per-step energies, contact forces, Newton stats) and summary.json
(seconds, elements, fold_count, max_fold_amplitude_m, max_penetration_m, files).
Ctrl-C or a failed step writes the states computed so far.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import time

from jaxtex.errors import JaxtexError


def add_scene_options(p, *, cut=0.0, offset="0,0", physics="experiment", tool_friction=None,
                      gravity=None) -> None:
    """The options that describe a drape (shared by ``drape`` and ``gradcheck``), with
    the physics preset of the command; its gravity and tool friction are the defaults
    unless the command gives its own."""
    p.add_argument("--physics", default=physics, choices=["experiment", "seed"],
                   help=f"physics preset (default {physics}): experiment = gravity, tool "
                   "friction, self-contact and contact at the fabric thickness, the unit "
                   "cell's locking shear law, settling and relaxed final state; seed = the "
                   "preprint's model (none of these)")
    src = p.add_mutually_exclusive_group()
    src.add_argument("--sample", help="built-in fabric sample A..G (homogenised)")
    src.add_argument("--case", help="measurement case: case.toml or its folder")
    p.add_argument("--mold", default="punch_die", choices=["punch_die", "sphere"],
                   help="mould (default punch_die; sphere: the sheet draped under gravity "
                   "over a fixed ball below it, a BDF1 drape, see above)")
    p.add_argument("--sphere-radius", default=None,
                   help="--mold sphere: ball radius (default 100mm, or the case's punch "
                   "radius)")
    p.add_argument("--cut-angle", type=float, default=None,
                   help=f"warp angle to the specimen edges, deg (default {cut:g}, or the "
                   "case's)")
    p.add_argument("--element", default="10mm", help="element size, e.g. 5mm, 0.005, 1cm")
    p.add_argument("--side", default=None, help="specimen side (default 450mm or the case's)")
    p.add_argument("--steps", type=int, default=None,
                   help="load steps over the stroke (default 5); --mold sphere: BDF1 time "
                   "steps over --duration (default 30)")
    p.add_argument("--stroke", default=None,
                   help="punch stroke (default 100mm or the case's); --mold sphere: the "
                   "ball's rise into the sheet over the drape (default 0: a fixed ball)")
    p.add_argument("--duration", type=float, default=None,
                   help="simulated time of a BDF1 drape, s (default 3 for --mold sphere, "
                   "1 for --dynamic)")
    p.add_argument("--tool-friction", type=float, default=None,
                   help="Coulomb coefficient between fabric and punch/die (default: the "
                   "physics preset's, or the case's [process]; not the crossover friction "
                   "of the fabric)")
    p.add_argument("--gravity", type=float, default=None,
                   help="gravity g in m/s^2 (default: the physics preset's, or the case's "
                   "[process])")
    p.add_argument("--offset", default=offset,
                   help=f"placement offset dx,dy of the specimen centre (default {offset}), "
                   "e.g. 10mm,5mm")
    p.add_argument("--holder-pressure", type=float, default=None,
                   help="blank-holder pressure on the flange, Pa (default: the case's, "
                   "else none)")
    p.add_argument("--holder", default="pressure", choices=["pressure", "plate"],
                   help="blank holder as a dead-load pressure on the flange nodes "
                   "(default) or as a rigid plate pressed with pressure x flange area")
    p.add_argument("--imperfection", default="0.2mm", help="seeded imperfection amplitude")
    p.add_argument("--seed", type=int, default=0, help="imperfection seed")
    p.add_argument("--self-contact", default=None, help="self-contact thickness, e.g. "
                   "0.5mm; 0 = off (default: the physics preset's, the fabric thickness in "
                   "experiment, off in seed)")
    p.add_argument("--dynamic", action="store_true", help="BDF1 dynamics instead of "
                   "quasi-static (--mold sphere always is)")
    p.add_argument("--friction-passes", type=int, default=0,
                   help="solve each press step again up to N times with the tool "
                   "friction's normal forces from its own solution (tool contacts made "
                   "during a step then have friction in it; default 0)")
    p.add_argument("--friction-tol", type=float, default=0.05,
                   help="friction passes stop once the normal forces used and those of "
                   "the solution differ by at most this fraction of their total "
                   "(default 0.05)")
    p.add_argument("--max-frictionless-slip", default=None, metavar="LENGTH",
                   help="cut a press step back (down to 1/32 of a load increment) while "
                   "its new tool contacts slide farther than this without friction, e.g. "
                   "1mm (the friction term lags the step's starting normal forces; "
                   "default: no limit)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(default_cut=cut, default_tool_friction=tool_friction,
                   default_gravity=gravity)


def register(subparsers) -> None:
    p = subparsers.add_parser("drape", help="drape a fabric sheet into a mould (punch_die)",
                              description=__doc__,
                              formatter_class=argparse.RawDescriptionHelpFormatter)
    add_scene_options(p)
    g = p.add_argument_group("design changes of the sheet (the preprint's studies; on the "
                             "homogenised sheet, in every element)")
    g.add_argument("--shear-ratio", type=float, default=None,
                   help="set a1212 = RATIO * a1111 (linear membrane shear: needs "
                   "--physics seed or a fabric without the unit-cell shear law)")
    g.add_argument("--anisotropy", type=float, default=None,
                   help="a1111/a2222 times RATIO at the same geometric mean (the "
                   "anisotropy effect)")
    g.add_argument("--bending-scale", type=float, default=None,
                   help="bending stiffness D times FACTOR")
    g.add_argument("--inclusions", type=int, default=None,
                   help="N x N stiff square inclusions (half the tile side, A and D x 10) "
                   "in the unchanged fabric; 0 = none")
    p.add_argument("--step-lines", action="store_true",
                   help="one progress line per accepted load step instead of a bar (for "
                   "log files: ensemble and sweep members write them to drape.log)")
    p.add_argument("--qs-inertia", type=float, default=None, metavar="Q",
                   help="quasi-static fictitious inertia of every load step: Q * d_max/h^2 "
                   "per node (default 0.01). Per unit area that is Q d_max/h^4, so at one Q "
                   "a finer mesh is held back more; Q = 0.01 (h / 10 mm)^4 keeps the 10 mm "
                   "value per area. The experiment preset relaxes its final state without "
                   "it; the seed preset's final state carries it")
    p.add_argument("--newton", choices=("auto", "shifted", "projected"), default="auto",
                   help="Newton Hessian policy (default auto: exact where positive "
                   "definite, else element-projected; shifted: a shifted exact Hessian "
                   "tried before projecting, no faster over an ensemble at 10 mm; see "
                   "the README)")
    p.add_argument("--out", default="drape_out", help="output folder (default drape_out)")
    p.add_argument("--no-vtu", action="store_true", help="skip the VTU series")
    p.add_argument("--json", action="store_true", help="print summary.json to stdout")
    p.set_defaults(func=run)


def _last_pass_change(stats) -> float | None:
    """Largest normal_force_change of the press steps' last solutions (a press step
    and its friction passes count once, by the last of them), or None without friction."""
    last = {}
    for s in stats:
        if "normal_force_change" in s and s["stage"] in ("press", "press-friction"):
            last[s["t"]] = s["normal_force_change"]
    return max(last.values(), default=None)


def _length_or_zero(text, name):
    from jaxtex.units import parse_length

    t = str(text).strip()
    if t in ("0", "0.0", "0mm", "0m"):
        return 0.0
    neg = t.startswith("-")
    return (-1.0 if neg else 1.0) * parse_length(t[1:] if neg else t, name)


def scene_inputs(args) -> dict:
    """The drape described by the shared options: dict(name, fabric, mold, process,
    scene keywords of :func:`jaxtex.scenes.drape.drape_scene`)."""
    from jaxtex.scenes import Process
    from jaxtex.scenes.physics import physics_preset

    name, fabric, mold, side, cut, proc = _inputs(args)
    ph = physics_preset(getattr(args, "physics", "experiment"))
    sphere = mold.name == "sphere"
    # an option given wins, then the case's [process] (a case states its own process:
    # absent keys are 0), then the physics preset; the sphere drape always has weight
    defaults = {"tool_friction": ph.tool_friction, "gravity": ph.gravity_m_per_s2}
    if sphere and args.gravity is None:
        args.gravity = SPHERE_GRAVITY_M_PER_S2
    for key in ("tool_friction", "gravity"):
        if getattr(args, f"default_{key}", None) is not None:
            defaults[key] = getattr(args, f"default_{key}")
        if getattr(args, key) is None:
            setattr(args, key, proc.get(key, 0.0) if args.case else defaults[key])
    parts = str(args.offset).split(",")
    if len(parts) != 2:
        raise JaxtexError(f"--offset must be dx,dy (e.g. 10mm,5mm), got {args.offset!r}")
    off = tuple(_length_or_zero(v, "--offset") for v in parts)
    steps = (SPHERE_STEPS if sphere else 5) if args.steps is None else args.steps
    if steps < 1:
        raise JaxtexError(f"--steps must be >= 1, got {steps}")
    duration = getattr(args, "duration", None)
    if duration is None:
        duration = SPHERE_DURATION_S if sphere else 1.0
    if not (math.isfinite(duration) and duration > 0):
        raise JaxtexError(f"--duration must be a time > 0 in s, got {duration}")
    for opt, v in (("--tool-friction", args.tool_friction), ("--gravity", args.gravity)):
        if not (math.isfinite(v) and v >= 0):
            raise JaxtexError(f"{opt} must be a number >= 0, got {v}")
    process = Process(cut_angle_deg=cut, offset_m=off, gravity_m_per_s2=args.gravity,
                      tool_friction=args.tool_friction, stroke_m=mold.stroke,
                      blank_holder_pressure_Pa=float(mold.blank_holder_pressure))
    if sphere and args.gravity == 0 and mold.stroke == 0:
        raise JaxtexError("--gravity 0 with --mold sphere and no --stroke: nothing drapes "
                          "the sheet over the fixed ball")
    from jaxtex.units import parse_length

    kw = dict(side_m=side, element_m=parse_length(args.element, "--element"),
              imperfection_m=_length_or_zero(args.imperfection, "--imperfection"),
              seed=args.seed, n_steps=steps, quasi_static=not (args.dynamic or sphere),
              duration_s=duration,
              friction_passes=getattr(args, "friction_passes", 0),
              friction_tol=getattr(args, "friction_tol", 0.05),
              self_contact_m=None if args.self_contact is None
              else _length_or_zero(args.self_contact, "--self-contact"), physics=ph.name)
    if sphere:
        from jaxtex.scenes.drape import hold_centre_in_plane

        # gravity alone drapes the sheet: its nodal weights (7.8e-5 N on sample A's 10 mm
        # mesh) are far below the seed's force tolerance rtol * a_max * h (8.6e-3 N)
        kw.update(fixed_mask=hold_centre_in_plane, weight_tolerance=True)
    return dict(name=name, fabric=fabric, mold=mold, process=process, scene_kw=kw)


def _inputs(args):
    from jaxtex.mold import punch_die
    from jaxtex.units import parse_length

    side = 0.45
    cut = args.default_cut
    bhp = 0.0
    geo = dict(punch_radius=0.1, die_radius=0.103, die_fillet=0.01, stroke=0.1)
    if args.case:
        from jaxtex.io.case import read_case

        case = read_case(args.case)
        if case.test != "drape":
            raise JaxtexError(f"{case.path}: test = {case.test!r}; jaxtex drape needs a "
                              "drape case")
        fabric = case.fabric
        side, cut = case.side, case.cut_angle_deg
        m = case.mold
        geo = dict(punch_radius=m.punch_radius, die_radius=m.die_radius,
                   die_fillet=m.die_fillet, stroke=m.stroke)
        bhp = m.blank_holder_pressure
        name = case.name
        proc = {k: getattr(case.process, k) for k in case.process.given}
    else:
        fabric = args.sample or "A"
        name = f"sample_{fabric}"
        proc = {}
    if getattr(args, "holder_pressure", None) is not None:
        if not (math.isfinite(args.holder_pressure) and args.holder_pressure >= 0):
            raise JaxtexError(f"--holder-pressure must be a pressure >= 0 in Pa, got "
                              f"{args.holder_pressure}")
        bhp = args.holder_pressure
    if args.side is not None:
        side = parse_length(args.side, "--side")
    if args.stroke is not None and args.mold == "punch_die":
        geo["stroke"] = parse_length(args.stroke, "--stroke")
    if args.cut_angle is not None:
        if not math.isfinite(args.cut_angle):
            raise JaxtexError(f"--cut-angle must be finite, got {args.cut_angle}")
        cut = args.cut_angle
    if args.mold == "punch_die":
        if getattr(args, "sphere_radius", None) is not None:
            raise JaxtexError("--sphere-radius is an option of --mold sphere")
        mold = punch_die(blank_holder_pressure=bhp, holder=getattr(args, "holder", "pressure"),
                         **geo)
    else:
        mold = _sphere_mold(args, geo, bhp)
    return name, fabric, mold, side, cut, proc


#: the sphere drape's defaults: gravity (m/s^2), BDF1 steps and simulated time (s)
SPHERE_GRAVITY_M_PER_S2, SPHERE_STEPS, SPHERE_DURATION_S = 9.81, 30, 3.0


def _sphere_mold(args, geo, bhp):
    """The ``--mold sphere`` ball under the sheet (its pole at the flat sheet, z = 0),
    rising ``--stroke`` (default 0); JaxtexError for an option the sphere has not."""
    from jaxtex.mold import sphere
    from jaxtex.units import parse_length

    if getattr(args, "holder", "pressure") != "pressure":
        raise JaxtexError(f"--holder {args.holder}: the sphere drape has no blank holder")
    if bhp > 0:
        raise JaxtexError("--holder-pressure (or the case's blank-holder pressure) > 0: the "
                          "sphere drape has no blank holder")
    if getattr(args, "friction_passes", 0):
        raise JaxtexError("--friction-passes is for the quasi-static punch_die drape, not "
                          "the BDF1 sphere drape")
    radius = geo["punch_radius"]
    if getattr(args, "sphere_radius", None) is not None:
        radius = parse_length(args.sphere_radius, "--sphere-radius")
    rise = 0.0
    if args.stroke is not None:
        if str(args.stroke).strip().startswith("-"):
            raise JaxtexError(f"--stroke of the sphere (the ball's rise) must be >= 0, got "
                              f"{args.stroke!r}")
        rise = _length_or_zero(args.stroke, "--stroke")
    return sphere(radius=radius, stroke=rise, below=True)


def with_qs_inertia(d: dict, args) -> dict:
    """The scene inputs ``d`` of :func:`scene_inputs` with ``--qs-inertia`` applied."""
    q = getattr(args, "qs_inertia", None)
    if q is not None:
        if not (math.isfinite(q) and q > 0):
            raise JaxtexError(f"--qs-inertia must be a factor > 0, got {q}")
        d["scene_kw"]["qs_inertia"] = q
    return d


def _step_line(k: int, x, st: dict) -> None:
    """One log line per accepted load step (``--step-lines``)."""
    cut = st.get("cutbacks") or 0
    print(f"step {k + 1}: {st['stage']} t={st['t']:.4f}"
          + (f" after {cut} cut-back{'s' if cut > 1 else ''}" if cut else "")
          + f", {st['newton_iterations']} Newton iterations, {st['seconds']:.1f} s "
          f"(this attempt), {time.strftime('%H:%M:%S')}", flush=True)


def run(args) -> int:
    from jaxtex.scenes.drape import DrapeOptions, drape_scene, solve_drape
    from jaxtex.units import parse_length

    slip = getattr(args, "max_frictionless_slip", None)
    slip_m = None if slip is None else parse_length(slip, "--max-frictionless-slip")
    d = with_qs_inertia(scene_inputs(args), args)
    scene = design_changes(drape_scene(d["fabric"], d["process"], d["mold"],
                                       **d["scene_kw"]), args)
    lines = args.step_lines
    res = solve_drape(scene, DrapeOptions(progress=not (args.quiet or lines),
                                          hessian=args.newton, max_frictionless_slip_m=slip_m,
                                          callback=_step_line if lines else None))
    if slip_m is not None:
        res.settings["max_frictionless_slip_limit_m"] = slip_m
    design = {k: getattr(args, k) for k in DESIGN_OPTIONS if getattr(args, k) is not None}
    if design:
        res.settings["design"] = design
    name = d["name"]
    summary = write_outputs(res, args.out, name=name, vtu=not args.no_vtu)
    if args.json:
        print(json.dumps(summary, indent=2))
    else:
        v = summary["final_max_speed_m_s"]
        print(f"{name}: {summary['status']}, {summary['elements']} elements, "
              f"{summary['seconds']:.1f} s, stroke {summary['stroke_reached_m'] * 1e3:.1f} mm, "
              + ("" if v is None else f"final max speed {v * 1e3:.1f} mm/s, ") +
              f"folds {summary['fold_count']}, max fold amplitude "
              f"{summary['max_fold_amplitude_m'] * 1e3:.2f} mm, max penetration "
              f"{summary['max_penetration_m'] * 1e3:.3f} mm -> {args.out}")
    if res.status == "interrupted":
        return 130
    return 0 if res.completed else 1


#: the design options of ``jaxtex drape`` (argparse names), recorded in settings.design
DESIGN_OPTIONS = ("shear_ratio", "anisotropy", "bending_scale", "inclusions")
#: stiffness factor and side fraction of the stiff inclusions of ``--inclusions``
INCLUSION_STIFF_FACTOR, INCLUSION_TILE_FRACTION = 10.0, 0.5


def design_changes(scene, args):
    """The scene with the design options of ``jaxtex drape`` applied to its sheet
    material (``--shear-ratio``, ``--anisotropy``, ``--bending-scale``, ``--inclusions``;
    None = unchanged). Raises JaxtexError for a value out of range."""
    import equinox as eqx

    from jaxtex.effects.drape import Anisotropy
    from jaxtex.sheet.material import mosaic_material

    mat = scene.material
    for opt, v in (("--shear-ratio", args.shear_ratio), ("--anisotropy", args.anisotropy),
                   ("--bending-scale", args.bending_scale)):
        if v is not None and not (math.isfinite(v) and v > 0):
            raise JaxtexError(f"{opt} must be a number > 0, got {v}")
    if args.shear_ratio is not None:
        if mat.shear_law is not None:
            raise JaxtexError("--shear-ratio sets the linear membrane's a1212, but this "
                              "drape's shear is the unit cell's finite-shear law: add "
                              "--physics seed")
        mat = eqx.tree_at(lambda m: m.A, mat, mat.A.at[:, 2, 2].set(
            args.shear_ratio * mat.A[:, 0, 0]))
    if args.bending_scale is not None:
        mat = eqx.tree_at(lambda m: m.D, mat, mat.D * args.bending_scale)
    if args.inclusions is not None:
        if args.inclusions < 0:
            raise JaxtexError(f"--inclusions must be an integer >= 0, got {args.inclusions}")
        if args.inclusions > 0:
            mat = mosaic_material(mat, scene.mesh, {
                "n_tiles": args.inclusions, "tile_fraction": INCLUSION_TILE_FRACTION,
                "stiff_factor": INCLUSION_STIFF_FACTOR, "soft_factor": 1.0})
    scene = eqx.tree_at(lambda s: s.material, scene, mat)
    if args.anisotropy is not None:
        scene = Anisotropy(args.anisotropy).apply(scene)
    return scene


def final_max_speed(res) -> float | None:
    """The largest node speed (m/s) of a BDF1 drape's last step, |x_k - x_{k-1}| / dt_k;
    None for a quasi-static drape or one without a solved step."""
    import numpy as np

    if res.scene.quasi_static or not len(res.states):
        return None
    prev = res.states[-2] if len(res.states) > 1 else res.x0
    t_prev = float(res.loads[-2]) if len(res.states) > 1 else 0.0
    dt = (float(res.loads[-1]) - t_prev) * res.scene.duration_s
    return float(np.max(np.linalg.norm(res.states[-1] - prev, axis=1)) / dt)


def write_outputs(res, out_dir, *, name: str = "drape", vtu: bool = True) -> dict:
    """Write every output file of a :class:`DrapeResult` into ``out_dir``; return summary."""
    import jax.numpy as jnp
    import numpy as np

    from jaxtex.io.ply import write_ply
    from jaxtex.io.states import save_states
    from jaxtex.io.vtu import write_vtu_series
    from jaxtex.metrics import (
        fold_bending_energy,
        fold_list,
        self_intersections,
        wrinkle_metrics,
    )
    from jaxtex.plot.drape import height_map_png, side_view_png

    os.makedirs(out_dir, exist_ok=True)
    files = []
    X = np.asarray(res.mesh.X)
    tris = np.asarray(res.mesh.tris)
    S = res.states if len(res.states) else res.x0[None]
    loads = res.loads if len(res.states) else np.zeros(1)
    save_states(os.path.join(out_dir, "states.npz"), X, tris, S, loads,
                stroke_m=loads * res.mold.stroke, x0=res.x0)
    files.append("states.npz")
    if vtu:
        names = write_vtu_series(os.path.join(out_dir, "vtu"), X, tris, S, loads)
        files += [os.path.join("vtu", n) for n in names if n.endswith(".pvd")]
    final = res.final
    write_ply(os.path.join(out_dir, "final.ply"), final, binary=True,
              comment=f"jaxtex drape {name}: final surface, mould frame, m")
    files.append("final.ply")
    crossings = self_intersections(final, tris)
    over_sphere = res.mold.name == "sphere"
    title = name
    if len(res.stroke_m):
        title = (f"{name}: height map (over a sphere, "
                 f"{float(res.loads[-1]) * res.scene.duration_s:.2g} s)" if over_sphere
                 else f"{name}: height map (stroke {res.stroke_m[-1] * 1e3:.0f} mm)")
    height_map_png(os.path.join(out_dir, "height_map.png"), final, tris,
                   crossings=crossings["points"], title=title)
    t_final = float(res.loads[-1]) if len(res.loads) else 0.0
    side_view_png(os.path.join(out_dir, "side_view.png"), final, mold=res.mold, t=t_final,
                  title=f"{name}: side view")
    files += ["height_map.png", "side_view.png"]
    from jaxtex.metrics.outline import draw_in
    from jaxtex.metrics.shear import locking_of, shear_angle_field, shear_summary
    from jaxtex.plot.drape import forming_check_png

    mat = res.material
    gamma = np.asarray(shear_angle_field(final, res.mesh, mat.cut_angle_rad))
    lock = locking_of(mat)
    rot = math.radians(float(res.settings.get("rotation_deg", 0.0)))
    az, din = draw_in(final, float(res.settings["side_m"]), rotation_rad=rot)
    punch = res.contact_force_N[:, 0, 2] if len(res.states) else np.zeros(0)
    forming_check_png(os.path.join(out_dir, "forming_check.png"), stroke_m=res.stroke_m,
                      punch_force_N=punch, azimuth_rad=az, draw_in_m=din, x=final,
                      tris=tris, gamma_rad=gamma, locking_rad=lock,
                      title=f"{name}: punch force, draw-in, shear angle")
    files.append("forming_check.png")
    with open(os.path.join(out_dir, "log.json"), "w") as fh:
        json.dump({"settings": res.settings, "steps": res.log()}, fh, indent=1)
    files.append("log.json")
    w = wrinkle_metrics(final, res.mold, t=t_final, element_m=res.settings["h_m"])
    folds = fold_list(final, res.mold, t=t_final, element_m=res.settings["h_m"])
    fold_energy = float(fold_bending_energy(jnp.asarray(final), res.mold, res.mesh, mat,
                                            t_final))
    from jaxtex.metrics.outline import median_azimuth_change_deg, plan_rotation_deg

    X0 = np.asarray(res.x0)
    summary = {
        "name": name, "status": res.status, "physics": res.settings.get("physics", "seed"),
        "seconds": res.timings["total_s"],
        "compile_seconds": res.timings["compile_s"], "solve_seconds": res.timings["solve_s"],
        "elements": int(res.mesh.n_tris), "nodes": int(res.mesh.n_nodes),
        "element_m": res.settings["h_m"], "steps": len(res.step_stats),
        "newton_iterations": int(sum(s["newton_iterations"] for s in res.step_stats)),
        "stroke_reached_m": float(res.stroke_m[-1]) if len(res.stroke_m) else 0.0,
        "fold_count": w["fold_count"], "fold_count_flange": w["fold_count_flange"],
        "fold_count_wall": w["fold_count_wall"],
        "max_fold_amplitude_m": w["max_fold_amplitude_m"],
        "sector_amplitude_m": w["sector_amplitude_m"],
        # each fold on the middle counting ring: azimuth, amplitude, width, wavelength,
        # orientation to the radial direction (jaxtex.metrics.fold_list)
        "folds": folds,
        "fold_bending_energy_J": fold_energy,
        "final_state_stable": res.step_stats[-1].get("stable") if res.step_stats else None,
        # BDF1: the largest node speed of the last step (how near the sheet is to rest)
        "final_max_speed_m_s": final_max_speed(res),
        "self_intersecting_triangle_pairs": crossings["count"],
        # the flat start's own placement rotation is not a turn of the sheet on the die
        "rotation_about_axis_deg": median_azimuth_change_deg(X0, final),
        "plan_rotation_least_squares_deg": plan_rotation_deg(X0, final),
        # new tool contacts slide without friction for one step (lagged normal forces)
        "max_frictionless_slip_m": max((s["frictionless_slip_m"] for s in res.step_stats
                                        if "frictionless_slip_m" in s), default=None),
        # how far the normal forces the friction used are from those of the state it
        # gave, sum |d lambda| / sum lambda, largest over the press steps as accepted
        # (after their friction passes)
        "max_friction_normal_force_change": _last_pass_change(res.step_stats),
        "max_penetration_m": float(np.max(res.max_penetration_m))
        if len(res.max_penetration_m) else 0.0,
        "punch_force_N": float(res.contact_force_N[-1, 0, 2]) if len(res.states) else 0.0,
        **shear_summary(gamma, lock, np.asarray(res.mesh.area)),
        "draw_in_m": {"mean": float(np.nanmean(din)), "min": float(np.nanmin(din)),
                      "max": float(np.nanmax(din))},
        "ring_profile": w["ring_profile"],
        "settings": {k: v for k, v in res.settings.items()
                     if k not in ("A_voigt_N_per_m", "D_voigt_N_m")},
    }
    files.append("summary.json")
    summary["files"] = files
    with open(os.path.join(out_dir, "summary.json"), "w") as fh:
        json.dump(summary, fh, indent=1)
    return summary
