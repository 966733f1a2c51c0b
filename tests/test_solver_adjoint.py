"""Implicit adjoint gradients of solved trajectories vs central finite differences."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxtex.sheet import SheetMaterial, from_entries, lumped_mass, rect_mesh, sheet_problem
from jaxtex.solve import NewtonOptions, solve_steps, trajectory_vjp, value_and_grad_of

OPTS = NewtonOptions(rtol=1e-13, atol=1e-16)
ENTRIES = dict(a1111=30.0, a2222=15.0, a1212=5.0, a1122=3.0, d11=4e-4, d22=1.5e-4)


def _setup():
    """A soft, anisotropic sheet (cut at 0.3 rad) clamped along one edge, sagging under its
    weight: membrane stretch, bending and the cut angle all change the state, and it is a
    stable equilibrium far from any bifurcation."""
    L, W, h = 0.1, 0.06, 0.02
    mesh = rect_mesh(L, W, h)
    X = np.asarray(mesh.X)
    fixed = np.zeros((mesh.n_nodes, 3), bool)
    fixed[X[:, 0] <= -L / 2 + h * 1.001] = True
    prob = sheet_problem(mesh, g=9.81).with_dirichlet(fixed)
    return mesh, prob, np.array(mesh.reference_positions())


def _material(mesh, cut=0.3, **over):
    e = dict(ENTRIES, **over)
    return from_entries(mesh, e["a1111"], e["a2222"], e["a1212"], e["a1122"], e["d11"],
                        e["d22"], 0.3, cut_angle_rad=cut, d1212=1e-4)


def _loss(x):
    return jnp.sum(x[:, 2]) + 10.0 * jnp.sum(x[:, 0] * x[:, 1])


LOADS = [{"gravity_scale": jnp.asarray(0.5)}, {"gravity_scale": jnp.asarray(1.0)}]


def _solve_loss(prob, x0, mat, inertia=None):
    tr = solve_steps(prob, x0, mat, LOADS, options=OPTS, inertia=inertia)
    assert tr.status == "completed"
    return float(_loss(jnp.asarray(tr.x_final)))


def _directional(g: SheetMaterial, name):
    if name == "a1111":
        return float(jnp.sum(g.A[:, 0, 0]))
    if name == "d11":
        return float(jnp.sum(g.D[:, 0, 0]))
    return float(g.cut_angle_rad)


@pytest.mark.parametrize("dynamic", [False, True])
def test_adjoint_matches_central_differences(dynamic):
    mesh, prob, x0 = _setup()
    mat = _material(mesh)
    inertia = None
    if dynamic:
        inertia = (np.asarray(lumped_mass(mesh, mat)), 0.02)  # BDF1, 2 steps of 20 ms
    val, grad, traj = value_and_grad_of(_loss, prob, x0, mat, LOADS, inertia=inertia,
                                        options=OPTS)
    assert traj.status == "completed" and len(traj.xs) == 3
    assert np.ptp(traj.x_final[:, 2]) > 1e-3  # it really sags
    for name, base, rel in [("a1111", ENTRIES["a1111"], 1e-4), ("d11", ENTRIES["d11"], 1e-4),
                            ("cut", 0.3, 1e-4)]:
        eps = base * 1e-4
        if name == "cut":
            lp = _solve_loss(prob, x0, _material(mesh, cut=0.3 + eps), inertia)
            lm = _solve_loss(prob, x0, _material(mesh, cut=0.3 - eps), inertia)
        else:
            lp = _solve_loss(prob, x0, _material(mesh, **{name: base + eps}), inertia)
            lm = _solve_loss(prob, x0, _material(mesh, **{name: base - eps}), inertia)
        fd = (lp - lm) / (2 * eps)
        ad = _directional(grad, name)
        assert abs(fd) > 1e-8 * abs(val)  # the parameter matters
        assert ad == pytest.approx(fd, rel=rel), name


def test_per_step_cotangents_and_zero_cotangent():
    """A loss on an intermediate state plus the final one equals the sum of the separate
    adjoints (linearity), and a zero cotangent gives a zero gradient."""
    mesh, prob, x0 = _setup()
    mat = _material(mesh)
    traj = solve_steps(prob, x0, mat, LOADS, options=OPTS)
    g1 = np.asarray(jax.grad(_loss)(jnp.asarray(traj.xs[1])))
    g2 = np.asarray(jax.grad(_loss)(jnp.asarray(traj.xs[2])))
    both = trajectory_vjp(prob, traj, mat, [None, g1, g2])
    s1 = trajectory_vjp(prob, traj, mat, {1: g1})
    s2 = trajectory_vjp(prob, traj, mat, g2)
    assert np.allclose(np.asarray(both.D), np.asarray(s1.D) + np.asarray(s2.D), rtol=1e-10,
                       atol=1e-14)
    zero = trajectory_vjp(prob, traj, mat, np.zeros_like(g2))
    assert float(jnp.max(jnp.abs(zero.A))) == 0.0
