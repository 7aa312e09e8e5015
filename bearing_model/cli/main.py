"""The ``vfs`` command line: one parser whose commands are found through an entry-point group.

A command module exposes ``register(subparsers)`` and adds one or more subcommands. Distributions
name their command modules in the entry-point group ``vfs.commands`` (python-can finds its bus
backends the same way, through ``can.interface``)::

    [project.entry-points."vfs.commands"]
    simulate = "bearing_model.cli.simulate"

- Only the module of the command being run is imported (start-up stays fast); ``vfs --help``
  imports them all and lists them by the modules' ``ORDER`` (an int; without it, after the
  others, in the order of the table).
- A command module that needs an optional dependency which is not installed is left out quietly:
  its import fails with ``ModuleNotFoundError`` for a package that is not installed, or it lists
  import names in ``REQUIRES`` (checked without importing them) and the extra that provides them
  in ``EXTRA``. Running such a command prints one line naming what is missing.
- This distribution's table is read from its installed ``entry_points.txt``; the other
  distributions' entry points (importlib.metadata) only for ``vfs --help`` or a command that is
  not ours. Without installed metadata (a source tree on ``sys.path``) the table is read from
  the tree's ``pyproject.toml``; failing that, every module of this package is a command module.
- User errors (:class:`~bearing_model.errors.VFSError` and ``OSError``, and a command line that
  does not parse) become one line on stderr and exit status 2, without a traceback. A closed
  stdout (``vfs presets --show X | head``) ends the command quietly (status 141, as SIGPIPE).
- Every command says on stderr what it wrote and where, ``wrote PATH (what)``
  (:func:`bearing_model.io.wrote`); every (sub)command without subcommands of its own gets
  ``--quiet``/``-q`` here, which silences those lines (``args.quiet``). A command that defines
  ``--quiet`` itself keeps its own.
"""

from __future__ import annotations

import argparse
import contextlib
import functools
import importlib
import importlib.util
import os
import re
import sys
from collections.abc import Sequence
from pathlib import Path
from types import ModuleType
from typing import Any, NoReturn

from ..errors import VFSError

#: the entry-point group of the command modules
GROUP = "vfs.commands"
#: the distribution this package belongs to (its pyproject.toml ``project.name``)
DISTRIBUTION = "vfs-twin"
_PROG = "vfs"
#: help position of a command module without ``ORDER``
_LAST = 100


def _canonical(name: str) -> str:
    return re.sub(r"[-_.]+", "-", name).lower()


def _installed_commands() -> dict[str, str] | None:
    """This distribution's group from its installed ``entry_points.txt``, or ``None`` when it is
    not installed. Read directly: importing importlib.metadata would add ~40 ms to the start-up
    of every command."""
    import configparser

    prefix = DISTRIBUTION.replace("-", "_") + "-"
    for entry in sys.path:
        try:
            names = sorted(os.listdir(entry or "."))
        except OSError:
            continue
        for name in names:
            if name.startswith(prefix) and name.endswith(".dist-info"):
                parser = configparser.ConfigParser(delimiters=("=",), interpolation=None)
                parser.optionxform = str  # type: ignore[assignment,method-assign]
                try:
                    parser.read(os.path.join(entry or ".", name, "entry_points.txt"))
                except configparser.Error:
                    return None
                return dict(parser[GROUP]) if parser.has_section(GROUP) else {}
    return None


def _source_tree_commands() -> dict[str, str]:
    """The group's table in the pyproject.toml of the source tree holding this package."""
    import tomllib

    path = Path(__file__).resolve().parents[2] / "pyproject.toml"
    try:
        with path.open("rb") as fh:
            project = tomllib.load(fh).get("project", {})
    except (OSError, ValueError):
        return {}
    if _canonical(str(project.get("name", ""))) != DISTRIBUTION:
        return {}
    table = project.get("entry-points", {}).get(GROUP, {})
    return {str(k): str(v) for k, v in table.items()}


def _package_commands() -> dict[str, str]:
    """Last resort: every module of this package (but this one) registers commands."""
    import pkgutil

    here = __name__.rpartition(".")[0]
    path = [str(Path(__file__).parent)]
    return {m.name: f"{here}.{m.name}" for m in pkgutil.iter_modules(path)
            if m.name not in ("main", "__main__")}


@functools.cache
def own_commands() -> dict[str, str]:
    """This distribution's commands: command name -> module that registers it (the installed
    entry points, else the source tree's table, else this package's modules)."""
    return _installed_commands() or _source_tree_commands() or _package_commands()


@functools.cache
def commands() -> dict[str, str]:
    """Every command: this distribution's, then those other distributions add to the group."""
    from importlib.metadata import entry_points

    ours = own_commands()
    return {**ours, **{ep.name: ep.value for ep in entry_points(group=GROUP)
                       if ep.name not in ours}}


def command_modules() -> tuple[str, ...]:
    """The modules that contribute commands, in help order."""
    return tuple(dict.fromkeys(commands().values()))


def missing_dependency(exc: ModuleNotFoundError) -> str | None:
    """The top-level package ``exc`` reports missing when it is not installed at all (an optional
    dependency), else ``None`` (a missing module inside an installed package is a bug)."""
    top = (exc.name or "").partition(".")[0]
    return top if top and not _installed(top) else None


def _installed(package: str) -> bool:
    """Whether the top-level ``package`` can be imported (found without importing it)."""
    try:
        return importlib.util.find_spec(package) is not None
    except (ImportError, ValueError):
        return False


def _needs(packages: Sequence[str], extra: str | None) -> str:
    how = (f"pip install '{DISTRIBUTION}[{extra}]'" if extra
           else "install the extra that provides it (README.md, Install)")
    return f"needs {', '.join(packages)}, not installed: {how}"


def _load(module: str) -> tuple[ModuleType | None, str]:
    """The command module, or ``None`` and why it is left out (an optional dependency)."""
    try:
        mod = importlib.import_module(module)
    except ModuleNotFoundError as exc:
        missing = missing_dependency(exc)
        if missing is None:
            raise
        return None, _needs([missing], None)
    absent = [r for r in getattr(mod, "REQUIRES", ()) if not _installed(r)]
    if absent:
        return None, _needs(absent, getattr(mod, "EXTRA", None))
    return mod, ""


_CHOICE = re.compile(r"invalid choice: '([^']*)' \(choose from (.*)\)$")


def did_you_mean(word: str, candidates: Sequence[str]) -> str:
    """``"; did you mean X?"`` for the candidate closest to ``word``
    (:func:`bearing_model.validate.closest_match`, as unknown keys get it), else ``""``."""
    from ..validate import closest_match

    close = closest_match(word, candidates)
    return f"; did you mean {close}?" if close else ""


class _Parser(argparse.ArgumentParser):
    """argparse with the one-line errors of every ``vfs`` error (no usage block), no
    abbreviated options (``--vert`` is not ``--vertical-load``) and a "did you mean" for a
    mistyped command; subcommand parsers are of the same class (argparse's ``parser_class``
    default)."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        kwargs.setdefault("allow_abbrev", False)
        super().__init__(*args, **kwargs)

    def error(self, message: str) -> NoReturn:
        m = _CHOICE.search(message)
        if m:
            message += did_you_mean(m.group(1), re.findall(r"'([^']*)'", m.group(2)))
        self.exit(2, f"{self.prog}: error: {message} (--help: usage)\n")


class _Version(argparse.Action):
    """``vfs --version``: :func:`bearing_model.about.version_text`."""

    def __call__(self, parser: argparse.ArgumentParser, namespace: argparse.Namespace,
                 values: object, option_string: str | None = None) -> None:
        from ..about import version_text

        print(version_text())
        parser.exit(0)


def _unrecognized(leaf: argparse.ArgumentParser, extra: Sequence[str]) -> NoReturn:
    """The error for arguments no parser took, from the subcommand's parser (it names the
    subcommand) with a "did you mean" for a mistyped option."""
    options = [o for o in leaf._option_string_actions if o.startswith("--")]
    word = next((a.split("=", 1)[0] for a in extra if a.startswith("--")), None)
    hint = ""
    if word:  # an abbreviation names its option in full; else the closest spelling
        whole = [o for o in options if o.startswith(word)]
        hint = (f"; did you mean {' or '.join(whole)}? (options are not abbreviated)" if whole
                else did_you_mean(word, options))
    leaf.error(f"unrecognized arguments: {' '.join(extra)}{hint}")


def add_accept_unusual(p: argparse.ArgumentParser) -> None:
    """The option that runs physical inputs outside their plausible range (a load under 1 kN on
    a bearing, a record whose peak is under 0.5 m/s^2: bearing_model.validate)."""
    p.add_argument("--accept-unusual", action="store_true",
                   help="run inputs outside their plausible range (a load of a bearing outside "
                   "1 kN-100 MN, a peak ground acceleration outside 0.5-30 m/s^2, ...: a wrong "
                   "unit is refused with a hint otherwise)")


def _build(modules: Sequence[str]) -> tuple[argparse.ArgumentParser, dict[str, str]]:
    parser = _Parser(
        prog=_PROG,
        description="Variable Friction System bearings: simulate, analyse, design, test, calibrate."
        " SI units (m, N, s, kg); vertical load positive in compression.",
    )
    parser.add_argument("--version", action=_Version, nargs=0,
                        help="print the version, the kernel ABI and whether the compiled "
                        "kernel is loaded, and exit")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    loaded: list[ModuleType] = []
    skipped: dict[str, str] = {}
    for name in dict.fromkeys(modules):
        module, why = _load(name)
        if module is None:
            skipped[name] = why
        else:
            loaded.append(module)
    for module in sorted(loaded, key=lambda m: getattr(m, "ORDER", _LAST)):
        module.register(sub)
    for leaf in _leaves(sub):
        leaf.set_defaults(_vfs_leaf=leaf)  # the parser of the command, for its errors
        if "--quiet" not in leaf._option_string_actions:
            flags = ("-q", "--quiet") if "-q" not in leaf._option_string_actions else ("--quiet",)
            leaf.add_argument(*flags, action="store_true",
                              help="do not say which files were written (stderr)")
    return parser, skipped


def _leaves(sub: argparse._SubParsersAction) -> list[argparse.ArgumentParser]:
    """The parsers under ``sub`` that run something: those without subcommands of their own."""
    out: list[argparse.ArgumentParser] = []
    for p in dict.fromkeys(sub.choices.values()):  # aliases map to the same parser
        nested = [a for a in p._actions if isinstance(a, argparse._SubParsersAction)]
        if nested:
            for n in nested:
                out += _leaves(n)
        else:
            out.append(p)
    return out


def build_parser(modules: Sequence[str] | None = None) -> argparse.ArgumentParser:
    """The ``vfs`` parser with the commands of ``modules`` (default: every command module)."""
    return _build(command_modules() if modules is None else modules)[0]


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``vfs`` with ``argv`` (default ``sys.argv[1:]``); returns the exit status."""
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv[:1] == ["--version"]:  # without importing every command module
        from ..about import version_text

        print(version_text())
        return 0
    first = next((a for a in argv if not a.startswith("-")), None) or ""
    # this distribution's commands are found without looking at the others (start-up)
    wanted = own_commands().get(first) or (commands().get(first) if first else None)
    parser, skipped = _build((wanted,) if wanted else command_modules())
    if wanted in skipped:
        print(f"{_PROG} {first}: error: {skipped[wanted]}", file=sys.stderr)
        return 2
    args, extra = parser.parse_known_args(argv)
    if extra:
        _unrecognized(getattr(args, "_vfs_leaf", parser), extra)
    if not getattr(args, "func", None):
        parser.print_help(sys.stderr)
        return 2
    from ..io.files import Terminated, cleanup_on_signals, signal_arrived

    try:
        # SIGTERM and SIGHUP end the command through its finally blocks (temporary files
        # removed, outputs all new or as they were) with status 143 / 129, like SIGINT's 130;
        # also when a library swallowed the exception the signal raised (signal_arrived), or
        # when it came back as another one: CPython wraps one raised in a class's
        # __set_name__ (a dataclass field, while a module is imported) in a RuntimeError, and
        # a library may turn it into its own error; then the signal's own exception replaces it
        try:
            with cleanup_on_signals():
                rc = args.func(args)
                signal_arrived()
                sys.stdout.flush()
        except Exception:
            signal_arrived()
            raise
    except Terminated as exc:
        print(f"{_PROG} {args.command}: terminated by a signal", file=sys.stderr)
        return int(exc.code or 143)
    except BrokenPipeError:
        # the reader of stdout went away (`| head`): end quietly, and do not let the
        # interpreter's final flush complain either
        with contextlib.suppress(OSError, ValueError):
            devnull = os.open(os.devnull, os.O_WRONLY)
            os.dup2(devnull, sys.stdout.fileno())
        return 141
    except MemoryError:
        print(f"{_PROG} {args.command}: error: out of memory (an input or option is too large "
              "for this machine)", file=sys.stderr)
        return 2
    except (VFSError, OSError) as exc:
        msg = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        print(f"{_PROG} {args.command}: error: {msg}", file=sys.stderr)
        return 2
    except ModuleNotFoundError as exc:
        missing = missing_dependency(exc)
        if missing is None:
            raise
        print(f"{_PROG} {args.command}: error: {_needs([missing], None)}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"{_PROG} {args.command}: interrupted", file=sys.stderr)
        return 130
    return int(rc or 0)
