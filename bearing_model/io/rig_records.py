"""The rig log's typed records: one dataclass per topic's message, each generating its topic's
JSON schema (``docs/rig-log-format.md``); :mod:`bearing_model.io.rig_log` owns the topics and
builds ``SCHEMAS`` from :data:`RECORDS`.

A record's fields are its message's fields, in the schema's order. The schema of a field comes
from its type and its ``metadata`` (:func:`num`, :func:`meta`): ``int`` -> ``integer``,
``float`` -> ``number``, ``str`` -> ``string``, a :class:`~enum.StrEnum` -> ``string`` with the
``enum`` of its values, ``dict`` -> ``object``, ``list[float]`` -> ``array`` of ``number``; a
``nullable`` number is ``["number", "null"]`` (a value that can be lost: NaN, written as
``null``). The unit leads the ``description`` (``"[m] measured displacement x"``): only JSON
Schema 2020-12 keywords, as ajv's strict mode requires (:meth:`Record.units` gives them back).
A field without a default is required; an optional one (default ``None``) is left out of the
message when it is ``None``. Units SI.
"""

from __future__ import annotations

import enum
import types
import typing
from dataclasses import MISSING, dataclass, field, fields
from typing import Any, ClassVar

from .rig_codes import Level, Mode

JSON_SCHEMA_DIALECT = "https://json-schema.org/draft/2020-12/schema"
_SEQ_DESC = "control tick number, 0-based, unwrapped"


def meta(desc: str | None = None, unit: str | None = None, default: Any = MISSING,
         nullable: bool = False) -> Any:
    """A record field with its ``unit`` and ``description`` (either may be absent);
    ``nullable``: its value may be lost (NaN, ``null`` in the message)."""
    md: dict[str, Any] = {k: v for k, v in (("unit", unit), ("description", desc))
                          if v is not None}
    if nullable:
        md["nullable"] = True
    return field(default=default, metadata=md)


def num(unit: str, desc: str, default: Any = MISSING, nullable: bool = False) -> Any:
    """A ``number`` field [``unit``] (required unless a ``default`` is given)."""
    return meta(desc, unit, default, nullable)


_SCALARS = {int: "integer", float: "number", str: "string", dict: "object"}


def _property(tp: Any, md: typing.Mapping[str, Any], where: str) -> dict[str, Any]:
    """The JSON schema of one field of type ``tp`` (``X | None`` as ``X``)."""
    args = [a for a in typing.get_args(tp) if a is not type(None)]
    if typing.get_origin(tp) in (typing.Union, types.UnionType):
        tp = args[0]
    origin = typing.get_origin(tp) or tp
    prop: dict[str, Any]
    if isinstance(origin, type) and issubclass(origin, enum.StrEnum):
        prop = {"type": "string", "enum": [m.value for m in origin]}
    elif isinstance(origin, type) and issubclass(origin, enum.IntEnum | enum.IntFlag):
        prop = {"type": "integer"}
    elif origin is list:
        (item,) = typing.get_args(tp)
        prop = {"type": "array", "items": {"type": _SCALARS[item]}}
    elif origin in _SCALARS:
        prop = {"type": _SCALARS[origin]}
    else:  # pragma: no cover - a record defined with an unsupported type
        raise TypeError(f"{where}: no JSON schema type for {tp!r}")
    if md.get("nullable"):
        prop["type"] = [prop["type"], "null"]
    unit, desc = md.get("unit"), md.get("description")
    text = " ".join(x for x in (f"[{unit}]" if unit else None, desc) if x)
    if md.get("nullable"):
        text += "; null: lost (no measurement at this step)"
    if text:
        prop["description"] = text
    return prop


def _plain_type(tp: Any) -> str | None:
    """``"str"`` / ``"int"`` for a :class:`~enum.StrEnum` / int-enum field type (``X | None`` as
    ``X``), else None."""
    args = [a for a in typing.get_args(tp) if a is not type(None)]
    if typing.get_origin(tp) in (typing.Union, types.UnionType):
        tp = args[0]
    if isinstance(tp, type) and issubclass(tp, enum.StrEnum):
        return "str"
    if isinstance(tp, type) and issubclass(tp, enum.IntEnum | enum.IntFlag):
        return "int"
    return None


class Record:
    """Base of the log records: :meth:`schema` (generated) and :meth:`to_message`."""

    #: the schema's ``title`` (the MCAP schema name)
    TITLE: ClassVar[str]
    _OPTIONAL: ClassVar[tuple[str, ...]]

    def __init_subclass__(cls, *, title: str = "", **kw: Any) -> None:
        super().__init_subclass__(**kw)
        cls.TITLE = title

    @classmethod
    def units(cls) -> dict[str, str]:
        """The SI unit of each field that has one (the schema writes it in the description)."""
        return {f.name: f.metadata["unit"] for f in fields(cls)  # type: ignore[arg-type]
                if "unit" in f.metadata}

    @classmethod
    def schema(cls) -> dict[str, Any]:
        """The JSON schema of the record's message (``jsonschema`` encoding)."""
        hints = typing.get_type_hints(cls)
        props = {f.name: _property(hints[f.name], f.metadata, f"{cls.TITLE}.{f.name}")
                 for f in fields(cls)}  # type: ignore[arg-type]
        required = [f.name for f in fields(cls)  # type: ignore[arg-type]
                    if f.default is MISSING and f.default_factory is MISSING]
        return {"$schema": JSON_SCHEMA_DIALECT, "title": cls.TITLE, "type": "object",
                "properties": props, "required": required}

    def to_message(self) -> dict[str, Any]:
        """The message as the log stores it (JSON-ready; optional fields that are ``None``
        left out, enum members as their plain ``str`` / ``int`` values). A fresh dict. (Each
        record class has its own, unrolled: :func:`_record`.)"""
        d = self.__dict__.copy()
        for k in self._OPTIONAL:
            if d[k] is None:
                del d[k]
        hints = typing.get_type_hints(type(self))
        for k, v in d.items():
            plain = _plain_type(hints[k])
            if plain is not None:
                d[k] = str(v) if plain == "str" else int(v)
        return d


def _record(cls: type[Record]) -> type[Record]:
    """Finish a record class: its optional fields (default ``None``) and its
    :meth:`~Record.to_message` with one test per optional field (the control loop builds up to
    three records per tick at 2 kHz: a loop over the names costs a third more)."""
    cls._OPTIONAL = tuple(f.name for f in fields(cls)  # type: ignore[arg-type]
                          if f.default is None)
    body = "".join(f"    if d[{k!r}] is None:\n        del d[{k!r}]\n" for k in cls._OPTIONAL)
    # an enum field as its plain value (str / int: the same JSON; pickling an enum member for
    # the log's writer costs three times a plain value's)
    hints = typing.get_type_hints(cls)
    for f in fields(cls):  # type: ignore[arg-type]
        plain = _plain_type(hints[f.name])
        if plain is not None:
            conv = f"{plain}(d[{f.name!r}])"
            body += (f"    d[{f.name!r}] = {conv}\n" if f.name not in cls._OPTIONAL else
                     f"    if {f.name!r} in d:\n        d[{f.name!r}] = {conv}\n")
    ns: dict[str, Any] = {}
    exec(f"def to_message(self):\n    d = self.__dict__.copy()\n{body}    return d\n", ns)
    ns["to_message"].__doc__ = Record.to_message.__doc__
    ns["to_message"].__qualname__ = f"{cls.__qualname__}.to_message"
    cls.to_message = ns["to_message"]  # type: ignore[method-assign]
    return cls


@_record
@dataclass(kw_only=True)
class Setpoint(Record, title="vfs_rig.Setpoint"):
    """``/rig/setpoint``: one commanded sample per control tick."""

    seq: int = meta(_SEQ_DESC)
    t: float = num("s", "protocol time")
    ux: float = num("m", "commanded displacement x")
    uy: float = num("m", "commanded displacement y")
    W: float = num("N", "commanded vertical load, compression positive")
    mode: Mode = meta()
    cycle: int = meta("protocol cycle, 0 in ramps/rests")


@_record
@dataclass(kw_only=True)
class Measurement(Record, title="vfs_rig.Measurement"):
    """``/rig/measurement``: the rig's answer to setpoint ``seq``."""

    seq: int = meta(_SEQ_DESC)
    t: float = num("s", "protocol time of the answered setpoint")
    ux: float = num("m", "measured displacement x")
    uy: float = num("m", "measured displacement y")
    vx: float = num("m/s", "measured velocity x")
    vy: float = num("m/s", "measured velocity y")
    W: float = num("N", "measured vertical load, compression positive")
    Fx: float = num("N", "measured horizontal force x (includes rig effects)")
    Fy: float = num("N", "measured horizontal force y (includes rig effects)")
    temperature: float | None = num("degC", "specimen temperature", None)
    status: int | None = meta("rig status bits", default=None)
    rtt: float | None = num("s", "setpoint-to-measurement round trip", None)
    t_rig: float | None = num("s", "the rig's clock at the sample, since RUN (the sample time)",
                              None)
    underruns: int | None = meta("cumulative ticks the rig had no setpoint for", default=None)


@_record
@dataclass(kw_only=True)
class Prediction(Record, title="vfs_rig.Prediction"):
    """``/twin/prediction``: the twin's bearing force at measurement ``seq``."""

    seq: int = meta(_SEQ_DESC)
    Fx: float = num("N", "predicted bearing force x")
    Fy: float = num("N", "predicted bearing force y")
    N: float = num("N", "predicted normal force")
    mu: float = num("1", "mobilised friction coefficient")
    r: float | None = num("m", "radial displacement", None)
    Fx_total: float | None = num("N", "prediction plus rig effects x", None)
    Fy_total: float | None = num("N", "prediction plus rig effects y", None)


@_record
@dataclass(kw_only=True)
class Event(Record, title="vfs_rig.Event"):
    """``/bridge/event``: something the bridge noticed at tick ``seq``."""

    seq: int = meta()
    kind: str = meta()
    level: Level = meta()
    message: str = meta()
    data: dict[str, Any] | None = meta(default=None)


def _energy(k: str) -> Any:
    return num("J", f"energy {k[2:]} (docs/hybrid.md)", None)


@_record
@dataclass(kw_only=True)
class HybridState(Record, title="vfs_rig.HybridState"):
    """``/hybrid/state``: a hybrid test's integrator state per step (docs/hybrid.md)."""

    seq: int = meta(_SEQ_DESC)
    t: float = num("s", "the record's time of this step (rig time / time scale)")
    ag: float = num("m/s^2", "ground acceleration x")
    u_floors: list[float] | None = num(
        "m", "displacements relative to the ground, levels 0 (isolation slab) .. roof", None)
    ux_target: float = num("m", "the integrator's isolator displacement of this step")
    ux_command: float = num("m", "the setpoint the rig played at this tick")
    ux_measured: float | None = num("m", "measured platen displacement", None, nullable=True)
    Fx_measured: float = num("N", "measured force less the rig's known effects (one bearing)",
                             nullable=True)
    Fx_used: float = num("N", "the bearing force entering the integrator (after compensation)")
    Fx_predicted: float | None = num("N", "the twin's force at the measured kinematics", None,
                                     nullable=True)
    divergence: float | None = num("N", "running mean of |Fx_measured - Fx_predicted|", None)
    E_input: float | None = _energy("E_input")
    E_kinetic: float | None = _energy("E_kinetic")
    E_damping: float | None = _energy("E_damping")
    E_strain: float | None = _energy("E_strain")
    E_bearing: float | None = _energy("E_bearing")
    E_residual: float | None = _energy("E_residual")
    E_error: float | None = _energy("E_error")


#: The record class of each topic's message, by the topics' order in the format.
RECORDS: tuple[type[Record], ...] = (Setpoint, Measurement, Prediction, Event, HybridState)

__all__ = ["Event", "HybridState", "JSON_SCHEMA_DIALECT", "Measurement", "Prediction",
           "RECORDS", "Record", "Setpoint"]
