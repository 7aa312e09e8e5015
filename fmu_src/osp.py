"""Run the bearing + structure system in OSP libcosim (through libcosimpy).

Two ways, same connections (see OspSystemStructure.xml):

- :func:`run_osp_file`: ``CosimExecution.from_osp_config_file`` on the OspSystemStructure.xml
  that build.py writes next to the FMUs (step size from the file, 1 ms);
- :func:`run_libcosim`: the same system assembled in code, with any step size.

libcosim's ``fixedStep`` algorithm is explicit (Jacobi): every FMU steps from the others'
outputs at the start of the step; there is no iteration. Histories come from a time-series
observer. Times are in nanoseconds inside libcosim; the functions take seconds.

libcosim (libcosimpy 0.0.6) terminates the whole process when an FMU returns fmi2Error (an
uncaught ``cosim::error`` in its worker thread). Both functions therefore first initialize each
FMU with its parameters through fmpy (:func:`preflight`) and raise
:class:`~fmu_src.system.CoSimError` with the FMU's message instead.
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

CONNECTIONS = (
    ("building", "ux", "bearing", "ux"),
    ("building", "uy", "bearing", "uy"),
    ("building", "vx", "bearing", "vx"),
    ("building", "vy", "bearing", "vy"),
    ("building", "W", "bearing", "W"),
    ("bearing", "Fx", "building", "Fx"),
    ("bearing", "Fy", "building", "Fy"),
)
RECORD = (("building", "ux"), ("building", "uy"), ("bearing", "Fx"), ("bearing", "Fy"))


def quiet(level: str = "WARNING") -> None:
    """Set libcosim's log level (it logs every FMI call at debug level otherwise)."""
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level

    log_output_level(getattr(CosimLogLevel, level))


def _names(ex: Any, idx: int) -> dict[str, Any]:
    out = {}
    for v in ex.slave_variables(idx):
        n = v.name.decode() if isinstance(v.name, bytes) else v.name
        out[n] = v
    return out


def _set_initial(ex: Any, idx: int, variables: dict[str, Any], values: Mapping[str, Any]) -> None:
    from libcosimpy.CosimEnums import CosimVariableType

    for k, val in values.items():
        var = variables[k]
        if var.type == CosimVariableType.INTEGER.value:
            ex.integer_initial_value(idx, var.reference, int(val))
        elif var.type == CosimVariableType.BOOLEAN.value:
            ex.boolean_initial_value(idx, var.reference, bool(val))
        elif var.type == CosimVariableType.STRING.value:
            ex.string_initial_value(idx, var.reference, str(val))
        else:
            ex.real_initial_value(idx, var.reference, float(val))


def preflight(fmu: str | Path, params: Mapping[str, Any], name: str) -> None:
    """Instantiate and initialize ``fmu`` with ``params`` in fmpy; raise CoSimError with the
    FMU's logged message when it reports an error (bad parameter, unreadable file)."""
    from fmu_src.system import CoSimError, Unit

    log: list[str] = []
    u = Unit(str(fmu), name, log)
    try:
        u.setup(0.0, None)
        u.enter_init()
        u.set_params(params)
        u.exit_init()
    except KeyError as exc:
        raise CoSimError(f"{name}: {exc}; {' | '.join(log)}") from None
    finally:
        u.close()


def osp_initial_values(osp_file: Path) -> dict[str, tuple[str, dict[str, Any]]]:
    """{simulator name: (FMU path, {variable: value})} from an OspSystemStructure.xml."""
    import xml.etree.ElementTree as ET

    root = ET.parse(osp_file).getroot()
    out: dict[str, tuple[str, dict[str, Any]]] = {}
    for sim in root.iter():
        if not sim.tag.endswith("Simulator"):
            continue
        vals: dict[str, Any] = {}
        for iv in sim.iter():
            if not iv.tag.endswith("InitialValue"):
                continue
            for child in iv:
                kind = child.tag.split("}")[-1]
                raw = child.get("value", "")
                vals[iv.get("variable", "")] = (
                    int(raw) if kind == "Integer" else float(raw) if kind == "Real"
                    else raw.lower() == "true" if kind == "Boolean" else raw
                )
        out[sim.get("name", "")] = (str(osp_file.parent / sim.get("source", "")), vals)
    return out


def _simulate(ex: Any, t_end: float, h: float, bearing_params: Mapping[str, Any],
              structure_params: Mapping[str, Any]) -> dict[str, np.ndarray]:
    from libcosimpy.CosimEnums import CosimVariableType
    from libcosimpy.CosimObserver import CosimObserver

    idx = {n: ex.slave_index_from_instance_name(n) for n in ("bearing", "building")}
    var = {n: _names(ex, i) for n, i in idx.items()}
    _set_initial(ex, idx["bearing"], var["bearing"], bearing_params)
    _set_initial(ex, idx["building"], var["building"], structure_params)
    n = int(round(t_end / h))
    obs = CosimObserver.create_time_series(buffer_size=n + 10)
    ex.add_observer(obs)
    for sl, name in RECORD:
        obs.start_time_series(idx[sl], var[sl][name].reference, CosimVariableType.REAL)
    if not ex.simulate_until(int(round(t_end * 1e9))):
        from libcosimpy._internal import get_last_error_message

        raise RuntimeError(f"libcosim failed: {get_last_error_message()}")
    out: dict[str, np.ndarray] = {}
    for sl, name in RECORD:
        times, _steps, vals = obs.time_series_real_samples(
            idx[sl], var[sl][name].reference, from_step=0, sample_count=n + 5
        )
        out["t"] = np.asarray(times, dtype=float) * 1e-9
        out[name] = np.asarray(vals, dtype=float)
    return out


def run_osp_file(osp_file: str | Path, t_end: float,
                 bearing_params: Mapping[str, Any] | None = None,
                 structure_params: Mapping[str, Any] | None = None) -> dict[str, np.ndarray]:
    """Run an OspSystemStructure.xml (simulators named ``bearing`` and ``building``) to
    ``t_end`` [s]; extra initial values override the file's. Returns t, ux, uy, Fx, Fy."""
    from libcosimpy.CosimExecution import CosimExecution

    quiet()
    osp_file = Path(osp_file)
    for name, (fmu, vals) in osp_initial_values(osp_file).items():
        extra = (bearing_params if name == "bearing" else structure_params if name == "building"
                 else None) or {}
        preflight(fmu, {**vals, **extra}, name)
    text = osp_file.read_text()
    m = re.search(r"<BaseStepSize>([^<]+)</BaseStepSize>", text)
    h = float(m.group(1)) if m else 1e-3
    ex = CosimExecution.from_osp_config_file(str(osp_file))
    return _simulate(ex, t_end, h, bearing_params or {}, structure_params or {})


def run_libcosim(bearing_fmu: str | Path, structure_fmu: str | Path, t_end: float, h: float,
                 bearing_params: Mapping[str, Any] | None = None,
                 structure_params: Mapping[str, Any] | None = None) -> dict[str, np.ndarray]:
    """Assemble bearing + building in libcosim with step ``h`` [s] and run to ``t_end`` [s]."""
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimSlave import CosimLocalSlave

    quiet()
    preflight(bearing_fmu, bearing_params or {}, "bearing")
    preflight(structure_fmu, structure_params or {}, "building")
    ex = CosimExecution.from_step_size(int(round(h * 1e9)))
    slaves = {
        "building": CosimLocalSlave(str(structure_fmu), "building"),
        "bearing": CosimLocalSlave(str(bearing_fmu), "bearing"),
    }
    idx = {n: ex.add_local_slave(s) for n, s in slaves.items()}
    var = {n: _names(ex, i) for n, i in idx.items()}
    for src, sv, dst, dv in CONNECTIONS:
        ex.connect_real_variables(
            idx[src], var[src][sv].reference, idx[dst], var[dst][dv].reference
        )
    res = _simulate(ex, t_end, h, bearing_params or {}, structure_params or {})
    del ex, slaves
    return res
