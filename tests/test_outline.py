"""Draw-in outline by azimuth (jaxtex.metrics.outline) against closed forms."""

import math

import numpy as np

from jaxtex.metrics.outline import draw_in, outline_by_azimuth


def _square_points(side, n=200, shrink=None):
    g = np.linspace(-side / 2, side / 2, n)
    X, Y = (a.ravel() for a in np.meshgrid(g, g))
    p = np.stack([X, Y, np.zeros_like(X)], axis=1)
    if shrink is not None:  # a radial draw-in d(theta)
        r = np.hypot(X, Y)
        th = np.arctan2(Y, X)
        f = np.where(r > 0, np.maximum(r - shrink(th) * r / (0.5 * side), 0.0) / np.maximum(
            r, 1e-300), 1.0)
        p[:, 0] *= f
        p[:, 1] *= f
    return p


def test_flat_square_outline_and_zero_draw_in():
    p = _square_points(0.45, n=400)
    az, r = outline_by_azimuth(p, 36, top=1)
    # the bins next to a corner reach the half-diagonal; those starting at an edge
    # midpoint (bins are 10 deg from 0) reach the half side / cos(10 deg) at their end
    assert math.isclose(float(np.max(r)), 0.45 / math.sqrt(2), rel_tol=1e-3)
    assert math.isclose(float(np.min(r)), 0.225 / math.cos(math.radians(10)), rel_tol=2e-3)
    az, d = draw_in(p, 0.45, 36)
    # the documented inward bias: about one point spacing (1.1 mm, 1.6 mm on a diagonal)
    assert np.max(d) < 2e-3 and np.min(d) > -1e-4


def test_known_draw_in_recovered_and_holes_stay_holes():
    # a uniform radial draw-in, 10 mm at the edge midpoints: the formed outline is the
    # flat one scaled by (1 - 0.010 / 0.225), so the draw-in is that fraction of it
    p = _square_points(0.45, n=400, shrink=lambda th: np.full_like(th, 0.010))
    th = np.arctan2(p[:, 1], p[:, 0])
    keep = ~((th > math.radians(20)) & (th < math.radians(40)))  # two whole bins
    az, d = draw_in(p[keep], 0.45, 36)
    ok = np.isfinite(d)
    assert (~ok).sum() >= 1  # the missing sector is a hole, not zero
    _, flat = outline_by_azimuth(_square_points(0.45, n=400), 36)
    np.testing.assert_allclose(d[ok], (0.010 / 0.225) * flat[ok], atol=2e-3)
    assert np.all(d[ok] > 0.008)
