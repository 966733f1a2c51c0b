"""``jaxtex drape --mold sphere``: the sheet draped over a rigid sphere under gravity (a
BDF1 drape, the centre's x, y held). Physics on a small sheet (160 mm, 10 mm elements,
the seed physics): it ends resting on the ball (no penetration beyond the contact
smoothing, the centre on the pole, at rest), the rest hangs below the pole, and a quarter
turn of the sheet about the axis gives the same folds (balanced fabric, no
imperfection, a mesh with the square's symmetry); one-line errors for what the sphere
has not."""

import argparse
import json

import equinox as eqx
import jax.numpy as jnp
import numpy as np
import pytest

from jaxtex.cli import main
from jaxtex.cli.drape import register, scene_inputs
from jaxtex.io.states import load_states
from jaxtex.scenes.drape import hold_centre_in_plane
from jaxtex.sheet.mesh import square_mesh

SMALL = ["--sample", "A", "--mold", "sphere", "--physics", "seed", "--side", "160mm",
         "--element", "10mm"]
R = 0.1


def _args(argv):
    p = argparse.ArgumentParser()
    register(p.add_subparsers())
    return p.parse_args(["drape", *argv])


@pytest.mark.parametrize(
    "argv, word",
    [(["--holder", "plate"], "no blank holder"),
     (["--holder-pressure", "100"], "no blank holder"),
     (["--friction-passes", "1"], "--friction-passes"),
     (["--stroke=-1mm"], "--stroke"),
     (["--gravity", "0"], "nothing drapes"),
     (["--duration", "0"], "--duration")],
)
def test_what_the_sphere_has_not_is_a_one_line_error(capsys, argv, word):
    assert main(["drape", "--mold", "sphere", *argv]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("jaxtex: error:") and word in err and "\n" not in err


def test_sphere_radius_is_an_option_of_the_sphere(capsys):
    assert main(["drape", "--sphere-radius", "50mm"]) == 2
    assert "--mold sphere" in capsys.readouterr().err


def test_the_sphere_scene_is_a_ball_under_the_sheet_with_gravity_and_dynamics():
    d = scene_inputs(_args(SMALL))
    mold, proc, kw = d["mold"], d["process"], d["scene_kw"]
    # the ball's pole at the flat sheet, its centre R below; fixed (no --stroke)
    assert float(mold.sdf(np.zeros(3), 0.0)[0]) == pytest.approx(0.0, abs=1e-15)
    assert float(mold.sdf(np.array([0.0, 0.0, -R]), 1.0)[0]) == pytest.approx(-R)
    assert mold.stroke == 0.0 and float(proc.stroke_m) == 0.0
    # gravity on in the seed physics too (whose own default is none), BDF1, 30 x 0.1 s
    assert float(proc.gravity_m_per_s2) == pytest.approx(9.81)
    assert kw["quasi_static"] is False and kw["n_steps"] == 30 and kw["duration_s"] == 3.0
    assert kw["fixed_mask"] is hold_centre_in_plane and kw["weight_tolerance"] is True
    g = scene_inputs(_args([*SMALL, "--gravity", "3", "--stroke", "5mm", "--steps", "7"]))
    assert float(g["process"].gravity_m_per_s2) == 3.0 and g["scene_kw"]["n_steps"] == 7
    # --stroke: the ball rises into the sheet
    assert float(g["mold"].sdf(np.array([0.0, 0.0, 0.005]), 1.0)[0]) == pytest.approx(0.0,
                                                                                    abs=1e-12)


def test_hold_centre_in_plane_holds_two_translations_and_the_rotation():
    even = square_mesh(0.16, 0.01, "diagonal")
    X = np.asarray(even.X)
    m = hold_centre_in_plane(X)
    c = int(np.argmin(np.linalg.norm(X, axis=1)))
    k = int(np.argmin(np.linalg.norm(X - [0.01, 0.0], axis=1)))  # the +x neighbour
    assert m.sum() == 3 and m[c, 0] and m[c, 1] and m[k, 1] and not m[k, 0]
    assert not m[:, 2].any()
    odd = square_mesh(0.15, 0.01, "diagonal")  # no node at the centre: the cell's four
    m = hold_centre_in_plane(np.asarray(odd.X))
    held = np.asarray(odd.X)[m[:, 0]]
    assert m.sum() == 8 and np.allclose(np.abs(held), 0.005) and not m[:, 2].any()


def _final(out):
    st = load_states(out / "states.npz")
    return st, np.asarray(st["states"][-1]), np.asarray(st["X"])


def test_sheet_ends_resting_on_the_ball_and_hangs_below_the_pole(tmp_path, capsys):
    out = tmp_path / "sphere"
    assert main(["drape", *SMALL, "--out", str(out), "--json", "--quiet", "--no-vtu"]) == 0
    s = json.loads(capsys.readouterr().out)
    assert s["status"] == "completed" and s["steps"] == 30
    assert s["settings"]["mold"] == "sphere" and not s["settings"]["quasi_static"]
    tol = s["settings"]["penalty_smoothing_m"]  # the stated contact tolerance
    assert s["max_penetration_m"] <= tol
    # at rest after 3 s (measured: 0.14 mm/s)
    assert s["final_max_speed_m_s"] < 1e-3
    for k in ("fold_count", "max_fold_amplitude_m", "ring_profile", "files"):
        assert k in s
    assert "height_map.png" in s["files"] and (out / "height_map.png").is_file()
    st, x, X = _final(out)
    d = np.linalg.norm(x - [0.0, 0.0, -R], axis=1) - R  # distance to the ball
    assert d.min() >= -tol
    c = int(np.argmin(np.linalg.norm(X, axis=1)))
    assert x[c, 0] == 0.0 and x[c, 1] == 0.0  # held
    assert abs(x[c, 2]) <= tol and d[c] <= tol  # on the pole, touching
    # the rest hangs below it: nothing rises above the pole by more than the start's
    # imperfection (0.2 mm) and a few of its widths, the outer part far below
    assert x[:, 2].max() < 1e-3
    outer = np.linalg.norm(X, axis=1) > 0.06
    assert np.mean(x[outer, 2]) < -0.005 and x[:, 2].min() < -0.02
    assert np.all(x[outer, 2] < x[c, 2] + 1e-3)


def _solve(rotation_deg):
    from jaxtex.metrics.wrinkles import fold_measure
    from jaxtex.scenes.drape import DrapeOptions, drape_scene, node_areas, solve_drape
    from jaxtex.scenes.process import rotation_2d

    d = scene_inputs(_args([*SMALL, "--imperfection", "0"]))
    proc = eqx.tree_at(lambda p: p.rotation_deg, d["process"], jnp.asarray(float(rotation_deg)))
    # union jack: the mesh maps onto itself under a quarter turn about the centre; the
    # hold at the same places of the mould frame
    mesh = square_mesh(0.16, 0.01, "union_jack")
    world = np.asarray(mesh.X) @ np.asarray(rotation_2d(float(rotation_deg))).T
    kw = {**d["scene_kw"], "fixed_mask": hold_centre_in_plane(world)}
    scene = drape_scene(d["fabric"], proc, d["mold"], **kw, mesh_pattern="union_jack")
    res = solve_drape(scene, DrapeOptions(progress=False))
    assert res.completed
    x = res.final
    return x, float(fold_measure(x, res.mold, node_areas(res.mesh)))


def test_a_quarter_turn_of_the_sheet_gives_the_same_folds():
    x0, f0 = _solve(0.0)
    x1, f1 = _solve(90.0)
    assert f0 > 1e-4  # the square's corners fold
    assert f1 == pytest.approx(f0, rel=1e-6)  # measured: 6e-16
    assert x1[:, 2].min() == pytest.approx(x0[:, 2].min(), abs=1e-9)
