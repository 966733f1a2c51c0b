"""One-at-a-time sensitivity of the homogenised membrane stiffness of a fabric.

Each of the four yarn-scale parameters (weave distance, yarn radius, Young's modulus
of the yarn, contact friction parameter) is scaled by factors around the reference
(default 0.5 ... 1.5 in 11 steps, i.e. -50 % ... +50 %) with the other three held at
the reference, and the four independent entries of the orthotropic A tensor
(a1111, a2222, a1212, a1122, in N/m) are recorded. This is the study of the published
yarn-scale paper (its sensitivity figure), here for any fabric.

The perturbed fabrics of one parameter are built host-side with
:func:`jaxtex.unitcell.perturb` (which validates each factor), stacked leaf by leaf
into one batched FabricSpec, and homogenised in one ``jax.vmap(homogenize)`` call
(one compiled batched solve per parameter instead of a Python loop of solves).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from jaxtex.errors import JaxtexError

PARAMETERS = ("weave_distance", "yarn_radius", "modulus", "friction")
LABELS = {
    "weave_distance": "weave distance",
    "yarn_radius": "yarn radius",
    "modulus": "Young's modulus",
    "friction": "friction parameter",
}
ENTRIES = ("a1111", "a2222", "a1212", "a1122")
_INDEX = {"a1111": (0, 0, 0, 0), "a2222": (1, 1, 1, 1), "a1212": (0, 1, 0, 1),
          "a1122": (0, 0, 1, 1)}


def default_factors(n: int = 11, spread: float = 0.5) -> np.ndarray:
    """``n`` factors evenly from 1 - spread to 1 + spread (includes 1 for odd n)."""
    return np.linspace(1.0 - spread, 1.0 + spread, int(n))


def _check_factors(factors: Any) -> np.ndarray:
    f = np.asarray(factors, dtype=float).reshape(-1)
    if f.size == 0 or not np.all(np.isfinite(f)) or np.any(f <= 0):
        raise JaxtexError(f"sensitivity factors must be positive finite numbers, got "
                          f"{np.asarray(factors).tolist()!r}")
    return f


def _entries(A: jax.Array) -> jax.Array:
    return jnp.stack([A[(..., *_INDEX[e])] for e in ENTRIES], axis=-1)


def stack_fabrics(fabrics: Sequence[Any]) -> Any:
    """One FabricSpec whose float leaves carry a leading batch axis (static fields such
    as the weave must agree)."""
    import equinox as eqx

    dyn = [eqx.partition(fb, eqx.is_array) for fb in fabrics]
    static = dyn[0][1]
    leaves = jax.tree.map(lambda *xs: jnp.stack(xs), *[d for d, _ in dyn])
    return eqx.combine(leaves, static)


def sensitivity_study(fabric: Any, factors: Sequence[float] | np.ndarray | None = None,
                      parameters: Sequence[str] = PARAMETERS) -> dict[str, Any]:
    """The four A entries (N/m) as each parameter is scaled by ``factors``.

    Args:
        fabric: a :class:`jaxtex.fabric.FabricSpec` (e.g. ``preset("A")``).
        factors: scale factors (default :func:`default_factors`: 0.5 ... 1.5, 11 points).
        parameters: any subset of :data:`PARAMETERS`.

    Returns:
        ``{"factors": array (n,), "reference": {entry: float}, "parameters":
        {parameter: {"a1111_N_per_m": array (n,), ...}}, "labels": {parameter: str}}``
        with numpy float64 arrays.
    """
    from jaxtex.unitcell import homogenize, perturb

    f = _check_factors(default_factors() if factors is None else factors)
    unknown = [p for p in parameters if p not in PARAMETERS]
    if unknown or not parameters:
        raise JaxtexError(f"sensitivity parameter must be one of {', '.join(PARAMETERS)}, "
                          f"got {unknown[0] if unknown else parameters!r}")

    out: dict[str, Any] = {"factors": f, "reference": {}, "parameters": {},
                           "labels": {p: LABELS[p] for p in parameters}}
    # Every batch also carries factor 1 as its last member: the reference comes from the
    # same compiled batched solve (no separate unbatched compile).
    for name in parameters:
        batch = stack_fabrics([perturb(fabric, name, float(x)) for x in (*f, 1.0)])
        vals = np.asarray(_entries(jax.vmap(homogenize)(batch).A), dtype=float)
        if not np.all(np.isfinite(vals)):
            bad = np.append(f, 1.0)[~np.all(np.isfinite(vals), axis=1)]
            raise JaxtexError(f"homogenisation failed for {name} factor(s) {bad.tolist()}")
        if not out["reference"]:
            out["reference"] = {f"{e}_N_per_m": float(v)
                                for e, v in zip(ENTRIES, vals[-1], strict=True)}
        out["parameters"][name] = {f"{e}_N_per_m": vals[:-1, k] for k, e in enumerate(ENTRIES)}
    return out
