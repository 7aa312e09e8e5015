"""The streaming reader (bearing_model.io.rig_log_stream, issue 31) against the whole-log one it
replaces in read_rig_log: the same RigLog arrays, skipped counts, events and metadata from the
shipped bridge log, a generated long-format log, a killed one and logs with bad and unusual
messages, at several batch sizes and with helper processes; its batch decoder against
check_messages on crafted and random batches (the fast path must never accept what the exact
path refuses, nor read a value differently); its record pass against mcap's StreamReader on
whole, cut and corrupted files."""

from __future__ import annotations

import json
import math
import multiprocessing
import random
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from bearing_model.calibration.long_log import write_long_log
from bearing_model.errors import InputError
from bearing_model.io import rig_log as F
from bearing_model.io import rig_log_read as R
from bearing_model.io import rig_log_stream as S

ROOT = Path(__file__).resolve().parents[3]
BRIDGE_LOG = ROOT / "examples" / "data" / "rig-log.mcap"
M, SP, P, E, H = (F.MEASUREMENT_TOPIC, F.SETPOINT_TOPIC, F.PREDICTION_TOPIC, F.EVENT_TOPIC,
                  F.HYBRID_TOPIC)
#: a short block of the generator: 1 cycle of +-0.1 m at 0.2 m/s (half-cycle ramps), 0.5 s rest
BLOCK = (("harmonic", 0.1, 0.2, 1), ("rest", 0.5))
FORK = "fork" in multiprocessing.get_all_start_methods()


@pytest.fixture(scope="module")
def made(tmp_path_factory) -> dict[str, Path]:
    d = tmp_path_factory.mktemp("stream")
    whole, killed = d / "long.mcap", d / "killed.mcap"
    write_long_log(whole, 14.0, block=BLOCK, rate=500.0, seed=3)
    write_long_log(killed, 14.0, block=BLOCK, rate=500.0, seed=4, finish=False)
    return {"long": whole, "killed": killed, "bad": _with_extra(d / "bad.mcap", _odd_messages())}


def _whole_log_reference(path: Path) -> F.RigLog:
    """The readers' whole-log path: every message a dict (scan, read_messages), then RigLog."""
    s = R.scan(path, (Exception,))
    msgs, skipped = F.read_messages(s)
    log = F.RigLog._from_messages(Path(path), msgs, s.metadata, truncated=not s.complete)
    log.skipped = skipped
    return log


def _same(a: F.RigLog, b: F.RigLog) -> None:
    for k in ("t", "ux", "uy", "vx", "vy", "W", "Fx", "Fy", "seq"):
        x, y = getattr(a, k), getattr(b, k)
        assert x.dtype == y.dtype and np.array_equal(x, y, equal_nan=True), k
    assert (a.cycle is None) == (b.cycle is None)
    if a.cycle is not None:
        assert np.array_equal(a.cycle, b.cycle, equal_nan=True)
    for got, want in ((a.extra, b.extra), (a.prediction, b.prediction)):
        assert list(got) == list(want)
        for k in want:
            assert np.array_equal(np.asarray(got[k], float), want[k], equal_nan=True), k
    assert a.events == b.events and a.skipped == b.skipped and a.metadata == b.metadata
    assert (a.truncated, a.time_field, a.n) == (b.truncated, b.time_field, b.n)


def _base_messages() -> dict[str, Any]:
    return F.read_log(BRIDGE_LOG)


def _with_extra(path: Path, extra: list[tuple[str, bytes]]) -> Path:
    """The shipped bridge log rewritten with mcap's own writer, the raw messages ``extra``
    spread over its measurements (one after every 37th)."""
    from mcap.writer import CompressionType, Writer

    base = _base_messages()
    with path.open("wb") as fh:
        w = Writer(fh, compression=CompressionType.NONE, chunk_size=4096)
        w.start(profile="", library="test")
        for name, md in base["metadata"].items():
            w.add_metadata(name, md)
        ch = {}
        for topic in F.HYBRID_TOPICS:
            title, schema = F.SCHEMAS[topic]
            sid = w.register_schema(title, "jsonschema", json.dumps(schema).encode())
            ch[topic] = w.register_channel(topic, "json", sid)
        t, todo = 1, list(extra)
        for topic, msgs in base["messages"].items():
            for i, m in enumerate(msgs):
                w.add_message(ch[topic], log_time=t, publish_time=t,
                              data=json.dumps(m, separators=(",", ":")).encode())
                t += 1
                if topic == M and i % 37 == 0 and todo:
                    xt, blob = todo.pop(0)
                    w.add_message(ch[xt], log_time=t, publish_time=t, data=blob)
                    t += 1
        for xt, blob in todo:
            w.add_message(ch[xt], log_time=t, publish_time=t, data=blob)
            t += 1
        w.finish()
    return path


def _meas(seq: int, **kw: Any) -> dict[str, Any]:
    m = {"seq": seq, "t": seq / 100, "ux": 0.001, "uy": 0.0, "vx": 0.01, "vy": 0.0,
         "W": 785000.0, "Fx": 1500.5, "Fy": -2.5, "temperature": 20.0, "status": 0,
         "rtt": 0.2, "t_rig": seq / 100, "underruns": 0}
    m.update(kw)
    return {k: v for k, v in m.items() if v is not ...}


def _js(m: Any) -> bytes:
    return json.dumps(m, separators=(",", ":")).encode()


def _odd_messages() -> list[tuple[str, bytes]]:
    """Bad messages of each kind the checker refuses, and valid ones the writer never writes
    (each must be read as the whole-log reader reads it)."""
    m = _meas(5000)
    raw = _js(m)
    return [
        (M, raw.replace(b'"ux":0.001', b'"ux":"0.1"')),          # a string in a number
        (M, raw.replace(b'"ux":0.001', b'"ux":1e308')),          # beyond 1e15
        (M, raw.replace(b'"Fx":1500.5', b'"Fx":1e400')),         # overflows to inf
        (M, raw.replace(b'"W":785000.0', b'"W":NaN')),           # not JSON
        (M, raw.replace(b'"vx":0.01', b'"vx":' + b"[" * 40 + b"]" * 40)),  # nested deeper
        (M, b"42"), (M, b"\xff{not json"), (M, b""), (M, b" " + raw), (M, raw + b" "),
        (M, _js({k: v for k, v in m.items() if k != "W"})),      # a required field missing
        (M, raw.replace(b'"seq":5000', b'"seq":true')),          # a bool for an integer
        (M, raw.replace(b'"seq":5000', b'"seq":9007199254740993')),  # beyond 2^53
        (M, raw.replace(b'"status":0', b'"status":0.0')),        # a whole float: an integer
        (M, raw.replace(b'"status":0', b'"status":0.5')),        # not an integer
        (M, raw.replace(b'"rtt":0.2', b'"rtt":null')),           # null: NaN
        (M, raw.replace(b'"ux":0.001', b'"ux":-0')),             # an int in a number field
        (M, raw.replace(b'"ux":0.001', b'"\\u0075x":0.001')),    # an escaped key
        (M, raw[:-1] + b',"ux":0.5}'),                           # a repeated key: the last
        (M, raw[:-1] + b',"note":"hello"}'),                     # an unknown string field
        (M, raw[:-1] + b',"gain":3}'),                           # an unknown number field
        (M, raw[:-1] + b',"debug":{"a":[1,2]}}'),                # an unknown nested field
        (M, _js({**_meas(12), "t": 0.125, "t_rig": 0.125})),     # a repeated seq (the first)
        (M, _js(_meas(20000, rtt=..., temperature=...))),        # optional fields left out
        (M, '{"seq":5001,"t":50.01,"ux":"é"}'.encode()),         # not ASCII
        (SP, _js({"seq": 1, "t": 0.0, "ux": 0.0, "uy": 0.0, "W": 1.0, "mode": "fly",
                  "cycle": 0})),                                 # not one of the enum
        (P, raw.replace(b'"ux"', b'"uxx"')),                     # a prediction lacking fields
        (E, b'["stop", "info", "done"]'),                        # an event that is an array
        (H, b'{"seq": 3}'),                                      # a hybrid step lacking fields
    ]


@pytest.mark.parametrize("case", ["bridge", "long", "killed", "bad"])
@pytest.mark.parametrize("batch", [1, 7, 2048])
def test_streaming_reader_gives_the_whole_log_readers_arrays(case, batch, made, monkeypatch):
    path = BRIDGE_LOG if case == "bridge" else made[case]
    monkeypatch.setattr(S, "BATCH", batch)
    got = F.RigLog.read(path, allow_truncated=True, check_units=False)
    _same(got, _whole_log_reference(path))
    if case == "bad":  # the odd messages' bad ones, no more
        bad = {t: dict(R.check_messages([b for tt, b in _odd_messages() if tt == t],
                                        F.SCHEMAS[t][1])[1]) for t in F.HYBRID_TOPICS}
        assert got.skipped == {t: b for t, b in bad.items() if b} and got.n_skipped == 17
    if case == "killed":
        assert got.truncated and got.n > 1000


@pytest.mark.skipif(not FORK, reason="no fork: the reader decodes in its own process")
@pytest.mark.parametrize("case", ["long", "bad"])
def test_helper_processes_give_the_same_arrays(case, made, monkeypatch):
    path = made[case]
    monkeypatch.setattr(S, "BATCH", 97)
    schemas = {t: F.SCHEMAS[t][1] for t in F.HYBRID_TOPICS}
    one = S.read_columns(path, schemas, errors=(Exception,), records=(E,), workers=0)
    two = S.read_columns(path, schemas, errors=(Exception,), records=(E,), workers=2)
    assert one.counts == two.counts and one.skipped == two.skipped
    assert one.records == two.records and one.metadata == two.metadata
    for t, cols in one.columns.items():
        assert list(cols) == list(two.columns[t])
        for k, a in cols.items():
            b = two.columns[t][k]
            assert a.dtype == b.dtype and np.array_equal(a, b, equal_nan=True), (t, k)


def test_default_workers_only_for_a_big_file_on_an_idle_machine(monkeypatch):
    import threading

    big = S.PARALLEL_BYTES * 10
    monkeypatch.delenv("VFS_READ_WORKERS", raising=False)
    monkeypatch.setattr(threading, "active_count", lambda: 1)  # pytest-xdist runs threads
    monkeypatch.setattr(S.os, "sched_getaffinity", lambda pid: {0, 1}, raising=False)
    monkeypatch.setattr(S, "idle_cores", lambda cores: float(cores))
    assert S.default_workers(S.PARALLEL_BYTES - 1) == 0 and S.default_workers(big) == 2
    monkeypatch.setattr(S, "idle_cores", lambda cores: 0.3)
    assert S.default_workers(big) == 0  # a busy machine
    monkeypatch.setenv("VFS_READ_WORKERS", "3")
    assert S.default_workers(big) == 3 and S.default_workers(S.PARALLEL_BYTES - 1) == 0
    monkeypatch.setattr(threading, "active_count", lambda: 2)
    assert S.default_workers(big) == 0  # no fork beside another thread


def test_only_the_topics_and_fields_asked_for(made):
    p = made["bad"]
    full = F.RigLog.read(p, check_units=False)
    part = F.RigLog.read(p, check_units=False, topics=(M, SP, E), fields=("temperature",))
    assert part.prediction == {} and list(part.extra) == ["temperature"]
    assert P not in part.skipped and H not in part.skipped and P in full.skipped
    assert part.skipped[M] == full.skipped[M] and part.skipped[E] == full.skipped[E]
    for k in ("t", "ux", "Fx", "seq", "cycle"):
        assert np.array_equal(getattr(part, k), getattr(full, k), equal_nan=True)
    assert np.array_equal(part.extra["temperature"], full.extra["temperature"], equal_nan=True)


# -- the batch decoder against check_messages --------------------------------------------------
def _reference(blobs: list[bytes], topic: str) -> tuple[dict[str, np.ndarray], dict[str, int]]:
    good, bad = R.check_messages(blobs, F.SCHEMAS[topic][1])
    cols = F._columns(good, topic) if good else {}
    return {k: np.asarray(v, dtype=float) for k, v in cols.items()}, dict(bad)


def _decoded(blobs: list[bytes], topic: str, batch: int) -> tuple[S.TopicColumns, Any]:
    tc = S.TopicColumns(F.SCHEMAS[topic][1])
    for i in range(0, len(blobs), batch):
        tc.add(blobs[i:i + batch])
    return tc, tc.result()


def _assert_like_reference(blobs: list[bytes], topic: str, batch: int) -> S.TopicColumns:
    want, bad = _reference(blobs, topic)
    tc, got = _decoded(blobs, topic, batch)
    assert dict(tc.bad) == bad
    assert list(got) == list(want)
    for k in want:
        assert np.array_equal(np.asarray(got[k], float), want[k], equal_nan=True), k
    return tc


def test_writer_style_batches_take_the_fast_path():
    blobs = [_js(_meas(i, ux=i * 1e-6, Fx=-0.5 * i)) for i in range(500)]
    tc = _assert_like_reference(blobs, M, 100)
    assert (tc.fast_batches, tc.exact_batches) == (5, 0)


@pytest.mark.parametrize("batch", [1, 4, 100])
def test_fields_the_schema_does_not_name_are_columns_as_the_whole_log_reader_says(batch):
    """Another field is a column when the first message has it and every value is a finite
    number or null (missing: NaN)."""
    blobs = [_js({**_meas(i), "gain": 0.5 * i, "note": "x", "odd": 1}) for i in range(12)]
    blobs[5] = _js({**_meas(5), "note": "x", "odd": 1})            # no gain: NaN
    blobs[7] = _js({**_meas(7), "gain": None, "note": "x", "odd": "one"})  # odd: a string
    tc = _assert_like_reference(blobs, M, batch)
    got = tc.result() if tc.bufs else None
    assert got is None  # the buffers were handed over by _assert_like_reference
    want, _ = _reference(blobs, M)
    assert "gain" in want and "note" not in want and "odd" not in want


def test_integer_columns_stay_integers_without_a_gap():
    blobs = [_js(_meas(i)) for i in range(50)]
    _, got = _decoded(blobs, M, 16)
    assert got["seq"].dtype == np.int64 and got["status"].dtype == np.int64
    blobs[30] = _js(_meas(30, status=...))  # one without status: NaN there, float
    _, got = _decoded(blobs, M, 16)
    assert got["status"].dtype == float and math.isnan(got["status"][30])


@pytest.mark.parametrize("i", range(len(_odd_messages())))
def test_each_odd_message_in_a_batch_reads_as_check_messages_reads_it(i):
    topic, odd = _odd_messages()[i]
    base = [_js(_meas(k)) for k in range(9)] if topic == M else []
    blobs = base[:4] + [odd] + base[4:]
    tc = _assert_like_reference(blobs, topic, 64)
    assert tc.fast_batches + tc.exact_batches == 1


@pytest.mark.parametrize("blobs", [
    # one message cut where a nested value opens, the next one closing it: one object of two
    [b'{"seq":1,"t":0.0,"debug":[1', b'2],"ux":0.0}', b'{"seq":3},{"seq":4}'],
    # a string running on into the next message
    [b'{"seq":1,"note":"a', b'b","t":0.0}', b'{"seq":2}{"seq":5}'],
    # a message that is two objects, and one that is half of one
    [_js(_meas(1)) + b"," + _js(_meas(2)), _js(_meas(3))[:-1]],
])
def test_a_batch_whose_messages_merge_or_split_is_read_message_by_message(blobs):
    tc = _assert_like_reference(blobs, M, 64)
    assert tc.exact_batches == 1


_VALUES = ["0.1", "null", "true", "false", "1e308", "-1e308", "1e400", "NaN", "Infinity",
           "1" + "0" * 30, "1" + "0" * 5000, "[]", "{}", '"run"', "[1e400]", "3.0", "-0.0",
           "-0", "5e-324", "9007199254740992", "9007199254740993", "1E5", '"\\u00e9"']


def _mutant(rng: random.Random, seq: int) -> bytes:
    msg = _meas(seq)
    keys = list(msg)
    op = rng.randrange(6)
    if op == 0:
        return json.dumps({**msg, rng.choice(keys): "@@"}).replace(
            '"@@"', rng.choice(_VALUES)).encode()
    if op == 1:
        msg.pop(rng.choice(keys))
        return _js(msg)
    if op == 2:
        b = _js(msg)
        return b[:rng.randrange(len(b))]
    if op == 3:
        b = bytearray(_js(msg))
        b[rng.randrange(len(b))] = rng.randrange(256)
        return bytes(b)
    if op == 4:
        return rng.choice([b"[]", b"1", b'"x"', b"null", _js([msg]), b"{}"])
    return _js(msg)[:-1] + f',"x{rng.randrange(3)}":{rng.choice(_VALUES)}}}'.encode()


@pytest.mark.parametrize("seed", range(6))
def test_random_batches_read_as_check_messages_reads_them(seed):
    rng = random.Random(seed)
    blobs = [_js(_meas(i, ux=rng.uniform(-0.3, 0.3), Fx=rng.uniform(-2e5, 2e5)))
             for i in range(600)]
    for _ in range(rng.randrange(1, 12)):
        blobs.insert(rng.randrange(len(blobs)), _mutant(rng, rng.randrange(600)))
    tc = _assert_like_reference(blobs, M, rng.choice([3, 50, 128, 1000]))
    assert tc.fast_batches + tc.exact_batches > 0


def test_random_values_read_bit_for_bit():
    """The fast path's numbers are Python's float() of the text, as check_message's."""
    rng = np.random.default_rng(5)
    vals = np.concatenate([rng.normal(size=300) * 10.0 ** rng.integers(-300, 15, 300),
                           [5e-324, -0.0, 1e15, -1e15, 2.0**-1074, 0.1, 1 / 3]])
    blobs = [_js(_meas(i, ux=float(v))) for i, v in enumerate(vals)]
    _, got = _decoded(blobs, M, 256)
    assert np.array_equal(got["ux"].view(np.int64), vals.view(np.int64))


# -- the record pass against mcap's StreamReader -----------------------------------------------
def _records_of(reader: Any) -> tuple[list[Any], str | None]:
    from mcap.records import Attachment, Channel, Chunk, Footer, Message, Metadata, Schema

    out, err = [], None
    try:
        for r in reader:
            if isinstance(r, Chunk):
                out.append(("chunk", r.compression, bytes(r.data), r.uncompressed_crc,
                            r.message_start_time, r.message_end_time, r.uncompressed_size))
            elif isinstance(r, (Channel, Schema, Metadata, Attachment, Footer, Message)):
                out.append(r)
    except Exception as exc:  # noqa: BLE001 - the error's type is what is compared
        err = type(exc).__name__
    return out, err


def _both(blob: bytes, tmp_path: Path) -> tuple[Any, Any]:
    from mcap.stream_reader import StreamReader

    p = tmp_path / "f.mcap"
    p.write_bytes(blob)
    with p.open("rb") as fh:
        want = _records_of(StreamReader(fh, validate_crcs=True, emit_chunks=True,
                                        record_size_limit=max(len(blob), 1)).records)
    with p.open("rb") as fh:
        got = _records_of(S.mcap_records(fh, max(len(blob), 1)))
    return got, want


def test_the_record_pass_reads_what_mcap_reads(made, tmp_path):
    blob = made["long"].read_bytes()
    got, want = _both(blob, tmp_path)
    assert got == want and got[1] is None and len(got[0]) > 10


def test_the_record_pass_fails_where_mcap_fails_on_a_cut_file(made, tmp_path):
    blob = BRIDGE_LOG.read_bytes()
    rng = random.Random(11)
    cuts = [0, 1, 7, 8, 9, 12, 17, len(blob) - 1, len(blob) - 8, len(blob) - 9]
    cuts += sorted(rng.sample(range(20, len(blob) - 20), 30))
    for cut in cuts:
        got, want = _both(blob[:cut], tmp_path)
        assert got == want and want[1] is not None, cut


def test_the_record_pass_fails_where_mcap_fails_on_a_changed_byte(tmp_path):
    blob = bytearray(BRIDGE_LOG.read_bytes())
    rng = random.Random(12)
    for pos in sorted(rng.sample(range(8, len(blob) - 8), 40)):
        changed = bytearray(blob)
        changed[pos] ^= 0x5A
        got, want = _both(bytes(changed), tmp_path)
        if want[1] is None or want[1] in ("CRCValidationError", "InvalidMagic"):
            assert got == want, pos  # a CRC (chunk or data section) or the magic
        else:  # a length changed: mcap reads on into the next record, this pass stops
            assert got[1] is not None and got[0] == want[0][:len(got[0])], pos


def test_a_log_of_a_killed_recorder_is_read_up_to_its_last_chunk(made):
    with pytest.raises(InputError, match="truncated MCAP"):
        F.RigLog.read(made["killed"])
    log = F.RigLog.read(made["killed"], allow_truncated=True)
    assert log.truncated and log.n == _whole_log_reference(made["killed"]).n
