"""The simulated rig with a heating (ptv) specimen: the element's surface temperature behind a
sensor's lag and noise on the temperature channel; the friction falls as the surface heats,
apart from the friction drift (issue 17)."""

from __future__ import annotations

import math
import random

import numpy as np

from bearing_model import load_bearing
from rig_bridge.rig import load_rig
from rig_bridge.sim.simulator import RigPhysics

W = 785398.0


def _run(spec, lag=1.0, noise=0.1, drift=0.0, seconds=12.0, rate=1000.0):
    ph = RigPhysics(spec, load_rig(None), W, random.Random(3), drift, 20.0, lag, noise)
    dt = 1.0 / rate
    w = 0.5 / 0.3
    T, F, Ts, u = [], [], [], []
    for j in range(int(seconds * rate)):
        t = (j + 1) * dt
        ph.step((0.3 * math.sin(w * t), 0.0), (0.3 * w * math.cos(w * t), 0.0), W, dt)
        m = ph.measure()
        T.append(m["temperature"])
        Ts.append(ph.T_surface)
        F.append(ph.resp.Fx)
        u.append(ph.x[0])
    return np.array(T), np.array(Ts), np.array(F), np.array(u)


def test_ptv_specimen_heats_and_the_sensor_lags():
    spec = load_bearing("table2.5-group2-ptv")
    T, Ts, F, u = _run(spec)
    assert Ts.max() > 60.0  # the surface heats by tens of degrees
    # the sensor: lagged (below the surface while heating) and noisy around the lagged value
    assert np.mean(Ts[:2000] - T[:2000]) > 5.0
    lagged = np.empty_like(Ts)
    acc = 20.0
    a = 1.0 - math.exp(-1e-3 / 1.0)
    for i, x in enumerate(Ts):
        acc += (x - acc) * a
        lagged[i] = acc
    assert 0.05 < np.std(T - lagged) < 0.15
    # the friction falls cycle after cycle (heating), peaks per half period
    n = len(F) // 3
    peaks = [np.max(np.abs(F[k * n:(k + 1) * n])) for k in range(3)]
    assert peaks[2] < peaks[0] * 0.99


def test_mokha_specimen_keeps_the_former_temperature_channel():
    T, Ts, _, _ = _run(load_bearing("table2.5-group2"), seconds=2.0)
    assert np.all(Ts == 20.0)
    assert np.all(np.diff(T) >= 0.0) and T[-1] > 20.0  # 20 C + work / 20 kJ/K, noiseless


def test_drift_stays_separate_from_heating():
    spec = load_bearing("table2.5-group2-ptv")
    _, Ts0, F0, _ = _run(spec, seconds=8.0)
    _, Ts1, F1, _ = _run(spec, drift=0.3, seconds=8.0)
    assert np.max(np.abs(F1 - F0)) > 0.01 * np.max(np.abs(F0))  # drift changes the friction
    assert Ts1.max() > 40.0 and Ts0.max() > 40.0  # both heat
