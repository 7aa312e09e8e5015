"""hypothesis strategies of bad option values and bad files (issue 18)."""

from __future__ import annotations

import json

from hypothesis import strategies as st


def _is_float(s: str) -> bool:
    try:
        float(s)
    except ValueError:
        return False
    return True


#: not finite, as people and programs write it
nonfinite = st.sampled_from(["nan", "NaN", "-nan", "inf", "-inf", "Infinity", "1e999", "-1e999"])
#: not a number at all (argparse or the validation layer must refuse it)
garbage = st.text(min_size=1, max_size=12).filter(lambda s: not _is_float(s) and "\0" not in s)


def _num(x: float) -> str:
    return repr(float(x))


def below(limit: float, inclusive: bool = True) -> st.SearchStrategy[str]:
    """Numbers <= ``limit`` (< when not ``inclusive``), as option text."""
    return st.floats(max_value=limit, exclude_max=not inclusive, allow_nan=False).map(_num)


def above(limit: float, inclusive: bool = False) -> st.SearchStrategy[str]:
    """Numbers > ``limit`` (>= when ``inclusive``), as option text."""
    return st.floats(min_value=limit, exclude_min=not inclusive, allow_nan=False).map(_num)


def bad_positive(upper: float | None = None) -> st.SearchStrategy[str]:
    """Values an option that must be > 0 (and <= ``upper``) refuses."""
    parts = [nonfinite, garbage, below(0.0)]
    if upper is not None:
        parts.append(above(upper))
    return st.one_of(*parts)


def bad_nonneg(upper: float | None = None) -> st.SearchStrategy[str]:
    parts = [nonfinite, garbage, below(0.0, inclusive=False).filter(lambda s: float(s) < 0)]
    if upper is not None:
        parts.append(above(upper))
    return st.one_of(*parts)


def bad_range(lo: float, hi: float, lo_ok: bool = False, hi_ok: bool = False
              ) -> st.SearchStrategy[str]:
    """Values outside (lo, hi) (``lo_ok``/``hi_ok``: the bound itself is valid)."""
    return st.one_of(nonfinite, garbage, below(lo, inclusive=not lo_ok),
                     above(hi, inclusive=not hi_ok))


def bad_count(lo: int, hi: int | None = None) -> st.SearchStrategy[str]:
    """Values a whole-number option in lo..hi refuses (fractions, out of range, text)."""
    parts = [garbage, nonfinite, st.integers(max_value=lo - 1).map(str),
             st.floats(min_value=lo, max_value=1e6, allow_nan=False)
             .filter(lambda x: x != int(x)).map(_num)]
    if hi is not None:
        parts.append(st.integers(min_value=hi + 1, max_value=10**30).map(str))
    return st.one_of(*parts)


# ---------------------------------------------------------------------------------- files
def mutate(data: bytes) -> st.SearchStrategy[bytes]:
    """Mutations of a valid file: truncated, bytes flipped, bytes inserted, a BOM, NUL bytes,
    lines duplicated or dropped, a cell replaced by a bad token. Some mutants stay valid."""
    n = len(data)
    tokens = [b"nan", b"inf", b"-inf", b"1e999", b"abc", b"", b"1e308", b"-1e308", b'"x"',
              b"\xff\xfe", b"\x00", b"[" * 200, b"{" * 200, b"null", b"true", b"0"]
    truncated = st.integers(0, max(n - 1, 0)).map(lambda k: data[:k])
    flipped = st.lists(st.tuples(st.integers(0, n - 1), st.integers(1, 255)), min_size=1,
                       max_size=8).map(lambda fl: _flip(data, fl))
    inserted = st.tuples(st.integers(0, n), st.sampled_from(tokens)).map(
        lambda a: data[:a[0]] + a[1] + data[a[0]:])
    replaced = st.tuples(st.integers(0, max(n - 1, 0)), st.integers(1, 20),
                         st.sampled_from(tokens)).map(
        lambda a: data[:a[0]] + a[2] + data[a[0] + a[1]:])
    bom = st.just(b"\xef\xbb\xbf" + data)
    lines = data.splitlines(keepends=True)
    dropped = st.integers(0, max(len(lines) - 1, 0)).map(
        lambda k: b"".join(lines[:k] + lines[k + 1:]))
    return st.one_of(truncated, flipped, inserted, replaced, bom, dropped)


def _flip(data: bytes, flips: list[tuple[int, int]]) -> bytes:
    b = bytearray(data)
    for i, x in flips:
        b[i] ^= x
    return bytes(b)


#: binary garbage (NUL bytes, invalid UTF-8 or both)
binary = st.one_of(
    st.binary(min_size=1, max_size=3000).filter(lambda b: b"\0" in b or not _utf8(b)),
    st.binary(min_size=1, max_size=200).map(lambda b: b"\0" + b),
)


def _utf8(b: bytes) -> bool:
    try:
        b.decode("utf-8")
    except UnicodeDecodeError:
        return False
    return True


def deep_json(depth: int) -> bytes:
    return b"[" * depth + b"]" * depth


def json_with(base: dict, path: tuple, value: object) -> bytes:
    """``base`` (JSON) with the value at ``path`` (keys and list indices) replaced."""
    d = json.loads(json.dumps(base))
    o = d
    for k in path[:-1]:
        o = o[k]
    o[path[-1]] = value
    return json.dumps(d, allow_nan=True).encode()


#: JSON values that are no valid number for a bearing/structure field
bad_json_number = st.one_of(
    st.sampled_from([float("nan"), float("inf"), -float("inf"), "0.1", None, True, [], {},
                     -1.0, 0.0, 1e300, -1e300, 1e308]),
    st.floats(max_value=-1e-9, allow_nan=False),
    st.floats(min_value=1e9, allow_nan=False),
)

def key_paths(d, prefix=()):
    """Every path of ``d`` (parsed JSON) to a key of an object (keys and list indices)."""
    if isinstance(d, dict):
        for k, v in d.items():
            yield (*prefix, k)
            yield from key_paths(v, (*prefix, k))
    elif isinstance(d, list):
        for i, v in enumerate(d):
            yield from key_paths(v, (*prefix, i))


def renamed(base: dict, path: tuple, new: str) -> dict | None:
    """A copy of ``base`` with the key at ``path`` renamed ``new`` (None when the object
    already has a key ``new``)."""
    d = json.loads(json.dumps(base))
    o = d
    for k in path[:-1]:
        o = o[k]
    if new in o:
        return None
    o[new] = o.pop(path[-1])
    return d


#: typos of a known key: one character dropped, doubled or swapped
def typo(key: str) -> st.SearchStrategy[str]:
    n = len(key)
    drop = st.integers(0, n - 1).map(lambda i: key[:i] + key[i + 1:])
    dup = st.integers(0, n - 1).map(lambda i: key[:i] + key[i] + key[i:])
    swap = st.integers(0, max(n - 2, 0)).map(
        lambda i: key[:i] + key[i + 1:i + 2] + key[i:i + 1] + key[i + 2:])
    return st.one_of(drop, dup, swap).filter(lambda k: k != key and k)


__all__ = ["above", "bad_count", "bad_json_number", "bad_nonneg", "bad_positive", "bad_range",
           "below", "binary", "deep_json", "garbage", "json_with", "key_paths", "mutate",
           "nonfinite", "renamed", "typo"]
