r"""The adjoint screen of the drape gap diagnosis: one gradient says which effects can
move the gap at all, and which way.

At one nominal member (imperfection seed) the gap is chi2(x) = |L^-1 (f(x) - c)|^2, with
f the fold-phase-robust features of :mod:`jaxtex.gap.drape_features` of the final state
x, c the centre of the measurement's fold branch and C = L L^T the spread. One forward
drape and one trajectory adjoint (:func:`jaxtex.scenes.drape.scene_vjp`) give the
cotangent of the whole scene; every effect's derivative d chi2 / d z (z = (p - p_nominal)
/ scale, the effect's dimensionless step) is then the VJP of its ``apply`` alone, so all
effects share that one adjoint.

**Features as a JAX function** (:func:`feature_function`): the same features as the host
numpy code, with everything discrete frozen at the solved state: each cloud point's
azimuth bin and ring, which point is a bin's outermost, which bins the despike rejects
and which rings are covered. Between those events (a measure-zero set) the features are
smooth in x (barycentric points, plan-area weights, the die's signed distance, weighted
Fourier sums), and the value equals the host features' at the frozen state (tested to
1e-12; the gradient against central differences).

**Structure**: the screen scene is the nominal one with the terms the screened effects
switch on (tool friction's term and its every-step tolerance, the node-weight
tolerance of gravity at 9.81 m/s^2), at their nominal values, so the adjoint sees their
derivative (a term that is off has none). Its fold path can differ from the cached
nominal member's (a tighter path tolerance selects a fold branch like an imperfection
does); the screen's chi2 is reported.

**What it is worth** (measured, ``benchmarks/bench_adjoint_screen.py``): where the
drape is smooth in the parameter the screen is its derivative -- on a 60 mm drape with
friction 0.2 and gravity, d chi2 / d z of friction and gravity within 9e-6 and 2e-6 of
central differences across solves. At a frictionless, weightless nominal (the drape
self-test's setup) it is not: the sheet's free turn about the axis is a zero mode that
an infinitesimal friction fixes, so d chi2 / d z of friction came out 8.1e9 while
mu = 1e-4, 1e-3 and 1e-2 moved nodes by 4, 26 and 34 mm with secant slopes of 1.6e4,
1.9e4 and 5.0e3. ``linear_range_z``
(chi2 / |grad_z|) flags that: 7e-9 there. The placement (``cut_rotation``,
``placement_offset``) reaches the drape only through the first settling step's inertia;
the second, inertia-free settling step reads that state only through the lagged friction,
which is nil at mu = 0, so on that setup their screen is exactly 0 (their trials decide;
a turn's secant is exact anyway). And one chaotic member's derivative is not
the ensemble's (in the design optimisation the cosines of single-run gradients with
the others' mean ranged from -0.82 to 0.81). So the screen reports, and the trial-value
secants of :func:`jaxtex.gap.drape.fit_effect` decide; the report says per effect
whether the fitted step went down the screen's gradient (``agrees_with_fit``).
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np

from jaxtex.effects.drape import DRAPE_EFFECTS
from jaxtex.gap.drape_features import (
    BLOCKS,
    DRAW_IN_ORDERS,
    M_MAX,
    MIN_COVERAGE,
    FeatureGrid,
    _coverage,
    _despike,
    barycentric_lattice,
    mesh_cloud,
)
from jaxtex.metrics.outline import square_outline


def feature_function(x0, tris, grid: FeatureGrid, mold, *, spacing_m: float = 2e-3):
    """(f0, f): the host features (n_features,) of the state ``x0`` (n, 3) m on ``grid``
    (:func:`jaxtex.gap.drape_features.drape_features` of its :func:`mesh_cloud`, NaN
    where a bin or ring has no data), and a JAX function f(x) (n, 3) -> (n_features,)
    with the discrete choices frozen at ``x0`` (module docstring): f(x0) = f0 on the
    finite entries, NaN entries stay NaN."""
    x0 = np.asarray(x0, float)
    tris = np.asarray(tris, int)
    lam = jnp.asarray(barycentric_lattice(x0, tris, spacing_m))
    tri = jnp.asarray(tris)

    def cloud(x):
        a, b, c = x[tri[:, 0]], x[tri[:, 1]], x[tri[:, 2]]
        pts = (lam[:, 0, None, None] * a[None] + lam[:, 1, None, None] * b[None]
               + lam[:, 2, None, None] * c[None])
        e1, e2 = b - a, c - a
        plan = 0.5 * jnp.abs(e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0])
        w = jnp.broadcast_to(plan[None] / lam.shape[0], pts.shape[:2])
        return pts.reshape(-1, 3), w.reshape(-1)

    # ---- the discrete choices, from the host cloud of x0
    host = mesh_cloud(x0, tris, spacing_m=spacing_m)
    p, w = host.points, host.weight
    r = np.hypot(p[:, 0], p[:, 1])
    th = np.arctan2(p[:, 1], p[:, 0])
    d_pt = square_outline(grid.side_m, th) - r
    nb = grid.n_azimuth
    b = np.minimum((np.mod(th, 2 * math.pi) / (2 * math.pi) * nb).astype(int), nb - 1)
    outer = np.full(nb, -1)
    for k in range(nb):  # each bin's outermost point (its least draw-in)
        idx = np.flatnonzero(b == k)
        if idx.size:
            outer[k] = idx[np.argmin(d_pt[idx])]
    din0 = np.where(outer >= 0, d_pt[np.maximum(outer, 0)], np.nan)
    ok = np.isfinite(_despike(din0))
    az = (np.arange(nb) + 0.5) * 2 * math.pi / nb
    B = np.stack([np.ones_like(az), np.cos(az), np.sin(az)], axis=1)
    H = np.stack([f(m * az) for m in DRAW_IN_ORDERS for f in (np.cos, np.sin)], axis=1)
    # the least-squares fits of the host code as fixed linear maps of the kept bins
    P_mean = np.linalg.pinv(B[ok]) if ok.sum() >= 6 else None
    P_harm = (np.linalg.pinv(np.concatenate([B, H], axis=1)[ok])[3:]
              if ok.sum() >= 6 + H.shape[1] else None)
    half = 0.5 * grid.ring_width_m

    def ring_ids(radii):
        # the boxcar rings are disjoint (width = spacing): one ring per point at most;
        # a point in none, or in a ring covered less than MIN_COVERAGE, goes to the
        # dummy segment len(radii)
        ids = np.full(len(r), len(radii))
        covered = np.zeros(len(radii), bool)
        for k, rk in enumerate(radii):
            sel = np.flatnonzero(np.abs(r - rk) < half)
            covered[k] = _coverage(th[sel], w[sel]) >= MIN_COVERAGE
            if covered[k]:
                ids[sel] = k
        return jnp.asarray(ids), jnp.asarray(covered), len(radii) + 1

    h_id, h_ok, n_h = ring_ids(grid.height_radii_m)
    f_id, f_ok, n_f = ring_ids(grid.fold_radii_m)
    keep = jnp.asarray(outer[ok])
    m_all = jnp.arange(M_MAX + 1)

    def ring_sum(v, ids, n):
        return jax.ops.segment_sum(v, ids, num_segments=n)[:-1]

    def f(x):
        pts, wt = cloud(x)
        rr = jnp.sqrt(pts[:, 0] ** 2 + pts[:, 1] ** 2)
        tt = jnp.arctan2(pts[:, 1], pts[:, 0])
        din = (square_outline(grid.side_m, tt[keep], xp=jnp) - rr[keep])
        coef = jnp.full(3, jnp.nan) if P_mean is None else jnp.asarray(P_mean) @ din
        harm = (jnp.full(H.shape[1], jnp.nan) if P_harm is None
                else jnp.asarray(P_harm) @ din)
        out = {"draw_in_harmonics": harm, "draw_in_mean": coef[:1],
               "draw_in_drift": jnp.sqrt(coef[1:2] ** 2 + coef[2:3] ** 2)}
        W_h = ring_sum(wt, h_id, n_h)
        out["height"] = jnp.where(h_ok, ring_sum(wt * pts[:, 2], h_id, n_h)
                                  / jnp.where(h_ok, W_h, 1.0), jnp.nan)
        delta = mold.reference_sdf(pts, 1.0)
        W_f = jnp.where(f_ok, ring_sum(wt, f_id, n_f), 1.0)
        mean = jnp.append(ring_sum(wt * delta, f_id, n_f) / W_f, 0.0)
        wd = wt * (delta - mean[f_id])  # the ring mean is the profile, not a fold
        ang = tt[:, None] * m_all[None, :]
        re = ring_sum(wd[:, None] * jnp.cos(ang), f_id, n_f) / W_f[:, None]
        im = ring_sum(wd[:, None] * jnp.sin(ang), f_id, n_f) / W_f[:, None]
        # an uncovered ring (all zeros) would put sqrt'(0) = inf into the gradient
        Pn = jnp.where(f_ok[:, None], re**2 + im**2, 1.0)
        tot = jnp.sum(Pn[:, 1:], axis=1)
        fold = {"fold_amplitude": 2.0 * jnp.sqrt(tot),
                "fold_number": jnp.sum(m_all[1:] * Pn[:, 1:], axis=1) / (tot + 1e-300),
                **{f"spectrum_m{m}": 2.0 * jnp.sqrt(Pn[:, m]) for m in (1, 2, 4)}}
        out.update({k: jnp.where(f_ok, v, jnp.nan) for k, v in fold.items()})
        return jnp.concatenate([jnp.atleast_1d(out[k]) for k in BLOCKS])

    f0 = np.asarray(jax.jit(f)(jnp.asarray(x0)))
    return f0, f


def screen_scene(model, seed: int, effects):
    """The nominal scene of imperfection ``seed`` of ``model`` (a
    :class:`jaxtex.gap.drape.DrapeModel`) with the terms that ``effects`` switch on, at
    their nominal values (module docstring)."""
    sc = model.scene(seed)
    for e in effects:
        sc = DRAPE_EFFECTS[e]().with_params(**model.nominal_params(e)).switched_on(sc)
    return sc


def descent_sign(grad: dict, step: dict) -> bool | None:
    """Whether a parameter ``step`` (name -> change) goes down the gradient ``grad``
    (name -> d chi2 / d parameter, any positive scaling): -grad . step > 0; None when
    the product is 0 (a nil gradient or step)."""
    dot = -sum(float(grad[k]) * float(v) for k, v in step.items() if k in grad)
    return None if dot == 0.0 else dot > 0.0


def adjoint_screen(model, seed: int, grid: FeatureGrid, valid, L, centre, effects, *,
                   options=None) -> dict:
    """The adjoint screen (module docstring) at imperfection ``seed`` of ``model``:
    ``valid`` (n_features,) bool, ``L`` the spread's Cholesky factor and ``centre`` the
    branch centre on the valid features. Returns dict(seed, chi2, seconds,
    effects = {effect: {param: d chi2 / d z}}, linear_range_z = {effect: chi2 / |grad_z|,
    None for a nil gradient});
    an effect whose derivative fails is left out with the error in ``errors``, and a
    failed solve leaves every effect out."""
    import time

    from jaxtex.scenes.drape import DrapeOptions, scene_vjp, solve_drape

    t0 = time.perf_counter()
    sc = screen_scene(model, seed, effects)
    res = solve_drape(sc, options or DrapeOptions(progress=False, keep_lagged=True))
    out = {"seed": int(seed), "effects": {}, "linear_range_z": {}, "errors": {}}
    if not res.completed:
        out["errors"]["solve"] = res.status
        return out
    f0, f = feature_function(res.final, np.asarray(sc.mesh.tris), grid, model.mold)
    v = np.asarray(valid, bool)
    Lj, cj = jnp.asarray(L), jnp.asarray(centre)
    here = jnp.asarray(np.isfinite(f0[v]))  # a feature this member lacks: no gradient

    def chi2(x):
        r = jnp.where(here, f(x)[v] - cj, 0.0)
        w = jax.scipy.linalg.solve_triangular(Lj, r, lower=True)
        return jnp.sum(w * w)

    c2, g_x = jax.value_and_grad(chi2)(jnp.asarray(res.final))
    out["chi2"] = float(c2)
    ct = np.zeros((len(res.requested),) + res.final.shape)
    ct[-1] = np.asarray(g_x)  # the last requested state is the final one
    g_leaves = jax.tree_util.tree_leaves(scene_vjp(res, ct))
    for e in effects:
        eff = DRAPE_EFFECTS[e]()
        nom = model.nominal_params(e)
        scale = eff.scale()
        def inner(p, eff=eff):
            # <g_scene, scene(p)> over the float leaves: its gradient is the VJP of apply
            s = eff.with_params(**p).apply(sc)
            return sum(jnp.sum(a * jnp.asarray(b)) for a, b in
                       zip(jax.tree_util.tree_leaves(s), g_leaves, strict=True)
                       if jnp.issubdtype(jnp.asarray(a).dtype, jnp.inexact))

        try:
            gp = jax.grad(inner)({k: jnp.asarray(float(v_)) for k, v_ in nom.items()})
            out["effects"][e] = {k: float(gp[k]) * float(scale[k]) for k in nom}
            gn = math.sqrt(sum(g * g for g in out["effects"][e].values()))
            # the z-step over which the first-order change of chi2 equals chi2 itself: a
            # tiny one says the drape is not smooth in this effect here (a free turn
            # that an infinitesimal friction fixes)
            out["linear_range_z"][e] = float(c2) / gn if gn > 0 else None  # JSON: no inf
        except Exception as exc:  # an effect the adjoint cannot reach: say so, go on
            out["errors"][e] = f"{type(exc).__name__}: {exc}"
    out["seconds"] = time.perf_counter() - t0
    return out


__all__ = ["adjoint_screen", "descent_sign", "feature_function", "screen_scene"]
