"""The bearing FMU with frictional heating (issue 17): a ``ptv`` bearing file, the
``temperature`` output, the temperature restored with the FMU state (bit for bit)."""

from __future__ import annotations

import numpy as np
from fmu_testlib import Slave

from bearing_model import load_bearing, simulate

W = 785398.0  # 25 MPa on the 0.1 m pad of table2.5-group2-ptv


def _motion(dt=2e-3, A=0.25, v=0.4, cycles=2):
    T = 2 * np.pi * A / v
    t = np.arange(0.0, cycles * T + dt / 2, dt)
    w = 2 * np.pi / T
    return t, A * np.sin(w * t), A * w * np.cos(w * t)


def _run(s: Slave, t, ux, vx, start: int = 1) -> np.ndarray:
    ins = s.refs(("ux", "uy", "vx", "vy", "W"))
    outs = s.refs(("Fx", "temperature"))
    res = np.zeros((len(t), 2))
    for k in range(start, len(t)):
        s.fmu.setReal(ins, [ux[k], 0.0, vx[k], 0.0, W])
        s.fmu.doStep(t[k - 1], t[k] - t[k - 1])
        res[k] = s.fmu.getReal(outs)
    return res[start:]


def test_temperature_output_and_state(fmus):
    md = Slave(fmus / "VFSBearing.fmu", "md")
    try:
        v = {x.name: x for x in md.md.modelVariables}
        assert v["temperature"].causality == "output" and v["temperature"].unit == "degC"
        md.init({"W": W})
        assert md.fmu.getReal(md.refs(("temperature",)))[0] == 20.0  # Mokha: no heating
    finally:
        md.close()
    t, ux, vx = _motion()
    s = Slave(fmus / "VFSBearing.fmu", "ptv")
    try:
        s.init({"W": W, "max_internal_step": 2e-3}, strings={"bearing_file": "table2.5-group2-ptv"})
        half = len(t) // 2
        first = _run(s, t[: half + 1], ux, vx)
        state = s.fmu.getFMUstate()
        blob = s.fmu.serializeFMUstate(state)
        rest = _run(s, t, ux, vx, start=half + 1)
        s.fmu.setFMUstate(s.fmu.deSerializeFMUstate(blob))
        again = _run(s, t, ux, vx, start=half + 1)
        assert np.array_equal(rest, again)  # temperature included, bit for bit
        s.fmu.freeFMUstate(state)
    finally:
        s.close()
    got = np.vstack([first, rest])
    ref = simulate(load_bearing("table2.5-group2-ptv"), t, ux, W=W, vx=vx)
    assert got[:, 1].max() > 40.0
    assert np.max(np.abs(got[:, 1] - ref["temperature"][1:])) < 1e-6
    assert np.max(np.abs(got[:, 0] - ref["Fx"][1:])) < 1e-6 * W
