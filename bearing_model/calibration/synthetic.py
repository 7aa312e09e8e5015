"""Synthetic rig tests for the calibration's tests, examples and benchmarks: harmonic protocols
shaped like ``rig_bridge``'s ``harmonic`` segment and rig logs of a known specimen, with platen
inertia, rig friction and seeded sensor noise, written in the rig-log format.

Units: SI (m, m/s, m/s^2, N, s); W positive in compression.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Mapping
from typing import Any

import numpy as np

from ..element import Params, State, trial
from ..io.rig_log import EUCENTRE_SIM_EFFECTS, RigEffects, write_rig_log
from ..spec import BearingSpec


def harmonic_protocol(
    amplitude: float = 0.3, peak_velocity: float = 0.5, cycles: int = 3, rate: float = 1000.0,
    ramp_cycles: float = 0.5,
) -> dict[str, np.ndarray]:
    """A harmonic displacement protocol shaped like ``rig_bridge``'s ``harmonic`` segment:
    ``u = A env(t) sin(2 pi f t)`` over ``cycles + 2 ramp_cycles`` periods with cosine ramps in
    and out. Returns ``t`` [s], ``ux`` [m], ``vx`` [m/s], ``ax`` [m/s^2] (exact derivatives) and
    ``cycle`` (1-based full-amplitude cycle number, 0 in the ramps)."""
    w = peak_velocity / amplitude
    T = 2 * math.pi / w
    tr = ramp_cycles * T
    total = (cycles + 2 * ramp_cycles) * T
    t = np.arange(0.0, total, 1.0 / rate)
    env = np.ones_like(t)
    d1 = np.zeros_like(t)
    d2 = np.zeros_like(t)
    if tr > 0:
        k = math.pi / tr
        m1 = t < tr
        env[m1] = 0.5 * (1 - np.cos(k * t[m1]))
        d1[m1] = 0.5 * k * np.sin(k * t[m1])
        d2[m1] = 0.5 * k * k * np.cos(k * t[m1])
        m2 = t > total - tr
        tt = total - t[m2]
        env[m2] = 0.5 * (1 - np.cos(k * tt))
        d1[m2] = -0.5 * k * np.sin(k * tt)
        d2[m2] = 0.5 * k * k * np.cos(k * tt)
    s, c = np.sin(w * t), np.cos(w * t)
    u = amplitude * env * s
    v = amplitude * (d1 * s + env * w * c)
    a = amplitude * (d2 * s + 2 * d1 * w * c - env * w * w * s)
    cyc = np.floor((t - tr) / T).astype(int) + 1
    cyc[(t < tr) | (cyc > cycles)] = 0
    return {"t": t, "ux": u, "vx": v, "ax": a, "cycle": cyc}


def concat_protocols(*parts: Mapping[str, np.ndarray], rest_s: float = 0.0
                     ) -> dict[str, np.ndarray]:
    """Protocols one after the other (same rate), cycle numbers continued."""
    out: dict[str, list[np.ndarray]] = {k: [] for k in ("t", "ux", "vx", "ax", "cycle")}
    t0 = 0.0
    c0 = 0
    for p in parts:
        dt = float(p["t"][1] - p["t"][0])
        out["t"].append(p["t"] + t0)
        out["ux"].append(p["ux"])
        out["vx"].append(p["vx"])
        out["ax"].append(p["ax"])
        out["cycle"].append(np.where(p["cycle"] > 0, p["cycle"] + c0, 0))
        t0 = float(out["t"][-1][-1]) + dt + rest_s
        c0 = max(c0, int(out["cycle"][-1].max()))
    return {k: np.concatenate(v) for k, v in out.items()}


def synthetic_rig_log(
    path: str | os.PathLike[str] | None,
    specimen: Any,
    protocol: Mapping[str, np.ndarray],
    *,
    weight: float = 785e3,
    effects: RigEffects | None = None,
    seed: int = 0,
    bearing_meta: Any = None,
    friction_drift: float = 0.0,
    W_ripple: float = 0.01,
    finish: bool = True,
    write_effects: bool = True,
) -> dict[str, np.ndarray]:
    """Simulate a rig test of ``specimen`` (a :class:`~bearing_model.spec.BearingSpec`) along a
    unidirectional ``protocol`` (from :func:`harmonic_protocol`) and, if ``path``, write it as a
    rig log. The measured force includes platen inertia and rig friction per ``effects``
    (default :data:`~bearing_model.io.rig_log.EUCENTRE_SIM_EFFECTS`, the ``eucentre-sim`` rig of
    ``rig_bridge``) and Gaussian sensor noise (seeded). ``friction_drift`` scales all friction by
    ``(1 + drift)^(cycle - 1)``. A heating specimen (a ``ptv`` law) writes its surface
    temperature as a sensor sees it (as in rig_bridge.sim.simulator: 1 s first-order lag, 0.1 K
    noise), else 20 degC. Returns the measurement columns plus the true bearing force
    ``Fx_true``."""
    eff = effects if effects is not None else EUCENTRE_SIM_EFFECTS
    rng = np.random.default_rng(seed)
    t = np.asarray(protocol["t"], dtype=float)
    u = np.asarray(protocol["ux"], dtype=float)
    v = np.asarray(protocol["vx"], dtype=float)
    a = np.asarray(protocol["ax"], dtype=float)
    cyc = np.asarray(protocol.get("cycle", np.zeros(t.size)), dtype=int)
    n = t.size
    W = weight * (1.0 + W_ripple * np.sin(2 * math.pi * 0.37 * t))
    specs = {}
    F = np.zeros(n)
    temp = np.full(n, 20.0)
    st = State()
    p = Params(specimen, specimen.k_initial(weight))
    k = 1
    steps = np.diff(t, prepend=t[0]) if n else t  # the time steps drive frictional heating
    for i in range(n):
        k = max(int(cyc[i]), k)
        if friction_drift and k not in specs:
            d = specimen.to_dict()
            for ring in d["rings"]:
                fr = ring["friction"]
                key = next((c for c in ("mu_max", "mu_ref") if c in fr), "mu")
                fr[key] = fr[key] * (1.0 + friction_drift) ** (k - 1)
            specs[k] = Params(BearingSpec.from_dict(d), p.ke)
        pk = specs[k] if friction_drift else p
        res, st = trial(pk, st, float(u[i]), 0.0, float(v[i]), 0.0, float(W[i]), None,
                        float(steps[i]))
        F[i] = res.Fx
        if pk.heat is not None:
            temp[i] = st.temperature(pk)
    if p.heat is not None and n > 1:
        from .ptv import sensor_view

        temp = sensor_view(temp, t, 1.0)
        temp = temp + 0.1 * np.random.default_rng(seed + 1).standard_normal(n)
    zeros = np.zeros(n)
    rx, _ = eff.force_array(v, zeros, a, zeros, W)
    meas = {
        "seq": np.arange(n),
        "t": t,
        "ux": u + eff.noise_u_m * rng.standard_normal(n),
        "uy": eff.noise_u_m * rng.standard_normal(n),
        "vx": v + eff.noise_v_m_s * rng.standard_normal(n),
        "vy": eff.noise_v_m_s * rng.standard_normal(n),
        "W": W + eff.noise_W_N * rng.standard_normal(n),
        "Fx": F + rx + eff.noise_F_N * rng.standard_normal(n),
        "Fy": eff.noise_F_N * rng.standard_normal(n),
        "temperature": temp,
        "status": np.zeros(n, dtype=int),
    }
    if path is not None:
        md: dict[str, dict[str, str]] = {
            "bearing": {"name": "model", "weight_N": repr(float(weight)),
                        "json": json.dumps((bearing_meta or specimen).to_dict())},
            "specimen": {"name": "synthetic", "json": json.dumps(specimen.to_dict()),
                         "friction_drift": repr(float(friction_drift))},
            "protocol": {"name": "synthetic-harmonic", "rate_Hz": repr(1.0 / float(t[1] - t[0])),
                         "n_steps": str(n), "duration_s": repr(float(t[-1]))},
        }
        if write_effects:
            md["rig_effects"] = eff.to_metadata()
        sp = {"seq": np.arange(n), "t": t, "ux": u, "uy": zeros, "W": W,
              "mode": np.array(["run"] * n), "cycle": cyc}
        write_rig_log(path, meas, setpoint=sp, metadata=md, finish=finish)
    meas["Fx_true"] = F
    return meas


__all__ = ["concat_protocols", "harmonic_protocol", "synthetic_rig_log"]
