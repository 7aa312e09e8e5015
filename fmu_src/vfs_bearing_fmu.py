"""FMI 2.0 co-simulation slave of the VFS bearing (pythonfmu), model identifier ``VFSBearing``.

A thin wrapper around :class:`bearing_model.VFSBearing`: no model logic of its own. It maps FMI
variables to a :class:`bearing_model.BearingSpec`, drives the element with the inputs and copies
its response to the outputs.

Step semantics (documented in docs/fmu.md): the inputs set before ``fmi2DoStep(t, h)`` are the
slider's relative displacement/velocity and vertical load that the step must reach. The element
travels a straight path from the previous step's inputs to the new ones in ``ceil(h / max_step)``
equal sub-steps (inputs interpolated linearly), committing after each; the outputs after the step
are the response at the new inputs. There is no direct feed-through (outputs change only in
``doStep`` and at the end of initialization).

Units: SI (m, m/s, N, N/m, s). ``Fx``/``Fy`` are the bearing's resisting force, positive for
positive displacement in steady sliding; ``W`` is positive in compression.

The builder instantiates this class at build time: ``__init__`` does no I/O; ``bearing_file`` is
read in ``exit_initialization_mode``.
"""

from __future__ import annotations

import math
import os
import re
from typing import Any

from pythonfmu import Boolean, Fmi2Causality, Fmi2Slave, Fmi2Variability, Integer, Real, String
from pythonfmu.enums import Fmi2Initial, Fmi2Status

MAX_RINGS = 5


def _one_based(msg: str) -> str:
    """Bearing-file paths ``rings[i]`` (0-based) in FMU terms ``ring[i+1]``."""
    import re

    return re.sub(r"rings\[(\d+)\]", lambda m: f"ring[{int(m.group(1)) + 1}]", msg)


class FMUError(RuntimeError):
    """A user error (bad parameter, bad input): logged with fmi2Error, never raised to C."""


try:  # bearing_model sits in the FMU's resources (sys.path); the builder may lack it
    from bearing_model.errors import VFSError
except ImportError:  # pragma: no cover - only at build time without the package

    class VFSError(Exception):  # type: ignore[no-redef]
        pass

#: Defaults: the seed's Table 2.5 group 2 prototype (Mokha law of Sec. 2.4); rings 3..5 are
#: placeholders used only when ``n_rings`` is raised above 2.
DEFAULT_RINGS = (
    (0.15, 0.070, 0.5, 20.0),
    (0.45, 0.092, 0.5, 20.0),
    (0.60, 0.100, 0.5, 20.0),
    (0.75, 0.110, 0.5, 20.0),
    (0.90, 0.120, 0.5, 20.0),
)

#: unit of every Real variable (build.py writes them, with UnitDefinitions, into the
#: modelDescription; pythonfmu does not support units itself).
UNITS: dict[str, str] = {
    "ux": "m", "uy": "m", "vx": "m/s", "vy": "m/s", "W": "N",
    "Fx": "N", "Fy": "N", "N": "N", "mu": "1", "r": "m", "uncovered": "1",
    "k_xx": "N/m", "k_xy": "N/m", "k_yy": "N/m",
    "R": "m", "r0": "m", "activation_displacement": "m", "max_internal_step": "s",
}
for _i in range(1, MAX_RINGS + 1):
    UNITS[f"ring[{_i}].outer_radius"] = "m"
    UNITS[f"ring[{_i}].mu_max"] = "1"
    UNITS[f"ring[{_i}].mu_ratio"] = "1"
    UNITS[f"ring[{_i}].alpha"] = "s/m"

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


class VFSBearing(Fmi2Slave):
    """VFS (variable friction system) seismic isolation bearing, FMI 2.0 co-simulation."""

    author = "vfs-twin"
    description = (
        "Variable Friction System (VFS) sliding isolation bearing (bearing_model.VFSBearing): "
        "inputs relative slider displacement/velocity and vertical load, outputs resisting "
        "forces, normal force, friction, tangent stiffness. SI units."
    )
    version = "0.1.0"
    license = "MIT"

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        self.modelName = "VFSBearing"
        # inputs
        self.ux = 0.0
        self.uy = 0.0
        self.vx = 0.0
        self.vy = 0.0
        self.W = 1.0e6
        # outputs
        self.Fx = 0.0
        self.Fy = 0.0
        self.N = 0.0
        self.mu = 0.0
        self.r = 0.0
        self.uncovered = 0.0
        self.sliding = False
        self.k_xx = 0.0
        self.k_xy = 0.0
        self.k_yy = 0.0
        # parameters
        self._p: dict[str, Any] = {
            "R": 4.5,
            "r0": 0.10,
            "n_rings": 2,
            "activation_displacement": 1e-5,
            "max_internal_step": 1e-3,
            "bearing_file": "",
        }
        for i, (ro, mu_max, ratio, alpha) in enumerate(DEFAULT_RINGS, start=1):
            self._p[f"ring[{i}].outer_radius"] = ro
            self._p[f"ring[{i}].mu_max"] = mu_max
            self._p[f"ring[{i}].mu_ratio"] = ratio
            self._p[f"ring[{i}].alpha"] = alpha
        self._dirty = True  # parameters changed since the element was built
        self._el: Any = None
        self._spec: Any = None
        self._prev = (0.0, 0.0, 0.0, 0.0, 1.0e6)  # inputs the element last reached
        self._weight = 1.0e6  # nominal vertical load [N] (W at initialization)
        self._failed = False

        inp = dict(causality=Fmi2Causality.input, variability=Fmi2Variability.continuous)
        out = dict(causality=Fmi2Causality.output, variability=Fmi2Variability.continuous)
        for name, desc in (
            ("ux", "slider displacement relative to the sliding surface, x"),
            ("uy", "slider displacement relative to the sliding surface, y"),
            ("vx", "slider velocity relative to the sliding surface, x"),
            ("vy", "slider velocity relative to the sliding surface, y"),
            ("W", "vertical load on the bearing, compression positive; its value at the end of "
                  "initialization is the nominal load that sets the pre-sliding stiffness"),
        ):
            self.register_variable(Real(name, description=desc, **inp), nested=False)
        for name, desc in (
            ("Fx", "horizontal resisting force of the bearing, x"),
            ("Fy", "horizontal resisting force of the bearing, y"),
            ("N", "normal force on the sliding interface"),
            ("mu", "current friction coefficient"),
            ("r", "radial slider displacement"),
            ("uncovered", "fraction of the pad area outside the outermost ring"),
            ("k_xx", "tangent stiffness dFx/dux"),
            ("k_xy", "tangent stiffness dFx/duy"),
            ("k_yy", "tangent stiffness dFy/duy"),
        ):
            self.register_variable(Real(name, description=desc, **out), nested=False)
        self.register_variable(
            Boolean("sliding", description="true while the slider slides (not sticking)",
                    causality=Fmi2Causality.output, variability=Fmi2Variability.discrete),
            nested=False,
        )
        par = dict(causality=Fmi2Causality.parameter, variability=Fmi2Variability.tunable,
                   initial=Fmi2Initial.exact)
        self._param("R", Real, "radius of curvature of the sliding surface", par)
        self._param("r0", Real, "radius of the sliding pad", par)
        self._param("n_rings", Integer, "number of friction rings used (1 to 5)", par)
        for i in range(1, MAX_RINGS + 1):
            self._param(f"ring[{i}].outer_radius", Real, f"outer radius of ring {i}", par)
            self._param(f"ring[{i}].mu_max", Real,
                        f"ring {i}: friction coefficient at high sliding speed (Mokha law)", par)
            self._param(f"ring[{i}].mu_ratio", Real,
                        f"ring {i}: mu_min/mu_max of the Mokha law (1 = Coulomb)", par)
            self._param(f"ring[{i}].alpha", Real,
                        f"ring {i}: rate parameter of the Mokha law", par)
        self._param("activation_displacement", Real,
                    "pre-sliding (activation) displacement; k_init = mu_1 W / d", par)
        self._param("max_internal_step", Real,
                    "largest internal sub-step; a communication step is split evenly", par)
        self._param("bearing_file", String,
                    "bearing description file (.json/.toml) or preset name; when not empty it "
                    "replaces R, r0, n_rings, ring[i].* and activation_displacement", par)
        self._tables()

    # -- variables -------------------------------------------------------------------------
    # Faster set_real/get_real than pythonfmu's generic ones (same semantics: a value reference
    # of the wrong type raises TypeError); the usual co-simulation calls (all inputs, the real
    # outputs) take a direct path. The step cost matters: see docs/benchmarks-fmu.md.
    def _tables(self) -> None:
        reals = {vr: v for vr, v in self.vars.items() if isinstance(v, Real)}
        self._rget = {vr: v.getter for vr, v in reals.items()}
        self._rset = {vr: v.setter for vr, v in reals.items() if v.setter is not None}
        names = {v.name: vr for vr, v in self.vars.items()}
        self._in_vrs = [names[n] for n in ("ux", "uy", "vx", "vy", "W")]
        self._out_vrs = [names[n] for n in ("Fx", "Fy", "N", "mu", "r", "uncovered",
                                            "k_xx", "k_xy", "k_yy")]

    def set_real(self, vrs: list[int], values: list[float]) -> None:
        if vrs == self._in_vrs:
            self.ux, self.uy, self.vx, self.vy, self.W = values
            return
        rset = self._rset
        for vr, value in zip(vrs, values, strict=True):
            f = rset.get(vr)
            if f is None:
                raise TypeError(f"Variable with valueReference={vr} is not of type Real!")
            f(value)

    def get_real(self, vrs: list[int]) -> list[float]:
        if vrs == self._out_vrs:
            return [self.Fx, self.Fy, self.N, self.mu, self.r, self.uncovered,
                    self.k_xx, self.k_xy, self.k_yy]
        rget = self._rget
        try:
            return [float(rget[vr]()) for vr in vrs]
        except KeyError as exc:
            raise TypeError(f"Variable with valueReference={exc} is not of type Real!") from None

    def _param(self, name: str, cls: type, desc: str, kw: dict) -> None:
        p = self._p

        def setter(v: Any, name: str = name) -> None:
            if p[name] != v:
                p[name] = v
                self._dirty = True

        self.register_variable(
            cls(name, description=desc, getter=lambda name=name: p[name], setter=setter, **kw),
            nested=False,
        )

    # -- model -----------------------------------------------------------------------------
    def _fail(self, msg: str) -> None:
        raise FMUError(msg)

    def _report(self, where: str, exc: Exception) -> None:
        """Log an error (status fmi2Error) instead of raising: pythonfmu turns a Python
        exception into fmi2Fatal and frees the instance; the linux64 shim maps the logged error
        to fmi2Error (doStep also returns fmi2Discard without it)."""
        self._failed = True
        msg = str(exc) if isinstance(exc, FMUError) else f"{where}: {type(exc).__name__}: {exc}"
        self.log(_one_based(msg) if "rings[" in msg else msg, Fmi2Status.error)

    def _build_spec(self) -> Any:
        from bearing_model import BearingSpec, load_bearing

        p = self._p
        f = str(p["bearing_file"] or "").strip()
        try:
            if f:
                path = f
                if not os.path.isabs(path) and self.resources and not os.path.exists(path):
                    cand = os.path.join(self.resources, path)
                    if os.path.exists(cand):
                        path = cand
                return load_bearing(path)
            n = p["n_rings"]
            if not (isinstance(n, int) and 1 <= n <= MAX_RINGS):
                self._fail(f"parameter n_rings: must be an integer 1..{MAX_RINGS}, got {n!r}")
            for k, v in p.items():
                if k not in ("bearing_file", "n_rings") and not math.isfinite(v):
                    self._fail(f"parameter {k}: must be finite, got {v!r}")
            rings = []
            for i in range(1, n + 1):
                rings.append({
                    "outer_radius": p[f"ring[{i}].outer_radius"],
                    "friction": {
                        "law": "mokha",
                        "mu_max": p[f"ring[{i}].mu_max"],
                        "mu_ratio": p[f"ring[{i}].mu_ratio"],
                        "alpha": p[f"ring[{i}].alpha"],
                    },
                })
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
        raise AssertionError("unreachable")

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
            el = Element(spec, weight=self._weight)
            if old is not None:
                el.set_state(old.get_state())
        except VFSError as exc:
            self._fail(f"parameter W (nominal load) or bearing: {exc}")
        self._el, self._spec, self._dirty = el, spec, False

    def _check_inputs(self) -> tuple[float, float, float, float, float]:
        vals = (self.ux, self.uy, self.vx, self.vy, self.W)
        if not math.isfinite(vals[0] + vals[1] + vals[2] + vals[3] + vals[4]):
            for name, v in zip(("ux", "uy", "vx", "vy", "W"), vals, strict=True):
                if not math.isfinite(v):
                    self._fail(f"input {name} is {v!r}: not a finite number")
        return vals

    def _copy_response(self, resp: Any) -> None:
        self.Fx = resp.Fx
        self.Fy = resp.Fy
        self.N = resp.N
        self.mu = resp.mu
        self.r = resp.r
        self.uncovered = resp.uncovered
        self.sliding = bool(resp.sliding)
        self.k_xx = resp.kxx
        self.k_xy = resp.kxy
        self.k_yy = resp.kyy

    def _reach(self, target: tuple[float, float, float, float, float], h: float) -> None:
        el = self._el
        hmax = self._p["max_internal_step"]
        n = 1 if h <= hmax else math.ceil(h / hmax - 1e-9)
        u0 = self._prev
        try:
            if n == 1:
                resp = el.set_trial(target[0], target[1], target[2], target[3], target[4])
                el.commit()
            else:
                d = [b - a for a, b in zip(u0, target, strict=True)]
                for j in range(1, n + 1):
                    s = j / n
                    resp = el.set_trial(u0[0] + s * d[0], u0[1] + s * d[1], u0[2] + s * d[2],
                                        u0[3] + s * d[3], u0[4] + s * d[4])
                    el.commit()
        except VFSError as exc:
            el.revert_to_last_commit()
            self._fail(f"element: {exc}")
        self._prev = target
        self._copy_response(resp)

    # -- FMI -------------------------------------------------------------------------------
    def exit_initialization_mode(self) -> None:
        try:
            self._exit_init()
        except Exception as exc:  # noqa: BLE001 - never let an exception reach pythonfmu
            self._report("exit_initialization_mode", exc)

    def do_step(self, current_time: float, step_size: float) -> bool:
        try:
            el = self._el
            vals = (self.ux, self.uy, self.vx, self.vy, self.W)
            if (
                el is not None
                and not self._dirty
                and 0.0 <= step_size <= self._p["max_internal_step"]
                and math.isfinite(vals[0] + vals[1] + vals[2] + vals[3] + vals[4])
            ):
                # fast path: one sub-step (the general one is _step)
                try:
                    resp = el.set_trial(*vals)
                except VFSError as exc:
                    el.revert_to_last_commit()
                    self._fail(f"element: {exc}")
                el.commit()
                self._prev = vals
                self._copy_response(resp)
            else:
                self._step(step_size)
        except Exception as exc:  # noqa: BLE001
            self._report(f"do_step(t={current_time!r}, h={step_size!r})", exc)
            return False
        return True

    def _exit_init(self) -> None:
        vals = self._check_inputs()
        if not vals[4] > 0:
            self._fail(f"input W: the nominal vertical load at initialization must be > 0 N, "
                       f"got {vals[4]!r}")
        self._weight = vals[4]
        self._el = None
        self._rebuild()
        self._prev = (0.0, 0.0, 0.0, 0.0, vals[4])
        self._reach(vals, 0.0)
        self._failed = False

    def _step(self, step_size: float) -> None:
        if self._dirty or self._el is None:
            self._rebuild()
        if not (step_size >= 0 and math.isfinite(step_size)):
            self._fail(f"communication step size {step_size!r} is not >= 0")
        self._reach(self._check_inputs(), step_size)

    # -- FMU state: full internal state (element state + inputs + outputs + parameters) --------
    def _get_fmu_state(self) -> dict[str, Any]:
        return {
            "params": dict(self._p),
            "inputs": [self.ux, self.uy, self.vx, self.vy, self.W],
            "outputs": [self.Fx, self.Fy, self.N, self.mu, self.r, self.uncovered,
                        self.sliding, self.k_xx, self.k_xy, self.k_yy],
            "prev": list(self._prev),
            "weight": self._weight,
            "element": None if self._el is None else self._el.get_state(),
        }

    def _set_fmu_state(self, state: dict[str, Any]) -> None:
        try:
            self._restore(state)
        except Exception as exc:  # noqa: BLE001
            self._report("set FMU state", exc)

    def _restore(self, state: dict[str, Any]) -> None:
        params = state["params"]
        rebuild = self._el is None or params != self._p or state["weight"] != self._weight
        self._p.clear()
        self._p.update(params)
        self._weight = state["weight"]
        self.ux, self.uy, self.vx, self.vy, self.W = state["inputs"]
        (self.Fx, self.Fy, self.N, self.mu, self.r, self.uncovered, self.sliding,
         self.k_xx, self.k_xy, self.k_yy) = state["outputs"]
        self._prev = tuple(state["prev"])
        if state["element"] is None:
            self._el = None
            self._dirty = True
            return
        if rebuild:
            self._el = None
            self._rebuild()
        self._el.set_state(state["element"])
        self._dirty = False
        self._failed = False
