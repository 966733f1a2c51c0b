"""Figure of a shear-frame gap diagnosis: the curves with the bands, before and after."""

from __future__ import annotations

import numpy as np

from jaxtex.plot import style


def plot_shear_gap(diag, path):
    """Left: measured curve, nominal model with its spread (+-1 sd of the ensemble and
    noise) and the diagnosed effect, bands shaded. Right: residuals before and after,
    in units of the spread. Writes ``path``."""
    from jaxtex.gap.shear import BANDS, covariance

    data = diag.data
    m = np.asarray(data.mask)
    g = data.gamma_deg
    C = covariance(data, diag.spread_curves)
    sd = np.sqrt(np.diag(C))
    fig = style.new_figure(10.0, 4.0)
    ax, ax2 = fig.subplots(1, 2)
    for i, (band, lo, hi) in enumerate(BANDS):
        for a in (ax, ax2):
            a.axvspan(lo, min(hi, 70.0), color=style.color(i), alpha=0.07, lw=0)
        ax.text(0.5 * (lo + min(hi, 70.0)), 0.98, band, transform=ax.get_xaxis_transform(),
                ha="center", va="top", fontsize=7)
    ax.plot(g[m], data.value[m], "k.", ms=3, label=f"measured ({data.name})")
    ax.plot(g, diag.nominal, color=style.color(0), label="nominal model")
    ax.fill_between(g, diag.nominal - sd, diag.nominal + sd, color=style.color(0), alpha=0.2,
                    lw=0, label="spread (1 sd)")
    best = diag.best()
    if best is not None:
        pars = ", ".join(f"{k} {v:.3g}" for k, v in best.params.items())
        ax.plot(g, best.curve, color=style.color(1), label=f"+ {best.effect} ({pars})")
    ax.set_xlim(0, max(10.0, float(g[m].max()) + 2))
    ax.set_xlabel("frame shear angle (deg)")
    ax.set_ylabel(f"force ({data.unit})")
    ax.set_title(f"diagnosis: {diag.diagnosis}")
    ax.legend(loc="upper left", fontsize=7)
    ax2.axhline(0, color="k", lw=0.8)
    ax2.plot(g[m], (data.value - diag.nominal)[m] / sd[m], ".", color=style.color(0),
             ms=3, label=f"nominal (rms gap {diag.gap_nominal:.3g})")
    if best is not None:
        ax2.plot(g[m], (data.value - best.curve)[m] / sd[m], ".", color=style.color(1),
                 ms=3, label=f"with {best.effect} (rms gap {best.gap:.3g})")
    ax2.set_xlim(ax.get_xlim())
    ax2.set_xlabel("frame shear angle (deg)")
    ax2.set_ylabel("residual / spread")
    ax2.legend(loc="best", fontsize=7)
    return style.save(fig, path)


def plot_selftest(summary: dict, path):
    """Confusion matrix of the self-test (rows planted, columns diagnosed) and its
    headline scores. Writes ``path``."""
    rows = list(summary["confusion"])
    cols = list(next(iter(summary["confusion"].values())))
    M = np.array([[summary["confusion"][r][c] for c in cols] for r in rows], float)
    fig = style.new_figure(7.5, 4.2)
    ax = fig.subplots()
    ax.imshow(M, cmap="Blues")
    for i in range(len(rows)):
        for j in range(len(cols)):
            if M[i, j]:
                ax.text(j, i, f"{int(M[i, j])}", ha="center", va="center",
                        color="white" if M[i, j] > 0.6 * M.max() else "black")
    ax.set_xticks(range(len(cols)), cols, rotation=20)
    ax.set_yticks(range(len(rows)), rows)
    ax.set_xlabel("diagnosis")
    ax.set_ylabel("planted effect")

    def pct(k):
        v = summary.get(k)
        return "-" if v is None else f"{100 * v:.0f} %"

    ax.set_title(f"{summary['n_cases']} cases: top-1 {pct('top1_identifiable')}, top-2 "
                 f"{pct('top2_identifiable')}, controls none {pct('controls_none')}, "
                 f"holdout reduced {pct('holdout_reduced')}", fontsize=8)
    return style.save(fig, path)


def _height_residual(scan_pts, state):
    """Height (m) of each scan point above the simulated surface at the nearest
    simulated point in plan (a top-view residual; no mesh correspondence)."""
    from scipy.spatial import cKDTree

    from jaxtex.gap.drape_features import mesh_cloud

    c = mesh_cloud(*state, spacing_m=3e-3)
    _, j = cKDTree(c.points[:, :2]).query(scan_pts[:, :2])
    return scan_pts[:, 2] - c.points[j, 2]


def plot_drape_gap(diag, meas, path):
    """Top views of the scan coloured by its height above the simulated surface, before
    (nominal, the measurement's branch) and after (the diagnosed effect), with the
    region boundaries (pole / wall / flange circles) and the flange fold numbers.
    Writes ``path``."""
    import math

    from jaxtex.gap.drape import branch_label

    pts = meas.points[:: max(1, len(meas.points) // 30000)]
    best = diag.best()
    panels = [("nominal", diag.nominal_state, diag.centre)]
    if best is not None and best.state is not None:
        panels.append((f"with {best.effect}", best.state, diag.centre + best.shift))
    fig = style.new_figure(4.6 * len(panels) + 0.8, 4.4)
    axes = np.atleast_1d(fig.subplots(1, len(panels)))
    res = [_height_residual(pts, st) for _, st, _ in panels]
    lim = max(1e-3, float(np.percentile(np.abs(np.concatenate(res)), 98)))
    full = np.full(len(diag.layout.block), np.nan)
    v = diag.spread.valid
    for ax, (label, _st, f), r in zip(axes, panels, res, strict=True):
        sc = ax.scatter(1e3 * pts[:, 0], 1e3 * pts[:, 1], c=1e3 * r, s=0.3, cmap="RdBu_r",
                        vmin=-1e3 * lim, vmax=1e3 * lim, rasterized=True)
        t = np.linspace(0, 2 * math.pi, 200)
        for rr in (diag.grid.r_pole_m, diag.grid.r_flange_m):
            ax.plot(1e3 * rr * np.cos(t), 1e3 * rr * np.sin(t), "k--", lw=0.7)
        ff = full.copy()
        ff[v] = f
        ax.set_title(f"{label}: flange folds sim {branch_label(ff, diag.layout)}, scan "
                     f"{branch_label(diag.y, diag.layout)}", fontsize=8)
        ax.set_aspect("equal")
        ax.set_xlabel("x (mm)")
        ax.set_ylabel("y (mm)")
    fig.colorbar(sc, ax=list(axes), label="scan height above simulation (mm)", shrink=0.8)
    fig.suptitle(f"{diag.name}: diagnosis {diag.diagnosis}; feature gap "
                 f"{1e3 * diag.gap_nominal:.2f} mm (spread {1e3 * diag.spread_m:.2f} mm)",
                 fontsize=9)
    return style.save(fig, path)
