"""Self-contact with thickness (jaxtex.sheet.ipc_contact, the ipctk barrier) and the host
term hook of the Newton solver: pair distances against brute force, barrier values
against the closed form, derivatives against central finite differences (parallel edges
included), and solves that must not pass through (crossed ribbons, a folded strip) or
must carry a known load (stacked sheets), with an adjoint gradient against finite
differences while contacts are active."""

import jax.numpy as jnp
import numpy as np
import pytest

from jaxtex.errors import JaxtexError
from jaxtex.metrics.intersections import self_intersections
from jaxtex.sheet import from_entries, rect_mesh, sheet_problem
from jaxtex.sheet.ipc_contact import IPCSelfContact, barrier_scale, stiffness_for_force
from jaxtex.sheet.mesh import square_mesh
from jaxtex.solve import NewtonOptions, minimize
from jaxtex.solve.adjoint import trajectory_vjp
from jaxtex.solve.problem import Problem, nodal_term
from jaxtex.solve.stepping import Trajectory

T_C, DHAT = 0.01, 0.005  # thickness and activation distance of the pair tests (m)


def _closed_form_energy(d, t, dhat, kappa):
    """kappa / s_hat * b(d^2 - t^2) with b(s) = -(s - s_hat)^2 ln(s / s_hat) (J)."""
    sh = barrier_scale(t, dhat)
    s = d * d - t * t
    return kappa / sh * (-(s - sh) ** 2 * np.log(s / sh)) if 0 < s < sh else 0.0


def _fd_check(c, x, h=1e-7):
    """Max errors of gradient vs central FD of the energy and exact Hessian vs central FD
    of the gradient, each relative to the largest entry."""
    g = c.gradient(x)
    H = c.hessian(x, project=False).toarray()
    fd_g = np.zeros(x.size)
    fd_H = np.zeros_like(H)
    for q in range(x.size):
        e = np.zeros(x.size)
        e[q] = h
        xp, xm = (x.reshape(-1) + e).reshape(x.shape), (x.reshape(-1) - e).reshape(x.shape)
        fd_g[q] = (c.energy(xp) - c.energy(xm)) / (2 * h)
        fd_H[:, q] = (c.gradient(xp) - c.gradient(xm)).reshape(-1) / (2 * h)
    return (np.max(np.abs(fd_g - g.reshape(-1))) / np.max(np.abs(g)),
            np.max(np.abs(fd_H - H)) / np.max(np.abs(H)))


def _sample_triangle(a, b, c, n):
    u, v = np.meshgrid(np.linspace(0, 1, n), np.linspace(0, 1, n))
    keep = u + v <= 1
    return a + u[keep, None] * (b - a) + v[keep, None] * (c - a)


def _segment_distance(P, a, b):
    """Exact distances from points P (k, 3) to segment ab."""
    ab = b - a
    s = np.clip((P - a) @ ab / (ab @ ab), 0.0, 1.0)
    return np.linalg.norm(P - (a + s[:, None] * ab), axis=1)


def _brute_segment_segment(a0, a1, b0, b1):
    """Min over a dense sampling of segment a (refined once around the best sample) of
    the exact distance to segment b."""
    s = np.linspace(0, 1, 20001)
    d = _segment_distance(a0 + s[:, None] * (a1 - a0), b0, b1)
    j = int(np.argmin(d))
    s2 = np.linspace(s[max(j - 1, 0)], s[min(j + 1, s.size - 1)], 20001)
    return float(np.min(_segment_distance(a0 + s2[:, None] * (a1 - a0), b0, b1)))


def test_point_triangle_pair_distance_energy_and_derivatives():
    rng = np.random.default_rng(1)
    A = np.array([[0.0, 0.0, 0.0], [0.1, 0.0, 0.0], [0.0, 0.1, 0.0]])
    kappa = stiffness_for_force(1.0, T_C, DHAT)
    dense = _sample_triangle(*A, 1201)
    for _ in range(3):
        # a vertex of a second, far triangle within the band over A's interior
        p = np.r_[rng.uniform(0.02, 0.04, 2), rng.uniform(T_C + 0.1 * DHAT, T_C + 0.9 * DHAT)]
        X = np.vstack([A, p, p + [1.0, 1.0, 1.0], p + [1.0, 2.0, 1.0]])
        c = IPCSelfContact(X, [[0, 1, 2], [3, 4, 5]], thickness=T_C, dhat=DHAT, kappa=kappa)
        d = c.min_distance(X)
        brute = float(np.min(np.linalg.norm(dense - p, axis=1)))
        # sampled minimum is above the exact one by at most the (quadratic) sampling error
        assert d <= brute + 1e-15 and brute - d < 1e-7
        assert c.n_active(X) == 1
        assert c.energy(X) == pytest.approx(_closed_form_energy(brute, T_C, DHAT, kappa),
                                            rel=1e-4)
        eg, eh = _fd_check(c, X)
        assert eg < 1e-6 and eh < 1e-6
    # translation invariance: the pair forces cancel (action = reaction)
    assert np.allclose(c.gradient(X).sum(axis=0), 0.0, atol=1e-12 * np.abs(c.gradient(X)).max())
    # beyond t + dhat nothing acts, at or below t the barrier is infinite
    far = X.copy()
    far[3:, 2] += 2 * DHAT
    assert c.energy(far) == 0.0 and c.n_active(far) == 0
    close = X.copy()
    close[3:, 2] -= close[3, 2] - 0.999 * T_C
    assert c.energy(close) == np.inf


def _edge_pair(theta, z, y0=0.0):
    """Triangle A with edge (0,0,0)-(0.1,0,0), sloping down towards y < 0; triangle B
    with an edge at height z over A's edge (moved by y0 across it), turned by theta about
    z, sloping up towards y > 0 (two roofs meeting at their ridges: only the two edges
    come near each other)."""
    A = np.array([[0.0, 0.0, 0.0], [0.1, 0.0, 0.0], [0.05, -0.1, -0.1]])
    c, s = np.cos(theta), np.sin(theta)
    e = np.array([[-0.03, 0.0], [0.03, 0.0], [0.0, 0.1]])
    B = np.c_[[0.05, y0] + e @ np.array([[c, s], [-s, c]]), [z, z, z + 0.1]]
    return np.vstack([A, B])


# crossing; nearly parallel (mollified), moved across so one end point is the closest;
# exactly parallel
@pytest.mark.parametrize("theta, y0", [(0.7, 0.0), (1e-3, 2e-4), (0.0, 2e-4)])
def test_edge_edge_pair_distance_and_derivatives(theta, y0):
    z = T_C + 0.4 * DHAT
    X = _edge_pair(theta, z, y0)
    kappa = stiffness_for_force(1.0, T_C, DHAT)
    c = IPCSelfContact(X, [[0, 1, 2], [3, 4, 5]], thickness=T_C, dhat=DHAT, kappa=kappa)
    brute = _brute_segment_segment(X[0], X[1], X[3], X[4])
    assert c.min_distance(X) == pytest.approx(brute, abs=1e-10)
    assert c.energy(X) > 0
    if theta == 0.7:  # a single unmollified edge-edge pair: the closed form
        assert brute == pytest.approx(z, abs=1e-10)  # crossing lines at heights z apart
        assert c.energy(X) == pytest.approx(_closed_form_energy(brute, T_C, DHAT, kappa),
                                            rel=1e-9)
    if theta > 0:
        eg, eh = _fd_check(c, X)
        assert eg < 1e-6 and eh < 1e-6
    else:
        # exactly parallel edges have a segment of closest points (a tie between the
        # end-point distance types): the Hessian is only Lipschitz there and central
        # differences converge to it linearly in the step
        errs = [_fd_check(c, X, h) for h in (1e-6, 1e-7)]
        assert all(eg < 1e-6 for eg, _ in errs)
        assert errs[1][1] < 1e-3 and errs[1][1] < 0.2 * errs[0][1]
    # repulsive: B is pushed up (+z), A down
    g = c.gradient(X)
    assert g[3:, 2].sum() < 0 < g[:3, 2].sum()


def test_edge_edge_energy_is_continuous_into_the_parallel_limit():
    z = T_C + 0.4 * DHAT
    kappa = stiffness_for_force(1.0, T_C, DHAT)
    X0 = _edge_pair(0.0, z)
    c = IPCSelfContact(X0, [[0, 1, 2], [3, 4, 5]], thickness=T_C, dhat=DHAT, kappa=kappa)
    E = [c.energy(_edge_pair(th, z)) for th in (1e-4, 1e-6, 1e-8)]
    assert np.all(np.isfinite(E))
    assert abs(E[-1] - c.energy(X0)) < 1e-6 * c.energy(X0)


# a point over a triangle, crossing edges, nearly parallel (mollified) edges
@pytest.mark.parametrize("theta, y0", [(None, 0.0), (0.7, 0.0), (1e-3, 2e-4)])
@pytest.mark.parametrize("rate", [0.0, 0.5])
def test_thickness_partials_match_finite_differences(theta, y0, rate):
    # the barrier's derivatives with respect to the thickness at fixed positions,
    # against central differences of the energy and gradient of barriers built at t +- h
    # (dhat moving with t at ``rate``: 0.5 is the drape's dhat = t / 2)
    if theta is None:
        A = np.array([[0.0, 0.0, 0.0], [0.1, 0.0, 0.0], [0.0, 0.1, 0.0]])
        p = np.array([0.03, 0.02, T_C + 0.4 * DHAT])
        X, tris = np.vstack([A, p, p + [1.0, 1.0, 1.0], p + [1.0, 2.0, 1.0]]), [[0, 1, 2],
                                                                              [3, 4, 5]]
    else:
        X, tris = _edge_pair(theta, T_C + 0.4 * DHAT, y0), [[0, 1, 2], [3, 4, 5]]

    def barrier(t):
        return IPCSelfContact(X, tris, thickness=t, dhat=DHAT + rate * (t - T_C), kappa=3.0)

    dE, dg = barrier(T_C).thickness_partials(X, rate)
    h = 1e-6 * T_C
    fd_E = (barrier(T_C + h).energy(X) - barrier(T_C - h).energy(X)) / (2 * h)
    fd_g = (barrier(T_C + h).gradient(X) - barrier(T_C - h).gradient(X)) / (2 * h)
    assert abs(fd_E) > 0 and dE == pytest.approx(fd_E, rel=1e-6)
    np.testing.assert_allclose(dg, fd_g, atol=1e-6 * np.abs(fd_g).max())
    # a thicker fabric pushes harder: the repulsion on the upper part grows with t
    assert dg[3:, 2].sum() < 0


def test_bad_input_names_the_thing():
    X = np.zeros((3, 3))
    with pytest.raises(JaxtexError, match="thickness"):
        IPCSelfContact(X, [[0, 1, 2]], thickness=-1.0, dhat=1e-3, kappa=1.0)
    with pytest.raises(JaxtexError, match="dhat"):
        IPCSelfContact(X, [[0, 1, 2]], thickness=1e-3, dhat=0.0, kappa=1.0)
    with pytest.raises(JaxtexError, match="triangles"):
        IPCSelfContact(X, [[0, 1, 5]], thickness=1e-3, dhat=1e-3, kappa=1.0)
    with pytest.raises(JaxtexError, match="force"):
        stiffness_for_force(0.0, 1e-3, 1e-3)


class _Recorder:
    """A host term that forwards to ``c`` and records every state it is evaluated at
    (the Newton line search evaluates the energy at every trial state)."""

    def __init__(self, c):
        self.c, self.states = c, []

    def energy(self, x):
        self.states.append(np.array(x))
        return self.c.energy(x)

    def gradient(self, x):
        return self.c.gradient(x)

    def hessian(self, x, project=True):
        return self.c.hessian(x, project)

    def step_bound(self, x, x_trial):
        return self.c.step_bound(x, x_trial)


def _spring_fn(xl, d, params, load):
    return 0.5 * d["k"] * (xl[0, 2] - d["z"]) ** 2


def test_crossed_ribbons_do_not_pass_through():
    """Two ribbons of two long triangles each, crossed at 90 degrees: no vertex lies over
    the other ribbon, so only edge-edge pairs can hold them apart. Springs pull the upper
    ribbon 5 cm below the lower one; a Newton step gets there at once without contact."""
    w, L, z0 = 0.1, 1.0, 0.05
    A = np.array([[-L, -w, 0], [L, -w, 0], [L, w, 0], [-L, w, 0]], float)
    B = np.array([[-w, -L, z0], [w, -L, z0], [w, L, z0], [-w, L, z0]], float)
    X = np.vstack([A, B])
    tris = [[0, 1, 2], [0, 2, 3], [4, 5, 6], [4, 6, 7]]
    k = 10.0
    prob = Problem(terms=(nodal_term(_spring_fn, 8, nodes=[4, 5, 6, 7],
                                     data={"k": jnp.full(4, k), "z": jnp.full(4, -z0)}),),
                   n_nodes=8)
    fixed = np.ones((8, 3), bool)
    fixed[4:, 2] = False
    opts = NewtonOptions(rtol=0.0, atol=1e-10, max_iter=200)
    free = minimize(prob, X, None, fixed_mask=fixed, options=opts)
    assert free.converged and np.allclose(free.x[4:, 2], -z0)  # through the lower ribbon
    c = IPCSelfContact(X, tris, thickness=T_C, dhat=DHAT,
                       kappa=stiffness_for_force(k * z0, T_C, DHAT))
    rec = _Recorder(c)
    r = minimize(prob, X, None, fixed_mask=fixed, options=opts, host_terms=[rec])
    assert r.converged, r.message
    zc = r.x[4:, 2]
    assert np.all((zc > T_C) & (zc < T_C + DHAT))
    coll = c.collisions(r.x)[1]
    assert len(coll.ee_collisions) > 0 and len(coll.fv_collisions) == 0
    # the springs' pull is carried by the contact: action = reaction on the two ribbons
    g = c.gradient(r.x)
    assert -g[4:, 2].sum() == pytest.approx(k * np.sum(zc + z0), rel=1e-8)
    assert g[:4, 2].sum() == pytest.approx(-g[4:, 2].sum(), rel=1e-10)
    for y in rec.states:  # every trial state stayed a thickness apart
        assert np.min(y[4:, 2]) > T_C


def _pressure_fn(xl, d, params, load):
    return params["p"] * d["area"] * xl[0, 2]


def _stacked_sheets(p, t, dhat, side=0.04, h=0.01):
    """A fixed lower sheet at z = 0 and an upper one (nodes in triangle interiors of the
    lower one, z free, x and y held) at z = t + 3 dhat under a pressure p."""
    m = square_mesh(side, h)
    X2, tris = np.asarray(m.X), np.asarray(m.tris)
    n = len(X2)
    lower = np.c_[X2, np.zeros(n)]
    upper = np.c_[X2 + [0.3 * h, 0.2 * h], np.full(n, t + 3 * dhat)]
    X = np.vstack([lower, upper])
    area = np.zeros(n)
    np.add.at(area, tris.reshape(-1), np.repeat(np.asarray(m.area) / 3, 3))
    prob = Problem(terms=(nodal_term(_pressure_fn, 2 * n, nodes=np.arange(n, 2 * n),
                                     data={"area": jnp.asarray(area)}),), n_nodes=2 * n)
    fixed = np.ones((2 * n, 3), bool)
    fixed[n:, 2] = False
    c = IPCSelfContact(X, np.vstack([tris, tris + n]), thickness=t, dhat=dhat,
                       kappa=stiffness_for_force(p * h * h, t, dhat))
    return prob, X, fixed, c, n, side * side


@pytest.mark.parametrize("scale", [1.0, 30.0])  # the design load and 30x it
def test_stacked_sheets_rest_a_thickness_apart_carrying_the_pressure(scale):
    t, dhat, p = 1e-3, 5e-4, 20.0
    prob, X, fixed, c, n, area = _stacked_sheets(p, t, dhat)
    opts = NewtonOptions(rtol=0.0, atol=1e-9 * p * area, max_iter=100, max_step=1e-3)
    params = {"p": jnp.asarray(p * scale)}
    r = minimize(prob, X, params, fixed_mask=fixed, options=opts, host_terms=[c])
    assert r.converged, r.message
    z = r.x[n:, 2]
    assert np.all((z > t) & (z < t + dhat))
    g = c.gradient(r.x)
    assert -g[n:, 2].sum() == pytest.approx(p * scale * area, rel=1e-6)
    assert g[:n, 2].sum() == pytest.approx(-g[n:, 2].sum(), rel=1e-10)


def test_adjoint_with_active_contacts_matches_finite_differences():
    """d(mean height of the upper sheet)/dp through the solve with every node of the
    upper sheet in contact: implicit adjoint (exact barrier Hessian) vs central FD."""
    t, dhat, p = 1e-3, 5e-4, 20.0
    prob, X, fixed, c, n, area = _stacked_sheets(p, t, dhat)
    opts = NewtonOptions(rtol=0.0, atol=1e-13, max_iter=100, max_step=1e-3)

    def solve(pv):
        r = minimize(prob, X, {"p": jnp.asarray(pv)}, fixed_mask=fixed, options=opts,
                     host_terms=[c])
        assert r.converged, r.message
        return r

    r = solve(p)
    assert c.n_active(r.x) > n
    dL = np.zeros_like(X)
    dL[n:, 2] = 1.0 / n
    traj = Trajectory(xs=[X, r.x], loads=[None, None], dts=[0.0, 0.0], results=[None, r],
                      requested=[1], fixed_mask=fixed)
    g = float(trajectory_vjp(prob, traj, {"p": jnp.asarray(p)}, dL, host_terms=[c])["p"])
    dp = 1e-3 * p
    fd = (solve(p + dp).x[n:, 2].mean() - solve(p - dp).x[n:, 2].mean()) / (2 * dp)
    assert g < 0
    assert g == pytest.approx(fd, rel=1e-5)
    # without the barrier's Hessian the adjoint would be singular (the sheet floats)
    with pytest.raises(JaxtexError):
        trajectory_vjp(prob, traj, {"p": jnp.asarray(p)}, dL)


def _load_fn(xl, d, params, load):
    return d["force"] * xl[0, 2]


def _folded_strip(R, L=0.2, W=0.02, h=0.005):
    """A strip folded 180 degrees at its middle over a semicircle of radius R (isometric:
    the flat lower layer at z = 0, the upper at z = 2 R). Returns mesh, x, lower mask."""
    mesh = rect_mesh(L, W, h)
    X = np.asarray(mesh.X)
    a = -np.pi * R / 2
    th = np.clip((X[:, 0] - a) / R, 0.0, np.pi)
    x = np.where(X[:, 0] < a, X[:, 0],
                 np.where(X[:, 0] > a + np.pi * R, a - (X[:, 0] - a - np.pi * R),
                          a + R * np.sin(th)))
    z = np.where(X[:, 0] < a, 0.0, np.where(X[:, 0] > a + np.pi * R, 2 * R,
                                            R - R * np.cos(th)))
    return mesh, np.c_[x, X[:, 1], z], X[:, 0] < a - h / 2


def test_folded_strip_pressed_stays_uncrossed():
    t, dhat, p, h = 1e-3, 5e-4, 50.0, 0.005
    mesh, x0, lower = _folded_strip(R=3e-3, h=h)
    n = mesh.n_nodes
    assert self_intersections(x0, np.asarray(mesh.tris))["count"] == 0
    mat = from_entries(mesh, 2e4, 2e4, 2e3, 0.0, 1e-4, 1e-4, 0.3)
    area = np.zeros(n)
    np.add.at(area, np.asarray(mesh.tris).reshape(-1), np.repeat(np.asarray(mesh.area) / 3, 3))
    upper = np.asarray(mesh.X)[:, 0] > 0
    press = nodal_term(_load_fn, n, nodes=np.nonzero(upper)[0], name="press",
                       data={"force": jnp.asarray(p * area[upper])})
    fixed = np.zeros((n, 3), bool)
    fixed[lower] = True
    prob = sheet_problem(mesh, g=0.0).with_terms(press).with_dirichlet(fixed)
    c = IPCSelfContact(np.asarray(mesh.X), np.asarray(mesh.tris), thickness=t, dhat=dhat,
                       kappa=stiffness_for_force(p * h * h, t, dhat))
    rec = _Recorder(c)
    accepted = []
    opts = NewtonOptions(rtol=0.0, atol=1e-6 * p * h * h, max_iter=300, max_step=h / 2)
    r = minimize(prob, x0, mat, options=opts, host_terms=[rec],
                 callback=lambda d: accepted.append(np.array(d["x"])))
    assert r.converged, r.message
    tris = np.asarray(mesh.tris)
    assert len(accepted) == r.iterations and len(rec.states) > r.iterations
    for y in accepted + rec.states:
        assert self_intersections(y, tris)["count"] == 0
    for y in accepted:
        assert c.min_distance(y) > t
    # the upper layer came down onto the lower one: within the band far from the crease
    tip = upper & (np.asarray(mesh.X)[:, 0] > 0.06)
    assert np.all((r.x[tip, 2] > t) & (r.x[tip, 2] < t + dhat))



def _two_flat_sheets(upper_z):
    """Two 0.2 m sheets (10 mm elements), the upper one shifted by (3, 2) mm at heights
    ``upper_z(n)`` (n,): (positions (2n, 3), triangles, n)."""
    m = square_mesh(0.2, 0.01)
    X2, tris = np.asarray(m.X), np.asarray(m.tris)
    n = len(X2)
    X = np.vstack([np.c_[X2, np.zeros(n)], np.c_[X2 + [3e-3, 2e-3], upper_z(n)]])
    return X, np.vstack([tris, tris + n]), n


def test_barrier_evaluations_repeat_bit_for_bit():
    # two stacked 0.2 m sheets inside each other's activation band (hundreds of active
    # pairs): energy, gradient and Hessian are the same to the last bit on every call,
    # so a drape takes the same path in every run (ipctk's parallel sums are not)
    import hashlib

    t, dhat = 1e-3, 5e-4
    rng = np.random.default_rng(8)
    X, tri2, n = _two_flat_sheets(lambda n: t + dhat * (0.2 + 0.6 * rng.random(n)))
    c = IPCSelfContact(X, tri2, thickness=t, dhat=dhat, kappa=1.0)
    assert c.n_active(X) > 300
    seen = set()
    for _ in range(10):
        c._cache.clear()
        seen.add((repr(c.energy(X)), hashlib.md5(c.gradient(X).tobytes()).hexdigest(),
                  hashlib.md5(c.hessian(X, project=True).toarray().tobytes()).hexdigest()))
    assert len(seen) == 1


def test_the_step_bound_repeats_bit_for_bit_on_all_threads():
    # the CCD bound runs multi-threaded (a minimum: order-independent) and leaves the
    # barrier sums on one thread
    import jaxtex.sheet.ipc_contact as ic

    t, dhat = 1e-3, 5e-4
    X, tri2, n = _two_flat_sheets(lambda n: np.full(n, 2 * t))
    c = IPCSelfContact(X, tri2, thickness=t, dhat=dhat, kappa=1.0)
    Y = X.copy()
    Y[n:, 2] -= 3 * t * np.random.default_rng(9).random(n)
    bounds = {c.step_bound(X, Y) for _ in range(10)}
    assert len(bounds) == 1 and 0 < bounds.pop() < 1
    assert ic.ipctk.get_num_threads() == 1


def test_kept_candidates_find_the_same_pairs_as_a_broad_phase_per_state():
    # two stacked sheets, the upper one pressed down along a straight path: every state
    # on the path built from the kept candidates (one broad phase) has the pairs, energy
    # and gradient of its own broad phase, and the CCD bound on the candidates equals
    # the full CCD's; a state farther than the margin gets a broad phase of its own
    t, dhat = 1e-3, 5e-4
    rng = np.random.default_rng(10)
    X, tri2, n = _two_flat_sheets(lambda n: t + 3 * dhat + 1e-4 * rng.random(n))
    Y = X.copy()
    Y[n:, 2] -= 3.5 * dhat * (0.5 + 0.5 * rng.random(n))
    kw = dict(thickness=t, dhat=dhat, kappa=1.0)
    swept, fresh = IPCSelfContact(X, tri2, **kw), IPCSelfContact(X, tri2, **kw)
    swept.sweep(X, Y)
    bound = fresh.step_bound(X, Y)
    assert 0 < bound < 1 and swept.step_bound(X, Y) == bound
    active = []
    for s in bound * np.array([0.2, 0.5, 0.8, 0.95]):
        Z = X + s * (Y - X)
        active.append(fresh.n_active(Z))
        assert swept.n_active(Z) == active[-1]
        assert swept.energy(Z) == pytest.approx(fresh.energy(Z), rel=1e-12, abs=0)
        np.testing.assert_allclose(swept.gradient(Z), fresh.gradient(Z), rtol=0,
                                   atol=1e-12 * np.max(np.abs(fresh.gradient(Z))) + 1e-300)
        assert swept.step_bound(X, Z) == fresh.step_bound(X, Z)
    assert max(active) > 300
    W = X + 0.8 * bound * (Y - X)
    W[n:, :2] += 2 * swept.reuse_margin_m
    assert swept._candidates_for(swept._x(W)) is None
    assert swept.n_active(W) == fresh.n_active(W) > 0
    # a short path: candidates kept for every state within the margin, on the path or not
    Z0 = X + 0.8 * bound * (Y - X)
    near = IPCSelfContact(X, tri2, **kw)
    near.sweep(Z0, Z0 + 0.1 * (Y - X) * near.reuse_margin_m / np.max(np.abs(Y - X)))
    assert near._sweep[0] == "near"
    for k in range(4):
        # in-plane moves only: the stacked sheets keep their gaps, so the energy is finite
        Z = Z0.copy()
        Z[:, :2] += 0.9 * near.reuse_margin_m * (rng.random((len(Z0), 2)) - 0.5) * (k > 0)
        assert near._candidates_for(near._x(Z)) is not None
        assert near.n_active(Z) == fresh.n_active(Z) > 0
        assert np.isfinite(fresh.energy(Z)) and fresh.energy(Z) > 0
        assert near.energy(Z) == pytest.approx(fresh.energy(Z), rel=1e-12, abs=0)
