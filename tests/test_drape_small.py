"""Drape solver on small configurations: symmetry, contact, monotone energy, adjoint vs FD.

All tests share one tiny mesh (60 mm square, 10 mm grid: 85 nodes) so that the jit
compilation (the bulk of the time) happens once per session: the sheet lies on the pole
of a ball of radius 0.1 m that rises 4 mm, under gravity (a drape over a sphere).
"""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxtex.errors import JaxtexError
from jaxtex.mold import punch_die, sphere
from jaxtex.scenes import Process, drape_scene, drape_states
from jaxtex.scenes.drape import drape

# balanced fabric (a1111 = a2222) with a stiffer bending than glass, away from folding
BAL = dict(a1111=8559.0, a2222=8559.0, a1212=311.2, a1122=14.2, d11=2e-4, d22=2e-4,
           areal_density=0.08)
KW = dict(side_m=0.06, element_m=0.01, n_steps=2, progress=False, g=9.81, qs_inertia=1e-4)
MOLD = sphere(radius=0.1, stroke=0.004, below=True)
PEN_TOL = 1e-4  # m: the stated penetration tolerance of the default penalty


def _node_map(X, f):
    """Index map i -> j with X[j] = f(X[i]) on the symmetric mesh (exact to 1e-12)."""
    Y = f(X)
    d = np.linalg.norm(X[None, :, :] - Y[:, None, :], axis=2)
    j = d.argmin(axis=1)
    assert np.all(d[np.arange(len(j)), j] < 1e-12)
    return j


@pytest.fixture(scope="module")
def sym_run():
    return drape(BAL, MOLD, imperfection_m=0.0, rtol=1e-9, **KW)


def test_contact_penetration_and_force_balance(sym_run):
    res = sym_run
    assert res.completed
    assert float(np.max(res.max_penetration_m)) < PEN_TOL
    # lifted: the pole node rose with the ball (4 mm stroke), the edges sag below it
    x = res.final
    pole = np.argmin(np.linalg.norm(x[:, :2], axis=1))
    assert x[pole, 2] == pytest.approx(0.004, abs=PEN_TOL)
    assert x[:, 2].min() < 0.004 - 2e-4  # the free edges bend down under gravity
    # force balance (quasi-static): the ball carries the weight m g of the sheet
    W = BAL["areal_density"] * 0.06**2 * 9.81
    f = res.contact_force_N[-1]
    assert -f[0, 2] == pytest.approx(W, rel=2e-2)


def test_newton_energy_monotone():
    E = []
    drape(BAL, MOLD, imperfection_m=2e-4, seed=3, newton_callback=lambda d: E.append(
        (d["iteration"], d["energy"])), **KW)
    assert len(E) > 2
    # within each step (iteration counter restarts), the incremental potential decreases
    for (i0, e0), (i1, e1) in zip(E[:-1], E[1:], strict=True):
        if i1 == i0 + 1:
            assert e1 <= e0 + 1e-12 * abs(e0)


def test_central_symmetry(sym_run):
    # default (diagonal) mesh: centrally symmetric, so is the drape of a balanced fabric
    X = np.asarray(sym_run.mesh.X)
    x = sym_run.final
    inv = _node_map(X, lambda P: -P)
    xi = np.stack([-x[:, 0], -x[:, 1], x[:, 2]], 1)
    scale = np.max(np.abs(x - sym_run.x0))
    assert np.max(np.abs(x[inv] - xi)) < 1e-6 * scale


def test_diagonal_mirror_symmetry(sym_run):
    # the default mesh is also symmetric under the mirror x <-> y (its cells are all split
    # along that diagonal); the balanced fabric's drape must be too. (The four-fold
    # symmetry is tested on the union-jack mesh in tests/test_sheet_symmetry.py.)
    X = np.asarray(sym_run.mesh.X)
    x = sym_run.final
    sw = _node_map(X, lambda P: P[:, ::-1])
    scale = np.max(np.abs(x - sym_run.x0))
    assert np.max(np.abs(x[sw] - x[:, [1, 0, 2]])) < 1e-6 * scale


def test_mirrored_cut_angles():
    # mirroring across y = x maps a warp at theta to one at 90 - theta: the drapes of the
    # 30 and 60 degree cuts of an anisotropic fabric are mirror images
    ani = dict(BAL, a2222=0.5 * BAL["a1111"], d22=0.5 * BAL["d11"])
    kw = dict(KW, imperfection_m=0.0, rtol=1e-9)
    r30 = drape(ani, MOLD, cut_angle_deg=30.0, **kw)
    r60 = drape(ani, MOLD, cut_angle_deg=60.0, **kw)
    X = np.asarray(r30.mesh.X)
    sw = _node_map(X, lambda P: P[:, ::-1])
    x30, x60 = r30.final, r60.final
    scale = np.max(np.abs(x30 - r30.x0))
    assert np.max(np.abs(x60[sw] - x30[:, [1, 0, 2]])) < 1e-6 * scale
    # and the cut angle did change the drape (not a trivial pass)
    assert np.max(np.abs(x60 - x30)) > 1e-3 * scale


def test_friction_off_equals_mu_zero():
    # without the saddle escape: the sheet on the pole of a frictionless ball is a saddle,
    # and the escape (a slide off the pole, resisted by the quasi-static inertia) turns
    # round-off differences of the two energies into 4e-7 m, inside the force tolerance
    kw = dict(KW, imperfection_m=2e-4, escape_saddles=0)
    a = drape(BAL, MOLD, **kw)
    b = drape(BAL, MOLD, tool_friction_term=True, tool_friction=0.0, **kw)
    np.testing.assert_allclose(a.final, b.final, atol=1e-9)


def _loss(states):
    # in-plane draw-in of the sheet: mean radial displacement of the final state
    x = states[-1]
    return jnp.mean(jnp.sqrt(x[:, 0] ** 2 + x[:, 1] ** 2))


@pytest.mark.parametrize(
    "kw, word",
    [(dict(element_m=0.02), "punch_radius/10"),
     (dict(fab=dict(BAL, a1212=-1.0)), "a1212"),
     (dict(fab=dict(BAL, d11=0.0)), "d11"),
     (dict(n_steps=0), "n_steps"),
     (dict(tool_friction=-0.1), "tool_friction")],
)
def test_bad_input_one_line(kw, word):
    fab = kw.pop("fab", BAL)
    with pytest.raises(JaxtexError, match=word) as ei:
        drape(fab, punch_die(), progress=False, **kw)
    assert "\n" not in str(ei.value)


def test_bad_mould_geometry():
    with pytest.raises(JaxtexError, match="die_radius must exceed punch_radius"):
        punch_die(punch_radius=0.1, die_radius=0.1)


@pytest.mark.slow
def test_bdf1_free_fall_matches_backward_euler():
    # no contact (plate 1 m below), gravity only: every node follows the backward-Euler
    # recursion v_k = v_{k-1} - g dt, z_k = z_{k-1} + dt v_k  ->  z_k = -g dt^2 k (k+1) / 2
    from jaxtex.mold import plate

    n, T, gval = 4, 0.2, 9.81
    r = drape(BAL, plate(z0=-1.0), side_m=0.06, element_m=0.01, n_steps=n, g=gval,
              quasi_static=False, duration_s=T, imperfection_m=0.0, rtol=1e-13,
              progress=False)
    dt = T / n
    k = np.arange(1, n + 1)
    z = r.states[:, :, 2]
    # force tolerance 1e-13 * a1111 * h over the nodal inertia m/dt^2 -> ~3e-8 m error
    np.testing.assert_allclose(z, (-gval * dt**2 * k * (k + 1) / 2)[:, None] + 0 * z,
                               rtol=1e-5)


def test_predictor_changes_the_start_not_the_equilibrium():
    # the secant predictor only moves the start of each step's Newton iteration: away from
    # bifurcations both starts reach the same minimiser of the same incremental potential
    kw = dict(KW, imperfection_m=0.0, rtol=1e-9, path_rtol=1e-9, n_steps=3)
    a = drape(BAL, MOLD, predictor="secant", **kw)
    b = drape(BAL, MOLD, predictor="previous", **kw)
    assert a.completed and b.completed
    scale = np.max(np.abs(a.final - a.x0))
    # 1e-5 of the displacement: the sheet's rigid vertical mode on the smoothed contact is
    # soft (~30 N/m), so the force tolerance (1e-9 a h per node) leaves ~1e-8 m
    assert np.max(np.abs(a.final - b.final)) < 1e-5 * scale


def test_hessian_policy_changes_the_path_not_the_equilibrium():
    # the Newton Hessian policy (projected fallback or a shifted exact Hessian) only
    # changes the iterates: away from bifurcations both reach the same minimiser
    kw = dict(KW, imperfection_m=0.0, rtol=1e-9, path_rtol=1e-9, n_steps=3)
    a = drape(BAL, MOLD, hessian="auto", **kw)
    kinds = []
    b = drape(BAL, MOLD, hessian="shifted", newton_callback=lambda i: kinds.append(i["kind"]),
              **kw)
    assert a.completed and b.completed and b.settings["hessian"] == "shifted"
    assert "shifted" in kinds  # another path: auto projects where this one shifts
    scale = np.max(np.abs(a.final - a.x0))
    assert np.max(np.abs(a.final - b.final)) < 1e-5 * scale  # as for the predictor


@pytest.mark.slow
def test_mosaic_gradient_matches_central_fd():
    # stiff inclusions in compliant ligaments (smooth layout): jax.grad of the sag w.r.t.
    # the inclusion stiffness and the inclusion size vs central differences
    from jaxtex.sheet.material import mosaic_material

    kw = dict(side_m=0.06, element_m=0.01, n_steps=2, imperfection_m=1e-4, seed=1,
              rtol=1e-9, qs_inertia=1.0)
    proc = Process(gravity_m_per_s2=9.81, stroke_m=MOLD.stroke)
    base = drape_scene(BAL, proc, MOLD, **kw)
    mos = dict(n_tiles=2, tile_fraction=0.5, stiff_factor=4.0, soft_factor=0.5, edge_m=0.004)

    def sag(stiff_factor, tile_fraction):
        m = dict(mos, stiff_factor=stiff_factor, tile_fraction=tile_fraction)
        s = eqx.tree_at(lambda q: q.material, base, mosaic_material(base.material,
                                                                     base.mesh, m))
        return jnp.mean(drape_states(s)[-1][:, 2])

    g = jax.grad(sag, argnums=(0, 1))(4.0, 0.5)
    for i, (x0, h) in enumerate(((4.0, 4e-3), (0.5, 5e-4))):
        args = [4.0, 0.5]
        args[i] = x0 + h
        fp = float(sag(*args))
        args[i] = x0 - h
        fd = (fp - float(sag(*args))) / (2 * h)
        assert abs(fd) > 0  # the design variable does act on the drape
        assert float(g[i]) == pytest.approx(fd, rel=1e-4)


def _centre_xy(X):
    mask = np.zeros((X.shape[0], 3), bool)
    mask[np.argmin(np.linalg.norm(X, axis=1)), :2] = True
    return mask


def test_fixed_mask_holds_dofs_and_adjoint_matches_fd():
    # a sheet placed 8 mm off the pole of a frictionless ball would slide off; holding its
    # centre node's x, y gives an equilibrium with a nonzero reaction at the held DOFs, so
    # the adjoint must leave them out (a free-DOF adjoint would differ from the FD)
    from jaxtex.scenes import last_result

    kw = dict(side_m=0.06, element_m=0.01, n_steps=2, imperfection_m=0.0, rtol=1e-10,
              path_rtol=1e-10, fixed_mask=_centre_xy)
    proc = Process(gravity_m_per_s2=9.81, offset_m=(0.008, 0.0), stroke_m=MOLD.stroke)
    base = drape_scene(BAL, proc, MOLD, **kw)
    consts = eqx.tree_at(lambda c: c.qs_c_N_per_m, base.constants, jnp.asarray(1e-3))

    def loss(a1212):
        s = drape_scene(dict(BAL, a1212=a1212), proc, MOLD, constants=consts, **kw)
        return _loss(drape_states(s))

    g = jax.grad(loss)(BAL["a1212"])
    res = last_result()
    assert res.completed
    held = _centre_xy(np.asarray(res.mesh.X))
    np.testing.assert_array_equal(res.states[:, held], np.broadcast_to(
        res.x0[held], res.states[:, held].shape))
    h = 1e-3 * BAL["a1212"]
    fd = (float(loss(BAL["a1212"] + h)) - float(loss(BAL["a1212"] - h))) / (2 * h)
    assert float(g) == pytest.approx(fd, rel=1e-4)


def test_fixed_mask_bad_shape_one_line():
    with pytest.raises(JaxtexError, match="fixed_mask") as ei:
        drape(BAL, MOLD, fixed_mask=np.zeros((3, 3), bool), **KW)
    assert "\n" not in str(ei.value)


def test_saddle_escape_leaves_the_pole_of_a_frictionless_ball():
    # a sheet on the pole of a frictionless ball under gravity is a force balance but not
    # a minimum (sliding lowers the weight's potential); the exact Hessian tells, and the
    # escape slides it to a stable state of lower incremental potential
    kw = dict(KW, imperfection_m=2e-4)
    stay = drape(BAL, MOLD, escape_saddles=0, **kw)
    slide = drape(BAL, MOLD, **kw)
    assert stay.step_stats[-1]["stable"] is False
    assert slide.step_stats[-1]["stable"] is True
    assert slide.step_stats[-1]["saddle_escapes"] >= 1
    assert slide.step_stats[-1]["energy_J"] < stay.step_stats[-1]["energy_J"]
    shift = np.linalg.norm(np.mean(slide.final[:, :2] - stay.final[:, :2], axis=0))
    assert shift > 1e-4  # slid off the pole by more than the penalty tolerance
