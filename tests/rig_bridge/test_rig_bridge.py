"""Bridge + simulated rig in one process on python-can's virtual bus: acceptance and faults.

On the virtual clock (rig_bridge.clock.VirtualClock: simulated time, as fast as the computation
allows, the same on a loaded machine): these tests check logic (events, logs, summaries, the
twin's numbers), no timing. The timing is the real-time tests' (``pytest -m realtime``:
test_rig_timing.py, test_rig_process.py) and benchmarks/bench_rig.py's.
"""

from __future__ import annotations

import can
import numpy as np
import pytest

from rig_bridge import RigLimitError, log_arrays, read_log, run_simulated
from rig_bridge.api import replay
from rig_bridge.clock import VirtualClock

pytestmark = pytest.mark.integration

#: the watchdog of the tests that are not about it (as the real-time runs had it)
CALM = {"watchdog_s": 2.0}
SHORT = {"name": "short", "W": 1.227e6,
         "segments": [{"type": "harmonic", "amplitude": 0.1, "frequency": 0.5, "cycles": 1}]}


def run_virtual(*args, **kw):
    """run_simulated on a fresh virtual clock."""
    return run_simulated(*args, clock=VirtualClock(), **kw)


def _kinds(log):
    return [e["kind"] for e in log["messages"].get("/bridge/event", [])]


def _check_log_matches_summary(log, s):
    meas = log["messages"]["/rig/measurement"]
    assert len(meas) == s["n_measurements"]
    assert len(log["messages"]["/rig/setpoint"]) == s["n_setpoints"]
    assert len(log["messages"]["/twin/prediction"]) == s["n_measurements"] - s["model_errors"]
    seqs = np.array([m["seq"] for m in meas])
    assert np.all(np.diff(seqs) > 0)
    # every tick up to the last setpoint sent or the last measurement (the rig measures the
    # ticks it holds after an e-stop too) is measured or counted missing, the end included
    assert s["n_measurements"] + s["seq_gaps"] == max(s["n_setpoints"], seqs[-1] + 1)
    tail = [e for e in log["messages"].get("/bridge/event", [])
            if e["kind"] == "seq_gap" and e["data"].get("at_end")]
    assert len(tail) == (s["n_setpoints"] > seqs[-1] + 1)
    if tail:
        assert tail[0]["data"]["missing"] == s["n_setpoints"] - seqs[-1] - 1
    for name in ("vfs_rig_log", "rig_limits", "rig_effects", "bearing", "protocol", "summary"):
        assert name in log["metadata"]
    assert set(log["attachments"]) == {"bearing.json", "protocol.json", "rig.json", "rig.dbc"}
    assert log["complete"]


def test_eucentre_harmonic_acceptance(tmp_path):
    path = tmp_path / "eu.mcap"
    s = run_virtual("eucentre-harmonic", bearing="table2.5-group1-proto1", log=path,
                      bridge_options=CALM)
    print(f"\neucentre-harmonic in-process: misses {s['deadline_misses']}/{s['n_setpoints']}"
          f" ({100 * s['deadline_miss_rate']:.2f} %), gaps {s['seq_gaps']},"
          f" RMS/peak {100 * s['rms_over_peak']:.2f} %, rtt p50 {s['rtt_p50_s'] * 1e3:.2f} ms")
    assert s["end_reason"] == "completed"
    assert s["n_setpoints"] == s["n_steps"] == 15080
    assert s["seq_gaps"] == 0 and s["n_measurements"] == s["n_setpoints"]
    assert s["rms_over_peak"] < 0.05
    assert s["malformed_frames"] == 0 and s["can_errors"] == 0
    log = read_log(path)
    _check_log_matches_summary(log, s)
    m = log["messages"]["/rig/measurement"]
    assert max(abs(x["ux"]) for x in m) == pytest.approx(0.3, abs=0.01)
    assert log["metadata"]["rig_effects"]["platen_mass_kg"] == "5000.0"
    kinds = _kinds(log)
    assert kinds.index("limit_check") < kinds.index("start") and kinds[-1] == "stop"
    a = log_arrays(path)
    assert a["Fx"].size == 15080 and np.all(np.isfinite(a["Fx_pred_total"]))
    assert set(np.unique(a["cycle"])) == {0, 1, 2, 3}
    err = np.sqrt(np.mean((a["Fx_pred_total"] - a["Fx"]) ** 2 + (a["Fy_pred_total"] - a["Fy"]) ** 2)
                  ) / np.max(np.hypot(a["Fx"], a["Fy"]))
    assert err == pytest.approx(s["rms_over_peak"], rel=0.05)


def test_mismatched_specimen_shows_in_error(tmp_path):
    s = run_virtual(SHORT, bearing="table2.5-group1-proto1", specimen="table2.5-group2",
                      sim_options={"friction_drift": 0.5}, bridge_options=CALM)
    assert s["end_reason"] == "completed" and s["seq_gaps"] == 0
    assert s["rms_over_peak"] > 0.0


def test_frame_loss_5_percent(tmp_path):
    path = tmp_path / "loss.mcap"
    s = run_virtual(SHORT, log=path, sim_options={"frame_loss": 0.05, "seed": 3},
                      bridge_options=CALM)
    sim = s["sim"]
    assert sim["dropped_rx"] + sim["dropped_tx"] > 0
    # documented behaviour: gaps counted and logged, the run continues to the end
    assert s["end_reason"] == "completed"
    assert s["seq_gaps"] > 0 and s["n_measurements"] < s["n_setpoints"]
    assert s["rms_over_peak"] < 0.10
    log = read_log(path)
    _check_log_matches_summary(log, s)
    assert "seq_gap" in _kinds(log)


def test_the_deadline_note_says_what_the_deadline_figures_mean():
    """One line beside the deadline misses with the bound that matters, the actuator's
    underruns (issue 29 item 2): simulated time has no deadlines; one process (--simulated) is
    lockstep; a rig over a bus: the misses against the underruns and the stream margin."""
    from rig_bridge.playback.run import NOTE_VIRTUAL, deadline_note

    s = run_virtual(SHORT)
    assert s["deadline_note"] == NOTE_VIRTUAL and "\n" not in s["deadline_note"]
    s = run_simulated("smoke")  # the real clock, the rig in this process
    note = s["deadline_note"]
    assert note.startswith("one process (--simulated)") and "lockstep" in note
    assert f"{s['underruns']} underruns" in note and "\n" not in note
    bus = {"clock": "real", "deadline_misses": 386, "deadline_miss_rate": 0.1931,
           "underruns": 0, "stream_margin_ms": 191.4}
    assert deadline_note(bus) == (
        "deadline misses 19.31 % of the bridge's wake-ups (386): harmless while the look-ahead"
        " covers them; what reaches the specimen is 0 underruns (the rig had a setpoint at"
        " every tick), lowest stream margin 191 ms")
    assert "12 underruns (ticks the rig had no setpoint for and played its own extrapolation)" \
        in deadline_note(dict(bus, underruns=12))
    # a one-process run that fell behind real time says so (the 84 s protocol in 221 s)
    late = deadline_note(dict(bus, clock_ratio=0.3855), one_process=True)
    assert late.endswith("; it ran 2.59x slower than real time (clock ratio 0.386: the rig's "
                         "clock paused with the process)")
    assert "slower" not in deadline_note(dict(bus, clock_ratio=0.999), one_process=True)


def test_bus_silence_50ms_rides_through(tmp_path):
    path = tmp_path / "silence.mcap"
    s = run_virtual(SHORT, log=path, sim_options={"silence": [(0.5, 0.05)]},
                      bridge_options={"watchdog_s": 1.0})
    assert s["end_reason"] == "completed"  # watchdog longer than the silence
    assert 20 <= s["seq_gaps"] <= 200  # ~50 at 1 kHz; scheduling stalls change the count
    log = read_log(path)
    _check_log_matches_summary(log, s)
    assert "seq_gap" in _kinds(log)


def test_bus_silence_trips_short_watchdog(tmp_path):
    path = tmp_path / "wd.mcap"
    s = run_virtual(SHORT, log=path, sim_options={"silence": [(0.5, 10.0)]},
                      bridge_options={"watchdog_s": 0.03, "hold_time_s": 0.05})
    assert s["end_reason"] == "watchdog"
    log = read_log(path)
    _check_log_matches_summary(log, s)
    # the setpoints of the ramp and the hold went unanswered: counted (issue 29)
    assert s["seq_gaps"] > 0 and s["last_seq_measured"] < s["n_setpoints"] - 1
    kinds = _kinds(log)
    assert "watchdog" in kinds and "hold" in kinds
    modes = [m["mode"] for m in log["messages"]["/rig/setpoint"]]
    assert "ramp_to_hold" in modes and modes[-1] == "hold"
    sp = log["messages"]["/rig/setpoint"]
    u = np.array([m["ux"] for m in sp])
    v = np.diff(u) * 1000.0
    # controlled: commanded velocity decreases monotonically to zero during the ramp
    i0 = modes.index("ramp_to_hold")
    assert np.all(np.diff(np.abs(v[i0:])) <= 1e-9) and abs(v[-1]) < 1e-9


def test_malformed_frames_counted_not_fatal(tmp_path):
    path = tmp_path / "bad.mcap"
    s = run_virtual(SHORT, log=path, sim_options={"malformed_every": 50},
                      bridge_options=CALM)
    assert s["end_reason"] == "completed" and s["seq_gaps"] == 0
    assert s["malformed_frames"] >= 2 * (s["n_setpoints"] // 50) - 2
    assert s["can_errors"] >= s["n_setpoints"] // 50 - 1  # injected error frames
    log = read_log(path)
    _check_log_matches_summary(log, s)
    assert "malformed_frame" in _kinds(log) and "can_error" in _kinds(log)


def test_force_trip_controlled_stop(tmp_path):
    path = tmp_path / "trip.mcap"
    s = run_virtual(SHORT, log=path, bridge_options={"trip_force_N": 60e3, **CALM})
    assert s["end_reason"] == "trip_force"
    log = read_log(path)
    assert "trip_force" in _kinds(log)
    assert log["messages"]["/rig/setpoint"][-1]["mode"] == "hold"


def test_displacement_trip(tmp_path):
    s = run_virtual(SHORT, bridge_options={"trip_displacement_m": 0.05, **CALM})
    assert s["end_reason"] == "trip_displacement"


def test_estop(tmp_path):
    path = tmp_path / "estop.mcap"
    s = run_virtual(SHORT, log=path, estop_after_s=0.4, bridge_options=CALM)
    assert s["end_reason"] == "estop" and s["sim"]["estop"]
    assert s["n_setpoints"] < 4000
    log = read_log(path)
    _check_log_matches_summary(log, s)
    assert "estop" in _kinds(log)


def test_setpoint_beyond_limits_sends_nothing(tmp_path):
    chan = "vfs-limit-test"
    listener = can.Bus(interface="virtual", channel=chan)
    bad = {"name": "too-far", "W": 1e6,
           "segments": [{"type": "harmonic", "amplitude": 0.6, "frequency": 0.1, "cycles": 1}]}
    try:
        with pytest.raises(RigLimitError, match="ux_max_m"):
            replay(bad, "table2.5-group1-proto1", interface="virtual", channel=chan,
                   log=tmp_path / "x.mcap")
        # python-can's virtual bus hands a sent frame to the listener's queue in send():
        # no wait needed to see that nothing was sent
        assert listener.recv(timeout=0.0) is None
        assert not (tmp_path / "x.mcap").exists()
    finally:
        listener.shutdown()


def test_can_fd_variant(tmp_path):
    path = tmp_path / "fd.mcap"
    s = run_virtual(SHORT, log=path, fd=True, bridge_options=CALM)
    assert s["end_reason"] == "completed" and s["seq_gaps"] == 0
    assert s["rms_over_peak"] < 0.05
    log = read_log(path)
    assert log["metadata"]["vfs_rig_log"]["can_variant"] == "fd"
    assert "MEAS_FD" in log["attachments"]["rig.dbc"].decode()


def test_bidirectional_orbit(tmp_path):
    orbit = {"name": "orbit", "W": 1.227e6, "segments": [
        {"type": "orbit", "shape": "circle", "amplitude": 0.05, "frequency": 0.5, "cycles": 1}]}
    s = run_virtual(orbit, rate=500.0, bridge_options=CALM)
    assert s["end_reason"] == "completed" and s["seq_gaps"] == 0 and s["rms_over_peak"] < 0.05


def test_empty_run_measures_rig_effects_only(tmp_path):
    from rig_bridge import load_rig

    path = tmp_path / "empty.mcap"
    s = run_virtual(SHORT, specimen="none", log=path, bridge_options=CALM)
    assert s["end_reason"] == "completed" and s["seq_gaps"] == 0
    a = log_arrays(path)
    eff = load_rig("eucentre-sim").effects
    peak_rig = (eff.rig_friction_N + eff.rig_friction_coeff * 1.227e6
                + eff.rig_viscous_Ns_per_m * 0.32)
    assert np.max(np.abs(a["Fx"])) < 1.5 * peak_rig + eff.platen_mass_kg * 1.0 + 2e3
    assert read_log(path)["metadata"]["specimen"]["name"] == "none"


def test_bridge_stall_controlled_stop(tmp_path):
    clock = VirtualClock()
    stalled = []

    def progress(st):  # runs in the loop thread: stall it once for 0.6 s (of simulated time)
        if st["seq"] > 100 and not stalled:
            stalled.append(st["seq"])
            clock.sleep_until(clock.now() + 0.6)

    s = run_simulated(SHORT, progress=progress, bridge_options={"max_late_s": 0.4, **CALM},
                      clock=clock)
    assert stalled and s["end_reason"] == "stall"
    assert s["late_max_s"] == pytest.approx(0.6, abs=0.002)


def test_virtual_clock_is_exact_and_deterministic(tmp_path):
    """Simulated time keeps every deadline: no deadline miss, no late rig tick, no underrun, the
    rig's clock exactly the receive clock; the stall-free run lasts the protocol (plus the hold
    and the drain), and the same run twice gives the same log, message for message."""
    runs = []
    for i in range(2):
        clock = VirtualClock()
        path = tmp_path / f"v{i}.mcap"
        s = run_simulated(SHORT, log=path, sim_options={"frame_loss": 0.01, "seed": 5},
                          bridge_options=CALM, clock=clock)
        runs.append((s, read_log(path), clock))
    s, log, clock = runs[0]
    assert s["end_reason"] == "completed" and s["clock"] == "virtual"
    assert s["deadline_misses"] == 0 and s["late_max_s"] == 0.0
    assert s["underruns"] == 0 and s["sim"]["late_ticks"] == 0 and s["sim"]["paused_s"] == 0.0
    assert s["clock_ratio"] == pytest.approx(1.0, abs=1e-9)
    assert s["n_steps"] / 1000.0 < clock.elapsed < s["n_steps"] / 1000.0 + 1.0
    assert log["metadata"]["vfs_rig_log"]["clock"] == "virtual"
    s2, log2, _ = runs[1]
    for k in ("n_measurements", "seq_gaps", "rms_over_peak", "events", "wakeups"):
        assert s2[k] == s[k], k
    real = ("wall_s", "cpu_s", "cpu_fraction", "log")  # the machine's, and the path

    def same(m):  # the end event carries the summary: without what the machine measured
        return {**m, "data": {k: v for k, v in m["data"].items() if k not in real}}

    for topic, msgs in log["messages"].items():
        other = log2["messages"][topic]
        if topic == "/bridge/event":
            msgs, other = [same(m) for m in msgs], [same(m) for m in other]
        assert other == msgs, topic
