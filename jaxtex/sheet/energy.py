"""Sheet energies (pure JAX) and their element-structured form for the Newton solver.

``x`` (n,3) are deformed node positions in m; energies in J. See
:mod:`jaxtex.sheet.membrane` and :mod:`jaxtex.sheet.bending` for the discretisations.
"""

from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp

from jaxtex._types import Points3, Scalar
from jaxtex.sheet.bending import bending_element_energy, bending_element_matrix
from jaxtex.sheet.material import SheetMaterial, element_field
from jaxtex.sheet.membrane import membrane_element_energy, membrane_psd_hessian, rotation
from jaxtex.sheet.mesh import SheetMesh
from jaxtex.solve.problem import ElementTerm, Problem


def material_of(params) -> SheetMaterial:
    """The :class:`SheetMaterial` inside ``params`` (itself, ``params['material']`` or
    ``params.material``)."""
    if isinstance(params, SheetMaterial):
        return params
    if isinstance(params, dict):
        return params["material"]
    return params.material


def element_angle(mat: SheetMaterial, e):
    """Yarn (warp) angle of element ``e`` (rad): the material's scalar cut angle, or its
    per-element field (t,) (yarn misalignment)."""
    return element_field(mat.cut_angle_rad, e)


def membrane_data(mesh: SheetMesh) -> dict:
    return dict(eid=jnp.arange(mesh.n_tris), Dm_inv=mesh.Dm_inv, area=mesh.area)


def gravity_scale(load):
    """Gravity factor of a load: ``load['gravity_scale']`` when the load is a dict holding
    it (ramping gravity), else 1."""
    if isinstance(load, dict) and "gravity_scale" in load:
        return load["gravity_scale"]
    return 1.0


def _membrane_fn(xl, d, params, load):
    """Membrane + gravity of one triangle (gravity: rho*area*g*mean z; g in d['g'])."""
    mat = material_of(params)
    e = d["eid"]
    R = rotation(element_angle(mat, e))
    W = membrane_element_energy(xl, d["Dm_inv"], d["area"], mat.A[e], R)
    g = d["g"] * gravity_scale(load)
    return W + mat.areal_density[e] * d["area"] * g * jnp.mean(xl[:, 2])


def _membrane_psd(xl, d, params, load):
    """Closed-form PSD membrane Hessian (9,9); gravity is linear in x."""
    mat = material_of(params)
    R = rotation(element_angle(mat, d["eid"]))
    return membrane_psd_hessian(xl, d["Dm_inv"], d["area"], mat.A[d["eid"]], R)


def _bending_hessian(xl, d, params, load):
    """Exact (constant, PSD) bending Hessian (18,18) = K kron I3."""
    mat = material_of(params)
    R = rotation(element_angle(mat, d["eid"]))
    K = bending_element_matrix(d["G"], d["area"], mat.D[d["eid"]], R)
    return jnp.kron(K, jnp.eye(3))


def _bending_fn(xl, d, params, load):
    mat = material_of(params)
    e = d["eid"]
    R = rotation(element_angle(mat, e))
    return bending_element_energy(xl, d["G"], d["area"], mat.D[e], R)


def membrane_term(mesh: SheetMesh, g: float = 0.0) -> ElementTerm:
    """Membrane (+ gravity ``g`` m/s^2 along -z, times :func:`gravity_scale` of the load)
    element term, 3 nodes per triangle."""
    d = membrane_data(mesh)
    d["g"] = jnp.full(mesh.n_tris, float(g))
    return ElementTerm(conn=mesh.tris, fn=_membrane_fn, data=d, name="membrane",
                       psd_hessian=_membrane_psd)


def bending_term(mesh: SheetMesh) -> ElementTerm:
    """Quadratic bending element term, 6-node stencil per triangle."""
    d = dict(eid=jnp.arange(mesh.n_tris), G=mesh.bend_G, area=mesh.area)
    return ElementTerm(conn=mesh.bend_conn, fn=_bending_fn, data=d, name="bending",
                       psd_hessian=_bending_hessian, constant_hessian=True)


def sheet_problem(mesh: SheetMesh, *, g: float = 0.0, bending: bool = True) -> Problem:
    """Problem with membrane (+gravity) and bending terms; params = SheetMaterial, or a
    pytree holding it under ``'material'`` / ``.material``."""
    terms = [membrane_term(mesh, g)]
    if bending:
        terms.append(bending_term(mesh))
    return Problem(terms=tuple(terms), n_nodes=mesh.n_nodes)


@eqx.filter_jit
def membrane_energy(x: Points3, mesh: SheetMesh, material: SheetMaterial) -> Scalar:
    """Orthotropic St. Venant-Kirchhoff membrane energy (J), sum over P1 triangles."""
    R = rotation(material.cut_angle_rad)
    xl = x[mesh.tris]
    W = jax.vmap(membrane_element_energy, in_axes=(0, 0, 0, 0, None))(
        xl, mesh.Dm_inv, mesh.area, material.A, R)
    return jnp.sum(W)


@eqx.filter_jit
def bending_energy(x: Points3, mesh: SheetMesh, material: SheetMaterial) -> Scalar:
    """Anisotropic quadratic (Morley / CR patch) bending energy (J); see jaxtex.sheet.bending."""
    R = rotation(material.cut_angle_rad)
    xl = x[mesh.bend_conn]
    W = jax.vmap(bending_element_energy, in_axes=(0, 0, 0, 0, None))(
        xl, mesh.bend_G, mesh.area, material.D, R)
    return jnp.sum(W)


@eqx.filter_jit
def gravity_energy(x: Points3, mesh: SheetMesh, material: SheetMaterial,
                   g: float = 9.81) -> Scalar:
    """Potential energy of gravity g (m/s^2) along -z (J): sum rho*area*g*mean(z)."""
    z = x[mesh.tris][:, :, 2].mean(axis=1)
    return jnp.sum(material.areal_density * mesh.area * g * z)


@eqx.filter_jit
def sheet_energy(x: Points3, mesh: SheetMesh, material: SheetMaterial,
                 g: float = 0.0) -> Scalar:
    """Membrane + bending + gravity (J)."""
    return (membrane_energy(x, mesh, material) + bending_energy(x, mesh, material)
            + gravity_energy(x, mesh, material, g))
