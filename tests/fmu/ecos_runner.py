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
import zipfile
from pathlib import Path

SSD_NS = ('xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon" '
          'xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription" '
          'xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues"')
CONNECT = [("building", n, "bearing", n) for n in ("ux", "uy", "vx", "vy", "W")] + [
    ("bearing", n, "building", n) for n in ("Fx", "Fy")]


def _param(name: str, v: object) -> str:
    if isinstance(v, str):
        return f'<ssv:Parameter name="{name}"><ssv:String value="{v}"/></ssv:Parameter>'
    kind = "Integer" if isinstance(v, int) and not isinstance(v, bool) else "Real"
    return f'<ssv:Parameter name="{name}"><ssv:{kind} value="{v!r}"/></ssv:Parameter>'


def write_ssp(bearing: Path, structure: Path, params: dict, out: Path) -> Path:
    """An SSP archive: SystemStructure.ssd + the two FMUs; ``params`` = {"bearing": {...},
    "building": {...}}, bound as the parameter set "init" of each component."""
    def comp(name: str, src: str, kinds: dict[str, str], pars: dict) -> str:
        conns = "".join(f'<ssd:Connector name="{n}" kind="{k}"><ssc:Real/></ssd:Connector>'
                        for n, k in kinds.items())
        binding = ""
        if pars:
            ps = "".join(_param(k, v) for k, v in pars.items())
            binding = ("<ssd:ParameterBindings><ssd:ParameterBinding><ssd:ParameterValues>"
                       f'<ssv:ParameterSet version="1.0" name="init"><ssv:Parameters>{ps}'
                       "</ssv:Parameters></ssv:ParameterSet></ssd:ParameterValues>"
                       "</ssd:ParameterBinding></ssd:ParameterBindings>")
        return (f'<ssd:Component name="{name}" source="resources/{src}">'
                f"<ssd:Connectors>{conns}</ssd:Connectors>{binding}</ssd:Component>")

    ins = {n: "input" for n in ("ux", "uy", "vx", "vy", "W")}
    bearing_kinds = {**ins, "Fx": "output", "Fy": "output"}
    building_kinds = {**{n: "output" for n in ins}, "Fx": "input", "Fy": "input"}
    conns = "".join(f'<ssd:Connection startElement="{a}" startConnector="{b}" endElement="{c}" '
                    f'endConnector="{d}"/>' for a, b, c, d in CONNECT)
    ssd = (f'<?xml version="1.0" encoding="UTF-8"?><ssd:SystemStructureDescription {SSD_NS} '
           'version="1.0" name="vfs"><ssd:System name="vfs"><ssd:Elements>'
           + comp("bearing", "VFSBearing.fmu", bearing_kinds, params.get("bearing", {}))
           + comp("building", "ShearBuilding.fmu", building_kinds, params.get("building", {}))
           + f"</ssd:Elements><ssd:Connections>{conns}</ssd:Connections></ssd:System>"
           "</ssd:SystemStructureDescription>")
    with zipfile.ZipFile(out, "w") as z:
        z.writestr("SystemStructure.ssd", ssd)
        z.write(bearing, "resources/VFSBearing.fmu")
        z.write(structure, "resources/ShearBuilding.fmu")
    return out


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
