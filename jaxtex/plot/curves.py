"""Figures of shear-frame, bias-extension and calibration curves (matplotlib, Agg)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(fig, path):
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(p, dpi=120, bbox_inches="tight")
    _plt().close(fig)
    return p


def plot_shear_frame(result, path, *, fast=None):
    """Force vs travel with stage markers, amplitude, and the wrinkled specimen (z colour)
    at the kept states. ``result``: :class:`~jaxtex.scenes.shear_frame.ShearFrameResult`
    (or a FastResult, then only the curve)."""
    plt = _plt()
    states = getattr(result, "states", {}) or {}
    ncol = 1 + min(len(states), 3)
    fig, axes = plt.subplots(1, ncol, figsize=(5.0 * ncol, 4.2), squeeze=False)
    ax = axes[0, 0]
    d_mm = np.asarray(result.travel_m) * 1e3
    ax.plot(d_mm, result.force_N, "k-", lw=2, label=getattr(result, "path", "model"))
    ff = getattr(result, "fast_force_N", None)
    if ff is not None:
        ax.plot(d_mm, ff, "b--", lw=1, label="fast path (no wrinkles)")
    for name, g0, _ in getattr(result, "stages", []):
        if name == "post_buckling":
            d_on = float(np.interp(g0, result.gamma_rad, result.travel_m)) * 1e3
            ax.axvline(d_on, color="r", ls=":", label=f"onset {math.degrees(g0):.1f} deg")
    ax.set_xlabel("crosshead travel (mm)")
    ax.set_ylabel("force (N)")
    g = np.degrees(np.asarray(result.gamma_rad))
    sec = ax.secondary_xaxis("top", functions=(lambda x: np.interp(x, d_mm, g),
                                               lambda a: np.interp(a, g, d_mm)))
    sec.set_xlabel("shear angle (deg)")
    amp = getattr(result, "amplitude_m", None)
    if amp is not None:
        ax2 = ax.twinx()
        ax2.plot(d_mm, np.asarray(amp) * 1e3, "g-", lw=1, alpha=0.7)
        ax2.set_ylabel("out-of-plane amplitude (mm)", color="g")
    ax.legend(loc="upper left", fontsize=8)
    ax.text(0.98, 0.02, "not modelled: " + ", ".join(getattr(result, "not_modelled", [])),
            transform=ax.transAxes, ha="right", va="bottom", fontsize=6, color="0.4")
    for ax_, (k, x) in zip(axes[0, 1:], sorted(states.items())[-3:], strict=False):
        tris = np.asarray(result.mesh.tris)
        tc = ax_.tripcolor(x[:, 0] * 1e3, x[:, 1] * 1e3, tris, x[:, 2] * 1e3, shading="gouraud",
                           cmap="RdBu_r")
        ax_.set_aspect("equal")
        ax_.set_title(f"gamma = {g[k]:.1f} deg, travel {d_mm[k]:.1f} mm", fontsize=9)
        fig.colorbar(tc, ax=ax_, label="z (mm)", shrink=0.8)
    return _save(fig, path)


def plot_calibration(result, path):
    """Measured vs fitted curve of a :class:`optimize.calibrate_friction.CalibrationResult`."""
    plt = _plt()
    t = result.target
    fig, ax = plt.subplots(figsize=(6, 4.2))
    if t.kind == "force":
        x = np.asarray(t.x) * 1e3
        ax.set_xlabel("crosshead travel (mm)")
        ax.set_ylabel("force (N)")
    else:
        x = np.degrees(t.x)
        ax.set_xlabel("shear angle (deg)")
        ax.set_ylabel("normalised shear force (N/m)")
    ax.plot(x, t.y, "ko", ms=3, label="measured")
    ax.plot(x, result.model_y, "r-", lw=2, label="calibrated model")
    txt = ", ".join(f"{k} = {v:.4g}" for k, v in result.params.items())
    ax.set_title(f"{txt}\nrms {result.rms:.3g} {result.unit}", fontsize=9)
    ax.legend()
    return _save(fig, path)


def plot_cao2008(table: dict, band, path):
    """Cao 2008 validation figure: band, median, calibrated plain, predictions (N/mm)."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6.5, 4.5))
    g = band.gamma_deg
    ax.fill_between(g, band.low_N_per_m / 1e3, band.high_N_per_m / 1e3, color="0.85",
                    label="Cao 2008 band (5-95 %)")
    ax.plot(g, band.median_N_per_m / 1e3, "k--", label="median (calibration target)")
    styles = {"pf_plain": ("r-", "plain PF (calibrated)"),
              "be_plain": ("m-.", "plain BE (predicted, sheet)"),
              "pf_twill_balanced": ("b-", "balanced twill PF (predicted)"),
              "pf_twill_unbalanced": ("g-", "unbalanced twill PF (predicted)")}
    for key, (st, lab) in styles.items():
        if key in table:
            ax.plot(table["gamma_deg"], np.asarray(table[key]), st, lw=1.8, label=lab)
    ax.set_xlabel("shear angle (deg)")
    ax.set_ylabel("normalised shear force (N/mm)")
    ax.set_yscale("log")
    ax.legend(fontsize=8)
    return _save(fig, path)


def plot_bias(result, path):
    """Pull force and Eq. 18 normalised shear force of a bias-extension result."""
    plt = _plt()
    fig, (a, b) = plt.subplots(1, 2, figsize=(10, 4))
    a.plot(np.asarray(result.delta_m) * 1e3, result.force_N, "k-")
    a.set_xlabel("elongation (mm)")
    a.set_ylabel("force (N)")
    b.plot(np.degrees(result.gamma_rad), result.normalised_N_per_m, "k-",
           label="Eq. 18 (nominal gamma)")
    b.set_xlabel("shear angle (deg)")
    b.set_ylabel("normalised shear force (N/m)")
    b.legend()
    a.set_title(result.path, fontsize=9)
    return _save(fig, path)


def plot_frame_study(path, panels, curves, *, title: str = ""):
    """Shear-frame study figure: a row of final height maps (``panels``: (x (n, 3) m, tris,
    title), one symmetric colour scale in mm) over one axis of force against shear angle
    (``curves``: (gamma_deg, force_N, colour index, label or None))."""
    plt = _plt()
    fig = plt.figure(figsize=(3.1 * len(panels) + 1.0, 6.4))
    gs = fig.add_gridspec(2, len(panels))
    lim = max(float(np.max(np.abs(np.asarray(x)[:, 2]))) for x, _, _ in panels) * 1e3
    tc = None
    for k, (x, tris, label) in enumerate(panels):
        x = np.asarray(x) * 1e3
        ax = fig.add_subplot(gs[0, k])
        tc = ax.tripcolor(x[:, 0], x[:, 1], np.asarray(tris), x[:, 2], shading="gouraud",
                          cmap="RdBu_r", vmin=-lim, vmax=lim)
        ax.set_aspect("equal")
        ax.set_xticks([])
        ax.set_yticks([])
        ax.set_title(label, fontsize=7)
    fig.colorbar(tc, ax=fig.axes, label="z (mm)", shrink=0.6)
    ax = fig.add_subplot(gs[1, :])
    for g, f, k, label in curves:
        ax.plot(g, f, color=f"C{k}", lw=1.0, label=label)
    ax.set_xlabel("shear angle (deg)")
    ax.set_ylabel("crosshead force (N)")
    ax.legend(fontsize=7)
    if title:
        fig.suptitle(title, fontsize=9)
    return _save(fig, path)
