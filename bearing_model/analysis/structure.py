"""Shear-type stick models on an isolation layer, and their JSON file format.

A structure file (JSON, SI units)::

    {"name": "3-story SCBF",
     "n_bearings": 4,
     "base_mass": 20000.0,
     "floors": [{"mass": 20000.0, "stiffness": 4.0e7, "height": 3.66},
                {"mass": 20000.0, "stiffness": 3.0e7, "height": 3.66},
                {"mass": 20000.0, "stiffness": 2.0e7, "height": 3.66}],
     "damping": {"type": "stiffness", "ratio": 0.01}}

``base_mass`` [kg] is the isolation-level slab just above the bearings; ``floors`` bottom up, each
with its mass [kg], the stiffness [N/m] of the story below it (optionally ``stiffness_y`` for the
y direction) and optionally the story height [m] (drift ratios are then reported too).
``damping`` (superstructure only, the bearings bring their own friction):

- ``{"type": "rayleigh", "ratio": z, "modes": [i, j]}``: ``C = a0 M_floors + a1 K_s`` with ratio
  ``z`` at modes i and j of the fixed-base superstructure (Sec. 2.3.2: 1 % at modes 1 and 2).
- ``{"type": "stiffness", "ratio": z}``: ``C = a1 K_s`` with ``a1 = 2 z / w_iso``, where ``w_iso``
  is the first circular frequency of the isolated structure with the isolation layer at its
  post-elastic stiffness W/R (Sec. 3.4.4, after Pant et al. 2013). ``"period"`` [s] overrides
  the isolated period used.
- ``{"type": "none"}``.

The total weight carried by the isolation layer is ``g (base_mass + sum of floor masses)``; the
``n_bearings`` identical bearings share it equally. The keys are :data:`STRUCTURE_KEYS` (the JSON
Schema bearing_model/schemas/structure.schema.json is made from them; docs/formats.md,
"Structure file").
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import InputError
from ..units import G
from ..validate import MAX_LOAD, Key, closest, number, plain, unknown_keys, with_format

#: most floors of a stick model [-]
MAX_FLOORS = 200
#: largest floor or base mass [kg] (the weight stays below MAX_LOAD) and story stiffness [N/m]
MAX_MASS = MAX_LOAD / G
MAX_STIFFNESS = 1e15
#: largest story height [m] the reader takes (a plausible one is 1-20 m: bearing_model.validate
#: refuses one in mm or cm with the hint)
MAX_HEIGHT = 1e5
#: the anchor of the structure file's format in docs/formats.md (the reader's errors point there)
STRUCTURE_FORMAT = "structure-file"

#: the keys of a floor (``floors[i]``)
FLOOR_KEYS: dict[str, Key] = {
    "mass": Key("number", "mass of the floor", "kg", required=True, gt=0, le=MAX_MASS),
    "stiffness": Key("number", "shear stiffness of the story below the floor", "N/m",
                     required=True, gt=0, le=MAX_STIFFNESS),
    "stiffness_y": Key("number", "the story's stiffness in y (given on one floor: the others' is"
                       " their stiffness)", "N/m", gt=0, le=MAX_STIFFNESS),
    "height": Key("number", "story height, on every floor or none (drift ratios are then"
                  " reported)", "m", gt=0, le=MAX_HEIGHT),
}
#: the damping of the superstructure (``damping.type`` selects the further keys)
DAMPING = Key("object", "superstructure damping (the bearings bring their own friction)",
              default={"type": "none"}, tag="type", keys={
                  "type": Key("string", "rayleigh: C = a0 M_floors + a1 K_s at two modes of the"
                              " fixed-base superstructure; stiffness: C = a1 K_s with a1 = 2 z /"
                              " w_iso of the isolated structure; none", default="none"),
              }, variants={
                  "rayleigh": {
                      "ratio": Key("number", "damping ratio z at both modes", "-", required=True,
                                   ge=0, lt=1),
                      "modes": Key("array", "the two distinct modes i, j (1-based)",
                                   default=[1, 2], min_items=2, max_items=2,
                                   items=Key("integer", ge=1)),
                  },
                  "stiffness": {
                      "ratio": Key("number", "damping ratio z at the isolated first mode", "-",
                                   required=True, ge=0, lt=1),
                      "period": Key("number", "isolated period used instead of the one computed"
                                    " with the isolators at W/R", "s", gt=0, le=1000),
                  },
                  "none": {},
              })
#: the damping types
DAMPING_TYPES = tuple(DAMPING.variants or ())
#: every key a damping block may have (its type's are checked when the model is built)
_DAMPING_KEYS = ("type", *dict.fromkeys(k for ks in (DAMPING.variants or {}).values() for k in ks))
#: the keys of a structure file (:func:`bearing_model.io.schemas.json_schema` makes its JSON
#: Schema from them)
STRUCTURE_KEYS: dict[str, Key] = {
    "name": Key("string", "a name for reports"),
    "description": Key("string", "free text"),
    "n_bearings": Key("integer", "identical bearings that share the weight equally", "-",
                      default=1, ge=1, le=10_000),
    "base_mass": Key("number", "mass of the isolation-level slab just above the bearings", "kg",
                     required=True, ge=0, le=MAX_MASS),
    "floors": Key("array", "the floors, bottom up", default=[], max_items=MAX_FLOORS,
                  items=Key("object", "a floor and the story below it", keys=FLOOR_KEYS)),
    "damping": DAMPING,
}


@dataclass(frozen=True)
class Structure:
    """Shear-type superstructure on ``n_bearings`` identical bearings (SI units)."""

    floor_masses: tuple[float, ...]
    story_stiffness: tuple[float, ...]
    base_mass: float
    n_bearings: int = 1
    story_stiffness_y: tuple[float, ...] | None = None
    story_heights: tuple[float, ...] | None = None
    damping: Mapping[str, Any] = field(default_factory=lambda: {"type": "none"})
    name: str = ""

    def __post_init__(self) -> None:
        n = len(self.floor_masses)
        if n > MAX_FLOORS:
            raise InputError(f"{n} floors, more than the {MAX_FLOORS} accepted", field="floors")
        if len(self.story_stiffness) != n:
            raise InputError("one story stiffness per floor is required", field="floors")
        for i, m in enumerate(self.floor_masses):
            if not (m > 0 and math.isfinite(m)):
                raise InputError(f"must be > 0 kg, got {plain(m)}", field=f"floors[{i}].mass")
            if m > MAX_MASS:
                raise InputError(f"must be <= {MAX_MASS:.6g} kg, got {plain(m)}",
                                 field=f"floors[{i}].mass")
        for name, ks in (
            ("stiffness", self.story_stiffness),
            ("stiffness_y", self.story_stiffness_y),
        ):
            if ks is None:
                continue
            if len(ks) != n:
                raise InputError("one value per floor is required", field=f"floors.{name}")
            for i, k in enumerate(ks):
                if not (0 < k <= MAX_STIFFNESS):
                    raise InputError(f"must be > 0 and <= {plain(MAX_STIFFNESS)} N/m, got "
                                     f"{plain(k)}", field=f"floors[{i}].{name}")
        if self.story_heights is not None:
            if len(self.story_heights) != n:
                raise InputError("one height > 0 m per floor", field="floors.height")
            for i, h in enumerate(self.story_heights):  # 1-20 m plausible: validate.structure
                if not (0 < h <= MAX_HEIGHT):
                    raise InputError(f"must be > 0 and <= {plain(MAX_HEIGHT)} m, got {plain(h)}",
                                     field=f"floors[{i}].height")
        if not (0 <= self.base_mass <= MAX_MASS):
            raise InputError(f"must be >= 0 and <= {MAX_MASS:.6g} kg, got {plain(self.base_mass)}",
                             field="base_mass")
        if not self.total_mass > 0:
            raise InputError("the structure has no mass: give base_mass or floors",
                             field="base_mass")
        if not self.total_mass <= MAX_MASS:
            raise InputError(f"total mass {self.total_mass:.6g} kg is more than {MAX_MASS:.6g} kg",
                             field="floors")
        if not (isinstance(self.n_bearings, int) and 1 <= self.n_bearings <= 10_000):
            raise InputError(
                f"must be an integer 1..10000, got {plain(self.n_bearings)}", field="n_bearings"
            )
        kind = self.damping.get("type", "none")
        if kind not in DAMPING_TYPES:
            raise InputError(
                f"unknown type {kind!r} ({', '.join(DAMPING_TYPES)})", field="damping.type"
            )
        unknown_keys(self.damping, ("type", *(DAMPING.variants or {})[kind]), "damping")
        if kind != "none":
            z = self.damping.get("ratio")
            if isinstance(z, bool) or not isinstance(z, (int, float)) or not (0 <= z < 1):
                raise InputError(f"must be a number in [0, 1), got {plain(z)}",
                                 field="damping.ratio")
        if "period" in self.damping:
            number(self.damping["period"], "damping.period", gt=0, le=1000)
        if kind == "rayleigh":
            modes = self.damping.get("modes", [1, 2])
            if (
                not isinstance(modes, (list, tuple))
                or len(modes) != 2
                or not all(isinstance(k, int) and not isinstance(k, bool) and 1 <= k <= max(n, 1)
                           for k in modes)
                or (n >= 2 and modes[0] == modes[1])
            ):
                raise InputError(f"two distinct mode numbers in 1..{n}", field="damping.modes")

    # ----------------------------------------------------------------------------- file
    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> Structure:
        if not isinstance(d, Mapping):
            raise InputError("structure must be a JSON object")
        unknown_keys(d, STRUCTURE_KEYS)
        floors = d.get("floors", [])
        if not isinstance(floors, list):
            raise InputError("must be a list of {mass, stiffness[, height]}", field="floors")
        if len(floors) > MAX_FLOORS:
            raise InputError(f"{len(floors)} floors, more than the {MAX_FLOORS} accepted",
                             field="floors")

        def num(obj: Mapping[str, Any], key: str, where: str) -> float:
            if key not in obj:
                raise InputError("missing", field=where)
            return number(obj[key], where)

        masses, ks, kys, hs = [], [], [], []
        for i, f in enumerate(floors):
            if not isinstance(f, Mapping):
                raise InputError("must be an object", field=f"floors[{i}]")
            unknown_keys(f, FLOOR_KEYS, f"floors[{i}]")
            masses.append(num(f, "mass", f"floors[{i}].mass"))
            ks.append(num(f, "stiffness", f"floors[{i}].stiffness"))
            kys.append(
                num(f, "stiffness_y", f"floors[{i}].stiffness_y") if "stiffness_y" in f else None
            )
            hs.append(num(f, "height", f"floors[{i}].height") if "height" in f else None)
        if "base_mass" not in d:
            raise InputError("missing", field="base_mass")
        nb = d.get("n_bearings", 1)
        if isinstance(nb, bool) or not isinstance(nb, int):
            raise InputError(f"must be an integer >= 1, got {plain(nb)}", field="n_bearings")
        damping = d.get("damping", {"type": "none"})
        if not isinstance(damping, Mapping):
            raise InputError("must be an object", field="damping")
        unknown_keys(damping, _DAMPING_KEYS, "damping")
        kind = damping.get("type", "none")
        if kind not in DAMPING_TYPES:
            raise InputError(f"unknown type {plain(kind)} ({', '.join(DAMPING_TYPES)})"
                             f"{closest(str(kind), DAMPING_TYPES)}",
                             field="damping.type")
        return cls(
            floor_masses=tuple(masses),
            story_stiffness=tuple(ks),
            base_mass=num(d, "base_mass", "base_mass"),
            n_bearings=nb,
            story_stiffness_y=None
            if all(k is None for k in kys)
            else tuple(k if k is not None else ks[i] for i, k in enumerate(kys)),
            story_heights=tuple(hs) if all(h is not None for h in hs) and hs else None,  # type: ignore[arg-type]
            damping=dict(damping),
            name=str(d.get("name", "")),
        )

    def to_dict(self) -> dict[str, Any]:
        floors = []
        for i, (m, k) in enumerate(zip(self.floor_masses, self.story_stiffness, strict=True)):
            f: dict[str, Any] = {"mass": m, "stiffness": k}
            if self.story_stiffness_y is not None:
                f["stiffness_y"] = self.story_stiffness_y[i]
            if self.story_heights is not None:
                f["height"] = self.story_heights[i]
            floors.append(f)
        return {
            "name": self.name,
            "n_bearings": self.n_bearings,
            "base_mass": self.base_mass,
            "floors": floors,
            "damping": dict(self.damping),
        }

    # ------------------------------------------------------------------------ derived
    @property
    def n_floors(self) -> int:
        return len(self.floor_masses)

    @property
    def total_mass(self) -> float:
        """Mass carried by the isolation layer [kg]."""
        return self.base_mass + float(sum(self.floor_masses))

    @property
    def total_weight(self) -> float:
        """Weight carried by the isolation layer [N]."""
        return G * self.total_mass

    def mass_matrix(self) -> np.ndarray:
        """Diagonal mass matrix [kg] of the levels 0 (base) .. n (roof), one direction."""
        return np.diag([self.base_mass, *self.floor_masses])

    def stiffness_matrix(self, direction: str = "x") -> np.ndarray:
        """Story stiffness matrix [N/m] on levels 0..n (base free; bearings not included)."""
        ks = (
            self.story_stiffness
            if direction == "x" or self.story_stiffness_y is None
            else (self.story_stiffness_y)
        )
        n = self.n_floors
        K = np.zeros((n + 1, n + 1))
        for i, k in enumerate(ks, start=1):
            K[i - 1, i - 1] += k
            K[i, i] += k
            K[i - 1, i] -= k
            K[i, i - 1] -= k
        return K

    def fixed_base_periods(self, direction: str = "x") -> np.ndarray:
        """Periods [s] of the superstructure with the base fixed, longest first."""
        if self.n_floors == 0:
            return np.zeros(0)
        from scipy.linalg import eigh  # only here: scipy costs ~0.2 s of `vfs analyze` start-up

        K = self.stiffness_matrix(direction)[1:, 1:]
        M = self.mass_matrix()[1:, 1:]
        w2 = eigh(K, M, eigvals_only=True)
        return 2 * np.pi / np.sqrt(w2)

    def isolated_periods(self, k_iso: float, direction: str = "x") -> np.ndarray:
        """Periods [s] with the isolation layer as a linear spring ``k_iso`` [N/m] (total)."""
        K = self.stiffness_matrix(direction)
        K[0, 0] += k_iso
        M = self.mass_matrix()
        if self.base_mass == 0:
            M = M + np.diag([1e-9 * self.total_mass] + [0.0] * self.n_floors)
        from scipy.linalg import eigh

        w2 = eigh(K, M, eigvals_only=True)
        return 2 * np.pi / np.sqrt(np.maximum(w2, 1e-300))

    def damping_matrix(self, k_iso: float | None = None, direction: str = "x") -> np.ndarray:
        """Superstructure damping matrix [N s/m] on levels 0..n (see module docstring).

        ``k_iso`` [N/m] is the post-elastic stiffness of the whole isolation layer, needed by the
        stiffness-proportional option unless the file gives ``period``.
        """
        n = self.n_floors
        kind = self.damping.get("type", "none")
        C = np.zeros((n + 1, n + 1))
        if kind == "none" or n == 0:
            return C
        z = float(self.damping["ratio"])
        K = self.stiffness_matrix(direction)
        if kind == "rayleigh":
            i, j = self.damping.get("modes", [1, 2])
            w = np.sort(2 * np.pi / self.fixed_base_periods(direction))
            wi, wj = w[i - 1], w[min(j, n) - 1]
            if n == 1:
                a0, a1 = 0.0, 2 * z / wi
            else:
                a0 = 2 * z * wi * wj / (wi + wj)
                a1 = 2 * z / (wi + wj)
            M = self.mass_matrix()
            M[0, 0] = 0.0  # mass term on the floors only, not on the isolation slab
            return a0 * M + a1 * K
        # stiffness proportional
        if "period" in self.damping:
            w1 = 2 * np.pi / float(self.damping["period"])
        else:
            if k_iso is None or not k_iso > 0:
                raise InputError(
                    "stiffness-proportional damping needs the isolated period: give damping.period",
                    field="damping.period",
                )
            w1 = 2 * np.pi / float(np.max(self.isolated_periods(k_iso, direction)))
        return (2 * z / w1) * K


def load_structure(source: str | os.PathLike[str] | Mapping[str, Any]) -> Structure:
    """Structure from a JSON file path or a dict."""
    if isinstance(source, Mapping):
        return Structure.from_dict(source)
    from ..io import in_file, load_json_or_toml

    p = Path(source)
    try:
        d = load_json_or_toml(p)
    except FileNotFoundError as exc:
        raise InputError(f"structure file not found: {p}") from exc
    except json.JSONDecodeError as exc:
        raise InputError(f"{p}: invalid JSON: {exc.msg} (line {exc.lineno})") from None
    except ValueError as exc:
        raise InputError(f"{p}: invalid structure file: {exc}") from None
    try:
        return Structure.from_dict(d)
    except InputError as exc:
        raise with_format(in_file(exc, p), STRUCTURE_FORMAT) from None


def uniform_structure(
    n_floors: int,
    floor_mass: float,
    story_stiffness: float,
    *,
    base_mass: float | None = None,
    n_bearings: int = 1,
    damping: Mapping[str, Any] | None = None,
    height: float | None = None,
) -> Structure:
    """Stick model with identical floors (handy for studies and benchmarks)."""
    return Structure(
        floor_masses=(float(floor_mass),) * n_floors,
        story_stiffness=(float(story_stiffness),) * n_floors,
        base_mass=float(floor_mass if base_mass is None else base_mass),
        n_bearings=n_bearings,
        story_heights=None if height is None else (float(height),) * n_floors,
        damping=dict(damping or {"type": "none"}),
    )
