"""``vfs schema [KIND]``: print the JSON Schema (2020-12) of a description file, the shipped
``bearing_model/schemas/KIND.schema.json`` (:mod:`bearing_model.io.schemas`; docs/formats.md);
without KIND, list the kinds and their files."""

from __future__ import annotations

import argparse
import sys

from ..io.schemas import shipped

#: position in ``vfs --help``
ORDER = 6


def register(sub: argparse._SubParsersAction) -> None:
    kinds = list(shipped())
    p = sub.add_parser(
        "schema", help=f"print the JSON Schema of a description file ({', '.join(kinds)})",
        description="Print the JSON Schema (2020-12) of a description file, as shipped with "
        "the package (docs/formats.md): point an editor or a validator at it. Without KIND, "
        "list the kinds and their files.")
    p.add_argument("kind", nargs="?", choices=kinds, metavar="KIND",
                   help=f"the file kind: {', '.join(kinds)}")
    p.add_argument("--path", action="store_true",
                   help="print the path of the shipped schema file instead of its text")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    files = shipped()
    if args.kind is None:
        width = max(map(len, files))
        for kind, p in files.items():
            print(f"{kind:<{width}}  {p}")
        return 0
    p = files[args.kind]
    sys.stdout.write(f"{p}\n" if args.path else p.read_text())
    return 0
