"""Rig timing as a real lab has it (issue 13): the rig's controller is the clock, the bridge
streams ahead, PC stalls never reach the actuator. Two processes in a private network namespace
(netns.py): ``vfs rig-sim --realtime`` (the simulated controller stands for a hard real-time one;
best effort without privilege) and ``vfs replay`` with its defaults (50 ms look-ahead, normal
scheduling: the PC is not real-time), eucentre-harmonic at 1 kHz, classic CAN framing.

- a 30 ms SIGSTOP of the replay process once a second, and separately a CPU hog on the bridge's
  core: 0 underruns, 0 gaps, the rig clock in real time (span of t_rig against the span of the
  receive times within 1 %), measured displacement on the setpoint of the same seq (RMS < 1 %,
  max < 3 % of the amplitude), twin error < 5 %;
- a 600 ms freeze, longer than the buffer: underruns reported, the rig decelerates to hold on its
  own within its acceleration limit, the events are logged, the run ends (``underrun``, exit 1),
  the log is complete and readable;
- SIGKILL of the bridge: the rig is at rest within the documented time, the log up to the kill
  is readable and complete (its writer process finishes it).

Real time (marker ``realtime``, realtime_check.py): this machine is shared. Before the
acceptance, each run's own counters say whether the machine kept real time: no stall of the
replay of its own at least as long as the look-ahead (on top of the injected one: no stream can
ride that out), the rig's clock against the receive times within 1 %, no rig tick later than
the look-ahead; for the freeze and kill tests, the fault hit a running replay. A run that fails
these is rerun twice, then the test fails with the diagnosis ("machine could not keep real time:
..."); never skipped. Any other failure fails at once.
The four tests take about 1.5 min: ``pytest -m "not realtime"`` and ``-m "not slow"`` leave them
out, ``pytest tests/rig_bridge/test_rig_timing.py -s`` runs them alone and prints the numbers.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from netns import finished_log, needs_netns, run_in_netns, sim_stats
from realtime_check import assert_kept_real_time, realtime_attempts

from bearing_model.io.rig_log import read_rig_log
from rig_bridge import load_rig, read_log
from rig_bridge.link import codec as C

pytestmark = [pytest.mark.integration, pytest.mark.slow, pytest.mark.realtime]

STALL = Path(__file__).with_name("stall.py")
AMPLITUDE = 0.3  # eucentre-harmonic [m]
N_STEPS = 15080
LOOK_AHEAD = 0.05  # the replay's default [s]
RIG = load_rig("eucentre-sim")
#: a replay wake-up this late [s] (the injected stall and the machine's own) is one no stream of
#: LOOK_AHEAD rides out
MAX_LATE_S = LOOK_AHEAD - 0.005
#: the servo settles within this [s] once the command holds (docs/rig.md)
SETTLE_S = 0.1
#: stall.py: count from when the log holds about 0.5 s of the run
INTO_RUN = "--wait-file {log} --min-bytes 300000"


def _run(tmp_path: Path, tag: str, *, stall: str = "", hog: bool = False,
         timeout: float = 150) -> dict:
    """rig-sim + replay in a fresh namespace; ``stall``: stall.py arguments against the replay
    (``{log}`` is the log's path), ``hog``: a busy loop on CPU 0 with the replay pinned there."""
    d = tmp_path / tag
    d.mkdir()
    log, summ = d / "run.mcap", d / "summary.json"
    pin = "--cpu 0" if hog else ""
    hog_on = 'taskset -c 0 $PY -c "while True: pass" &\nHOG=$!\n' if hog else ""
    hog_off = "kill $HOG\n" if hog else ""
    fault = f"$PY {STALL} $REP {stall.format(log=log)} --out {d}/stalls.json\n" if stall else ""
    r = run_in_netns(d, hog_on + f"""\
$VFS rig-sim --specimen table2.5-group1-proto1 $BUS --idle-timeout 1 --realtime 2> {d}/sim.err &
SIM=$!
$VFS replay --protocol eucentre-harmonic --bearing table2.5-group1-proto1 $BUS --log {log} \\
    --summary-json {summ} {pin} > {d}/replay.out 2> {d}/replay.err &
REP=$!
""" + fault + """wait $REP
RC=$?
""" + hog_off + """wait $SIM
echo "replay exit $RC"
""", timeout=timeout)
    out = {"dir": d, "log": log, "stdout": r.stdout, "stderr": r.stderr,
           "rc": int(r.stdout.split("replay exit ")[-1].split()[0]) if "replay exit" in r.stdout
           else None, "sim": sim_stats((d / "sim.err").read_text())}
    out["summary"] = json.loads(summ.read_text()) if summ.exists() else None
    stalls = d / "stalls.json"
    out["stalls"] = json.loads(stalls.read_text())["stops_s"] if stalls.exists() else []
    return out


def _stream_checks(res: dict) -> tuple[list[str], dict]:
    """The acceptance of a run that must ride through: problems (empty = accepted), numbers."""
    s, problems = res["summary"], []
    if s is None:
        return [f"no summary (exit {res['rc']}): {res['stderr'][-300:]}"], {}
    o = read_log(res["log"])
    meas = o["messages"]["/rig/measurement"]
    seq = np.array([m["seq"] for m in meas])
    t_rig = np.array([m["t_rig"] for m in meas])
    rx = np.array(o["log_times"]["/rig/measurement"]) * 1e-9
    sp = {m["seq"]: m["ux"] for m in o["messages"]["/rig/setpoint"]}
    ux = np.array([m["ux"] for m in meas])
    both = np.array([k in sp for k in seq])  # a stopped rig measures beyond the stream
    err = ux[both] - np.array([sp[k] for k in seq[both]])
    nums = {
        "underruns": s["underruns"], "gaps": s["seq_gaps"], "margin_ms": s["stream_margin_ms"],
        "clock": (t_rig[-1] - t_rig[0]) / (rx[-1] - rx[0]),
        "track_rms": float(np.sqrt(np.mean(err**2))) / AMPLITUDE,
        "track_max": float(np.max(np.abs(err))) / AMPLITUDE, "twin": s["rms_over_peak"],
        "late_max_ms": 1e3 * s["late_max_s"], "misses": s["deadline_misses"],
        "stalls_ms": [round(1e3 * x, 1) for x in res["stalls"]],
        "rig_late_max_ms": 1e3 * float(res["sim"]["late_max_s"]),
        "cpu_bridge": s["cpu_fraction"], "cpu_rig": float(res["sim"]["cpu_fraction"]),
    }
    if s["end_reason"] != "completed" or res["rc"] != 0:
        problems.append(f"end_reason {s['end_reason']}, exit {res['rc']}")
    if s["underruns"] or max(m["underruns"] for m in meas):
        problems.append(f"{s['underruns']} underruns")
    if s["seq_gaps"] or not s["n_measurements"] == s["n_setpoints"] == N_STEPS:
        problems.append(f"gaps {s['seq_gaps']}, {s['n_measurements']} measurements")
    if not np.all(np.diff(seq) == 1):
        problems.append("measurement seq not contiguous")
    if not (nums["track_rms"] < 0.01 and nums["track_max"] < 0.03):
        problems.append(f"tracking RMS {nums['track_rms']:.2%} max {nums['track_max']:.2%}")
    if not s["rms_over_peak"] < 0.05:
        problems.append(f"twin error {s['rms_over_peak']:.2%}")
    return problems, nums


def _log_clock_ratio(res: dict) -> float | None:
    """The span of t_rig against the span of the receive times of the logged measurements."""
    if not res["log"].exists():
        return None
    o = read_log(res["log"])
    meas = o["messages"].get("/rig/measurement", [])
    rx = np.array(o["log_times"].get("/rig/measurement", [])) * 1e-9
    if len(meas) < 2 or rx[-1] <= rx[0]:
        return None
    return (meas[-1]["t_rig"] - meas[0]["t_rig"]) / (rx[-1] - rx[0])


def _kept_real_time(res: dict, *, fault_hit: bool | None = None) -> None:
    """The run's own timing counters (realtime_check.py), before the acceptance: no replay
    wake-up as late as the look-ahead, the rig's clock in real time (from the log), no rig tick
    as late as the look-ahead; ``fault_hit`` False: the run ended before the fault reached it."""
    s = res["summary"]
    extra = []
    if fault_hit is False:
        extra.append(f"the run ended ({(s or {}).get('end_reason')}) before the fault hit it")
    ratio = _log_clock_ratio(res) if fault_hit is None else None
    stream = fault_hit is None  # a run that must ride through (the freeze and kill: by design
    # late and underrunning once the fault hit)
    assert_kept_real_time(s, res["sim"], max_underruns=None,
                          max_late_s=MAX_LATE_S if stream else None,
                          max_rig_late_s=MAX_LATE_S if stream else None,
                          clock_ratio=ratio, clock_tolerance=0.01 if stream else None,
                          extra=extra)


def _accept(tmp_path: Path, name: str, **kw) -> dict:
    res = realtime_attempts(lambda i: _run(tmp_path, f"{name}{i}", **kw), _kept_real_time, name)
    problems, nums = _stream_checks(res)
    print(f"\n{name}: {nums} {problems or 'accepted'}")
    if problems:
        pytest.fail(f"{name}: {'; '.join(problems)} ({nums})")
    return nums


@needs_netns
def test_sigstop_30ms_every_second_reaches_no_actuator(tmp_path):
    nums = _accept(tmp_path, "sigstop", stall="--every 1 --stop 0.03")
    assert len(nums["stalls_ms"]) >= 10 and min(nums["stalls_ms"]) >= 30.0
    assert nums["margin_ms"] < 1e3 * LOOK_AHEAD  # the stalls did eat into the buffer


@needs_netns
def test_cpu_hog_on_the_bridge_core_reaches_no_actuator(tmp_path):
    _accept(tmp_path, "hog", hog=True)


def _faulted(tmp_path: Path, name: str, ok, **kw) -> dict:
    """A run whose fault must hit a running replay (``ok(res)``): rerun when the machine
    ended it first (the replay stopped on an underrun of its own before the fault), then failed
    with that diagnosis."""
    return realtime_attempts(lambda i: _run(tmp_path, f"{name}{i}", **kw),
                             lambda r: _kept_real_time(r, fault_hit=bool(ok(r))), name)


@needs_netns
def test_600ms_freeze_rig_decelerates_to_hold_and_the_run_ends(tmp_path):
    # 0.6 s after the log holds 0.5 s of the run (300 kB)
    res = _faulted(tmp_path, "freeze", lambda r: bool(r["stalls"]),
                   stall=f"{INTO_RUN} --first 0.6 --stop 0.6 --count 1")
    s, sim = res["summary"], res["sim"]
    assert res["stalls"] and res["stalls"][0] >= 0.6
    print(f"\n600 ms freeze: exit {res['rc']}, end {s['end_reason']}, underruns {s['underruns']},"
          f" rig stop {sim['stop_reason']} at t_rig {sim['stop_begin_s']} s, at rest"
          f" {sim['rest_s']} s, peak deceleration {float(sim['stop_decel_max_m_s2']):.2f} m/s^2")
    assert res["rc"] == 1 and s["end_reason"] == "underrun"  # a safety stop, as documented
    assert s["underruns"] > 0 and int(sim["underruns"]) > 0
    assert sim["stop_reason"] == "underrun" and sim["rest_s"] != "None"
    # the log: complete, readable, the events there, the underruns in the measurements
    o = read_log(res["log"])
    assert o["complete"] and o["error"] is None
    kinds = [e["kind"] for e in o["messages"]["/bridge/event"]]
    assert "underrun" in kinds and "underrun_stop" in kinds and kinds[-1] == "summary"
    meas = o["messages"]["/rig/measurement"]
    seq = np.array([m["seq"] for m in meas])
    assert np.all(np.diff(seq) == 1)  # the rig kept measuring through the freeze
    status = np.array([m["status"] for m in meas])
    und = np.array([m["underruns"] for m in meas])
    first = int(np.argmax((status & C.ST_UNDERRUN) > 0))
    assert status[first] & C.ST_UNDERRUN and und[-1] >= int(sim["underruns"]) - 1
    # from the underrun on: extrapolation, then deceleration to hold within the rig's limits
    vx = np.array([m["vx"] for m in meas])[first:]
    ux = np.array([m["ux"] for m in meas])[first:]
    dt = 1e-3
    k = 5  # 5 ms differences: the velocity noise (0.1 mm/s) adds < 0.05 m/s^2
    acc = (vx[k:] - vx[:-k]) / (k * dt)
    assert np.max(np.abs(acc)) < RIG.limits.a_max_m_s2
    assert float(sim["stop_decel_max_m_s2"]) < RIG.limits.a_max_m_s2
    hold = np.nonzero(status[first:] & C.ST_HOLD)[0]
    assert hold.size
    settled = hold[0] + int(SETTLE_S / dt)  # the command holds; the servo settles
    assert settled < vx.size - 10
    assert np.all(np.abs(vx[settled:]) < 0.002)  # at rest: sensor noise only
    assert np.ptp(ux[settled:]) < 1e-4
    log = read_rig_log(res["log"], check_units=False)
    assert log.time_field == "t_rig" and log.n == len(meas)


@needs_netns
def test_sigkill_bridge_rig_holds_on_its_own(tmp_path):
    # the rig-sim exits on its idle timeout only if the replay died mid-run (else: STOP)
    res = _faulted(tmp_path, "kill", lambda r: r["sim"]["exit_reason"] == "idle",
                   stall=f"{INTO_RUN} --first 2 --kill")
    sim = res["sim"]
    ctl = RIG.controller
    v = 0.5  # eucentre-harmonic's peak velocity [m/s]
    # documented: at rest within extrapolate_s + v / stop_decel + 0.1 s (servo settling) after
    # the last setpoint the rig played
    bound = ctl.extrapolate_s + v / ctl.stop_decel(RIG.limits) + SETTLE_S
    took = float(sim["rest_s"]) - float(sim["last_played_s"])
    print(f"\nSIGKILL: rig played to {sim['last_played_s']} s, stopped ({sim['stop_reason']}),"
          f" at rest {took * 1e3:.0f} ms later (bound {bound * 1e3:.0f} ms), final speed"
          f" {float(sim['final_speed_m_s']):.1e} m/s, peak deceleration"
          f" {float(sim['stop_decel_max_m_s2']):.2f} m/s^2")
    assert sim["stop_reason"] == "underrun" and sim["exit_reason"] == "idle"
    assert 0 < took <= bound
    assert float(sim["final_speed_m_s"]) < 1e-3
    assert float(sim["stop_decel_max_m_s2"]) < RIG.limits.a_max_m_s2
    o = finished_log(res["log"])
    assert o["complete"]  # finished by the writer process, which outlives the bridge
    seq = [m["seq"] for m in o["messages"]["/rig/measurement"]]
    assert len(seq) > 500 and seq == list(range(len(seq)))
    log = read_rig_log(res["log"], check_units=False)
    assert not log.truncated and log.time_field == "t_rig" and math.isclose(log.t[1], 1e-3)
