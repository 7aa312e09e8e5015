"""Tables in and out by the file's suffix: CSV, or Parquet (``.parquet``) through pyarrow, read
and written in chunks (bounded memory; issue 31).

- :func:`iter_columns`: a table's columns chunk by chunk, :func:`bearing_model.io.iter_csv_columns`
  for a CSV; a Parquet file read in batches of ``chunk_rows`` rows with the same columns, aliases
  (:func:`bearing_model.io.column_index`, or the reader's own header rule) and errors: a missing
  column, a value that is null or not finite (the error names the 1-based data row and the
  column), a column that does not hold numbers.
- :func:`table_writer`: a table written chunk by chunk into an
  :func:`~bearing_model.io.files.atomic_write` (staged with the command's other outputs): CSV
  (header line, ``%.10g``) or Parquet (float64 columns, a row group every
  :data:`ROW_GROUP_ROWS` rows at most: every bit of each value); :func:`write_table` at once.

A Parquet file is read one row group at a time (its decoded columns are what is held).

pyarrow comes with the extra ``study`` (:data:`EXTRA`); without it a Parquet table is one
:class:`~bearing_model.errors.InputError` naming that extra. Units are the columns' (SI).
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Callable, Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import InputError
from ..validate import MAX_SAMPLES, plain
from . import CHUNK_ROWS, column_index, iter_csv_columns, write_csv_rows
from .files import atomic_write, open_input

#: the suffix (any case) of a Parquet table; any other is a CSV
PARQUET_SUFFIX = ".parquet"
#: the extra of pyproject.toml that installs pyarrow
EXTRA = "study"
#: most rows of one row group of a written Parquet table (what a reader holds at a time)
ROW_GROUP_ROWS = CHUNK_ROWS

PathLike = str | os.PathLike[str]
Header = Callable[[Path, Sequence[str]], dict[str, int]]


def is_parquet(path: PathLike) -> bool:
    """Whether ``path`` names a Parquet table (its suffix)."""
    return Path(path).suffix.lower() == PARQUET_SUFFIX


def pyarrow_parquet(path: PathLike) -> Any:
    """``pyarrow.parquet``; :class:`InputError` naming ``path`` and the extra to install when
    pyarrow is not installed."""
    try:
        import pyarrow.parquet as pq
    except ImportError:
        raise InputError(f"{path}: a Parquet table needs pyarrow, not installed: pip install "
                         f"'vfs-twin[{EXTRA}]'") from None
    return pq


# ------------------------------------------------------------------------------------ reading
def iter_columns(path: PathLike, required: Sequence[str], optional: Sequence[str] = (),
                 chunk_rows: int = CHUNK_ROWS, header: Header | None = None,
                 width: int | None = None) -> Iterator[dict[str, np.ndarray]]:
    """The columns of a CSV (:func:`bearing_model.io.iter_csv_columns`) or Parquet table
    (:func:`iter_parquet_columns`, by the suffix) in chunks, as float arrays."""
    if is_parquet(path):
        return iter_parquet_columns(path, required, optional, chunk_rows, header)
    return iter_csv_columns(path, required, optional, chunk_rows, header, width)


def read_parquet_columns(path: PathLike, required: Sequence[str] = (),
                         optional: Sequence[str] = (), header: Header | None = None
                         ) -> dict[str, np.ndarray]:
    """A Parquet table's columns whole (:func:`iter_parquet_columns`), at most
    :data:`~bearing_model.validate.MAX_SAMPLES` rows."""
    parts: list[dict[str, np.ndarray]] = []
    for cols in iter_parquet_columns(path, required, optional, CHUNK_ROWS, header,
                                     limit=MAX_SAMPLES):
        parts.append(cols)
    return {c: np.concatenate([p[c] for p in parts]) for c in parts[0]}


def _open_parquet(p: Path) -> tuple[Any, Any]:
    """The open file and its ``pyarrow.parquet.ParquetFile``; InputError for a missing file, a
    directory or a file that is not Parquet."""
    pq = pyarrow_parquet(p)
    fh = open_input(p)
    try:
        return fh, pq.ParquetFile(fh)
    except Exception as exc:  # noqa: BLE001 - pyarrow's errors of a bad file: the one line
        fh.close()
        raise InputError(f"{p}: not a Parquet file ({_first_line(exc)})") from None


def _first_line(exc: BaseException) -> str:
    return (str(exc).strip().splitlines() or [type(exc).__name__])[0]


def iter_parquet_columns(path: PathLike, required: Sequence[str], optional: Sequence[str] = (),
                         chunk_rows: int = CHUNK_ROWS, header: Header | None = None,
                         limit: int | None = None) -> Iterator[dict[str, np.ndarray]]:
    """A Parquet table's columns ``required`` and the present ``optional`` ones as float arrays,
    read in batches of ``chunk_rows`` rows (the columns' names resolved as a CSV header's,
    :func:`bearing_model.io.column_index`, or by ``header(path, names)``). InputError naming the
    file and the column of a missing one or one that holds no numbers, the row (1-based) and
    the column of the first null or non-finite value, a file without rows or (``limit``) with
    more than ``limit`` rows. The file is opened at the first ``next()``."""
    p = Path(path)
    fh, pf = _open_parquet(p)
    with fh:
        names = list(pf.schema_arrow.names)
        idx = (header(p, names) if header is not None
               else column_index(p, names, required, optional))
        wanted = [names[j] for j in idx.values()]
        if len(set(wanted)) != len(wanted):
            raise InputError(f"{p}: a column name appears twice ({', '.join(wanted)})")
        for c, j in idx.items():
            _numeric(p, pf.schema_arrow.field(j).type, c)
        rows = int(pf.metadata.num_rows)
        if not rows:
            raise InputError(f"{p}: no data rows")
        if limit is not None and rows > limit:
            raise InputError(f"{p}: {rows} data rows, more than the {limit} accepted")
        size = max(int(chunk_rows), 1)
        pending: list[dict[str, np.ndarray]] = []  # rows read and checked, not yet yielded
        have = 0
        for rows_read, cols in _row_group_batches(p, pf, wanted, size, idx):
            pending.append(cols)
            have += rows_read
            while have >= size:
                joined = {c: np.concatenate([q[c] for q in pending]) for c in idx}
                yield {c: a[:size] for c, a in joined.items()}
                pending, have = [{c: a[size:] for c, a in joined.items()}], have - size
        if have:
            yield {c: np.concatenate([q[c] for q in pending]) for c in idx}


def _row_group_batches(p: Path, pf: Any, wanted: Sequence[str], size: int,
                       idx: Mapping[str, int]) -> Iterator[tuple[int, dict[str, np.ndarray]]]:
    """The rows and checked float columns of each batch of ``size`` rows at most, one row
    group after the other (pyarrow's reader over all row groups at once holds every one it
    has read: the memory of the whole file)."""
    row0 = 0
    for g in range(pf.metadata.num_row_groups):
        try:
            for batch in pf.iter_batches(batch_size=size, row_groups=[g], columns=wanted,
                                         use_threads=False):
                if batch.num_rows:
                    yield batch.num_rows, _batch_columns(p, batch, idx, wanted, row0)
                    row0 += batch.num_rows
        except InputError:
            raise
        except Exception as exc:  # noqa: BLE001 - a damaged file: pyarrow's reason
            raise InputError(f"{p}: cannot be read ({_first_line(exc)})") from None


def _numeric(p: Path, typ: Any, column: str) -> None:
    """InputError naming ``column`` unless its Arrow type ``typ`` holds numbers."""
    import pyarrow as pa

    if not (pa.types.is_integer(typ) or pa.types.is_floating(typ)):
        raise InputError(f"{p}: the column holds {typ}, not numbers", field=column)


def _batch_columns(p: Path, batch: Any, idx: Mapping[str, int], wanted: Sequence[str],
                   row0: int) -> dict[str, np.ndarray]:
    """The float columns of one record batch (rows ``row0 + 1 ...``); the first null or
    non-finite value, row by row and within a row in ``idx``'s order (a CSV's scan), is an
    InputError naming its row and column."""
    import pyarrow as pa

    out: dict[str, np.ndarray] = {}
    first: tuple[int, int, str, str] | None = None  # row, column rank, column, message
    for k, (c, name) in enumerate(zip(idx, wanted, strict=True)):
        arr = batch.column(name)
        vals = np.asarray(arr.cast(pa.float64(), safe=False).to_numpy(zero_copy_only=False),
                          dtype=float)
        bad = ~np.isfinite(vals)
        null = (np.asarray(arr.is_null().to_numpy(zero_copy_only=False), dtype=bool)
                if arr.null_count else None)
        if null is not None:
            bad |= null
        if bad.any():
            i = int(np.argmax(bad))
            msg = ("missing value (null)" if null is not None and null[i] else
                   f"value is {plain(vals[i])}")
            if first is None or (i, k) < first[:2]:
                first = (i, k, c, msg)
        out[c] = vals
    if first is not None:
        i, _, c, msg = first
        raise InputError(f"{p}: {msg}", row=row0 + i + 1, field=c)
    return out


# ------------------------------------------------------------------------------------ writing
class TableWriter:
    """Chunks of a table's rows, written in order into a CSV or Parquet file opened by
    :func:`table_writer` (:meth:`write`: equal-length columns, in :attr:`names` order)."""

    def __init__(self, names: Sequence[str], emit: Callable[[list[np.ndarray]], None]) -> None:
        self.names = tuple(names)
        self._emit = emit
        self.rows = 0  #: rows written so far

    def write(self, columns: Mapping[str, np.ndarray]) -> None:
        """Append the rows of ``columns`` (every name of :attr:`names`; others are ignored)."""
        cols = [np.asarray(columns[n], dtype=float) for n in self.names]
        if cols and len(cols[0]):
            self._emit(cols)
            self.rows += len(cols[0])


@contextlib.contextmanager
def table_writer(path: PathLike, names: Sequence[str], fmt: str = "%.10g"
                 ) -> Iterator[TableWriter]:
    """A :class:`TableWriter` into ``path``, atomically (:func:`~.files.atomic_write`: the file
    appears when the block and, inside :func:`~.files.all_or_nothing`, the command succeed):
    Parquet for a ``.parquet`` suffix (float64 columns ``names``), else CSV (header line, each
    value formatted by ``fmt``)."""
    if not is_parquet(path):
        with atomic_write(path) as fh:
            fh.write(",".join(names) + "\n")
            yield TableWriter(names, lambda cols: write_csv_rows(fh, dict(zip(names, cols,
                                                                            strict=True)), fmt))
        return
    pq = pyarrow_parquet(path)
    import pyarrow as pa

    schema = pa.schema([(n, pa.float64()) for n in names])
    with atomic_write(path, "wb") as fh:
        writer = pq.ParquetWriter(fh, schema)

        def emit(cols: list[np.ndarray]) -> None:
            for i in range(0, len(cols[0]), ROW_GROUP_ROWS):
                writer.write_batch(pa.record_batch([pa.array(c[i:i + ROW_GROUP_ROWS])
                                                    for c in cols], schema=schema))

        try:
            yield TableWriter(names, emit)
        finally:
            writer.close()


def write_table(path: PathLike, columns: Mapping[str, np.ndarray], fmt: str = "%.10g") -> None:
    """Equal-length ``columns`` into a CSV or Parquet table at once (:func:`table_writer`)."""
    with table_writer(path, list(columns), fmt) as w:
        w.write(columns)


__all__ = ["EXTRA", "PARQUET_SUFFIX", "ROW_GROUP_ROWS", "TableWriter", "is_parquet",
           "iter_columns", "iter_parquet_columns", "pyarrow_parquet", "read_parquet_columns",
           "table_writer", "write_table"]
