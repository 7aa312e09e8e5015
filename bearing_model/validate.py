"""Validation of user-supplied numbers: the one layer every boundary uses (bearing, protocol,
rig, study and structure files, CLI options, Python API options).

Each checker raises the caller's own error type through an ``error(field, message)`` factory,
so a bearing file reports :class:`~bearing_model.errors.BearingSpecError`, a protocol a
``RigError`` and so on, always naming the field. Numbers in messages are printed as plain
Python numbers (never numpy reprs).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

from .errors import InputError, VFSError

#: ``error(field, message) -> exception`` (the exception is raised by the checker).
ErrorFactory = Callable[[str, str], Exception]

_MISSING: Any = object()


def input_error(field: str, message: str) -> VFSError:
    """Default factory: :class:`InputError` naming ``field``."""
    return InputError(message, field=field)


def plain(v: Any) -> str:
    """A user value as people write it: ``0.011`` rather than ``np.float64(0.011)``."""
    try:
        import numpy as np

        if isinstance(v, np.generic):
            v = v.item()
    except ImportError:  # pragma: no cover - numpy is a core dependency
        pass
    if isinstance(v, float):
        return repr(v) if math.isfinite(v) else str(v)
    return repr(v)


def number(
    value: Any,
    field: str,
    *,
    error: ErrorFactory = input_error,
    finite: bool = True,
    allow_nan: bool = False,
    gt: float | None = None,
    ge: float | None = None,
    lt: float | None = None,
    le: float | None = None,
    integer: bool = False,
    what: str = "a number",
) -> float:
    """``value`` as a float, or ``error(field, ...)`` raised: not a number (bools and strings
    are refused), NaN (unless ``allow_nan``), infinite (when ``finite``), or outside the bounds
    ``gt`` / ``ge`` / ``lt`` / ``le``. ``integer`` demands a whole number (returned as float)."""
    try:
        import numpy as np

        if isinstance(value, np.generic):
            value = value.item()
    except ImportError:  # pragma: no cover
        pass
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise error(field, f"must be {what}, got {plain(value)}")
    v = float(value)
    if math.isnan(v):
        if allow_nan:
            return v
        raise error(field, f"must be {what}, got nan")
    if finite and not math.isfinite(v):
        raise error(field, f"must be finite, got {plain(v)}")
    if integer and math.isfinite(v) and v != int(v):
        raise error(field, f"must be a whole number, got {plain(value)}")
    if gt is not None and not v > gt:
        raise error(field, f"must be > {plain(gt)}, got {plain(value)}")
    if ge is not None and not v >= ge:
        raise error(field, f"must be >= {plain(ge)}, got {plain(value)}")
    if lt is not None and not v < lt:
        raise error(field, f"must be < {plain(lt)}, got {plain(value)}")
    if le is not None and not v <= le:
        raise error(field, f"must be <= {plain(le)}, got {plain(value)}")
    return v


def key_number(
    d: Mapping[str, Any],
    key: str,
    where: str | None = None,
    *,
    default: Any = _MISSING,
    error: ErrorFactory = input_error,
    **checks: Any,
) -> float:
    """``d[key]`` checked by :func:`number`, the field named ``where.key``. A missing key (or
    ``None``) gives ``default`` when one is given (returned unchecked), else
    ``error(field, "missing")``."""
    path = f"{where}.{key}" if where else key
    if key not in d or d[key] is None:
        if default is _MISSING:
            raise error(path, "missing")
        return default  # type: ignore[no-any-return]
    return number(d[key], path, error=error, **checks)


#: most samples of one time history (a record, a history, an analysis) [-]: 80 MB per column;
#: larger sizes are refused before memory is allocated
MAX_SAMPLES = 10_000_000
#: most columns of a CSV header (every reader's tables have a handful)
MAX_COLUMNS = 10_000
#: largest vertical load or weight accepted [N] (a million tonnes): beyond it a value is a typo,
#: and products such as k_init = mu W / d lose their meaning
MAX_LOAD = 1e10


def count(
    value: Any, field: str, *, error: ErrorFactory = input_error, ge: int = 0,
    le: int | None = None, what: str = "a whole number",
) -> int:
    """``value`` as an int (a whole float such as ``3.0`` is accepted), checked against ``ge``
    and ``le``; else ``error(field, ...)``."""
    return int(number(value, field, error=error, integer=True, ge=ge, le=le, what=what))


def samples(n: float, field: str, *, error: ErrorFactory = input_error,
            limit: int = MAX_SAMPLES) -> int:
    """``n`` samples of a time history, refused (naming ``field``) above ``limit`` before any
    memory is allocated; ``n`` may be a float (e.g. ``duration / dt``)."""
    if not (n <= limit):  # also NaN
        shown = plain(math.ceil(n)) if math.isfinite(n) else plain(n)
        raise error(field, f"needs {shown} samples, more than the {limit} accepted")
    return int(n)


def options(args: Any, checks: Mapping[str, Mapping[str, Any]], *,
            error: ErrorFactory = input_error) -> None:
    """Check command-line options after parsing: ``checks`` maps an argparse ``dest`` to the
    keyword arguments of :func:`number` (``integer=True`` for counts); an option that was not
    given (None) is skipped. Errors name the option as typed (``--n-bearings``)."""
    for dest, kw in checks.items():
        v = getattr(args, dest, None)
        if v is not None:
            number(v, "--" + dest.replace("_", "-"), error=error, **kw)


def closest_match(name: str, known: Any) -> str | None:
    """The one of ``known`` closest to ``name`` (difflib, cutoff 0.6), or None."""
    import difflib

    m = difflib.get_close_matches(str(name), [str(k) for k in known], n=1, cutoff=0.6)
    return m[0] if m else None


def closest(name: str, known: Any) -> str:
    """``" (did you mean 'x'?)"`` for the closest of ``known`` to ``name``, else ``""``."""
    m = closest_match(name, known)
    return f" (did you mean '{m}'?)" if m else ""


def unknown_keys(
    d: Mapping[str, Any], known: Any, where: str | None = None, *,
    error: ErrorFactory = input_error,
) -> None:
    """Raise ``error`` for the first key of ``d`` not in ``known``, naming it and the closest
    known key."""
    known = list(known)
    for k in d:
        if k not in known:
            path = f"{where}.{k}" if where else str(k)
            raise error(path, f"unknown key{closest(k, known)}")


# --- the formats of the description files (issue 30): their keys, declared beside each reader --

#: the page that documents the format and the JSON Schema of each description file
FORMATS_PAGE = "docs/formats.md"
#: :attr:`Key.default` of a key without a default
NO_DEFAULT: Any = _MISSING


@dataclass(frozen=True)
class Key:
    """One key of a description file (bearing, structure, protocol, rig, study) as its reader
    accepts it, declared in the reader's module (the one table of the format, whose key names
    the reader checks against): :mod:`bearing_model.io.schemas` makes the file's JSON Schema and
    the key table of docs/formats.md from it. The reader checks more than the table says (a pad
    smaller than R, increasing radii, ...).

    ``type`` the JSON type (``number``, ``integer``, ``string``, ``boolean``, ``array``,
    ``object``; ``""`` any value), ``nullable`` ``null`` accepted too (as absent, unless ``doc``
    says otherwise); ``doc`` its meaning, ``unit`` its SI unit (``-`` dimensionless);
    ``required``; ``default`` what an absent key means (documentation); the bounds ``ge``,
    ``gt``, ``le``, ``lt``; ``enum`` the values allowed. An array: ``items`` (the Key of each
    item), ``min_items``, ``max_items``. An object: ``keys`` (no other key is allowed; None: any
    content), and for an object whose keys depend on one of its values, ``tag`` (that key, in
    ``keys``) and ``variants`` (``{value: further keys}``; an absent ``tag`` is the variant of
    its ``default``). ``any_of``: the value has one of these forms instead."""

    type: str = ""
    doc: str = ""
    unit: str = ""
    required: bool = False
    default: Any = NO_DEFAULT
    nullable: bool = False
    ge: float | None = None
    gt: float | None = None
    le: float | None = None
    lt: float | None = None
    enum: tuple[Any, ...] = ()
    items: Key | None = None
    min_items: int | None = None
    max_items: int | None = None
    keys: Mapping[str, Key] | None = None
    tag: str = ""
    variants: Mapping[str, Mapping[str, Key]] | None = None
    any_of: tuple[Key, ...] = ()


def format_pointer(anchor: str) -> str:
    """`` (format: docs/formats.md#ANCHOR)``: where a file kind's format is documented."""
    return f" (format: {FORMATS_PAGE}#{anchor})"


def with_format(exc: Exception, anchor: str) -> Exception:
    """``exc`` (an error of a description file's reader) with :func:`format_pointer` at the end
    of its first line, its attributes (``field``, ``row``) kept."""
    pointer = format_pointer(anchor)
    text = str(exc)
    if pointer not in text:
        first, nl, rest = text.partition("\n")
        exc.args = (first + pointer + nl + rest,)
    return exc


# --- plausibility (issue 29): a wrong unit must not pass silently -----------------------------

#: the option that runs an input outside its plausible range anyway (every command that takes
#: physical numbers has it); a failed bearing (the pad wholly off the rings) is never accepted
ACCEPT = "--accept-unusual"


@dataclass(frozen=True)
class Plausible:
    """The plausible range ``lo <= |value| <= hi`` of one physical quantity (``what``, in
    ``unit``), and the likely unit slip on each side (``below``, ``above``: the hint)."""

    what: str
    unit: str
    lo: float
    hi: float
    below: str
    above: str


#: the vertical load of one real bearing, or its share of the weight [N]: 1 kN to 100 MN
LOAD = Plausible("the load of a real bearing", "N", 1e3, 1e8,
                 "in kN? multiply by 1000", "in mN, or a typo? divide by 1000")
#: peak ground acceleration of a record worth analysing [m/s^2]: about 0.05 g to 3 g
PGA = Plausible("the peak ground acceleration of a record", "m/s^2", 0.5, 30.0,
                "in g? multiply by 9.81", "in cm/s^2 (gal)? divide by 100")
#: peak displacement of a bearing history [m]: from 0.1 mm (the upper bound is the bearing's
#: own geometry, :func:`displacement_history`)
DISPLACEMENT = Plausible("the peak displacement of a bearing test", "m", 1e-4, math.inf,
                         "converted to m twice? multiply by 1000", "")
#: peak slider velocity of a history [m/s]: an earthquake moves a slider at 1-2 m/s
VELOCITY = Plausible("the peak slider velocity of a bearing test", "m/s", 0.0, 10.0, "",
                     "u in mm or cm, or t not in s?")


def _length(what: str, lo: float, hi: float) -> Plausible:
    """A length [m] from ``lo`` to ``hi``, with the length slips' hints (mm or cm)."""
    return Plausible(what, "m", lo, hi, "converted to m twice? multiply by 1000",
                     "in cm or mm? divide by 100 or 1000")


#: a design displacement or stroke [m]: 1 cm to 3 m
DESIGN_DISPLACEMENT = _length("a bearing's design displacement", 0.01, 3.0)
#: a pad or ring radius [m]: 1 cm to 5 m
BEARING_RADIUS = _length("a pad or ring radius", 0.01, 5.0)
#: a story height [m]: 1 m to 20 m
STORY_HEIGHT = _length("a story height", 1.0, 20.0)
#: a vibration period (T, T_L) [s]: 0.1 s to 20 s
PERIOD = Plausible("a structural period", "s", 0.1, 20.0, "in ks? multiply by 1000",
                   "in ms? divide by 1000")
#: a spectral acceleration in g (ASCE 7 S_DS, S_D1) [g]: 0.02 g to 4 g
SPECTRAL_G = Plausible("a design spectral acceleration", "g", 0.02, 4.0,
                       "S_DS and S_D1 are in g: is it in mg, or a fraction of g twice?",
                       "in m/s^2? divide by 9.81")
#: a speed threshold [m/s]: 0.01 mm/s to 1 m/s
SPEED_THRESHOLD = Plausible("a sliding-speed threshold", "m/s", 1e-5, 1.0,
                            "converted twice? multiply by 1000", "in mm/s? divide by 1000")
#: an effective damping ratio in percent [%]: 1 % to 100 %
DAMPING_PERCENT = Plausible("an effective damping ratio in percent", "%", 1.0, 100.0,
                            "a fraction? multiply by 100", "")
#: a contact pressure [Pa]: 0.1 MPa to 500 MPa
PRESSURE = Plausible("a contact pressure", "Pa", 1e5, 5e8, "in MPa? multiply by 1e6",
                     "in mPa, or a typo? divide by 1000")
#: an initial (ambient) surface temperature [degC]: -60 degC to 100 degC
TEMPERATURE = Plausible("an initial surface temperature", "degC", -60.0, 100.0, "",
                        "in K? subtract 273.15")
#: a story's shear stiffness in a stick model [N/m]: 100 kN/m to 1e10 N/m (the stiffest
#: stories of real isolated buildings are about 1e9-1e10 N/m)
STIFFNESS = Plausible("the story stiffness of a building", "N/m", 1e5, 1e10,
                      "in kN/m? multiply by 1000",
                      "a typo? the stiffest real stories are about 1e10 N/m")


#: the isolators' total vertical load over the model's own weight g x mass [-]
WEIGHT_SHARE = Plausible("the isolators' total W over the model's weight g x mass", "times",
                         0.5, 2.0, "W in kN? multiply by 1000", "masses in t? W in mN?")


def _g(v: float) -> str:
    return f"{v:.6g}"


def unusual(q: Plausible, value: float, field: str, *, label: str = "", where: str = "",
            signed: bool = False, error: ErrorFactory = input_error) -> Exception:
    """The error of a ``value`` outside ``q``'s range: one line naming the value (after
    ``label``, e.g. ``"peak |ag_x| = "``), where it is (``where``, e.g. ``" at row 4 (t = 0.03
    s)"``), the range, the likely unit slip and how to run it anyway."""
    a = value if signed else abs(value)
    low = a < q.lo
    hint = q.below if low else q.above
    rng = (f"up to {_g(q.hi)}" if q.lo <= 0 and not signed else
           f"from {_g(q.lo)}" if q.hi == math.inf else f"{_g(q.lo)} to {_g(q.hi)}")
    return error(field, f"{label}{_g(value)} {q.unit}{where} is {'below' if low else 'above'} "
                 f"the plausible range of {q.what} ({rng} {q.unit})"
                 + (f": {hint}" if hint else "") + f" ({ACCEPT} runs it anyway)")


def plausible(value: Any, field: str, q: Plausible, *, accept: bool = False, label: str = "",
              where: str = "", signed: bool = False, error: ErrorFactory = input_error) -> float:
    """``value`` (a number already checked by :func:`number`), or ``error(field, ...)`` when
    ``|value|`` is outside ``q``'s plausible range and ``accept`` is false. ``signed``: the
    range applies to the value itself (temperatures), not to its magnitude."""
    v = float(value)
    if accept or not math.isfinite(v) or (not signed and v <= 0.0):
        return v  # zero and negative values are for the field's own bounds to refuse
    if q.lo <= (v if signed else abs(v)) <= q.hi:
        return v
    raise unusual(q, v, field, label=label, where=where, signed=signed, error=error)


def plausible_options(args: Any, checks: Mapping[str, Plausible], *,
                      error: ErrorFactory = input_error) -> None:
    """:func:`plausible` on command-line options after :func:`options` (the given ones), unless
    ``args.accept_unusual``; errors name the option as typed (``--vertical-load``)."""
    accept = bool(getattr(args, "accept_unusual", False))
    for dest, q in checks.items():
        v = getattr(args, dest, None)
        if v is not None:
            plausible(v, "--" + dest.replace("_", "-"), q, accept=accept, error=error)


def _at(t: Any, k: int) -> str:
    return _at_row(k, float(t[k]))


def _at_row(k: int, tk: float) -> str:
    return f" at row {k + 1} (t = {_g(tk)} s)"


class Peak:
    """The largest of a column's magnitudes, its first row (0-based) and time, gathered over
    the chunks of a history (:meth:`update`) as ``numpy.argmax`` finds it in the whole."""

    __slots__ = ("row", "t", "value")

    def __init__(self) -> None:
        self.value, self.row, self.t = -math.inf, -1, math.nan

    def update(self, t: Any, a: Any, row0: int = 0) -> None:
        """Magnitudes ``a`` (non-negative) at times ``t`` of the rows after ``row0``."""
        import numpy as np

        if len(a):
            k = int(np.argmax(a))  # the first NaN, if any: as in the whole column
            v = a[k]
            if self.row < 0 or (self.value == self.value and (v > self.value or v != v)):
                self.value, self.row, self.t = float(v), row0 + k, float(t[k])


def check_peak(peak: Peak, field: str, q: Plausible, *, what: str = "", of: str = "",
               error: ErrorFactory = input_error) -> None:
    """:func:`series_peak` of a gathered :class:`Peak` (nothing for no rows or a zero peak)."""
    if peak.row < 0 or peak.value == 0.0 or q.lo <= peak.value <= q.hi:
        return
    raise unusual(q, peak.value, field, label=f"peak {what or '|' + field + '|'} = ",
                  where=_at_row(peak.row, peak.t) + of, error=error)


def series_peak(t: Any, values: Any, field: str, q: Plausible, *, accept: bool = False,
                what: str = "", of: str = "", error: ErrorFactory = input_error) -> None:
    """The peak ``|values|`` of a column (row ``k``, time ``t[k]``) checked against ``q``; an
    all-zero column is not checked (an absent component). ``what``: the quantity's name in the
    message (default ``|field|``); ``of``: where the column comes from (``" of
    --ground-motion gm.csv"``)."""
    import numpy as np

    if accept:
        return
    peak = Peak()
    peak.update(t, np.abs(np.asarray(values, dtype=float)))
    check_peak(peak, field, q, what=what, of=of, error=error)


def bearing(spec: Any, source: str, *, accept: bool = False,
            error: ErrorFactory = input_error) -> None:
    """A bearing's pad and ring radii (:data:`BEARING_RADIUS`) and its friction laws' reference
    pressure ``p_ref`` (:data:`PRESSURE`) and initial temperature ``temperature0``
    (:data:`TEMPERATURE`) against their plausible ranges (``source``: ``--bearing FILE``): a
    bearing file in mm or cm, a pressure in MPa, a temperature in K."""
    if accept:
        return
    where = f" in {source}"
    plausible(spec.pad_radius, "pad_radius", BEARING_RADIUS, where=where, error=error)
    for i, ring in enumerate(spec.rings):
        plausible(ring.outer_radius, f"rings[{i}].outer_radius", BEARING_RADIUS, where=where,
                  error=error)
        for key, q in (("p_ref", PRESSURE), ("temperature0", TEMPERATURE)):
            v = getattr(ring.friction, key, None)
            if isinstance(v, (int, float)):
                plausible(v, f"rings[{i}].friction.{key}", q, where=where,
                          signed=q is TEMPERATURE, error=error)


def structure(st: Any, source: str, *, accept: bool = False,
              error: ErrorFactory = input_error) -> None:
    """A stick model (:class:`bearing_model.analysis.structure.Structure`) against the
    plausible ranges: the weight per bearing ``g x mass / n_bearings`` (:data:`LOAD`: masses
    in t or g), each story stiffness, x and y (:data:`STIFFNESS`: in kN/m), and each story
    height (:data:`STORY_HEIGHT`: in mm or cm); ``source``: the option and file
    (``--structure s.json``)."""
    if accept:
        return
    where = f" of {source}"
    plausible(st.total_weight / st.n_bearings, source.split()[0], LOAD,
              label="the weight per bearing g x mass / n_bearings = ", where=where, error=error)
    for name, values, q in (("stiffness", st.story_stiffness, STIFFNESS),
                            ("stiffness_y", st.story_stiffness_y, STIFFNESS),
                            ("height", st.story_heights, STORY_HEIGHT)):
        for i, v in enumerate(values or ()):
            plausible(v, f"floors[{i}].{name}", q, where=where, error=error)


def isolators(isos: Any, weight: float, source: str, *, bearing_source: Any = None,
              accept: bool = False, error: ErrorFactory = input_error) -> None:
    """The isolators of a structure model (``vfs cosim --opensees``, ``vfs hybrid --structure
    MODEL.py``: :class:`bearing_model.analysis.opensees_cosim.Isolator`) against the plausible
    ranges: each given vertical load ``W`` (:data:`LOAD`), their sum against the model's own
    weight ``weight`` = g x mass [N] (:data:`WEIGHT_SHARE`: a W in kN of a 2 MN bearing is
    inside the load range, but a thousandth of the weight), and each bearing the model file
    names for its isolators other than ``bearing_source`` (:func:`bearing`). ``source`` names
    the model (``--opensees m.py``)."""
    if accept:
        return
    where = f" of {source}"
    for i, iso in enumerate(isos):
        if iso.W is not None:
            plausible(iso.W, f"isolators[{i}]", LOAD, label="W = ", where=where, error=error)
        if iso.source and iso.source != bearing_source:
            bearing(iso.spec, f"bearings[{i}] {iso.source}{where}", error=error)
    loads = [iso.W for iso in isos if iso.W is not None]
    if len(loads) == len(isos) and weight > 0:
        plausible(sum(loads) / weight, "isolators[0]", WEIGHT_SHARE, label="sum W / g x mass = ",
                  where=f"{where} ({_g(sum(loads))} N / {_g(weight)} N)", error=error)


def ground_motion(gm: Any, source: str, *, accept: bool = False, scale: float = 1.0,
                  components: tuple[str, ...] = ("ag_x", "ag_y", "ag_z"),
                  error: ErrorFactory = input_error) -> None:
    """Each component of a ground motion (``ag_x``, ``ag_y``, ``ag_z``; all-zero ones skipped)
    whose peak is outside :data:`PGA` is an error naming the column, the row, the time and the
    unit slip (``source``: the option and file, e.g. ``--ground-motion gm.csv``)."""
    of = f" of {source}" + (f" (after --scale {_g(scale)})" if scale != 1.0 else "")
    for name in components:
        a = getattr(gm, name, None)
        if a is not None:
            series_peak(gm.t, a, name, PGA, accept=accept, of=of, error=error)


class HistoryPeaks:
    """What :func:`displacement_history` and :func:`uncovered_warning` check, gathered over a
    history chunk by chunk (:meth:`update`; the slider speed by :meth:`update_speed`, whose rows
    may lag): the peaks of ``|u|``, ``|ux|``, ``|uy|`` and the speed, whether ``uy`` moves, and
    the first rows where the pad is partly or wholly off the outermost ring of radius
    ``outer_radius`` [m] (pad radius ``pad_radius`` [m])."""

    def __init__(self, outer_radius: float, pad_radius: float) -> None:
        self.stroke, self.failed = outer_radius - pad_radius, outer_radius + pad_radius
        self.outer_radius, self.pad_radius = outer_radius, pad_radius
        self.rows = 0
        self.r, self.ux, self.uy, self.speed = Peak(), Peak(), Peak(), Peak()
        self.uy_moves = False
        self.off: tuple[int, float] | None = None  # first row and time r > stroke
        self.gone: tuple[int, float] | None = None  # first row and time r >= failed

    def update_r(self, t: Any, r: Any) -> None:
        """The next rows' times ``t`` and displacement magnitudes ``r`` [m]."""
        import numpy as np

        row0 = self.rows
        self.r.update(t, r, row0)
        if self.off is None:
            i = np.flatnonzero(r > self.stroke)
            if i.size:
                self.off = (row0 + int(i[0]), float(t[i[0]]))
        if self.gone is None:
            i = np.flatnonzero(r >= self.failed)
            if i.size:
                self.gone = (row0 + int(i[0]), float(t[i[0]]))
        self.rows += len(r)

    def update(self, t: Any, ux: Any, uy: Any) -> None:
        """The next rows of the history: times ``t`` [s], displacements ``ux``, ``uy`` [m]."""
        import numpy as np

        row0 = self.rows
        self.ux.update(t, np.abs(ux), row0)
        self.uy.update(t, np.abs(uy), row0)
        self.uy_moves = self.uy_moves or bool(np.any(uy))
        self.update_r(t, np.hypot(ux, uy))

    def update_speed(self, t: Any, vx: Any, vy: Any, row0: int) -> None:
        """Slider velocities [m/s] of the rows after ``row0`` (times ``t``)."""
        import numpy as np

        self.speed.update(t, np.hypot(vx, vy), row0)

    def uncovered(self, then: str, row: bool = True) -> str | None:
        """The warning of :func:`uncovered_warning` for the rows gathered."""
        if self.off is None:
            return None

        def at(j: int, tj: float) -> str:
            return f"row {j + 1} (t = {_g(tj)} s)" if row else f"t = {_g(tj)} s"

        most = f"most at {at(self.r.row, self.r.t)} (|u| = {_g(self.r.value)} m)"
        if self.gone is not None:
            return (f"warning: the pad is wholly off the outermost ring (|u| >= r_n + r0 = "
                    f"{_g(self.failed)} m: the bearing has failed) from {at(*self.gone)}, "
                    f"{most}: {then}")
        return (f"warning: the pad is partly off the outermost ring (|u| > r_n - r0 = "
                f"{_g(self.stroke)} m) from {at(*self.off)}, {most}: {then}")


#: what :func:`displacement_history` says was done about a pad partly off the rings
UNCOVERED_COMPUTED = "computed, the uncovered fraction is column 'uncovered'"


def displacement_history(
    t: Any, ux: Any, uy: Any, R: float, outer_radius: float, pad_radius: float, *,
    accept: bool = False, source: str = "", error: ErrorFactory = input_error,
) -> str | None:
    """A displacement history against the bearing: the pad wholly off the outermost ring
    (``r >= r_n + r0``: the bearing has failed) or the slider at or beyond the surface's
    radius ``R`` is an error naming the row, the time and the likely unit (``--accept-unusual``
    does not accept it); a peak below :data:`DISPLACEMENT` and a peak slider velocity above
    :data:`VELOCITY` are unusual. Returns a one-line warning when the pad is partly off the
    outermost ring (computed; column ``uncovered``), else None. A history read in chunks:
    :class:`HistoryPeaks` and :func:`check_history_peaks`."""
    hp = _history_peaks(t, ux, uy, outer_radius, pad_radius, accept)
    return check_history_peaks(hp, R, accept=accept, source=source, error=error)


def _history_peaks(t: Any, ux: Any, uy: Any, outer_radius: float, pad_radius: float,
                   accept: bool) -> HistoryPeaks:
    """The :class:`HistoryPeaks` of a whole history (the speed only where it is checked)."""
    import numpy as np

    from .differences import history_derivative

    t = np.asarray(t, dtype=float)
    ux = np.asarray(ux, dtype=float)
    uy = np.zeros_like(ux) if uy is None else np.asarray(uy, dtype=float)
    hp = HistoryPeaks(outer_radius, pad_radius)
    hp.update(t, ux, uy)
    if t.size > 1 and not accept:
        hp.update_speed(t, history_derivative(t, ux), history_derivative(t, uy), 0)
    return hp


def check_history_peaks(hp: HistoryPeaks, R: float, *, accept: bool = False, source: str = "",
                        error: ErrorFactory = input_error) -> str | None:
    """:func:`displacement_history` of the gathered :class:`HistoryPeaks` of a history."""
    if hp.rows == 0:
        return None
    field = "ux,uy" if hp.uy_moves else "ux"
    peak = hp.r.value
    failed = hp.failed
    limit = min(failed, R)
    of = f" of {source}" if source else ""
    if peak >= limit:
        why = (f"takes the pad wholly off the outermost ring (|u| >= r_n + r0 = {_g(failed)} m: "
               "the bearing has failed)" if failed <= R else
               f"is outside the sliding surface (|u| >= R = {_g(R)} m)")
        hint = ("in mm? divide by 1000" if peak / 100 >= limit > peak / 1000 else
                "in cm or mm? divide by 100 or 1000" if peak / 100 < limit else "")
        raise error(field, f"|u| = {_g(peak)} m{_at_row(hp.r.row, hp.r.t)}{of} {why}"
                    + (f": {hint}" if hint else ""))
    if not accept:
        for name, c in (("ux", hp.ux), ("uy", hp.uy)):
            if 0.0 < c.value < DISPLACEMENT.lo:
                check_peak(c, name, DISPLACEMENT, of=of, error=error)
        if hp.rows > 1:
            check_peak(hp.speed, f"t,{field}", VELOCITY, what="slider speed",
                       of=of + " (from its t and u)", error=error)
    return hp.uncovered(UNCOVERED_COMPUTED)


def history(t: Any, ux: Any, uy: Any, W: Any, spec: Any, source: str, *, accept: bool = False,
            error: ErrorFactory = input_error) -> str | None:
    """A displacement history the bearing ``spec`` is driven along (``vfs simulate
    --history``, a ``vfs replay`` protocol): its vertical load ``W`` [N] (None: none given)
    against :data:`LOAD`, then :func:`displacement_history` (the pad off the rings, the
    displacement and speed ranges); ``source`` names it (``--history h.csv``). A history the
    element refuses anyway (non-finite values, time not increasing) is left to it to name.
    Returns the one-line warning of a partly uncovered pad, else None. A history read in
    chunks: :class:`HistoryPeaks`, :class:`Peak` and :func:`check_history`."""
    import numpy as np

    t = np.asarray(t, dtype=float)
    arrays = [np.asarray(a, dtype=float) for a in (t, ux, uy, W) if a is not None]
    if not (all(np.all(np.isfinite(a)) for a in arrays) and np.all(np.diff(t) > 0)):
        return None
    w_peak = None
    if W is not None:
        w_peak = Peak()
        w_peak.update(t, np.abs(np.asarray(W, dtype=float)))
    hp = _history_peaks(t, ux, uy, spec.rings[-1].outer_radius, spec.pad_radius, accept)
    return check_history(w_peak, hp, spec, source, accept=accept, error=error)


def check_history(w_peak: Peak | None, hp: HistoryPeaks, spec: Any, source: str, *,
                  accept: bool = False, error: ErrorFactory = input_error) -> str | None:
    """:func:`history` of the gathered peaks of a history (``w_peak``: of ``|W|``, None
    without a W column) whose time increases."""
    if w_peak is not None and not accept:
        check_peak(w_peak, "W", LOAD, of=f" of {source}", error=error)
    return check_history_peaks(hp, spec.radius_of_curvature, accept=accept, source=source,
                               error=error)


def uncovered_warning(t: Any, r: Any, outer_radius: float, pad_radius: float, then: str,
                      row: bool = True) -> str | None:
    """One warning line when the displacement ``r`` [m] takes the pad partly off the outermost
    ring (``r > r_n - r0``) or wholly off it (``r >= r_n + r0``: the bearing has failed),
    naming the first row and time and the peak; ``then``: what was done about it. None when
    the pad stays on the rings."""
    import numpy as np

    hp = HistoryPeaks(outer_radius, pad_radius)
    hp.update_r(np.asarray(t, dtype=float), np.asarray(r, dtype=float))
    return hp.uncovered(then, row)


__all__ = ["ACCEPT", "BEARING_RADIUS", "DAMPING_PERCENT", "DESIGN_DISPLACEMENT", "DISPLACEMENT",
           "FORMATS_PAGE", "HistoryPeaks", "Key", "LOAD", "MAX_LOAD", "MAX_SAMPLES", "NO_DEFAULT",
           "PERIOD", "PGA", "PRESSURE", "Peak", "SPECTRAL_G", "SPEED_THRESHOLD", "STIFFNESS",
           "STORY_HEIGHT", "TEMPERATURE", "UNCOVERED_COMPUTED", "VELOCITY", "ErrorFactory",
           "Plausible", "check_history", "check_history_peaks", "check_peak", "closest",
           "bearing", "count", "displacement_history", "format_pointer", "ground_motion",
           "history", "input_error", "key_number", "number", "options", "plain", "plausible",
           "plausible_options", "samples", "series_peak", "structure", "uncovered_warning",
           "unknown_keys", "unusual", "with_format"]
