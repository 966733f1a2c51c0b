"""Newton solver, sparse assembly, load stepping with cut-back, Dirichlet steps."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxtex.errors import JaxtexError
from jaxtex.sheet import from_entries, rect_mesh, sheet_problem
from jaxtex.solve import NewtonOptions, hessian_matrix, minimize, solve_steps
from jaxtex.solve.results import RESULTS

L, W, H = 0.1, 0.02, 0.005


def test_sparse_hessian_matches_autodiff_hvp():
    """Assembled sparse Hessian (all DOFs and free DOFs only) times random vectors equals
    forward-over-reverse Hessian-vector products of the total energy."""
    mesh = rect_mesh(0.04, 0.02, 0.01)
    mat = from_entries(mesh, 1e4, 8e3, 1e2, 2e3, 2e-3, 1e-3, 0.3, 0.3)
    prob = sheet_problem(mesh, g=9.81)
    rng = np.random.default_rng(0)
    x = np.asarray(mesh.reference_positions()) + 2e-3 * rng.standard_normal((mesh.n_nodes, 3))
    grad = jax.grad(lambda y: prob.energy(y, mat, None))

    def hvp(v):
        return np.asarray(jax.jvp(grad, (jnp.asarray(x),), (jnp.asarray(v),))[1]).reshape(-1)

    fixed = np.zeros((mesh.n_nodes, 3), bool)
    fixed[:3] = True
    K, _ = hessian_matrix(prob, x, mat)
    Kr, _ = hessian_matrix(prob, x, mat, fixed_mask=fixed)
    keep = ~fixed.reshape(-1)
    for _ in range(3):
        v = rng.standard_normal((mesh.n_nodes, 3))
        ref = hvp(v)
        assert np.allclose(K @ v.reshape(-1), ref, rtol=1e-9, atol=1e-9 * np.abs(ref).max())
        v[fixed] = 0.0
        ref = hvp(v)[keep]
        got = Kr @ v.reshape(-1)[keep]
        assert np.allclose(got, ref, rtol=1e-9, atol=1e-9 * np.abs(ref).max())


def _strip():
    mesh = rect_mesh(L, W, H)
    mat = from_entries(mesh, 2e4, 2e4, 2e3, 0.0, 1e-4, 1e-4, 0.3)
    X = np.asarray(mesh.X)
    ends = np.isclose(np.abs(X[:, 0]), L / 2)
    fixed = np.zeros((mesh.n_nodes, 3), bool)
    fixed[ends, 0] = True
    fixed[ends, 2] = True  # pinned (hinged) ends
    fixed[np.argmin(np.abs(X[:, 0] + L / 2) + np.abs(X[:, 1])), 1] = True
    return mesh, mat, X, fixed


def _shortened_strip(shortening=0.01):
    """The pinned strip shortened by ``shortening`` L, flat with a 1e-5 m half-sine bump:
    (mesh, material, X, Problem, x0, Delta L)."""
    mesh, mat, X, fixed = _strip()
    delta = shortening * L
    x0 = np.array(mesh.reference_positions())
    x0[:, 0] *= 1 - delta / L
    x0[:, 2] = 1e-5 * np.cos(np.pi * X[:, 0] / L)
    return mesh, mat, X, sheet_problem(mesh).with_dirichlet(fixed), x0, delta


def _pinned_ends(load, x_prev):
    """Dirichlet values: the end lines moved inwards by load['shortening']/2 each."""
    x = np.array(x_prev)
    X0 = _pinned_ends.X
    ends = np.isclose(np.abs(X0[:, 0]), L / 2)
    x[ends, 0] = np.sign(X0[ends, 0]) * (L / 2 - float(load["shortening"]) / 2)
    x[ends, 2] = 0.0
    return x


def test_buckling_monotone_energy_and_elastica_amplitude():
    """A pinned strip shortened by 1% buckles into a half sine of amplitude
    (2/pi) sqrt(Delta L) (inextensible small-amplitude elastica). The flat compressed start is
    a saddle: the exact Hessian is indefinite, the solver must project, and the energy must
    decrease at every iteration."""
    mesh, mat, X, prob, x0, delta = _shortened_strip()
    res = minimize(prob, x0, mat, options=NewtonOptions(max_iter=100))
    assert res.converged, res.message
    assert res.projected_iterations > 0
    e = np.asarray(res.energies)
    assert np.all(np.diff(e) <= 1e-12 * abs(e[0]))
    amp = np.abs(res.x[np.isclose(X[:, 0], 0.0), 2]).mean()
    assert amp == pytest.approx(2 / np.pi * np.sqrt(delta * L), rel=0.05)


def test_quasi_static_steps_with_prescribed_dirichlet():
    mesh, mat, X, fixed = _strip()
    _pinned_ends.X = X
    prob = sheet_problem(mesh).with_dirichlet(fixed, _pinned_ends)
    x0 = np.array(mesh.reference_positions())
    x0[:, 2] = 1e-5 * np.cos(np.pi * X[:, 0] / L)
    loads = [{"shortening": jnp.asarray(s * L)} for s in (0.002, 0.005, 0.01)]
    seen = []
    traj = solve_steps(prob, x0, mat, loads, callback=seen.append,
                       load0={"shortening": jnp.asarray(0.0)})
    assert traj.status == "completed", traj.message
    assert all(r.converged for r in traj.results[1:])
    assert len(seen) == len(traj.xs) - 1 and len(traj.requested) == 3
    mid = np.isclose(X[:, 0], 0.0)
    amps = [np.abs(traj.xs[j][mid, 2]).mean() for j in traj.requested]
    assert amps[0] < amps[1] < amps[2]
    ends = np.isclose(X[:, 0], L / 2)
    assert np.allclose(traj.x_final[ends, 0], L / 2 - 0.005 * L, atol=1e-15)


def test_cut_back_recovers_and_failure_keeps_states():
    """A sagging sheet needs 10 Newton iterations for full gravity at once: with max_iter=8
    the step fails, and halving the increment rescues it."""
    from test_solver_adjoint import _material, _setup

    mesh, prob, x0 = _setup()
    mat = _material(mesh)
    loads = [{"gravity_scale": jnp.asarray(1.0)}]
    load0 = {"gravity_scale": jnp.asarray(0.0)}
    traj = solve_steps(prob, x0, mat, loads, options=NewtonOptions(max_iter=8), load0=load0)
    assert traj.status == "completed", traj.message
    assert len(traj.xs) > 2 and max(i["depth"] for i in traj.info) > 0
    assert float(traj.loads[-1]["gravity_scale"]) == pytest.approx(1.0)
    full = minimize(prob, x0, mat, load=loads[0])
    assert np.allclose(traj.x_final, full.x, atol=1e-9)
    # hopeless settings: it fails, but reports and keeps what it has
    bad = NewtonOptions(max_iter=1, max_cutbacks=1)
    traj = solve_steps(prob, x0, mat, loads, options=bad, load0=load0)
    assert traj.result == RESULTS.load_step_failed and traj.status.startswith("failed")
    assert "cut-backs" in traj.message
    assert len(traj.xs) >= 1 and np.array_equal(traj.xs[0], x0)


def test_keyboard_interrupt_returns_states_so_far():
    mesh, mat, X, fixed = _strip()
    _pinned_ends.X = X
    prob = sheet_problem(mesh).with_dirichlet(fixed, _pinned_ends)
    x0 = np.array(mesh.reference_positions())

    def stop(info):
        if info["state"] == 2:
            raise KeyboardInterrupt

    loads = [{"shortening": jnp.asarray(s)} for s in (1e-5, 2e-5, 3e-5, 4e-5)]
    traj = solve_steps(prob, x0, mat, loads, callback=stop,
                       load0={"shortening": jnp.asarray(0.0)})
    assert traj.status == "interrupted" and len(traj.xs) == 3


def test_dense_callable_energy():
    """A plain callable: quadratic bowl with minimum at p; fixed DOFs stay at x0."""
    p = jnp.arange(12.0).reshape(4, 3) / 10

    def f(x, params):
        return 0.5 * jnp.sum((x - params) ** 2 * jnp.array([1.0, 2.0, 3.0]))

    fixed = np.zeros((4, 3), bool)
    fixed[0] = True
    x0 = np.zeros((4, 3))
    res = minimize(f, x0, p, fixed_mask=fixed)
    assert res.converged and res.iterations <= 2
    assert np.allclose(res.x[1:], np.asarray(p)[1:], atol=1e-12)
    assert np.all(res.x[0] == 0)


@pytest.mark.parametrize("hessian", ["auto", "projected", "shifted"])
def test_check_stability_tells_minimum_from_saddle(hessian):
    # E = (x^2 - 1)^2 + y^2 + z^2: x = 0 is a stationary point with Hessian diag(-4, 2, 2)
    # (a saddle), x = +-1 minima with diag(8, 2, 2)
    def energy(x, params):
        return (x[0, 0] ** 2 - 1.0) ** 2 + x[0, 1] ** 2 + x[0, 2] ** 2

    opts = NewtonOptions(rtol=1e-10, atol=1e-12, hessian=hessian, check_stability=True)
    at_saddle = minimize(energy, np.zeros((1, 3)), None, options=opts)
    assert at_saddle.converged and at_saddle.stable is False
    to_min = minimize(energy, np.array([[0.3, 0.2, -0.1]]), None, options=opts)
    assert to_min.converged and to_min.stable is True
    assert to_min.x[0, 0] == pytest.approx(1.0, abs=1e-8)
    assert minimize(energy, np.zeros((1, 3)), None).stable is None  # not asked


def test_shifted_hessian_steps_through_mild_indefiniteness():
    # E = (x^2 - 1)^2 + 1000 (y^2 + z^2) from x = 0.57, just inside the spinodal
    # x = 1/sqrt(3): the exact Hessian's one negative eigenvalue (-0.10) is 1e-4 of its
    # mean diagonal, so a shift of the exact Hessian makes it positive definite where
    # "auto" would project. The shifted steps are descent steps (energy monotone), the
    # solve reaches the minimum x = 1, and its stability is read from an unshifted
    # factorisation (True at the minimum, not inherited from a shifted one).
    def energy(x, params):
        return (x[0, 0] ** 2 - 1.0) ** 2 + 1e3 * (x[0, 1] ** 2 + x[0, 2] ** 2)

    kinds = []
    opts = NewtonOptions(rtol=0.0, atol=1e-10, hessian="shifted", check_stability=True)
    r = minimize(energy, np.array([[0.57, 1e-3, -1e-3]]), None, options=opts,
                 callback=lambda info: kinds.append(info["kind"]))
    assert r.converged and r.stable is True
    assert r.x[0, 0] == pytest.approx(1.0, abs=1e-9)
    assert kinds[0] == "shifted" and "projected" not in kinds
    assert np.all(np.diff(r.energies) <= 0.0)


def test_escape_saddles_reaches_a_minimum():
    # the same double well started exactly at its saddle: the escape leaves it along the
    # negative-curvature direction x and converges to a minimum x = +-1
    def energy(x, params):
        return (x[0, 0] ** 2 - 1.0) ** 2 + x[0, 1] ** 2 + x[0, 2] ** 2

    opts = NewtonOptions(rtol=0.0, atol=1e-10, escape_saddles=2, max_step=0.5)
    r = minimize(energy, np.zeros((1, 3)), None, options=opts)
    assert r.converged and r.stable is True and r.saddle_escapes == 1
    assert abs(r.x[0, 0]) == pytest.approx(1.0, abs=1e-8)
    assert r.energy < 1.0  # below the saddle's energy


def test_factor_reuse_reaches_the_same_buckled_strip():
    """Chord steps (reuse_factor) are descent steps from a positive-definite factor: the
    buckled strip of the test above is reached with fewer factorisations, the energy still
    decreases at every iteration, and the minimiser agrees with fresh-factor Newton."""
    mesh, mat, X, prob, x0, delta = _shortened_strip()
    fresh = minimize(prob, x0, mat, options=NewtonOptions(max_iter=200))
    reuse = minimize(prob, x0, mat, options=NewtonOptions(max_iter=200, reuse_factor=3))
    assert fresh.converged and reuse.converged, reuse.message
    assert reuse.reused_iterations > 0 and fresh.reused_iterations == 0
    assert reuse.factorizations < fresh.factorizations
    e = np.asarray(reuse.energies)
    assert np.all(np.diff(e) <= 1e-12 * abs(e[0]))
    assert reuse.energy == pytest.approx(fresh.energy, rel=1e-8)
    # the same buckle, up to its sign (the mirror image is an equal minimum)
    z_f, z_r = fresh.x[:, 2], reuse.x[:, 2]
    assert min(np.max(np.abs(z_r - z_f)), np.max(np.abs(z_r + z_f))) < 1e-6 * L


def test_factor_reuse_rejects_bad_settings():
    with pytest.raises(JaxtexError, match="reuse_factor"):
        minimize(lambda x, p: jnp.sum(x**2), np.ones((1, 3)), None,
                 options=NewtonOptions(reuse_factor=-1))
