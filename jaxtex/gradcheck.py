"""Check the gradients of a drape setup: adjoint (``jax.grad``) vs central differences.

Differentiable simulators can return silently wrong, zero or NaN gradients through
contact and buckling; :func:`gradcheck` shows a user whether theirs are right.

**Metric** (smooth, documented in :mod:`jaxtex.metrics.wrinkles`): ``fold_measure`` of
the final state, the area-weighted RMS out-of-surface deviation (m) of the wall and
flange nodes after removing its axisymmetric (ring-mean) part -- zero for a fold-free
axisymmetric drape.

**Parameters** are the dotted paths of the inputs: ``fabric.<FabricSpec leaf>`` (e.g.
``fabric.friction``, ``fabric.warp.density_per_m``), ``process.<Process field>``
(``process.offset_m[0]`` for a component), ``mold.punch_radius``, ``mold.die_radius``,
``mold.die_fillet`` (the punch radius moves with the punch centre, so its pole still
starts on the die-top plane).

**Finite differences**: central, step h = ``rel_step`` (1e-4) x max(|value|, typical
scale of the parameter: 90 deg, the range, for angles, 10 mm for offsets, 0.1 for the
tool friction, 1 m/s^2 for gravity), every run with the solver constants of the base scene (contact
penalty, quasi-static inertia, force tolerances) held fixed, at the tight force tolerance
``rtol`` (1e-11 of a_max h per node; the soft in-plane modes of the quasi-static inertia
turn a looser tolerance into FD noise). Measured on the command's example (sample A,
250 mm, 10 mm elements, 50 mm stroke): steps of 1e-3 x value crossed contact and
stick-slip transitions of single nodes (the punch radius' difference was 300x its
derivative); steps of 1e-4 at rtol 1e-9 were noise-limited for the small derivatives.
Even at rtol 1e-11 (and 1e-13) the metric of a solve carries a round-off jitter of
~1.5e-12 m (4e-10 of its value, the conditioning of contact penalty against the
quasi-static inertia), which a two-point difference of a small derivative divides by
2 h: the offset y derivative of the example (5.6e-4, 2 % of the x one, with a
curvature that forbids a larger step) came out 1.6-1.8e-3 off. A check whose two-point
error exceeds ``refine_above`` therefore gets four more runs (+-2h, +-3h) and reports
the slope of the least-squares quadratic through the seven values (the two-point value
kept as ``finite_difference_two_point``, the fit's residual as ``metric_jitter`` and
the slope's ``fd_standard_error``); on the example 3.1e-4.
**Quasi-static inertia** (``qs_inertia``, default :data:`QS_INERTIA` = 1.0, i.e.
c = 1.0 d_max / h^2 per node; the drape's own default is 1e-2). Each quasi-static load
step minimises the potential plus c/2 |x - x_prev|^2. Where a fold snaps through, a
small c lets the Newton solve jump to whichever neighbouring fold branch its iterates
fall into, so the final state is not a continuous function of the inputs and a
central difference straddles a jump. Measured on the command's example since the
filament bending model (A's d11 7x lower, more and softer folds): at c = 1e-2 d_max/h^2
all 11 checks were flagged (nonlinearity ~1, steps of 1e-4 relative), with 25 load
steps 8 of 11 flagged, with 50 steps 1 flagged and 2 more above 1e-3 (22 min); at
c = 1.0 d_max/h^2 and 5 steps the
snap is spread over several steps, every step has one minimiser, and the checks agree
(``benchmarks/results/gradcheck.json``). The adjoint is the same code at any c; what is
checked is the gradient of the drape at this c, which the report states
(``base_point.qs_inertia``). ``--qs-inertia 0.01`` checks at the drape's default.
The gradient-direction check perturbs all parameters at once along the adjoint gradient
(in units of their scales). A check whose
two runs end on different fold branches (different fold count or a different stability
of the final state, or final states that are not a linear function of the step: the
``nonlinearity`` |x+ + x- - 2 x0|_max / |x+ - x-|_max above 0.1, where a smooth branch
gives O(h)) is flagged ``"branch_changed": true`` and has no relative error.
"""

from __future__ import annotations

import re
import sys
import time
from collections.abc import Callable

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from jaxtex.errors import JaxtexError

DEFAULT_WRT = ("fabric.friction", "fabric.warp.density_per_m", "fabric.warp.semi_width_m",
               "fabric.warp.tensile_stiffness_N", "process.cut_angle_deg",
               "process.tool_friction", "process.gravity_m_per_s2", "process.offset_m[0]",
               "process.offset_m[1]", "mold.punch_radius")
#: quasi-static inertia factor of the checked drape (module docstring)
QS_INERTIA = 1.0
# typical magnitudes (the FD step floor for parameters whose value is 0)
SCALES = {"process.cut_angle_deg": 90.0, "process.rotation_deg": 90.0,
          "process.offset_m": 1e-2, "process.tool_friction": 0.1,
          "process.gravity_m_per_s2": 1.0, "process.blank_holder_pressure_Pa": 100.0}
MOLD_FIELDS = {"punch_radius": (0, "radius"), "die_radius": (1, "radius"),
               "die_fillet": (1, "fillet")}
_PATH = re.compile(r"^(fabric|process|mold)((?:\.[A-Za-z_][A-Za-z0-9_]*)+)(?:\[(\d+)\])?$")


def _parse(name: str):
    m = _PATH.match(name)
    if not m:
        raise JaxtexError(f"--wrt: {name!r} is not a parameter path like fabric.friction, "
                          "process.tool_friction, process.offset_m[0] or mold.punch_radius")
    root, dotted, index = m.group(1), m.group(2)[1:].split("."), m.group(3)
    return root, dotted, None if index is None else int(index)


def leaf_getter(parts, root=None) -> Callable:
    """``get(obj) -> obj.<parts[0]>.<parts[1]>...`` (``obj[root]`` first when given): the
    attribute path of a dotted input name such as ``fabric.warp.density_per_m``, usable
    in ``eqx.tree_at``. Shared by the gradient check and the sweeps."""
    parts = tuple(parts)

    def get(obj):
        if root is not None:
            obj = obj[root]
        for part in parts:
            obj = getattr(obj, part)
        return obj

    return get


def _getter(name: str, inputs: dict) -> Callable:
    """A function inputs -> the parameter's array (for eqx.tree_at), checked on ``inputs``."""
    root, dotted, _ = _parse(name)
    if root == "mold":
        if len(dotted) != 1 or dotted[0] not in MOLD_FIELDS:
            raise JaxtexError(f"--wrt: unknown mould field {name!r} (known: "
                              f"{', '.join('mold.' + k for k in MOLD_FIELDS)})")
        body, field = MOLD_FIELDS[dotted[0]]
        if len(inputs["mold"].bodies) <= body or not hasattr(inputs["mold"].bodies[body], field):
            raise JaxtexError(f"--wrt: the {inputs['mold'].name} mould has no {dotted[0]}")
        return lambda d: getattr(d["mold"].bodies[body], field)
    if root == "fabric" and inputs["fabric"] is None:
        raise JaxtexError(f"--wrt {name}: fabric.* parameters need a FabricSpec (--sample), "
                          "not stiffness entries")

    get = leaf_getter(dotted, root)
    try:
        v = get(inputs)
    except AttributeError:
        raise JaxtexError(f"--wrt: {name!r} names no input (fabric.<FabricSpec leaf>, "
                          f"process.<field>, mold.<field>)") from None
    if not (hasattr(v, "dtype") and jnp.issubdtype(v.dtype, jnp.inexact)):
        raise JaxtexError(f"--wrt: {name!r} is not a continuous parameter")
    return get


def _value(name, inputs):
    v = _getter(name, inputs)(inputs)
    idx = _parse(name)[2]
    return float(v if idx is None else v[idx])


def _shift(inputs: dict, name: str, delta):
    """``inputs`` with parameter ``name`` moved by ``delta`` (linear in ``delta``). The
    punch radius moves with its centre, so that its pole stays on the die-top plane at
    the start (a bigger punch, not an earlier contact)."""
    get = _getter(name, inputs)
    idx = _parse(name)[2]
    v = get(inputs)
    new = v + delta if idx is None else v.at[idx].add(delta)
    out = eqx.tree_at(get, inputs, new)
    if name == "mold.punch_radius":
        out = eqx.tree_at(lambda d: d["mold"].bodies[0].offset0, out,
                          out["mold"].bodies[0].offset0.at[2].add(delta))
    return out


def _directional(grad, inputs, name) -> float:
    """The adjoint derivative along the perturbation of :func:`_shift` (grad . tangent)."""
    moved = _shift(inputs, name, 1.0)
    pairs = zip(jax.tree_util.tree_leaves(eqx.filter(grad, eqx.is_inexact_array)),
                jax.tree_util.tree_leaves(eqx.filter(moved, eqx.is_inexact_array)),
                jax.tree_util.tree_leaves(eqx.filter(inputs, eqx.is_inexact_array)),
                strict=True)
    return float(sum(jnp.sum(g * (m - x)) for g, m, x in pairs))


def _scale(name, value):
    root, dotted, _ = _parse(name)
    key = f"{root}.{'.'.join(dotted)}"
    return max(abs(value), SCALES.get(key, 0.0)) or 1.0


def explicit_yarn_axes(spec):
    """``spec`` with the derived yarn semi-axes written in explicitly (a semi-axis given
    as 0 is derived, and a derivative at the switch is meaningless)."""
    from jaxtex.unitcell.geometry import yarn_section

    for side in ("warp", "weft"):
        y = getattr(spec, side)
        a, b = yarn_section(y, 1.0 / y.density_per_m)
        spec = eqx.tree_at(lambda f, s=side: (getattr(f, s).semi_width_m,
                                              getattr(f, s).semi_thickness_m), spec,
                           (jnp.asarray(float(a)), jnp.asarray(float(b))))
    return spec


def gradcheck(fabric, process, mold, *, wrt=DEFAULT_WRT, rel_step: float = 1e-4,
              rtol: float = 1e-11, refine_above: float | None = 1e-3,
              log: Callable[[str], None] | None = None, **scene_kw) -> dict:
    """Adjoint vs central-difference gradients of the fold measure (module docstring).

    ``fabric`` a FabricSpec (or stiffness entries: then no ``fabric.*``), ``process`` a
    :class:`~jaxtex.scenes.process.Process`, ``mold`` a Mold; ``scene_kw`` the other
    :func:`~jaxtex.scenes.drape.drape_scene` keywords. Returns the JSON-ready report
    ``{"metric", "base_point", "rtol", "fd_step_rule", "checks": [...], "seconds"}``.
    ``refine_above``: a check whose two-point difference disagrees by more than this
    (relative) gets four more runs and the least-squares slope (module docstring); None:
    never.
    """
    from jaxtex.metrics.wrinkles import fold_measure, wrinkle_metrics
    from jaxtex.scenes import drape_scene, drape_states, last_result
    from jaxtex.scenes.differentiable import one_line_errors
    from jaxtex.scenes.drape import node_areas

    t0 = time.perf_counter()
    scene_kw = {"qs_inertia": QS_INERTIA, **scene_kw}
    say = log or (lambda s: print(s, file=sys.stderr, flush=True))
    fixed_fabric = None
    if hasattr(fabric, "warp"):
        fabric = explicit_yarn_axes(fabric)
    else:
        # stiffness entries (a case): not differentiated here, held as a constant
        from jaxtex.sheet.handover import resolve_stiffness

        fixed_fabric, fabric = resolve_stiffness(fabric)[0], None
    inputs = {"fabric": fabric, "process": process, "mold": mold}
    wrt = list(wrt)
    for name in wrt:
        _getter(name, inputs)
    base = drape_scene(fixed_fabric if fabric is None else fabric, process, mold, rtol=rtol,
                       **scene_kw)
    area = node_areas(base.mesh)
    consts = base.constants

    # jitted: the scene building and the adjoint's cotangent algebra compile once instead
    # of dispatching (and, in a fresh process, compiling) hundreds of eager operations
    @eqx.filter_jit
    def metric(d):
        s = drape_scene(d["fabric"] if fixed_fabric is None else fixed_fabric, d["process"],
                        d["mold"], rtol=rtol, constants=consts, **scene_kw)
        x = drape_states(s)[-1]
        return fold_measure(x, d["mold"], area, t=1.0)

    value_and_grad = eqx.filter_jit(jax.value_and_grad(metric))

    def branch():
        """(branch signature, final state) of the latest solve."""
        res = last_result()
        w = wrinkle_metrics(res.final, res.mold, t=1.0, element_m=res.scene.h_m)
        return (int(w["fold_count"]), res.step_stats[-1].get("stable")), res.final

    def run(d):
        """(metric value, (branch signature, final state)) of one solve."""
        return float(metric(d)), branch()

    say(f"gradcheck: forward + adjoint ({base.mesh.n_nodes} nodes)")
    with one_line_errors():
        value, grad = value_and_grad(inputs)
        # the backward pass reuses the forward solve: its branch is the base point's
        return _fd_checks(inputs, wrt, value, grad, run, branch(), rel_step, say, t0,
                          scene_kw, rtol, refine_above)


def _fd_checks(inputs, wrt, value, grad, run, branch0, rel_step, say, t0, scene_kw, rtol,
               refine_above):
    """The central differences along each parameter and along the gradient."""
    checks = []
    for name in wrt:
        v = _value(name, inputs)
        h = rel_step * _scale(name, v)
        analytic = _directional(grad, inputs, name)
        say(f"gradcheck: {name} = {v:.6g}, step {h:.3g}")
        (fp, bp), (fm, bm) = run(_shift(inputs, name, h)), run(_shift(inputs, name, -h))
        entry = _entry(name, analytic, fp, fm, h, bp, bm, branch0, value=v, step=h)
        if (refine_above is not None and entry["relative_error"] is not None
                and entry["relative_error"] > refine_above):
            say(f"gradcheck: {name}: two-point error {entry['relative_error']:.2e}; "
                "least-squares slope over +-h, +-2h, +-3h")
            more = {k: run(_shift(inputs, name, k * h)) for k in (-3, -2, 2, 3)}
            entry = _refine(entry, value, {-1: (fm, bm), 1: (fp, bp), **more}, branch0)
        checks.append(entry)
    # along the gradient itself, in the parameters' own scales
    sc = np.array([_scale(c["parameter"], c["value"]) for c in checks])
    ga = np.array([c["analytic"] for c in checks]) * sc
    norm = float(np.linalg.norm(ga))
    if norm > 0:
        u = ga / norm
        h = rel_step

        def along(s):
            d = inputs
            for c, ui, si in zip(checks, u, sc, strict=True):
                d = _shift(d, c["parameter"], s * ui * si)
            return run(d)

        say("gradcheck: along the gradient direction")
        (fp, bp), (fm, bm) = along(h), along(-h)
        checks.append(_entry("direction", norm, fp, fm, h, bp, bm, branch0, value=0.0,
                             step=h))
    return {"metric": "fold_measure_m: area-weighted RMS deviation (m) of wall+flange "
                      "nodes from the die surface, axisymmetric ring mean removed",
            "value": float(value), "base_point": _base_point(inputs, scene_kw),
            "rtol": rtol,
            "fd_step_rule": f"central difference, h = {rel_step:g} * max(|value|, "
                            "typical scale); direction: h = "
                            f"{rel_step:g} along the unit gradient in scaled units"
                            + ("" if refine_above is None else
                               f"; a check above {refine_above:g}: least-squares slope of "
                               "a quadratic through f(k h), k = -3..3"),
            "checks": checks, "seconds": time.perf_counter() - t0}


def _entry(name, analytic, fp, fm, h, bp, bm, b0, *, value, step):
    fd = (fp - fm) / (2.0 * h)
    (sp, xp), (sm, xm), (s0, x0) = bp, bm, b0
    spread = float(np.max(np.abs(xp - xm)))
    nonlin = float(np.max(np.abs(xp + xm - 2.0 * x0))) / spread if spread > 0 else 0.0
    changed = not (sp == sm == s0) or nonlin > 0.1
    denom = max(abs(analytic), abs(fd))
    rel = None if changed or denom == 0 else abs(analytic - fd) / denom
    return {"parameter": name, "value": value, "step": step, "analytic": analytic,
            "finite_difference": fd, "relative_error": rel, "branch_changed": changed,
            "nonlinearity": nonlin}


def _refine(entry, f0, runs, b0):
    """``entry`` with the slope of the least-squares quadratic through f(k h), k = -3..3
    (``runs`` {k: (f, (branch, x))} for k != 0, ``f0`` at k = 0): the solver's round-off
    jitter of the metric averages down by sqrt(28 / 2) against the two-point difference,
    and the fit's residual gives the slope's standard error."""
    h = entry["step"]
    ks = np.array(sorted(runs) + [0])
    fs = np.array([runs[k][0] for k in sorted(runs)] + [f0])
    coef = np.polyfit(ks * h, fs, 2)
    resid = fs - np.polyval(coef, ks * h)
    dof = len(ks) - 3
    sigma = float(np.sqrt(np.sum(resid**2) / dof))
    slope = float(coef[1])
    same = all(runs[k][1][0] == b0[0] for k in runs)
    denom = max(abs(entry["analytic"]), abs(slope))
    out = dict(entry, finite_difference_two_point=entry["finite_difference"],
               finite_difference=slope, points=int(len(ks)),
               metric_jitter=sigma, fd_standard_error=sigma / (h * float(np.sqrt(np.sum(ks**2)))))
    if not same:
        out.update(branch_changed=True, relative_error=None)
    elif not entry["branch_changed"]:
        out["relative_error"] = abs(entry["analytic"] - slope) / denom if denom else None
    return out


def _base_point(inputs, scene_kw) -> dict:
    from jaxtex.scenes.process import process_dict

    out = {"process": process_dict(inputs["process"]),
           "mold": {k: float(getattr(inputs["mold"].bodies[b], f))
                    for k, (b, f) in MOLD_FIELDS.items()
                    if len(inputs["mold"].bodies) > b
                    and hasattr(inputs["mold"].bodies[b], f)}}
    out.update({k: (float(v) if isinstance(v, (int, float)) else str(v))
                for k, v in scene_kw.items() if not callable(v)})
    return out

