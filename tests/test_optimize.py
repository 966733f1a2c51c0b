"""Design optimisation (optimize/design.py, robust.py, optimizer.py, cmaes.py; jaxtex
optimize): bounded coordinates, the areal weight against its closed form, CMA-ES on a
quadratic, the optimiser on a convex objective and on one with a jump (branch
detection, fallback), gradient statistics against known noise, the robust objective's
gradient against central differences of the same objective on a tiny drape, the time
cap and the CLI's one-line errors."""

import json
import math

import numpy as np
import pytest

from jaxtex.cli import main
from jaxtex.fabric import preset
from jaxtex.gradcheck import explicit_yarn_axes
from optimize.cmaes import minimize as cma_minimize
from optimize.design import (
    VARIABLES,
    apply_design,
    areal_weight_kg_per_m2,
    from_unit,
    to_unit,
)
from optimize.optimizer import optimize_design
from optimize.robust import gradient_statistics

NAMES = list(VARIABLES)


def test_unit_coordinates_round_trip_and_stay_inside_bounds():
    design = {"spacing": 0.9, "radius": 1.1, "friction": 0.07, "cut_angle": -12.0}
    u = to_unit(NAMES, design)
    back = from_unit(NAMES, u)
    for n in NAMES:
        assert float(back[n]) == pytest.approx(design[n], rel=1e-12)
    # any coordinate, however large, maps strictly inside (or onto, at float limits) the bounds
    for u in (np.full(4, -30.0), np.full(4, 30.0), np.array([3.0, -7.0, 0.5, 12.0])):
        d = from_unit(NAMES, u)
        for n in NAMES:
            assert VARIABLES[n].lo <= float(d[n]) <= VARIABLES[n].hi
    with pytest.raises(Exception, match="cut_angle = 50 deg must lie strictly inside"):
        to_unit(["cut_angle"], {"cut_angle": 50.0})


def test_spacing_moves_the_areal_weight_as_one_over_spacing_unless_fixed():
    f = explicit_yarn_axes(preset("A"))
    w0 = areal_weight_kg_per_m2(f, {})
    # sample A: 33 tex at 12 /cm both ways -> 2 * 33e-6 * 1200 = 79.2 g/m^2
    assert w0 == pytest.approx(2 * 33e-6 * 1200, rel=1e-9)
    assert areal_weight_kg_per_m2(f, {"spacing": 1.2}) == pytest.approx(w0 / 1.2, rel=1e-12)
    assert areal_weight_kg_per_m2(f, {"spacing": 1.2}, "fixed") == pytest.approx(w0, rel=1e-12)
    g, p = apply_design(f, None, {"radius": 0.9, "friction": 0.11})
    assert float(g.weft.semi_thickness_m) == pytest.approx(0.9 * float(f.weft.semi_thickness_m))
    assert float(g.friction) == 0.11


def test_cmaes_finds_the_minimum_of_a_rotated_ill_conditioned_quadratic():
    rng = np.random.default_rng(3)
    Q, _ = np.linalg.qr(rng.normal(size=(4, 4)))
    H = Q @ np.diag([1.0, 10.0, 100.0, 1000.0]) @ Q.T
    xs = np.array([0.3, -1.2, 2.0, 0.7])
    res = cma_minimize(lambda x: 0.5 * (x - xs) @ H @ (x - xs), np.zeros(4), 1.0,
                       max_evals=3000, seed=1)
    np.testing.assert_allclose(res["x"], xs, atol=1e-4)
    assert res["f"] < 1e-7


class Quadratic:
    """A convex stand-in for the robust objective: J = 0.5 |A (u - u*)|^2 (+ a jump of
    ``jump`` where u_1 < ``at``), with the dicts of RobustObjective."""

    def __init__(self, jump=0.0, at=-math.inf):
        self.A = np.diag([1.0, 3.0])
        self.us = np.array([1.0, -2.0])
        self.jump, self.at, self.n_values = jump, at, 0

    def _J(self, u):
        r = self.A @ (u - self.us)
        return 0.5 * r @ r + (self.jump if u[1] < self.at else 0.0)

    def value(self, u):
        self.n_values += 1
        return {"J": self._J(u), "values": np.array([self._J(u)]), "se": None}

    def value_and_grad(self, u):
        g = self.A.T @ self.A @ (u - self.us)
        return {"J": self._J(u), "grad": g, "values": np.array([self._J(u)]), "se": None,
                "grads": g[None]}


@pytest.mark.parametrize("method", ["gd", "adam"])
def test_optimizer_decreases_a_convex_objective(method):
    q = Quadratic()
    res = optimize_design(q, np.zeros(2), iterations=40, lr=0.5, method=method)
    Js = [h["J"] for h in res["history"] if h["kind"] in ("start", "accepted")]
    assert all(b < a for a, b in zip(Js, Js[1:], strict=False))  # monotone
    assert res["best"]["J"] < 1e-3 * res["baseline"]["J"]
    np.testing.assert_allclose(res["u"], q.us, atol=0.05)


def test_a_jump_along_the_step_is_flagged_and_the_fallback_runs():
    # a fold-branch change: J jumps up by far more than the gradient predicts once
    # u_1 < -0.2; the first steps (radius 0.5, then 0.25, along -g ~ (0.06, -1)) cross it
    q = Quadratic(jump=10.0, at=-0.2)
    res = optimize_design(q, np.zeros(2), iterations=2, lr=0.5, fallback_after=2,
                          fallback_popsize=4)
    trials = [h for h in res["history"] if h["kind"] in ("accepted", "rejected")]
    assert trials[0]["kind"] == "rejected" and trials[0]["branch_change"]
    assert trials[0]["rho"] < 0
    assert any(h["kind"] == "cmaes" for h in res["history"])
    assert q.n_values == 4  # the fallback generation: forward evaluations only
    assert res["best"]["J"] <= res["baseline"]["J"]


def test_gradient_statistics_recover_a_known_noise_level():
    # g_e = g + noise, noise sd s per coordinate: tr Cov = k s^2 and the ensemble size for
    # cosine 0.9 is (k s^2 / |g|^2) 0.81 / 0.19
    rng = np.random.default_rng(0)
    g, s, E = np.array([3.0, 4.0, 0.0]), 2.0, 4000
    st = gradient_statistics(g + s * rng.normal(size=(E, 3)))
    assert st["noise_trace"] == pytest.approx(3 * s**2, rel=0.05)
    assert st["signal"] == pytest.approx(25.0, rel=0.05)
    assert st["ensemble_for_cosine"]["n"] == pytest.approx(12 / 25 * 0.81 / 0.19, abs=1.0)
    # one run's expected cosine with the ensemble gradient: |g| / sqrt(|g|^2 + k s^2)
    assert np.mean(st["cosine_loo"]) == pytest.approx(5 / math.sqrt(37), abs=0.03)


# ----------------------------------------------------------------------------- tiny drape

TINY_KW = dict(side_m=0.06, element_m=0.005, n_steps=2, rtol=1e-10, physics="seed")


@pytest.fixture(scope="module")
def tiny():
    from jaxtex.mold import punch_die
    from jaxtex.scenes import Process
    from optimize.robust import RobustObjective, draw_members

    mold = punch_die(punch_radius=0.05, die_radius=0.053, die_fillet=0.005, stroke=0.015)
    proc = Process(cut_angle_deg=15.0, stroke_m=mold.stroke)
    fab = explicit_yarn_axes(preset("A"))
    names = ["spacing", "friction", "cut_angle"]
    u0 = np.asarray(to_unit(names, {"spacing": 1.0, "friction": 0.06, "cut_angle": 15.0}))
    obj = RobustObjective(fab, proc, mold, names, draw_members(2), TINY_KW, u0)
    return obj, u0


def test_robust_gradient_matches_central_differences_of_the_same_objective(tiny):
    obj, u0 = tiny
    ev = obj.value_and_grad(u0)
    assert ev["J"] > 0 and ev["se"] > 0
    d = np.array([0.6, -0.5, 0.62])
    d /= np.linalg.norm(d)
    h = 1e-3
    fp, fm = obj.value(u0 + h * d)["J"], obj.value(u0 - h * d)["J"]
    fd = (fp - fm) / (2 * h)
    assert float(ev["grad"] @ d) == pytest.approx(fd, rel=2e-3)
    # the forward-only path solves the very same scene (bit-identical inputs), and J is
    # the mean of the members' own values
    assert obj.value(u0)["J"] == ev["J"]
    assert ev["J"] == pytest.approx(float(np.mean(ev["values"])), rel=1e-14)


def test_two_steps_on_the_tiny_drape_lower_the_objective(tiny):
    obj, u0 = tiny
    res = optimize_design(obj, u0, iterations=2, lr=0.3)
    assert res["best"]["J"] < res["baseline"]["J"]


def test_smoothed_study_is_judged_on_the_drapes_own_inertia(tmp_path):
    # the smoothed objective is optimised, the physical one reports; at the drape's own
    # inertia (0.01) the two coincide, at 1.0 they differ (folds held back)
    from jaxtex.mold import punch_die
    from jaxtex.scenes import Process
    from optimize.optimizer import run_study

    mold = punch_die(punch_radius=0.05, die_radius=0.053, die_fillet=0.005, stroke=0.015)
    proc = Process(cut_angle_deg=15.0, stroke_m=mold.stroke)
    kw = dict(scene_kw=TINY_KW, ensemble=2, iterations=0, fine=False)
    same = run_study(preset("A"), proc, mold, ["friction"], tmp_path / "a",
                     smooth_inertia=1e-2, **kw)
    assert same["baseline_physical"] == pytest.approx(same["baseline"], rel=1e-9)
    smooth = run_study(preset("A"), proc, mold, ["friction"], tmp_path / "b",
                       smooth_inertia=1.0, **kw)
    assert smooth["baseline_physical"] == pytest.approx(same["baseline"], rel=1e-9)
    assert abs(smooth["baseline"] - same["baseline"]) > 1e-3 * same["baseline"]
    assert smooth["settings"]["smooth_inertia"] == 1.0


# ----------------------------------------------------------------------------- CLI


@pytest.mark.parametrize("argv, message", [
    (["--vars", "spacing,colour"], "unknown design variable 'colour'"),
    (["--ensemble", "0"], "--ensemble"),
    (["--max-seconds", "-5"], "--max-seconds must be a number > 0"),
    (["--cvar", "1.5"], "--cvar must be a number in (0, 1)"),
    (["--cut-angle", "60"], "cut_angle = 60 deg must lie strictly inside"),
])
def test_cli_bad_input_is_one_line_exit_2(tmp_path, capsys, argv, message):
    rc = main(["optimize", "--sample", "A", "--out", str(tmp_path / "o"), "--quiet", *argv])
    err = capsys.readouterr().err.strip()
    assert rc == 2
    assert err.startswith("jaxtex: error:") and len(err.splitlines()) == 1
    assert message in err


@pytest.mark.slow
def test_max_seconds_still_writes_the_summary(tmp_path, capsys):
    out = tmp_path / "o"
    rc = main(["optimize", "--sample", "A", "--side", "100mm", "--element", "10mm",
               "--stroke", "10mm", "--steps", "1", "--ensemble", "2", "--vars",
               "friction,cut_angle", "--max-seconds", "1", "--out", str(out), "--quiet"])
    assert rc == 0
    s = json.loads((out / "summary.json").read_text())
    for key in ("metric", "baseline", "optimized", "baseline_fine", "optimized_fine",
                "design_before", "design_after", "spread", "ensemble", "iterations",
                "seconds"):
        assert key in s
    # the cap allows no trial and no fine re-simulation: the start design is the best
    assert s["iterations"] == 0 and s["optimized"] == s["baseline"]
    assert s["stopped"].startswith("max_seconds") and s["fine"].startswith("skipped")
    assert s["metric"]["unit"] == "mm" and s["ensemble"]["size"] == 2
    assert (out / "convergence.png").stat().st_size > 0
