"""The communication points of a co-simulation run (:func:`time_grid`) and the default step of
one FMU (:func:`default_step`), as ``fmpy.simulate_fmu`` takes them; used by
:func:`fmu_src.system.run_system` and ``vfs cosim``."""

from __future__ import annotations

import math
from typing import Any


def time_grid(start: float, stop: float, h: float, variable_step: bool) -> list[float]:
    """The communication points start + k h up to ``stop``, as ``fmpy.simulate_fmu`` takes
    them (a last shorter step to ``stop`` only when every FMU can handle a variable step)."""
    times = [start]
    n = 0
    while True:
        t = times[-1]
        if t > stop or math.isclose(t, stop):
            return times
        nxt = start + (n + 1) * h
        if nxt > stop and not math.isclose(nxt, stop):
            if not variable_step:
                return times
            nxt = stop
        times.append(nxt)
        n += 1


def default_step(md: Any, start: float, stop: float, thin: bool = True) -> float:
    """The output interval ``fmpy.simulate_fmu`` would take for this FMU alone: its
    fixedInternalStepSize, else the DefaultExperiment's stepSize, doubled until at most 1000
    steps (``thin``; a coupled system takes the step as declared); else fmpy's
    auto_interval."""
    from fmpy.util import auto_interval

    cs, ex = md.coSimulation, md.defaultExperiment
    h = None
    if cs is not None and getattr(cs, "fixedInternalStepSize", None) is not None:
        h = float(cs.fixedInternalStepSize)
    elif ex is not None and ex.stepSize is not None:
        h = float(ex.stepSize)
    if h is None:
        return float(auto_interval(stop - start))
    while thin and (stop - start) / h > 1000:
        h *= 2
    return h


__all__ = ["default_step", "time_grid"]
