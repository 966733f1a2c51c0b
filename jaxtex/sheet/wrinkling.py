"""Tension-induced wrinkling of a clamped, stretched sheet: mesh, wavelength estimator and
the Cerda-Mahadevan scaling law.

A sheet of length L (along x) and width W, clamped at both short ends and stretched by a
tension T (N/m) along x, cannot contract laterally near the clamps; the resulting transverse
compression in the central region wrinkles it, with crests parallel to x and a wavelength
(E. Cerda and L. Mahadevan, "Geometry and physics of wrinkling", PRL 90, 074302 (2003))::

    lambda = C (B / T)^(1/4) L^(1/2)

B (N*m) is the bending stiffness for curvature across the wrinkles: with the wrinkles
``w = f(x) sin(2 pi y / lambda)`` the curvature is ``K22 = w_,yy``, so B is the Voigt entry
``D[1, 1]`` (``d22``) in the sheet's [11, 22, 2*12] convention with axis 1 along the stretch.
For an isotropic plate with thickness t, modulus E, Poisson ratio nu and strain gamma
(B = E t^3 / (12 (1 - nu^2)), T = E t gamma) the paper's formula as usually quoted,
``lambda = (2 pi L t)^(1/2) / (3 (1 - nu^2) gamma)^(1/4)``, is the law above with
``C = 2 sqrt(pi) ~ 3.54`` (:data:`CERDA_MAHADEVAN_C`). The scaling is the robust part:
the prefactor depends on the assumed wrinkle shape along x, and simulations of clamped
sheets give smaller values (jaxtex's sheet: C ~ 2.7-2.9, tests/test_sheet_wrinkling.py).
"""

from __future__ import annotations

import math

import numpy as np

from jaxtex.errors import JaxtexError, require_positive
from jaxtex.sheet.mesh import SheetMesh, mesh_from_arrays

#: Prefactor C of ``lambda = C (B/T)^(1/4) L^(1/2)`` from Cerda & Mahadevan (2003).
CERDA_MAHADEVAN_C = 2.0 * math.sqrt(math.pi)


def cerda_mahadevan_wavelength(bending_N_m: float, tension_N_per_m: float, length_m: float,
                               prefactor: float = CERDA_MAHADEVAN_C) -> float:
    """Wrinkle wavelength (m) ``C (B/T)^(1/4) L^(1/2)`` of a sheet of length ``length_m``
    stretched by ``tension_N_per_m`` with bending stiffness ``bending_N_m`` across the
    wrinkles (Cerda & Mahadevan, PRL 90, 074302, 2003)."""
    require_positive("bending_N_m", bending_N_m, "N*m")
    require_positive("tension_N_per_m", tension_N_per_m, "N/m")
    require_positive("length_m", length_m, "m")
    return float(prefactor * (bending_N_m / tension_N_per_m) ** 0.25 * math.sqrt(length_m))


def strip_mesh(length_m: float, width_m: float, nx: int, ny: int) -> SheetMesh:
    """Structured ``nx`` x ``ny`` cell mesh of a ``length_m`` x ``width_m`` rectangle
    centred at the origin, cells split along one diagonal (the pattern of
    :func:`jaxtex.sheet.mesh.rect_mesh`), but with independent spacings along x and y:
    wrinkles of a stretched strip vary fast across (y) and slowly along (x) the stretch,
    so elongated cells save most of the nodes."""
    require_positive("length_m", length_m, "m")
    require_positive("width_m", width_m, "m")
    for name, v in [("nx", nx), ("ny", ny)]:
        if int(v) != v or v < 2:
            raise JaxtexError(f"{name} must be an integer >= 2, got {v!r}")
    nx, ny = int(nx), int(ny)
    xs = np.linspace(-length_m / 2, length_m / 2, nx + 1)
    ys = np.linspace(-width_m / 2, width_m / 2, ny + 1)
    gx, gy = np.meshgrid(xs, ys, indexing="ij")
    X = np.stack([gx.ravel(), gy.ravel()], axis=1)
    i, j = np.meshgrid(np.arange(nx), np.arange(ny), indexing="ij")
    i, j = i.ravel(), j.ravel()
    c00 = i * (ny + 1) + j
    c10 = (i + 1) * (ny + 1) + j
    c11 = (i + 1) * (ny + 1) + j + 1
    c01 = i * (ny + 1) + j + 1
    tris = np.concatenate([np.stack([c00, c10, c11], 1), np.stack([c00, c11, c01], 1)])
    return mesh_from_arrays(X, tris)


def dominant_wavelength(y, w, rel_threshold: float = 0.2) -> tuple[float, int]:
    """Dominant wavelength (m) of a wrinkle profile ``w(y)`` sampled at points ``y`` (m).

    The wrinkled region is where the local extrema of w exceed ``rel_threshold`` times
    max|w| (the flat parts, holding only the seeded imperfection, are ignored). Between
    consecutive significant extrema of opposite sign the zero crossing is located by linear
    interpolation; the wavelength is twice the mean spacing of these crossings,
    ``2 (z_last - z_first) / (n_z - 1)``. Returns ``(wavelength_m, n_extrema)``.
    """
    y = np.asarray(y, dtype=float).ravel()
    w = np.asarray(w, dtype=float).ravel()
    if y.shape != w.shape or y.size < 5:
        raise JaxtexError(f"y and w must be 1-D of the same size >= 5, got {y.shape}, {w.shape}")
    if not (0.0 < rel_threshold < 1.0):
        raise JaxtexError(f"rel_threshold must be in (0, 1), got {rel_threshold!r}")
    o = np.argsort(y)
    y, w = y[o], w[o]
    amp = float(np.max(np.abs(w)))
    i = np.arange(1, w.size - 1)
    is_ext = (((w[i] > w[i - 1]) & (w[i] >= w[i + 1]))
              | ((w[i] < w[i - 1]) & (w[i] <= w[i + 1])))
    ext = i[is_ext]
    ext = ext[np.abs(w[ext]) >= rel_threshold * amp]
    keep: list[int] = []
    for k in ext:  # alternate signs: of two neighbouring same-sign extrema keep the larger
        if keep and np.sign(w[k]) == np.sign(w[keep[-1]]):
            if abs(w[k]) > abs(w[keep[-1]]):
                keep[-1] = int(k)
        else:
            keep.append(int(k))
    if len(keep) < 3:
        raise JaxtexError(
            f"profile has {len(keep)} significant extrema (need >= 3 to measure a wavelength)")
    zs = []
    for a, b in zip(keep[:-1], keep[1:], strict=True):
        s = a + int(np.nonzero(np.sign(w[a:b]) != np.sign(w[a + 1:b + 1]))[0][0])
        zs.append(y[s] - w[s] * (y[s + 1] - y[s]) / (w[s + 1] - w[s]))
    return float(2.0 * (zs[-1] - zs[0]) / (len(zs) - 1)), len(keep)
