"""Small I/O helpers: safe reads and atomic, all-or-nothing writes (:mod:`.files`: no partial
output on error, no input or device ever replaced), CSV tables (with the one table of accepted
header aliases, :data:`CSV_ALIASES`), JSON/TOML description files, the "wrote PATH (what)"
notice of the commands, and figures (:mod:`bearing_model.io.figures`). The rig-log format (MCAP)
is :mod:`bearing_model.io.rig_log`."""

from __future__ import annotations

import itertools
import json
import math
import os
import sys
from collections.abc import Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import InputError
from ..validate import MAX_COLUMNS, MAX_SAMPLES, plain
from .files import (
    _BOM,
    MAX_DESCRIPTION_BYTES,
    MAX_TEXT_BYTES,
    all_or_nothing,
    atomic_write,
    check_paths,
    command_outputs,
    in_file,
    open_input,
    read_bytes,
    read_text,
    same_file,
    staged_notice,
)

#: Accepted CSV header aliases: alias (matched case-insensitively, blanks stripped) -> column.
#: The one table for every CSV reader (displacement histories of ``vfs simulate`` and of protocol
#: ``record`` segments, ground motions, spectra); documented in docs/input-files.md. Canonical
#: names themselves are matched case-insensitively too (``AG_X`` is ``ag_x``).
CSV_ALIASES: dict[str, str] = {
    "time": "t",
    "time_s": "t",
    "ag": "ag_x",
    "acc_mps2": "ag_x",
}


def wrote(path: str | os.PathLike[str], what: str, quiet: bool = False) -> None:
    """Tell the user on stderr that ``path`` was written and what it holds: ``wrote PATH
    (what)``, the one wording of every ``vfs`` command; nothing when ``quiet``."""
    notice(f"wrote {path} ({what})", quiet)


def notice(line: str, quiet: bool = False) -> None:
    """One line for the user on stderr (what was written, who wrote an input); inside
    :func:`~.files.all_or_nothing` held back until every output is written, so that a failed
    command says its one error line only; nothing when ``quiet``."""
    if not quiet and not staged_notice(line):
        print(line, file=sys.stderr, flush=True)


#: resolution of the written PNGs [dots per inch] (figure conventions: :mod:`.figures`)
FIGURE_DPI = 110
#: the bounding box of every written figure, in each format (legends and labels outside the
#: axes stay in the picture)
_BOX = {"bbox_inches": "tight", "pad_inches": 0.08}


def save_figure(fig: Any, path: str | os.PathLike[str], dpi: int = FIGURE_DPI,
                fmt: str = "png") -> None:
    """Lay out a matplotlib figure (unless it has a layout engine), write it atomically in the
    format ``fmt`` (PNG by default; any of matplotlib's, or ``"html"``: :func:`figure_page`;
    ``bbox_inches="tight"``: legends and labels outside the axes stay in the picture) and close
    it. The other figure helpers are in :mod:`bearing_model.io.figures`."""
    import matplotlib.pyplot as plt

    if fig.get_layout_engine() is None:
        fig.tight_layout()
    with atomic_write(path, "wb") as fh:
        if fmt == "html":
            fh.write(figure_page(fig))
        else:
            fig.savefig(fh, format=fmt, dpi=dpi, **_BOX)
    plt.close(fig)


def figure_page(fig: Any) -> bytes:
    """A matplotlib figure as one self-contained HTML page (UTF-8): the figure's SVG inline, so
    that it fills the window (up to 75 em) and prints sharp, titled by the figure's suptitle,
    with the panels' titles as its caption and accessible name; no script, nothing fetched
    from a file or the network."""
    import html
    import io as _io

    buf = _io.BytesIO()
    fig.savefig(buf, format="svg", **_BOX)
    svg = buf.getvalue().decode("utf-8")
    svg = svg[svg.index("<svg"):]  # the XML declaration and DOCTYPE are not HTML's
    title = fig.get_suptitle() or "figure"
    panels = "; ".join(t for t in (ax.get_title() for ax in fig.axes) if t)
    caption = f"{title}: {panels}" if panels else title
    return (
        '<!DOCTYPE html>\n<html lang="en">\n<head>\n<meta charset="utf-8">\n'
        '<meta name="viewport" content="width=device-width, initial-scale=1">\n'
        f"<title>{html.escape(title)}</title>\n"
        "<style>body{margin:1em;font-family:sans-serif;background:#fff}figure{margin:0}"
        "figure svg{width:100%;max-width:75em;height:auto}"
        "figcaption{color:#444;font-size:0.9em}</style>\n"
        f'</head>\n<body>\n<figure role="img" aria-label="{html.escape(caption)}">\n{svg}'
        f"<figcaption>{html.escape(caption)}</figcaption>\n</figure>\n</body>\n</html>\n"
    ).encode()


def canonical_columns(header: Sequence[str], names: Sequence[str],
                      source: str | os.PathLike[str] = "CSV") -> list[str]:
    """The header cells of a CSV as column names: a cell equal to one of ``names`` (the reader's
    columns) is kept; otherwise it is looked up, blanks stripped and case-folded, among
    :data:`CSV_ALIASES` and then among ``names``; an unknown cell stays as it is. A column is
    named once: a later cell that maps to a name already taken keeps its own text. A header of
    more than :data:`~bearing_model.validate.MAX_COLUMNS` cells is an :class:`InputError` naming
    ``source``. Linear in the header's length."""
    if len(header) > MAX_COLUMNS:
        raise InputError(f"{source}: {len(header)} columns in the header, more than the "
                         f"{MAX_COLUMNS} accepted")
    lower = {n.lower(): n for n in names}
    known = set(names)
    out: list[str] = []
    taken: set[str] = set()
    for cell in header:
        h = cell.strip()
        if h in known:
            name = h
        else:
            key = h.lower()
            name = CSV_ALIASES.get(key) or lower.get(key) or h
        name = h if name in taken else name
        out.append(name)
        taken.add(name)
    return out


def read_csv_columns(
    path: str | os.PathLike[str], required: Sequence[str], optional: Sequence[str] = ()
) -> dict[str, np.ndarray]:
    """Read a headed numeric CSV; return the required and present optional columns as float arrays.

    Header cells are read through :func:`canonical_columns` (the aliases of :data:`CSV_ALIASES`,
    case-insensitive names). Raises :class:`InputError` naming the missing column, or the row
    (1-based data row, the header being row 0) and column of a non-numeric or NaN cell.
    """
    p = Path(path)
    lines = data_lines(p)
    if len(lines) - 1 > MAX_SAMPLES:
        raise InputError(f"{p}: {len(lines) - 1} data rows, more than the {MAX_SAMPLES} "
                         "accepted")
    idx = column_index(p, lines[0].split(","), required, optional)
    if len(lines) < 2:
        raise InputError(f"{p}: no data rows")
    return parse_rows(lines[1:], idx, p)


def parse_rows(lines: Sequence[str], idx: Mapping[str, int], source: str | os.PathLike[str],
               row0: int = 0, width: int | None = None) -> dict[str, np.ndarray]:
    """The columns ``idx`` (name -> cell index) of CSV data ``lines`` as float arrays; the first
    non-numeric or non-finite cell is an :class:`InputError` naming ``source``, its row (1-based
    data row, after ``row0`` rows already read) and column (the cell shown to ``width``
    characters)."""
    if lines:
        # fast path: numpy parses a clean table; any problem falls back to the cell-by-cell
        # scan below, which names the row and column
        try:
            with np.errstate(all="ignore"):
                data = np.loadtxt(lines, delimiter=",", ndmin=2, usecols=list(idx.values()))
            if data.shape[0] == len(lines) and np.all(np.isfinite(data)):
                return {c: data[:, j].copy() for j, c in enumerate(idx)}
        except ValueError:
            pass
    out = {c: np.empty(len(lines)) for c in idx}
    for row, line in enumerate(lines, start=row0 + 1):
        cells = line.split(",")
        for c, j in idx.items():
            try:
                val = float(cells[j])
            except (IndexError, ValueError):
                cell = cells[j].strip() if j < len(cells) else ""
                raise InputError(f"{source}: not a number: '{cell[:width]}'", row=row,
                                 field=c) from None
            if not math.isfinite(val):
                raise InputError(f"{source}: value is {plain(val)}", row=row, field=c)
            out[c][row - row0 - 1] = val
    return out


def column_index(p: str | os.PathLike[str], cells: Sequence[str], required: Sequence[str],
                 optional: Sequence[str] = ()) -> dict[str, int]:
    """The reader's columns among a table's header ``cells`` (a CSV's first line split at the
    commas, a Parquet file's column names) through :func:`canonical_columns`: ``{column: cell
    index}`` of the required and the present optional ones; :class:`InputError` naming a
    missing required column and the header found."""
    header = canonical_columns(cells, [*required, *optional], p)
    for name in required:
        if name not in header:
            raise InputError(f"{p}: missing column (header is {','.join(c.strip() for c in cells)};"
                             " accepted names: docs/input-files.md)", field=name)
    wanted = list(required) + [c for c in optional if c in header]
    return {c: header.index(c) for c in wanted}


#: rows of a chunk of :func:`iter_csv_columns` (about 10 MB of arrays and text a chunk)
CHUNK_ROWS = 65536


def iter_csv_columns(
    path: str | os.PathLike[str], required: Sequence[str], optional: Sequence[str] = (),
    chunk_rows: int = CHUNK_ROWS, header: Any = None, width: int | None = None,
) -> Iterator[dict[str, np.ndarray]]:
    """:func:`read_csv_columns` in chunks of ``chunk_rows`` rows, in bounded memory: the same
    columns, values and errors (rows counted from the file's first data row), without the
    limits on the file's size and rows that the whole-array reader needs. The file is read as
    it is iterated; the header is checked at the first ``next()``. Another reader's header
    rule: ``header(path, cells) -> {column: cell index}`` (``cells``: the header line split at
    the commas; default :func:`column_index`); ``width``: as :func:`parse_rows`."""
    p = Path(path)
    blocks = iter_data_blocks(p)
    first: str | None = None
    for more in blocks:
        if more:
            first = more.pop(0)
            blocks = itertools.chain([more], blocks)
            break
    if first is None:
        raise InputError(f"{p}: empty file")
    cells = first.split(",")
    idx = header(p, cells) if header is not None else column_index(p, cells, required, optional)
    block: list[str] = []
    rows = 0
    for more in blocks:
        block.extend(more)
        while len(block) >= chunk_rows:
            yield parse_rows(block[:chunk_rows], idx, p, rows, width)
            rows += chunk_rows
            del block[:chunk_rows]
    if block or not rows:
        if not block:
            raise InputError(f"{p}: no data rows")
        yield parse_rows(block, idx, p, rows, width)


def iter_data_lines(path: str | os.PathLike[str]) -> Iterator[str]:
    """The lines :func:`data_lines` returns, read a block at a time (no size limit): the same
    errors for a missing, binary or non-UTF-8 file, raised when the iteration reaches the
    offending byte."""
    for lines in iter_data_blocks(path):
        yield from lines


def iter_data_blocks(path: str | os.PathLike[str], block: int = 1 << 22
                     ) -> Iterator[list[str]]:
    """:func:`iter_data_lines` as lists of lines, one for each ``block`` bytes read."""
    for text, lines in _text_blocks(path, block):
        if "#" in text:
            yield [ln for ln in lines if ln.strip() and not ln.lstrip().startswith("#")]
        else:
            yield [ln for ln in lines if ln.strip()]


def iter_text_blocks(path: str | os.PathLike[str], block: int = 1 << 22
                     ) -> Iterator[list[str]]:
    """Every line of a text file (blank and comment lines too, as ``str.splitlines`` of
    :func:`~.files.read_text` gives them), a list for each ``block`` bytes read, in bounded
    memory and without a size limit; :class:`InputError` for a missing file, a directory,
    binary data or another encoding than UTF-8 (a BOM is dropped), raised when the iteration
    reaches the offending byte."""
    for _, lines in _text_blocks(path, block):
        yield lines


def _text_blocks(path: str | os.PathLike[str], block: int) -> Iterator[tuple[str, list[str]]]:
    """The text of each ``block`` bytes read (whole lines) and its lines."""
    p = Path(path)
    with open_input(p) as fh:
        pos, text_pos, rest = 0, 0, b""  # file bytes read; text bytes before ``rest`` (no BOM)
        while True:
            data = fh.read(block)
            nul = data.find(b"\0")
            if nul >= 0:
                raise InputError(f"{p}: not a text file (binary data: a NUL byte at offset "
                                 f"{pos + nul})")
            pos += len(data)
            if pos == len(data) and data.startswith(_BOM):
                data = data[len(_BOM):]
            buf = rest + data
            cut = buf.rfind(b"\n") + 1 if data else len(buf)
            done, rest = buf[:cut], buf[cut:]
            try:
                text = done.decode("utf-8")
            except UnicodeDecodeError as exc:
                raise InputError(f"{p}: not a UTF-8 text file (byte 0x{done[exc.start]:02x} "
                                 f"at offset {text_pos + exc.start})") from None
            text_pos += len(done)
            yield text, text.splitlines()
            if not data:
                return


def data_lines(path: str | os.PathLike[str]) -> list[str]:
    """The non-blank, non-comment (``#``) lines of a text table; :class:`InputError` when the
    file is missing, binary, not UTF-8 (a BOM is fine), too large or has no such line."""
    p = Path(path)
    try:
        text = read_text(p, MAX_TEXT_BYTES)
    except FileNotFoundError as exc:
        raise InputError(f"file not found: {p}") from exc
    lines = [ln for ln in text.splitlines() if ln.strip() and not ln.lstrip().startswith("#")]
    if not lines:
        raise InputError(f"{p}: empty file")
    return lines


#: deepest nesting of a description file (objects and arrays) [-]
MAX_NESTING = 64


def _no_duplicates(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
    d: dict[str, Any] = {}
    for k, v in pairs:
        if k in d:
            raise ValueError(f"duplicate key '{k}'")
        d[k] = v
    return d


def _depth(obj: Any, limit: int) -> int:
    """Nesting depth of parsed JSON/TOML (iterative: no recursion limit of its own)."""
    deepest = 0
    stack = [(obj, 1)]
    while stack:
        o, d = stack.pop()
        if isinstance(o, dict):
            items: Any = o.values()
        elif isinstance(o, list):
            items = o
        else:
            continue
        deepest = max(deepest, d)
        if deepest > limit:
            break
        stack.extend((v, d + 1) for v in items)
    return deepest


def load_json_or_toml(path: str | os.PathLike[str]) -> Any:
    """Parse a description file: TOML when the suffix is ``.toml`` (any case), else JSON.

    A UTF-8 BOM is tolerated. Parse errors propagate as :class:`ValueError` (``json`` and
    ``tomllib`` errors, and :class:`InputError` for binary data, another encoding, more than
    :data:`MAX_DESCRIPTION_BYTES`, a duplicate key or nesting deeper than :data:`MAX_NESTING`),
    for the caller to name its own file kind; a missing file is :class:`FileNotFoundError`.
    """
    p = Path(path)
    text = read_text(p, MAX_DESCRIPTION_BYTES)
    try:
        if p.suffix.lower() == ".toml":
            import tomllib

            data = tomllib.loads(text)
        else:
            data = json.loads(text, object_pairs_hook=_no_duplicates)
    except RecursionError:
        raise InputError(f"nested more than {MAX_NESTING} levels deep") from None
    if _depth(data, MAX_NESTING) > MAX_NESTING:
        raise InputError(f"nested more than {MAX_NESTING} levels deep")
    return data


def check_time(t: np.ndarray, field: str = "t") -> None:
    """Raise :class:`InputError` naming the first row where time does not increase."""
    d = np.diff(t)
    bad = np.nonzero(~(d > 0))[0]
    if bad.size:
        row = int(bad[0]) + 2
        raise InputError(
            f"time does not increase ({plain(t[bad[0]])} then {plain(t[bad[0] + 1])})", row=row,
            field=field,
        )


def write_csv(path: str | os.PathLike[str], columns: Mapping[str, np.ndarray],
              fmt: str = "%.10g") -> None:
    """Write equal-length columns to a headed CSV, atomically (``fmt`` per value: ``%.10g``
    precision, ``%.17g`` for every bit of a double). A table written in chunks:
    :func:`write_csv_rows` into an :func:`atomic_write` after the header line."""
    with atomic_write(path) as fh:
        fh.write(",".join(columns) + "\n")
        write_csv_rows(fh, columns, fmt)


def write_csv_rows(fh: Any, columns: Mapping[str, np.ndarray], fmt: str = "%.10g") -> None:
    """The rows of equal-length ``columns`` (in their order) as CSV lines into ``fh``."""
    data = np.column_stack([np.asarray(c, dtype=float) for c in columns.values()])
    row = ",".join([fmt] * len(columns)) + "\n"
    block = 20000  # one formatting operation per block of rows (much faster than savetxt)
    for i in range(0, len(data), block):
        chunk = data[i : i + block]
        fh.write((row * len(chunk)) % tuple(chunk.ravel()))


__all__ = [
    "CSV_ALIASES", "FIGURE_DPI", "MAX_DESCRIPTION_BYTES", "MAX_NESTING", "MAX_TEXT_BYTES",
    "all_or_nothing", "atomic_write", "canonical_columns", "check_paths", "check_time",
    "column_index", "command_outputs", "data_lines", "figure_page", "in_file", "iter_csv_columns",
    "iter_data_blocks", "iter_data_lines", "iter_text_blocks", "load_json_or_toml", "notice",
    "parse_rows", "read_bytes", "read_csv_columns", "read_text", "same_file", "save_figure",
    "write_csv", "write_csv_rows", "wrote",
]
