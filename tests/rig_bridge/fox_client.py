"""A test viewer speaking the Foxglove WebSocket protocol (subprotocol ``foxglove.sdk.v1``):
connect (retrying until the server is up), subscribe to every advertised channel, count the
messages per topic and keep the receive times; JSON report on stdout or ``--out``.

``python fox_client.py URL --seconds S [--out FILE] [--stall] [--disconnect-after S]``:
``--stall`` subscribes and then never reads (a viewer whose screen froze);
``--disconnect-after`` drops the connection without a close handshake. Bounded in time; it
only connects to the URL given (127.0.0.1 or a test's own network namespace)."""

from __future__ import annotations

import argparse
import json
import socket
import struct
import sys
import time
from typing import Any


def run(url: str, seconds: float, stall: bool = False, disconnect_after: float | None = None,
        connect_timeout: float = 60.0, ready: Any = None) -> dict[str, Any]:
    """The report of one viewer (``ready``: an event set once it has subscribed)."""
    from websockets.sync.client import connect

    t_end_connect = time.monotonic() + connect_timeout
    while True:
        try:
            ws = connect(url, subprotocols=["foxglove.sdk.v1"], open_timeout=2, max_size=None)
            break
        except (OSError, TimeoutError):
            if time.monotonic() > t_end_connect:
                return {"error": f"could not connect to {url}"}
            time.sleep(0.05)
    rep: dict[str, Any] = {"subprotocol": ws.subprotocol, "channels": {}, "counts": {},
                           "first": {}, "last": {}, "samples": {}, "closed": None}
    with ws:
        chans: dict[int, dict[str, Any]] = {}
        t0 = time.monotonic()
        t_end = t0 + seconds
        try:
            while (rem := t_end - time.monotonic()) > 0:
                if disconnect_after is not None and time.monotonic() - t0 > disconnect_after:
                    ws.socket.shutdown(socket.SHUT_RDWR)  # abrupt: no close handshake
                    ws.socket.close()
                    rep["closed"] = "disconnected by the client"
                    break
                try:
                    m = ws.recv(timeout=min(rem, 0.5))
                except TimeoutError:
                    continue
                now = time.monotonic() - t0
                if isinstance(m, str):
                    d = json.loads(m)
                    if d.get("op") == "advertise":
                        for c in d["channels"]:
                            chans[c["id"]] = c
                            rep["channels"][c["topic"]] = {k: c[k] for k in
                                                           ("encoding", "schemaName",
                                                            "schemaEncoding", "schema")}
                        ws.send(json.dumps({"op": "subscribe", "subscriptions": [
                            {"id": c["id"], "channelId": c["id"]} for c in d["channels"]]}))
                        if ready is not None:
                            ready.set()
                        if stall:
                            time.sleep(max(0.0, t_end - time.monotonic()))
                            rep["closed"] = "stalled (never read)"
                            break
                    continue
                if m[0] != 1:
                    continue
                (sid,) = struct.unpack_from("<I", m, 1)
                c = chans.get(sid)
                if c is None:
                    continue
                topic = c["topic"]
                rep["counts"][topic] = rep["counts"].get(topic, 0) + 1
                rep["first"].setdefault(topic, now)
                rep["last"][topic] = now
                if c["encoding"] == "json":
                    msg = json.loads(m[13:])
                    smp = rep["samples"].setdefault(topic, [])
                    if len(smp) < 5 or (topic == "/bridge/status" and msg.get("state") == "ended"):
                        smp.append(msg)
        except Exception as exc:  # the server closed: the run ended
            rep["closed"] = f"{type(exc).__name__}: {exc}"
    return rep


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("url")
    ap.add_argument("--seconds", type=float, default=30.0)
    ap.add_argument("--out")
    ap.add_argument("--stall", action="store_true")
    ap.add_argument("--disconnect-after", type=float)
    a = ap.parse_args()
    rep = run(a.url, a.seconds, a.stall, a.disconnect_after)
    text = json.dumps(rep)
    if a.out:
        with open(a.out, "w") as fh:
            fh.write(text)
    else:
        print(text)
    return 0 if "error" not in rep else 1


if __name__ == "__main__":
    sys.exit(main())
