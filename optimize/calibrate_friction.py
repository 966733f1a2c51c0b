"""Inverse calibration of the crossover friction (and named others) from a shear curve.

Model: the fast-path picture frame (:func:`jaxtex.scenes.shear_frame.fast_force`) with the
unit-cell shear law (:func:`jaxtex.unitcell.shear.shear_law`) of the given fabric.

Parameters that can be fitted (``params``): ``friction`` (the unit cell's crossover
contact parameter), ``jam_modulus`` (Pa, lateral yarn compaction modulus), ``softness``
(contact-onset smoothing), ``slip_angle_deg`` (crossover slip rotation; default no slip).

Method.
* Fitting window: shear angle in ``window_deg`` (default 2..40 deg: below 2 deg the
  curves are dominated by slack and load-cell offset; 40 deg is about where the Cao 2008
  benchmark says the kinematic angle becomes unreliable and locking begins, and where
  wrinkling/compaction, not in the fast path, take over). Measured points outside it are
  ignored.
* Uneven sampling: the model is evaluated at the measured points; each residual is
  weighted by its local spacing (trapezoid weights in the abscissa), so the misfit
  approximates the integral of the squared error and a densely sampled stretch does not
  dominate.
* Optimiser: optax L-BFGS (zoom line search) in log-parameter space on the weighted
  least-squares misfit, jitted. The friction enters through the linear unit cell's
  a1212(friction), which is monotone: the fit runs in log(a1212) (the fast path is cheap
  and pure JAX), and the fitted a1212 is mapped back to the friction by Newton on the unit
  cell (forward-mode tangent). This is an exact reparametrisation: same optimum, and the
  uncertainty maps with the unit cell's slope d a1212 / d friction.
* Uncertainty (Laplace): Gauss-Newton Hessian J^T W J of the residuals at the optimum
  times the residual variance s^2 = sum w r^2 / (n - p) (weights normalised to mean 1);
  standard deviations by the delta method from log space. A parameter the window does not
  constrain (e.g. ``jam_modulus`` with a window below the locking angle) gets
  ``inf``.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from functools import partial

import jax
import jax.numpy as jnp
import numpy as np
import optax

from jaxtex.errors import JaxtexError
from jaxtex.scenes import shear_frame as sf
from jaxtex.unitcell import shear as sl

PARAM_NAMES = ("friction", "jam_modulus", "softness", "slip_angle_deg")
DEFAULT_PARAMS = ("friction", "jam_modulus")
DEFAULT_WINDOW_DEG = (2.0, 40.0)


@dataclass
class Target:
    """Data to fit: abscissa ``x`` (travel m for ``kind='force'``, gamma rad for
    ``'normalised'``), ordinate ``y`` (N or N/m), trapezoid ``weights`` (mean 1)."""

    x: np.ndarray
    y: np.ndarray
    weights: np.ndarray
    kind: str
    frame_side: float = sf.DEFAULT_FRAME_SIDE
    fabric_side: float = sf.DEFAULT_FRAME_SIDE
    window_deg: tuple = DEFAULT_WINDOW_DEG

    @property
    def gamma(self) -> np.ndarray:
        if self.kind == "normalised":
            return self.x
        return np.asarray(sf.shear_angle(self.x, self.frame_side))

    @property
    def unit(self) -> str:
        return "N" if self.kind == "force" else "N/m"


def _trapezoid_weights(x):
    x = np.asarray(x, float)
    if x.size == 1:
        return np.ones(1)
    w = np.empty_like(x)
    w[1:-1] = 0.5 * (x[2:] - x[:-2])
    w[0] = 0.5 * (x[1] - x[0])
    w[-1] = 0.5 * (x[-1] - x[-2])
    w = np.maximum(w, 1e-300)
    return w / w.mean()


def _parse_window(window_deg):
    try:
        lo, hi = (float(v) for v in window_deg)
    except (TypeError, ValueError):
        raise JaxtexError(f"window_deg = {window_deg!r}, expected two angles lo,hi in deg"
                          ) from None
    if not (0.0 <= lo < hi < 89.0):
        raise JaxtexError(f"window_deg = {lo:g},{hi:g}, expected 0 <= lo < hi < 89 deg")
    return lo, hi


def _select(gamma, window):
    lo, hi = window
    g = np.degrees(gamma)
    return (g >= lo - 1e-9) & (g <= hi + 1e-9)


def target_from_curve(curve, *, frame_side=sf.DEFAULT_FRAME_SIDE, fabric_side=None,
                      window_deg=DEFAULT_WINDOW_DEG) -> Target:
    """Target from a measured ``shear.csv`` curve (:class:`jaxtex.io.curve.ShearCurve`)."""
    lf = frame_side if fabric_side is None else fabric_side
    sf._check_frame(frame_side, lf)
    win = _parse_window(window_deg)
    d = np.asarray(curve.displacement_m, float)
    f = np.asarray(curve.force_N, float)
    dmax = (2.0 - math.sqrt(2.0)) * frame_side
    if np.any(d < 0) or np.any(d >= dmax):
        raise JaxtexError(f"{curve.source or 'curve'}: displacement_m must lie in [0, {dmax:.4g})"
                          f" m for a frame side of {frame_side:g} m")
    m = _select(np.asarray(sf.shear_angle(d, frame_side)), win)
    if m.sum() < 3:
        raise JaxtexError(f"{curve.source or 'curve'}: {int(m.sum())} points inside the window "
                          f"{win[0]:g}..{win[1]:g} deg, expected at least 3")
    return Target(d[m], f[m], _trapezoid_weights(d[m]), "force", float(frame_side), float(lf),
                  win)


def target_from_normalised(gamma_deg, f_norm_N_per_m, *,
                           window_deg=DEFAULT_WINDOW_DEG) -> Target:
    """Target from a normalised shear-force curve (Cao 2008 style, N/m vs gamma in deg)."""
    win = _parse_window(window_deg)
    g = np.radians(np.asarray(gamma_deg, float))
    y = np.asarray(f_norm_N_per_m, float)
    m = _select(g, win)
    if m.sum() < 3:
        raise JaxtexError(f"{int(m.sum())} points inside the window {win[0]:g}..{win[1]:g} deg,"
                          " expected at least 3")
    return Target(g[m], y[m], _trapezoid_weights(g[m]), "normalised", window_deg=win)


@dataclass
class CalibrationResult:
    """Fitted parameters (natural units), Laplace standard deviations, misfit."""

    params: dict
    uncertainty: dict
    rms: float
    unit: str
    iterations: int
    seconds: float
    a1212_N_per_m: float
    law: sl.ShearLaw = None
    target: Target = None
    model_y: np.ndarray = None
    history: list = field(default_factory=list)

    def to_json(self) -> dict:
        def clean(v):
            return None if not math.isfinite(v) else v

        out = {"params": self.params,
               "uncertainty": {k: clean(v) for k, v in self.uncertainty.items()},
               "rms_N" if self.unit == "N" else "rms_N_per_m": self.rms,
               "iterations": self.iterations, "seconds": self.seconds,
               "a1212_N_per_m": self.a1212_N_per_m,
               "window_deg": list(self.target.window_deg) if self.target else None}
        return out


def _law(theta, names, fixed, r, t):
    """theta (log-space vector of the free names; friction as log a1212) -> ShearLaw."""
    v = dict(fixed)
    for i, n in enumerate(names):
        v["a1212" if n == "friction" else n] = jnp.exp(theta[i])
    inv_slip = (jnp.zeros(()) if v["slip_angle_deg"] is None
                else 1.0 / jnp.deg2rad(v["slip_angle_deg"]))
    return sl.ShearLaw(a1212=jnp.asarray(v["a1212"], float), inv_slip=inv_slip,
                       jam_stiffness=jnp.asarray(v["jam_modulus"], float) * t * r,
                       cover=jnp.asarray(r), softness=jnp.asarray(v["softness"], float))


def _predict(law, kind, x, L, Lf):
    if kind == "force":
        return sf.fast_force(law, x, L, Lf)
    return sl.normalised_force(law, x)


def _residuals(theta, data, names, kind):
    """Weighted residuals scaled by the data's rms (dimensionless)."""
    law = _law(theta, names, data["fixed"], data["r"], data["t"])
    pred = _predict(law, kind, data["x"], data["L"], data["Lf"])
    return jnp.sqrt(data["w"]) * (pred - data["y"]) / data["yscale"]


@partial(jax.jit, static_argnames=("names", "kind", "max_iter"))
def _fit(theta0, data, tol, *, names, kind, max_iter):
    """optax L-BFGS (zoom line search) on the weighted misfit, the whole loop in one jit
    (compiled once per parameter set, data kind and data length)."""

    def loss(theta):
        rr = _residuals(theta, data, names, kind)
        return 0.5 * jnp.mean(rr * rr)

    opt = optax.lbfgs()
    vg = optax.value_and_grad_from_state(loss)

    def body(carry):
        theta, state, it, _, _ = carry
        value, grad = vg(theta, state=state)
        upd, state = opt.update(grad, state, theta, value=value, grad=grad, value_fn=loss)
        return optax.apply_updates(theta, upd), state, it + 1, value, jnp.max(jnp.abs(grad))

    def cond(carry):
        _, _, it, value, gnorm = carry
        return (it < max_iter) & (gnorm > tol) & jnp.isfinite(value)

    carry = (theta0, opt.init(theta0), jnp.asarray(0), jnp.asarray(1.0), jnp.asarray(jnp.inf))
    theta, _, it, value, gnorm = jax.lax.while_loop(cond, body, carry)
    return theta, it, loss(theta), gnorm


def _initial_a1212(target: Target, cover):
    """Linear least-squares slope of C(gamma) = a gamma on the points below 0.8 x lock."""
    g = target.gamma
    if target.kind == "force":
        c = target.y / (target.fabric_side**2 * np.asarray(sf.dgamma_dtravel(g, target.frame_side)))
    else:
        c = target.y * np.cos(g)
    lock = float(np.min(np.arccos(cover)))
    m = g < 0.8 * lock
    if m.sum() < 2:
        m = np.ones_like(g, bool)
    a = float(np.sum(c[m] * g[m]) / np.sum(g[m] ** 2))
    return a if a > 0 and math.isfinite(a) else 100.0


def calibrate(fabric, target: Target, *, params=DEFAULT_PARAMS, init=None, fixed=None,
              max_iter=300, tol=1e-9) -> CalibrationResult:
    """Fit ``params`` of ``fabric``'s shear law to ``target`` (see the module docstring).

    ``init``: starting values by name (natural units); ``fixed``: values of the non-fitted
    law parameters (``jam_modulus``, ``softness``, ``slip_angle_deg``; ``a1212`` in N/m
    instead of the fabric's friction). Returns a :class:`CalibrationResult`.
    """
    t0 = time.perf_counter()
    names = tuple(params)
    bad = [n for n in names if n not in PARAM_NAMES]
    if bad or not names or len(set(names)) != len(names):
        raise JaxtexError(f"params = {','.join(names)!r}, expected distinct names from "
                          f"{', '.join(PARAM_NAMES)}")
    r_np, t_np = (np.asarray(v) for v in sl.cover_and_thickness(fabric))
    fixed_v = {"a1212": None, "jam_modulus": sl.DEFAULT_JAM_MODULUS_PA,
               "softness": sl.DEFAULT_SOFTNESS, "slip_angle_deg": None}
    fixed_v.update(fixed or {})
    if fixed_v["a1212"] is None and "friction" not in names:
        fixed_v["a1212"] = float(sl.small_strain_a1212(fabric))
    init = dict(init or {})
    start = {"jam_modulus": fixed_v["jam_modulus"], "softness": fixed_v["softness"],
             "slip_angle_deg": fixed_v["slip_angle_deg"] or 5.0}
    if "friction" in names:
        start["friction"] = (sl.a1212_of_friction(fabric, init["friction"])[0]
                             if "friction" in init else _initial_a1212(target, r_np))
    for k, v in init.items():
        if k != "friction":
            start[k] = float(v)
    theta0 = jnp.log(jnp.array([float(start[n]) for n in names]))
    fx = {k: (None if v is None else jnp.asarray(float(v))) for k, v in fixed_v.items()}
    if "friction" in names:
        fx["a1212"] = jnp.asarray(1.0)  # placeholder, replaced by theta
    data = {"fixed": fx, "r": jnp.asarray(r_np), "t": jnp.asarray(t_np),
            "x": jnp.asarray(target.x), "y": jnp.asarray(target.y),
            "w": jnp.asarray(target.weights),
            "L": jnp.asarray(float(target.frame_side)),
            "Lf": jnp.asarray(float(target.fabric_side)),
            "yscale": jnp.asarray(float(np.sqrt(np.mean(target.y**2))) or 1.0)}
    theta, it, value, gnorm = _fit(theta0, data, jnp.asarray(tol), names=names,
                                   kind=target.kind, max_iter=int(max_iter))
    it = int(it)
    if not math.isfinite(float(value)):
        raise JaxtexError("calibration diverged (non-finite misfit); try another --window-deg "
                          "or other starting values")
    yscale = float(data["yscale"])

    def residuals(th):
        return _residuals(th, data, names, target.kind)

    theta_np = np.asarray(theta)
    # Laplace: Gauss-Newton Hessian in log space, residual variance from the misfit
    J = np.asarray(jax.jacfwd(residuals)(theta)) * yscale
    res = np.asarray(residuals(theta)) * yscale
    n, p = res.size, len(names)
    s2 = float(res @ res) / max(n - p, 1)
    H = J.T @ J
    try:
        ev = np.linalg.eigvalsh(H)
        if ev.min() <= 1e-12 * max(ev.max(), 1e-300):
            raise np.linalg.LinAlgError
        cov = s2 * np.linalg.inv(H)
        sd_log = np.sqrt(np.maximum(np.diag(cov), 0.0))
    except np.linalg.LinAlgError:
        cov = None
        sd_log = np.full(p, np.inf)
        # singular: constrained parameters get their conditional sd (others held at the
        # optimum), unconstrained ones inf
        for i in range(p):
            if H[i, i] > 1e-12 * max(np.max(np.diag(H)), 1e-300):
                sd_log[i] = math.sqrt(s2 / H[i, i])
    out_p, out_sd = {}, {}
    a_fit = None
    for i, nme in enumerate(names):
        val = float(np.exp(theta_np[i]))
        sd = val * float(sd_log[i])
        if nme == "friction":
            a_fit = val
            mu, slope = sl.friction_for_a1212(fabric, val)
            out_p["friction"] = mu
            out_sd["friction"] = sd / slope if math.isfinite(sd) else math.inf
        else:
            out_p[nme] = val
            out_sd[nme] = sd
    law = _law(theta, names, fx, data["r"], data["t"])
    if a_fit is None:
        a_fit = float(fixed_v["a1212"])
    model_y = np.asarray(_predict(law, target.kind, data["x"], data["L"], data["Lf"]))
    rms = float(np.sqrt(np.mean((model_y - target.y) ** 2)))
    return CalibrationResult(out_p, out_sd, rms, target.unit, it, time.perf_counter() - t0,
                             a_fit, law, target, model_y)
