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
  edges follow the rigid-bar kinematics x = F(gamma) X; interior free in 3-D with a small seeded
  out-of-plane imperfection; quasi-static Newton steps to ``gamma_max``. Output: force from
  the reaction forces (virtual power of the boundary gradient, equal to dE/dd at
  equilibrium), shear angle, out-of-plane amplitude; stages: onset of instability from the
  loss of positive definiteness of the flat state's tangent stiffness (smallest eigenvalue
  of the sparse Hessian's out-of-plane block, root bracketed on the steps and bisected)
  and, as a
  cross-check, from the jump of the amplitude growth rate of the imperfect path; the
  post-buckling plateau after it. Used for wrinkles, onset and post-buckling.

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
    seconds: float = 0.0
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
            "newton_iterations": self.newton_iterations,
            "seconds": self.seconds,
            "not_modelled": self.not_modelled,
        }


def _imperfection(mesh, side, amplitude, seed):
    """Smooth random out-of-plane seed vanishing on the clamped edges (m)."""
    X = np.asarray(mesh.X)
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
                verbose=False) -> ShearFrameResult:
    """Simulate the clamped specimen in the frame as a 3-D sheet (module docstring).

    ``law``: unit-cell shear law; ``props``: the other sheet properties; the specimen is
    the frame square (side ``frame_side``, pinned corners, all edge nodes on the bars).
    ``element_m`` default side/12 (H2's uniform-diagonal 12x12 grid, 288 triangles);
    ``imperfection`` default 1e-4 * side (m), the amplitude of a smooth random seed
    (``seed``). ``out_of_plane=False`` fixes z (no wrinkling: the pure-shear reference).
    ``keep_states``: step indices whose node positions are returned. Newton converges to
    ``newton_rtol`` of the step's initial residual (or 1e-9 N).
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
    problem, params, mesh, X, bnd = _sheet_problem(law, props, L, element_m)
    fixed = np.zeros((mesh.n_nodes, 3), bool)
    fixed[bnd] = True
    if not out_of_plane:
        fixed[:, 2] = True
    amp0 = 1e-4 * L if imperfection is None else float(imperfection)
    z0 = _imperfection(mesh, L, amp0, seed) if out_of_plane else np.zeros(mesh.n_nodes)
    x = np.concatenate([X, z0[:, None]], axis=1)
    opts_descend = NewtonOptions(rtol=newton_rtol, atol=1e-9, max_iter=6, project=True)
    opts = NewtonOptions(rtol=newton_rtol, atol=1e-9, max_iter=30, project=False)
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
    st = {"x": x, "Fprev": np.eye(2), "k": 1, "its": 0}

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
    stages = ([("pre_buckling", 0.0, ref), ("post_buckling", ref, gm)] if ref is not None
              else [("pre_buckling", 0.0, gm)])
    return ShearFrameResult(
        travel_m=d, gamma_rad=gammas, force_N=forces,
        normalised_N_per_m=np.asarray(normalise(forces, d, L, L)), amplitude_m=amps,
        min_eig_flat=eigs, onset_gamma_rad=onset,
        onset_travel_m=None if onset is None else float(travel_of_angle(onset, L)),
        onset_gamma_growth_rad=onset_growth, stages=stages, states=states, mesh=mesh,
        fast_force_N=np.asarray(fast_force(law, jnp.asarray(d), L, L)),
        newton_iterations=its, seconds=time.perf_counter() - t0)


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
                element_m=None, gamma_max_deg=55.0, n=56):
    """Linear-buckling onset (rad) of the clamped specimen: first angle at which the flat
    state's tangent stiffness loses positive definiteness (sweep of ``n`` angles, root
    interpolated); None if it stays stable up to ``gamma_max_deg``. No Newton solve."""
    problem, params, mesh, X, bnd = _sheet_problem(law, props, frame_side, element_m)
    fip = np.ones((mesh.n_nodes, 3), bool)
    fip[:, 2] = False
    fip[bnd] = True
    gam = np.linspace(0.0, math.radians(gamma_max_deg), int(n))
    eigs = []
    for g in gam:
        eigs.append(_flat_min_eig(problem, params, X, fip, g))
        if eigs[-1] <= 0:
            break
    return _refine_root(lambda t: _flat_min_eig(problem, params, X, fip, t), gam, eigs)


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


def _sheet_problem(law, props, frame_side, element_m):
    from jaxtex.sheet.energy import bending_term, membrane_term
    from jaxtex.sheet.material import from_entries
    from jaxtex.sheet.mesh import square_mesh
    from jaxtex.sheet.shear_law import shear_law_term, with_shear_law
    from jaxtex.solve.problem import Problem

    L = float(frame_side)
    _check_frame(L, L)
    for k in ("a1111", "a2222", "d11", "d22", "areal_density"):
        require_positive(k, getattr(props, k))
    h = L / 12.0 if element_m is None else float(element_m)
    mesh = square_mesh(L, h)
    mat = with_shear_law(from_entries(mesh, props.a1111, props.a2222, 1.0, props.a1122,
                                      props.d11, props.d22, props.areal_density), law)
    params = {"material": mat}
    problem = Problem(terms=(membrane_term(mesh), bending_term(mesh), shear_law_term(mesh)),
                      n_nodes=mesh.n_nodes)
    return problem, params, mesh, np.asarray(mesh.X), mesh.boundary_nodes()


@eqx.filter_jit
def _energy_grad(problem, x, params):
    return energy_and_grad(problem, x, params)[1]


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
