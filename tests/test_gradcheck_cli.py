"""``jaxtex gradcheck``: one JSON document on stdout, the checks it promises, errors."""

import json
import subprocess
import sys

import pytest

CMD = [sys.executable, "-m", "jaxtex", "gradcheck", "--sample", "A", "--mold", "punch_die",
       "--element", "10mm", "--side", "120mm", "--stroke", "15mm", "--steps", "2"]


def _run(*extra):
    return subprocess.run(CMD + list(extra), capture_output=True, text=True, timeout=900)


def test_gradcheck_json_document_and_checks():
    p = _run("--wrt", "process.tool_friction,process.offset_m[0]", "--json")
    rep = json.loads(p.stdout)  # stdout is exactly one JSON document
    assert set(rep) >= {"metric", "checks", "seconds", "base_point", "rtol", "fd_step_rule"}
    names = [c["parameter"] for c in rep["checks"]]
    assert names == ["process.tool_friction", "process.offset_m[0]", "direction"]
    # the documented base point: no symmetry makes a derivative vanish
    assert rep["base_point"]["process"]["cut_angle_deg"] == 15.0
    assert rep["base_point"]["process"]["offset_m"] == pytest.approx([0.01, 0.005])
    for c in rep["checks"]:
        assert c["analytic"] != 0.0
        assert not c["branch_changed"]
        assert c["relative_error"] < 1e-3, c
    assert "gradcheck:" in p.stderr  # progress on stderr
    assert p.returncode == 0


def test_gradcheck_unknown_parameter_is_one_line():
    p = _run("--wrt", "process.no_such_field", "--json")
    assert p.returncode == 2
    assert p.stdout == ""
    assert p.stderr.startswith("jaxtex: error: --wrt") and p.stderr.count("\n") == 1
