"""The rigid-plate blank holder (jaxtex.mold.holder_plate): the plate's equilibrium
height in closed form, the reduced potential's gradient and exact Hessian against
central differences, the press-force partials, and force balance of a sheet under it."""

import numpy as np
import pytest

from jaxtex.errors import JaxtexError
from jaxtex.mold.holder_plate import PlateHolder

KAPPA, GAP = 1e7, 1e-4


def _flange(n=60, seed=0, bumps=0.0):
    rng = np.random.default_rng(seed)
    r = rng.uniform(0.13, 0.2, n)
    th = rng.uniform(-np.pi, np.pi, n)
    z = bumps * rng.uniform(0.0, 1.0, n)
    return np.c_[r * np.cos(th), r * np.sin(th), z], rng.uniform(0.5e-4, 1.5e-4, n)


def test_plate_height_closed_form_on_a_flat_flange():
    # plain quadratic (delta = 0), every node far inside the holder (w = 1): the plate
    # carries F = kappa sum A (g - z_p), so z_p = g - F / (kappa sum A)
    x, area = _flange()
    F = 20.0
    ph = PlateHolder(area, kappa_N_per_m3=KAPPA, gap_m=GAP, delta_m=0.0, inner_radius_m=0.113,
                     force_N=F, z_min_m=-1.0, width_m=1e-4)
    assert ph.plate_height(x) == pytest.approx(GAP - F / (KAPPA * area.sum()), rel=1e-10)
    # the sheet feels the press force, downwards, in total
    assert ph.gradient(x)[:, 2].sum() == pytest.approx(F, rel=1e-10)
    # a press too weak to lift the plate off the die: it rests there, nothing couples
    low = PlateHolder(area, kappa_N_per_m3=KAPPA, gap_m=GAP, delta_m=0.0,
                      inner_radius_m=0.113, force_N=F, z_min_m=GAP)
    assert low.plate_height(x) == GAP and np.all(low.force_partials(x) == 0)


@pytest.mark.parametrize("delta", [0.0, 5e-5])
def test_gradient_hessian_and_force_partials_match_finite_differences(delta):
    # crests of different heights under the plate, some nodes near the holder edge
    x, area = _flange(n=25, seed=2, bumps=4e-4)
    x[:5, :2] *= 0.115 / np.hypot(x[:5, 0], x[:5, 1])[:, None]
    kw = dict(kappa_N_per_m3=KAPPA, gap_m=GAP, delta_m=delta, inner_radius_m=0.116,
              z_min_m=-1.0, width_m=2e-3)
    ph = PlateHolder(area, force_N=2.0, **kw)
    touching = np.sum(x[:, 2] + GAP > ph.plate_height(x))
    assert 2 <= touching < len(x)  # floats on the highest crests
    g, H = ph.gradient(x), ph.hessian(x, project=False).toarray()
    h = 1e-8
    G = np.zeros((x.size, x.size))
    for i in range(x.size):
        e = np.zeros(x.size)
        e[i] = h
        ep, em = (x.ravel() + e).reshape(x.shape), (x.ravel() - e).reshape(x.shape)
        assert (ph.energy(ep) - ph.energy(em)) / (2 * h) == pytest.approx(
            g.ravel()[i], abs=1e-6 * np.abs(g).max())
        G[:, i] = (ph.gradient(ep) - ph.gradient(em)).ravel() / (2 * h)
    np.testing.assert_allclose(H, G, atol=1e-5 * np.abs(G).max())
    assert np.allclose(H, H.T, atol=1e-9 * np.abs(H).max())
    # the rank-one coupling: pressing one crest down lifts the force on the others
    assert np.min(H[2::3, 2::3] - np.diag(np.diag(H[2::3, 2::3]))) < 0
    Hp = ph.hessian(x, project=True).toarray()
    assert np.linalg.eigvalsh(0.5 * (Hp + Hp.T)).min() > -1e-9 * np.abs(Hp).max()
    dF = 1e-4
    fd = (PlateHolder(area, force_N=2.0 + dF, **kw).gradient(x)
          - PlateHolder(area, force_N=2.0 - dF, **kw).gradient(x)) / (2 * dF)
    np.testing.assert_allclose(ph.force_partials(x), fd, atol=1e-6 * np.abs(fd).max())


def test_bad_input_names_the_thing():
    x, area = _flange(n=5)
    with pytest.raises(JaxtexError, match="force_N must be > 0") as ei:
        PlateHolder(area, kappa_N_per_m3=KAPPA, gap_m=0.0, delta_m=0.0,
                    inner_radius_m=0.1, force_N=-1.0)
    assert "\n" not in str(ei.value)
    with pytest.raises(JaxtexError, match="positions must have shape"):
        PlateHolder(area, kappa_N_per_m3=KAPPA, gap_m=0.0, delta_m=0.0,
                    inner_radius_m=0.1, force_N=1.0).gradient(x[:3])


@pytest.mark.slow
def test_drape_under_the_plate_balances_the_press_force_and_its_gradient_matches_fd():
    # a small punch and die (rp 50 mm) with the plate holder at 200 Pa, gravity, tool
    # friction, off-centre at a 15 deg cut; ~3 min on a loaded 2-core CPU
    import equinox as eqx
    import jax
    import jax.numpy as jnp

    from jaxtex.mold import punch_die
    from jaxtex.scenes import Process, drape_scene, drape_states
    from jaxtex.scenes.drape import solve_drape

    bal = dict(a1111=8559.0, a2222=6000.0, a1212=311.2, a1122=14.2, d11=2e-4, d22=1.5e-4,
               areal_density=0.08)
    mold = punch_die(punch_radius=0.05, die_radius=0.052, die_fillet=0.005, stroke=0.02,
                     holder="plate")
    proc = Process(cut_angle_deg=15.0, offset_m=(0.002, 0.001), gravity_m_per_s2=9.81,
                   tool_friction=0.2, blank_holder_pressure_Pa=200.0, stroke_m=0.02)
    scene = drape_scene(bal, proc, mold, side_m=0.14, element_m=0.005, n_steps=2,
                        imperfection_m=1e-4, seed=1, qs_inertia=1.0, rtol=1e-9)
    res = solve_drape(scene)
    assert res.completed
    plate = res.host_terms[-1]
    x = np.asarray(res.states[-1])
    # the fabric carries the press force: F = p x flat area beyond the holder's radius
    assert plate.F == pytest.approx(200.0 * plate.pressure_area_m2)
    assert plate.gradient(x)[:, 2].sum() == pytest.approx(plate.F, rel=1e-9)
    assert all("holder_plate_height_m" in s for s in res.step_stats)

    def metric(p):
        s = eqx.tree_at(lambda q: q.process.blank_holder_pressure_Pa, scene, p)
        x = drape_states(s)[-1]
        return jnp.mean(jnp.sqrt(x[:, 0] ** 2 + x[:, 1] ** 2)) + jnp.mean(x[:, 2])

    g = float(jax.grad(metric)(jnp.asarray(200.0)))
    h = 0.05
    fd = (float(metric(200.0 + h)) - float(metric(200.0 - h))) / (2 * h)
    assert abs(fd) > 0 and g == pytest.approx(fd, rel=1e-4)
