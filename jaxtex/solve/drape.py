"""Draping a flat fabric sheet into a rigid mould: incremental potential, Newton, adjoint.

**Model** (DESIGN.md section 3): the square specimen (diagonal mesh, centred on the
mould axis, warp at ``cut_angle_deg`` to the mesh x axis) lies flat at z = 0 with a
seeded out-of-plane imperfection. The mould's bodies move with the load parameter
t in [0, 1] (:mod:`jaxtex.mold.sdf`); each load step t_{k-1} -> t_k minimises the
incremental potential

    Phi_k(x) = E_membrane(x) + E_bending(x) + E_gravity(x) + E_contact(x, t_k)
               + E_holder(x) + D_friction(x; x_{k-1}, lagged normal forces)
               + sum_i c_i / 2 |x_i - xhat_i|^2

with the sheet energies (orthotropic St. Venant-Kirchhoff membrane, quadratic CR bending),
nodal quadratic-penalty contact on each body's SDF (:mod:`jaxtex.mold.contact`), an
optional blank-holder pressure, the lagged smoothed-Coulomb friction potential
(:mod:`jaxtex.mold.friction`, switched on when ``mu > 0`` or ``friction=True``), and
the inertia term of backward Euler (BDF1): ``c_i = m_i / dt^2``, ``xhat = x_{k-1} +
dt v_{k-1}``. The quasi-static mode keeps the same form with a tiny fictitious inertia
``c_i = qs_inertia * d_max / h^2`` (default 1e-2 of the bending stiffness of one element,
xhat = x_{k-1}): it removes the rigid in-plane modes of the unsupported sheet (no
Dirichlet conditions anywhere) without stiffening the fold modes.

**Newton**: :func:`jaxtex.solve.newton.minimize` per step: the exact Hessian whenever it
is positive definite, else closed-form positive semi-definite element Hessians (membrane
without its compressive geometric stiffness, the constant quadratic bending, per-node
projected contact), sparse Cholesky (:mod:`jaxtex.solve.linsolve`), Newton directions
capped at half an element per node, Armijo backtracking and step doubling; monotone
energy. Each step starts from the secant extrapolation of the last two solved states with
the nodes pushed out of the moulds (:func:`predict`). A step that does not converge is
retried with the load increment halved (cut-back, up to ``max_cutbacks`` times).

**Tolerances**: the final state is solved to max|grad| <= ``rtol * a_max * h`` (N per
node; ``rtol = 1e-4`` is a tenth of a per-mille of the membrane force of a 1 %-strained
element); without friction the intermediate steps only select the fold branch and are
solved to ``path_rtol`` (default 10 ``rtol``); with friction the path is physics and
every step uses ``rtol``. Measured on the seed drape (sample A, 10 mm, 5 steps): solving
every step to 1e-3 instead of 1e-4 changed the final surface by 28 mm rms point to point,
against 51 mm between two imperfection seeds (fold count 12 vs 12 vs 10) -- fold patterns
are branch selections, and a solver tolerance selects a branch like an imperfection does.

**Contact** smoothing: the penalty stiffness ramps up over ``penalty_smoothing_m`` (default
0.2 mm, about half the thickness of a glass woven), which stops the flange nodes on the die
top from chattering in and out of contact between Newton iterations; the stated
penetration tolerance is that width (measured maximum on the seed drape: 0.11 mm).

**Gradients**: implicit adjoint through the whole trajectory (:func:`trajectory_adjoint`).
Each accepted step satisfies g_k(x_k; x_{k-1}, x_{k-2}, theta) = grad Phi_k = 0, so for a
loss L(x_1..x_K, theta), going backwards, H_k lambda_k = dL/dx_k - sum_{j=k+1,k+2}
(d g_j / d x_k)^T lambda_j with the exact Hessian H_k, and dL/dtheta = partial L -
sum_k (d g_k / d theta)^T lambda_k. One sparse factorisation per step, mixed second
derivatives by VJPs of the gradient; no unrolled Newton iterations.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable
from typing import Any

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from jaxtex.errors import JaxtexError, require_positive
from jaxtex.mold.contact import penalty_stiffness, smooth_penalty
from jaxtex.mold.friction import f0
from jaxtex.mold.sdf import Mold
from jaxtex.mold.sdf import from_name as mold_from_name
from jaxtex.solve.newton import StepResult

# ----------------------------------------------------------------------------- inputs


def parse_length(value, name: str = "length") -> float:
    """Length in m from a number or a string with unit: "5mm", "0.005", "1cm", "0.45 m"."""
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        v = float(value)
    else:
        s = str(value).strip().lower().replace(" ", "")
        scale = 1.0
        for unit, f in (("mm", 1e-3), ("cm", 1e-2), ("m", 1.0)):
            if s.endswith(unit):
                s, scale = s[: -len(unit)], f
                break
        try:
            v = float(s) * scale
        except ValueError:
            raise JaxtexError(f"{name} must be a length like '5mm', '0.005' or '1cm', "
                              f"got {value!r}") from None
    if not (math.isfinite(v) and v > 0):
        raise JaxtexError(f"{name} must be a positive length, got {value!r}")
    return v


@dataclasses.dataclass(frozen=True)
class Stiffness:
    """Uniform orthotropic sheet stiffness in material axes (SI).

    ``A`` (3,3) Voigt [11, 22, 2*12] in N/m, ``D`` (3,3) in N*m, ``areal_density``
    kg/m^2; ``source`` says where it came from.
    """

    A: Any
    D: Any
    areal_density: float
    source: str = ""

    @property
    def a_max(self) -> float:
        return float(np.max(np.abs(np.asarray(self.A))))

    @property
    def d_max(self) -> float:
        return float(np.max(np.abs(np.asarray(self.D))))


def _voigt(a1111, a2222, a1212, a1122):
    return np.array([[a1111, a1122, 0.0], [a1122, a2222, 0.0], [0.0, 0.0, a1212]], float)


def stiffness_from_entries(a1111, a2222, a1212, a1122, d11, d22, areal_density,
                           d1212=None, d1122=0.0, source="entries") -> Stiffness:
    """:class:`Stiffness` from entries (N/m, N*m, kg/m^2), validated (> 0, SPD)."""
    for n, v, u in (("a1111", a1111, "N/m"), ("a2222", a2222, "N/m"),
                    ("a1212", a1212, "N/m"), ("d11", d11, "N*m"), ("d22", d22, "N*m"),
                    ("areal_density", areal_density, "kg/m^2")):
        require_positive(n, v, u)
    if float(a1122) ** 2 >= float(a1111) * float(a2222):
        raise JaxtexError(f"a1122 must satisfy a1122^2 < a1111*a2222 (positive definite A), "
                          f"got {a1122!r} N/m")
    if d1212 is None:
        d1212 = 0.5 * (math.sqrt(float(d11) * float(d22)) - float(d1122))
    require_positive("d1212", d1212, "N*m")
    return Stiffness(A=_voigt(a1111, a2222, a1212, a1122), D=_voigt(d11, d22, d1212, d1122),
                     areal_density=float(areal_density), source=source)


def resolve_stiffness(fabric_or_stiffness) -> tuple[Stiffness, Any]:
    """Accept a FabricSpec, a preset name ("A".."G"), a :class:`Stiffness`, a Homogenized
    (with ``areal_density`` given separately: not possible, use a dict), a dict of entries
    (a1111, a2222, a1212, a1122, d11, d22 or bending=[d11, d22], areal_density) or a
    :class:`jaxtex.io.case.FabricEntries`. Returns (Stiffness, fabric spec or None)."""
    from jaxtex.io.case import FabricEntries, fabric_areal_density

    x = fabric_or_stiffness
    if isinstance(x, Stiffness):
        return x, None
    if isinstance(x, FabricEntries):
        d = x.as_dict()
        return stiffness_from_entries(**d, source=f"case entries (preset {x.preset})"
                                      if x.preset else "case entries"), None
    if isinstance(x, dict):
        d = dict(x)
        if "bending" in d:
            b = d.pop("bending")
            d["d11"], d["d22"] = b
        need = ["a1111", "a2222", "a1212", "a1122", "d11", "d22", "areal_density"]
        miss = [k for k in need if k not in d]
        if miss:
            raise JaxtexError(f"stiffness entries miss {miss} (need {need})")
        extra = [k for k in d if k not in need + ["d1212", "d1122"]]
        if extra:
            raise JaxtexError(f"unknown stiffness entries {extra} (expected {need})")
        return stiffness_from_entries(**d), None
    if isinstance(x, str):
        from jaxtex.fabric import preset

        spec = preset(x)
        st, _ = resolve_stiffness(spec)
        return dataclasses.replace(st, source=f"preset {x}"), spec
    # a FabricSpec: homogenise it
    if hasattr(x, "warp") and hasattr(x, "weft"):
        from jaxtex.sheet.material import tensor_to_voigt
        from jaxtex.unitcell import homogenize

        h = homogenize(x)
        A = np.asarray(tensor_to_voigt(h.A))
        D = np.asarray(tensor_to_voigt(h.D))
        A = 0.5 * (A + A.T)
        D = 0.5 * (D + D.T)
        if np.linalg.eigvalsh(A).min() <= 0 or np.linalg.eigvalsh(D).min() <= 0:
            raise JaxtexError("the homogenised A or D of this fabric is not positive definite")
        return Stiffness(A=A, D=D, areal_density=fabric_areal_density(x),
                         source="homogenised FabricSpec"), x
    raise JaxtexError(f"fabric_or_stiffness must be a FabricSpec, a preset name, a Stiffness "
                      f"or a dict of entries, got {type(x).__name__}")


# ----------------------------------------------------------------------------- energies


def _contact_fn(xl, d, params, load):
    """Nodal term: penalty contact on every body + blank holder + lagged friction (J)."""
    mold: Mold = params["mold"]
    x = xl[0]
    dist = mold.sdf(x, load["t"])  # (nb,)
    E = params["kappa"] * d["area"] * jnp.sum(smooth_penalty(params["gap"] - dist,
                                                            params["delta"]))
    if mold.has_blank_holder:
        r = jnp.sqrt(x[0] ** 2 + x[1] ** 2 + 1e-30)
        s = jax.nn.sigmoid((r - mold.holder_inner_radius) / 2e-3)
        E = E + mold.blank_holder_pressure * d["area"] * s * x[2]
    return E


def _friction_fn(xl, d, params, load):
    mold: Mold = params["mold"]
    i = d["nid"]
    dX = mold.displacement(load["t"]) - mold.displacement(load["t_prev"])  # (nb, 3)
    u = (xl[0] - load["x_prev"][i])[None, :] - dX
    n = load["nrm_prev"][:, i, :]
    ut = u - jnp.sum(u * n, axis=-1, keepdims=True) * n
    y = jnp.sqrt(jnp.sum(ut * ut, axis=-1) + 1e-30)
    return params["mu"] * jnp.sum(load["lam_prev"][:, i] * f0(y, params["eps_friction"]))


def _inertia_fn(xl, d, params, load):
    r = xl[0] - load["xhat"][d["nid"]]
    return 0.5 * load["c"][d["nid"]] * jnp.sum(r * r)


def build_problem(mesh, *, g: float, friction: bool):
    """H2's sheet Problem plus the nodal contact (+ friction, + inertia) terms."""
    from jaxtex.sheet.energy import sheet_problem
    from jaxtex.solve.problem import nodal_term

    n = mesh.n_nodes
    base = sheet_problem(mesh, g=g)
    area = np.asarray(node_areas(mesh))
    nid = jnp.arange(n)
    terms = [nodal_term(_contact_fn, n, data={"area": jnp.asarray(area), "nid": nid},
                        name="contact")]
    if friction:
        terms.append(nodal_term(_friction_fn, n, data={"nid": nid}, name="friction"))
    terms.append(nodal_term(_inertia_fn, n, data={"nid": nid}, project=False,
                            name="inertia", constant_hessian=True))
    return base.with_terms(*terms)


def node_areas(mesh):
    """Lumped nodal areas (n,) m^2: a third of each adjacent triangle's area."""
    return jnp.zeros(mesh.n_nodes).at[mesh.tris.reshape(-1)].add(
        jnp.repeat(mesh.area / 3.0, 3))


# ----------------------------------------------------------------------------- Newton


def newton_drape(problem, x0, params, load, *, gtol: float, max_iter: int = 60,
                 max_step: float = 0.005, callback=None, hessian: str = "auto",
                 escape_saddles: int = 0, admissible=None) -> StepResult:
    """One drape step: :func:`jaxtex.solve.newton.minimize` with an absolute force tolerance
    ``gtol`` (N), Newton directions capped at ``max_step`` m per node, step doubling, and
    the exact Hessian whenever it is positive definite (quadratic convergence near a stable
    state) else the closed-form PSD one (membrane without its compressive geometric
    stiffness, constant quadratic bending, per-node projected contact)."""
    from jaxtex.solve.newton import NewtonOptions, minimize

    opts = NewtonOptions(rtol=0.0, atol=gtol, max_iter=max_iter, max_step=max_step,
                         extrapolate=True, hessian=hessian, max_line_search=25,
                         check_stability=True, escape_saddles=escape_saddles)
    return minimize(problem, x0, params, options=opts, load=load, callback=callback,
                    admissible=admissible)


# ----------------------------------------------------------------------------- result


@dataclasses.dataclass
class DrapeResult:
    """Outcome of :func:`drape` (host numpy arrays unless noted; SI units).

    * ``states`` (k, n, 3): node positions (m, mould frame) after each accepted step,
      ``loads`` (k,) their load parameters t, ``stroke_m`` (k,) punch travel;
      ``x0`` (n, 3) the imperfect flat start.
    * ``step_stats``: per accepted step dict(t, newton_iterations, factorizations,
      residual, cutbacks, seconds, converged, message, stable); ``stable`` says whether the
      exact Hessian of the step's potential is positive definite at the solved state (a
      local minimum) or not (a saddle: a converged force balance that an unstable mode
      would leave, typically a fold one element wide about to snap).
    * ``contact_force_N`` (k, n_bodies, 3): total force of the sheet on each body;
      ``max_penetration_m`` (k,); ``energies`` dict name -> (k,) J.
    * ``mesh``, ``material`` (H2's SheetMesh, SheetMaterial), ``mold``, ``params`` (the
      differentiable pytree used), ``timings`` (compile_s, solve_s, total_s), ``status``
      ("completed" | "interrupted" | "failed: ...").
    """

    mesh: Any
    material: Any
    mold: Mold
    params: Any
    x0: np.ndarray
    states: np.ndarray
    loads: np.ndarray
    stroke_m: np.ndarray
    step_stats: list
    contact_force_N: np.ndarray
    max_penetration_m: np.ndarray
    energies: dict
    timings: dict
    status: str
    settings: dict
    lagged: list = dataclasses.field(default_factory=list, repr=False)
    problem: Any = dataclasses.field(default=None, repr=False)
    # per step, the terms added to ``problem`` for that step (self-contact pairs)
    step_terms: list = dataclasses.field(default_factory=list, repr=False)

    def step_problem(self, k: int):
        """The Problem whose potential step k (0-based) minimised."""
        return self.problem.with_terms(*self.step_terms[k]) if self.step_terms else self.problem

    @property
    def final(self) -> np.ndarray:
        """Last state (n, 3), m."""
        return self.states[-1] if len(self.states) else self.x0

    @property
    def completed(self) -> bool:
        return self.status == "completed"

    def log(self) -> list[dict]:
        """Per-step records (JSON-ready): energies, contact forces, solver stats."""
        out = []
        for k, st in enumerate(self.step_stats):
            rec = dict(st)
            rec["step"] = k
            rec["stroke_m"] = float(self.stroke_m[k])
            rec["max_penetration_m"] = float(self.max_penetration_m[k])
            rec["energies_J"] = {n: float(v[k]) for n, v in self.energies.items()}
            rec["contact_force_N"] = {
                b: [float(c) for c in self.contact_force_N[k, j]]
                for j, b in enumerate(self.mold.body_names)}
            out.append(rec)
        return out


# ----------------------------------------------------------------------------- driver


def imperfection_field(X, amplitude_m: float, seed: int, n_modes: int = 24,
                       min_wavelength_m: float | None = None):
    """Seeded smooth out-of-plane perturbation z >= 0 (n,), max z = ``amplitude_m``.

    A sum of ``n_modes`` plane waves with random directions, wavelengths between
    ``min_wavelength_m`` (default 4 element sizes) and the specimen size, random phases;
    shifted and scaled to [0, amplitude_m] so that no node starts inside the die.
    """
    X = np.asarray(X)
    if amplitude_m == 0.0:
        return np.zeros(X.shape[0])
    rng = np.random.default_rng(seed)
    L = float(np.ptp(X[:, 0]))
    h = L / max(math.sqrt(X.shape[0]) - 1.0, 1.0)
    lmin = 4 * h if min_wavelength_m is None else min_wavelength_m
    lam = np.exp(rng.uniform(math.log(lmin), math.log(L), n_modes))
    ang = rng.uniform(0, 2 * math.pi, n_modes)
    ph = rng.uniform(0, 2 * math.pi, n_modes)
    k = 2 * math.pi / lam
    z = np.sum(np.cos((X[:, :1] * np.cos(ang) + X[:, 1:2] * np.sin(ang)) * k + ph), axis=1)
    z = (z - z.min()) / max(np.ptp(z), 1e-300)
    return amplitude_m * z


def _lagged(x, t, mold, area, kappa, gap, delta):
    """Normal contact forces lambda (nb, n) in N and unit normals (nb, n, 3) at x."""
    from jaxtex.mold.contact import contact_normals

    xj = jnp.asarray(x)
    p = gap - mold.sdf(xj, t)
    q = jnp.clip(p, 0.0, delta)
    dphi = jnp.where(p < delta, q * q / (2.0 * delta), p - 0.5 * delta)
    lam = kappa * area[None, :] * dphi
    nrm = contact_normals(xj, t, mold)
    return lam, nrm


_lagged_jit = jax.jit(_lagged)


@jax.jit
def _push_out(x, t, mold, gap):
    """Nodes inside a body at load t moved out along its SDF gradient (the predictor's
    contact correction); others unchanged."""
    from jaxtex.mold.contact import contact_normals

    d = mold.sdf(x, t)  # (nb, n)
    nrm = contact_normals(x, t, mold)
    push = jnp.maximum(gap - d, 0.0)
    return x + jnp.sum(push[..., None] * nrm, axis=0)


def _warm_up(problem, x, params, load, hessian: str):
    """Compile every kernel one Newton iteration can call (so that compile time is reported
    apart from the solve): energy, gradient, and the element Hessians it may assemble."""
    from jaxtex.solve.newton import _energy, _energy_grad
    from jaxtex.solve.sparse import assemble_pair_blocks, pattern_for

    xj = jnp.asarray(x)
    _energy(problem, xj, params, load, None, None).block_until_ready()
    _energy_grad(problem, xj, params, load, None, None)[1].block_until_ready()
    pat = pattern_for(problem)
    for project in ((True,) if hessian == "projected" else (True, False)):
        assemble_pair_blocks(problem, pat, xj, params, load, project)


def predict(x_prev, x_pp, t_new, t_prev, t_pp, mold, gap, secant: bool = True):
    """Start of the Newton iteration for the step t_prev -> t_new: the secant extrapolation
    of the last two accepted states (the path is smooth between fold events), then nodes
    pushed out of the moulds. Only the start point changes; the minimised potential not."""
    x = np.asarray(x_prev)
    if secant and x_pp is not None and t_prev > t_pp:
        x = x + (t_new - t_prev) / (t_prev - t_pp) * (x - np.asarray(x_pp))
    return np.asarray(_push_out(jnp.asarray(x), float(t_new), mold, float(gap)))


@eqx.filter_jit
def _term_energy(term, x, params, load):
    return term.energy(x, params, load)


def _diagnostics(problem, x, params, load, mold, area, kappa, gap, delta, t):
    """Energies by term (J), contact force per body (N), max penetration (m)."""
    xj = jnp.asarray(x)
    e = {}
    for term in problem.terms:
        if term.name == "inertia":
            continue
        e[term.name] = float(_term_energy(term, xj, params, load))
    lam, nrm = _lagged_jit(xj, t, mold, area, kappa, gap, delta)
    f = -np.asarray(jnp.sum(lam[..., None] * nrm, axis=1))
    pen = float(np.max(np.maximum(gap - np.asarray(mold.sdf(xj, t)), 0.0)))
    return e, f, pen


def drape(
    fabric_or_stiffness,
    mold: Mold | str = "punch_die",
    *,
    side_m: float = 0.45,
    element_m: float = 0.01,
    cut_angle_deg: float = 0.0,
    imperfection_m: float = 2e-4,
    seed: int = 0,
    n_steps: int = 5,
    g: float = 0.0,
    mu: float = 0.0,
    friction: bool | None = None,
    quasi_static: bool = True,
    duration_s: float = 1.0,
    qs_inertia: float = 1e-2,
    penalty_factor: float = 20.0,
    contact_gap_m: float = 0.0,
    penalty_smoothing_m: float = 2e-4,
    max_step_m: float | None = None,
    friction_eps_m: float = 1e-4,
    offset_m: tuple = (0.0, 0.0),
    rtol: float = 1e-4,
    path_rtol: float | None = None,
    max_newton: int = 300,
    max_cutbacks: int = 6,
    progress: bool = True,
    callback: Callable[[int, np.ndarray, dict], Any] | None = None,
    keep_lagged: bool = False,
    newton_callback: Callable[[dict], Any] | None = None,
    mesh_pattern: str = "diagonal",
    predictor: str = "secant",
    hessian: str = "auto",
    mosaic: dict | None = None,
    qs_c_N_per_m: float | None = None,
    fixed_mask=None,
    escape_saddles: int = 4,
    self_contact_m: float = 0.0,
) -> DrapeResult:
    """Drape a square specimen into ``mold`` (default the seed's punch and die).

    ``fabric_or_stiffness``: FabricSpec (homogenised), preset name, dict of entries or
    :class:`Stiffness`. Lengths in m (``side_m``, ``element_m``: target triangle-grid
    cell size), ``cut_angle_deg`` warp angle to the mould x axis, ``imperfection_m`` and
    ``seed`` the seeded perturbation, ``n_steps`` load steps over the full stroke,
    ``g`` gravity (m/s^2, -z), ``mu`` tool friction (0 = frictionless), ``quasi_static``
    (else BDF1 over ``duration_s``), ``offset_m`` (dx, dy) placement offset of the
    specimen, ``mesh_pattern`` H2's square-mesh pattern ("diagonal": centrally symmetric,
    the default; "union_jack": all square symmetries). ``rtol`` / ``path_rtol`` the force
    tolerances of the final and intermediate states (module docstring), ``max_newton``
    iterations per step, ``hessian`` the Newton Hessian policy ('auto', 'projected',
    'exact'), ``predictor`` 'secant' or 'previous' (start of each step), ``penalty_*``
    the contact penalty (factor on ``a_max / h^2``, smoothing width in m).
    ``mosaic`` dict(n_tiles, tile_fraction, stiff_factor, soft_factor[, edge_m]): stiff
    square inclusions in compliant ligaments (:func:`jaxtex.sheet.material.mosaic`; with
    ``edge_m`` the layout is smooth and differentiable).
    ``qs_c_N_per_m`` overrides the quasi-static inertia constant (N/m per node; default
    ``qs_inertia * d_max / h^2``): a solver setting, held fixed when comparing runs with
    different D (finite differences), since the adjoint treats it as a constant.
    ``fixed_mask``: DOFs held at their start position, an (n, 3) bool array over the mesh
    nodes or a callable ``f(X) -> (n, 3) bool`` of the (n, 2) reference positions X (m) (e.g. the
    centre node's x and y, to hold a sheet on a sphere's pole).
    ``escape_saddles``: when the final state is a saddle of the potential (its exact
    Hessian is indefinite: a force balance that an unstable mode would leave), leave it
    along the most negative curvature direction and minimise again, up to that many times
    (0: keep the first balance found); ``step_stats[-1]["stable"]`` says what was reached.
    ``self_contact_m``: contact thickness (m) of the sheet with itself
    (:mod:`jaxtex.sheet.self_contact`; 0, the default, is the nominal model without
    self-contact, in which folds may pass through each other). Experimental: on the seed
    drape (10 mm, 0.5 mm) it reduces but does not remove the crossings (README).
    ``callback(k, x, stats)`` after each accepted step. Ctrl-C or a step that fails after
    all cut-backs ends the run early with the states so far (``result.status`` says
    which). Raises JaxtexError on bad input.
    """
    from jaxtex.sheet.material import SheetMaterial, lumped_mass
    from jaxtex.sheet.mesh import square_mesh

    t_start = time.perf_counter()
    if isinstance(mold, str):
        mold = mold_from_name(mold)
    if not isinstance(mold, Mold):
        raise JaxtexError(f"mold must be a jaxtex.mold.Mold or a name, got {type(mold).__name__}")
    side_m = parse_length(side_m, "side_m")
    element_m = parse_length(element_m, "element_m")
    if math.isfinite(mold.punch_radius) and element_m > mold.punch_radius / 10 * (1 + 1e-9):
        raise JaxtexError(f"element_m must be <= punch_radius/10 = {mold.punch_radius / 10} m "
                          f"to resolve the {mold.name} mould, got {element_m} m")
    if int(n_steps) != n_steps or n_steps < 1:
        raise JaxtexError(f"n_steps must be a positive integer, got {n_steps!r}")
    for name, v in (("cut_angle_deg", cut_angle_deg), ("g", g), ("mu", mu),
                    ("imperfection_m", imperfection_m)):
        if not math.isfinite(float(v)):
            raise JaxtexError(f"{name} must be finite, got {v!r}")
    if float(mu) < 0:
        raise JaxtexError(f"mu must be >= 0, got {mu!r}")
    if float(imperfection_m) < 0:
        raise JaxtexError(f"imperfection_m must be >= 0, got {imperfection_m!r}")
    if not (math.isfinite(float(self_contact_m)) and float(self_contact_m) >= 0):
        raise JaxtexError(f"self_contact_m must be a thickness >= 0 in m, got {self_contact_m!r}")
    stiff, _spec = resolve_stiffness(fabric_or_stiffness)
    use_friction = bool(float(mu) > 0) if friction is None else bool(friction)

    mesh = square_mesh(side_m, element_m, mesh_pattern)
    n = mesh.n_nodes
    t_el = mesh.n_tris
    material = SheetMaterial(
        A=jnp.broadcast_to(jnp.asarray(stiff.A), (t_el, 3, 3)) + 0.0,
        D=jnp.broadcast_to(jnp.asarray(stiff.D), (t_el, 3, 3)) + 0.0,
        areal_density=jnp.full(t_el, stiff.areal_density),
        cut_angle_rad=jnp.asarray(math.radians(float(cut_angle_deg))),
    )
    if mosaic is not None:
        material = _mosaic_material(material, mesh, mosaic)
    h = side_m / max(1, round(side_m / element_m))
    kappa = penalty_stiffness(stiff.a_max, h, penalty_factor)
    params = {"material": material, "mold": mold, "kappa": jnp.asarray(kappa),
              "gap": jnp.asarray(float(contact_gap_m)), "mu": jnp.asarray(float(mu)),
              "delta": jnp.asarray(float(penalty_smoothing_m)),
              "eps_friction": jnp.asarray(float(friction_eps_m))}
    problem = build_problem(mesh, g=float(g), friction=use_friction)
    fixed = _fixed_mask(fixed_mask, mesh)
    if fixed is not None:
        problem = problem.with_dirichlet(fixed)
    area = node_areas(mesh)
    mass = np.asarray(lumped_mass(mesh, material))
    if quasi_static:
        c_node = np.full(n, qs_inertia * stiff.d_max / (h * h) if qs_c_N_per_m is None
                         else float(qs_c_N_per_m))
        dt = None
    else:
        dt = float(duration_s) / n_steps
        c_node = mass / dt**2

    X = np.asarray(mesh.X)
    x0 = np.zeros((n, 3))
    x0[:, :2] = X + np.asarray(offset_m, float)[None, :]
    x0[:, 2] = imperfection_field(X, float(imperfection_m), int(seed))

    settings = dict(side_m=side_m, element_m=element_m, h_m=h, cut_angle_deg=float(cut_angle_deg),
                    imperfection_m=float(imperfection_m), seed=int(seed), n_steps=int(n_steps),
                    g=float(g), mu=float(mu), friction=use_friction,
                    quasi_static=bool(quasi_static), duration_s=float(duration_s),
                    kappa_N_per_m3=float(kappa), penalty_factor=penalty_factor,
                    contact_gap_m=float(contact_gap_m), nodes=n, elements=t_el,
                    mold=mold.name, stiffness_source=stiff.source,
                    A_voigt_N_per_m=np.asarray(stiff.A).tolist(),
                    D_voigt_N_m=np.asarray(stiff.D).tolist(),
                    areal_density=stiff.areal_density, offset_m=list(map(float, offset_m)),
                    qs_c_N_per_m=float(c_node[0]) if quasi_static else None)
    # force tolerance (N): ``rtol`` times the membrane force of a 1 %-strained element
    gtol = float(rtol) * stiff.a_max * h
    if path_rtol is None:
        # frictionless quasi-static: the path only selects the fold branch, so the
        # intermediate steps are solved 10x looser than the final state; with friction
        # or dynamics the path is physics
        path_rtol = rtol if (float(mu) > 0 or not quasi_static) else 10.0 * float(rtol)
    gtol_path = max(float(path_rtol) * stiff.a_max * h, gtol)
    settings.update(rtol=float(rtol), path_rtol=float(path_rtol), gtol_N=gtol,
                    escape_saddles=int(escape_saddles), gtol_path_N=gtol_path,
                    max_newton=int(max_newton), hessian=hessian,
                    predictor=predictor, penalty_smoothing_m=float(penalty_smoothing_m))
    mstep = 0.5 * h if max_step_m is None else float(max_step_m)
    self_contact = None
    if float(self_contact_m) > 0:
        # pairs within reach of 2 h (no pair farther than that can close while nodes move
        # less than refresh + max_step), ignoring pairs within 3 h in the flat sheet (beyond the
        # reach plus a triangle radius, so a flat sheet has none)
        self_contact = dict(thickness=float(self_contact_m), X=X, tris=np.asarray(mesh.tris),
                            area=np.asarray(area), refresh_m=0.25 * h,
                            reach_m=float(self_contact_m) + 2.0 * h, exclude_m=3.0 * h)
    settings["self_contact_m"] = float(self_contact_m)

    def make_load(t, t_prev, x_prev, v_prev, lam_prev, nrm_prev, dt_k):
        xhat = x_prev if (quasi_static or dt_k is None) else x_prev + dt_k * v_prev
        c = c_node if quasi_static else mass / dt_k**2
        return {"t": jnp.asarray(float(t)), "t_prev": jnp.asarray(float(t_prev)),
                "x_prev": jnp.asarray(x_prev), "lam_prev": lam_prev, "nrm_prev": nrm_prev,
                "xhat": jnp.asarray(xhat), "c": jnp.asarray(c)}

    # compile once (timed) on the start state
    lam0, nrm0 = _lagged_jit(jnp.asarray(x0), 0.0, mold, area, kappa, float(contact_gap_m),
                             float(penalty_smoothing_m))
    load0 = make_load(0.0, 0.0, x0, np.zeros_like(x0), lam0, nrm0, dt)
    tc = time.perf_counter()
    _warm_up(problem, x0, params, load0, hessian)
    predict(x0, None, 0.0, 0.0, 0.0, mold, contact_gap_m)
    _diagnostics(problem, x0, params, load0, mold, area, kappa, float(contact_gap_m),
                 float(penalty_smoothing_m), 0.0)
    compile_s = time.perf_counter() - tc

    states, loads, stats, forces, pens, lagged, step_terms = [], [], [], [], [], [], []
    energies: dict[str, list] = {}
    x_prev, v_prev, t_prev = x0.copy(), np.zeros_like(x0), 0.0
    x_pp, t_pp = None, 0.0
    lam_prev, nrm_prev = lam0, nrm0
    status = "completed"
    bar = None
    if progress:
        try:
            from tqdm.auto import tqdm

            bar = tqdm(total=int(n_steps), desc=f"drape {mold.name}", unit="step",
                       leave=True, dynamic_ncols=True)
        except ImportError:  # pragma: no cover
            bar = None
    targets = [(k + 1) / n_steps for k in range(int(n_steps))]
    ts = time.perf_counter()
    try:
        k_target = 0
        while k_target < len(targets):
            t_goal = targets[k_target]
            dt_frac = t_goal - t_prev
            cut = 0
            while True:
                t_try = t_prev + dt_frac
                dt_k = None if dt is None else dt * dt_frac * n_steps
                load = make_load(t_try, t_prev, x_prev, v_prev, lam_prev, nrm_prev, dt_k)
                t1 = time.perf_counter()
                xs = predict(x_prev, x_pp, t_try, t_prev, t_pp, mold, contact_gap_m,
                             secant=predictor == "secant")
                if fixed is not None:
                    xs = np.where(fixed, x0, xs)
                if self_contact is not None and _passes_through(x_prev, xs, self_contact):
                    # the secant jump would carry the sheet through itself
                    xs = predict(x_prev, None, t_try, t_prev, t_pp, mold, contact_gap_m)
                    if fixed is not None:
                        xs = np.where(fixed, x0, xs)
                final = abs(t_try - 1.0) < 1e-12
                res, problem_k, n_pairs = _solve_step(
                    problem, xs, params, load, self_contact, gtol=gtol if final else gtol_path,
                    max_iter=max_newton, max_step=mstep, callback=newton_callback,
                    hessian=hessian, escape_saddles=int(escape_saddles) if final else 0)
                sec = time.perf_counter() - t1
                if res.converged and np.all(np.isfinite(res.x)):
                    break
                cut += 1
                if cut > max_cutbacks:
                    raise _StepFailed(f"failed: step to t={t_try:.4f} did not converge after "
                                      f"{max_cutbacks} cut-backs ({res.message})")
                dt_frac *= 0.5
            x = res.x
            e, f, pen = _diagnostics(problem_k, x, params, load, mold, area, kappa,
                                     float(contact_gap_m), float(penalty_smoothing_m), t_try)
            if keep_lagged:
                lagged.append({"t": t_try, "t_prev": t_prev, "lam_prev": lam_prev,
                               "nrm_prev": nrm_prev, "dt": dt_k})
            v_new = (x - x_prev) / dt_k if dt_k else np.zeros_like(x)
            st = dict(t=float(t_try), newton_iterations=int(res.iterations),
                      factorizations=int(res.factorizations),
                      failed_line_searches=int(res.failed_line_searches),
                      residual=float(res.residual_norm), cutbacks=cut, seconds=sec,
                      converged=bool(res.converged), message=res.message,
                      stable=res.stable, saddle_escapes=int(res.saddle_escapes),
                      energy_J=float(res.energy))
            if self_contact is not None:
                st["self_contact_pairs"] = n_pairs
                step_terms.append(problem_k.terms[len(problem.terms):])
            states.append(x)
            loads.append(t_try)
            stats.append(st)
            forces.append(f)
            pens.append(pen)
            for name, v in e.items():
                energies.setdefault(name, []).append(v)
            lam_prev, nrm_prev = _lagged_jit(jnp.asarray(x), t_try, mold, area, kappa,
                                             float(contact_gap_m), float(penalty_smoothing_m))
            # the flat start is not an equilibrium: extrapolate only between solved states
            x_pp, t_pp = (x_prev, t_prev) if states[:-1] else (None, 0.0)
            x_prev, v_prev, t_prev = x, v_new, t_try
            if abs(t_try - t_goal) < 1e-12:
                k_target += 1
                if bar is not None:
                    bar.update(1)
            if bar is not None:
                bar.set_postfix(stroke=f"{t_try * mold.stroke * 1e3:.1f}mm",
                                newton=res.iterations, cut=cut, refresh=False)
            if callback is not None:
                callback(len(states) - 1, x, st)
    except KeyboardInterrupt:
        status = "interrupted"
    except _StepFailed as exc:
        status = str(exc)
    finally:
        if bar is not None:
            bar.close()
    solve_s = time.perf_counter() - ts
    k = len(states)
    nb = len(mold.bodies)
    return DrapeResult(
        mesh=mesh, material=material, mold=mold, params=params, x0=x0,
        states=np.asarray(states).reshape(k, n, 3), loads=np.asarray(loads),
        stroke_m=np.asarray(loads) * mold.stroke, step_stats=stats,
        contact_force_N=np.asarray(forces).reshape(k, nb, 3),
        max_penetration_m=np.asarray(pens), energies={n_: np.asarray(v) for n_, v in
                                                      energies.items()},
        timings=dict(compile_s=compile_s, solve_s=solve_s,
                     total_s=time.perf_counter() - t_start),
        status=status, settings=settings, lagged=lagged, problem=problem,
        step_terms=step_terms)


class _StepFailed(Exception):
    pass


class _Refresh(Exception):
    """New self-contact pairs ``pairs`` came within reach at ``x``: restart there."""

    def __init__(self, x, pairs):
        super().__init__("refresh self-contact pairs")
        self.x, self.pairs = x, pairs


def _passes_through(x_old, x_new, sc) -> bool:
    """Whether x_new has more self-intersecting triangle pairs than x_old."""
    from jaxtex.metrics.intersections import self_intersections

    return (self_intersections(x_new, sc["tris"])["count"]
            > self_intersections(x_old, sc["tris"])["count"])


def _self_contact_term(pairs, sc):
    from jaxtex.sheet.self_contact import padded_pairs, self_contact_fn
    from jaxtex.solve.problem import ElementTerm

    conn, w = padded_pairs(pairs, sc["tris"])
    data = {"area": jnp.asarray(sc["area"][conn[:, 0]]),
            "thickness": jnp.full(len(w), sc["thickness"]), "w": jnp.asarray(w)}
    return ElementTerm(conn=jnp.asarray(conn), fn=self_contact_fn, data=data,
                       name="self_contact")


def _solve_step(problem, xs, params, load, sc, *, max_iter, callback, **kw):
    """One load step, :func:`newton_drape` on ``problem`` plus, when ``sc`` is given, the
    self-contact pairs found at the start; whenever a node has moved more than
    ``sc['refresh_m']`` since they were checked, they are searched again and, if new
    pairs came within reach, the solve restarts there with them; Newton steps that
    carry a node through a candidate triangle are rejected. Returns (StepResult with the
    iterations of all restarts, the Problem of the last solve, number of pairs)."""
    if sc is None:
        return newton_drape(problem, xs, params, load, max_iter=max_iter, callback=callback,
                            **kw), problem, 0
    from jaxtex.sheet.self_contact import candidate_pairs, crossings

    x_c, used = np.asarray(xs), 0
    pairs = candidate_pairs(x_c, sc["X"], sc["tris"], sc["reach_m"], sc["exclude_m"])
    while True:
        prob = problem.with_terms(_self_contact_term(pairs, sc))
        if used >= max_iter:
            return (StepResult(x_c, False, used, float("nan"), float("nan"),
                               "max_iter reached (self-contact pairs rebuilt)"), prob,
                    len(pairs))
        known = {tuple(p) for p in pairs.tolist()}
        state = {"ref": x_c, "done": 0}

        def cb(d, known=known, state=state):
            state["done"] = d["iteration"]
            if callback is not None:
                callback(d)
            if np.max(np.linalg.norm(d["x"] - state["ref"], axis=1)) > sc["refresh_m"]:
                new = candidate_pairs(d["x"], sc["X"], sc["tris"], sc["reach_m"],
                                      sc["exclude_m"])
                if not {tuple(p) for p in new.tolist()} <= known:
                    raise _Refresh(np.array(d["x"]), new)
                state["ref"] = np.array(d["x"])  # same pairs: keep the solve going

        try:
            res = newton_drape(prob, x_c, params, load, max_iter=max_iter - used,
                               callback=cb, admissible=lambda a, b, p=pairs:
                               crossings(a, b, p) == 0, **kw)
        except _Refresh as r:
            used += state["done"]
            # keep the old pairs too: fewer restarts (far pairs carry no energy)
            x_c, pairs = r.x, np.unique(np.vstack([pairs, r.pairs]), axis=0)
            continue
        return dataclasses.replace(res, iterations=res.iterations + used), prob, len(pairs)


def _fixed_mask(fixed_mask, mesh) -> np.ndarray | None:
    """drape()'s ``fixed_mask`` as an (n, 3) bool array (None: nothing held)."""
    if fixed_mask is None:
        return None
    if callable(fixed_mask):
        fixed_mask = fixed_mask(np.asarray(mesh.X))
    fm = np.asarray(fixed_mask)
    if fm.shape != (mesh.n_nodes, 3) or fm.dtype != bool:
        raise JaxtexError(f"fixed_mask must be a bool array of shape ({mesh.n_nodes}, 3) "
                          f"(mesh nodes x xyz), got {fm.dtype} {fm.shape}")
    return fm if fm.any() else None


# ----------------------------------------------------------------------------- adjoint


_MOSAIC_KEYS = ("n_tiles", "tile_fraction", "stiff_factor", "soft_factor")


def _mosaic_material(material, mesh, m: dict, tile_fraction=None, stiff_factor=None,
                     soft_factor=None):
    """``material`` with the mosaic ``m`` applied (values overridable for a VJP)."""
    from jaxtex.sheet.material import mosaic as apply_mosaic

    miss = [k for k in _MOSAIC_KEYS if k not in m]
    extra = [k for k in m if k not in _MOSAIC_KEYS + ("edge_m",)]
    if miss or extra:
        raise JaxtexError(f"mosaic needs keys {list(_MOSAIC_KEYS)} (+ optional edge_m), "
                          f"missing {miss}, unknown {extra}")
    return apply_mosaic(material, mesh, m["n_tiles"],
                        m["tile_fraction"] if tile_fraction is None else tile_fraction,
                        m["stiff_factor"] if stiff_factor is None else stiff_factor,
                        m["soft_factor"] if soft_factor is None else soft_factor,
                        m.get("edge_m"))


def _step_load(xkm1, xkm2, p, aux):
    """Load dict of step k as a function of the two previous states and the parameters
    (lagged contact data of x_{k-1}; BDF1 predictor xhat)."""
    from jaxtex.sheet.material import lumped_mass

    lam, nrm = _lagged(xkm1, aux["t_prev"], p["mold"], aux["area"], p["kappa"], p["gap"],
                       p["delta"])
    if aux["qs"]:
        c, xhat = aux["c_qs"], xkm1
    else:
        c = lumped_mass(aux["mesh"], p["material"]) / aux["dt"] ** 2
        v = (xkm1 - xkm2) / aux["dt_prev"] if aux["dt_prev"] else jnp.zeros_like(xkm1)
        xhat = xkm1 + aux["dt"] * v
    return {"t": aux["t"], "t_prev": aux["t_prev"], "x_prev": xkm1, "lam_prev": lam,
            "nrm_prev": nrm, "xhat": xhat, "c": c}


_step_load_jit = eqx.filter_jit(_step_load)


@eqx.filter_jit
def _step_vjp(problem, xk, xkm1, xkm2, p, aux, lam):
    """Cotangents (x_{k-1}, x_{k-2}, params) of lam . g_k, g_k = dPhi_k/dx at x_k."""
    def g(a, b, q):
        load = _step_load(a, b, q, aux)
        return jax.grad(lambda y: problem.energy(y, q, load))(xk)

    return jax.vjp(g, xkm1, xkm2, p)[1](lam)


def trajectory_adjoint(result: DrapeResult, loss_fn: Callable, params=None):
    """Gradient of ``loss_fn(states (k, n, 3) jnp, params) -> scalar`` through the drape.

    Implicit adjoint over every accepted step (module docstring); ``result`` must come
    from :func:`drape` with ``keep_lagged=True``. Returns (value, d loss / d params) with
    the gradient a pytree like ``result.params`` (material, mold, mu, ...).

    The lagged friction data (normal forces and normals of the previous state) are
    treated as functions of the previous state, so friction couples the steps too.
    """
    from jaxtex.solve.linsolve import solve_hessian
    from jaxtex.solve.newton import hessian_matrix

    if not result.lagged or len(result.lagged) != len(result.states):
        raise JaxtexError("trajectory_adjoint needs a result of drape(..., keep_lagged=True)")
    params = result.params if params is None else params
    problem = result.problem
    mold_area = node_areas(result.mesh)
    qs = result.settings["quasi_static"]
    K = len(result.states)
    X = [jnp.asarray(result.x0)] + [jnp.asarray(s) for s in result.states]  # X[k], k=0..K
    states = jnp.stack(X[1:])
    c_qs = (jnp.full(result.mesh.n_nodes, result.settings["qs_c_N_per_m"]) if qs else None)

    def aux_of(k):
        lg = result.lagged[k - 1]
        return {"t": jnp.asarray(lg["t"]), "t_prev": jnp.asarray(lg["t_prev"]),
                "area": mold_area, "c_qs": c_qs, "mesh": result.mesh, "qs": qs,
                "dt": None if qs else float(lg["dt"]),
                "dt_prev": (float(result.lagged[k - 2]["dt"]) if (k >= 2 and not qs)
                            else None)}

    value, dL = jax.value_and_grad(loss_fn, argnums=(0, 1))(states, params)
    dL_dx, dL_dp = dL
    w_next = [jnp.zeros_like(X[0]) for _ in range(K + 3)]  # accumulated -(dg_j/dx_k)^T lam
    grad_p = dL_dp
    for k in range(K, 0, -1):
        xkm2 = X[k - 2] if k >= 2 else X[0]
        aux = aux_of(k)
        load = _step_load_jit(X[k - 1], xkm2, params, aux)
        problem = result.step_problem(k - 1)
        Hk, red = hessian_matrix(problem, X[k], params, load, project=False,
                                 fixed_mask=problem.fixed_mask)
        rhs = np.asarray(dL_dx[k - 1] + w_next[k]).reshape(-1)[red.free_dofs]
        lam_k = solve_hessian(Hk, red, rhs)
        lam_full = np.zeros(X[k].size)
        lam_full[red.free_dofs] = lam_k
        lam_full = jnp.asarray(lam_full.reshape(X[k].shape))
        c1, c2, cp = _step_vjp(problem, X[k], X[k - 1], xkm2, params, aux, lam_full)
        w_next[k - 1] = w_next[k - 1] - c1
        if k >= 2:
            w_next[k - 2] = w_next[k - 2] - c2
        grad_p = jax.tree_util.tree_map(lambda a, b: a - b, grad_p, cp)
    return float(value), grad_p


def drape_value_and_grad(loss_fn: Callable, fabric_or_stiffness, mold: Mold | str = "punch_die",
                         *, wrt=("A", "D", "cut_angle", "mu"), **drape_kw):
    """Run :func:`drape` and return (loss, grads, result).

    ``loss_fn(states (k, n, 3), params) -> scalar`` (jnp). ``grads`` dict: ``A`` and ``D``
    as entries (a1111, a2222, a1212, a1122 in the loss unit per N/m; d11, d22, d1212 per
    N*m) of the uniform stiffness, ``cut_angle`` per degree, ``mu`` (pass ``friction=True``
    to get it at mu = 0), ``fabric`` (a FabricSpec-shaped pytree, chained through
    the homogenisation) when a FabricSpec or preset name was given, and ``mosaic``
    (tile_fraction, stiff_factor, soft_factor) when ``mosaic=`` was passed.
    """
    res = drape(fabric_or_stiffness, mold, keep_lagged=True, **drape_kw)
    if not res.completed:
        raise JaxtexError(f"drape did not complete ({res.status}); no gradient")
    value, gp = trajectory_adjoint(res, loss_fn)
    out = {}
    m = drape_kw.get("mosaic")
    if m is None:
        gA = np.asarray(jnp.sum(gp["material"].A, axis=0))
        gD = np.asarray(jnp.sum(gp["material"].D, axis=0))
    else:
        # chain through the mosaic: per-element A_e = fac_e(layout) * A
        mat = res.material
        t_el = mat.A.shape[0]
        A0 = jnp.asarray(res.settings["A_voigt_N_per_m"])
        D0 = jnp.asarray(res.settings["D_voigt_N_m"])

        def build(A, D, tf, sf, lf):
            base = eqx.tree_at(lambda q: (q.A, q.D), mat,
                               (jnp.broadcast_to(A, (t_el, 3, 3)),
                                jnp.broadcast_to(D, (t_el, 3, 3))))
            mm = _mosaic_material(base, res.mesh, m, tf, sf, lf)
            return mm.A, mm.D

        args = (A0, D0) + tuple(jnp.asarray(float(m[k])) for k in _MOSAIC_KEYS[1:])
        _, vjp = jax.vjp(build, *args)
        gA_, gD_, gtf, gsf, glf = vjp((gp["material"].A, gp["material"].D))
        gA, gD = np.asarray(gA_), np.asarray(gD_)
        out["mosaic"] = {"tile_fraction": float(gtf), "stiff_factor": float(gsf),
                         "soft_factor": float(glf)}
    if "A" in wrt:
        out["A"] = {"a1111": float(gA[0, 0]), "a2222": float(gA[1, 1]),
                    "a1212": float(gA[2, 2]), "a1122": float(gA[0, 1] + gA[1, 0])}
        out["A_voigt"] = gA
    if "D" in wrt:
        out["D"] = {"d11": float(gD[0, 0]), "d22": float(gD[1, 1]), "d1212": float(gD[2, 2]),
                    "d1122": float(gD[0, 1] + gD[1, 0])}
        out["D_voigt"] = gD
    if "cut_angle" in wrt:
        out["cut_angle"] = float(gp["material"].cut_angle_rad) * math.pi / 180.0
    if "mu" in wrt:
        out["mu"] = float(gp["mu"])
    _, spec = resolve_stiffness(fabric_or_stiffness) if not isinstance(
        fabric_or_stiffness, (dict, Stiffness)) else (None, None)
    if spec is not None and "fabric" in wrt:
        from jaxtex.sheet.material import tensor_to_voigt
        from jaxtex.unitcell import homogenize

        def voigts(f):
            h = homogenize(f)
            return tensor_to_voigt(h.A), tensor_to_voigt(h.D)

        _, vjp = jax.vjp(voigts, spec)
        out["fabric"] = vjp((jnp.asarray(gA), jnp.asarray(gD)))[0]
    return value, out, res
