"""``jaxtex gradcheck``: one JSON document on stdout, the checks it promises, errors.

In-process (``jaxtex.cli.main``), on the README example's drape (160 mm square of
sample A, 10 mm elements, 30 mm stroke, 2 steps), so it shares compiled kernels with
the README test."""

import json

import pytest

from jaxtex.cli import main

ARGS = ["gradcheck", "--sample", "A", "--mold", "punch_die", "--element", "10mm", "--side",
        "160mm", "--stroke", "30mm", "--steps", "2"]


def test_gradcheck_json_document_and_checks(capsys):
    # step 1e-3: at 1e-4 the metric's change (7e-10 m) is within 1e3 of its round-off
    # jitter (1e-12 m) and the difference is noise-limited to ~1e-3 (measured)
    rc = main(ARGS + ["--wrt", "fabric.friction", "--json", "--step", "1e-3"])
    out, err = capsys.readouterr()
    rep = json.loads(out)  # stdout is exactly one JSON document
    assert set(rep) >= {"metric", "checks", "seconds", "base_point", "rtol", "fd_step_rule"}
    names = [c["parameter"] for c in rep["checks"]]
    assert names == ["fabric.friction", "direction"]
    # the documented base point: no symmetry makes a derivative vanish
    assert rep["base_point"]["process"]["cut_angle_deg"] == 15.0
    assert rep["base_point"]["process"]["offset_m"] == pytest.approx([0.01, 0.005])
    assert rep["base_point"]["qs_inertia"] == 1.0  # the stated, smoothing inertia
    for c in rep["checks"]:
        assert c["analytic"] != 0.0
        assert not c["branch_changed"]
        assert c["relative_error"] < 1e-3, c
    assert "gradcheck:" in err  # progress on stderr
    assert rc == 0


def test_parameter_paths_with_an_index():
    from jaxtex.gradcheck import _parse

    assert _parse("process.offset_m[1]") == ("process", ["offset_m"], 1)
    assert _parse("fabric.warp.density_per_m") == ("fabric", ["warp", "density_per_m"], None)


def test_gradcheck_unknown_parameter_is_one_line(capsys):
    rc = main(ARGS + ["--wrt", "process.no_such_field", "--json"])
    out, err = capsys.readouterr()
    assert rc == 2
    assert out == ""
    assert err.startswith("jaxtex: error: --wrt") and err.count("\n") == 1


def test_failed_solve_inside_jax_leaves_as_one_line():
    # JAX wraps an exception raised in a pure_callback in its own runtime error, with a
    # multi-line message; gradcheck (and any caller) gets one JaxtexError line back
    from jaxtex.errors import JaxtexError
    from jaxtex.scenes.differentiable import one_line_errors

    wrapped = RuntimeError("INTERNAL: CpuCallback error calling callback\nTraceback ...\n"
                           "jaxtex.errors.JaxtexError: drape did not complete (failed: step "
                           "to t=0.5078 did not converge after 6 cut-backs); no "
                           "differentiable result\n  more frames")
    with pytest.raises(JaxtexError) as ei, one_line_errors():
        raise wrapped
    assert str(ei.value).startswith("drape did not complete (failed: step to t=0.5078")
    assert "\n" not in str(ei.value)
    with pytest.raises(ValueError), one_line_errors():  # other errors pass unchanged
        raise ValueError("not a solve")


def test_refined_slope_averages_jitter_down_and_reports_its_error():
    # a quadratic with a known slope plus round-off-like jitter: the seven-point
    # least-squares slope is within a few standard errors, the two-point one is kept
    import numpy as np

    from jaxtex.gradcheck import _entry, _refine

    rng = np.random.default_rng(3)
    h, slope, curv, sigma = 1e-6, 5.6e-4, 5.7, 1.5e-12
    f = {k: 4.1e-3 + slope * k * h + 0.5 * curv * (k * h) ** 2 + sigma * rng.normal()
         for k in range(-3, 4)}
    b = (0, True)
    runs = {k: (f[k], (b, None)) for k in f if k != 0}
    entry = _entry("p", slope, f[1], f[-1], h, (b, np.ones(2)), (b, -np.ones(2)),
                   (b, np.zeros(2)), value=0.0, step=h)
    out = _refine(entry, f[0], runs, (b, None))
    assert out["finite_difference_two_point"] == entry["finite_difference"]
    assert out["points"] == 7
    # standard error of the slope: sigma / (h sqrt(28)) = 2.8e-7
    assert out["fd_standard_error"] == pytest.approx(sigma / (h * np.sqrt(28)), rel=1.0)
    assert abs(out["finite_difference"] - slope) < 4 * sigma / (h * np.sqrt(28))
    assert out["relative_error"] == pytest.approx(
        abs(out["finite_difference"] - slope) / max(slope, abs(out["finite_difference"])))
    # a run on another branch voids the check
    runs[3] = (f[3], ((1, True), None))
    assert _refine(entry, f[0], runs, (b, None))["relative_error"] is None
