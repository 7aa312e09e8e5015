"""Build the FMUs: ``python build.py [--dest DIR] [--trivial] [--no-native] [--platforms P,..]``.

The code of the top-level script build.py (which only calls :func:`main`), in the package so that
an installed wheel has it too (``vfs fmu build``, ``vfs fmu bake``: :mod:`fmu_src.cli`).

- ``DIR/VFSBearing.fmu`` (model identifier ``VFSBearing``): fmu_src/vfs_bearing_fmu.py with the
  part of the ``bearing_model`` package it needs at run time in the FMU's resources (see
  :func:`runtime_files`);
- ``DIR/ShearBuilding.fmu``: the example structure (fmu_src/shear_building_fmu.py);
- ``DIR/OspSystemStructure.xml``: the libcosim system (bearing + structure), copied from fmu_src;
- ``DIR/VFSBuilding.ssp``: the same system as an SSP archive with both FMUs (``vfs cosim``,
  ecos; :func:`write_building_ssp`);
- with ``--trivial`` also ``DIR/TrivialBearing.fmu`` (benchmark baseline);
- in every FMU ``documentation/`` (index.html, licenses/; for the pythonfmu FMUs
  externalDependencies.txt), generated from its modelDescription and the build's environment
  (:mod:`fmu_src.fmu_docs`);
- ``DIR/native/fmi2/VFSBearing.fmu`` and ``DIR/native/fmi3/VFSBearing.fmu``: the same bearing,
  variables and semantics as a self-contained native FMU (C, no Python; fmu_src/native/ and the
  element kernel bearing_model/kernel/vfs_element.c), for linux64 and, where a cross compiler
  is found, win64 and darwin (see :mod:`fmu_src.native_fmu`).

Platforms of the native FMUs: ``--platforms linux64,win64,darwin`` (the default, ``all``: what a
user building the FMUs wants; a platform without a compiler is skipped with a note) or a part of
it: ``make demo`` and the tests build ``--platforms linux64`` (a second or two) and cross-compile
only for the tests that look at the win64 binary. Cross-compiled binaries (zig or mingw: the
first zig build for a target takes minutes) are kept in ``$XDG_CACHE_HOME/vfs-twin/cross/<sha256
of their inputs>/`` (default ``~/.cache/vfs-twin/cross``): the key covers the C sources, every
header they can include (the generated variable table too), the compiler's identity and version,
the target and the flags, so a changed input compiles afresh and an unchanged one is copied;
``--no-cache`` neither reads nor writes it. linux64 is compiled every time. Each step prints a
progress line to stderr (stdout lists what was built).

``python build.py --bearing FILE|PRESET --out OUT.fmu [--fmi 2|3]`` bakes a bearing file, a
calibration result or a preset into a copy of the native FMU's start values, without a compiler
when the native FMU is already built (:mod:`fmu_src.bake`).

pythonfmu's own modelDescription.xml lacks InitialUnknowns, units and the rest that ``fmpy
validate`` asks for; it is replaced in the zip by one generated here from the built one plus the
units declared by each slave module (``UNITS``), so value references stay pythonfmu's.

The slaves share fmu_src/_vfs_slave.py. Each FMU gets its own copy as ``_vfs_slave_<model>.py``
(the slave's ``from _vfs_slave import`` is rewritten to that name): fmpy and libcosim load
several FMUs into one interpreter, where one shared module name would give every FMU the copy
imported first. The copy has the constants it imports from ``bearing_model`` (``units.G``, the CSV
header aliases of ``io``) written in as values, so an FMU without ``bearing_model`` (the
structure) still has the one definition.
"""

from __future__ import annotations

import argparse
import re
import shutil
import subprocess
import sys
import tempfile
import zipfile
from collections.abc import Iterator
from contextlib import contextmanager
from modulefinder import ModuleFinder
from pathlib import Path
from typing import Any
from xml.dom.minidom import parseString
from xml.etree import ElementTree as ET

from bearing_model import about
from bearing_model.friction import KERNEL_EXP, KERNEL_PTV

#: the directory holding the packages (the checkout, or site-packages in an installed wheel)
ROOT = Path(__file__).resolve().parents[1]
SRC = ROOT / "fmu_src"
#: the helper module shared by the slaves (shipped under a per-FMU name, see the docstring)
HELPER = SRC / "_vfs_slave.py"

#: SI base-unit exponents of the units the slaves use
BASE_UNITS: dict[str, dict[str, float]] = {
    "m": {"m": 1},
    "m/s": {"m": 1, "s": -1},
    "m/s2": {"m": 1, "s": -2},
    "N": {"kg": 1, "m": 1, "s": -2},
    "N/m": {"kg": 1, "s": -2},
    "s": {"s": 1},
    "s/m": {"s": 1, "m": -1},
    "kg": {"kg": 1},
    "rad": {"rad": 1},
    "degC": {"K": 1, "offset": 273.15},
    "1": {},
}

#: slave script, project packages (shipped as their run-time part), default experiment
FMUS = {
    "VFSBearing": ("vfs_bearing_fmu.py", ("bearing_model",), (0.0, 10.0, 1e-3)),
    "ShearBuilding": ("shear_building_fmu.py", (), (0.0, 10.0, 1e-3)),
    "TrivialBearing": ("trivial_bearing_fmu.py", (), (0.0, 10.0, 1e-3)),
}

#: integer parameter bounds written as min/max
INT_BOUNDS = {"n_rings": (1, 5), "n_stories": (0, 10),
              #: the native FMUs' ring[i].law: 0 (Mokha parameters) or a kernel law kind
              **{f"ring[{i}].law": (0, max(KERNEL_EXP, KERNEL_PTV)) for i in range(1, 6)}}


def _load_slave(script: Path, model: str) -> tuple[dict[str, str], dict[str, float], bool,
                                                  dict[str, Any]]:
    """The ``UNITS`` of a (staged) slave script (its directory holds the helper it imports),
    the start values of its Real variables as pythonfmu reads them at build time (the getters
    of an instance of the slave class ``model``), whether it saves FMU states (a
    ``_vfs_slave.Slave``, whose serialized states carry the check the status shim wants; not
    TrivialBearing, a plain pythonfmu slave) and its input timing: ``interpolate`` (it takes
    fmi2SetRealInputDerivatives: ``interpolated_inputs``) and ``derivatives`` (the module's
    ``DERIVATIVES``, variable -> the variable it is the time derivative of)."""
    from pythonfmu import Real

    from fmu_src.native_fmu import load_slave_module

    mod = load_slave_module(script)
    inst = getattr(mod, model)(instance_name="build")
    starts: dict[str, float] = {}
    for var in inst.vars.values():
        if isinstance(var, Real) and var.getter is not None:
            try:
                starts[var.name] = float(var.getter())
            except (TypeError, ValueError):  # no start (pythonfmu writes none either)
                pass
    timing = {"interpolate": bool(getattr(inst, "interpolated_inputs", ())),
              "derivatives": dict(getattr(mod, "DERIVATIVES", {}))}
    return dict(getattr(mod, "UNITS", {})), starts, hasattr(inst, "_save"), timing


def helper_name(model: str) -> str:
    """Module name of the shared slave helper inside the FMU ``model``."""
    return f"_vfs_slave_{model}"


def render_helper(helper: Path = HELPER) -> str:
    """The helper's source as shipped: each one-line ``from bearing_model.<module> import ...``
    replaced by the values of those constants (their ``repr``) at build time."""
    import importlib

    text = helper.read_text()
    found = list(re.finditer(r"^from (bearing_model(?:\.\w+)*) import ([\w, ]+)$", text,
                             flags=re.M))
    if not found:
        raise SystemExit(f"build.py: {helper} has no one-line 'from bearing_model... import'")
    for m in reversed(found):
        mod = importlib.import_module(m.group(1))
        lines = [f"{n} = {getattr(mod, n)!r}  # {m.group(1)}.{n} at build time"
                 for n in (x.strip() for x in m.group(2).split(","))]
        text = text[: m.start()] + "\n".join(lines) + text[m.end():]
    return text


def stage_slave(model: str, script: Path, stage: Path) -> Path:
    """Copy the slave ``script`` into ``stage`` with its helper import renamed to
    :func:`helper_name`, and the rendered helper beside it under that name; return the copy."""
    name = helper_name(model)
    text, n = re.subn(r"^(from|import) _vfs_slave\b", rf"\1 {name}", script.read_text(),
                      flags=re.M)
    stage.mkdir(parents=True, exist_ok=True)
    out = stage / script.name
    out.write_text(text)
    if n:
        (stage / f"{name}.py").write_text(render_helper())
    return out


#: not shipped from a package directory: sources and caches (the compiled kernel and data are)
_NOT_SHIPPED = (".py", ".pyc", ".c", ".h")


def runtime_files(script: Path, package: str) -> list[Path]:
    """The files of the project package ``package`` the slave ``script`` needs at run time.

    Python modules: the static import closure of the script within the package
    (:mod:`modulefinder`, so imports inside functions count too); nothing is hard-coded, so a
    leaner ``import bearing_model`` ships less. Plus, from each package directory of that
    closure (and its non-package subdirectories), every file that is not Python or C source:
    compiled extension modules (the element's kernel, loaded by name at run time, which
    modulefinder cannot follow) and data files.
    """
    finder = ModuleFinder(path=[str(script.parent), str(ROOT)])
    finder.run_script(str(script))
    files = {Path(f).resolve() for name, m in finder.modules.items()
             if (name == package or name.startswith(package + "."))
             and (f := getattr(m, "__file__", None))}
    if not files:
        raise SystemExit(f"build.py: {script.name} imports nothing from {package}")
    for init in [f for f in files if f.name == "__init__.py"]:
        for f in init.parent.rglob("*"):
            if (f.is_file() and f.suffix not in _NOT_SHIPPED and "__pycache__" not in f.parts
                    and not _in_subpackage(f, init.parent)):
                files.add(f)
    return sorted(files)


def _in_subpackage(f: Path, pkg: Path) -> bool:
    """Whether ``f`` lies in a package below ``pkg`` (that package's own closure decides)."""
    d = f.parent
    while d != pkg:
        if (d / "__init__.py").exists():
            return True
        d = d.parent
    return False


def fix_model_description(xml: bytes, units: dict[str, str], experiment: tuple,
                          starts: dict[str, float] | None = None, states: bool = True,
                          timing: dict[str, Any] | None = None) -> bytes:
    """Return a valid FMI 2.0 modelDescription from pythonfmu's: UnitDefinitions, ``unit`` on
    Reals, DefaultExperiment, integer bounds, and a ModelStructure with Outputs (no direct
    feed-through: outputs change only in doStep) and InitialUnknowns (every output).

    Real start values are written as the shortest round-trip ``repr`` of ``starts`` (name ->
    value; the native FMUs write the same spelling): pythonfmu's ``%.16g`` spells 0.07 as
    0.07000000000000001 and does not round-trip every double (pi/2). ``states``: the value of
    canGetAndSetFMUstate and canSerializeFMUstate. ``timing`` (:func:`_load_slave`):
    canInterpolateInputs, and the ``derivative`` attribute (FMI 2.0 sec. 2.2.7: the index of
    the ScalarVariable it is the derivative of) of the slave's ``DERIVATIVES``."""
    starts = starts or {}
    timing = timing or {}
    root = ET.fromstring(xml)
    for el in root.iter():
        if el.text is not None and not el.text.strip():
            el.text = None
        el.tail = None
    cs = root.find("CoSimulation")
    assert cs is not None
    cs.set("canHandleVariableCommunicationStepSize", "true")
    cs.set("canGetAndSetFMUstate", "true" if states else "false")
    cs.set("canSerializeFMUstate", "true" if states else "false")
    cs.set("canNotUseMemoryManagementFunctions", "true")
    cs.set("canInterpolateInputs", "true" if timing.get("interpolate") else "false")
    cs.set("canBeInstantiatedOnlyOncePerProcess", "false")
    cs.set("needsExecutionTool", "true")
    root.set("variableNamingConvention", "structured")
    made_by = root.get("generationTool", "pythonfmu")
    root.set("generationTool", f"{about.generator()} fmu_src/builder.py ({made_by})")

    mv = root.find("ModelVariables")
    assert mv is not None
    used: list[str] = []
    outputs: list[int] = []
    index = {sv.get("name", ""): i for i, sv in enumerate(mv.findall("ScalarVariable"), start=1)}
    for idx, sv in enumerate(mv.findall("ScalarVariable"), start=1):
        name = sv.get("name", "")
        if sv.get("causality") == "output":
            outputs.append(idx)
        real = sv.find("Real")
        if real is not None and real.get("start") is not None:
            real.set("start", repr(starts.get(name, float(real.get("start", "0")))))
        if real is not None and name in timing.get("derivatives", {}):
            real.set("derivative", str(index[timing["derivatives"][name]]))
        if real is not None and name in units:
            u = units[name]
            if u not in BASE_UNITS:
                raise SystemExit(f"build.py: unit '{u}' of {name} has no definition")
            real.set("unit", u)
            if u not in used:
                used.append(u)
        integer = sv.find("Integer")
        if integer is not None and name in INT_BOUNDS:
            lo, hi = INT_BOUNDS[name]
            integer.set("min", str(lo))
            integer.set("max", str(hi))
        # attribute order of the FMI schema does not matter; keep descriptions from pythonfmu

    # element order of the FMI 2.0 schema
    old = {el.tag: el for el in root}
    for el in list(root):
        root.remove(el)
    ud = ET.Element("UnitDefinitions")
    for u in used:
        ue = ET.SubElement(ud, "Unit", name=u)
        ET.SubElement(ue, "BaseUnit", {k: str(v) for k, v in BASE_UNITS[u].items()})
    t0, t1, h = experiment
    de = ET.Element("DefaultExperiment", startTime=repr(t0), stopTime=repr(t1), stepSize=repr(h))
    root.append(old["CoSimulation"])
    if used:
        root.append(ud)
    if "LogCategories" in old:
        root.append(old["LogCategories"])
    root.append(de)
    root.append(old["ModelVariables"])
    ms = ET.SubElement(root, "ModelStructure")
    if outputs:
        o = ET.SubElement(ms, "Outputs")
        for i in outputs:
            ET.SubElement(o, "Unknown", index=str(i), dependencies="")
        iu = ET.SubElement(ms, "InitialUnknowns")
        for i in outputs:
            ET.SubElement(iu, "Unknown", index=str(i))
    return parseString(ET.tostring(root, encoding="UTF-8")).toprettyxml(
        indent="  ", encoding="UTF-8"
    )


def _replace_in_zip(fmu: Path, files: dict[str, bytes]) -> None:
    """Rewrite the zip with ``files`` (arcname -> bytes) replaced or added, every entry
    deflated (pythonfmu stores its entries uncompressed)."""
    tmp = fmu.with_suffix(".tmp")
    with zipfile.ZipFile(fmu) as zin, zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as zout:
        for item in zin.infolist():
            if item.filename in files or item.filename.endswith(".pyc"):
                continue
            data = zin.read(item.filename)
            item.compress_type = zipfile.ZIP_DEFLATED
            zout.writestr(item, data)
        for name, data in files.items():
            zout.writestr(name, data)
    tmp.replace(fmu)


def compile_shim(out: Path) -> Path | None:
    """Compile fmu_src/shim/fmi2_status_shim.c (linux64); None when no C compiler is found."""
    cc = shutil.which("cc") or shutil.which("gcc")
    if cc is None or not sys.platform.startswith("linux"):
        print("build.py: no C compiler: FMUs keep pythonfmu's stock binary (errors are fatal)",
              file=sys.stderr)
        return None
    src = SRC / "shim" / "fmi2_status_shim.c"
    subprocess.run(
        [cc, "-shared", "-fPIC", "-O2", "-fvisibility=hidden", "-o", str(out), str(src), "-ldl"],
        check=True,
    )
    return out


def build_one(model: str, dest: Path) -> Path:
    """Build one FMU into ``dest``; return its path."""
    from fmu_src.native_fmu import step

    with step(f"building {model}.fmu (pythonfmu)"):
        return _build_one(model, dest)


def _build_one(model: str, dest: Path) -> Path:
    from pythonfmu.builder import FmuBuilder

    from fmu_src.fmu_docs import DOC, documentation, external_dependencies, imported_packages

    script_name, packages, experiment = FMUS[model]
    dest.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="vfs_fmu_build_") as td:
        stage = Path(td)
        script = stage_slave(model, SRC / script_name, stage / "src")
        project: list[Path] = [p for p in script.parent.iterdir() if p != script]
        for package in packages:
            for f in runtime_files(script, package):
                target = stage / "pkg" / f.relative_to(ROOT)
                target.parent.mkdir(parents=True, exist_ok=True)
                shutil.copy2(f, target)
            project.append(stage / "pkg" / package)
        units, starts, states, timing = _load_slave(script, model)
        required, optional = imported_packages(
            sorted(stage.rglob("*.py")), {"pythonfmu", "_vfs_slave", helper_name(model),
                                          *packages},
            slave=[p for p in script.parent.iterdir() if p.suffix == ".py"], root=stage / "pkg")
        out = Path(FmuBuilder.build_FMU(
            script,
            dest=dest / f"{model}.fmu",
            project_files=project,
            canGetAndSetFMUstate=True,
            canSerializeFMUstate=True,
        ))
    with zipfile.ZipFile(out) as z:
        xml = z.read("modelDescription.xml")
    desc = fix_model_description(xml, units, experiment, starts, states, timing)
    files = {"modelDescription.xml": desc,
             **documentation(desc, native=False, bundled=[f"{p} (the project's package)"
                                                          for p in packages],
                             required=required),
             f"{DOC}/externalDependencies.txt": external_dependencies(model, required,
                                                                       optional)}
    with tempfile.TemporaryDirectory(prefix="vfs_fmu_shim_") as td:
        shim = compile_shim(Path(td) / "shim.so")
        if shim is not None:
            from pythonfmu.builder import HERE as PFMU

            stock = PFMU / "resources" / "binaries" / "linux64" / "libpythonfmu-export.so"
            files[f"binaries/linux64/{model}.so"] = shim.read_bytes()
            files["binaries/linux64/pythonfmu-export.so"] = stock.read_bytes()
        _replace_in_zip(out, files)
    return out


#: the default of ``--platforms``
ALL_PLATFORMS = "linux64,win64,darwin"


def build_native(dest: Path, fmi: int, platforms: str = ALL_PLATFORMS,
                 use_cache: bool = True) -> Path | None:
    """Build ``dest/native/fmi<fmi>/VFSBearing.fmu`` for ``platforms`` (see the module's
    docstring); None (with a note) without a C compiler."""
    from fmu_src.native_fmu import NativeBuildError, targets_of
    from fmu_src.native_fmu import build_native as build

    try:
        path, notes = build(dest / "native" / f"fmi{fmi}" / "VFSBearing.fmu", fmi,
                            base_units=BASE_UNITS, experiment=FMUS["VFSBearing"][2],
                            int_bounds=INT_BOUNDS, targets=targets_of(platforms),
                            use_cache=use_cache)
    except NativeBuildError as exc:
        print(f"build.py: native FMI {fmi} FMU not built: {exc}", file=sys.stderr)
        return None
    for n in notes:
        print(f"build.py: native FMI {fmi} FMU: {n}", file=sys.stderr)
    return path


def build_all(dest: Path, trivial: bool = False, native: bool = True,
              platforms: str = ALL_PLATFORMS, use_cache: bool = True) -> list[Path]:
    """Build the bearing and structure FMUs (and the trivial one), the OSP system file and the
    native FMI 2 / FMI 3 bearing FMUs for ``platforms``."""
    models = ["VFSBearing", "ShearBuilding"] + (["TrivialBearing"] if trivial else [])
    paths = [build_one(m, dest) for m in models]
    shutil.copy2(SRC / "OspSystemStructure.xml", dest / "OspSystemStructure.xml")
    if native:
        paths += [p for fmi in (2, 3)
                  if (p := build_native(dest, fmi, platforms, use_cache)) is not None]
    paths.append(write_building_ssp(dest))
    return paths


def write_building_ssp(dest: Path) -> Path:
    """``DEST/VFSBuilding.ssp``: the system of ``DEST/OspSystemStructure.xml`` (the 3-story
    ShearBuilding on VFSBearing, its connections and initial values) as an SSP archive with
    both FMUs in it, the building first (the order ``vfs cosim`` steps a cycle in). The
    bearing is the native FMI 2.0 one where it is built (``DEST/native/fmi2``: ecos runs it,
    not the pythonfmu bearing), else the pythonfmu VFSBearing.fmu of the OSP file."""
    from fmu_src.osp import CONNECTIONS, osp_initial_values
    from fmu_src.ssp import write_ssp
    from fmu_src.system import Component, Connection

    values = osp_initial_values(dest / "OspSystemStructure.xml")
    native = dest / "native" / "fmi2" / "VFSBearing.fmu"
    if native.is_file():
        values["bearing"] = (str(native), values["bearing"][1])
    comps = [Component(n, values[n][0], values[n][1]) for n in ("building", "bearing")]
    return write_ssp(dest / "VFSBuilding.ssp", comps, [Connection(*c) for c in CONNECTIONS],
                     name="VFSBuilding", stop_time=10.0)


#: the prebuilt native FMUs an installed wheel carries (``make wheel`` builds them here:
#: ``templates/fmi2/VFSBearing.fmu``, ``templates/fmi3/VFSBearing.fmu``), which ``vfs fmu bake``
#: copies without a compiler
TEMPLATES = SRC / "templates"


def packaged_template(fmi: int) -> Path | None:
    """The prebuilt native FMU of FMI version ``fmi`` in the package, or None (a checkout
    before ``make wheel``, an sdist built without them). In a source checkout a template older
    than a source it is built from (``make wheel`` made it, the C or the slave changed since)
    is stale: None."""
    from bearing_model import about, kernel
    from fmu_src.native_fmu import CORE_SOURCES, NATIVE, SLAVE

    p = TEMPLATES / f"fmi{fmi}" / "VFSBearing.fmu"
    if not p.is_file():
        return None
    if about.source_checkout() is not None:
        sources = [*NATIVE.glob("*.[ch]"), *CORE_SOURCES, *kernel.HEADERS, SLAVE,
                   SRC / "_vfs_slave.py", SRC / "fmi_entry.py"]
        if max(f.stat().st_mtime for f in sources) > p.stat().st_mtime:
            return None
    return p


@contextmanager
def template_for(fmi: int, platforms: str = "linux64") -> Iterator[Path]:
    """The native FMU to bake into: the packaged one, else one built into a temporary
    directory for ``platforms`` (needs a C compiler and fmpy's FMI headers; NativeBuildError
    naming both when it cannot be built)."""
    from fmu_src.native_fmu import NativeBuildError, targets_of
    from fmu_src.native_fmu import build_native as build

    found = packaged_template(fmi)
    if found is not None:
        yield found
        return
    with tempfile.TemporaryDirectory(prefix="vfs_template_") as td:
        path = Path(td) / f"fmi{fmi}" / "VFSBearing.fmu"
        try:
            build(path, fmi, base_units=BASE_UNITS, experiment=FMUS["VFSBearing"][2],
                  int_bounds=INT_BOUNDS, targets=targets_of(platforms))
        except NativeBuildError as exc:
            raise NativeBuildError(
                f"this installation has no prebuilt native FMU ({TEMPLATES / f'fmi{fmi}'}: "
                "install the wheel, or pass --template) and none can be built here: "
                f"{str(exc).splitlines()[0]}") from None
        yield path


def bake_bearing(source: str, out: Path, fmi: int, template: Path | None, dest: Path,
                 platforms: str = ALL_PLATFORMS) -> Path:
    """Bake the bearing ``source`` (file or preset) into a copy of the native FMU; the template
    is built first (for ``platforms``) when it is missing (needs a C compiler)."""
    from bearing_model import load_bearing
    from bearing_model.io import check_paths
    from fmu_src.bake import bake

    default = template is None
    if template is None:
        template = dest / "native" / f"fmi{fmi}" / "VFSBearing.fmu"
    check_paths({"--bearing": source, "--template": template}, {"--out": out})  # first of all
    spec = load_bearing(source)
    if default:
        if not template.exists() and build_native(dest, fmi, platforms) is None:
            raise SystemExit(f"build.py: error: {template} is missing and cannot be built")
    return bake(spec, template, out, source)


def default_dest() -> Path:
    """``dist/`` of the checkout (build.py), or of the working directory in an installed
    package (no pyproject.toml beside the packages)."""
    return ROOT / "dist" if (ROOT / "pyproject.toml").is_file() else Path("dist")


def main(argv: list[str] | None = None) -> int:
    doc = __doc__ or ""
    platforms = doc[doc.index("Platforms of the native FMUs:"):].split("\n\n")[0]
    ap = argparse.ArgumentParser(description=doc.splitlines()[0],
                                 epilog=platforms.replace("``", ""))
    ap.add_argument("--dest", default=str(default_dest()),
                    help="output directory (default dist/)")
    ap.add_argument("--trivial", action="store_true", help="also build TrivialBearing.fmu")
    ap.add_argument("--only", choices=[*sorted(FMUS), "native"],
                    help="build only this FMU (native: only the native FMI 2/3 FMUs)")
    ap.add_argument("--no-native", action="store_true", help="skip the native FMI 2/3 FMUs")
    ap.add_argument("--platforms", default=ALL_PLATFORMS, metavar="P[,P...]",
                    help="platforms of the native FMUs: linux64, win64, darwin or all (default "
                    f"{ALL_PLATFORMS}: each one a compiler is found for; make demo and the "
                    "tests use linux64)")
    ap.add_argument("--no-cache", action="store_true",
                    help="cross-compile afresh: neither read nor write the cache of "
                    "cross-compiled binaries ($XDG_CACHE_HOME/vfs-twin/cross)")
    ap.add_argument("--bearing", metavar="FILE|PRESET",
                    help="bake this bearing into a copy of the native FMU (needs --out)")
    ap.add_argument("--out", help="the baked FMU to write (with --bearing)")
    ap.add_argument("--fmi", type=int, choices=(2, 3), default=2,
                    help="FMI version of the baked FMU (default 2)")
    ap.add_argument("--template", help="native FMU to bake into (default DIR/native/fmiN/)")
    args = ap.parse_args(argv)
    dest = Path(args.dest)
    from fmu_src.native_fmu import targets_of

    try:
        targets_of(args.platforms)
    except ValueError as exc:
        ap.error(f"--platforms: {exc}")
    if args.bearing is not None or args.out is not None:
        if not (args.bearing and args.out):
            ap.error("--bearing and --out go together")
        from bearing_model.errors import VFSError
        from fmu_src.bake import BakeError

        try:
            out = bake_bearing(args.bearing, Path(args.out), args.fmi,
                               Path(args.template) if args.template else None, dest,
                               args.platforms)
        except (BakeError, VFSError, OSError, KeyError) as exc:
            print(f"build.py: error: cannot bake {args.bearing}: {exc}", file=sys.stderr)
            return 2
        print(out)
        return 0
    if args.only == "native":
        paths = [p for fmi in (2, 3)
                 if (p := build_native(dest, fmi, args.platforms, not args.no_cache)) is not None]
    elif args.only:
        paths = [build_one(args.only, dest)]
    else:
        paths = build_all(dest, args.trivial, native=not args.no_native,
                          platforms=args.platforms, use_cache=not args.no_cache)
    for p in paths:
        print(p)
    return 0


def main_with_signals(argv: list[str] | None = None) -> int:
    """:func:`main` with SIGTERM/SIGHUP ending it through its finally blocks (temporary files
    removed) like SIGINT: one line and status 130 / 143 / 129, never a traceback."""
    from bearing_model.io.files import Terminated, cleanup_on_signals

    try:
        with cleanup_on_signals():
            return main(argv)
    except KeyboardInterrupt:
        print("build.py: interrupted", file=sys.stderr)
        return 130
    except Terminated as exc:
        print("build.py: terminated by a signal", file=sys.stderr)
        return int(exc.code or 143)

