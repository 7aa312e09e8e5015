"""The simulated clock against real time: one replay against the simulated rig, once on the
virtual clock as fast as the computation allows and once in lockstep with the wall clock
(``VirtualClock(pace=1)``, the same replay in real time), gives the same MCAP log record for
record but for the wall times (issue 27: "with the simulated clock ... give logs equal to
lockstep runs"). It takes the protocol's few seconds of real time but does not need the machine
to keep real time (a paced clock is late, never wrong), so it is not marked ``realtime``.
"""

from __future__ import annotations

import pytest

from rig_bridge import read_log, run_simulated
from rig_bridge.clock import VirtualClock

pytestmark = pytest.mark.integration

CALM = {"watchdog_s": 2.0}


#: what differs between two runs of one replay besides the log's content: the machine's
#: measurements (the end event's summary), the log's path, the channel's name, the wall times
WALL_FIELDS = ("wall_s", "cpu_s", "cpu_fraction", "log")
WALL_METADATA = {"vfs_rig_log": ("channel", "start_time_ns"), "rig_clock": ("run_time_ns",)}


def _log_content(log):
    """A rig log's messages, log and publish times (ns since RUN was sent), metadata, without
    what the machine measured or the wall clock read."""
    run_ns = int(log["metadata"]["rig_clock"]["run_time_ns"])

    def same(m):  # the end event carries the summary
        return {**m, "data": {k: v for k, v in m["data"].items() if k not in WALL_FIELDS}}

    out = {}
    for topic, msgs in log["messages"].items():
        if topic == "/bridge/event":
            msgs = [same(m) for m in msgs]
        out[topic] = (msgs, [t - run_ns for t in log["log_times"][topic]],
                      [t - run_ns for t in log["publish_times"][topic]])
    meta = {name: {k: v for k, v in d.items() if k not in WALL_METADATA.get(name, ())}
            for name, d in log["metadata"].items() if name != "summary"}
    summary = {k: v for k, v in log["metadata"]["summary"].items() if k not in WALL_FIELDS}
    return out, meta, summary, log["attachments"]


def test_fast_run_gives_the_log_of_the_lockstep_run(tmp_path):
    """One replay against the simulated rig twice: on the virtual clock as fast as the
    computation allows, and in lockstep with the wall clock (``pace=1``: the same replay in
    real time). The two MCAP logs are equal record for record (content, log and publish
    times), metadata and attachments included, but for the wall times and what the machine
    measured (wall_s, cpu_s)."""
    proto = {"name": "lockstep", "W": 1.227e6,
             "segments": [{"type": "harmonic", "amplitude": 0.04, "frequency": 1.5,
                           "cycles": 1}]}
    logs, summaries = [], []
    for pace in (0.0, 1.0):
        path = tmp_path / f"pace{pace:g}.mcap"
        s = run_simulated(proto, log=path, bridge_options=CALM, clock=VirtualClock(
            start=100.0, pace=pace), sim_options={"frame_loss": 0.02, "seed": 3,
                                                  "malformed_every": 101})
        assert s["end_reason"] == "completed"
        logs.append(_log_content(read_log(path)))
        summaries.append({k: v for k, v in s.items() if k not in WALL_FIELDS + ("sim",)})
    fast, lockstep = logs
    assert fast[0].keys() == lockstep[0].keys()
    for topic in fast[0]:
        for what, a, b in zip(("messages", "log times", "publish times"), fast[0][topic],
                              lockstep[0][topic], strict=True):
            assert a == b, (topic, what)
    assert fast[1:] == lockstep[1:]
    assert summaries[0] == summaries[1]
    assert fast[0]["/rig/measurement"][0] and summaries[0]["seq_gaps"] > 0  # the loss is in it


@pytest.mark.parametrize("pace", [-1.0, float("nan"), float("inf")])
def test_a_bad_pace_is_a_setting_error(pace):
    from rig_bridge.errors import RigSettingError

    with pytest.raises(RigSettingError, match="pace"):
        VirtualClock(pace=pace)
