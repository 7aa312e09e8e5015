"""Issue 18, part B: the rig's settings are validated before a bus is opened, no value disables a
safety setting, a rig log never replaces a file, and a run that lost too many measurements does
not end "completed"."""

from __future__ import annotations

import math

import can
import pytest

from rig_bridge import BridgeOptions, run_simulated
from rig_bridge.checks import DEFAULT_MAX_LOSS, check_bridge_options, check_sim_options
from rig_bridge.clock import VirtualClock
from rig_bridge.errors import RigError
from rig_bridge.log import McapLogger
from rig_bridge.playback.bridge import Bridge, measurement_loss
from rig_bridge.rig import RigLimits, load_rig
from rig_bridge.schedules import build_protocol, check_limits
from rig_bridge.sim.simulator import SimOptions
from rig_bridge.twin import bearing_spec

W = 1.227e6
SPEC = bearing_spec("table2.5-group1-proto1")
SHORT = {"name": "short", "W": W,
         "segments": [{"type": "harmonic", "amplitude": 0.1, "frequency": 0.5, "cycles": 1}]}


@pytest.mark.parametrize(("field", "value", "message"), [
    ("watchdog_s", math.inf, "--watchdog (watchdog_s): must be finite, got inf"),
    ("watchdog_s", math.nan, "--watchdog (watchdog_s): must be a number, got nan"),
    ("watchdog_s", 0.0, "--watchdog (watchdog_s): must be > 0, got 0.0"),
    ("watchdog_s", 60.0, "--watchdog (watchdog_s): must be <= 10.0, got 60.0"),
    ("trip_force_N", math.nan, "--trip-force (trip_force_N): must be a number, got nan"),
    ("trip_force_N", -1.0, "--trip-force (trip_force_N): must be > 0, got -1.0"),
    ("trip_force_N", 3e6, "--trip-force (trip_force_N): must be <= 2000000.0, the rig "
     "description's limits.trip_force_N (an option tightens it, never loosens it), got "
     "3000000.0"),
    ("trip_displacement_m", math.inf, "--trip-displacement (trip_displacement_m): must be "
     "finite, got inf"),
    ("stop_decel", 1e3, "stop_decel: must be <= 10.0, the rig description's limits.a_max_m_s2"),
    ("wait_for_rig_s", math.nan, "--wait-for-rig (wait_for_rig_s): must be a number, got nan"),
    ("spin_s", -1.0, "--spin (spin_s): must be >= 0, got -1.0"),
    ("chunk_size", 0, "--chunk-size (chunk_size): must be >= 1, got 0"),
    ("rate", 0.0, "--rate (rate): must be >= 1.0, got 0.0"),
    ("max_loss", 1.0, "--max-loss (max_loss): must be < 1, got 1.0"),
    ("look_ahead_s", math.nan, "--look-ahead (look_ahead_s): must be a number, got nan"),
])
def test_no_value_disables_or_corrupts_a_bridge_setting(field, value, message):
    with pytest.raises(RigError) as exc:
        check_bridge_options(BridgeOptions(**{field: value}), RigLimits())
    assert str(exc.value).startswith(message), str(exc.value)
    # the Python API refuses it before a bus is opened (no simulator thread is started)
    with pytest.raises(RigError, match=message.split(":")[0].split(" ")[0]):
        if field == "rate":  # run_simulated's own argument
            run_simulated(SHORT, rate=value)
        else:
            run_simulated(SHORT, bridge_options={field: value})


@pytest.mark.parametrize(("field", "value", "flag"), [
    ("rate", math.nan, "--rate"), ("rate", 0.0, "--rate"), ("weight", -1.0, "--weight"),
    ("weight", 0.0, "--weight"), ("frame_loss", 1.0, "--frame-loss"),
    ("friction_drift", math.nan, "--friction-drift"), ("idle_timeout", -1.0, "--idle-timeout"),
    ("servo_substeps", 0, "--servo-substeps"), ("silence", [(1.0, -1.0)], "--silence"),
    ("seed", -1, "--seed"), ("malformed_every", 1.5, "--malformed-every"),
])
def test_simulated_rig_options_are_checked(field, value, flag):
    with pytest.raises(RigError, match=flag):
        check_sim_options(SimOptions(**{field: value}))


def test_the_defaults_pass():
    check_bridge_options(BridgeOptions(), RigLimits())
    check_sim_options(SimOptions())
    assert BridgeOptions().max_loss == DEFAULT_MAX_LOSS


@pytest.mark.parametrize("key", ["trip_force_N", "trip_displacement_m", "watchdog_s"])
def test_rig_file_safety_limits_are_positive(key):
    with pytest.raises(RigError, match=f"rig.limits.{key}: must be > 0"):
        load_rig({"limits": {key: 0}})


@pytest.mark.parametrize("key", ["trip_force_N", "watchdog_s"])
def test_rig_limits_made_in_python_cannot_disable_a_safety_setting(key):
    from dataclasses import replace

    rig = replace(load_rig(None), limits=replace(RigLimits(), **{key: math.inf}))
    with pytest.raises(RigError, match=f"rig.limits.{key}: must be finite"):
        run_simulated(SHORT, rig=rig, bridge_options={"watchdog_s": None})


def test_rig_file_unknown_key_names_the_closest():
    with pytest.raises(RigError, match=r"rig.limit: unknown key \(did you mean 'limits'\?\)"):
        load_rig({"limit": {}})
    with pytest.raises(RigError, match="did you mean 'watchdog_s'"):
        load_rig({"limits": {"watchdog": 1.0}})


def test_nan_or_zero_load_where_the_bearing_moves_is_refused():
    p = build_protocol(SHORT, 100.0)
    p.W[5] = math.nan
    with pytest.raises(RigError, match="protocol W: nan .*not a finite number"):
        check_limits(p, RigLimits())
    p.W[:] = 0.0
    with pytest.raises(RigError, match="a vertical load > 0 is needed"):
        check_limits(p, RigLimits())


@pytest.mark.parametrize(("seg", "message"), [
    ({"type": "harmonic", "amplitude": 0.1, "frequency": 1, "cycles": 1, "ramp_cycle": 1},
     "protocol segments[0].ramp_cycle: unknown key (did you mean 'ramp_cycles'?)"),
    ({"type": "harmonic", "amplitude": 0.1, "frequency": 1, "cycles": 1e9},
     "protocol segments[0].cycles: must be <= 100000, got 1000000000.0"),
    ({"type": "harmonic", "amplitude": 0.1, "frequency": 1, "cycles": 2.5},
     "protocol segments[0].cycles: must be a whole number, got 2.5"),
    ({"type": "rest", "duration": 1e10},
     "protocol segments[0] (1e+10 s): needs 1000000000001 samples, more than the 10000000 "
     "accepted"),
    ({"type": "harmonic", "amplitude": 0.1, "frequency": 80, "cycles": 1},
     "protocol segments[0]: a frequency of 80 Hz is above half the sampling rate (50 Hz)"),
])
def test_protocol_keys_and_sizes(seg, message):
    with pytest.raises(RigError) as exc:
        build_protocol({"W": W, "segments": [seg]}, 100.0)
    assert str(exc.value) == message


@pytest.mark.parametrize(("seg", "match"), [
    ({"type": "asce7-16", "D_M": 0.1, "T_M": 3, "S_M1": 1, "S_MS": 5e-324, "B_M": 1},
     "item 4 would need .* inf cycles"),
    ({"type": "harmonic", "amplitude": 0.1, "frequency": 1, "cycles": 1, "ramp_cycles": 1e308},
     "ramp_cycles: must be <= 100000"),
    ({"type": "orbit", "amplitude": 3e307, "peak_velocity": 0.1, "cycles": 1},
     "a frequency of 0 Hz"),
    ({"type": "triangular", "amplitude": 1e300, "velocity": 1e-300, "cycles": 1},
     "samples, more than the 10000000 accepted"),
])
def test_extreme_protocol_numbers_are_one_error(seg, match):
    with pytest.raises(RigError, match=match):
        build_protocol({"W": W, "segments": [seg]}, 100.0)


def test_protocol_top_level_typo_is_named():
    with pytest.raises(RigError, match=r"protocol segmets: unknown key \(did you mean 'segments'"):
        build_protocol({"W": W, "segmets": []})


def test_a_rig_log_never_replaces_a_file(tmp_path):
    old = tmp_path / "old.mcap"
    old.write_bytes(b"an earlier log")
    with pytest.raises(RigError, match="exists"):
        McapLogger(old)
    assert old.read_bytes() == b"an earlier log"
    p = build_protocol(SHORT, 1000.0)
    bus = can.Bus(interface="virtual", channel="vfs-test-checks-log")
    try:
        with pytest.raises(RigError, match="--log: .*old.mcap exists"):
            Bridge(bus, p, SPEC, load_rig(None), BridgeOptions(), str(old))
        # no rig answers: no log is created at all (it is created once the rig has answered)
        new = tmp_path / "new.mcap"
        br = Bridge(bus, p, SPEC, load_rig(None), BridgeOptions(wait_for_rig_s=0.05, drain_s=0.0),
                    str(new))
        with pytest.raises(RigError, match="no heartbeat"):
            br.run()
        assert not new.exists()
    finally:
        bus.shutdown()
    assert old.read_bytes() == b"an earlier log"


def test_overwrite_replaces_an_earlier_log(tmp_path):
    old = tmp_path / "old.mcap"
    old.write_bytes(b"an earlier log")
    s = run_simulated("smoke", log=old, bridge_options={"watchdog_s": 2.0, "overwrite_log": True},
                      clock=VirtualClock())
    assert s["end_reason"] == "completed" and old.stat().st_size > 1000


def test_measurement_loss_beyond_the_threshold_is_not_completed(tmp_path):
    """30 % frame loss loses most measurement sets (3 frames each on classic CAN): the run ends
    measurement_loss, logged as its own event."""
    from bearing_model.io.rig_log import EVENT_TOPIC, read_log

    path = tmp_path / "loss.mcap"
    s = run_simulated(SHORT, log=path, sim_options={"frame_loss": 0.3, "seed": 3},
                      bridge_options={"watchdog_s": 2.0}, clock=VirtualClock())
    assert s["end_reason"] == "measurement_loss"
    assert s["measurement_loss"] > DEFAULT_MAX_LOSS
    assert s["measurement_loss"] == pytest.approx(measurement_loss(s))
    kinds = [m["kind"] for m in read_log(path)["messages"][EVENT_TOPIC]]
    assert "measurement_loss" in kinds
    # a threshold above the loss lets the same run complete
    s2 = run_simulated(SHORT, sim_options={"frame_loss": 0.3, "seed": 3},
                       bridge_options={"watchdog_s": 2.0, "max_loss": 0.95}, clock=VirtualClock())
    assert s2["end_reason"] == "completed"
