"""Watching a run live (issue 15): the Foxglove WebSocket stream (``rig_bridge.watch.live``), the
shipped Foxglove layout, and bad input (a port in use, a viewer that stalls or disconnects).
The cross-process acceptance runs in a private network namespace; the browser tests are
test_rig_view.py. The runs watched live are real time (marker ``realtime``, realtime_check.py):
their own counters first (no underrun, the clock ratio within 1 %), reruns, then the
diagnosis."""

from __future__ import annotations

import json
import subprocess
import sys
import threading
from pathlib import Path

import pytest

pytest.importorskip("foxglove")
pytest.importorskip("websockets")

import fox_client  # noqa: E402
from netns import needs_netns  # noqa: E402
from netns import run_in_netns as _run_in_netns  # noqa: E402
from realtime_check import assert_kept_real_time, realtime_attempts  # noqa: E402

from bearing_model.io.rig_log import (  # noqa: E402
    EVENT_TOPIC,
    MEASUREMENT_TOPIC,
    PREDICTION_TOPIC,
    SCHEMAS,
    SETPOINT_TOPIC,
    TOPICS,
    read_log,
)
from rig_bridge import run_simulated  # noqa: E402
from rig_bridge.errors import RigError  # noqa: E402
from rig_bridge.watch.layout import field_paths, rig_test_layout  # noqa: E402
from rig_bridge.watch.live import LOG_TOPIC, STATUS_SCHEMA, STATUS_TOPIC, LiveServer  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
LAYOUT = ROOT / "docs" / "foxglove" / "rig-test.json"
CLIENT = Path(fox_client.__file__)
VFS = [sys.executable, "-m", "bearing_model.cli"]


def _watch(url: str, seconds: float, **kw) -> tuple[threading.Thread, dict]:
    """A viewer in a thread, returned once it has subscribed (so that it sees the whole run)."""
    out: dict = {}
    ready = threading.Event()
    th = threading.Thread(target=lambda: out.update(fox_client.run(url, seconds, ready=ready,
                                                                   **kw)))
    th.start()
    assert ready.wait(30), "the viewer did not subscribe"
    return th, out


def _check_channels(rep: dict) -> None:
    """The four rig-log topics as json/jsonschema with the log's schemas; the events also as
    foxglove.Log; the status."""
    ch = rep["channels"]
    for t in TOPICS:
        assert ch[t]["encoding"] == "json" and ch[t]["schemaEncoding"] == "jsonschema", t
        assert ch[t]["schemaName"] == SCHEMAS[t][0]
        assert json.loads(ch[t]["schema"]) == SCHEMAS[t][1]
    assert ch[LOG_TOPIC]["schemaName"] == "foxglove.Log"
    assert json.loads(ch[STATUS_TOPIC]["schema"]) == STATUS_SCHEMA


def _kept(x: tuple) -> None:
    assert_kept_real_time(x[0])


# -- in process ----------------------------------------------------------------------------------
@pytest.mark.realtime
def test_live_stream_in_process(tmp_path):
    """run_simulated(live=server): a viewer sees the four channels, decimated measurements and
    predictions of the same ticks, every event (also as foxglove.Log), the final status; the log
    keeps every tick."""
    def once(i: int) -> tuple:
        log = tmp_path / f"live{i}.mcap"
        with LiveServer(port=0, rate_Hz=100) as server:
            th, rep = _watch(server.url, 30)
            s = run_simulated("smoke", log=log, live=server)
            server.close(linger_s=0.5)
            th.join(40)
        return s, rep, log, server

    s, rep, log, server = realtime_attempts(once, _kept, "live stream in process")
    assert rep.get("subprotocol") == "foxglove.sdk.v1", rep
    _check_channels(rep)
    assert s["end_reason"] == "completed" and s["seq_gaps"] == 0
    n = s["n_measurements"]
    c = rep["counts"]
    # 1 kHz decimated to 100/s: every 10th tick (the viewer connects during the first ticks)
    assert n // 10 - 30 <= c[MEASUREMENT_TOPIC] <= n // 10 + 1, c
    assert abs(c[PREDICTION_TOPIC] - c[MEASUREMENT_TOPIC]) <= 1
    assert all(m["seq"] % 10 == 0 for m in rep["samples"][MEASUREMENT_TOPIC])
    assert {"ux", "Fx", "W", "vx", "t_rig"} <= set(rep["samples"][MEASUREMENT_TOPIC][0])
    assert {"Fx", "Fx_total", "mu"} <= set(rep["samples"][PREDICTION_TOPIC][0])
    assert c[EVENT_TOPIC] == c[LOG_TOPIC] >= 3  # limit_check, start, stop at least
    assert rep["samples"][STATUS_TOPIC][-1]["state"] == "ended"
    assert rep["samples"][STATUS_TOPIC][-1]["end_reason"] == "completed"
    out = read_log(log)  # the log is never decimated
    assert out["complete"] and len(out["messages"][MEASUREMENT_TOPIC]) == n
    assert len(out["messages"][SETPOINT_TOPIC]) == s["n_setpoints"]
    assert server.published[MEASUREMENT_TOPIC] == (n + 9) // 10


@pytest.mark.realtime
def test_foxglove_client_receives_every_channel_at_the_documented_rate(node_js):
    """Foxglove's own client (@foxglove/ws-protocol's FoxgloveClient, npm; tests/js/
    fox_client.js), given the subprotocol docs/rig.md names: every channel is advertised and
    received, the setpoints, measurements and predictions at the --live-rate (100/s per topic),
    every event (on /bridge/event and as foxglove.Log), the status a few times a second to
    the end."""
    def once(i: int) -> tuple:
        with LiveServer(port=0, rate_Hz=100) as server:
            p = subprocess.Popen(["node", str(node_js / "fox_client.js"), server.url, "60"],
                                 stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
            ready, err = threading.Event(), []

            def pump() -> None:
                assert p.stderr is not None
                for line in p.stderr:
                    err.append(line)
                    if line.startswith("subscribed"):
                        ready.set()

            th = threading.Thread(target=pump, daemon=True)
            th.start()
            try:
                assert ready.wait(30), f"FoxgloveClient did not subscribe: {''.join(err)}"
                s = run_simulated("smoke", live=server)
                server.close(linger_s=0.5)
                out, _ = p.communicate(timeout=60)
            finally:
                if p.poll() is None:
                    p.kill()
            th.join(5)
        assert p.returncode == 0, "".join(err)
        return s, json.loads(out)

    s, rep = realtime_attempts(once, _kept, "FoxgloveClient")
    assert rep["subprotocol"] == "foxglove.sdk.v1" and rep["error"] is None, rep
    assert set(rep["channels"]) == {*TOPICS, LOG_TOPIC, STATUS_TOPIC}
    assert all(rep["channels"][t]["encoding"] == "json" for t in (*TOPICS, STATUS_TOPIC))
    assert rep["channels"][LOG_TOPIC]["schemaName"] == "foxglove.Log"
    assert s["end_reason"] == "completed"
    n, c = s["n_measurements"], rep["counts"]
    for topic in (MEASUREMENT_TOPIC, PREDICTION_TOPIC):
        rate = (c[topic] - 1) / (rep["last"][topic] - rep["first"][topic])
        assert rate == pytest.approx(100.0, rel=0.15), (topic, rate, c[topic])
    assert n // 10 - 30 <= c[MEASUREMENT_TOPIC] <= n // 10 + 1, c
    # the setpoints of the same ticks, sent up to the look-ahead (0.2 s) before their time
    assert abs(c[SETPOINT_TOPIC] - c[MEASUREMENT_TOPIC]) <= 21, c
    assert {"ux", "Fx", "W", "vx"} <= set(rep["samples"][MEASUREMENT_TOPIC])
    assert c[EVENT_TOPIC] == c[LOG_TOPIC] >= 3  # never thinned
    status_rate = (c[STATUS_TOPIC] - 1) / (rep["last"][STATUS_TOPIC] - rep["first"][STATUS_TOPIC])
    assert 2.0 <= status_rate <= 6.0, status_rate  # every 0.25 s
    assert rep["status"]["state"] == "ended" and rep["status"]["end_reason"] == "completed"


@pytest.mark.realtime
def test_stalled_and_dropped_viewers_never_touch_the_run(tmp_path):
    """One viewer that never reads, one that drops its connection mid-run, one that watches:
    the run completes with every tick logged; the watching viewer gets the whole stream."""
    def once(i: int) -> tuple:
        log = tmp_path / f"stall{i}.mcap"
        with LiveServer(port=0, backlog=64) as server:
            t1, stalled = _watch(server.url, 8, stall=True)
            t2, dropped = _watch(server.url, 8, disconnect_after=0.8)
            t3, good = _watch(server.url, 30)
            s = run_simulated("smoke", log=log, live=server)
            server.close(linger_s=0.5)
            for t in (t1, t2, t3):
                t.join(40)
        return s, stalled, dropped, good, log

    s, stalled, dropped, good, log = realtime_attempts(once, _kept, "stalled viewers")
    assert s["end_reason"] == "completed" and s["seq_gaps"] == 0 and s["underruns"] == 0
    assert stalled["closed"] == "stalled (never read)"
    assert dropped["closed"] == "disconnected by the client"
    assert good["counts"][MEASUREMENT_TOPIC] >= s["n_measurements"] // 10 - 30
    out = read_log(log)
    assert out["complete"] and len(out["messages"][MEASUREMENT_TOPIC]) == s["n_measurements"]


@pytest.mark.realtime
def test_live_without_log(tmp_path):
    """--live without --log: the stream alone."""
    def once(i: int) -> tuple:
        with LiveServer(port=0) as server:
            th, rep = _watch(server.url, 30)
            s = run_simulated("smoke", live=server)
            server.close(linger_s=0.3)
            th.join(40)
        return s, rep

    s, rep = realtime_attempts(once, _kept, "live without log")
    assert s["end_reason"] == "completed"
    assert rep["counts"][MEASUREMENT_TOPIC] > 50


# -- bad input -------------------------------------------------------------------------------------
def test_port_in_use_is_one_line_and_no_run(tmp_path):
    with LiveServer(port=0) as server:
        with pytest.raises(RigError, match="cannot serve on 127.0.0.1:.*in use"):
            LiveServer(port=server.port)
        log = tmp_path / "never.mcap"
        r = subprocess.run([*VFS, "replay", "--simulated", "--protocol", "smoke", "--bearing",
                            "table2.5-group1-proto1", "--live", "--live-port", str(server.port),
                            "--log", str(log)], capture_output=True, text=True, timeout=120,
                           cwd=ROOT)
    assert r.returncode == 2, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "in use" in lines[0] and "--live-port" in lines[0], r.stderr
    assert "Traceback" not in r.stderr and r.stdout == ""
    assert not log.exists()  # the run never started


@pytest.mark.parametrize("args, words", [
    (["--live-port", "70000"], "--live-port"),
    (["--live-rate", "0"], "--live-rate"),
])
def test_bad_live_options_one_line(args, words):
    r = subprocess.run([*VFS, "replay", "--simulated", "--protocol", "smoke", "--bearing",
                        "table2.5-group1-proto1", "--live", *args], capture_output=True,
                       text=True, timeout=120, cwd=ROOT)
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert words in r.stderr


# -- the layout ----------------------------------------------------------------------------------
def test_layout_is_the_generated_one():
    """docs/foxglove/rig-test.json is ``python -m rig_bridge.watch.layout`` (one definition)."""
    assert json.loads(LAYOUT.read_text()) == rig_test_layout()


def test_layout_paths_resolve_to_schema_fields():
    """Every field path of the shipped layout names a topic the live server serves and a field
    of that topic's schema (the rig log's for the four topics)."""
    schemas = {t: s for t, (_, s) in SCHEMAS.items()} | {STATUS_TOPIC: STATUS_SCHEMA}
    paths = field_paths(json.loads(LAYOUT.read_text()))
    assert len(paths) >= 12
    topics_seen = set()
    for p in paths:
        if p in schemas:  # whole-topic panels (raw messages)
            topics_seen.add(p)
            continue
        topic, _, field = p.rpartition(".")
        assert topic in schemas, f"{p}: topic {topic!r} not served"
        assert field in schemas[topic]["properties"], f"{p}: no field {field!r} in {topic}"
        topics_seen.add(topic)
    assert {MEASUREMENT_TOPIC, PREDICTION_TOPIC, SETPOINT_TOPIC, EVENT_TOPIC} <= topics_seen
    assert LOG_TOPIC not in topics_seen and STATUS_TOPIC not in topics_seen  # live only


# -- across processes, in a private network namespace ----------------------------------------
def _summary_line(s: dict) -> str:
    return (f"margin {s['stream_margin_ms']:.0f} ms, misses {s['deadline_misses']}/"
            f"{s['wakeups']}, gaps {s['seq_gaps']}, underruns {s['underruns']},"
            f" CPU {100 * s['cpu_fraction']:.0f} %")


@pytest.mark.integration
@pytest.mark.slow
@pytest.mark.realtime
@needs_netns
def test_cross_process_live_eucentre_harmonic(tmp_path):
    """rig-sim and replay --live as two processes over udp_multicast, a viewer as a third, in a
    private network namespace: eucentre-harmonic at 1 kHz; the viewer sees the four channels
    as json/jsonschema and >= 50 messages/s of measurements and predictions carrying ux and Fx;
    the log is complete; the stream margin is that of the same run without --live, within
    noise (the run without it goes first, in the same namespace)."""
    def once(i: int) -> tuple:
        d = tmp_path / f"run{i}"
        d.mkdir()
        rep_file = d / "viewer.json"
        body = ""
        for name, live in (("base", ""), ("live", "--live --live-port 8765")):
            viewer = (f"$PY {CLIENT} ws://127.0.0.1:8765 --seconds 60 --out {rep_file} &\n"
                      "VIEW=$!\n") if live else ""
            body += f"""\
                $VFS rig-sim --specimen table2.5-group1-proto1 $BUS --idle-timeout 5 \\
                    --realtime 2> {d}/sim-{name}.err &
                SIM=$!
                {viewer}
                $VFS replay --protocol eucentre-harmonic --bearing table2.5-group1-proto1 \\
                    $BUS --log {d}/{name}.mcap --summary-json {d}/{name}.json --watchdog 1.0 \\
                    --look-ahead 1 --quiet {live} || {{ echo "{name} run"; exit 1; }}
                wait $SIM
                """
        body += "wait $VIEW\n"
        return _run_in_netns(d, body, timeout=300), d

    def kept(x: tuple) -> None:  # both runs, the one without a viewer and the one with
        for name in ("base", "live"):
            p = x[1] / f"{name}.json"
            assert_kept_real_time(json.loads(p.read_text()) if p.exists() else None)

    r, d = realtime_attempts(once, kept, "live across processes")
    rep_file = d / "viewer.json"
    assert r.returncode == 0, r.stdout + r.stderr
    base = json.loads((d / "base.json").read_text())
    live = json.loads((d / "live.json").read_text())
    rep = json.loads(rep_file.read_text())
    print(f"\nwithout --live: {_summary_line(base)}\nwith --live, 1 viewer: {_summary_line(live)}"
          f"\nviewer: {rep['counts']}")
    _check_channels(rep)
    for s in (base, live):
        assert s["end_reason"] == "completed" and s["seq_gaps"] == 0
        assert s["n_measurements"] == s["n_setpoints"] == 15080
    for topic in (MEASUREMENT_TOPIC, PREDICTION_TOPIC):
        span = rep["last"][topic] - rep["first"][topic]
        rate = (rep["counts"][topic] - 1) / span
        assert span > 10 and rate >= 50, (topic, rep["counts"][topic], span)
    assert {"ux", "Fx"} <= set(rep["samples"][MEASUREMENT_TOPIC][0])
    assert "Fx" in rep["samples"][PREDICTION_TOPIC][0]
    out = read_log(d / "live.mcap")
    seqs = [m["seq"] for m in out["messages"][MEASUREMENT_TOPIC]]
    assert out["complete"] and seqs == list(range(15080))  # no gaps, not decimated
    assert len(out["messages"][PREDICTION_TOPIC]) == 15080
    # the stream margin with a viewer against without one, within this machine's noise (a
    # quarter of the look-ahead; 1 s as in test_rig_process.py: this shared machine's own stalls
    # reach 0.4 s under load, the timing acceptance with the default 50 ms is test_rig_timing.py)
    look = 1e3 * live["look_ahead_s"]
    assert live["stream_margin_ms"] >= min(base["stream_margin_ms"], look) - 0.25 * look
