"""Python API: replay a protocol against the simulated rig in the same process (virtual bus).

>>> from rig_bridge import run_simulated
>>> s = run_simulated("eucentre-harmonic", bearing="table2.5-group1-proto1", log="run.mcap")
>>> s["seq_gaps"], s["deadline_miss_rate"], s["rms_over_peak"]
"""

from __future__ import annotations

import json
import uuid
from collections.abc import Callable
from dataclasses import asdict
from pathlib import Path
from typing import Any

import can

from .checks import check_bridge_options, check_sim_options
from .clock import Clock, clock_of
from .link.transport import local_pair, open_bus
from .playback.bridge import Bridge, BridgeOptions, Progress, run_on_bus
from .rig import RigSource, load_rig
from .schedules import Protocol, ProtocolSource, load_protocol
from .sim.simulator import EMPTY, RigSimulator, SimOptions
from .twin import BearingSource, bearing_spec

#: The look-ahead [s] of a replay whose rig runs in the same process (a stall hits both), and
#: the stall of that process [s] beyond which the rig's clock pauses with it.
IN_PROCESS_LOOK_AHEAD_S = 0.2
IN_PROCESS_PAUSE_S = 0.02


def _protocol(source: ProtocolSource, rate: float) -> Protocol:
    return source if isinstance(source, Protocol) else load_protocol(source, rate)


def _live(live: Any) -> tuple[Any, bool]:
    """``live=True``: a :class:`~rig_bridge.watch.live.LiveServer` on 127.0.0.1:8765 owned by the
    call; a server passed in is the caller's; None/False: no live stream."""
    if live is True:
        from .watch.live import LiveServer

        return LiveServer(), True
    return (live or None), False


def replay(protocol: ProtocolSource, bearing: BearingSource, *, rig: RigSource = None,
           log: str | Path | None = None, interface: str | None = None,
           channel: str | None = None, bitrate: int | None = None,
           options: BridgeOptions | None = None, progress: Progress | None = None,
           bus: can.BusABC | None = None, specimen_meta: dict[str, Any] | None = None,
           live: Any = None, clock: Clock | None = None) -> dict[str, Any]:
    """Replay ``protocol`` (preset/file/mapping/Protocol) on a CAN bus with the model ``bearing``
    (preset/file/mapping/BearingSpec); returns the summary dict (see
    :meth:`rig_bridge.playback.bridge.RunState.summary`). ``bus``: an open python-can bus (else one
    is opened from ``interface``/``channel``/``bitrate`` and shut down at the end). ``live``: also
    stream the run for viewers (``True``: on 127.0.0.1:8765; or a ``rig_bridge.watch.live.
    LiveServer``). ``clock``: what the bridge keeps time by (:mod:`rig_bridge.clock`; default
    the real one, the only one for a rig in another process)."""
    opt = options or BridgeOptions()
    proto = _protocol(protocol, opt.rate)
    spec = bearing_spec(bearing)
    rigd = load_rig(rig)
    server, own_live = _live(live)
    c = clock_of(clock)
    try:
        return run_on_bus(lambda b: Bridge(b, proto, spec, rigd, opt, str(log) if log else None,
                                           progress, {"interface": interface or "",
                                                      "channel": channel or "",
                                                      "clock": c.name},
                                           specimen_meta, live=server, clock=c),
                          bus, interface, channel, bitrate, opt.fd)
    finally:
        if own_live:
            server.close()


def run_simulated(protocol: ProtocolSource = "eucentre-harmonic",
                  bearing: BearingSource = "table2.5-group1-proto1",
                  specimen: BearingSource | None = None, *, rig: RigSource = None,
                  log: str | Path | None = None, rate: float = 1000.0, fd: bool = False,
                  sim_options: SimOptions | dict[str, Any] | None = None,
                  bridge_options: BridgeOptions | dict[str, Any] | None = None,
                  progress: Progress | None = None, estop_after_s: float | None = None,
                  setup: Callable[[Bridge], None] | None = None, live: Any = None,
                  clock: Clock | None = None) -> dict[str, Any]:
    """Run the simulated rig in a thread on python-can's virtual bus and replay ``protocol``
    against it (``vfs replay --simulated``). ``specimen`` (default: the same as ``bearing``) is
    the true bearing of the rig; ``"none"`` is an empty run (rig effects only, for a rig
    characterisation). ``bridge_options`` default to a 1 s watchdog and a 0.2 s look-ahead,
    ``sim_options`` to a rig clock that pauses for stalls over 20 ms (a stall of the shared
    process stalls both). ``setup`` is called with the :class:`Bridge`
    before it runs (signal handlers). ``live`` as in :func:`replay`. ``clock``: what the rig and
    the bridge keep time by (:mod:`rig_bridge.clock`): the real one by default; a
    :class:`~rig_bridge.clock.VirtualClock` runs the replay in simulated time, as fast as the
    computation allows and independent of the machine's load (``estop_after_s`` then counts
    simulated seconds too). Returns the bridge summary plus ``sim`` (the simulator's
    counters)."""
    spec = bearing_spec(bearing)
    empty = isinstance(specimen, str) and specimen.lower() in EMPTY
    spec_true = None if empty else (bearing_spec(specimen) if specimen is not None else spec)
    if isinstance(sim_options, SimOptions):
        so = sim_options
    else:
        sim_kw: dict[str, Any] = {"pause_on_stall_s": IN_PROCESS_PAUSE_S}
        so = SimOptions(**(sim_kw | dict(sim_options or {})))
    so.rate, so.fd = rate, fd
    if isinstance(bridge_options, BridgeOptions):
        bo = bridge_options
    else:
        # simulator and bridge share one process: a scheduling stall of the process stalls both,
        # so the defaults here are a 1 s watchdog (the rig file's watchdog_s applies to vfs
        # replay) and a 0.2 s look-ahead
        bridge_kw: dict[str, Any] = {"watchdog_s": 1.0, "look_ahead_s": IN_PROCESS_LOOK_AHEAD_S}
        bo = BridgeOptions(**(bridge_kw | dict(bridge_options or {})))
    bo.rate, bo.fd = rate, fd
    rigd = load_rig(rig)
    check_sim_options(so)  # every setting checked before a bus is opened
    check_bridge_options(bo, rigd.limits, rigd.controller.capacity)
    server, own_live = _live(live)  # before the rig starts: a port in use ends nothing
    chan = f"vfs-rig-{uuid.uuid4().hex[:8]}"
    c = clock_of(clock)
    # simulated time: both ends in this thread, an in-process channel without copies or locks
    bus_rig, bus_br = (local_pair(chan, fd=fd) if not c.real_time
                       else (open_bus("virtual", chan, fd=fd), open_bus("virtual", chan, fd=fd)))
    sim = RigSimulator(bus_rig, spec_true, rigd, so, clock=c)
    c.join()  # this thread, the bridge's: a member before the rig's thread starts
    sim.start()
    meta = {"name": "none" if spec_true is None else str(spec_true.meta.get("name", "")),
            "json": "null" if spec_true is None else json.dumps(spec_true.to_dict()),
            "friction_drift": so.friction_drift, "options": json.dumps(asdict(so))}
    proto = _protocol(protocol, rate)
    timer = None
    try:
        br = Bridge(bus_br, proto, spec, rigd, bo, str(log) if log else None, progress,
                    {"interface": "virtual", "channel": chan, "clock": c.name}, meta,
                    live=server, clock=c)
        if setup is not None:
            setup(br)
        if estop_after_s is not None:
            timer = c.call_later(estop_after_s, br.estop)
        summary = br.run()
    finally:
        if timer:
            timer.cancel()
        sim.request_stop()  # before this thread leaves the clock: the rig ends, not runs on
        c.leave()
        sim.stop()
        bus_br.shutdown()
        bus_rig.shutdown()
        if own_live:
            server.close()
    summary["sim"] = dict(sim.stats)
    return summary
