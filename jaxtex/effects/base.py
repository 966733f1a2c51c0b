"""The contract every switchable physical effect follows.

An effect is a model extension that the nominal model leaves out (tool friction,
gravity, a placement error, yarn misalignment, ...). It is an :class:`Effect`
(an ``equinox.Module``) holding its parameters as JAX scalars, and it knows

* ``name`` -- the word of the public vocabulary (``spec/measurement-case.md``);
* ``nominal(scene=None)`` -- the same effect at the parameter values at which it *is*
  the nominal model of ``scene`` (``apply`` then returns an equal scene; an effect whose
  parameter replaces a value the scene states, such as tool friction, takes it from the
  scene);
* ``scale()`` -- a typical magnitude of each parameter (same keys as ``params()``),
  so that fits can work in dimensionless form ``params / scale``;
* ``params()`` -- its parameters as a dict name -> scalar (JSON keys of report.json);
* ``apply(scene)`` -- a *changed scene*: a new energy term, a changed material field or
  boundary condition. Never a correction of a solved output. ``apply`` is a pure JAX
  function of the effect's parameters, so ``jax.grad`` of a solved result with respect
  to an effect parameter passes through it;
* ``switched_on(scene)`` -- ``apply`` with the effect's term present even at the
  nominal value (where ``apply`` returns the scene unchanged, a term that is off has no
  derivative): what an adjoint screen at the nominal state differentiates.

Effects compose: :func:`apply_effects` applies them left to right.
"""

from __future__ import annotations

from collections.abc import Sequence

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np


def concrete_scalar(effect: str, name: str, x) -> float | None:
    """``x`` as a host float for validation, or None if it is traced (under jit or grad).

    Python and numpy numbers never become tracers (an effect built inside a jitted
    function with a constant parameter is still validated); anything that is not a real
    scalar is a one-line JaxtexError naming the effect and parameter."""
    if isinstance(x, jax.core.Tracer):
        return None
    from jaxtex.errors import JaxtexError

    try:
        v = np.asarray(x, dtype=float)
    except (TypeError, ValueError):
        raise JaxtexError(f"{effect} {name} must be a number, got {x!r}") from None
    if v.shape != ():
        raise JaxtexError(f"{effect} {name} must be a scalar, got shape {v.shape}")
    return float(v)


class Effect(eqx.Module):
    """Base class of a switchable effect (see the module docstring)."""

    name = "effect"
    test = "drape"  # which scene kind it applies to: "drape" | "shear_frame"

    def params(self) -> dict:
        """Parameters as a dict name -> JAX scalar (SI units)."""
        raise NotImplementedError

    def nominal(self, scene=None) -> Effect:
        """This effect at the values where it reduces exactly to the nominal model (of
        ``scene``, for effects whose parameter replaces a value the scene states)."""
        raise NotImplementedError

    def scale(self) -> dict:
        """Typical magnitude of each parameter (same keys as :meth:`params`)."""
        raise NotImplementedError

    def apply(self, scene):
        """The scene with this effect added (pure JAX in the parameters)."""
        raise NotImplementedError

    def switched_on(self, scene):
        """The scene with this effect's term present at this effect's value, structured
        as :meth:`apply` structures it for a value away from the nominal one (a term
        that is switched off has no derivative for an adjoint to find). The identity
        for effects whose apply only sets values."""
        return self.apply(scene)

    def require_scene(self, scene, scene_type: type, words: str) -> None:
        """Raise a one-line JaxtexError unless ``scene`` is a ``scene_type``."""
        if not isinstance(scene, scene_type):
            from jaxtex.errors import JaxtexError

            raise JaxtexError(f"effect {self.name!r} applies to a {words} "
                              f"({scene_type.__name__}), got {type(scene).__name__}")

    def with_params(self, **values) -> Effect:
        """A copy with some parameters replaced (values may be traced)."""
        out = self
        for k, v in values.items():
            if k not in self.params():
                raise KeyError(f"effect {self.name!r} has no parameter {k!r} "
                               f"(has {sorted(self.params())})")
            out = eqx.tree_at(lambda e, k=k: getattr(e, k), out, jnp.asarray(v, float))
        return out


def apply_effects(scene, effects: Sequence[Effect]):
    """``scene`` with every effect of ``effects`` applied, left to right."""
    for e in effects:
        scene = e.apply(scene)
    return scene
