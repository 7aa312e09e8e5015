"""Peer text on the operator's terminal (issue 33): a live client that sends escape sequences
(100 messages made `vfs replay` print 2 MB of them) reaches stderr escaped, one line a record,
rate-limited (rig_bridge.watch.terminal)."""

from __future__ import annotations

import io
import logging
import subprocess
import sys
import textwrap

from rig_bridge.watch.terminal import BURST, MAX_LINE_CHARS, PeerTextHandler, escaped


def test_escaped_writes_control_characters_as_escapes() -> None:
    s = escaped("a\x1b[31mred\x00\nb\u202e" + "x" * 1000)
    assert "\x1b" not in s and "\x00" not in s and "\n" not in s and "\u202e" not in s
    assert s.startswith("a\\x1b[31mred\\x00\\nb\\u202e")
    assert s.endswith("(1025 characters)") and len(s) < MAX_LINE_CHARS + 40
    assert escaped("µ = 0.06, Fx 12 kN") == "µ = 0.06, Fx 12 kN"  # printable text unchanged


def test_the_handler_rate_limits_and_counts() -> None:
    out = io.StringIO()
    lg = logging.getLogger("test-peer-text")
    lg.propagate = False
    h = PeerTextHandler(out, burst=3, window_s=3600.0)
    lg.addHandler(h)
    try:
        for i in range(50):
            lg.error("peer said \x1b[2J %d", i)
        h._window_start = -float("inf")  # the next window
        lg.error("later")
    finally:
        lg.removeHandler(h)
    lines = out.getvalue().splitlines()
    assert len(lines) == 4 and all("\x1b" not in ln for ln in lines)
    assert lines[-1].endswith("later (47 more such messages not shown)")


CLIENT = textwrap.dedent("""
    import asyncio, json, sys, time
    import websockets
    from rig_bridge.watch.live import LiveServer

    srv = LiveServer(port=0)

    async def go():
        async with websockets.connect(srv.url, subprotocols=["foxglove.sdk.v1"]) as ws:
            await asyncio.wait_for(ws.recv(), 5)
            for i in range(100):
                await ws.send(json.dumps({"op": "\\x1b[31mEVIL\\x1b[2J" + "A" * 20000}))
            await asyncio.sleep(1.0)

    asyncio.run(go())
    srv.close()
""")


def test_a_hostile_live_client_reaches_stderr_escaped_and_bounded() -> None:
    r = subprocess.run([sys.executable, "-c", CLIENT], capture_output=True, text=True,
                       timeout=120)
    assert r.returncode == 0, r.stderr[-2000:]
    assert "\x1b" not in r.stderr
    lines = r.stderr.splitlines()
    assert 1 <= len(lines) <= BURST and "\\x1b[31mEVIL" in lines[0], lines[:3]
    assert len(r.stderr) < BURST * (MAX_LINE_CHARS + 200)
