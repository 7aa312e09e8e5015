"""The description files' JSON Schemas (issue 30): generated from the readers' key tables
(bearing_model.io.schemas; the kinds of bearing_model.cli.schema and rig_bridge.formats),
shipped current, valid 2020-12 with its keywords only, matching every shipped example and
preset, refusing what the readers refuse, and documented in docs/formats.md (the key tables and
a complete example per file kind)."""

from __future__ import annotations

import copy
import json
import re
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

import jsonschema
import pytest

from bearing_model.analysis.structure import load_structure
from bearing_model.cli import schema as cli_schema
from bearing_model.errors import VFSError
from bearing_model.io import schemas
from bearing_model.presets import PRESETS as BEARING_PRESETS
from bearing_model.spec import BearingSpec, load_bearing
from bearing_model.study.definition import load_study
from bearing_model.validate import FORMATS_PAGE
from rig_bridge import formats
from rig_bridge.rig import RIG_PRESETS, RigDescription, load_rig
from rig_bridge.schedules import PRESETS as PROTOCOL_PRESETS
from rig_bridge.schedules import load_protocol

ROOT = Path(__file__).resolve().parents[1]
KINDS = {**cli_schema.kinds(), **formats.kinds()}
#: the reader of each file kind (a path in, its own error type out)
READERS: dict[str, Callable[[Path], Any]] = {
    "bearing": load_bearing, "structure": load_structure, "protocol": load_protocol,
    "rig": load_rig, "study": load_study,
}
#: every shipped description file (examples/**, studies/) and its kind
SHIPPED = {
    "examples/data/bearing.json": "bearing", "examples/data/specimen.json": "bearing",
    "examples/data/protocol.json": "protocol",
    "examples/structure_5story.json": "structure",
    "examples/structure_3story_hybrid.json": "structure",
    **{p.relative_to(ROOT).as_posix(): "study" for p in sorted((ROOT / "studies").glob("*"))},
}
#: the keywords of JSON Schema 2020-12 the generator may write (nothing else: ajv's strict mode)
KEYWORDS = {"$schema", "title", "description", "type", "properties", "required",
            "additionalProperties", "unevaluatedProperties", "items", "minItems", "maxItems",
            "minimum", "exclusiveMinimum", "maximum", "exclusiveMaximum", "enum", "const",
            "default", "anyOf", "allOf", "if", "then"}


def schema(kind: str) -> dict[str, Any]:
    return json.loads(schemas.path(kind).read_text())


def errors(kind: str, doc: Any) -> list[str]:
    v = jsonschema.Draft202012Validator(schema(kind))
    return [e.message for e in v.iter_errors(doc)]


def keywords(node: Any) -> set[str]:
    """Every keyword of a schema and its subschemas (property names and data values left out)."""
    if not isinstance(node, dict):
        return set()
    out = set(node)
    for k, v in node.items():
        if k == "properties":
            for sub in v.values():
                out |= keywords(sub)
        elif k in ("anyOf", "allOf"):
            for sub in v:
                out |= keywords(sub)
        elif k in ("items", "if", "then", "additionalProperties", "unevaluatedProperties"):
            out |= keywords(v)
    return out


# ------------------------------------------------------------------ the schemas themselves
def test_the_shipped_schemas_are_the_generators_output() -> None:
    assert set(schemas.shipped()) == set(KINDS)
    for kind, table in KINDS.items():
        assert schemas.path(kind).read_text() == schemas.text(schemas.schema_of(table)), (
            f"{schemas.path(kind)} is stale: run python -m bearing_model.cli.schema and python -m"
            " rig_bridge.formats")
    assert schemas.main(["--check"], cli_schema.kinds()) == 0
    assert formats.main(["--check"]) == 0


def test_the_generator_sees_a_stale_schema(tmp_path, monkeypatch, capsys) -> None:
    monkeypatch.setattr(schemas, "SCHEMA_DIR", tmp_path)
    table = {"structure": KINDS["structure"]}
    assert schemas.main(["--check"], table) == 1
    assert schemas.main([], table) == 0
    assert schemas.main(["--check"], table) == 0
    (tmp_path / "structure.schema.json").write_text("{}\n")
    assert schemas.main(["--check"], table) == 1
    assert "structure.schema.json differs" in capsys.readouterr().out


@pytest.mark.parametrize("kind", sorted(KINDS))
def test_each_schema_is_2020_12_with_its_keywords_only(kind: str) -> None:
    s = schema(kind)
    jsonschema.Draft202012Validator.check_schema(s)
    assert s["$schema"] == "https://json-schema.org/draft/2020-12/schema"
    assert keywords(s) <= KEYWORDS, keywords(s) - KEYWORDS
    anchor = KINDS[kind][2]
    assert s["description"].endswith(f"(format: {FORMATS_PAGE}#{anchor})")


def test_units_are_in_the_descriptions() -> None:
    props = schema("structure")["properties"]
    assert props["base_mass"]["description"].startswith("[kg] ")
    assert props["floors"]["items"]["properties"]["stiffness"]["description"].startswith("[N/m] ")
    assert schema("rig")["properties"]["limits"]["properties"]["v_max_m_s"][
        "description"].startswith("[m/s] ")


# -------------------------------------------------------- every shipped file and preset
def test_every_shipped_description_file_is_listed_here() -> None:
    found = {p.relative_to(ROOT).as_posix() for pattern in ("examples/**/*.json",
                                                            "examples/**/*.toml", "studies/*")
             for p in ROOT.glob(pattern)}
    assert found == set(SHIPPED)


@pytest.mark.parametrize(("name", "kind"), sorted(SHIPPED.items()))
def test_every_shipped_file_matches_its_schema_and_reads(name: str, kind: str) -> None:
    path = ROOT / name
    assert errors(kind, json.loads(path.read_text())) == []
    READERS[kind](path)


@pytest.mark.parametrize("kind", ["bearing", "protocol", "rig"])
def test_every_preset_and_written_file_matches_its_schema(kind: str) -> None:
    presets = {"bearing": BEARING_PRESETS, "protocol": PROTOCOL_PRESETS, "rig": RIG_PRESETS}[kind]
    assert presets
    for name, d in presets.items():
        assert errors(kind, d) == [], name
    written = ([BearingSpec.from_dict(d).to_dict() for d in BEARING_PRESETS.values()]
               if kind == "bearing" else
               [RigDescription.from_dict(d).to_dict() for d in RIG_PRESETS.values()]
               if kind == "rig" else [])
    for d in written:  # what save_bearing and a rig log's metadata hold
        assert errors(kind, d) == [], d


# -------------------------------------------------- refused by the schema and the reader
def _set(path: str, value: Any) -> Callable[[Any], None]:
    def edit(d: Any) -> None:
        *head, last = re.findall(r"[^.\[\]]+", path)
        for k in head:
            d = d[int(k)] if k.isdigit() else d[k]
        d[last] = value
    return edit


def _drop(path: str) -> Callable[[Any], None]:
    def edit(d: Any) -> None:
        *head, last = re.findall(r"[^.\[\]]+", path)
        for k in head:
            d = d[int(k)] if k.isdigit() else d[k]
        del d[last]
    return edit


BASES = {"bearing": "examples/data/bearing.json", "structure": "examples/structure_5story.json",
         "protocol": "examples/data/protocol.json", "study": "studies/small.json"}
RIG = {"name": "r", "limits": {"ux_max_m": 0.4}, "controller": {"buffer_samples": 2048}}
#: (kind, what is wrong, the edit, the key the reader's error names)
MUTATIONS = [
    ("bearing", "unknown key", _set("pad_radus", 0.1), "pad_radus"),
    ("bearing", "unknown nested key", _set("rings[0].friction.mu_rato", 0.5),
     "rings[0].friction.mu_rato"),
    ("bearing", "unknown law", _set("rings[1].friction.law", "mokh"), "rings[1].friction.law"),
    ("bearing", "wrong type", _set("pad_radius", "0.1"), "pad_radius"),
    ("bearing", "wrong nested type", _set("iteration", {"max_iter": "25"}), "iteration.max_iter"),
    ("bearing", "missing key", _drop("rings"), "rings"),
    ("bearing", "missing law key", _drop("rings[0].friction.alpha"), "rings[0].friction.alpha"),
    ("structure", "unknown key", _set("bse_mass", 1.0), "bse_mass"),
    ("structure", "unknown floor key", _set("floors[0].hieght", 3.0), "floors[0].hieght"),
    ("structure", "key of another damping type", _set("damping.period", 2.0), "damping.period"),
    ("structure", "unknown damping type", _set("damping.type", "rayleih"), "damping.type"),
    ("structure", "wrong type", _set("floors[1].mass", "5443"), "floors[1].mass"),
    ("structure", "missing key", _drop("base_mass"), "base_mass"),
    ("structure", "missing floor key", _drop("floors[2].stiffness"), "floors[2].stiffness"),
    ("structure", "missing damping ratio", _drop("damping.ratio"), "damping.ratio"),
    ("protocol", "unknown key", _set("segmets", []), "segmets"),
    ("protocol", "unknown segment key", _set("segments[0].ramp_cycle", 1),
     "segments[0].ramp_cycle"),
    ("protocol", "unknown segment type", _set("segments[0].type", "harmonik"),
     "segments[0].type"),
    ("protocol", "wrong type", _set("segments[0].amplitude", "0.25"), "segments[0].amplitude"),
    ("protocol", "missing key", _drop("segments"), "segments"),
    ("protocol", "missing segment key", _drop("segments[0].cycles"), "segments[0].cycles"),
    ("rig", "unknown key", _set("limit", {}), "rig.limit"),
    ("rig", "unknown block key", _set("limits.ux_max", 0.4), "rig.limits.ux_max"),
    ("rig", "wrong type", _set("controller.buffer_samples", "2048"),
     "rig.controller.buffer_samples"),
    ("rig", "zero safety trip", _set("limits.trip_force_N", 0), "rig.limits.trip_force_N"),
    ("study", "unknown key", _set("chunk_sise", 4), "chunk_sise"),
    ("study", "unknown record set key", _set("record_sets[0].cuont", 6),
     "record_sets[0].cuont"),
    ("study", "key of another source", _set("record_sets[0].files", ["x.csv"]),
     "record_sets[0].files"),
    ("study", "wrong type", _set("chunk_size", "4"), "chunk_size"),
    ("study", "wrong nested type", _set("structure.weight", "1e6"), "structure.weight"),
    ("study", "missing key", _drop("record_sets"), "record_sets"),
    ("study", "missing source", _drop("record_sets[0].source"), "record_sets[0].source"),
]


@pytest.mark.parametrize(("kind", "what", "edit", "key"), MUTATIONS,
                         ids=[f"{m[0]}: {m[1]}" for m in MUTATIONS])
def test_a_wrong_file_is_refused_by_the_schema_and_the_reader(kind, what, edit, key,
                                                               tmp_path) -> None:
    doc = copy.deepcopy(RIG if kind == "rig" else json.loads((ROOT / BASES[kind]).read_text()))
    assert errors(kind, doc) == []
    edit(doc)
    assert errors(kind, doc) != [], what
    path = tmp_path / f"{kind}.json"
    path.write_text(json.dumps(doc))
    with pytest.raises(VFSError) as exc:
        READERS[kind](path)
    message = str(exc.value)
    assert key in message and "\n" not in message
    assert message.endswith(f"(format: {FORMATS_PAGE}#{KINDS[kind][2]})")


def test_the_variants_admit_their_own_keys() -> None:
    st = json.loads((ROOT / "examples/structure_5story.json").read_text())
    st["damping"] = {"type": "stiffness", "ratio": 0.02, "period": 3.0}
    assert errors("structure", st) == []
    st["damping"] = {"ratio": 0.02}  # type absent: "none", which takes no ratio
    assert errors("structure", st) != []
    st["damping"] = {}
    assert errors("structure", st) == []
    fr = {"law": "ptv", "mu_ref": {"design_mu": 1.0}, "p_ref": {"design_pressure": 1.0},
          "rate": 20.0, "diffusivity": 1.444e-5, "conductivity": 18.0, "pressure": False}
    study = {**json.loads((ROOT / "studies/small.json").read_text()), "engine": "element",
             "friction": fr}
    assert errors("study", study) == []
    assert errors("study", {**study, "friction": {**fr, "mu_ref": {"design_m": 1.0}}}) != []


# ----------------------------------------------------------------------------- the docs
DOC = ROOT / "docs" / "formats.md"


def _sections() -> dict[str, str]:
    """docs/formats.md's sections by their anchor (a heading's GitHub anchor)."""
    out: dict[str, str] = {}
    for part in re.split(r"^## ", DOC.read_text(), flags=re.M)[1:]:
        title, _, body = part.partition("\n")
        out[re.sub(r"[^a-z0-9 -]", "", title.lower()).replace(" ", "-")] = body
    return out


@pytest.mark.parametrize("kind", sorted(KINDS))
def test_the_docs_page_has_the_key_table_and_a_complete_example(kind: str, tmp_path) -> None:
    keys, _, anchor, _ = KINDS[kind]
    body = _sections()[anchor]
    assert schemas.markdown(keys()) in body, (
        f"docs/formats.md#{anchor}: the key table is not bearing_model.io.schemas.markdown's")
    assert f"`bearing_model/schemas/{kind}.schema.json`" in body
    examples = re.findall(r"```json\n(.*?)```", body, flags=re.S)
    assert len(examples) == 1
    doc = json.loads(examples[0])
    assert errors(kind, doc) == []
    path = tmp_path / f"{kind}.json"
    path.write_text(examples[0])
    READERS[kind](path)


def test_the_input_files_page_links_each_format() -> None:
    text = (ROOT / "docs" / "input-files.md").read_text()
    for kind in KINDS:
        assert f"formats.md#{KINDS[kind][2]}" in text, kind


# ------------------------------------------------------------------------------- vfs schema
def test_vfs_schema_prints_and_lists_the_shipped_schemas(tmp_path: Path) -> None:
    # run outside the checkout: ``-m`` would put a checkout's bearing_model first on the path
    # (make test-installed tests the installed one)
    def vfs(*args: str) -> subprocess.CompletedProcess[str]:
        return subprocess.run([sys.executable, "-m", "bearing_model.cli", "schema", *args],
                              capture_output=True, text=True, timeout=120, cwd=tmp_path)

    r = vfs("structure")
    assert r.returncode == 0 and r.stdout == schemas.path("structure").read_text()
    r = vfs()
    assert r.returncode == 0
    assert [ln.split()[0] for ln in r.stdout.splitlines()] == sorted(KINDS)
    r = vfs("rig", "--path")
    assert r.returncode == 0 and Path(r.stdout.strip()) == schemas.path("rig")
    r = vfs("strucure")
    assert r.returncode == 2 and "did you mean structure?" in r.stderr
