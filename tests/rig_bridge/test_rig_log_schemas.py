"""Every message of every log topic validates against the schema its file names (issue 29 item
3), under Python's jsonschema (Draft 2020-12) and ajv's strict mode (npm, tests/js: an unknown
keyword such as version 1's ``unit`` fails the schema's compilation): a replay with frame loss,
a hybrid test with frame loss (its lost measurements are ``null`` in ``/hybrid/state``), and a
replay whose processes were killed (SIGKILL of the control process and the log's writer: no
summary, a torn last chunk, read up to its last complete record)."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
import uuid
from collections import Counter
from pathlib import Path
from typing import Any

import jsonschema
from mcap.exceptions import McapError
from mcap.reader import NonSeekingReader

from bearing_model.io.rig_log import HYBRID_TOPIC, SCHEMAS
from rig_bridge import run_simulated
from rig_bridge.clock import VirtualClock

ROOT = Path(__file__).resolve().parents[2]
STRUCTURE = ROOT / "examples" / "structure_3story_hybrid.json"
RECORD = ROOT / "data" / "ground_motions" / "elcentro1940_array9_180.csv"
MODEL = "table2.5-group1-proto1"


def _python_check(path: Path) -> tuple[Counter[str], Counter[str], Counter[str]]:
    """(messages, invalid messages, messages with a null) per topic, by jsonschema, reading
    in file order up to the first error (a killed log's end)."""
    n: Counter[str] = Counter()
    bad: Counter[str] = Counter()
    nulls: Counter[str] = Counter()
    validators: dict[int, Any] = {}
    with open(path, "rb") as f:
        try:
            for schema, channel, message in NonSeekingReader(f).iter_messages(
                    log_time_order=False):
                assert schema is not None
                if schema.id not in validators:
                    sch = json.loads(schema.data)
                    jsonschema.Draft202012Validator.check_schema(sch)
                    validators[schema.id] = jsonschema.Draft202012Validator(sch)
                msg = json.loads(message.data)
                n[channel.topic] += 1
                bad[channel.topic] += not validators[schema.id].is_valid(msg)
                nulls[channel.topic] += None in msg.values()
        except McapError:
            pass
    return n, bad, nulls


def _ajv_check(js: Path, path: Path) -> dict[str, Any]:
    r = subprocess.run(["node", str(js / "validate_mcap.js"), str(path)], capture_output=True,
                       text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    return json.loads(r.stdout)


def _both(node_js: Path, path: Path, topics: set[str]) -> tuple[Counter[str], dict[str, Any]]:
    """Both validators find every message of ``topics`` (and any other) valid, and the same
    messages; the per-topic nulls and ajv's report."""
    n, bad, nulls = _python_check(path)
    assert set(n) >= topics and all(n[t] > 0 for t in topics), n
    assert sum(bad.values()) == 0, bad
    ajv = _ajv_check(node_js, path)
    assert ajv["schemaErrors"] == [] and ajv["invalid"] == {}, ajv["firstErrors"]
    assert ajv["topics"] == dict(n)
    return nulls, ajv


def test_a_replay_with_frame_loss(tmp_path: Path, node_js: Path) -> None:
    log = tmp_path / "lossy.mcap"
    s = run_simulated("eucentre-harmonic", log=log, clock=VirtualClock(),
                      sim_options={"frame_loss": 0.05})
    assert s["sim"]["dropped_tx"] > 0 and s["sim"]["dropped_rx"] > 0
    _both(node_js, log, {"/rig/setpoint", "/rig/measurement", "/twin/prediction",
                         "/bridge/event"})


def test_a_hybrid_test_with_frame_loss(tmp_path: Path, node_js: Path) -> None:
    """1 % of the frames lost: the steps whose measurement was lost have null measured values
    in /hybrid/state, which its schema admits."""
    from rig_bridge.hybrid.bridge import HybridOptions, prepare, run_hybrid
    from rig_bridge.link.transport import local_pair
    from rig_bridge.sim.simulator import RigSimulator, SimOptions

    setup = prepare(STRUCTURE, RECORD, MODEL, HybridOptions(duration_s=3.0))
    clock = VirtualClock()
    bus_rig, bus_br = local_pair(f"vfs-schema-{uuid.uuid4().hex[:8]}")
    sim = RigSimulator(bus_rig, MODEL, None, SimOptions(rate=setup.options.rate,
                                                        frame_loss=0.01, seed=3), clock=clock)
    sim.start()
    log = tmp_path / "hybrid.mcap"
    try:
        run_hybrid(None, None, None, setup=setup, bus=bus_br, clock=clock, log=log)
    finally:
        sim.stop()
        bus_br.shutdown()
        bus_rig.shutdown()
    nulls, _ = _both(node_js, log, {HYBRID_TOPIC, "/rig/measurement"})
    assert nulls[HYBRID_TOPIC] > 0  # the lost measurements, as null


def test_a_killed_replay(tmp_path: Path, node_js: Path) -> None:
    """SIGKILL of the replay's process group (the control process and the log's writer) in
    the middle of the run: what the file holds validates."""
    log = tmp_path / "killed.mcap"
    p = subprocess.Popen([sys.executable, "-m", "bearing_model.cli", "replay", "--protocol",
                          "eucentre-harmonic", "--bearing", MODEL, "--simulated", "--log",
                          str(log)], cwd=tmp_path, stdout=subprocess.DEVNULL,
                         stderr=subprocess.DEVNULL, start_new_session=True)
    try:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and (not log.exists()
                                               or log.stat().st_size < 200_000):
            assert p.poll() is None, "the replay ended before it was killed"
            time.sleep(0.05)
    finally:
        os.killpg(p.pid, signal.SIGKILL)
        p.wait(timeout=60)
    _, ajv = _both(node_js, log, {"/rig/setpoint", "/rig/measurement"})
    assert ajv["truncated"] and sum(ajv["topics"].values()) > 100


def test_every_schema_compiles_under_ajv_strict_where_version_1s_did_not(
        tmp_path: Path, node_js: Path) -> None:
    """The generated schemas have only 2020-12 keywords; version 1's ``unit`` keyword is what
    ajv's strict mode refused."""
    from mcap.writer import Writer

    v1 = json.loads((ROOT / "tests" / "bearing_model" / "io" / "data" /
                     "rig_log_schemas_v1.json").read_text())
    for which, table in (("now", {t: json.dumps(s) for t, (_, s) in SCHEMAS.items()}),
                         ("v1", {t: v1[t]["data"] for t in SCHEMAS})):
        path = tmp_path / f"{which}.mcap"
        with open(path, "wb") as f:
            w = Writer(f)
            w.start()
            for topic, data in table.items():
                sid = w.register_schema(SCHEMAS[topic][0], "jsonschema", data.encode())
                w.register_channel(topic, "json", sid)
            w.finish()
        errors = _ajv_check(node_js, path)["schemaErrors"]
        if which == "now":
            assert errors == []
        else:
            assert errors and all('unknown keyword: "unit"' in e for e in errors), errors
