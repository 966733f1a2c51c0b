"""A robust wrinkle objective: the ensemble mean (or CVaR) of a smooth fold metric.

**Ensemble** (:func:`draw_members`): E members, each an imperfection seed (the seeded
out-of-plane shape of :func:`jaxtex.scenes.drape.imperfection_field`), a yarn-angle
error ``dcut_deg`` ~ N(0, ``cut_sd_deg``) added to the cut angle and a placement error
``offset_m`` ~ N(0, ``offset_sd_m``) per axis, all drawn once from ``rng_seed``
(common random numbers: every design is judged on the same E specimens, so a
difference between two designs is not sampling noise).

**Member metric** m_e(u) (m): :func:`jaxtex.metrics.wrinkles.fold_measure` of member e's
final state, the area-weighted RMS deviation of the wall and flange from the die
surface with the axisymmetric ring mean removed (smooth, phase-free, lower is better),
at the design ``from_unit(names, u)`` (:mod:`optimize.design`). All members and all
designs share the solver constants of the start design's scene (contact penalty,
quasi-static inertia, force tolerances), so J is one fixed function of u.

**Objective** J(u) = mean_e m_e(u), or with ``cvar`` = alpha in (0, 1) the CVaR_alpha:
the mean of the ceil((1 - alpha) E) largest m_e (the worst specimens), whose gradient
is that of those members. **Spread**: the standard error sd(m_e) / sqrt(E) (ddof 1).

**Gradient statistics** (:func:`gradient_statistics`): from the per-member gradients
g_e (one adjoint each): their variance, the cosine of each single-run gradient with the
ensemble gradient (and with the mean of the others, which is not biased towards 1 by
containing g_e), and the ensemble size N_0.9 at which the ensemble gradient's expected
cosine with the noise-free gradient reaches 0.9: with per-run noise variance
s^2 = tr Cov(g_e) and signal |g|^2 (estimated as |mean g|^2 - s^2 / E), the mean of N
runs has cosine ~ |g| / sqrt(|g|^2 + s^2 / N), so N_0.9 = (s^2 / |g|^2) 0.81 / 0.19.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Sequence

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from jaxtex._types import Array, Float
from jaxtex.errors import JaxtexError
from optimize.design import apply_design, from_unit

METRIC = {"name": "fold_measure", "unit": "mm",
          "definition": "area-weighted RMS deviation of wall and flange nodes from the die "
                        "surface, axisymmetric ring mean removed (ensemble mean)"}


@dataclasses.dataclass(frozen=True)
class Member:
    """One ensemble specimen: imperfection ``seed``, yarn-angle error ``dcut_deg`` (deg),
    placement error ``offset_m`` (dx, dy) in m."""

    seed: int
    dcut_deg: float
    offset_m: tuple[float, float]


def draw_members(n: int, *, first_seed: int = 0, cut_sd_deg: float = 1.0,
                 offset_sd_m: float = 2e-3, rng_seed: int = 12) -> list[Member]:
    """``n`` members (module docstring): seeds first_seed..first_seed+n-1, Gaussian
    yarn-angle (sd ``cut_sd_deg``, deg) and placement (sd ``offset_sd_m``, m, per axis)
    errors from ``numpy.random.default_rng(rng_seed)``."""
    if int(n) != n or n < 1:
        raise JaxtexError(f"--ensemble must be a positive integer, got {n!r}")
    for name, v in (("cut_sd_deg", cut_sd_deg), ("offset_sd_m", offset_sd_m)):
        if not (math.isfinite(v) and v >= 0):
            raise JaxtexError(f"{name} must be a number >= 0, got {v!r}")
    rng = np.random.default_rng(rng_seed)
    dcut = rng.normal(0.0, cut_sd_deg, int(n))
    off = rng.normal(0.0, offset_sd_m, (int(n), 2))
    return [Member(first_seed + i, float(dcut[i]), (float(off[i, 0]), float(off[i, 1])))
            for i in range(int(n))]


class RobustObjective:
    """J(u) of the module docstring on one mesh: ``fabric`` (nominal FabricSpec with
    explicit yarn axes), ``process`` (nominal Process), ``mold``, ``names`` (design
    variables), ``members``, ``scene_kw`` (:func:`~jaxtex.scenes.drape.drape_scene`
    keywords: side_m, element_m, physics, n_steps, ...), ``start`` (u of the design
    whose scene fixes the solver constants), ``areal_weight``, ``cvar`` (None = mean).
    Counts forward drapes (``n_forward``) and adjoints (``n_adjoint``); an evaluation's
    dict carries the members' final states (``states``, (n, 3) m each)."""

    def __init__(self, fabric, process, mold, names: Sequence[str], members: Sequence[Member],
                 scene_kw: dict, start: Float[Array, " k"], *, areal_weight: str = "free",
                 cvar: float | None = None):
        from jaxtex.scenes import drape_scene
        from jaxtex.scenes.drape import imperfection_field, node_areas

        if cvar is not None and not 0.0 < cvar < 1.0:
            raise JaxtexError(f"--cvar must be in (0, 1), got {cvar!r}")
        self.names, self.members, self.cvar = list(names), list(members), cvar
        self.mold, self.scene_kw = mold, dict(scene_kw)
        self.n_forward = self.n_adjoint = 0
        self.seconds_forward = self.seconds_gradient = 0.0
        f0, p0 = apply_design(fabric, process, from_unit(self.names, start), areal_weight)
        base = drape_scene(f0, p0, mold, **self.scene_kw)
        area = node_areas(base.mesh)
        self.n_nodes = int(base.mesh.n_nodes)
        self.tris = np.asarray(base.mesh.tris)
        self.states: list[np.ndarray | None] = [None] * len(self.members)
        self.shapes = [jnp.asarray(imperfection_field(base.mesh.X, 1.0, m.seed,
                                                      side_m=base.side_m))
                       for m in self.members]
        consts = base.constants
        names_, kw = self.names, self.scene_kw

        def member_scene(u, shape, dcut, offset):
            """Member e's DrapeScene at design coordinates u (module docstring)."""
            fab, proc = apply_design(fabric, process, from_unit(names_, u), areal_weight)
            proc = eqx.tree_at(lambda p: (p.cut_angle_deg, p.offset_m), proc,
                               (proc.cut_angle_deg + dcut, proc.offset_m + offset))
            scene = drape_scene(fab, proc, mold, constants=consts, **kw)
            return eqx.tree_at(lambda s: s.imperfection_shape, scene, shape)

        def metric(x):
            from jaxtex.metrics.wrinkles import fold_measure

            return fold_measure(x, mold, area)

        self._scene = jax.jit(member_scene)
        self._metric = jax.jit(metric)
        self._metric_vg = jax.jit(jax.value_and_grad(metric))

    def _member(self, u, i, grad: bool):
        """(m_e, dm_e/du or None) of member ``i``. The value and the gradient paths build
        the scene by the *same* compiled linearisation (``jax.vjp`` of one jitted scene
        function), so the host solve gets bit-identical inputs on both: two separately
        compiled programs differ in the last bits of the homogenised stiffness, and on a
        chaotic fold landscape that alone moved a member's metric by ~1 % (measured on
        the default problem: a CMA-ES candidate's J 4.2654 mm from the forward-only
        program, 4.3226 mm from the gradient program at the same u)."""
        from jaxtex.scenes import drape_states

        args = self._args(i)
        scene, pull_u = jax.vjp(lambda uu: self._scene(uu, *args), u)
        if not grad:
            return float(self._metric(drape_states(scene)[-1])), None
        x, pull_x = jax.vjp(lambda s: drape_states(s)[-1], scene)
        m, gx = self._metric_vg(x)
        (g,) = pull_u(pull_x(gx)[0])
        return float(m), np.asarray(g, float)

    def value_member(self, u, i: int) -> float:
        """m_e(u) (m) of member ``i`` alone (one forward drape)."""
        return self._member(jnp.asarray(u, jnp.float64), i, grad=False)[0]

    def _keep(self, i):
        """Keep member ``i``'s final state (n, 3) m of its latest solve (figures)."""
        from jaxtex.scenes import last_result

        self.states[i] = np.asarray(last_result().final)

    def _args(self, i):
        m = self.members[i]
        return self.shapes[i], jnp.asarray(m.dcut_deg), jnp.asarray(m.offset_m)

    def member_values(self, u) -> np.ndarray:
        """m_e(u) (E,) in m: one forward drape per member."""
        from jaxtex.scenes.differentiable import one_line_errors

        t0 = time.perf_counter()
        u = jnp.asarray(u, jnp.float64)
        out = []
        with one_line_errors():
            for i in range(len(self.members)):
                out.append(self._member(u, i, grad=False)[0])
                self._keep(i)
        out = np.array(out)
        self.n_forward += len(self.members)
        self.seconds_forward += time.perf_counter() - t0
        return out

    def member_values_and_grads(self, u) -> tuple[np.ndarray, np.ndarray]:
        """(m_e (E,) m, dm_e/du (E, k) m): one forward drape and one adjoint per member."""
        from jaxtex.scenes.differentiable import one_line_errors

        t0 = time.perf_counter()
        u = jnp.asarray(u, jnp.float64)
        vals, grads = [], []
        with one_line_errors():
            for i in range(len(self.members)):
                v, g = self._member(u, i, grad=True)
                vals.append(v)
                grads.append(g)
                self._keep(i)
        self.n_forward += len(self.members)
        self.n_adjoint += len(self.members)
        self.seconds_gradient += time.perf_counter() - t0
        return np.array(vals), np.array(grads)

    def weights(self, values) -> np.ndarray:
        """Weights w_e (sum 1) with J = sum w_e m_e: 1/E for the mean; for CVaR_alpha
        1/K on the K = ceil((1 - alpha) E) largest m_e."""
        values = np.asarray(values, float)
        E = len(values)
        if self.cvar is None:
            return np.full(E, 1.0 / E)
        K = max(1, math.ceil((1.0 - self.cvar) * E - 1e-12))
        w = np.zeros(E)
        w[np.argsort(-values)[:K]] = 1.0 / K
        return w

    def value(self, u) -> dict:
        """``{"J", "values", "se"}`` (m) at ``u`` (forward drapes only)."""
        v = self.member_values(u)
        return {"J": float(self.weights(v) @ v), "values": v, "se": standard_error(v),
                "states": list(self.states)}

    def value_and_grad(self, u) -> dict:
        """``{"J", "grad", "values", "grads", "se", "gradient_statistics"}`` at ``u``."""
        v, G = self.member_values_and_grads(u)
        w = self.weights(v)
        return {"J": float(w @ v), "grad": w @ G, "values": v, "grads": G,
                "se": standard_error(v), "gradient_statistics": gradient_statistics(G),
                "states": list(self.states)}


def standard_error(values) -> float | None:
    """sd (ddof 1) / sqrt(n) of ``values``; None for n < 2."""
    v = np.asarray(values, float)
    return float(np.std(v, ddof=1) / np.sqrt(len(v))) if len(v) > 1 else None


def _cos(a, b) -> float | None:
    na, nb = float(np.linalg.norm(a)), float(np.linalg.norm(b))
    return float(a @ b) / (na * nb) if na > 0 and nb > 0 else None


def gradient_statistics(G, target_cosine: float = 0.9) -> dict:
    """Statistics of per-member gradients ``G`` (E, k) (module docstring): ``variance``
    (k,) (ddof 1), ``noise_trace`` s^2, ``signal`` |g|^2 estimate, ``cosine_single``
    (E,) cos(g_e, mean g), ``cosine_loo`` (E,) cos(g_e, mean of the others),
    ``ensemble_for_cosine`` {target, n}: the E at which the ensemble gradient's expected
    cosine with the noise-free one reaches ``target`` (None when no signal is
    resolved: the mean gradient is within the noise)."""
    G = np.asarray(G, float)
    E = G.shape[0]
    g = G.mean(axis=0)
    out = {"mean": g.tolist(), "cosine_single": [_cos(G[e], g) for e in range(E)]}
    if E < 2:
        return {**out, "variance": None, "noise_trace": None, "signal": None,
                "cosine_loo": None, "ensemble_for_cosine": None}
    var = G.var(axis=0, ddof=1)
    s2 = float(var.sum())
    signal = float(g @ g) - s2 / E
    loo = [_cos(G[e], (g * E - G[e]) / (E - 1)) for e in range(E)]
    c2 = target_cosine**2
    n_req = math.ceil(s2 / signal * c2 / (1 - c2)) if signal > 0 else None
    return {**out, "variance": var.tolist(), "noise_trace": s2, "signal": signal,
            "cosine_loo": loo,
            "ensemble_for_cosine": {"target": target_cosine, "n": n_req}}


__all__ = ["METRIC", "Member", "RobustObjective", "draw_members", "gradient_statistics",
           "standard_error"]
