"""Helpers of the native-FMU tests: one driver for FMI 2 and FMI 3 instances (fmpy), the FMUs
of a session, reference inputs, the compatibility table that the tests fill in."""

from __future__ import annotations

import math
import shutil
from pathlib import Path
from typing import Any

import numpy as np
from fmu_testlib import ROOT, build_fmus

IN = ("ux", "uy", "vx", "vy", "W")
OUT = ("Fx", "Fy", "N", "mu", "r", "uncovered", "k_xx", "k_xy", "k_yy")
W = 1.0e6
COMPAT = ROOT / "docs" / "fmu-compatibility.md"

#: the FMUs under test: label -> path below the session's build directory
KINDS = {"pythonfmu": "VFSBearing.fmu", "native-fmi2": "native/fmi2/VFSBearing.fmu",
         "native-fmi3": "native/fmi3/VFSBearing.fmu"}


def fmu(kind: str) -> Path:
    return build_fmus() / KINDS[kind]


class Unit:
    """One FMU instance (FMI 2 or 3) through fmpy, with name-based access and a log sink."""

    def __init__(self, path: Path, name: str = "inst", setup: bool = True) -> None:
        """Instantiate (FMI 2: and set up the experiment, unless not ``setup``)."""
        from fmpy import extract, read_model_description

        self.md = read_model_description(str(path))
        self.fmi = 3 if self.md.fmiVersion.startswith("3") else 2
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.types = {v.name: v.type for v in self.md.modelVariables}
        self.dir = extract(str(path))
        self.log: list[str] = []
        ident = self.md.coSimulation.modelIdentifier
        if self.fmi == 2:
            from fmpy.fmi2 import FMU2Slave

            from fmu_src.system import make_callbacks

            self.cb = make_callbacks(self.log)
            self.fmu: Any = FMU2Slave(guid=self.md.guid, unzipDirectory=self.dir,
                                      modelIdentifier=ident, instanceName=name)
            self.fmu.instantiate(callbacks=self.cb)
            if setup:
                self.fmu.setupExperiment(startTime=0.0)
        else:
            from fmpy.fmi3 import FMU3Slave

            def log(_env: Any, status: int, _cat: bytes, msg: bytes) -> None:
                if status >= 3:
                    self.log.append((msg or b"").decode(errors="replace"))

            self.fmu = FMU3Slave(guid=self.md.guid, unzipDirectory=self.dir,
                                 modelIdentifier=ident, instanceName=name)
            self.fmu.instantiate(logMessage=log)
        self.ins = self.refs(IN)
        self.outs = self.refs(OUT)

    def refs(self, names: tuple[str, ...] | list[str]) -> list[int]:
        return [self.vr[n] for n in names]

    # -- typed access ------------------------------------------------------------------------
    def set_real(self, names: list[str] | tuple[str, ...], values: list[float]) -> None:
        f = self.fmu.setReal if self.fmi == 2 else self.fmu.setFloat64
        f(self.refs(names), list(values))

    def get_real(self, names: list[str] | tuple[str, ...]) -> list[float]:
        f = self.fmu.getReal if self.fmi == 2 else self.fmu.getFloat64
        return list(f(self.refs(names)))

    def set(self, values: dict[str, Any]) -> None:
        for k, v in values.items():
            t = self.types[k]
            if t in ("Real", "Float64"):
                self.set_real([k], [v])
            elif t in ("Integer", "Int32"):
                (self.fmu.setInteger if self.fmi == 2 else self.fmu.setInt32)([self.vr[k]], [v])
            elif t == "String":
                self.fmu.setString([self.vr[k]], [v])
            else:
                raise ValueError(k)

    def init(self, values: dict[str, Any] | None = None) -> None:
        if self.fmi == 2:
            self.fmu.enterInitializationMode()
        else:
            self.fmu.enterInitializationMode(startTime=0.0)
        self.set(values or {})
        self.fmu.exitInitializationMode()

    def step(self, t: float, h: float) -> None:
        self.fmu.doStep(t, h)

    def sliding(self) -> bool:
        return bool(self.fmu.getBoolean([self.vr["sliding"]])[0])

    # -- states ------------------------------------------------------------------------------
    def get_state(self) -> Any:
        return self.fmu.getFMUstate() if self.fmi == 2 else self.fmu.getFMUState()

    def set_state(self, st: Any) -> None:
        (self.fmu.setFMUstate if self.fmi == 2 else self.fmu.setFMUState)(st)

    def serialize(self, st: Any) -> bytes:
        f = self.fmu.serializeFMUstate if self.fmi == 2 else self.fmu.serializeFMUState
        return bytes(f(st))

    def deserialize(self, data: bytes) -> Any:
        f = self.fmu.deSerializeFMUstate if self.fmi == 2 else self.fmu.deserializeFMUState
        return f(data)

    def free_state(self, st: Any) -> None:
        (self.fmu.freeFMUstate if self.fmi == 2 else self.fmu.freeFMUState)(st)

    def close(self) -> None:
        try:
            self.fmu.terminate()
        except Exception:  # noqa: BLE001 - after an error terminate may refuse
            pass
        self.fmu.freeInstance()
        shutil.rmtree(self.dir, ignore_errors=True)


def drive(u: Unit, t: np.ndarray, ux: np.ndarray, uy: np.ndarray, vx: np.ndarray,
          vy: np.ndarray, W: float = W) -> dict[str, np.ndarray]:
    """Before doStep(t_k-1, h_k) set the inputs at t_k; record the outputs at t_k."""
    res = np.zeros((len(t), len(OUT)))
    res[0] = u.get_real(OUT)
    setr = u.fmu.setReal if u.fmi == 2 else u.fmu.setFloat64
    getr = u.fmu.getReal if u.fmi == 2 else u.fmu.getFloat64
    for k in range(1, len(t)):
        setr(u.ins, [ux[k], uy[k], vx[k], vy[k], W])
        u.fmu.doStep(t[k - 1], t[k] - t[k - 1])
        res[k] = getr(u.outs)
    return {n: res[:, i] for i, n in enumerate(OUT)}


def orbit(n: int, h: float = 1e-3, a: float = 0.25) -> tuple[np.ndarray, ...]:
    """The C host's orbit (fmu_src/native/host.c), computed point by point with libm's sin/cos
    as the host does: t, ux, uy, vx, vy at t = 0, h, ..., n h."""
    T, w = 2.0, 2 * math.pi / 2.0
    rows = []
    for k in range(n + 1):
        t = k * h
        env = t / T if t / T < 1.0 else 1.0
        s, c = math.sin(w * t), math.cos(w * t)
        rows.append((t, a * env * s, a * env * (1 - c) / 2,
                     a * (env * w * c + (s / T if t < T else 0.0)),
                     a * (env * w * s / 2 + ((1 - c) / (2 * T) if t < T else 0.0))))
    return tuple(np.array(col) for col in zip(*rows, strict=True))


def unzip(path: Path, dest: Path) -> Path:
    import zipfile

    with zipfile.ZipFile(path) as z:
        z.extractall(dest)
    return dest


# ------------------------------------------------------------------ compatibility table
_RESULTS: dict[tuple[str, str, str, str], str] = {}


def record(fmu_kind: str, host: str, fmi: str, platform: str, result: str) -> None:
    """A cell of docs/fmu-compatibility.md, measured by a test (results of several tests of
    one cell are joined)."""
    key = (fmu_kind, host, fmi, platform)
    old = _RESULTS.get(key)
    result = result.replace("|", "/")
    if old is None:
        _RESULTS[key] = result
    elif result not in old.split("; "):
        _RESULTS[key] = f"{old}; {result}"


def results() -> dict[tuple[str, str, str, str], str]:
    return dict(_RESULTS)
