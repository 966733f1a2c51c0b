"""Drape effects: ``tool_friction``, ``gravity``, ``cut_rotation``, ``placement_offset``,
``anisotropy`` (the vocabulary of ``spec/measurement-case.md``) and ``self_contact``.

Each is an :class:`~jaxtex.effects.base.Effect` acting on a
:class:`~jaxtex.scenes.drape.DrapeScene`; ``apply`` changes the scene (a process field,
a material field or a switched-on energy term) with :func:`equinox.tree_at`, so
``jax.grad`` of a solved drape with respect to an effect parameter passes through it.

=================  ==================  ==========================  ==================
effect             parameters (unit)   nominal                     scale()
=================  ==================  ==========================  ==================
tool_friction      mu (-)              the scene's tool friction   0.2
gravity            g (m/s^2)           the scene's gravity         9.81
cut_rotation       angle_deg (deg)     0                           0.5 deg
placement_offset   dx, dy (m)          0, 0                        1 mm
anisotropy         ratio (-)           1                           0.2
self_contact       thickness_m (m)     0 (off)                     0.5 mm
=================  ==================  ==========================  ==================

``tool_friction`` and ``gravity`` *replace* the scene's value (the spec: an effect's
parameter replaces the nominal value where the case's ``[process]`` states one), so
their nominal is the scene's own value (:meth:`Effect.nominal` with the scene).
``cut_rotation`` and ``placement_offset`` add to the scene's placement (a rotation about
the mould axis of the whole specimen, edges and yarns; a shift of its centre).
``anisotropy`` multiplies a1111 by sqrt(ratio) and divides a2222 by sqrt(ratio) in every
element, so a1111/a2222 becomes ``ratio`` times the nominal one at the same geometric
mean. ``self_contact`` switches on the IPC self-contact barrier of
:mod:`jaxtex.sheet.ipc_contact` with the fabric thickness ``thickness_m`` as minimum
distance (a host term that depends on x only: gradients hold the thickness fixed, its
derivative is not propagated). Scales are the
sizes a forming engineer would call typical: a glass-on-steel friction coefficient of
0.2, one g, the 0.5 deg / 1 mm placement tolerance a scan may carry, a 20 % error of
the warp/weft stiffness ratio, half a millimetre of fabric thickness.
"""

from __future__ import annotations

import dataclasses
import math

import equinox as eqx
import jax
import jax.numpy as jnp

from jaxtex.effects.base import Effect, concrete_scalar
from jaxtex.errors import JaxtexError
from jaxtex.scenes.drape import DrapeScene


def _f64(x):
    return jnp.asarray(x, float)


def _concrete_float(x):
    return concrete_scalar("effect", "parameter", x)


def _check(effect: str, name: str, x, ok, expected: str):
    v = _concrete_float(x)
    if v is not None and not (math.isfinite(v) and ok(v)):
        raise JaxtexError(f"{effect} {name} must be {expected}, got {v!r}")
    return _f64(x)


def _same(value, current) -> bool:
    """Whether a concrete effect value equals the scene's (then apply is the identity)."""
    v, c = _concrete_float(value), _concrete_float(current)
    return v is not None and c is not None and v == c


class ToolFriction(Effect):
    """Coulomb friction ``mu`` between fabric and punch and die (replaces the scene's)."""

    name = "tool_friction"
    mu: jax.Array

    def __init__(self, mu=0.0):
        self.mu = _check(self.name, "mu", mu, lambda v: v >= 0, "a coefficient >= 0")

    def params(self) -> dict:
        return {"mu": self.mu}

    def nominal(self, scene=None) -> ToolFriction:
        return ToolFriction(0.0 if scene is None else scene.process.tool_friction)

    def scale(self) -> dict:
        return {"mu": 0.2}

    def apply(self, scene):
        self.require_scene(scene, DrapeScene, "drape scene")
        if _same(self.mu, scene.process.tool_friction):
            return scene
        return self.switched_on(scene)

    def switched_on(self, scene):
        self.require_scene(scene, DrapeScene, "drape scene")
        # with friction the path is physics: every step to the final tolerance
        c = eqx.tree_at(lambda k: k.gtol_path_N, scene.constants, scene.constants.gtol_N)
        scene = dataclasses.replace(scene, tool_friction_term=True, constants=c)
        return eqx.tree_at(lambda s: s.process.tool_friction, scene, self.mu)


class Gravity(Effect):
    """Self-weight ``g`` (m/s^2) of the fabric along -z (replaces the scene's)."""

    name = "gravity"
    g: jax.Array

    def __init__(self, g=0.0):
        self.g = _check(self.name, "g", g, lambda v: v >= 0, "an acceleration >= 0 m/s^2")

    def params(self) -> dict:
        return {"g": self.g}

    def nominal(self, scene=None) -> Gravity:
        return Gravity(0.0 if scene is None else scene.process.gravity_m_per_s2)

    def scale(self) -> dict:
        return {"g": 9.81}

    def apply(self, scene):
        self.require_scene(scene, DrapeScene, "drape scene")
        if _same(self.g, scene.process.gravity_m_per_s2):
            return scene
        from jaxtex.scenes.drape import with_gravity

        return with_gravity(scene, self.g)

    def switched_on(self, scene, g_scale: float = 9.81):
        """:meth:`apply`; a weightless value gets the force tolerance of ``g_scale``
        (m/s^2), since a zero weight sets no force scale."""
        self.require_scene(scene, DrapeScene, "drape scene")
        v = _concrete_float(self.g)
        if v is None or v > 0:
            return self.apply(scene)
        from jaxtex.scenes.drape import with_gravity

        return eqx.tree_at(lambda s: s.process.gravity_m_per_s2,
                           with_gravity(scene, g_scale), self.g)


class CutRotation(Effect):
    """The whole specimen (edges and yarns) placed rotated by ``angle_deg`` about the
    mould axis (counter-clockwise from +z), added to the scene's placement."""

    name = "cut_rotation"
    angle_deg: jax.Array

    def __init__(self, angle_deg=0.0):
        self.angle_deg = _check(self.name, "angle_deg", angle_deg, lambda v: abs(v) <= 180,
                                "an angle in [-180, 180] deg")

    def params(self) -> dict:
        return {"angle_deg": self.angle_deg}

    def nominal(self, scene=None) -> CutRotation:
        return CutRotation(0.0)

    def scale(self) -> dict:
        return {"angle_deg": 0.5}

    def apply(self, scene):
        self.require_scene(scene, DrapeScene, "drape scene")
        return eqx.tree_at(lambda s: s.process.rotation_deg, scene,
                           scene.process.rotation_deg + self.angle_deg)


class PlacementOffset(Effect):
    """The specimen centre placed at (``dx``, ``dy``) m off the mould axis, added to the
    scene's placement."""

    name = "placement_offset"
    dx: jax.Array
    dy: jax.Array

    def __init__(self, dx=0.0, dy=0.0):
        self.dx = _check(self.name, "dx", dx, lambda v: abs(v) < 1.0, "a shift in m")
        self.dy = _check(self.name, "dy", dy, lambda v: abs(v) < 1.0, "a shift in m")

    def params(self) -> dict:
        return {"dx": self.dx, "dy": self.dy}

    def nominal(self, scene=None) -> PlacementOffset:
        return PlacementOffset(0.0, 0.0)

    def scale(self) -> dict:
        return {"dx": 1e-3, "dy": 1e-3}

    def apply(self, scene):
        self.require_scene(scene, DrapeScene, "drape scene")
        return eqx.tree_at(lambda s: s.process.offset_m, scene,
                           scene.process.offset_m + jnp.stack([self.dx, self.dy]))


class Anisotropy(Effect):
    """a1111/a2222 ``ratio`` times the nominal one (a1111 * sqrt(ratio), a2222 /
    sqrt(ratio): same geometric mean), in every element."""

    name = "anisotropy"
    ratio: jax.Array

    def __init__(self, ratio=1.0):
        self.ratio = _check(self.name, "ratio", ratio, lambda v: v > 0, "a ratio > 0")

    def params(self) -> dict:
        return {"ratio": self.ratio}

    def nominal(self, scene=None) -> Anisotropy:
        return Anisotropy(1.0)

    def scale(self) -> dict:
        return {"ratio": 0.2}

    def apply(self, scene):
        self.require_scene(scene, DrapeScene, "drape scene")
        r = jnp.sqrt(self.ratio)
        f = jnp.array([[r, 1.0, 1.0], [1.0, 1.0 / r, 1.0], [1.0, 1.0, 1.0]])
        return eqx.tree_at(lambda s: s.material.A, scene, scene.material.A * f[None])


class SelfContact(Effect):
    """Contact of the sheet with itself, parts kept ``thickness_m`` (m) apart (the IPC
    barrier of :mod:`jaxtex.sheet.ipc_contact`; differentiable in the thickness through
    the barrier's closed-form thickness partials); 0 = off, the nominal."""

    name = "self_contact"
    thickness_m: jax.Array

    def __init__(self, thickness_m=0.0):
        self.thickness_m = _check(self.name, "thickness_m", thickness_m,
                                  lambda v: 0 <= v < 0.01, "a thickness in [0, 10 mm) in m")

    def params(self) -> dict:
        return {"thickness_m": self.thickness_m}

    def nominal(self, scene=None) -> SelfContact:
        return SelfContact(0.0 if scene is None else scene.self_contact_m)

    def scale(self) -> dict:
        return {"thickness_m": 5e-4}

    def apply(self, scene):
        self.require_scene(scene, DrapeScene, "drape scene")
        if _same(self.thickness_m, scene.self_contact_m):
            return scene
        return dataclasses.replace(scene, self_contact_term=True,
                                   self_contact_m=self.thickness_m)


DRAPE_EFFECTS = {e.name: e for e in (ToolFriction, Gravity, CutRotation, PlacementOffset,
                                     Anisotropy, SelfContact)}
