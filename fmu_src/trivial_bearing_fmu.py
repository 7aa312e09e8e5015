"""Trivial pythonfmu FMU with VFSBearing's inputs and outputs (benchmark baseline only).

Outputs are a linear spring/damper of the inputs (Fx = k ux + c vx, ...): it measures the cost of
the pythonfmu/FMI call machinery, against which benchmarks/bench_fmu.py compares VFSBearing.
"""

from __future__ import annotations

from typing import Any

from pythonfmu import Boolean, Fmi2Causality, Fmi2Slave, Fmi2Variability, Real

UNITS = {
    "ux": "m", "uy": "m", "vx": "m/s", "vy": "m/s", "W": "N", "Fx": "N", "Fy": "N", "N": "N",
    "mu": "1", "r": "m", "uncovered": "1", "k_xx": "N/m", "k_xy": "N/m", "k_yy": "N/m",
}


class TrivialBearing(Fmi2Slave):
    """Linear spring with VFSBearing's interface (benchmark baseline)."""

    author = "vfs-twin"
    description = "Trivial linear spring with the VFSBearing interface (benchmark baseline)."

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        self.modelName = "TrivialBearing"
        for n in ("ux", "uy", "vx", "vy", "Fx", "Fy", "N", "mu", "r", "uncovered",
                  "k_xx", "k_xy", "k_yy"):
            setattr(self, n, 0.0)
        self.W = 1.0e6
        self.sliding = False
        inp = dict(causality=Fmi2Causality.input, variability=Fmi2Variability.continuous)
        out = dict(causality=Fmi2Causality.output, variability=Fmi2Variability.continuous)
        for n in ("ux", "uy", "vx", "vy", "W"):
            self.register_variable(Real(n, description=f"input {n}", **inp), nested=False)
        for n in ("Fx", "Fy", "N", "mu", "r", "uncovered", "k_xx", "k_xy", "k_yy"):
            self.register_variable(Real(n, description=f"output {n}", **out), nested=False)
        self.register_variable(
            Boolean("sliding", description="output sliding", causality=Fmi2Causality.output,
                    variability=Fmi2Variability.discrete),
            nested=False,
        )

    def do_step(self, current_time: float, step_size: float) -> bool:
        k = 1.0e6
        self.Fx = k * self.ux + 1.0e3 * self.vx
        self.Fy = k * self.uy + 1.0e3 * self.vy
        self.N = self.W
        self.mu = 0.05
        self.r = (self.ux * self.ux + self.uy * self.uy) ** 0.5
        self.uncovered = 0.0
        self.sliding = self.r > 0.0
        self.k_xx = k
        self.k_xy = 0.0
        self.k_yy = k
        return True
