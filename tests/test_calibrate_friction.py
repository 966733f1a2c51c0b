"""Inverse friction calibration: identifiability on synthetic curves, uncertainty, CLI."""

import json

import numpy as np
import pytest

from jaxtex.cli import main
from jaxtex.fabric import preset
from jaxtex.io.curve import ShearCurve, write_shear_csv
from jaxtex.scenes import shear_frame as sf
from jaxtex.unitcell import shear as sl
from optimize.calibrate_friction import calibrate, target_from_curve

FAB = preset("B")
L = 0.4


def synthetic(mu, *, noise=0.01, seed=0, n=60):
    """Fast-path force curve of sample B at friction ``mu`` on an uneven travel grid
    (denser at the start, like a load cell sampled in time), 1 % multiplicative noise."""
    import equinox as eqx

    rng = np.random.default_rng(seed)
    law = sl.shear_law(eqx.tree_at(lambda f: f.friction, FAB, mu))
    dmax = float(sf.travel_of_angle(np.radians(45.0), L))
    d = np.sort(dmax * rng.uniform(0, 1, n) ** 1.5)
    f = np.asarray(sf.fast_force(law, d, L))
    return ShearCurve(d, f * (1 + noise * rng.standard_normal(n)), "synthetic")


@pytest.mark.parametrize("mu", [0.003, 0.03, 0.3])
def test_friction_recovered_within_5_percent(mu):
    """Across two decades of friction (a1212 from ~10 to ~1000 N/m), friction alone."""
    t = target_from_curve(synthetic(mu, seed=int(mu * 1e4)), frame_side=L, window_deg=(2, 40))
    r = calibrate(FAB, t, params=("friction",), init={"friction": 0.05})
    assert r.params["friction"] == pytest.approx(mu, rel=0.05)
    # Laplace standard deviation is consistent with the actual error (within 4 sd)
    assert abs(r.params["friction"] - mu) < 4 * r.uncertainty["friction"]
    assert r.uncertainty["friction"] / mu < 0.05


@pytest.mark.slow
def test_two_parameters_and_unidentifiable_flag():
    t = target_from_curve(synthetic(0.03, seed=3), frame_side=L, window_deg=(2, 60))
    r = calibrate(FAB, t, params=("friction", "jam_modulus"))
    assert r.params["friction"] == pytest.approx(0.03, rel=0.05)
    assert r.params["jam_modulus"] == pytest.approx(sl.DEFAULT_JAM_MODULUS_PA, rel=0.2)
    # sample B locks at ~52 deg: a window that ends at 30 deg cannot see the jamming
    t2 = target_from_curve(synthetic(0.03, seed=4), frame_side=L, window_deg=(2, 30))
    r2 = calibrate(FAB, t2, params=("friction", "jam_modulus"))
    assert r2.uncertainty["jam_modulus"] == np.inf or (
        r2.uncertainty["jam_modulus"] > 10 * r2.params["jam_modulus"])
    assert r2.params["friction"] == pytest.approx(0.03, rel=0.05)


@pytest.mark.slow
def test_cli_json(tmp_path, capsys):
    c = synthetic(0.02, seed=7)
    p = write_shear_csv(tmp_path / "shear.csv", c.displacement_m, c.force_N)
    rc = main(["calibrate", "--curve", str(p), "--sample", "B", "--params", "friction",
               "--json", "--window-deg", "2,40", "--plot", str(tmp_path / "fit.png")])
    assert rc == 0
    out = json.loads(capsys.readouterr().out)
    assert set(out) >= {"params", "uncertainty", "rms_N", "iterations", "seconds"}
    assert out["params"]["friction"] == pytest.approx(0.02, rel=0.05)
    assert (tmp_path / "fit.png").stat().st_size > 1000


def test_cli_errors_one_line(tmp_path, capsys):
    rc = main(["calibrate", "--sample", "B"])
    err = capsys.readouterr().err
    assert rc == 2 and err.count("\n") == 1 and "--curve" in err
    c = synthetic(0.02)
    p = write_shear_csv(tmp_path / "shear.csv", c.displacement_m, c.force_N)
    rc = main(["calibrate", "--curve", str(p), "--sample", "B", "--params", "glue"])
    err = capsys.readouterr().err
    assert rc == 2 and err.count("\n") == 1 and "glue" in err


@pytest.mark.slow
def test_cli_measurement_case(tmp_path, capsys):
    c = synthetic(0.02, seed=11)
    write_shear_csv(tmp_path / "shear.csv", c.displacement_m, c.force_N)
    (tmp_path / "case.toml").write_text(
        'name = "pf"\ntest = "shear_frame"\n[fabric]\npreset = "B"\n'
        '[specimen]\nside = 0.4\ncut_angle_deg = 0.0\n[frame]\nside = 0.4\nfabric_side = 0.4\n'
        '[measurement]\ncurve = "shear.csv"\n')
    rc = main(["calibrate", "--case", str(tmp_path), "--params", "friction", "--json"])
    out = json.loads(capsys.readouterr().out)
    assert rc == 0 and out["params"]["friction"] == pytest.approx(0.02, rel=0.05)
