"""Cantilevered strip under its own weight vs the elastica (Peirce's bending-length test).

Independent reference: the inextensible elastica D theta'' = -q (l - s) cos(theta),
theta(0) = 0, theta'(l) = 0 (q = rho g weight per area, D bending stiffness per width),
solved with scipy's collocation BVP solver; tip deflection = int_0^l sin(theta) ds.
"""

import jax.numpy as jnp
import numpy as np
import pytest
from scipy.integrate import solve_bvp

from jaxtex.sheet import from_entries, rect_mesh, sheet_problem
from jaxtex.solve import solve_steps


def elastica_tip(length, D, q):
    s = np.linspace(0.0, length, 201)

    def f(s, y):
        return np.vstack([y[1], -(q / D) * (length - s) * np.cos(y[0])])

    def bc(ya, yb):
        return np.array([ya[0], yb[1]])

    guess = np.vstack([0.5 * s / length, 0.5 / length * np.ones_like(s)])
    sol = solve_bvp(f, bc, s, guess, tol=1e-8, max_nodes=100000)
    assert sol.success
    ss = np.linspace(0.0, length, 4001)
    th = sol.sol(ss)[0]
    return np.trapezoid(np.sin(th), ss), np.trapezoid(np.cos(th), ss)


def test_cantilever_tip_deflection_matches_elastica():
    L, W, h = 0.2, 0.02, 0.005
    D, rho, g = 3e-3, 0.3, 9.81
    mesh = rect_mesh(L, W, h)
    mat = from_entries(mesh, 1e4, 1e4, 1e3, 0.0, D, D, rho)
    X = np.asarray(mesh.X)
    x0 = np.array(mesh.reference_positions())
    clamp = X[:, 0] <= -L / 2 + h * 1.001  # two node columns + centres: a true clamp
    fixed = np.zeros_like(x0, bool)
    fixed[clamp] = True
    prob = sheet_problem(mesh, g=g).with_dirichlet(fixed)
    loads = [{"gravity_scale": jnp.asarray(s)} for s in (0.25, 0.5, 0.75, 1.0)]
    traj = solve_steps(prob, x0, mat, loads)
    assert traj.status == "completed", traj.message
    tip = np.isclose(X[:, 0], L / 2)
    free_len = L - h
    c = (D / (rho * g)) ** (1 / 3)  # Peirce bending length
    assert 1.5 < free_len / c < 2.5  # genuinely nonlinear (large-deflection) regime
    dz_ref, dx_ref = elastica_tip(free_len, D, rho * g)
    dz = -traj.x_final[tip, 2].mean()
    dx = traj.x_final[tip, 0].mean() - (-L / 2 + h)
    assert dz == pytest.approx(dz_ref, rel=0.03)
    assert dx == pytest.approx(dx_ref, rel=0.03)
