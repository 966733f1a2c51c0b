"""The shear-frame gap diagnosis (jaxtex.gap): measurement model, diagnosis, report, CLI,
and a small blind self-test."""

import json
import math

import jax.numpy as jnp
import numpy as np
import pytest
from test_case import SHEAR_EXAMPLE, SPEC_EXAMPLE

from jaxtex.cli import main
from jaxtex.effects.shear_frame import SHEAR_FRAME_EFFECTS as EFFECTS
from jaxtex.gap import diagnose_shear, shear_data_from_angles, shear_data_from_curve
from jaxtex.gap.measure import GRID_DEG, bin_curve, noise_estimate
from jaxtex.io.curve import ShearCurve
from jaxtex.scenes import shear_frame_scene
from jaxtex.scenes.frame_scene import frame_force
from jaxtex.scenes.shear_frame import travel_of_angle
from jaxtex.unitcell.shear import make_law

SPEC_PARAMS = {"misalignment": {"angle_deg"}, "compaction": {"onset_deg", "stiffness"},
               "clamp_slip": {"force_limit"}}


@pytest.fixture(scope="module")
def scene():
    law = make_law(311.2, jam_stiffness=(2e3, 2e3), cover=(0.7, 0.7))
    A = jnp.array([[8559.0, 14.2, 0.0], [14.2, 8559.0, 0.0], [0.0, 0.0, 311.2]])
    return shear_frame_scene(law, A)


def _measured(scene, effect, rng, rel_noise=0.01, n=400):
    d = np.sort(rng.uniform(0, float(travel_of_angle(math.radians(55), 0.4)), n))
    s = scene if effect is None else effect.apply(scene)
    f = np.asarray(frame_force(s, jnp.asarray(d)))
    sd = rel_noise * f.max()
    return ShearCurve(d, f + sd * rng.standard_normal(f.size), "synthetic"), sd


def test_noise_estimate_recovers_white_noise_on_a_curve_with_uneven_sampling():
    rng = np.random.default_rng(1)
    x = np.sort(rng.uniform(0, 1, 3000) ** 1.5)
    y = 50 * x**3 + 3 * np.sin(4 * x)
    for sd in (0.01, 0.3):
        assert noise_estimate(x, y + sd * rng.standard_normal(x.size)) == pytest.approx(
            sd, rel=0.08)


def test_bins_of_a_straight_line_are_exact_and_holes_stay_holes():
    rng = np.random.default_rng(2)
    g = np.concatenate([rng.uniform(0, 20, 300), rng.uniform(30, 40, 100)])  # hole 20-30
    y = 2.0 + 0.7 * g
    value, sigma, mask, sig = bin_curve(np.radians(g), y, noise=0.1)
    np.testing.assert_allclose(value[mask], 2.0 + 0.7 * GRID_DEG[mask], rtol=1e-12)
    assert not mask[(GRID_DEG > 20.5) & (GRID_DEG < 29.5)].any()
    assert mask[(GRID_DEG > 1) & (GRID_DEG < 19)].all()
    # the standard error of a bin's line at its centre is below the per-sample noise
    assert np.all(sigma[mask] < 0.1)


def test_sparse_curve_counts_each_sample_once():
    # a curve read off a figure every 5 deg: one feature per sample, not one per bin
    data = shear_data_from_angles([5, 10, 15, 20, 25, 30], [1, 2, 3, 5, 8, 12.0])
    assert int(data.mask.sum()) == 6


def test_nominal_measurement_is_none_and_compaction_is_found(scene):
    rng = np.random.default_rng(3)
    curve, _ = _measured(scene, None, rng)
    diag = diagnose_shear(scene, shear_data_from_curve(curve, 0.4, 0.4, "control"))
    assert diag.diagnosis == "none"
    assert diag.gap_nominal < 2 * diag.spread
    planted = EFFECTS["compaction"](35.0, 300.0)
    curve, _ = _measured(scene, planted, rng)
    diag = diagnose_shear(scene, shear_data_from_curve(curve, 0.4, 0.4, "planted"))
    assert diag.diagnosis == "compaction"
    best = diag.best()
    for k, true in (("onset_deg", 35.0), ("stiffness", 300.0)):
        assert abs(best.params[k] - true) < 4 * best.uncertainty[k], (k, best.params)
    assert best.shrink > 0.6
    # the gap lies where compaction acts: beyond its onset
    assert diag.where[0]["band"] == "high_shear"
    assert sum(w["share"] for w in diag.where) == pytest.approx(1.0)


def test_clamp_slip_limit_recovered(scene):
    rng = np.random.default_rng(4)
    curve, sd = _measured(scene, EFFECTS["clamp_slip"](60.0), rng)
    diag = diagnose_shear(scene, shear_data_from_curve(curve, 0.4, 0.4, "slip"))
    assert diag.diagnosis == "clamp_slip"
    best = diag.best()
    assert best.params["force_limit"] == pytest.approx(60.0, rel=0.02)
    # the clamp cuts the top of the curve: high shear carries the gap
    assert diag.where[0]["band"] == "high_shear"


def _write_case(folder, travel, force, name="c1", a1212=311.2):
    from jaxtex.io.curve import write_shear_csv

    folder.mkdir(parents=True, exist_ok=True)
    text = (SHEAR_EXAMPLE.replace('name = "drape_A_01"', f'name = "{name}"')
            .replace("fabric_side = 0.350", "fabric_side = 0.400")
            .replace("a1212 = 311.2", f"a1212 = {a1212}")
            .replace("[measurement]", "[process]\ngravity = 9.81\n\n[measurement]"))
    (folder / "case.toml").write_text(text)
    write_shear_csv(folder / "shear.csv", travel, force)
    return folder


def test_cli_report_follows_the_spec(tmp_path, capsys):
    from jaxtex.gap.case import nominal_frame_scene
    from jaxtex.io.case import read_case

    rng = np.random.default_rng(5)
    # the nominal model of the case file (no jamming: its [fabric] names no preset)
    d = np.sort(rng.uniform(0, float(travel_of_angle(math.radians(50), 0.4)), 300))
    _write_case(tmp_path / "tmp", d, np.zeros_like(d) + 1.0)
    nominal = nominal_frame_scene(read_case(tmp_path / "tmp"))
    cases = []
    for i in range(2):
        f = np.asarray(frame_force(EFFECTS["clamp_slip"](40.0).apply(nominal), jnp.asarray(d)))
        f = f + 0.005 * f.max() * rng.standard_normal(f.size)
        cases.append(_write_case(tmp_path / f"c{i}", d, f, name=f"slip_{i}"))
    out = tmp_path / "out" / "report.json"
    rc = main(["gap", str(cases[0]), "--holdout", str(cases[1] / "case.toml"), "--out",
               str(out), "--quiet"])
    assert rc == 0
    rep = json.loads(out.read_text())
    assert {"case", "test", "metric", "gap_nominal", "spread", "where", "candidates",
            "diagnosis", "simulated", "holdout"} <= set(rep)
    assert rep["case"] == "slip_0" and rep["test"] == "shear_frame"
    assert [w["band"] for w in rep["where"]] and all("band" in w for w in rep["where"])
    shares = [w["share"] for w in rep["where"]]
    assert shares == sorted(shares, reverse=True) and sum(shares) == pytest.approx(1.0)
    evid = [c["evidence"] for c in rep["candidates"]]
    assert evid == sorted(evid, reverse=True)
    for c in rep["candidates"]:
        assert set(c["params"]) == SPEC_PARAMS[c["effect"]]
        assert set(c["uncertainty"]) == SPEC_PARAMS[c["effect"]]
        g0 = rep["gap_nominal"]
        assert c["shrink"] == pytest.approx((g0 - c["gap"]) / g0)
    assert rep["diagnosis"] == "clamp_slip"
    for key in ("nominal", "best"):
        text = (out.parent / rep["simulated"][key]).read_text()
        assert text.splitlines()[0] == "displacement_m,force_N"
    h = rep["holdout"][0]
    assert h["case"] == "slip_1" and h["gap_with_effect"] < 0.3 * h["gap_nominal"]
    assert (out.parent / "report.png").stat().st_size > 0
    assert "diagnosis clamp_slip" in capsys.readouterr().out


@pytest.mark.parametrize("bad", ["nan", "backwards"])
def test_cli_bad_curve_is_one_line_and_writes_nothing(tmp_path, capsys, bad):
    d = np.linspace(0.0, 0.1, 50)
    f = d * 100.0
    folder = _write_case(tmp_path / "c", d, f)
    lines = (folder / "shear.csv").read_text().splitlines()
    if bad == "nan":
        lines[10] = "0.02,nan"
    else:
        lines[10], lines[11] = lines[11], lines[10]
    (folder / "shear.csv").write_text("\n".join(lines) + "\n")
    out = tmp_path / "o" / "report.json"
    rc = main(["gap", str(folder), "--out", str(out)])
    err = capsys.readouterr().err
    assert rc == 2 and err.startswith("jaxtex: error:") and err.count("\n") == 1
    assert "shear.csv" in err
    assert not (tmp_path / "o").exists()


def test_small_blind_selftest_and_resume(tmp_path):
    from jaxtex.gap.selftest import selftest

    s = selftest(tmp_path, n=8, seed=0)
    assert s["n_cases"] == 8 and s["controls"] == 2
    assert s["controls_none"] == 1.0
    assert s["top1_identifiable"] == 1.0
    assert s["holdout_reduced"] >= 0.8
    assert (tmp_path / "selftest.png").stat().st_size > 0
    assert (tmp_path / "cases" / "case_000" / "main" / "case.toml").is_file()
    stamp = (tmp_path / "cases" / "case_003" / "report.json").stat().st_mtime_ns
    again = selftest(tmp_path, n=8, seed=0)
    assert (tmp_path / "cases" / "case_003" / "report.json").stat().st_mtime_ns == stamp
    assert again["confusion"] == s["confusion"]


def test_cao2008_labs_through_the_api():
    # the model is calibrated on the median from 2 to 40 deg: there its gap stays within
    # the spread; beyond (locking near 45 deg, outside the window) the high-shear band
    # carries the gap. Every laboratory gets a complete report.
    from jaxtex.io.curve import read_cao2008_band
    from optimize.gap_cao2008 import calibrated_scene, read_labs

    scene, cal = calibrated_scene()
    band = read_cao2008_band()
    w = band.gamma_deg <= 40
    med = shear_data_from_angles(band.gamma_deg[w], band.median_N_per_m[w], name="median")
    d = diagnose_shear(scene, med)
    assert d.gap_nominal < d.spread
    full = diagnose_shear(scene, shear_data_from_angles(band.gamma_deg, band.median_N_per_m))
    assert full.where[0]["band"] == "high_shear" and full.where[0]["share"] > 0.8
    labs = read_labs()
    assert set(labs) == {"HKUST_LMSP_low", "HKUST_LMSP_high", "UML", "KUL_run1", "KUL_run3",
                         "UN", "UT"}
    g, f = labs["UN"]
    rep = diagnose_shear(scene, shear_data_from_angles(g, f, name="UN")).report()
    assert rep["gap_nominal"] > rep["spread"] > 0
    assert {c["effect"] for c in rep["candidates"]} == set(SPEC_PARAMS)


def test_cli_drape_case_without_its_scan_is_one_line(tmp_path, capsys):
    # a drape case goes to the drape half (tests/test_gap_drape.py), which reads the scan
    (tmp_path / "case.toml").write_text(SPEC_EXAMPLE)
    rc = main(["gap", str(tmp_path), "--out", str(tmp_path / "o" / "r.json")])
    err = capsys.readouterr().err
    assert rc == 2 and "scan" in err and err.count("\n") == 1
    assert not (tmp_path / "o").exists()
