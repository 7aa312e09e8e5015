"""Rig MCAP logs read by the TypeScript reader @mcap/core (the one Foxglove uses) and by the
Python mcap reader, complete and truncated (as after a kill). Skipped when npm install fails."""

from __future__ import annotations

import pytest

from rig_bridge import read_log, run_simulated
from rig_bridge.clock import VirtualClock

pytestmark = pytest.mark.integration

@pytest.fixture(scope="module")
def smoke_log(tmp_path_factory):
    path = tmp_path_factory.mktemp("ts") / "smoke.mcap"
    s = run_simulated("smoke", log=path, bridge_options={"watchdog_s": 2.0}, clock=VirtualClock())
    assert s["end_reason"] == "completed"
    return path


def test_complete_log_ts_and_python(node_reader, smoke_log):
    py = read_log(smoke_log)
    assert py["complete"] and py["error"] is None
    counts = {t: len(m) for t, m in py["messages"].items()}
    for mode in ("indexed", "stream"):
        ts = node_reader(mode, smoke_log)
        assert ts["topics"] == counts, mode
        assert set(ts["schemaEncodings"]) == {"jsonschema"}
        assert set(ts["messageEncodings"]) == {"json"}
        assert set(ts["metadata"]) == set(py["metadata"])
        assert set(ts["attachments"]) == {"bearing.json", "protocol.json", "rig.json", "rig.dbc"}
        assert ts["firstSeq"]["/rig/measurement"] == 0
        assert ts["lastSeq"]["/rig/measurement"] == counts["/rig/measurement"] - 1
    assert node_reader("indexed", smoke_log)["messageCount"] == sum(counts.values())
    # the mcap package's indexed reader too
    from mcap.reader import make_reader

    with open(smoke_log, "rb") as fh:
        stats = make_reader(fh).get_summary().statistics
    assert stats.message_count == sum(counts.values())


def test_truncated_log_readable_to_last_chunk(node_reader, smoke_log, tmp_path):
    data = smoke_log.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: int(len(data) * 0.6)])  # as if killed mid-run
    py = read_log(cut)
    assert not py["complete"]
    n_py = len(py["messages"]["/rig/measurement"])
    assert n_py > 100
    seqs = [m["seq"] for m in py["messages"]["/rig/measurement"]]
    assert seqs == list(range(n_py))
    ts = node_reader("stream", cut)
    assert ts["topics"]["/rig/measurement"] == n_py
    assert {t: c for t, c in ts["topics"].items()} == {t: len(m) for t, m in
                                                        py["messages"].items()}
    assert "rig_effects" in ts["metadata"]
