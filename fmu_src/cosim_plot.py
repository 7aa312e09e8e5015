"""The figure of ``vfs cosim --plot``. The drawing is :mod:`bearing_model.io.plots`'s (the figures
of ``vfs analyze --plot``); here its inputs are built from what the co-simulation gives.

- A system with VFS bearings (:func:`bearings`: components with the bearing's interface, Real
  inputs ``ux, uy, vx, vy, W`` and outputs ``Fx, Fy, N, mu``), each fed its displacements by
  another component (the structure) and feeding its forces back:
  :func:`~bearing_model.io.plots.plot_analysis` of the first bearing's orbit and loops, its
  displacement and the base shear (the sum of the bearings' forces that act on the structure)
  against time, and, when uni-directional, the bearing's mobilised friction in place of the
  ground motion (the record is inside the structure model). The floors and the energy balance
  are not drawn: the masses, the record and the floors' responses are inside the structure
  model.
- Any other system (e.g. the Modelica Reference FMUs): :func:`~bearing_model.io.plots.
  plot_signals`, every recorded output against time, a panel per component and unit (the SSD
  connector's unit over the modelDescription's).
- ``vfs cosim --opensees``: :func:`~bearing_model.io.plots.plot_analysis` of isolator 1's loop
  (orbit in 3-D), the base shear of all isolators and the ground motion.
"""

from __future__ import annotations

import os
import re
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from bearing_model.io.plots import Signal, plot_analysis, plot_signals
from fmu_src.master import BEARING_IN
from fmu_src.system import FLOAT_TYPES, Connection, SystemResult, unit_of

#: the outputs that, with the inputs ``BEARING_IN``, make a component a VFS bearing
BEARING_FORCES = ("Fx", "Fy", "N", "mu")
_INDEX = re.compile(r"\[\d+\]$")


def bearings(mds: Mapping[str, Any]) -> list[str]:
    """The components (name -> fmpy modelDescription) with the VFS bearing's interface."""
    found = []
    for name, md in mds.items():
        causality = {v.name: v.causality for v in md.modelVariables if v.type in FLOAT_TYPES}
        if all(causality.get(v) == "input" for v in BEARING_IN) and all(
                causality.get(v) == "output" for v in BEARING_FORCES):
            found.append(name)
    return found


def isolator_history(res: SystemResult, connections: Sequence[Connection],
                     mds: Mapping[str, Any]) -> dict[str, np.ndarray] | None:
    """The inputs of :func:`plot_analysis` from a system run: ``t`` [s], the first bearing's
    ``ux, uy`` [m] (the recorded outputs that feed its inputs), ``Fx, Fy`` [N] and ``mu`` [-],
    the base shear ``Vx, Vy`` [N] (the sum of the bearings' forces that feed another component:
    those that act on the structure). None when the system has no bearing, or a bearing whose
    ``ux`` no other component's recorded output feeds or whose forces feed nothing (no
    structure)."""
    names = bearings(mds)
    if not names:
        return None
    cols = set(res.columns)

    def source(b: str, var: str) -> str | None:
        for c in connections:
            if c.end == b and c.end_var == var and c.start != b:
                col = f"{c.start}.{c.start_var}"
                return col if col in cols else None
        return None

    per = []
    for b in names:
        ux, uy = source(b, "ux"), source(b, "uy")
        fed = any(c.start == b and c.start_var in ("Fx", "Fy") and c.end != b
                  for c in connections)
        if ux is None or not fed or not all(f"{b}.{v}" in cols for v in BEARING_FORCES):
            return None
        per.append((b, ux, uy))
    b, ux, uy = per[0]
    col = res.column
    zero = np.zeros(len(res.rows))

    def shear(var: str) -> np.ndarray:  # the bearings' forces that act on another component
        acting = {c.start for c in connections if c.start in names and c.start_var == var
                  and c.end != c.start}
        return sum((col(f"{n}.{var}") for n in names if n in acting), zero)

    return {"t": col("time"), "ux": col(ux), "uy": col(uy) if uy is not None else zero,
            "Fx": col(f"{b}.Fx"), "Fy": col(f"{b}.Fy"), "mu": col(f"{b}.mu"),
            "Vx": shear("Fx"), "Vy": shear("Fy")}


def signals(res: SystemResult, components: Sequence[str], mds: Mapping[str, Any],
            declared_units: Mapping[tuple[str, str], str] | None = None
            ) -> dict[str, list[Signal]]:
    """Every recorded column but time, per component (in the order of ``components``), with
    its unit: ``declared_units`` (an SSD's connector units) over the modelDescription's. An FMI 3
    array's element ``VAR[i]`` takes the unit of ``VAR``; Booleans and integers are drawn as
    steps."""
    declared = declared_units or {}
    longest = sorted(components, key=len, reverse=True)
    groups: dict[str, list[Signal]] = {n: [] for n in components}
    for i, name in enumerate(res.columns[1:], start=1):
        comp = next(n for n in longest if name.startswith(n + "."))
        var = name[len(comp) + 1:]
        variables = {v.name: v for v in mds[comp].modelVariables}
        v = variables.get(var) or variables[_INDEX.sub("", var)]
        unit = declared.get((comp, v.name)) or unit_of(v)
        groups[comp].append(Signal(var, unit, res.rows[:, i], v.type not in FLOAT_TYPES))
    return groups


def plot_system(res: SystemResult, system: Any, mds: Mapping[str, Any],
                path: str | os.PathLike[str]) -> str:
    """The figure of a ``vfs cosim SYSTEM`` run (``system``: :class:`fmu_src.ssp.System`,
    ``mds``: its components' modelDescriptions) written to ``path``; returns what it shows."""
    h = isolator_history(res, system.connections, mds)
    if h is not None:
        names = bearings(mds)
        structure = sorted({c.start for c in system.connections
                            if c.end in names and c.end_var == "ux"})
        more = f" and {len(names) - 1} more" if len(names) > 1 else ""
        plot_analysis(h, {}, (), path, f"{system.name}: {', '.join(structure)} on "
                      f"{names[0]}{more} (co-simulation, {res.scheme})")
        return "figure: isolator orbit or loop, displacement and base shear against time"
    comps = [c.name for c in system.components]
    groups = signals(res, comps, mds, system.units)
    plot_signals(res.column("time"), groups, path,
                 f"{system.name}: every output against time (co-simulation, {res.scheme})")
    n = sum(len(g) for g in groups.values())
    return (f"figure: {n} output{'s' if n != 1 else ''} of {len(comps)} "
            f"component{'s' if len(comps) != 1 else ''} against time")


def plot_opensees(res: Any, ground_motion: Any, path: str | os.PathLike[str],
                  title: str = "") -> str:
    """The figure of a ``vfs cosim --opensees`` run (``res``: its
    :class:`~bearing_model.analysis.opensees_cosim.CosimResult`, ``ground_motion`` the record
    it ran) written to ``path``; returns what it shows."""
    h = res.history
    t = np.asarray(h["t"])
    zero = np.zeros_like(t)
    hist = {"t": t, "ux": h["ux_1"], "uy": h.get("uy_1", zero), "Fx": h["Fx_1"],
            "Fy": h.get("Fy_1", zero), "Vx": res.base_shear("x"),
            "Vy": res.base_shear("y") if "Fy_1" in h else zero,
            "ag_x": np.interp(t, ground_motion.t, ground_motion.ag_x)}
    plot_analysis(hist, {}, (), path, title)
    return ("figure: isolator 1's " + ("orbit and loops" if "uy_1" in h else "loop")
            + f", displacement and base shear ({res.n_isolators} isolator"
            + ("s" if res.n_isolators != 1 else "") + ") against time")


__all__ = ["BEARING_FORCES", "bearings", "isolator_history", "plot_opensees", "plot_system",
           "signals"]
