"""Shear-frame force-travel curves: the ``shear.csv`` format.

``shear.csv`` (spec/measurement-case.md): comma-separated, header line exactly
``displacement_m,force_N`` (crosshead travel of the frame from its square position in m,
measured force in N), numeric, finite, displacement monotonic (non-decreasing), at least
5 data rows. Rows with an equal displacement are merged (forces averaged) so that the
curve is a function of travel; a decreasing displacement is an error. Every violation is a
one-line :class:`~jaxtex.errors.JaxtexError` naming the file and the line (1-based,
the header is line 1).

Also here: the Cao et al. 2008 picture-frame benchmark band shipped in ``jaxtex/data``
(normalised shear force, converted from the file's N/mm to N/m on reading) and
:func:`read_case_curve`, the measured curve of a ``test = "shear_frame"`` case. The
``case.toml`` itself has one reader, :func:`jaxtex.io.case.read_case`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np

from jaxtex.errors import JaxtexError
from jaxtex.io.case import MeasurementCase

HEADER = ("displacement_m", "force_N")
MIN_POINTS = 5


@dataclass(frozen=True)
class ShearCurve:
    """A measured (or simulated) shear-frame curve: travel (m) and force (N), host arrays."""

    displacement_m: np.ndarray
    force_N: np.ndarray
    source: str = ""

    def __len__(self) -> int:
        return int(self.displacement_m.shape[0])


def _float(text: str, where: str, name: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise JaxtexError(f"{where}: {name} {text.strip()!r} is not a number") from None
    if not math.isfinite(v):
        raise JaxtexError(f"{where}: {name} is {text.strip()!r}, expected a finite number")
    return v


def parse_shear_csv(text: str, source: str = "shear.csv") -> ShearCurve:
    """Parse and validate the text of a ``shear.csv`` (see the module docstring)."""
    lines = text.splitlines()
    # skip a UTF-8 BOM and blank lines before the header
    first = 0
    while first < len(lines) and not lines[first].strip():
        first += 1
    if first == len(lines):
        raise JaxtexError(f"{source}: empty file, expected header 'displacement_m,force_N'")
    header = tuple(c.strip() for c in lines[first].lstrip("\ufeff").split(","))
    if header != HEADER:
        raise JaxtexError(
            f"{source} line {first + 1}: header is {','.join(header)!r}, "
            f"expected 'displacement_m,force_N'"
        )
    d: list[float] = []
    f: list[float] = []
    rows: list[int] = []
    for i in range(first + 1, len(lines)):
        line = lines[i].strip()
        if not line:
            continue
        where = f"{source} line {i + 1}"
        cells = line.split(",")
        if len(cells) != 2:
            raise JaxtexError(f"{where}: {len(cells)} columns, expected 2 (displacement_m,force_N)")
        di = _float(cells[0], where, "displacement_m")
        fi = _float(cells[1], where, "force_N")
        if d and di < d[-1]:
            raise JaxtexError(
                f"{where}: displacement_m {di:g} is below the previous row's {d[-1]:g}, "
                f"expected monotonic (non-decreasing) travel"
            )
        d.append(di)
        f.append(fi)
        rows.append(i + 1)
    if len(d) < MIN_POINTS:
        raise JaxtexError(f"{source}: {len(d)} data rows, expected at least {MIN_POINTS}")
    da = np.asarray(d)
    fa = np.asarray(f)
    # merge equal travels (a stalled crosshead) so the curve is a function of travel
    uniq, inv = np.unique(da, return_inverse=True)
    if uniq.shape[0] != da.shape[0]:
        fa = np.bincount(inv, weights=fa) / np.bincount(inv)
        da = uniq
        if da.shape[0] < MIN_POINTS:
            raise JaxtexError(
                f"{source}: {da.shape[0]} distinct displacements, expected at least {MIN_POINTS}"
            )
    return ShearCurve(da, fa, source)


def read_shear_csv(path: str | Path) -> ShearCurve:
    """Read and validate a ``shear.csv`` file (one-line :class:`JaxtexError` on bad input)."""
    p = Path(path)
    if not p.is_file():
        raise JaxtexError(f"shear curve {str(p)!r} does not exist or is not a file")
    try:
        text = p.read_text(encoding="utf-8")
    except UnicodeDecodeError:
        raise JaxtexError(f"{p}: not a UTF-8 text file, expected a CSV") from None
    return parse_shear_csv(text, str(p))


def write_shear_csv(path: str | Path, displacement_m, force_N) -> Path:
    """Write a curve with the ``shear.csv`` header (same format the reader accepts)."""
    d = np.asarray(displacement_m, dtype=float).ravel()
    f = np.asarray(force_N, dtype=float).ravel()
    if d.shape != f.shape:
        raise JaxtexError(f"displacement ({d.shape[0]}) and force ({f.shape[0]}) lengths differ")
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    with p.open("w", encoding="utf-8") as fh:
        fh.write(",".join(HEADER) + "\n")
        for a, b in zip(d, f, strict=True):
            fh.write(f"{a:.9g},{b:.9g}\n")
    return p


# ---------------------------------------------------------------- Cao 2008 benchmark


@dataclass(frozen=True)
class Cao2008Band:
    """Cao et al. 2008, Fig. 28: normalised shear force of the plain Twintex, in N/m."""

    gamma_deg: np.ndarray
    low_N_per_m: np.ndarray
    median_N_per_m: np.ndarray
    high_N_per_m: np.ndarray


def read_cao2008_band() -> Cao2008Band:
    """The inter-laboratory picture-frame band shipped in ``jaxtex/data`` (N/mm -> N/m)."""
    text = resources.files("jaxtex.data").joinpath("cao2008_picture_frame_plain.csv").read_text()
    rows = [ln for ln in text.splitlines() if ln.strip() and not ln.startswith("#")]
    assert rows[0].split(",")[0] == "gamma_deg", rows[0]
    a = np.array([[float(c) for c in r.split(",")] for r in rows[1:]])
    n_per_mm_to_n_per_m = 1e3
    return Cao2008Band(a[:, 0], a[:, 1] * n_per_mm_to_n_per_m, a[:, 2] * n_per_mm_to_n_per_m,
                       a[:, 3] * n_per_mm_to_n_per_m)


# ---------------------------------------------------------------- measurement case


def read_case_curve(case: MeasurementCase) -> ShearCurve:
    """The measured ``shear.csv`` of a shear-frame case read by :func:`jaxtex.io.case.read_case`.

    ``case.test`` must be "shear_frame" and its ``[measurement] curve`` file must exist
    (one-line JaxtexError naming the case file and the key otherwise); the CSV is then
    validated by :func:`read_shear_csv` (errors name the CSV file and its line).
    """
    if case.test != "shear_frame" or case.curve is None:
        raise JaxtexError(f"{case.path}: test: expected \"shear_frame\" (a case with a "
                          f"[measurement] curve), got {case.test!r}")
    if not Path(case.curve).is_file():
        raise JaxtexError(f"{case.path}: [measurement] curve: file {case.curve} does not exist")
    return read_shear_csv(case.curve)
