"""The README's main job (`jaxtex demo`) writes what it promises."""

import json

from jaxtex.cli import main
from jaxtex.fabric import preset, sample_names
from jaxtex.unitcell import homogenize, homogenized_dict


def test_demo_writes_table_json_and_polar_plot(tmp_path, capsys):
    assert main(["demo", "--out", str(tmp_path), "--no-drape"]) == 0
    data = json.loads((tmp_path / "homogenized.json").read_text())
    assert sorted(data) == sorted(sample_names())
    ref = homogenized_dict(homogenize(preset("A")))
    assert abs(data["A"]["a1212_N_per_m"] - ref["a1212_N_per_m"]) <= 1e-9 * ref["a1212_N_per_m"]
    png = (tmp_path / "polar_stiffness.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 10_000
    assert "a1111" in capsys.readouterr().out
