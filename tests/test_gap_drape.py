"""The drape half of the gap diagnosis: fold-phase-robust features of point clouds
(synthetic surfaces with known folds), the scan measurement model (registration,
outliers), malformed drape cases, and (slow) a tiny blind diagnosis end to end."""

import json
import math

import numpy as np
import pytest
from test_case import SPEC_EXAMPLE

from jaxtex.cli import main
from jaxtex.errors import JaxtexError
from jaxtex.gap.drape_features import (
    DRAW_IN_ORDERS,
    Cloud,
    drape_features,
    feature_grid,
    mesh_cloud,
    scan_cloud,
)
from jaxtex.gap.register import rotation_matrix
from jaxtex.gap.scan import measure_scan, reject_outliers
from jaxtex.mold import punch_die

MOLD = punch_die(0.1, 0.103, 0.01, 0.05)
R_FL = 0.113  # die radius + fillet: the flange starts here


def _surface(x, y, n_folds=7, h=3e-3, phase=0.3, tilt=0.0):
    """A formed shape: a bowl on the punch, a flange on the die top with n_folds
    sinusoidal folds of amplitude h (above the die: delta = z there), and a tilt
    (z += tilt * x, zero mean on every ring)."""
    r = np.hypot(x, y)
    th = np.arctan2(y, x)
    bowl = -0.05 * np.clip(1 - (r / 0.11) ** 2, 0, None)
    fl = np.clip((r - 0.118) / 0.004, 0, 1) * h * (1 + np.sin(n_folds * th + phase))
    return bowl + fl + tilt * x


def _cloud_points(rng, m, uneven=False, hole=None, tilt=0.0):
    x = rng.uniform(-0.125, 0.125, m)
    y = rng.uniform(-0.125, 0.125, m)
    if uneven:  # three times as many points on the +x half
        keep = (x > 0) | (rng.uniform(size=m) < 1 / 3)
        x, y = x[keep], y[keep]
    if hole is not None:
        keep = np.hypot(x - hole[0], y - hole[1]) > hole[2]
        x, y = x[keep], y[keep]
    return np.stack([x, y, _surface(x, y, tilt=tilt)], axis=1)


@pytest.fixture(scope="module")
def grid():
    return feature_grid(MOLD, 0.25, 0.124)


def _flange(grid):
    return grid.fold_radii_m > 0.122


def test_n_folds_of_amplitude_h_read_as_n_and_h_despite_holes_and_density(grid):
    rng = np.random.default_rng(0)
    for n, h in ((7, 3e-3), (12, 1.5e-3)):
        pts = _cloud_points(rng, 80000, uneven=True, hole=(0.0, -0.105, 0.012))
        f = drape_features(scan_cloud(_flange_lift(pts, n, h)), grid, MOLD)
        fl = _flange(grid)
        assert np.allclose(f["fold_number"][fl], n, atol=0.15)
        assert np.allclose(f["fold_amplitude"][fl], h, rtol=0.06)


def _flange_lift(pts, n, h):
    p = pts.copy()
    p[:, 2] = _surface(p[:, 0], p[:, 1], n_folds=n, h=h)
    return p


def test_spectrum_features_are_rotation_invariant_draw_in_is_not(grid):
    rng = np.random.default_rng(1)
    pts = _cloud_points(rng, 60000)
    a = math.radians(17.0)
    R = np.array([[math.cos(a), -math.sin(a), 0], [math.sin(a), math.cos(a), 0], [0, 0, 1]])
    c0 = scan_cloud(pts)
    # the same points, turned, with the same weights (a plan grid of cells is not)
    f0 = drape_features(c0, grid, MOLD)
    f1 = drape_features(Cloud(pts @ R.T, c0.weight), grid, MOLD)
    for b in ("fold_amplitude", "fold_number", "spectrum_m1", "spectrum_m2", "height"):
        ok = np.isfinite(f0[b])
        assert np.allclose(f0[b][ok], f1[b][ok], atol=1e-6 if b != "fold_number" else 1e-3)
    # the square's outline turns with it: draw-in by azimuth sees a rotation, in the sine
    # of the corners' order (a small turn a of the outline s(phi) draws in -a s'(phi),
    # odd about each corner), with the turn's sign (the cosine enters at second order)
    h0, h1 = f0["draw_in_harmonics"], f1["draw_in_harmonics"]
    f2 = drape_features(Cloud(pts @ R, c0.weight), grid, MOLD)["draw_in_harmonics"]
    i4 = 2 * DRAW_IN_ORDERS.index(4)
    d1, d2 = h1 - h0, f2 - h0
    assert abs(d1[i4 + 1]) > 5e-3 and abs(d1[i4 + 1]) > 2 * abs(d1[i4])  # 17 deg: 2.9x
    assert np.sign(d1[i4 + 1]) == -np.sign(d2[i4 + 1])


def test_uneven_density_gives_the_same_ring_profile(grid):
    rng = np.random.default_rng(2)
    even = drape_features(scan_cloud(_cloud_points(rng, 60000, tilt=0.02)), grid,
                          MOLD)["height"]
    pts = _cloud_points(rng, 90000, uneven=True, tilt=0.02)
    uneven = drape_features(scan_cloud(pts), grid, MOLD)["height"]
    raw = np.array([pts[np.abs(np.hypot(pts[:, 0], pts[:, 1]) - rk) < 0.005, 2].mean()
                    for rk in grid.height_radii_m])
    ok = np.isfinite(even)
    err = np.abs(uneven - even)[ok]
    # density weighting removes the bias an unweighted ring mean keeps (the denser half
    # is the higher one: 0.5 mm at r = 60 mm)
    assert err.max() < 1.5e-4
    assert np.abs(raw - even)[ok].max() > 5 * err.max()


def test_mesh_and_scan_of_one_surface_give_the_same_features(grid):
    from jaxtex.sheet.mesh import square_mesh

    mesh = square_mesh(0.25, 0.005)
    X = np.asarray(mesh.X)
    x = np.stack([X[:, 0], X[:, 1], _surface(X[:, 0], X[:, 1])], axis=1)
    fm = drape_features(mesh_cloud(x, np.asarray(mesh.tris)), grid, MOLD)
    fs = drape_features(scan_cloud(_cloud_points(np.random.default_rng(3), 80000)), grid,
                        MOLD)
    ok = np.isfinite(fm["height"]) & np.isfinite(fs["height"])
    assert np.abs(fm["height"] - fs["height"])[ok].max() < 3e-4
    fl = _flange(grid)
    assert np.allclose(fm["fold_amplitude"][fl], fs["fold_amplitude"][fl], rtol=0.1)
    assert np.nanmax(np.abs(fm["draw_in_harmonics"] - fs["draw_in_harmonics"])) < 1.5e-3


def _ref_cloud():
    from jaxtex.sheet.mesh import square_mesh

    mesh = square_mesh(0.25, 0.005)
    X = np.asarray(mesh.X)
    return mesh_cloud(np.stack([X[:, 0], X[:, 1], _surface(X[:, 0], X[:, 1])], axis=1),
                      np.asarray(mesh.tris))


def _scan_with_artefacts(rng):
    truth = _cloud_points(rng, 40000, uneven=True, hole=(0.05, 0.05, 0.02))
    truth[:, 2] += 2e-4 * rng.standard_normal(len(truth))
    spikes = truth[rng.integers(len(truth), size=900)].copy()
    spikes[:, 2] += rng.uniform(3e-3, 3e-2, len(spikes))
    return truth, spikes


def test_icp_recovers_a_planted_half_degree_one_millimetre_misregistration():
    from jaxtex.gap.register import register_scan

    ref = _ref_cloud()
    truth, spikes = _scan_with_artefacts(np.random.default_rng(4))
    # 0.5 deg about a tilted axis (no turn about z: the mould gives the scan none), 1 mm
    R0 = rotation_matrix(math.radians(0.5) * np.array([0.6, -0.8, 0.0]))
    t0 = np.array([6e-4, -6e-4, 5.3e-4])
    scan = np.concatenate([truth, spikes]) @ R0.T + t0
    reg = register_scan(scan, ref.points[::4], ref.normals[::4], fix_axis_rotation=True)
    err = np.linalg.norm(reg.apply(truth @ R0.T + t0) - truth, axis=1)
    assert np.median(err) < 1e-4 and not reg.at_limit
    assert abs(reg.rotation_deg - 0.5) < 0.05


def test_scan_model_drops_outliers_and_corrects_the_translation_where_anchored():
    ref = _ref_cloud()
    truth, spikes = _scan_with_artefacts(np.random.default_rng(5))
    t0 = np.array([7e-4, -5e-4, 5e-4])  # 1.0 mm
    scan = np.concatenate([truth, spikes]) + t0
    keep = reject_outliers(scan)
    assert keep[len(truth):].mean() < 0.05 and keep[:len(truth)].mean() > 0.98
    meas = measure_scan(scan, ref, MOLD)
    assert meas.applied  # the pole lies on the punch: the fit is anchored
    # the pole cap and the flange troughs pin the translation to within the scan noise
    # (0.22 mm of the 1 mm left here: in plan a shallow cap is a weak lever)
    assert np.linalg.norm(meas.registration.t + t0) < 3e-4


def _drape_case(folder, ply_bytes=None, toml=SPEC_EXAMPLE):
    folder.mkdir(parents=True)
    (folder / "case.toml").write_text(toml)
    if ply_bytes is not None:
        (folder / "scan.ply").write_bytes(ply_bytes)
    return folder


@pytest.mark.parametrize("bad", ["empty", "truncated", "few", "missing", "toml"])
def test_cli_bad_drape_case_is_one_line_and_writes_nothing(tmp_path, capsys, bad):
    from jaxtex.io.ply import write_ply

    good = tmp_path / "g.ply"
    write_ply(good, np.random.default_rng(0).uniform(size=(5000, 3)))
    raw = good.read_bytes()
    ply = {"empty": raw[:raw.find(b"end_header")].replace(b"5000", b"0") + b"end_header\n",
           "truncated": raw[:len(raw) // 2], "few": None, "missing": None,
           "toml": raw}[bad]
    toml = SPEC_EXAMPLE.replace("[mold]", "[mold]\nradius = 0.1") if bad == "toml" \
        else SPEC_EXAMPLE
    folder = _drape_case(tmp_path / "c", ply, toml)
    if bad == "few":
        write_ply(folder / "scan.ply", np.zeros((50, 3)))
    out = tmp_path / "o" / "report.json"
    rc = main(["gap", str(folder), "--out", str(out)])
    err = capsys.readouterr().err
    assert rc == 2 and err.startswith("jaxtex: error:") and err.count("\n") == 1
    assert ("case.toml" if bad == "toml" else "scan") in err
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("cmd", [["gap", "case"], ["gap-selftest", "--test", "drape"]])
def test_cli_workers_below_one_is_one_line(tmp_path, capsys, cmd):
    rc = main([*cmd, "--workers", "0", "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert rc == 2 and err.count("\n") == 1 and "--workers must be >= 1, got 0" in err
    assert not (tmp_path / "o").exists()


@pytest.mark.slow
def test_tiny_blind_drape_control_is_none_and_the_report_follows_the_spec(tmp_path):
    # a nominal specimen (no effect) drawn on a finer mesh with another imperfection seed,
    # scanned with artefacts, against the default ensemble (8 members, experiment physics,
    # 10 mm): within the spread, so "none" (a false cut_rotation under the seed physics,
    # 250 mm and the per-bin draw-in of 2026-12-17); the report carries the spec's keys
    # and files. (A planted effect is scored by the self-test,
    # benchmarks/results/gap_selftest_drape.json; ~3 min here, hence slow.)
    from jaxtex.gap import selftest_drape as sd
    from jaxtex.gap.drape_case import run_drape_gap

    cache = str(tmp_path / "cache")
    gen = sd.generator_model(cache_dir=cache)
    sd.write_case(tmp_path / "control", sd.synth_scan(gen.solve(1001),
                                                      np.random.default_rng(5)), "control")
    out = tmp_path / "control" / "out" / "report.json"
    rep, _ = run_drape_gap(tmp_path / "control", out, cache_dir=cache, ensemble_size=8,
                           iterations=1, effects=("anisotropy", "cut_rotation"))
    assert rep["diagnosis"] == "none"
    saved = json.loads(out.read_text())
    for key in ("case", "test", "metric", "gap_nominal", "spread", "where", "candidates",
                "diagnosis", "simulated", "holdout"):
        assert key in saved
    assert abs(sum(w["share"] for w in saved["where"]) - 1.0) < 1e-9
    assert {c["effect"] for c in saved["candidates"]} == {"anisotropy", "cut_rotation"}
    assert (out.parent / "nominal.ply").stat().st_size > 0
    # the adjoint screen ran at the nearest member: a gradient per effect (the turn's is 0
    # on this frictionless setup: the inertia-free settling step cuts it), no errors
    scr = saved["screen"]
    assert not scr["errors"] and set(scr["effects"]) == {"anisotropy", "cut_rotation"}
    assert scr["effects"]["cut_rotation"]["angle_deg"] == 0.0
    assert set(scr["agrees_with_fit"]) == {"anisotropy", "cut_rotation"}


def test_a_turned_specimen_drapes_as_the_turned_nominal_drape():
    # the diagnosis fits cut_rotation by turning nominal drapes instead of solving
    # (rotated_state): exact where the drape is well posed, since tools, gravity and
    # friction are axisymmetric and the yarns and the imperfection turn with the mesh
    from jaxtex.gap.drape import DrapeModel, rotated_state

    fab = {"a1111": 8559.0, "a2222": 8559.0, "a1212": 311.2, "a1122": 14.2,
           "d11": 5e-6, "d22": 5e-6, "areal_density": 0.08}
    dm = DrapeModel(fabric=fab, mold_dims=(0.03, 0.031, 0.003, 0.01, 0.0), side_m=0.06,
                    element_m=0.003, gravity=9.81, tool_friction=0.2, physics="experiment")
    x0, tris = dm.solve(0)
    x1, _ = dm.solve(0, "cut_rotation", {"angle_deg": 7.0})
    xr, tr = rotated_state((x0, tris), 7.0)
    assert np.array_equal(tr, tris)
    assert np.abs(x0[:, 2]).max() > 5e-3  # formed, not flat
    # the turned drape's nodes sit where the turned nominal's do (a 7 deg turn moves the
    # corners by 5 mm): to within the solver's tolerance
    assert np.abs(xr - x1).max() < 1e-6
    assert np.abs(xr - x0).max() > 3e-3


def test_gravity_switched_on_gets_the_tolerance_of_a_drape_built_with_it():
    # the experiment physics scales force tolerances to a node's weight; a drape built
    # weightless has the stiffness-scaled one (660 node weights here), which gravity
    # switched on as an effect must replace, or the weight forces are not resolved
    from jaxtex.effects.drape import Gravity
    from jaxtex.mold import punch_die
    from jaxtex.scenes import Process
    from jaxtex.scenes.drape import drape_scene

    fab = {"a1111": 8559.0, "a2222": 8559.0, "a1212": 311.2, "a1122": 14.2,
           "d11": 5e-6, "d22": 5e-6, "areal_density": 0.08}
    mold = punch_die(0.1, 0.103, 0.01, 0.05, 0.0)

    def scene(g):
        return drape_scene(fab, Process(gravity_m_per_s2=g, stroke_m=0.05), mold,
                           side_m=0.2, element_m=0.01, physics="experiment")

    off, on = scene(0.0), scene(9.81)
    assert float(off.constants.gtol_N) > 100 * float(on.constants.gtol_N)
    switched = Gravity(9.81).apply(off)
    for name in ("gtol_N", "gtol_path_N"):
        assert float(getattr(switched.constants, name)) == pytest.approx(
            float(getattr(on.constants, name)), rel=1e-12)
    assert float(switched.process.gravity_m_per_s2) == 9.81
    # the seed physics keeps its stiffness-scaled tolerance whatever the weight
    seed = drape_scene(fab, Process(stroke_m=0.05), mold, side_m=0.2, element_m=0.01)
    assert float(Gravity(9.81).apply(seed).constants.gtol_N) == float(seed.constants.gtol_N)


def test_the_whitened_gap_of_a_nominal_specimen_is_the_spread():
    # E[(L^-1 r)^2] = 1 per feature when r ~ N(0, L L^T): the gap of draws from the
    # spread itself is the spread, whatever the correlations and the units' mix
    from jaxtex.gap.drape import spread_length_m, whitened_gap

    rng = np.random.default_rng(4)
    n = 60
    A = rng.standard_normal((n, n)) * 2e-4
    C = A @ A.T + np.diag(rng.uniform(1e-7, 4e-6, n))
    L = np.linalg.cholesky(C)
    length = np.arange(n) < 45
    gaps = [whitened_gap(L @ rng.standard_normal(n), L, length) for _ in range(400)]
    s = spread_length_m(L, length)
    assert s == pytest.approx(float(np.sqrt(np.mean(np.diag(C)[length]))), rel=1e-12)
    assert np.mean(gaps) == pytest.approx(s, rel=0.03)
    # a residual of two spreads in every whitened direction reads as twice the spread
    assert whitened_gap(2 * L @ np.ones(n), L, length) == pytest.approx(
        2 * s, rel=1e-9)


def test_prefetched_solves_on_two_processes_are_the_serial_solves(tmp_path):
    # DrapeModel.prefetch solves the independent drapes of a diagnosis (its nominal
    # ensemble, an effect's trial values) in single-threaded worker processes; what
    # solve() returns afterwards must be what the serial solve gives, and on disk
    from jaxtex.gap.drape import DrapeModel

    fab = {"a1111": 8559.0, "a2222": 8559.0, "a1212": 311.2, "a1122": 14.2,
           "d11": 5e-6, "d22": 5e-6, "areal_density": 0.08}
    kw = dict(fabric=fab, mold_dims=(0.03, 0.031, 0.003, 0.01, 0.0), side_m=0.048,
              element_m=0.003, gravity=9.81, physics="experiment", n_steps=2)
    # the last job is the nominal seed 0 again (an effect at its nominal value)
    jobs = [(0, None, None), (1, "tool_friction", {"mu": 0.3}),
            (0, "tool_friction", {"mu": 0.0})]
    par = DrapeModel(**kw, cache_dir=str(tmp_path / "cache"), workers=2)
    par.prefetch(jobs)
    assert par.solves == 2 and len(list((tmp_path / "cache").glob("*.npz"))) == 2
    ser = DrapeModel(**kw)
    for job in jobs[:2]:
        xp, tp = par.solve(*job)
        xs, ts = ser.solve(*job)
        assert np.array_equal(tp, ts)
        assert np.array_equal(xp, xs)  # the same bits: one thread or two, same inputs
    assert par.solves == 2  # solve() found every prefetched drape
    assert par.solve(*jobs[2]) is par.solve(*jobs[0])
    one = DrapeModel(**kw, workers=1)
    one.prefetch(jobs)
    assert one.solves == 0  # one worker: solved on demand, not ahead


def test_a_prefetch_whose_workers_fail_leaves_the_error_to_the_serial_solve():
    # a worker that raises (here: an element too coarse for the punch) must not crash the
    # diagnosis inside the process pool; the serial solve then reports it in one line
    from jaxtex.errors import JaxtexError
    from jaxtex.gap.drape import DrapeModel

    fab = {"a1111": 8559.0, "a2222": 8559.0, "a1212": 311.2, "a1122": 14.2,
           "d11": 5e-6, "d22": 5e-6, "areal_density": 0.08}
    bad = DrapeModel(fabric=fab, mold_dims=(0.03, 0.031, 0.003, 0.01, 0.0), side_m=0.048,
                     element_m=0.006, workers=2)
    bad.prefetch([(0, None, None), (1, None, None)])
    assert bad.solves == 0
    with pytest.raises(JaxtexError, match="element_m must be <="):
        bad.solve(0)


def _formed_sheet(element=0.01, side=0.25):
    # a flat triangulated square pressed into a bowl with a 7-fold flange: a formed state
    # without a solve
    from jaxtex.sheet.mesh import square_mesh

    mesh = square_mesh(side, element)
    X = np.asarray(mesh.X)
    z = _surface(X[:, 0], X[:, 1])
    return np.c_[X, z], np.asarray(mesh.tris)


def test_the_jax_features_are_the_host_features_and_their_gradient_is_exact(grid):
    # the adjoint screen differentiates the features with every discrete choice (bins,
    # rings, the outermost point, despiked bins) frozen at the state: equal values there,
    # and the gradient of the smooth map between those events against central differences
    from jaxtex.gap.drape_features import feature_vector
    from jaxtex.gap.drape_screen import feature_function

    x0, tris = _formed_sheet()
    # nodes jittered off the kinks of the features: the square's corners sit on the
    # diagonal, where its outline max(|cos|, |sin|) has one, and the flat flange at z = 0
    # on the die's signed distance where its pieces meet
    x0 += np.random.default_rng(2).uniform(-3e-4, 3e-4, x0.shape) * [1.0, 1.0, 0.3]
    host = feature_vector(drape_features(mesh_cloud(x0, tris), grid, MOLD))
    f0, f = feature_function(x0, tris, grid, MOLD)
    fin = np.isfinite(host)
    assert fin.sum() > 20 and np.array_equal(fin, np.isfinite(f0))
    assert np.abs(f0[fin] - host[fin]).max() < 1e-12
    import jax
    import jax.numpy as jnp

    w = np.random.default_rng(3).standard_normal(fin.sum())
    def loss(x):
        return jnp.sum(jnp.asarray(w) * f(x)[fin])

    d = np.random.default_rng(4).standard_normal(x0.shape) * 1e-5
    g = jax.grad(loss)(jnp.asarray(x0))
    h = 1e-3  # 1e-8 m steps: no bin or ring changes
    fd = (float(loss(jnp.asarray(x0 + h * d))) - float(loss(jnp.asarray(x0 - h * d)))) / (2 * h)
    assert float(jnp.sum(g * d)) == pytest.approx(fd, rel=1e-5)


def test_the_adjoint_screen_is_the_derivative_of_the_gap_across_solves():
    # one forward drape and one trajectory adjoint give d chi2 / d z of every effect; on a
    # drape that is smooth in the parameters (friction and gravity on) it must equal the
    # central difference of chi2 across solves at mu +- 1e-3 (features frozen the same way)
    import equinox as eqx
    import jax.numpy as jnp

    from jaxtex.gap.drape import DrapeModel
    from jaxtex.gap.drape_screen import adjoint_screen, feature_function, screen_scene
    from jaxtex.metrics.outline import outline_by_azimuth
    from jaxtex.scenes.drape import DrapeOptions, solve_drape

    fab = {"a1111": 8559.0, "a2222": 8559.0, "a1212": 311.2, "a1122": 14.2,
           "d11": 5e-6, "d22": 5e-6, "areal_density": 0.08}
    dm = DrapeModel(fabric=fab, mold_dims=(0.03, 0.031, 0.003, 0.01, 0.0), side_m=0.048,
                    element_m=0.003, gravity=9.81, tool_friction=0.2, physics="experiment",
                    n_steps=2)
    effects = ("tool_friction", "gravity")
    sc = screen_scene(dm, 0, effects)
    x0 = solve_drape(sc, DrapeOptions(progress=False)).final
    tris = np.asarray(sc.mesh.tris)
    _, r_out = outline_by_azimuth(mesh_cloud(x0, tris).points, 36)
    g = feature_grid(dm.mold, dm.side_m, float(np.nanmedian(r_out)), ring_m=0.004)
    f0, f = feature_function(x0, tris, g, dm.mold)
    v = np.isfinite(f0)
    L = np.diag(np.full(v.sum(), 1e-3))
    centre = f0[v] + 1e-3 * np.random.default_rng(5).standard_normal(v.sum())
    scr = adjoint_screen(dm, 0, g, v, L, centre, effects)
    assert not scr["errors"]

    def chi2(mu):
        x = solve_drape(eqx.tree_at(lambda s: s.process.tool_friction, sc, jnp.asarray(mu)),
                        DrapeOptions(progress=False)).final
        w = np.linalg.solve(L, np.asarray(f(jnp.asarray(x)))[v] - centre)
        return float(w @ w)

    h = 1e-3
    fd = (chi2(0.2 + h) - chi2(0.2 - h)) / (2 * h) * 0.2  # d chi2 / d z, z = mu / 0.2
    assert abs(fd) > 1.0  # friction moves this gap
    assert scr["effects"]["tool_friction"]["mu"] == pytest.approx(fd, rel=0.01)
    assert scr["linear_range_z"]["tool_friction"] == pytest.approx(
        scr["chi2"] / abs(fd), rel=0.02)


def test_the_self_test_scores_whether_the_screen_points_to_the_planted_value():
    from jaxtex.gap.selftest_drape import screen_points_to_truth

    rep = {"screen": {"effects": {"tool_friction": {"mu": -40.0},
                                  "anisotropy": {"ratio": 3.0},
                                  "cut_rotation": {"angle_deg": 0.0}}}}
    # chi2 falls as mu rises: towards a planted 0.3 from the nominal 0
    assert screen_points_to_truth({"effect": "tool_friction", "params": {"mu": 0.3}}, rep)
    # chi2 rises with the ratio: a planted 1.4 lies the other way, a planted 0.7 this way
    assert not screen_points_to_truth({"effect": "anisotropy", "params": {"ratio": 1.4}},
                                      rep)
    assert screen_points_to_truth({"effect": "anisotropy", "params": {"ratio": 0.7}}, rep)
    # no gradient, no control, no screen: no verdict
    assert screen_points_to_truth({"effect": "cut_rotation", "params": {"angle_deg": 3.0}},
                                  rep) is None
    assert screen_points_to_truth({"effect": "none", "params": {}}, rep) is None
    assert screen_points_to_truth({"effect": "gravity", "params": {"g": 9.81}}, {}) is None
    # the experiment setup states mu = 0.2: a planted 0.1 lies below it, against the
    # gradient that points up
    assert not screen_points_to_truth({"effect": "tool_friction", "params": {"mu": 0.1},
                                       "setup": "experiment"}, rep)


def test_a_stated_friction_is_tried_on_both_sides_and_stated_gravity_without_it():
    from jaxtex.gap.drape import TRIAL, trial_deviations

    assert trial_deviations("tool_friction", "mu", 0.0) == TRIAL["tool_friction"]["mu"]
    lo, hi = trial_deviations("tool_friction", "mu", 0.2)
    assert lo == pytest.approx(-0.1) and hi == pytest.approx(0.15)
    assert trial_deviations("gravity", "g", 9.81) == (-9.81,)
    assert trial_deviations("gravity", "g", 0.0) == TRIAL["gravity"]["g"]
    assert trial_deviations("anisotropy", "ratio", 1.0) == TRIAL["anisotropy"]["ratio"]


def test_the_experiment_setup_states_its_process_in_the_case(tmp_path, capsys):
    from jaxtex.gap import selftest_drape as sd
    from jaxtex.gap.drape import model_of_case
    from jaxtex.gap.drape_case import load_drape_case

    gen = sd.generator_model(setup="experiment")
    assert (gen.gravity, gen.tool_friction) == (9.81, 0.2)
    assert "gravity" not in sd.SETUP_EFFECTS["experiment"]
    pts = np.random.default_rng(0).uniform(-0.1, 0.1, (1200, 3))
    sd.write_case(tmp_path / "c", pts, "c", sd.PROCESS["experiment"])
    case, _ = load_drape_case(tmp_path / "c")
    m = model_of_case(case)
    assert (m.gravity, m.tool_friction) == (9.81, 0.2)
    # the preprint setup states no process: absent keys mean 0
    sd.write_case(tmp_path / "p", pts, "p")
    assert "[process]" not in (tmp_path / "p" / "case.toml").read_text()
    with pytest.raises(JaxtexError, match="setup 'lab'"):
        sd.generator_model(setup="lab")
    # a folder of preprint cases is not resumed as an experiment self-test
    case_dir = tmp_path / "st" / "cases" / "case_000"
    case_dir.mkdir(parents=True)
    (case_dir / "truth.json").write_text(json.dumps({"effect": "none", "params": {}}))
    (case_dir / "report.json").write_text(json.dumps({"case": "x", "candidates": [],
                                                      "diagnosis": "none"}))
    assert main(["gap-selftest", "--test", "drape", "--setup", "experiment", "--n", "2",
                 "--out", str(tmp_path / "st"), "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "not 'experiment'" in err[0]


def test_the_discretisation_term_is_the_richardson_error_of_the_coarse_model():
    from jaxtex.gap.drape import discretisation_term

    rng = np.random.default_rng(3)
    f0 = rng.normal(size=6)       # the converged features
    c = rng.normal(size=6)        # error ~ c h^2
    h = 0.01
    scatter = rng.normal(scale=1e-3, size=(3, 6))  # members' own scatter, same seeds
    coarse = f0 + c * h**2 + scatter
    fine = f0 + c * (0.75 * h) ** 2 + scatter
    np.testing.assert_allclose(discretisation_term(coarse, fine, 0.75, 2), -c * h**2,
                               rtol=1e-9, atol=1e-15)
    # first order: the same data read as h^1 give the h^1 estimate
    fine1 = f0 + c * h**2 * 0.75 + scatter
    np.testing.assert_allclose(discretisation_term(coarse, fine1, 0.75, 1), -c * h**2,
                               rtol=1e-9, atol=1e-15)
    # a feature a member lacks is left to the others; one no member has gives 0
    coarse[0, 1], fine[:, 2] = np.nan, np.nan
    d = discretisation_term(coarse, fine, 0.75, 2)
    assert np.isfinite(d).all() and d[2] == 0.0


def test_a_shift_s_noise_costs_evidence_and_never_explains_a_residual():
    from jaxtex.gap.drape import point_criterion

    rng = np.random.default_rng(5)
    A = rng.normal(size=(6, 6))
    C = A @ A.T + 6 * np.eye(6)
    L = np.linalg.cholesky(C)
    r = L @ np.array([4.0, 0, 0, 0, 0, 0])  # whitened: one feature 4 sd off
    plain = 16.0
    c2, crit = point_criterion(L, r, np.zeros(6))
    assert c2 == pytest.approx(plain) and crit == pytest.approx(plain)
    # a large variance on that feature would cut chi2 to ~1 for a log-det of ~3: the
    # criterion stays at the plain chi2
    big = np.zeros(6)
    big[0] = 20 * C[0, 0]
    c2, crit = point_criterion(L, r, big)
    assert c2 < 4.0 and crit == pytest.approx(plain)
    # noise where the residual is nil only costs: its Gaussian log-determinant
    r0 = np.zeros(6)
    nv = np.full(6, 0.5 * C[0, 0])
    c2, crit = point_criterion(L, r0, nv)
    dlog = np.linalg.slogdet(C + np.diag(nv))[1] - np.linalg.slogdet(C)[1]
    assert c2 == pytest.approx(0.0, abs=1e-12) and crit == pytest.approx(dlog)


def test_a_turn_is_fitted_inside_its_prior_range():
    """A measurement turned beyond the +-10 deg prior: the fit ends at the bound, never
    past it (the central secant's points stay inside)."""
    from jaxtex.gap.drape import PRIOR, fit_effect

    class Flat:
        def solve(self, seed, effect=None, params=None):
            x = np.array([[0.1, 0.0, 0.0], [0.0, 0.1, 0.0], [-0.1, 0.0, 0.0]])
            return x, np.array([[0, 1, 2]])

        def nominal_params(self, effect):
            return {"angle_deg": 0.0}

    def feats(st):  # the plan angle of the first node, deg, and a constant
        x = st[0]
        return np.array([math.degrees(math.atan2(x[0, 1], x[0, 0])), 1.0])

    valid = np.array([True, True])
    bases = np.array([feats(Flat().solve(0))] * 3)
    L = np.eye(2)
    y = np.array([13.0, 1.0])
    rw = y - bases[0]
    fit = fit_effect("cut_rotation", Flat(), [0, 1, 2], feats, bases, rw, L, valid,
                     np.array([True, False]), y, bases[0], float(rw @ rw))
    hi = PRIOR["cut_rotation"]["angle_deg"][1]
    assert fit.params["angle_deg"] == pytest.approx(hi)
    assert fit.chi2 == pytest.approx((13.0 - hi) ** 2)
