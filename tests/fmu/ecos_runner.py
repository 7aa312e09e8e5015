"""Run a bearing FMU in ecos (ecospy), alone or coupled to ShearBuilding.fmu as an SSP; prints
one JSON line. Run in a subprocess (ecos needs libtbb.so.12 on LD_LIBRARY_PATH at start and may
abort the process on an FMU error):

    python ecos_runner.py alone BEARING.fmu STEPS
    python ecos_runner.py ssp BEARING.fmu STRUCTURE.fmu T_END H PARAMS_JSON SSP_OUT
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))


def write_ssp(bearing: Path, structure: Path, params: dict, out: Path) -> Path:
    """The bearing + building system as an SSP archive (fmu_src.ssp.write_ssp, the
    connections of fmu_src.osp); ``params`` = {"bearing": {...}, "building": {...}}, bound as
    the parameter set "init" of each component."""
    from fmu_src.osp import CONNECTIONS
    from fmu_src.ssp import write_ssp as write
    from fmu_src.system import Component, Connection

    comps = [Component("bearing", str(bearing), params.get("bearing", {})),
             Component("building", str(structure), params.get("building", {}))]
    return write(out, comps, [Connection(*c) for c in CONNECTIONS], name="vfs")


def alone(bearing: str, steps: int) -> dict:
    from ecospy import EcosSimulation, EcosSimulationStructure

    ss = EcosSimulationStructure()
    ss.add_model("b", bearing)
    ss.add_parameter_set("init", {"b::W": 1e6})
    sim = EcosSimulation(structure=ss, step_size=1e-3)
    sim.init(parameter_set="init")
    fx = []
    for k in range(1, steps + 1):
        t = k * 1e-3
        sim.set_real("b::ux", 0.2 * math.sin(math.pi * t))
        sim.set_real("b::vx", 0.2 * math.pi * math.cos(math.pi * t))
        sim.step()
        fx.append(sim.get_real("b::Fx"))
    n = sim.get_real("b::N")
    sim.terminate()
    sim.free()
    return {"Fx": fx, "N": n}


def ssp(bearing: str, structure: str, t_end: float, h: float, params: dict, out: str) -> dict:
    from ecospy import EcosSimulation

    path = write_ssp(Path(bearing), Path(structure), params, Path(out))
    sim = EcosSimulation(ssp_path=str(path), step_size=h)
    sim.init(parameter_set="init")
    t, ux, uy = [0.0], [sim.get_real("building::ux")], [sim.get_real("building::uy")]
    fx = [sim.get_real("bearing::Fx")]
    n = round(t_end / h)
    for k in range(1, n + 1):
        sim.step()
        t.append(k * h)
        ux.append(sim.get_real("building::ux"))
        uy.append(sim.get_real("building::uy"))
        fx.append(sim.get_real("bearing::Fx"))
    res = {"t": t, "ux": ux, "uy": uy, "Fx": fx, "N": sim.get_real("bearing::N")}
    sim.terminate()
    sim.free()
    return res


if __name__ == "__main__":
    a = sys.argv[1:]
    if a[0] == "alone":
        print(json.dumps(alone(a[1], int(a[2]))))
    else:
        print(json.dumps(ssp(a[1], a[2], float(a[3]), float(a[4]), json.loads(a[5]), a[6])))
