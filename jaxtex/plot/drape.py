"""Pictures of a formed sheet: top-view height map (like a laser scan) and a side view."""

from __future__ import annotations

import numpy as np


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def height_map_png(path, x, tris, *, title: str = "", dpi: int = 120,
                   crossings=None) -> str:
    """Top view (x, y in mm) of the surface ``x`` (n, 3) coloured by height z (mm);
    ``crossings`` (m, 3) m, if given and not empty, marks where the sheet passes through
    itself (:func:`jaxtex.metrics.self_intersections`)."""
    plt = _plt()
    x = np.asarray(x) * 1e3
    fig, ax = plt.subplots(figsize=(6.4, 5.4))
    tc = ax.tripcolor(x[:, 0], x[:, 1], np.asarray(tris), x[:, 2], shading="gouraud",
                      cmap="viridis")
    fig.colorbar(tc, ax=ax, label="height z (mm)")
    if crossings is not None and len(crossings):
        c = np.asarray(crossings) * 1e3
        ax.plot(c[:, 0], c[:, 1], "r.", ms=2,
                label=f"sheet passes through itself ({len(c)} edge crossings)")
        ax.legend(loc="upper right", fontsize=7)
    ax.set_aspect("equal")
    ax.set_xlabel("x (mm)")
    ax.set_ylabel("y (mm)")
    ax.set_title(title or "formed surface, top view")
    fig.tight_layout()
    fig.savefig(path, dpi=dpi)
    plt.close(fig)
    return str(path)


def height_map_grid_png(path, panels, n_rows: int, n_cols: int, *, suptitle: str = "",
                        dpi: int = 110) -> str:
    """A grid of top-view height maps on one colour scale: ``panels`` a list (row-major,
    n_rows * n_cols) of (x (n, 3) m or None, tris (m, 3), title); x, y and z in mm."""
    plt = _plt()
    fig, axs = plt.subplots(n_rows, n_cols, figsize=(3.0 * n_cols + 1.0, 2.9 * n_rows),
                            squeeze=False)
    zs = [np.asarray(p[0])[:, 2] * 1e3 for p in panels if p[0] is not None]
    lo, hi = min(float(z.min()) for z in zs), max(float(z.max()) for z in zs)
    tc = None
    for k, ax in enumerate(axs.ravel()):
        if k >= len(panels) or panels[k][0] is None:
            ax.axis("off")
            if k < len(panels):
                ax.set_title(panels[k][2], fontsize=7)
            continue
        x, tris, title = panels[k]
        x = np.asarray(x) * 1e3
        tc = ax.tripcolor(x[:, 0], x[:, 1], np.asarray(tris), x[:, 2], shading="gouraud",
                          cmap="viridis", vmin=lo, vmax=hi)
        ax.set_aspect("equal")
        ax.set_xticks([])
        ax.set_yticks([])
        ax.set_title(title, fontsize=7)
    if tc is not None:
        fig.colorbar(tc, ax=axs.ravel().tolist(), label="height z (mm)", shrink=0.8)
    if suptitle:
        fig.suptitle(suptitle, fontsize=9)
    fig.savefig(path, dpi=dpi)
    plt.close(fig)
    return str(path)


def side_view_png(path, x, *, mold=None, t: float = 1.0, title: str = "",
                  dpi: int = 120) -> str:
    """Side view: all nodes projected on the x-z plane (mm), the y ~ 0 section on top,
    and the tool profile (die and punch at load ``t``) when ``mold`` is given."""
    plt = _plt()
    x = np.asarray(x)
    fig, ax = plt.subplots(figsize=(7.5, 3.6))
    ax.scatter(x[:, 0] * 1e3, x[:, 2] * 1e3, s=1, c="0.7", label="all nodes (x-z)")
    h = max(np.ptp(x[:, 1]) / max(np.sqrt(x.shape[0]) - 1, 1), 1e-3)
    sec = np.abs(x[:, 1]) < 0.75 * h
    o = np.argsort(x[sec, 0])
    ax.plot(x[sec, 0][o] * 1e3, x[sec, 2][o] * 1e3, "b.-", ms=2, lw=0.8, label="section y~0")
    # the tool profile of a mould with a die or a ball (a sphere's radius is its
    # punch_radius)
    depth = getattr(mold, "die_radius", np.nan)
    if mold is not None and not np.isfinite(depth):
        depth = 2.0 * getattr(mold, "punch_radius", np.nan)
    if mold is not None and np.isfinite(depth):
        import jax.numpy as jnp

        xs = np.linspace(x[:, 0].min(), x[:, 0].max(), 600)
        zs = np.linspace(min(-1.2 * depth, float(x[:, 2].min())), 0.02, 400)
        XX, ZZ = np.meshgrid(xs, zs)
        P = jnp.asarray(np.stack([XX.ravel(), 0 * XX.ravel(), ZZ.ravel()], 1))
        d = np.asarray(mold.sdf(P, t))
        for k, col in zip(range(d.shape[0]), ("r", "k"), strict=False):
            ax.contour(XX * 1e3, ZZ * 1e3, d[k].reshape(XX.shape), levels=[0.0], colors=col,
                       linewidths=0.8)
    ax.set_aspect("equal")
    ax.set_xlabel("x (mm)")
    ax.set_ylabel("z (mm)")
    ax.set_title(title or "side view")
    ax.legend(loc="lower left", fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=dpi)
    plt.close(fig)
    return str(path)


def forming_check_png(path, *, stroke_m, punch_force_N, azimuth_rad, draw_in_m, x, tris,
                      gamma_rad, locking_rad=None, title: str = "", dpi: int = 120) -> str:
    """The three plots a forming engineer checks a drape by: punch force (N) against
    stroke (mm); draw-in of the cut edge (mm) against azimuth (deg); a top view of the
    shear angle |gamma| per triangle (deg) with the triangles beyond the locking angle
    outlined (when the fabric's law has one)."""
    plt = _plt()
    x = np.asarray(x) * 1e3
    g = np.degrees(np.abs(np.asarray(gamma_rad)))
    fig, axs = plt.subplots(1, 3, figsize=(14.0, 4.3),
                            gridspec_kw={"width_ratios": [1, 1, 1.25]})
    ax = axs[0]
    ax.plot(np.asarray(stroke_m) * 1e3, np.asarray(punch_force_N), "o-", ms=3)
    ax.set_xlabel("stroke (mm)")
    ax.set_ylabel("punch force (N)")
    ax.set_title("punch force")
    ax.grid(alpha=0.3)
    ax = axs[1]
    ax.plot(np.degrees(np.asarray(azimuth_rad)), np.asarray(draw_in_m) * 1e3, ".-", ms=3)
    ax.set_xlabel("azimuth (deg)")
    ax.set_ylabel("draw-in of the edge (mm)")
    ax.set_xlim(0, 360)
    ax.set_title("draw-in")
    ax.grid(alpha=0.3)
    ax = axs[2]
    tc = ax.tripcolor(x[:, 0], x[:, 1], np.asarray(tris), facecolors=g, cmap="magma_r",
                      vmin=0.0, vmax=max(float(g.max()), 1e-6))
    cb = fig.colorbar(tc, ax=ax, label="shear angle |gamma| (deg)")
    if locking_rad is not None:
        lock = float(np.degrees(locking_rad))
        cb.ax.axhline(lock, color="c", lw=1.5)
        beyond = g > lock
        if beyond.any():
            c = x[np.asarray(tris)[beyond]].mean(axis=1)
            ax.plot(c[:, 0], c[:, 1], "c.", ms=1.5,
                    label=f"beyond locking {lock:.1f} deg ({beyond.mean() * 100:.1f}%)")
            ax.legend(loc="upper right", fontsize=7)
        ax.set_title(f"shear angle (locking {lock:.1f} deg)")
    else:
        ax.set_title("shear angle (no locking law)")
    ax.set_aspect("equal")
    ax.set_xlabel("x (mm)")
    ax.set_ylabel("y (mm)")
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=dpi)
    plt.close(fig)
    return str(path)
