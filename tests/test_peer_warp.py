"""Behaviour checks of the Warp (warp.sim VBD) peer used by benchmarks/bench_peer_sphere.py.

Skipped when warp-lang (the optional ``peers`` extra) is not installed.
"""

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))

import peer_warp  # noqa: E402


def test_grid_mesh_is_centrally_symmetric_and_ccw():
    v, t = peer_warp.grid_square_mesh(0.3, 6)
    assert t.shape == (72, 3) and v.shape == (49, 3)
    p = v[t]
    cross = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])[:, 2]
    assert np.all(cross > 0)
    np.testing.assert_allclose(cross.sum() / 2, 0.09, rtol=1e-12)
    # the set of triangle centroids maps onto itself under x -> -x
    c = p.mean(axis=1)[:, :2]
    a = np.sort(np.round(c, 9).view("f8,f8").ravel())
    b = np.sort(np.round(-c + 0.0, 9).view("f8,f8").ravel())
    assert np.array_equal(a, b)


def test_hinge_stiffness_scales_like_D_over_element_size():
    """Hinge energy 1/2 k |e| theta^2 ~ D/2 kappa^2 A needs k ~ D/h: halving h doubles k."""
    k = []
    for n in (8, 16, 32):
        v, t = peer_warp.grid_square_mesh(0.4, n)
        k.append(peer_warp.hinge_stiffness_for_plate(5e-6, v, t))
    np.testing.assert_allclose(k[1] / k[0], 2.0, rtol=0.08)
    np.testing.assert_allclose(k[2] / k[1], 2.0, rtol=0.04)
    v, t = peer_warp.grid_square_mesh(0.4, 16)
    np.testing.assert_allclose(peer_warp.hinge_stiffness_for_plate(1e-5, v, t), 2 * k[1],
                               rtol=1e-12)


def test_mapping_keeps_tensile_and_shear_stiffness():
    v, t = peer_warp.grid_square_mesh(0.2, 4)
    p = peer_warp.warp_cloth_parameters(v, t, a1111_N_per_m=8559.0, a1212_N_per_m=311.2)
    # Warp VBD StVK: S = 2 mu E + lambda tr(E) I -> a1111 = 2 mu + lambda, a1212 = mu
    assert p["tri_ke"] == pytest.approx(311.2)
    assert 2 * p["tri_ke"] + p["tri_ka"] == pytest.approx(8559.0)
    with pytest.raises(ValueError, match="a1111"):
        peer_warp.warp_cloth_parameters(v, t, a1111_N_per_m=100.0, a1212_N_per_m=60.0)


def test_warp_sheet_drapes_and_stays_on_or_above_the_sphere():
    pytest.importorskip("warp")
    R, gap = 0.10, 1e-3
    r = peer_warp.run_warp_sphere_drape(
        side_m=0.30, element_m=0.30 / 10, sphere_radius_m=R, gap_m=gap, n_steps=80,
        dt_s=2e-3,
    )
    x = r["positions"]
    assert r["finite"]
    assert x.shape == (121, 3) and r["n_triangles"] == 200
    # no node inside the sphere by more than 0.5 mm (penalty contact, radius offset 0)
    assert np.min(np.linalg.norm(x, axis=1)) > R - 5e-4
    # the held centre node stays at the pole
    c = np.argmin(np.linalg.norm(r["rest_vertices"][:, :2], axis=1))
    np.testing.assert_allclose(x[c], [0.0, 0.0, R + gap], atol=1e-6)
    # the free skirt fell: after 0.16 s of gravity the corners are well below the pole,
    # yet by less than free fall (1/2 g t^2 = 0.126 m) since the sheet holds them
    corners = np.argsort(-np.linalg.norm(r["rest_vertices"][:, :2], axis=1))[:4]
    drop = (R + gap) - x[corners, 2]
    assert np.all(drop > 0.02) and np.all(drop < 0.5 * 9.81 * 0.16**2 + 1e-3)
    # membrane nearly inextensible (a1111 = 8559 N/m under ~0.1 N/m of weight)
    assert r["max_edge_strain"] < 0.03


def test_warp_rest_criterion_stops_at_the_first_check_below_the_speed():
    pytest.importorskip("warp")
    # 10 m/s is above any speed reached in 20 steps of 2 ms from rest
    r = peer_warp.run_warp_sphere_drape(
        side_m=0.30, element_m=0.30 / 6, n_steps=200, dt_s=2e-3, record_every=20,
        rest_speed_m_s=10.0,
    )
    assert r["at_rest"] is True and r["steps"] == 20 and len(r["history"]) == 1
    # after 0.04 s from rest the fastest (skirt) node falls at about g t = 0.39 m/s
    assert 0.5 * 9.81 * 0.04 < r["max_speed_m_s"] < 1.5 * 9.81 * 0.04
    # a criterion that cannot be met runs all steps and says so
    r = peer_warp.run_warp_sphere_drape(
        side_m=0.30, element_m=0.30 / 6, n_steps=40, dt_s=2e-3, record_every=20,
        rest_speed_m_s=1e-9, late_damping_s=1e-5, late_after_s=0.04,
    )
    assert r["at_rest"] is False and r["steps"] == 40 and r["late_damping_s"] == 1e-5


def test_bdf1_speeds_of_a_uniform_motion():
    import bench_peer_sphere as b

    x0 = np.random.default_rng(0).normal(size=(5, 3))
    v = np.array([0.1, -0.2, 0.3])
    loads = np.array([0.1, 0.2, 0.4, 0.5])  # a cut-back step of twice the size included
    states = np.stack([x0 + v * 3.0 * t for t in loads])  # duration 3 s
    np.testing.assert_allclose(b.bdf1_speeds(states, loads, 3.0),
                               [np.linalg.norm(v)] * 3, rtol=1e-12)


def test_centre_pin_holds_only_the_centre_node_in_plane():
    import bench_peer_sphere as b

    from jaxtex.sheet.mesh import square_mesh

    mesh = square_mesh(0.2, 0.02, "diagonal")
    fm = b.centre_xy_mask(np.asarray(mesh.X))
    c = int(np.argmin(np.linalg.norm(np.asarray(mesh.X), axis=1)))
    assert fm.shape == (mesh.n_nodes, 3)
    assert fm.sum() == 2 and fm[c, 0] and fm[c, 1] and not fm[c, 2]
    np.testing.assert_allclose(np.asarray(mesh.X)[c], [0.0, 0.0], atol=1e-15)
