"""The log is the truth of the bus (issue 29 item 3): every frame the bridge puts on the bus,
captured and decoded with cantools from the project's DBC (not the bridge's own codec), against
the MCAP log of the same run. The setpoints agree exactly, value for value (the log holds what
was sent, quantised as the DBC says, not the unrounded command); the CMD frames' ``seq`` counts
them (0, 1, 2, ... mod 256)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import cantools
import pytest

from bearing_model.io.rig_log import SETPOINT_TOPIC, read_log
from rig_bridge import run_simulated
from rig_bridge.clock import VirtualClock
from rig_bridge.link.codec import CMD_ID, DBC_CLASSIC, DBC_FD

PROTOCOL = "smoke"  # a whole run, short


def _captured_run(tmp_path: Path, fd: bool, **kw: Any) -> tuple[list[tuple[int, bytes]], Path]:
    """The bridge's frames (arbitration id, data) in the order sent, and the run's log."""
    frames: list[tuple[int, bytes]] = []

    def tap(br: Any) -> None:
        send = br.bus.send

        def capture(msg: Any, timeout: float | None = None) -> None:
            frames.append((msg.arbitration_id, bytes(msg.data)))
            send(msg, timeout)

        br.bus.send = capture

    log = tmp_path / "run.mcap"
    s = run_simulated(PROTOCOL, log=log, clock=VirtualClock(), fd=fd, setup=tap,
                      **kw)
    assert s["end_reason"] == "completed", s["end_reason"]
    return frames, log


def _decoded_setpoints(db: Any, frames: list[tuple[int, bytes]], modulo: int
                       ) -> list[tuple[int, float, float, float]]:
    """(seq mod ``modulo``, ux, uy, W) of every setpoint frame, by cantools."""
    out = []
    for fid, data in frames:
        msg = db.get_message_by_frame_id(fid)
        if not msg.name.startswith("SETPOINT"):
            continue
        v = db.decode_message(fid, data, decode_choices=False)
        if msg.name == "SETPOINT_FD4":
            out += [((v["seq"] + j) % modulo, v[f"ux{j}"], v[f"uy{j}"], v[f"W{j}"])
                    for j in range(v["count"])]
        else:
            out.append((v["seq"], v["ux"], v["uy"], v["W"]))
    return out


@pytest.mark.parametrize("fd", [False, True], ids=["classic", "fd"])
def test_the_logged_setpoints_are_the_frames_sent(tmp_path: Path, fd: bool) -> None:
    frames, log = _captured_run(tmp_path, fd)
    db = cantools.database.load_file(str(DBC_FD if fd else DBC_CLASSIC))
    modulo = 65536 if fd else 256
    sent = _decoded_setpoints(db, frames, modulo)
    logged = [(m["seq"] % modulo, m["ux"], m["uy"], m["W"])
              for m in read_log(log)["messages"][SETPOINT_TOPIC]]
    assert len(logged) > 1000
    assert sent == logged  # exactly: the same floats, in the same order
    # on the DBC's grid (the protocol's own W is not: 1227184.63 N in this run)
    du, dw = (1e-9, 0.05) if fd else (1e-6, 1000.0)
    for _, ux, _, w in logged:
        assert abs(ux / du - round(ux / du)) < 1e-6 and abs(w / dw - round(w / dw)) < 1e-6


def test_the_cmd_frames_count_themselves(tmp_path: Path) -> None:
    """RESET, RUN, the END(s) and the two STOPs of a run: seq 0, 1, 2, ... (the rig, or a
    capture, tells a lost or repeated command frame)."""
    frames, _ = _captured_run(tmp_path, False)
    db = cantools.database.load_file(str(DBC_CLASSIC))
    cmds = [db.decode_message(fid, data, decode_choices=False)
            for fid, data in frames if fid == CMD_ID]
    assert len(cmds) >= 5
    assert [c["seq"] for c in cmds] == [k % 256 for k in range(len(cmds))]
    assert [c["command"] for c in cmds[:2]] == [5, 1]  # reset, run
    assert [c["command"] for c in cmds[-2:]] == [3, 3]  # the two stops
