"""A friction law that exists only for the tests, defined here and nowhere else: the
exponential law written in the kernel's own numbers, ``mu = mu_fast - drop exp(-rate v)`` with
``drop`` per ring. Its kernel form is the existing exponential kind, so that registering it
(:func:`bearing_model.register_law`) is all a law of that kind needs."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from bearing_model import BearingSpecError, LawBase, LawParameter
from bearing_model.friction import KERNEL_EXP, OpenSeesForm

NAME = "test_exp_drop"


@dataclass(frozen=True)
class ExpDrop(LawBase):
    """``mu = mu_fast - drop exp(-rate v)``: ``mu_fast`` [-] at high speed, ``drop`` [-] in
    [0, mu_fast) the friction lost at rest, ``rate`` [s/m] >= 0."""

    mu_fast: float
    drop: float
    rate: float
    law: ClassVar[str] = NAME
    mu_key: ClassVar[str] = "mu_fast"
    parameters: ClassVar[tuple[LawParameter, ...]] = (
        LawParameter("mu_fast", "-", "friction at high speed", "ring", (1e-4, 0.6), 0.05),
        LawParameter("drop", "-", "friction lost at rest", "ring", (0.0, 0.3), 0.02, 0.0),
        LawParameter("rate", "s/m", "transition rate", "shared", (0.5, 2000.0), 30.0, 20.0),
    )

    def __post_init__(self) -> None:
        if not 0.0 <= self.drop < max(self.mu_fast, 1e-300):
            if not (self.drop == 0.0 and self.mu_fast == 0.0):
                raise BearingSpecError("drop", f"must be in [0, mu_fast), got {self.drop}")
        if self.rate < 0:
            raise BearingSpecError("rate", f"must be >= 0 s/m, got {self.rate}")

    def evaluate(self, speed: float, normal: float) -> tuple[float, float, float]:
        e = math.exp(-self.rate * speed)
        return self.mu_fast - self.drop * e, self.drop * self.rate * e, 0.0

    @classmethod
    def mu_of(cls, p: Mapping[str, Any], speed: Any) -> np.ndarray:
        return p["mu_fast"] - p["drop"] * np.exp(-p["rate"] * np.asarray(speed))

    def kernel_form(self) -> tuple[int, tuple[float, ...]]:
        return KERNEL_EXP, (self.mu_fast, self.drop, self.rate)

    @classmethod
    def from_exp(cls, p: tuple[float, ...]) -> ExpDrop:
        return cls(p[0], p[1], p[2])

    def opensees(self) -> OpenSeesForm:
        return OpenSeesForm("frictionModel",
                            ("VelDependent", self.mu_fast - self.drop, self.mu_fast, self.rate))

    @property
    def mu_high(self) -> float:
        return self.mu_fast
