"""fmpy-based co-simulation master for VFSBearing + a structure FMU (for users without libcosim).

Usage::

    from fmu_src.master import cosimulate
    res = cosimulate("dist/VFSBearing.fmu", "dist/ShearBuilding.fmu", t_end=10.0, h=1e-3,
                     scheme="iterated", structure_params={"pulse_amplitude_x": 3.0})
    res["ux"], res["Fx"], res["iterations"]

or ``python -m fmu_src.master dist/VFSBearing.fmu dist/ShearBuilding.fmu --h 0.001``.

Connections (fixed): structure ``ux, uy, vx, vy, W`` -> bearing inputs of the same names;
bearing ``Fx, Fy`` -> structure ``Fx, Fy``.

Input timing (FMI 2.0 sec. 4.1, docs/fmu.md "Step semantics"): the inputs set before
``doStep(t, h)`` are the values at t. An FMU that declares ``canInterpolateInputs`` (both FMUs of
this project) extrapolates them linearly across the step with the first derivatives given by
fmi2SetRealInputDerivatives; the master gives an input whose value at t_k+1 it already knows
(Gauss-Seidel, iterated) as its value at t_k and the slope to that value, so the FMU reaches it
at the end of the step. To an FMU that cannot interpolate, it gives the value the step should
use (the one at t_k+1) as the input. Coupling schemes, per communication step [t_k, t_k+1]:

``"jacobi"`` (explicit, parallel): both FMUs step with the other's outputs at t_k (what
    libcosim's fixedStep and ecos do). With ``bearing_slopes=True`` and a bearing that
    interpolates its inputs, the bearing's displacements get their declared derivatives, its
    velocity inputs, as slopes (ux' = vx, uy' = vy); by default they are held.
``"gauss-seidel"`` (explicit, sequential): the structure steps first with the bearing force
    ``F_k`` (and towards the linear extrapolation ``2 F_k - F_k-1`` when ``extrapolate=True``,
    the default), then the bearing steps to the new displacement ``u_k+1`` and returns
    ``F_k+1``.
``"iterated"`` (implicit, with rollback): both FMU states are saved with fmi2GetFMUstate; the
    structure steps with a force guess ``F^(i)``, the bearing with the resulting ``u^(i)``,
    giving ``F~ = F_bearing(u^(i))``; if ``|F~ - F^(i)| > tol W`` both FMUs are rolled back
    (fmi2SetFMUstate) and the guess is updated with Aitken-relaxed fixed-point iteration. The
    converged step is the monolithic (implicit) solution of the coupled problem for the
    FMUs' piecewise-linear inputs. Iteration counts are returned.
"""

from __future__ import annotations

import argparse
import math
import shutil
import sys
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

BEARING_IN = ("ux", "uy", "vx", "vy", "W")
BEARING_OUT = ("Fx", "Fy", "N", "mu", "k_xx", "k_yy")
STRUCT_IN = ("Fx", "Fy")
STRUCT_OUT = ("ux", "uy", "vx", "vy", "W")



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


class Unit:
    """One FMU instance driven through fmpy's FMI 2.0 co-simulation API."""

    def __init__(self, path: str, name: str, log: list[str] | None = None) -> None:
        from fmpy import extract, read_model_description
        from fmpy.fmi2 import FMU2Slave

        self.path = path
        self.md = read_model_description(path)
        self.vars = {v.name: v for v in self.md.modelVariables}
        self.dir = extract(path)
        self.log = log if log is not None else []

        self.fmu = FMU2Slave(
            guid=self.md.guid,
            unzipDirectory=self.dir,
            modelIdentifier=self.md.coSimulation.modelIdentifier,
            instanceName=name,
        )
        self.callbacks = make_callbacks(self.log)
        self.fmu.instantiate(loggingOn=False, callbacks=self.callbacks)
        self.stepping = False  # initialization ended: fmi2Terminate is allowed
        cs = self.md.coSimulation
        #: the FMU takes fmi2SetRealInputDerivatives (canInterpolateInputs)
        self.interpolates = bool(cs is not None and cs.canInterpolateInputs)

    def exit_init(self) -> None:
        """fmi2ExitInitializationMode (raises FMICallException on an error)."""
        self.fmu.exitInitializationMode()
        self.stepping = True

    def vr(self, names: Sequence[str]) -> list[int]:
        return [self.vars[n].valueReference for n in names]

    def set_towards(self, vrs: list[int], now: Sequence[float], end: Sequence[float],
                    h: float) -> None:
        """Inputs for the step [t, t + h] whose values at t (``now``) and at t + h (``end``)
        the master knows: ``now`` with the slope ``(end - now) / h`` when the FMU interpolates
        its inputs, else ``end`` (the value the step should use)."""
        if self.interpolates:
            self.fmu.setReal(vrs, list(now))
            self.fmu.setRealInputDerivatives(
                vrs, [1] * len(vrs), [slope_to(a, b, h) for a, b in zip(now, end, strict=True)])
        else:
            self.fmu.setReal(vrs, list(end))

    def set_params(self, params: Mapping[str, Any]) -> None:
        for k, v in params.items():
            var = self.vars.get(k)
            if var is None:
                raise KeyError(f"{self.path}: no variable '{k}'")
            if var.type == "Real":
                self.fmu.setReal([var.valueReference], [float(v)])
            elif var.type == "Integer":
                self.fmu.setInteger([var.valueReference], [int(v)])
            elif var.type == "Boolean":
                self.fmu.setBoolean([var.valueReference], [bool(v)])
            else:
                self.fmu.setString([var.valueReference], [str(v)])

    def close(self) -> None:
        """fmi2Terminate (only in step mode: FMI 2.0 refuses it in initialization mode, after a
        failed exitInitializationMode), then fmi2FreeInstance."""
        try:
            if self.stepping:
                self.fmu.terminate()
        finally:
            self.fmu.freeInstance()
            shutil.rmtree(self.dir, ignore_errors=True)


def cosimulate(
    bearing_fmu: str,
    structure_fmu: str,
    t_end: float,
    h: float,
    *,
    scheme: str = "gauss-seidel",
    extrapolate: bool = True,
    bearing_slopes: bool = False,
    bearing_params: Mapping[str, Any] | None = None,
    structure_params: Mapping[str, Any] | None = None,
    tol: float = 1e-9,
    max_iter: int = 50,
) -> dict[str, Any]:
    """Co-simulate the bearing and structure FMUs from 0 to ``t_end`` [s] with communication
    step ``h`` [s]. Returns histories ``t, ux, uy, vx, vy, Fx, Fy, N, mu`` (numpy arrays on the
    communication grid), ``iterations`` per step (1 for explicit schemes), and ``not_converged``
    (steps that hit ``max_iter``). ``tol``: convergence tolerance on the force, relative to W.
    ``extrapolate``: Gauss-Seidel's force predictor; ``bearing_slopes``: Jacobi gives the bearing
    ux' = vx, uy' = vy (if it interpolates its inputs).
    """
    if scheme not in ("jacobi", "gauss-seidel", "iterated"):
        raise ValueError(f"scheme must be jacobi, gauss-seidel or iterated, got {scheme!r}")
    if not (h > 0 and t_end > 0):
        raise ValueError("h and t_end must be > 0")
    n = int(round(t_end / h))
    log: list[str] = []
    b = Unit(bearing_fmu, "bearing", log)
    s = Unit(structure_fmu, "structure", log)
    try:
        return _run(b, s, n, h, scheme, extrapolate, bearing_slopes, bearing_params or {},
                    structure_params or {}, tol, max_iter, log)
    finally:
        b.close()
        s.close()


def _run(b: Unit, s: Unit, n: int, h: float, scheme: str, extrapolate: bool,
         bearing_slopes: bool, bp: Mapping[str, Any], sp: Mapping[str, Any], tol: float,
         max_iter: int, log: list[str]) -> dict[str, Any]:
    from fmpy.fmi1 import FMICallException

    b_in, b_out = b.vr(BEARING_IN), b.vr(BEARING_OUT)
    s_in, s_out = s.vr(STRUCT_IN), s.vr(STRUCT_OUT)
    fb, fs = b.fmu, s.fmu
    try:
        for u, p in ((s, sp), (b, bp)):
            u.fmu.setupExperiment(startTime=0.0)
            u.set_params(p)
            u.fmu.enterInitializationMode()
        # structure first: its outputs (W, rest state) feed the bearing's initialization
        s.exit_init()
        y = fs.getReal(s_out)
        fb.setReal(b_in, y)
        b.exit_init()
        fo = fb.getReal(b_out)
        fs.setReal(s_in, fo[:2])
    except FMICallException as exc:
        raise CoSimError(f"initialization failed: {exc}; {' | '.join(log)}") from None

    keys = ("ux", "uy", "vx", "vy", "Fx", "Fy", "N", "mu")
    out = {k: np.zeros(n + 1) for k in keys}
    iters = np.ones(n + 1, dtype=int)
    iters[0] = 0

    def record(k: int, y: Sequence[float], fo: Sequence[float]) -> None:
        out["ux"][k], out["uy"][k], out["vx"][k], out["vy"][k] = y[0], y[1], y[2], y[3]
        out["Fx"][k], out["Fy"][k], out["N"][k], out["mu"][k] = fo[0], fo[1], fo[2], fo[3]

    record(0, y, fo)
    F_prev = (fo[0], fo[1])
    F_k = (fo[0], fo[1])
    F_in = F_k  # the force the structure reached at the end of the last step
    W = y[4]
    not_conv = 0
    try:
        for k in range(n):
            t = k * h
            if scheme == "jacobi":
                fs.setReal(s_in, F_k)
                fb.setReal(b_in, y)
                if bearing_slopes and b.interpolates:
                    fb.setRealInputDerivatives(b_in[:2], [1, 1], [y[2], y[3]])
                fs.doStep(t, h)
                fb.doStep(t, h)
                y = fs.getReal(s_out)
                fo = fb.getReal(b_out)
            elif scheme == "gauss-seidel":
                Fg = (2 * F_k[0] - F_prev[0], 2 * F_k[1] - F_prev[1]) if extrapolate and k else F_k
                # the force path stays continuous: from the force the structure reached at t_k
                # (the previous guess) to the new guess
                s.set_towards(s_in, F_in, Fg, h)
                F_in = Fg
                fs.doStep(t, h)
                y_k, y = y, fs.getReal(s_out)
                b.set_towards(b_in, y_k, y, h)
                fb.doStep(t, h)
                fo = fb.getReal(b_out)
            else:
                sb = fb.getFMUstate()
                ss = fs.getFMUstate()
                g = np.array((2 * F_k[0] - F_prev[0], 2 * F_k[1] - F_prev[1]) if k else F_k)
                r_old = None
                omega = 1.0
                it = 0
                y_k = y
                while True:
                    it += 1
                    s.set_towards(s_in, F_in, list(g), h)
                    fs.doStep(t, h)
                    y = fs.getReal(s_out)
                    b.set_towards(b_in, y_k, y, h)
                    fb.doStep(t, h)
                    fo = fb.getReal(b_out)
                    r = np.array((fo[0], fo[1])) - g
                    if float(np.max(np.abs(r))) <= tol * abs(W) or it >= max_iter:
                        if it >= max_iter and float(np.max(np.abs(r))) > tol * abs(W):
                            not_conv += 1
                        break
                    # Aitken relaxation of the fixed-point iteration g <- F_bearing(u(g))
                    if r_old is not None:
                        dr = r - r_old
                        den = float(dr @ dr)
                        if den > 0:
                            omega = -omega * float(r_old @ dr) / den
                    else:
                        omega = 1.0
                    r_old = r
                    g = g + omega * r
                    fb.setFMUstate(sb)
                    fs.setFMUstate(ss)
                F_in = (float(g[0]), float(g[1]))
                fb.freeFMUstate(sb)
                fs.freeFMUstate(ss)
                iters[k + 1] = it
            F_prev = F_k
            F_k = (fo[0], fo[1])
            record(k + 1, y, fo)
    except FMICallException as exc:
        raise CoSimError(f"step {k} (t={k * h:.6g} s) failed: {exc}; {' | '.join(log)}") from None
    res: dict[str, Any] = {"t": np.arange(n + 1) * h, **out}
    res["iterations"] = iters
    res["not_converged"] = not_conv
    res["scheme"] = scheme
    return res


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description="Co-simulate VFSBearing.fmu with a structure FMU.")
    ap.add_argument("bearing")
    ap.add_argument("structure")
    ap.add_argument("--t-end", type=float, default=10.0)
    ap.add_argument("--h", type=float, default=1e-3)
    ap.add_argument("--scheme", default="gauss-seidel",
                    choices=("jacobi", "gauss-seidel", "iterated"))
    ap.add_argument("--set", action="append", default=[], metavar="FMU.NAME=VALUE",
                    help="parameter, e.g. structure.pulse_amplitude_x=3 or bearing.R=3.0")
    ap.add_argument("--csv", help="write the histories to this CSV file")
    args = ap.parse_args(argv)
    bp: dict[str, Any] = {}
    sp: dict[str, Any] = {}
    for item in args.set:
        key, _, val = item.partition("=")
        which, _, name = key.partition(".")
        target = bp if which == "bearing" else sp if which == "structure" else None
        if target is None or not name:
            ap.error(f"--set {item}: use bearing.NAME=VALUE or structure.NAME=VALUE")
        try:
            v: Any = int(val) if val.lstrip("-").isdigit() else float(val)
        except ValueError:
            v = val
        target[name] = v
    try:
        res = cosimulate(args.bearing, args.structure, args.t_end, args.h, scheme=args.scheme,
                         bearing_params=bp, structure_params=sp)
    except (CoSimError, KeyError, ValueError) as exc:
        print(f"master: error: {exc}", file=sys.stderr)
        return 2
    print(f"peak |u| = {float(np.max(np.hypot(res['ux'], res['uy']))):.6g} m, "
          f"mean iterations {float(np.mean(res['iterations'][1:])):.3g}, "
          f"not converged {res['not_converged']}")
    if args.csv:
        cols = ("t", "ux", "uy", "vx", "vy", "Fx", "Fy", "N", "mu")
        np.savetxt(args.csv, np.column_stack([res[c] for c in cols]), delimiter=",",
                   header=",".join(cols), comments="", fmt="%.10g")
    return 0 if math.isfinite(float(res["ux"][-1])) else 1


if __name__ == "__main__":
    sys.exit(main())
