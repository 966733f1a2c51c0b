"""Helpers shared by the jaxtex subcommands: one-line errors, number parsing, fabric
selection (built-in samples, a user TOML file, overrides), tables and JSON output."""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any, NoReturn, TextIO

import numpy as np

from jaxtex.errors import JaxtexError

# Keys of a sample in fabrics.toml (textile units, as published).
RECORD_KEYS = ("weave", "areal_weight", "titer_warp", "titer_weft", "density_warp",
               "density_weft")
PERTURB_NAMES = ("weave_distance", "yarn_radius", "modulus", "friction")


# ----------------------------------------------------------------------------- errors


def one_line_errors(parser: argparse.ArgumentParser) -> argparse.ArgumentParser:
    """Make argparse's own errors (unknown option, missing value) one line + exit 2."""

    def error(message: str) -> NoReturn:
        print(f"jaxtex: error: {parser.prog}: {message}", file=sys.stderr)
        raise SystemExit(2)

    parser.error = error  # type: ignore[method-assign]
    return parser


def number(name: str, text: Any, *, positive: bool = True, unit: str = "",
           allow_zero: bool = False) -> float:
    """Parse a command-line number; JaxtexError naming the option unless finite and > 0
    (>= 0 with ``allow_zero``; any finite number with ``positive=False``)."""
    u = f" in {unit}" if unit else ""
    want = ("a number >= 0" if allow_zero else "a positive number") if positive else "a number"
    try:
        v = float(text)
    except (TypeError, ValueError):
        raise JaxtexError(f"{name} must be {want}{u}, got {text!r}") from None
    if not math.isfinite(v) or (positive and (v < 0 or (v == 0 and not allow_zero))):
        raise JaxtexError(f"{name} must be {want}{u}, got {text!r}")
    return v


def integer(name: str, text: Any, *, minimum: int = 1) -> int:
    try:
        v = int(str(text))
    except ValueError:
        raise JaxtexError(f"{name} must be an integer >= {minimum}, got {text!r}") from None
    if v < minimum:
        raise JaxtexError(f"{name} must be an integer >= {minimum}, got {text!r}")
    return v


def writable(option: str, path: str | Path) -> Path:
    """Check before the (slow) computation that ``path`` can be written."""
    path = Path(path)
    parent = path.parent if str(path.parent) else Path(".")
    if path.is_dir():
        raise JaxtexError(f"{option} {str(path)!r} is a directory, expected a file name")
    if not parent.is_dir():
        raise JaxtexError(f"{option} {str(path)!r}: folder {str(parent)!r} does not exist")
    import os

    if not os.access(parent, os.W_OK) or (path.exists() and not os.access(path, os.W_OK)):
        raise JaxtexError(f"{option} {str(path)!r}: no permission to write there")
    return path


def plot_path(option: str, path: str | Path) -> Path:
    """:func:`writable` plus a format matplotlib can write (from the suffix; PNG if none)."""
    from jaxtex.plot.style import new_figure

    path = writable(option, path)
    fmt = path.suffix.lstrip(".").lower() or "png"
    supported = new_figure().canvas.get_supported_filetypes()
    if fmt not in supported:
        raise JaxtexError(f"{option} {str(path)!r}: unsupported image format {fmt!r}, expected "
                          "one of png, pdf, svg")
    return path


# ----------------------------------------------------------------------------- fabrics


def add_fabric_options(p: argparse.ArgumentParser, *, several: bool = True) -> None:
    """--sample/--all/--fabric and the parameter overrides."""
    g = p.add_argument_group("fabric")
    g.add_argument("--sample", action="append", default=[], metavar="NAME",
                   help="built-in sample (A-G, see `jaxtex samples`)"
                   + ("; repeat or comma-separate for several" if several else ""))
    if several:
        g.add_argument("--all", action="store_true", help="all built-in samples")
    g.add_argument("--fabric", metavar="FILE.toml",
                   help="user fabric(s): a TOML file with the keys of a fabrics.toml sample "
                   f"({', '.join(RECORD_KEYS)}; textile units), optionally "
                   f"{', '.join(OPTIONAL_KEYS[1:-1])}; at top level (named after the file) "
                   "or as [samples.NAME] tables")
    o = p.add_argument_group("overrides (applied to every selected fabric)")
    o.add_argument("--weave", metavar="NAME",
                   help="weave: plain|canvas|twill_N_M|satin_1_N[_STEP]")
    o.add_argument("--friction", metavar="X",
                   help="crossover friction parameter (absolute, dimensionless, >= 0; 0 = free "
                   "sliding; default: the value calibrated on sample A)")
    o.add_argument("--perturb", action="append", default=[], metavar="NAME=FACTOR",
                   help=f"scale a parameter by a factor; NAME in {', '.join(PERTURB_NAMES)}")


def _split_names(values: Sequence[str]) -> list[str]:
    out: list[str] = []
    for v in values:
        out += [s.strip() for s in str(v).split(",") if s.strip()]
    return out


def _load_toml(path: str) -> dict[str, Any]:
    try:
        import tomllib
    except ModuleNotFoundError:  # Python 3.10
        import tomli as tomllib  # type: ignore[no-redef]
    p = Path(path)
    if not p.is_file():
        raise JaxtexError(f"--fabric file {path!r} not found")
    try:
        with p.open("rb") as fh:
            return tomllib.load(fh)
    except tomllib.TOMLDecodeError as exc:
        raise JaxtexError(f"--fabric file {path!r} is not valid TOML: {exc}") from None
    except OSError as exc:
        raise JaxtexError(f"--fabric file {path!r} cannot be read: {exc.strerror}") from None


def user_records(path: str) -> dict[str, dict[str, Any]]:
    """name -> record from a user TOML file ([samples.NAME] tables or one top-level fabric)."""
    data = _load_toml(path)
    if isinstance(data.get("samples"), dict):
        recs = data["samples"]
        bad = [k for k, v in recs.items() if not isinstance(v, dict)]
        if bad:
            raise JaxtexError(f"--fabric file {path!r}: samples.{bad[0]} must be a table")
    else:
        recs = {Path(path).stem: data}
    if not recs:
        raise JaxtexError(f"--fabric file {path!r} defines no fabric")
    for name, rec in recs.items():
        missing = [k for k in RECORD_KEYS if k not in rec]
        if missing:
            raise JaxtexError(f"--fabric file {path!r}, fabric {name!r}: missing key "
                              f"{missing[0]!r} (expected {', '.join(RECORD_KEYS)})")
    return {str(k): dict(v) for k, v in recs.items()}


OPTIONAL_KEYS = ("name", "slope_warp_cN_per_tex", "slope_weft_cN_per_tex", "friction",
                 "yarn_width_warp_mm", "yarn_width_weft_mm", "thickness_mm")


def fabric_from_record(name: str, record: dict[str, Any]) -> Any:
    """A FabricSpec from a user record with the keys of a fabrics.toml sample (textile
    units), built like the presets: roving slope from fabrics.toml's table unless
    ``slope_*_cN_per_tex`` is given, the calibrated unit-cell constants, optional
    ``friction`` and measured yarn widths ``yarn_width_*_mm``."""
    from jaxtex.fabric.presets import roving_slope_cN_per_tex
    from jaxtex.fabric.spec import FabricSpec, YarnSpec, load_calibration

    unknown = [k for k in record if k not in RECORD_KEYS + OPTIONAL_KEYS]
    if unknown:
        raise JaxtexError(f"fabric {name!r}: unknown key {unknown[0]!r}; expected "
                          f"{', '.join(RECORD_KEYS + OPTIONAL_KEYS[1:])}")
    yarns = {}
    for side in ("warp", "weft"):
        titer = number(f"fabric {name!r}: titer_{side}", record[f"titer_{side}"], unit="tex")
        dens = number(f"fabric {name!r}: density_{side}", record[f"density_{side}"],
                      unit="1/cm")
        slope_key = f"slope_{side}_cN_per_tex"
        slope = (number(f"fabric {name!r}: {slope_key}", record[slope_key])
                 if slope_key in record else roving_slope_cN_per_tex(titer))
        width_key = f"yarn_width_{side}_mm"
        width = (number(f"fabric {name!r}: {width_key}", record[width_key])
                 if width_key in record else None)
        yarns[side] = YarnSpec.from_textile(titer_tex=titer, density_per_cm=dens,
                                            slope_cN_per_tex=slope, width_mm=width)
    number(f"fabric {name!r}: areal_weight", record["areal_weight"], unit="g/m^2")
    kw = dict(load_calibration())
    if "friction" in record:
        kw["friction"] = number(f"fabric {name!r}: friction", record["friction"],
                                allow_zero=True)
    weave = record["weave"]
    if not isinstance(weave, str):
        raise JaxtexError(f"fabric {name!r}: weave must be a name such as plain, twill_2_2, "
                          f"satin_1_7, got {weave!r}")
    return FabricSpec(weave=weave, warp=yarns["warp"], weft=yarns["weft"], **kw)


def _apply_overrides(fabric: Any, args: argparse.Namespace) -> Any:
    import dataclasses

    from jaxtex.fabric import weave_from_name
    from jaxtex.unitcell import perturb

    if getattr(args, "weave", None):
        weave_from_name(args.weave)  # one-line error naming the bad weave
        fabric = dataclasses.replace(fabric, weave=args.weave)
    if getattr(args, "friction", None) is not None:
        fabric = dataclasses.replace(fabric, friction=number("--friction", args.friction,
                                                             allow_zero=True))
    for item in getattr(args, "perturb", []) or []:
        name, sep, factor = str(item).partition("=")
        name = name.strip()
        if not sep or name not in PERTURB_NAMES:
            raise JaxtexError(f"--perturb must be NAME=FACTOR with NAME in "
                              f"{', '.join(PERTURB_NAMES)}, got {item!r}")
        fabric = perturb(fabric, name, number(f"--perturb {name}", factor))
    return fabric


BUILTIN = "__builtin__"  # marks a record that came from --sample (use the preset)


def selected_records(args: argparse.Namespace) -> dict[str, dict[str, Any]]:
    """name -> textile-unit record of every fabric the options select (before overrides)."""
    from jaxtex.fabric import sample_names, sample_record

    known = list(sample_names())
    names = _split_names(args.sample)
    if getattr(args, "all", False):
        names = known + [n for n in names if n not in known]
    recs: dict[str, dict[str, Any]] = {}
    for n in names:
        match = next((k for k in known if k.lower() == n.lower()), None)
        if match is None:
            raise JaxtexError(f"--sample {n!r} is not a built-in sample; expected one of "
                              f"{', '.join(known)}")
        r = sample_record(match)
        recs[match] = {"weave": r["weave"], "areal_weight": r["areal_weight_g_per_m2"],
                       BUILTIN: True}
    if getattr(args, "fabric", None):
        for k, v in user_records(args.fabric).items():
            recs[k if k not in recs else f"{k} ({Path(args.fabric).name})"] = v
    if not recs:
        raise JaxtexError("no fabric selected: give --sample NAME"
                          + (", --all" if hasattr(args, "all") else "") + " or --fabric FILE")
    return recs


def select_fabrics(args: argparse.Namespace) -> dict[str, tuple[Any, dict[str, Any]]]:
    """name -> (FabricSpec with overrides applied, its textile record)."""
    from jaxtex.fabric import preset, sample_names

    known = set(sample_names())
    out = {}
    for name, rec in selected_records(args).items():
        builtin = bool(rec.pop(BUILTIN, False)) and name in known
        base = preset(name) if builtin else fabric_from_record(name, rec)
        out[name] = (_apply_overrides(base, args), rec)
    return out


def areal_density_kg_per_m2(record: dict[str, Any]) -> float:
    from jaxtex.units import G_PER_M2_TO_KG_PER_M2

    return number("areal_weight", record["areal_weight"], unit="g/m^2") * G_PER_M2_TO_KG_PER_M2


# ----------------------------------------------------------------------------- output


def fmt(x: Any, digits: int = 4) -> str:
    if isinstance(x, str):
        return x
    if x is None:
        return "-"
    if isinstance(x, (int, np.integer)) and not isinstance(x, bool):
        return str(x)
    v = float(x)
    if v == 0.0:
        return "0"
    if 1e-3 <= abs(v) < 1e4:
        return f"{v:.{digits}g}"
    return f"{v:.{digits - 1}e}"


def print_table(headers: Sequence[str], rows: Sequence[Sequence[Any]], *,
                out: TextIO | None = None, align_left: int = 1) -> None:
    """Plain-text table, the first ``align_left`` columns left-aligned, numbers right."""
    out = out or sys.stdout
    cells = [[fmt(c) for c in r] for r in rows]
    widths = [max(len(str(h)), *(len(r[i]) for r in cells)) if cells else len(str(h))
              for i, h in enumerate(headers)]

    def line(vals: Sequence[str]) -> str:
        return "  ".join(v.ljust(w) if i < align_left else v.rjust(w)
                         for i, (v, w) in enumerate(zip(vals, widths, strict=True))).rstrip()

    print(line([str(h) for h in headers]), file=out)
    print("  ".join("-" * w for w in widths), file=out)
    for r in cells:
        print(line(r), file=out)


def jsonable(x: Any) -> Any:
    if isinstance(x, dict):
        return {str(k): jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [jsonable(v) for v in x]
    if hasattr(x, "tolist") and not isinstance(x, (str, bytes)):
        return jsonable(x.tolist())
    if isinstance(x, float) and not math.isfinite(x):
        return None
    return x


def print_json(obj: Any, out: TextIO | None = None) -> None:
    print(json.dumps(jsonable(obj), indent=2), file=out or sys.stdout)
