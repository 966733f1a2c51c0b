r"""Shear-frame (picture-frame) test: kinematics, fast path, and the 3-D sheet simulation.

**Kinematics** (frame of pin-to-pin side L, crosshead travel d along the diagonal, yarns
parallel to the bars): the half angle theta between a bar and the pulled diagonal obeys
cos(theta) = (sqrt(2) L + d) / (2 L); the shear angle gamma = pi/2 - 2 theta (0 square).
dgamma/dd = 1 / (L sin theta). Cao et al. 2008 normalisation: bar force
F_s = F / (2 cos theta), normalised shear force F_norm = F_s L / L_f^2 (L_f the side of
the sheared fabric square); for an energy W(gamma) per area, F = L_f^2 C dgamma/dd with
C = dW/dgamma, and F_norm = C / cos(gamma) (independent of L and L_f).

**Two paths** (the multiscale hand-over):

* :func:`shear_frame_fast` — homogeneous pure shear, no wrinkles: the unit cell's shear
  law (:mod:`jaxtex.unitcell.shear`) through the energy method. Exact for the model as
  long as the flat sheet is stable; microseconds, differentiable: used for calibration,
  for the Cao 2008 validation and for predictions of the normalised shear force.
* :func:`shear_frame` — the clamped specimen as a 3-D sheet (H2's membrane + CR bending
  energies, with the membrane's linear a1212 term replaced by the unit-cell law per
  triangle, :func:`jaxtex.sheet.shear_law.shear_law_term`); all nodes on the four clamped
  edges follow the rigid-bar kinematics x = F(gamma) X (positions only unless the clamps'
  rotation is held, below); interior free in 3-D with a small seeded
  out-of-plane imperfection; quasi-static Newton steps to ``gamma_max``. Output: force from
  the reaction forces (virtual power of the boundary gradient, equal to dE/dd at
  equilibrium), shear angle, out-of-plane amplitude; stages: onset of instability from the
  loss of positive definiteness of the flat state's tangent stiffness (smallest eigenvalue
  of the sparse Hessian's out-of-plane block, root bracketed on the steps and bisected)
  and, as a
  cross-check, from the jump of the amplitude growth rate of the imperfect path; the
  post-buckling plateau after it. Used for wrinkles, onset and post-buckling.

**What delays wrinkling in a real picture frame** (switchable, each the model above at
its nominal value). A tension-free sheet whose edges hold positions only buckles at once:
the flat state's critical shear stress is that of a plate, k_s pi^2 D / L^2 (k_s = 9.34
simply supported, 14.71 clamped square), 0.02 N/m for sample B (D = 3.5e-5 N*m, L =
0.4 m), reached at 0.006 deg (a1212 = 188 N/m). A real frame adds:

(a) *clamped edges in bending* (``FrameClamping.rotation_stiffness_N``, N*m per m of
    edge per rad): the bars' clamps hold the fabric's rotation about the bar, a
    rotational spring on the slope across each edge (:func:`edge_rotation_term`); 0 is
    the present model (positions held: simply supported in bending),
    :func:`clamped_rotation_stiffness` clamped. It raises k_s from 9.34 to 14.71 (x1.6 on
    an onset of hundredths of a degree): no pre-buckling stage by itself.
(b) *yarn tension from clamping* (``FrameClamping.pretension_N_per_m``, N per m of
    width, warp and weft): the fabric is clamped stretched, cut smaller than the frame by
    the stretch that gives the tension N0 (:func:`pretension_stretch`); 0 is the present
    model. The frame's trellising keeps bar-parallel yarns at constant length, so N0
    does no work in pure shear (the flat curve is unchanged, tested), but it stiffens
    every out-of-plane mode (geometric stiffness N0 |k|^2): the sheet stays flat, with
    the yarns in tension, while the compressive principal stress of tension plus shear
    stays tensile, tau(gamma) < ~N0 (1 - sin gamma) (the tension-field limit, tested for
    a membrane; bending adds the plate's k_s pi^2 D / L^2). This is the pre-buckling stage.
(c) *imperfections* (``imperfection`` amplitude, default 1e-4 L): by default a
    perturbation of the initial positions of a flat fabric (the present model: it picks
    the branch, and a stable tensioned state pulls it out, so it does not move the
    onset); with ``stress_free_imperfection=True`` the fabric's own rest shape (bending
    measured from it, :func:`rest_shape_bending_term`), amplified as the onset nears
    unless a tension pulls it flat. Imperfections round the bifurcation off and bring the
    visible onset (the amplitude reaching a fixed size, e.g. 1 mm) forward, never later
    (``onset_gamma_growth_rad``, amplitude 10x the seed, is relative to the seed).

Stages (``stages``): ``pre_buckling`` (flat, on the homogeneous path) up to the onset;
``post_buckling`` (wrinkled: the wrinkles relieve part of the shear, the force falls
below the homogeneous path with a lower slope, the plateau) up to the law's locking
angle; ``locking`` (the law's lateral yarn contact stiffens it again). The 3-D path is a
host Newton solve, not traced: its terms are chosen on the host (the clamp term is left
out at k = 0 so the nominal model stays bit-identical), the fast path is untouched.

**Not modelled**: through-thickness compaction of touching wrinkles and the final
stiffening it causes (a known sim-to-real gap); every result says so in ``not_modelled``.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import equinox as eqx
import jax.numpy as jnp
import numpy as np

from jaxtex.errors import JaxtexError, require_positive
from jaxtex.solve.newton import energy_and_grad
from jaxtex.unitcell import shear as sl

NOT_MODELLED = ["compaction", "clamp_slip", "misalignment", "rate_effects", "hysteresis"]
DEFAULT_FRAME_SIDE = 0.400


# ------------------------------------------------------------------ kinematics


def shear_angle(travel, frame_side):
    """gamma (rad) of a picture frame of pin-to-pin side L (m) at crosshead travel d (m)."""
    c = (math.sqrt(2.0) * frame_side + travel) / (2.0 * frame_side)
    return 0.5 * jnp.pi - 2.0 * jnp.arccos(c)


def travel_of_angle(gamma, frame_side):
    """Inverse of :func:`shear_angle`: d = 2 L cos(pi/4 - gamma/2) - sqrt(2) L (m)."""
    return 2.0 * frame_side * jnp.cos(0.25 * jnp.pi - 0.5 * gamma) - math.sqrt(2.0) * frame_side


def dgamma_dtravel(gamma, frame_side):
    """dgamma/dd = 1 / (L sin theta), theta = pi/4 - gamma/2 (1/m)."""
    return 1.0 / (frame_side * jnp.sin(0.25 * jnp.pi - 0.5 * gamma))


def normalise(force, travel, frame_side, fabric_side):
    """Cao 2008: F_norm = F / (2 cos theta) * L / L_f^2 (N/m)."""
    c = (math.sqrt(2.0) * frame_side + travel) / (2.0 * frame_side)
    return force / (2.0 * c) * frame_side / fabric_side**2


def denormalise(f_norm, gamma, frame_side, fabric_side):
    """Crosshead force F (N) of a normalised shear force F_norm (N/m) at angle gamma."""
    c = jnp.cos(0.25 * jnp.pi - 0.5 * gamma)
    return f_norm * 2.0 * c * fabric_side**2 / frame_side


def deformation_gradient(gamma):
    """In-plane F(gamma) of the frame (2x2): e1 -> (cos g/2, sin g/2), e2 -> (sin, cos)."""
    c, s = jnp.cos(0.5 * gamma), jnp.sin(0.5 * gamma)
    return jnp.array([[c, s], [s, c]])


def _frame_F(g):
    c, s = math.cos(0.5 * g), math.sin(0.5 * g)
    return np.array([[c, s], [s, c]])


def _frame_dF(g):
    c, s = math.cos(0.5 * g), math.sin(0.5 * g)
    return 0.5 * np.array([[-s, c], [c, -s]])


def _check_frame(frame_side, fabric_side):
    require_positive("frame_side", frame_side, "m")
    require_positive("fabric_side", fabric_side, "m")
    if fabric_side > frame_side * (1 + 1e-9):
        raise JaxtexError(f"fabric_side {fabric_side!r} m exceeds frame_side {frame_side!r} m")


# ------------------------------------------------------------------ fast path


def fast_force(law: sl.ShearLaw, travel, frame_side=DEFAULT_FRAME_SIDE, fabric_side=None):
    """Crosshead force F(d) (N) of homogeneous pure shear (energy method, no wrinkles).

    F = L_f^2 C(gamma(d)) dgamma/dd. Pure JAX (jit/grad/vmap-safe), no validation.
    """
    lf = frame_side if fabric_side is None else fabric_side
    g = shear_angle(travel, frame_side)
    return lf**2 * sl.torque(law, g) * dgamma_dtravel(g, frame_side)


@dataclass
class FastResult:
    """Homogeneous (fast-path) picture-frame curve (host arrays, SI)."""

    travel_m: np.ndarray
    gamma_rad: np.ndarray
    force_N: np.ndarray
    normalised_N_per_m: np.ndarray
    locking_angle_rad: float
    path: str = "fast (homogeneous, energy method, no wrinkling)"
    not_modelled: list = field(default_factory=lambda: list(NOT_MODELLED))


def shear_frame_fast(law: sl.ShearLaw, *, frame_side=DEFAULT_FRAME_SIDE, fabric_side=None,
                     gamma_max_deg=55.0, n=111) -> FastResult:
    """Fast-path curve from gamma = 0 to ``gamma_max_deg`` at ``n`` points."""
    lf = frame_side if fabric_side is None else fabric_side
    _check_frame(frame_side, lf)
    if not (0.0 < float(gamma_max_deg) < 89.0):
        raise JaxtexError(f"gamma_max_deg = {gamma_max_deg!r}, expected a value in (0, 89)")
    g = jnp.linspace(0.0, math.radians(gamma_max_deg), int(n))
    d = travel_of_angle(g, frame_side)
    f = fast_force(law, d, frame_side, lf)
    return FastResult(np.asarray(d), np.asarray(g), np.asarray(f),
                      np.asarray(sl.normalised_force(law, g)), float(sl.locking_angle(law)))


# ------------------------------------------------------------------ sheet simulation


class FrameClamping(eqx.Module):
    """What the clamps of a real picture frame add to the pin-jointed bars (SI; module
    docstring, "What delays wrinkling"). Every field reduces to the present model at 0.

    ``rotation_stiffness_N``: rotational stiffness k of the clamps per unit edge length
    (N*m of moment per m of edge per rad = N): moment m = k dz/dn at the clamped edge.
    0 (default): the edges hold positions only (simply supported in bending); k -> inf
    clamped (see :func:`clamped_rotation_stiffness`).
    ``pretension_N_per_m``: yarn tension N0 (N per m of fabric width, the same in warp and
    weft) left in the specimen by clamping it stretched: the fabric square is cut smaller
    than the frame by the stretch that gives N0 (see :func:`pretension_stretch`).
    """

    rotation_stiffness_N: float = 0.0
    pretension_N_per_m: float = 0.0


def clamped_rotation_stiffness(props: SheetProperties, element_m: float,
                               factor: float = 1e3) -> float:
    """A rotational clamp stiffness k (N) that is clamped for practical purposes:
    ``factor`` x max(d11, d22) / h. The edge rotation it leaves is ~ (D / L) / k of the
    simply supported one, h / (factor L) (1e-5 at 12 elements per side)."""
    require_positive("element_m", element_m, "m")
    return float(factor) * max(float(props.d11), float(props.d22)) / float(element_m)


def pretension_stretch(props: SheetProperties, tension_N_per_m) -> np.ndarray:
    """Stretches (lambda_warp, lambda_weft) (-) that give the yarn tension N0 (N/m) in both
    directions: the membrane's second Piola-Kirchhoff stress S = A E of the equibiaxial
    Green strain E (solve [[a1111, a1122], [a1122, a2222]] E = [N0, N0]), lambda =
    sqrt(1 + 2 E). N0 = 0 gives exactly (1, 1)."""
    n0 = float(tension_N_per_m)
    if not math.isfinite(n0) or n0 < 0:
        raise JaxtexError(f"pretension_N_per_m = {tension_N_per_m!r}, expected a finite "
                          f"value >= 0 (N/m)")
    A = np.array([[props.a1111, props.a1122], [props.a1122, props.a2222]], float)
    E = np.linalg.solve(A, np.array([n0, n0]))
    if np.any(1.0 + 2.0 * E <= 0):
        raise JaxtexError(f"pretension_N_per_m = {n0!r} N/m gives a non-positive stretch")
    return np.sqrt(1.0 + 2.0 * E)


def edge_rotation_term(X, edge_nodes, inward_normals, lengths, h):
    """Rotational spring on the slope of the sheet across a clamped edge (an
    :class:`~jaxtex.solve.problem.ElementTerm`, params key ``"clamp_rotation_N"``).

    For each edge node b (reference position X_b, (2,)) with inward unit normal n: the nodes
    i1, i2 at X_b + h n and X_b + 2 h n (they must exist in ``X`` (n, 2) within h / 100:
    a structured mesh); the slope dz/dn = (-3 z_b + 4 z_1 - z_2) / (2 h) (one-sided, second
    order: exact for a quadratic profile, so a clamped span is not shortened by h); the
    energy 1/2 k l_b (dz/dn)^2 (J) with ``lengths`` l_b (m) the edge length each node
    carries and k = ``params["clamp_rotation_N"]`` (N). Quadratic in z: small rotations,
    slopes in reference coordinates (the clamp holds the fabric's rotation about the bar).
    """
    from scipy.spatial import cKDTree

    from jaxtex.solve.problem import ElementTerm

    X = np.asarray(X, float)
    b = np.asarray(edge_nodes, int)
    nrm = np.asarray(inward_normals, float)
    tree = cKDTree(X)
    conn = [b]
    for m in (1, 2):
        dist, idx = tree.query(X[b] + m * h * nrm)
        if np.max(dist) > 1e-2 * h:
            raise JaxtexError(f"edge_rotation_term: no mesh node {m} element(s) inside "
                              f"the clamped edge (structured mesh with element {h!r} m "
                              f"expected)")
        conn.append(idx)
    data = {"length": jnp.asarray(lengths, float), "h": jnp.full(b.shape, float(h))}
    return ElementTerm(conn=jnp.asarray(np.stack(conn, axis=1)), fn=_edge_rotation_fn,
                       data=data, name="clamp_rotation", constant_hessian=True)


def rest_shape_bending_term(mesh, z_rest):
    """The sheet's bending term measured from a stress-free out-of-plane rest shape
    ``z_rest`` (n,) m: energy of the curvature change x -> x - (0, 0, z_rest), i.e. the
    quadratic bending energy of ``jaxtex.sheet.energy.bending_term`` (which vanishes for
    affine maps) evaluated at x - x_rest. Membrane strains stay measured from the flat
    reference (the seed's slopes ~ 1e-3 change the rest lengths by ~ 1e-6). z_rest = 0 is
    the flat sheet."""
    from jaxtex.solve.problem import ElementTerm

    conn = np.asarray(mesh.bend_conn)
    rest = np.zeros(conn.shape + (3,))
    rest[..., 2] = np.asarray(z_rest, float)[conn]
    d = dict(eid=jnp.arange(mesh.n_tris), G=mesh.bend_G, area=mesh.area,
             rest=jnp.asarray(rest))
    return ElementTerm(conn=mesh.bend_conn, fn=_rest_bending_fn, data=d,
                       name="bending_rest_shape", psd_hessian=_rest_bending_hessian,
                       constant_hessian=True)


def _rest_bending_parts(d, params):
    from jaxtex.sheet.energy import element_angle, material_of
    from jaxtex.sheet.membrane import rotation

    mat = material_of(params)
    return mat.D[d["eid"]], rotation(element_angle(mat, d["eid"]))


def _rest_bending_fn(xl, d, params, load):
    from jaxtex.sheet.bending import bending_element_energy

    D, R = _rest_bending_parts(d, params)
    return bending_element_energy(xl - d["rest"], d["G"], d["area"], D, R)


def _rest_bending_hessian(xl, d, params, load):
    from jaxtex.sheet.bending import bending_element_matrix

    D, R = _rest_bending_parts(d, params)
    return jnp.kron(bending_element_matrix(d["G"], d["area"], D, R), jnp.eye(3))


def _edge_rotation_fn(xl, d, params, load):
    """1/2 k l (dz/dn)^2 of one clamped edge node (J)."""
    z = xl[:, 2]
    slope = (-3.0 * z[0] + 4.0 * z[1] - z[2]) / (2.0 * d["h"])
    return 0.5 * params["clamp_rotation_N"] * d["length"] * slope**2


@dataclass
class SheetProperties:
    """Effective sheet data for the 3-D simulation besides the shear law (SI)."""

    a1111: float
    a2222: float
    a1122: float
    d11: float
    d22: float
    areal_density: float


@dataclass
class ShearFrameResult:
    """Outcome of :func:`shear_frame` (host data, SI)."""

    travel_m: np.ndarray
    gamma_rad: np.ndarray
    force_N: np.ndarray
    normalised_N_per_m: np.ndarray
    amplitude_m: np.ndarray            # max |z| of the specimen at each step
    min_eig_flat: np.ndarray           # smallest eigenvalue of the flat-state Hessian
    onset_gamma_rad: float | None      # loss of positive definiteness of the flat state
    onset_travel_m: float | None
    onset_gamma_growth_rad: float | None   # amplitude growth-rate jump (imperfect path)
    stages: list                       # [(name, gamma_from, gamma_to)]
    states: dict                       # step index -> node positions (n,3)
    mesh: object = None
    fast_force_N: np.ndarray | None = None
    newton_iterations: int = 0
    unconverged_steps: int = 0         # steps taken without Newton reaching newton_rtol
    max_residual_N: float = 0.0        # the largest free-DOF force left at a taken step
    seconds: float = 0.0
    clamping: dict = field(default_factory=dict)   # FrameClamping's fields (SI)
    locking_angle_rad: float | None = None          # the law's locking angle
    imperfection: dict = field(default_factory=dict)  # amplitude_m, seed, stress_free
    path: str = "sheet (3-D membrane + bending, seeded imperfection)"
    not_modelled: list = field(default_factory=lambda: list(NOT_MODELLED))

    def summary(self) -> dict:
        deg = math.degrees
        return {
            "path": self.path,
            "gamma_max_deg": deg(float(self.gamma_rad[-1])),
            "force_max_N": float(np.max(self.force_N)),
            "onset_gamma_deg": None if self.onset_gamma_rad is None else deg(self.onset_gamma_rad),
            "onset_travel_m": self.onset_travel_m,
            "onset_gamma_growth_deg": (None if self.onset_gamma_growth_rad is None
                                       else deg(self.onset_gamma_growth_rad)),
            "amplitude_max_m": float(np.max(self.amplitude_m)),
            "stages": [{"stage": s, "gamma_from_deg": deg(a), "gamma_to_deg": deg(b)}
                       for s, a, b in self.stages],
            "locking_angle_deg": (None if self.locking_angle_rad is None
                                  else deg(self.locking_angle_rad)),
            "clamping": dict(self.clamping),
            "imperfection": dict(self.imperfection),
            "newton_iterations": self.newton_iterations,
            "unconverged_steps": self.unconverged_steps,
            "max_residual_N": self.max_residual_N,
            "seconds": self.seconds,
            "not_modelled": self.not_modelled,
        }


def _imperfection(X, side, amplitude, seed):
    """Smooth random out-of-plane seed (m) on the frame's grid X (n, 2) of side ``side``
    (m), vanishing on the clamped edges."""
    X = np.asarray(X)
    u = (X[:, 0] / side + 0.5)
    v = (X[:, 1] / side + 0.5)
    rng = np.random.default_rng(seed)
    z = np.zeros(X.shape[0])
    for m in range(1, 5):
        for n in range(1, 5):
            z += rng.normal() / (m * n) * np.sin(m * np.pi * u) * np.sin(n * np.pi * v)
    return amplitude * z / max(np.max(np.abs(z)), 1e-30)


def shear_frame(law: sl.ShearLaw, props: SheetProperties, *, frame_side=DEFAULT_FRAME_SIDE,
                element_m=None, gamma_max_deg=55.0, n_steps=11, imperfection=None, seed=0,
                out_of_plane=True, keep_states=(), eig_check=True, newton_rtol=1e-6,
                clamping: FrameClamping | None = None, stress_free_imperfection=False,
                mosaic: dict | None = None, newton_max_iter: int = 30,
                verbose=False) -> ShearFrameResult:
    """Simulate the clamped specimen in the frame as a 3-D sheet (module docstring).

    ``law``: unit-cell shear law; ``props``: the other sheet properties; the specimen is
    the frame square (side ``frame_side``, pinned corners, all edge nodes on the bars).
    ``element_m`` default side/12 (H2's uniform-diagonal 12x12 grid, 288 triangles);
    ``imperfection`` default 1e-4 * side (m), the amplitude of a smooth random seed
    (``seed``). ``out_of_plane=False`` fixes z (no wrinkling: the pure-shear reference).
    ``keep_states``: step indices whose node positions are returned. Newton converges to
    ``newton_rtol`` of the step's initial residual (or 1e-9 N), in at most 6 projected
    and ``newton_max_iter`` full iterations per pass. ``clamping``: the clamps'
    rotational stiffness and pretension (:class:`FrameClamping`; default none of either,
    the pin-jointed, position-only boundary). The edge nodes follow x = F(gamma) Xf with Xf
    the frame's grid (the pretensioned fabric stretched onto it).
    ``stress_free_imperfection``: False (default, the present model): the seed is a
    perturbation of the initial positions of a flat fabric (it selects the branch; a
    stable flat state pulls it out); True: the seed is the fabric's own stress-free shape
    (bending measured from it, :func:`rest_shape_bending_term`), amplified as the onset
    nears where nothing pulls it flat (a tension-free sheet: a smooth, imperfect
    bifurcation); a pretension pulls it flat as well (N0 k^2 >> D k^4 at its wavelengths).
    ``mosaic``: stiff square inclusions in the specimen, the keys of
    :func:`jaxtex.sheet.material.mosaic_material` (n_tiles, tile_fraction, stiff_factor,
    soft_factor); A, D and the shear law scaled per element; None: the uniform fabric.
    """
    from jaxtex.solve.loadstep import step_loads
    from jaxtex.solve.newton import NewtonOptions, minimize
    from jaxtex.solve.results import RESULTS

    L = float(frame_side)
    if not (0.0 < float(gamma_max_deg) < 80.0):
        raise JaxtexError(f"gamma_max_deg = {gamma_max_deg!r}, expected a value in (0, 80)")
    if int(n_steps) < 2:
        raise JaxtexError(f"n_steps = {n_steps!r}, expected an integer >= 2")
    t0 = time.perf_counter()
    problem, params, mesh, X, bnd = _sheet_problem(law, props, L, element_m, clamping,
                                                   mosaic)
    lock = float(sl.locking_angle(law))
    fixed = np.zeros((mesh.n_nodes, 3), bool)
    fixed[bnd] = True
    if not out_of_plane:
        fixed[:, 2] = True
    amp0 = 1e-4 * L if imperfection is None else float(imperfection)
    z0 = _imperfection(X, L, amp0, seed) if out_of_plane else np.zeros(mesh.n_nodes)
    if stress_free_imperfection and out_of_plane:
        problem = eqx.tree_at(
            lambda p: p.terms, problem,
            tuple(rest_shape_bending_term(mesh, z0) if t.name == "bending" else t
                  for t in problem.terms))
    x = np.concatenate([X, z0[:, None]], axis=1)
    opts_descend = NewtonOptions(rtol=newton_rtol, atol=1e-9, max_iter=6, project=True)
    opts = NewtonOptions(rtol=newton_rtol, atol=1e-9, max_iter=int(newton_max_iter),
                         project=False)
    gammas = np.linspace(0.0, math.radians(gamma_max_deg), int(n_steps) + 1)
    forces, amps, eigs, its, states = [0.0], [float(np.max(np.abs(z0)))], [], 0, {}
    zfree = np.zeros((mesh.n_nodes, 3), bool)
    zfree[:, 2] = True
    zfree[bnd] = False
    fixed_in_plane = ~zfree

    def flat_min_eig(g, vector=False):
        return _flat_min_eig(problem, params, X, fixed_in_plane, g, vector)

    eig_check = eig_check and out_of_plane
    if eig_check:
        eigs.append(flat_min_eig(0.0))
    st = {"x": x, "Fprev": np.eye(2), "k": 1, "its": 0, "unconverged": 0,
          "residual": 0.0}

    def attempt(t_prev, t_try, final):
        k = st["k"]
        g = gammas[k]
        Fk = _frame_F(g)
        # predictor: map the in-plane state homogeneously to the new frame position
        x = st["x"]
        xy = x[:, :2] @ np.linalg.solve(st["Fprev"], np.eye(2)).T @ Fk.T
        x = np.concatenate([xy, x[:, 2:]], axis=1)
        x[bnd, :2] = X[bnd] @ Fk.T
        x[bnd, 2] = 0.0
        wrinkled = amps[-1] >= 10.0 * max(amp0, 1e-300)
        need_eig = eig_check and (len(eigs) < 2 or min(eigs) > 0)
        if out_of_plane and (need_eig or not wrinkled):
            lam, phi = flat_min_eig(g, vector=True)
            if need_eig:
                # only the first loss of positive definiteness matters: stop after it
                eigs.append(lam)
            if lam < 0 and not wrinkled:
                # branch switching: once the flat state is unstable, add its buckling mode
                # with the amplitude that minimises the energy along it (a 1-D search),
                # instead of letting Newton grow the tiny seed over many iterations
                x = _mode_search(problem, params, x, phi, L)
        # projected Newton first while (nearly) flat (it descends away from the unstable
        # flat state), then full Newton (quadratic convergence at the stable wrinkled
        # state); once wrinkled, full Newton directly with the projected pass as rescue
        first = opts_descend if not wrinkled else opts
        res = minimize(problem, x, params, fixed_mask=fixed, options=first)
        st["its"] += res.iterations
        if not res.converged and first is opts:
            res = minimize(problem, res.x, params, fixed_mask=fixed, options=opts_descend)
            st["its"] += res.iterations
        if not res.converged:
            res = minimize(problem, res.x, params, fixed_mask=fixed, options=opts)
            st["its"] += res.iterations
        # a step Newton does not converge is still taken (the branch search goes on from
        # it) when its energy is finite; the result counts such steps
        st["unconverged"] += not res.converged
        st["residual"] = max(st["residual"], float(res.residual_norm))
        return bool(res.converged or np.isfinite(res.energy)), (res, Fk)

    def accept(t_prev, t_try, payload, cut, reached):
        res, Fk = payload
        k, g = st["k"], gammas[st["k"]]
        x = np.asarray(res.x)
        st.update(x=x, Fprev=Fk, k=k + 1)
        # reaction forces: the gradient at the clamped nodes dotted with the boundary
        # velocity dx_b/dd = (dF/dgamma X) dgamma/dd
        grad = np.asarray(_energy_grad(problem, jnp.asarray(x), params))
        vb = X[bnd] @ _frame_dF(g).T
        dE_dg = float(np.sum(grad[bnd, :2] * vb))
        forces.append(dE_dg / (L * math.sin(0.25 * math.pi - 0.5 * g)))
        amps.append(float(np.max(np.abs(x[:, 2]))))
        if k in keep_states:
            states[k] = x.copy()
        if verbose:
            print(f"  step {k}: gamma={math.degrees(g):5.1f} deg F={forces[-1]:.4g} N "
                  f"amp={amps[-1]:.3e} m its={res.iterations}")

    # fixed shear steps with branch switching (no cut-back): solve/loadstep.py's stepper
    code, failed = step_loads(list(gammas[1:]), attempt, accept, max_cutbacks=0)
    if code == RESULTS.interrupted:
        raise KeyboardInterrupt
    if code != RESULTS.successful:
        raise JaxtexError(f"shear_frame: Newton failed at gamma = "
                          f"{math.degrees(gammas[st['k']]):.1f} deg"
                          + (f" ({failed[0].message})" if failed else ""))
    x, its = st["x"], st["its"]
    states.setdefault(len(gammas) - 1, x.copy())
    d = np.asarray(travel_of_angle(jnp.asarray(gammas), L))
    forces = np.asarray(forces)
    amps = np.asarray(amps)
    eigs = np.asarray(eigs)
    onset = (_refine_root(flat_min_eig, gammas[:eigs.size], list(eigs), n_bisect=8)
             if eigs.size else None)
    onset_growth = _growth_onset(gammas, amps) if out_of_plane else None
    gm = float(gammas[-1])
    ref = onset if onset is not None else onset_growth
    stages = _stages(ref, lock, gm)
    lf = L / math.sqrt(float(np.prod(pretension_stretch(props, _clamp(clamping)
                                                        .pretension_N_per_m))))
    return ShearFrameResult(
        travel_m=d, gamma_rad=gammas, force_N=forces,
        normalised_N_per_m=np.asarray(normalise(forces, d, L, L)), amplitude_m=amps,
        min_eig_flat=eigs, onset_gamma_rad=onset,
        onset_travel_m=None if onset is None else float(travel_of_angle(onset, L)),
        onset_gamma_growth_rad=onset_growth, stages=stages, states=states, mesh=mesh,
        fast_force_N=np.asarray(fast_force(law, jnp.asarray(d), L, lf)),
        newton_iterations=its, unconverged_steps=int(st["unconverged"]),
        max_residual_N=st["residual"],
        seconds=time.perf_counter() - t0,
        clamping={"rotation_stiffness_N": float(_clamp(clamping).rotation_stiffness_N),
                  "pretension_N_per_m": float(_clamp(clamping).pretension_N_per_m)},
        locking_angle_rad=lock,
        imperfection={"amplitude_m": amp0 if out_of_plane else 0.0, "seed": int(seed),
                      "stress_free": bool(stress_free_imperfection and out_of_plane)})


def _mode_search(problem, params, x, phi, L):
    """x + a phi with a minimising the energy on a grid of amplitudes up to L/20 (sign
    of the seed first), phi (n,) normalised to max |phi| = 1."""
    phi = phi / max(np.max(np.abs(phi)), 1e-300)
    if np.dot(phi, x[:, 2]) < 0:
        phi = -phi
    best_a, best_e = 0.0, float(_energy(problem, jnp.asarray(x), params))
    for a in L * np.array([1e-3, 2e-3, 4e-3, 8e-3, 1.6e-2, 3.2e-2, 5e-2]):
        y = x.copy()
        y[:, 2] += a * phi
        e = float(_energy(problem, jnp.asarray(y), params))
        if e < best_e:
            best_a, best_e = a, e
    y = x.copy()
    y[:, 2] += best_a * phi
    return y


@eqx.filter_jit
def _energy(problem, x, params):
    return problem.energy(x, params, None)


def _flat_min_eig(problem, params, X, fixed_in_plane, g, vector=False):
    """Smallest eigenvalue of the tangent stiffness of the flat homogeneous state x = F X
    restricted to the interior out-of-plane DOFs (at the flat state they decouple from the
    in-plane ones at linear order): dense symmetric eigensolver on that block up to 2500
    DOFs, Lanczos (smallest algebraic, scipy eigsh) on the sparse Hessian above."""
    import scipy.sparse.linalg as spla

    from jaxtex.solve.newton import hessian_matrix

    n = X.shape[0]
    xf = np.concatenate([X @ _frame_F(g).T, np.zeros((n, 1))], axis=1)
    K, _ = hessian_matrix(problem, xf, params, fixed_mask=fixed_in_plane)
    if K.shape[0] <= 2500:
        # the interior z block is small at shear-frame meshes: dense is exact and fast
        w, v = np.linalg.eigh(K.toarray())
        lam, vec = float(w[0]), v[:, 0]
    else:
        # smallest algebraic eigenvalue (not nearest-to-a-shift: with several negative
        # eigenvalues a shift-invert could return a positive one closer to the shift)
        w, v = spla.eigsh(K, k=1, which="SA", tol=1e-10)
        lam, vec = float(w[0]), v[:, 0]
    if not vector:
        return lam
    phi = np.zeros(3 * n)
    phi[np.flatnonzero(~np.asarray(fixed_in_plane).reshape(-1))] = vec
    return lam, phi.reshape(n, 3)[:, 2]


def onset_angle(law: sl.ShearLaw, props: SheetProperties, *, frame_side=DEFAULT_FRAME_SIDE,
                element_m=None, gamma_max_deg=55.0, n=56,
                clamping: FrameClamping | None = None, n_bisect=10):
    """Linear-buckling onset (rad) of the clamped specimen: first angle at which the flat
    state's tangent stiffness loses positive definiteness (sweep of ``n`` angles, root
    bisected); None if it stays stable up to ``gamma_max_deg``. No Newton solve.
    ``clamping`` as in :func:`shear_frame`; ``n_bisect`` bisections of the bracketing
    step (the root to 2^-n_bisect of a step)."""
    problem, params, mesh, X, bnd = _sheet_problem(law, props, frame_side, element_m,
                                                   clamping)
    fip = np.ones((mesh.n_nodes, 3), bool)
    fip[:, 2] = False
    fip[bnd] = True
    gam = np.linspace(0.0, math.radians(gamma_max_deg), int(n))
    eigs = []
    for g in gam:
        eigs.append(_flat_min_eig(problem, params, X, fip, g))
        if eigs[-1] <= 0:
            break
    return _refine_root(lambda t: _flat_min_eig(problem, params, X, fip, t), gam, eigs,
                        n_bisect=int(n_bisect))


def _refine_root(fn, gam, eigs, n_bisect=10):
    """First sign change of ``eigs`` (sampled at ``gam``) refined by bisection on ``fn``
    (the lowest eigenvalue is not linear in gamma: modes cross), to 2^-10 of a step."""
    k = next((i for i in range(1, len(eigs)) if eigs[i - 1] > 0 >= eigs[i]), None)
    if k is None:
        return None
    lo, hi = float(gam[k - 1]), float(gam[k])
    for _ in range(n_bisect):
        mid = 0.5 * (lo + hi)
        if fn(mid) > 0:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


def _sheet_problem(law, props, frame_side, element_m, clamping=None, mosaic=None):
    """(problem, params, reference mesh, frame positions Xf (n, 2), boundary nodes).

    The frame's square grid (side L, element h) gives the positions Xf the clamped fabric
    occupies at gamma = 0; the reference (cut) fabric is Xf / lambda (the pretension
    stretch; lambda = 1 without pretension: the same mesh as before). The clamp term
    (:func:`edge_rotation_term` on the four edges, corners excluded: both slopes there are
    along edges the bars hold) is added when ``rotation_stiffness_N`` > 0. Why a host
    choice of the term set and not a zero-valued term: with the term present at k = 0 the
    compiled gradient sums the other terms in another order (measured: forces 2e-15
    relative off), and the nominal model is to stay bit-identical; the 3-D path is a host
    Newton solve (not traced), and k -> 0 is continuous (tests/test_shear_frame_stages.py).
    ``mosaic``: :func:`jaxtex.sheet.material.mosaic_material`'s dict, or None.
    """
    from jaxtex.sheet.energy import bending_term, membrane_term
    from jaxtex.sheet.material import from_entries, mosaic_material
    from jaxtex.sheet.mesh import mesh_from_arrays, square_mesh
    from jaxtex.sheet.shear_law import shear_law_term, with_shear_law
    from jaxtex.solve.problem import Problem

    L = float(frame_side)
    _check_frame(L, L)
    for k in ("a1111", "a2222", "d11", "d22", "areal_density"):
        require_positive(k, getattr(props, k))
    clamping = FrameClamping() if clamping is None else clamping
    k_rot = float(clamping.rotation_stiffness_N)
    if not math.isfinite(k_rot) or k_rot < 0:
        raise JaxtexError(f"rotation_stiffness_N = {k_rot!r}, expected a finite value >= 0 "
                          f"(N; see clamped_rotation_stiffness)")
    lam = pretension_stretch(props, clamping.pretension_N_per_m)
    h = L / 12.0 if element_m is None else float(element_m)
    grid = square_mesh(L, h)
    Xf = np.asarray(grid.X)
    mesh = mesh_from_arrays(Xf / lam, np.asarray(grid.tris))
    mat = with_shear_law(from_entries(mesh, props.a1111, props.a2222, 1.0, props.a1122,
                                      props.d11, props.d22, props.areal_density), law)
    if mosaic is not None:
        mat = mosaic_material(mat, mesh, mosaic)
    params = {"material": mat, "clamp_rotation_N": jnp.asarray(k_rot)}
    bnd = mesh.boundary_nodes()
    hf = L / max(1, int(round(L / h)))
    tol = 1e-6 * hf
    edge, normals = [], []
    for b in bnd:
        on_x = abs(abs(Xf[b, 0]) - 0.5 * L) < tol
        on_y = abs(abs(Xf[b, 1]) - 0.5 * L) < tol
        if on_x != on_y:  # corners (on both) excluded
            edge.append(b)
            normals.append([-np.sign(Xf[b, 0]), 0.0] if on_x else [0.0, -np.sign(Xf[b, 1])])
    terms = (membrane_term(mesh), bending_term(mesh), shear_law_term(mesh))
    if k_rot > 0:
        terms += (edge_rotation_term(Xf, edge, normals, np.full(len(edge), hf), hf),)
    problem = Problem(terms=terms, n_nodes=mesh.n_nodes)
    return problem, params, mesh, Xf, bnd


@eqx.filter_jit
def _energy_grad(problem, x, params):
    return energy_and_grad(problem, x, params)[1]


def _clamp(clamping):
    return FrameClamping() if clamping is None else clamping


def _stages(onset, lock, gamma_max):
    """[(name, from, to)] (rad): pre_buckling up to the onset, post_buckling (the plateau
    of the wrinkled sheet) up to the law's locking angle, locking (the lateral yarn
    contact's stiffening) after it; a stage that does not occur below ``gamma_max`` is
    left out (onset None: no wrinkling; onset past the locking angle: the sheet wrinkles
    in the locking stage)."""
    cuts = [0.0]
    names = []
    if onset is not None and onset < gamma_max:
        names.append("pre_buckling")
        cuts.append(onset)
        if lock > onset:
            names.append("post_buckling")
            cuts.append(min(lock, gamma_max))
    elif lock < gamma_max:
        names.append("pre_buckling")
        cuts.append(lock)
    if cuts[-1] < gamma_max:
        names.append("locking" if cuts[-1] >= lock else "pre_buckling")
        cuts.append(gamma_max)
    return [(n, a, b) for n, a, b in zip(names, cuts[:-1], cuts[1:], strict=True)]


def _growth_onset(gammas, amps, factor=10.0):
    """Angle where the amplitude first exceeds ``factor`` times the seed amplitude (the
    growth-rate jump of an imperfect bifurcation), linearly interpolated in log(amp)."""
    a0 = amps[0]
    if a0 <= 0:
        return None
    la = np.log(np.maximum(amps, 1e-300) / a0)
    target = math.log(factor)
    for i in range(1, len(la)):
        if la[i] >= target > la[i - 1]:
            t = (target - la[i - 1]) / (la[i] - la[i - 1])
            return float(gammas[i - 1] + t * (gammas[i] - gammas[i - 1]))
    return None
