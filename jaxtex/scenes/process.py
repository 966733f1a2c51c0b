"""The forming process of a drape, as a differentiable parameter bundle.

Every field is a float64 JAX scalar (``offset_m`` a (2,) vector), so ``jax.grad`` of a
solved drape reaches each of them through the scene (:mod:`jaxtex.scenes.drape`):

* ``cut_angle_deg`` -- warp angle to the specimen edges (deg; the square is placed with
  its edges along the mould x, y axes). Rotates the yarns, not the square.
* ``rotation_deg`` -- the whole specimen (edges and yarns) rotated about the mould axis
  (deg, counter-clockwise seen from +z): a rigid rotation of the flat start.
* ``offset_m`` -- (dx, dy) placement of the specimen centre off the mould axis (m).
* ``gravity_m_per_s2`` -- self-weight of the fabric along -z (m/s^2; 0 = weightless).
* ``tool_friction`` -- Coulomb coefficient between fabric and punch and die (not the
  crossover friction of a fabric, which is ``FabricSpec.friction``).
* ``blank_holder_pressure_Pa`` -- flange pressure (Pa; 0 = no holder).
* ``stroke_m`` -- travel of the punch pole from the die-top plane (m; for the sphere the
  ball's rise, which may be 0: a fixed ball the sheet falls onto under gravity).

The nominal process of the preprint is all zeros (no weight, frictionless tools, centred,
unrotated) at the mould's own stroke.
"""

from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from jaxtex._types import Array, Float
from jaxtex.errors import JaxtexError


def _f64(x):
    return jnp.asarray(x, dtype=jnp.float64)


def _vec2(x):
    return jnp.broadcast_to(jnp.asarray(x, dtype=jnp.float64), (2,))


class Process(eqx.Module):
    """Process parameters of a drape (module docstring); SI units, angles in degrees."""

    cut_angle_deg: Float[Array, ""] = eqx.field(converter=_f64, default=0.0)
    rotation_deg: Float[Array, ""] = eqx.field(converter=_f64, default=0.0)
    offset_m: Float[Array, 2] = eqx.field(converter=_vec2, default=(0.0, 0.0))
    gravity_m_per_s2: Float[Array, ""] = eqx.field(converter=_f64, default=0.0)
    tool_friction: Float[Array, ""] = eqx.field(converter=_f64, default=0.0)
    blank_holder_pressure_Pa: Float[Array, ""] = eqx.field(converter=_f64, default=0.0)
    stroke_m: Float[Array, ""] = eqx.field(converter=_f64, default=0.1)


PROCESS_FIELDS = ("cut_angle_deg", "rotation_deg", "offset_m", "gravity_m_per_s2",
                  "tool_friction", "blank_holder_pressure_Pa", "stroke_m")


def validate_process(p: Process) -> None:
    """Host-side checks (skipped for traced leaves): one-line JaxtexError naming the field."""
    if not isinstance(p, Process):
        raise JaxtexError(f"process must be a jaxtex.scenes.Process, got {type(p).__name__}")
    rules = {"tool_friction": (lambda v: v >= 0, "a Coulomb coefficient >= 0"),
             "gravity_m_per_s2": (lambda v: v >= 0, "an acceleration >= 0 in m/s^2"),
             "blank_holder_pressure_Pa": (lambda v: v >= 0, "a pressure >= 0 in Pa"),
             "stroke_m": (lambda v: v >= 0, "a travel >= 0 in m")}
    for name in PROCESS_FIELDS:
        v = getattr(p, name)
        if isinstance(v, jax.core.Tracer):
            continue
        a = np.asarray(v, float)
        if not np.all(np.isfinite(a)):
            raise JaxtexError(f"process.{name} must be finite, got {a.tolist()!r}")
        ok, what = rules.get(name, (lambda v: True, ""))
        if a.ndim == 0 and not ok(float(a)):
            raise JaxtexError(f"process.{name} must be {what}, got {float(a)!r}")


def process_dict(p: Process) -> dict:
    """JSON-ready values of a concrete process (SI, degrees)."""
    out = {}
    for name in PROCESS_FIELDS:
        a = np.asarray(getattr(p, name), float)
        out[name] = a.tolist() if a.ndim else float(a)
    return out


def rotation_2d(angle_deg) -> Float[Array, "2 2"]:
    """Counter-clockwise rotation matrix of ``angle_deg`` degrees."""
    t = jnp.deg2rad(angle_deg)
    c, s = jnp.cos(t), jnp.sin(t)
    return jnp.array([[c, -s], [s, c]])


__all__ = ["PROCESS_FIELDS", "Process", "process_dict", "rotation_2d", "validate_process"]
