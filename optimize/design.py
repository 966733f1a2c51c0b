"""Design variables of a fabric and its process, bounded, in a dimensionless coordinate.

A :class:`Variable` is one named design field with its unit, its manufacturable
bounds ``[lo, hi]`` and the dotted input names of the differentiable chain it moves
(``fabric.<FabricSpec leaf>``, ``process.<Process field>``, the names of
:mod:`jaxtex.gradcheck`). The optimiser works on the unbounded coordinate

    u = logit((v - lo) / (hi - lo)),    v = lo + (hi - lo) * sigmoid(u)

so every u is a design inside the bounds (a bound is reached only as u -> +-inf, where
the derivative dv/du -> 0: an optimum on a bound shows as a coordinate that keeps
growing). The variables (:data:`VARIABLES`):

* ``spacing`` -- yarn spacing of *both* directions as a factor on the nominal spacing
  (1 / thread density), dimensionless; bounds 0.85-1.2 (a loom changes the pick and
  reed density by some 15-20 % for one yarn). At fixed titer the areal weight moves as
  1 / spacing and is reported (:func:`areal_weight_kg_per_m2`); with
  ``areal_weight="fixed"`` the titer (and with it the roving EA = slope x titer) scales
  with the spacing instead, so the areal weight stays the nominal one (titer traded
  against spacing). Moves ``fabric.warp.density_per_m``, ``fabric.weft.density_per_m``
  (and ``fabric.{warp,weft}.titer_kg_per_m``, ``.tensile_stiffness_N`` when fixed).
* ``radius`` -- yarn section size as a factor on the nominal semi-axes (both semi-axes
  of both yarns, aspect kept), dimensionless; bounds 0.85-1.15. The semi-axes are given
  explicitly (:func:`jaxtex.gradcheck.explicit_yarn_axes`), not derived from the
  titer. With both spacing and radius at their worst bounds sample A's yarn width is
  0.84 of its spacing (below the 0.9 ``max_width_fraction`` of a derived section).
  Moves ``fabric.{warp,weft}.semi_width_m``, ``.semi_thickness_m``.
* ``friction`` -- crossover (yarn-yarn) Coulomb friction parameter of the unit cell,
  dimensionless; bounds 0.02-0.3 (sized yarns to dry glass on glass). Moves
  ``fabric.friction``.
* ``cut_angle`` -- warp angle to the specimen edges, deg; bounds -45..45 (one period
  of a balanced fabric's mirror symmetries). 0 (and +-45) is a stationary point of a
  balanced fabric by mirror symmetry, so the default start is 15 deg
  (:data:`DEFAULT_START`). Moves ``process.cut_angle_deg``.

Designs are dicts {name: physical value}; :func:`apply_design` maps one onto the
nominal ``(fabric, process)`` as a pure JAX function (differentiable in the values).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import equinox as eqx
import jax
import jax.numpy as jnp

from jaxtex._types import Array, Float
from jaxtex.errors import JaxtexError
from jaxtex.gradcheck import leaf_getter
from jaxtex.sheet.handover import fabric_areal_density

SIDES = ("warp", "weft")


class Variable(eqx.Module):
    """One design field: ``name``, ``unit``, bounds ``lo < hi`` (physical units),
    ``inputs`` (the dotted chain inputs it moves) and a one-line ``doc``."""

    name: str = eqx.field(static=True)
    unit: str = eqx.field(static=True)
    lo: float = eqx.field(static=True)
    hi: float = eqx.field(static=True)
    inputs: tuple[str, ...] = eqx.field(static=True)
    doc: str = eqx.field(static=True)


VARIABLES: dict[str, Variable] = {
    "spacing": Variable("spacing", "x nominal", 0.85, 1.2,
                        ("fabric.warp.density_per_m", "fabric.weft.density_per_m"),
                        "yarn spacing of both directions (factor on the nominal)"),
    "radius": Variable("radius", "x nominal", 0.85, 1.15,
                       tuple(f"fabric.{s}.{a}" for s in SIDES
                             for a in ("semi_width_m", "semi_thickness_m")),
                       "yarn section semi-axes, both yarns (factor on the nominal)"),
    "friction": Variable("friction", "-", 0.02, 0.3, ("fabric.friction",),
                         "crossover Coulomb friction of the unit cell"),
    "cut_angle": Variable("cut_angle", "deg", -45.0, 45.0, ("process.cut_angle_deg",),
                          "warp angle to the specimen edges"),
}
DEFAULT_START = {"spacing": 1.0, "radius": 1.0, "cut_angle": 15.0}  # friction: the sample's
AREAL_WEIGHT = ("free", "fixed")


def parse_vars(text: str | Sequence[str]) -> list[str]:
    """Variable names from ``"spacing,radius"`` (or a list); JaxtexError naming the bad
    one and the known ones."""
    names = [v.strip() for v in (text.split(",") if isinstance(text, str) else text)
             if v.strip()]
    if not names:
        raise JaxtexError(f"--vars: expected a comma-separated list of {', '.join(VARIABLES)}")
    for n in names:
        if n not in VARIABLES:
            raise JaxtexError(f"--vars: unknown design variable {n!r} (known: "
                              f"{', '.join(VARIABLES)})")
    if len(set(names)) != len(names):
        raise JaxtexError(f"--vars: a variable is named twice in {','.join(names)}")
    return names


def to_unit(names: Sequence[str], design: Mapping[str, float]) -> Float[Array, " k"]:
    """Dimensionless coordinates u (k,) of a design {name: value} (values strictly
    inside the bounds, else JaxtexError naming the variable and its bounds)."""
    out = []
    for n in names:
        var, v = VARIABLES[n], float(design[n])
        if not var.lo < v < var.hi:
            raise JaxtexError(f"design {n} = {v:g} {var.unit} must lie strictly inside its "
                              f"bounds ({var.lo:g}, {var.hi:g})")
        p = (v - var.lo) / (var.hi - var.lo)
        out.append(jnp.log(p) - jnp.log1p(-p))
    return jnp.asarray(out, dtype=jnp.float64)


def from_unit(names: Sequence[str], u: Float[Array, " k"]) -> dict:
    """Design {name: value} (JAX scalars, physical units) of coordinates ``u`` (k,)."""
    u = jnp.asarray(u, dtype=jnp.float64)
    return {n: VARIABLES[n].lo + (VARIABLES[n].hi - VARIABLES[n].lo) * jax.nn.sigmoid(u[i])
            for i, n in enumerate(names)}


def start_design(names: Sequence[str], fabric, process, overrides: Mapping | None = None
                 ) -> dict:
    """The start design: :data:`DEFAULT_START`, the fabric's own crossover friction and
    ``overrides`` ({name: value}) on top; physical units."""
    d = {**DEFAULT_START, "friction": float(fabric.friction), **(overrides or {})}
    unknown = set(overrides or {}) - set(VARIABLES)
    if unknown:
        raise JaxtexError(f"start design: unknown variable(s) {sorted(unknown)} (known: "
                          f"{', '.join(VARIABLES)})")
    return {n: float(d[n]) for n in names}


def _scaled(tree, paths, factor):
    """``tree`` (a FabricSpec) with the leaves at the dotted ``paths`` times ``factor``."""
    for path in paths:
        get = leaf_getter(path.split(".")[1:])
        tree = eqx.tree_at(get, tree, get(tree) * factor)
    return tree


def apply_design(fabric, process, design: Mapping, areal_weight: str = "free"):
    """``(fabric, process)`` with ``design`` {name: value} applied (pure JAX in the
    values; names absent from ``design`` keep the nominal). ``fabric`` the nominal
    FabricSpec with explicit yarn semi-axes, ``process`` the nominal Process."""
    if areal_weight not in AREAL_WEIGHT:
        raise JaxtexError(f"areal_weight must be one of {AREAL_WEIGHT}, got {areal_weight!r}")
    if "spacing" in design:
        s = design["spacing"]
        fabric = _scaled(fabric, VARIABLES["spacing"].inputs, 1.0 / s)
        if areal_weight == "fixed":
            fabric = _scaled(fabric, [f"fabric.{side}.{leaf}" for side in SIDES
                                                for leaf in ("titer_kg_per_m",
                                                             "tensile_stiffness_N")], s)
    if "radius" in design:
        fabric = _scaled(fabric, VARIABLES["radius"].inputs, design["radius"])
    if "friction" in design:
        fabric = eqx.tree_at(lambda f: f.friction, fabric,
                             jnp.asarray(design["friction"], jnp.float64))
    if "cut_angle" in design:
        process = eqx.tree_at(lambda p: p.cut_angle_deg, process,
                              jnp.asarray(design["cut_angle"], jnp.float64))
    return fabric, process


def areal_weight_kg_per_m2(fabric, design: Mapping, areal_weight: str = "free") -> float:
    """Areal weight (kg/m^2, crimp neglected) of ``design`` applied to ``fabric``."""
    f, _ = apply_design(fabric, None, {k: v for k, v in design.items() if k != "cut_angle"},
                        areal_weight)
    return float(fabric_areal_density(f))


def describe(names: Sequence[str], design: Mapping, fabric, areal_weight: str = "free"
             ) -> dict:
    """JSON-ready design: {name: value} plus the physical quantities a textile engineer
    reads (warp/weft spacing mm, semi-width mm, titer tex, areal weight g/m^2)."""
    d = {n: float(design[n]) for n in names}
    f, _ = apply_design(fabric, None, {k: v for k, v in d.items() if k != "cut_angle"},
                        areal_weight)
    d["warp_spacing_mm"] = 1e3 / float(f.warp.density_per_m)
    d["weft_spacing_mm"] = 1e3 / float(f.weft.density_per_m)
    d["warp_semi_width_mm"] = 1e3 * float(f.warp.semi_width_m)
    d["warp_titer_tex"] = 1e6 * float(f.warp.titer_kg_per_m)
    d["areal_weight_g_per_m2"] = 1e3 * float(fabric_areal_density(f))
    d["on_bound"] = {n: _on_bound(n, d[n]) for n in names}
    return d


def _on_bound(name: str, v: float, rel: float = 0.02) -> str | None:
    """"lo" / "hi" when ``v`` lies within ``rel`` of the range from a bound, else None."""
    var = VARIABLES[name]
    span = var.hi - var.lo
    return "lo" if v - var.lo < rel * span else "hi" if var.hi - v < rel * span else None


__all__ = ["AREAL_WEIGHT", "DEFAULT_START", "VARIABLES", "Variable", "apply_design",
           "areal_weight_kg_per_m2", "describe", "from_unit", "parse_vars", "start_design",
           "to_unit"]
