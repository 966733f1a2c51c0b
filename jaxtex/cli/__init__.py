"""The ``jaxtex`` command line: one module per subcommand, each with ``register``.

User mistakes (:class:`jaxtex.JaxtexError`) and unreadable files end in one line
``jaxtex: error: ...`` and exit status 2, never a traceback.
"""

from __future__ import annotations

import argparse
import importlib
import sys

# (module, subcommand) pairs; a module registers its parser and sets ``func``.
_SUBCOMMANDS = [
    "samples",
    "homogenize",
    "sensitivity",
    "drape",
    "gradcheck",
    "shear_frame",
    "bias_extension",
    "calibrate",
    "validate",
    "gap",
    "demo",
    "sweep",
    "ensemble",
    "study",
    "optimize",
]


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="jaxtex",
        description="Differentiable multiscale simulation of woven fabrics for forming.",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in _SUBCOMMANDS:
        try:
            mod = importlib.import_module(f"jaxtex.cli.{name}")
        except ModuleNotFoundError as exc:
            if exc.name == f"jaxtex.cli.{name}":
                continue  # subcommand not built yet
            raise
        mod.register(sub)
    from jaxtex.cli._common import one_line_errors

    for p in sub.choices.values():  # a subcommand's own parser reports its errors
        one_line_errors(p)
    return one_line_errors(parser)


def main(argv: list[str] | None = None) -> int:
    from jaxtex.errors import JaxtexError

    parser = build_parser()
    try:
        args, extra = parser.parse_known_args(argv)
        if extra:
            # a subcommand that forwards options to another one (``ensemble`` to
            # ``drape``) sets ``pass_through``; for every other one this is parse_args'
            # own error
            if not getattr(args, "pass_through", False):
                parser.error(f"unrecognized arguments: {' '.join(extra)}")
            args.extra = extra
    except SystemExit as exc:  # --help (0) or an argparse error, already printed (2)
        return int(exc.code or 0)
    if not getattr(args, "func", None):
        parser.print_help()
        return 0
    from jaxtex.parallel import deterministic_blas

    deterministic_blas()  # results independent of the thread count
    try:
        return int(args.func(args) or 0)
    except JaxtexError as exc:
        print(f"jaxtex: error: {exc}", file=sys.stderr)
        return 2
    except (FileNotFoundError, IsADirectoryError, PermissionError) as exc:
        print(f"jaxtex: error: cannot read {exc.filename}: {exc.strerror}", file=sys.stderr)
        return 2
    except BrokenPipeError:
        # output piped into e.g. `head`: nothing left to say
        sys.stderr.close()
        return 0
    except KeyboardInterrupt:
        print("jaxtex: interrupted; results written so far are kept", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
