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


def closest(name: str, known: Any) -> str:
    """``" (did you mean 'x'?)"`` for the closest of ``known`` to ``name``, else ``""``."""
    import difflib

    m = difflib.get_close_matches(str(name), [str(k) for k in known], n=1, cutoff=0.6)
    return f" (did you mean '{m[0]}'?)" if m else ""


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


__all__ = ["MAX_LOAD", "MAX_SAMPLES", "ErrorFactory", "closest", "count", "input_error",
           "key_number", "number", "options", "plain", "samples", "unknown_keys"]
