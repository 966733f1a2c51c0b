r"""Finite in-plane shear of the unit cell: the nonlinear shear law W(gamma) of a fabric.

The linear unit cell (:func:`jaxtex.unitcell.homogenize`) gives the small-strain shear
stiffness ``a1212`` from the crossover rotational springs, which scale with the contact
(friction) parameter. Large trellising shear adds two yarn-scale mechanisms that the
linear cell leaves out; this module adds them as a closed-form, differentiable law of the
shear angle gamma (the change of the angle between warp and weft, 0 when square):

1. **Crossover rotation** (regularised stick-slip friction at the crossings). A crossover
   resists relative rotation with the linear cell's stiffness; optionally the frictional
   moment saturates after a slip rotation gamma_s (``slip_angle_deg``; default: no slip,
   linear, which the Cao 2008 data prefer):

   .. math::  C_f(\gamma) = a_{1212}\,\gamma_s \tanh(\gamma/\gamma_s),\qquad
              W_f = a_{1212}\,\gamma_s^2 \log\cosh(\gamma/\gamma_s),

   so that :math:`C_f'(0) = a_{1212}` (consistent with the linear cell).

2. **Lateral yarn contact (jamming).** Neighbouring parallel yarns of family i (spacing
   :math:`s_i = 1/n_i`, width :math:`w_i`) are a distance :math:`s_i\cos\gamma` apart after
   shear; they touch when :math:`s_i\cos\gamma = w_i`, i.e. at the locking angle
   :math:`\gamma_{lock,i} = \arccos(w_i/s_i)`. The lateral compaction ratio
   :math:`\varepsilon_i = 1 - \cos\gamma / r_i` (:math:`r_i = w_i/s_i`, the cover ratio) is
   penalised with a smoothed one-sided quadratic (``softness`` l, default 0.02, smooths the
   contact onset for Newton), minus its value and slope at the relaxed state (the tiny
   contact forces of the relaxed weave are self-equilibrated and do no work, so the law's
   small-strain stiffness stays exactly a1212):

   .. math::  W_{j} = \sum_i \tfrac12 k_i\,\ell^2\,[\mathrm{sp}(u_i)^2 - \mathrm{sp}(u_{0i})^2
              - 2\,\mathrm{sp}\,\sigma(u_{0i})(u_i - u_{0i})],\quad u_i = \varepsilon_i/\ell,
              \qquad k_i = E_t\, t\, r_i ,

   the transverse compaction energy of a yarn layer of thickness t per unit area
   (yarn lines per width 1/s_i, each compressed over its width w_i: 1/2 E_t t w_i eps^2 / s_i).
   ``E_t`` (``jam_modulus``, Pa) is the transverse compaction modulus of the yarns, one
   material constant transferable between fabrics of the same yarn.

W(gamma) = W_f + W_j per unit reference area (J/m^2); the shear torque per area
C = dW/dgamma (N/m), and the normalised shear force of a picture frame / bias-extension
test (Harrison et al. 2004, Cao et al. 2008) is F_norm = C / cos(gamma).

Hand-over to the sheet: this law is valid up to the instability of the flat sheet.
:mod:`jaxtex.scenes.shear_frame` uses it (a) directly in the homogeneous fast path, and
(b) as the in-plane shear energy of every triangle of the 3-D sheet (replacing the linear
a1212 term of the SVK membrane), where the bending energy then decides wrinkle onset and
the post-buckling response. Not modelled here: through-thickness compaction of touching
wrinkles (the final stiffening of a real test), rate effects, hysteresis (the friction
term is elastic, valid for monotonic loading).
"""

from __future__ import annotations

import math

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from jaxtex._types import Array, ArrayLike, Float
from jaxtex.errors import JaxtexError, require_positive

DEFAULT_SOFTNESS = 0.02


class ShearLaw(eqx.Module):
    """Nonlinear trellising shear law of one fabric (see the module docstring).

    Fields (SI): ``a1212`` small-strain shear stiffness (N/m); ``inv_slip`` inverse of the
    crossover slip rotation (1/rad; 0 = the crossings never slip: linear springs);
    ``jam_stiffness`` lateral contact stiffness k_i of warp and weft
    (N/m, shape (2,)); ``cover`` cover ratio r_i = w_i/s_i of warp and weft (shape (2,));
    ``softness`` contact smoothing of the compaction ratio (dimensionless).
    """

    a1212: jax.Array
    inv_slip: jax.Array
    jam_stiffness: jax.Array
    cover: jax.Array
    softness: jax.Array


def make_law(a1212, *, slip_angle_deg=None, jam_stiffness=(0.0, 0.0),
             cover=(0.5, 0.5), softness=DEFAULT_SOFTNESS) -> ShearLaw:
    """A law from explicit values (SI; slip angle in degrees). Host-side validation.

    ``slip_angle_deg=None`` (default): the crossings stick (linear rotational springs, the
    fit of the Cao 2008 median prefers it); a value turns on the stick-slip plateau.
    ``jam_stiffness = 0`` gives pure crossover friction (no locking). Values may be traced
    arrays (no validation then), so the same constructor is used under ``jax.grad``.
    """
    if not isinstance(a1212, jax.core.Tracer):
        require_positive("a1212", a1212, "N/m")
        if slip_angle_deg is not None:
            require_positive("slip_angle_deg", slip_angle_deg, "deg")
        require_positive("softness", softness)
        c = [float(x) for x in jnp.ravel(jnp.asarray(cover))]
        if not all(0.0 < x < 1.0 for x in c):
            raise JaxtexError(f"cover (yarn width / spacing) = {c}, expected values in (0, 1)")
    return ShearLaw(
        a1212=jnp.asarray(a1212, float),
        inv_slip=(jnp.zeros(()) if slip_angle_deg is None
                  else 1.0 / jnp.deg2rad(jnp.asarray(slip_angle_deg, float))),
        jam_stiffness=jnp.broadcast_to(jnp.asarray(jam_stiffness, float), (2,)),
        cover=jnp.broadcast_to(jnp.asarray(cover, float), (2,)),
        softness=jnp.asarray(softness, float),
    )


def energy_density(law: ShearLaw, gamma: Float[ArrayLike, "*n"]) -> Float[Array, "*n"]:
    """W(gamma) in J/m^2 (per reference area); gamma in rad, any shape, even in gamma."""
    g = jnp.asarray(gamma)
    x = law.inv_slip * g
    small = jnp.abs(x) < 1e-3
    xs = jnp.where(small, 1.0, jnp.abs(x))
    # log cosh(x)/x^2, stable for large x, series 1/2 - x^2/12 near 0
    h = jnp.where(small, 0.5 - x**2 / 12.0,
                  (xs + jnp.log1p(jnp.exp(-2.0 * xs)) - math.log(2.0)) / xs**2)
    w_f = law.a1212 * g**2 * h
    ell = law.softness
    u = (1.0 - jnp.cos(g)[..., None] / law.cover) / ell
    u0 = (1.0 - 1.0 / law.cover) / ell
    sp0 = jax.nn.softplus(u0)
    # minus the value and slope at the relaxed state: the lateral contact forces present
    # in the relaxed weave are self-equilibrated and do no work; only the increment does
    w_j = 0.5 * law.jam_stiffness * ell**2 * (
        jax.nn.softplus(u) ** 2 - sp0**2 - 2.0 * sp0 * jax.nn.sigmoid(u0) * (u - u0))
    return w_f + jnp.sum(w_j, axis=-1)


def torque(law: ShearLaw, gamma: Float[ArrayLike, "*n"]) -> Float[Array, "*n"]:
    """Shear torque per area C = dW/dgamma (N/m), analytic."""
    g = jnp.asarray(gamma)
    x = law.inv_slip * g
    small = jnp.abs(x) < 1e-3
    xs = jnp.where(small, 1.0, x)
    c_f = law.a1212 * g * jnp.where(small, 1.0 - x**2 / 3.0, jnp.tanh(xs) / xs)
    ell = law.softness
    u = (1.0 - jnp.cos(g)[..., None] / law.cover) / ell
    u0 = (1.0 - 1.0 / law.cover) / ell
    dsp = jax.nn.softplus(u) * jax.nn.sigmoid(u) - jax.nn.softplus(u0) * jax.nn.sigmoid(u0)
    c_j = law.jam_stiffness * ell * dsp * jnp.sin(g)[..., None] / law.cover
    return c_f + jnp.sum(c_j, axis=-1)


def tangent(law: ShearLaw, gamma: Float[ArrayLike, "*n"]) -> Float[Array, "*n"]:
    """dC/dgamma (N/m), by forward-mode autodiff of :func:`torque`."""
    g = jnp.asarray(gamma, float)
    return jax.jvp(lambda t: torque(law, t), (g,), (jnp.ones_like(g),))[1]


def normalised_force(law: ShearLaw, gamma: Float[ArrayLike, "*n"]) -> Float[Array, "*n"]:
    """Normalised shear force F_norm = C(gamma)/cos(gamma) (N/m) of Cao et al. 2008."""
    g = jnp.asarray(gamma)
    return torque(law, g) / jnp.cos(g)


def locking_angle(law: ShearLaw):
    """Nominal locking angle min_i arccos(r_i) (rad): neighbouring yarns touch."""
    return jnp.min(jnp.arccos(law.cover))


# ---------------------------------------------------------------- from a FabricSpec

DEFAULT_JAM_MODULUS_PA = 3.0e5


def cover_and_thickness(fabric):
    """Cover ratios r_i = w_i / s_i and yarn thicknesses t_i (m) of warp and weft, from
    the unit cell's cross-sections (:func:`jaxtex.unitcell.geometry.yarn_section`)."""
    from jaxtex.unitcell.geometry import yarn_section

    r, t = [], []
    for y in (fabric.warp, fabric.weft):
        s = 1.0 / y.density_per_m  # distance between neighbouring yarns of this family
        a, b = yarn_section(y, s)
        r.append(2.0 * a / s)
        t.append(2.0 * b)
    return jnp.stack(r), jnp.stack(t)


def small_strain_a1212(fabric):
    """a1212 (N/m) of the linear unit cell (:func:`jaxtex.unitcell.homogenize`)."""
    from jaxtex.unitcell import homogenize

    return homogenize(fabric).A[0, 1, 0, 1]


def shear_law(fabric, *, a1212=None, jam_modulus=DEFAULT_JAM_MODULUS_PA,
              softness=DEFAULT_SOFTNESS, slip_angle_deg=None) -> ShearLaw:
    """The nonlinear shear law of ``fabric`` (a :class:`jaxtex.fabric.FabricSpec`).

    ``a1212``: small-strain shear stiffness (N/m); default from the linear unit cell at
    the fabric's friction parameter. ``jam_modulus`` E_t (Pa): transverse compaction
    modulus of the yarns, k_i = E_t t_i r_i. Differentiable in every argument.
    """
    r, t = cover_and_thickness(fabric)
    if not isinstance(r, jax.core.Tracer):
        rr = np.asarray(r)
        if not np.all((rr > 0) & (rr < 1)):
            raise JaxtexError(f"yarn width / spacing (cover) = {rr.tolist()}, expected < 1: "
                              "neighbouring yarns overlap in the relaxed fabric")
    a = small_strain_a1212(fabric) if a1212 is None else jnp.asarray(a1212, float)
    return ShearLaw(
        a1212=a,
        inv_slip=(jnp.zeros(()) if slip_angle_deg is None
                  else 1.0 / jnp.deg2rad(jnp.asarray(slip_angle_deg, float))),
        jam_stiffness=jnp.asarray(jam_modulus, float) * t * r,
        cover=r,
        softness=jnp.asarray(softness, float),
    )


@eqx.filter_jit
def _a1212_and_slope(fabric, mu):
    def f(m):
        return small_strain_a1212(eqx.tree_at(lambda fb: fb.friction, fabric, m))

    return jax.jvp(f, (mu,), (jnp.ones_like(mu),))


def a1212_of_friction(fabric, friction):
    """(a1212, d a1212 / d friction) of the linear unit cell at ``friction`` (host floats)."""
    a, da = _a1212_and_slope(fabric, jnp.asarray(float(friction)))
    return float(a), float(da)


def friction_for_a1212(fabric, target, *, rtol=1e-10, max_iter=50):
    """The friction parameter at which the unit cell's a1212 equals ``target`` (N/m).

    a1212 increases monotonically with friction and saturates at the glued limit; Newton
    in log(friction) with the unit cell's tangent (forward mode). Returns
    ``(friction, d a1212/d friction)``. Raises :class:`JaxtexError` above the glued limit.
    """
    require_positive("target a1212", target, "N/m")
    mu = float(fabric.friction) if float(fabric.friction) > 0 else 0.05
    for _ in range(max_iter):
        a, da = a1212_of_friction(fabric, mu)
        if abs(a - target) <= rtol * target:
            return mu, da
        step = (math.log(target) - math.log(a)) / max(mu * da / a, 1e-12)
        step = max(min(step, 3.0), -3.0)
        mu *= math.exp(step)
        if mu > 1e8:
            a_glued, _ = a1212_of_friction(fabric, 1e8)
            raise JaxtexError(f"a1212 = {target:.4g} N/m is above the glued limit "
                              f"{a_glued:.4g} N/m of this fabric's unit cell")
    raise JaxtexError(f"friction for a1212 = {target:.4g} N/m did not converge")
