r"""Sim-to-real gap diagnosis of a drape scan.

Given the nominal model of a drape test (:class:`DrapeModel`) and a scan, say how far
simulation and measurement differ, in which region, which effect of
:mod:`jaxtex.effects.drape` explains it with which parameters, and how sure that is.
Everything is judged on the fold-phase-robust features of :mod:`jaxtex.gap.drape_features`
(draw-in by azimuth, ring heights, fold amplitude / number / low-order spectrum by ring).

**Nominal model** (:class:`DrapeModel`): the case's fabric entries, mould, specimen and
``[process]`` (gravity, tool friction; absent = 0) on the "experiment" physics preset for
everything the case leaves open (self-contact with the fabric's thickness, the contact
offset, the settling stage, the final relaxation, force tolerances scaled to a node's
weight where there is gravity; the shear law of the fabric: the unit-cell law of the
named ``preset`` at the case's a1212, else the linear a1212) at :data:`ELEMENT_M`
(10 mm). Imperfection :data:`IMPERFECTION_M` (0.2 mm), 5 load steps.

**Spread** (robust, with branches): :data:`ENSEMBLE_SIZE` nominal drapes that differ only
in the imperfection seed. Per feature the centre is the members' median and the scale
1.4826 MAD (a single odd fold branch does not widen it), floored by the model's
resolution :data:`FLOOR` (0.5 mm for lengths, 0.5 folds per turn: what a 10 mm mesh
resolves; an assumption, stated), plus the scan's own feature noise
(:func:`jaxtex.gap.scan.feature_noise`) and the rotations that the registration does not
correct (a translation only, :mod:`jaxtex.gap.scan`): up to 0.5 deg about each mould
axis, uniform, sd 0.29 deg, and, when the registration was not anchored, the
translation up to 1 mm along each axis, sd 0.58 mm), as rank-one terms from turning and
moving the nominal cloud; and the model's own discretisation error, a rank-one term
from the first :data:`DISC_SEEDS` (3) nominal drapes solved again at 0.75 times the
element size (:func:`discretisation_term`: the Richardson estimate for an error ~ h^2;
measured on a generated control of the ``experiment`` self-test setup, gravity and
friction stated: its 8.33 mm specimen read chi2 176 on 73 features against the 10 mm
ensemble, the 7.5 mm drapes pointed the same way in every feature block that carried
the gap, and with the term chi2 fell to 136).
Correlations: the members' correlation of their Huber-clipped (3 scales) standardised
deviations, shrunk half-way to the identity (8 members cannot estimate more). The
covariance is calibrated on the ensemble: scaled by max(1, median member chi2 / n)
so that a nominal member reads as nominal. ``spread`` is sqrt(mean diag C) over the
length features (m).

**Branches**: members are labelled by their flange fold number (the median over the
flange rings, rounded; the wall's where the flange has no ring); the nominal model is
the mixture of the branches, each centred on its members' median:
chi2_nom = min_b [chi2(y - c_b) + 2 ln(K / n_b)] (a branch that one seed in K reaches
costs 2 ln K). The measurement sits on the branch of the
minimum (reported as ``branch``), and every effect is fitted around that branch's centre,
with its shift from that branch's members (below). So a minority branch neither widens
the spread for every effect nor passes for an effect.

**Effect shifts**: an effect's shift of the features is the median, over the
:data:`SHIFT_MEMBERS` (3) members nearest to the scan (its branch's first), of each
member's features with minus without the effect (common random numbers: the same
imperfection). One member's shift carries its own fold-branch change -- measured on a
generated case with friction 0.37 planted: the shift at one member took the chi2 from 204
to 144, at another member on another branch it worsened it to 514 -- and a median of
three outvotes one such member. ``cut_rotation`` needs no solve: the tools, gravity and
holder are axisymmetric and the yarns and the imperfection turn with the mesh, so a
turned specimen drapes as the turned nominal drape (:func:`rotated_state`; tested to 1e-6
m on a drape with gravity and friction; a frictionless weightless drape drifts freely, so
there it holds for the ensemble, not node by node); it is searched over every whole
degree of its range and refined to 0.25 deg.

**Screening and fits** (finite differences across solves, not the adjoint): each solved
effect is evaluated once per parameter at one or two trial values (:data:`TRIAL`:
friction 0.15 and 0.35 (where the case states a friction: half of it and 0.15 above
it), anisotropy ratio 1.25 and 0.8, because they act nonlinearly: on
a generated case with mu = 0.37 planted a 0.2 trial gained nothing and 0.37 gained 30
nats; gravity 9.81 (or without, where the case states it; :func:`trial_deviations`);
``placement_offset`` 3 mm, which also screens effects whose first derivative of a ring
average vanishes by symmetry), giving the secant sensitivity; then Gauss-Newton in the effect's
dimensionless scale z = (p - p_nominal) / scale (box-clipped to :data:`PRIOR`) with
Broyden updates of the sensitivity after each new evaluation, ``iterations`` per effect
(default 2). An effect whose trial and predicted Gauss-Newton step both gain less than
1 nat is screened out (no further solves). The fitted point is the evaluated point of
least chi2 (its gap is a real simulation, not an extrapolation), each point's chi2 taken
with its median shift's own variance (:func:`shift_noise`) added to the spread plus the
Gaussian log-determinant that this costs, so a shift that is mostly the members'
fold-branch noise cannot fit noise for free, and never less than the plain chi2 of its
residual under the spread (the noise costs, it never explains: a variance inflated on the
features the measurement misses would "fit" them); an effect's "moved" d^2 is net of
that noise's trace, and every fit carries its branch's prior cost 2 ln(K / n_b).

**Evidence, identifiable, diagnosis, uncertainty**: the rules of the shear half
(:mod:`jaxtex.gap.shear`): Laplace evidence (chi2_nom - chi2_fit) / 2 - ln(V / V_post)
with the last secant Jacobian, identifiable when the fitted shift's noise-free evidence
exceeds 3 nats, diagnosis the best identifiable candidate above 3 nats that shrinks the
gap, ``"none"`` when there is none (no omnibus chi2 gate: see diagnose_drape); ties
within 2 nats with a
separating measurement (the feature block and region where the two fitted shifts differ
most, in spreads); one-sigma uncertainty from (J^T J)^-1 inflated by chi2_fit / (n - k).
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import warnings
from pathlib import Path

import numpy as np

from jaxtex.effects.drape import DRAPE_EFFECTS
from jaxtex.errors import JaxtexError
from jaxtex.gap.drape_features import (
    BLOCKS,
    Cloud,
    FeatureGrid,
    FeatureLayout,
    drape_features,
    feature_grid,
    feature_layout,
    feature_vector,
    mesh_cloud,
)
from jaxtex.gap.shear import EVIDENCE_THRESHOLD, TIE_NATS, is_identifiable, occam
from jaxtex.metrics.outline import outline_by_azimuth, plan_rotation_deg

ELEMENT_M = 0.01
ENSEMBLE_SIZE = 8
IMPERFECTION_M = 2e-4
PHYSICS = "experiment"
FLOOR = {"m": 5e-4, "folds per turn": 0.5}
SHRINK = 0.5
ROTATION_SD_DEG = 0.5 / math.sqrt(3.0)
TRANSLATION_SD_M = 1e-3 / math.sqrt(3.0)
EFFECTS = ("tool_friction", "gravity", "cut_rotation", "placement_offset", "anisotropy")
# uniform prior ranges (parameter units) and trial deviations from the nominal
PRIOR = {"tool_friction": {"mu": (0.0, 0.6)}, "gravity": {"g": (0.0, 12.0)},
         "cut_rotation": {"angle_deg": (-10.0, 10.0)},
         "placement_offset": {"dx": (-0.01, 0.01), "dy": (-0.01, 0.01)},
         "anisotropy": {"ratio": (0.5, 2.0)}}
TRIAL = {"tool_friction": {"mu": (0.15, 0.35)}, "gravity": {"g": (9.81,)},
         "cut_rotation": {"angle_deg": tuple(float(a) for a in range(-10, 11) if a)},
         "placement_offset": {"dx": (3e-3,), "dy": (3e-3,)},
         "anisotropy": {"ratio": (0.25, -0.2)}}
# effects whose drape is a turned nominal drape (no solve: :func:`rotated_state`)
SYMMETRIC = ("cut_rotation",)
# members whose median shift is an effect's shift: the nearest to the scan on its branch
SHIFT_MEMBERS = 3
# the model's own discretisation error (:func:`discretisation_term`): nominal drapes of the
# first DISC_SEEDS members again at DISC_RATIO times the element size, Richardson order
DISC_RATIO, DISC_ORDER, DISC_SEEDS = 0.75, 2, 3


# ----------------------------------------------------------------- the nominal model


@dataclasses.dataclass
class DrapeModel:
    """The nominal drape of a case (module docstring); solves are memoised in memory and,
    with ``cache_dir``, on disk (keyed by every input of the solve)."""

    fabric: dict
    mold_dims: tuple  # punch_radius, die_radius, die_fillet, stroke, blank_holder_pressure
    side_m: float
    cut_angle_deg: float = 0.0
    gravity: float = 0.0
    tool_friction: float = 0.0
    element_m: float = ELEMENT_M
    physics: str = PHYSICS
    imperfection_m: float = IMPERFECTION_M
    n_steps: int = 5
    mesh_pattern: str = "diagonal"
    shear_law_preset: str | None = None  # [fabric] preset: that sample's unit-cell law
    cache_dir: str | None = None
    workers: int = 1  # processes for independent solves (:meth:`prefetch`)
    solves: int = 0
    solve_seconds: float = 0.0

    def __post_init__(self):
        self._memo = {}

    @property
    def mold(self):
        from jaxtex.mold import punch_die

        return punch_die(*self.mold_dims)

    def nominal_params(self, effect: str) -> dict:
        if effect == "tool_friction":
            return {"mu": self.tool_friction}
        if effect == "gravity":
            return {"g": self.gravity}
        if effect == "anisotropy":
            return {"ratio": 1.0}
        return {k: 0.0 for k in PRIOR[effect]}

    def scene(self, seed: int, effect: str | None = None, params: dict | None = None):
        """The drape scene of imperfection ``seed`` with ``effect`` at ``params``."""
        from jaxtex.scenes import Process
        from jaxtex.scenes.drape import drape_scene

        mold = self.mold
        proc = Process(cut_angle_deg=self.cut_angle_deg, gravity_m_per_s2=self.gravity,
                       tool_friction=self.tool_friction, stroke_m=mold.stroke,
                       blank_holder_pressure_Pa=float(self.mold_dims[4]))
        sc = drape_scene(self.fabric, proc, mold, side_m=self.side_m,
                         element_m=self.element_m, imperfection_m=self.imperfection_m,
                         seed=int(seed), n_steps=self.n_steps, physics=self.physics,
                         mesh_pattern=self.mesh_pattern, shear_law=self.shear_law())
        if effect is not None:
            sc = DRAPE_EFFECTS[effect]().with_params(**params).apply(sc)
        return sc

    def shear_law(self):
        """The in-plane shear law: the unit-cell law (crossover friction, locking) of
        :attr:`shear_law_preset` at the case's a1212 when the case names a preset, else
        None (the membrane's linear a1212)."""
        if self.shear_law_preset is None:
            return None
        from jaxtex.fabric import preset
        from jaxtex.scenes.physics import JAM_MODULUS_CAO2008_PA
        from jaxtex.unitcell.shear import shear_law

        return shear_law(preset(self.shear_law_preset), a1212=float(self.fabric["a1212"]),
                         jam_modulus=JAM_MODULUS_CAO2008_PA)

    def key(self, seed, effect, params) -> str:
        d = dataclasses.asdict(self)
        for k in ("cache_dir", "workers", "solves", "solve_seconds"):
            d.pop(k)
        d.update(seed=int(seed), effect=effect,
                 params={k: round(float(v), 12) for k, v in (params or {}).items()})
        return hashlib.sha1(json.dumps(d, sort_keys=True, default=float).encode()
                            ).hexdigest()[:20]

    def _job(self, seed, effect, params):
        """(key, seed, effect, params) with an effect at its nominal value dropped."""
        if effect is not None and all(abs(float(params[k]) - v) < 1e-15 for k, v in
                                      self.nominal_params(effect).items()):
            effect, params = None, None
        return self.key(seed, effect, params), int(seed), effect, params

    def _cached(self, k):
        """(True, result) of a memoised or disk-cached solve, else (False, None)."""
        if k in self._memo:
            return True, self._memo[k]
        path = Path(self.cache_dir) / f"{k}.npz" if self.cache_dir else None
        if path is not None and path.is_file():
            z = np.load(path)
            self._memo[k] = None if z["x"].size == 0 else (z["x"], z["tris"])
            return True, self._memo[k]
        return False, None

    def _store(self, k, out, seconds: float):
        self.solves += 1
        self.solve_seconds += seconds
        self._memo[k] = out
        if self.cache_dir:
            path = Path(self.cache_dir) / f"{k}.npz"
            path.parent.mkdir(parents=True, exist_ok=True)
            tmp = path.with_suffix(".tmp.npz")
            np.savez(tmp, x=np.zeros(0) if out is None else out[0],
                     tris=np.zeros(0, int) if out is None else out[1])
            tmp.replace(path)

    def compute(self, seed: int, effect: str | None, params: dict | None):
        """(final state, triangles) or None, and the seconds it took: one drape solve,
        not memoised (what a worker process runs)."""
        import time

        from jaxtex.scenes.drape import DrapeOptions, solve_drape

        t0 = time.perf_counter()
        sc = self.scene(seed, effect, params)
        try:
            res = solve_drape(sc, DrapeOptions(progress=False, keep_lagged=False))
            out = (np.asarray(res.final), np.asarray(sc.mesh.tris)) if res.completed else None
        except JaxtexError:
            out = None
        return out, time.perf_counter() - t0

    def solve(self, seed: int, effect: str | None = None, params: dict | None = None):
        """(final state (n, 3) m, triangles (t, 3)) or None if the solve failed."""
        k, seed, effect, params = self._job(seed, effect, params)
        hit, out = self._cached(k)
        if not hit:
            out, sec = self.compute(seed, effect, params)
            self._store(k, out, sec)
        return out

    def prefetch(self, jobs) -> None:
        """Solve the (seed, effect, params) ``jobs`` that are not memoised or cached yet
        on :attr:`workers` single-threaded processes (:mod:`jaxtex.parallel`), so that the
        :meth:`solve` calls that follow find them; nothing with one worker. The solves
        are those of :meth:`solve`, on one thread each."""
        if self.workers <= 1:
            return
        todo = {}
        for job in jobs:
            k, seed, effect, params = self._job(*job)
            if k not in todo and not self._cached(k)[0]:
                todo[k] = (seed, effect, params)
        if len(todo) < 2:
            return
        from jaxtex.parallel import process_map

        worker = dataclasses.replace(self, cache_dir=None, workers=1)
        tasks = [(worker, *job) for job in todo.values()]
        try:
            for k, (out, sec) in zip(todo, process_map(DrapeModel.compute, tasks,
                                                        self.workers), strict=False):
                self._store(k, out, sec)
        except Exception:
            # a worker that raised or died: what it did not return is solved on demand by
            # solve() in this process, where an error is reported as it would be serially
            pass


def model_of_case(case, *, element_m: float = ELEMENT_M, cache_dir=None,
                  workers: int = 1) -> DrapeModel:
    """The nominal :class:`DrapeModel` of a drape case (:class:`~jaxtex.io.case.
    MeasurementCase`); the element is capped at punch_radius / 10; ``workers`` processes
    for its independent solves."""
    m = case.mold
    return DrapeModel(fabric=case.fabric.as_dict(),
                      mold_dims=(m.punch_radius, m.die_radius, m.die_fillet, m.stroke,
                                 m.blank_holder_pressure),
                      side_m=case.side, cut_angle_deg=case.cut_angle_deg,
                      gravity=case.process.gravity, tool_friction=case.process.tool_friction,
                      shear_law_preset=case.fabric.preset,
                      element_m=min(element_m, m.punch_radius / 10.0), cache_dir=cache_dir,
                      workers=int(workers))


# ----------------------------------------------------------------- spread


@dataclasses.dataclass
class Spread:
    """The nominal ensemble and its robust covariance on the valid features."""

    seeds: list
    members: np.ndarray       # (K, n) features
    valid: np.ndarray         # (n,) bool
    C: np.ndarray             # (v, v) on the valid features
    L: np.ndarray             # Cholesky factor of C
    labels: list              # branch label per member
    calibration: float


def _rotated(points, axis: int, deg: float):
    """``points`` (m, 3) turned by ``deg`` about mould axis ``axis`` (0 x, 1 y, 2 z)."""
    from jaxtex.gap.register import rotation_matrix

    w = np.zeros(3)
    w[axis] = math.radians(deg)
    return np.asarray(points, float) @ rotation_matrix(w).T


def discretisation_term(coarse: np.ndarray, fine: np.ndarray, ratio: float = DISC_RATIO,
                        order: int = DISC_ORDER) -> np.ndarray:
    """The discretisation error (n,) of the model's features, as a one-sd rank-one term of
    the spread: ``coarse`` (m, n) and ``fine`` (m, n) features of the same nominal drapes
    at element sizes h and ``ratio`` h; the Richardson estimate of f_h - f_0 for an error
    ~ h^order, sign-flipped (f_0 - f_h = (f_fine - f_coarse) / (1 - ratio^order)), from
    the members' medians (a fold branch of one member does not make it); 0 where either
    has no value."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        d = np.nanmedian(np.asarray(fine, float), axis=0) - np.nanmedian(
            np.asarray(coarse, float), axis=0)
    return np.nan_to_num(d / (1.0 - ratio**order))


def branch_label(f: np.ndarray, layout: FeatureLayout) -> int | None:
    """The flange fold number (median over the flange rings, rounded; the wall's where
    no flange ring has data) of features ``f``."""
    blk, reg = np.array(layout.block), np.array(layout.region)
    v = f[(blk == "fold_number") & (reg == "flange")]
    if not np.isfinite(v).any():
        v = f[(blk == "fold_number") & (reg == "wall")]
    v = v[np.isfinite(v)]
    return int(round(float(np.median(v)))) if v.size else None


def build_spread(members: np.ndarray, y: np.ndarray, layout: FeatureLayout,
                 noise_var: dict, systematic: list, seeds) -> Spread:
    """Robust covariance (module docstring) on the features finite in ``y``, in the
    first member and in more than half the members; ``systematic``: (n,) one-sd
    feature shifts of what the registration leaves (rank-one terms)."""
    K = members.shape[0]
    fin = np.isfinite(members)
    valid = np.isfinite(y) & fin[0] & (fin.sum(axis=0) > K // 2)
    for g in systematic:
        valid &= np.isfinite(g)
    F = members[:, valid]
    med = np.nanmedian(F, axis=0)
    s_ens = 1.4826 * np.nanmedian(np.abs(F - med), axis=0)
    unit = np.array(layout.unit)[valid]
    floor = np.array([FLOOR[u] for u in unit])
    S = np.sqrt(s_ens**2 + floor**2)
    U = np.clip(np.nan_to_num((F - med) / S), -3.0, 3.0)
    R = U.T @ U / max(1, K - 1)
    d = np.sqrt(np.maximum(np.diag(R), 1e-12))
    R = R / np.outer(d, d)
    R = (1.0 - SHRINK) * R + SHRINK * np.eye(len(S))
    nv = np.array([noise_var[b] for b in np.array(layout.block)[valid]])
    C = S[:, None] * R * S[None, :] + np.diag(nv)
    for g in systematic:
        C = C + np.outer(g[valid], g[valid])
    L = np.linalg.cholesky(C)
    chi = []
    for i in range(K):
        r = np.nan_to_num(F[i] - med)
        w = np.linalg.solve(L, r)
        chi.append(float(w @ w))
    kappa = max(1.0, float(np.median(chi)) / max(1, valid.sum()))
    C = C * kappa
    labels = [branch_label(members[i], layout) for i in range(K)]
    return Spread(list(seeds), members, valid, C, np.linalg.cholesky(C), labels, kappa)


# ----------------------------------------------------------------- fits


@dataclasses.dataclass
class DrapeFit:
    """One fitted candidate (parameter units) and the solve at its parameters."""

    effect: str
    params: dict
    z: np.ndarray
    shift: np.ndarray        # feature shift on the valid features
    chi2: float
    gap: float
    shrink: float
    evidence: float
    identifiable: bool
    uncertainty: dict
    moved: float
    solves: int
    screened_out: bool
    state: tuple | None
    trial_moved: float
    occam: float


@dataclasses.dataclass
class DrapeDiagnosis:
    """Everything the drape report says, plus what the files and the figure need."""

    name: str
    layout: FeatureLayout
    grid: FeatureGrid
    spread: Spread
    y: np.ndarray
    centre: np.ndarray
    gap_nominal: float
    spread_m: float
    where: list
    fits: list
    diagnosis: str
    tied_with: list
    separating_measurement: str | None
    branch: dict
    nominal_state: tuple
    chi2_nominal: float
    n_features: int
    screen: dict | None = None  # the adjoint screen (jaxtex.gap.drape_screen)

    def best(self) -> DrapeFit | None:
        return next((f for f in self.fits if f.effect == self.diagnosis), None)

    def report(self) -> dict:
        out = {"case": self.name, "test": "drape",
               "metric": "whitened_feature_gap_m: the rms, over the fold-phase-robust "
                         "features (draw-in of the cut edge: mean, drift and azimuthal "
                         "orders 2, 4, 8; ring-averaged height; fold amplitude, fold "
                         "number and low-order azimuthal spectrum by ring), of the "
                         "measured minus simulated features whitened by the spread's "
                         "covariance, times the spread (m): a nominal specimen's gap is "
                         "about the spread",
               "gap_nominal": self.gap_nominal, "spread": self.spread_m, "where": self.where,
               "candidates": [{"effect": f.effect, "params": f.params, "gap": f.gap,
                               "shrink": f.shrink, "evidence": f.evidence,
                               "identifiable": bool(f.identifiable),
                               "uncertainty": f.uncertainty, "solves": f.solves,
                               "screened_out": bool(f.screened_out)} for f in self.fits],
               "diagnosis": self.diagnosis, "branch": self.branch}
        if self.tied_with:
            out["tied_with"] = self.tied_with
            out["separating_measurement"] = self.separating_measurement
        if self.screen is not None:
            out["screen"] = self.screen
        return out


def spread_length_m(L: np.ndarray, length: np.ndarray) -> float:
    """The spread (m): sqrt of the mean variance of the length features (C = L L^T)."""
    return float(np.sqrt(np.mean(np.sum(L * L, axis=1)[length])))


def whitened_gap(resid: np.ndarray, L: np.ndarray, length: np.ndarray) -> float:
    """The gap (m): the rms of the whitened residual L^-1 ``resid`` over every valid
    feature, times the spread (:func:`spread_length_m`). So a nominal specimen's gap is
    about the spread, and every feature counts by how far it lies beyond its own spread
    and correlations (the raw rms of the length features would be ruled by the noisiest
    ones, the flange's fold amplitudes, and blind to a turn or a fold number)."""
    w = np.linalg.solve(L, np.nan_to_num(resid))
    return spread_length_m(L, length) * float(np.sqrt(np.mean(w * w)))


def region_shares(resid: np.ndarray, layout: FeatureLayout, valid: np.ndarray) -> list:
    """Shares of the squared length-feature residual by region, largest first."""
    reg = np.array(layout.region)[valid]
    lm = layout.length_mask[valid]
    r2 = np.where(lm, resid**2, 0.0)
    tot = float(r2.sum())
    out = [{"region": g, "share": float(r2[reg == g].sum() / tot) if tot else 0.0}
           for g in ("pole", "wall", "flange")]
    return sorted(out, key=lambda d: -d["share"])


def _gn(Jw, rw, lo, hi):
    z = np.linalg.lstsq(Jw, rw, rcond=None)[0]
    return np.clip(z, lo, hi)


def nearest_members(L: np.ndarray, y: np.ndarray, F: np.ndarray, first, k: int) -> list:
    """Indices of the ``k`` members (rows of ``F``, valid features) nearest to ``y`` in
    the spread's metric (Cholesky factor ``L``), those of ``first`` before the others."""
    def d2(i):
        return float(np.sum(np.linalg.solve(L, np.nan_to_num(y - F[i])) ** 2))

    first = list(first)
    others = [i for i in range(len(F)) if i not in first]
    return (sorted(first, key=d2) + sorted(others, key=d2))[:k]


def member_shift(per_member: list) -> np.ndarray | None:
    """The median over members of their feature shifts (a list of (v,) arrays, NaN where
    a member lacks a feature); None when no member solved."""
    rows = [r for r in per_member if r is not None]
    if not rows:
        return None
    with warnings.catch_warnings():  # a feature no member has: 0 shift, not a warning
        warnings.simplefilter("ignore", RuntimeWarning)
        med = np.nanmedian(np.array(rows), axis=0)
    return np.nan_to_num(med)


def shift_noise(per_member: list) -> np.ndarray:
    """The variance (v,) of :func:`member_shift`'s median as an estimate of the effect's
    shift: the members' sample variance times pi / (2 m) (a median of m normal draws),
    0 where fewer than two members have the feature."""
    rows = [r for r in per_member if r is not None]
    if len(rows) < 2:
        return np.zeros(len(rows[0])) if rows else np.zeros(0)
    F = np.array(rows)
    m = np.isfinite(F).sum(axis=0)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        var = np.nanvar(F, axis=0, ddof=1)
    return np.where(m >= 2, np.nan_to_num(var) * math.pi / (2.0 * np.maximum(m, 1)), 0.0)


def rotated_state(state, angle_deg: float):
    """``state`` = (x, tris) turned by ``angle_deg`` about the mould axis: the drape of the
    specimen placed turned by that angle (the tools, gravity and holder are axisymmetric,
    and the imperfection and the yarns turn with the mesh, so the physics is equivariant)."""
    return _rotated(state[0], 2, angle_deg), state[1]


def trial_deviations(name: str, key: str, nominal: float) -> tuple:
    """The trial deviations (parameter units) of ``name``'s parameter ``key`` from its
    ``nominal`` value (:data:`TRIAL`): a case that states gravity is tried without it,
    and one that states a tool friction at half of it and 0.15 above it (a stated
    friction can be too high as well as too low)."""
    if name == "gravity" and nominal > 5.0:
        return (-nominal,)
    if name == "tool_friction" and nominal > 0.0:
        return (-0.5 * nominal, TRIAL[name][key][0])
    return TRIAL[name][key]


def point_criterion(L: np.ndarray, resid: np.ndarray, shift_var: np.ndarray):
    """(chi2, criterion) of an evaluated point whose residual is ``resid`` (v,) under the
    spread C = L L^T plus its median shift's variance ``shift_var`` (v,): chi2 under
    S = C + diag(shift_var), and the criterion max(chi2 under C, chi2 under S + ln det S
    - ln det C): the shift's noise costs (the Gaussian log-determinant), it never
    explains (a variance inflated where the measurement is off would "fit" it)."""
    w = np.linalg.solve(L, resid)
    plain = float(w @ w)
    if not np.any(shift_var > 0):
        return plain, plain
    S = L @ L.T + np.diag(shift_var)
    c2 = float(resid @ np.linalg.solve(S, resid))
    dlog = float(np.linalg.slogdet(S)[1] - 2.0 * np.sum(np.log(np.abs(np.diag(L)))))
    return c2, max(plain, c2 + dlog)


def fit_effect(name: str, model: DrapeModel, seeds: list, features_of, bases: np.ndarray,
               rw: np.ndarray, L: np.ndarray, valid: np.ndarray, length: np.ndarray,
               y: np.ndarray, centre: np.ndarray, chi2_nom: float, *,
               iterations: int = 2) -> DrapeFit:
    """Fit effect ``name`` (module docstring): trial values, then Gauss-Newton with
    Broyden updates, on the median shift over the members of imperfection ``seeds``
    (nearest to the scan first) whose nominal features are ``bases`` (M, v).
    ``cut_rotation`` turns the members' nominal states (:func:`rotated_state`) instead
    of solving, so it is cheap and exact, and is searched on a finer set of trials."""
    keys = list(PRIOR[name])
    nom = model.nominal_params(name)
    sc = np.array([float(DRAPE_EFFECTS[name]().scale()[k]) for k in keys])
    lo = np.array([PRIOR[name][k][0] - nom[k] for k in keys]) / sc
    hi = np.array([PRIOR[name][k][1] - nom[k] for k in keys]) / sc
    p_nom = np.array([nom[k] for k in keys])
    solved = [(np.zeros(len(keys)), np.zeros_like(rw), None)]
    noise = [np.zeros(len(rw))]  # the variance of each evaluation's median shift
    nsolve = 0
    # chi2_nom carries the branch's prior cost 2 ln(K / n_b); the effect is fitted on that
    # branch, so every fitted chi2 carries it too (else every effect gains ln(K / n_b))
    pen = float(chi2_nom) - float(rw @ rw)
    symmetric = name in SYMMETRIC
    nominal_states = [model.solve(s) for s in seeds] if symmetric else None

    def params_of(z):
        return {k: float(p_nom[i] + z[i] * sc[i]) for i, k in enumerate(keys)}

    def evaluate(z):
        nonlocal nsolve
        p = params_of(z)
        if not symmetric:
            model.prefetch([(s, name, p) for s in seeds])
        per, first = [], None
        for j, s in enumerate(seeds):
            if symmetric:
                st = (None if nominal_states[j] is None
                      else rotated_state(nominal_states[j], p["angle_deg"]))
            else:
                st = model.solve(s, name, p)
                nsolve += 1
            if st is None:
                per.append(None)
                continue
            first = first if first is not None else st
            per.append(features_of(st)[valid] - bases[j])
        shift = member_shift(per)
        if shift is None:
            return None
        w = np.linalg.solve(L, shift)
        solved.append((np.array(z, float), w, first))
        noise.append(shift_noise(per))
        return w

    J = np.zeros((len(rw), len(keys)))
    trial_moved = 0.0
    trials = []  # (parameter index, z) of every trial value
    for i, k in enumerate(keys):
        for tv in trial_deviations(name, k, nom[k]):
            zt = np.zeros(len(keys))
            zt[i] = np.clip(tv / sc[i], lo[i], hi[i])
            trials.append((i, zt))
    if not symmetric:  # all trial solves at once, on the model's worker processes
        model.prefetch([(s, name, params_of(zt)) for _, zt in trials for s in seeds])
    for i in range(len(keys)):
        best_t = None
        for _, zt in (t for t in trials if t[0] == i):
            w = evaluate(zt)
            if w is None:
                continue
            trial_moved = max(trial_moved, float(w @ w))
            c2 = float((rw - w) @ (rw - w))
            if best_t is None or c2 < best_t[0]:
                best_t = (c2, w / zt[i])
        if best_t is not None:  # the secant of the best trial (effects are nonlinear)
            J[:, i] = best_t[1]
    if symmetric:  # cheap evaluations: refine the best trial locally, central secant
        for h in (0.5, 0.25):
            zb = min(solved, key=lambda t: float((rw - t[1]) @ (rw - t[1])))[0]
            for d in (-h, h):
                evaluate(np.clip(zb + d / sc, lo, hi))
        zb = min(solved, key=lambda t: float((rw - t[1]) @ (rw - t[1])))[0]
        # the secant's points stay inside the prior (a turn fitted at -10.25 deg on a
        # +-10 deg range was one of them)
        zp, zm = np.clip(zb + 0.25 / sc, lo, hi), np.clip(zb - 0.25 / sc, lo, hi)
        wp, wm = evaluate(zp), evaluate(zm)
        if wp is not None and wm is not None and zp[0] > zm[0]:
            J[:, 0] = (wp - wm) / (zp[0] - zm[0])
    chi2s = [float((rw - w) @ (rw - w)) + pen for _, w, _ in solved]
    z1 = _gn(J, rw, lo, hi)
    pred = float((rw - J @ z1) @ (rw - J @ z1)) + pen
    screened = 0.5 * (chi2_nom - min(chi2s)) < 1.0 and 0.5 * (chi2_nom - pred) < 1.0
    if not screened and not symmetric:
        for _ in range(iterations):
            if min(np.max(np.abs(z1 - z)) for z, _, _ in solved) < 0.02 * max(
                    1.0, float(np.max(np.abs(z1)))):
                break
            w = evaluate(z1)
            if w is None:
                break
            dz = z1
            J = J + np.outer(w - J @ dz, dz) / float(dz @ dz)
            z1 = _gn(J, rw, lo, hi)
    # each evaluated point judged with its median shift's own variance added to the
    # spread, and the Gaussian likelihood's log-determinant for it: a shift that is
    # mostly the members' fold-branch noise fits noise, and pays for it here. The noise
    # may only cost, never explain: the criterion is at least the plain chi2 of the
    # residual under the spread (measured: on a generated control a 3 deg turn left the
    # plain chi2 at 123.6 of 123.8, but its three members' shift variance took the
    # inflated chi2 to 99.9 for a log-determinant of 5.2, and the turn was diagnosed at
    # 6.8 nats; the nominal centre's own estimation noise has no such term)
    crit, chi2s = [], []
    for (_, w, _), nv in zip(solved, noise, strict=True):
        c2, cr = point_criterion(L, (y - centre) - L @ w, nv)
        chi2s.append(c2 + pen)
        crit.append(cr + pen)
    ib = int(np.argmin(crit))
    zb, wb, st = solved[ib]
    shift = L @ wb
    occ = occam(name, J, lo, hi)
    chi2 = chi2s[ib]
    evidence = 0.5 * (chi2_nom - crit[ib]) - occ
    n, k = len(rw), len(keys)
    try:
        cov = np.linalg.inv(J.T @ J) * max(1.0, (chi2 - pen) / max(1, n - k))
        sd = np.sqrt(np.maximum(np.diag(cov), 0.0)) * sc
    except np.linalg.LinAlgError:
        sd = np.full(k, np.inf)
    g_nom = whitened_gap(y - centre, L, length)
    g_fit = whitened_gap(y - centre - shift, L, length)
    # the shift's own noise moves the features too (d^2 ~ its trace): not the effect
    Linv = np.linalg.solve(L, np.eye(len(rw)))
    moved = max(0.0, float(wb @ wb) - float(np.sum(Linv * Linv, axis=0) @ noise[ib]))
    return DrapeFit(name, params_of(zb), zb, shift, chi2, g_fit,
                    (g_nom - g_fit) / g_nom if g_nom > 0 else 0.0, float(evidence),
                    is_identifiable(moved, occ), {kk: float(sd[i]) for i, kk in
                                                  enumerate(keys)},
                    moved, nsolve, bool(screened), st, trial_moved, occ)


def separating(layout: FeatureLayout, valid, L, a: DrapeFit, b: DrapeFit) -> str:
    """In words: the feature block and region where the fitted shifts of ``a`` and
    ``b`` differ most, in units of the per-feature spread."""
    s = np.sqrt(np.sum(L * L, axis=1))
    d = np.abs(a.shift - b.shift) / s
    i = int(np.argmax(d))
    blk = np.array(layout.block)[valid][i]
    reg = np.array(layout.region)[valid][i]
    rad = layout.radius_m[valid][i]
    return (f"the {blk.replace('_', ' ')} in the {reg} (near r = {1e3 * rad:.0f} mm): "
            f"there the fitted {a.effect} and {b.effect} differ by {d[i]:.1f} spreads; a "
            "denser scan of that region, or a second specimen, tells them apart")


# ----------------------------------------------------------------- diagnosis


def features_with(grid: FeatureGrid, mold):
    """A function (state (x, tris)) -> flat feature vector on ``grid``."""
    def f(state):
        return feature_vector(drape_features(mesh_cloud(*state), grid, mold))
    return f


def nominal_grid(model: DrapeModel, seed: int = 0):
    """(grid, layout, the nominal state of ``seed``, its cloud): the case's feature
    grid from the nominal drape (outline radius per azimuth bin, rings out to its
    smallest outline radius)."""
    st = model.solve(seed)
    if st is None:
        raise JaxtexError(f"the nominal drape of seed {seed} did not converge")
    cloud = mesh_cloud(*st)
    _, r_out = outline_by_azimuth(cloud.points, 36)
    # rings out to the median outline radius: beyond, half the azimuths are empty
    grid = feature_grid(model.mold, model.side_m, float(np.nanmedian(r_out)))
    return grid, feature_layout(grid, r_out), st, cloud


@dataclasses.dataclass
class NominalComparison:
    """A scan on the nominal model's feature grid: the members' and the scan's features
    and the spread they are judged against."""

    grid: FeatureGrid
    layout: FeatureLayout
    members: np.ndarray  # (K, n) features of the nominal drapes
    measurement: object  # jaxtex.gap.scan.ScanMeasurement
    y: np.ndarray        # (n,) the scan's features
    spread: Spread


def compare_nominal(model: DrapeModel, scan_points, *, ensemble_size: int = ENSEMBLE_SIZE,
                    log=None) -> NominalComparison:
    """The scan (m, 3) m measured on the feature grid of ``model``'s nominal drape, and
    the robust spread of ``ensemble_size`` nominal drapes, the scan's own feature noise and
    what the registration leaves (module docstring)."""
    from jaxtex.gap.scan import feature_noise, measure_scan

    say = log or (lambda s: None)
    mold = model.mold
    grid, layout, st0, cloud0 = nominal_grid(model, 0)
    feats = features_with(grid, mold)
    seeds = list(range(ensemble_size))
    members, turns = [], []
    X = np.asarray(model.scene(0).mesh.X)
    model.prefetch([(s, None, None) for s in seeds])
    for s in seeds:
        st = model.solve(s)
        members.append(feats(st) if st is not None else np.full(len(layout.block), np.nan))
        if st is not None:
            turns.append(plan_rotation_deg(X, st[0]))
        say(f"gap: nominal member {s + 1}/{ensemble_size} ({model.solves} solves, "
            f"{model.solve_seconds:.0f} s)")
    members = np.array(members)
    # the drape's own turn about the mould axis: a near-zero-energy mode where friction
    # does not hold the sheet (nominal members turned by -1.8 to 1.1 deg on the
    # frictionless self-test setup, a generator specimen by 2.3 deg); its mean is 0 by the
    # mould's symmetry, so its sd is the members' rms turn, heavy tail included (a
    # robust scale would call a 2 deg free turn a 4 sd cut rotation)
    free_turn_sd = float(np.sqrt(np.mean(np.square(turns)))) if turns else 0.0
    say(f"gap: the nominal drapes turn freely by {free_turn_sd:.2f} deg rms about the axis")
    meas = measure_scan(scan_points, cloud0, mold)
    y = feature_vector(drape_features(meas.cloud, grid, mold))
    noise = feature_noise(meas.points, grid, mold)
    # the rotations the registration does not fix: central differences of the features
    # of the turned nominal cloud, times their sd
    syst = []
    for axis in range(3):
        fp, fm = (feature_vector(drape_features(Cloud(_rotated(cloud0.points, axis, s),
                                                      cloud0.weight), grid, mold))
                  for s in (1.0, -1.0))
        sd = math.hypot(ROTATION_SD_DEG, free_turn_sd) if axis == 2 else ROTATION_SD_DEG
        syst.append(0.5 * (fp - fm) * sd)
    # the model's discretisation error: the same nominal drapes at a finer mesh
    fine = dataclasses.replace(model, element_m=model.element_m * DISC_RATIO, solves=0,
                               solve_seconds=0.0)
    dseeds = seeds[:DISC_SEEDS]
    fine.prefetch([(s, None, None) for s in dseeds])
    pairs = [(members[i], fine.solve(s)) for i, s in enumerate(dseeds)]
    pairs = [(c, feats(f)) for c, f in pairs if f is not None and np.isfinite(c).any()]
    model.solves += fine.solves
    model.solve_seconds += fine.solve_seconds
    if pairs:
        syst.append(discretisation_term([c for c, _ in pairs], [f for _, f in pairs]))
        say(f"gap: discretisation term from {len(pairs)} drapes at "
            f"{1e3 * fine.element_m:.1f} mm")
    if not meas.applied:  # the translation the registration did not correct
        for axis in range(3):
            fp, fm = (feature_vector(drape_features(Cloud(
                cloud0.points + np.eye(3)[axis] * s, cloud0.weight), grid, mold))
                for s in (1e-3, -1e-3))
            syst.append(0.5 * (fp - fm) * TRANSLATION_SD_M / 1e-3)
    sp = build_spread(members, y, layout, noise, syst, seeds)
    return NominalComparison(grid, layout, members, meas, y, sp)


def diagnose_drape(model: DrapeModel, scan_points, *, name: str = "scan",
                   ensemble_size: int = ENSEMBLE_SIZE, iterations: int = 2,
                   effects=EFFECTS, shift_members: int = SHIFT_MEMBERS,
                   screen: bool = True, log=None) -> tuple[DrapeDiagnosis, object]:
    """Diagnose the gap between a scan (m, 3) m and the nominal ``model`` (module
    docstring); with ``screen``, also the adjoint screen of every effect at the nearest
    member (:func:`jaxtex.gap.drape_screen.adjoint_screen`, reported beside the fits'
    trial secants, which decide). Returns (diagnosis, the scan measurement)."""
    say = log or (lambda s: None)
    cmp = compare_nominal(model, scan_points, ensemble_size=ensemble_size, log=say)
    grid, layout, members, meas, y, sp, seeds = (cmp.grid, cmp.layout, cmp.members,
                                                 cmp.measurement, cmp.y, cmp.spread,
                                                 cmp.spread.seeds)
    feats = features_with(grid, model.mold)
    v = sp.valid
    length = layout.length_mask[v]
    Fv = members[:, v]
    # branches: the mixture's components
    best_b = None
    for lab in dict.fromkeys(sp.labels):  # each branch once, in order of appearance
        idx = [i for i, b in enumerate(sp.labels) if b == lab]
        if not idx:
            continue
        with np.errstate(all="ignore"):
            c = np.nanmedian(Fv[idx], axis=0)
        # a feature that none of the branch's members has: the ensemble's median (finite
        # on every valid feature), never a NaN in the gap
        c = np.where(np.isfinite(c), c, np.nanmedian(Fv, axis=0))
        w = np.linalg.solve(sp.L, np.nan_to_num(y[v] - c))
        chi = float(w @ w) + 2.0 * math.log(ensemble_size / len(idx))
        if best_b is None or chi < best_b[0]:
            best_b = (chi, lab, idx, c)
    chi2_nom, lab, idx, centre = best_b

    # the branch's members nearest first, then the nearest others: a median over three
    # outvotes one member whose fold branch changes with the effect
    nearest = nearest_members(sp.L, y[v], Fv, idx, shift_members)
    seed_b = seeds[nearest[0]]
    shift_seeds = [seeds[i] for i in nearest]
    rw = np.linalg.solve(sp.L, np.nan_to_num(y[v] - centre))
    bases = np.nan_to_num(Fv[nearest])
    say(f"gap: {v.sum()} features, chi2 nominal {chi2_nom:.1f}, branch {lab} "
        f"({len(idx)}/{ensemble_size} members), effect shifts at seeds {shift_seeds}")
    scr = run_screen(model, seed_b, grid, v, sp.L, centre, effects, say) if screen else None
    fits = []
    for e in effects:
        fits.append(fit_effect(e, model, shift_seeds, feats, bases, rw, sp.L, v, length,
                               y[v], centre, chi2_nom, iterations=iterations))
        f = fits[-1]
        say(f"gap: {e}: {f.params} evidence {f.evidence:.1f} shrink {f.shrink:.2f} "
            f"({model.solves} solves, {model.solve_seconds:.0f} s)")
    fits.sort(key=lambda f: -f.evidence)
    n = int(v.sum())
    # no omnibus gate (chi2_nom beyond its 99 % point) before the candidates: it has
    # little power against a one-parameter effect on a few features (a planted 3.8 deg
    # turn: d^2 = 27 on the draw-in's order-4 sine, chi2_nom 80 on 67 features against
    # a 99 % point of 94); each candidate's evidence, with its Occam factor and its
    # shift's noise, is the test for that effect
    ok = [f for f in fits if f.identifiable and f.evidence > EVIDENCE_THRESHOLD
          and f.shrink > 0.0]
    diagnosis = ok[0].effect if ok else "none"
    tied, sep = [], None
    if ok:
        tied = [f.effect for f in ok[1:] if ok[0].evidence - f.evidence < TIE_NATS]
        if tied:
            sep = separating(layout, v, sp.L, ok[0], next(f for f in ok
                                                          if f.effect == tied[0]))
    spread_m = spread_length_m(sp.L, length)
    branch = {"fold_number_flange": lab, "members": len(idx), "of": ensemble_size,
              "nearest_member_seed": int(seed_b), "shift_seeds": shift_seeds,
              "measured_fold_number_flange": branch_label(y, layout),
              "member_labels": sp.labels}
    diag = DrapeDiagnosis(name, layout, grid, sp, y, centre,
                          whitened_gap(y[v] - centre, sp.L, length),
                          spread_m, region_shares(y[v] - centre, layout, v), fits,
                          diagnosis, tied, sep, branch, model.solve(seed_b), chi2_nom, n,
                          None if scr is None else screen_agreement(scr, fits))
    return diag, meas


def run_screen(model, seed, grid, valid, L, centre, effects, say) -> dict:
    """:func:`jaxtex.gap.drape_screen.adjoint_screen`, its failure reported, not raised
    (the screen informs the diagnosis; it does not decide it)."""
    from jaxtex.gap.drape_screen import adjoint_screen

    try:
        scr = adjoint_screen(model, seed, grid, valid, L, centre, effects)
    except Exception as exc:  # a failed solve or adjoint: in the report, not a crash
        return {"seed": int(seed), "effects": {},
                "errors": {"screen": f"{type(exc).__name__}: {exc}"}}
    say(f"gap: adjoint screen at seed {seed} ({scr.get('seconds', 0.0):.0f} s): "
        + ", ".join(f"{e} {g}" for e, g in scr["effects"].items()))
    return scr


def screen_agreement(scr: dict, fits: list) -> dict:
    """The screen with, per effect, whether its gradient points the way the fit moved:
    ``agrees`` = (-grad . z_fitted > 0), None where the fit stayed at the nominal value
    or the screen's gradient is nil or missing."""
    from jaxtex.gap.drape_screen import descent_sign

    out = dict(scr)
    agree = {}
    for f in fits:
        g = scr.get("effects", {}).get(f.effect)
        z = np.asarray(f.z, float)
        if g is None or not np.any(z != 0.0):
            agree[f.effect] = None
            continue
        agree[f.effect] = descent_sign(g, dict(zip(PRIOR[f.effect], z, strict=True)))
    out["agrees_with_fit"] = agree
    return out


__all__ = ["BLOCKS", "DrapeDiagnosis", "DrapeFit", "DrapeModel", "diagnose_drape",
           "compare_nominal", "model_of_case", "rotated_state", "whitened_gap"]
