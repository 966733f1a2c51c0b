r"""Bias-extension test (Cao et al. 2008): kinematics, energy method, Eq. 18 normalisation.

A W x H rectangle (H/W >= 2) with the yarns at +-45 deg to its long edge is clamped at
both ends and pulled by delta. Ideal (inextensible yarns, no slip) kinematics: three zones,

* A (centre, area W (2H - 3W) / 2): pure shear gamma;
* B (four triangles, total area W^2): half shear gamma/2;
* C (two triangles at the clamps, total area W^2 / 2): unsheared;

with D = H - W (length of zone A's diagonal) and
gamma = pi/2 - 2 acos((D + delta) / (sqrt(2) D)), so
dgamma/ddelta = 2 / (D (cos(gamma/2) - sin(gamma/2))).

Energy balance with C(gamma) = dW/dgamma the shear torque per area:

    F ddelta = [A_A C(gamma) + A_B C(gamma/2) / 2] dgamma

and with the normalised shear force F_sh(gamma) = C(gamma) / cos(gamma) (the same
normalisation as the picture frame, so the two tests are comparable):

    F_sh(gamma) = [ (H/W - 1) F (cos(gamma/2) - sin(gamma/2)) - W F_sh(gamma/2) cos(gamma/2) ]
                  / ((2H - 3W) cos(gamma))                                    (Cao 2008, Eq. 18)

(derived here from the balance above: F D (c - s) = W (2H - 3W) C(gamma) + W^2 C(gamma/2)).
:func:`normalised_shear_force` inverts a measured or simulated F(delta) with it (a
fixed-point iteration over the half-angle recursion).

Two paths: :func:`bias_extension_fast` (ideal zones, unit-cell law; its Eq. 18 inversion
returns the law's C/cos exactly — a consistency check, not a prediction) and
:func:`bias_extension` (the rectangle as an in-plane sheet: SVK membrane with the real
yarn stiffness, the unit-cell shear law, clamped ends; zone boundaries, yarn stretching and
the free edges come out of the model, so its Eq. 18 curve deviates from the picture frame's
where the ideal kinematics fail). Not modelled: intra-ply slip of yarns, out-of-plane
wrinkling (the sheet is kept flat), compaction.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from jaxtex.errors import JaxtexError, require_positive
from jaxtex.unitcell import shear as sl

NOT_MODELLED = ["intra_ply_slip", "wrinkling", "compaction", "rate_effects"]


def _check(width, height):
    require_positive("width", width, "m")
    require_positive("height", height, "m")
    if height < 2.0 * width * (1 - 1e-12):
        raise JaxtexError(f"bias extension needs height/width >= 2, got {height / width:.3g}")


def shear_angle(delta, width, height):
    """Zone-A shear angle gamma (rad) at elongation delta (m)."""
    D = height - width
    c = np.clip((D + np.asarray(delta, float)) / (math.sqrt(2.0) * D), -1.0, 1.0)
    return 0.5 * np.pi - 2.0 * np.arccos(c)


def elongation_of_angle(gamma, width, height):
    """Inverse of :func:`shear_angle`: delta = sqrt(2) D cos(pi/4 - gamma/2) - D (m)."""
    D = height - width
    return math.sqrt(2.0) * D * np.cos(0.25 * np.pi - 0.5 * np.asarray(gamma, float)) - D


def fast_force(law: sl.ShearLaw, delta, width, height):
    """Pull force F(delta) (N) of the ideal three-zone kinematics (energy method)."""
    import jax.numpy as jnp

    D = height - width
    g = 0.5 * jnp.pi - 2.0 * jnp.arccos((D + delta) / (math.sqrt(2.0) * D))
    area_a = width * (2.0 * height - 3.0 * width) / 2.0
    area_b = width**2
    dg = 2.0 / (D * (jnp.cos(0.5 * g) - jnp.sin(0.5 * g)))
    return (area_a * sl.torque(law, g) + 0.5 * area_b * sl.torque(law, 0.5 * g)) * dg


def normalised_shear_force(delta, force, width, height, n_iter=60):
    """Cao 2008 Eq. 18: F_sh (N/m) at gamma(delta) from a pull curve F(delta) (N).

    Returns (gamma rad, F_sh N/m). The half-angle values F_sh(gamma/2) are interpolated on
    the same curve; the recursion is solved by fixed-point iteration (its depth is finite:
    F_sh -> 0 as gamma -> 0).
    """
    _check(width, height)
    d = np.asarray(delta, float)
    F = np.asarray(force, float)
    g = shear_angle(d, width, height)
    c, s = np.cos(0.5 * g), np.sin(0.5 * g)
    num = (height / width - 1.0) * F * (c - s)
    den = (2.0 * height - 3.0 * width) * np.cos(g)
    fsh = num / den
    order = np.argsort(g)
    for _ in range(n_iter):
        half = np.interp(0.5 * g, g[order], fsh[order], left=0.0)
        new = (num - width * half * c) / den
        if np.allclose(new, fsh, rtol=1e-13, atol=0.0):
            fsh = new
            break
        fsh = new
    return g, fsh


@dataclass
class BiasResult:
    """Bias-extension curve (host arrays, SI)."""

    delta_m: np.ndarray
    gamma_rad: np.ndarray          # nominal zone-A angle from the ideal kinematics
    force_N: np.ndarray
    normalised_N_per_m: np.ndarray  # Eq. 18 applied to force_N
    width: float
    height: float
    gamma_centre_rad: np.ndarray | None = None  # measured shear angle at the centre (sheet)
    path: str = "fast (ideal three-zone kinematics)"
    seconds: float = 0.0
    state: np.ndarray | None = None
    mesh: object = None
    not_modelled: list = field(default_factory=lambda: list(NOT_MODELLED))


def bias_extension_fast(law: sl.ShearLaw, *, width=0.1, height=0.2, gamma_max_deg=55.0,
                        n=56) -> BiasResult:
    """Ideal-kinematics curve to ``gamma_max_deg`` (see module docstring)."""
    import jax.numpy as jnp

    _check(width, height)
    g = np.linspace(0.0, math.radians(gamma_max_deg), int(n))
    d = elongation_of_angle(g, width, height)
    F = np.asarray(fast_force(law, jnp.asarray(d), width, height))
    gg, fsh = normalised_shear_force(d, F, width, height)
    return BiasResult(d, gg, F, fsh, width, height)


def bias_extension(law: sl.ShearLaw, *, a1111, a2222, a1122=0.0, width=0.1, height=0.2,
                   element_m=None, gamma_max_deg=50.0, n_steps=20,
                   verbose=False) -> BiasResult:
    """In-plane sheet simulation of the bias-extension test (module docstring).

    ``a1111``/``a2222``/``a1122`` (N/m): the yarn-direction membrane stiffness (the shear is
    the unit-cell ``law``). The mesh is a union-jack grid of ``element_m`` (default
    width/10) with the warp at +45 deg; nodes on the two short edges are clamped (the
    lower fixed, the upper moved by delta along the long axis); z is held at 0.
    """

    from jaxtex.sheet.energy import membrane_term
    from jaxtex.sheet.material import from_entries
    from jaxtex.sheet.mesh import rect_mesh
    from jaxtex.sheet.shear_law import shear_law_term, with_shear_law
    from jaxtex.solve.loadstep import step_loads
    from jaxtex.solve.newton import NewtonOptions, energy_and_grad, minimize
    from jaxtex.solve.problem import Problem
    from jaxtex.solve.results import RESULTS

    _check(width, height)
    require_positive("a1111", a1111, "N/m")
    require_positive("a2222", a2222, "N/m")
    t0 = time.perf_counter()
    h = width / 10.0 if element_m is None else float(element_m)
    # union jack: its cell diagonals run along the +-45 deg yarns, so P1 triangles can
    # trellis without stretching a yarn; the uniform-diagonal mesh has edges across one
    # yarn family and locks (measured: Eq. 18 force 2.6x the ideal value at 5 deg)
    mesh = rect_mesh(width, height, h, pattern="union_jack")
    mat = with_shear_law(from_entries(mesh, a1111, a2222, 1.0, a1122, 1e-6, 1e-6, 1.0,
                                      cut_angle_rad=math.pi / 4), law)
    params = {"material": mat}
    problem = Problem(terms=(membrane_term(mesh), shear_law_term(mesh)), n_nodes=mesh.n_nodes)
    X = np.asarray(mesh.X)
    top = np.where(np.abs(X[:, 1] - height / 2) < 1e-9)[0]
    bot = np.where(np.abs(X[:, 1] + height / 2) < 1e-9)[0]
    fixed = np.zeros((mesh.n_nodes, 3), bool)
    fixed[:, 2] = True
    fixed[top] = True
    fixed[bot] = True
    x = np.concatenate([X, np.zeros((mesh.n_nodes, 1))], axis=1)
    opts = NewtonOptions(rtol=1e-9, atol=1e-12, max_iter=40, project=False)
    gam = np.linspace(0.0, math.radians(gamma_max_deg), int(n_steps) + 1)
    deltas = elongation_of_angle(gam, width, height)
    forces = [0.0]
    centre = int(np.argmin(np.sum(X**2, axis=1)))
    tri_c = np.where(np.any(np.asarray(mesh.tris) == centre, axis=1))[0]
    g_centre = [0.0]
    st = {"x": x, "prev": 0.0, "k": 1}

    def attempt(t_prev, t_try, final):
        k, x = st["k"], st["x"].copy()
        dlt = deltas[k]
        # predictor: stretch the previous state affinely along the pull axis
        x[:, 1] = (x[:, 1] + height / 2) * (height + dlt) / (height + st["prev"]) - height / 2
        x[top, :2] = X[top]
        x[top, 1] += dlt
        x[bot, :2] = X[bot]
        res = minimize(problem, x, params, fixed_mask=fixed, options=opts)
        return bool(np.isfinite(res.energy)), res

    def accept(t_prev, t_try, res, cut, reached):
        k = st["k"]
        x = np.asarray(res.x)
        grad = np.asarray(energy_and_grad(problem, x, params)[1])
        forces.append(float(np.sum(grad[top, 1])))
        g_centre.append(_centre_angle(x, mesh, tri_c))
        st.update(x=x, prev=deltas[k], k=k + 1)
        if verbose:
            print(f"  step {k}: delta={deltas[k] * 1e3:.2f} mm F={forces[-1]:.4g} N "
                  f"its={res.iterations}")

    # fixed elongation steps (no cut-back): the one load stepper of solve/loadstep.py
    code, _ = step_loads(list(deltas[1:]), attempt, accept, max_cutbacks=0)
    if code == RESULTS.interrupted:
        raise KeyboardInterrupt
    if code != RESULTS.successful:
        raise JaxtexError(f"bias_extension: Newton failed at delta = {deltas[st['k']]:.4g} m")
    x = st["x"]
    forces = np.asarray(forces)
    gg, fsh = normalised_shear_force(deltas, forces, width, height)
    return BiasResult(deltas, gg, forces, fsh, width, height, np.asarray(g_centre),
                      "sheet (in-plane SVK yarns + unit-cell shear law)",
                      time.perf_counter() - t0, x, mesh)


def _centre_angle(x, mesh, tris):
    """Mean shear angle of the triangles at the centre node (warp/weft at +-45 deg)."""
    R = np.array([[1.0, -1.0], [1.0, 1.0]]) / math.sqrt(2.0)
    out = []
    for t in tris:
        idx = np.asarray(mesh.tris)[t]
        Ds = np.stack([x[idx[1]] - x[idx[0]], x[idx[2]] - x[idx[0]]], axis=1)
        a = Ds @ np.asarray(mesh.Dm_inv)[t] @ R
        s = a[:, 0] @ a[:, 1] / (np.linalg.norm(a[:, 0]) * np.linalg.norm(a[:, 1]))
        out.append(math.asin(s))
    return float(abs(np.mean(out)))
