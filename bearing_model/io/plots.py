"""The figures an engineer looks at first, for ``--plot`` of ``vfs simulate``, ``vfs analyze``,
``vfs cosim`` and ``vfs hybrid``.

- :func:`plot_simulation`: a bearing driven along a displacement history: the hysteresis loop
  Fx(ux) (and Fy(uy) when bi-directional), the mobilised friction mu(t) and the normal force
  N(t) (and the surface temperature of a heating law);
- :func:`plot_analysis`: a time-history analysis: the isolator orbit (bi-directional) or loop,
  the isolator displacement and base shear against time, the peak floor accelerations and
  inter-story drifts per level (a structure), and the energy balance (also ``vfs cosim`` of
  VFS bearings under a structure: what the co-simulation gives of these);
- :func:`plot_signals`: every output of a co-simulation against time, a panel per component
  and unit (``vfs cosim`` of a system without VFS bearings);
- :func:`plot_hybrid`: a hybrid test (``vfs hybrid``): the bearing's loop on the rig (measured,
  and the twin along the measured path), the isolator displacement the structure wanted, the
  command sent and the measurement against the monolithic analysis, the forces (measured, used
  by the integrator, the twin's), and the tracking error the compensation leaves.

Same style as every figure of the project (:mod:`bearing_model.io.figures`): units on every axis,
titles that say what a panel shows, legends outside the data. SI units in, figures in mm, kN,
m/s^2 and kJ. Written atomically as PNG, SVG, PDF or a self-contained HTML page (the SVG inline:
:func:`bearing_model.io.figure_page`) by the suffix of the path (:func:`plot_format`);
matplotlib is imported only here.
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from ..errors import InputError
from . import save_figure
from .figures import WIDTH, label_axes, legend_below, legend_right, pyplot

#: the formats of ``--plot``, by the path's suffix
PLOT_FORMATS = {".png": "png", ".svg": "svg", ".pdf": "pdf", ".html": "html"}
#: the suffixes of :data:`PLOT_FORMATS`, for the options' help
PLOT_SUFFIXES = ", ".join(PLOT_FORMATS)
#: :func:`plot_signals`: most signals in one panel, most panels in one figure
SIGNALS_PER_PANEL = 8
MAX_PANELS = 40


def plot_format(path: str | os.PathLike[str], field: str = "--plot") -> str:
    """The matplotlib format of ``path`` by its suffix; InputError naming ``field`` else."""
    suffix = Path(path).suffix.lower()
    if suffix not in PLOT_FORMATS:
        raise InputError(f"{path}: a figure is written as {', '.join(PLOT_FORMATS)} (by the "
                         f"suffix), not '{suffix or 'no suffix'}'", field=field)
    return PLOT_FORMATS[suffix]


def _write(fig: Any, path: str | os.PathLike[str]) -> None:
    save_figure(fig, path, fmt=plot_format(path))


def _axes(ax: Any, xlabel: str, ylabel: str, title: str) -> None:
    label_axes(ax, xlabel, ylabel, title, title_size=10)


def plot_simulation(out: Mapping[str, np.ndarray], path: str | os.PathLike[str],
                    title: str = "") -> None:
    """The figure of a :func:`bearing_model.simulate` result ``out`` (columns t, ux, uy, Fx, Fy,
    N, mu, and ``temperature`` when the law heats) written to ``path``."""
    plt = pyplot()
    t = np.asarray(out["t"])
    bi = bool(np.any(np.asarray(out["uy"]) != 0.0))
    heats = "temperature" in out
    fig, axs = plt.subplots(2, 2, figsize=(WIDTH, 6.4))
    ax = axs[0, 0]
    ax.plot(out["ux"] * 1e3, out["Fx"] / 1e3, lw=0.9, color="C0", label="x")
    if bi:
        ax.plot(out["uy"] * 1e3, out["Fy"] / 1e3, lw=0.9, color="C1", label="y")
    _axes(ax, "displacement [mm]", "resisting force [kN]", "Hysteresis loop")
    if bi:
        legend_below(ax)
    ax = axs[0, 1]
    if bi:
        ax.plot(out["ux"] * 1e3, out["uy"] * 1e3, lw=0.8, color="0.3")
        ax.set_aspect("equal", adjustable="datalim")
        _axes(ax, "$u_x$ [mm]", "$u_y$ [mm]", "Orbit of the slider")
    else:
        ax.plot(t, out["ux"] * 1e3, lw=0.8, color="0.3")
        _axes(ax, "time [s]", "displacement $u_x$ [mm]", "Displacement history")
    ax = axs[1, 0]
    ax.plot(t, out["mu"], lw=0.8, color="C3")
    _axes(ax, "time [s]", "friction coefficient $\\mu$ [-]", "Mobilised friction")
    ax = axs[1, 1]
    ax.plot(t, out["N"] / 1e3, lw=0.8, color="C2", label="normal force N")
    _axes(ax, "time [s]", "N [kN]", "Normal force" + (" and surface temperature" if heats
                                                          else ""))
    if heats:
        ax2 = ax.twinx()
        ax2.plot(t, out["temperature"], lw=0.8, color="C1", label="surface temperature")
        ax2.set_ylabel("temperature [degC]")
        h1, l1 = ax.get_legend_handles_labels()
        h2, l2 = ax2.get_legend_handles_labels()
        ax.legend(h1 + h2, l1 + l2, loc="upper center", bbox_to_anchor=(0.5, -0.2), ncol=2,
                  fontsize=8, frameon=False)
    if title:
        fig.suptitle(title, fontsize=11)
    _write(fig, path)


def plot_analysis(history: Mapping[str, np.ndarray], edp: Mapping[str, Any],
                  energy_names: tuple[str, ...], path: str | os.PathLike[str],
                  title: str = "") -> None:
    """The figure of a time-history analysis (:func:`bearing_model.analysis.run_analysis`:
    its ``history`` and ``edp``) written to ``path``: the isolator loop (bi-directional: orbit
    and both loops), displacement and base shear against time, for a structure the peak floor
    accelerations and inter-story drifts per level, and the energy balance of the columns
    ``energy_names`` (E_input first). ``history``: ``t`` [s], one bearing's ``ux, uy`` [m] and
    ``Fx, Fy`` [N], the base shear ``Vx, Vy`` [N], and the ground motion ``ag_x`` [m/s^2] or,
    where the record is inside a structure model (a co-simulation), the bearing's mobilised
    friction ``mu`` [-] (drawn in its place when uni-directional). ``edp``: optionally
    ``peak_floor_acceleration`` [m/s^2] per level (base first) and ``peak_interstory_drift``
    [m] per story."""
    plt = pyplot()
    h = history
    t = np.asarray(h["t"])
    bi = bool(np.any(np.asarray(h["uy"]) != 0.0))
    pfa = list(edp.get("peak_floor_acceleration", []))
    drift = list(edp.get("peak_interstory_drift", []))
    building = len(pfa) > 1
    rows = 2 + building + bool(energy_names)
    fig = plt.figure(figsize=(WIDTH, 3.0 * rows))
    gs = fig.add_gridspec(rows, 2)
    ax = fig.add_subplot(gs[0, 0])
    if bi:
        ax.plot(h["ux"] * 1e3, h["uy"] * 1e3, lw=0.8, color="0.3")
        ax.set_aspect("equal", adjustable="datalim")
        _axes(ax, "$u_x$ [mm]", "$u_y$ [mm]", "Isolator orbit")
    else:
        ax.plot(h["ux"] * 1e3, h["Fx"] / 1e3, lw=0.8, color="C0")
        _axes(ax, "isolator displacement $u_x$ [mm]", "bearing force $F_x$ [kN]",
              "Isolator loop (one bearing)")
    ax = fig.add_subplot(gs[0, 1])
    if bi:
        ax.plot(h["ux"] * 1e3, h["Fx"] / 1e3, lw=0.8, color="C0", label="x")
        ax.plot(h["uy"] * 1e3, h["Fy"] / 1e3, lw=0.8, color="C1", label="y")
        _axes(ax, "isolator displacement [mm]", "bearing force [kN]",
              "Isolator loops (one bearing)")
        legend_below(ax, below=0.22)
    elif "ag_x" in h:
        ax.plot(t, h["ag_x"], lw=0.6, color="0.5")
        _axes(ax, "time [s]", "ground acceleration $a_{g,x}$ [m/s$^2$]", "Ground motion")
    else:  # the record is inside the structure model
        ax.plot(t, h["mu"], lw=0.6, color="C3")
        _axes(ax, "time [s]", "friction coefficient $\\mu$ [-]",
              "Mobilised friction (one bearing)")
    for col, (key, scale, label, what) in enumerate((
            ("u", 1e3, "isolator displacement [mm]", "Isolator displacement"),
            ("V", 1e-3, "base shear [kN]", "Base shear (all bearings)"))):
        ax = fig.add_subplot(gs[1, col])
        x, y = (f"{key}x", f"{key}y") if key == "V" else ("ux", "uy")
        ax.plot(t, np.asarray(h[x]) * scale, lw=0.8, color="C0", label="x")
        if bi:
            ax.plot(t, np.asarray(h[y]) * scale, lw=0.8, color="C1", label="y")
            legend_below(ax, below=0.22)
        _axes(ax, "time [s]", label, what)
    row = 2
    if building:
        ax = fig.add_subplot(gs[row, 0])
        ax.barh(range(len(pfa)), pfa, color="C2")
        ax.set_yticks(range(len(pfa)), ["base"] + [f"floor {i}" for i in range(1, len(pfa))])
        _axes(ax, "peak absolute acceleration [m/s$^2$]", "level", "Peak floor accelerations")
        ax = fig.add_subplot(gs[row, 1])
        if drift:
            stories = range(1, len(drift) + 1)
            ax.barh(stories, np.asarray(drift) * 1e3, color="C4")
            ax.set_yticks(stories, [f"story {i}" for i in stories])
        _axes(ax, "peak inter-story drift [mm]", "story", "Peak inter-story drifts")
        row += 1
    if energy_names:
        ax = fig.add_subplot(gs[row, :])
        for i, name in enumerate(energy_names):
            ax.plot(t, np.asarray(h[name]) / 1e3, lw=0.9, color=f"C{i}", label=name)
        _axes(ax, "time [s]", "energy [kJ]", "Energy balance")
        legend_right(ax)
    if title:
        fig.suptitle(title, fontsize=11)
    _write(fig, path)


class Signal(NamedTuple):
    """One output of :func:`plot_signals`: its name, its unit (None: none declared), its values
    at the times of the figure, and ``steps``: drawn as a staircase (a Boolean or an integer)."""

    name: str
    unit: str | None
    values: np.ndarray
    steps: bool = False


def plot_signals(t: np.ndarray, groups: Mapping[str, Sequence[Signal]],
                 path: str | os.PathLike[str], title: str = "") -> None:
    """Every signal against time ``t`` [s] written to ``path``: per group (a component of a
    co-simulation) one panel per unit, in the order they come, the unit on the y axis and the
    names in a legend to the right; at most :data:`SIGNALS_PER_PANEL` signals a panel (more
    are split over several) and :data:`MAX_PANELS` panels (the figure says how many it left
    out)."""
    plt = pyplot()
    t = np.asarray(t)
    panels: list[tuple[str, str | None, list[Signal]]] = []
    for group, signals in groups.items():
        by_unit: dict[str | None, list[Signal]] = {}
        for sig in signals:
            by_unit.setdefault(sig.unit, []).append(sig)
        for unit, sigs in by_unit.items():
            parts = range(0, len(sigs), SIGNALS_PER_PANEL)
            for k, i in enumerate(parts):
                label = group + (f" ({k + 1}/{len(parts)})" if len(parts) > 1 else "")
                panels.append((label, unit, sigs[i:i + SIGNALS_PER_PANEL]))
    left = len(panels) - MAX_PANELS
    panels = panels[:MAX_PANELS]
    fig, axs = plt.subplots(max(len(panels), 1), 1, figsize=(WIDTH, 0.8 + 2.1 * len(panels)),
                            squeeze=False)
    for ax, (label, unit, sigs) in zip(axs[:, 0], panels, strict=False):
        for i, sig in enumerate(sigs):
            ax.plot(t, np.asarray(sig.values, dtype=float), lw=0.8, color=f"C{i}",
                    label=sig.name, drawstyle="steps-post" if sig.steps else "default")
        _axes(ax, "time [s]", f"value [{unit}]" if unit else "value [no unit declared]",
              f"{label}: outputs" + (f" in {unit}" if unit else ""))
        legend_right(ax)
    if not panels:
        _axes(axs[0, 0], "time [s]", "value [-]", "No numeric outputs")
    note = (f"(the first {MAX_PANELS} panels; {left} more are not drawn, their columns are in "
            "the results)") if left > 0 else ""
    if title or note:
        fig.suptitle("\n".join(x for x in (title, note) if x), fontsize=11)
    _write(fig, path)


def plot_hybrid(hist: Mapping[str, np.ndarray], path: str | os.PathLike[str],
                title: str = "") -> None:
    """The figure of a hybrid test written to ``path``. ``hist``: per step of the record, its
    time ``t`` [s] (record time, not wall time), the displacement the structure wanted
    ``target``, the command sent ``command``, the measured ``u_measured`` [m] (NaN where a
    measurement was lost), the measured ``F_measured``, used ``F_used`` and twin ``F_twin``
    forces [N]; optionally ``u_reference`` [m], the monolithic analysis with the model."""
    plt = pyplot()
    t = np.asarray(hist["t"])
    um, fm = np.asarray(hist["u_measured"]), np.asarray(hist["F_measured"])
    fig, axs = plt.subplots(2, 2, figsize=(WIDTH, 6.6))
    ax = axs[0, 0]
    ax.plot(um * 1e3, fm / 1e3, lw=0.8, color="C0", label="measured (rig)")
    ax.plot(um * 1e3, np.asarray(hist["F_twin"]) / 1e3, lw=0.8, ls="--", color="C3",
            label="twin, along the measured path")
    _axes(ax, "isolator displacement $u_x$ [mm]", "bearing force $F_x$ [kN]",
          "Bearing loop on the rig")
    legend_below(ax)
    ax = axs[0, 1]
    if "u_reference" in hist:
        ax.plot(t, np.asarray(hist["u_reference"]) * 1e3, lw=0.8, color="0.6",
                label="monolithic analysis (model bearing)")
    ax.plot(t, np.asarray(hist["target"]) * 1e3, lw=0.8, color="C2", label="wanted by the "
            "structure")
    ax.plot(t, np.asarray(hist["command"]) * 1e3, lw=0.6, ls=":", color="C1", label="command")
    ax.plot(t, um * 1e3, lw=0.8, ls="--", color="C0", label="measured")
    _axes(ax, "time [s]", "isolator displacement $u_x$ [mm]", "Isolator displacement")
    legend_below(ax, ncol=2)
    ax = axs[1, 0]
    ax.plot(t, fm / 1e3, lw=0.8, color="C0", label="measured")
    ax.plot(t, np.asarray(hist["F_used"]) / 1e3, lw=0.6, ls=":", color="k",
            label="used by the integrator")
    ax.plot(t, np.asarray(hist["F_twin"]) / 1e3, lw=0.8, ls="--", color="C3", label="twin")
    _axes(ax, "time [s]", "bearing force $F_x$ [kN]", "Bearing force")
    legend_below(ax, ncol=3)
    ax = axs[1, 1]
    ax.plot(t, (um - np.asarray(hist["target"])) * 1e3, lw=0.7, color="C4")
    ax.axhline(0.0, color="0.7", lw=0.6)
    _axes(ax, "time [s]", "measured - wanted [mm]", "Tracking error (after compensation)")
    if title:
        fig.suptitle(title, fontsize=11)
    _write(fig, path)


__all__ = ["MAX_PANELS", "PLOT_FORMATS", "SIGNALS_PER_PANEL", "Signal", "plot_analysis",
           "PLOT_SUFFIXES", "plot_format", "plot_hybrid", "plot_signals", "plot_simulation"]
