"""What the pythonfmu slaves share (VFSBearing, ShearBuilding, TrivialBearing).

A slave imports this module as ``from _vfs_slave import ...``. build.py ships it into each FMU's
resources as ``_vfs_slave_<model>.py`` and rewrites that import in the shipped slave: fmpy and
libcosim load several FMUs into one Python interpreter, and under one shared module name every
FMU would get the copy (maybe of another version) that was imported first. In the shipped copy
the ``bearing_model`` imports below (constants only) are replaced by their values at build time,
so the structure FMU needs no ``bearing_model``.

Errors: pythonfmu 0.7 turns a Python exception into fmi2Fatal and frees the Python instance
(libcosim then aborts the process). The FMI entry points of :class:`Slave` therefore never
raise: a user error is raised inside as :class:`FMUError` (message naming the parameter or
input), caught, and logged with status fmi2Error; fmu_src/shim/fmi2_status_shim.c turns a call
that logged an error into an fmi2Error return.

Units: SI (m, m/s, m/s2, N, N/m, kg, s). The bearing's ``Fx``/``Fy`` are its resisting force,
``W`` is positive in compression.
"""

from __future__ import annotations

import importlib
import json
import math
import os
import re
import sys
import zlib
from abc import abstractmethod
from pathlib import Path
from typing import Any, NamedTuple, NoReturn

from pythonfmu import Boolean, Fmi2Causality, Fmi2Slave, Fmi2Variability, Integer, Real, String
from pythonfmu.enums import Fmi2Initial, Fmi2Status

from bearing_model.about import __version__
from bearing_model.io import CSV_ALIASES
from bearing_model.units import G

__all__ = [
    "CSV_ALIASES",
    "BEARING_INPUTS",
    "DERIVATIVE_VR",
    "BEARING_OUTPUTS",
    "FMUError",
    "G",
    "Slave",
    "Var",
    "STATE_MAGIC",
    "declare",
    "fnv1a64",
    "one_based",
    "preload",
    "units",
]


class FMUError(RuntimeError):
    """A user error (bad parameter, bad input): logged with fmi2Error, never raised to C."""


#: Serialized FMU state: one JSON object (floats round-trip exactly) whose first member is a
#: fixed-width check, ``{"vfs_fmu_state": {"magic": "VFSPYST", "version": 1, "layout": 8 hex
#: digits (CRC-32 of the model and variable names), "length": 16 hex digits, "fnv1a64": 16 hex
#: digits}`` followed by the state's own members; length and FNV-1a 64 are those of the bytes
#: after the check. fmu_src/shim/fmi2_status_shim.c checks the same (Error at
#: fmi2DeSerializeFMUstate); the slave checks it again (Error at fmi2SetFMUstate) for hosts that
#: run pythonfmu's own binary.
STATE_MAGIC = "VFSPYST"
STATE_VERSION = 1
_CHECK = ('{"vfs_fmu_state": {"magic": "' + STATE_MAGIC + '", "version": ' + str(STATE_VERSION)
          + ', "layout": "%08x", "length": "%016x", "fnv1a64": "%016x"}')
_CHECK_LEN = len(_CHECK % (0, 0, 0))
_CHECK_RE = re.compile(rb'\{"vfs_fmu_state": \{"magic": "([^"]*)", "version": (\d+), '
                       rb'"layout": "([0-9a-f]{8})", "length": "([0-9a-f]{16})", '
                       rb'"fnv1a64": "([0-9a-f]{16})"\}')
_INVALID = "__invalid_state__"


def fnv1a64(data: bytes) -> int:
    """FNV-1a 64-bit hash of ``data`` (the checksum of serialized states, as the shim's)."""
    h = 0xCBF29CE484222325
    for b in data:
        h = ((h ^ b) * 0x100000001B3) & 0xFFFFFFFFFFFFFFFF
    return h


#: fmi2SetRealInputDerivatives of the pythonfmu FMUs: pythonfmu 0.7 has no such entry point of
#: its own (it answers "not supported"), so the status shim (fmu_src/shim/fmi2_status_shim.c,
#: linux64) passes the first derivatives of the inputs with value references vr as one
#: fmi2SetReal of the value references DERIVATIVE_VR + vr, which :meth:`Slave.set_real` takes
#: apart (below 2**31: pythonfmu passes value references on as signed 32-bit integers). The shim
#: refuses every order but 1 itself.
DERIVATIVE_VR = 0x40000000

# FMI 2.0 co-simulation states of an instance (the standard's state machine, simplified)
_INSTANTIATED, _INIT, _STEP, _TERMINATED = "instantiated", "initialization mode", \
    "step mode", "terminated"
#: the states an FMU state may carry (``"mode"``), restored with it
_MODES = (_INSTANTIATED, _INIT, _STEP, _TERMINATED)


class Var(NamedTuple):
    """One FMI variable of a slave: name, unit (build.py writes it into the modelDescription;
    "" for non-Real types), description, pythonfmu type and start value."""

    name: str
    unit: str
    description: str
    type: type = Real
    start: Any = 0.0


def xy(name: str, unit: str, description: str, **kw: Any) -> tuple[Var, Var]:
    """The x and y variables of one planar quantity: ``name`` + axis, the description with
    ``{x}`` replaced by the axis (or ``, x`` appended)."""
    text = description if "{x}" in description else description + ", {x}"
    x, y = (Var(name + a, unit, text.format(x=a), **kw) for a in "xy")
    return x, y


#: The bearing's FMI interface (VFSBearing; TrivialBearing has the same one).
BEARING_INPUTS = (
    *xy("u", "m", "slider displacement relative to the sliding surface"),
    *xy("v", "m/s", "slider velocity relative to the sliding surface"),
    Var("W", "N", "vertical load on the bearing, compression positive; its value at the end of "
                  "initialization is the nominal load that sets the pre-sliding stiffness",
        start=1.0e6),
)
BEARING_OUTPUTS = (
    *xy("F", "N", "horizontal resisting force of the bearing"),
    Var("N", "N", "normal force on the sliding interface"),
    Var("mu", "1", "current friction coefficient"),
    Var("r", "m", "radial slider displacement"),
    Var("uncovered", "1", "fraction of the pad area outside the outermost ring"),
    *(Var(f"k_{ij}", "N/m", f"tangent stiffness dF{ij[0]}/du{ij[1]}") for ij in ("xx", "xy", "yy")),
    Var("sliding", "", "true while the slider slides (not sticking)", Boolean, False),
)


def units(*tables: tuple[Var, ...]) -> dict[str, str]:
    """Variable name -> unit of the Real variables in ``tables`` (a slave's ``UNITS``)."""
    return {v.name: v.unit for table in tables for v in table if v.unit}


def declare(slave: Fmi2Slave, table: tuple[Var, ...], causality: Fmi2Causality) -> None:
    """Register the inputs or outputs ``table`` of ``slave``, held in attributes of the same
    names, which are set to their start values (start None: the class computes the attribute,
    e.g. a property)."""
    for v in table:
        if v.start is not None:
            setattr(slave, v.name, v.start)
        var = Fmi2Variability.continuous if v.type is Real else Fmi2Variability.discrete
        slave.register_variable(
            v.type(v.name, description=v.description, causality=causality, variability=var),
            nested=False,
        )


def preload(package: str) -> None:
    """Import now every module of ``package`` shipped beside this file (the FMU's resources),
    when that copy is the one in use. Hosts delete the extracted FMU when they free an instance
    (fmpy.simulate_fmu, fmu_src.master); a later instance of the same FMU in that process would
    otherwise fail on a function-level import of a module not imported before."""
    here = Path(__file__).resolve().parent
    root = here / package
    loaded = getattr(sys.modules.get(package), "__file__", None)
    if loaded is None or Path(loaded).resolve().parent != root:
        return  # the host's own package, or none
    for f in sorted(root.rglob("*.py")):
        parts = f.relative_to(here).with_suffix("").parts
        try:
            importlib.import_module(".".join(parts[:-1] if parts[-1] == "__init__" else parts))
        except ImportError:  # raised again, in context, where the module is used
            pass


def one_based(msg: str) -> str:
    """Bearing-file paths ``rings[i]`` (0-based) in FMU terms ``ring[i+1]``."""
    return re.sub(r"rings\[(\d+)\]", lambda m: f"ring[{int(m.group(1)) + 1}]", msg)


class Slave(Fmi2Slave):
    """Base of the slaves with parameters and errors.

    A subclass (its name is the model name and identifier) lists its variables in the class
    attributes ``inputs``, ``outputs`` (held in attributes of their names, see :func:`declare`)
    and ``parameters`` (held in the dict ``_p``; a change sets ``_dirty``), registered in that
    order, and implements ``_exit_init()``, ``_step(t, h)``, ``_save()`` and
    ``_restore(state)``. The FMI entry points log errors instead of raising.
    """

    author = "vfs-twin"
    version = __version__
    license = "MIT"
    inputs: tuple[Var, ...] = ()
    outputs: tuple[Var, ...] = ()
    parameters: tuple[Var, ...] = ()
    parameter_variability = Fmi2Variability.fixed
    #: the inputs whose first time derivative fmi2SetRealInputDerivatives may set (the FMU
    #: declares canInterpolateInputs when there are any): docs/fmu.md, "Step semantics"
    interpolated_inputs: tuple[str, ...] = ()

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        #: the input derivatives set for the next doStep (name -> value; consumed by it)
        self._der: dict[str, float] = {}
        self._p: dict[str, Any] = {v.name: v.start for v in self.parameters}
        self._dirty = True  # parameters changed since the model was built
        self._mode = "constructing"  # pythonfmu reads the start values through the getters
        declare(self, self.inputs, Fmi2Causality.input)
        declare(self, self.outputs, Fmi2Causality.output)
        self._parameters(self.parameters, self.parameter_variability)
        self._mode = _INSTANTIATED

    def to_xml(self, *args: Any, **kwargs: Any) -> Any:
        """pythonfmu's modelDescription (build time): it reads the start values through the
        getters, which the FMI state machine allows here."""
        mode, self._mode = self._mode, "constructing"
        try:
            return super().to_xml(*args, **kwargs)
        finally:
            self._mode = mode

    # -- variables -------------------------------------------------------------------------
    def _parameters(self, table: tuple[Var, ...], variability: Fmi2Variability) -> None:
        """Register parameters (initial exact) held in ``_p`` under their names."""
        p = self._p
        for v in table:

            def setter(value: Any, name: str = v.name) -> None:
                if p[name] != value:
                    p[name] = value
                    self._dirty = True

            self.register_variable(
                v.type(v.name, description=v.description, causality=Fmi2Causality.parameter,
                       variability=variability, initial=Fmi2Initial.exact,
                       getter=lambda name=v.name: p[name], setter=setter),
                nested=False,
            )

    def _resource(self, path: str) -> str:
        """A user-given file path: as given when it exists (relative: to the cwd), else the
        file of that name in the FMU's resources when there is one."""
        if not os.path.isabs(path) and self.resources and not os.path.exists(path):
            cand = os.path.join(self.resources, path)
            if os.path.exists(cand):
                return cand
        return path

    # -- errors ----------------------------------------------------------------------------
    def _fail(self, msg: str) -> NoReturn:
        raise FMUError(msg)

    def _finite(self, names: tuple[str, ...], vals: tuple[float, ...]) -> tuple[float, ...]:
        """``vals`` (the values of the inputs ``names``); FMUError naming a non-finite one."""
        if not math.isfinite(sum(vals)):  # one test in the common case
            for name, v in zip(names, vals, strict=True):
                if not math.isfinite(v):
                    self._fail(f"input {name} is {v!r}: not a finite number")
        return vals

    def _report(self, where: str, exc: Exception) -> None:
        """Log an error (status fmi2Error) instead of raising (see the module docstring); an
        :class:`FMUError` is logged by its message, anything else with ``where`` and its type."""
        msg = str(exc) if isinstance(exc, FMUError) else f"{where}: {type(exc).__name__}: {exc}"
        self.log(one_based(msg) if "rings[" in msg else msg, Fmi2Status.error)

    # -- FMI state machine -----------------------------------------------------------------
    def _refuse(self, fn: str) -> bool:
        """Log that ``fn`` is not allowed in the instance's FMI state; always True."""
        self.log(f"{fn}: not allowed in state {self._mode}", Fmi2Status.error)
        return True

    def setup_experiment(self, start_time: float, stop_time: Any, tolerance: Any) -> None:
        if self._mode != _INSTANTIATED:
            self._refuse("setupExperiment")

    def enter_initialization_mode(self) -> None:
        if self._mode != _INSTANTIATED:
            self._refuse("enterInitializationMode")
            return
        self._mode = _INIT

    def exit_initialization_mode(self) -> None:
        if self._mode != _INIT:
            self._refuse("exitInitializationMode")
            return
        try:
            self._exit_init()
        except Exception as exc:  # noqa: BLE001 - never let an exception reach pythonfmu
            self._report("exit_initialization_mode", exc)
            return  # still in initialization mode: fix the parameter and exit again
        self._mode = _STEP

    def terminate(self) -> None:
        """Only in step mode, as the native FMUs (FMI 2.0: not in initialization mode):
        elsewhere a logged error, which the shim returns as fmi2Error."""
        if self._mode != _STEP:
            self._refuse("terminate")
            return
        self._mode = _TERMINATED

    def do_step(self, current_time: float, step_size: float) -> bool:
        if self._mode != _STEP:
            self._refuse("doStep")
            return False
        try:
            self._step(current_time, step_size)
        except Exception as exc:  # noqa: BLE001
            self._report(f"do_step(t={current_time!r}, h={step_size!r})", exc)
            return False
        return True

    # -- typed access (never raises: a bad call logs an error, the shim returns fmi2Error) --
    #: whether getters may be called before initialization (the structure's W is valid from
    #: instantiation); the bearing, as the native FMUs, refuses them
    getters_before_init = True

    def _vars_of(self, fn: str, vrs: list[int], kind: Any, setting: bool) -> list[Any]:
        if self._mode == _INSTANTIATED and not setting and not self.getters_before_init:
            raise FMUError(f"{fn}: not allowed in state {self._mode} (before initialization)")
        if self._mode == _TERMINATED and setting:
            raise FMUError(f"{fn}: not allowed in state {self._mode}")
        out = []
        for vr in vrs:
            var: Any = self.vars.get(vr)
            if var is None:
                raise FMUError(f"{fn}: unknown value reference {vr}")
            if not isinstance(var, kind):
                raise FMUError(f"{fn}: variable {var.name} (value reference {vr}) is a "
                               f"{type(var).__name__}, not a {kind.__name__}")
            if setting and (var.causality == Fmi2Causality.output or var.setter is None):
                raise FMUError(f"{fn}: variable {var.name} is an output: it cannot be set")
            out.append(var)
        return out

    def _get(self, fn: str, vrs: list[int], kind: type, conv: Any, default: Any) -> list[Any]:
        try:
            return [conv(v.getter()) for v in self._vars_of(fn, vrs, kind, False)]
        except Exception as exc:  # noqa: BLE001
            self._report(fn, exc)
            return [default] * len(vrs)

    def _set(self, fn: str, vrs: list[int], values: list[Any], kind: type) -> None:
        try:
            for var, value in zip(self._vars_of(fn, vrs, kind, True), values, strict=True):
                var.setter(value)
        except Exception as exc:  # noqa: BLE001
            self._report(fn, exc)

    def get_real(self, vrs: list[int]) -> list[float]:
        return self._get("getReal", vrs, Real, float, 0.0)

    def get_integer(self, vrs: list[int]) -> list[int]:
        return self._get("getInteger", vrs, Integer, int, 0)

    def get_boolean(self, vrs: list[int]) -> list[bool]:
        return self._get("getBoolean", vrs, Boolean, bool, False)

    def get_string(self, vrs: list[int]) -> list[str]:
        return self._get("getString", vrs, String, str, "")

    def set_real(self, vrs: list[int], values: list[float]) -> None:
        if vrs and vrs[0] >= DERIVATIVE_VR:
            self._set_derivatives(vrs, values)
            return
        self._set("setReal", vrs, values, Real)

    def _set_derivatives(self, vrs: list[int], values: list[float]) -> None:
        """fmi2SetRealInputDerivatives (order 1, see DERIVATIVE_VR): the first derivatives of
        inputs at the start of the next step, all or nothing."""
        fn = "fmi2SetRealInputDerivatives"
        try:
            if self._mode == _TERMINATED:
                raise FMUError(f"{fn}: not allowed in state {self._mode}")
            new: dict[str, float] = {}
            for code, value in zip(vrs, values, strict=True):
                vr = code - DERIVATIVE_VR
                var: Any = self.vars.get(vr)
                if var is None:
                    raise FMUError(f"{fn}: unknown value reference {vr}")
                if not self.interpolated_inputs:
                    raise FMUError(f"{fn}: not supported (canInterpolateInputs=false)")
                if var.name not in self.interpolated_inputs:
                    raise FMUError(
                        f"{fn}: variable {var.name} (value reference {vr}) is not a continuous "
                        f"Real input: derivatives can be set for "
                        f"{', '.join(self.interpolated_inputs)} only")
                if not math.isfinite(value):
                    raise FMUError(f"{fn}: the derivative of {var.name} is {value!r}: not a "
                                   "finite number")
                new[var.name] = float(value)
            self._der.update(new)
        except Exception as exc:  # noqa: BLE001
            self._report(fn, exc)

    def _take_derivatives(self, step_size: float) -> dict[str, float]:
        """The input derivatives set for this step; a step (h > 0) consumes them."""
        der = self._der
        if der and step_size > 0:
            self._der = {}
        return der

    def set_integer(self, vrs: list[int], values: list[int]) -> None:
        self._set("setInteger", vrs, values, Integer)

    def set_boolean(self, vrs: list[int], values: list[bool]) -> None:
        self._set("setBoolean", vrs, values, Boolean)

    def set_string(self, vrs: list[int], values: list[str]) -> None:
        self._set("setString", vrs, values, String)

    # -- FMU state -------------------------------------------------------------------------
    @classmethod
    def _layout(cls) -> int:
        names = [cls.__name__, *(v.name for t in (cls.inputs, cls.outputs, cls.parameters)
                                 for v in t)]
        return zlib.crc32(",".join(names).encode())

    @classmethod
    def _fmu_state_to_bytes(cls, state: dict[str, Any]) -> bytes:  # type: ignore[override]
        """The serialized state (see :data:`STATE_MAGIC`); called by pythonfmu on the class."""
        try:
            body = json.dumps(state)
        except (TypeError, ValueError) as exc:  # never raise into pythonfmu
            body = json.dumps({_INVALID: f"state not serializable: {exc}"})
        rest = ("}" if body == "{}" else ", " + body[1:]).encode()
        return (_CHECK % (cls._layout(), len(rest), fnv1a64(rest))).encode() + rest

    @classmethod
    def _fmu_state_from_bytes(cls, data: bytes) -> dict[str, Any]:  # type: ignore[override]
        """The state of serialized bytes; bytes that fail validation give a state that
        ``fmi2SetFMUstate`` refuses with an error naming why (never an exception here)."""
        def bad(why: str) -> dict[str, Any]:
            return {_INVALID: f"serialized state {why}"}

        data = bytes(data)
        m = _CHECK_RE.match(data)
        if m is None or m.end() != _CHECK_LEN:
            return bad("is not a state of this FMU (no check header)")
        if m.group(1).decode() != STATE_MAGIC:
            return bad("is not a state of this FMU (bad magic)")
        if int(m.group(2)) != STATE_VERSION:
            return bad(f"of version {int(m.group(2))}, this FMU reads {STATE_VERSION}")
        if int(m.group(3), 16) != cls._layout():
            return bad("of another FMU build (variable layout)")
        rest = data[_CHECK_LEN:]
        if int(m.group(4), 16) != len(rest):
            return bad(f"has {len(rest)} bytes after its check, the check says "
                       f"{int(m.group(4), 16)} (truncated?)")
        if fnv1a64(rest) != int(m.group(5), 16):
            return bad("is corrupt (checksum)")
        try:
            state = json.loads(data.decode())
        except (ValueError, RecursionError):
            return bad("is not readable JSON")
        if not isinstance(state, dict):
            return bad("is not an object")
        state.pop("vfs_fmu_state", None)
        return state

    def _get_fmu_state(self) -> dict[str, Any]:
        """The FMU state (pythonfmu calls it): the instance's FMI state (``mode``) and the
        subclass's :meth:`_save`."""
        return {"mode": self._mode, **self._save()}

    def _set_fmu_state(self, state: dict[str, Any]) -> None:
        """Restore a state of :meth:`_get_fmu_state`, its FMI state too: pythonfmu forwards
        fmi2SetFMUstate here and keeps no state machine of its own, so a state restored into a
        freshly instantiated instance puts it in the saved mode (step mode: getReal and doStep
        work), as the native FMUs do."""
        try:
            if not isinstance(state, dict):
                raise FMUError("setFMUstate: not an FMU state")
            if _INVALID in state:
                raise FMUError(f"setFMUstate: {state[_INVALID]}")
            body = dict(state)
            mode = body.pop("mode", None)
            if mode not in _MODES:
                raise FMUError("setFMUstate: not a state of this FMU build (no FMI state 'mode')")
            self._restore(body)
            self._mode = mode
            self._der = {}  # input derivatives are set for a step, not part of a state
        except Exception as exc:  # noqa: BLE001
            self._report("set FMU state", exc)

    @abstractmethod
    def _exit_init(self) -> None:
        """End of initialization: check the parameters and inputs, build the model."""

    @abstractmethod
    def _step(self, current_time: float, step_size: float) -> None:
        """Advance from ``current_time`` by ``step_size`` [s] to the inputs set before it."""

    @abstractmethod
    def _save(self) -> dict[str, Any]:
        """The model's part of the FMU state (JSON-serializable members)."""

    @abstractmethod
    def _restore(self, state: dict[str, Any]) -> None:
        """Restore the state saved by :meth:`_save` (all or nothing)."""
