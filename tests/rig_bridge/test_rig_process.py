"""rig-sim and replay as two processes over python-can's udp_multicast, inside a private network
namespace created by the test (``unshare -n``; lo up; 224.0.0.0/4 routed to lo). Multicast is
never used in the default namespace. Skipped when unshare is not permitted.

The streams between the processes are real time (marker ``realtime``, realtime_check.py): their
runs' own counters first (no underrun with a 1 s look-ahead, the clock ratio within 1 %), reruns,
then the diagnosis. The killed bridge's log, the rig-sim's exit on silence and a
replay without a rig assert no timing and run with ``make test``. A killed bridge's log is
finished by its writer process (rig_bridge.log_writer), which outlives it."""

from __future__ import annotations

import json
import os

import numpy as np
import pytest
from netns import finished_log, needs_netns
from netns import run_in_netns as _run_in_netns
from realtime_check import assert_kept_real_time, realtime_attempts

from rig_bridge import read_log

pytestmark = pytest.mark.integration


def _summary(path):
    return json.loads(path.read_text()) if path.exists() else None


def _eucentre(d):
    """rig-sim and replay of eucentre-harmonic in a fresh namespace: (result, log, summary)."""
    d.mkdir()
    log = d / "xp.mcap"
    summ = d / "summary.json"
    # the rig and the bridge on their own cores (as on a lab PC); with one core, no pinning.
    # The rig-sim stands for a real-time controller (--realtime, best effort); the replay
    # streams 1 s ahead so that this shared machine's own stalls (up to 0.4 s seen) do not end
    # the run (the timing acceptance with the default 50 ms is test_rig_timing.py)
    pin_sim, pin_br = ("--cpu 1", "--cpu 0") if len(os.sched_getaffinity(0)) >= 2 else ("", "")
    r = _run_in_netns(d, f"""\
        $VFS rig-sim --specimen table2.5-group1-proto1 $BUS --idle-timeout 5 {pin_sim} \\
            --realtime 2> {d}/sim.err &
        SIM=$!
        $VFS replay --protocol eucentre-harmonic --bearing table2.5-group1-proto1 $BUS \\
            --log {log} --summary-json {summ} --watchdog 1.0 {pin_br} --look-ahead 1
        RC=$?
        wait $SIM
        exit $RC
        """)
    return r, log, summ


@pytest.mark.realtime
@needs_netns
def test_cross_process_eucentre_harmonic(tmp_path):
    r, log, summ = realtime_attempts(lambda i: _eucentre(tmp_path / f"run{i}"),
                                     lambda x: assert_kept_real_time(_summary(x[2])),
                                     "eucentre-harmonic across processes")
    assert r.returncode == 0, r.stdout + r.stderr
    s = json.loads(summ.read_text())
    print(f"\neucentre-harmonic across processes: misses {s['deadline_misses']}/{s['wakeups']}"
          f" ({100 * s['deadline_miss_rate']:.2f} %), gaps {s['seq_gaps']},"
          f" underruns {s['underruns']}, margin {s['stream_margin_ms']:.0f} ms,"
          f" RMS/peak {100 * s['rms_over_peak']:.2f} %, rtt p50 {s['rtt_p50_s'] * 1e3:.2f} ms"
          f" p99 {s['rtt_p99_s'] * 1e3:.2f} ms, bridge CPU {100 * s['cpu_fraction']:.0f} %")
    assert s["end_reason"] == "completed"
    assert s["seq_gaps"] == 0 and s["n_measurements"] == s["n_setpoints"] == 15080
    assert s["rms_over_peak"] < 0.05
    assert "end_reason: completed" in r.stdout
    assert "%" in r.stderr  # the live progress line
    out = read_log(log)
    assert out["complete"] and len(out["messages"]["/rig/measurement"]) == 15080
    assert out["metadata"]["vfs_rig_log"]["interface"] == "udp_multicast"


@needs_netns
def test_killed_bridge_log_recoverable(tmp_path):
    log = tmp_path / "killed.mcap"
    r = _run_in_netns(tmp_path, f"""\
        $VFS rig-sim --specimen table2.5-group1-proto1 $BUS --idle-timeout 1 --realtime \\
            2> {tmp_path}/sim.err &
        SIM=$!
        $VFS replay --protocol eucentre-harmonic --bearing table2.5-group1-proto1 $BUS \\
            --log {log} --quiet --watchdog 5 --look-ahead 1 > /dev/null 2>&1 &
        REP=$!
        # kill once the log holds a few chunks (at most 120 s: a loaded machine starts slowly)
        for i in $(seq 1200); do
            [ "$(stat -c %s {log} 2>/dev/null || echo 0)" -gt 900000 ] && break
            sleep 0.1
        done
        sleep 0.5
        kill -9 $REP
        wait $SIM
        echo killed
        """, timeout=240)
    assert "killed" in r.stdout, r.stdout + r.stderr
    sim_err = (tmp_path / "sim.err").read_text()
    sent = int(sim_err.split("measurements_sent ")[1].split(",")[0])
    out = finished_log(log)
    assert out["complete"]  # the writer process saw its pipe end and finished the file
    for name in ("vfs_rig_log", "rig_effects", "rig_limits", "bearing", "protocol"):
        assert name in out["metadata"]  # written before the data, survive the kill
    assert "rig.dbc" in out["attachments"]
    meas = out["messages"]["/rig/measurement"]
    seqs = np.array([m["seq"] for m in meas])
    print(f"\nkilled bridge: rig sent {sent} measurements, log holds {len(meas)}"
          f" (seq 0..{seqs[-1]}), lost tail {sent - len(meas)}")
    assert len(meas) > 500
    assert seqs[0] == 0 and np.all(np.diff(seqs) == 1)  # everything handed to the writer
    assert len(meas) <= sent
    preds = out["messages"]["/twin/prediction"]
    assert abs(len(preds) - len(meas)) <= 1
    # the rig sim ends by itself: when its bus falls silent, or (a loaded machine: the bridge
    # stopped the run on its own before the kill, e.g. its watchdog) at rest after that STOP
    reason = sim_err.split("exit_reason ")[1].split(",")[0]
    assert reason in ("idle", "stop"), sim_err


@needs_netns
def test_rig_sim_exits_on_silence(tmp_path):
    r = _run_in_netns(tmp_path, """\
        $VFS rig-sim --specimen table2.5-group1-proto1 $BUS --idle-timeout 0.3
        """, timeout=60)
    assert r.returncode == 0 and "exit_reason idle" in r.stderr


@needs_netns
def test_replay_without_rig_fails_cleanly(tmp_path):
    log = tmp_path / "none.mcap"
    r = _run_in_netns(tmp_path, f"""\
        $VFS replay --protocol smoke --bearing table2.5-group1-proto1 $BUS --log {log} --quiet \
            --wait-for-rig 0.5
        """, timeout=60)
    assert r.returncode == 2 and "no heartbeat from the rig" in r.stderr


def _fd_with_faults(d):
    d.mkdir()
    log = d / "fd.mcap"
    summ = d / "summary.json"
    r = _run_in_netns(d, f"""\
        $VFS rig-sim --specimen table2.5-group1-proto1 $BUS --fd --frame-loss 0.05 \\
            --malformed-every 100 --idle-timeout 5 --realtime 2> {d}/sim.err &
        SIM=$!
        $VFS replay --protocol smoke --bearing table2.5-group1-proto1 $BUS --fd \\
            --log {log} --summary-json {summ} --watchdog 2 --quiet --look-ahead 1
        RC=$?
        wait $SIM
        exit $RC
        """)
    return r, log, summ


@pytest.mark.realtime
@needs_netns
def test_cross_process_fd_with_faults(tmp_path):
    """CAN FD framing over udp_multicast, 5 % frame loss and malformed frames from the rig-sim
    CLI: the replay completes, counts the gaps and bad frames, logs every measurement it got."""
    r, log, summ = realtime_attempts(lambda i: _fd_with_faults(tmp_path / f"run{i}"),
                                     lambda x: assert_kept_real_time(_summary(x[2])),
                                     "CAN FD with faults across processes")
    assert r.returncode == 0, r.stdout + r.stderr
    s = json.loads(summ.read_text())
    assert s["end_reason"] == "completed"
    assert s["seq_gaps"] > 0 and s["malformed_frames"] > 0
    out = read_log(log)
    assert len(out["messages"]["/rig/measurement"]) == s["n_measurements"]
    assert out["metadata"]["vfs_rig_log"]["can_variant"] == "fd"
