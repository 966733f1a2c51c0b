"""Sensitivity figure: one panel per parameter, the four A entries against the change.

x axis: relative change of the parameter in % (factor - 1); y axis: a1111, a2222,
a1212, a1122 in N/m, logarithmic (the entries span orders of magnitude). An entry
that is not positive everywhere (a1122 can change sign) is drawn as |a| with a
dashed line and says so in the legend.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import matplotlib
import numpy as np
from matplotlib.figure import Figure

from jaxtex.plot import style

_ENTRY_LABELS = {"a1111": "$a_{1111}$", "a2222": "$a_{2222}$", "a1212": "$a_{1212}$",
                 "a1122": "$a_{1122}$"}


def sensitivity_curves(study: dict[str, Any]) -> dict[str, dict[str, tuple[np.ndarray,
                                                                              np.ndarray]]]:
    """The data behind the figure: parameter -> entry -> (change in %, value in N/m)."""
    x = (np.asarray(study["factors"], dtype=float) - 1.0) * 100.0
    return {p: {k.removesuffix("_N_per_m"): (x, np.asarray(v, dtype=float))
                for k, v in entries.items()}
            for p, entries in study["parameters"].items()}


def plot_sensitivity(study: dict[str, Any], path: str | Path | None = None, *,
                     title: str | None = None, log: bool = True) -> Figure:
    """2x2 panels (one per parameter) of the study from
    :func:`optimize.sensitivity.sensitivity_study`; written to ``path`` when given."""
    labels = study.get("labels", {})
    curves = sensitivity_curves(study)
    n = len(curves)
    ncols = 2 if n > 1 else 1
    nrows = (n + ncols - 1) // ncols
    with matplotlib.rc_context(style.RC):
        fig = style.new_figure(4.0 * ncols, 3.2 * nrows + 0.4)
        axes = fig.subplots(nrows, ncols, squeeze=False, sharey=True)
        for ax in axes.flat[n:]:
            ax.set_visible(False)
        for ax, (param, entries) in zip(axes.flat, curves.items(), strict=False):
            for i, (entry, (x, y)) in enumerate(entries.items()):
                label = _ENTRY_LABELS.get(entry, entry)
                # a2222 often coincides with a1111 (balanced fabrics): dotted, hollow
                # markers, so both stay visible
                ls, mfc = (":", "none") if entry == "a2222" else ("-", None)
                if log and np.any(y <= 0):
                    y, ls, label = np.abs(y), "--", f"|{label}|"
                ax.plot(x, y, ls, marker="o", ms=3 if mfc is None else 5, mfc=mfc,
                        color=style.color(i), label=label)
            if log:
                ax.set_yscale("log")
            ax.axvline(0.0, color="0.6", lw=0.8)
            ax.set_title(labels.get(param, param.replace("_", " ")))
            ax.set_xlabel("change of parameter [%]")
            ax.grid(True, which="both", alpha=0.3)
        for ax in axes[:, 0]:
            ax.set_ylabel("stiffness [N/m]")
        axes.flat[0].legend(loc="best")
        fig.suptitle(title or "Sensitivity of the homogenised membrane stiffness")
        if path is not None:
            style.save(fig, path)
    return fig
