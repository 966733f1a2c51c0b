"""Stiff inclusions in the shear frame (optimize/frame_inclusions.py): the mosaic reduces
to the uniform fabric at factor 1, scales the force exactly under a uniform factor, and
stays between the Voigt and Reuss bounds; the fold statistics on planted surfaces."""

import math

import numpy as np
import pytest

from jaxtex.scenes import shear_frame as sf
from jaxtex.unitcell import shear as sl
from optimize.frame_inclusions import crest_statistics, fold_regions, member_metrics

L = 0.4
PROPS = sf.SheetProperties(a1111=2e4, a2222=2e4, a1122=20.0, d11=2e-3, d22=2e-3,
                           areal_density=0.5)
LAW = sl.make_law(60.0)  # constant shear stiffness: the small-strain bounds apply


def _flat(mosaic, gamma_deg=2.0):
    return sf.shear_frame(LAW, PROPS, element_m=L / 8, gamma_max_deg=gamma_deg, n_steps=2,
                          out_of_plane=False, eig_check=False, mosaic=mosaic)


def _mosaic(stiff, soft, n=2):
    return {"n_tiles": n, "tile_fraction": 0.5, "stiff_factor": stiff, "soft_factor": soft}


def test_mosaic_reduces_to_the_fabric_and_scales_under_a_uniform_factor():
    ref = _flat(None).force_N
    np.testing.assert_allclose(_flat(_mosaic(1.0, 1.0)).force_N, ref, rtol=1e-10)
    # every stiffness (A, D, the shear law) x 3 on every element: the force x 3
    np.testing.assert_allclose(_flat(_mosaic(3.0, 3.0)).force_N[1:], 3.0 * ref[1:],
                               rtol=1e-8)


def test_stiff_inclusions_lie_between_the_voigt_and_reuss_bounds():
    from jaxtex.sheet.material import from_entries
    from jaxtex.sheet.material import mosaic as apply_mosaic
    from jaxtex.sheet.mesh import square_mesh

    ref = _flat(None).force_N[-1]
    ratio = _flat(_mosaic(10.0, 1.0)).force_N[-1] / ref
    # the element factors of that mesh, area-weighted: Voigt (arithmetic) and Reuss
    # (harmonic) means of the stiffness factor bound the effective shear stiffness
    mesh = square_mesh(L, L / 8)
    mat = apply_mosaic(from_entries(mesh, 1.0, 1.0, 1.0, 0.0, 1.0, 1.0, 1.0), mesh, 2, 0.5,
                       10.0, 1.0)
    f, a = np.asarray(mat.shear_scale), np.asarray(mesh.area)
    voigt, reuss = np.sum(a * f) / a.sum(), a.sum() / np.sum(a / f)
    assert 1.0 < reuss < ratio < voigt
    # centroids on the grid: the inclusions cover exactly a quarter of the area
    assert voigt == pytest.approx(1.0 + 9.0 * 0.25, rel=1e-12)


def _sheet(n=81, gamma=math.radians(30.0)):
    """(deformed in-plane positions, triangles, F, reference positions)."""
    from jaxtex.sheet.mesh import square_mesh

    m = square_mesh(L, L / (n - 1))
    F = sf._frame_F(gamma)
    X0 = np.asarray(m.X)[:, :2]
    return X0 @ F.T, np.asarray(m.tris), F, X0


def test_planted_folds_are_counted_and_oriented():
    X, tris, F, X0 = _sheet()
    g = math.radians(30.0)
    # 3 full waves across the pulled diagonal, crests along it: 6 folds, crest angle 0
    pull = np.array([1.0, 1.0]) / math.sqrt(2.0)
    across = np.array([-pull[1], pull[0]])
    s = X @ across
    z = 2e-3 * np.sin(2 * np.pi * 3 * (s - s.min()) / (s.max() - s.min()) + 0.3)
    x = np.column_stack([X, z])
    m = member_metrics(x, X0, tris, g)
    assert m["fold_count"] in (6, 7)   # 6 crests and troughs (+1 cut at an end)
    # 3 waves over the whole width: a wavelength of a third of it
    width = float(np.ptp(X @ across))
    assert m["wavelength_m"] == pytest.approx(width / 3.0, rel=0.05)
    assert m["crest_angle_deg"] == pytest.approx(0.0, abs=2.0)
    assert m["yarn_angle_deg"] == pytest.approx(45.0 - 15.0, abs=1e-9)
    assert m["yarn_aligned_share"] < 0.05
    # crests along the deformed warp: the crest angle is the yarn angle
    warp = F[:, 0] / np.linalg.norm(F[:, 0])
    s = X @ np.array([-warp[1], warp[0]])
    x = np.column_stack([X, 2e-3 * np.sin(2 * np.pi * 4 * s / L)])
    c = crest_statistics(x, tris, F)
    assert c["crest_angle_deg"] == pytest.approx(30.0, abs=2.0)
    assert c["yarn_aligned_share"] > 0.95


def test_one_bump_is_one_dominant_fold():
    X, tris, _, X0 = _sheet()
    z = 5e-3 * np.exp(-np.sum((X - 0.05) ** 2, axis=1) / 0.03**2)
    z2 = z + 1e-3 * np.exp(-np.sum((X + 0.1) ** 2, axis=1) / 0.03**2)
    x = np.column_stack([X, z])
    regions = fold_regions(x, tris)
    assert len(regions) == 1
    # a second bump below half the first's height is no fold
    assert len(fold_regions(np.column_stack([X, z2]), tris)) == 1
    assert member_metrics(x, X0, tris, math.radians(30.0))["dominant_fold_share"] == 1.0
    assert fold_regions(np.column_stack([X, 0.0 * z]), tris) == []


def test_cli_runs_resumes_and_rejects_drape_options(tmp_path, capsys):
    import json

    from jaxtex.cli import main

    out = tmp_path / "frame"
    argv = ["study", "inclusions-frame", "--out", str(out), "--seeds", "1", "--element",
            "50mm", "--quiet"]
    assert main(argv) == 0
    rep = json.loads((out / "study.json").read_text())
    assert [c["inclusions"] for c in rep["cells"]] == [0, 1, 2, 3]
    assert rep["ran"] == 4 and (out / "study.png").exists()
    forces = [c["members"][0]["force_N"][-1] for c in rep["cells"]]
    assert forces[1] > forces[0]          # stiff inclusions stiffen the frame
    assert main(argv) == 0                # resumed: nothing reruns
    assert json.loads((out / "study.json").read_text())["ran"] == 0
    capsys.readouterr()
    assert main(argv + ["--mold", "sphere"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "mold" in err[0]
