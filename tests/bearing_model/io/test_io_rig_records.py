"""The rig log's typed records (issue 27): generated schemas byte-for-byte those of format
version 1, the records' messages, and the codes against the DBCs' value tables."""

from __future__ import annotations

import json
from pathlib import Path

import cantools
import numpy as np
import pytest

from bearing_model.io import rig_log as F
from bearing_model.io.rig_codes import VALUE_TABLES, Command, Level, Mode, RigState, Status
from bearing_model.io.rig_log_read import check_message, field_kind, scan
from bearing_model.io.rig_records import Event, HybridState, Measurement, Prediction, Setpoint

ROOT = Path(__file__).resolve().parents[3]
V1 = json.loads((Path(__file__).with_name("data") / "rig_log_schemas_v1.json").read_text())
V1_1 = json.loads((Path(__file__).with_name("data") / "rig_log_schemas_v1.1.json").read_text())
DBCS = (ROOT / "rig_bridge" / "link" / "rig.dbc", ROOT / "rig_bridge" / "link" / "rig_fd.dbc")


def test_generated_schemas_are_the_bytes_of_format_version_1_1():
    """Version 1.1 (issue 29): the units in the descriptions, the lost values of /hybrid/state
    nullable; the messages are version 1's (V1: its schemas, for the test below)."""
    assert F.FORMAT_VERSION == "1.1"
    assert set(F.SCHEMAS) == set(V1_1) == set(V1) == set(F.HYBRID_TOPICS)
    for topic, (name, schema) in F.SCHEMAS.items():
        assert name == V1_1[topic]["name"] == V1[topic]["name"]
        assert json.dumps(schema).encode() == V1_1[topic]["data"].encode(), topic


def test_a_version_1_log_reads_as_before(tmp_path):
    """The example log rewritten with version 1's schemas and format_version: the same
    messages and samples as the version 1.1 file (the reader checks the major version)."""
    from mcap.reader import make_reader
    from mcap.writer import Writer

    src, old = ROOT / "examples" / "data" / "rig-log.mcap", tmp_path / "v1.mcap"
    with open(src, "rb") as f, open(old, "wb") as g:
        r = make_reader(f)
        w = Writer(g)
        w.start(profile="", library="test: version 1 schemas")
        ids: dict[int, int] = {}
        for sch_ in r.get_summary().schemas.values():
            topic = next(c.topic for c in r.get_summary().channels.values()
                         if c.schema_id == sch_.id)
            ids[sch_.id] = w.register_schema(sch_.name, sch_.encoding,
                                             V1[topic]["data"].encode())
        chans = {c.id: w.register_channel(c.topic, c.message_encoding, ids[c.schema_id],
                                          c.metadata) for c in r.get_summary().channels.values()}
        for m in r.iter_metadata():
            md = dict(m.metadata)
            if m.name == "vfs_rig_log":
                md["format_version"] = "1"
            w.add_metadata(m.name, md)
        for _, ch, msg in r.iter_messages(log_time_order=False):
            w.add_message(chans[ch.id], msg.log_time, msg.data, msg.publish_time, msg.sequence)
        w.finish()
    assert F.read_log(old)["messages"] == F.read_log(src)["messages"]
    a, b = F.read_rig_log(old), F.read_rig_log(src)
    assert a.n == b.n > 0 and np.array_equal(a.Fx, b.Fx) and np.array_equal(a.ux, b.ux)


def test_the_example_log_holds_the_generated_schemas_and_reads():
    path = ROOT / "examples" / "data" / "rig-log.mcap"
    s = scan(path, (Exception,))
    assert s.complete
    by_topic = {ch.topic: s.schemas[ch.schema_id] for ch in s.channels.values()}
    for topic, sch in by_topic.items():
        assert sch.name == F.SCHEMAS[topic][0]
        assert sch.data == json.dumps(F.SCHEMAS[topic][1]).encode(), topic
    log = F.read_rig_log(path)
    assert log.n > 0 and log.n_skipped == 0


def test_schema_types_come_from_the_field_types():
    props = Setpoint.schema()["properties"]
    assert props["mode"] == {"type": "string", "enum": [m.value for m in Mode]}
    assert props["seq"]["type"] == "integer" and props["ux"]["description"].startswith("[m] ")
    assert "unit" not in props["ux"] and Setpoint.units()["ux"] == "m"
    ev = Event.schema()
    assert ev["properties"]["level"]["enum"] == [m.value for m in Level]
    assert ev["properties"]["data"] == {"type": "object"}
    assert ev["required"] == ["seq", "kind", "level", "message"]
    h = HybridState.schema()["properties"]["u_floors"]
    assert h["type"] == "array" and h["items"] == {"type": "number"}


def test_records_make_messages_that_match_their_schema():
    recs = [
        Setpoint(seq=0, t=0.0, ux=1e-3, uy=0.0, W=7.8e5, mode=Mode.RUN, cycle=1),
        Measurement(seq=0, t=0.0, ux=1e-3, uy=0.0, vx=0.0, vy=0.0, W=7.8e5, Fx=1.0, Fy=0.0,
                    status=Status.HOLD | Status.UNDERRUN, underruns=2),
        Prediction(seq=0, Fx=1.0, Fy=0.0, N=7.8e5, mu=0.05),
        Event(seq=0, kind="start", level=Level.INFO, message="go", data={"a": 1}),
        HybridState(seq=0, t=0.0, ag=0.1, ux_target=0.0, ux_command=0.0, Fx_measured=0.0,
                    Fx_used=0.0, u_floors=[0.0, 1e-3], E_error=0.5),
    ]
    for rec in recs:
        msg = rec.to_message()
        assert None not in msg.values()  # optional fields left out, not null
        check_message(json.loads(json.dumps(msg)), type(rec).schema())
    m = recs[1].to_message()
    assert "rtt" not in m and json.dumps(m["status"]) == "17"
    assert json.dumps(recs[0].to_message()["mode"]) == '"run"'
    # enum members leave as their plain values (what the log's writer pickles cheaply)
    kinds = {k: type(v) for rec in recs for k, v in rec.to_message().items()
             if k in ("mode", "level")}
    assert kinds == {"mode": str, "level": str}


def _tables(path: Path) -> dict[tuple[str, str], dict[int, str]]:
    db = cantools.database.load_file(str(path))
    return {(m.name, s.name): {int(k): str(v) for k, v in s.choices.items()}
            for m in db.messages for s in m.signals if s.choices}


@pytest.mark.parametrize("path", DBCS, ids=lambda p: p.name)
def test_dbc_value_tables_are_the_codes_both_ways(path):
    tables = _tables(path)
    assert tables, "the DBC has no value tables"
    names = {m.name for m in cantools.database.load_file(str(path)).messages}
    # every DBC value table is a code, names and numbers alike
    for key, table in tables.items():
        assert key in VALUE_TABLES, f"{path.name}: {key} has no enum"
        assert table == {int(m): m.name for m in VALUE_TABLES[key]}, key
    # every code of a signal this DBC has is a value table in it
    for (msg, sig), enum in VALUE_TABLES.items():
        if msg in names:
            assert (msg, sig) in tables, f"{path.name}: {msg}.{sig} lacks VAL_"
            assert {m.name: int(m) for m in enum} == {v: k for k, v in tables[msg, sig].items()}


def test_the_codec_uses_the_codes():
    from rig_bridge.link import codec as C

    assert C.CMD_END is Command.END and C.CMD_RUN == 1
    assert C.ST_UNDERRUN is Status.UNDERRUN and C.ST_HOLD == 1
    assert C.HB_UNDERRUN_STOP is RigState.UNDERRUN_STOP


_DOC_TYPES = {"int": "integer", "float": "number", "string": "string", "object": "object",
              "array": "array"}


def _doc_tables() -> dict[str, list[list[str]]]:
    """docs/rig-log-format.md's field tables by topic: the rows' cells."""
    out: dict[str, list[list[str]]] = {}
    topic = None
    for line in (ROOT / "docs" / "rig-log-format.md").read_text().splitlines():
        if line.startswith("### `/"):
            topic = line.split("`")[1]
            out[topic] = []
        elif line.startswith("## "):
            topic = None
        elif topic and line.startswith("| `"):
            out[topic].append([c.strip() for c in line.strip("|").split("|")])
    return out


def test_the_format_doc_lists_the_records_fields():
    """Each topic's table in docs/rig-log-format.md names the record's fields in order, with
    their types and units (the schemas are generated: the doc is checked against them)."""
    tables = _doc_tables()
    assert set(tables) == set(F.SCHEMAS)
    for topic, rows in tables.items():
        props = F.SCHEMAS[topic][1]["properties"]
        names: list[str] = []
        for row in rows:
            fields_ = [n.strip("` ") for n in row[0].split(",")]
            names += fields_
            for n in fields_:
                assert _DOC_TYPES[row[1]] == field_kind(props[n]), (topic, n)
                if len(row) == 4:  # field | type | unit | meaning
                    unit = F.RECORD_TYPES[topic].units().get(n, "-")
                    assert row[2] == unit.replace("1", "-"), (topic, n)
        assert names == list(props), topic


def test_the_writer_encoder_is_json_s_compact_encoder():
    old = json.JSONEncoder(separators=(",", ":"), allow_nan=False).encode
    new = F.compact_json()
    for msg in ({"seq": 1, "t": 0.1, "mode": Mode.HOLD, "status": Status.HOLD | Status.LIMIT},
                {"seq": 2, "kind": "x", "message": "é \"q\"\n", "data": {"a": [1, 2.5, None]}},
                {"u_floors": [1e-300, -0.0, 1e15], "b": True, "n": None}):
        assert new(msg) == old(msg)
    for bad in ({"x": float("nan")}, {"x": [float("inf")]}):
        with pytest.raises(ValueError):
            new(bad)
    with pytest.raises(TypeError):
        new({"x": object()})
