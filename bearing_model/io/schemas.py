"""JSON Schemas (2020-12) of the description files, made from the key tables their readers own.

Each reader declares its file's keys once, as :class:`~bearing_model.validate.Key` tables beside
the code that checks them (:func:`bearing_model.spec.bearing_keys`,
:data:`bearing_model.analysis.structure.STRUCTURE_KEYS`,
:func:`bearing_model.study.definition.study_keys`, :data:`rig_bridge.schedules.PROTOCOL`,
:data:`rig_bridge.rig.RIG_KEYS`). :func:`json_schema` turns a table into a JSON Schema
(keywords of 2020-12 only: units in ``description`` as ``[m] ...``), :func:`markdown` into the
key table of docs/formats.md. The schemas are shipped as package data,
``bearing_model/schemas/KIND.schema.json`` (:data:`SCHEMA_DIR`), written by :func:`main` with
the kinds of a package: ``python -m bearing_model.cli.schema`` (bearing, structure, study: the
command line may import the tools' readers, this module only the core) and ``python -m
rig_bridge.formats`` (protocol, rig); a test checks that the committed files are the
generators' output. ``vfs schema KIND`` prints one.

The readers stay the enforcement (they check more than a schema can say: a pad smaller than R,
increasing radii, ...); a schema lets an editor or another tool check a file before the reader
sees it, and accepts every file the reader accepts that has the documented types.
"""

from __future__ import annotations

import json
import sys
from collections.abc import Callable, Mapping, Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

from ..validate import FORMATS_PAGE, NO_DEFAULT, Key

#: the dialect of every schema
DIALECT = "https://json-schema.org/draft/2020-12/schema"
#: where the shipped schemas are (package data)
SCHEMA_DIR = Path(__file__).resolve().parents[1] / "schemas"


def path(kind: str) -> Path:
    """The shipped schema of file kind ``kind`` (``structure``, ``bearing``, ...)."""
    return SCHEMA_DIR / f"{kind}.schema.json"


def shipped() -> dict[str, Path]:
    """Every shipped schema by kind, sorted."""
    return {p.name.removesuffix(".schema.json"): p
            for p in sorted(SCHEMA_DIR.glob("*.schema.json"))}


def _description(key: Key) -> str:
    unit = f"[{key.unit}]" if key.unit else ""
    return " ".join(t for t in (unit, key.doc) if t)


def _jsonable(v: Any, key: Key | None = None) -> Any:
    """A default as JSON writes it: a tuple as a list, a whole float of an integer as an int."""
    if key is not None and key.type == "integer" and isinstance(v, float) and v.is_integer():
        return int(v)
    return list(v) if isinstance(v, tuple) else v


def key_schema(key: Key) -> dict[str, Any]:
    """The JSON Schema of one :class:`Key` (its description, type, bounds, items or keys)."""
    out: dict[str, Any] = {}
    if _description(key):
        out["description"] = _description(key)
    if key.any_of:
        out["anyOf"] = [key_schema(k) for k in key.any_of]
    if key.type:
        out["type"] = [key.type, "null"] if key.nullable else key.type
    for word, v in (("minimum", key.ge), ("exclusiveMinimum", key.gt), ("maximum", key.le),
                    ("exclusiveMaximum", key.lt)):
        if v is not None:
            out[word] = v
    if key.enum:
        out["enum"] = list(key.enum)
    if key.default is not NO_DEFAULT:
        out["default"] = _jsonable(key.default, key)
    if key.items is not None:
        out["items"] = key_schema(key.items)
    if key.min_items is not None:
        out["minItems"] = key.min_items
    if key.max_items is not None:
        out["maxItems"] = key.max_items
    if key.keys is not None:
        out.update(_object(key))
    return out


def _properties(keys: Mapping[str, Key]) -> dict[str, Any]:
    """``properties`` and ``required`` of a closed set of keys."""
    out: dict[str, Any] = {"properties": {k: key_schema(v) for k, v in keys.items()}}
    required = [k for k, v in keys.items() if v.required]
    if required:
        out["required"] = required
    return out


def _object(key: Key) -> dict[str, Any]:
    """The keywords of an object Key: its keys and no others; with ``tag`` and ``variants`` the
    keys of the variant the tag's value selects (``if``/``then``, ``unevaluatedProperties``)."""
    assert key.keys is not None
    out = _properties(key.keys)
    if not (key.tag and key.variants is not None):
        out["additionalProperties"] = False
        return out
    tag = out["properties"][key.tag]
    tag.setdefault("enum", list(key.variants))
    default = key.keys[key.tag].default
    branches = []
    for value, keys in key.variants.items():
        if not keys:
            continue
        cond: dict[str, Any] = {"properties": {key.tag: {"const": value}}}
        if value != default:
            cond["required"] = [key.tag]
        branches.append({"if": cond, "then": _properties(keys)})
    if branches:
        out["allOf"] = branches
    out["unevaluatedProperties"] = False
    return out


def json_schema(keys: Mapping[str, Key], title: str, anchor: str, doc: str) -> dict[str, Any]:
    """The JSON Schema document of a description file whose keys are ``keys``: ``title`` its
    kind, ``anchor`` its section of docs/formats.md, ``doc`` one sentence on it."""
    return {"$schema": DIALECT, "title": title,
            "description": f"{doc} (format: {FORMATS_PAGE}#{anchor})",
            **key_schema(Key("object", keys=keys))}


def text(schema: Mapping[str, Any]) -> str:
    """A schema as its shipped file holds it (indented JSON, one final newline)."""
    return json.dumps(schema, indent=2) + "\n"


# ------------------------------------------------------------------------- the docs' tables
def _type(key: Key) -> str:
    if key.any_of:
        return " or ".join(dict.fromkeys(_type(k) for k in key.any_of))
    t = key.type or "any"
    if key.type == "array" and key.items is not None and key.items.type:
        t = f"array of {_type(key.items)}"
    return t + (" or null" if key.nullable else "")


def _bounds(key: Key) -> str:
    parts = [f"{op} {v:g}" for op, v in ((">=", key.ge), (">", key.gt), ("<=", key.le),
                                         ("<", key.lt)) if v is not None]
    if key.enum:
        parts.append("one of " + ", ".join(f"`{v}`" for v in key.enum))
    return ", ".join(parts)


def _default(key: Key) -> str:
    if key.required:
        return "required"
    if key.default is NO_DEFAULT:
        return ""
    return f"`{json.dumps(_jsonable(key.default, key))}`"


def _cell(text: str) -> str:
    return text.replace("|", "\\|")


def _rows(keys: Mapping[str, Key], prefix: str, only: str = "") -> list[str]:
    rows = []
    for name, key in keys.items():
        path = f"{prefix}{name}"
        meaning = key.doc + (f" ({only})" if only else "")
        rows.append(f"| `{path}` | {key.unit} | {_type(key)} | {_default(key)} | "
                    f"{_cell('; '.join(t for t in (meaning, _bounds(key)) if t))} |")
        sub = key.items if key.type == "array" and key.items is not None else key
        inner = f"{path}[i]." if sub is key.items else f"{path}."
        if sub.keys is None:
            continue
        for k, v in sub.keys.items():
            if k == sub.tag and sub.variants is not None and not v.enum:
                v = replace(v, enum=tuple(sub.variants))
            rows += _rows({k: v}, inner, only)
        # a key of several variants once, naming them all
        shared: list[tuple[str, Key, list[str]]] = []
        for value, vkeys in (sub.variants or {}).items():
            for k, v in vkeys.items():
                same = next((e for e in shared if e[0] == k and e[1] == v), None)
                if same:
                    same[2].append(value)
                else:
                    shared.append((k, v, [value]))
        for k, v, values in shared:
            rows += _rows({k: v}, inner, f"{sub.tag} " + ", ".join(f"`{x}`" for x in values))
    return rows


def markdown(keys: Mapping[str, Key]) -> str:
    """The Markdown table of a file's keys (docs/formats.md's, checked by a test): one row per
    key, nested keys as dotted paths (``floors[i].mass``), with unit, JSON type, default and
    meaning with the bounds."""
    head = ["| key | unit | type | default | meaning |", "|---|---|---|---|---|"]
    return "\n".join(head + _rows(keys, "")) + "\n"


# --------------------------------------------------------------------------- the generator
#: a file kind: its keys, title, docs anchor and one sentence
Kind = tuple[Callable[[], Mapping[str, Key]], str, str, str]


def schema_of(kind: Kind) -> dict[str, Any]:
    """The JSON Schema of a :data:`Kind`."""
    keys, title, anchor, doc = kind
    return json_schema(keys(), title, anchor, doc)


def main(argv: Sequence[str] | None, table: Mapping[str, Kind]) -> int:
    """Write the schemas of the kinds ``table`` into :data:`SCHEMA_DIR` (``--check`` in
    ``argv``, default ``sys.argv[1:]``: write nothing, exit 1 when a shipped file differs from
    the generator's output)."""
    args = sys.argv[1:] if argv is None else list(argv)
    stale = []
    for name, kind in table.items():
        want = text(schema_of(kind))
        p = path(name)
        if "--check" in args:
            if not (p.is_file() and p.read_text() == want):
                stale.append(name)
        else:
            SCHEMA_DIR.mkdir(exist_ok=True)
            p.write_text(want)
    for name in stale:
        print(f"{path(name)} differs from the generator's output")
    if "--check" in args and not stale:
        print(f"the schemas of {', '.join(table)} are current")
    return 1 if stale else 0
