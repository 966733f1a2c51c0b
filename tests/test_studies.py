"""The preprint's design studies (optimize/studies.py) and the design options of
``jaxtex drape`` they vary: grids, the fold-orientation measure on synthetic flanges with
a known orientation, circular statistics, and what each design option does to the sheet.
(The studies' drapes themselves are benchmark runs: benchmarks/bench_studies.py.)"""

import math
from types import SimpleNamespace

import numpy as np
import pytest

from jaxtex.errors import JaxtexError
from jaxtex.mold import punch_die
from optimize.studies import (
    STUDIES,
    cell_label,
    cells,
    circular_statistics,
    fold_orientation_deg,
    run_study,
)


def test_every_study_of_the_issue_is_a_grid():
    # the preprint's (a)-(e); (c) over a sphere, in shear and in bending
    assert set(STUDIES) == {"shear", "anisotropy", "bending", "inclusions", "sphere",
                            "sphere-bending"}
    assert [c["shear-ratio"] for c in cells("sphere")] == [3e-3, 1e-3, 3e-4]
    assert [c["bending-scale"] for c in cells("sphere-bending")] == [1.0, 4.0, 16.0]
    assert STUDIES["sphere"]["base"]["mold"] == "sphere"
    g = cells("shear")
    assert len(g) == 3 * 4 and g[0] == {"shear-ratio": 3e-3, "cut-angle": 0}
    assert g[1] == {"shear-ratio": 3e-3, "cut-angle": 10}  # first axis slowest
    assert cell_label(g[1]) == "shear-ratio=0.003_cut-angle=10"
    sub = cells("shear", {"shear-ratio": [1e-3]})
    assert [c["cut-angle"] for c in sub] == [0, 10, 20, 30]
    with pytest.raises(JaxtexError, match="not its own"):
        cells("shear", {"bending-scale": [2.0]})
    with pytest.raises(JaxtexError, match="study 'nope'"):
        cells("nope")
    with pytest.raises(JaxtexError, match="set per member"):
        run_study("shear", "/tmp/unused", options={"cut-angle": 5})


def _flange(phi_deg, h=2e-3, n=4000, seed=0, m=4):
    # nodes on the flange plane (die top, z = 0) with an m-fold deviation of known phase,
    # sampled unevenly in azimuth; equal nodal areas
    mold = punch_die()
    rng = np.random.default_rng(seed)
    theta = np.sort(rng.uniform(-np.pi, np.pi, n))
    r = rng.uniform(0.12, 0.2, n)
    z = h * np.cos(m * (theta - math.radians(phi_deg)))
    return mold, np.c_[r * np.cos(theta), r * np.sin(theta), z], np.full(n, 1e-4)


@pytest.mark.parametrize("m,phi", [(4, 0.0), (4, 12.5), (4, -30.0), (4, 44.0), (2, 70.0),
                                   (2, -85.0)])
def test_fold_orientation_recovers_a_planted_pattern(m, phi):
    mold, x, area = _flange(phi, m=m)
    got = fold_orientation_deg(x, mold, area, m=m)
    half = 180.0 / m
    # sampling of 4000 random azimuths: the phase error is ~1/sqrt(n) rad / m
    assert abs((got - phi + half) % (2 * half) - half) < 1.0
    assert -half <= got < half


def test_the_two_fold_orientation_reads_through_a_larger_four_fold_pattern():
    # an anisotropic sheet on the square blank: a weak 2-fold part under the corners'
    # 4-fold one; each harmonic's phase is recovered on its own
    mold, x4, area = _flange(10.0, m=4, n=20000)
    x = x4.copy()
    x[:, 2] += 0.5e-3 * np.cos(2 * (np.arctan2(x[:, 1], x[:, 0]) - math.radians(30.0)))
    assert abs(fold_orientation_deg(x, mold, area, m=2) - 30.0) < 1.0
    assert abs(fold_orientation_deg(x, mold, area, m=4) - 10.0) < 1.0


def test_fold_orientation_turns_with_the_pattern_and_ignores_a_plane():
    mold, x, area = _flange(10.0)
    base = fold_orientation_deg(x, mold, area)
    c, s = math.cos(math.radians(20)), math.sin(math.radians(20))
    xr = x @ np.array([[c, s, 0], [-s, c, 0], [0, 0, 1]])  # the pattern turned by +20 deg
    assert (fold_orientation_deg(xr, mold, area) - base + 45) % 90 - 45 == pytest.approx(
        20.0, abs=1e-9)
    # a uniform lift has no 4-fold part: on these unevenly sampled azimuths it changes
    # nothing only because the mean deviation is removed first
    lifted = x + [0.0, 0.0, 3e-3]
    assert fold_orientation_deg(lifted, mold, area) == pytest.approx(base, abs=1e-9)


def test_circular_statistics_wrap_at_the_period():
    st = circular_statistics([44.0, -44.0, 45.0 - 1e-9, None])
    assert st["n"] == 3 and abs(abs(st["mean"]) - 45.0) < 0.7
    one = circular_statistics([10.0, 10.0])
    assert one["mean"] == pytest.approx(10.0) and one["sd"] == pytest.approx(0.0, abs=1e-6)
    assert circular_statistics([None])["n"] == 0


def _args(**kw):
    base = dict(shear_ratio=None, anisotropy=None, bending_scale=None, inclusions=None)
    return SimpleNamespace(**{**base, **kw})


@pytest.fixture(scope="module")
def seed_scene():
    from jaxtex.scenes import drape_scene

    fab = dict(a1111=8559.0, a2222=6000.0, a1212=311.2, a1122=14.2, d11=2e-4, d22=1.5e-4,
               areal_density=0.08)
    return drape_scene(fab, None, "punch_die", side_m=0.2, element_m=0.01)


def test_design_options_change_the_sheet_as_documented(seed_scene):
    from jaxtex.cli.drape import INCLUSION_STIFF_FACTOR, design_changes

    A, D = np.asarray(seed_scene.material.A), np.asarray(seed_scene.material.D)
    s = design_changes(seed_scene, _args(shear_ratio=1e-3))
    np.testing.assert_allclose(np.asarray(s.material.A)[:, 2, 2], 1e-3 * A[:, 0, 0])
    np.testing.assert_array_equal(np.asarray(s.material.A)[:, 0, 0], A[:, 0, 0])
    s = design_changes(seed_scene, _args(bending_scale=16.0))
    np.testing.assert_allclose(np.asarray(s.material.D), 16.0 * D)
    s = design_changes(seed_scene, _args(anisotropy=4.0))
    a = np.asarray(s.material.A)
    np.testing.assert_allclose(a[:, 0, 0] / a[:, 1, 1], 4.0 * A[:, 0, 0] / A[:, 1, 1])
    np.testing.assert_allclose(a[:, 0, 0] * a[:, 1, 1], A[:, 0, 0] * A[:, 1, 1])
    s = design_changes(seed_scene, _args(inclusions=2))
    f = np.asarray(s.material.A)[:, 0, 0] / A[:, 0, 0]
    # 2 x 2 inclusions of half the tile side: a quarter of the sheet, ten times as stiff
    assert set(np.round(np.unique(f), 9)) == {1.0, INCLUSION_STIFF_FACTOR}
    assert np.mean(f > 1) == pytest.approx(0.25, abs=0.03)
    # 0 inclusions is the unchanged fabric
    np.testing.assert_array_equal(
        np.asarray(design_changes(seed_scene, _args(inclusions=0)).material.A), A)
    unchanged = design_changes(seed_scene, _args())
    np.testing.assert_array_equal(np.asarray(unchanged.material.A), A)


def test_design_options_bad_values_are_one_line_errors(seed_scene):
    from jaxtex.cli.drape import design_changes
    from jaxtex.scenes import drape_scene

    for kw, msg in ((dict(shear_ratio=-1.0), "--shear-ratio"),
                    (dict(bending_scale=float("nan")), "--bending-scale"),
                    (dict(inclusions=-2), "--inclusions")):
        with pytest.raises(JaxtexError, match=msg) as ei:
            design_changes(seed_scene, _args(**kw))
        assert "\n" not in str(ei.value)
    exp = drape_scene("A", None, "punch_die", side_m=0.2, element_m=0.01,
                      physics="experiment")
    with pytest.raises(JaxtexError, match="--physics seed"):
        design_changes(exp, _args(shear_ratio=1e-3))
