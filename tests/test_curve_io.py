"""shear.csv reader/writer and the curve of a shear-frame case: round trip and bad input."""

import json

import numpy as np
import pytest

from jaxtex.cli import main
from jaxtex.errors import JaxtexError
from jaxtex.io.case import read_case
from jaxtex.io.curve import (
    parse_shear_csv,
    read_cao2008_band,
    read_case_curve,
    read_shear_csv,
    write_shear_csv,
)
from tests.test_case import SHEAR_EXAMPLE, SPEC_EXAMPLE

GOOD = "displacement_m,force_N\n0,0\n0.001,1.5\n0.002,2.5\n0.004,3.0\n0.008,4.5\n"


def test_round_trip(tmp_path):
    d = np.array([0.0, 1e-3, 2.5e-3, 7e-3, 0.02, 0.05])
    f = np.array([0.0, 0.3, 0.7, 1.9, 5.5, 19.0])
    p = write_shear_csv(tmp_path / "shear.csv", d, f)
    c = read_shear_csv(p)
    np.testing.assert_allclose(c.displacement_m, d, rtol=1e-9)
    np.testing.assert_allclose(c.force_N, f, rtol=1e-9)


def test_equal_displacements_are_merged():
    c = parse_shear_csv(GOOD + "0.008,5.5\n0.01,6\n")
    assert len(c) == 6
    assert c.force_N[-2] == pytest.approx(5.0)  # mean of 4.5 and 5.5


@pytest.mark.parametrize("text, where", [
    ("disp,force\n0,0\n", "line 1: header"),
    (GOOD.replace("0.002,2.5", "0.002,abc"), "line 4: force_N 'abc' is not a number"),
    (GOOD.replace("0.002,2.5", "0.002,nan"), "line 4: force_N is 'nan'"),
    (GOOD.replace("0.004,3.0", "0.0015,3.0"), "line 5: displacement_m 0.0015"),
    (GOOD.replace("0.001,1.5", "0.001,1.5,7"), "line 3: 3 columns"),
    ("displacement_m,force_N\n0,0\n0.1,1\n", "2 data rows, expected at least 5"),
    ("", "empty file"),
])
def test_bad_csv_one_line_naming_the_row(text, where):
    with pytest.raises(JaxtexError) as e:
        parse_shear_csv(text, "shear.csv")
    msg = str(e.value)
    assert where in msg
    assert "\n" not in msg


def _case(tmp_path, toml=SHEAR_EXAMPLE, csv=GOOD):
    (tmp_path / "case.toml").write_text(toml)
    if csv is not None:
        (tmp_path / "shear.csv").write_text(csv)
    return tmp_path


def test_curve_of_a_case(tmp_path):
    case = read_case(_case(tmp_path))
    curve = read_case_curve(case)
    assert len(curve) == 5 and curve.source == str(tmp_path / "shear.csv")
    np.testing.assert_allclose(curve.force_N, [0, 1.5, 2.5, 3.0, 4.5])


def test_curve_of_a_case_errors(tmp_path):
    toml = str(tmp_path / "case.toml")
    with pytest.raises(JaxtexError, match=r'test: expected "shear_frame".*got \'drape\''):
        read_case_curve(read_case(_case(tmp_path, SPEC_EXAMPLE)))
    (tmp_path / "shear.csv").unlink()
    with pytest.raises(JaxtexError) as e:
        read_case_curve(read_case(_case(tmp_path, csv=None)))
    assert str(e.value).startswith(f"{toml}: [measurement] curve: file ")
    with pytest.raises(JaxtexError, match="shear.csv line 4: force_N 'x'"):
        read_case_curve(read_case(_case(tmp_path, csv=GOOD.replace("0.002,2.5", "0.002,x"))))


def test_cli_case_missing_fabric_side_exit_2(tmp_path, capsys):
    """The old reader defaulted [frame] fabric_side to the frame side; now it is required."""
    _case(tmp_path, SHEAR_EXAMPLE.replace("fabric_side = 0.350\n", ""))
    for cmd in (["calibrate", "--case", str(tmp_path), "--sample", "B"],
                ["shear-frame", "--case", str(tmp_path), "--fast"]):
        rc = main(cmd)
        err = capsys.readouterr().err
        assert rc == 2 and err.count("\n") == 1, (cmd, err)
        assert f"{tmp_path / 'case.toml'}: [frame] fabric_side: missing required key" in err


def test_cli_shear_frame_case_uses_fabric_side(tmp_path, capsys):
    """Fast path: F = f(gamma) * 2 cos(gamma) * Lf^2 / L (Cao 2008 normalisation), so at
    fixed frame side the force scales with the fabric side squared: (0.2/0.4)^2 = 1/4."""
    fmax = {}
    for lf in ("0.400", "0.200"):
        _case(tmp_path, SHEAR_EXAMPLE.replace("fabric_side = 0.350", f"fabric_side = {lf}"))
        assert main(["shear-frame", "--case", str(tmp_path), "--fast", "--json"]) == 0
        out = json.loads(capsys.readouterr().out)
        assert out["input"]["a1212"] == 311.2 and out["input"]["d11"] == 5e-6  # the case's
        fmax[lf] = out["force_max_N"]
    assert fmax["0.200"] / fmax["0.400"] == pytest.approx(0.25, rel=1e-9)
    _case(tmp_path, SHEAR_EXAMPLE.replace("cut_angle_deg = 0.0", "cut_angle_deg = 5.0"))
    assert main(["shear-frame", "--case", str(tmp_path), "--fast"]) == 2
    err = capsys.readouterr().err
    assert "[specimen] cut_angle_deg: expected 0" in err and err.count("\n") == 1


def test_cao_band_units():
    b = read_cao2008_band()
    assert b.gamma_deg[0] == 5 and b.gamma_deg[-1] == 50
    assert b.median_N_per_m[0] == pytest.approx(10.0)  # 0.010 N/mm
    assert np.all(b.low_N_per_m <= b.median_N_per_m) and np.all(b.median_N_per_m <= b.high_N_per_m)


def test_cli_bad_csv_exit_2_one_line(tmp_path, capsys):
    p = tmp_path / "bad.csv"
    p.write_text(GOOD.replace("0.004,3.0", "0.004,"))
    rc = main(["calibrate", "--curve", str(p), "--sample", "B"])
    err = capsys.readouterr().err.strip()
    assert rc == 2
    assert err.startswith("jaxtex: error:") and "line 5" in err and "\n" not in err
