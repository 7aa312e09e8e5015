"""Figure helpers shared by every figure the project draws (matplotlib, imported lazily).

The conventions (docs/gallery/README.md shows every figure):

- a figure is drawn at report size: :data:`WIDTH` inches wide (a text-width figure), written at
  :data:`DPI` (so a PNG is viewed 1:1 on screen at the size it prints);
- every panel has a title saying what it shows, axis labels carry units in brackets;
- legends sit outside the data (:func:`legend_below`, :func:`legend_right`);
- log axes get labelled ticks wherever the range is (:func:`log_ticks`): never an axis whose only
  label is "1".
"""

from __future__ import annotations

import math
from typing import Any

from . import FIGURE_DPI as DPI
from . import save_figure

#: width of a full text-width figure [in]; half-width figures use WIDTH / 2
WIDTH = 7.5

#: mantissas tried for labelled log ticks, coarse to fine
_MANTISSAS = ((1.0,), (1.0, 2.0, 5.0), (1.0, 1.5, 2.0, 3.0, 5.0, 7.0),
              (1.0, 1.2, 1.5, 2.0, 2.5, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0))


def pyplot() -> Any:
    """``matplotlib.pyplot`` on the non-interactive Agg backend (figures are only written)."""
    import matplotlib

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    return plt


def log_tick_values(lo: float, hi: float, at_least: int = 3) -> list[float]:
    """Tick values for a log axis spanning ``lo..hi`` (> 0): the coarsest of the 1 / 1-2-5 /
    1-1.5-2-3-5-7 / 1..9 series that puts at least ``at_least`` ticks inside the range (the
    finest series otherwise)."""
    if not (lo > 0 and hi > 0):
        raise ValueError(f"log axis range must be positive, got {lo!r}..{hi!r}")
    lo, hi = min(lo, hi), max(lo, hi)
    ticks: list[float] = []
    for subs in _MANTISSAS:
        ticks = [float(f"{m * 10.0**e:.12g}")
                 for e in range(math.floor(math.log10(lo)) - 1, math.ceil(math.log10(hi)) + 1)
                 for m in subs if lo * (1 - 1e-9) <= m * 10.0**e <= hi * (1 + 1e-9)]
        if len(ticks) >= at_least:
            break
    return ticks


def log_ticks(ax: Any, axis: str = "y", at_least: int = 3) -> None:
    """Label a log axis of ``ax`` (``"x"`` or ``"y"``) with plain numbers (0.5, 1, 2, ...) at
    :func:`log_tick_values` of its current limits; unlabelled minor ticks stay. Call it after the
    data are drawn (and limits set)."""
    from matplotlib.ticker import FixedLocator, FuncFormatter, LogLocator, NullFormatter

    a = ax.yaxis if axis == "y" else ax.xaxis
    lo, hi = ax.get_ylim() if axis == "y" else ax.get_xlim()
    ticks = log_tick_values(lo, hi, at_least)
    a.set_major_locator(FixedLocator(ticks))
    a.set_major_formatter(FuncFormatter(lambda v, _pos: f"{v:g}"))
    a.set_minor_locator(LogLocator(subs="all"))
    a.set_minor_formatter(NullFormatter())


def label_axes(ax: Any, xlabel: str, ylabel: str, title: str,
               title_size: float | None = None) -> None:
    """Axis labels (with their units), the panel's title (``title_size`` [pt]; default the
    axes' title size) and the grid of ``ax``."""
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    if title_size is None:
        ax.set_title(title)
    else:
        ax.set_title(title, fontsize=title_size)
    ax.grid(alpha=0.3)


def legend_below(ax: Any, ncol: int | None = None, fontsize: float = 8, below: float = 0.16,
                 **kw: Any) -> Any:
    """A legend under the axes of ``ax`` (below the x label), outside the data; ``ncol``
    default: up to 3 entries per row; ``below``: its top under the axes, in axes heights."""
    handles, labels = ax.get_legend_handles_labels()
    if not handles:
        return None
    n = ncol or min(3, len(handles))
    return ax.legend(handles, labels, loc="upper center", bbox_to_anchor=(0.5, -below), ncol=n,
                     fontsize=fontsize, frameon=False, **kw)


def legend_right(ax: Any, fontsize: float = 8, **kw: Any) -> Any:
    """A legend to the right of the axes of ``ax``, outside the data."""
    handles, labels = ax.get_legend_handles_labels()
    if not handles:
        return None
    return ax.legend(handles, labels, loc="upper left", bbox_to_anchor=(1.02, 1.0),
                     fontsize=fontsize, frameon=False, borderaxespad=0.0, **kw)


__all__ = ["DPI", "WIDTH", "legend_below", "legend_right", "log_tick_values", "log_ticks",
           "pyplot", "save_figure"]
