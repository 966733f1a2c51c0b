"""The drape scene: a flat fabric sheet pressed into a rigid mould (punch and die, sphere).

**Scene** (:class:`DrapeScene`, an ``equinox.Module``): the reference mesh, the per-element
sheet material (A, D, areal density, yarn angle to the specimen edges), the mould, the
:class:`~jaxtex.scenes.process.Process`, the imperfection amplitude and the solver
constants that every gradient holds fixed (:class:`SolverConstants`: contact penalty,
quasi-static inertia, force tolerances). Built by :func:`drape_scene`, a JAX function of
the fabric and the process, so ``jax.grad`` passes through it.

**Model** (DESIGN.md section 3): the square specimen (centred, edges along the mould
x, y axes, then rotated by ``process.rotation_deg`` and moved by ``process.offset_m``)
lies flat at z = 0 with a seeded out-of-plane imperfection. The mould's bodies move with
the load parameter t in [0, 1]; each load step t_{k-1} -> t_k minimises

    Phi_k(x) = E_membrane(x) + E_bending(x) + E_gravity(x) + E_contact(x, t_k)
               + E_holder(x) + D_friction(x; x_{k-1}, lagged normal forces)
               + sum_i c_i / 2 |x_i - xhat_i|^2

(orthotropic St. Venant-Kirchhoff membrane, quadratic CR bending, gravity
``process.gravity_m_per_s2``, the contact law of :mod:`jaxtex.mold.contact`, the lagged
smoothed-Coulomb tool friction of :mod:`jaxtex.mold.friction` with coefficient
``process.tool_friction``, and the BDF1 inertia ``c_i = m_i / dt^2``, ``xhat = x_{k-1} +
dt v_{k-1}``; quasi-static: a fictitious ``c_i`` = ``constants.qs_c_N_per_m``, xhat =
x_{k-1}, which removes the rigid in-plane modes of the unsupported sheet without
stiffening the fold modes).

**Over a sphere** (``jaxtex drape --mold sphere``): the ball under the sheet, its pole at
z = 0, fixed (or rising ``process.stroke_m``), gravity on, BDF1 steps over
``duration_s`` with the in-plane rigid motion held at the centre (``fixed_mask =``
:func:`hold_centre_in_plane`) and the force tolerances scaled to the nodal weight
(``weight_tolerance``): the sheet falls onto the pole and hangs down over the ball.

**Newton**: :func:`jaxtex.solve.newton.minimize` per step (exact Hessian when positive
definite, else closed-form PSD element Hessians; sparse Cholesky; capped directions,
Armijo backtracking, step doubling; monotone energy). Each step starts from the secant
extrapolation of the last two solved states pushed out of the moulds (:func:`predict`).
A step that does not converge is retried with the load increment halved.

**Tolerances**: the final state is solved to max|grad| <= ``rtol * a_max * h`` (N per
node); without friction the intermediate steps only select the fold branch and are solved
to ``path_rtol`` (default 10 ``rtol``); with friction or dynamics every step uses
``rtol``. Measured on the seed drape (sample A, 10 mm, 5 steps): solving every step to
1e-3 instead of 1e-4 changed the final surface by 28 mm rms, against 51 mm between two
imperfection seeds -- a solver tolerance selects a fold branch like an imperfection does.

**Contact** smoothing: the penalty stiffness ramps up over ``penalty_smoothing_m``
(default 0.2 mm), which stops flange nodes from chattering in and out of contact; the
stated penetration tolerance is that width (measured maximum on the seed drape: 0.11 mm).

**Gradients**: :func:`trajectory_adjoint` (implicit adjoint through every accepted step;
the lagged friction data make step k depend on x_{k-1}); :func:`scene_vjp` carries its
cotangents to every leaf of the scene; :mod:`jaxtex.scenes.differentiable` wraps it all
as one ``jax.custom_vjp`` function.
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

from jaxtex._types import Array, Float
from jaxtex.errors import JaxtexError
from jaxtex.kernel_cache import kernel
from jaxtex.mold.contact import (
    contact_normals,
    nodal_contact_energy,
    penalty_force_density,
    penalty_stiffness,
    push_out,
)
from jaxtex.mold.friction import nodal_friction_energy
from jaxtex.mold.sdf import Mold
from jaxtex.mold.sdf import from_name as mold_from_name
from jaxtex.scenes.process import Process, process_dict, rotation_2d, validate_process
from jaxtex.sheet.handover import (
    Stiffness,
    check_definite,
    is_fabric_spec,
    resolve_stiffness,
    sheet_fields,
    uniform_material,
)
from jaxtex.sheet.material import SheetMaterial, lumped_mass, mosaic_material
from jaxtex.sheet.mesh import SheetMesh, square_mesh
from jaxtex.solve.loadstep import step_loads
from jaxtex.solve.newton import NewtonOptions, StepResult, minimize, warm_up
from jaxtex.solve.results import RESULTS, message
from jaxtex.units import parse_length

# ----------------------------------------------------------------------------- the scene


class SolverConstants(eqx.Module):
    """Numerical constants of a drape that every gradient holds fixed (SI).

    ``kappa_N_per_m3`` contact penalty (default 20 a_max / h^2), ``qs_c_N_per_m``
    quasi-static inertia per node (default 1e-2 d_max / h^2), ``gtol_N`` /
    ``gtol_path_N`` force tolerances of the final and intermediate states,
    ``penalty_smoothing_m`` contact smoothing width, ``contact_gap_m`` contact offset,
    ``friction_eps_m`` friction regularisation slip, ``self_contact_kappa_N_per_m`` the
    self-contact barrier's stiffness (the sheet's largest in-plane a11 / a22). Finite
    differences of a drape must reuse one scene's constants (``drape_scene(...,
    constants=base.constants)``).
    """

    kappa_N_per_m3: Float[Array, ""]
    qs_c_N_per_m: Float[Array, ""]
    gtol_N: Float[Array, ""]
    gtol_path_N: Float[Array, ""]
    penalty_smoothing_m: Float[Array, ""]
    contact_gap_m: Float[Array, ""]
    friction_eps_m: Float[Array, ""]
    self_contact_kappa_N_per_m: Float[Array, ""] | None = None


class DrapeScene(eqx.Module):
    """Everything a drape solves (module docstring). Array leaves are differentiable
    (the mesh's reference geometry and the imperfection shape are held constant); the
    static fields select terms and solver paths."""

    mesh: SheetMesh
    material: SheetMaterial
    mold: Mold
    process: Process
    imperfection_m: Float[Array, ""]
    imperfection_shape: Float[Array, " n"]
    constants: SolverConstants
    fixed_mask: Any = None
    self_contact_m: Float[Array, ""] = eqx.field(converter=jnp.asarray, default=0.0)
    n_steps: int = eqx.field(static=True, default=5)
    quasi_static: bool = eqx.field(static=True, default=True)
    duration_s: float = eqx.field(static=True, default=1.0)
    tool_friction_term: bool = eqx.field(static=True, default=False)
    self_contact_term: bool = eqx.field(static=True, default=False)
    side_m: float = eqx.field(static=True, default=0.45)
    h_m: float = eqx.field(static=True, default=0.01)
    seed: int = eqx.field(static=True, default=0)
    source: str = eqx.field(static=True, default="")
    physics: str = eqx.field(static=True, default="seed")
    settle: bool = eqx.field(static=True, default=False)
    relax: bool = eqx.field(static=True, default=False)
    friction_passes: int = eqx.field(static=True, default=0)
    friction_tol: float = eqx.field(static=True, default=0.05)

    @property
    def n_nodes(self) -> int:
        return self.mesh.n_nodes


#: Shortest wavelength of the imperfection field (m): a property of the specimen, the
#: same for every mesh (4 elements of the 10 mm mesh).
IMPERFECTION_MIN_WAVELENGTH_M = 0.04
#: Force tolerance of a drape with self-weight, as a fraction of one node's weight.
WEIGHT_RTOL = 1e-2


def imperfection_field(X, amplitude_m: float, seed: int, n_modes: int = 24,
                       min_wavelength_m: float = IMPERFECTION_MIN_WAVELENGTH_M,
                       side_m: float | None = None):
    """Seeded smooth out-of-plane perturbation z in [0, amplitude_m] (n,) at the reference
    points ``X`` (n, 2+) m, defined on the specimen, not on the mesh.

    A sum of ``n_modes`` plane waves with random directions, wavelengths log-uniform
    between ``min_wavelength_m`` and the specimen side ``side_m`` (default: the extent of
    X), random phases; shifted and scaled by its minimum and maximum over a fixed 1 mm
    grid of the specimen, so that every mesh samples the same field (a node of a finer
    mesh sees the same height at the same point) and no node starts inside the die.
    """
    X = np.asarray(X)
    if amplitude_m == 0.0:
        return np.zeros(X.shape[0])
    rng = np.random.default_rng(seed)
    L = float(np.ptp(X[:, 0])) if side_m is None else float(side_m)
    lam = np.exp(rng.uniform(math.log(min_wavelength_m), math.log(L), n_modes))
    ang = rng.uniform(0, 2 * math.pi, n_modes)
    ph = rng.uniform(0, 2 * math.pi, n_modes)
    k = 2 * math.pi / lam

    def field(P):
        return np.sum(np.cos((P[:, :1] * np.cos(ang) + P[:, 1:2] * np.sin(ang)) * k + ph),
                      axis=1)

    g = np.linspace(-0.5 * L, 0.5 * L, max(2, round(L / 1e-3) + 1))
    zg = field(np.stack(np.meshgrid(g, g), axis=-1).reshape(-1, 2))
    z = (field(X) - zg.min()) / max(np.ptp(zg), 1e-300)
    return amplitude_m * np.clip(z, 0.0, 1.0)


def _concrete(x) -> bool:
    return not isinstance(x, jax.core.Tracer)


def hold_centre_in_plane(X) -> np.ndarray:
    """A ``fixed_mask`` (n, 3) holding the in-plane rigid motion of a sheet at its
    centre, given its points ``X`` (n, 2+): x and y of the node nearest the centre and y
    of the nearest node on the +x side of it (its x and z free), i.e. the two
    translations and the rotation about the axis; where no node is at the centre, x and
    y of the 2-4 equidistant nodes around it (which hold the rotation too). z is free.

    A frictionless sheet on a sphere has no in-plane support: with a free centre the
    drape over the ball slides off it (benchmarks/bench_peer_sphere.py, which holds the
    centre's x, y only: within 3 s of a BDF1 drape). The rotation about the axis costs
    no energy either, and BDF1 does not conserve angular momentum: measured on a 440 mm
    sheet of sample A with the centre's x, y held, the falling sheet spun up to a steady
    rigid rotation (median node speed 32 mm/s from 1 s to 3 s)."""
    X = np.asarray(X)[:, :2]
    X = X - 0.5 * (X.min(axis=0) + X.max(axis=0))
    d = np.linalg.norm(X, axis=1)
    eps = 1e-9 * max(float(np.ptp(X)), 1e-300)
    near = d <= d.min() + eps
    mask = np.zeros((X.shape[0], 3), bool)
    mask[near, :2] = True
    if near.sum() == 1:
        c = int(np.argmax(near))
        on_axis = (np.abs(X[:, 1] - X[c, 1]) <= eps) & (X[:, 0] > X[c, 0] + eps)
        if on_axis.any():
            k = np.nonzero(on_axis)[0]
            mask[k[np.argmin(X[k, 0])], 1] = True
    return mask


def _fixed_mask(fixed_mask, mesh) -> np.ndarray | None:
    """``fixed_mask`` as an (n, 3) bool array (None: nothing held)."""
    if fixed_mask is None:
        return None
    if callable(fixed_mask):
        fixed_mask = fixed_mask(np.asarray(mesh.X))
    fm = np.asarray(fixed_mask)
    if fm.shape != (mesh.n_nodes, 3) or fm.dtype != bool:
        raise JaxtexError(f"fixed_mask must be a bool array of shape ({mesh.n_nodes}, 3) "
                          f"(mesh nodes x xyz), got {fm.dtype} {fm.shape}")
    return fm if fm.any() else None


def _mold_with_process(mold: Mold, process_bhp) -> Mold:
    """The mould with a blank-holder ring when the process presses one (static switch)."""
    if mold.has_blank_holder or not _concrete(process_bhp) or float(process_bhp) <= 0:
        return mold
    if not math.isfinite(mold.die_radius):
        raise JaxtexError(f"process.blank_holder_pressure_Pa > 0 needs a mould with a die, "
                          f"got {mold.name!r}")
    rc = math.sqrt(mold.die_radius ** 2 + 2.0 * mold.die_radius * mold.die_fillet)
    return dataclasses.replace(mold, holder_inner_radius=rc)


def drape_scene(
    fabric,
    process: Process | None = None,
    mold: Mold | str = "punch_die",
    *,
    side_m: float = 0.45,
    element_m: float = 0.01,
    imperfection_m=2e-4,
    seed: int = 0,
    n_steps: int = 5,
    quasi_static: bool = True,
    duration_s: float = 1.0,
    qs_inertia: float = 1e-2,
    penalty_factor: float = 20.0,
    contact_gap_m: float | None = None,
    penalty_smoothing_m: float = 2e-4,
    friction_eps_m: float = 1e-4,
    rtol: float = 1e-4,
    path_rtol: float | None = None,
    mesh_pattern: str = "diagonal",
    tool_friction_term: bool | None = None,
    self_contact_m: float | None = None,
    fixed_mask=None,
    material: SheetMaterial | None = None,
    constants: SolverConstants | None = None,
    shear_law="preset",
    physics="seed",
    weight_rtol: float = WEIGHT_RTOL,
    weight_tolerance: bool | None = None,
    settle: bool | None = None,
    relax: bool | None = None,
    friction_passes: int = 0,
    friction_tol: float = 0.05,
) -> DrapeScene:
    """A :class:`DrapeScene`, pure JAX in ``fabric`` and ``process``.

    ``fabric``: a FabricSpec (homogenised by the unit cell, differentiable), a preset name,
    a dict of entries or a :class:`~jaxtex.sheet.handover.Stiffness`. ``process``: the
    :class:`Process` (default: all zero at the mould's stroke). ``material``: per-element
    fields to use instead of the fabric's uniform ones (a mosaic, a misalignment field).
    ``constants``: reuse another scene's solver constants (finite differences); by default
    the penalty is ``penalty_factor * a_max / h^2``, the quasi-static inertia
    ``qs_inertia * d_max / h^2`` and the force tolerances ``rtol`` / ``path_rtol`` times
    ``a_max * h`` (N per node). ``tool_friction_term`` adds the friction term even at
    zero coefficient (default: when ``process.tool_friction`` is traced or > 0).
    ``shear_law``: None (the membrane's linear a1212 carries the in-plane shear), a
    :class:`~jaxtex.unitcell.shear.ShearLaw`, or ``"unit_cell"`` (a FabricSpec's own law:
    crossover friction and locking from its yarn geometry, at the homogenised a1212); it
    replaces the a1212 term (:mod:`jaxtex.sheet.shear_law`).

    ``physics`` (:mod:`jaxtex.scenes.physics`): "seed" (default here: the bare model) or
    "experiment"; it supplies the defaults of ``process`` (gravity, tool friction),
    ``self_contact_m`` (the fabric thickness), ``contact_gap_m`` (half of it),
    ``shear_law`` ("preset": the unit cell's locking law in "experiment" when the fabric
    has yarn geometry, else none), ``settle`` (a gravity settling step at zero stroke),
    ``relax`` (the final state re-solved without the quasi-static inertia) and the force
    tolerances (experiment with gravity: ``weight_rtol`` times the smallest nodal
    weight, N; else ``rtol * a_max * h``; ``weight_tolerance`` True / False chooses the
    weight-scaled one or not whatever the preset, e.g. for a drape that gravity alone
    drives, whose nodal forces are far below ``rtol * a_max * h``). An explicit value
    always wins.
    ``friction_passes`` (quasi-static with tool friction): each press step is solved
    again up to that many times with the friction's normal forces and normals taken from
    the last solution instead of the step's start (slip still measured from the start),
    so tool contacts made during a step have friction in it (IPC's lagged friction
    iterations), until the normal forces the friction used and those of its solution
    differ by at most ``friction_tol`` of their total (the step's
    ``normal_force_change``); 0 (default) lags them from the step's start.
    Raises JaxtexError on bad input.
    """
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
    if int(friction_passes) != friction_passes or friction_passes < 0:
        raise JaxtexError(f"friction_passes must be an integer >= 0, got {friction_passes!r}")
    if not (math.isfinite(float(friction_tol)) and float(friction_tol) >= 0):
        raise JaxtexError(f"friction_tol must be a fraction >= 0, got {friction_tol!r}")
    from jaxtex.scenes.physics import physics_preset

    ph = physics_preset(physics)
    for name, v in (("self_contact_m", self_contact_m), ("contact_gap_m", contact_gap_m)):
        if v is not None and not (math.isfinite(float(v)) and float(v) >= 0):
            raise JaxtexError(f"{name} must be a length >= 0 in m, got {v!r}")
    if process is None:
        process = Process(stroke_m=mold.stroke, blank_holder_pressure_Pa=float(
            mold.blank_holder_pressure), gravity_m_per_s2=ph.gravity_m_per_s2,
            tool_friction=ph.tool_friction)
    validate_process(process)
    if _concrete(imperfection_m) and not (math.isfinite(float(imperfection_m))
                                          and float(imperfection_m) >= 0):
        raise JaxtexError(f"imperfection_m must be a length >= 0 in m, got {imperfection_m!r}")
    mold = _mold_with_process(mold, process.blank_holder_pressure_Pa)

    spec = fabric if is_fabric_spec(fabric) else None
    if isinstance(fabric, (str, dict)) or not (is_fabric_spec(fabric)
                                                or isinstance(fabric, Stiffness)):
        fabric, spec = resolve_stiffness(fabric)
    A, D, rho = sheet_fields(fabric)
    check_definite(A, D)
    source = fabric.source if isinstance(fabric, Stiffness) else "homogenised FabricSpec"

    with jax.ensure_compile_time_eval():  # constants, concrete even under jit
        mesh = square_mesh(side_m, element_m, mesh_pattern)
    h = side_m / max(1, round(side_m / element_m))
    if material is None:
        material = uniform_material(mesh.n_tris, A, D, rho)
    elif material.A.shape != (mesh.n_tris, 3, 3):
        raise JaxtexError(f"material.A must have shape ({mesh.n_tris}, 3, 3) for this mesh, "
                          f"got {material.A.shape}")
    if isinstance(shear_law, str) and shear_law == "preset":
        shear_law = "unit_cell" if (ph.shear_law and spec is not None) else None
    if shear_law is not None:
        from jaxtex.scenes.physics import JAM_MODULUS_CAO2008_PA
        from jaxtex.sheet.shear_law import with_shear_law
        from jaxtex.unitcell import shear as sl

        if isinstance(shear_law, str):
            if shear_law != "unit_cell" or spec is None:
                raise JaxtexError(f"shear_law = {shear_law!r}: expected None, 'preset', a "
                                  "ShearLaw or 'unit_cell' (which needs a FabricSpec or a "
                                  "sample name)")
            shear_law = sl.shear_law(spec, a1212=A[2, 2], jam_modulus=JAM_MODULUS_CAO2008_PA)
        if not isinstance(shear_law, sl.ShearLaw):
            raise JaxtexError(f"shear_law must be None, 'unit_cell' or a ShearLaw, got "
                              f"{type(shear_law).__name__}")
        material = with_shear_law(material, shear_law)
    if self_contact_m is None or contact_gap_m is None:
        t_fab = _fabric_thickness(spec, rho) if (ph.self_contact or ph.contact_offset) else 0.0
        if self_contact_m is None:
            # the barrier's thickness follows the yarns (its adjoint is in closed form)
            self_contact_m = t_fab if ph.self_contact else 0.0
        if contact_gap_m is None:
            # the mould offset is a solver constant: held fixed, like the penalty
            contact_gap_m = 0.5 * jax.lax.stop_gradient(t_fab) if ph.contact_offset else 0.0
    settle = ph.settle if settle is None else bool(settle)
    relax = ph.relax if relax is None else bool(relax)
    friction_acts = not _concrete(process.tool_friction) or float(process.tool_friction) > 0
    friction_on = friction_acts if tool_friction_term is None else bool(tool_friction_term)
    if constants is None:
        a_max = jax.lax.stop_gradient(jnp.max(jnp.abs(A)))
        d_max = jax.lax.stop_gradient(jnp.max(jnp.abs(D)))
        if path_rtol is None:
            # frictionless quasi-static: the path only selects the fold branch
            path_rtol = rtol if (friction_acts or not quasi_static) else 10.0 * float(rtol)
        gtol = float(rtol) * a_max * h
        by_weight = ph.weight_tolerance if weight_tolerance is None else bool(weight_tolerance)
        if by_weight and (not _concrete(process.gravity_m_per_s2)
                                    or float(process.gravity_m_per_s2) > 0):
            w_node = node_weight_N(mesh.area, rho, process.gravity_m_per_s2)
            gtol = float(weight_rtol) * w_node
            path_rtol = 10.0 * float(weight_rtol) if path_rtol is None else path_rtol
            path_gtol = float(path_rtol) * w_node
        else:
            path_gtol = float(path_rtol) * a_max * h
        constants = SolverConstants(
            kappa_N_per_m3=jnp.asarray(penalty_stiffness(a_max, h, penalty_factor)),
            qs_c_N_per_m=jnp.asarray(qs_inertia * d_max / (h * h)),
            gtol_N=jnp.asarray(gtol),
            gtol_path_N=jnp.maximum(path_gtol, gtol),
            penalty_smoothing_m=jnp.asarray(float(penalty_smoothing_m)),
            contact_gap_m=jnp.asarray(contact_gap_m, float),
            friction_eps_m=jnp.asarray(float(friction_eps_m)),
            self_contact_kappa_N_per_m=jax.lax.stop_gradient(
                jnp.max(material.A[:, [0, 1], [0, 1]])))
    fm = _fixed_mask(fixed_mask, mesh)
    shape = imperfection_field(mesh.X, 1.0, int(seed), side_m=side_m)
    return DrapeScene(
        mesh=mesh, material=material, mold=mold, process=process,
        imperfection_m=jnp.asarray(imperfection_m, float),
        imperfection_shape=jnp.asarray(shape), constants=constants,
        fixed_mask=None if fm is None else jnp.asarray(fm), n_steps=int(n_steps),
        quasi_static=bool(quasi_static), duration_s=float(duration_s),
        tool_friction_term=friction_on, self_contact_m=jnp.asarray(self_contact_m, float),
        # a traced thickness (a differentiated fabric) keeps the term its preset gave it
        self_contact_term=float(self_contact_m) > 0 if _concrete(self_contact_m) else True,
        side_m=side_m, h_m=h, seed=int(seed), source=source, physics=ph.name,
        settle=settle, relax=relax, friction_passes=int(friction_passes),
        friction_tol=float(friction_tol))


def node_weight_N(tri_area_m2, areal_density, g) -> Float[Array, ""]:
    """The smallest physical force of a drape under gravity ``g`` (m/s^2): one node's
    weight, a third of the smallest triangle's weight per corner, of the lightest
    material (N; held fixed under differentiation)."""
    return jax.lax.stop_gradient(jnp.min(tri_area_m2) * jnp.min(jnp.atleast_1d(
        areal_density)) / 3.0 * g)


def with_gravity(scene: DrapeScene, g, weight_rtol: float = WEIGHT_RTOL) -> DrapeScene:
    """``scene`` with self-weight ``g`` (m/s^2). In a physics preset whose force
    tolerances follow the node weight ("experiment"), a scene built without gravity has
    the stiffness-scaled tolerance, far above the weight forces (660 node weights for
    0.08 kg/m^2 on a 10 mm mesh): switching gravity on sets the weight-scaled tolerance
    that :func:`drape_scene` gives a drape built with gravity (``weight_rtol`` times the
    node weight, intermediate steps the same)."""
    from jaxtex.scenes.physics import physics_preset

    scene = eqx.tree_at(lambda s: s.process.gravity_m_per_s2, scene, g)
    if not physics_preset(scene.physics).weight_tolerance or (
            _concrete(g) and float(g) <= 0):
        return scene
    tol = float(weight_rtol) * node_weight_N(scene.mesh.area, scene.material.areal_density,
                                             g)
    c = eqx.tree_at(lambda k: (k.gtol_N, k.gtol_path_N), scene.constants, (tol, tol))
    return dataclasses.replace(scene, constants=c)


def _fabric_thickness(spec, areal_density) -> Float[Array, ""]:
    """Fabric thickness (m) for the contact offsets: from the unit cell's yarn sections
    when the fabric has them (:func:`jaxtex.scenes.physics.fabric_thickness_m`), else the
    areal density over glass (2540 kg/m^3) at a fibre volume fraction of 0.5.
    Differentiable (traced under jit when the fabric is)."""
    from jaxtex.scenes.physics import fabric_thickness_m

    if spec is not None:
        return jnp.asarray(fabric_thickness_m(spec), float)
    return jnp.min(jnp.atleast_1d(areal_density)) / (2540.0 * 0.5)


# ----------------------------------------------------------------------------- scene -> solve


def scene_params(scene: DrapeScene) -> dict:
    """The differentiable pytree the energy terms read (pure JAX in the scene): the
    material with the process cut angle added to its yarn angle, the mould at the
    process stroke and blank-holder pressure, gravity, tool friction, the constants."""
    p, c, mold = scene.process, scene.constants, scene.mold
    mat = eqx.tree_at(lambda m: m.cut_angle_rad, scene.material,
                      scene.material.cut_angle_rad + jnp.deg2rad(p.cut_angle_deg))
    if mold.stroke > 0:
        scale = p.stroke_m / mold.stroke
        bodies = tuple(eqx.tree_at(lambda b: b.travel, b, b.travel * scale)
                       for b in mold.bodies)
        mold = eqx.tree_at(lambda m: m.bodies, mold, bodies)
    mold = eqx.tree_at(lambda m: m.blank_holder_pressure, mold, p.blank_holder_pressure_Pa)
    return {"material": mat, "mold": mold, "kappa": c.kappa_N_per_m3, "gap": c.contact_gap_m,
            "mu": p.tool_friction, "delta": c.penalty_smoothing_m,
            "eps_friction": c.friction_eps_m, "g": p.gravity_m_per_s2,
            "self_contact_m": scene.self_contact_m}


def scene_x0(scene: DrapeScene) -> Float[Array, "n 3"]:
    """The imperfect flat start (n, 3), m: reference square rotated by
    ``process.rotation_deg`` about the mould axis, moved by ``process.offset_m``, lifted
    by ``imperfection_m`` times the seeded unit shape."""
    p = scene.process
    xy = scene.mesh.X @ rotation_2d(p.rotation_deg).T + p.offset_m[None, :]
    z = scene.imperfection_m * scene.imperfection_shape
    return jnp.concatenate([xy, z[:, None]], axis=1)


def _contact_fn(xl, d, params, load):
    return nodal_contact_energy(xl[0], d["area"], load["t"], params["mold"], params["kappa"],
                                params["gap"], params["delta"])


def _friction_fn(xl, d, params, load):
    i = d["nid"]
    return nodal_friction_energy(xl[0], load["x_prev"][i], load["t"], load["t_prev"],
                                 params["mold"], params["mu"], load["lam_prev"][:, i],
                                 load["nrm_prev"][:, i, :], params["eps_friction"])


def _inertia_fn(xl, d, params, load):
    r = xl[0] - load["xhat"][d["nid"]]
    return 0.5 * load["c"][d["nid"]] * jnp.sum(r * r)


def _gravity_fn(xl, d, params, load):
    """Potential of the weight of one triangle: rho * area * g * mean z (J)."""
    rho = params["material"].areal_density[d["eid"]]
    return rho * d["area"] * params["g"] * jnp.mean(xl[:, 2])


def node_areas(mesh):
    """Lumped nodal areas (n,) m^2: a third of each adjacent triangle's area."""
    return jnp.zeros(mesh.n_nodes).at[mesh.tris.reshape(-1)].add(
        jnp.repeat(mesh.area / 3.0, 3))


def build_problem(mesh, *, tool_friction: bool, shear_law: bool = False):
    """The drape's Problem: sheet membrane and bending (+ the material's shear law),
    gravity (``params['g']``), nodal contact (+ tool friction, + inertia)."""
    from jaxtex.sheet.energy import sheet_problem
    from jaxtex.solve.problem import ElementTerm, nodal_term

    n = mesh.n_nodes
    base = sheet_problem(mesh, g=0.0)
    nid = jnp.arange(n)
    grav = ElementTerm(conn=mesh.tris, fn=_gravity_fn, data={"eid": jnp.arange(mesh.n_tris),
                                                             "area": mesh.area},
                       name="gravity", project=False, constant_hessian=True)
    terms = [grav, nodal_term(_contact_fn, n, data={"area": node_areas(mesh), "nid": nid},
                              name="contact")]
    if shear_law:
        from jaxtex.sheet.shear_law import shear_law_term

        terms.append(shear_law_term(mesh))
    if tool_friction:
        terms.append(nodal_term(_friction_fn, n, data={"nid": nid}, name="friction"))
    terms.append(nodal_term(_inertia_fn, n, data={"nid": nid}, project=False,
                            name="inertia", constant_hessian=True))
    return base.with_terms(*terms)


def _lagged(x, t, mold, area, kappa, gap, delta):
    """Normal contact forces lambda (nb, n) in N and unit normals (nb, n, 3) at x."""
    xj = jnp.asarray(x)
    lam = kappa * area[None, :] * penalty_force_density(gap - mold.sdf(xj, t), delta)
    return lam, contact_normals(xj, t, mold)


_lagged_jit = kernel(_lagged)
_push_out = kernel(push_out)


def predict(x_prev, x_pp, t_new, t_prev, t_pp, mold, gap, secant: bool = True):
    """Start of the Newton iteration for the step t_prev -> t_new: the secant extrapolation
    of the last two accepted states, then nodes pushed out of the moulds. Only the start
    point changes; the minimised potential not."""
    x = np.asarray(x_prev)
    if secant and x_pp is not None and t_prev > t_pp:
        x = x + (t_new - t_prev) / (t_prev - t_pp) * (x - np.asarray(x_pp))
    return np.asarray(_push_out(jnp.asarray(x), jnp.asarray(float(t_new)), mold,
                                jnp.asarray(float(gap))))


@kernel
def _diagnostic_kernel(problem, x, params, load, area, t):
    """One compiled kernel for every diagnostic of a state: energies by term (J, the
    inertia left out), normal contact forces (nb, n) and normals, signed distances."""
    e = {term.name: term.energy(x, params, load) for term in problem.terms
         if term.name != "inertia"}
    mold = params["mold"]
    lam, nrm = _lagged(x, t, mold, area, params["kappa"], params["gap"], params["delta"])
    return e, lam, nrm, mold.sdf(x, t)


def _diagnostics(problem, x, params, load, area, t):
    """Energies by term (J), contact force per body (N), max penetration (m)."""
    e, lam, nrm, d = _diagnostic_kernel(problem, jnp.asarray(x), params, load, area,
                                        jnp.asarray(float(t)))
    f = -np.asarray(jnp.sum(lam[..., None] * nrm, axis=1))
    pen = float(np.max(np.maximum(float(params["gap"]) - np.asarray(d), 0.0)))
    return {k: float(v) for k, v in e.items()}, f, pen


# ----------------------------------------------------------------------------- result


@dataclasses.dataclass
class DrapeOptions:
    """Host-side options of :func:`solve_drape` (they do not change the solved model).

    ``max_newton`` iterations per step, ``max_cutbacks`` load halvings per step,
    ``hessian`` Newton Hessian policy (:class:`~jaxtex.solve.newton.NewtonOptions`:
    'auto', 'shifted', 'projected', 'exact'), ``predictor``
    ('secant' or 'previous'), ``max_step_m`` Newton step cap per node (default h/2),
    ``escape_saddles`` saddle escapes at the final state, ``progress`` a tqdm bar,
    ``callback(k, x, stats)`` after each accepted step, ``newton_callback(dict)`` per
    Newton iteration, ``keep_lagged`` keep what the adjoint needs,
    ``max_frictionless_slip_m`` (with tool friction) a press step whose new tool contacts
    slid farther than this without friction (:func:`frictionless_slip`: the friction
    term lags the normal forces of the step's start) is cut back, down to 1/32 of a load
    increment; None (default) accepts any. ``reuse_factor``: Newton iterations that may
    reuse the last factorisation (:class:`~jaxtex.solve.newton.NewtonOptions`; 0 = off).
    """

    max_newton: int = 300
    max_cutbacks: int = 6
    hessian: str = "auto"
    predictor: str = "secant"
    max_step_m: float | None = None
    escape_saddles: int = 4
    progress: bool = True
    callback: Callable[[int, np.ndarray, dict], Any] | None = None
    newton_callback: Callable[[dict], Any] | None = None
    keep_lagged: bool = True
    max_frictionless_slip_m: float | None = None
    reuse_factor: int = 0


@dataclasses.dataclass
class DrapeResult:
    """Outcome of :func:`solve_drape` (host numpy arrays unless noted; SI units).

    * ``states`` (k, n, 3): node positions (m, mould frame) after each accepted step
      (cut-back sub-steps included), ``loads`` (k,) their load parameters t,
      ``stroke_m`` (k,) punch travel, ``requested`` the indices of the states at the
      scene's ``n_steps`` target loads; ``x0`` (n, 3) the imperfect flat start.
    * ``step_stats``: per accepted step dict(t, newton_iterations, factorizations,
      residual, cutbacks, seconds, converged, message, stable, result); ``stable`` says
      whether the exact Hessian of the step's potential is positive definite at the
      solved state (a local minimum) or not (a saddle).
    * ``contact_force_N`` (k, n_bodies, 3): total force of the sheet on each body;
      ``max_penetration_m`` (k,); ``energies`` dict name -> (k,) J.
    * ``scene``, ``mesh``, ``material``, ``mold``, ``params`` (the pytree the terms read),
      ``timings`` (compile_s, solve_s, total_s), ``result`` (a :data:`RESULTS` code),
      ``status`` ("completed" | "interrupted" | "failed: ...", for JSON and people).
    """

    scene: DrapeScene
    params: Any
    x0: np.ndarray
    states: np.ndarray
    loads: np.ndarray
    stroke_m: np.ndarray
    requested: list
    step_stats: list
    contact_force_N: np.ndarray
    max_penetration_m: np.ndarray
    energies: dict
    timings: dict
    result: int
    status: str
    settings: dict
    lagged: list = dataclasses.field(default_factory=list, repr=False)
    problem: Any = dataclasses.field(default=None, repr=False)
    # per step, the terms added to ``problem`` for that step (self-contact pairs)
    step_terms: list = dataclasses.field(default_factory=list, repr=False)
    # host-side terms of every step (the IPC self-contact barrier; depends on x only)
    host_terms: list = dataclasses.field(default_factory=list, repr=False)

    @property
    def mesh(self) -> SheetMesh:
        return self.scene.mesh

    @property
    def material(self) -> SheetMaterial:
        return self.params["material"]

    @property
    def mold(self) -> Mold:
        return self.params["mold"]

    def step_problem(self, k: int):
        """The Problem whose potential step k (0-based) minimised."""
        return self.problem.with_terms(*self.step_terms[k]) if self.step_terms else self.problem

    @property
    def final(self) -> np.ndarray:
        """Last state (n, 3), m."""
        return self.states[-1] if len(self.states) else self.x0

    @property
    def completed(self) -> bool:
        return self.result == RESULTS.successful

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


def scene_settings(scene: DrapeScene) -> dict:
    """JSON-ready description of a concrete scene (what summary.json records)."""
    c = scene.constants
    p = process_dict(scene.process)
    A = np.asarray(scene.material.A[0])
    D = np.asarray(scene.material.D[0])
    return dict(
        physics=scene.physics, settle=scene.settle, relax=scene.relax,
        friction_passes=scene.friction_passes, friction_tol=scene.friction_tol,
        shear_law="unit cell (locking)" if scene.material.shear_law is not None
        else "linear a1212",
        side_m=scene.side_m, element_m=scene.h_m, h_m=scene.h_m,
        cut_angle_deg=p["cut_angle_deg"], rotation_deg=p["rotation_deg"],
        offset_m=p["offset_m"], g=p["gravity_m_per_s2"], tool_friction=p["tool_friction"],
        tool_friction_term=scene.tool_friction_term,
        blank_holder_pressure_Pa=p["blank_holder_pressure_Pa"], stroke=p["stroke_m"],
        imperfection_m=float(scene.imperfection_m), seed=scene.seed, n_steps=scene.n_steps,
        quasi_static=scene.quasi_static, duration_s=scene.duration_s,
        kappa_N_per_m3=float(c.kappa_N_per_m3),
        qs_c_N_per_m=float(c.qs_c_N_per_m) if scene.quasi_static else None,
        gtol_N=float(c.gtol_N), gtol_path_N=float(c.gtol_path_N),
        penalty_smoothing_m=float(c.penalty_smoothing_m),
        contact_gap_m=float(c.contact_gap_m), self_contact_m=float(scene.self_contact_m),
        nodes=scene.mesh.n_nodes, elements=scene.mesh.n_tris, mold=scene.mold.name,
        stiffness_source=scene.source, A_voigt_N_per_m=A.tolist(), D_voigt_N_m=D.tolist(),
        areal_density=float(scene.material.areal_density[0]))


# ----------------------------------------------------------------------------- solve


def _passes_through(x_old, x_new, sc) -> bool:
    """Whether the straight path x_old -> x_new brings two parts of the sheet closer than
    the thickness (the CCD bound of the IPC self-contact term is below 1)."""
    return sc["ipc"].step_bound(x_old, x_new) < 1.0


def frictionless_slip(x, x_prev, lam_prev, lagged_new, mold, t_prev, t) -> float:
    """Largest tangential slip (m) over a load step, relative to the tool it touches at
    the end, of the nodes that came into contact during the step: the friction term
    lags the normal forces of the step's start, so those nodes slid without friction."""
    lam_new, nrm = (np.asarray(a) for a in lagged_new)
    new = (np.asarray(lam_prev).sum(0) <= 0) & (lam_new.sum(0) > 0)
    if not np.any(new):
        return 0.0
    b = np.argmax(lam_new, axis=0)[new]
    move = np.asarray(mold.displacement(t)) - np.asarray(mold.displacement(t_prev))
    u = (x - x_prev)[new] - move[b]
    n = nrm[b, np.nonzero(new)[0]]
    ut = u - np.sum(u * n, axis=1, keepdims=True) * n
    return float(np.max(np.linalg.norm(ut, axis=1)))


def normal_force_change(lam_used, lam_new) -> float:
    """sum |lambda_new - lambda_used| / sum lambda_new over bodies and nodes: how far the
    normal forces (N) a step's friction term used are from those of its solution (0 when
    no node touches a tool at the end)."""
    a, b = np.asarray(lam_used), np.asarray(lam_new)
    tot = float(np.sum(b))
    return float(np.sum(np.abs(b - a)) / tot) if tot > 0 else 0.0


def _plate_holder(scene, params, area, x0):
    """The rigid-plate blank holder of the scene's mould (:mod:`jaxtex.mold.holder_plate`)
    or None: pressed with p times the flat specimen's area beyond the holder's inner
    radius (``pressure_area_m2``), through the mould contact law and offset. The die
    carries the fabric and the fabric the plate; only a flange drawn in entirely leaves
    nothing under it, and then it stops one element below the die top."""
    mold = params["mold"]
    p = float(mold.blank_holder_pressure)
    if not (mold.has_blank_holder and mold.holder_plate and p > 0):
        return None
    from jaxtex.mold.holder_plate import PlateHolder

    c = scene.constants
    a = np.asarray(area)
    beyond = np.hypot(x0[:, 0], x0[:, 1]) >= mold.holder_inner_radius
    a0 = float(np.sum(a[beyond]))
    if a0 <= 0:
        raise JaxtexError(f"the blank holder (inner radius {mold.holder_inner_radius:.4f} m) "
                          "covers no part of the flat specimen: a larger --side is needed")
    plate = PlateHolder(a, kappa_N_per_m3=float(c.kappa_N_per_m3),
                        gap_m=float(c.contact_gap_m), delta_m=float(c.penalty_smoothing_m),
                        inner_radius_m=mold.holder_inner_radius, force_N=p * a0,
                        z_min_m=-scene.h_m, pressure_area_m2=a0)
    return plate


# the self-contact band width per unit thickness (dhat = t/2): the thickness derivative
# of the barrier moves dhat with t at this rate
DHAT_PER_THICKNESS = 0.5


def _self_contact_term(X, tris, thickness_m: float, h_m: float, stiffness_N_per_m: float):
    """The drape's self-contact: the IPC barrier (:mod:`jaxtex.sheet.ipc_contact`) with
    the fabric thickness as minimum distance, active over dhat = t / 2 beyond it (layers
    rest between t and 1.5 t), with kappa = the sheet's largest membrane stiffness a_max
    (N/m; a pair at mid-band pushes with about a_max * t).

    Measured on the seed drape of sample A (10 mm, t = 0.107 mm): kappa scaled to a
    node's weight (0.18 N/m) let the punch squeeze pairs to 3e-12 m above t (the barrier
    energy there is 1e-8 J, nothing against the drape's energies) and the CCD of every
    line search then crawled (98% of the solve time)."""
    from jaxtex.sheet.ipc_contact import IPCSelfContact

    dhat = DHAT_PER_THICKNESS * thickness_m if thickness_m > 0 else 0.05 * h_m
    return IPCSelfContact(np.asarray(X), np.asarray(tris), thickness=thickness_m, dhat=dhat,
                          kappa=stiffness_N_per_m)


def _newton(problem, x0, params, load, *, gtol, max_iter, max_step, callback, hessian,
            escape_saddles, reuse_factor=0, admissible=None, host_terms=None) -> StepResult:
    opts = NewtonOptions(rtol=0.0, atol=gtol, max_iter=max_iter, max_step=max_step,
                         extrapolate=True, hessian=hessian, max_line_search=25,
                         check_stability=True, escape_saddles=escape_saddles,
                         reuse_factor=reuse_factor)
    return minimize(problem, x0, params, options=opts, load=load, callback=callback,
                    admissible=admissible, host_terms=host_terms)


def _solve_step(problem, xs, params, load, sc, *, max_iter, callback, hosts=(), **kw):
    """One load step on ``problem`` from the predictor ``xs``; with self-contact ``sc``
    the IPC barrier is a host term of the Newton solve (its candidates found at every
    evaluation, every line search bounded by its CCD), and a predictor whose straight path
    from the previous state ``load['x_prev']`` would bring the sheet closer than the
    thickness is cut back to 0.8 of the CCD bound on that path. ``hosts``: other host
    terms (the rigid-plate blank holder).
    Returns (StepResult, the Problem, number of active self-contact pairs at the end)."""
    if sc is None:
        return _newton(problem, xs, params, load, max_iter=max_iter, callback=callback,
                       host_terms=tuple(hosts) or None, **kw), problem, 0
    ipc = sc["ipc"]
    x_prev = np.asarray(load["x_prev"])
    xs = np.asarray(xs)
    bound = ipc.step_bound(x_prev, xs)
    if bound < 1.0:
        xs = x_prev + 0.8 * bound * (xs - x_prev)
    res = _newton(problem, xs, params, load, max_iter=max_iter, callback=callback,
                  host_terms=(ipc, *hosts), **kw)
    return res, problem, ipc.n_active(res.x)


def solve_drape(scene: DrapeScene, options: DrapeOptions | None = None) -> DrapeResult:
    """Solve a concrete :class:`DrapeScene` on the host (sparse Cholesky Newton per load
    step). Ctrl-C or a step that fails after all cut-backs ends the run early with the
    states so far (``result.result`` / ``result.status`` say which); never raises for a
    diverging solve."""
    opt = options or DrapeOptions()
    if opt.predictor not in ("secant", "previous"):
        raise JaxtexError(f"predictor must be 'secant' or 'previous', got {opt.predictor!r}")
    t_start = time.perf_counter()
    mesh, n_steps = scene.mesh, scene.n_steps
    n = mesh.n_nodes
    params = scene_params(scene)
    mold = params["mold"]
    x0 = np.asarray(scene_x0(scene))
    c = scene.constants
    gap, h = float(c.contact_gap_m), scene.h_m
    problem = build_problem(mesh, tool_friction=scene.tool_friction_term,
                            shear_law=scene.material.shear_law is not None)
    fixed = None if scene.fixed_mask is None else np.asarray(scene.fixed_mask)
    if fixed is not None:
        problem = problem.with_dirichlet(fixed)
    area = node_areas(mesh)
    mass = np.asarray(lumped_mass(mesh, params["material"]))
    if scene.quasi_static:
        c_node, dt = np.full(n, float(c.qs_c_N_per_m)), None
    else:
        dt = scene.duration_s / n_steps
        c_node = mass / dt**2
    settings = scene_settings(scene)
    settings.update(max_newton=int(opt.max_newton), hessian=opt.hessian,
                    predictor=opt.predictor, escape_saddles=int(opt.escape_saddles),
                    reuse_factor=int(opt.reuse_factor))
    gtol, gtol_path = float(c.gtol_N), float(c.gtol_path_N)
    mstep = 0.5 * h if opt.max_step_m is None else float(opt.max_step_m)
    self_contact = None
    if scene.self_contact_term:
        # IPC barrier with the thickness as minimum distance, as stiff as the membrane
        # (a solver constant of the scene, held fixed by finite differences)
        kap = c.self_contact_kappa_N_per_m
        a_max = float(np.max(np.asarray(params["material"].A)[:, [0, 1], [0, 1]])
                      if kap is None else kap)
        t_c = float(scene.self_contact_m)
        self_contact = dict(thickness=t_c, tris=np.asarray(mesh.tris),
                            ipc=_self_contact_term(mesh.X, mesh.tris, t_c, h, a_max))

    plate = _plate_holder(scene, params, area, x0)
    hosts = () if plate is None else (plate,)

    def make_load(t, t_prev, x_prev, v_prev, lam_prev, nrm_prev, dt_k, c_scale=1.0):
        xhat = x_prev if (scene.quasi_static or dt_k is None) else x_prev + dt_k * v_prev
        cc = c_node * c_scale if scene.quasi_static else mass / dt_k**2
        return {"t": jnp.asarray(float(t)), "t_prev": jnp.asarray(float(t_prev)),
                "x_prev": jnp.asarray(x_prev), "lam_prev": lam_prev, "nrm_prev": nrm_prev,
                "xhat": jnp.asarray(xhat), "c": jnp.asarray(cc)}

    last_lagged: dict = {}

    def lagged_at(x, t):
        # one-entry memo: the slip-limit check and accept ask for the same state
        key = (np.asarray(x).tobytes(), float(t))
        if last_lagged.get("key") != key:
            last_lagged.update(key=key, value=_lagged_jit(
                jnp.asarray(x), jnp.asarray(float(t)), mold, area, params["kappa"],
                params["gap"], params["delta"]))
        return last_lagged["value"]

    # compile once (timed) on the start state
    tc = time.perf_counter()
    lam0, nrm0 = lagged_at(x0, 0.0)
    load0 = make_load(0.0, 0.0, x0, np.zeros_like(x0), lam0, nrm0, dt)
    warm_up(problem, x0, params, load0, hessian=opt.hessian)
    predict(x0, None, 0.0, 0.0, 0.0, mold, gap)
    _diagnostics(problem, x0, params, load0, area, 0.0)
    compile_s = time.perf_counter() - tc

    states, loads, stats, forces, pens, lagged, step_terms = [], [], [], [], [], [], []
    requested: list[int] = []
    energies: dict[str, list] = {}
    # the last accepted state, its velocity (BDF1), the one before (secant predictor) and
    # the data lagged from it (normal contact forces and normals for the friction term)
    st_ = {"x": x0.copy(), "v": np.zeros_like(x0), "x_pp": None, "t_pp": 0.0,
           "lagged": (lam0, nrm0)}
    bar = None
    if opt.progress:
        try:
            from tqdm.auto import tqdm

            bar = tqdm(total=n_steps, desc=f"drape {mold.name}", unit="step",
                       leave=True, dynamic_ncols=True)
        except ImportError:  # pragma: no cover
            bar = None

    def attempt(t_prev, t_try, final, c_scale=1.0):
        x_prev = st_["x"]
        dt_k = None if dt is None else dt * (t_try - t_prev) * n_steps
        load = make_load(t_try, t_prev, x_prev, st_["v"], *st_["lagged"], dt_k, c_scale)
        t1 = time.perf_counter()
        xs = predict(x_prev, st_["x_pp"], t_try, t_prev, st_["t_pp"], mold, gap,
                     secant=opt.predictor == "secant")
        if fixed is not None:
            xs = np.where(fixed, x0, xs)
        if self_contact is not None and _passes_through(x_prev, xs, self_contact):
            # the secant jump would carry the sheet through itself
            xs = predict(x_prev, None, t_try, t_prev, st_["t_pp"], mold, gap)
            if fixed is not None:
                xs = np.where(fixed, x0, xs)
        res, problem_k, n_pairs = _solve_step(
            problem, xs, params, load, self_contact, gtol=gtol if final else gtol_path,
            max_iter=opt.max_newton, max_step=mstep, callback=opt.newton_callback,
            hessian=opt.hessian, escape_saddles=int(opt.escape_saddles) if final else 0,
            reuse_factor=int(opt.reuse_factor), hosts=hosts)
        ok = bool(res.converged and np.all(np.isfinite(res.x)))
        lim = opt.max_frictionless_slip_m
        if (ok and lim is not None and scene.tool_friction_term
                and t_try - t_prev > 1.0 / (32 * n_steps)):
            slip = frictionless_slip(res.x, x_prev, st_["lagged"][0], lagged_at(res.x, t_try),
                                     mold, t_prev, t_try)
            ok = slip <= lim
        return ok, (res, problem_k, n_pairs, load, dt_k, time.perf_counter() - t1, c_scale)

    def mark_reached():
        # the last accepted state is at a target load
        requested.append(len(states) - 1)
        if bar is not None:
            bar.update(1)

    def accept(t_prev, t_try, payload, cut, reached, lag_from=None, start_back=2):
        # lag_from: the step's start, from which a friction pass measures its slip;
        # start_back: how many states before this one that start is (for the adjoint)
        res, problem_k, n_pairs, load, dt_k, sec, c_scale = payload
        x, x_prev = res.x, st_["x"]
        e, f, pen = _diagnostics(problem_k, x, params, load, area, t_try)
        if opt.keep_lagged:
            lagged.append({"t": t_try, "t_prev": t_prev, "dt": dt_k, "c_scale": c_scale,
                           "friction_pass": lag_from is not None, "start_back": start_back})
        st = dict(t=float(t_try), newton_iterations=int(res.iterations),
                  factorizations=int(res.factorizations),
                  reused_iterations=int(res.reused_iterations),
                  failed_line_searches=int(res.failed_line_searches),
                  residual=float(res.residual_norm), cutbacks=cut, seconds=sec,
                  converged=bool(res.converged), message=res.message,
                  stable=res.stable, saddle_escapes=int(res.saddle_escapes),
                  energy_J=float(res.energy), stage=stage["name"])
        if plate is not None:
            st["holder_plate_height_m"] = plate.plate_height(x)
        lagged_new = lagged_at(x, t_try)
        if scene.tool_friction_term:
            x_ref = x_prev if lag_from is None else lag_from
            st["frictionless_slip_m"] = frictionless_slip(
                x, x_ref, st_["lagged"][0], lagged_new, mold, t_prev, t_try)
            st["normal_force_change"] = normal_force_change(st_["lagged"][0],
                                                            lagged_new[0])
        if self_contact is not None:
            st["self_contact_pairs"] = n_pairs
            st["self_intersecting_pairs"] = int(len(self_contact["ipc"].intersecting_pairs(x)))
            e["self_contact"] = float(self_contact["ipc"].energy(x))
            step_terms.append(problem_k.terms[len(problem.terms):])
        states.append(x)
        loads.append(t_try)
        stats.append(st)
        forces.append(f)
        pens.append(pen)
        for name, v in e.items():
            energies.setdefault(name, []).append(v)
        # the flat start is not an equilibrium: extrapolate only between solved states
        # (after a friction pass, from the step's start: x_prev is the last pass, at t)
        x_back = x_prev if lag_from is None else lag_from
        st_.update(x_pp=x_back if len(states) > 1 else None,
                   t_pp=t_prev if len(states) > 1 else 0.0, x=x,
                   v=(x - x_prev) / dt_k if dt_k else np.zeros_like(x),
                   lagged=lagged_new)
        if reached:
            mark_reached()
        if bar is not None:
            bar.set_postfix(stroke=f"{t_try * mold.stroke * 1e3:.1f}mm",
                            newton=res.iterations, cut=cut, refresh=False)
        if opt.callback is not None:
            opt.callback(len(states) - 1, x, st)

    # stages (quasi-static only): "settle" -- the sheet laid on the die top sags under its
    # own weight at zero stroke (a step with the quasi-static inertia, then one without
    # it: friction, lagged from the first, holds the in-plane modes); "press" -- the
    # load steps; "relax" -- the final state solved again without the inertia, which
    # otherwise leaves a force c |x_k - x_{k-1}| per node in the equilibrium
    staged = scene.quasi_static
    stage = {"name": "press"}

    def extra_step(t, c_scale, name, final):
        stage["name"] = name
        ok, payload = attempt(t, t, final, c_scale)
        if ok:
            accept(t, t, payload, 0, False)
        return ok, payload

    def press_attempt(t_prev, t_try, final):
        # with a relaxation to follow, the last press step is not the final state
        return attempt(t_prev, t_try, final and not (scene.relax and staged))

    passes = scene.friction_passes if (staged and scene.tool_friction_term) else 0

    def press_accept(t_prev, t_try, payload, cut, reached):
        x_a = st_["x"]
        accept(t_prev, t_try, payload, cut, reached and passes == 0)
        for j in range(passes):
            if stats[-1]["normal_force_change"] <= scene.friction_tol:
                if reached:
                    mark_reached()
                return
            # the step again from its start x_a, with the normal forces of its last
            # solution
            res0, c_scale = payload[0], payload[6]
            load = make_load(t_try, t_prev, x_a, np.zeros_like(x_a), *st_["lagged"], None,
                             c_scale)
            t1 = time.perf_counter()
            res, problem_k, n_pairs = _solve_step(
                problem, np.asarray(res0.x), params, load, self_contact,
                gtol=gtol_path, max_iter=opt.max_newton, max_step=mstep,
                callback=opt.newton_callback, hessian=opt.hessian, escape_saddles=0,
                reuse_factor=int(opt.reuse_factor), hosts=hosts)
            if not (res.converged and np.all(np.isfinite(res.x))):
                settings.setdefault("friction_pass_failures", []).append(float(t_try))
                if reached:
                    mark_reached()
                return
            stage["name"] = "press-friction"
            payload = (res, problem_k, n_pairs, load, None, time.perf_counter() - t1, c_scale)
            accept(t_prev, t_try, payload, 0, reached and j == passes - 1,
                   lag_from=x_a, start_back=j + 2)
            stage["name"] = "press"

    ts = time.perf_counter()
    code, failed = RESULTS.successful, None
    try:
        if scene.settle and staged:
            for c_scale in ((1.0, 0.0) if scene.relax else (1.0,)):
                ok, payload = extra_step(0.0, c_scale, "settle", False)
                if not ok:
                    code, failed = RESULTS.load_step_failed, payload
                    break
        if code == RESULTS.successful:
            stage["name"] = "press"
            code, failed = step_loads([(k + 1) / n_steps for k in range(n_steps)],
                                      press_attempt, press_accept,
                                      max_cutbacks=opt.max_cutbacks)
        if code == RESULTS.successful and scene.relax and staged:
            ok, payload = extra_step(float(loads[-1]), 0.0, "relax", True)
            if ok:
                requested[-1] = len(states) - 1
            settings["relaxed"] = bool(ok)
            if not ok:
                settings["relax_message"] = payload[0].message
    except KeyboardInterrupt:
        code = RESULTS.interrupted
    finally:
        if bar is not None:
            bar.close()
    status = message(code)
    if code == RESULTS.load_step_failed:
        res, load = failed[0], failed[3]
        status = (f"failed: step to t={float(load['t']):.4f} did not converge after "
                  f"{opt.max_cutbacks} cut-backs ({res.message})")
    solve_s = time.perf_counter() - ts
    k = len(states)
    nb = len(mold.bodies)
    stroke = float(scene.process.stroke_m)
    return DrapeResult(
        scene=scene, params=params, x0=x0,
        states=np.asarray(states).reshape(k, n, 3), loads=np.asarray(loads),
        stroke_m=np.asarray(loads) * stroke, requested=requested, step_stats=stats,
        contact_force_N=np.asarray(forces).reshape(k, nb, 3),
        max_penetration_m=np.asarray(pens), energies={n_: np.asarray(v) for n_, v in
                                                      energies.items()},
        timings=dict(compile_s=compile_s, solve_s=solve_s,
                     total_s=time.perf_counter() - t_start),
        result=int(code), status=status, settings=settings, lagged=lagged, problem=problem,
        step_terms=step_terms,
        host_terms=([] if self_contact is None else [self_contact["ipc"]]) + list(hosts))


# ----------------------------------------------------------------------------- adjoint


def _step_load(xkm1, xkm2, p, aux):
    """Load dict of step k as a function of the two previous states and the parameters
    (lagged contact data of x_{k-1}; BDF1 predictor xhat). For a friction pass ``xkm2``
    is the step's start (``aux['start_back']`` states back)."""
    if aux.get("friction_pass"):
        # a friction pass: normal forces of x_{k-1} (the step's last solution, at t),
        # slip and inertia from the step's start
        lam, nrm = _lagged(xkm1, aux["t"], p["mold"], aux["area"], p["kappa"], p["gap"],
                           p["delta"])
        return {"t": aux["t"], "t_prev": aux["t_prev"], "x_prev": xkm2, "lam_prev": lam,
                "nrm_prev": nrm, "xhat": xkm2, "c": aux["c_qs"] * aux["c_scale"]}
    lam, nrm = _lagged(xkm1, aux["t_prev"], p["mold"], aux["area"], p["kappa"], p["gap"],
                       p["delta"])
    if aux["qs"]:
        c, xhat = aux["c_qs"] * aux["c_scale"], xkm1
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

    Implicit adjoint over every accepted step: each step satisfies g_k(x_k; x_{k-1},
    x_{k-2}, theta) = grad Phi_k = 0, so going backwards H_k lambda_k = dL/dx_k -
    sum_{j=k+1,k+2} (d g_j / d x_k)^T lambda_j with the exact Hessian H_k, and
    dL/dtheta = partial L - sum_k (d g_k / d theta)^T lambda_k. One sparse factorisation
    per step, mixed second derivatives by VJPs of the gradient; no unrolled Newton
    iterations. The lagged friction data are functions of the previous state, so friction
    couples the steps. Held DOFs (``fixed_mask``) are constants.

    Returns (value, d loss / d params (a pytree like ``result.params``), d loss / d x0
    (n, 3): the flat start's cotangent, through the inertia and lagged terms of step 1).
    """
    from jaxtex.solve.adjoint import implicit_trajectory_adjoint
    from jaxtex.solve.host_terms import hessian_with_host

    if not result.lagged or len(result.lagged) != len(result.states):
        raise JaxtexError("trajectory_adjoint needs a result of solve_drape with "
                          "DrapeOptions(keep_lagged=True)")
    params = result.params if params is None else params
    scene = result.scene
    mold_area = node_areas(scene.mesh)
    qs = scene.quasi_static
    K = len(result.states)
    X = [jnp.asarray(result.x0)] + [jnp.asarray(s) for s in result.states]  # X[k], k=0..K
    c_qs = jnp.full(scene.mesh.n_nodes, scene.constants.qs_c_N_per_m) if qs else None

    def aux_of(k):
        lg = result.lagged[k - 1]
        return {"t": jnp.asarray(lg["t"]), "t_prev": jnp.asarray(lg["t_prev"]),
                "area": mold_area, "c_qs": c_qs, "mesh": scene.mesh, "qs": qs,
                "c_scale": float(lg.get("c_scale", 1.0)),
                "friction_pass": bool(lg.get("friction_pass", False)),
                "dt": None if qs else float(lg["dt"]),
                "dt_prev": (float(result.lagged[k - 2]["dt"]) if (k >= 2 and not qs)
                            else None)}

    def back(k):
        # states between step k and the second state its load reads: a friction pass
        # reads its step's start, any other step x_{k-2}
        lg = result.lagged[k - 1]
        return int(lg.get("start_back", 2)) if lg.get("friction_pass") else 2

    def hessian_of(k):
        xkm2 = X[k - back(k)] if k >= back(k) else X[0]
        load = _step_load_jit(X[k - 1], xkm2, params, aux_of(k))
        problem = result.step_problem(k - 1)
        # the self-contact barrier's exact Hessian too (it depends on x only)
        return hessian_with_host(problem, X[k], params, load, project=False,
                                 fixed_mask=problem.fixed_mask, host_terms=result.host_terms)

    def residual_vjp(k, lam):
        xkm2 = X[k - back(k)] if k >= back(k) else X[0]
        c1, c2, cp = _step_vjp(result.step_problem(k - 1), X[k], X[k - 1], xkm2, params,
                               aux_of(k), lam)
        for term in result.host_terms:
            # host terms read parameters on the host: their mixed derivatives in closed
            # form -- the self-contact barrier's d g / dt (IPCSelfContact.thickness_
            # partials), the holder plate's d g / dp = A_0 d g / dF (PlateHolder)
            if hasattr(term, "thickness_partials") and term.thickness > 0:
                _, dg_dt = term.thickness_partials(np.asarray(X[k]), DHAT_PER_THICKNESS)
                cp = {**cp, "self_contact_m": cp["self_contact_m"]
                      + jnp.sum(jnp.asarray(dg_dt) * lam)}
            if hasattr(term, "force_partials"):
                dg_dp = term.pressure_area_m2 * term.force_partials(np.asarray(X[k]))
                m = cp["mold"]
                cp = {**cp, "mold": eqx.tree_at(
                    lambda q: q.blank_holder_pressure, m,
                    m.blank_holder_pressure + jnp.sum(jnp.asarray(dg_dp) * lam))}
        # step 1's x_{k-2} is the start state too, but its load does not depend on it
        return c1, (c2 if k >= back(k) else None), cp

    value, (dL_dx, dL_dp) = jax.value_and_grad(loss_fn, argnums=(0, 1))(jnp.stack(X[1:]),
                                                                         params)
    grad_p, w0 = implicit_trajectory_adjoint(K, hessian_of, residual_vjp,
                                             lambda k: dL_dx[k - 1], grad0=dL_dp,
                                             second_back=back)
    return float(value), grad_p, jnp.zeros_like(X[0]) if w0 is None else jnp.asarray(w0)


def scene_vjp(result: DrapeResult, states_cotangent) -> DrapeScene:
    """Cotangent of the scene (a DrapeScene-shaped pytree) for a cotangent
    ``states_cotangent`` (len(requested), n, 3) of the states at the target loads:
    :func:`trajectory_adjoint` of the linear loss, then the VJP of :func:`scene_params`
    and :func:`scene_x0`. Mesh geometry and imperfection shape get zero cotangents."""
    idx = jnp.asarray(result.requested, dtype=int)
    ct = jnp.asarray(states_cotangent)

    def linear(states, params):
        return jnp.sum(states[idx] * ct)

    _, gp, gx0 = trajectory_adjoint(result, linear)
    _, vjp = jax.vjp(lambda s: (scene_params(s), scene_x0(s)), result.scene)
    (g_scene,) = vjp((gp, gx0))
    return g_scene


# ----------------------------------------------------------------------------- convenience


def drape(fabric_or_stiffness, mold: Mold | str = "punch_die", *, cut_angle_deg=0.0,
          rotation_deg=0.0, offset_m=(0.0, 0.0), g=None, tool_friction=None,
          stroke_m=None, mosaic: dict | None = None, options: DrapeOptions | None = None,
          **kw) -> DrapeResult:
    """Build a scene (:func:`drape_scene`) and solve it (:func:`solve_drape`): the host
    entry point of the CLI and of scripts. Process values by keyword (``g`` m/s^2,
    ``tool_friction`` Coulomb coefficient, ``cut_angle_deg``, ``rotation_deg``,
    ``offset_m``, ``stroke_m``; the blank-holder pressure is the mould's; ``g`` and
    ``tool_friction`` default to the ``physics`` preset's, 0 in "seed"); ``mosaic``
    dict(n_tiles, tile_fraction, stiff_factor, soft_factor[, edge_m]); scene keywords
    of :func:`drape_scene`; :class:`DrapeOptions` fields by keyword or as ``options``.
    For gradients use :func:`jaxtex.scenes.differentiable.drape_states`.
    """
    opt_names = {f.name for f in dataclasses.fields(DrapeOptions)}
    okw = {k: kw.pop(k) for k in list(kw) if k in opt_names}
    if options is not None and okw:
        raise JaxtexError(f"give DrapeOptions either as options= or as keywords, not both "
                          f"({sorted(okw)})")
    options = options or DrapeOptions(**okw)
    from jaxtex.scenes.physics import physics_preset

    ph = physics_preset(kw.get("physics", "seed"))
    g = ph.gravity_m_per_s2 if g is None else g
    tool_friction = ph.tool_friction if tool_friction is None else tool_friction
    for name, v in (("cut_angle_deg", cut_angle_deg), ("g", g),
                    ("tool_friction", tool_friction), ("rotation_deg", rotation_deg)):
        if not math.isfinite(float(v)):
            raise JaxtexError(f"{name} must be finite, got {v!r}")
    if isinstance(mold, str):
        mold = mold_from_name(mold)
    if not isinstance(mold, Mold):
        raise JaxtexError(f"mold must be a jaxtex.mold.Mold or a name, got {type(mold).__name__}")
    process = Process(cut_angle_deg=cut_angle_deg, rotation_deg=rotation_deg,
                      offset_m=offset_m, gravity_m_per_s2=g, tool_friction=tool_friction,
                      blank_holder_pressure_Pa=float(mold.blank_holder_pressure),
                      stroke_m=mold.stroke if stroke_m is None else stroke_m)
    scene = drape_scene(fabric_or_stiffness, process, mold, **kw)
    if mosaic is not None:
        scene = eqx.tree_at(lambda s: s.material, scene,
                            mosaic_material(scene.material, scene.mesh, mosaic))
    return solve_drape(scene, options)
