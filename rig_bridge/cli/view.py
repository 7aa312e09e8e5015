"""``vfs view``: the browser dashboard of a run, live (``--live ws://127.0.0.1:8765``, the stream
of ``vfs replay --live``) or after it (``vfs view run.mcap``). See docs/rig.md, "Watching a
test"."""

from __future__ import annotations

import argparse
import signal
import socket
import sys
import threading
from typing import Any
from urllib.parse import urlsplit

from ..errors import RigError

ORDER = 41
#: the review reads MCAP; the live page needs nothing beyond the standard library
REQUIRES = ("mcap",)
EXTRA = "rig"


def _ws_url(url: str) -> str:
    parts = urlsplit(url)
    if parts.scheme not in ("ws", "wss") or not parts.hostname:
        raise RigError(f"--live: expected a WebSocket URL like ws://127.0.0.1:8765, got {url!r}")
    try:
        parts.port  # noqa: B018 - raises for a bad port
    except ValueError:
        raise RigError(f"--live: bad port in {url!r}") from None
    return url


def _reachable(url: str) -> bool:
    parts = urlsplit(url)
    port = parts.port or (443 if parts.scheme == "wss" else 80)
    try:
        with socket.create_connection((parts.hostname, port), timeout=0.5):
            return True
    except OSError:
        return False


#: the longest --serve-for [s] (a year; threading's wait refuses far larger timeouts)
MAX_SERVE_S = 365 * 86400.0


def _check(args: argparse.Namespace) -> None:
    """The numeric options, before anything is read or served: one line naming the option."""
    from bearing_model.validate import options

    options(args, {"serve_for": {"ge": 0, "le": MAX_SERVE_S},
                   "port": {"integer": True, "ge": 0, "le": 65535}})


def cmd_view(args: argparse.Namespace) -> int:
    from ..watch.view import Review, ViewServer

    _check(args)
    if (args.log is None) == (args.live is None):
        raise RigError("vfs view: give a rig log (vfs view run.mcap) or --live URL"
                       " (vfs view --live ws://127.0.0.1:8765), one of them")
    if args.live is not None:
        url = _ws_url(args.live)
        server = ViewServer({"mode": "live", "ws": url}, host=args.host, port=args.port)
        what, written_by, note = f"live {url}", "", ""
        if not args.quiet and not _reachable(url):
            print(f"vfs view: nothing serves {url} yet (the page connects when vfs replay --live"
                  " starts)", file=sys.stderr, flush=True)
    else:
        said = threading.Event()  # the first lines are out: the thread's come after them

        def done(r: Review) -> None:  # a long log's whole read, in its thread
            said.wait()
            if args.quiet:
                return
            if r.error:
                print(f"vfs view: {args.log}: the whole log could not be read: {r.error} (the "
                      "page keeps the preview)", file=sys.stderr, flush=True)
            else:
                print(f"vfs view: {args.log}: read in {r.read_s:.1f} s, the page shows all of "
                      "it", file=sys.stderr, flush=True)
                if r.meta.get("skipped_text"):
                    print(f"vfs view: {args.log}: {r.meta['skipped_text']}", file=sys.stderr,
                          flush=True)

        review = Review(args.log, on_done=done)
        server = ViewServer({"mode": "review", "log": str(args.log)}, review, host=args.host,
                            port=args.port)
        what = f"review of {args.log}"
        if not review.complete:
            what += "; a preview until the whole log is read, in the background"
        written_by = review.meta["written_by"]
        # said once served: no error line after it (a preview's, when the whole read says it)
        note = review.meta["skipped_text"] if review.complete else ""
    stop = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    if not args.quiet:
        print(f"vfs view: {server.url} ({what}; Ctrl-C to stop)", file=sys.stderr, flush=True)
        if written_by:
            print(f"vfs view: {args.log}: {written_by}", file=sys.stderr, flush=True)
        if note:
            print(f"vfs view: {args.log}: {note}", file=sys.stderr, flush=True)
    if args.log is not None:
        said.set()
    try:
        stop.wait(args.serve_for)
    except KeyboardInterrupt:
        pass
    finally:
        server.close()
    return 0


def register(subparsers: Any) -> None:
    p = subparsers.add_parser("view", help="browser dashboard of a rig run, live or from its log",
                              description="Serve a dashboard page for a browser: live from a"
                              " replay's stream (--live) or the review of a rig log (MCAP).")
    p.add_argument("log", nargs="?", help="rig log (MCAP) to review")
    p.add_argument("--live", metavar="URL", help="a replay's live stream, e.g."
                   " ws://127.0.0.1:8765 (vfs replay --live prints it)")
    p.add_argument("--host", default="127.0.0.1", help="address to serve the page on (default"
                   " 127.0.0.1; another address shows the page to that network)")
    p.add_argument("--port", type=int, default=8766, help="port of the page, 0 to 65535 (default"
                   " 8766; 0 = any free port)")
    p.add_argument("--serve-for", type=float, default=None, metavar="S",
                   help="stop after this many seconds, 0 to 1 year (default: until Ctrl-C)")
    p.add_argument("--quiet", action="store_true", help="nothing on stderr")
    p.set_defaults(func=cmd_view)
