"""The bearing + structure co-simulation (:func:`cosimulate`), the two-FMU case of the general
fmpy master :func:`fmu_src.system.run_system` (any number of FMI 2.0 / 3.0 co-simulation FMUs;
``vfs cosim SYSTEM.ssp``), its command line, and :class:`Driven`, one FMU stepped by its caller
(a hybrid test's structure FMU, ``vfs hybrid --structure X.fmu``).

Usage::

    from fmu_src.master import cosimulate
    res = cosimulate("dist/VFSBearing.fmu", "dist/ShearBuilding.fmu", t_end=10.0, h=1e-3,
                     scheme="iterated", structure_params={"pulse_amplitude_x": 3.0})
    res["ux"], res["Fx"], res["iterations"]

or ``python -m fmu_src.master dist/VFSBearing.fmu dist/ShearBuilding.fmu --h 0.001``.

:func:`cosimulate`'s connections (fixed): structure ``ux, uy, vx, vy, W`` -> bearing inputs of
the same names; bearing ``Fx, Fy`` -> structure ``Fx, Fy``; the structure comes first. The
schemes, the input timing and the FMI state machine are :mod:`fmu_src.system`'s (docs/fmu.md,
"The fmpy master").
"""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from fmu_src.system import (
    FLOAT_TYPES,
    SCHEMES,
    Component,
    Connection,
    CoSimError,
    Port,
    Unit,
    run_system,
)

BEARING_IN = ("ux", "uy", "vx", "vy", "W")
BEARING_OUT = ("Fx", "Fy", "N", "mu", "k_xx", "k_yy")
STRUCT_IN = ("Fx", "Fy")
STRUCT_OUT = ("ux", "uy", "vx", "vy", "W")

__all__ = ["BEARING_IN", "BEARING_OUT", "STRUCT_IN", "STRUCT_OUT", "CoSimError", "cosimulate",
           "main"]


class Driven:
    """One co-simulation FMU stepped by its caller one communication step at a time, the
    caller setting its Real ``inputs`` and reading its ``outputs`` (a hybrid test's structure:
    the force measured on the rig and the record in, the isolator's motion out). The state
    machine as in :func:`run_system`: initialized with ``component``'s parameters and the
    ``initial`` input values, terminated and freed by :meth:`close` (also on an error while
    starting)."""

    def __init__(self, component: Component, inputs: Sequence[str], outputs: Sequence[str],
                 initial: Sequence[float], start: float = 0.0, stop: float | None = None
                 ) -> None:
        self.log: list[str] = []
        self.unit = u = Unit(component.source, component.name, self.log)
        try:
            for name, role in [(n, "input") for n in inputs] + [(n, "output") for n in outputs]:
                v = u.vars.get(name)
                if v is None or v.causality != role or v.type not in FLOAT_TYPES:
                    raise CoSimError(f"{component.name}: no Real {role} '{name}'")
            self.inp, self.out = Port(u, inputs), Port(u, outputs)
            ex = u.md.defaultExperiment
            u.setup(start, stop, ex.tolerance if ex is not None and ex.tolerance else None)
            u.set_params(component.params)
            u.enter_init()
            self.inp.set(list(initial))
            u.exit_init()
            self.values = self.out.get()
        except BaseException:
            u.close()
            raise

    def step(self, t: float, h: float, now: Sequence[float], end: Sequence[float]
             ) -> list[float]:
        """doStep(t, h) with the inputs ``now`` at t and ``end`` at t + h (:meth:`Unit.
        set_towards`); the outputs at t + h. An FMU that asks to end the simulation ends
        the run (CoSimError: a hybrid test cannot stop early on the structure's say)."""
        self.inp.set_towards(now, end, h)
        if (te := self.unit.step(t, h)) is not None:
            raise CoSimError(f"{self.unit.name}: the FMU ended the simulation at t = {te:.9g} s")
        self.values = self.out.get()
        return self.values

    def close(self) -> None:
        self.unit.close()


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
    step ``h`` [s]: :func:`run_system` on the two, structure first, doStep(k h, h). Returns
    histories ``t, ux, uy, vx, vy, Fx, Fy, N, mu`` (numpy arrays on the communication grid),
    ``iterations`` per step (1 for explicit schemes), and ``not_converged`` (steps that hit
    ``max_iter``). ``tol``: convergence tolerance on the force, relative to W.
    ``extrapolate``: Gauss-Seidel's force predictor; ``bearing_slopes``: Jacobi gives the bearing
    ux' = vx, uy' = vy (if it interpolates its inputs).
    """
    if scheme not in SCHEMES:
        raise ValueError(f"scheme must be jacobi, gauss-seidel or iterated, got {scheme!r}")
    if not (h > 0 and t_end > 0):
        raise ValueError("h and t_end must be > 0")
    comps = [Component("structure", structure_fmu, dict(structure_params or {})),
             Component("bearing", bearing_fmu, dict(bearing_params or {}))]
    conns = [Connection("structure", v, "bearing", v) for v in STRUCT_OUT] + [
        Connection("bearing", v, "structure", v) for v in STRUCT_IN]
    slopes = {("bearing", "ux"): ("structure", "vx"),
              ("bearing", "uy"): ("structure", "vy")} if bearing_slopes else None
    keys = {"ux": "structure", "uy": "structure", "vx": "structure", "vy": "structure",
            "Fx": "bearing", "Fy": "bearing", "N": "bearing", "mu": "bearing"}
    r = run_system(comps, conns, stop=t_end, h=h, scheme=scheme, extrapolate=extrapolate,
                   input_slopes=slopes, tol=tol, tol_scale=lambda v: v["structure.W"],
                   max_iter=max_iter, fixed_step=True,
                   record=[f"{c}.{k}" for k, c in keys.items()])
    res: dict[str, Any] = {"t": r.column("time"),
                           **{k: r.column(f"{c}.{k}") for k, c in keys.items()}}
    res["iterations"] = r.iterations
    res["not_converged"] = r.not_converged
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
