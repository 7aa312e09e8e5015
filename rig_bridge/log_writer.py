"""The MCAP writer process of a run's log (:class:`rig_bridge.log.McapLogger` starts it).

Run as a script (``python -P log_writer.py DATA_FD FILE_FD STATUS_FD``), it imports only the
format (:mod:`bearing_model.io.rig_log`), reads records from the pipe ``DATA_FD`` and writes
them with :class:`~bearing_model.io.rig_log.RigLogWriter` to the open file ``FILE_FD``. A record
is a 4-byte little-endian length and the pickled payload (faster than marshal, and exact for
numpy scalars, which marshal turns into bytes), a tuple: ``(START, metadata, attachments,
time_ns, topics, chunk_size)`` first, then ``(topic, log_time_ns, msg, publish_time_ns)`` per
message or ``(METADATA, name, data)``. End of file on the pipe (the control process closed it,
or died) ends the log: ``finish()`` in a ``finally`` (a SIGTERM too), so a SIGKILL of the
control process leaves a complete file with everything it had handed over. Every write
reaches the OS at once: a SIGKILL of this process leaves the file readable up to its last
complete chunk. At the end one JSON line ``{"n_written": n, "error": str | null, "cpu_s": s}``
goes to ``STATUS_FD``. SIGINT is ignored (a Ctrl-C of the terminal is the control process's to
handle; it then closes the pipe).
"""

from __future__ import annotations

import contextlib
import json
import os
import pickle
import resource
import signal
import struct
import sys
import time
from types import FrameType
from typing import Any

START = "__start__"  # the first record
METADATA = "__metadata__"  # a metadata record
HEADER = struct.Struct("<I")
READ_SIZE = 1 << 20
#: after a read that emptied the pipe, the writer sleeps this long [s] before the next one: the
#: records gather in the pipe meanwhile, and the control process's writes wake no reader (a
#: wake-up per record costs the sender more than the record, on a VM an inter-processor
#: interrupt)
BATCH_S = 0.01


_PLAIN = frozenset((float, int, str, bool, type(None), list, dict))


def plain(msg: dict[str, Any]) -> dict[str, Any]:
    """``msg`` with its numpy scalar values as Python numbers (pickle takes a numpy scalar 20-50
    times as long as a float; the JSON is the same); ``msg`` itself when it has none."""
    for v in msg.values():
        if type(v) not in _PLAIN:
            return {k: v.item() if type(v).__module__ == "numpy" and hasattr(v, "item") else v
                    for k, v in msg.items()}
    return msg


def encode(record: tuple[Any, ...]) -> bytes:
    """One record as the pipe carries it."""
    data = pickle.dumps(record, protocol=pickle.HIGHEST_PROTOCOL)
    return HEADER.pack(len(data)) + data


class FlushingFile:
    """Binary file whose every write reaches the OS at once (so a SIGKILL loses nothing that
    the writer has written; the mcap Writer would wrap a raw file in its own buffer)."""

    def __init__(self, fd: int) -> None:
        self._f = os.fdopen(fd, "wb")

    def write(self, data: bytes) -> int:
        n = self._f.write(data)
        self._f.flush()
        return n

    def tell(self) -> int:
        return self._f.tell()

    def flush(self) -> None:
        self._f.flush()

    def close(self) -> None:
        self._f.close()


def _terminate(signum: int, frame: FrameType | None) -> None:
    raise SystemExit(128 + signum)


def run(data_fd: int, file_fd: int) -> tuple[int, BaseException | None]:
    """Write the log from the pipe ``data_fd`` until its end; ``(messages written, error)``."""
    from bearing_model.io.rig_log import RigLogWriter
    from bearing_model.io.rig_log_read import MessageError

    fh = FlushingFile(file_fd)
    w: RigLogWriter | None = None
    n = 0
    error: BaseException | None = None
    buf = bytearray()
    try:
        while True:
            chunk = os.read(data_fd, READ_SIZE)
            if not chunk:
                break  # EOF; a partial record at the end (a killed sender) is dropped
            buf += chunk
            pos, end = 0, len(buf)
            with memoryview(buf) as mv:
                while end - pos >= 4:
                    (size,) = HEADER.unpack_from(mv, pos)
                    if end - pos - 4 < size:
                        break
                    with mv[pos + 4:pos + 4 + size] as body:
                        rec = pickle.loads(body)
                    pos += 4 + size
                    kind = rec[0]
                    if w is None:
                        if kind != START:
                            raise MessageError(f"first record is {kind!r}, not the start")
                        _, meta, att, t_ns, topics, chunk_size = rec
                        w = RigLogWriter(fh, library="vfs-twin rig_bridge", chunk_size=chunk_size)
                        w.start(meta, att, time_ns=t_ns, topics=topics)
                    elif kind == METADATA:
                        w.add_metadata(rec[1], rec[2])
                    else:
                        w.write(kind, rec[2], rec[1], rec[3])
                        n += 1
            del buf[:pos]
            if len(chunk) < READ_SIZE:
                time.sleep(BATCH_S)
    except BaseException as exc:  # reported in the status line
        error = exc
    finally:
        try:
            if w is not None:
                w.finish()
        except Exception as exc:  # noqa: BLE001 - the first error is the one reported
            error = error or exc
        finally:
            fh.close()
    return n, error


def main(argv: list[str]) -> int:
    with contextlib.suppress(AttributeError, OSError):  # never a real-time policy inherited
        os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, _terminate)
    data_fd, file_fd, status_fd = (int(a) for a in argv)
    n, error = run(data_fd, file_fd)
    use = resource.getrusage(resource.RUSAGE_SELF)
    status = {"n_written": n, "error": None if error is None else repr(error),
              "cpu_s": use.ru_utime + use.ru_stime}
    try:
        os.write(status_fd, (json.dumps(status) + "\n").encode())
    except OSError:
        pass
    return 0 if error is None else 1


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
