r"""Shear-frame (picture-frame) scene: the homogeneous fast-path model with switchable effects.

A :class:`ShearFrameScene` is everything the homogeneous picture-frame model needs (the
unit-cell shear law, the frame and specimen sides, the membrane stiffness A of the fabric)
plus the fields of the shear-frame effects of ``spec/measurement-case.md``, each at a
value where it is the nominal model:

* ``misalignment_rad`` (rad; effect ``misalignment``): nominal 0;
* ``compaction_onset_rad`` (rad) and ``compaction_stiffness_N_per_m`` (N/m per rad^2,
  i.e. J/m^2/rad^2; effect ``compaction``): nominal stiffness 0 (any onset);
* ``clamp_force_limit_N`` (N; effect ``clamp_slip``): nominal inf.

:func:`frame_force` gives the crosshead force F(d) (N) at crosshead travel d (m). Every
effect is a change of the *model* (an energy term or a boundary condition), never a
correction of the computed curve:

**Kinematics.** The rigid bars impose the homogeneous in-plane deformation
F(gamma) = [[cos g/2, sin g/2], [sin g/2, cos g/2]]
(:func:`jaxtex.scenes.shear_frame.deformation_gradient`) with gamma = gamma(d) the frame's
shear angle. The yarns make the angle alpha (``misalignment_rad``, counter-clockwise) with
the bars: material axes R(alpha) e_i, deformed yarn tangents a_i = F R e_i, right
Cauchy-Green tensor in material axes C = (F R)^T (F R), Green strain E = (C - I)/2.

**Energy per reference area** (J/m^2) as a function of the frame angle:

.. math::  W(\gamma) = W_{law}(\gamma_y) + \tfrac12\, e\cdot A' e
           + \tfrac12\, k\, r(\gamma_y - \gamma_c)^2,

* gamma_y = atan2(C12, det F) is the change of the angle between the deformed yarns
  (sin gamma_y = a1.a2 / (|a1||a2|)); for this frame tan gamma_y = tan(gamma) cos(2 alpha),
  so gamma_y = gamma when alpha = 0;
* W_law is the unit-cell shear law (:func:`jaxtex.unitcell.shear.energy_density`);
* e = [E11, E22, 2 E12] and A' is the membrane Voigt matrix A (N/m, material axes,
  :mod:`jaxtex.sheet.material`) with its a1212 entry set to 0 (the law carries all of the
  in-plane shear, as in the 3-D sheet path): the yarn-stretch energy of misalignment.
  Pure shear keeps bar-parallel yarns inextensible (E11 = E22 = 0 at alpha = 0; for
  alpha != 0, E11 = -E22 = sin(gamma) sin(2 alpha) / 2), so this term vanishes at
  alpha = 0 and grows as alpha^2;
* the compaction term: k (``compaction_stiffness_N_per_m``, N/m per rad^2) the extra
  stiffness of yarn jamming and fold self-contact beyond the onset angle gamma_c
  (``compaction_onset_rad``), r(x) = w softplus(x / w) a smooth ramp (C-infinity,
  r(x) -> max(x, 0) as w -> 0) of width w = :data:`COMPACTION_WIDTH_RAD` (1 deg). Its
  torque per area is k r(x) sigmoid(x / w) -> k (gamma_y - gamma_c) well above the onset,
  0 well below; exactly 0 everywhere when k = 0.

The fabric force is the energy method's F_fab = L_f^2 dW/dd = L_f^2 (dW/dgamma)
dgamma/dd (dW/dgamma by forward-mode autodiff, with the law's analytic torque), which at
the nominal values is :func:`jaxtex.scenes.shear_frame.fast_force`.

**Clamp slip** (``clamp_force_limit_N`` = F_lim): a rigid-plastic element in series with
the fabric at the clamps. Below the limit the clamps hold (rigid: the fabric follows the
frame, F = F_fab(d)); when the transmitted force reaches F_lim the fabric slips out of the
clamps at constant force F_lim and stops deforming (plastic; for monotonic loading of a
monotonic F_fab). The transmitted force is F = min(F_fab, F_lim), smoothed for gradients:
F = F_fab - w softplus((F_fab - F_lim) / w), evaluated in the equal form without
cancellation, min(F_fab, F_lim) - w softplus(-|F_fab - F_lim| / w), with the width
w = :data:`CLAMP_SLIP_WIDTH` * F_lim (2 %);
F <= min(F_fab, F_lim) always, F = F_fab up to a relative w e^{-(F_lim - F_fab)/w} below
the limit (< 1e-10 at F_fab <= F_lim / 2), -> F_lim above it; exactly F_fab when
F_lim = inf (double ``jnp.where``, so ``jax.grad`` at F_lim = inf is 0, not NaN).
"""

from __future__ import annotations

import math

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from jaxtex.errors import JaxtexError, require_positive
from jaxtex.scenes.shear_frame import (
    DEFAULT_FRAME_SIDE,
    deformation_gradient,
    dgamma_dtravel,
    shear_angle,
)
from jaxtex.unitcell import shear as sl

COMPACTION_WIDTH_RAD = math.radians(1.0)
"""Smoothing width w (rad) of the compaction ramp r(x) = w softplus(x / w)."""

CLAMP_SLIP_WIDTH = 0.02
"""Smoothing width of the clamp-slip min, as a fraction of the force limit."""

DEFAULT_COMPACTION_ONSET_RAD = math.radians(40.0)


class ShearFrameScene(eqx.Module):
    """The homogeneous picture-frame model with its effect fields (module docstring).

    Fields (SI, JAX float64 scalars unless stated): ``law`` the unit-cell shear law;
    ``A_voigt`` (3,3) membrane stiffness (N/m) in material axes, Voigt [E11, E22, 2 E12]
    (its [2,2] entry is not used: the law carries the shear); ``frame_side_m`` pin-to-pin
    bar length L (m); ``fabric_side_m`` side L_f of the clamped square (m);
    ``misalignment_rad`` yarn angle to the bars (rad, nominal 0); ``compaction_onset_rad``
    (rad) and ``compaction_stiffness_N_per_m`` (N/m per rad^2, nominal 0);
    ``clamp_force_limit_N`` (N, nominal inf: the clamps never slip).
    """

    law: sl.ShearLaw
    A_voigt: jax.Array
    frame_side_m: jax.Array
    fabric_side_m: jax.Array
    misalignment_rad: jax.Array
    compaction_onset_rad: jax.Array
    compaction_stiffness_N_per_m: jax.Array
    clamp_force_limit_N: jax.Array


def _concrete(x) -> bool:
    return not isinstance(x, jax.core.Tracer)


def shear_frame_scene(law: sl.ShearLaw, A_voigt, *, frame_side_m=DEFAULT_FRAME_SIDE,
                      fabric_side_m=None) -> ShearFrameScene:
    """The nominal scene (every effect off) of a picture frame of bar length
    ``frame_side_m`` (m) holding a square of side ``fabric_side_m`` (m, default the frame
    side) of a fabric with shear law ``law`` and membrane Voigt matrix ``A_voigt`` (3,3,
    N/m, material axes). Host-side validation (one-line :class:`JaxtexError`) of concrete
    values; traced values pass unchecked."""
    if not isinstance(law, sl.ShearLaw):
        raise JaxtexError(f"law must be a jaxtex.unitcell.shear.ShearLaw, got "
                          f"{type(law).__name__}")
    L = frame_side_m
    lf = L if fabric_side_m is None else fabric_side_m
    if _concrete(L):
        require_positive("frame_side_m", L, "m")
    if _concrete(lf):
        require_positive("fabric_side_m", lf, "m")
    if _concrete(L) and _concrete(lf) and float(lf) > float(L) * (1 + 1e-9):
        raise JaxtexError(f"fabric_side_m = {float(lf)!r} m exceeds frame_side_m = "
                          f"{float(L)!r} m")
    if _concrete(A_voigt):
        A = np.asarray(A_voigt, dtype=float)
        if A.shape != (3, 3):
            raise JaxtexError(f"A_voigt must be a (3, 3) Voigt matrix in N/m, got shape "
                              f"{A.shape}")
        if not np.all(np.isfinite(A)):
            raise JaxtexError(f"A_voigt must be finite, got {A.tolist()}")
        if not np.allclose(A, A.T, rtol=1e-10, atol=1e-14 * max(np.abs(A).max(), 1e-300)):
            raise JaxtexError(f"A_voigt must be symmetric, got {A.tolist()}")
        if np.linalg.eigvalsh(A[:2, :2]).min() <= 0:
            raise JaxtexError(f"A_voigt's normal block [[A11, A12], [A12, A22]] must be "
                              f"positive definite (yarn stretch stiffness), got "
                              f"{A[:2, :2].tolist()} N/m")
    return ShearFrameScene(
        law=law,
        A_voigt=jnp.asarray(A_voigt, float),
        frame_side_m=jnp.asarray(L, float),
        fabric_side_m=jnp.asarray(lf, float),
        misalignment_rad=jnp.zeros(()),
        compaction_onset_rad=jnp.asarray(DEFAULT_COMPACTION_ONSET_RAD, float),
        compaction_stiffness_N_per_m=jnp.zeros(()),
        clamp_force_limit_N=jnp.asarray(math.inf, float),
    )


# ------------------------------------------------------------------ the model


def yarn_state(scene: ShearFrameScene, gamma):
    """(gamma_y, e) at the frame angle ``gamma`` (rad, any shape): the change of the angle
    between the deformed yarns (rad, same shape) and the Green strain
    e = [E11, E22, 2 E12] (shape (*gamma.shape, 3)) in the (misaligned) material axes,
    under the frame's F(gamma)."""
    gamma_y, (e11, e22, e12x2) = _yarn_state(scene, jnp.asarray(gamma, float))
    return gamma_y, jnp.stack([e11, e22, e12x2], axis=-1)


def _yarn_state(scene, gamma):
    # written out elementwise (no small matrix products): cheaper to compile under
    # nested autodiff than einsums over a batch of 2x2 matrices
    a = scene.misalignment_rad
    ca, sa = jnp.cos(a), jnp.sin(a)
    F = deformation_gradient(gamma)                   # (2, 2, *shape)
    # yarn tangents a_1 = F R e_1, a_2 = F R e_2, R = [[ca, -sa], [sa, ca]]
    a1x, a1y = F[0, 0] * ca + F[0, 1] * sa, F[1, 0] * ca + F[1, 1] * sa
    a2x, a2y = F[0, 1] * ca - F[0, 0] * sa, F[1, 1] * ca - F[1, 0] * sa
    c11, c22, c12 = a1x**2 + a1y**2, a2x**2 + a2y**2, a1x * a2x + a1y * a2y
    det_f = F[0, 0] * F[1, 1] - F[0, 1] * F[1, 0]
    # sin gamma_y = c12 / sqrt(c11 c22), cos gamma_y = det F / sqrt(c11 c22) (det R = 1)
    gamma_y = jnp.arctan2(c12, det_f)
    return gamma_y, (0.5 * (c11 - 1.0), 0.5 * (c22 - 1.0), c12)


def _extra_energy(scene: ShearFrameScene, gamma_y, e):
    """Stretch (1/2 e.A e without the a1212 entry) + compaction energy per reference
    area (J/m^2)."""
    A = scene.A_voigt
    e1, e2, e3 = e
    w_stretch = (0.5 * A[0, 0] * e1**2 + 0.5 * A[1, 1] * e2**2 + A[0, 1] * e1 * e2
                 + (A[0, 2] * e1 + A[1, 2] * e2) * e3)
    w = COMPACTION_WIDTH_RAD
    ramp = w * jax.nn.softplus((gamma_y - scene.compaction_onset_rad) / w)
    w_comp = 0.5 * scene.compaction_stiffness_N_per_m * ramp**2
    return w_stretch + w_comp


def _clamp_slip(force, limit):
    """Smooth min(force, limit) = min - w softplus(-|force - limit| / w) (the same as
    force - w softplus((force - limit) / w), in the form without cancellation), w a
    fraction of the limit; ``force`` unchanged where the limit is inf."""
    finite = jnp.isfinite(limit)
    lim = jnp.where(finite, limit, 1.0)
    w = CLAMP_SLIP_WIDTH * lim
    capped = jnp.minimum(force, lim) - w * jax.nn.softplus(-jnp.abs(force - lim) / w)
    return jnp.where(finite, capped, force)


def fabric_force(scene: ShearFrameScene, travel_m):
    """Force (N) the fabric alone needs at crosshead travel ``travel_m`` (m, any shape):
    the energy method without the clamp-slip boundary condition."""
    L, lf = scene.frame_side_m, scene.fabric_side_m
    g = shear_angle(jnp.asarray(travel_m, float), L)

    def state(t):
        gy, e = _yarn_state(scene, t)
        return gy, _extra_energy(scene, gy, e)

    # elementwise: every point depends on its own angle only, so a forward-mode
    # derivative with unit tangents is dW/dgamma at every point at once
    (gy, _), (dgy, dwx) = jax.jvp(state, (g,), (jnp.ones_like(g),))
    dW_dg = sl.torque(scene.law, gy) * dgy + dwx
    return lf**2 * dW_dg * dgamma_dtravel(g, L)


@jax.jit
def frame_force(scene: ShearFrameScene, travel_m):
    """Crosshead force F(d) (N) at travel ``travel_m`` (m, any shape; same shape out).

    Pure JAX: jit/grad/vmap-safe in every field of ``scene`` and in the travel; no
    validation; jitted (compiled once per travel shape). At the nominal effect values equal
    to :func:`jaxtex.scenes.shear_frame.fast_force` to rounding.
    """
    return _clamp_slip(fabric_force(scene, travel_m), scene.clamp_force_limit_N)
