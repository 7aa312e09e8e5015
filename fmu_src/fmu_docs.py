"""The ``documentation/`` directory of every FMU (FMI 2.0 sec. 2.4 / FMI 3.0 sec. 2.5).

- ``documentation/index.html``: what the FMU is, its variables, units and sign conventions, the
  input timing it declares, how to run it. Rendered from the FMU's own modelDescription.xml, which
  build.py / :mod:`fmu_src.native_fmu` generate from the slaves' variable tables in the same build
  step: the page is never typed by hand and cannot disagree with the FMU.
- ``documentation/licenses/``: the project's license (``LICENSE`` at the repository root) and
  ``components.txt``, a note of what the FMU bundles and what it needs; a pythonfmu FMU also
  carries pythonfmu's own license (its binary and Python package are inside).
- ``documentation/externalDependencies.txt`` (pythonfmu FMUs only): what the host must provide
  (CPython and its libpython of the minor version the binary links, the third-party packages the
  shipped code imports, with the ranges of pyproject.toml and the versions built against), read
  from the build's environment.
"""

from __future__ import annotations

import ast
import html
import importlib.metadata as md
import platform
import re
import sys
import sysconfig
import tomllib
from collections.abc import Iterable
from pathlib import Path
from xml.etree import ElementTree as ET

ROOT = Path(__file__).resolve().parents[1]
LICENSE = ROOT / "LICENSE"
DOC = "documentation"

#: the sign conventions (the variables' descriptions say the same per variable)
CONVENTIONS = (
    "SI units throughout: m, m/s, m/s2, N, N/m, kg, s, rad, degC (1: dimensionless). "
    "Horizontal forces Fx, Fy are the bearing's resisting force (positive for positive "
    "displacement in steady sliding; the structure receives them as the force of the bearing on "
    "its base mass). W is the vertical load on the bearing, positive in compression."
)

_FMI3_TYPES = ("Float64", "Float32", "Int32", "Int64", "Boolean", "String", "Enumeration")


def _variables(root: ET.Element) -> list[dict[str, str]]:
    """Name, value reference, type, causality, variability, unit, start, min, max, description of
    each variable of a modelDescription (FMI 2 or 3)."""
    mv = root.find("ModelVariables")
    assert mv is not None
    out = []
    for el in mv:
        if el.tag == "ScalarVariable":  # FMI 2: the type is the child element
            typed = next(iter(el))
            kind = typed.tag
        else:
            typed, kind = el, el.tag
        start = typed.get("start")
        if start is None and (s := typed.find("Start")) is not None:
            start = s.get("value")
        out.append({
            "name": el.get("name", ""), "vr": el.get("valueReference", ""), "type": kind,
            "causality": el.get("causality", "local"),
            "variability": el.get("variability", "continuous"),
            "unit": typed.get("unit", ""), "start": "" if start is None else start,
            "min": typed.get("min", ""), "max": typed.get("max", ""),
            "description": el.get("description", ""),
        })
    return out


def _derivatives(root: ET.Element) -> list[tuple[str, str]]:
    """(variable, the variable it is the derivative of) of every ``derivative`` attribute (FMI 2:
    a ScalarVariable index; FMI 3: a value reference)."""
    mv = root.find("ModelVariables")
    if mv is None:
        return []
    els = list(mv)
    fmi2 = root.get("fmiVersion", "").startswith("2")
    by_vr = {el.get("valueReference"): el.get("name", "") for el in els}
    out = []
    for el in els:
        typed = next(iter(el)) if el.tag == "ScalarVariable" else el
        d = typed.get("derivative")
        if d is None:
            continue
        of = els[int(d) - 1].get("name", "") if fmi2 else by_vr.get(d, d)
        out.append((el.get("name", ""), of))
    return out


def _timing(root: ET.Element) -> list[str]:
    """What the modelDescription declares about input timing, in words."""
    cs = root.find("CoSimulation")
    assert cs is not None
    ms = root.find("ModelStructure")
    outs = [] if ms is None else [u for u in ms.iter() if u.tag in ("Unknown", "Output")
                                  and u.get("dependencies") is not None]
    no_feedthrough = bool(outs) and all(u.get("dependencies") == "" for u in outs)
    interp = cs.get("canInterpolateInputs")  # FMI 2 only: FMI 3 has no input derivatives
    ders = _derivatives(root)
    if interp is None:
        across = ("held across the step (FMI 3.0 co-simulation has no input derivatives; "
                  "intermediate update is not provided).")
    elif interp == "true":
        across = ("canInterpolateInputs = true: held across the step, or extrapolated linearly "
                  "with the first derivatives set by fmi2SetRealInputDerivatives (order 1, for "
                  "that step only).")
    else:
        across = "canInterpolateInputs = false: held across the step."
    items = [
        "The inputs set before doStep(t, h) are their values at t, the start of the step (FMI "
        "2.0 sec. 4.1), " + across + " The outputs after the step are those at t + h.",
        *([f"derivative: {', '.join(f'{a} is the time derivative of {b}' for a, b in ders)} "
           "(information for the master: the FMU does not extrapolate with them itself)."]
          if ders else []),
        "canHandleVariableCommunicationStepSize = "
        + cs.get("canHandleVariableCommunicationStepSize", "false")
        + ": h may change from step to step (h > 0; time never goes backwards: restore an FMU "
        "state to go back).",
    ]
    if no_feedthrough:
        items.append('Outputs declare dependencies="": no direct feed-through; outputs change only '
                     "in doStep and at the end of initialization.")
    get = cs.get("canGetAndSetFMUstate", cs.get("canGetAndSetFMUState", "false"))
    ser = cs.get("canSerializeFMUstate", cs.get("canSerializeFMUState", "false"))
    items.append(f"canGetAndSetFMUstate = {get}, canSerializeFMUstate = {ser}" + (
        ": a serialized state resumes the run in another (even freshly instantiated) instance."
        if ser == "true" else ": no FMU states."))
    return items


def _how_to_run(model: str, fmi: str, native: bool) -> str:
    ins = {"VFSBearing": "ux, uy, vx, vy, W", "TrivialBearing": "ux, uy, vx, vy, W",
           "ShearBuilding": "Fx, Fy, ag_x, ag_y"}.get(model, "the inputs")
    env = ("No Python needed: the binary is self-contained C." if native else
           "Needs a host Python (see externalDependencies.txt): the FMU runs Python inside "
           "(pythonfmu); the libpython the binary links must be found by the loader.")
    return (f"{env}\n\nfmpy (Python): fmpy.simulate_fmu('{model}.fmu', input=a structured array "
            f"with fields time, {ins}, step_size=1e-3) or, step by step: instantiate, "
            "enterInitializationMode, set the parameters and W, exitInitializationMode, then per "
            f"step set {ins} (the values at t) and call doStep(t, h).\n"
            f"Reference importer: fmusim --interface-type cs {model}.fmu (FMI {fmi}).\n"
            "Co-simulation with the structure: the OSP system file OspSystemStructure.xml "
            "(libcosim), or the project's fmu_src/master.py.")


def index_html(model_description: bytes, *, native: bool) -> str:
    """``documentation/index.html`` of the FMU whose modelDescription.xml is given."""
    root = ET.fromstring(model_description)
    fmi = root.get("fmiVersion", "")
    name = root.get("modelName", "")
    kind = ("native C build, no Python inside" if native
            else "pythonfmu build, Python inside")
    e = html.escape
    rows = []
    for v in _variables(root):
        bounds = f"{v['min']}..{v['max']}" if v["min"] or v["max"] else ""
        rows.append("<tr>" + "".join(f"<td>{e(x)}</td>" for x in (
            v["name"], v["vr"], v["causality"], v["variability"], v["type"], v["unit"],
            v["start"], bounds, v["description"])) + "</tr>")
    units = []
    ud = root.find("UnitDefinitions")
    for u in ([] if ud is None else ud.findall("Unit")):
        base = u.find("BaseUnit")
        expo = "" if base is None else ", ".join(f"{k} = {x}" for k, x in base.attrib.items())
        units.append(f"<li><code>{e(u.get('name', ''))}</code>: {e(expo or 'dimensionless')}"
                     "</li>")
    de = root.find("DefaultExperiment")
    exp = "" if de is None else ", ".join(f"{k} = {x}" for k, x in de.attrib.items())
    run = "".join(f"<p>{e(p)}</p>" for p in _how_to_run(name, fmi, native).split("\n"))
    timing = "".join(f"<li>{e(t)}</li>" for t in _timing(root))
    return f"""<!DOCTYPE html>
<html lang="en">
<head><meta charset="utf-8"><title>{e(name)} (FMI {e(fmi)})</title>
<style>body{{font-family:sans-serif;max-width:70em;margin:auto}}td,th{{border:1px solid #ccc;
padding:2px 6px;vertical-align:top}}table{{border-collapse:collapse}}</style></head>
<body>
<h1>{e(name)}: FMI {e(fmi)} co-simulation ({e(kind)})</h1>
<p>{e(root.get("description", ""))}</p>
<p>Version {e(root.get("version", ""))}, {e(root.get("author", ""))}, license
{e(root.get("license", ""))} (see licenses/). Generated by {e(root.get("generationTool", ""))}.
This page is generated from the FMU's modelDescription.xml at build time.</p>
<h2>Units and sign conventions</h2>
<p>{e(CONVENTIONS)}</p>
<ul>{"".join(units)}</ul>
<h2>Variables</h2>
<table><tr><th>name</th><th>value reference</th><th>causality</th><th>variability</th>
<th>type</th><th>unit</th><th>start</th><th>range</th><th>description</th></tr>
{chr(10).join(rows)}
</table>
<h2>Input timing</h2>
<ul>{timing}</ul>
<p>Default experiment: {e(exp)}.</p>
<h2>How to run it</h2>
{run}
</body>
</html>
"""


def documentation(model_description: bytes, *, native: bool, bundled: Iterable[str] = (),
                  required: Iterable[str] = ()) -> dict[str, bytes]:
    """index.html and licenses/ of an FMU (archive name -> bytes)."""
    return {f"{DOC}/index.html": index_html(model_description, native=native).encode(),
            **licenses(native, bundled, required)}


# ------------------------------------------------------------------------------ licenses

def project_license() -> bytes:
    """The project's license text (the repository's LICENSE; in an installed wheel, the one
    its dist-info carries)."""
    if not LICENSE.is_file():
        text = _dist_license("vfs-twin")
        if text is not None:
            return text
    return LICENSE.read_bytes()


def _project() -> dict:
    """pyproject.toml's ``project`` table; in an installed wheel (no pyproject.toml beside the
    packages) the same fields from the distribution's metadata: ``dependencies``,
    ``optional-dependencies`` (the Requires-Dist lines, markers dropped) and
    ``requires-python``."""
    path = ROOT / "pyproject.toml"
    if path.is_file():
        return dict(tomllib.loads(path.read_text())["project"])
    try:
        meta = md.metadata("vfs-twin")
    except md.PackageNotFoundError:
        return {}
    reqs = [r.split(";", 1)[0].strip() for r in meta.get_all("Requires-Dist") or []]
    return {"dependencies": [r for r in reqs if not r.startswith("vfs-twin")],
            "optional-dependencies": {}, "requires-python": meta["Requires-Python"] or ""}


def _dist_license(dist: str) -> bytes | None:
    """The license file of the installed distribution ``dist``, when it ships one."""
    try:
        files = md.distribution(dist).files or []
    except md.PackageNotFoundError:
        return None
    for f in files:
        if re.search(r"(LICEN[CS]E|COPYING)[^/]*$", str(f), flags=re.I):
            return Path(str(f.locate())).read_bytes()
    return None


def _license_of(dist: str) -> str:
    try:
        meta = md.metadata(dist)
    except md.PackageNotFoundError:
        return "unknown"
    text = str(meta["License-Expression"] or meta["License"] or "")
    return text if text and "\n" not in text and len(text) <= 80 else "see its distribution"


def licenses(native: bool, bundled: Iterable[str] = (),
             required: Iterable[str] = ()) -> dict[str, bytes]:
    """``documentation/licenses/*`` of an FMU: the project's license, a note of the bundled and
    the required components and, for a pythonfmu FMU, pythonfmu's license."""
    files = {f"{DOC}/licenses/LICENSE.txt": project_license()}
    if native:
        note = [
            "Components of this FMU",
            "",
            "Bundled (compiled into the binaries): the project's C sources (fmu_src/native/*.c, "
            "bearing_model/kernel/vfs_element.c), license: the project's, see LICENSE.txt.",
            "Compiled against: the FMI 2.0 / FMI 3.0 headers of the Modelica Association "
            "(BSD 2-Clause; fmpy's copy, fmpy/c-code), declarations only.",
            "Required on the host: nothing but the C runtime (libc, libm).",
        ]
    else:
        pv = md.version("pythonfmu")
        note = [
            "Components of this FMU",
            "",
            "Bundled:",
            f"- pythonfmu {pv} ({_license_of('pythonfmu')}): the binary "
            "binaries/linux64/pythonfmu-export.so and its Python package in resources/; license "
            "text: pythonfmu-LICENSE.txt",
            "- the project's FMI status shim (binaries/linux64/<model>.so, fmu_src/shim) and "
            "slave code in resources/, license: the project's, see LICENSE.txt",
            *(f"- {b}" for b in bundled),
            "",
            "Required on the host (not bundled; see ../externalDependencies.txt):",
            f"- CPython {sys.version_info.major}.{sys.version_info.minor} (PSF License "
            "Version 2) with its shared libpython",
            *(f"- {r} ({_license_of(r)})" for r in required),
        ]
        text = _dist_license("pythonfmu")
        if text is not None:
            files[f"{DOC}/licenses/pythonfmu-LICENSE.txt"] = text
    files[f"{DOC}/licenses/components.txt"] = ("\n".join(note) + "\n").encode()
    return files


# --------------------------------------------------------------------- external dependencies

def _imports(tree: ast.AST, top: bool) -> set[str]:
    """Top-level names imported in ``tree``: at module level only (``top``: not inside a
    function), or everywhere."""
    names: set[str] = set()
    todo = [tree]
    while todo:
        node = todo.pop()
        if isinstance(node, ast.Import):
            names.update(a.name.split(".")[0] for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names.add(node.module.split(".")[0])
        if top and isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda)):
            continue
        todo.extend(ast.iter_child_nodes(node))
    return names


def imported_packages(files: Iterable[Path], bundled: Iterable[str], slave: Iterable[Path],
                      root: Path) -> tuple[list[str], dict[str, list[str]]]:
    """The third-party distributions the shipped Python ``files`` import (not the standard
    library, not ``bundled``): (required, optional). Required: imported at module level, or
    anywhere in the ``slave`` files (the slave script and its helper, whose functions the FMU
    runs); optional: imported only inside functions of the other shipped modules (distribution
    -> those files as shipped: ``resources/`` + their path below ``root``)."""
    skip = set(sys.stdlib_module_names) | set(bundled) | {"__future__"}
    dists = md.packages_distributions()
    slave = {Path(f).resolve() for f in slave}

    def third(names: set[str]) -> set[str]:
        return {d for n in names - skip for d in dists.get(n, [n])}

    required: set[str] = set()
    optional: dict[str, set[str]] = {}
    for f in files:
        tree = ast.parse(f.read_text(), str(f))
        always = f.resolve() in slave
        required |= third(_imports(tree, top=not always))
        for d in third(_imports(tree, top=False)):
            rel = f.relative_to(root).as_posix() if f.is_relative_to(root) else f.name
            optional.setdefault(d, set()).add("resources/" + rel)
    return sorted(required), {d: sorted(w) for d, w in sorted(optional.items())
                              if d not in required}


def _requirements() -> dict[str, str]:
    """Distribution name (lower case) -> version range, from pyproject.toml (dependencies and
    every extra)."""
    project = _project()
    reqs = list(project.get("dependencies", []))
    for extra in project.get("optional-dependencies", {}).values():
        reqs += extra
    out: dict[str, str] = {}
    for r in reqs:
        m = re.match(r"\s*([A-Za-z0-9_.\-]+)(\[[^\]]*\])?\s*(.*)", r)
        if m:
            out.setdefault(m.group(1).lower(), m.group(3).strip())
    return out


def external_dependencies(model: str, required: Iterable[str],
                          optional: dict[str, list[str]] | None = None) -> bytes:
    """``documentation/externalDependencies.txt`` of the pythonfmu FMU ``model``: the build
    interpreter's version, machine and libpython (sysconfig), the ``required`` distributions
    with their pyproject.toml ranges and installed versions."""
    required = list(required)
    vi = sys.version_info
    lib = sysconfig.get_config_var("LDLIBRARY") or f"libpython{vi.major}.{vi.minor}.so"
    ranges = _requirements()
    project = _project()
    lines = [
        f"External dependencies of {model}.fmu (pythonfmu {md.version('pythonfmu')}), "
        "generated at build time from the build's environment.",
        "",
        "The FMU runs Python inside: the host process must be able to load",
        f"- {platform.python_implementation()} {vi.major}.{vi.minor} (=={vi.major}.{vi.minor}.*),"
        f" {platform.machine()}, {sys.platform} (binaries/linux64 only), with its shared "
        f"library {lib}: pythonfmu's binary does not link it, so the host process provides the "
        "Python symbols (a Python host, or LD_PRELOAD=/path/to/" + lib + "), or the FMU's "
        "status shim loads $VFS_FMU_LIBPYTHON, else " + lib + " from the loader path. Built "
        "with "
        f"{platform.python_implementation()} {platform.python_version()}; the project itself "
        f"requires Python {project.get('requires-python', '')}.",
        "- the Python packages below, importable by that interpreter (its site-packages, or "
        "PYTHONPATH):",
    ]
    for d in required:
        rng = ranges.get(d.lower(), "")
        lines.append(f"  - {d} {rng or '(any)'} (built and tested with {md.version(d)})")
    if not required:
        lines.append("  - none")
    for d, where in (optional or {}).items():
        rng = ranges.get(d.lower(), "")
        lines.append(f"  - optional: {d} {rng or '(any)'}, imported only inside functions of "
                     f"{', '.join(where)} (not needed by the FMU's own calls)")
    lines += ["", "Bundled, not needed on the host: pythonfmu's runtime, the slave code and "
              "the project's packages it imports (resources/)."]
    return ("\n".join(lines) + "\n").encode()
