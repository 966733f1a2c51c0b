"""The one reader of a measurement case's ``case.toml`` (spec/measurement-case.md), exactly.

:func:`read_case` returns a :class:`MeasurementCase`; any malformed case raises
:class:`jaxtex.errors.JaxtexError` with one line that names the file, the key
(``[table] key``) and what was expected. Required keys never get a silent default. For
both tests (``drape`` and ``shear_frame``) these are required:

* top level: ``name`` (text), ``test`` ("drape" | "shear_frame");
* ``[fabric]``: ``a1111``, ``a2222``, ``a1212`` (N/m, > 0), ``a1122`` (N/m, with
  a1122^2 < a1111 a2222), ``bending`` = [d11, d22] (N*m, > 0), ``areal_density``
  (kg/m^2, > 0). The only way to leave one out is the optional ``preset`` = a built-in
  sample name ("A".."G"): every *missing* [fabric] value is then taken from that sample
  (A and D homogenised by :mod:`jaxtex.unitcell`, areal density from the yarns' titer and
  count); given values always win. The preset name is checked even when nothing is
  missing;
* ``[specimen]``: ``side`` (m, > 0), ``cut_angle_deg`` (deg). The spec marks only
  ``[mold]`` ("drape only") and ``[frame]`` ("shear_frame only") as test-specific, so
  ``[specimen]`` is read as required for a shear-frame case too (strict reading of an
  ambiguity: its comments speak of the mould axis, but the table is not marked optional);

and per test:

* drape: ``[mold]`` ``type`` = "punch_die", ``punch_radius``, ``die_radius``
  (> punch_radius), ``die_fillet``, ``stroke`` (m, > 0); ``[mold] blank_holder_pressure``
  is the one optional key the spec names (Pa, >= 0; absent means 0 = no holder);
  ``[measurement] scan`` (a PLY file, relative to the case folder); ``[frame]`` rejected;
* shear_frame: ``[frame]`` ``side`` and ``fabric_side`` (m, > 0), both required (no
  default of the fabric side to the frame side: the spec lists both without "optional"),
  with ``fabric_side <= side`` (a clamped specimen cannot be larger than the pin-to-pin
  frame); ``[measurement] curve`` (a shear.csv, relative to the case folder); ``[mold]``
  rejected. The curve itself is read by :func:`jaxtex.io.curve.read_case_curve`.

Optional for both tests: ``[process]`` ``gravity`` (m/s^2, >= 0) and ``tool_friction``
(Coulomb coefficient, >= 0), the nominal process the case states; an absent key or
table means 0 (the preprint's model).

Unknown keys are rejected (they are most often typos of a required key), including the
other test's ``[measurement]`` key.
"""

from __future__ import annotations

import dataclasses
import math
import os
import sys

from jaxtex.errors import JaxtexError
from jaxtex.sheet.handover import fabric_areal_density  # noqa: F401 (re-export)

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib


@dataclasses.dataclass(frozen=True)
class FabricEntries:
    """Effective sheet properties of a case (SI): A entries N/m, bending N*m, kg/m^2."""

    a1111: float
    a2222: float
    a1212: float
    a1122: float
    d11: float
    d22: float
    areal_density: float
    preset: str | None = None
    from_preset: tuple = ()

    def as_dict(self) -> dict:
        return {"a1111": self.a1111, "a2222": self.a2222, "a1212": self.a1212,
                "a1122": self.a1122, "d11": self.d11, "d22": self.d22,
                "areal_density": self.areal_density}


@dataclasses.dataclass(frozen=True)
class PunchDieSpec:
    """The [mold] table of a drape case (m, Pa)."""

    type: str
    punch_radius: float
    die_radius: float
    die_fillet: float
    stroke: float
    blank_holder_pressure: float = 0.0


@dataclasses.dataclass(frozen=True)
class FrameSpec:
    """The [frame] table of a shear-frame case (m)."""

    side: float
    fabric_side: float


@dataclasses.dataclass(frozen=True)
class ProcessSpec:
    """The optional [process] table: the nominal process of the test (absent = 0)."""

    gravity: float = 0.0
    tool_friction: float = 0.0
    given: tuple = ()  # the keys the case states (the others are the spec's 0)


@dataclasses.dataclass(frozen=True)
class MeasurementCase:
    """A parsed ``case.toml``; file paths are resolved against the case folder."""

    path: str
    name: str
    test: str
    fabric: FabricEntries
    side: float
    cut_angle_deg: float
    mold: PunchDieSpec | None = None
    frame: FrameSpec | None = None
    scan: str | None = None
    curve: str | None = None
    process: ProcessSpec = dataclasses.field(default_factory=lambda: ProcessSpec())

    @property
    def folder(self) -> str:
        return os.path.dirname(os.path.abspath(self.path))


_TOP = {"name", "test", "fabric", "specimen", "mold", "frame", "measurement", "process"}
_PROCESS = {"gravity": "m/s^2", "tool_friction": "(Coulomb coefficient)"}
_FABRIC = {"a1111": "N/m", "a2222": "N/m", "a1212": "N/m", "a1122": "N/m",
           "bending": "N*m", "areal_density": "kg/m^2"}
_SPECIMEN = {"side": "m", "cut_angle_deg": "deg"}
_MOLD = {"type": "", "punch_radius": "m", "die_radius": "m", "die_fillet": "m",
         "stroke": "m"}
_MOLD_OPT = {"blank_holder_pressure": "Pa"}
_FRAME = {"side": "m", "fabric_side": "m"}


class _Ctx:
    def __init__(self, path):
        self.path = path

    def err(self, where: str, msg: str) -> JaxtexError:
        return JaxtexError(f"{self.path}: {where}: {msg}")

    def table(self, data, key, required=True):
        if key not in data:
            if required:
                raise self.err(f"[{key}]", "missing required table")
            return None
        v = data[key]
        if not isinstance(v, dict):
            raise self.err(f"[{key}]", f"expected a table, got {type(v).__name__}")
        return v

    def number(self, tbl, tname, key, unit, *, positive=True, allow_zero=False):
        where = f"[{tname}] {key}" if tname else key
        if key not in tbl:
            raise self.err(where, f"missing required key (expected a number in {unit})")
        v = tbl[key]
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise self.err(where, f"expected a number in {unit}, got {v!r}")
        v = float(v)
        if not math.isfinite(v):
            raise self.err(where, f"expected a finite number in {unit}, got {v!r}")
        if positive and not (v > 0 or (allow_zero and v == 0)):
            kind = ">= 0" if allow_zero else "> 0"
            raise self.err(where, f"expected a number {kind} in {unit}, got {v!r}")
        return v

    def string(self, tbl, tname, key, choices=None):
        where = f"[{tname}] {key}" if tname else key
        if key not in tbl:
            exp = f"one of {choices}" if choices else "a string"
            raise self.err(where, f"missing required key (expected {exp})")
        v = tbl[key]
        if not isinstance(v, str):
            raise self.err(where, f"expected a string, got {v!r}")
        if choices and v not in choices:
            raise self.err(where, f"expected one of {choices}, got {v!r}")
        return v

    def unknown(self, tbl, tname, allowed):
        for k in tbl:
            if k not in allowed:
                where = f"[{tname}] {k}" if tname else k
                raise self.err(where, f"unknown key (expected one of {sorted(allowed)})")


def preset_fabric_values(name: str) -> dict:
    """[fabric] values of a built-in sample: homogenised A, D entries and areal density.

    Uses :func:`jaxtex.fabric.preset` and :func:`jaxtex.unitcell.homogenize`.
    """
    try:
        from jaxtex.fabric import preset
        from jaxtex.unitcell import homogenize, homogenized_dict
    except ImportError as exc:  # pragma: no cover - depends on the build state
        raise JaxtexError(f"preset {name!r} needs jaxtex.fabric/jaxtex.unitcell ({exc})") from None
    spec = preset(name)
    h = homogenized_dict(homogenize(spec))
    return {
        "a1111": float(h["a1111_N_per_m"]), "a2222": float(h["a2222_N_per_m"]),
        "a1212": float(h["a1212_N_per_m"]), "a1122": float(h["a1122_N_per_m"]),
        "bending": [float(h["d11_N_m"]), float(h["d22_N_m"])],
        "areal_density": float(fabric_areal_density(spec)),
    }


def _check_preset_name(c: _Ctx, name: str) -> None:
    try:
        from jaxtex.fabric import sample_names
    except ImportError as exc:  # pragma: no cover - depends on the build state
        raise c.err("[fabric] preset", f"cannot check preset {name!r} ({exc})") from None
    names = list(sample_names())
    if name not in names:
        raise c.err("[fabric] preset", f"expected a built-in sample name, one of {names}, "
                    f"got {name!r}")


def read_case(path, *, check_files: bool = False) -> MeasurementCase:
    """Parse ``case.toml`` at ``path`` (a file, or a folder holding case.toml).

    ``check_files``: also require the [measurement] file to exist. Raises JaxtexError.
    """
    path = os.fspath(path)
    if os.path.isdir(path):
        path = os.path.join(path, "case.toml")
    c = _Ctx(path)
    try:
        with open(path, "rb") as fh:
            data = tomllib.load(fh)
    except FileNotFoundError:
        raise JaxtexError(f"{path}: no such case file") from None
    except tomllib.TOMLDecodeError as exc:
        raise JaxtexError(f"{path}: not valid TOML: {exc}") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise JaxtexError(f"{path}: cannot read the case file ({exc})") from None
    c.unknown(data, "", _TOP)
    name = c.string(data, "", "name")
    test = c.string(data, "", "test", ["drape", "shear_frame"])

    fab = dict(c.table(data, "fabric"))
    c.unknown(fab, "fabric", set(_FABRIC) | {"preset"})
    preset = None
    filled: list[str] = []
    if "preset" in fab:
        preset = c.string(fab, "fabric", "preset")
        _check_preset_name(c, preset)
        missing = [k for k in _FABRIC if k not in fab]
        if missing:
            try:
                vals = preset_fabric_values(preset)
            except JaxtexError as exc:
                raise c.err("[fabric] preset", f"cannot use preset {preset!r}: {exc}") from None
            for k in missing:
                fab[k] = vals[k]
                filled.append(k)
    a1111 = c.number(fab, "fabric", "a1111", "N/m")
    a2222 = c.number(fab, "fabric", "a2222", "N/m")
    a1212 = c.number(fab, "fabric", "a1212", "N/m")
    a1122 = c.number(fab, "fabric", "a1122", "N/m", positive=False)
    if a1122 * a1122 >= a1111 * a2222:
        raise c.err("[fabric] a1122", f"expected |a1122| < sqrt(a1111*a2222) = "
                    f"{math.sqrt(a1111 * a2222):.6g} N/m (positive definite A), got {a1122!r}")
    if "bending" not in fab:
        raise c.err("[fabric] bending", "missing required key (expected [d11, d22] in N*m)")
    b = fab["bending"]
    if (not isinstance(b, list) or len(b) != 2
            or any(isinstance(v, bool) or not isinstance(v, (int, float)) for v in b)):
        raise c.err("[fabric] bending", f"expected a list of two numbers [d11, d22] in N*m, "
                    f"got {b!r}")
    if not all(math.isfinite(float(v)) and float(v) > 0 for v in b):
        raise c.err("[fabric] bending", f"expected two positive numbers in N*m, got {b!r}")
    rho = c.number(fab, "fabric", "areal_density", "kg/m^2")
    fabric = FabricEntries(a1111, a2222, a1212, a1122, float(b[0]), float(b[1]), rho,
                           preset=preset, from_preset=tuple(filled))

    spec = c.table(data, "specimen")
    c.unknown(spec, "specimen", set(_SPECIMEN))
    side = c.number(spec, "specimen", "side", "m")
    cut = c.number(spec, "specimen", "cut_angle_deg", "deg", positive=False)

    process = ProcessSpec()
    if "process" in data:
        pr = c.table(data, "process")
        c.unknown(pr, "process", set(_PROCESS))
        process = ProcessSpec(*(c.number(pr, "process", k, u, allow_zero=True)
                                if k in pr else 0.0 for k, u in _PROCESS.items()),
                              given=tuple(k for k in _PROCESS if k in pr))

    meas = c.table(data, "measurement")
    mold = frame = scan = curve = None
    folder = os.path.dirname(os.path.abspath(path))
    if test == "drape":
        if "frame" in data:
            raise c.err("[frame]", "only for test = \"shear_frame\"; this case is a drape")
        m = c.table(data, "mold")
        c.unknown(m, "mold", set(_MOLD) | set(_MOLD_OPT))
        mtype = c.string(m, "mold", "type", ["punch_die"])
        rp = c.number(m, "mold", "punch_radius", "m")
        rd = c.number(m, "mold", "die_radius", "m")
        if not rd > rp:
            raise c.err("[mold] die_radius", f"expected more than punch_radius = {rp!r} m "
                        f"(a positive clearance), got {rd!r}")
        rf = c.number(m, "mold", "die_fillet", "m")
        st = c.number(m, "mold", "stroke", "m")
        bhp = 0.0
        if "blank_holder_pressure" in m:
            bhp = c.number(m, "mold", "blank_holder_pressure", "Pa", allow_zero=True)
        mold = PunchDieSpec(mtype, rp, rd, rf, st, bhp)
        c.unknown(meas, "measurement", {"scan"})
        scan = os.path.join(folder, c.string(meas, "measurement", "scan"))
        if check_files and not os.path.isfile(scan):
            raise c.err("[measurement] scan", f"file {scan} does not exist")
    else:
        if "mold" in data:
            raise c.err("[mold]", "only for test = \"drape\"; this case is a shear_frame")
        f = c.table(data, "frame")
        c.unknown(f, "frame", set(_FRAME))
        frame = FrameSpec(c.number(f, "frame", "side", "m"),
                          c.number(f, "frame", "fabric_side", "m"))
        if frame.fabric_side > frame.side * (1 + 1e-9):
            raise c.err("[frame] fabric_side", f"expected at most the frame side "
                        f"{frame.side!r} m (the clamped specimen), got {frame.fabric_side!r}")
        c.unknown(meas, "measurement", {"curve"})
        curve = os.path.join(folder, c.string(meas, "measurement", "curve"))
        if check_files and not os.path.isfile(curve):
            raise c.err("[measurement] curve", f"file {curve} does not exist")
    return MeasurementCase(path=path, name=name, test=test, fabric=fabric, side=side,
                           cut_angle_deg=cut, mold=mold, frame=frame, scan=scan, curve=curve,
                           process=process)
