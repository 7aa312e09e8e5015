"""Text that a peer sends (a live viewer's WebSocket messages, a CAN device) on its way to the
operator's terminal: escaped and rate-limited.

foxglove-sdk and python-can report what a peer sent through Python's ``logging`` (loggers
``foxglove...`` and ``can...``); with no handler configured, Python prints every such record on
stderr as it is, so a client sending escape sequences writes them to the operator's terminal, as
fast as it likes. :func:`guard_peer_logs` gives those loggers a handler of their own: each
record becomes one line, control characters escaped (``\\x1b``), at most
:data:`MAX_LINE_CHARS` characters, and at most :data:`BURST` lines per :data:`WINDOW_S`
seconds; the records beyond that are counted and their number reported in the next line let
through.
"""

from __future__ import annotations

import logging
import sys
import threading
import time
import unicodedata
from typing import TextIO

#: the loggers through which the libraries report peer-sent text
PEER_LOGGERS = ("foxglove", "can")
#: longest line printed for one record [characters]
MAX_LINE_CHARS = 300
#: lines let through per window
BURST = 5
#: the window of the rate limit [s]
WINDOW_S = 10.0


def escaped(text: str, limit: int = MAX_LINE_CHARS) -> str:
    """``text`` as one printable line: control and other non-printing characters (escape
    sequences, newlines, NUL...) written as ``\\xNN``/``\\uNNNN``, cut to ``limit``
    characters (the cut said with its length)."""
    out = []
    for ch in text:
        if ch.isprintable() and unicodedata.category(ch) not in ("Cf", "Co", "Cs"):
            out.append(ch)
        else:
            out.append(ch.encode("unicode_escape").decode("ascii"))
    s = "".join(out)
    if len(s) > limit:
        s = f"{s[:limit]}... ({len(s)} characters)"
    return s


class PeerTextHandler(logging.Handler):
    """A logging handler that writes each record as one escaped line to ``stream`` (default
    stderr at the time of writing), at most ``burst`` lines per ``window_s`` seconds."""

    def __init__(self, stream: TextIO | None = None, burst: int = BURST,
                 window_s: float = WINDOW_S, level: int = logging.WARNING) -> None:
        super().__init__(level)
        self._stream = stream
        self.burst = burst
        self.window_s = window_s
        self.suppressed = 0
        self._window_start = -float("inf")
        self._in_window = 0
        self._mutex = threading.Lock()

    def emit(self, record: logging.LogRecord) -> None:
        try:
            text = record.getMessage()
        except Exception:  # a record whose arguments do not format: its template
            text = str(record.msg)
        now = time.monotonic()
        with self._mutex:
            if now - self._window_start >= self.window_s:
                self._window_start, self._in_window = now, 0
            if self._in_window >= self.burst:
                self.suppressed += 1
                return
            self._in_window += 1
            more, self.suppressed = self.suppressed, 0
        line = f"{record.name}: {record.levelname.lower()}: {escaped(text)}"
        if more:
            line += f" ({more} more such messages not shown)"
        stream = self._stream or sys.stderr
        try:
            stream.write(line + "\n")
            stream.flush()
        except (OSError, ValueError):
            pass


_INSTALLED: dict[str, PeerTextHandler] = {}


def guard_peer_logs() -> None:
    """Route the :data:`PEER_LOGGERS` through one :class:`PeerTextHandler` each (idempotent);
    they no longer propagate to the root logger's handlers."""
    for name in PEER_LOGGERS:
        if name in _INSTALLED:
            continue
        lg = logging.getLogger(name)
        h = PeerTextHandler()
        lg.addHandler(h)
        lg.propagate = False
        if lg.level == logging.NOTSET:
            lg.setLevel(logging.WARNING)
        _INSTALLED[name] = h


__all__ = ["BURST", "MAX_LINE_CHARS", "PEER_LOGGERS", "WINDOW_S", "PeerTextHandler", "escaped",
           "guard_peer_logs"]
