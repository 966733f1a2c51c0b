"""Rigid moulds as analytic signed-distance volumes with prescribed rigid motion.

A mould is a tuple of rigid bodies. Each body has a signed distance function (SDF) in
its own frame, positive in the air and negative inside the solid, with unit gradient
almost everywhere, and a prescribed translation that is linear in the load parameter
``t`` in [0, 1] (``t = 1`` is the full stroke):

    position(t) = offset0 + t * travel,      sdf(x, t) = sdf_local(x - position(t)).

All functions are pure JAX (differentiable in the points and in the body
parameters, vmappable). Lengths in metres.

The punch-and-die geometry follows ``spec/measurement-case.md``: mould frame z up,
origin at the centre of the flat die top (z = 0 is the die-top plane), the cavity goes
to negative z, the hemispherical punch moves in -z and touches the flat specimen at
``t = 0``.
"""

from __future__ import annotations

import math

import equinox as eqx
import jax.numpy as jnp

from jaxtex.errors import JaxtexError, require_positive

_TINY = 1e-30


def _safe_norm(v, axis=-1):
    """Euclidean norm whose gradient is finite (zero) at the origin."""
    return jnp.sqrt(jnp.sum(v * v, axis=axis) + _TINY)


def _radius_xy(x):
    return jnp.sqrt(x[..., 0] ** 2 + x[..., 1] ** 2 + _TINY)


class Body(eqx.Module):
    """Abstract rigid body: ``sdf_local`` plus a linear translation path."""

    offset0: jnp.ndarray
    travel: jnp.ndarray

    def sdf_local(self, x):  # pragma: no cover - abstract
        raise NotImplementedError

    def position(self, t):
        """Translation of the body frame at load ``t`` (3,), m."""
        return self.offset0 + t * self.travel

    def sdf(self, x, t):
        """Signed distance (m) of points ``x`` (..., 3) at load ``t``; > 0 in air."""
        return self.sdf_local(x - self.position(t))


class SphereBody(Body):
    """Solid ball of ``radius`` centred at the body origin."""

    radius: jnp.ndarray

    def sdf_local(self, x):
        return _safe_norm(x) - self.radius


class PlateBody(Body):
    """Solid half-space below (``side=-1``) or above (``side=+1``) the plane z = 0."""

    side: int = eqx.field(static=True, default=-1)

    def sdf_local(self, x):
        return -self.side * x[..., 2]


class PunchBody(Body):
    """Hemispherical punch: a ball of ``radius`` swept upward (a half-infinite capsule).

    Body origin = centre of the hemisphere. Below the centre the surface is the
    sphere; above it, the vertical cylinder of the same radius (the punch shaft).
    The SDF is exact and C1 across the equator.
    """

    radius: jnp.ndarray

    def sdf_local(self, x):
        r = _radius_xy(x)
        below = _safe_norm(x) - self.radius
        above = r - self.radius
        return jnp.where(x[..., 2] >= 0.0, above, below)


class DieBody(Body):
    """Flat die (top plane z = 0) with a hemispherical cavity and a filleted rim.

    Body origin = centre of the cavity sphere on the die-top plane. In the (r, z)
    half-plane the air-side boundary is three C1-joined pieces:

    * the flat top z = 0 for r >= r_c,
    * the convex fillet arc, centre C = (r_c, -f), radius f, from T1 = (r_c, 0) to
      T2 = C * R / (R + f), with r_c = sqrt(R^2 + 2 R f) so that the fillet circle is
      tangent to both the plane and the cavity sphere,
    * the concave cavity sphere |p| = R from T2 down to the pole (0, -R).

    The SDF is the signed distance to the closest piece (exact), with the sign from
    that piece's air-side normal (valid since the pieces join tangentially).
    """

    radius: jnp.ndarray
    fillet: jnp.ndarray

    def sdf_local(self, x):
        R, f = self.radius, self.fillet
        r = _radius_xy(x)
        z = x[..., 2]
        rc = jnp.sqrt(R * R + 2.0 * R * f)
        Cn = R + f  # |C|
        # flat top
        q_r = jnp.maximum(r, rc)
        d_top = jnp.sqrt((r - q_r) ** 2 + z * z + _TINY)
        s_top = jnp.where(z >= 0.0, d_top, -d_top)
        # fillet arc
        vr, vz = r - rc, z + f
        vn = jnp.sqrt(vr * vr + vz * vz + _TINY)
        n2r, n2z = -rc / Cn, f / Cn  # direction C -> T2
        in_cone = (vr <= 0.0) & (vr * n2z - vz * n2r >= 0.0)
        t1r, t1z = rc, jnp.zeros_like(r)
        t2r, t2z = rc * R / Cn, -f * R / Cn
        d_t1 = jnp.sqrt((r - t1r) ** 2 + (z - t1z) ** 2 + _TINY)
        d_t2 = jnp.sqrt((r - t2r) ** 2 + (z - t2z) ** 2 + _TINY)
        # sign at an endpoint from its (shared, C1) normal: T1 -> (0, 1), T2 -> -T2/R
        sg_t1 = jnp.where(z - t1z >= 0.0, 1.0, -1.0)
        sg_t2 = jnp.where(-(r - t2r) * t2r - (z - t2z) * t2z >= 0.0, 1.0, -1.0)
        near_t1 = d_t1 <= d_t2
        d_end = jnp.where(near_t1, d_t1, d_t2)
        s_end = jnp.where(near_t1, sg_t1 * d_t1, sg_t2 * d_t2)
        d_arc = jnp.where(in_cone, jnp.abs(vn - f), d_end)
        s_fil = jnp.where(in_cone, vn - f, s_end)
        # cavity sphere (air inside)
        pn = jnp.sqrt(r * r + z * z + _TINY)
        on_sphere_arc = z * rc <= -r * f
        d_sph = jnp.where(on_sphere_arc, jnp.abs(pn - R), d_t2)
        s_sph = jnp.where(on_sphere_arc, R - pn, sg_t2 * d_t2)
        # pick the closest piece
        d_all = jnp.stack([d_top, d_arc, d_sph])
        s_all = jnp.stack([s_top, s_fil, s_sph])
        k = jnp.argmin(d_all, axis=0)
        return jnp.take_along_axis(s_all, k[None], axis=0)[0]


class Mold(eqx.Module):
    """A set of rigid bodies with prescribed motion, plus an optional blank holder.

    ``sdf(x, t)`` returns the signed distances (n_bodies, ...) of points ``x`` at load
    ``t``; ``displacement(t)`` the body translations (n_bodies, 3). The blank holder
    presses the flange (plan radius >= ``holder_inner_radius``) with
    ``blank_holder_pressure`` (Pa; 0 switches it off): as a dead load per node
    (``holder_plate`` False) or as a rigid flat plate pressed with the force p x the
    flat specimen's area beyond the inner radius, resting on whatever it touches
    (``holder_plate`` True, :mod:`jaxtex.mold.holder_plate`).
    """

    bodies: tuple
    name: str = eqx.field(static=True)
    body_names: tuple = eqx.field(static=True)
    stroke: float = eqx.field(static=True)
    blank_holder_pressure: jnp.ndarray = eqx.field(default_factory=lambda: jnp.asarray(0.0))
    holder_inner_radius: float = eqx.field(static=True, default=math.inf)
    holder_plate: bool = eqx.field(static=True, default=False)
    reference_body: int = eqx.field(static=True, default=0)
    punch_radius: float = eqx.field(static=True, default=math.nan)
    die_radius: float = eqx.field(static=True, default=math.nan)
    die_fillet: float = eqx.field(static=True, default=math.nan)

    def sdf(self, x, t):
        """Signed distances (n_bodies, ...) in m; > 0 in air."""
        return jnp.stack([b.sdf(x, t) for b in self.bodies])

    def displacement(self, t):
        """Rigid translations (n_bodies, 3) of the bodies at load ``t``, m."""
        return jnp.stack([b.position(t) for b in self.bodies])

    def reference_sdf(self, x, t=1.0):
        """Signed distance to the body a formed part is compared with (the die), m."""
        return self.bodies[self.reference_body].sdf(x, t)

    @property
    def has_blank_holder(self) -> bool:
        return math.isfinite(self.holder_inner_radius)


def _pos(name, value):
    return require_positive(name, value, "m")


def _f(v):
    return jnp.asarray(v, dtype=jnp.float64)


def punch_die(
    punch_radius: float = 0.100,
    die_radius: float = 0.103,
    die_fillet: float = 0.010,
    stroke: float = 0.100,
    blank_holder_pressure: float = 0.0,
    holder: str = "pressure",
) -> Mold:
    """The seed's punch-and-die mould (spec/measurement-case.md), lengths in m.

    Bodies: ``punch`` (hemisphere of ``punch_radius`` whose pole touches z = 0 at
    t = 0 and moves by ``stroke`` in -z) and ``die`` (fixed flat top z = 0 with a
    hemispherical cavity of ``die_radius`` and a rim fillet ``die_fillet``).
    ``blank_holder_pressure`` in Pa (0: none), ``holder`` "pressure" (a dead load on the
    flange nodes) or "plate" (a rigid plate pressed with that pressure times the flange
    area). Raises JaxtexError unless all sizes
    are positive and die_radius > punch_radius.
    """
    rp = _pos("punch_radius", punch_radius)
    rd = _pos("die_radius", die_radius)
    rf = _pos("die_fillet", die_fillet)
    st = _pos("stroke", stroke)
    if not rd > rp:
        raise JaxtexError(
            f"die_radius must exceed punch_radius (clearance > 0), got die_radius={rd} m "
            f"and punch_radius={rp} m"
        )
    if st > rd + rf:
        raise JaxtexError(f"stroke must be at most die_radius + die_fillet = {rd + rf} m, "
                          f"got {st} m")
    try:
        p = float(blank_holder_pressure)
    except (TypeError, ValueError):
        raise JaxtexError(
            f"blank_holder_pressure must be a number >= 0 in Pa, got {blank_holder_pressure!r}"
        ) from None
    if not (math.isfinite(p) and p >= 0.0):
        raise JaxtexError(f"blank_holder_pressure must be a number >= 0 in Pa, got {p!r}")
    if holder not in ("pressure", "plate"):
        raise JaxtexError(f"holder must be 'pressure' or 'plate', got {holder!r}")
    punch = PunchBody(offset0=_f([0.0, 0.0, rp]), travel=_f([0.0, 0.0, -st]), radius=_f(rp))
    die = DieBody(offset0=_f([0.0, 0.0, 0.0]), travel=_f([0.0, 0.0, 0.0]), radius=_f(rd),
                  fillet=_f(rf))
    rc = math.sqrt(rd * rd + 2.0 * rd * rf)
    return Mold(
        bodies=(punch, die), name="punch_die", body_names=("punch", "die"), stroke=st,
        blank_holder_pressure=_f(p), holder_inner_radius=(rc if p > 0.0 else math.inf),
        reference_body=1, punch_radius=rp, die_radius=rd, die_fillet=rf,
        holder_plate=holder == "plate",
    )


def sphere(radius: float = 0.100, stroke: float = 0.050, below: bool = True,
           with_plate: bool = False) -> Mold:
    """A rigid ball of ``radius`` (m) whose pole touches the flat sheet (z = 0) at t = 0.

    ``below=True``: the ball is under the sheet and moves ``stroke`` in +z (a sheet
    draped over a sphere, usually with gravity); ``below=False``: above, moving in -z.
    ``with_plate`` adds a fixed flat plate (solid z < 0) under the sheet, so that a
    ball from above presses the sheet onto it.
    """
    R = _pos("radius", radius)
    st = float(stroke)
    if not (math.isfinite(st) and st >= 0.0):
        raise JaxtexError(f"stroke must be a length >= 0 in m, got {stroke!r}")
    sgn = -1.0 if below else 1.0
    ball = SphereBody(offset0=_f([0.0, 0.0, sgn * R]), travel=_f([0.0, 0.0, -sgn * st]),
                      radius=_f(R))
    bodies, names = (ball,), ("sphere",)
    if with_plate:
        bodies += (PlateBody(offset0=_f([0.0, 0.0, 0.0]), travel=_f([0.0, 0.0, 0.0])),)
        names += ("plate",)
    return Mold(bodies=bodies, name="sphere", body_names=names, stroke=st, reference_body=0,
                punch_radius=R)


def plate(z0: float = 0.0, stroke: float = 0.0, side: int = -1) -> Mold:
    """A flat rigid plate (solid below z0 for side=-1) moving ``stroke`` m along -side*z."""
    p = PlateBody(offset0=_f([0.0, 0.0, float(z0)]),
                  travel=_f([0.0, 0.0, -side * float(stroke)]), side=side)
    return Mold(bodies=(p,), name="plate", body_names=("plate",), stroke=float(stroke))


def from_name(name: str, **kw) -> Mold:
    """``"punch_die"`` | ``"sphere"`` | ``"plate"`` with keyword sizes."""
    makers = {"punch_die": punch_die, "sphere": sphere, "plate": plate}
    if name not in makers:
        raise JaxtexError(f"mold must be one of {sorted(makers)}, got {name!r}")
    return makers[name](**kw)
