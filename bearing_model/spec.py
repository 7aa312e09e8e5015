"""Bearing description: validated, immutable parameters of a VFS bearing, and the bearing file.

A bearing file is JSON (or TOML) in SI units, e.g. the seed's Table 2.5 group 2 prototype::

    {"radius_of_curvature": 4.5, "pad_radius": 0.10,
     "rings": [{"outer_radius": 0.15, "friction": {"law": "mokha", "mu_max": 0.070,
                                                    "mu_ratio": 0.5, "alpha": 20.0}},
               {"outer_radius": 0.45, "friction": {"law": "mokha", "mu_max": 0.092,
                                                    "mu_ratio": 0.5, "alpha": 20.0}}],
     "activation_displacement": 1e-5}

Optional keys: ``k_init`` [N/m] instead of ``activation_displacement`` [m];
``vertical: {"k_compression": N/m, "k_tension": N/m}``; ``iteration: {"max_iter": int,
"tol": relative tolerance on N}``; ``name``, ``description``; and free-form metadata blocks
``design``, ``calibration``, ``source`` that tools attach and the element ignores. The keys
are :func:`bearing_keys` (the JSON Schema bearing_model/schemas/bearing.schema.json is made from
them; docs/formats.md, "Bearing file").
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from .errors import BearingSpecError
from .friction import FrictionLaw, make_friction
from .validate import Key, closest, number, plain, unknown_keys, with_format

_META_KEYS = ("name", "description", "design", "calibration", "source")

#: largest finite radius of curvature [m] (larger: a flat surface, ``null``)
MAX_RADIUS_OF_CURVATURE = 1e6
#: largest friction coefficient of a ring at high speed [-] (a typo guard: sliding bearings have
#: 0.01..0.3; designs without limits may reach ~1)
MAX_MU = 2.0
#: largest number of normal-force iterations per trial [-]
MAX_ITER = 10_000
#: the anchor of the bearing file's format in docs/formats.md (the reader's errors point there)
BEARING_FORMAT = "bearing-file"


def bearing_keys() -> dict[str, Key]:
    """The keys of a bearing file (:mod:`bearing_model.io.schemas` makes its JSON Schema from
    them); the friction blocks' keys are those of the laws registered now
    (:func:`bearing_model.friction.friction_key`)."""
    from .friction import friction_key

    meta = "metadata kept with the file, ignored by the element"
    return {
        "name": Key("string", "a name for reports"),
        "description": Key("string", "free text"),
        "radius_of_curvature": Key("number", "R of the sliding surface (null: flat)", "m",
                                   required=True, nullable=True, gt=0,
                                   le=MAX_RADIUS_OF_CURVATURE),
        "pad_radius": Key("number", "r0 of the sliding pad, < R", "m", required=True, gt=0),
        "rings": Key("array", "the rings of the sliding surface from the centre out (ring 1 is"
                     " the central disc; the pad beyond the last ring carries no friction)",
                     required=True, min_items=1, items=Key("object", "a ring", keys={
                         "outer_radius": Key("number", "outer radius of the ring, strictly"
                                             " increasing, < R", "m", required=True, gt=0),
                         "friction": friction_key("the ring's friction law and its numbers"),
                     })),
        "activation_displacement": Key(
            "number", "d of the pre-sliding stiffness k_init = mu_1 W / d (mu_1: the first ring"
            " at high speed, W: the nominal vertical load), at most the last ring's outer"
            " radius; or give k_init", "m", nullable=True, gt=0, default=1e-5),
        "k_init": Key("number", "pre-sliding stiffness, instead of activation_displacement",
                      "N/m", nullable=True, gt=0),
        "vertical": Key("object", "vertical stiffnesses for displacement-controlled vertical"
                        " behaviour", nullable=True, keys={
                            "k_compression": Key("number", "in compression", "N/m", gt=0),
                            "k_tension": Key("number", "in tension", "N/m", ge=0),
                        }),
        "iteration": Key("object", "the normal-force iteration (Eq. 2.29)", nullable=True,
                         keys={
                             "max_iter": Key("integer", "most iterations per trial", "-",
                                             default=25, ge=1, le=MAX_ITER),
                             "tol": Key("number", "tolerance, relative to W", "-",
                                        default=1e-10, gt=0, lt=1),
                         }),
        "design": Key("", f"the design that made the bearing ({meta})"),
        "calibration": Key("", f"the calibration that fitted it ({meta})"),
        "source": Key("", f"where it comes from ({meta})"),
    }


def _names(key: Key | None) -> tuple[str, ...]:
    """The names of an object Key's keys."""
    return tuple(key.keys or ()) if key is not None else ()


_KEYS = bearing_keys()
#: the keys of a bearing file, of a ring, of ``vertical`` and of ``iteration``
_TOP_KEYS = tuple(_KEYS)
_RING_KEYS = _names(_KEYS["rings"].items)
_VERTICAL_KEYS = _names(_KEYS["vertical"])
_ITERATION_KEYS = _names(_KEYS["iteration"])


def _num(d: Mapping[str, Any], key: str, where: str | None = None) -> float:
    """``d[key]`` as a float (infinite allowed; the dataclass checks ranges), else
    :class:`BearingSpecError` naming ``where.key``."""
    return number(d[key], f"{where}.{key}" if where else key, error=BearingSpecError,
                  finite=False)


def _check_law(law: FrictionLaw, where: str) -> None:
    """Friction that the element can work with: ``mu_high`` in [0, MAX_MU] (the field named as
    the law's own key, e.g. ``mu_max``) and every number of the law finite."""
    d = law.to_dict()
    for k, v in d.items():
        if isinstance(v, float) and not math.isfinite(v):
            raise BearingSpecError(f"{where}.{k}", f"must be finite, got {plain(v)}")
    mu = law.mu_high
    if not 0 <= mu <= MAX_MU:
        key = next((k for k, v in d.items() if k != "law" and v == mu),
                   getattr(law, "mu_key", "mu"))
        raise BearingSpecError(f"{where}.{key}", f"friction coefficient must be in [0, "
                               f"{plain(MAX_MU)}], got {plain(mu)}")


def _friction_keys(d: Any, where: str) -> None:
    """A friction description's law and keys, named with the closest known one on a typo
    (the registry's dataclass laws; other laws check their own keys)."""
    import dataclasses

    from .friction import FRICTION_LAWS

    if not isinstance(d, Mapping):
        return  # make_friction names it
    law = d.get("law")
    if law not in FRICTION_LAWS:
        raise BearingSpecError(f"{where}.law", f"unknown friction law {plain(law)}"
                               f"{closest(str(law), FRICTION_LAWS)} (known: "
                               f"{', '.join(FRICTION_LAWS)})")
    cls = FRICTION_LAWS[law]
    if dataclasses.is_dataclass(cls):
        unknown_keys(d, ["law", *(f.name for f in dataclasses.fields(cls))], where,
                     error=BearingSpecError)


@dataclass(frozen=True)
class Ring:
    """A ring of the sliding surface: outer radius [m] and friction law."""

    outer_radius: float
    friction: FrictionLaw

    def to_dict(self) -> dict[str, Any]:
        return {"outer_radius": self.outer_radius, "friction": self.friction.to_dict()}


@dataclass(frozen=True)
class BearingSpec:
    """Validated description of a VFS bearing (SI units).

    ``radius_of_curvature`` R [m] of the sliding surface (``math.inf`` for a flat surface),
    ``pad_radius`` r0 [m], ``rings`` with strictly increasing outer radii [m];
    pre-sliding stiffness from ``activation_displacement`` d [m] (k_init = mu_1 W / d, with mu_1
    the first ring's high-speed friction and W the nominal vertical load) or ``k_init`` [N/m];
    vertical stiffnesses [N/m] for displacement-controlled vertical behaviour;
    ``max_iter``/``tol`` control the normal-force iteration (Eq. 2.29).
    """

    radius_of_curvature: float
    pad_radius: float
    rings: tuple[Ring, ...]
    activation_displacement: float | None = 1e-5
    k_init: float | None = None
    k_compression: float | None = None
    k_tension: float | None = None
    max_iter: int = 25
    tol: float = 1e-10
    meta: Mapping[str, Any] = field(default_factory=dict, compare=False)

    def __post_init__(self) -> None:
        R = self.radius_of_curvature
        if not R > 0:
            raise BearingSpecError("radius_of_curvature", f"must be > 0 m, got {plain(R)}")
        if math.isfinite(R) and R > MAX_RADIUS_OF_CURVATURE:
            raise BearingSpecError("radius_of_curvature", f"must be <= "
                                   f"{plain(MAX_RADIUS_OF_CURVATURE)} m (null: a flat surface), "
                                   f"got {plain(R)}")
        if not (self.pad_radius > 0 and math.isfinite(self.pad_radius)):
            raise BearingSpecError("pad_radius", f"must be > 0 m, got {plain(self.pad_radius)}")
        if not self.rings:
            raise BearingSpecError("rings", "at least one ring is required")
        prev = 0.0
        for i, ring in enumerate(self.rings):
            ro = ring.outer_radius
            if not (ro > prev and math.isfinite(ro)):
                what = "must be > 0 m" if i == 0 else f"must be > rings[{i - 1}].outer_radius"
                raise BearingSpecError(f"rings[{i}].outer_radius", f"{what}, got {plain(ro)}")
            prev = ro
            _check_law(ring.friction, f"rings[{i}].friction")
        last = self.rings[-1].outer_radius
        if math.isfinite(R) and last >= R:
            raise BearingSpecError(
                f"rings[{len(self.rings) - 1}].outer_radius", "must be < radius_of_curvature"
            )
        if math.isfinite(R) and not self.pad_radius < R:
            raise BearingSpecError("pad_radius", f"the pad must be smaller than the sliding "
                                   f"surface: must be < radius_of_curvature = {plain(R)} m, got "
                                   f"{plain(self.pad_radius)}")
        if (self.activation_displacement is None) == (self.k_init is None):
            raise BearingSpecError(
                "activation_displacement", "give exactly one of activation_displacement, k_init"
            )
        d = self.activation_displacement
        if d is not None and not (d > 0 and math.isfinite(d)):
            raise BearingSpecError("activation_displacement", f"must be > 0 m, got {plain(d)}")
        if d is not None and d > last:
            raise BearingSpecError("activation_displacement", f"must be <= the outer radius of "
                                   f"the last ring ({plain(last)} m), got {plain(d)}")
        if self.k_init is not None and not (self.k_init > 0 and math.isfinite(self.k_init)):
            raise BearingSpecError("k_init", f"must be > 0 N/m, got {plain(self.k_init)}")
        for name in ("k_compression", "k_tension"):
            v = getattr(self, name)
            if v is not None and not (v >= 0 and math.isfinite(v)):
                raise BearingSpecError(f"vertical.{name}", f"must be >= 0 N/m, got {plain(v)}")
        if self.k_compression is not None and not self.k_compression > 0:
            raise BearingSpecError("vertical.k_compression", "must be > 0 N/m")
        if not (isinstance(self.max_iter, int) and 1 <= self.max_iter <= MAX_ITER):
            raise BearingSpecError("iteration.max_iter", f"must be an integer 1..{MAX_ITER}, "
                                   f"got {plain(self.max_iter)}")
        if not (0 < self.tol < 1):
            raise BearingSpecError("iteration.tol", f"must be > 0 and < 1, got {plain(self.tol)}")

    # -- derived quantities -------------------------------------------------------------------
    @property
    def n_rings(self) -> int:
        return len(self.rings)

    @property
    def outer_radii(self) -> tuple[float, ...]:
        return tuple(r.outer_radius for r in self.rings)

    @property
    def stroke(self) -> float:
        """Displacement [m] at which the pad starts to leave the outermost ring (r_n - r0)."""
        return self.rings[-1].outer_radius - self.pad_radius

    def k_initial(self, weight: float) -> float:
        """Pre-sliding stiffness [N/m] for nominal vertical load ``weight`` [N]."""
        if self.k_init is not None:
            return self.k_init
        if not weight > 0:
            raise BearingSpecError("weight", f"nominal vertical load must be > 0 N, got {weight}")
        mu1 = self.rings[0].friction.mu_high
        if not mu1 > 0:
            raise BearingSpecError(
                "k_init",
                "first ring has zero friction: give k_init instead of activation_displacement",
            )
        assert self.activation_displacement is not None
        return mu1 * weight / self.activation_displacement

    # -- (de)serialisation ------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        """The bearing-file form (JSON-serialisable), metadata blocks included."""
        d: dict[str, Any] = {}
        for k in _META_KEYS[:2]:
            if k in self.meta:
                d[k] = self.meta[k]
        d["radius_of_curvature"] = (
            self.radius_of_curvature if math.isfinite(self.radius_of_curvature) else None
        )
        d["pad_radius"] = self.pad_radius
        d["rings"] = [r.to_dict() for r in self.rings]
        if self.k_init is not None:
            d["k_init"] = self.k_init
        else:
            d["activation_displacement"] = self.activation_displacement
        vert = {
            k: v
            for k, v in (("k_compression", self.k_compression), ("k_tension", self.k_tension))
            if v is not None
        }
        if vert:
            d["vertical"] = vert
        if (self.max_iter, self.tol) != (25, 1e-10):
            d["iteration"] = {"max_iter": self.max_iter, "tol": self.tol}
        for k in _META_KEYS[2:]:
            if k in self.meta:
                d[k] = self.meta[k]
        return d

    def replace(self, **changes: Any) -> BearingSpec:
        """A copy with some fields changed (validated again)."""
        import dataclasses

        return dataclasses.replace(self, **changes)

    @classmethod
    def from_dict(cls, d: Any) -> BearingSpec:
        """Validate a bearing description; :class:`BearingSpecError` names the offending key."""
        if not isinstance(d, Mapping):
            raise BearingSpecError("bearing", "must be a JSON object")
        unknown_keys(d, sorted(_TOP_KEYS), error=BearingSpecError)
        for key in ("radius_of_curvature", "pad_radius", "rings"):
            if key not in d:
                raise BearingSpecError(key, "missing")
        R = math.inf if d["radius_of_curvature"] is None else _num(d, "radius_of_curvature")
        rings_in = d["rings"]
        if not isinstance(rings_in, list):
            raise BearingSpecError("rings", "must be a list")
        rings = []
        for i, rd in enumerate(rings_in):
            where = f"rings[{i}]"
            if not isinstance(rd, Mapping):
                raise BearingSpecError(where, "must be an object")
            unknown_keys(rd, _RING_KEYS, where, error=BearingSpecError)
            for key in _RING_KEYS:
                if key not in rd:
                    raise BearingSpecError(f"{where}.{key}", "missing")
            _friction_keys(rd["friction"], f"{where}.friction")
            rings.append(
                Ring(
                    _num(rd, "outer_radius", where),
                    make_friction(rd["friction"], f"{where}.friction"),
                )
            )
        act = d.get("activation_displacement")
        k_init = d.get("k_init")
        if act is None and k_init is None:
            act = 1e-5
        vert = d.get("vertical", {}) or {}
        if not isinstance(vert, Mapping):
            raise BearingSpecError("vertical", "must be an object")
        unknown_keys(vert, _VERTICAL_KEYS, "vertical", error=BearingSpecError)
        it = d.get("iteration", {}) or {}
        if not isinstance(it, Mapping):
            raise BearingSpecError("iteration", "must be an object")
        unknown_keys(it, _ITERATION_KEYS, "iteration", error=BearingSpecError)
        max_iter = it.get("max_iter", 25)
        if isinstance(max_iter, bool) or not isinstance(max_iter, int):
            raise BearingSpecError("iteration.max_iter",
                                   f"must be an integer, got {plain(max_iter)}")
        return cls(
            radius_of_curvature=R,
            pad_radius=_num(d, "pad_radius"),
            rings=tuple(rings),
            activation_displacement=None
            if act is None
            else _num({"activation_displacement": act}, "activation_displacement"),
            k_init=None if k_init is None else _num(d, "k_init"),
            k_compression=_num(vert, "k_compression", "vertical")
            if "k_compression" in vert
            else None,
            k_tension=_num(vert, "k_tension", "vertical") if "k_tension" in vert else None,
            max_iter=max_iter,
            tol=_num(it, "tol", "iteration") if "tol" in it else 1e-10,
            meta={k: d[k] for k in _META_KEYS if k in d},
        )


def load_bearing(source: str | Path | Mapping[str, Any]) -> BearingSpec:
    """Load a bearing from a preset name, a ``.json``/``.toml`` file path, or a mapping."""
    if isinstance(source, Mapping):
        return BearingSpec.from_dict(source)
    from .presets import PRESETS

    s = str(source)
    if s in PRESETS:
        return BearingSpec.from_dict(PRESETS[s])
    p = Path(s)
    if not p.exists():
        raise BearingSpecError(
            "bearing", f"'{s}' is neither a file nor a preset{closest(s, PRESETS)} (presets: "
            f"{', '.join(PRESETS)})"
        )
    from .io import load_json_or_toml

    try:
        data = load_json_or_toml(p)
    except ValueError as exc:
        kind = "TOML" if p.suffix.lower() == ".toml" else "JSON"
        raise BearingSpecError("bearing", f"{p}: invalid {kind}: {exc}") from None
    except OSError as exc:
        raise BearingSpecError("bearing", f"{p}: cannot read: {exc.strerror or exc}") from None
    try:
        return BearingSpec.from_dict(data)
    except BearingSpecError as exc:
        raise with_format(exc, BEARING_FORMAT) from None


def save_bearing(spec: BearingSpec, path: str | Path) -> None:
    """Write a bearing file (JSON), atomically."""
    from .io import atomic_write

    with atomic_write(path) as fh:
        json.dump(spec.to_dict(), fh, indent=2)
        fh.write("\n")


def list_presets() -> list[str]:
    from .presets import PRESETS

    return list(PRESETS)
