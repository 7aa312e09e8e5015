"""Helpers shared by tests/fmu/test_*.py: build the FMUs once per session, drive them."""

from __future__ import annotations

import atexit
import math
import os
import shutil
import subprocess
import sys
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

#: what build.py built in this process: kind -> directory
_BUILT: dict[str, Path] = {}
#: build.py's arguments per kind: the FMUs of every test (linux64 only), and the native FMUs
#: with only the win64 binary (cross-compiled, or copied from build.py's cache of them)
_BUILDS = {"fmus": ["--trivial", "--platforms", "linux64"],
           "win64": ["--only", "native", "--platforms", "win64"]}


def build_fmus(echo: Callable[[str], None] | None = None) -> Path:
    """Build VFSBearing, ShearBuilding, TrivialBearing, the OSP file and the native FMUs
    (linux64) into a temporary directory, once per process (the session fixture ``fmus`` of
    tests/fmu/conftest.py; :func:`native_testlib.fmu` finds the same directory)."""
    return _build("fmus", echo)


def build_win64_fmus(echo: Callable[[str], None] | None = None) -> Path:
    """The native FMI 2 / FMI 3 FMUs with their win64 binaries only, once per process (the
    session fixture ``win64_fmus``)."""
    return _build("win64", echo)


def _build(kind: str, echo: Callable[[str], None] | None) -> Path:
    """Run build.py in a subprocess (the build leaves no modules behind); its progress lines
    (stderr) go to ``echo`` as they come."""
    if kind not in _BUILT:
        d = Path(tempfile.mkdtemp(prefix=f"vfs_fmu_test_{kind}_"))
        atexit.register(shutil.rmtree, d, True)
        cmd = [sys.executable, str(ROOT / "build.py"), "--dest", str(d), *_BUILDS[kind]]
        proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
        assert proc.stderr is not None
        err = b""
        while chunk := os.read(proc.stderr.fileno(), 4096):
            err += chunk
            if echo is not None:
                echo(chunk.decode(errors="replace"))
        proc.stderr.close()
        if proc.wait() != 0:
            raise RuntimeError(f"{' '.join(cmd)} failed ({proc.returncode}):\n"
                               f"{err.decode(errors='replace')[-4000:]}")
        _BUILT[kind] = d
    return _BUILT[kind]


class Slave:
    """An fmpy FMU2Slave instance with a log sink and name-based access."""

    def __init__(self, path: Path, name: str = "inst") -> None:
        from fmpy import extract, read_model_description
        from fmpy.fmi2 import FMU2Slave

        from fmu_src.system import make_callbacks

        self.md = read_model_description(str(path))
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.dir = extract(str(path))
        self.log: list[str] = []
        self.cb = make_callbacks(self.log)
        self.fmu = FMU2Slave(guid=self.md.guid, unzipDirectory=self.dir,
                             modelIdentifier=self.md.coSimulation.modelIdentifier,
                             instanceName=name)
        self.fmu.instantiate(callbacks=self.cb)
        self.fmu.setupExperiment(startTime=0.0)

    def refs(self, names: tuple[str, ...] | list[str]) -> list[int]:
        return [self.vr[n] for n in names]

    def init(self, reals: dict[str, float] | None = None, ints: dict[str, int] | None = None,
             strings: dict[str, str] | None = None) -> None:
        self.fmu.enterInitializationMode()
        for k, v in (reals or {}).items():
            self.fmu.setReal([self.vr[k]], [v])
        for k, v in (ints or {}).items():
            self.fmu.setInteger([self.vr[k]], [v])
        for k, v in (strings or {}).items():
            self.fmu.setString([self.vr[k]], [v])
        self.fmu.exitInitializationMode()

    def close(self) -> None:
        try:
            self.fmu.terminate()
        except Exception:  # noqa: BLE001 - after an error terminate may refuse
            pass
        self.fmu.freeInstance()
        shutil.rmtree(self.dir, ignore_errors=True)


IN = ("ux", "uy", "vx", "vy", "W")
OUT = ("Fx", "Fy", "N", "mu", "r", "uncovered", "k_xx", "k_xy", "k_yy")


def drive(s: Slave, t: np.ndarray, ux: np.ndarray, uy: np.ndarray, vx: np.ndarray,
          vy: np.ndarray, W: float) -> dict[str, np.ndarray]:
    """Step API: before doStep(t_k-1, h_k) set the inputs at t_k; record outputs at t_k."""
    ins, outs = s.refs(IN), s.refs(OUT)
    res = np.zeros((len(t), len(OUT)))
    res[0] = s.fmu.getReal(outs)
    for k in range(1, len(t)):
        s.fmu.setReal(ins, [ux[k], uy[k], vx[k], vy[k], W])
        s.fmu.doStep(t[k - 1], t[k] - t[k - 1])
        res[k] = s.fmu.getReal(outs)
    return {n: res[:, i] for i, n in enumerate(OUT)}


# ------------------------------------------------------------------ co-simulation scenario
G = 9.80665
PULSE = {"A": 0.15 * G, "Tp": 1.5, "cycles": 3.0, "phase_y": math.pi / 2}
T_END = 8.0
STORY = {"m_base": 1.0e5, "story_mass": 1.0e5, "story_stiffness": 1.25e8, "damping_ratio": 0.02,
         "damping_period": 4.0}


def pulse(t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The structure FMU's built-in bi-directional harmonic ground acceleration [m/s^2]."""
    on = (t >= 0) & (t <= PULSE["cycles"] * PULSE["Tp"])
    w = 2 * math.pi / PULSE["Tp"]
    return (np.where(on, PULSE["A"] * np.sin(w * t), 0.0),
            np.where(on, PULSE["A"] * np.sin(w * t + PULSE["phase_y"]), 0.0))


def structure_params(n_stories: int) -> dict[str, Any]:
    return {
        "n_stories": n_stories, **STORY,
        "pulse_amplitude_x": PULSE["A"], "pulse_amplitude_y": PULSE["A"],
        "pulse_period": PULSE["Tp"], "pulse_cycles": PULSE["cycles"],
        "pulse_phase_y": PULSE["phase_y"],
    }


def monolithic(n_stories: int, dt: float = 1e-3) -> dict[str, np.ndarray]:
    """The monolithic analysis (bearing_model.analysis.run_analysis, Newmark + Newton) of the
    same bearing + structure under the same ground motion."""
    from bearing_model.analysis.groundmotion import GroundMotion

    t = np.arange(0.0, T_END + dt / 2, dt)
    agx, agy = pulse(t)
    h = monolithic_history(n_stories, GroundMotion(dt, agx, agy))
    return {k: np.asarray(h[k]) for k in ("t", "ux", "uy", "Fx", "Fy")}


def monolithic_history(n_stories: int, gm: Any) -> dict[str, Any]:
    """The histories of the monolithic analysis of the co-simulation scenario's bearing
    (``table2.5-group2``) under the ground motion ``gm``: on the rigid base mass
    (``n_stories`` 0) or under the uniform building of :data:`STORY`."""
    from bearing_model import load_bearing
    from bearing_model.analysis import run_analysis
    from bearing_model.analysis.structure import uniform_structure

    bearing = load_bearing("table2.5-group2")
    if n_stories == 0:
        res = run_analysis(bearing, gm, weight=G * STORY["m_base"])
    else:
        st = uniform_structure(
            n_stories, STORY["story_mass"], STORY["story_stiffness"], base_mass=STORY["m_base"],
            damping={"type": "stiffness", "ratio": STORY["damping_ratio"],
                     "period": STORY["damping_period"]},
        )
        res = run_analysis(bearing, gm, structure=st)
    return dict(res.history)


def compare(t: np.ndarray, ux: np.ndarray, uy: np.ndarray,
            ref: dict[str, np.ndarray]) -> tuple[float, float]:
    """(relative error of the peak isolator displacement, relative RMS history error)."""
    rx = np.interp(t, ref["t"], ref["ux"])
    ry = np.interp(t, ref["t"], ref["uy"])
    peak = float(np.max(np.hypot(ux, uy)))
    peak_ref = float(np.max(np.hypot(ref["ux"], ref["uy"])))
    err = math.sqrt(float(np.sum((ux - rx) ** 2 + (uy - ry) ** 2) / np.sum(rx**2 + ry**2)))
    return abs(peak - peak_ref) / peak_ref, err
