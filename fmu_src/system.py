"""The general fmpy co-simulation master: any number of FMI 2.0 / FMI 3.0 co-simulation FMUs,
connected output to input (:func:`run_system`); ``vfs cosim SYSTEM.ssp`` runs it on an SSP
system (:mod:`fmu_src.ssp`), and :func:`fmu_src.master.cosimulate` is its bearing + structure
case. Imports nothing of this project (only fmpy and numpy), so an interpreter without the
checkout's packages can run it.

Order. Gauss-Seidel and iterated step the components in a topological order of the
connections (ties and cycles broken by the order they are given in). An input whose source
comes later in that order (or is the component itself) is a *torn* input.

Input timing and the coupling schemes (``jacobi``, ``gauss-seidel``, ``iterated`` with
rollback): docs/fmu.md, "The fmpy master".

FMI state machine (FMI 2.0 sec. 4.2.4, FMI 3.0 sec. 4.2): each :class:`Unit` knows its state.
It is terminated only from step mode (not after a failed initialization, not after an error
status) and always freed, on every path; after ``fmi2Fatal`` / ``fmi3Fatal`` no function of it
is called. A step that returns Discard with ``fmi2Terminated`` (FMI 2) or ``terminateSimulation``
(FMI 3) ends the whole system at that time (the last row at its last successful time, as
``fmpy.simulate_fmu`` does); a Discard without it is an error.
"""

from __future__ import annotations

import math
import shutil
from collections.abc import Callable, Mapping, Sequence
from typing import Any, NamedTuple

import numpy as np

from fmu_src.steps import time_grid

SCHEMES = ("jacobi", "gauss-seidel", "iterated")
#: FMI status codes (the same numbers in FMI 2.0 and 3.0)
DISCARD, ERROR, FATAL = 2, 3, 4
#: FMI types whose values are floating point (the ones a predictor extrapolates)
FLOAT_TYPES = frozenset(("Real", "Float64", "Float32"))
#: types a master records and connects (FMI 3 Binary and Clock, and Strings, are neither)
NUMERIC_TYPES = FLOAT_TYPES | {"Integer", "Enumeration", "Boolean", "Int8", "UInt8", "Int16",
                               "UInt16", "Int32", "UInt32", "Int64", "UInt64"}


def slope_to(a: float, b: float, h: float) -> float:
    """The slope [unit/s] from ``a`` (at t) to ``b`` (at t + h [s]) whose linear extrapolation
    ``a + h * slope``, as an FMU computes the input at the step's end, is ``b`` to the last bit
    where a slope near ``(b - a) / h`` gives it (so a master that knows the end value passes the
    end value, not its rounding). Adjusted by at most a few ulps of the quotient."""
    d = (b - a) / h
    for _ in range(8):
        e = a + h * d
        if e == b or not math.isfinite(e):
            break
        d = math.nextafter(d, math.inf if e < b else -math.inf)
    return d if a + h * d == b else (b - a) / h


class CoSimError(RuntimeError):
    """An FMU returned an error status during the co-simulation. (This module runs in an
    interpreter with fmpy and numpy only, without bearing_model: hence no VFSError base.)"""


def make_callbacks(sink: list[str], level: int = 3) -> Any:
    """fmi2CallbackFunctions whose logger appends messages with status >= ``level`` (default
    fmi2Error) to ``sink``, through fmpy's C proxy that formats the variadic message."""
    from ctypes import byref

    from fmpy import calloc, free
    from fmpy.fmi2 import (
        fmi2CallbackAllocateMemoryTYPE,
        fmi2CallbackFreeMemoryTYPE,
        fmi2CallbackFunctions,
        fmi2CallbackLoggerTYPE,
    )
    from fmpy.logging import addLoggerProxy

    def logger(_env: Any, inst: bytes, status: int, cat: bytes, msg: bytes) -> None:
        if status >= level:
            sink.append(f"{(inst or b'').decode()}: {(msg or b'').decode(errors='replace')}")

    cb = fmi2CallbackFunctions()
    cb.logger = fmi2CallbackLoggerTYPE(logger)
    cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
    cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
    addLoggerProxy(byref(cb))
    return cb


def coerce(var: Any, value: Any) -> Any:
    """``value`` (a command-line text or a typed SSV value) as a value of the FMU variable
    ``var``'s type; ValueError when it is not one."""
    t = var.type
    if t in FLOAT_TYPES:
        return float(value)
    if t == "Boolean":
        if isinstance(value, str):
            v = value.strip().lower()
            if v in ("true", "1"):
                return True
            if v in ("false", "0"):
                return False
            raise ValueError(f"{value!r} is not a Boolean (true, false, 1 or 0)")
        return bool(value)
    if t == "String":
        return str(value)
    if t in NUMERIC_TYPES:
        if isinstance(value, str):
            return int(value.strip())
        if float(value) != int(value):
            raise ValueError(f"{value!r} is not an integer")
        return int(value)
    raise ValueError(f"a {t} variable cannot be set")


def unit_of(var: Any) -> str | None:
    """The unit a modelDescription declares for ``var`` (its own or its type's), or None."""
    u = getattr(var, "unit", None)
    if u is None and getattr(var, "declaredType", None) is not None:
        u = getattr(var.declaredType, "unit", None)
    return u or None


def is_output(var: Any) -> bool:
    """An output a master records: causality output, of a numeric or Boolean type."""
    return var.causality == "output" and var.type in NUMERIC_TYPES


class Unit:
    """One FMU instance (FMI 2.0 or 3.0 co-simulation) driven through fmpy, with its place in
    the FMI state machine (``state``: instantiated, init, step, error, fatal, freed)."""

    def __init__(self, path: str, name: str, log: list[str] | None = None) -> None:
        from fmpy import extract, read_model_description

        self.path = str(path)
        self.name = name
        self.log = log if log is not None else []
        try:
            self.md = read_model_description(self.path)
        except Exception as exc:  # noqa: BLE001 - fmpy raises bare Exceptions
            raise CoSimError(f"{name}: cannot read {self.path}: {exc}") from None
        cs = self.md.coSimulation
        if cs is None:
            raise CoSimError(f"{name}: {self.path} has no co-simulation interface")
        self.vars = {v.name: v for v in self.md.modelVariables}
        self.fmi3 = self.md.fmiVersion.startswith("3")
        #: the FMU takes fmi2SetRealInputDerivatives (canInterpolateInputs; FMI 3 has none)
        self.interpolates = bool(not self.fmi3 and cs.canInterpolateInputs)
        self.can_rollback = bool(cs.canGetAndSetFMUstate)
        self.variable_step = bool(cs.canHandleVariableCommunicationStepSize)
        self.state = "new"
        self._experiment: tuple[float | None, float, float | None] = (None, 0.0, None)
        self.dir = extract(self.path)
        try:
            if self.fmi3:
                from fmpy.fmi3 import FMU3Slave

                self.fmu: Any = FMU3Slave(guid=self.md.guid, unzipDirectory=self.dir,
                                          modelIdentifier=cs.modelIdentifier, instanceName=name)
            else:
                from fmpy.fmi2 import FMU2Slave

                self.fmu = FMU2Slave(guid=self.md.guid, unzipDirectory=self.dir,
                                     modelIdentifier=cs.modelIdentifier, instanceName=name)
        except Exception as exc:  # noqa: BLE001 - a missing binary is a bare Exception
            shutil.rmtree(self.dir, ignore_errors=True)
            raise CoSimError(f"{name}: cannot load {self.path}: {exc}") from None
        try:
            if self.fmi3:
                self.fmu.instantiate(loggingOn=False, logMessage=self._log3)
            else:
                self.callbacks = make_callbacks(self.log)
                self.fmu.instantiate(loggingOn=False, callbacks=self.callbacks)
        except Exception as exc:  # noqa: BLE001
            self.fmu.freeLibrary()
            shutil.rmtree(self.dir, ignore_errors=True)
            raise CoSimError(f"{name}: instantiation failed: {exc}{self._messages()}") from None
        self.state = "instantiated"

    def _log3(self, _env: Any, status: int, _category: bytes, message: bytes) -> None:
        if status >= ERROR:
            self.log.append(f"{self.name}: {(message or b'').decode(errors='replace')}")

    def _messages(self) -> str:
        mine = [m for m in self.log if m.startswith(self.name + ":")] or self.log
        return (": " + " | ".join(mine)).replace("\n", " ") if mine else ""

    @property
    def stepping(self) -> bool:
        """Initialization ended: terminate is allowed."""
        return self.state == "step"

    def call(self, what: str, fn: Callable[..., Any], *args: Any, **kw: Any) -> Any:
        """``fn(*args)``; an error status moves the unit to ``error`` (``fatal``) and raises
        CoSimError naming the unit, ``what`` and the FMU's logged messages."""
        from fmpy.fmi1 import FMICallException

        try:
            return fn(*args, **kw)
        except FMICallException as exc:
            if exc.status >= FATAL:
                self.state = "fatal"
            elif exc.status >= ERROR:
                self.state = "error"
            raise CoSimError(f"{self.name}: {what}: {exc}{self._messages()}") from None

    def setup(self, start: float, stop: float | None, tolerance: float | None = None) -> None:
        """The experiment (fmi2SetupExperiment now; FMI 3 at fmi3EnterInitializationMode)."""
        self._experiment = (tolerance, start, stop)
        if not self.fmi3:
            self.call("setup", self.fmu.setupExperiment, tolerance=tolerance, startTime=start,
                      stopTime=stop)

    def enter_init(self) -> None:
        tol, start, stop = self._experiment
        if self.fmi3:
            self.call("initialization", self.fmu.enterInitializationMode, tolerance=tol,
                      startTime=start, stopTime=stop)
        else:
            self.call("initialization", self.fmu.enterInitializationMode)
        self.state = "init"

    def exit_init(self) -> None:
        """Exit initialization mode (raises CoSimError on an error)."""
        self.call("initialization", self.fmu.exitInitializationMode)
        self.state = "step"

    def vr(self, names: Sequence[str]) -> list[int]:
        return [self.vars[n].valueReference for n in names]

    def set_towards(self, vrs: list[int], now: Sequence[float], end: Sequence[float],
                    h: float) -> None:
        """Real inputs for the step [t, t + h] whose values at t (``now``) and at t + h
        (``end``) the master knows: ``now`` with the slope ``(end - now) / h`` when the FMU
        interpolates its inputs, else ``end`` (the value the step should use)."""
        if self.interpolates:
            self.fmu.setReal(vrs, list(now))
            self.fmu.setRealInputDerivatives(
                vrs, [1] * len(vrs), [slope_to(a, b, h) for a, b in zip(now, end, strict=True)])
        else:
            self.fmu.setReal(vrs, list(end))

    def set_params(self, params: Mapping[str, Any]) -> None:
        """Set parameters and start values by name (KeyError for an unknown name)."""
        for k, v in params.items():
            var = self.vars.get(k)
            if var is None:
                raise KeyError(f"{self.path}: no variable '{k}'")
            Port(self, [k]).set([coerce(var, v)], f"setting {k} = {v!r}")

    def step(self, t: float, h: float) -> float | None:
        """doStep(t, h): None, or the time up to which the FMU computed when it asks to end
        the simulation (FMI 2 Discard + fmi2Terminated, FMI 3 terminateSimulation)."""
        from fmpy.fmi1 import FMICallException

        what = f"step at t = {t:.9g} s"
        if self.fmi3:
            _event, terminate, early, last = self.call(what, self.fmu.doStep, t, h)
            if terminate:
                return float(last) if early and last < t + h else t + h
            return None
        try:
            self.fmu.doStep(t, h)
            return None
        except FMICallException as exc:
            if exc.status != DISCARD:
                self.call(what, _raise, exc)
            from fmpy.fmi2 import fmi2LastSuccessfulTime, fmi2Terminated

            if self.call(what, self.fmu.getBooleanStatus, fmi2Terminated):
                return float(self.call(what, self.fmu.getRealStatus, fmi2LastSuccessfulTime))
            raise CoSimError(f"{self.name}: {what}: the FMU discarded the step and does not "
                             f"ask to terminate{self._messages()}") from None

    def get_state(self) -> Any:
        get = self.fmu.getFMUState if self.fmi3 else self.fmu.getFMUstate
        return self.call("get FMU state", get)

    def set_state(self, state: Any) -> None:
        put = self.fmu.setFMUState if self.fmi3 else self.fmu.setFMUstate
        self.call("set FMU state", put, state)

    def free_state(self, state: Any) -> None:
        if self.state in ("step", "init", "instantiated"):
            free = self.fmu.freeFMUState if self.fmi3 else self.fmu.freeFMUstate
            self.call("free FMU state", free, state)

    def close(self) -> None:
        """Terminate (only in step mode: FMI 2.0 refuses it in initialization mode, after a
        failed exitInitializationMode, and after an error status), then free the instance (not
        after a fatal status: then no function may be called)."""
        if self.state == "freed":
            return
        from fmpy.fmi1 import FMICallException

        try:
            if self.state == "step":
                try:
                    self.fmu.terminate()
                except FMICallException as exc:
                    self.log.append(f"{self.name}: terminate: {exc}")
        finally:
            if self.state != "fatal":
                self.fmu.freeInstance()
            self.state = "freed"
            shutil.rmtree(self.dir, ignore_errors=True)


def _raise(exc: BaseException) -> None:
    raise exc


class Port:
    """Values of some variables of a unit as one flat list (an FMI 3 array gives its values in
    order), read and written with one FMI call per type."""

    def __init__(self, unit: Unit, names: Sequence[str]) -> None:
        self.unit = unit
        self.names = list(names)
        groups: dict[str, tuple[list[int], list[int]]] = {}
        #: per variable: its positions in the flat list
        self.slots: list[list[int]] = []
        n = 0
        for name in self.names:
            var = unit.vars[name]
            t = var.type
            if t == "Enumeration":
                t = "Int64" if unit.fmi3 else "Integer"
            elif t == "Float64" or (t == "Real" and unit.fmi3):
                t = "Float64"
            size = int(np.prod(var.shape)) if getattr(var, "shape", None) else 1
            vrs, pos = groups.setdefault(t, ([], []))
            vrs.append(var.valueReference)
            pos.extend(range(n, n + size))
            self.slots.append(list(range(n, n + size)))
            n += size
        self.width = n
        self.groups = [(t, vrs, pos) for t, (vrs, pos) in groups.items()]
        self.floats = [False] * n
        for t, _vrs, pos in self.groups:
            for p in pos:
                self.floats[p] = t in FLOAT_TYPES
        self.reals = [unit.vars[nm].valueReference for nm in self.names] if (
            len(self.groups) == 1 and self.groups[0][0] == "Real" and n == len(self.names)
        ) else None

    def get(self) -> list[Any]:
        fmu = self.unit.fmu
        if self.reals is not None:
            return list(fmu.getReal(self.reals))
        out: list[Any] = [0.0] * self.width
        for t, vrs, pos in self.groups:
            getter = getattr(fmu, "get" + t)
            vals = getter(vrs, len(pos)) if self.unit.fmi3 else getter(vrs)
            for p, v in zip(pos, vals, strict=True):
                out[p] = v
        return out

    def set(self, values: Sequence[Any], what: str = "set inputs") -> None:
        fmu = self.unit.fmu
        if self.reals is not None:
            self.unit.call(what, fmu.setReal, self.reals, list(values))
            return
        for t, vrs, pos in self.groups:
            self.unit.call(what, getattr(fmu, "set" + t), vrs, [values[p] for p in pos])

    def set_towards(self, now: Sequence[Any], end: Sequence[Any], h: float) -> None:
        """Inputs for a step of length ``h`` that the master knows at its start (``now``) and
        end (``end``): see :meth:`Unit.set_towards` (only Real inputs interpolate)."""
        if self.reals is not None:
            self.unit.set_towards(self.reals, now, end, h)
        else:
            self.set(end)


class Component(NamedTuple):
    """One FMU of a system: its instance name, the .fmu path and parameter values by name.
    (No dataclasses in this module: tests load it by path, outside ``sys.modules``.)"""

    name: str
    source: str
    params: Mapping[str, Any] = {}


class Connection(NamedTuple):
    """Output ``start_var`` of component ``start`` feeds input ``end_var`` of ``end``."""

    start: str
    start_var: str
    end: str
    end_var: str


class SystemResult(NamedTuple):
    """``columns`` (``time`` first, then ``COMPONENT.VARIABLE``), ``rows`` (one per
    communication point), coupling iterations per step, the steps that did not converge, and
    who ended the run early (``terminated``: "COMPONENT at t = ... s", else None)."""

    columns: list[str]
    rows: np.ndarray
    iterations: np.ndarray
    not_converged: int
    terminated: str | None
    scheme: str

    def column(self, name: str) -> np.ndarray:
        return self.rows[:, self.columns.index(name)]

    def as_dict(self) -> dict[str, np.ndarray]:
        return {c: self.rows[:, i] for i, c in enumerate(self.columns)}


def check_connections(units: Mapping[str, Any], connections: Sequence[Connection],
                      declared_units: Mapping[tuple[str, str], str | None] | None = None
                      ) -> None:
    """Every connection from an existing output to an existing input of a compatible kind,
    each input fed once, and the same unit at both ends (``declared_units`` — e.g. an SSD's
    connector units — over the modelDescription's): CoSimError naming both ends otherwise.
    ``units``: component name -> anything with ``vars`` (a :class:`Unit`)."""
    declared = declared_units or {}
    fed: dict[tuple[str, str], str] = {}
    for c in connections:
        a, b = f"{c.start}.{c.start_var}", f"{c.end}.{c.end_var}"
        for comp, var, role in ((c.start, c.start_var, "output"), (c.end, c.end_var, "input")):
            if comp not in units:
                raise CoSimError(f"connection {a} -> {b}: no component '{comp}'")
            v = units[comp].vars.get(var)
            if v is None:
                raise CoSimError(f"connection {a} -> {b}: {comp} has no variable '{var}'")
            if v.causality != role and not (role == "output" and v.causality == "local"):
                raise CoSimError(f"connection {a} -> {b}: {comp}.{var} is not an {role} "
                                 f"(causality {v.causality})")
        va, vb = units[c.start].vars[c.start_var], units[c.end].vars[c.end_var]
        if (va.type in FLOAT_TYPES) != (vb.type in FLOAT_TYPES) or va.type not in NUMERIC_TYPES \
                or vb.type not in NUMERIC_TYPES:
            raise CoSimError(f"connection {a} -> {b}: types {va.type} and {vb.type} do not "
                             "connect")
        if (getattr(va, "shape", None) or ()) != (getattr(vb, "shape", None) or ()):
            raise CoSimError(f"connection {a} -> {b}: shapes {va.shape} and {vb.shape} differ")
        ua = declared.get((c.start, c.start_var)) or unit_of(va)
        ub = declared.get((c.end, c.end_var)) or unit_of(vb)
        if ua and ub and ua != ub:
            raise CoSimError(f"connection {a} -> {b}: units differ: {a} is in {ua}, {b} in {ub}")
        if (c.end, c.end_var) in fed:
            raise CoSimError(f"input {b} is connected twice (from {fed[(c.end, c.end_var)]} "
                             f"and {a})")
        fed[(c.end, c.end_var)] = a


def step_order(names: Sequence[str], connections: Sequence[Connection]) -> list[str]:
    """A topological order of the components by their connections; ties, and cycles, broken
    by the order of ``names`` (the first waiting component goes next)."""
    deps = {n: {c.start for c in connections if c.end == n and c.start != n} for n in names}
    order: list[str] = []
    left = list(names)
    while left:
        ready = [n for n in left if not (deps[n] - set(order))]
        nxt = ready[0] if ready else left[0]
        order.append(nxt)
        left.remove(nxt)
    return order


def run_system(
    components: Sequence[Component],
    connections: Sequence[Connection],
    *,
    stop: float,
    h: float,
    start: float = 0.0,
    scheme: str = "gauss-seidel",
    extrapolate: bool = True,
    input_slopes: Mapping[tuple[str, str], tuple[str, str]] | None = None,
    tol: float = 1e-9,
    tol_scale: Callable[[Mapping[str, Any]], float] | None = None,
    max_iter: int = 50,
    fixed_step: bool = False,
    record: Sequence[str] | None = None,
    declared_units: Mapping[tuple[str, str], str | None] | None = None,
    progress: Callable[[int, int], None] | None = None,
    signals: Mapping[tuple[str, str], Callable[[float], float]] | None = None,
) -> SystemResult:
    """Co-simulate ``components`` wired by ``connections`` from ``start`` to ``stop`` [s] with
    communication step ``h`` [s] (the grid of :func:`time_grid`; ``fixed_step``: doStep(k h, h)
    on k h up to round(stop / h)). ``scheme``: see the module docstring. ``tol``: accepted
    residual of the torn inputs in the iterated scheme, times ``tol_scale(initial values by
    'COMPONENT.VARIABLE')`` if given, else times the largest torn value so far (at least 1).
    ``input_slopes``: Jacobi only, {(component, input): (component, output)} gives an input
    the value of that output as its slope (to an FMU that interpolates its inputs).
    ``record``: the 'COMPONENT.VARIABLE' columns (default every output of every component).
    ``progress(k, n)`` after each step. Every instance is freed on return and on every error
    (CoSimError, with the FMU's message). ``signals``: {(component, input): f} drives a Real
    input no connection feeds with ``f(t)`` (a record): its value at the step's start, the
    slope to the end (:meth:`Unit.set_towards`)."""
    if scheme not in SCHEMES:
        raise ValueError(f"scheme must be jacobi, gauss-seidel or iterated, got {scheme!r}")
    if not (h > 0 and stop > start):
        raise ValueError("h and the stop time must be > 0 and stop > start")
    names = [c.name for c in components]
    if len(set(names)) != len(names) or not names:
        raise CoSimError(f"component names must be unique and at least one: {names}")
    log: list[str] = []
    units: dict[str, Unit] = {}
    try:
        for c in components:
            units[c.name] = Unit(c.source, c.name, log)
        check_connections(units, connections, declared_units)
        run = _Run(units, components, connections, scheme, extrapolate, input_slopes or {},
                   record, signals or {})
        return run.run(start, stop, h, fixed_step, tol, tol_scale, max_iter, progress)
    finally:
        errors: list[BaseException] = []
        for u in units.values():
            try:
                u.close()
            except Exception as exc:  # noqa: BLE001 - free the others first
                errors.append(exc)
        if errors:
            raise CoSimError(f"freeing the instances: {errors[0]}")


class _Run:
    """The state of one :func:`run_system` run: ports, connections, values."""

    def __init__(self, units: Mapping[str, Unit], components: Sequence[Component],
                 connections: Sequence[Connection], scheme: str, extrapolate: bool,
                 input_slopes: Mapping[tuple[str, str], tuple[str, str]],
                 record: Sequence[str] | None,
                 signals: Mapping[tuple[str, str], Callable[[float], float]]) -> None:
        self.units = units
        self.components = components
        self.scheme = scheme
        self.extrapolate = extrapolate
        self.order = step_order([c.name for c in components], connections)
        pos = {n: i for i, n in enumerate(self.order)}
        if record is None:
            record = [f"{c.name}.{v.name}" for c in components
                      for v in units[c.name].md.modelVariables if is_output(v)]
        rec: dict[str, list[str]] = {n: [] for n in units}
        for col in record:
            comp, _, var = col.partition(".")
            if comp not in units or var not in units[comp].vars:
                raise CoSimError(f"cannot record {col}: no such variable")
            rec[comp].append(var)
        outs = {n: list(rec[n]) for n in units}
        for c in connections:
            if c.start_var not in outs[c.start]:
                outs[c.start].append(c.start_var)
        for (_comp, _inp), (src, var) in input_slopes.items():
            if var not in outs[src]:
                outs[src].append(var)
        self.out = {n: Port(units[n], outs[n]) for n in units}
        #: the recorded columns: (component, flat positions in its output port, column names)
        self.columns = ["time"]
        self.rec: list[tuple[str, list[int]]] = []
        for member in components:
            cn = member.name
            port = self.out[cn]
            for var in rec[cn]:
                slots = port.slots[port.names.index(var)]
                self.rec.append((cn, slots))
                self.columns += ([f"{cn}.{var}"] if len(slots) == 1 and not getattr(
                    units[cn].vars[var], "shape", None)
                    else [f"{cn}.{var}[{i + 1}]" for i in range(len(slots))])
        #: per component: input port, and per flat input position (source, position, torn)
        self.inp: dict[str, Port] = {}
        self.feeds: dict[str, list[tuple[str, int, bool]]] = {}
        for n in self.order:
            mine = [c for c in connections if c.end == n]
            port = Port(units[n], [c.end_var for c in mine])
            feeds = []
            for c, slots in zip(mine, port.slots, strict=True):
                sport = self.out[c.start]
                for j, p in enumerate(sport.slots[sport.names.index(c.start_var)]):
                    feeds.append((c.start, p, pos[c.start] >= pos[n]))
                    assert slots[j] == len(feeds) - 1
            self.inp[n], self.feeds[n] = port, feeds
        self.slopes = [(units[comp], units[comp].vr([inp])[0], src, self.out[src].slots[
            self.out[src].names.index(var)][0]) for (comp, inp), (src, var) in
            input_slopes.items()]
        self.torn = [(n, j) for n in self.order for j, f in enumerate(self.feeds[n]) if f[2]]
        fed = {(c.end, c.end_var) for c in connections}
        for comp, var in signals:
            v = units[comp].vars.get(var) if comp in units else None
            if v is None or v.causality != "input" or v.type not in FLOAT_TYPES or (comp,
                                                                                    var) in fed:
                raise CoSimError(f"signal {comp}.{var}: not an unconnected Real input")
        #: per component: the port of its signal inputs and their time functions
        self.signals = {n: (Port(units[n], [v for c, v in signals if c == n]),
                            [f for (c, _v), f in signals.items() if c == n])
                        for n in {c for c, _v in signals}}
        self.vals: dict[str, list[Any]] = {}
        self.prev: dict[str, list[Any]] = {}

    def _named(self) -> dict[str, Any]:
        return {f"{n}.{v}": self.vals[n][s[0]] for n, p in self.out.items()
                for v, s in zip(p.names, p.slots, strict=True)}

    def _row(self, t: float) -> list[Any]:
        row: list[Any] = [t]
        for n, slots in self.rec:
            v = self.vals[n]
            row.extend(v[p] for p in slots)
        return row

    def _inputs(self, n: str) -> list[Any]:
        return [self.vals[s][p] for s, p, _torn in self.feeds[n]]

    def _init(self, start: float, stop: float) -> None:
        for n in self.order:
            u = self.units[n]
            ex = u.md.defaultExperiment
            u.setup(start, stop, ex.tolerance if ex is not None and ex.tolerance else None)
            u.set_params(next(c for c in self.components if c.name == n).params)
            u.enter_init()
            if n in self.signals:
                self.signals[n][0].set([f(start) for f in self.signals[n][1]])
        done: set[str] = set()
        for n in self.order:
            feeds = self.feeds[n]
            names = [nm for nm, slots in zip(self.inp[n].names, self.inp[n].slots, strict=True)
                     if feeds[slots[0]][0] in done]
            if names:
                port = Port(self.units[n], names)
                idx = [self.inp[n].names.index(nm) for nm in names]
                port.set([self.vals[feeds[p][0]][feeds[p][1]] for i in idx
                          for p in self.inp[n].slots[i]])
            self.units[n].exit_init()
            self.vals[n] = self.out[n].get()
            done.add(n)
        for n in self.order:
            torn = [nm for nm, slots in zip(self.inp[n].names, self.inp[n].slots, strict=True)
                    if self.feeds[n][slots[0]][2]]
            if torn:
                port = Port(self.units[n], torn)
                idx = [self.inp[n].names.index(nm) for nm in torn]
                port.set([self.vals[self.feeds[n][p][0]][self.feeds[n][p][1]] for i in idx
                          for p in self.inp[n].slots[i]])

    def run(self, start: float, stop: float, h: float, fixed_step: bool, tol: float,
            tol_scale: Callable[[Mapping[str, Any]], float] | None, max_iter: int,
            progress: Callable[[int, int], None] | None) -> SystemResult:
        units = self.units
        if self.scheme == "iterated" and self.torn:
            cannot = [n for n in self.order if not units[n].can_rollback]
            if cannot:
                raise CoSimError("the iterated scheme rolls every FMU back, and "
                                 f"{', '.join(cannot)} cannot get and set its FMU state "
                                 "(canGetAndSetFMUstate false): use gauss-seidel or jacobi")
        if fixed_step:
            n_steps = int(round((stop - start) / h))
            times = [start + k * h for k in range(n_steps + 1)]
        else:
            times = time_grid(start, stop, h, all(u.variable_step for u in units.values()))
        n = len(times) - 1
        self._init(start, stop)
        scale0 = abs(tol_scale(self._named())) if tol_scale is not None else None
        peak = max([abs(self.vals[n_][self.feeds[m][j][1]]) for m, j in self.torn
                    for n_ in [self.feeds[m][j][0]]] + [1.0])
        rows = np.zeros((n + 1, len(self.columns)))
        rows[0] = self._row(times[0])
        iters = np.ones(n + 1, dtype=int)
        iters[0] = 0
        # per component: the inputs it reached at the end of the last step
        end_in = {m: self._inputs(m) for m in self.order}
        self.prev = dict(self.vals)
        not_conv = 0
        ended: str | None = None
        k = 0
        for k in range(n):
            t = times[k]
            hk = h if fixed_step else times[k + 1] - t
            old = dict(self.vals)
            stops: list[tuple[float, str]] = []
            if self.scheme == "jacobi":
                for m in self.order:
                    self.inp[m].set(self._inputs(m))
                    self._signals(m, t, hk)
                for u, vr, src, p in self.slopes:
                    if u.interpolates:
                        u.fmu.setRealInputDerivatives([vr], [1], [self.vals[src][p]])
                for m in self.order:
                    if (te := units[m].step(t, hk)) is not None:
                        stops.append((te, m))
                for m in self.order:
                    self.vals[m] = self.out[m].get()
            elif self.scheme == "gauss-seidel" or not self.torn:
                guess = {key: self._predict(key, k) for key in self.torn} \
                    if self.extrapolate else {key: self._held(key) for key in self.torn}
                stops = self._sweep(t, hk, guess, end_in)
            else:
                states = {m: units[m].get_state() for m in self.order}
                g = np.array([self._predict(key, k) for key in self.torn], dtype=float)
                bound = tol * (scale0 if scale0 is not None else peak)
                r_old = None
                omega = 1.0
                it = 0
                while True:
                    it += 1
                    trial = {m: list(v) for m, v in end_in.items()}
                    stops = self._sweep(t, hk, dict(zip(self.torn, g.tolist(), strict=True)),
                                        trial)
                    r = np.array([self.vals[self.feeds[m][j][0]][self.feeds[m][j][1]]
                                  for m, j in self.torn], dtype=float) - g
                    res = float(np.max(np.abs(r)))
                    if res <= bound or it >= max_iter or stops:
                        if res > bound and not stops:
                            not_conv += 1
                        break
                    # Aitken relaxation of the fixed-point iteration g <- y(g)
                    if r_old is not None:
                        dr = r - r_old
                        den = float(dr @ dr)
                        if den > 0:
                            omega = -omega * float(r_old @ dr) / den
                    else:
                        omega = 1.0
                    r_old = r
                    g = g + omega * r
                    for m in reversed(self.order):
                        units[m].set_state(states[m])
                end_in = trial
                for m in reversed(self.order):
                    units[m].free_state(states[m])
                iters[k + 1] = it
            self.prev = old
            if self.torn:
                peak = max(peak, max(abs(self.vals[self.feeds[m][j][0]][self.feeds[m][j][1]])
                                     for m, j in self.torn))
            if stops:
                te, who = min(stops)
                rows[k + 1] = self._row(te)
                ended = f"{who} at t = {te:.9g} s"
                k += 1
                break
            rows[k + 1] = self._row(times[k + 1])
            if progress is not None:
                progress(k + 1, n)
        else:
            k = n
        return SystemResult(self.columns, rows[: k + 1], iters[: k + 1], not_conv, ended,
                            self.scheme)

    def _signals(self, m: str, t: float, h: float) -> None:
        if m in self.signals:  # component m's signal inputs for the step [t, t + h]
            port, fns = self.signals[m]
            port.set_towards([f(t) for f in fns], [f(t + h) for f in fns], h)

    def _held(self, key: tuple[str, int]) -> Any:
        s, p, _ = self.feeds[key[0]][key[1]]
        return self.vals[s][p]

    def _predict(self, key: tuple[str, int], k: int) -> Any:
        """The torn input's value at t_k+1: the linear extrapolation 2 y_k - y_k-1 of a float
        (y_k at the first step), else y_k."""
        s, p, _ = self.feeds[key[0]][key[1]]
        y = self.vals[s][p]
        if k and self.out[s].floats[p]:
            return 2 * y - self.prev[s][p]
        return y

    def _sweep(self, t: float, h: float, guess: Mapping[tuple[str, int], Any],
               end_in: dict[str, list[Any]]) -> list[tuple[float, str]]:
        """One Gauss-Seidel pass over the components in order: each steps from the inputs it
        reached at t (``end_in``, updated to the new end values) towards its sources' new
        outputs, or ``guess`` for a torn input. Returns the end requests."""
        stops = []
        for m in self.order:
            end = [guess[(m, j)] if torn else self.vals[s][p]
                   for j, (s, p, torn) in enumerate(self.feeds[m])]
            if end:
                self.inp[m].set_towards(end_in[m], end, h)
            end_in[m] = end
            self._signals(m, t, h)
            u = self.units[m]
            if (te := u.step(t, h)) is not None:
                stops.append((te, m))
            self.vals[m] = self.out[m].get()
        return stops
