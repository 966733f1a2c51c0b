"""Shear-frame effects: ``misalignment``, ``compaction``, ``clamp_slip``.

Each is an :class:`~jaxtex.effects.base.Effect` acting on a
:class:`~jaxtex.scenes.frame_scene.ShearFrameScene` (the physics is documented there):
``apply`` sets the scene's effect fields with :func:`equinox.tree_at`, a pure JAX function
of the parameters, so ``jax.grad`` of :func:`~jaxtex.scenes.frame_scene.frame_force`
with respect to a parameter passes through it. Parameters follow the vocabulary of
``spec/measurement-case.md`` (angles in degrees, as the report's keys say; the scene
stores radians).

================  =============================  =================  ====================
effect            parameters (unit)              nominal            scale()
================  =============================  =================  ====================
misalignment      angle_deg (deg)                0                  2 deg
compaction        onset_deg (deg),               stiffness 0        40 deg,
                  stiffness (N/m per rad^2)      (onset kept)       100 N/m per rad^2
clamp_slip        force_limit (N)                inf                100 N
================  =============================  =================  ====================

Scales: a misalignment of a couple of degrees is what careful clamping leaves; jamming
and fold contact start around 40 deg of shear for common glass/carbon weaves; the
compaction stiffness is of the order of the unit-cell law's a1212 (tens to hundreds of
N/m, a torque increment k (gamma - onset) comparable to the nominal torque a1212 gamma a
few tenths of a radian past the onset); 100 N is the order of the crosshead force of a
400 mm frame at high shear.
"""

from __future__ import annotations

import math

import equinox as eqx
import jax
import jax.numpy as jnp

from jaxtex.effects.base import Effect, concrete_scalar
from jaxtex.errors import JaxtexError
from jaxtex.scenes.frame_scene import ShearFrameScene


def _f64(x):
    return jnp.asarray(x, float)


def _value(name, effect, x):
    return concrete_scalar(effect, name, x)


class Misalignment(Effect):
    """Yarns at ``angle_deg`` (deg, counter-clockwise) to the frame bars: they stretch
    under the frame's pure shear (energy 1/2 e.A e of the yarn Green strains) and the
    yarn angle changes less than the frame angle. Nominal: 0."""

    name = "misalignment"
    test = "shear_frame"
    angle_deg: jax.Array

    def __init__(self, angle_deg=0.0):
        v = _value("angle_deg", self.name, angle_deg)
        if v is not None and not (math.isfinite(v) and abs(v) < 45.0):
            raise JaxtexError(f"misalignment angle_deg = {v!r}, expected a value in "
                              "(-45, 45) deg")
        self.angle_deg = _f64(angle_deg)

    def params(self) -> dict:
        return {"angle_deg": self.angle_deg}

    def nominal(self) -> Misalignment:
        return Misalignment(0.0)

    def scale(self) -> dict:
        return {"angle_deg": _f64(2.0)}

    def apply(self, scene: ShearFrameScene) -> ShearFrameScene:
        self.require_scene(scene, ShearFrameScene, "shear-frame scene")
        return eqx.tree_at(lambda s: s.misalignment_rad, scene, jnp.deg2rad(self.angle_deg))


class Compaction(Effect):
    """Extra stiffening beyond the shear angle ``onset_deg`` (deg): energy per area
    1/2 k r(gamma_y - onset)^2 with ``stiffness`` k in N/m per rad^2 (J/m^2/rad^2) and r
    a smooth ramp of width 1 deg. Nominal: stiffness 0 (the onset is then irrelevant and
    kept)."""

    name = "compaction"
    test = "shear_frame"
    onset_deg: jax.Array
    stiffness: jax.Array

    def __init__(self, onset_deg=40.0, stiffness=0.0):
        o = _value("onset_deg", self.name, onset_deg)
        if o is not None and not (math.isfinite(o) and 0.0 <= o < 89.0):
            raise JaxtexError(f"compaction onset_deg = {o!r}, expected a value in [0, 89) deg")
        k = _value("stiffness", self.name, stiffness)
        if k is not None and not (math.isfinite(k) and k >= 0.0):
            raise JaxtexError(f"compaction stiffness = {k!r}, expected a finite value >= 0 "
                              "in N/m per rad^2")
        self.onset_deg = _f64(onset_deg)
        self.stiffness = _f64(stiffness)

    def params(self) -> dict:
        return {"onset_deg": self.onset_deg, "stiffness": self.stiffness}

    def nominal(self) -> Compaction:
        return Compaction(self.onset_deg, 0.0)

    def scale(self) -> dict:
        return {"onset_deg": _f64(40.0), "stiffness": _f64(100.0)}

    def apply(self, scene: ShearFrameScene) -> ShearFrameScene:
        self.require_scene(scene, ShearFrameScene, "shear-frame scene")
        return eqx.tree_at(lambda s: (s.compaction_onset_rad, s.compaction_stiffness_N_per_m),
                           scene, (jnp.deg2rad(self.onset_deg), self.stiffness))


class ClampSlip(Effect):
    """The clamps let the fabric slip at the transmitted force ``force_limit`` (N): a
    rigid-plastic element in series with the fabric (smoothed min over 2 % of the limit).
    Nominal: inf (no slip); ``jax.grad`` there is 0, not NaN."""

    name = "clamp_slip"
    test = "shear_frame"
    force_limit: jax.Array

    def __init__(self, force_limit=math.inf):
        v = _value("force_limit", self.name, force_limit)
        if v is not None and not v > 0.0:  # inf allowed, NaN rejected
            raise JaxtexError(f"clamp_slip force_limit = {v!r}, expected a value > 0 in N "
                              "(inf: no slip)")
        self.force_limit = _f64(force_limit)

    def params(self) -> dict:
        return {"force_limit": self.force_limit}

    def nominal(self) -> ClampSlip:
        return ClampSlip(math.inf)

    def scale(self) -> dict:
        return {"force_limit": _f64(100.0)}

    def apply(self, scene: ShearFrameScene) -> ShearFrameScene:
        self.require_scene(scene, ShearFrameScene, "shear-frame scene")
        return eqx.tree_at(lambda s: s.clamp_force_limit_N, scene, self.force_limit)


SHEAR_FRAME_EFFECTS = {e.name: e for e in (Misalignment, Compaction, ClampSlip)}
"""The shear-frame effects by their vocabulary name."""
