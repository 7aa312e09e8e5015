"""Rig logs with bad messages (a string where a number belongs, 1e308, a number that overflows
to inf, 100,000 levels of nesting, an event that is an array, a message that is no object, a
missing field, no JSON at all, ...): the readers check every message against its topic's schema
(bearing_model.io.rig_log.read_messages); ``vfs view``, ``vfs calibrate`` and ``vfs report``
skip such a message, count it by topic and reason and say so, exit 0, never a traceback; a log
unusable as a whole, a file over the size limit and a bad ``vfs view`` option are one line,
exit 2. Last a seeded random mutation loop over messages of every topic."""

from __future__ import annotations

import json
import math
import random
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

from bearing_model.cli import main
from bearing_model.errors import InputError
from bearing_model.io import rig_log as F
from bearing_model.io import rig_log_read as R
from rig_bridge.watch.view import review_data

ROOT = Path(__file__).resolve().parents[3]
BASE = ROOT / "examples" / "data" / "rig-log.mcap"
M, S, P, E, H = (F.MEASUREMENT_TOPIC, F.SETPOINT_TOPIC, F.PREDICTION_TOPIC, F.EVENT_TOPIC,
                 F.HYBRID_TOPIC)


@pytest.fixture(scope="module")
def base() -> dict[str, Any]:
    return F.read_log(BASE)


def _write(path: Path, base: dict[str, Any], extra: list[tuple[str, bytes]] = (),
           *, replace: Any = None, topics: tuple[str, ...] = F.TOPICS) -> Path:
    """The base log rewritten with mcap's own writer (the format's schemas and metadata), the
    raw messages ``extra`` (topic, bytes) inserted after the 400th measurement; ``replace(topic,
    msg)`` may return other bytes for a base message."""
    from mcap.writer import CompressionType, Writer

    with path.open("wb") as fh:
        w = Writer(fh, compression=CompressionType.NONE)
        w.start(profile="", library="test")
        for name, md in base["metadata"].items():
            w.add_metadata(name, md)
        ch = {}
        for topic in topics:
            title, schema = F.SCHEMAS[topic]
            sid = w.register_schema(title, "jsonschema", json.dumps(schema).encode())
            ch[topic] = w.register_channel(topic, "json", sid)
        t = 1
        for topic, msgs in base["messages"].items():
            for i, m in enumerate(msgs):
                data = replace(topic, m) if replace else None
                w.add_message(ch[topic], log_time=t, publish_time=t,
                              data=data if data is not None else json.dumps(m).encode())
                t += 1
                if topic == M and i == 400:
                    for xt, blob in extra:
                        w.add_message(ch[xt], log_time=t, publish_time=t, data=blob)
                        t += 1
        w.finish()
    return path


def _meas(base: dict[str, Any], **changes: Any) -> dict[str, Any]:
    return {**base["messages"][M][400], **changes}


def _raw(msg: dict[str, Any], key: str, text: str) -> bytes:
    """``msg`` as JSON with the value of ``key`` replaced by the literal ``text``."""
    return json.dumps({**msg, key: "@@"}).replace('"@@"', text).encode()


DEEP = "[" * 100_000 + "]" * 100_000
#: case -> (topic, message bytes, the reason it is counted under)
CASES: dict[str, tuple[str, Any, str]] = {
    "string in a number": (M, lambda b: json.dumps(_meas(b, ux="0.1")).encode(),
                           "field 'ux' not a number"),
    "1e308": (M, lambda b: _raw(_meas(b), "ux", "1e308"), "field 'ux' beyond 1e+15"),
    "overflow to inf": (M, lambda b: _raw(_meas(b), "Fx", "1e400"), "field 'Fx' not finite"),
    "NaN literal": (M, lambda b: _raw(_meas(b), "W", "NaN"), "not JSON"),
    "deep nesting": (M, lambda b: _raw(_meas(b), "temperature", DEEP),
                     "nested deeper than 16"),
    "deep extra field": (P, lambda b: _raw(b["messages"][P][0], "debug", DEEP),
                         "nested deeper than 16"),
    "event is an array": (E, lambda b: b'["stop", "info", "done"]', "not a JSON object"),
    "event data not an object": (E, lambda b: json.dumps({**b["messages"][E][0], "data": [1]})
                                 .encode(), "field 'data' not an object"),
    "not an object": (M, lambda b: b"42", "not a JSON object"),
    "missing field": (M, lambda b: json.dumps({k: v for k, v in _meas(b).items() if k != "W"})
                      .encode(), "lack field 'W'"),
    "not JSON": (M, lambda b: b"\xff{not json", "not JSON"),
    "bool seq": (M, lambda b: json.dumps(_meas(b, seq=True)).encode(),
                 "field 'seq' not an integer"),
    "huge seq": (S, lambda b: json.dumps({**b["messages"][S][0], "seq": 10**30}).encode(),
                 "field 'seq' beyond 9007199254740992"),
    "mode not in enum": (S, lambda b: json.dumps({**b["messages"][S][0], "mode": "fly"})
                         .encode(), "field 'mode' not one of run, ramp_to_hold, hold, estop"),
    "over the size limit": (M, lambda b: json.dumps(_meas(b, note="x" * R.MAX_MESSAGE_BYTES))
                            .encode(), f"over {R.MAX_MESSAGE_BYTES} bytes"),
}


@pytest.fixture(scope="module")
def mutants(base, tmp_path_factory) -> dict[str, tuple[Path, str, str]]:
    d = tmp_path_factory.mktemp("bad")
    return {case: (_write(d / f"{i}.mcap", base, [(topic, make(base))]), topic, why)
            for i, (case, (topic, make, why)) in enumerate(CASES.items())}


def _run(argv: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str, str]:
    rc = main(argv)
    out, err = capsys.readouterr()
    assert "Traceback" not in err
    return rc, out, err


@pytest.mark.parametrize("case", CASES)
def test_view_skips_and_counts(case, mutants, base, capsys):
    p, topic, why = mutants[case]
    d = review_data(p)
    assert d["meta"]["skipped"] == {topic: {why: 1}}, d["meta"]["skipped"]
    assert d["meta"]["n_skipped"] == 1 and d["meta"]["n"] == len(base["messages"][M])
    assert d["events"][0]["kind"] == "skipped_messages" and why in d["events"][0]["message"]
    json.dumps(d, allow_nan=False)  # what the page gets
    rc, out, err = _run(["view", str(p), "--port", "0", "--serve-for", "0"], capsys)
    assert rc == 0 and f"1 message skipped (not matching the rig-log schema): {topic}: 1 {why}" \
        in err, err


@pytest.mark.parametrize("case", ["string in a number", "deep nesting", "event is an array",
                                  "missing field", "not JSON", "1e308"])
def test_calibrate_and_report_skip_and_count(case, mutants, tmp_path, capsys):
    p, topic, why = mutants[case]
    out, rep = tmp_path / "c.json", tmp_path / "rep"
    rc, _, err = _run(["calibrate", str(p), "--out", str(out)], capsys)
    assert rc == 0 and f"warning: {p}: 1 message skipped" in err and why in err, err
    cal = json.loads(out.read_text())["calibration"]
    assert cal["source"]["skipped_messages"] == {topic: {why: 1}}
    rc, _, err = _run(["report", str(p), "--calibration", str(out), "--out", str(rep)], capsys)
    assert rc == 0 and why in err, err
    page = (rep / "index.html").read_text()
    assert "Log messages not used:" in page and "1 message skipped" in page


def test_an_error_after_skipped_messages_stays_one_line(mutants, tmp_path, capsys):
    """The warning about skipped messages comes once the command has succeeded."""
    p, _, _ = mutants["not JSON"]
    rc, _, err = _run(["calibrate", str(p), "--bearing", "no-such-preset", "--out",
                       str(tmp_path / "c.json")], capsys)
    assert rc == 2 and len(err.strip().splitlines()) == 1 and "skipped" not in err, err


def test_view_of_a_mutant_as_a_command(mutants):
    p, _, why = mutants["deep nesting"]
    r = subprocess.run([sys.executable, "-m", "bearing_model.cli", "view", str(p), "--port", "0",
                        "--serve-for", "0"], capture_output=True, text=True, timeout=120,
                       cwd=ROOT)
    assert r.returncode == 0 and why in r.stderr and "Traceback" not in r.stderr, r.stderr


# -- unusable as a whole: one line, exit 2 --------------------------------------------------------
def _one_line(rc: int, err: str, want: str) -> None:
    lines = err.strip().splitlines()
    assert rc == 2 and len(lines) == 1 and want in lines[0], err


@pytest.mark.parametrize("cmd", ["view", "calibrate", "report"])
def test_no_usable_measurement_is_one_line(cmd, base, tmp_path, capsys):
    p = _write(tmp_path / "all_bad.mcap", base, replace=lambda topic, m: (
        json.dumps({**m, "ux": "x"}).encode() if topic == M else None))
    argv = {"view": ["view", str(p), "--port", "0", "--serve-for", "0"],
            "calibrate": ["calibrate", str(p), "--out", str(tmp_path / "c.json")],
            "report": ["report", str(p), "--out", str(tmp_path / "rep")]}[cmd]
    rc, _, err = _run(argv, capsys)
    n = len(base["messages"][M])
    _one_line(rc, err, f"no usable '{M}' message: {n} messages skipped")
    assert f"{n} field 'ux' not a number" in err


def test_a_log_over_the_size_limit_is_one_line(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(R, "MAX_STREAM_LOG_BYTES", 1000)
    rc, _, err = _run(["view", str(BASE), "--port", "0", "--serve-for", "0"], capsys)
    _one_line(rc, err, "over the rig-log readers' limit of 1000 bytes (MAX_STREAM_LOG_BYTES")
    assert str(BASE) in err
    rc, _, err = _run(["calibrate", str(BASE), "--out", str(tmp_path / "c.json")], capsys)
    _one_line(rc, err, "over the rig-log readers' limit")


def test_the_whole_log_readers_have_the_smaller_limit(monkeypatch):
    """Over MAX_LOG_BYTES the readers that hold every message (read_log, log_arrays) refuse a
    log the streaming reader (read_rig_log: numpy columns only) still reads."""
    monkeypatch.setattr(R, "MAX_LOG_BYTES", 1000)
    with pytest.raises(InputError, match=r"limit of 1000 bytes \(MAX_LOG_BYTES"):
        F.log_arrays(BASE)
    with pytest.raises(InputError, match=r"limit of 1000 bytes \(MAX_LOG_BYTES"):
        F.read_log(BASE)
    assert F.read_rig_log(BASE).n == 943  # the sample log's measurements, every one


def test_deeply_nested_metadata_is_one_line(base, tmp_path, capsys):
    b = {**base, "metadata": {**base["metadata"],
                              "bearing": {**base["metadata"]["bearing"], "json": DEEP}}}
    p = _write(tmp_path / "meta.mcap", b)
    rc, _, err = _run(["calibrate", str(p), "--out", str(tmp_path / "c.json")], capsys)
    _one_line(rc, err, "metadata 'bearing.json' is nested deeper than 64")


@pytest.mark.parametrize(("option", "value"), [
    ("--serve-for", "nan"), ("--serve-for", "inf"), ("--serve-for", "-1"),
    ("--serve-for", "1e300"), ("--port", "-1"), ("--port", "70000")])
def test_view_numeric_options_are_checked(option, value, capsys):
    args = ["--port", "0", "--serve-for", "0"]
    args[args.index(option) + 1] = value
    rc, _, err = _run(["view", str(BASE), *args], capsys)
    _one_line(rc, err, f"'{option}'")


# -- a seeded random mutation loop over messages of every topic ----------------------------------
def _valid(topic: str, seq: int) -> dict[str, Any]:
    """A message of ``topic`` with every field its schema names."""
    out: dict[str, Any] = {}
    for k, sch in F.SCHEMAS[topic][1]["properties"].items():
        kind = R.field_kind(sch)
        out[k] = {"number": 0.25, "integer": seq, "object": {"count": 1},
                  "array": [0.0, 0.01], "string": (sch.get("enum") or ["x"])[0]}[kind]
    return out


_VALUES = ["0.1", "null", "true", "1e308", "-1e308", "1e400", "-1e400", "NaN", "Infinity",
           "1" + "0" * 30, "1" + "0" * 5000, "[]", "{}", '"run"', "[1e400]", "[null]",
           "[[[[[[[[[[[[[[[[[[[[1]]]]]]]]]]]]]]]]]]]", '{"a":' * 40 + "1" + "}" * 40, "3.0",
           "-0.0", '"' + "x" * 2000 + '"', "5e-324"]


def _mutate(rng: random.Random, topic: str) -> bytes:
    msg = _valid(topic, rng.randrange(400))  # a valid one: a duplicate of an earlier seq
    keys = list(msg)
    op = rng.randrange(6)
    if op == 0:  # a field's value replaced by a literal
        return _raw(msg, rng.choice(keys), rng.choice(_VALUES))
    if op == 1:  # a field dropped
        msg.pop(rng.choice(keys))
        return json.dumps(msg).encode()
    if op == 2:  # the message cut short
        b = json.dumps(msg).encode()
        return b[: rng.randrange(len(b))]
    if op == 3:  # a byte changed
        b = bytearray(json.dumps(msg).encode())
        b[rng.randrange(len(b))] = rng.randrange(256)
        return bytes(b)
    if op == 4:  # not an object
        return rng.choice([b"[]", b"1", b'"x"', b"null", json.dumps([msg]).encode()])
    return _raw(msg, "extra_" + str(rng.randrange(3)), rng.choice(_VALUES))  # unknown field


def _typed(topic: str, rec: dict[str, Any]) -> None:
    """A checked record has its schema's required fields, with the types the schema says."""
    schema = F.SCHEMAS[topic][1]
    assert set(schema["required"]) <= set(rec)
    for k, sch in schema["properties"].items():
        if k not in rec:
            continue
        v, kind = rec[k], R.field_kind(sch)
        if kind == "number":
            assert type(v) is float and (math.isnan(v) or abs(v) <= R.MAX_MAGNITUDE)
        elif kind == "integer":
            assert type(v) is int and abs(v) <= R.MAX_INTEGER
        elif kind == "string":
            assert isinstance(v, str) and v in sch.get("enum", [v])
        elif kind == "array":
            assert all(type(x) is float for x in v)


def test_random_mutants_of_every_topic_are_checked_or_counted():
    rng = random.Random(20240518)
    n, n_bad = 0, 0
    for topic in F.HYBRID_TOPICS:
        blobs = [_mutate(rng, topic) for _ in range(150)]
        good, bad = F.check_messages(blobs, F.SCHEMAS[topic][1])
        assert len(good) + sum(bad.values()) == len(blobs)
        for rec in good:
            _typed(topic, rec)
        n, n_bad = n + len(blobs), n_bad + sum(bad.values())
    assert n == 750 and 300 < n_bad < n  # most mutants are refused, some are valid


def test_random_mutants_in_a_log(base, tmp_path, capsys):
    """Mutants of every topic (the hybrid one too) inside a real log: the view and the readers
    count exactly the messages the checker refuses, and nothing escapes."""
    rng = random.Random(7)
    extra = [(t, _mutate(rng, t)) for t in F.HYBRID_TOPICS for _ in range(40)]
    p = _write(tmp_path / "fuzzed.mcap", base, extra, topics=F.HYBRID_TOPICS)
    want: dict[str, int] = {}
    for t in F.HYBRID_TOPICS:
        good, bad = F.check_messages([b for tt, b in extra if tt == t], F.SCHEMAS[t][1])
        want[t] = sum(bad.values())
    d = review_data(p)
    json.dumps(d, allow_nan=False)
    assert {t: sum(r.values()) for t, r in d["meta"]["skipped"].items()} == \
        {t: c for t, c in want.items() if c}
    arr = F.log_arrays(p)
    assert arr["skipped"] == d["meta"]["skipped"]
    rc, _, err = _run(["view", str(p), "--port", "0", "--serve-for", "0"], capsys)
    # served: the address, who wrote the log and the skipped messages; refused: one line
    assert rc in (0, 2) and len(err.strip().splitlines()) <= (3 if rc == 0 else 1), err
