"""SSP (System Structure and Parameterization 1.0) systems: read an ``.ssp`` archive or a bare
``.ssd`` into the components and connections of :func:`fmu_src.system.run_system`, and write
one (``dist/VFSBuilding.ssp``, the ecos test's system).

What is read: one ``ssd:System`` of ``ssd:Component`` elements (``source``: an FMU path, relative
to the ``.ssd``'s folder; in an ``.ssp`` that is the archive's root, ``resources/X.fmu``), their
``ssd:Connector`` units (``<ssc:Real unit="m"/>``, over the FMU's own), ``ssd:Connection``
between component connectors, parameter values bound to a component (``ssd:ParameterBinding``
inline ``ssv:ParameterSet`` or ``source="X.ssv"``, with its ``prefix``), and the system's
``ssd:DefaultExperiment``. Not supported (refused with :class:`SspError`): nested systems,
connections to the system's own connectors, parameter mappings (``ssm``), signal
dictionaries. Unit conversions are not made: a connection between different units is refused
(by the master, naming both ends).
"""

from __future__ import annotations

import shutil
import tempfile
import zipfile
from collections.abc import Callable, Iterator, Mapping, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import Any, NamedTuple
from xml.etree import ElementTree as ET
from xml.sax.saxutils import quoteattr

from fmu_src.system import Component, Connection

NS = {"ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
      "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
      "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues"}
_XMLNS = " ".join(f'xmlns:{k}="{v}"' for k, v in NS.items())
#: the SSV value elements and how their ``value`` attribute reads
_VALUE_KINDS: dict[str, Callable[[str], Any]] = {
    "Real": float, "Float64": float, "Float32": float, "Integer": int, "Int32": int,
    "Int64": int, "Enumeration": str, "String": str,
    "Boolean": lambda s: s.strip().lower() in ("true", "1")}


class SspError(ValueError):
    """The SSP file cannot be read, or uses what this reader does not support."""


class System(NamedTuple):
    """An SSP system ready for :func:`~fmu_src.system.run_system`."""

    name: str
    components: list[Component]
    connections: list[Connection]
    #: (component, connector) -> the unit the SSD declares for it
    units: dict[tuple[str, str], str]
    #: the SSD's DefaultExperiment (None where it gives none)
    start: float | None
    stop: float | None


def _tag(e: ET.Element) -> str:
    return e.tag.rsplit("}", 1)[-1]


def _children(e: ET.Element | None, name: str) -> list[ET.Element]:
    return [] if e is None else [c for c in e if _tag(c) == name]


def _child(e: ET.Element | None, name: str) -> ET.Element | None:
    found = _children(e, name)
    return found[0] if found else None


@contextmanager
def open_system(path: str | Path) -> Iterator[System]:
    """The system of an ``.ssp`` (extracted into a temporary folder, removed afterwards) or an
    ``.ssd`` (its FMUs relative to its folder)."""
    path = Path(path)
    if path.suffix.lower() == ".ssp":
        tmp = Path(tempfile.mkdtemp(prefix="vfs_ssp_"))
        try:
            try:
                with zipfile.ZipFile(path) as z:
                    for n in z.namelist():
                        if n.startswith("/") or ".." in Path(n).parts:
                            raise SspError(f"{path}: unsafe member name {n!r}")
                    z.extractall(tmp)
            except zipfile.BadZipFile:
                raise SspError(f"{path}: not an SSP archive (no zip)") from None
            ssd = tmp / "SystemStructure.ssd"
            if not ssd.is_file():
                raise SspError(f"{path}: no SystemStructure.ssd in the archive")
            yield read_ssd(ssd, label=str(path))
        finally:
            shutil.rmtree(tmp, ignore_errors=True)
    else:
        yield read_ssd(path)


def _parameters(binding: ET.Element, folder: Path, where: str) -> dict[str, Any]:
    src = binding.get("source")
    if src:
        f = folder / src
        try:
            root = ET.parse(f).getroot()
        except (OSError, ET.ParseError) as exc:
            raise SspError(f"{where}: parameter values {src}: {exc}") from None
        sets = [root] if _tag(root) == "ParameterSet" else list(root.iter())
    else:
        sets = list(binding.iter())
    prefix = binding.get("prefix", "")
    out: dict[str, Any] = {}
    for ps in sets:
        if _tag(ps) != "ParameterSet":
            continue
        for p in _children(_child(ps, "Parameters"), "Parameter"):
            name = p.get("name", "")
            if prefix and name.startswith(prefix):
                name = name[len(prefix):]
            for v in p:
                kind = _tag(v)
                if kind in _VALUE_KINDS and v.get("value") is not None:
                    try:
                        out[name] = _VALUE_KINDS[kind](v.get("value", ""))
                    except ValueError:
                        raise SspError(f"{where}: parameter {name}: {v.get('value')!r} is not "
                                       f"a {kind}") from None
    return out


def read_ssd(path: str | Path, label: str | None = None) -> System:
    """Parse a SystemStructure.ssd (see the module docstring)."""
    path = Path(path)
    where = label or str(path)
    try:
        root = ET.parse(path).getroot()
    except (OSError, ET.ParseError) as exc:
        raise SspError(f"{where}: {exc}") from None
    if _tag(root) != "SystemStructureDescription":
        raise SspError(f"{where}: not a SystemStructureDescription (root <{_tag(root)}>)")
    system = _child(root, "System")
    if system is None:
        raise SspError(f"{where}: no <ssd:System>")
    elements = _child(system, "Elements")
    comps: list[Component] = []
    units: dict[tuple[str, str], str] = {}
    for e in [] if elements is None else list(elements):
        kind = _tag(e)
        if kind == "System":
            raise SspError(f"{where}: nested system {e.get('name')!r} is not supported")
        if kind != "Component":
            continue
        name, source = e.get("name"), e.get("source")
        if not name or not source:
            raise SspError(f"{where}: a component without name or source")
        if source.startswith("file:"):
            source = source[5:].lstrip("/") if source.startswith("file:///") is False else \
                source[7:]
        fmu = Path(source) if Path(source).is_absolute() else path.parent / source
        for c in _children(_child(e, "Connectors"), "Connector"):
            for t in c:
                if t.get("unit"):
                    units[(name, c.get("name", ""))] = t.get("unit", "")
        params: dict[str, Any] = {}
        for b in _children(_child(e, "ParameterBindings"), "ParameterBinding"):
            params.update(_parameters(b, path.parent, f"{where}: component {name}"))
        comps.append(Component(name, str(fmu), params))
    if not comps:
        raise SspError(f"{where}: the system has no components")
    conns = []
    for x in _children(_child(system, "Connections"), "Connection"):
        src, dst = x.get("startElement"), x.get("endElement")
        if not src or not dst:
            raise SspError(f"{where}: connection {x.get('startConnector')} -> "
                           f"{x.get('endConnector')}: connections to the system's own "
                           "connectors are not supported")
        conns.append(Connection(src, x.get("startConnector", ""), dst,
                                x.get("endConnector", "")))
    ex = _child(root, "DefaultExperiment")
    start = float(ex.get("startTime", "nan")) if ex is not None and ex.get("startTime") else None
    stop = float(ex.get("stopTime", "nan")) if ex is not None and ex.get("stopTime") else None
    return System(system.get("name", path.stem), comps, conns, units, start, stop)


def _value(name: str, v: Any) -> str:
    if isinstance(v, bool):
        kind, text = "Boolean", "true" if v else "false"
    elif isinstance(v, int):
        kind, text = "Integer", str(v)
    elif isinstance(v, float):
        kind, text = "Real", repr(v)
    else:
        kind, text = "String", str(v)
    return f'<ssv:Parameter name={quoteattr(name)}><ssv:{kind} value={quoteattr(text)}/>' \
        "</ssv:Parameter>"


def write_ssp(out: str | Path, components: Sequence[Component],
              connections: Sequence[Connection], *, name: str = "system",
              stop_time: float | None = None) -> Path:
    """An SSP archive: SystemStructure.ssd plus each component's FMU as ``resources/NAME.fmu``
    (NAME the FMU file's), its parameters bound as the inline parameter set ``init``
    (ecos's ``parameter_set="init"``), a connector per connected variable (kind from the
    FMU's causality) and the connections. ``stop_time``: the DefaultExperiment's."""
    from fmpy import read_model_description

    sources: dict[str, Path] = {}
    comps_xml = []
    for c in components:
        fmu = Path(c.source)
        if sources.setdefault(fmu.name, fmu) != fmu:
            raise ValueError(f"two different FMUs named {fmu.name}")
        md = read_model_description(str(fmu))
        causality = {v.name: v.causality for v in md.modelVariables}
        used = [x.start_var for x in connections if x.start == c.name] + [
            x.end_var for x in connections if x.end == c.name]
        conn = "".join(
            f'<ssd:Connector name={quoteattr(v)} kind="{causality.get(v, "output")}">'
            "<ssc:Real/></ssd:Connector>" for v in dict.fromkeys(used))
        binding = ""
        if c.params:
            ps = "".join(_value(k, v) for k, v in c.params.items())
            binding = ("<ssd:ParameterBindings><ssd:ParameterBinding><ssd:ParameterValues>"
                       f'<ssv:ParameterSet version="1.0" name="init"><ssv:Parameters>{ps}'
                       "</ssv:Parameters></ssv:ParameterSet></ssd:ParameterValues>"
                       "</ssd:ParameterBinding></ssd:ParameterBindings>")
        comps_xml.append(f'<ssd:Component name={quoteattr(c.name)} '
                         f'source={quoteattr("resources/" + fmu.name)}>'
                         f"<ssd:Connectors>{conn}</ssd:Connectors>{binding}</ssd:Component>")
    conns = "".join(
        f"<ssd:Connection startElement={quoteattr(x.start)} "
        f"startConnector={quoteattr(x.start_var)} endElement={quoteattr(x.end)} "
        f"endConnector={quoteattr(x.end_var)}/>" for x in connections)
    experiment = (f'<ssd:DefaultExperiment startTime="0.0" stopTime="{stop_time!r}"/>'
                  if stop_time is not None else "")
    ssd = (f'<?xml version="1.0" encoding="UTF-8"?><ssd:SystemStructureDescription {_XMLNS} '
           f'version="1.0" name={quoteattr(name)}><ssd:System name={quoteattr(name)}>'
           f"<ssd:Elements>{''.join(comps_xml)}</ssd:Elements>"
           f"<ssd:Connections>{conns}</ssd:Connections></ssd:System>{experiment}"
           "</ssd:SystemStructureDescription>")
    out = Path(out)
    with zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED) as z:
        z.writestr("SystemStructure.ssd", ssd)
        for fname, fmu in sources.items():
            z.write(fmu, f"resources/{fname}")
    return out


def params_of(components: Sequence[Component]) -> Mapping[str, Mapping[str, Any]]:
    """{component: its parameters} (what ecos's parameter set ``init`` holds)."""
    return {c.name: c.params for c in components}
