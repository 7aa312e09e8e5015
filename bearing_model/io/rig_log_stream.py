"""Streaming, column-wise reading of a rig log (issue 31: logs of hours): one linear pass over
the file that keeps, of the topics asked for, only numpy columns; no message is kept as a dict
beyond the batch (:data:`BATCH` messages of one topic) it is decoded in. Topic-free like
:mod:`bearing_model.io.rig_log_read`: :mod:`bearing_model.io.rig_log` passes the topics and
their schemas, and builds its ``RigLog`` from the columns.

Every message of a topic read is checked against its schema with the rules of
:mod:`~bearing_model.io.rig_log_read`, and a message that fails is skipped and counted by reason,
exactly as :func:`~bearing_model.io.rig_log_read.check_messages` does. A batch is decoded one of
two ways, with the same outcome:

- the fast path, for a batch of messages as the rig-log writer writes them: the batch joined
  into one JSON array (:data:`SEP` between the messages) and decoded at once by
  :func:`~bearing_model.io.rig_log_read.load_json`'s decoder; every message one flat object
  (opening with ``{``, closing with ``}``, scalar values only: then each object is exactly its
  message, ``BatchDecoder._fast`` says why) with the first message's keys, checked column by
  column (a ``number`` a finite float or int within ``MAX_MAGNITUDE`` or ``null``, an
  ``integer`` an int within ``MAX_INTEGER``, a ``string`` one of its ``enum``); ASCII only, no
  message over ``MAX_MESSAGE_BYTES``;
- anything else (a bad message, another key set, a nested value, a whole float in an integer
  field, non-ASCII text): the whole batch through ``check_messages`` itself.

The columns of a topic are those :func:`bearing_model.io.rig_log._columns` gives for the same
messages: the schema's ``number`` and ``integer`` fields present in any checked message (NaN
where a message lacks one), then the fields the schema does not name, of the first checked
message, whose every value is a finite number or null; ``integer`` columns without a gap stay
``int64``. ``keep`` limits the columns kept (every field is still checked).

Files up to :data:`~.rig_log_read.MAX_STREAM_LOG_BYTES` are read (the whole-log readers stop at
``MAX_LOG_BYTES``).
"""

from __future__ import annotations

import math
import os
import struct
import zlib
from collections import Counter, deque
from collections.abc import Callable, Collection, Iterable, Iterator, Mapping
from dataclasses import dataclass, field
from operator import itemgetter
from typing import Any

import numpy as np

from ..machine import idle_cores
from .rig_log_read import (
    JSON_DECODE,
    MAX_INTEGER,
    MAX_MAGNITUDE,
    MAX_MESSAGE_BYTES,
    RECORD_HEAD,
    check_messages,
    check_size,
    field_kind,
    message_spans,
    note_record,
)

#: messages of one topic decoded together
BATCH = 2048

_NONE = type(None)
_NUMBER_TYPES = frozenset((float, int, _NONE))
_SCALAR_TYPES = frozenset((float, int, _NONE, str, bool))
#: What the messages of a batch are joined with (:func:`join`): no JSON text holds it inside a
#: value (a newline in a string is escaped).
SEP = b"\n,\n"


def join(blobs: list[bytes]) -> tuple[bytes, np.ndarray]:
    """A batch of messages as one buffer: ``blobs`` joined by :data:`SEP`, and their lengths."""
    return SEP.join(blobs), np.fromiter(map(len, blobs), dtype=np.int64, count=len(blobs))


@dataclass
class ColumnScan:
    """What one pass over a file holds (the records of :class:`~.rig_log_read.Scan` but the
    messages): per topic read, its columns (``columns``), or its checked messages as dicts
    (``records``, for the topics asked for so: a run's few events), the number of checked
    messages (``counts``) and of the skipped ones by reason (``skipped``)."""

    schemas: dict[int, Any] = field(default_factory=dict)
    channels: dict[int, Any] = field(default_factory=dict)
    metadata: dict[str, dict[str, str]] = field(default_factory=dict)
    attachments: dict[str, bytes] = field(default_factory=dict)
    complete: bool = False
    error: BaseException | None = None
    columns: dict[str, dict[str, np.ndarray]] = field(default_factory=dict)
    records: dict[str, list[dict[str, Any]]] = field(default_factory=dict)
    counts: dict[str, int] = field(default_factory=dict)
    skipped: dict[str, dict[str, int]] = field(default_factory=dict)


class BatchDecoder:
    """The check and decode of a batch of one topic's raw messages against its ``schema``
    (:meth:`decode`: the fast path, else ``check_messages`` itself); no state between batches,
    so that a helper process can run it (:func:`read_columns`' ``workers``)."""

    def __init__(self, schema: Mapping[str, Any]) -> None:
        self.schema = schema
        self.props: dict[str, Any] = dict(schema.get("properties", {}))
        self.kinds = {k: field_kind(p) for k, p in self.props.items()}
        self.enums = {k: frozenset(p["enum"]) for k, p in self.props.items() if "enum" in p}
        self.required = tuple(schema.get("required", ()))

    def decode(self, joined: bytes, lens: np.ndarray) -> tuple[Any, ...]:
        """The batch of messages ``joined`` by :data:`SEP` (:func:`join`; ``lens`` the
        messages' lengths): ``("fast", n, columns, keys)`` (every message checked by column),
        or ``("exact", checked messages as dicts, {reason: count} of the others)``."""
        got = self._fast(joined, lens)
        if got is not None:
            return ("fast", *got)
        ends = np.cumsum(lens + len(SEP)) - len(SEP)
        blobs = [joined[a:b] for a, b in zip((ends - lens).tolist(), ends.tolist(), strict=True)]
        good, bad = check_messages(blobs, self.schema)
        return ("exact", good, dict(bad))

    # -- the fast path ---------------------------------------------------------------------------
    def _fast(self, joined: bytes, lens: np.ndarray
              ) -> tuple[int, dict[str, np.ndarray], tuple[str, ...]] | None:
        """The batch decoded as one JSON array ``[m1, m2, ...]`` (each message ASCII, within
        ``MAX_MESSAGE_BYTES``, opening with ``{`` and closing with ``}``, the messages
        separated by :data:`SEP`, a newline, a comma and a newline) and checked by column; None
        when the batch needs the exact path. When that array holds one flat object (scalar
        values only) per message, each object is exactly its message: an object that ran on
        into the next message would meet that message's ``{`` where a key must be (or the
        newline inside a string), and one message making two objects would add one to the
        count."""
        n = int(lens.size)
        ends = np.cumsum(lens + len(SEP)) - len(SEP)  # one past each message's last byte
        if not n or int(lens.min()) < 1 or int(lens.max()) > MAX_MESSAGE_BYTES:
            return None
        raw = np.frombuffer(joined, dtype=np.uint8)
        if not (np.all(raw[ends - lens] == 0x7B) and np.all(raw[ends - 1] == 0x7D)):
            return None
        if not joined.isascii():
            return None
        try:
            objs = JSON_DECODE("[" + joined.decode("ascii") + "]")
        except (ValueError, RecursionError):
            return None
        if type(objs) is not list or len(objs) != n or set(map(type, objs)) != {dict}:
            return None
        keys = tuple(objs[0])
        if len(keys) < 2 or set(map(len, objs)) != {len(keys)}:
            return None
        if not set(self.required) <= set(keys):
            return None
        try:
            rows = list(map(itemgetter(*keys), objs))  # KeyError: another key set
        except KeyError:
            return None
        del objs
        cols: dict[str, np.ndarray] = {}
        for k, col in zip(keys, zip(*rows, strict=True), strict=True):
            a = self._fast_column(k, col)  # a nested value fails here: flat objects only
            if a is None:
                return None
            if a.size:
                cols[k] = a
        return n, cols, keys

    def _fast_column(self, k: str, col: tuple[Any, ...]) -> np.ndarray | None:
        """The column ``k`` of a batch, checked: its array (empty for a checked string), an
        object array for another field's value that is no finite number (not a column), or None
        when the batch needs the exact path."""
        types = set(map(type, col))
        kind = self.kinds.get(k, "") if k in self.props else None
        try:
            if kind == "number":
                if not types <= _NUMBER_TYPES:
                    return None
                a = np.array(col, dtype=float)  # null -> NaN
                return None if np.any(np.abs(a) > MAX_MAGNITUDE) else a  # inf too
            if kind == "integer":
                if types != {int}:
                    return None
                a = np.array(col, dtype=np.int64)
                return None if np.any((a > MAX_INTEGER) | (a < -MAX_INTEGER)) else a
            if kind == "string":
                if types != {str} or (k in self.enums and not set(col) <= self.enums[k]):
                    return None
                return np.empty(0)
            if kind is not None:  # object, array, a type the fast path does not check
                return None
            if not types <= _SCALAR_TYPES:
                return None  # a nested value (the depth bound): the exact path
            if types <= _NUMBER_TYPES:
                a = np.array(col, dtype=float)
                if not np.any(np.abs(a) > MAX_MAGNITUDE):
                    return a
            return np.array([None], dtype=object)
        except OverflowError:  # an int beyond int64 / float: the exact path says why
            return None if kind is not None else np.array([None], dtype=object)


class TopicColumns:
    """The checked messages of one topic as columns, a batch at a time (:meth:`add`, or
    :meth:`merge` of a :meth:`BatchDecoder.decode` run elsewhere), assembled by :meth:`result`
    (the module's docstring says which)."""

    def __init__(self, schema: Mapping[str, Any], keep: Collection[str] | None = None) -> None:
        self.decoder = BatchDecoder(schema)
        self.props, self.kinds = self.decoder.props, self.decoder.kinds
        self.keep = None if keep is None else frozenset(keep)
        self.n = 0
        self.bad: Counter[str] = Counter()
        #: a column's values so far (``n`` of them; the rest capacity)
        self.bufs: dict[str, np.ndarray] = {}
        #: the rows the whole topic is expected to have (``read_columns``' estimate): capacity
        self.rows_hint = 0
        self.present: set[str] = set()
        self.first_unknown: list[str] | None = None  # the first checked message's other keys
        self.not_numeric: set[str] = set()
        self.fast_batches = self.exact_batches = 0

    def add(self, blobs: list[bytes]) -> None:
        """Check and decode one batch of raw messages."""
        if blobs:
            self.merge(self.decoder.decode(*join(blobs)))

    def merge(self, decoded: tuple[Any, ...]) -> None:
        """One batch's :meth:`BatchDecoder.decode` appended (the batches in the file's order)."""
        if decoded[0] == "exact":
            _, good, bad = decoded
            self.exact_batches += 1
            self.bad.update(bad)
            if not good:
                return
            n, cols = len(good), self._dict_columns(good)
            keys: Iterable[str] = good[0]
        else:
            _, n, cols, keys = decoded
            self.fast_batches += 1
        if self.first_unknown is None:
            self.first_unknown = [k for k in keys if k not in self.props]
        stored: dict[str, np.ndarray] = {}
        for k, a in cols.items():
            if k in self.props:
                if self.kinds[k] in ("number", "integer"):
                    self.present.add(k)
                    if self.keep is None or k in self.keep:
                        stored[k] = a
            elif k in self.first_unknown and k not in self.not_numeric:
                if a.dtype == object:  # a value that is not a finite number or null
                    self.not_numeric.add(k)
                    self.bufs.pop(k, None)
                elif self.keep is None or k in self.keep:
                    stored[k] = a
        self._store(n, stored)

    def _capacity(self, need: int, now: int = 0) -> int:
        hint = int(self.rows_hint * 1.02) + BATCH if self.rows_hint else 2 * need
        return max(need, hint, int(now * 1.25))

    def _store(self, n: int, stored: dict[str, np.ndarray]) -> None:
        """A batch's columns appended to the topic's (NaN where a batch lacks one): buffers
        grown in a few large steps, not a list of arrays per batch joined at the end, whose
        freed memory the allocator would keep (hundreds of MB for an hour at 1 kHz)."""
        a0, a1 = self.n, self.n + n
        for k in self.bufs.keys() | stored.keys():
            buf, a = self.bufs.get(k), stored.get(k)
            if buf is None:
                whole = a0 == 0 and a is not None and a.dtype == np.int64
                buf = np.empty(self._capacity(a1), dtype=np.int64 if whole else float)
                if a0:
                    buf[:a0] = math.nan
            elif buf.shape[0] < a1:
                new = np.empty(self._capacity(a1, buf.shape[0]), dtype=buf.dtype)
                new[:a0] = buf[:a0]
                buf = new
            if buf.dtype == np.int64 and (a is None or a.dtype != np.int64):
                buf = buf.astype(float)  # an integer column with a gap: NaN
            buf[a0:a1] = math.nan if a is None else a
            self.bufs[k] = buf
        self.n = a1

    # -- the exact path ---------------------------------------------------------------------------
    def _dict_columns(self, good: list[dict[str, Any]]) -> dict[str, np.ndarray]:
        """Columns of checked messages (typed by ``check_message``)."""
        cols: dict[str, np.ndarray] = {}
        for k, kind in self.kinds.items():
            if kind not in ("number", "integer") or not any(k in m for m in good):
                continue
            vals = [m.get(k, math.nan) for m in good]
            whole = kind == "integer" and all(k in m for m in good)
            cols[k] = np.array(vals, dtype=np.int64 if whole else float)
        unknown = self.first_unknown if self.first_unknown is not None else [
            k for k in good[0] if k not in self.props]
        for k in unknown:
            vals = [m.get(k) for m in good]
            cols[k] = (np.array(vals, dtype=float) if all(map(_finite, vals))
                       else np.array([None], dtype=object))
        return cols

    # -- assembly ---------------------------------------------------------------------------------
    def result(self) -> dict[str, np.ndarray]:
        """The topic's columns, in the order of ``rig_log._columns`` (the buffers handed over:
        a view when little capacity is left unused, else a copy of the values)."""
        names = [k for k, kind in self.kinds.items() if kind in ("number", "integer")
                 and k in self.present]
        names += [k for k in self.first_unknown or () if k not in self.not_numeric]
        out: dict[str, np.ndarray] = {}
        for k in names:
            buf = self.bufs.pop(k, None)
            if buf is None:
                continue  # not kept
            out[k] = buf[:self.n] if buf.shape[0] <= 1.05 * self.n + BATCH else buf[:self.n].copy()
            del buf
        self.bufs = {}
        return out


def _finite(v: Any) -> bool:
    return v is None or (isinstance(v, (int, float)) and not isinstance(v, bool)
                         and abs(v) <= MAX_MAGNITUDE)


def _chunk_walk(chunk: Any, wanted: Mapping[int, list[bytes]]) -> bool:
    """The messages of the channels ``wanted`` in a chunk that
    :func:`~.rig_log_read.message_spans` reads, appended to their lists; False (nothing
    appended) for any other chunk, which mcap reads (``rig_log_read.scan``'s rule)."""
    spans = message_spans(chunk)
    if spans is None:
        return False
    data = chunk.data
    for cid, body, end in spans:
        lst = wanted.get(cid)
        if lst is not None:
            lst.append(data[body + 22:end])
    return True


_MAGIC = b"\x89MCAP0\r\n"
_CHUNK_HEAD = struct.Struct("<QQQII")  # start, end, uncompressed size, CRC, compression length


def mcap_records(fh: Any, limit: int) -> Iterator[Any]:
    """The records of an MCAP file as mcap's ``StreamReader(fh, validate_crcs=True,
    emit_chunks=True, record_size_limit=limit)`` gives those a rig-log reader uses (chunks,
    messages outside chunks, schemas, channels, metadata, attachments, the footer), raising what
    it raises on a file that is not MCAP, cut (a killed recorder: a record cut short is read by
    mcap itself) or of a bad data-section CRC, at a fraction of its cost: one read per record,
    the data section's CRC over whole records, the message indexes and other summary records
    skipped unparsed (mcap parses each index entry with two reads). A record whose parts claim
    more bytes than the record has ends the pass (``ValueError``; mcap would read on)."""
    from io import BytesIO

    from mcap.data_stream import ReadDataStream
    from mcap.exceptions import EndOfFile, InvalidMagic, RecordLengthLimitExceeded
    from mcap.opcode import Opcode as O
    from mcap.records import Attachment, Channel, Chunk, DataEnd, Footer, Message, Metadata, Schema
    from mcap.stream_reader import CRCValidationError, StreamReader

    simple: dict[int, Any] = {O.CHANNEL: Channel, O.SCHEMA: Schema, O.METADATA: Metadata,
                              O.ATTACHMENT: Attachment, O.FOOTER: Footer}

    def magic(b: bytes) -> None:  # mcap's read_magic on what a read gave
        if not b:
            raise EndOfFile()
        if struct.unpack("<8B", b) != tuple(_MAGIC):
            raise InvalidMagic(struct.unpack("<8B", b))

    head_of = RECORD_HEAD.unpack
    first = fh.read(8)
    magic(first)
    crc: int | None = zlib.crc32(first)  # of the data section so far (None after its end)
    while True:
        head = fh.read(9)
        if len(head) < 9:
            if len(head) <= 1:
                raise EndOfFile()
            struct.unpack("<Q", head[1:])  # mcap's read8 of what is left: struct.error
        opcode, length = head_of(head)
        if length > limit:
            raise RecordLengthLimitExceeded(opcode, length, limit)
        body = fh.read(length)
        if len(body) < length:  # the file ends inside the record: mcap's reader says how
            for _ in StreamReader(BytesIO(head + body), skip_magic=True, emit_chunks=True,
                                  record_size_limit=limit).records:
                pass
            raise EndOfFile()
        if opcode == O.DATA_END and crc is not None:
            (want,) = struct.unpack_from("<I", body)
            if want not in (0, crc):
                raise CRCValidationError(expected=want, actual=crc, record=DataEnd(want))
            crc = None
        elif crc is not None:
            crc = zlib.crc32(body, zlib.crc32(head, crc))
        if opcode == O.CHUNK:
            start, end, usize, ucrc, clen = _CHUNK_HEAD.unpack_from(body)
            (dlen,) = struct.unpack_from("<Q", body, 32 + clen)
            if 40 + clen + dlen > length:
                raise ValueError(f"chunk data of {dlen} bytes in a record of {length}")
            yield Chunk(compression=str(body[32:32 + clen], "utf-8"),
                        data=body[40 + clen:40 + clen + dlen], message_end_time=end,
                        message_start_time=start, uncompressed_crc=ucrc,
                        uncompressed_size=usize)
        elif opcode == O.MESSAGE:
            yield Message.read(ReadDataStream(BytesIO(body)), length)
        elif opcode in simple:
            rec = simple[opcode].read(ReadDataStream(BytesIO(body)))
            yield rec
            if opcode == O.FOOTER:
                magic(fh.read(8))
                return


#: Files smaller than this [bytes] are decoded in the reading process alone (by default).
PARALLEL_BYTES = 64 << 20
#: The helper processes' decoders (set in each by :func:`_pool_init`).
_POOL_DECODERS: dict[str, BatchDecoder] = {}


def _pool_init(schemas: Mapping[str, Mapping[str, Any]]) -> None:
    _POOL_DECODERS.update({t: BatchDecoder(sch) for t, sch in schemas.items()})


def _pool_decode(topic: str, joined: bytes, lens: np.ndarray) -> tuple[Any, ...]:
    return _POOL_DECODERS[topic].decode(joined, lens)


def default_workers(size: int) -> int:
    """Helper processes for a file of ``size`` bytes: one per idle core this process may run on
    (at most 4; :func:`idle_cores` says how many are idle), none for a file under
    :data:`PARALLEL_BYTES`, on one core, on a busy machine (the helpers cost about a third more
    CPU in all, and where the machine is shared out by process group they take no more of it),
    or when another thread runs here (no fork then). The environment variable
    ``VFS_READ_WORKERS`` (a number; 0: none) overrides it for a file over the size."""
    import threading

    forced = os.environ.get("VFS_READ_WORKERS", "").strip()
    if forced.isdigit() and size >= PARALLEL_BYTES and threading.active_count() == 1:
        return min(int(forced), 8)
    cores = (len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity")
             else os.cpu_count() or 1)
    if size < PARALLEL_BYTES or cores < 2 or threading.active_count() > 1:
        return 0
    idle = idle_cores(cores)
    if idle < 1.5:
        return 0
    return min(int(idle + 0.5), 4)


def _pool(workers: int, schemas: Mapping[str, Mapping[str, Any]]) -> Any:
    """A pool of ``workers`` forked helper processes that decode batches, or None (no helper
    asked for, or no ``fork`` here)."""
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    if workers <= 0 or not schemas or "fork" not in multiprocessing.get_all_start_methods():
        return None
    return ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("fork"),
                               initializer=_pool_init, initargs=(dict(schemas),))


def read_columns(path: Any, schemas: Mapping[str, Mapping[str, Any]], *,
                 errors: tuple[type[BaseException], ...],
                 records: Collection[str] = (),
                 keep: Mapping[str, Collection[str] | None] | None = None,
                 workers: int | None = None) -> ColumnScan:
    """One linear pass over the rig log at ``path`` (:func:`mcap_records`: CRCs checked; a
    killed, footer-less file up to its last complete chunk; the first of ``errors`` ends the
    pass and is kept in ``error``): the messages of the topics of ``schemas`` (topic -> JSON
    schema) checked and decoded into columns (:class:`TopicColumns`), those of ``records``
    into checked dicts; ``keep[topic]`` limits a topic's columns. The file is bounded first
    (:data:`~.rig_log_read.MAX_STREAM_LOG_BYTES`). ``workers`` helper processes (default
    :func:`default_workers`; 0: none) decode the batches while this one reads the file; the
    batches are merged in the file's order, so the columns are the same either way."""
    size = check_size(path, streaming=True)
    s = ColumnScan()
    cols = {t: TopicColumns(sch, (keep or {}).get(t)) for t, sch in schemas.items()
            if t not in records}
    recs: dict[str, list[bytes]] = {t: [] for t in records if t in schemas}
    pending: dict[str, list[bytes]] = {t: [] for t in cols}
    wanted: dict[int, list[bytes]] = {}  # channel id -> its topic's pending (or records) list
    n_workers = default_workers(size) if workers is None else workers
    pool = _pool(n_workers, {t: schemas[t] for t in cols})
    inflight: deque[tuple[str, Any]] = deque()  # (topic, future), in the file's order

    def channel(rec: Any) -> None:
        s.channels[rec.id] = rec
        lst = pending.get(rec.topic, recs.get(rec.topic))
        if lst is not None:
            wanted[rec.id] = lst
        else:
            wanted.pop(rec.id, None)

    def flush(pos: int | None) -> None:
        """Full batches decoded (every pending one at the end: ``pos`` None)."""
        for t, lst in pending.items():
            if lst and (pos is None or len(lst) >= BATCH):
                tc = cols[t]
                if pool is None:
                    tc.add(lst)
                else:  # one buffer to the helper, not a list of objects to pickle
                    inflight.append((t, pool.submit(_pool_decode, t, *join(lst))))
                lst.clear()
                if pos:  # the rest of the file like what was read of it
                    tc.rows_hint = int((tc.n + BATCH * len(inflight)) * size / pos)
        while inflight and (pos is None or len(inflight) > 4 * n_workers):
            t, fut = inflight.popleft()
            cols[t].merge(fut.result())

    try:
        _scan(path, size, s, wanted, channel, flush, errors)
        flush(None)
    finally:
        if pool is not None:
            pool.shutdown(wait=True, cancel_futures=True)
    for t, tc in cols.items():
        s.columns[t] = tc.result()
        s.counts[t] = tc.n
        if tc.bad:
            s.skipped[t] = dict(tc.bad)
    for t, blobs in recs.items():
        good, bad = check_messages(blobs, schemas[t])
        s.records[t] = good
        s.counts[t] = len(good)
        if bad:
            s.skipped[t] = dict(bad)
    return s


def _scan(path: Any, size: int, s: ColumnScan, wanted: Mapping[int, list[bytes]],
          channel: Callable[[Any], None], flush: Callable[[int], None],
          errors: tuple[type[BaseException], ...]) -> None:
    """:func:`read_columns`' pass over the file: the records into ``s``, the messages of the
    channels ``wanted`` onto their lists, ``channel(record)`` for a channel record,
    ``flush(file position)`` after each record; the first of ``errors`` raised by the reading
    is kept in ``s.error``."""
    from mcap.records import Channel, Chunk, Message, Schema
    from mcap.stream_reader import breakup_chunk

    with open(path, "rb") as fh:
        records_of = mcap_records(fh, max(size, 1))
        while True:
            crecs: list[Any] = []
            try:  # only the reading can end the pass (a truncated tail, not MCAP at all)
                rec = next(records_of)
                if isinstance(rec, Chunk) and not _chunk_walk(rec, wanted):
                    crecs = breakup_chunk(rec, validate_crc=True)
            except StopIteration:
                break
            except errors as exc:
                s.error = exc
                break
            for r in crecs or (rec,):
                if isinstance(r, Message):
                    if r.channel_id in wanted:
                        wanted[r.channel_id].append(bytes(r.data))
                elif isinstance(r, Channel):
                    channel(r)
                elif isinstance(r, Schema):
                    s.schemas[r.id] = r
                else:
                    note_record(s, r)
            flush(max(fh.tell(), 1))


__all__ = ["BATCH", "PARALLEL_BYTES", "SEP", "BatchDecoder", "ColumnScan", "TopicColumns",
           "default_workers", "join", "mcap_records", "read_columns"]
