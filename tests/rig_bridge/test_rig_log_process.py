"""The run's log written by a process of its own (rig_bridge.log_writer behind McapLogger):
the same content as the format's writer gets from the same calls, a SIGKILL of either process,
a stopped writer (SIGSTOP) that never stalls the control side."""

from __future__ import annotations

import copy
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from bearing_model.io.rig_log import (
    EVENT_TOPIC,
    MEASUREMENT_TOPIC,
    SETPOINT_TOPIC,
    RigLogWriter,
    read_log,
)
from rig_bridge import run_simulated
from rig_bridge.clock import VirtualClock
from rig_bridge.log import McapLogger
from rig_bridge.playback import bridge as playback

SHORT = {"name": "short", "W": 1.227e6,
         "segments": [{"type": "harmonic", "amplitude": 0.1, "frequency": 0.5, "cycles": 1}]}
META = {"bearing": {"name": "g2", "weight_N": 7.85e5}}


def _meas(i: int) -> dict:
    return {"seq": i, "t": i * 1e-3, "ux": 1e-3 * i, "uy": 0.0, "vx": 0.1, "vy": 0.0,
            "W": 1.2e6, "Fx": 5e4, "Fy": 0.0, "t_rig": i * 1e-3, "underruns": 0}


def _gone(pid: int, timeout: float = 20.0) -> bool:
    """Wait until process ``pid`` has ended: gone, or a zombie whose every thread has exited
    (until then its files are open)."""
    t_end = time.monotonic() + timeout
    while time.monotonic() < t_end:
        try:
            state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
            threads = len(os.listdir(f"/proc/{pid}/task"))
        except (FileNotFoundError, ProcessLookupError):
            return True
        if state in ("Z", "X") and threads <= 1:
            return True
        time.sleep(0.02)
    return False


class _Recording(McapLogger):
    """McapLogger that also keeps every call, to write them again with the format's writer."""

    calls: list[tuple] = []
    start: tuple = ()

    def __init__(self, path, metadata=None, attachments=None, **kw):
        super().__init__(path, metadata, attachments, **kw)
        type(self).start = (metadata, attachments, self.topics, self.chunk_size)
        type(self).calls = []

    def log(self, topic, msg, log_time_ns=None, publish_time_ns=None):
        t = self.now_ns() if log_time_ns is None else log_time_ns
        type(self).calls.append((topic, t, copy.deepcopy(msg), publish_time_ns))
        super().log(topic, msg, t, publish_time_ns)

    def add_metadata(self, name, data):
        type(self).calls.append(("", 0, (name, copy.deepcopy(data)), None))
        super().add_metadata(name, data)


def test_same_content_as_the_format_writer_from_the_same_calls(tmp_path, monkeypatch):
    monkeypatch.setattr(playback, "McapLogger", _Recording)
    log = tmp_path / "run.mcap"
    s = run_simulated(SHORT, log=log, clock=VirtualClock())
    assert s["end_reason"] == "completed" and "log_error" not in s
    meta, att, topics, chunk = _Recording.start
    ref = tmp_path / "ref.mcap"
    with open(ref, "wb") as fh:  # what the writer thread did with these calls, in this process
        w = RigLogWriter(fh, library="vfs-twin rig_bridge", chunk_size=chunk)
        w.start(meta, att, topics=topics, time_ns=0)
        for topic, t, msg, pub in _Recording.calls:
            if topic:
                w.write(topic, msg, t, t if pub is None else pub)
            else:
                w.add_metadata(*msg)
        w.finish()
    a, b = read_log(log), read_log(ref)
    assert a["complete"] and b["complete"]
    assert a["metadata"] == b["metadata"] and a["attachments"] == b["attachments"]
    assert a["messages"].keys() == b["messages"].keys()
    for k in ("messages", "log_times", "publish_times"):
        for topic in a["messages"]:
            for x, y in zip(a[k][topic], b[k][topic], strict=True):
                assert x == y, (k, topic)
    assert s["log_messages"] == sum(len(m) for m in a["messages"].values())
    assert len(a["messages"][MEASUREMENT_TOPIC]) == s["n_measurements"]


_CONTROL = textwrap.dedent("""\
    import sys, time
    from rig_bridge.log import McapLogger
    sys.path.insert(0, {here!r})
    from test_rig_log_process import META, _meas
    lg = McapLogger({path!r}, META, [("a.txt", "text/plain", b"hi")], chunk_size=4096)
    for i in range({n}):
        lg.log("/rig/measurement", _meas(i), 1_000_000 * (i + 1))
    lg.flush()
    while lg.backlog():
        time.sleep(0.01)
        lg.flush()
    print(lg.writer_pid, flush=True)
    time.sleep(60)
    """)


def test_sigkill_of_the_control_process_leaves_a_finished_log(tmp_path):
    """The writer sees the pipe end and finishes the file: complete, every message handed
    over in it."""
    path, n = tmp_path / "killed.mcap", 3000
    code = _CONTROL.format(here=str(Path(__file__).parent), path=str(path), n=n)
    ctl = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
    try:
        writer = int(ctl.stdout.readline())
    finally:
        ctl.send_signal(signal.SIGKILL)
        ctl.wait()
    assert _gone(writer)
    out = read_log(path)
    assert out["complete"] and out["error"] is None
    assert [m["seq"] for m in out["messages"][MEASUREMENT_TOPIC]] == list(range(n))
    assert out["metadata"]["bearing"]["name"] == "g2" and out["attachments"]["a.txt"] == b"hi"


def test_sigkill_of_the_writer_is_reported_and_the_run_goes_on(tmp_path):
    path = tmp_path / "w.mcap"
    lg = McapLogger(path, META, chunk_size=4096)
    for i in range(2000):
        lg.log(MEASUREMENT_TOPIC, _meas(i), 1_000_000 * (i + 1))
    lg.flush()
    t_end = time.monotonic() + 20.0  # the writer has started and written a few chunks
    while path.stat().st_size < 200_000 and time.monotonic() < t_end:
        time.sleep(0.02)
    os.kill(lg.writer_pid, signal.SIGKILL)
    assert _gone(lg.writer_pid)
    for i in range(2000, 3000):  # never raises
        lg.log(MEASUREMENT_TOPIC, _meas(i), 1_000_000 * (i + 1))
    lg.finish({"n_measurements": 3000})
    assert lg.n_lost > 0 and lg.lost_at_ns is not None
    assert "killed by SIGKILL" in str(lg.error) and "s into the log" in str(lg.error)
    out = read_log(path)  # readable up to its last complete chunk
    assert not out["complete"]
    seq = [m["seq"] for m in out["messages"][MEASUREMENT_TOPIC]]
    assert len(seq) > 500 and seq == list(range(len(seq)))


def test_a_run_whose_writer_is_killed_completes_and_says_so(tmp_path):
    log = tmp_path / "run.mcap"

    def kill_writer_later(br):
        def kill():  # once the file holds a few chunks
            t_end = time.monotonic() + 20.0
            while log.stat().st_size < 200_000 and time.monotonic() < t_end:
                time.sleep(0.01)
            os.kill(br.state.logger.writer_pid, signal.SIGKILL)
            _gone(br.state.logger.writer_pid)
        br.clock.call_later(2.0, kill)

    s = run_simulated(SHORT, log=log, clock=VirtualClock(), setup=kill_writer_later)
    assert s["end_reason"] == "completed" and s["seq_gaps"] == 0
    assert "killed by SIGKILL" in s["log_error"]
    assert "the log is lost from then on" in s["log_error"]
    out = read_log(log)
    assert not out["complete"]
    assert 0 < len(out["messages"].get(SETPOINT_TOPIC, ())) < s["n_setpoints"]


def test_a_stopped_writer_never_stalls_the_control_side(tmp_path):
    """SIGSTOP: the pipe and then the backlog fill; log() stays a few microseconds, the rest is
    dropped and counted; after SIGCONT the log is finished with what was kept."""
    path = tmp_path / "stopped.mcap"
    lg = McapLogger(path, META, max_backlog_bytes=256 << 10)
    time.sleep(0.5)
    os.kill(lg.writer_pid, signal.SIGSTOP)
    try:
        n, worst, worst_cpu = 20000, 0.0, 0.0
        t0 = time.perf_counter()
        for i in range(n):
            t, c = time.perf_counter(), time.thread_time()
            lg.log(MEASUREMENT_TOPIC, _meas(i), 1_000_000 * (i + 1))
            worst_cpu = max(worst_cpu, time.thread_time() - c)
            worst = max(worst, time.perf_counter() - t)
        total = time.perf_counter() - t0
    finally:
        os.kill(lg.writer_pid, signal.SIGCONT)
    lg.log(EVENT_TOPIC, {"seq": n, "kind": "stop", "level": "info", "message": "done"})
    lg.finish({"n_measurements": n})
    print(f"\nstopped writer: {n} log() calls in {total * 1e3:.0f} ms, worst {worst * 1e3:.2f} ms"
          f" ({worst_cpu * 1e3:.2f} ms CPU), dropped {lg.n_dropped}")
    assert lg.n_dropped > 0 and lg.n_sent + lg.n_dropped == n + 1
    # a wait for the writer would be forever; the wall-time bounds are generous for a machine
    # loaded with real-time processes, the CPU time of a call is not theirs
    assert worst < 0.5 and total < 10.0 and worst_cpu < 0.02
    assert "dropped" in str(lg.error)
    out = read_log(path)
    assert out["complete"]
    kept = sum(len(m) for m in out["messages"].values())
    assert kept == lg.n_written == lg.n_sent
    assert out["metadata"]["summary"]["log_dropped"] == str(lg.n_dropped)


def test_numpy_scalars_arrive_as_numbers(tmp_path):
    np = pytest.importorskip("numpy")
    path = tmp_path / "np.mcap"
    lg = McapLogger(path)
    lg.log(EVENT_TOPIC, {"seq": np.int64(1), "kind": "k", "level": "info", "message": "m",
                         "data": {"x": np.float64(0.5)}}, 5)
    lg.log(MEASUREMENT_TOPIC, {**_meas(2), "Fx": np.float64(0.25)}, 6)
    lg.add_metadata("extra", {"y": np.float32(2.0)})
    lg.finish()
    assert lg.error is None and lg.n_written == 2
    out = read_log(path)
    assert out["messages"][EVENT_TOPIC][0]["data"] == {"x": 0.5}
    assert out["messages"][MEASUREMENT_TOPIC][0] == {**_meas(2), "Fx": 0.25}
    assert out["metadata"]["extra"] == {"y": "2.0"}
