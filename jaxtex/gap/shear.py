r"""Sim-to-real gap diagnosis of a shear-frame (picture-frame) curve.

Given a measured curve on the shear-angle grid (:mod:`jaxtex.gap.measure`) and the
nominal :class:`~jaxtex.scenes.frame_scene.ShearFrameScene` of the test, say how far
simulation and measurement differ, in which band of shear angle, which effect of the
library (:mod:`jaxtex.effects.shear_frame`) explains it with which parameters, and how
sure that is.

**Spread.** The nominal model is deterministic, a real test is not: each specimen is
cut and clamped with a small yarn-angle error. The nominal ensemble has
:data:`ENSEMBLE_SIZE` members whose yarns lie at a random angle, normal with standard
deviation :data:`IMPERFECTION_DEG` (stratified draws: the ensemble's sample variance is
exactly that) (the cutting and clamping tolerance of a careful
laboratory; an assumption, stated). Its covariance over the grid plus the measurement's
own noise (``sigma`` per bin) is the covariance C against which every gap and every
improvement is judged; ``spread`` is sqrt(mean diag C) over the measured bins (N, or the
curve's unit), the rms gap that a nominal specimen shows by itself.

**Gap.** ``gap`` is the rms difference between measured and simulated curve over the
measured bins (``rms_force_N``); ``where`` splits its square by the bands of
``spec/measurement-case.md`` (low < 15 deg <= mid < 35 deg <= high).

**Fits.** Each effect is fitted in dimensionless parameters z (its ``scale()``; the clamp
slip limit as ln(F_lim / max |F_measured|), since its nominal value is infinite) by
Levenberg-Marquardt on the whitened residual L^-1 (y - f(z)) (C = L L^T), with the
Jacobian by forward-mode autodiff (``jax.jacfwd``) of the pure-JAX frame model, from
several starts (:data:`STARTS`): misalignment's first derivative vanishes at 0 by symmetry
(a balanced fabric stretches as alpha^2) and clamp slip has none at an infinite limit, so
both start at trial values, never at the nominal point.

**Evidence** (the ranking statistic, nats, higher is better): the Laplace approximation
of the log Bayes factor of "nominal + effect" against "nominal", with a uniform prior on
the documented parameter ranges (:data:`PRIOR`, volume V in z units):

    evidence = (chi2_nominal - chi2_fit) / 2 - ln(V / V_post),
    ln V_post = min(k/2 ln 2 pi - 1/2 ln det(J^T J), ln V)

(chi2 the Mahalanobis misfit under C, J the whitened Jacobian at the fit, k the number of
parameters). The second term is the Occam factor: a parameter costs the log of how much
of its prior range the data rule out; an effect that moves nothing costs nothing and
gains nothing (evidence ~ 0). Misalignment gets ln 2 for its two symmetric modes.

**Identifiable**: the fitted effect moves the simulated curve beyond the spread by enough
to be named: with d^2 = (f_fit - f_nom)^T C^-1 (f_fit - f_nom) its noise-free evidence
d^2 / 2 - ln(V / V_post) exceeds :data:`EVIDENCE_THRESHOLD` (:func:`is_identifiable`;
the self-test's generator judges a planted effect by the same rule).

**Diagnosis**: the identifiable candidate of highest evidence if that evidence exceeds
:data:`EVIDENCE_THRESHOLD` (3 nats, a Bayes factor of 20: "strong" on the Kass-Raftery
scale) and it shrinks the reported gap (the fit weighs bins by the spread, the gap does
not: a fit that trades a large raw residual where the spread is large for small ones
where it is small is not a diagnosis), else ``"none"``; also ``"none"`` when the
nominal gap is within the spread (its chi2 below the 99 % point of chi-square with n
degrees of freedom, n the measured bins): then there is nothing to explain. Candidates
within :data:`TIE_NATS` of the diagnosis are ``tied_with`` it, and the band where their
fitted curves differ most (in spreads) is the ``separating_measurement``.

**Uncertainty**: one standard deviation of each fitted parameter from the Laplace
covariance (J^T J)^-1 with the covariance C re-evaluated on the ensemble around the
fitted state (a specimen's yarn-angle error moves a misaligned frame's curve to first
order, the nominal one only to second), inflated by chi2_fit / (n - k) when the fit
leaves more misfit than that spread allows.
"""

from __future__ import annotations

import dataclasses
import math

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from jaxtex.effects.shear_frame import SHEAR_FRAME_EFFECTS
from jaxtex.gap.measure import ShearData
from jaxtex.scenes.frame_scene import ShearFrameScene, frame_force
from jaxtex.scenes.shear_frame import normalise, travel_of_angle

ENSEMBLE_SIZE = 32
IMPERFECTION_DEG = 0.5
EVIDENCE_THRESHOLD = 3.0
TIE_NATS = 2.0
BANDS = (("low_shear", 0.0, 15.0), ("mid_shear", 15.0, 35.0), ("high_shear", 35.0, 90.0))
# uniform prior ranges of each effect's parameters (parameter units)
PRIOR = {"misalignment": {"angle_deg": (-15.0, 15.0)},
         "compaction": {"onset_deg": (10.0, 65.0), "stiffness": (0.0, 5000.0)},
         "clamp_slip": {"force_limit_rel": (math.log(0.05), math.log(2.0))}}
# starting points in parameter units (clamp slip: F_lim / max |F_measured|)
STARTS = {"misalignment": [{"angle_deg": a} for a in (1.0, 3.0, 6.0, 10.0)],
          "compaction": [{"onset_deg": o, "stiffness": 100.0}
                         for o in (15.0, 22.0, 30.0, 38.0, 46.0, 55.0)],
          "clamp_slip": [{"force_limit_rel": r} for r in (0.3, 0.6, 0.9, 1.2)]}


# ----------------------------------------------------------------- the model on the grid


def predict(scene: ShearFrameScene, data: ShearData) -> jax.Array:
    """The scene's curve at the grid angles of ``data`` in its unit: crosshead force (N)
    or Cao 2008 normalised shear force (N/m). Pure JAX (grad/jacfwd/vmap in the scene)."""
    return _predict_at(scene, jnp.asarray(data.gamma_rad), data.unit)


def _predict_at(scene, gamma, unit: str):
    L = scene.frame_side_m
    travel = travel_of_angle(gamma, L)
    f = frame_force(scene, travel)
    if unit == "N/m":
        return normalise(f, travel, L, scene.fabric_side_m)
    return f


def _effect_of(name: str, z: dict, fmax: float):
    """The effect ``name`` at parameters ``z`` (parameter units; the clamp limit as
    ``force_limit_rel`` = ln(F_lim / fmax))."""
    cls = SHEAR_FRAME_EFFECTS[name]
    if name == "clamp_slip":
        return cls(1.0).with_params(force_limit=jnp.exp(z["force_limit_rel"]) * fmax)
    return cls().with_params(**z)


def effect_params(name: str, z: dict, fmax: float) -> dict:
    """Report parameters (the spec's keys and units) of fit parameters ``z``."""
    if name == "clamp_slip":
        return {"force_limit": float(math.exp(float(z["force_limit_rel"])) * fmax)}
    return {k: float(v) for k, v in z.items()}


def apply_fit(scene, name, z, fmax):
    """``scene`` with effect ``name`` at fit parameters ``z``."""
    return _effect_of(name, z, fmax).apply(scene)


# ----------------------------------------------------------------- spread


def ensemble(scene: ShearFrameScene, data: ShearData, *, n: int = ENSEMBLE_SIZE,
             sigma_deg: float = IMPERFECTION_DEG, seed: int = 0) -> np.ndarray:
    """(n, k) curves of nominal specimens with random yarn-angle errors (deg rms)."""
    # stratified normal draws (quantiles at (i + 1/2)/n, shuffled, scaled to unit sample
    # variance): the ensemble's variance is the stated one, not a sampling accident
    q = np.asarray(jax.scipy.special.ndtri((np.arange(n) + 0.5) / n))
    q = np.random.default_rng(seed).permutation(q / q.std(ddof=1))
    base = float(scene.misalignment_rad)
    angles = base + np.radians(sigma_deg) * q

    def one(a):
        return predict(eqx.tree_at(lambda s: s.misalignment_rad, scene, a), data)

    return np.asarray(jax.vmap(one)(jnp.asarray(angles)))


def covariance(data: ShearData, members: np.ndarray) -> np.ndarray:
    """C over the grid: the ensemble covariance plus the bins' noise variance; masked
    bins get unit variance (their residuals are zeroed)."""
    m = np.asarray(data.mask)
    dev = members - members.mean(axis=0)
    C = dev.T @ dev / max(1, members.shape[0] - 1)
    C = C * np.outer(m, m)
    C[np.diag_indices_from(C)] += np.where(m, data.sigma**2, 1.0)
    return C


# ----------------------------------------------------------------- fitting


@dataclasses.dataclass
class Fit:
    """One fitted candidate effect (parameter units; ``z`` fit coordinates)."""

    effect: str
    z: dict
    params: dict
    curve: np.ndarray
    chi2: float
    gap: float
    shrink: float
    evidence: float
    identifiable: bool
    uncertainty: dict
    moved: float


def _whitener(C):
    return np.linalg.cholesky(C)


@eqx.filter_jit
def _whitened(zv, name: str, scene, gamma, y, Li, mask, sc, fmax, unit: str):
    """Whitened residual L^-1 (y - f(z)) over the grid (masked bins 0)."""
    keys = list(PRIOR[name])
    z = {k: zv[i] * sc[i] for i, k in enumerate(keys)}
    f = _predict_at(apply_fit(scene, name, z, fmax), gamma, unit)
    return Li @ jnp.where(mask, y - f, 0.0)


_whitened_jac = eqx.filter_jit(jax.jacfwd(_whitened))


def _lm(args, z0: np.ndarray, lo: np.ndarray, hi: np.ndarray, *, iters: int = 60):
    """Levenberg-Marquardt on the whitened residual of fit ``args`` (box-clipped z)."""
    def rf(z):
        return np.asarray(_whitened(jnp.asarray(z), *args))

    def jac(z):
        return np.asarray(_whitened_jac(jnp.asarray(z), *args))

    z = np.clip(z0, lo, hi)
    r = rf(z)
    cost = float(r @ r)
    lam = 1e-3
    for _ in range(iters):
        J = jac(z)
        A = J.T @ J
        g = J.T @ r
        improved, rel = False, 0.0
        for _ in range(12):
            step = np.linalg.solve(A + lam * np.diag(np.diag(A) + 1e-12), -g)
            zn = np.clip(z + step, lo, hi)
            rn = rf(zn)
            cn = float(rn @ rn)
            if np.isfinite(cn) and cn < cost:
                improved = True
                rel = (cost - cn) / max(cost, 1e-300)
                z, r, cost = zn, rn, cn
                lam = max(lam / 3.0, 1e-9)
                break
            lam *= 4.0
        if not improved or rel < 1e-10:
            break
    return z, r, cost, jac(z)


def _keys(name):
    return list(PRIOR[name])


def _setup(name: str, scene, data: ShearData, Lw: np.ndarray):
    """(keys, scales, lower, upper bounds in z, kernel args, fmax) of a fit."""
    keys = _keys(name)
    m = np.asarray(data.mask)
    y = np.where(m, data.value, 0.0)
    fmax = float(np.max(np.abs(data.value[m])))
    scales = {k: float(v) for k, v in SHEAR_FRAME_EFFECTS[name]().scale().items()
              if k in keys}
    scales.setdefault("force_limit_rel", 1.0)
    sc = np.array([scales[k] for k in keys])
    lo = np.array([PRIOR[name][k][0] for k in keys]) / sc
    hi = np.array([PRIOR[name][k][1] for k in keys]) / sc
    args = (name, scene, jnp.asarray(data.gamma_rad), jnp.asarray(y),
            jnp.asarray(np.linalg.inv(Lw)), jnp.asarray(m), jnp.asarray(sc),
            jnp.asarray(fmax), data.unit)
    return keys, sc, lo, hi, args, fmax


def occam(name: str, J: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> float:
    """ln(V / V_post) (nats): the Occam factor of the Laplace evidence, the posterior
    volume capped at the prior's (module docstring); ln 2 less for misalignment's two
    symmetric modes."""
    k = J.shape[1]
    vol = float(np.prod(hi - lo))
    sign, logdet = np.linalg.slogdet(J.T @ J + 1e-12 * np.eye(k))
    ln_post = (min(0.5 * k * math.log(2 * math.pi) - 0.5 * logdet, math.log(vol))
               if sign > 0 else math.log(vol))
    return math.log(vol) - ln_post - (math.log(2.0) if name == "misalignment" else 0.0)


def is_identifiable(moved_d2: float, occam_nats: float) -> bool:
    """An effect that moves the curve by d^2 (Mahalanobis, under the spread) is
    identifiable when its noise-free evidence d^2 / 2 - Occam exceeds the diagnosis
    threshold: the diagnosis would name it from a measurement of the expected size."""
    return bool(0.5 * moved_d2 - occam_nats > EVIDENCE_THRESHOLD)


def planted_identifiable(name: str, params: dict, scene, data: ShearData, shift) -> bool:
    """Whether effect ``name`` at ``params`` (the spec's keys), shifting the noise-free
    curve by ``shift`` on the grid of ``data``, is identifiable against the nominal
    ``scene``: :func:`is_identifiable` of the shift under the nominal spread and of the
    Occam factor at ``params`` (the rule the candidates follow)."""
    fmax = float(np.max(np.abs(data.value[data.mask])))
    z = ({"force_limit_rel": math.log(params["force_limit"] / fmax)}
         if name == "clamp_slip" else dict(params))
    Lw = _whitener(covariance(data, ensemble(scene, data)))
    keys, sc, lo, hi, args, _ = _setup(name, scene, data, Lw)
    zv = np.array([z[k] for k in keys]) / sc
    J = np.asarray(_whitened_jac(jnp.asarray(zv), *args))
    dm = np.linalg.solve(Lw, np.where(data.mask, np.asarray(shift), 0.0))
    return is_identifiable(float(dm @ dm), occam(name, J, lo, hi))


def fit_effect(name: str, scene: ShearFrameScene, data: ShearData, Lw: np.ndarray,
               y_nom: np.ndarray, chi2_nom: float) -> Fit:
    """Fit effect ``name`` to ``data`` (whitened by the Cholesky factor ``Lw`` of C)."""
    keys, sc, lo, hi, args, fmax = _setup(name, scene, data, Lw)
    m = np.asarray(data.mask)

    best = None
    for start in STARTS[name]:
        s = dict(start)
        if name == "clamp_slip":
            s = {"force_limit_rel": math.log(start["force_limit_rel"])}
        z0 = np.array([s[k] for k in keys]) / sc
        z, r, cost, J = _lm(args, z0, lo, hi)
        if best is None or cost < best[2]:
            best = (z, r, cost, J)
    z, r, chi2, J = best
    zd = {k: float(z[i] * sc[i]) for i, k in enumerate(keys)}
    fit_scene = apply_fit(scene, name, zd, fmax)
    curve = np.asarray(predict(fit_scene, data))
    k = len(keys)
    occ = occam(name, J, lo, hi)
    evidence = 0.5 * (chi2_nom - chi2) - occ
    n = int(m.sum())
    # the uncertainty: the specimens' imperfection acts around the fitted state, not the
    # nominal one (a yarn-angle error moves a misaligned frame's curve to first order), so
    # the covariance and the Jacobian are re-evaluated with the ensemble of the fit
    Lf = _whitener(covariance(data, ensemble(fit_scene, data)))
    args_f = args[:4] + (jnp.asarray(np.linalg.inv(Lf)),) + args[5:]
    rf = np.asarray(_whitened(jnp.asarray(z), *args_f))
    Jf = np.asarray(_whitened_jac(jnp.asarray(z), *args_f))
    dm = np.linalg.solve(Lw, np.where(m, curve - y_nom, 0.0))
    moved = float(dm @ dm)
    infl = max(1.0, float(rf @ rf) / max(1, n - k))
    try:
        cov = np.linalg.inv(Jf.T @ Jf) * infl
        sd = np.sqrt(np.maximum(np.diag(cov), 0.0)) * sc
    except np.linalg.LinAlgError:
        sd = np.full(k, np.inf)
    unc = {kk: float(sd[i]) for i, kk in enumerate(keys)}
    if name == "clamp_slip":
        unc = {"force_limit": float(unc["force_limit_rel"] * math.exp(zd["force_limit_rel"])
                                    * fmax)}
    g_nom = rms_gap(data, y_nom)
    g_fit = rms_gap(data, curve)
    return Fit(name, zd, effect_params(name, zd, fmax), curve, float(chi2), g_fit,
               (g_nom - g_fit) / g_nom if g_nom > 0 else 0.0, float(evidence),
               is_identifiable(moved, occ), unc, moved)


def rms_gap(data: ShearData, curve) -> float:
    """The gap measure: rms of measured minus ``curve`` over the measured bins."""
    m = np.asarray(data.mask)
    r = (data.value - np.asarray(curve))[m]
    return float(np.sqrt(np.mean(r * r)))


def band_shares(data: ShearData, curve) -> list[dict]:
    """Shares of the squared gap by band, largest first (sum 1)."""
    m = np.asarray(data.mask)
    r2 = np.where(m, (data.value - np.asarray(curve)) ** 2, 0.0)
    g = data.gamma_deg
    tot = float(r2.sum())
    out = [{"band": b, "share": float(r2[(g >= lo) & (g < hi)].sum() / tot) if tot else 0.0}
           for b, lo, hi in BANDS]
    return sorted(out, key=lambda d: -d["share"])


# ----------------------------------------------------------------- diagnosis


@dataclasses.dataclass
class ShearDiagnosis:
    """Everything the report says, plus the curves (host arrays) to write and plot."""

    name: str
    data: ShearData
    nominal: np.ndarray
    spread_curves: np.ndarray
    gap_nominal: float
    spread: float
    where: list
    fits: list
    diagnosis: str
    tied_with: list
    separating_measurement: str | None

    def best(self) -> Fit | None:
        return next((f for f in self.fits if f.effect == self.diagnosis), None)

    def report(self) -> dict:
        """The report.json fields of spec/measurement-case.md (no files, no holdout)."""
        out = {"case": self.name, "test": "shear_frame",
               "metric": f"rms_force_{self.data.unit.replace('/', '_per_')}: rms difference "
                         "of the measured and simulated curve over the measured 1-deg bins "
                         f"of shear angle ({self.data.unit})",
               "gap_nominal": self.gap_nominal, "spread": self.spread, "where": self.where,
               "candidates": [{"effect": f.effect, "params": f.params, "gap": f.gap,
                               "shrink": f.shrink, "evidence": f.evidence,
                               "identifiable": bool(f.identifiable),
                               "uncertainty": f.uncertainty} for f in self.fits],
               "diagnosis": self.diagnosis}
        if self.tied_with:
            out["tied_with"] = self.tied_with
            out["separating_measurement"] = self.separating_measurement
        return out


def diagnose_shear(scene: ShearFrameScene, data: ShearData, *, effects=None,
                   seed: int = 0) -> ShearDiagnosis:
    """Diagnose the gap between ``data`` and the nominal ``scene`` (module docstring).

    ``effects``: names of the shear-frame effects to try (default all). Host-side driver
    of pure-JAX model evaluations; seconds per case.
    """
    names = sorted(SHEAR_FRAME_EFFECTS) if effects is None else list(effects)
    m = np.asarray(data.mask)
    y_nom = np.asarray(predict(scene, data))
    members = ensemble(scene, data, seed=seed)
    C = covariance(data, members)
    Lw = _whitener(C)
    r0 = np.linalg.solve(Lw, np.where(m, data.value - y_nom, 0.0))
    chi2_nom = float(r0 @ r0)
    fits = [fit_effect(nm, scene, data, Lw, y_nom, chi2_nom) for nm in names]
    fits.sort(key=lambda f: -f.evidence)
    n = int(m.sum())
    beyond = chi2_nom > n + 2.33 * math.sqrt(2.0 * n)  # chi-square's 99 % point, approx.
    ok = [f for f in fits if beyond and f.identifiable and f.evidence > EVIDENCE_THRESHOLD
          and f.shrink > 0.0]
    diagnosis = ok[0].effect if ok else "none"
    tied, sep = [], None
    if ok:
        tied = [f.effect for f in ok[1:] if ok[0].evidence - f.evidence < TIE_NATS]
        if tied:
            sep = separating_band(data, C, ok[0], next(f for f in ok if f.effect == tied[0]))
    spread = float(np.sqrt(np.mean(np.diag(C)[m])))
    return ShearDiagnosis(data.name, data, y_nom, members, rms_gap(data, y_nom), spread,
                          band_shares(data, y_nom), fits, diagnosis, tied, sep)


def separating_band(data, C, a: Fit, b: Fit) -> str:
    """In words: the band where the fitted curves of ``a`` and ``b`` differ most, in
    units of the per-bin spread, or a test beyond the measured range."""
    m = np.asarray(data.mask)
    s = np.sqrt(np.diag(C))
    d = np.abs(a.curve - b.curve) / s
    g = data.gamma_deg
    best, val = None, 0.0
    for band, lo, hi in BANDS:
        sel = m & (g >= lo) & (g < hi)
        if sel.any() and float(d[sel].max()) > val:
            best, val = band, float(d[sel].max())
    # beyond the measured range (the model is defined to 70 deg)
    beyond = ~m & (g > g[m].max())
    if beyond.any() and float(d[beyond].max()) > 2.0 * max(val, 1.0):
        return (f"a test to higher shear: beyond {g[m].max():.0f} deg the fitted {a.effect} "
                f"and {b.effect} curves differ by up to {float(d[beyond].max()):.1f} spreads")
    return (f"the {best} band: there the fitted {a.effect} and {b.effect} curves differ by "
            f"up to {val:.1f} spreads; a denser or less noisy measurement there (or a "
            "repeat test) tells them apart")
