"""Long synthetic rig logs (issue 31): a rig log of any length, written block by block with the
format's writer (:class:`~bearing_model.io.rig_log.RigLogWriter`) in what a ``rig_bridge``
run writes: the four topics (``/rig/setpoint``, ``/rig/measurement``, ``/twin/prediction``,
``/bridge/event``), the same metadata records (``vfs_rig_log``, ``rig_limits``,
``rig_effects``, ``rig_stream``, ``bearing``, ``protocol``, ``specimen``, ``rig_clock``,
``summary``) and attachments, the measurements quantised as the rig's CAN encoding
(``rig_bridge/link/rig.dbc``: u 1 um, v 10 um/s, W 1 kN, F 0.5 N, temperature 0.01 K).

What is simulated, offline and in arrays (no bus, no clock): the protocol is a repeated block
of segments (default: EUCENTRE-style harmonic cycles, 3 at +-0.3 m and 0.5 m/s, a 2 s rest,
3 at 0.2 m/s, a 2 s rest; each harmonic segment with half-cycle cosine ramps as
:func:`.synthetic.harmonic_protocol`); the actuator follows it exactly (no servo lag); the
specimen's force is the element's (:func:`bearing_model.fast.run_history`, state carried from
block to block); the measured force adds the rig's effects (:class:`RigEffects`: platen inertia,
rig friction, viscous term) and Gaussian sensor noise; the vertical load has a 1 % ripple. The
twin's prediction is the model bearing (``bearing``) run along the measured kinematics plus the
rig's effects with the bridge's backward-difference acceleration (50 ms). Memory stays bounded
(one block of arrays at a time): a 1-hour log at 1 kHz (3.6 M ticks, ~2.4 GB) takes a few
minutes, most of it the writer's JSON.

Units: SI (m, m/s, m/s^2, N, s); W positive in compression.
"""

from __future__ import annotations

import json
import math
import os
import time
from collections.abc import Iterator, Mapping, Sequence
from typing import Any

import numpy as np

from .. import about
from ..element import Params, State, trial
from ..io.rig_log import (
    DEFAULT_CHUNK_SIZE,
    EUCENTRE_SIM_EFFECTS,
    EVENT_TOPIC,
    FORMAT_VERSION,
    MEASUREMENT_TOPIC,
    PREDICTION_TOPIC,
    SETPOINT_TOPIC,
    TOPICS,
    RigEffects,
    RigLogWriter,
)
from ..spec import BearingSpec, load_bearing
from .synthetic import harmonic_protocol

#: The EUCENTRE prototype's vertical load (seed Sec. 2.4 group 1: 25 MPa on a 0.125 m pad) [N].
EUCENTRE_W = 25e6 * math.pi * 0.125**2
#: The default block: ("harmonic", amplitude [m], peak velocity [m/s], cycles) and ("rest", s).
EUCENTRE_BLOCK: tuple[tuple[Any, ...], ...] = (
    ("harmonic", 0.3, 0.5, 3), ("rest", 2.0), ("harmonic", 0.3, 0.2, 3), ("rest", 2.0))
#: One eucentre-harmonic test (3 cycles +-0.3 m at 0.5 m/s): the short log to compare with.
THREE_CYCLES: tuple[tuple[Any, ...], ...] = (("harmonic", 0.3, 0.5, 3),)
#: The true specimen of the default log (examples/data/specimen.json's friction on the table 2.5
#: group 2 geometry): mu_max 0.064 / 0.088, mu_ratio 0.45, alpha 30 s/m.
SPECIMEN = {
    "name": "long-log-specimen",
    "description": "Table 2.5 group 2 geometry, mu_max 0.064 / 0.088, mu_ratio 0.45, alpha 30 s/m",
    "radius_of_curvature": 4.5, "pad_radius": 0.1,
    "rings": [{"outer_radius": 0.15, "friction": {"law": "mokha", "mu_max": 0.064,
                                                 "mu_ratio": 0.45, "alpha": 30.0}},
              {"outer_radius": 0.45, "friction": {"law": "mokha", "mu_max": 0.088,
                                                 "mu_ratio": 0.45, "alpha": 30.0}}],
    "activation_displacement": 1e-05,
}
#: The rig's CAN resolution of each measured field (rig_bridge/link/rig.dbc).
RESOLUTION = {"ux": 1e-6, "uy": 1e-6, "vx": 1e-5, "vy": 1e-5, "W": 1000.0, "Fx": 0.5,
              "Fy": 0.5, "temperature": 0.01}
#: The bridge's look-ahead [s] (setpoints are sent this much before they play) and a round trip.
LOOK_AHEAD_S = 0.2
RTT_S = LOOK_AHEAD_S + 1e-3


def block_protocol(block: Sequence[tuple[Any, ...]], rate: float) -> dict[str, np.ndarray]:
    """One block of segments sampled at ``rate`` [Hz]: ``t`` from 0, ``ux``, ``vx``, ``ax``
    and ``cycle`` (1-based within the block, 0 in ramps and rests)."""
    parts: list[dict[str, np.ndarray]] = []
    for seg in block:
        if seg[0] == "harmonic":
            _, amp, vel, cycles = seg
            parts.append(harmonic_protocol(amp, vel, int(cycles), rate))
        elif seg[0] == "rest":
            n = max(int(round(seg[1] * rate)), 1)
            z = np.zeros(n)
            parts.append({"t": np.arange(n) / rate, "ux": z, "vx": z, "ax": z,
                          "cycle": np.zeros(n, dtype=int)})
        else:
            raise ValueError(f"unknown segment type {seg[0]!r}")
    out: dict[str, list[np.ndarray]] = {k: [] for k in ("ux", "vx", "ax", "cycle")}
    c0 = 0
    for p in parts:
        for k in ("ux", "vx", "ax"):
            out[k].append(p[k])
        out["cycle"].append(np.where(p["cycle"] > 0, p["cycle"] + c0, 0))
        c0 = max(c0, int(p["cycle"].max()))
    cols = {k: np.concatenate(v) for k, v in out.items()}
    cols["t"] = np.arange(cols["ux"].size) / rate
    return cols


def _description(block: Sequence[tuple[Any, ...]], n_blocks: int, weight: float,
                 name: str) -> dict[str, Any]:
    """The protocol as a ``rig_bridge`` protocol description (its ``segments``)."""
    segs = []
    for seg in block:
        if seg[0] == "harmonic":
            segs.append({"type": "harmonic", "amplitude": seg[1], "peak_velocity": seg[2],
                         "cycles": seg[3], "ramp_cycles": 0.5})
        else:
            segs.append({"type": "rest", "duration": seg[1]})
    return {"name": name, "description": f"{n_blocks} x the block {json.dumps(segs)}",
            "W": weight, "segments": segs * n_blocks}


def _history(params: Params, state: State, ux: np.ndarray, vx: np.ndarray, W: np.ndarray,
             dt: float) -> tuple[dict[str, np.ndarray], State]:
    """The element along a unidirectional history from ``state``: ``Fx, Fy, N, mu, r`` and the
    final state (the compiled kernel where it applies, else the reference ``trial``)."""
    from .. import fast

    z = np.zeros_like(ux)
    dts = np.full(ux.size, dt)
    if fast.applicable(params):
        out, st, (code, row, val) = fast.run_history(params, ux, z, vx, z, W, state, dts)
        if code == fast.OK:
            cols = dict(zip(fast.FAST_COLUMNS, out.T, strict=True))
            return {k: cols[k].copy() for k in ("Fx", "Fy", "N", "mu", "r")}, st
    res: dict[str, list[float]] = {k: [] for k in ("Fx", "Fy", "N", "mu", "r")}
    st = state
    for u, v, w in zip(ux.tolist(), vx.tolist(), W.tolist(), strict=True):
        r, st = trial(params, st, u, 0.0, v, 0.0, w, None, dt)
        for k in res:
            res[k].append(float(getattr(r, k)))
    return {k: np.asarray(v) for k, v in res.items()}, st


def _spec(b: BearingSpec | Mapping[str, Any] | str) -> BearingSpec:
    return b if isinstance(b, BearingSpec) else load_bearing(b)


def _quantise(x: np.ndarray, step: float) -> np.ndarray:
    return np.round(x / step) * step


def blocks(duration_s: float, *, specimen: BearingSpec, bearing: BearingSpec, weight: float,
           effects: RigEffects, rate: float, block: Sequence[tuple[Any, ...]], seed: int,
           W_ripple: float = 0.01) -> Iterator[dict[str, np.ndarray]]:
    """The log's ticks, one protocol block at a time, until ``duration_s`` [s] is covered
    (whole blocks): per tick the setpoint (``t, sp_ux, cycle``), the measurement (``ux ... Fy,
    temperature``, quantised) and the prediction (``p_*``), plus ``F_true`` (the specimen's
    force)."""
    proto = block_protocol(block, rate)
    nb = proto["t"].size
    n_blocks = max(1, math.ceil(duration_s * rate / nb - 1e-9))
    rng = np.random.default_rng(seed)
    dt = 1.0 / rate
    true_p = Params(specimen, specimen.k_initial(weight))
    model_p = Params(bearing, bearing.k_initial(weight))
    st_true, st_model = State(), State()
    cyc0, work = 0, 0.0
    k_acc = max(int(round(0.05 * rate)), 1)  # the twin's backward difference over 50 ms
    v_prev = np.zeros(k_acc)
    eff = effects
    for b in range(n_blocks):
        t = proto["t"] + b * nb * dt
        u, v, a = proto["ux"], proto["vx"], proto["ax"]
        W = weight * (1.0 + W_ripple * np.sin(2 * math.pi * 0.37 * t))
        tru, st_true = _history(true_p, st_true, u, v, W, dt)
        z = np.zeros(nb)
        rx, _ = eff.force_array(v, z, a, z, W)
        g = rng.standard_normal
        m = {"ux": u + eff.noise_u_m * g(nb), "uy": eff.noise_u_m * g(nb),
             "vx": v + eff.noise_v_m_s * g(nb), "vy": eff.noise_v_m_s * g(nb),
             "W": W + eff.noise_W_N * g(nb), "Fx": tru["Fx"] + rx + eff.noise_F_N * g(nb),
             "Fy": eff.noise_F_N * g(nb)}
        # the simulated rig's temperature stand-in: T0 + dissipated work / 20 kJ/K (DBC range)
        steps = np.abs(tru["Fx"] * v) * dt
        temp = 20.0 + (work + np.cumsum(steps)) / 2.0e4
        work += float(steps.sum())
        m["temperature"] = np.clip(temp, -50.0, 605.35)
        m = {k: _quantise(x, RESOLUTION[k]) for k, x in m.items()}
        pred, st_model = _history(model_p, st_model, m["ux"], m["vx"], m["W"], dt)
        vx_hist = np.concatenate([v_prev, m["vx"]])
        ax = (vx_hist[k_acc:] - vx_hist[:-k_acc]) / (k_acc * dt)
        if b == 0:
            ax[:k_acc] = 0.0  # the twin's window fills first
        v_prev = m["vx"][-k_acc:]
        px, py = eff.force_array(m["vx"], m["vy"], ax, np.zeros(nb), m["W"])
        cyc = np.where(proto["cycle"] > 0, proto["cycle"] + cyc0, 0)
        cyc0 += int(proto["cycle"].max())
        yield {"seq": b * nb + np.arange(nb), "t": t, "sp_ux": u, "sp_W": np.full(nb, weight),
               "cycle": cyc, **m, "p_Fx": pred["Fx"], "p_Fy": pred["Fy"], "p_N": pred["N"],
               "p_mu": pred["mu"], "p_r": pred["r"], "p_Fx_total": pred["Fx"] + px,
               "p_Fy_total": pred["Fy"] + py, "F_true": tru["Fx"]}


def write_long_log(
    path: str | os.PathLike[str],
    duration_s: float,
    *,
    specimen: BearingSpec | Mapping[str, Any] | str | None = None,
    bearing: BearingSpec | Mapping[str, Any] | str = "table2.5-group2",
    weight: float = EUCENTRE_W,
    effects: RigEffects = EUCENTRE_SIM_EFFECTS,
    rate: float = 1000.0,
    block: Sequence[tuple[Any, ...]] = EUCENTRE_BLOCK,
    seed: int = 0,
    finish: bool = True,
    chunk_size: int = DEFAULT_CHUNK_SIZE,
    start_time_ns: int = 1_800_000_000_000_000_000,
    name: str = "long-eucentre",
) -> dict[str, Any]:
    """Write a rig log of at least ``duration_s`` [s] (whole blocks of ``block``) at ``rate``
    [Hz] to ``path``, as a ``rig_bridge`` run writes it (the module's docstring says what is
    simulated). ``specimen``: the true bearing (default :data:`SPECIMEN`); ``bearing``: the
    twin's model (the log's ``bearing`` metadata); ``finish=False`` leaves the file as a killed
    recorder does (no summary, no footer). Returns ``n`` (ticks), ``duration_s``, ``cycles``,
    ``bytes`` and ``elapsed_s``."""
    t0 = time.perf_counter()
    spec = _spec(dict(SPECIMEN) if specimen is None else specimen)
    model = _spec(bearing)
    nb = block_protocol(block, rate)["t"].size
    n_blocks = max(1, math.ceil(duration_s * rate / nb - 1e-9))
    proto = _description(block, n_blocks, weight, name)
    n_steps = n_blocks * nb
    spec_json, proto_json = json.dumps(model.to_dict()), json.dumps(proto)
    md: dict[str, dict[str, Any]] = {
        "vfs_rig_log": {"producer": "vfs-twin bearing_model.calibration.long_log",
                        "producer_version": about.version(), "control_rate_Hz": float(rate),
                        "can_variant": "classic", "interface": "none (offline simulation)",
                        "channel": "", "clock": "simulated", "start_time_ns": str(start_time_ns),
                        "chunk_size": str(chunk_size), "format_version": FORMAT_VERSION},
        "rig_limits": {"ux_max_m": 0.48, "uy_max_m": 0.48, "v_max_m_s": 2.2, "a_max_m_s2": 10.0,
                       "F_max_N": 2e6, "W_max_N": 5e7, "trip_force_N": 2e6,
                       "trip_displacement_m": 0.49, "watchdog_s": 1.0},
        "rig_effects": effects.to_metadata(),
        "rig_stream": {"look_ahead_s": LOOK_AHEAD_S, "look_ahead_samples": int(LOOK_AHEAD_S * rate),
                       "buffer_samples": 1024, "extrapolate_s": 0.02, "stop_decel_m_s2": 5.0,
                       "status_interval_s": 0.005},
        "bearing": {"name": str(model.meta.get("name", "")), "json": spec_json,
                    "weight_N": float(weight)},
        "protocol": {"name": name, "json": proto_json, "rate_Hz": float(rate),
                     "n_steps": str(n_steps), "duration_s": float((n_steps - 1) / rate)},
        "specimen": {"name": str(spec.meta.get("name", "")), "json": json.dumps(spec.to_dict()),
                     "friction_drift": 0.0, "options": json.dumps({"rate": rate, "seed": seed})},
        "rig_clock": {"run_time_ns": str(start_time_ns), "rate_Hz": float(rate)},
    }
    att = [("bearing.json", "application/json", spec_json.encode()),
           ("protocol.json", "application/json", proto_json.encode())]
    ns = 1e9 / rate
    look = int(LOOK_AHEAD_S * 1e9)
    n = cycles = 0
    peak = 0.0
    err2 = err2_b = 0.0
    with open(path, "wb") as fh:
        w = RigLogWriter(fh, library="vfs-twin bearing_model.calibration.long_log",
                         chunk_size=chunk_size)
        w.start(md, att, topics=TOPICS, time_ns=start_time_ns)
        ev = {"seq": 0, "kind": "start", "level": "info",
              "message": f"replay '{name}' at {rate:g} Hz",
              "data": {"n_steps": n_steps, "duration_s": (n_steps - 1) / rate,
                       "look_ahead_s": LOOK_AHEAD_S}}
        w.write(EVENT_TOPIC, ev, start_time_ns)
        for cols in blocks(duration_s, specimen=spec, bearing=model, weight=weight,
                           effects=effects, rate=rate, block=block, seed=seed):
            L = {k: v.tolist() for k, v in cols.items()}
            write = w.write
            for i, seq in enumerate(L["seq"]):
                ts = start_time_ns + int(seq * ns)
                write(SETPOINT_TOPIC, {"seq": seq, "t": L["t"][i], "ux": L["sp_ux"][i], "uy": 0.0,
                                       "W": L["sp_W"][i], "mode": "run", "cycle": L["cycle"][i]},
                      max(ts - look, start_time_ns), ts)
                write(MEASUREMENT_TOPIC, {
                    "seq": seq, "t": L["t"][i], "ux": L["ux"][i], "uy": L["uy"][i],
                    "vx": L["vx"][i], "vy": L["vy"][i], "W": L["W"][i], "Fx": L["Fx"][i],
                    "Fy": L["Fy"][i], "temperature": L["temperature"][i], "status": 0,
                    "rtt": RTT_S, "t_rig": L["t"][i], "underruns": 0}, ts + 500_000, ts)
                write(PREDICTION_TOPIC, {
                    "seq": seq, "Fx": L["p_Fx"][i], "Fy": L["p_Fy"][i], "N": L["p_N"][i],
                    "mu": L["p_mu"][i], "r": L["p_r"][i], "Fx_total": L["p_Fx_total"][i],
                    "Fy_total": L["p_Fy_total"][i]}, ts + 600_000, ts)
            n += len(L["seq"])
            cycles = max(cycles, max(L["cycle"]))
            peak = max(peak, float(np.max(np.hypot(cols["Fx"], cols["Fy"]))))
            err2 += float(np.sum((cols["p_Fx_total"] - cols["Fx"]) ** 2
                                 + (cols["p_Fy_total"] - cols["Fy"]) ** 2))
            err2_b += float(np.sum((cols["p_Fx"] - cols["Fx"]) ** 2
                                   + (cols["p_Fy"] - cols["Fy"]) ** 2))
        if finish:
            end = start_time_ns + int(n * ns)
            counts = {"n_setpoints": n, "n_measurements": n, "seq_gaps": 0,
                      "deadline_misses": 0, "malformed_frames": 0, "can_errors": 0,
                      "model_errors": 0, "stale_measurements": 0, "events": 2,
                      "underruns": 0, "end_reason": "completed", "rate_Hz": float(rate),
                      "protocol": name, "n_steps": n_steps, "peak_force_N": peak,
                      "rms_over_peak": math.sqrt(err2 / n) / peak,
                      "rms_over_peak_bearing_only": math.sqrt(err2_b / n) / peak,
                      "look_ahead_s": LOOK_AHEAD_S, "rtt_p50_s": RTT_S, "rtt_p99_s": RTT_S,
                      "rig_time_span_s": (n - 1) / rate, "last_seq_measured": n - 1,
                      "log": os.fspath(path), "clock": "simulated"}
            w.write(EVENT_TOPIC, {"seq": n - 1, "kind": "stop", "level": "info",
                                  "message": "end: completed", "data": counts}, end)
            w.add_metadata("summary", counts)
            w.finish()
    return {"n": n, "duration_s": n / rate, "cycles": cycles,
            "bytes": os.path.getsize(path), "elapsed_s": time.perf_counter() - t0}


__all__ = ["EUCENTRE_BLOCK", "EUCENTRE_W", "SPECIMEN", "THREE_CYCLES", "block_protocol",
           "blocks", "write_long_log"]
