"""The ``vfs`` command line.

Subcommands live in their own modules, each exposing ``register(subparsers)``. Only the module of
the command being run is imported (start-up stays fast); ``vfs --help`` imports them all. User
errors (:class:`~bearing_model.errors.VFSError` and ``OSError``) become one line on stderr and
exit status 2, without a traceback.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

from .errors import VFSError

#: command name -> module that registers it, in help order.
COMMANDS = {
    "simulate": "bearing_model.cli_simulate",
    "presets": "bearing_model.cli_simulate",
    "analyze": "bearing_model.cli_analyze",
    "design": "bearing_model.cli_design",
    "rig-sim": "rig_bridge.cli",
    "replay": "rig_bridge.cli",
    "calibrate": "bearing_model.cli_calibrate",
    "report": "bearing_model.cli_calibrate",
    "study": "bearing_model.cli_study",
}
#: kept for compatibility: the modules that contribute subcommands.
COMMAND_MODULES = tuple(dict.fromkeys(COMMANDS.values()))


def build_parser(modules: Sequence[str] = COMMAND_MODULES) -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="vfs",
        description="Variable Friction System bearings: simulate, analyse, design, test, calibrate."
        " SI units (m, N, s, kg); vertical load positive in compression.",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in dict.fromkeys(modules):
        try:
            module = importlib.import_module(name)
        except ModuleNotFoundError as exc:  # pragma: no cover - optional parts
            if exc.name and name.startswith(exc.name):
                continue
            raise
        module.register(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    first = next((a for a in argv if not a.startswith("-")), None)
    modules = (COMMANDS[first],) if first in COMMANDS else COMMAND_MODULES
    parser = build_parser(modules)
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
