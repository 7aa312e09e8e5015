"""The ``vfs`` command line.

Subcommands live in their own modules, each exposing ``register(subparsers)``; a module that is not
installed yet is skipped. User errors (:class:`~bearing_model.errors.VFSError` and friends) become
one line on stderr and exit status 2, without a traceback.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

from .errors import VFSError

#: Modules that contribute subcommands, in help order.
COMMAND_MODULES = (
    "bearing_model.cli_simulate",
    "bearing_model.cli_analyze",
    "bearing_model.cli_design",
    "rig_bridge.cli",
    "bearing_model.cli_calibrate",
    "bearing_model.cli_study",
)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="vfs",
        description="Variable Friction System bearings: simulate, analyse, design, test, calibrate."
        " SI units (m, N, s, kg); vertical load positive in compression.",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMAND_MODULES:
        try:
            module = importlib.import_module(name)
        except ModuleNotFoundError as exc:  # pragma: no cover - optional parts
            if exc.name and name.startswith(exc.name):
                continue
            raise
        module.register(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help(sys.stderr)
        return 2
    try:
        rc = args.func(args)
    except (VFSError, OSError) as exc:
        msg = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        print(f"vfs {args.command}: error: {msg}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"vfs {args.command}: interrupted", file=sys.stderr)
        return 130
    return int(rc or 0)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
