"""``jaxtex drape`` CLI: one-line errors with exit 2; a small end-to-end run writes every
output file and a summary with the promised keys."""

import json
import os

import numpy as np
import pytest

from jaxtex.cli import main
from jaxtex.io.ply import read_ply
from jaxtex.io.states import load_states
from tests.test_case import SPEC_EXAMPLE


@pytest.mark.parametrize(
    "argv, word",
    [(["drape", "--element", "2cm"], "punch_radius/10"),
     (["drape", "--element", "five"], "--element"),
     (["drape", "--steps", "0"], "--steps"),
     (["drape", "--newton", "magic"], "--newton"),
     (["drape", "--max-frictionless-slip", "-1mm"], "--max-frictionless-slip"),
     (["drape", "--qs-inertia", "-1"], "--qs-inertia"),
     (["drape", "--qs-inertia", "nan"], "--qs-inertia")],
)
def test_bad_args_exit_2(capsys, argv, word):
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("jaxtex: error:") and word in err and "\n" not in err


def test_qs_inertia_scales_the_per_node_inertia():
    """--qs-inertia Q sets the quasi-static inertia Q d_max / h^2 per node: 4x Q gives 4x
    the constant, and halving h at one Q gives 4x per node (16x per unit area)."""
    from jaxtex.cli import build_parser
    from jaxtex.cli.drape import scene_inputs, with_qs_inertia
    from jaxtex.scenes.drape import drape_scene

    def qs_c(*argv):
        args = build_parser().parse_args(["drape", "--physics", "seed", "--side", "100mm",
                                          *argv, "--out", "unused"])
        d = with_qs_inertia(scene_inputs(args), args)
        scene = drape_scene(d["fabric"], d["process"], d["mold"], **d["scene_kw"])
        return float(scene.constants.qs_c_N_per_m)

    base = qs_c("--element", "10mm")
    assert qs_c("--element", "10mm", "--qs-inertia", "0.04") == pytest.approx(4 * base,
                                                                              rel=1e-12)
    assert qs_c("--element", "5mm") == pytest.approx(4 * base, rel=1e-12)


def test_bad_case_exit_2(tmp_path, capsys):
    (tmp_path / "case.toml").write_text(SPEC_EXAMPLE.replace("die_radius = 0.103",
                                                             "die_radius = 0.095"))
    assert main(["drape", "--case", str(tmp_path), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "die_radius" in err and "case.toml" in err and err.count("\n") == 1


@pytest.mark.slow
def test_case_end_to_end(tmp_path, capsys):
    (tmp_path / "case.toml").write_text(SPEC_EXAMPLE)
    out = tmp_path / "out"
    rc = main(["drape", "--case", str(tmp_path), "--side", "0.3", "--stroke", "6mm",
               "--steps", "2", "--element", "10mm", "--out", str(out), "--json", "--quiet"])
    assert rc == 0
    s = json.loads(capsys.readouterr().out)
    for k in ("seconds", "elements", "fold_count", "max_fold_amplitude_m",
              "max_penetration_m", "files"):
        assert k in s
    # a 6 mm stroke on a 300 mm sheet: a shallow dome, no fold passes through another
    assert s["self_intersecting_triangle_pairs"] == 0
    # a shallow dome is a minimum (the saddle escape would have left a saddle)
    assert s["final_state_stable"] is True
    for f in s["files"]:
        assert os.path.isfile(out / f), f
    st = load_states(out / "states.npz")
    np.testing.assert_allclose(read_ply(out / "final.ply"), st["states"][-1])
    assert st["stroke_m"][-1] == pytest.approx(0.006)
    log = json.load(open(out / "log.json"))
    assert len(log["steps"]) == s["steps"] and "energies_J" in log["steps"][0]
