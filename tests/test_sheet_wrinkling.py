"""Tension wrinkling of a clamped, stretched sheet vs the Cerda-Mahadevan scaling law.

A L x W = 250 x 100 mm sheet (St. Venant-Kirchhoff membrane, isotropic-like
A = a [[1, nu, 0], [nu, 1, 0], [0, 0, (1 - nu)/2]], a = 1e4 N/m, nu = 0.5) is clamped at
both short ends (all DOFs of the end nodes fixed) and stretched by 10 % (each end moved out
by 5 % of L). The clamps block the Poisson contraction, the centre of the sheet is under a
small transverse compression and wrinkles with crests along x. Cerda & Mahadevan (PRL 90,
074302, 2003): ``lambda = C (B/T)^(1/4) L^(1/2)`` with B the bending stiffness across the
wrinkles (curvature K22 = w_,yy, i.e. the Voigt entry D[1,1] = d22; D is isotropic here so
d11 = d22) and T the tension along x.

Independent reference: the scaling law. Only D changes between runs (same mesh, load,
imperfection); the measured wavelength ratio must follow (D/D0)^(1/4) within 15 %. The
prefactor C (paper: 2 sqrt(pi) ~ 3.54) is printed, not asserted.

Solver: one projected Newton solve from the affinely stretched flat sheet plus a random
out-of-plane imperfection (1e-3 of the cell width), with step doubling (``extrapolate``)
capped at 1 mm per DOF, which lets the unstable wrinkle modes grow in tens of iterations
instead of hundreds.
"""

import functools
import math
import time

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxtex.sheet import sheet_material, sheet_problem, voigt_to_tensor
from jaxtex.sheet.wrinkling import (
    CERDA_MAHADEVAN_C,
    cerda_mahadevan_wavelength,
    dominant_wavelength,
    strip_mesh,
)
from jaxtex.solve import NewtonOptions, minimize

L, W = 0.25, 0.10  # m
A_N_PER_M, NU = 1e4, 0.5
STRAIN = 0.10
IMPERFECTION = 1e-3  # of the cell width across the strip


@functools.cache
def _stretched_sheet(d_rel: float, nx: int, ny: int, seed: int = 0,
                     d11_rel: float | None = None) -> dict:
    """Solve the clamped sheet; bending d22 = d_rel * a * W^2 (N*m) across the wrinkles and
    d11 = d11_rel * a * W^2 along them (default: isotropic, d11 = d22), with
    d1122 = nu sqrt(d11 d22) and twist (1 - nu)/2 sqrt(d11 d22)."""
    mesh = strip_mesh(L, W, nx, ny)
    iso = np.array([[1.0, NU, 0.0], [NU, 1.0, 0.0], [0.0, 0.0, 0.5 * (1.0 - NU)]])
    d = d_rel * A_N_PER_M * W**2
    d11 = d if d11_rel is None else d11_rel * A_N_PER_M * W**2
    Dv = math.sqrt(d11 * d) * iso
    Dv[0, 0], Dv[1, 1] = d11, d
    mat = sheet_material(mesh, voigt_to_tensor(A_N_PER_M * iso), voigt_to_tensor(Dv), 0.1)
    prob = sheet_problem(mesh)
    X = np.asarray(mesh.X)
    ends = np.isclose(np.abs(X[:, 0]), L / 2)
    fixed = np.zeros((mesh.n_nodes, 3), bool)
    fixed[ends] = True
    x0 = np.asarray(mesh.reference_positions()).copy()
    x0[:, 0] *= 1.0 + STRAIN
    rng = np.random.default_rng(seed)
    imp = IMPERFECTION * W / ny
    x0[~ends, 2] = imp * rng.standard_normal(int((~ends).sum()))
    t0 = time.perf_counter()
    res = minimize(prob, x0, mat, fixed_mask=fixed,
                   options=NewtonOptions(rtol=1e-6, max_iter=200, extrapolate=True,
                                         max_step=1e-3))
    assert res.converged, res.message
    g = np.asarray(jax.grad(lambda y: prob.energy(y, mat, None))(jnp.asarray(res.x)))
    tension = float(g[X[:, 0] > L / 2 - 1e-12, 0].sum()) / W  # clamp reaction / width, N/m
    mid = np.abs(X[:, 0]) < 1e-12
    w = res.x[mid, 2]
    lam, n_ext = dominant_wavelength(X[mid, 1], w)
    return dict(d=d, d11=d11, lam=lam, n_ext=n_ext, amp=float(np.abs(w).max()), imp=imp, T=tension,
                it=res.iterations, seconds=time.perf_counter() - t0)


def _report(runs: list) -> None:
    d0, lam0 = runs[0]["d"], runs[0]["lam"]
    for r in runs:
        C = r["lam"] / ((r["d"] / r["T"]) ** 0.25 * math.sqrt(L))
        print(f"d22={r['d']:.3e} d11={r['d11']:.3e} N*m  lambda={r['lam'] * 1e3:.2f} mm  "
              f"extrema={r['n_ext']}  "
              f"ratio={r['lam'] / lam0:.3f} vs (D/D0)^1/4={(r['d'] / d0) ** 0.25:.3f}  "
              f"T={r['T']:.0f} N/m  C={C:.2f} (CM {CERDA_MAHADEVAN_C:.2f}, "
              f"lambda_CM={cerda_mahadevan_wavelength(r['d'], r['T'], L) * 1e3:.2f} mm)  "
              f"amp/imperfection={r['amp'] / r['imp']:.0f}  newton={r['it']}  "
              f"{r['seconds']:.1f} s")
    if len(runs) > 2 and all(r["d11"] == r["d"] for r in runs):
        p = np.polyfit(np.log([r["d"] for r in runs]), np.log([r["lam"] for r in runs]), 1)
        print(f"fitted exponent lambda ~ D^{p[0]:.3f} (Cerda-Mahadevan 0.25)")


def _check_scaling(runs: list, tol: float = 0.15) -> None:
    d0, lam0 = runs[0]["d"], runs[0]["lam"]
    for r in runs:
        assert r["amp"] > 100 * r["imp"], "sheet stayed flat (no wrinkles grew)"
        assert r["n_ext"] >= 4, f"only {r['n_ext']} wrinkle extrema at D={r['d']:.3e}"
        expected = (r["d"] / d0) ** 0.25
        assert abs(r["lam"] / lam0 / expected - 1.0) <= tol, (
            f"lambda ratio {r['lam'] / lam0:.3f} vs (D/D0)^1/4 = {expected:.3f}")


def test_dominant_wavelength_of_synthetic_profiles():
    """Estimator on enveloped sines of known wavelength (1e-3 white noise, flat tails) and on
    a profile with too few wrinkles (error naming the count)."""
    from jaxtex.errors import JaxtexError

    rng = np.random.default_rng(3)
    y = np.linspace(-0.05, 0.05, 401)
    for lam, phase in [(0.008, 0.3), (0.0147, 1.9)]:
        w = np.exp(-((y / 0.025) ** 2)) * np.sin(2 * np.pi * y / lam + phase)
        got, n = dominant_wavelength(y, w + 1e-3 * rng.standard_normal(y.size))
        assert abs(got / lam - 1.0) < 0.01 and n >= 4
    with pytest.raises(JaxtexError, match="significant extrema"):
        dominant_wavelength(y, np.exp(-((y / 0.01) ** 2)))


def test_wrinkle_wavelength_factor_4_in_D():
    """Fast, coarser version (6-9 cells per wavelength): D0 and 4 D0; the wavelength ratio
    must be 4^(1/4) = 1.414 within 15 %, with wrinkles >> the imperfection."""
    runs = [_stretched_sheet(r, nx=30, ny=64) for r in (2.5e-8, 1e-7)]
    _report(runs)
    _check_scaling(runs)


def test_wrinkle_wavelength_set_by_bending_across_the_wrinkles():
    """Orthotropic bending (same mesh as the fast test): the wrinkles (w = f(x) sin(2 pi y /
    lambda)) bend only across y (K22), so multiplying d11 by 4 leaves lambda unchanged
    (within 3 %) while multiplying d22 by 4 scales it by 4^(1/4) within 15 %."""
    d0 = 2.5e-8
    base = _stretched_sheet(d0, nx=30, ny=64)
    stiff11 = _stretched_sheet(d0, nx=30, ny=64, d11_rel=4 * d0)
    stiff22 = _stretched_sheet(4 * d0, nx=30, ny=64, d11_rel=d0)
    _report([base, stiff11, stiff22])
    assert stiff11["amp"] > 100 * stiff11["imp"]
    assert abs(stiff11["lam"] / base["lam"] - 1.0) <= 0.03
    _check_scaling([base, stiff22])


@pytest.mark.slow
def test_wrinkle_wavelength_scales_as_D_quarter_over_a_decade():
    """D0, sqrt(10) D0, 10 D0 on a 40 x 80 cell mesh (6-12 cells per wavelength): every
    wavelength ratio within 15 % of (D/D0)^(1/4).

    Measured: 7.83, 10.82, 14.70 mm, ratios 1.382 / 1.876 vs 1.334 / 1.778, fitted exponent
    0.273 (seeds 1, 2: 0.276, 0.275); on 40 x 120 cells 0.266 (8.02, 10.92, 14.80 mm); the
    decade below (D0/10 .. D0, 40 x 160 cells, 10-23 extrema) also gives 0.275, so the
    excess over 0.25 is not the closeness to the wrinkling threshold of the stiffest case.
    """
    runs = [_stretched_sheet(r, nx=40, ny=80) for r in (1e-8, 10**-7.5, 1e-7)]
    _report(runs)
    _check_scaling(runs)
