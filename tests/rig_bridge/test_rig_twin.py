"""The parts of the bridge on their own: the twin (lockstep model, acceleration window, error
statistics), frame assembly, commanded motion, safety checks, the run state; the one owner of
the scheduler calls; protocol number checks through bearing_model.validate."""

from __future__ import annotations

import argparse
import math

import can
import numpy as np
import pytest

from bearing_model import VFSBearing, load_bearing
from rig_bridge.errors import RigError
from rig_bridge.playback.bridge import (
    MEAS_PARTS_CLASSIC,
    Assembly,
    Bridge,
    BridgeOptions,
    Motion,
    RunState,
    Safety,
)
from rig_bridge.rig import RigEffects, RigLimits, load_rig
from rig_bridge.schedules import build_protocol
from rig_bridge.twin import AccelerationWindow, Twin, TwinErrors, bearing_spec

SPEC = load_bearing("table2.5-group1-proto1")
W = 1.227e6


def test_acceleration_window_backward_difference():
    acc = AccelerationWindow(dt=0.001, window_s=0.005)
    assert acc.update(0, 0.0, 0.0) == (0.0, 0.0)  # one sample: no acceleration
    out = [acc.update(k, 2.0 * k * 0.001, -0.5 * k * 0.001) for k in range(1, 20)]
    for ax, ay in out:  # constant acceleration (2, -0.5) m/s^2 whatever the window holds
        assert ax == pytest.approx(2.0) and ay == pytest.approx(-0.5)
    # the window spans 5 ticks: a velocity step 6 ticks back no longer counts
    acc = AccelerationWindow(dt=0.001, window_s=0.005)
    acc.update(0, 1.0, 0.0)
    for k in range(1, 7):
        ax, _ = acc.update(k, 0.0, 0.0)
    assert ax == 0.0
    acc.update(7, 0.5, 0.0)
    assert acc.update(8, 0.5, 0.0)[0] == pytest.approx(0.5 / 0.005)


def test_twin_errors_statistics():
    e = TwinErrors()
    assert e.summary() == {"peak_force_N": 0.0, "rms_over_peak": -1.0,
                           "rms_over_peak_bearing_only": -1.0}
    e.measured(3.0, 4.0)
    e.compare(3.0, 4.0, 2.0, 4.0, 3.0, 3.0)  # bearing off by 1 in x, total off by 1 in y
    e.measured(0.0, 10.0)
    e.compare(0.0, 10.0, 0.0, 7.0, 0.0, 10.0)
    s = e.summary()
    assert s["peak_force_N"] == 10.0 and e.last_pred == 0.0
    assert s["rms_over_peak"] == pytest.approx(math.sqrt(1.0 / 2) / 10.0)
    assert s["rms_over_peak_bearing_only"] == pytest.approx(math.sqrt((1.0 + 9.0) / 2) / 10.0)
    e2 = TwinErrors()
    e2.compare(0.0, 0.0, 0.0, 0.0, 1.0, 0.0)
    assert math.isnan(e2.summary()["rms_over_peak"])  # no force measured: no peak


def test_twin_step_is_the_element_plus_rig_effects():
    eff = load_rig("eucentre-sim").effects
    twin = Twin(SPEC, W, eff, dt=0.001, accel_window_s=0.005)
    ref = VFSBearing(SPEC, weight=W)
    acc = AccelerationWindow(0.001, 0.005)
    t = np.arange(200) * 0.001
    ux, vx = 0.01 * np.sin(2 * np.pi * t), 0.02 * np.pi * np.cos(2 * np.pi * t)
    for k in range(t.size):
        pred = twin.step(k, ux[k], 0.0, vx[k], 0.0, W, 1e4, 0.0)
        r = ref.set_trial(ux[k], 0.0, vx[k], 0.0, W)
        ref.commit()
        ax, ay = acc.update(k, vx[k], 0.0)
        fx, fy = eff.force(vx[k], 0.0, ax, ay, W)
        assert pred == {"seq": k, "Fx": r.Fx, "Fy": r.Fy, "N": r.N, "mu": r.mu, "r": r.r,
                        "Fx_total": r.Fx + fx, "Fy_total": r.Fy + fy}
    assert twin.errors.n == t.size and twin.errors.peak_F == 1e4
    assert twin.errors.last_pred == pred["Fx_total"]


def test_twin_model_error_propagates_after_window_and_peak():
    twin = Twin(SPEC, W, RigEffects(), dt=0.001, accel_window_s=0.005)

    def boom(*a, **k):
        raise FloatingPointError("diverged")

    twin.element.set_trial = boom  # type: ignore[method-assign]
    with pytest.raises(FloatingPointError):
        twin.step(0, 0.0, 0.0, 0.1, 0.0, W, 5.0, 0.0)
    assert twin.errors.peak_F == 5.0 and twin.errors.n == 0  # peak counted, no comparison
    assert twin.accel.update(1, 0.2, 0.0)[0] == pytest.approx(0.1 / 0.001)  # window advanced


def test_bearing_spec_accepts_spec_preset_and_mapping():
    assert bearing_spec(SPEC) is SPEC
    assert bearing_spec("table2.5-group1-proto1").to_dict() == SPEC.to_dict()
    assert bearing_spec(SPEC.to_dict()).to_dict() == SPEC.to_dict()


def test_assembly_merges_parts_and_unwraps_seq():
    asm = Assembly(MEAS_PARTS_CLASSIC, 256)
    pos, vel, force = {"ux": 1.0, "uy": 0.0, "W": W}, {"vx": 0.1, "vy": 0.0}, {"Fx": 5.0}
    assert asm.add("HB_RIG", {"seq": 0, "state": 1}, -1, 0) is None  # not a measurement part
    assert asm.add("MEAS_POS", {"seq": 0, **pos}, -1, 0) is None
    assert asm.add("MEAS_VEL", {"seq": 0, **vel}, -1, 0) is None
    S, m = asm.add("MEAS_FORCE", {"seq": 0, **force}, -1, 0)  # type: ignore[misc]
    assert S == 0 and m == {"seq": 0, **pos, **vel, **force}
    # tick 300 arrives as seq 300 % 256 = 44 and is unwrapped from the last measured 299
    for name in ("MEAS_FORCE", "MEAS_POS", "MEAS_VEL"):
        out = asm.add(name, {"seq": 44}, 299, 300)
    assert out is not None and out[0] == 300
    # an incomplete older tick is dropped once a newer one completes
    asm.add("MEAS_POS", {"seq": 45}, 300, 302)
    for name in MEAS_PARTS_CLASSIC:
        out = asm.add(name, {"seq": 46}, 300, 302)
    assert out is not None and out[0] == 302
    assert asm.add("MEAS_VEL", {"seq": 45}, 302, 302) is None
    assert asm.add("MEAS_FORCE", {"seq": 45}, 302, 302) is None  # the POS part is gone


def test_motion_protocol_then_controlled_stop_then_hold():
    p = build_protocol({"W": W, "segments": [{"type": "harmonic", "amplitude": 0.1,
                                              "frequency": 0.5, "cycles": 1}]}, 1000.0)
    mo = Motion(p, decel=5.0, dt=0.001, hold_ticks=10)
    assert mo.cmd == [0.0, 0.0, W]
    for k in range(600):
        assert mo.advance("run", k) == ("run", int(p.cycle[k]))
        assert mo.cmd == [p.ux[k], p.uy[k], p.W[k]]
    v0 = (p.ux[599] - p.ux[598]) / 0.001
    assert mo.vel[0] == pytest.approx(v0)
    speeds, mode, k = [], "ramp_to_hold", 600
    while mode == "ramp_to_hold":
        x0 = mo.cmd[0]
        mode, cyc = mo.advance(mode, k)  # type: ignore[misc]
        speeds.append((mo.cmd[0] - x0) / 0.001)
        k += 1
    assert cyc == 0 and mode == "hold" and speeds[-1] == 0.0
    assert np.allclose(np.diff(speeds[:-1]), -5.0 * 0.001)  # decel 5 m/s^2 until rest
    assert len(speeds) == math.ceil(abs(v0) / (5.0 * 0.001))
    rest = list(mo.cmd)
    for _ in range(9):
        assert mo.advance("hold", k) == ("hold", 0) and mo.cmd == rest
        k += 1
    assert mo.advance("hold", k) is None  # hold_ticks after rest
    end = Motion(p, 5.0, 0.001, 10)
    assert end.advance("run", p.n_steps) is None


def test_safety_thresholds_and_checks():
    lim = RigLimits()
    s = Safety.of(BridgeOptions(), lim)
    assert (s.watchdog_s, s.trip_force_N, s.trip_displacement_m, s.stop_decel, s.max_late_s) == (
        lim.watchdog_s, lim.trip_force_N, lim.trip_displacement_m, 0.5 * lim.a_max_m_s2, None)
    s = Safety.of(BridgeOptions(watchdog_s=0.1, trip_force_N=1e3, trip_displacement_m=0.01,
                                stop_decel=2.0, max_late_s=0.05), lim)
    assert s == Safety(0.1, 1e3, 0.01, 2.0, 0.05)
    assert s.trip(0.0, 0.0, 600.0, 800.0) is None
    assert s.trip(0.0, 0.0, 600.0, 900.0) == (
        "trip_force", "|F| = 1082 N exceeds trip 1000 N", {"F": math.hypot(600.0, 900.0)})
    assert s.trip(0.0, -0.02, 0.0, 0.0) == (
        "trip_displacement", "|u| = 0.02 m exceeds trip 0.01 m", {"ux": 0.0, "uy": -0.02})
    assert s.stall(7, 0.05) is None
    assert s.stall(7, 0.06) == ("stall", "bridge stalled: tick 7 late by 60 ms (max_late 50 ms)",
                                {"late_s": 0.06})
    assert Safety.of(BridgeOptions(), lim).stall(7, 10.0) is None  # no max_late: catch up
    assert s.watchdog(0.1, 5) is None
    assert s.watchdog(0.15, 5) == ("watchdog", "no measurement for 150 ms (watchdog 100 ms)",
                                   {"last_seq": 5})


def test_run_state_is_explicit_and_fresh_per_run():
    p = build_protocol({"W": W, "segments": [{"type": "rest", "duration": 0.01}]}, 1000.0)
    bus = can.Bus(interface="virtual", channel="vfs-twin-test-no-rig")
    try:
        br = Bridge(bus, p, SPEC, load_rig(None), BridgeOptions(wait_for_rig_s=0.05))
        assert br.state is None
        with pytest.raises(RigError, match="no heartbeat"):
            br.run()
        st = br.state
        assert isinstance(st, RunState) and st.end_reason == "no_rig"
        assert st.counts["n_setpoints"] == 0 and st.mode == "run"
        assert isinstance(st.twin, Twin) and isinstance(st.motion, Motion)
        with pytest.raises(RigError):
            br.run()
        assert br.state is not st  # a new run starts from a new state
    finally:
        bus.shutdown()


def test_scheduler_calls_have_one_owner():
    from rig_bridge import realtime
    from rig_bridge.playback import bridge
    from rig_bridge.sim import simulator as sim

    assert bridge.set_realtime is realtime.set_realtime  # old import path still works
    assert bridge.clear_realtime is realtime.clear_realtime
    assert sim.set_realtime is realtime.set_realtime


def test_cli_cpu_pin_error_names_the_option(monkeypatch):
    from rig_bridge import realtime
    from rig_bridge.cli import rig as cli

    monkeypatch.setattr(realtime.os, "sched_setaffinity",
                        lambda pid, cpus: (_ for _ in ()).throw(OSError(22, "Invalid argument")))
    with pytest.raises(RigError) as exc:
        cli.pin_cli_cpus(argparse.Namespace(cpu={3, 1}))
    assert str(exc.value) == "--cpu [1, 3]: cannot pin the process ([Errno 22] Invalid argument)"
    cli.pin_cli_cpus(argparse.Namespace(cpu=None))  # no --cpu: nothing to do


@pytest.mark.parametrize("seg,message", [
    ({"type": "harmonic", "amplitude": "big", "frequency": 1, "cycles": 1},
     "protocol segments[0].amplitude: must be a finite number, got 'big'"),
    ({"type": "harmonic", "amplitude": 0.1, "frequency": -1, "cycles": 1},
     "protocol segments[0].frequency: must be > 0, got -1"),
    ({"type": "harmonic", "amplitude": 0.1, "frequency": 1, "cycles": 1, "ramp_cycles": -0.5},
     "protocol segments[0].ramp_cycles: must be >= 0, got -0.5"),
    ({"type": "triangular", "amplitude": 0.1, "cycles": 1},
     "protocol segments[0].velocity: missing"),
    ({"type": "rest", "duration": float("nan")},
     "protocol segments[0].duration: must be a finite number, got nan"),
    ({"type": "harmonic", "amplitude": True, "frequency": 1, "cycles": 1},
     "protocol segments[0].amplitude: must be a finite number, got True"),
])
def test_protocol_numbers_name_the_field(seg, message):
    with pytest.raises(RigError) as exc:
        build_protocol({"W": W, "segments": [seg]})
    assert str(exc.value) == message


def test_protocol_defaults_and_numpy_numbers():
    base = {"type": "harmonic", "amplitude": 0.1, "frequency": 1.0, "cycles": 1}
    a = build_protocol({"W": W, "segments": [base]}, 100.0)
    b = build_protocol({"W": W, "segments": [base | {"ramp_cycles": 0.5, "direction": None}]},
                       100.0)
    assert np.array_equal(a.ux, b.ux)  # None = the default
    c = build_protocol({"W": np.float64(W), "segments": [base | {"cycles": np.int64(1)}]}, 100.0)
    assert np.array_equal(a.ux, c.ux)
    with pytest.raises(RigError, match="protocol W: missing"):
        build_protocol({"segments": [base]})


@pytest.mark.parametrize("desc,message", [
    ({"limits": {"F_max_N": -1}}, "rig.limits.F_max_N: must be >= 0, got -1"),
    ({"effects": {"platen_mass_kg": "heavy"}},
     "rig.effects.platen_mass_kg: must be a finite number, got 'heavy'"),
    ({"actuator": {"damping": float("nan")}},
     "rig.actuator.damping: must be a finite number, got nan"),
])
def test_rig_numbers_name_the_field(desc, message):
    with pytest.raises(RigError) as exc:
        load_rig(desc)
    assert str(exc.value) == message
    assert load_rig({"limits": {"F_max_N": 3}}).limits.F_max_N == 3.0


@pytest.mark.needs_kernel
def test_twin_on_the_compiled_element_is_the_element():
    from rig_bridge.twin import element

    eff = load_rig("eucentre-sim").effects
    fast_twin = Twin(SPEC, W, eff, dt=0.001, accel_window_s=0.005, kernel=True)
    ref = Twin(SPEC, W, eff, dt=0.001, accel_window_s=0.005)
    assert fast_twin.element.engine == "kernel" and ref.element.engine == "python"
    t = np.arange(3000) * 0.001
    ux, vx = 0.2 * np.sin(2 * np.pi * t), 0.4 * np.pi * np.cos(2 * np.pi * t)
    for k in range(t.size):
        a = fast_twin.step(k, ux[k], 0.0, vx[k], 0.0, W, 1e5, 0.0)
        b = ref.step(k, ux[k], 0.0, vx[k], 0.0, W, 1e5, 0.0)
        for key in b:
            assert a[key] == pytest.approx(b[key], rel=1e-12, abs=1e-6), (k, key)
    # the state round trip the simulated rig's friction drift uses
    el = element(SPEC, W)
    el.set_trial(0.05, 0.0, 0.1, 0.0, W)
    el.commit()
    other = element(SPEC, W)
    other.set_state(el.get_state())
    assert other.set_trial(0.06, 0.0, 0.1, 0.0, W) == el.set_trial(0.06, 0.0, 0.1, 0.0, W)


@pytest.mark.parametrize("kernel", [False, pytest.param(True, marks=pytest.mark.needs_kernel)])
def test_twin_of_a_heating_bearing_heats_with_the_sample_interval(kernel):
    """A ptv bearing's twin passes the time between samples to the element (seq gaps count):
    its force equals a VFSBearing stepped with the same dt, and its surface heats."""
    spec = load_bearing("table2.5-group2-ptv")
    eff = load_rig("ideal").effects
    twin = Twin(spec, W, eff, dt=0.001, accel_window_s=0.005, kernel=kernel)
    # kernel=True runs the compiled element (needs_kernel: without it skipped or failed, never
    # the Python element in its place)
    assert twin.element.engine == ("kernel" if kernel else "python")
    ref = VFSBearing(spec, weight=W)
    t = np.arange(3000) * 0.001
    ux, vx = 0.2 * np.sin(2 * np.pi * t), 0.4 * np.pi * np.cos(2 * np.pi * t)
    seqs = [k for k in range(t.size) if k % 500 != 7]  # a few lost samples
    last = None
    for k in seqs:
        pred = twin.step(k, ux[k], 0.0, vx[k], 0.0, W, 1e4, 0.0)
        r = ref.set_trial(ux[k], 0.0, vx[k], 0.0, W, dt=0.001 * (1 if last is None else k - last))
        ref.commit()
        last = k
        assert math.isclose(pred["Fx"], r.Fx, rel_tol=1e-9, abs_tol=1e-6)
    el = twin.element
    state = el.get_state()
    heated = VFSBearing(spec, weight=W)
    heated.set_state(state)
    rise = heated.committed.temperature(heated.params) - spec_temperature0(heated)
    assert rise > 1.0  # K: 3 s of sliding at up to 1.3 m/s under the nominal pressure


def spec_temperature0(el: VFSBearing) -> float:
    assert el.params.heat is not None
    return el.params.heat.temperature0
