"""Self-intersection count of deformed meshes against constructed geometries."""

import numpy as np

from jaxtex.metrics.intersections import self_intersections
from jaxtex.sheet.mesh import square_mesh


def _sheet(side=0.1, h=0.01):
    m = square_mesh(side, h, "diagonal")
    X = np.asarray(m.X)
    return np.c_[X, np.zeros(len(X))], np.asarray(m.tris)


def _two(xa, ta, xb, tb):
    return np.vstack([xa, xb]), np.vstack([ta, tb + len(xa)])


def test_flat_and_folded_sheets_do_not_intersect():
    x, t = _sheet()
    assert self_intersections(x, t)["count"] == 0
    # a U fold: the sheet wrapped around a 5 mm radius, its halves 10 mm apart
    u = x[:, 0] + 0.05
    ang = np.clip(u / 0.005 - 2.0, 0.0, np.pi)
    xf = np.c_[np.where(ang <= 0, u, 0.01 - 0.005 * np.sin(ang)), x[:, 1],
               0.005 - 0.005 * np.cos(ang)]
    xf[ang >= np.pi, 0] = (0.01 - (u[ang >= np.pi] - 0.01 - 0.005 * np.pi))
    assert self_intersections(xf, t)["count"] == 0
    # two parallel sheets 1 mm apart
    x2, t2 = _two(x, t, x + [0.0, 0.0, 1e-3], t)
    assert self_intersections(x2, t2)["count"] == 0


def test_crossing_sheets_intersect_on_their_common_line():
    x, t = _sheet()
    xa = x + [0.0013, 0.0017, 0.0]  # off the other sheet's node lines (general position)
    xb = x[:, [0, 2, 1]] + [0.0, 0.0, 0.0011]  # the same sheet in the x-z plane
    x2, t2 = _two(xa, t, xb, t)
    r = self_intersections(x2, t2)
    assert r["count"] > 0
    # every crossing lies on the planes' common line y = 0, z = 0, inside both sheets
    np.testing.assert_allclose(r["points"][:, 1:], 0.0, atol=1e-12)
    assert np.all(np.abs(r["points"][:, 0]) <= 0.05 + 1e-12)
    # every pair joins a triangle of one sheet with a triangle of the other
    n_a = len(t)
    assert np.all((r["pairs"][:, 0] < n_a) & (r["pairs"][:, 1] >= n_a))
    # the crossing line (100 mm) cuts about 100 mm / 10 mm * 2 triangles of each sheet
    assert 10 <= r["triangles"] // 2 <= 40
