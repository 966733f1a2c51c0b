"""Per-element sheet material: orthotropic membrane and bending stiffness in material axes.

Voigt convention (used for both A and D): strain vector ``e = [E11, E22, 2 E12]``
(engineering shear), curvature vector ``k = [K11, K22, 2 K12]``, energy densities
``W_m = 1/2 e . A e`` (J/m^2) and ``W_b = 1/2 k . D k`` (J/m^2). From the 4th-order
tensor ``C_ijkl`` (minor and major symmetric), the Voigt matrix is::

    [[C1111, C1122, C1112],
     [C1122, C2222, C2212],
     [C1112, C2212, C1212]]

so that ``1/2 E_ij C_ijkl E_kl = 1/2 e . V e`` exactly. Axis 1 is the warp, axis 2 the
weft; the warp makes the angle ``cut_angle_rad`` with the mesh x axis
(counter-clockwise). A (N/m), D (N*m), areal density (kg/m^2).
"""

from __future__ import annotations

from typing import Any

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from jaxtex._types import Array, Float
from jaxtex.errors import JaxtexError, require_positive
from jaxtex.sheet.mesh import SheetMesh


class SheetMaterial(eqx.Module):
    """Per-element material fields (t elements); a pytree, differentiable in every field.

    ``cut_angle_rad`` is the warp angle to the mesh x axis: a scalar, or a per-element
    field (t,) for a yarn misalignment field (the element terms of
    :mod:`jaxtex.sheet.energy` accept both). ``shear_law``: None (the membrane's linear
    a1212 carries the shear) or a :class:`~jaxtex.unitcell.shear.ShearLaw` of the whole
    sheet, set by :func:`jaxtex.sheet.shear_law.with_shear_law` (which zeroes a1212).
    ``shear_scale``: the factor on that law's energy, a scalar (1: the law as it is) or a
    per-element field (t,) (a mosaic of stiff inclusions scales the law as it scales A)."""

    A: Float[Array, "t 3 3"]
    D: Float[Array, "t 3 3"]
    areal_density: Float[Array, " t"]
    cut_angle_rad: Float[Array, "*t"]
    shear_law: Any = None
    shear_scale: Float[Array, "*t"] | float = 1.0


def element_field(value, e):
    """A material field's value on element(s) ``e``: the scalar itself, or ``value[e]`` of
    a per-element field (t,)."""
    return value if jnp.ndim(value) == 0 else value[e]


def tensor_to_voigt(C) -> jnp.ndarray:
    """(2,2,2,2) tensor -> (3,3) Voigt matrix in the [11, 22, 2*12] convention."""
    C = jnp.asarray(C, dtype=jnp.float64)
    idx = [(0, 0), (1, 1), (0, 1)]
    return jnp.array([[C[i, j, k, m] for (k, m) in idx] for (i, j) in idx])


def voigt_to_tensor(V) -> jnp.ndarray:
    """(3,3) Voigt matrix -> (2,2,2,2) tensor (inverse of :func:`tensor_to_voigt`)."""
    V = jnp.asarray(V, dtype=jnp.float64)
    m = {(0, 0): 0, (1, 1): 1, (0, 1): 2, (1, 0): 2}
    return jnp.array(
        [[[[V[m[(i, j)], m[(k, q)]] for q in range(2)] for k in range(2)] for j in range(2)]
         for i in range(2)]
    )


def _check_spd(name: str, V: np.ndarray) -> None:
    if not np.all(np.isfinite(V)):
        raise JaxtexError(f"{name} must be finite, got {V.tolist()}")
    if not np.allclose(V, V.T, rtol=1e-10, atol=1e-14 * np.abs(V).max()):
        raise JaxtexError(f"{name} must be symmetric (major symmetry), got {V.tolist()}")
    w = np.linalg.eigvalsh(V)
    if w.min() <= 0:
        raise JaxtexError(
            f"{name} must be positive definite (stiffnesses > 0), got eigenvalues {w.tolist()}"
        )


def _density_array(mesh: SheetMesh, areal_density) -> jnp.ndarray:
    rho = np.asarray(areal_density, dtype=np.float64)
    if rho.ndim == 0:
        require_positive("areal_density", float(rho), "kg/m^2")
        rho = np.full(mesh.n_tris, float(rho))
    if rho.shape != (mesh.n_tris,) or not np.all(np.isfinite(rho)) or np.any(rho <= 0):
        raise JaxtexError(
            f"areal_density must be positive (scalar or shape ({mesh.n_tris},)) in kg/m^2"
        )
    return jnp.asarray(rho)


def sheet_material(mesh: SheetMesh, A_tensor, D_tensor, areal_density,
                   cut_angle_rad: float = 0.0) -> SheetMaterial:
    """Uniform material from (2,2,2,2) tensors A (N/m) and D (N*m) in material axes."""
    A = np.asarray(tensor_to_voigt(A_tensor))
    D = np.asarray(tensor_to_voigt(D_tensor))
    _check_spd("A_tensor", A)
    _check_spd("D_tensor", D)
    t = mesh.n_tris
    ca = np.asarray(cut_angle_rad, dtype=np.float64)
    if ca.ndim != 0 or not np.isfinite(ca):
        raise JaxtexError(f"cut_angle_rad must be a finite scalar in rad, got {cut_angle_rad!r}")
    return SheetMaterial(
        A=jnp.broadcast_to(jnp.asarray(A), (t, 3, 3)) + 0.0,
        D=jnp.broadcast_to(jnp.asarray(D), (t, 3, 3)) + 0.0,
        areal_density=_density_array(mesh, areal_density),
        cut_angle_rad=jnp.asarray(ca),
    )


def from_entries(mesh: SheetMesh, a1111, a2222, a1212, a1122, d11, d22, areal_density,
                 cut_angle_rad: float = 0.0, d1212=None, d1122=0.0) -> SheetMaterial:
    """Uniform orthotropic material from entries (A in N/m, D in N*m, density kg/m^2).

    ``a1212`` is the in-plane shear stiffness (energy 1/2 a1212 (2 E12)^2), ``d11``/``d22``
    warp/weft bending stiffness. ``d1212`` (twist) defaults to
    ``(sqrt(d11 d22) - d1122) / 2``, the isotropic-plate value when d11 = d22.
    """
    for name, v in [("a1111", a1111), ("a2222", a2222), ("a1212", a1212),
                    ("d11", d11), ("d22", d22)]:
        require_positive(name, v, "N/m" if name.startswith("a") else "N*m")
    if d1212 is None:
        d1212 = 0.5 * (float(np.sqrt(float(d11) * float(d22))) - float(d1122))
    require_positive("d1212", d1212, "N*m")
    A = np.array([[a1111, a1122, 0.0], [a1122, a2222, 0.0], [0.0, 0.0, a1212]], dtype=float)
    D = np.array([[d11, d1122, 0.0], [d1122, d22, 0.0], [0.0, 0.0, d1212]], dtype=float)
    return sheet_material(mesh, voigt_to_tensor(A), voigt_to_tensor(D), areal_density,
                          cut_angle_rad)


def mosaic(material: SheetMaterial, mesh: SheetMesh, n_tiles: int, tile_fraction,
           stiff_factor, soft_factor, edge_m: float | None = None) -> SheetMaterial:
    """Mosaic of stiff square inclusions in compliant ligaments.

    The mesh bounding box is divided into ``n_tiles`` x ``n_tiles`` tiles; a centred square
    of side ``tile_fraction`` x tile size in each tile is an inclusion whose A and D are
    multiplied by ``stiff_factor``; the rest (ligaments) by ``soft_factor``; a unit-cell
    shear law (``material.shear_law``) is kept and its energy scaled alike per element
    (``shear_scale``), so the shear stiffness of every element moves with its A. Elements are
    assigned by centroid; with ``edge_m`` (m) the inclusion indicator is smoothed over that
    width (product of logistic steps), so the layout (``tile_fraction``) is differentiable
    as well as the factors. ``tile_fraction``, ``stiff_factor`` and ``soft_factor`` may be
    traced JAX scalars (grad/vmap over the mosaic design).
    """
    if int(n_tiles) != n_tiles or n_tiles < 1:
        raise JaxtexError(f"n_tiles must be a positive integer, got {n_tiles!r}")
    if not isinstance(tile_fraction, jax.core.Tracer) and not (0.0 < float(tile_fraction)
                                                                < 1.0):
        raise JaxtexError(f"tile_fraction must be in (0, 1), got {tile_fraction!r}")
    for name, v in (("stiff_factor", stiff_factor), ("soft_factor", soft_factor)):
        if not isinstance(v, jax.core.Tracer):
            require_positive(name, v)
    X = np.asarray(mesh.X)
    c = X[np.asarray(mesh.tris)].mean(axis=1)
    lo = X.min(0)
    size = (X.max(0) - lo) / n_tiles
    u = (c - lo) / size
    f = jnp.asarray(u - np.clip(np.floor(u), 0, n_tiles - 1) - 0.5)  # in [-0.5, 0.5]
    if edge_m is None:
        inside = jnp.all(jnp.abs(f) < 0.5 * tile_fraction, axis=1).astype(f.dtype)
    else:
        w = float(edge_m) / jnp.asarray(size)  # edge width in tile units, per axis
        inside = jnp.prod(jax.nn.sigmoid((0.5 * tile_fraction - jnp.abs(f)) / w), axis=1)
    fac = soft_factor + (stiff_factor - soft_factor) * inside
    return SheetMaterial(
        A=material.A * fac[:, None, None],
        D=material.D * fac[:, None, None],
        areal_density=material.areal_density,
        cut_angle_rad=material.cut_angle_rad,
        shear_law=material.shear_law,
        shear_scale=material.shear_scale * fac,
    )


MOSAIC_KEYS = ("n_tiles", "tile_fraction", "stiff_factor", "soft_factor")


def mosaic_material(material: SheetMaterial, mesh: SheetMesh, m: dict) -> SheetMaterial:
    """``material`` with the mosaic dict ``m`` (the arguments of :func:`mosaic` by name:
    n_tiles, tile_fraction, stiff_factor, soft_factor[, edge_m]) applied; values may be
    traced for gradients. Raises JaxtexError naming missing or unknown keys."""
    miss = [k for k in MOSAIC_KEYS if k not in m]
    extra = [k for k in m if k not in MOSAIC_KEYS + ("edge_m",)]
    if miss or extra:
        raise JaxtexError(f"mosaic needs keys {list(MOSAIC_KEYS)} (+ optional edge_m), "
                          f"missing {miss}, unknown {extra}")
    return mosaic(material, mesh, m["n_tiles"], m["tile_fraction"], m["stiff_factor"],
                  m["soft_factor"], m.get("edge_m"))


def lumped_mass(mesh: SheetMesh, material: SheetMaterial) -> jnp.ndarray:
    """Lumped nodal masses (n,) in kg: each triangle's mass rho*area split 1/3 per vertex."""
    m_t = material.areal_density * mesh.area / 3.0
    return jnp.zeros(mesh.n_nodes).at[mesh.tris.reshape(-1)].add(jnp.repeat(m_t, 3))
