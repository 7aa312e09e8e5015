"""FMI 2.0 co-simulation slave of the VFS bearing (pythonfmu), model identifier ``VFSBearing``.

A thin wrapper around :class:`bearing_model.VFSBearing`: no model logic of its own. It maps FMI
variables to a :class:`bearing_model.BearingSpec`, drives the element with the inputs and copies
its response to the outputs.

Step semantics (FMI 2.0 sec. 4.1; documented in docs/fmu.md): the inputs set before
``fmi2DoStep(t, h)`` are the slider's relative displacement/velocity and vertical load at t, the
start of the step. Across the step they are held, or extrapolated linearly with the first
derivatives set by fmi2SetRealInputDerivatives (order 1, for that step; canInterpolateInputs):
the step's target is u(t) + h u'(t). The element travels a straight path from the inputs it
reached at the end of the previous step to that target in ``ceil(h / max_step)`` equal
sub-steps, committing after each; the outputs after the step are the response at t + h. There
is no direct feed-through (outputs change only in ``doStep`` and at the end of
initialization). (Extrapolating ux, uy with vx, vy when no derivative is set was measured and
not chosen: benchmarks/cosim_semantics.py, docs/fmu.md.)

Units: SI (m, m/s, N, N/m, s). ``Fx``/``Fy`` are the bearing's resisting force, positive for
positive displacement in steady sliding; ``W`` is positive in compression.

The builder instantiates this class at build time: ``__init__`` does no I/O; ``bearing_file`` is
read in ``exit_initialization_mode``.
"""

from __future__ import annotations

import math
import re
from typing import Any

from _vfs_slave import (
    _INSTANTIATED,
    _TERMINATED,
    BEARING_INPUTS,
    BEARING_OUTPUTS,
    FMUError,
    Slave,
    Var,
    preload,
    units,
)
from pythonfmu import Fmi2Variability, Integer, Real, String

try:  # bearing_model sits in the FMU's resources (sys.path); the builder may lack it
    from bearing_model.errors import VFSError
    from bearing_model.validate import MAX_LOAD
except ImportError:  # pragma: no cover - only at build time without the package

    class VFSError(Exception):  # type: ignore[no-redef]
        pass

    MAX_LOAD = 1e10

preload("bearing_model")

MAX_RINGS = 5
#: at most this many internal sub-steps (ceil(h / max_internal_step)) in one doStep: a larger
#: step is an error naming max_internal_step (else a tiny max_internal_step hangs the host).
#: The native FMUs get the same bound (fmu_src/native_fmu.py writes it into their C header).
MAX_SUBSTEPS = 100_000

#: Defaults: the seed's Table 2.5 group 2 prototype (Mokha law of Sec. 2.4); rings 3..5 are
#: placeholders used only when ``n_rings`` is raised above 2.
DEFAULT_RINGS = (
    (0.15, 0.070, 0.5, 20.0),
    (0.45, 0.092, 0.5, 20.0),
    (0.60, 0.100, 0.5, 20.0),
    (0.75, 0.110, 0.5, 20.0),
    (0.90, 0.120, 0.5, 20.0),
)

#: the bearing's extra output: the sliding surface's temperature (frictional heating, issue 17)
TEMPERATURE = Var("temperature", "degC", "temperature of the sliding surface (frictional "
                  "heating of a ptv friction law; 20 without one)", start=20.0)
#: 20 degC: the temperature output of a bearing whose friction does not heat
NO_HEAT_TEMPERATURE = 20.0

#: how many kernel parameters a ring's law has in ring[i].p[j] (PTV's kernel form has 7; the
#: exponential one 3)
KERNEL_LAW_P = 7
#: ring[i].law values: 0 the Mokha parameters ring[i].mu_max/mu_ratio/alpha; else the kernel's
#: law kind (vfs_laws.h, bearing_model.friction KERNEL_EXP, KERNEL_PTV) with the kernel
#: parameters ring[i].p[j]
LAW_MOKHA_PARAMETERS = 0

#: the tunable parameters (held in the slave's ``_p``), the same in the pythonfmu and the
#: native FMUs: per ring the Mokha parameters, then (after the others, so that the value
#: references of the former layout stay) per ring the law as the kernel takes it, enough for
#: every law with a kernel form (Coulomb, Mokha, vel_dependent, ptv with its thermal
#: properties and initial temperature). build.py --bearing bakes a bearing file instead.
PARAMETERS = (
    Var("R", "m", "radius of curvature of the sliding surface", start=4.5),
    Var("r0", "m", "radius of the sliding pad", start=0.10),
    Var("n_rings", "", "number of friction rings used (1 to 5)", Integer, 2),
    *(
        v
        for i, (ro, mu_max, ratio, alpha) in enumerate(DEFAULT_RINGS, start=1)
        for v in (
            Var(f"ring[{i}].outer_radius", "m", f"outer radius of ring {i}", start=ro),
            Var(f"ring[{i}].mu_max", "1",
                f"ring {i}: friction coefficient at high sliding speed (Mokha law)", start=mu_max),
            Var(f"ring[{i}].mu_ratio", "1",
                f"ring {i}: mu_min/mu_max of the Mokha law (1 = Coulomb)", start=ratio),
            Var(f"ring[{i}].alpha", "s/m", f"ring {i}: rate parameter of the Mokha law",
                start=alpha),
        )
    ),
    Var("activation_displacement", "m",
        "pre-sliding (activation) displacement; k_init = mu_1 W / d", start=1e-5),
    Var("max_internal_step", "s",
        "largest internal sub-step; a communication step is split evenly", start=1e-3),
    Var("bearing_file", "", "bearing description file (.json/.toml) or preset name; when not "
        "empty it replaces R, r0, n_rings, ring[i].* and activation_displacement", String, ""),
    *(
        v
        for i in range(1, MAX_RINGS + 1)
        for v in (
            Var(f"ring[{i}].law", "", f"ring {i}: friction law as the kernel takes it: 0 the "
                f"Mokha law of ring[{i}].mu_max/mu_ratio/alpha; 1 mu = p[1] - p[2] exp(-p[3] v) "
                "(coulomb: (mu, 0, 0); mokha: (mu_max, mu_max (1 - mu_ratio), alpha); "
                "vel_dependent: (mu_fast, mu_fast - mu_slow, trans_rate)); 2 ptv: p[1..7] = "
                "mu_ref, p_ref [Pa], rate [s/m], switches (1 pressure + 2 temperature + 4 "
                "velocity), diffusivity [m2/s], conductivity [W/(m K)], temperature0 [degC] "
                "(the initial surface temperature)", Integer, LAW_MOKHA_PARAMETERS),
            *(Var(f"ring[{i}].p[{j}]", "", f"ring {i}: kernel parameter {j} of ring[{i}].law "
                  "(unused when it is 0)", start=0.0) for j in range(1, KERNEL_LAW_P + 1)),
        )
    ),
)

#: unit of every Real variable (build.py writes them, with UnitDefinitions, into the
#: modelDescription; pythonfmu does not support units itself).
UNITS = units(BEARING_INPUTS, BEARING_OUTPUTS, (TEMPERATURE,), PARAMETERS)

_INPUTS = tuple(v.name for v in BEARING_INPUTS)
#: the velocity inputs are the time derivatives of the displacement inputs (build.py and
#: fmu_src/native_fmu.py write the ``derivative`` attribute; information for the master: the
#: FMU itself extrapolates only with the derivatives set by fmi2SetRealInputDerivatives)
DERIVATIVES = {"vx": "ux", "vy": "uy"}

_SPEC_FIELD_TO_FMU = (
    (re.compile(r"rings\[(\d+)\]\.friction\.mu_max"), "ring[{}].mu_max"),
    (re.compile(r"rings\[(\d+)\]\.friction\.mu_ratio"), "ring[{}].mu_ratio"),
    (re.compile(r"rings\[(\d+)\]\.friction\.alpha"), "ring[{}].alpha"),
    (re.compile(r"rings\[(\d+)\]\.friction"), "ring[{}].mu_max"),
    (re.compile(r"rings\[(\d+)\]\.outer_radius"), "ring[{}].outer_radius"),
)


def fmu_parameter_name(spec_field: str) -> str:
    """The FMU parameter that corresponds to a :class:`BearingSpecError` field path."""
    for pat, fmt in _SPEC_FIELD_TO_FMU:
        m = pat.fullmatch(spec_field)
        if m:
            return fmt.format(int(m.group(1)) + 1)
    return {"radius_of_curvature": "R", "pad_radius": "r0", "rings": "n_rings"}.get(
        spec_field, spec_field
    )


class VFSBearing(Slave):
    """VFS (variable friction system) seismic isolation bearing, FMI 2.0 co-simulation."""

    description = (
        "Variable Friction System (VFS) sliding isolation bearing (bearing_model.VFSBearing): "
        "inputs relative slider displacement/velocity and vertical load, outputs resisting "
        "forces, normal force, friction, tangent stiffness. SI units."
    )
    inputs = BEARING_INPUTS  # attributes ux, uy, vx, vy, W
    outputs = (*BEARING_OUTPUTS, TEMPERATURE)  # attributes Fx ... sliding, temperature
    parameters = PARAMETERS
    parameter_variability = Fmi2Variability.tunable
    interpolated_inputs = _INPUTS

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        self._el: Any = None
        self._spec: Any = None
        self._prev = (0.0, 0.0, 0.0, 0.0, 1.0e6)  # inputs the element last reached
        self._weight = 1.0e6  # nominal vertical load [N] (W at initialization)
        self._time: float | None = None  # communication point after the last step [s]
        self._tables()

    # -- variables -------------------------------------------------------------------------
    # Faster set_real/get_real than pythonfmu's generic ones (same semantics: a value reference
    # of the wrong type raises TypeError); the usual co-simulation calls (all inputs, the real
    # outputs) take a direct path. The step cost matters: see docs/benchmarks-fmu.md.
    # Every other call, and every misuse (unknown value reference, wrong type, an output set,
    # a call in the wrong FMI state), goes through Slave's checked access, which logs an error
    # instead of raising (pythonfmu would return fmi2Fatal).
    getters_before_init = False

    def _tables(self) -> None:
        names = {v.name: vr for vr, v in self.vars.items()}
        self._in_vrs = [names[n] for n in _INPUTS]
        self._out_vrs = [names[v.name] for v in BEARING_OUTPUTS if v.type is Real]

    def set_real(self, vrs: list[int], values: list[float]) -> None:
        if vrs == self._in_vrs and self._mode != _TERMINATED:
            self.ux, self.uy, self.vx, self.vy, self.W = values
            return
        super().set_real(vrs, values)

    def get_real(self, vrs: list[int]) -> list[float]:
        if vrs == self._out_vrs and self._mode != _INSTANTIATED:
            return [self.Fx, self.Fy, self.N, self.mu, self.r, self.uncovered,
                    self.k_xx, self.k_xy, self.k_yy]
        return super().get_real(vrs)

    # -- model -----------------------------------------------------------------------------
    def _build_spec(self) -> Any:
        from bearing_model import BearingSpec, load_bearing

        p = self._p
        f = str(p["bearing_file"] or "").strip()
        try:
            if f:
                return load_bearing(self._resource(f))
            n = p["n_rings"]
            if not (isinstance(n, int) and 1 <= n <= MAX_RINGS):
                self._fail(f"parameter n_rings: must be an integer 1..{MAX_RINGS}, got {n!r}")
            for k, v in p.items():
                if k not in ("bearing_file", "n_rings") and not math.isfinite(v):
                    self._fail(f"parameter {k}: must be finite, got {v!r}")
            rings = []
            for i in range(1, n + 1):
                rings.append({"outer_radius": p[f"ring[{i}].outer_radius"],
                              "friction": self._ring_law(i)})
            return BearingSpec.from_dict({
                "radius_of_curvature": p["R"],
                "pad_radius": p["r0"],
                "rings": rings,
                "activation_displacement": p["activation_displacement"],
            })
        except VFSError as exc:
            field = getattr(exc, "field", None)
            if f:
                self._fail(f"parameter bearing_file ('{f}'): {exc}")
            name = fmu_parameter_name(field) if field else "bearing"
            self._fail(f"parameter {name}: {exc}")
        except OSError as exc:
            self._fail(f"parameter bearing_file ('{f}'): {exc}")

    def _ring_law(self, i: int) -> dict[str, Any]:
        """Ring ``i``'s friction law (as in a bearing file) from its parameters: the Mokha
        parameters, or the kernel form ``ring[i].law`` / ``ring[i].p[j]`` (as the native FMUs
        run it; bearing_model.friction.law_from_kernel)."""
        from bearing_model.friction import law_from_kernel

        p = self._p
        kind = p[f"ring[{i}].law"]
        if kind == LAW_MOKHA_PARAMETERS:
            return {"law": "mokha", "mu_max": p[f"ring[{i}].mu_max"],
                    "mu_ratio": p[f"ring[{i}].mu_ratio"], "alpha": p[f"ring[{i}].alpha"]}
        params = tuple(p[f"ring[{i}].p[{j}]"] for j in range(1, KERNEL_LAW_P + 1))
        try:
            law = law_from_kernel(kind, params)
        except VFSError as exc:
            field = getattr(exc, "field", None)
            name = f"ring[{i}].law" if field in (None, "law") else f"ring[{i}].p (law {kind})"
            self._fail(f"parameter {name}: {exc}")
        return law.to_dict()

    def _rebuild(self) -> None:
        """(Re)create the element from the parameters, keeping its state when there was one."""
        from bearing_model import VFSBearing as Element

        if not (self._p["max_internal_step"] > 0):
            self._fail(
                f"parameter max_internal_step: must be > 0 s, got {self._p['max_internal_step']!r}"
            )
        spec = self._build_spec()
        old = self._el
        try:
            el = Element(spec, weight=self._weight, engine="auto")
            if old is not None:
                el.set_state(old.get_state())
        except VFSError as exc:
            self._fail(f"parameter W (nominal load) or bearing: {exc}")
        self._el, self._spec, self._dirty = el, spec, False

    # -- FMI (entry points in Slave) --------------------------------------------------------
    def do_step(self, current_time: float, step_size: float) -> bool:
        """As the native FMUs: h must be > 0 and finite, time may not go backwards (restore an
        FMU state to go back)."""
        t, h = current_time, step_size
        if not (h > 0 and math.isfinite(h)):
            self._report("do_step", FMUError(
                f"doStep: communication step size h = {h!r} must be > 0 and finite"))
            return False
        last = self._time
        if last is not None and not t >= last - 1e-9 * max(1.0, abs(last)):
            self._report("do_step", FMUError(
                f"doStep: communication point t = {t!r} is before the FMU's time {last!r} "
                "(time going backwards: restore an FMU state to go back)"))
            return False
        ok = super().do_step(t, h)
        if ok:
            self._time = t + h
        return ok

    def _exit_init(self) -> None:
        vals = self._finite(_INPUTS, (self.ux, self.uy, self.vx, self.vy, self.W))
        if not vals[4] > 0:
            self._fail(f"input W: the nominal vertical load at initialization must be > 0 N, "
                       f"got {vals[4]!r}")
        if vals[4] > MAX_LOAD:
            self._fail(f"input W: the nominal vertical load at initialization must be <= "
                       f"{MAX_LOAD!r} N, got {vals[4]!r}")
        self._weight = vals[4]
        self._el = None
        self._rebuild()
        self._prev = (0.0, 0.0, 0.0, 0.0, vals[4])
        self._time = None
        self._step(0.0, 0.0)

    def _step(self, current_time: float, step_size: float) -> None:
        """Travel from the inputs reached last to their extrapolation at t + h (``_target``)
        in ``ceil(h / max_internal_step)`` equal sub-steps, committing each; copy the response
        to the outputs. The one path of every step (its cost matters: docs/benchmarks-fmu.md)."""
        if self._dirty or self._el is None:
            self._rebuild()
        h = step_size
        target = self._target(h)
        el = self._el
        hmax = self._p["max_internal_step"]
        n = 1
        if not 0.0 <= h <= hmax:
            if not (h >= 0 and math.isfinite(h)):
                self._fail(f"communication step size {h!r} is not >= 0")
            q = math.ceil(h / hmax - 1e-9)
            if q > MAX_SUBSTEPS:
                self._fail(f"parameter max_internal_step: a step of h = {h!r} s needs {q} "
                           f"sub-steps of at most {hmax!r} s, more than the {MAX_SUBSTEPS} "
                           "allowed per doStep")
            n = q
        try:  # the kernel's vfs_advance (as the native FMUs) where it is built and applies
            resp = el.advance(self._prev, target, h, n)
        except VFSError as exc:  # advance leaves the element as it was (no partial step)
            self._fail(f"element: {exc}")
        self._prev = target
        for v in BEARING_OUTPUTS:  # the outputs are the response's fields (k_xx: kxx, ...)
            setattr(self, v.name, getattr(resp, v.name.replace("k_", "k")))
        self.sliding = bool(resp.sliding)
        self.temperature = (NO_HEAT_TEMPERATURE if el.params.heat is None
                            else el.committed.temperature(el.params))

    def _target(self, h: float) -> tuple[float, float, float, float, float]:
        """The inputs at t + h: the values set (at t), held, or extrapolated linearly over h with
        the derivatives set for this step (docs/fmu.md, "Step semantics")."""
        ux, uy, vx, vy, w = self.ux, self.uy, self.vx, self.vy, self.W
        if not math.isfinite(ux + uy + vx + vy + w):
            self._finite(_INPUTS, (ux, uy, vx, vy, w))  # names the input
        d = self._take_derivatives(h)
        if not d:
            return (ux, uy, vx, vy, w)
        return (ux + h * d.get("ux", 0.0), uy + h * d.get("uy", 0.0), vx + h * d.get("vx", 0.0),
                vy + h * d.get("vy", 0.0), w + h * d.get("W", 0.0))

    # -- FMU state: full internal state (element state + inputs + outputs + parameters) --------
    def _save(self) -> dict[str, Any]:
        return {
            "params": dict(self._p),
            "inputs": [self.ux, self.uy, self.vx, self.vy, self.W],
            "outputs": [self.Fx, self.Fy, self.N, self.mu, self.r, self.uncovered,
                        self.sliding, self.k_xx, self.k_xy, self.k_yy, self.temperature],
            "prev": list(self._prev),
            "weight": self._weight,
            "time": self._time,
            "element": None if self._el is None else self._el.get_state(),
        }

    def _check_state(self, state: dict[str, Any]) -> None:
        """FMUError naming the first part of ``state`` that is not a state of this FMU."""
        def nums(key: str, n: int) -> None:
            v = state.get(key)
            if not (isinstance(v, list) and len(v) == n
                    and all(isinstance(x, (int, float)) for x in v)):
                raise FMUError(f"setFMUstate: state entry '{key}' is not {n} numbers")

        missing = [k for k in ("params", "inputs", "outputs", "prev", "weight", "element")
                   if k not in state]
        if missing:
            raise FMUError(f"setFMUstate: not a state of this FMU (no '{missing[0]}')")
        params = state["params"]
        if not isinstance(params, dict) or set(params) != set(self._p):
            raise FMUError("setFMUstate: the state's parameters are not this FMU's")
        for v in PARAMETERS:
            want = {Real: (int, float), Integer: (int,), String: (str,)}[v.type]
            if not isinstance(params[v.name], want) or isinstance(params[v.name], bool):
                raise FMUError(f"setFMUstate: parameter {v.name} of the state has the wrong "
                               "type")
        nums("inputs", 5)
        nums("outputs", 11)  # Fx .. k_yy, temperature
        nums("prev", 5)
        w = state["weight"]
        if not (isinstance(w, (int, float)) and w > 0 and math.isfinite(w)):
            raise FMUError("setFMUstate: the state's nominal load is not > 0")
        t = state.get("time")
        if t is not None and not (isinstance(t, (int, float)) and math.isfinite(t)):
            raise FMUError("setFMUstate: the state's time is not finite")
        if state["element"] is not None and not isinstance(state["element"], dict):
            raise FMUError("setFMUstate: the state's element state is not an object")

    def _restore(self, state: dict[str, Any]) -> None:
        """Restore a state of :meth:`_save`: checked first, and applied all or nothing
        (a state that fails leaves the instance as it was)."""
        self._check_state(state)
        params = state["params"]
        rebuild = self._el is None or params != self._p or state["weight"] != self._weight
        old = (dict(self._p), self._weight, self._el, self._spec, self._dirty)
        before = None if self._el is None or rebuild else self._el.get_state()
        try:
            self._p.clear()
            self._p.update(params)
            self._weight = state["weight"]
            if state["element"] is None:
                el = None
            else:
                if rebuild:
                    self._el = None
                    self._rebuild()
                el = self._el
                el.set_state(state["element"])
        except Exception:
            self._p.clear()
            self._p.update(old[0])
            self._weight, self._el, self._spec, self._dirty = old[1:]
            if before is not None and self._el is not None:
                self._el.set_state(before)
            raise
        self.ux, self.uy, self.vx, self.vy, self.W = state["inputs"]
        (self.Fx, self.Fy, self.N, self.mu, self.r, self.uncovered, self.sliding,
         self.k_xx, self.k_xy, self.k_yy, self.temperature) = state["outputs"]
        self.sliding = bool(self.sliding)
        self._prev = tuple(state["prev"])
        self._time = state.get("time")
        self._el = el
        self._dirty = el is None
