"""The setpoint stream on its own: the rig's receive buffer and command player (underrun policy),
the bridge's estimate of the rig's clock, its look-ahead window and the rig's status reports, the
new frames; then in one process on the virtual clock (simulated time: a stall injected there
lasts exactly as long as asked, whatever the machine's load): an underrun the rig rides out, one
it stops on, a look-ahead of one sample, the log's times."""

from __future__ import annotations

import math

import numpy as np
import pytest

from rig_bridge import load_rig, read_log, run_simulated
from rig_bridge.clock import VirtualClock
from rig_bridge.errors import RigError
from rig_bridge.link import codec as C
from rig_bridge.link.controller import Player, SetpointBuffer
from rig_bridge.link.stream import RigClock, RigReports, StreamWindow

DT = 1e-3
SHORT = {"name": "short", "W": 1.227e6,
         "segments": [{"type": "harmonic", "amplitude": 0.1, "frequency": 0.5, "cycles": 1}]}


def _player(extrapolate_s=0.02, stop_decel=5.0, blend=2.5) -> Player:
    p = Player(DT, extrapolate_s, stop_decel, blend)
    p.start(0.0, 0.0, 1e6)
    return p


def _fill(buf: SetpointBuffer, seqs, f, arrival=0.0, taken=0):
    for k in seqs:
        buf.add(k % buf.modulo, f(k), 0.0, 1e6, arrival, taken)


def test_buffer_unwraps_the_bus_seq_against_the_stream():
    buf = SetpointBuffer(capacity=300, modulo=256)
    assert buf.add(0, 0.0, 0.0, 1e6, 0.0, -1) == "ok"
    for k in range(1, 300):  # more than the 8-bit seq in flight: unwrapped by the stream
        assert buf.add(k % 256, k * 1e-3, 0.0, 1e6, 0.0, 0) == "ok"
    assert buf.high == 299 and buf.level(10) == 289
    assert buf.add(299 % 256, 0.0, 0.0, 0.0, 0.0, 0) == "duplicate"
    assert buf.add(5, 0.0, 0.0, 0.0, 0.0, 10) == "duplicate"  # seq 5 on the bus: 261
    assert buf.add(5, 0.0, 0.0, 0.0, 0.0, 280) == "stale"  # 261 already taken
    assert buf.take(7, due=0.0) == (7e-3, 0.0, 1e6, 0.0)
    assert min(buf.items) == 8  # the older ones are gone
    buf.items[9] = (1.0, 0.0, 1e6, 5.0)  # arrived at 5 s
    assert buf.take(9, due=4.0) is None and buf.counts["late"] == 1
    assert buf.next_after(9, due=0.0)[0] == 10
    small = SetpointBuffer(capacity=4, modulo=256)
    assert small.add(6, 0.0, 0.0, 0.0, 0.0, 0) == "overflow"


def test_player_plays_the_stream_with_velocity_feed_forward():
    buf = SetpointBuffer(1024, 65536)
    f = lambda k: 0.1 * math.sin(k * DT)  # noqa: E731
    _fill(buf, range(1, 100), f)
    p = _player()
    for j in range(50):
        c = p.step(j, buf, due=j * DT)
        assert (c.x, c.underrun) == (f(j + 1), False)
        assert c.vx == pytest.approx((f(j + 1) - f(j)) / DT)
    assert p.underruns == 0 and p.state == "play"


def test_player_interpolates_a_lost_setpoint():
    buf = SetpointBuffer(1024, 65536)
    _fill(buf, [1, 2, 4, 5], lambda k: 1e-3 * k)
    p = _player()
    xs = [p.step(j, buf, due=1.0).x for j in range(4)]
    assert xs == pytest.approx([1e-3, 2e-3, 3e-3, 4e-3])
    assert p.interpolated == 1 and p.underruns == 0


def test_underrun_extrapolates_then_decelerates_to_hold():
    buf = SetpointBuffer(1024, 65536)
    v = 0.5
    _fill(buf, range(1, 11), lambda k: v * k * DT)
    p = _player(extrapolate_s=0.02, stop_decel=5.0)
    cmds = [p.step(j, buf, due=1.0) for j in range(400)]
    x = np.array([c.x for c in cmds])
    vel = np.array([c.vx for c in cmds])
    flags = np.array([c.underrun for c in cmds])
    # 10 setpoints, then 20 ms at constant velocity (no step in velocity)
    assert np.allclose(vel[:30], v) and not flags[:10].any() and flags[10:30].all()
    acc = np.diff(vel) / DT
    assert np.max(np.abs(acc)) <= 5.0 + 1e-9  # never beyond the rig's own stop deceleration
    stop = int(np.argmax(vel < v - 1e-9))
    assert stop == 30 and np.allclose(acc[stop - 1:stop + 90], -5.0)
    assert p.state == "hold" and p.stop_reason == "underrun" and not p.moving
    assert np.ptp(x[-100:]) == 0.0
    n_stop = math.ceil(v / (5.0 * DT))
    assert p.underruns in (20 + n_stop, 21 + n_stop)  # until at rest (rounding: one more)
    assert p.underrun_events == 1 and p.stop_tick == 30
    # latched: a setpoint now is not played
    _fill(buf, [401, 402], lambda k: 0.0, taken=400)
    assert p.step(400, buf, due=1.0).x == x[-1]


def test_short_underrun_blends_back_smoothly():
    buf = SetpointBuffer(4096, 65536)
    f = lambda k: 0.2 * math.sin(2 * math.pi * 0.5 * k * DT)  # noqa: E731
    _fill(buf, range(1, 201), f)
    # the rest arrives 9.5 ms late: setpoints 201..210 are not there in time, 10 ticks of
    # underrun, then the stream is back
    _fill(buf, range(201, 2000), f, arrival=0.2095)
    p = _player(extrapolate_s=0.02, blend=2.5)
    cmds = [p.step(j, buf, due=j * DT) for j in range(1500)]
    x = np.array([c.x for c in cmds])
    vel = np.array([c.vx for c in cmds])
    assert p.underruns == 10 and p.state == "play" and p.underrun_events == 1
    acc = np.diff(vel) / DT
    a_protocol = 0.2 * (2 * math.pi * 0.5) ** 2
    assert np.max(np.abs(acc)) < a_protocol + 2.5  # the blend stays within its acceleration
    assert np.max(np.abs(np.diff(x))) < 2e-3 * 0.7  # no step in position
    ref = np.array([f(j + 1) for j in range(1500)])
    assert np.max(np.abs(x[:200] - ref[:200])) == 0.0
    assert np.max(np.abs(x[-500:] - ref[-500:])) < 1e-12  # back on the stream


def test_end_of_stream_is_no_underrun():
    buf = SetpointBuffer(1024, 65536)
    _fill(buf, range(1, 6), lambda k: 0.0)
    p = _player()
    p.end_seq = 5
    for j in range(20):
        p.step(j, buf, due=1.0)
    assert p.underruns == 0 and p.state == "hold" and p.stop_reason == "end"


def test_rig_clock_from_run_and_the_earliest_report():
    clk = RigClock(1000.0, t_run=10.0)
    assert clk.tick(10.5) == pytest.approx(500.0)
    clk.report(100, 10.1003)  # 0.3 ms latency: no earlier than RUN
    assert clk.offset == 10.0
    clk.report(200, 10.1995)  # a rig clock running fast: followed
    assert clk.offset == pytest.approx(10.0 - 0.0005)
    clk.report(300, 10.5)  # frames leaving late: ignored (only a deeper buffer)
    assert clk.offset == pytest.approx(10.0 - 0.0005)


def test_stream_window_targets():
    w = StreamWindow(look_ahead=50, capacity=1024)
    assert w.target(100.7, consumed=101) == 151  # tick 100 plays 101; 50 beyond it
    assert StreamWindow(50, 60).target(100.0, consumed=80) == 140  # the rig's buffer caps it
    assert StreamWindow(50, 60).target(100.0, consumed=80, capped=False) == 151
    assert StreamWindow(1, 1024).target(7.0, 8) == 9  # one sample: hybrid testing
    for bad in (0, 1024):
        with pytest.raises(ValueError):
            StreamWindow(bad, 1024)


def test_rig_reports_unwrap_and_margin():
    r = RigReports()
    assert r.add({"seq": 5, "level": 49, "level_min": 48, "underruns": 0}) == 0
    assert r.add({"seq": 3, "level": 1, "level_min": 40, "underruns": 3}) == 3
    assert r.tick == 5 and r.margin_samples == 40  # an older tick never moves it back
    r = RigReports()
    r.add({"seq": (1 << 24) - 2, "level": 10, "level_min": 9, "underruns": 65534})
    assert r.add({"seq": 3, "level": 10, "level_min": 7, "underruns": 2}) == 4
    assert r.tick == (1 << 24) + 3 and r.underruns == 65538 and r.margin_samples == 7
    r.add({"seq": 8, "level": C.LEVEL_COMPLETE, "level_min": C.LEVEL_COMPLETE, "underruns": 2})
    assert r.margin_samples == 7  # "stream complete" is no level


@pytest.mark.parametrize("fd", [False, True])
def test_status_frame_end_command_and_underrun_bit(fd):
    codec = C.get_codec(fd)
    f = codec.encode_status((1 << 24) + 7, 49, -3, 70000)
    assert f.arbitration_id == C.RIG_STATUS_ID and len(f.data) == 8 and f.is_fd == fd
    name, v = codec.decode(f.arbitration_id, f.data)
    assert name == "RIG_STATUS"
    assert v == {"seq": 7, "level": 49, "level_min": 0, "underruns": 70000 % 65536}
    assert codec.decode(*_fd(codec.encode_status(1, 99999, 5, 0)))[1]["level"] == C.LEVEL_COMPLETE
    end = codec.encode_command(3, C.CMD_END, 70000 % 65536)
    assert codec.decode(end.arbitration_id, end.data)[1]["command"] == C.CMD_END
    m = {"ux": 0.0, "uy": 0.0, "vx": 0.0, "vy": 0.0, "W": 1e6, "Fx": 0.0, "Fy": 0.0,
         "status": C.ST_UNDERRUN | C.ST_HOLD}
    st = [codec.decode(x.arbitration_id, x.data)[1].get("status") for x in
          codec.encode_measurement(1, m)]
    assert C.ST_UNDERRUN | C.ST_HOLD in st
    assert C.RIG_STATUS_ID in C.RIG_IDS


def _fd(frame):
    return frame.arbitration_id, frame.data


def test_controller_section_of_a_rig_description():
    rig = load_rig({"controller": {"extrapolate_s": 0.05, "buffer_samples": 256}})
    assert rig.controller.capacity == 256 and rig.controller.extrapolate_s == 0.05
    assert rig.controller.stop_decel(rig.limits) == 0.5 * rig.limits.a_max_m_s2
    assert rig.controller.status_every(5000.0) == 25
    assert "controller" in rig.to_dict()
    for bad, text in (({"buffer_samples": 1.5}, "buffer_samples"),
                      ({"status_interval_s": 0}, "status_interval_s"),
                      ({"latency": 1}, "unknown key")):
        with pytest.raises(RigError, match=text):
            load_rig({"controller": bad})


def test_look_ahead_beyond_the_rig_buffer_is_refused():
    with pytest.raises(RigError, match=r"look_ahead_s.*1 to 127"):
        run_simulated(SHORT, rig={"controller": {"buffer_samples": 128}},
                      bridge_options={"look_ahead_s": 0.5})


# -- in one process ------------------------------------------------------------------------------
#: the rig's clock never pauses with the process: the injected bridge stall is the only one
REAL_TIME_RIG = {"pause_on_stall_s": None}


def _stall_once(clock: VirtualClock, at_seq: int, seconds: float):
    done = []

    def progress(st):  # runs in the loop thread: a PC stall (the rig runs on)
        if st["seq"] > at_seq and not done:
            done.append(st["seq"])
            clock.sleep_until(clock.now() + seconds)

    return progress, done


@pytest.mark.integration
def test_short_underrun_is_ridden_out(tmp_path):
    """A stall 30 ms longer than the look-ahead, shorter than the rig's extrapolation: the rig
    extrapolates, blends back, the run completes; the underrun is counted and logged."""
    clock = VirtualClock()
    progress, done = _stall_once(clock, 1500, 0.08)
    path = tmp_path / "short.mcap"
    s = run_simulated(SHORT, log=path, rig={"controller": {"extrapolate_s": 0.2}},
                      progress=progress, sim_options=REAL_TIME_RIG, clock=clock,
                      bridge_options={"look_ahead_s": 0.05, "progress_interval_s": 0.05})
    print(f"\nshort underrun: {s['underruns']} ticks, margin {s['stream_margin_ms']} ms,"
          f" end {s['end_reason']}")
    assert done and s["end_reason"] == "completed"
    # the 30 ms beyond the look-ahead (the stall is exact in simulated time), one episode
    # shorter than the extrapolation
    assert 25 <= s["underruns"] <= 35 and s["sim"]["underrun_events"] == 1
    assert s["sim"]["stop_reason"] == "end"
    assert s["stream_margin_ms"] == 0.0 and s["seq_gaps"] == 0
    log = read_log(path)
    kinds = [e["kind"] for e in log["messages"]["/bridge/event"]]
    assert "underrun" in kinds and "underrun_stop" not in kinds
    meas = log["messages"]["/rig/measurement"]
    vx = np.array([m["vx"] for m in meas])
    acc = (vx[5:] - vx[:-5]) / 0.005
    assert np.max(np.abs(acc)) < load_rig(None).limits.a_max_m_s2
    assert max(m["underruns"] for m in meas) == s["underruns"]


@pytest.mark.integration
def test_long_stall_the_rig_stops_on_its_own(tmp_path):
    clock = VirtualClock()
    progress, done = _stall_once(clock, 1500, 0.4)
    path = tmp_path / "stop.mcap"
    s = run_simulated(SHORT, log=path, progress=progress, sim_options=REAL_TIME_RIG,
                      bridge_options={"look_ahead_s": 0.05, "progress_interval_s": 0.05},
                      clock=clock)
    sim = s["sim"]
    print(f"\nrig stop: {s['underruns']} ticks, at rest {sim['rest_s']} s"
          f" (stopped at {sim['stop_begin_s']} s), peak {sim['stop_decel_max_m_s2']:.2f} m/s^2")
    assert done and s["end_reason"] == "underrun"
    assert sim["stop_reason"] == "underrun" and sim["rest_s"] is not None
    assert sim["stop_decel_max_m_s2"] < load_rig(None).limits.a_max_m_s2
    log = read_log(path)
    assert log["complete"]
    kinds = [e["kind"] for e in log["messages"]["/bridge/event"]]
    assert "underrun" in kinds and "underrun_stop" in kinds


@pytest.mark.integration
def test_look_ahead_of_one_sample_runs(tmp_path):
    """The stream at its shallowest (hybrid testing): one sample ahead at 100 Hz."""
    s = run_simulated(SHORT, rate=100.0, bridge_options={"look_ahead_s": 0.01},
                      clock=VirtualClock())
    print(f"\nlook-ahead 1 sample at 100 Hz: {s['underruns']} underruns, end {s['end_reason']},"
          f" margin {s['stream_margin_ms']} ms")
    assert s["look_ahead_samples"] == 1
    assert s["end_reason"] == "completed" and s["n_setpoints"] == s["n_steps"]


@pytest.mark.integration
def test_log_times_publish_the_rig_clock(tmp_path):
    """publish_time = the rig's sample time (RUN sent + seq / rate), log_time = when the PC got
    (or sent) it; t_rig in every measurement; the stream's metadata."""
    path = tmp_path / "clock.mcap"
    s = run_simulated("smoke", log=path, bridge_options={"look_ahead_s": 0.05},
                      clock=VirtualClock())
    assert s["end_reason"] == "completed"
    o = read_log(path)
    md = o["metadata"]
    run_ns = int(md["rig_clock"]["run_time_ns"])
    assert md["rig_stream"]["look_ahead_samples"] == "50"
    assert float(md["rig_stream"]["stop_decel_m_s2"]) == 5.0
    for topic in ("/rig/setpoint", "/rig/measurement", "/twin/prediction"):
        seq = np.array([m["seq"] for m in o["messages"][topic]])
        pub = np.array(o["publish_times"][topic])
        np.testing.assert_array_equal(pub, run_ns + np.round(seq * 1e6).astype(np.int64))
    meas = o["messages"]["/rig/measurement"]
    assert all(m["t_rig"] == m["seq"] * 1e-3 and m["underruns"] == 0 for m in meas)
    rx = np.array(o["log_times"]["/rig/measurement"])
    pub = np.array(o["publish_times"]["/rig/measurement"])
    assert np.all(rx - pub > -1e5)  # received after it was sampled (to the clock reads, 0.1 ms)
    sent = np.array(o["log_times"]["/rig/setpoint"])
    ahead = (np.array(o["publish_times"]["/rig/setpoint"]) - sent) * 1e-9
    assert np.median(ahead) == pytest.approx(0.05, abs=0.01)  # streamed 50 ms ahead
    pred_t = np.array(o["log_times"]["/twin/prediction"])
    assert np.all(pred_t >= rx[: pred_t.size] - 1)  # the twin works from the measurements
