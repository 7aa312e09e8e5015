"""The native (C) builds of the bearing FMU: FMI 2.0 and FMI 3.0 co-simulation, no Python inside.

- :func:`bearing_table`: the variables, read from the pythonfmu slave's own table
  (``fmu_src/vfs_bearing_fmu.py``: ``VFSBearing.inputs/outputs/parameters``), with the value
  references pythonfmu gives them (registration order; ``ring[i].law``, ``ring[i].p[j]``, each
  ring's law as the kernel takes it, among them). All three modelDescriptions (pythonfmu,
  native FMI 2, native FMI 3) and the C glue's header come from it.
- :func:`c_header`: ``vfs_fmu_vars.h`` for fmu_src/native/*.c (generated at build time).
- :func:`model_description`: the FMI 2 or FMI 3 modelDescription.xml.
- :func:`entry_file`: the plain FMI entry points of one version (``vfs_fmi2_entry.c`` /
  ``vfs_fmi3_entry.c``), generated at build time by :mod:`fmu_src.fmi_entry` from the
  standard's function types.
- :func:`compile_binary` / :func:`build_native`: compile the glue of one FMI version
  (``fmi2.c`` / ``fmi3.c`` and the generated entry points) and :data:`CORE_SOURCES` (the
  core, fmu_src/native/vfs_fmu*.c, and the element kernel :data:`bearing_model.kernel.SOURCES`,
  the one copy of the equations) for linux64 (``cc``), win64 (``x86_64-w64-mingw32-gcc`` or
  PyPI's ``ziglang``) and, where zig is found, darwin (built only, never run here), and zip the
  FMU.

Baking a bearing into the native FMU's start values is :mod:`fmu_src.bake`. The FMI headers are
fmpy's (``fmpy/c-code``, BSD-licensed). SI units throughout (see docs/fmu.md).
"""

from __future__ import annotations

import hashlib
import importlib.util
import os
import shutil
import subprocess
import sys
import tempfile
import time
import uuid
import zipfile
import zlib
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any
from xml.dom.minidom import parseString
from xml.etree import ElementTree as ET

from bearing_model import about, kernel
from bearing_model.errors import VFSError
from fmu_src import fmi_entry
from fmu_src.fmu_docs import documentation

ROOT = Path(__file__).resolve().parents[1]
SRC = ROOT / "fmu_src"
NATIVE = SRC / "native"
KERNEL = kernel.DIR
MODEL = "VFSBearing"
#: C sources of the FMU besides the glue of one FMI version (fmi2.c / fmi3.c): the core's
#: translation units (vfs_fmu.c, vfs_fmu_params.c, vfs_fmu_state.c) and the element kernel
CORE_SOURCES = (*sorted(NATIVE.glob("vfs_fmu*.c")), *kernel.SOURCES)
#: parameters that a bearing_file / baked bearing replaces (as in the pythonfmu slave)
SHAPE_PARAMS = ("R", "r0", "n_rings", "activation_displacement")
#: compile flags: the kernel must not contract a*b+c into FMAs (see vfs_element.h)
CFLAGS = ["-std=c99", "-O2", "-ffp-contract=off", "-fno-fast-math"]

#: FMI platform directory per target (FMI 2, FMI 3) and the binary's suffix
TARGETS = {
    "x86_64-linux": ("linux64", "x86_64-linux", ".so"),
    "x86_64-windows": ("win64", "x86_64-windows", ".dll"),
    "x86_64-darwin": ("darwin64", "x86_64-darwin", ".dylib"),
    "aarch64-darwin": (None, "aarch64-darwin", ".dylib"),
}

_FMI3_TYPE = {"Real": "Float64", "Integer": "Int32", "Boolean": "Boolean", "String": "String"}


class NativeBuildError(VFSError, RuntimeError):
    """The native FMU cannot be built (no compiler, a compile error, missing headers)."""


@dataclass(frozen=True)
class Variable:
    """One FMU variable: value reference, name, FMI 2 type name, causality, variability, unit,
    description, start value (None: none) and whether a bearing file replaces it."""

    vr: int
    name: str
    type: str
    causality: str
    variability: str
    unit: str
    description: str
    start: Any
    shape: bool


@contextmanager
def _on_path(d: Path) -> Iterator[None]:
    sys.path.insert(0, str(d))
    try:
        yield
    finally:
        sys.path.remove(str(d))


def load_slave_module(script: Path) -> Any:
    """Import a slave script (its directory holds the helper ``_vfs_slave`` it imports)."""
    spec = importlib.util.spec_from_file_location(f"_table_{script.stem}", script)
    assert spec and spec.loader
    mod = importlib.util.module_from_spec(spec)
    with _on_path(script.parent), _on_path(ROOT):
        spec.loader.exec_module(mod)
    return mod


SLAVE = SRC / "vfs_bearing_fmu.py"


def bearing_bounds() -> list[str]:
    """The bearing-file bounds (bearing_model.spec, bearing_model.validate: their one owner) as
    C defines, so that the native FMUs refuse what a bearing file refuses."""
    from bearing_model.spec import MAX_MU, MAX_RADIUS_OF_CURVATURE
    from bearing_model.validate import MAX_LOAD

    return [f"#define VFS_MAX_MU {MAX_MU!r}",
            f"#define VFS_MAX_RADIUS_OF_CURVATURE {MAX_RADIUS_OF_CURVATURE!r}",
            f"#define VFS_MAX_LOAD {MAX_LOAD!r}"]


def packed_defines() -> list[str]:
    """The packed kernel parameter file's name, format and version (fmu_src/packed.py: their
    one owner) as C defines for fmu_src/native/vfs_fmu_packed.c."""
    from fmu_src import packed

    return [f'#define VFS_PACKED_FILE "{Path(packed.FILE).name}"',
            f'#define VFS_PACKED_FORMAT "{packed.FORMAT}"',
            f'#define VFS_PACKED_VERSION_TEXT "{packed.VERSION}"']


def max_substeps(script: Path = SLAVE) -> int:
    """The slave's bound on the sub-steps of one doStep (the native FMUs get the same)."""
    return int(load_slave_module(script).MAX_SUBSTEPS)


def bearing_table(script: Path = SLAVE) -> list[Variable]:
    """The native bearing FMU's variables: the pythonfmu slave's in its registration order (=
    value references)."""
    mod = load_slave_module(script)
    cls = mod.VFSBearing
    out: list[Variable] = []
    groups = (("input", cls.inputs), ("output", cls.outputs), ("parameter", cls.parameters))
    for causality, table in groups:
        for v in table:
            t = v.type.__name__
            if causality == "parameter":
                var = cls.parameter_variability.name
            else:
                var = "continuous" if t == "Real" else "discrete"
            start = v.start if causality != "output" else None
            shape = v.name in SHAPE_PARAMS or v.name.startswith("ring[")
            out.append(Variable(len(out), v.name, t, causality, var, v.unit, v.description,
                                start, shape))
    return out


def ring_count(table: list[Variable]) -> int:
    return sum(1 for v in table if v.name.endswith("].outer_radius"))


def layout_hash(table: list[Variable]) -> int:
    """32-bit hash of the variable layout (names, types): FMU states of another layout are
    refused."""
    return zlib.crc32(";".join(f"{v.name}:{v.type}" for v in table).encode())


def token(table: list[Variable], fmi: int) -> str:
    """The GUID (FMI 2) / instantiation token (FMI 3): a hash of the table and the C sources, so
    that a build is reproducible and another build has another token."""
    h = hashlib.sha256(f"fmi{fmi}".encode())
    for v in table:
        h.update(repr(v).encode())
    for f in [*sorted(NATIVE.glob("*.[ch]")), *kernel.SOURCES, *kernel.HEADERS,
              Path(fmi_entry.__file__)]:
        h.update(f.read_bytes())
    return "{" + str(uuid.UUID(bytes=h.digest()[:16], version=5)) + "}"


def _c_ident(name: str) -> str:
    return "".join(c if c.isalnum() or c == "_" else "_" for c in name)


def c_header(table: list[Variable], tok: str) -> str:
    """``vfs_fmu_vars.h``: the table for the C glue."""
    types = {"Real": 0, "Integer": 1, "Boolean": 2, "String": 3}
    caus = {"input": 0, "output": 1, "parameter": 2}
    n_rings = ring_count(table)
    lines = [
        "/* Generated by fmu_src/native_fmu.py from the pythonfmu slave's variable table",
        " * (fmu_src/vfs_bearing_fmu.py). Do not edit. */",
        "#ifndef VFS_FMU_VARS_H", "#define VFS_FMU_VARS_H", "",
        f"#define VFS_NV {len(table)}",
        "#define VFS_T_REAL 0", "#define VFS_T_INTEGER 1", "#define VFS_T_BOOLEAN 2",
        "#define VFS_T_STRING 3",
        "#define VFS_C_INPUT 0", "#define VFS_C_OUTPUT 1", "#define VFS_C_PARAMETER 2",
        f"#define VFS_FMU_RINGS {n_rings}",
        f'#define VFS_TOKEN "{tok}"',
        f"#define VFS_LAYOUT_HASH 0x{layout_hash(table):08x}u",
        f"#define VFS_MAX_SUBSTEPS {max_substeps()}",
        *bearing_bounds(), *packed_defines(), "",
    ]
    for v in table:
        if "[" not in v.name:
            lines.append(f"#define VFS_VR_{_c_ident(v.name)} {v.vr}")
    lines += ["", "#ifdef VFS_FMU_TABLE",
              "typedef struct {", "    const char *name;", "    int type, causality;",
              "    double start;", "    const char *string;", "    int shape;", "} vfs_var;", "",
              "static const vfs_var VFS_VARS[VFS_NV] = {"]
    for v in table:
        if v.type == "String":
            start, string = "0.0", '"' + str(v.start or "").replace('"', '\\"') + '"'
        elif v.start is None:
            start, string = "0.0", '""'
        elif v.type == "Real":
            start, string = repr(float(v.start)), '""'
        else:
            start, string = repr(float(int(v.start))), '""'
        lines.append(f'    {{"{v.name}", {types[v.type]}, {caus[v.causality]}, {start}, '
                     f"{string}, {int(v.shape)}}},")
    lines.append("};")
    for field in ("outer_radius", "mu_max", "mu_ratio", "alpha"):
        vrs = [next(v.vr for v in table if v.name == f"ring[{i}].{field}")
               for i in range(1, n_rings + 1)]
        lines.append(f"static const unsigned VFS_VR_RING_{field.upper()}[VFS_FMU_RINGS] = "
                     f"{{{', '.join(map(str, vrs))}}};")
    law_p = max(int(v.name.rsplit("[", 1)[1][:-1]) for v in table if v.name.startswith(
        "ring[1].p["))
    vrs = [next(v.vr for v in table if v.name == f"ring[{i}].law") for i in range(1, n_rings + 1)]
    lines.append(f"#define VFS_FMU_LAW_P {law_p}")
    lines.append(f"static const unsigned VFS_VR_RING_LAW[VFS_FMU_RINGS] = "
                 f"{{{', '.join(map(str, vrs))}}};")
    rows = ["{" + ", ".join(str(next(v.vr for v in table if v.name == f"ring[{i}].p[{j}]"))
                            for j in range(1, law_p + 1)) + "}" for i in range(1, n_rings + 1)]
    lines.append("static const unsigned VFS_VR_RING_P[VFS_FMU_RINGS][VFS_FMU_LAW_P] = {"
                 + ", ".join(rows) + "};")
    lines += ["#endif /* VFS_FMU_TABLE */", "", "#endif", ""]
    return "\n".join(lines)


# ------------------------------------------------------------------------ modelDescription

def _units(table: list[Variable]) -> list[str]:
    used: list[str] = []
    for v in table:
        if v.type == "Real" and v.unit and v.unit not in used:
            used.append(v.unit)
    return used


def _start_text(v: Variable) -> str:
    if v.type == "Real":
        return repr(float(v.start))
    if v.type == "Integer":
        return str(int(v.start))
    if v.type == "Boolean":
        return "true" if v.start else "false"
    return str(v.start or "")


def model_description(table: list[Variable], fmi: int, tok: str, base_units: dict[str, dict],
                      description: str, experiment: tuple[float, float, float],
                      int_bounds: dict[str, tuple[int, int]]) -> bytes:
    """The native FMU's modelDescription.xml (FMI 2.0 or 3.0) for ``table``. Input timing
    (docs/fmu.md, "Step semantics"): FMI 2 declares canInterpolateInputs
    (fmi2SetRealInputDerivatives, order 1); both say with ``derivative`` which variables are the
    time derivatives of others (the slave's ``DERIVATIVES``: FMI 2 by ScalarVariable index,
    FMI 3 by value reference)."""
    derivatives = dict(load_slave_module(SLAVE).DERIVATIVES)
    by_name = {v.name: v for v in table}
    index = {v.vr: i for i, v in enumerate(table, start=1)}
    root = ET.Element("fmiModelDescription")
    root.set("fmiVersion", "2.0" if fmi == 2 else "3.0")
    root.set("modelName", MODEL)
    root.set("guid" if fmi == 2 else "instantiationToken", tok)
    root.set("description", description)
    root.set("author", "vfs-twin")
    root.set("version", about.version())
    root.set("license", "MIT")
    root.set("generationTool", f"{about.generator()} fmu_src/native_fmu.py")
    root.set("variableNamingConvention", "structured")
    cs = ET.SubElement(root, "CoSimulation", modelIdentifier=MODEL)
    cs.set("canHandleVariableCommunicationStepSize", "true")
    if fmi == 2:
        cs.set("canGetAndSetFMUstate", "true")
        cs.set("canSerializeFMUstate", "true")
        cs.set("canNotUseMemoryManagementFunctions", "true")
        cs.set("canInterpolateInputs", "true")
        cs.set("canBeInstantiatedOnlyOncePerProcess", "false")
        cs.set("needsExecutionTool", "false")
    else:
        cs.set("canGetAndSetFMUState", "true")
        cs.set("canSerializeFMUState", "true")
        cs.set("canBeInstantiatedOnlyOncePerProcess", "false")
        cs.set("needsExecutionTool", "false")
        cs.set("hasEventMode", "false")
    ud = ET.SubElement(root, "UnitDefinitions")
    for u in _units(table):
        ue = ET.SubElement(ud, "Unit", name=u)
        ET.SubElement(ue, "BaseUnit", {k: str(x) for k, x in base_units[u].items()})
    lc = ET.SubElement(root, "LogCategories")
    for name, text in (("logStatusError", "errors (always passed to the logger)"),
                       ("logAll", "all other messages")):
        ET.SubElement(lc, "Category", name=name, description=text)
    t0, t1, h = experiment
    ET.SubElement(root, "DefaultExperiment", startTime=repr(t0), stopTime=repr(t1),
                  stepSize=repr(h))
    mv = ET.SubElement(root, "ModelVariables")
    for v in table:
        attrs = {"name": v.name, "valueReference": str(v.vr), "description": v.description,
                 "causality": v.causality, "variability": v.variability}
        if v.causality == "parameter":
            attrs["initial"] = "exact"
        if fmi == 2:
            sv = ET.SubElement(mv, "ScalarVariable", attrs)
            el = ET.SubElement(sv, v.type)
        else:
            el = ET.SubElement(mv, _FMI3_TYPE[v.type], attrs)
        if v.type == "Real" and v.unit:
            el.set("unit", v.unit)
        if v.name in derivatives:
            of = by_name[derivatives[v.name]]
            el.set("derivative", str(index[of.vr] if fmi == 2 else of.vr))
        if v.type == "Integer" and v.name in int_bounds:
            lo, hi = int_bounds[v.name]
            el.set("min", str(lo))
            el.set("max", str(hi))
        if v.start is not None:
            if fmi == 3 and v.type == "String":
                ET.SubElement(el, "Start", value=_start_text(v))
            else:
                el.set("start", _start_text(v))
    if fmi == 3:  # FMI 3 needs exactly one independent variable
        ET.SubElement(mv, "Float64", name="time", valueReference=str(len(table)),
                      causality="independent", variability="continuous",
                      description="simulation time", unit="s")
    ms = ET.SubElement(root, "ModelStructure")
    outputs = [v for v in table if v.causality == "output"]
    if fmi == 2:
        o = ET.SubElement(ms, "Outputs")
        for v in outputs:
            ET.SubElement(o, "Unknown", index=str(index[v.vr]), dependencies="")
        iu = ET.SubElement(ms, "InitialUnknowns")
        for v in outputs:
            ET.SubElement(iu, "Unknown", index=str(index[v.vr]))
    else:
        for v in outputs:
            ET.SubElement(ms, "Output", valueReference=str(v.vr), dependencies="")
        for v in outputs:
            ET.SubElement(ms, "InitialUnknown", valueReference=str(v.vr))
    if "s" not in _units(table) and fmi == 3:
        raise NativeBuildError("the unit 's' of time has no definition")
    return parseString(ET.tostring(root, encoding="UTF-8")).toprettyxml(
        indent="  ", encoding="UTF-8")


# ------------------------------------------------------------------------------- compiling

def fmi_headers() -> Path:
    """fmpy's copy of the FMI 2.0 and 3.0 headers."""
    spec = importlib.util.find_spec("fmpy")
    if spec is None or not spec.origin:
        raise NativeBuildError("fmpy is not installed: its FMI headers are needed (pip install "
                               "fmpy, or the project's 'fmu' extra)")
    d = Path(spec.origin).parent / "c-code"
    if not (d / "fmi2Functions.h").exists() or not (d / "fmi3Functions.h").exists():
        raise NativeBuildError(f"no FMI headers in {d}")
    return d


def _zig() -> list[str] | None:
    if importlib.util.find_spec("ziglang") is not None:
        return [sys.executable, "-m", "ziglang", "cc"]
    z = shutil.which("zig")
    return [z, "cc"] if z else None


def compiler(target: str) -> list[str] | None:
    """The command that compiles for ``target`` here, or None."""
    if target == "x86_64-linux":
        if not sys.platform.startswith("linux"):
            return None
        cc = shutil.which("cc") or shutil.which("gcc")
        return [cc] if cc else None
    if target == "x86_64-windows":
        mingw = shutil.which("x86_64-w64-mingw32-gcc")
        if mingw:
            return [mingw]
        z = _zig()
        return [*z, "-target", "x86_64-windows-gnu"] if z else None
    z = _zig()
    if z is None:
        return None
    return [*z, "-target", "x86_64-macos" if target == "x86_64-darwin" else "aarch64-macos"]


def entry_file(gen: Path, fmi: int) -> Path:
    """``gen/vfs_fmi{fmi}_entry.c``: the plain entry points of FMI ``fmi``
    (:func:`fmu_src.fmi_entry.entry_source`), written unless it is there already."""
    path = gen / f"vfs_fmi{fmi}_entry.c"
    try:
        text = fmi_entry.entry_source(fmi, fmi_headers(), NATIVE / f"fmi{fmi}.c")
    except fmi_entry.EntryPointError as exc:
        raise NativeBuildError(str(exc)) from exc
    if not path.is_file() or path.read_text() != text:
        path.write_text(text)
    return path


def glue_sources(fmi: int, gen: Path) -> list[Path]:
    """The C sources of FMI ``fmi``'s glue: ``fmi{fmi}.c`` and its generated entry points
    (written into ``gen``)."""
    return [NATIVE / f"fmi{fmi}.c", entry_file(gen, fmi)]


def _binary_cmd(fmi: int, target: str, out: Path, gen: Path, cc: list[str], *,
                empty: bool = False) -> list[str]:
    """The command that compiles the FMU's shared library for ``target`` into ``out``."""
    srcs = [*glue_sources(fmi, gen), *CORE_SOURCES]
    flags = [*CFLAGS, "-shared", f"-I{gen}", f"-I{NATIVE}", f"-I{KERNEL}", f"-I{fmi_headers()}",
             "-DVFS_FMU_TABLE"]
    if empty:
        flags.append("-DVFS_FMU_EMPTY=1")
    if target == "x86_64-linux":
        flags += ["-fPIC", "-fvisibility=hidden", "-Wl,-z,defs"]
    elif target == "x86_64-windows":
        flags += ["-static-libgcc"] if "mingw" in cc[0] else []
    else:
        flags += ["-fvisibility=hidden"]
    return [*cc, *flags, "-o", str(out), *map(str, srcs), "-lm"]


#: progress-line names of the targets
_LABEL = {"x86_64-linux": "linux64", "x86_64-windows": "win64",
          "x86_64-darwin": "darwin x86_64", "aarch64-darwin": "darwin aarch64"}


def compiler_name(cc: list[str]) -> str:
    """``zig``, ``cc``, ``x86_64-w64-mingw32-gcc``...: the compiler of a :func:`compiler`
    command, for messages."""
    return "zig" if "cc" in cc[1:] else Path(cc[0]).name


def compile_binary(fmi: int, target: str, out: Path, gen: Path, *, empty: bool = False,
                   cc: list[str] | None = None) -> Path:
    """Compile the FMU's shared library for ``target`` into ``out``; ``gen`` holds the
    generated ``vfs_fmu_vars.h``. ``empty``: doStep computes nothing (the benchmark floor)."""
    cc = cc or compiler(target)
    if cc is None:
        raise NativeBuildError(f"no C compiler for {target}")
    cmd = _binary_cmd(fmi, target, out, gen, cc, empty=empty)
    r = subprocess.run(cmd, capture_output=True, text=True)
    if r.returncode != 0:
        raise NativeBuildError(f"compiling for {target} failed:\n{' '.join(cmd)}\n{r.stderr}")
    return out


# ------------------------------------------------------------ the cache of cross-compiled binaries

#: bump when the cache layout or what the key covers changes
_CACHE_VERSION = "vfs-twin cross cache 1"


def cache_dir() -> Path:
    """Where cross-compiled binaries are kept: ``$XDG_CACHE_HOME/vfs-twin/cross`` (default
    ``~/.cache/vfs-twin/cross``), one directory per input hash (:func:`cross_key`)."""
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "vfs-twin" / "cross"


_IDENTITY: dict[tuple[str, ...], str] = {}


def compiler_identity(cc: list[str]) -> str:
    """What identifies the compiler ``cc`` (without its target flags): zig's ``version``
    (``python -m ziglang`` / ``zig``) or the compiler's ``--version`` output."""
    base = cc[: cc.index("cc") + 1] if "cc" in cc else cc[:1]
    key = tuple(base)
    if key not in _IDENTITY:
        if base[-1] == "cc" and len(base) > 1:  # zig: "zig cc" / "python -m ziglang cc"
            cmd, name = [*base[:-1], "version"], "zig"
        else:
            cmd, name = [base[0], "--version"], Path(base[0]).name
        try:
            r = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
            out = r.stdout.strip() if r.returncode == 0 else f"unknown (status {r.returncode})"
        except (OSError, subprocess.TimeoutExpired) as exc:
            out = f"unknown ({exc})"
        _IDENTITY[key] = f"{name} {out}"
    return _IDENTITY[key]


def cross_key(fmi: int, target: str, gen: Path, cc: list[str], *, empty: bool = False
              ) -> str:
    """sha256 of what goes into one cross-compiled binary: the C sources, every header of the
    include directories (the generated ``vfs_fmu_vars.h`` too, which carries the variable
    table and the token), the compiler's identity, and the command line (flags, target) with
    the build's temporary paths replaced by names."""
    fmi_h = fmi_headers()
    dirs = {"<gen>": gen, "<native>": NATIVE, "<kernel>": KERNEL, "<fmi-headers>": fmi_h}
    cmd = _binary_cmd(fmi, target, Path("<out>"), gen, cc, empty=empty)
    named = []
    for arg in cmd:
        for name, d in dirs.items():
            arg = arg.replace(str(d), name)
        named.append(arg.replace(sys.executable, "<python>"))
    h = hashlib.sha256(_CACHE_VERSION.encode())
    h.update(f"\0{compiler_identity(cc)}\0{' '.join(named)}\0".encode())
    files = [(f"<native>/fmi{fmi}.c", NATIVE / f"fmi{fmi}.c")]
    entry = entry_file(gen, fmi)
    files.append((f"<gen>/{entry.name}", entry))
    files += [(f"<native>/{p.name}", p) for p in CORE_SOURCES if p.parent == NATIVE]
    files += [(f"<kernel>/{p.name}", p) for p in CORE_SOURCES if p.parent == KERNEL]
    for name, d in dirs.items():
        files += [(f"{name}/{p.name}", p) for p in sorted(d.glob("*.h"))]
    for name, p in files:
        data = p.read_bytes()
        h.update(f"{name}\0{len(data)}\0".encode())
        h.update(data)
    return h.hexdigest()


def cached_binary(fmi: int, target: str, out: Path, gen: Path, cc: list[str], *,
                  empty: bool = False, cache: Path | None = None) -> tuple[Path, bool]:
    """:func:`compile_binary` through the cache ``cache`` (default :func:`cache_dir`): a binary
    whose inputs (:func:`cross_key`) were compiled before is copied from there; a new one is
    compiled and stored. Returns ``out`` and whether it came from the cache."""
    root = cache or cache_dir()
    entry = root / cross_key(fmi, target, gen, cc, empty=empty)
    hit = entry / f"{MODEL}{out.suffix}"
    if hit.is_file():
        shutil.copyfile(hit, out)
        return out, True
    compile_binary(fmi, target, out, gen, empty=empty, cc=cc)
    try:  # stored atomically: a directory renamed into place, never a half-written file
        root.mkdir(parents=True, exist_ok=True)
        tmp = Path(tempfile.mkdtemp(prefix=".tmp-", dir=root))
        shutil.copyfile(out, tmp / hit.name)
        (tmp / "inputs.txt").write_text(f"fmi{fmi} {target}{' empty' if empty else ''}\n"
                                        f"{compiler_identity(cc)}\n{' '.join(cc)}\n")
        try:
            tmp.rename(entry)
        except OSError:  # another build stored it meanwhile
            shutil.rmtree(tmp, ignore_errors=True)
    except OSError as exc:  # a read-only or full cache only costs the next build time
        print(f"build.py: note: cannot store {target} in the cache {root}: {exc}",
              file=sys.stderr)
    return out, False


#: FMI platform names of the command line (build.py --platforms) -> targets
PLATFORMS = {"linux64": ("x86_64-linux",), "win64": ("x86_64-windows",),
             "darwin": ("x86_64-darwin", "aarch64-darwin")}


def targets_of(platforms: str | list[str] | tuple[str, ...]) -> tuple[str, ...]:
    """The targets of ``platforms`` (``"linux64,win64"`` or a sequence of names of
    :data:`PLATFORMS`, or ``all``)."""
    names = platforms.split(",") if isinstance(platforms, str) else list(platforms)
    names = [n.strip() for n in names if n.strip()]
    if names == ["all"]:
        names = list(PLATFORMS)
    unknown = [n for n in names if n not in PLATFORMS]
    if unknown or not names:
        raise ValueError(f"unknown platform(s) {', '.join(unknown) or '(none)'}: choose from "
                         f"{', '.join(PLATFORMS)} or all")
    return tuple(t for n in names for t in PLATFORMS[n])


@contextmanager
def step(what: str) -> Iterator[list[str]]:
    """Print ``build.py: <what> ...`` to stderr, then, on the same line, ``done in 1.2 s`` (or
    what the body appends to the yielded list instead, e.g. ``cached``; ``failed`` on an
    exception), so that a long step never looks hung."""
    print(f"build.py: {what} ...", end="", file=sys.stderr, flush=True)
    t0 = time.perf_counter()
    result: list[str] = []
    try:
        yield result
    except BaseException:
        print(" failed", file=sys.stderr, flush=True)
        raise
    took = f"done in {time.perf_counter() - t0:.1f} s"
    print(f" {' '.join(result) or took}", file=sys.stderr, flush=True)


def build_native(dest: Path, fmi: int, *, base_units: dict[str, dict], experiment: tuple,
                 int_bounds: dict[str, tuple[int, int]], targets: tuple[str, ...] | None = None,
                 empty: bool = False, model_desc: str | None = None,
                 use_cache: bool = True) -> tuple[Path, list[str]]:
    """Build ``dest`` (a .fmu) for FMI ``fmi``; returns it and the notes on skipped targets.
    ``targets``: default all of :data:`TARGETS`. linux64 is required where this runs on Linux
    (and compiled every time: it takes a second); the other targets are built where a compiler
    is found, through the cache of cross-compiled binaries (:func:`cached_binary`) unless
    ``use_cache`` is false. Each compile prints a progress line (:func:`step`)."""
    table = bearing_table()
    tok = token(table, fmi)
    desc = model_desc or (
        "Variable Friction System (VFS) sliding isolation bearing, native build (C kernel "
        "bearing_model/kernel/vfs_element.c, no Python): inputs relative slider "
        "displacement/velocity and vertical load, outputs resisting forces, normal force, "
        "friction, tangent stiffness. SI units.")
    notes: list[str] = []
    files: dict[str, bytes] = {
        "modelDescription.xml": model_description(table, fmi, tok, base_units, desc, experiment,
                                                  int_bounds)}
    with tempfile.TemporaryDirectory(prefix="vfs_native_") as td:
        gen = Path(td)
        (gen / "vfs_fmu_vars.h").write_text(c_header(table, tok))
        for target in targets or tuple(TARGETS):
            plat2, plat3, ext = TARGETS[target]
            plat = plat2 if fmi == 2 else plat3
            if plat is None:
                continue
            cc = compiler(target)
            if cc is None:
                notes.append(f"{target}: no compiler found, not built")
                continue
            out = gen / f"{target}{ext}"
            cross = target != "x86_64-linux"
            what = (f"{'cross-' if cross else ''}compiling native fmi{fmi}"
                    f"{' empty' if empty else ''} {_LABEL[target]} ({compiler_name(cc)})")
            try:
                with step(what) as result:
                    if cross and use_cache:
                        if cached_binary(fmi, target, out, gen, cc, empty=empty)[1]:
                            result.append("cached")
                    else:
                        compile_binary(fmi, target, out, gen, empty=empty, cc=cc)
            except NativeBuildError as exc:
                if target == "x86_64-linux":
                    raise
                notes.append(f"{target}: {str(exc).splitlines()[0]}")
                continue
            files[f"binaries/{plat}/{MODEL}{ext}"] = out.read_bytes()
    if not any(k.startswith("binaries/") for k in files):
        raise NativeBuildError("no binary could be built (no C compiler)")
    files.update(documentation(files["modelDescription.xml"], native=True))
    dest.parent.mkdir(parents=True, exist_ok=True)
    tmp = dest.with_suffix(".tmp")
    with zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as z:
        for name, data in files.items():
            z.writestr(name, data)
        z.writestr("resources/", b"")
    tmp.replace(dest)
    return dest, notes


def compile_host(out: Path, target: str = "x86_64-linux") -> Path:
    """Compile the project's C host (fmu_src/native/host.c) for ``target`` into ``out``."""
    cc = compiler(target)
    if cc is None:
        raise NativeBuildError(f"no C compiler for {target}")
    table = bearing_table()
    with tempfile.TemporaryDirectory(prefix="vfs_host_") as td:
        (Path(td) / "vfs_fmu_vars.h").write_text(c_header(table, token(table, 2)))
        libs = ["-ldl", "-lm", "-lpthread"] if target == "x86_64-linux" else ["-lm"]
        static = ["-static"] if target == "x86_64-windows" and "mingw" in cc[0] else []
        cmd = [*cc, "-std=c99", "-O2", f"-I{td}", f"-I{fmi_headers()}", "-o", str(out),
               str(NATIVE / "host.c"), *static, *libs]
        if target == "x86_64-linux":
            cmd.insert(1, "-D_POSIX_C_SOURCE=200809L")
        r = subprocess.run(cmd, capture_output=True, text=True)
    if r.returncode != 0:
        raise NativeBuildError(f"compiling the host failed:\n{' '.join(cmd)}\n{r.stderr}")
    return out
