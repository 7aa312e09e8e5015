"""``vfs schema [KIND]``: print the JSON Schema (2020-12) of a description file, the shipped
``bearing_model/schemas/KIND.schema.json`` (:mod:`bearing_model.io.schemas`; docs/formats.md);
without KIND, list the kinds and their files.

``python -m bearing_model.cli.schema`` writes the schemas of bearing_model's files from their
readers' key tables (:func:`kinds`; ``--check``: exit 1 when a shipped one is stale); the rig
bridge's protocol and rig description have their own generator (docs/formats.md)."""

from __future__ import annotations

import argparse
import sys

from ..io.schemas import Kind, main, shipped

#: position in ``vfs --help``
ORDER = 6


def kinds() -> dict[str, Kind]:
    """The description files of bearing_model, by kind: their key tables, titles, anchors of
    docs/formats.md and one sentence each."""
    from ..analysis.structure import STRUCTURE_FORMAT, STRUCTURE_KEYS
    from ..spec import BEARING_FORMAT, bearing_keys
    from ..study.definition import STUDY_FORMAT, study_keys

    return {
        "bearing": (bearing_keys, "VFS bearing file", BEARING_FORMAT,
                    "A VFS bearing: sliding surface, pad, rings and their friction laws, SI"
                    " units"),
        "structure": (lambda: STRUCTURE_KEYS, "Structure file (stick model)", STRUCTURE_FORMAT,
                      "A shear-type stick model on identical isolation bearings, SI units"),
        "study": (study_keys, "Study file", STUDY_FORMAT,
                  "A parametric study of designed FPS bearings (the seed's Chapter 6), SI"
                  " units"),
    }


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


if __name__ == "__main__":
    raise SystemExit(main(None, kinds()))
