"""The reading half of the rig-log format (``docs/rig-log-format.md``), the parts that need no
topic name: the linear pass over an MCAP file (:func:`scan`), the bounded JSON decode of one
message (:func:`load_json`) and the check of a decoded message against a JSON schema of the
kind :data:`bearing_model.io.rig_log.SCHEMAS` holds (:func:`check_message`,
:func:`check_messages`). :mod:`bearing_model.io.rig_log` owns the topics and schemas, applies
these per topic and re-exports the public names of this module.

What the check accepts, per schema type (what the writer, ``RigLogWriter``, writes):

- ``number``: a JSON number with ``|x| <= MAX_MAGNITUDE`` (1e15, SI units), or ``null``, which
  the writer writes for NaN and inf and which reads as NaN; a number that overflows to inf
  (``1e400``) is refused;
- ``integer``: a whole number (``3`` or ``3.0``) with ``|x| <= MAX_INTEGER`` (2^53); never
  ``null`` (the writer writes integers as they are);
- ``string`` (with ``enum``: one of its values), ``object``, ``array`` (each item by
  ``items``): that JSON type, never ``null``;
- the message: a JSON object (UTF-8, at most ``MAX_MESSAGE_BYTES``, nested at most
  ``MAX_DEPTH`` deep, no ``NaN``/``Infinity`` literals) with every ``required`` field; fields
  the schema does not name are kept unchecked (additive format changes).

A message that fails is not an error of the log: the readers skip it and count it by reason
(:class:`MessageError`'s text, e.g. ``"field 'ux' not a number"``). Whole files are bounded
before they are read: over ``MAX_LOG_BYTES`` is a one-line :class:`InputError` naming the file.
"""

from __future__ import annotations

import json
import math
import os
import struct
import zlib
from collections import Counter, defaultdict
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..errors import InputError, VFSError

#: largest log file the whole-log readers open [bytes] (2 GiB: about 45 minutes at 1 kHz):
#: ``read_log``, ``log_arrays``, ``scan``
MAX_LOG_BYTES = 1 << 31
#: largest log file the streaming reader opens [bytes] (16 GiB: about 7 hours at 1 kHz with
#: the twin's predictions): ``read_rig_log`` (:mod:`~bearing_model.io.rig_log_stream`), which
#: keeps numpy columns only (the calibration about 90 bytes a tick)
MAX_STREAM_LOG_BYTES = 1 << 34
#: largest message [bytes] (a measurement is about 300 bytes; an event with its data ~1 KB)
MAX_MESSAGE_BYTES = 1 << 20
#: deepest nesting of a message (the message object itself is depth 1; an event's ``data`` 2)
MAX_DEPTH = 16
#: largest magnitude of a ``number`` field (SI units: no measurement comes near it, and its
#: squares and sums stay finite)
MAX_MAGNITUDE = 1e15
#: largest magnitude of an ``integer`` field (exact as a float)
MAX_INTEGER = 1 << 53


class MessageError(VFSError, ValueError):
    """A message that does not match its schema; the text is the reason it is counted under."""


# --------------------------------------------------------------------------------------------
@dataclass
class Scan:
    """The records of one linear pass over a file, up to the first unreadable one."""

    schemas: dict[int, Any] = field(default_factory=dict)
    channels: dict[int, Any] = field(default_factory=dict)
    # topic, log_time, data, publish_time
    messages: list[tuple[str, int, bytes, int]] = field(default_factory=list)
    metadata: dict[str, dict[str, str]] = field(default_factory=dict)
    attachments: dict[str, bytes] = field(default_factory=dict)
    complete: bool = False  # the footer was reached
    error: BaseException | None = None

    def by_topic(self) -> dict[str, list[bytes]]:
        out: dict[str, list[bytes]] = defaultdict(list)
        for topic, _, data, _ in self.messages:
            out[topic].append(data)
        return out


def check_size(path: str | os.PathLike[str], streaming: bool = False) -> int:
    """The size of the log file at ``path`` [bytes]; :class:`InputError` naming the file when it
    is over :data:`MAX_LOG_BYTES` (``streaming``: :data:`MAX_STREAM_LOG_BYTES`)."""
    size = os.stat(path).st_size
    limit, name = ((MAX_STREAM_LOG_BYTES, "MAX_STREAM_LOG_BYTES") if streaming
                   else (MAX_LOG_BYTES, "MAX_LOG_BYTES"))
    if size > limit:
        raise InputError(f"{os.fspath(path)}: {size} bytes, over the rig-log readers' limit of "
                         f"{limit} bytes ({name}, docs/rig-log-format.md)")
    return size


def scan(path: str | os.PathLike[str], errors: tuple[type[BaseException], ...]) -> Scan:
    """Read every record with mcap's ``StreamReader`` (CRCs checked; works on killed,
    footer-less files), stopping at the first of ``errors``, which is kept in ``error``. The
    file is bounded first (:func:`check_size`); no record may claim more than the file holds."""
    from mcap.records import Channel, Chunk, Message, Schema
    from mcap.stream_reader import StreamReader

    size = check_size(path)
    s = Scan()
    topics: dict[int, str] = {}
    append = s.messages.append

    def channel_record(rec: Any) -> bool:
        """A Message, Channel or Schema record (in a chunk or not) taken; else False."""
        if isinstance(rec, Message):
            append((topics.get(rec.channel_id, f"#{rec.channel_id}"), rec.log_time, rec.data,
                    rec.publish_time))
        elif isinstance(rec, Channel):
            s.channels[rec.id] = rec
            topics[rec.id] = rec.topic
        elif isinstance(rec, Schema):
            s.schemas[rec.id] = rec
        else:
            return False
        return True

    with open(path, "rb") as fh:
        try:
            for rec in StreamReader(fh, validate_crcs=True, emit_chunks=True,
                                    record_size_limit=max(size, 1)).records:
                if isinstance(rec, Chunk):
                    msgs = _chunk_messages(rec)
                    if msgs is not None:  # the common chunk: messages only, read at once
                        for cid, log_time, data, publish_time in msgs:
                            append((topics.get(cid, f"#{cid}"), log_time, data, publish_time))
                        continue
                    for crec in _breakup_chunk(rec):  # anything else: mcap's own reading
                        channel_record(crec)
                elif not channel_record(rec):
                    note_record(s, rec)
        except errors as exc:  # truncated tail after a kill, or not MCAP at all
            s.error = exc
    return s


#: MCAP's message record: its opcode, the head of every record (opcode, length), the message's
#: own head (channel id, sequence, log time, publish time)
MESSAGE_OPCODE = 0x05
RECORD_HEAD = struct.Struct("<BQ")
_MESSAGE_HEAD = struct.Struct("<HIQQ")
_CHANNEL_ID = struct.Struct("<H")


def _breakup_chunk(chunk: Any) -> list[Any]:
    """The records of ``chunk`` as mcap's ``StreamReader`` gives them (its CRC checked)."""
    from mcap.stream_reader import breakup_chunk

    return breakup_chunk(chunk, validate_crc=True)


def note_record(s: Any, rec: Any) -> bool:
    """A metadata, attachment or footer record of a pass, noted in ``s`` (its ``metadata``,
    ``attachments``, ``complete``); False for a record of another kind."""
    from mcap.records import Attachment, Footer, Metadata

    if isinstance(rec, Metadata):
        s.metadata[rec.name] = dict(rec.metadata)
    elif isinstance(rec, Attachment):
        s.attachments[rec.name] = bytes(rec.data)
    elif isinstance(rec, Footer):
        s.complete = True
    else:
        return False
    return True


def message_spans(chunk: Any) -> list[tuple[int, int, int]] | None:
    """``(channel id, start of the record's body, its end)`` of every record of an
    uncompressed ``chunk`` whose CRC holds and whose records are all whole messages (what the
    rig-log writer writes; a message's data is ``chunk.data[body + 22:end]``), read with one
    struct per record; None for any other chunk, which mcap's own reader reads (and raises on).
    mcap's reader costs about ten times as much per message (a stream object, a dataclass,
    several reads per record)."""
    data = chunk.data
    if chunk.compression != "" or (chunk.uncompressed_crc != 0
                                   and zlib.crc32(data) != chunk.uncompressed_crc):
        return None
    head, cid_of = RECORD_HEAD.unpack_from, _CHANNEL_ID.unpack_from
    pos, end = 0, len(data)
    out: list[tuple[int, int, int]] = []
    while pos < end:
        if end - pos < 9:
            return None
        opcode, length = head(data, pos)
        body = pos + 9
        if opcode != MESSAGE_OPCODE or length < 22 or body + length > end:
            return None
        out.append((cid_of(data, body)[0], body, body + length))
        pos = body + length
    return out


def _chunk_messages(chunk: Any) -> list[tuple[int, int, bytes, int]] | None:
    """``(channel id, log time, data, publish time)`` of every message of a chunk
    :func:`message_spans` reads; None for any other chunk (:func:`_breakup_chunk`)."""
    spans = message_spans(chunk)
    if spans is None:
        return None
    data, msg_head = chunk.data, _MESSAGE_HEAD.unpack_from
    view = memoryview(data)
    out = []
    for _cid, body, end in spans:
        cid, _seq, log_time, publish_time = msg_head(data, body)
        out.append((cid, log_time, bytes(view[body + 22:end]), publish_time))
    return out


# --------------------------------------------------------------------------------------------
def _depth(obj: Any, limit: int) -> int:
    """The nesting depth of a decoded JSON value (a scalar 0, ``[]`` 1), counted without
    recursion up to ``limit + 1``."""
    deepest, todo = 0, [(obj, 1)]
    while todo:
        v, d = todo.pop()
        if isinstance(v, (dict, list)):
            deepest = max(deepest, d)
            if deepest > limit:
                break
            todo.extend((x, d + 1) for x in (v.values() if isinstance(v, dict) else v))
    return deepest


def _no_constant(name: str) -> Any:
    raise ValueError(f"{name} is not JSON")


#: ``json.loads(raw, parse_constant=_no_constant)`` builds a decoder per call (a keyword
#: argument): the one decoder, with bytes decoded as ``json.loads`` decodes them
_DECODER = json.JSONDecoder(parse_constant=_no_constant)
#: :func:`load_json`'s decoder on a text, unbounded (``ValueError`` for invalid JSON): the
#: streaming reader decodes a batch of messages joined into one JSON array with it.
JSON_DECODE = _DECODER.decode


def load_json(data: bytes | str, max_depth: int = MAX_DEPTH,
              max_bytes: int = MAX_MESSAGE_BYTES) -> Any:
    """Decode one JSON text, bounded: :class:`MessageError` (``"over 1048576 bytes"``,
    ``"nested deeper than 16"``, ``"not JSON"``) instead of a large allocation, a recursion
    error or Python's ``NaN``/``Infinity`` extensions."""
    raw = data.encode() if isinstance(data, str) else bytes(data)
    if len(raw) > max_bytes:
        raise MessageError(f"over {max_bytes} bytes")
    try:
        # json.loads's encoding detection: a text opening with "{" then not a NUL byte is
        # UTF-8 (no BOM or UTF-16/32 pattern can start so)
        enc = ("utf-8" if raw[:1] == b"{" and raw[1:2] != b"\x00"
               else json.detect_encoding(raw))
        val = _DECODER.decode(raw.decode(enc, "surrogatepass"))
    except RecursionError:  # the C decoder's own guard, at about the interpreter's limit
        raise MessageError(f"nested deeper than {max_depth}") from None
    except ValueError:  # invalid JSON or UTF-8, an int of too many digits
        raise MessageError("not JSON") from None
    if (raw.count(b"[") + raw.count(b"{") > max_depth  # else it cannot be deeper
            and _depth(val, max_depth) > max_depth):
        raise MessageError(f"nested deeper than {max_depth}")
    return val


def field_kind(sch: Mapping[str, Any]) -> Any:
    """The ``type`` of a property schema, a nullable one's (``["number", "null"]``) as its
    non-null type: every number field reads ``null`` as NaN (the writer's NaN, a lost value)."""
    kind = sch.get("type")
    if isinstance(kind, list):
        rest = [k for k in kind if k != "null"]
        return rest[0] if len(rest) == 1 else None
    return kind


def _value(v: Any, sch: Mapping[str, Any], name: str) -> Any:
    """``v`` checked against the property schema ``sch`` (:mod:`this module's rules
    <bearing_model.io.rig_log_read>`): the typed value, or :class:`MessageError`."""
    kind = field_kind(sch)
    if kind == "number":
        if v is None:
            return math.nan  # the writer's NaN / inf
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise MessageError(f"field {name!r} not a number")
        if isinstance(v, float) and not math.isfinite(v):
            raise MessageError(f"field {name!r} not finite")
        if abs(v) > MAX_MAGNITUDE:
            raise MessageError(f"field {name!r} beyond {MAX_MAGNITUDE:g}")
        return float(v)
    if kind == "integer":
        if isinstance(v, float) and math.isfinite(v) and v.is_integer():
            v = int(v)
        if isinstance(v, bool) or not isinstance(v, int):
            raise MessageError(f"field {name!r} not an integer")
        if abs(v) > MAX_INTEGER:
            raise MessageError(f"field {name!r} beyond {MAX_INTEGER}")
        return v
    if kind == "string":
        if not isinstance(v, str):
            raise MessageError(f"field {name!r} not a string")
        if "enum" in sch and v not in sch["enum"]:
            raise MessageError(f"field {name!r} not one of {', '.join(sch['enum'])}")
        return v
    if kind == "object":
        if not isinstance(v, dict):
            raise MessageError(f"field {name!r} not an object")
        return v
    if kind == "array":
        if not isinstance(v, list):
            raise MessageError(f"field {name!r} not an array")
        items = sch.get("items", {})
        return [_value(x, items, f"{name}[]") for x in v]
    return v


def check_message(msg: Any, schema: Mapping[str, Any]) -> dict[str, Any]:
    """The decoded message ``msg`` checked against the object ``schema`` (required fields, the
    type of every field the schema names): a typed copy (``null`` numbers as NaN, whole floats
    in integer fields as int), or :class:`MessageError` giving the first reason."""
    if not isinstance(msg, dict):
        raise MessageError("not a JSON object")
    for k in schema.get("required", ()):
        if k not in msg:
            raise MessageError(f"lack field {k!r}")
    out = dict(msg)
    for k, sch in schema.get("properties", {}).items():
        if k in msg:
            v = msg[k]
            kind = field_kind(sch)
            # the common cases at once (what _value returns for them: the value itself)
            if kind == "number" and type(v) is float and -MAX_MAGNITUDE <= v <= MAX_MAGNITUDE:
                continue  # finite (NaN and inf fail the comparison) and within the bound
            if kind == "integer" and type(v) is int and -MAX_INTEGER <= v <= MAX_INTEGER:
                continue
            out[k] = _value(v, sch, k)
    return out


def check_messages(blobs: Iterable[bytes], schema: Mapping[str, Any]
                   ) -> tuple[list[dict[str, Any]], Counter[str]]:
    """Decode and check every message of a topic (:func:`load_json`, :func:`check_message`):
    the typed messages that match ``schema``, in order, and the count of the others by
    reason."""
    good: list[dict[str, Any]] = []
    bad: Counter[str] = Counter()
    for b in blobs:
        try:
            good.append(check_message(load_json(b), schema))
        except MessageError as exc:
            bad[str(exc)] += 1
    return good, bad


def skipped_text(skipped: Mapping[str, Mapping[str, int]]) -> str:
    """One line for the skipped messages ``{topic: {reason: count}}``: ``"3 messages skipped
    (not matching the rig-log schema): /rig/measurement: 2 field 'ux' not a number, 1 not
    JSON"``; ``""`` for none."""
    n = sum(sum(r.values()) for r in skipped.values())
    if not n:
        return ""
    parts = [f"{topic}: " + ", ".join(f"{c} {why}" for why, c in sorted(
        reasons.items(), key=lambda kv: (-kv[1], kv[0]))) for topic, reasons in skipped.items()]
    return (f"{n} message{'s' if n != 1 else ''} skipped (not matching the rig-log schema): "
            + "; ".join(parts))


# --------------------------------------------------------------------------------------------
def on_seq(src_seq: Any, values: Any, seq: np.ndarray) -> np.ndarray:
    """``values`` (keyed by ``src_seq``) at each of ``seq``; NaN where there is none. Keys that
    are ``seq`` itself (a setpoint per measurement, the common case) or already strictly
    increasing are not sorted again (an hour at 1 kHz: hundreds of MB of index arrays)."""
    s = np.asarray(src_seq, dtype=np.int64)
    if s.size == 0:
        return np.full(seq.size, np.nan)
    v = np.asarray(values, dtype=float)
    if s.shape == seq.shape and np.array_equal(s, seq):
        return v.copy() if v is values else v
    if s.size > 1 and not np.all(s[1:] > s[:-1]):
        o = np.argsort(s)
        s, v = s[o], v[o]
    idx = np.clip(np.searchsorted(s, seq), 0, s.size - 1)
    return np.where(s[idx] == seq, v[idx], np.nan)


def fnum(md: Mapping[str, str], key: str) -> float | None:
    """The metadata value ``md[key]`` as a finite float, else None."""
    try:
        v = float(md[key])
    except (KeyError, ValueError):
        return None
    return v if math.isfinite(v) else None


def json_meta(md: Mapping[str, str] | None, path: str, name: str) -> dict[str, Any] | None:
    """The ``json`` value of a metadata record as an object (None when absent or not an
    object); :class:`InputError` naming ``name.json`` when it is not JSON (bounded as a
    message, :func:`load_json`, with a deeper nesting allowed)."""
    if not md or "json" not in md:
        return None
    try:
        val = load_json(md["json"], max_depth=64, max_bytes=MAX_LOG_BYTES)
    except MessageError as exc:
        raise InputError(f"{path}: metadata '{name}.json' is {exc}") from None
    return val if isinstance(val, dict) else None


def schema_units(schema_data: bytes) -> dict[str, str]:
    """Units declared in a JSON schema's properties, if any: a ``unit`` or ``units`` key (an
    older log's, another writer's) or a description that begins with ``[unit]`` (this
    format's since version 1.1)."""
    try:
        sch = load_json(schema_data, max_depth=64, max_bytes=MAX_LOG_BYTES)
    except MessageError:
        return {}
    props = sch.get("properties", {}) if isinstance(sch, dict) else {}
    out = {}
    for k, p in props.items() if isinstance(props, dict) else ():
        if isinstance(p, dict):
            u = p.get("unit", p.get("units"))
            d = p.get("description")
            if not isinstance(u, str) and isinstance(d, str) and d.startswith("["):
                u = d[1:d.find("]")] if "]" in d else None
            if isinstance(u, str):
                out[k] = u
    return out


def check_log_units(log: Any) -> None:
    """Plausibility checks of a log's samples (a ``RigLog``: ``path`` and the ``Samples``
    arrays) that catch a wrong unit (mm for m, kN for N, mm/s for m/s): raise
    :class:`InputError` naming the field."""
    p = log.path
    peak_u = float(np.max(np.hypot(log.ux, log.uy)))
    if peak_u > 5.0:
        raise InputError(f"{p}: inconsistent units: displacement up to {peak_u:g} (expected "
                         "metres; mm?)", field="ux")
    Wm = float(np.median(log.W))
    if not Wm > 0:
        raise InputError(f"{p}: inconsistent units or sign: median vertical load W = {Wm:g} N "
                         "(compression must be positive)", field="W")
    # velocity against the time derivative of displacement: regress du/dt on v (noise and
    # glitches in du/dt do not bias the slope); a unit mix-up is a factor of ~1000
    if log.n > 20:
        for u, v, name in ((log.ux, log.vx, "vx"), (log.uy, log.vy, "vy")):
            du = np.gradient(u, log.t)
            vv = float(np.dot(v, v))
            if float(np.ptp(u)) < 1e-3:
                continue  # hardly any motion along this axis (sensor noise only)
            k = float(np.dot(du, v)) / vv if vv > 0 else math.inf
            if not 0.2 < k < 5.0:
                raise InputError(
                    f"{p}: inconsistent units: the time derivative of the displacement is {k:.3g}"
                    f" x '{name}' (expected 1; m/s vs m?)", field=name)
    # horizontal force over vertical load: friction + restoring force stays well below W
    F = np.hypot(log.Fx, log.Fy)
    ratio = float(np.percentile(F, 95)) / Wm
    if ratio > 1.5:
        raise InputError(f"{p}: inconsistent units: 95th-percentile |F| / median W = {ratio:.3g} "
                         "(expected < 0.5; F and W in the same unit, N?)", field="Fx")
    if peak_u > 1e-3 and 0 < ratio < 1e-3:
        raise InputError(f"{p}: inconsistent units: 95th-percentile |F| / median W = {ratio:.2e}"
                         " (F in kN and W in N?)", field="Fx")



def sample_chunks(path: str | os.PathLike[str], topics: tuple[str, ...], key_topic: str,
                  event_topic: str, max_chunks: int
                  ) -> tuple[dict[str, list[bytes]], dict[str, dict[str, str]], bool] | None:
    """The messages of ``topics`` in at most ``max_chunks`` chunks of the MCAP file at
    ``path`` that hold ``key_topic``, evenly spread over it (the summary's chunk index says
    where they are; only they are read, their CRCs checked), and those of ``event_topic`` in the
    whole file when they are in at most ``max_chunks`` chunks (else only the picked chunks').
    Returns (messages by topic, ``event_topic`` included; the metadata records; whether chunks
    were left out), or None for a file without a summary or chunk index (a killed recorder's,
    or not MCAP). A file without ``key_topic`` is an :class:`InputError`; so is one that fails
    while its chunks are read."""
    from mcap.data_stream import ReadDataStream
    from mcap.exceptions import McapError
    from mcap.reader import SeekingReader
    from mcap.records import Chunk, Message
    from mcap.stream_reader import breakup_chunk

    failures = (McapError, EOFError, ValueError, OSError, struct.error)
    blobs: dict[str, list[bytes]] = {t: [] for t in (*topics, event_topic)}
    metadata: dict[str, dict[str, str]] = {}
    try:
        with open(path, "rb") as fh:
            try:
                reader = SeekingReader(fh, validate_crcs=True)
                summary = reader.get_summary()
            except failures:
                return None  # no footer (a killed recorder) or not MCAP: the whole read
            if summary is None or not summary.chunk_indexes:
                return None
            topic_of = {c.id: c.topic for c in summary.channels.values()}
            key = {i for i, t in topic_of.items() if t == key_topic}
            if not key:
                raise InputError(f"{path}: missing topic '{key_topic}' (topics: "
                                 f"{', '.join(sorted(set(topic_of.values()))) or 'none'})")
            for m in reader.iter_metadata():
                metadata[m.name] = dict(m.metadata)
            with_key = [c for c in summary.chunk_indexes if key & set(c.message_index_offsets)]
            picked = {with_key[round(x)].chunk_start_offset for x in np.linspace(
                0, len(with_key) - 1, min(max_chunks, len(with_key)))}
            ev = {i for i, t in topic_of.items() if t == event_topic}
            with_ev = {c.chunk_start_offset for c in summary.chunk_indexes
                       if ev & set(c.message_index_offsets)}
            if len(with_ev) > max_chunks:  # a run that logged events all along
                with_ev = set()
            for offset in sorted(picked | with_ev):
                fh.seek(offset + 1 + 8)  # past the record's opcode and length
                for r in breakup_chunk(Chunk.read(ReadDataStream(fh)), validate_crc=True):
                    if not isinstance(r, Message):
                        continue
                    t = topic_of.get(r.channel_id)
                    if t == event_topic or (t in blobs and offset in picked):
                        blobs[t].append(r.data)
    except failures as exc:
        raise InputError(f"{path}: not a readable MCAP file ({type(exc).__name__}: "
                         f"{exc})".splitlines()[0]) from None
    return blobs, metadata, len(picked) < len(with_key)

__all__ = ["JSON_DECODE", "MAX_DEPTH", "MAX_INTEGER", "MAX_LOG_BYTES", "MAX_MAGNITUDE",
           "MAX_MESSAGE_BYTES", "MAX_STREAM_LOG_BYTES", "MESSAGE_OPCODE", "MessageError",
           "RECORD_HEAD", "Scan", "check_log_units", "check_message", "check_messages",
           "check_size", "field_kind", "fnum", "json_meta", "load_json", "message_spans",
           "note_record", "on_seq", "sample_chunks", "scan", "schema_units", "skipped_text"]
