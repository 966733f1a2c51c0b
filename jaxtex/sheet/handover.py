"""The hand-over from a fabric to the sheet: homogenised stiffness -> per-element fields.

Two entry points:

* :func:`sheet_fields` -- pure JAX (``grad``/``vmap``): a :class:`~jaxtex.fabric.FabricSpec`
  (homogenised by the unit cell, whose own implicit gradient carries cotangents back to
  every continuous FabricSpec leaf) or a :class:`Stiffness` -> Voigt ``A`` (3,3) N/m,
  ``D`` (3,3) N*m in material axes and the areal density kg/m^2;
* :func:`resolve_stiffness` -- host side, validating: a preset name, a FabricSpec, a dict
  of entries, case entries or a :class:`Stiffness` -> (:class:`Stiffness`, spec or None).

:func:`uniform_material` spreads one stiffness over the t elements of a mesh as a
:class:`~jaxtex.sheet.material.SheetMaterial` (per-element fields, so yarn misalignment,
a mosaic or a stiffness gradient are just different fields).
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from jaxtex._types import Array, Float
from jaxtex.errors import JaxtexError, require_positive
from jaxtex.sheet.material import SheetMaterial, tensor_to_voigt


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
    return jnp.array([[a1111, a1122, 0.0], [a1122, a2222, 0.0], [0.0, 0.0, a1212]], float)


def stiffness_from_entries(a1111, a2222, a1212, a1122, d11, d22, areal_density,
                           d1212=None, d1122=0.0, source="entries") -> Stiffness:
    """:class:`Stiffness` from entries (N/m, N*m, kg/m^2), validated (> 0, SPD) when the
    entries are concrete; traced entries (``jax.grad`` w.r.t. an entry) pass unchecked."""
    vals = (a1111, a2222, a1212, a1122, d11, d22, areal_density, d1212, d1122)
    if any(isinstance(v, jax.core.Tracer) for v in vals):
        if d1212 is None:
            d1212 = 0.5 * (jnp.sqrt(d11 * d22) - d1122)
        return Stiffness(A=_voigt(a1111, a2222, a1212, a1122),
                         D=_voigt(d11, d22, d1212, d1122), areal_density=areal_density,
                         source=source)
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
    return Stiffness(A=np.asarray(_voigt(a1111, a2222, a1212, a1122)),
                     D=np.asarray(_voigt(d11, d22, d1212, d1122)),
                     areal_density=float(areal_density), source=source)


def is_fabric_spec(x) -> bool:
    """Whether ``x`` is a woven FabricSpec (has warp and weft yarns)."""
    return hasattr(x, "warp") and hasattr(x, "weft")


def fabric_areal_density(spec):
    """Areal density (kg/m^2) of a FabricSpec, pure JAX: sum over warp and weft of titer *
    thread density (yarn mass per length times yarns per width; crimp neglected)."""
    return (spec.warp.titer_kg_per_m * spec.warp.density_per_m
            + spec.weft.titer_kg_per_m * spec.weft.density_per_m)


def sheet_fields(fabric) -> tuple[Float[Array, "3 3"], Float[Array, "3 3"], Float[Array, ""]]:
    """(A N/m, D N*m, areal density kg/m^2) of a FabricSpec or a :class:`Stiffness`.

    Pure JAX for a FabricSpec (the unit cell is homogenised; symmetrised Voigt matrices),
    so ``jax.grad`` through it reaches the FabricSpec leaves.
    """
    if isinstance(fabric, Stiffness):
        return (jnp.asarray(fabric.A, float), jnp.asarray(fabric.D, float),
                jnp.asarray(fabric.areal_density, float))
    if not is_fabric_spec(fabric):
        raise JaxtexError(f"fabric must be a FabricSpec or a Stiffness, got "
                          f"{type(fabric).__name__}")
    from jaxtex.unitcell import homogenize

    h = homogenize(fabric)
    A = tensor_to_voigt(h.A)
    D = tensor_to_voigt(h.D)
    return 0.5 * (A + A.T), 0.5 * (D + D.T), fabric_areal_density(fabric)


def check_definite(A, D) -> None:
    """Raise a one-line JaxtexError unless the (concrete) Voigt A and D are positive
    definite; traced values pass unchecked."""
    if isinstance(A, jax.core.Tracer) or isinstance(D, jax.core.Tracer):
        return
    if np.linalg.eigvalsh(np.asarray(A)).min() <= 0 or np.linalg.eigvalsh(
            np.asarray(D)).min() <= 0:
        raise JaxtexError("the homogenised A or D of this fabric is not positive definite")


def uniform_material(n_tris: int, A, D, areal_density, yarn_angle_rad=0.0) -> SheetMaterial:
    """:class:`SheetMaterial` with the same A (3,3), D (3,3), density on ``n_tris``
    elements; ``yarn_angle_rad`` the warp angle to the specimen edges (scalar or (t,))."""
    return SheetMaterial(
        A=jnp.broadcast_to(jnp.asarray(A, float), (n_tris, 3, 3)) + 0.0,
        D=jnp.broadcast_to(jnp.asarray(D, float), (n_tris, 3, 3)) + 0.0,
        areal_density=jnp.broadcast_to(jnp.asarray(areal_density, float), (n_tris,)) + 0.0,
        cut_angle_rad=jnp.asarray(yarn_angle_rad, float) + 0.0,
    )


def resolve_stiffness(fabric_or_stiffness) -> tuple[Stiffness, Any]:
    """Host-side, validated: a FabricSpec, a preset name ("A".."G"), a :class:`Stiffness`,
    a dict of entries (a1111, a2222, a1212, a1122, d11, d22 or bending=[d11, d22],
    areal_density) or a :class:`jaxtex.io.case.FabricEntries`.
    Returns (Stiffness, fabric spec or None)."""
    from jaxtex.io.case import FabricEntries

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
    if is_fabric_spec(x):
        A, D, rho = (np.asarray(v) for v in sheet_fields(x))
        check_definite(A, D)
        return Stiffness(A=A, D=D, areal_density=float(rho),
                         source="homogenised FabricSpec"), x
    raise JaxtexError(f"fabric_or_stiffness must be a FabricSpec, a preset name, a Stiffness "
                      f"or a dict of entries, got {type(x).__name__}")
