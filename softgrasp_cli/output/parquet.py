"""Flat record rows (``writers.flat_values``) <-> Parquet: the only module that imports pyarrow.

Data form: the columns of ``writers.csv_header`` with the types of ``writers.column_types``
(text -> string, float -> float64, int -> int64, bool -> bool, a list of texts ->
list<string>), None a null. The schema is fixed when the writer opens, so a batch of
errors only has the same columns as any other; rows go out in row groups of
``ROW_GROUP`` (memory bounded by one group, whatever the batch size). Layout and types:
docs/output.md, "Parquet".
"""

from __future__ import annotations

import pyarrow as pa
import pyarrow.parquet as pq

from . import writers

__all__ = ["ROW_GROUP", "ARROW_TYPES", "schema", "ParquetRows", "read_rows"]

#: Rows per row group: a group is held in memory until it is written.
ROW_GROUP = 10_000

#: The Arrow type of each plain column type of ``writers.column_types``.
ARROW_TYPES = {str: pa.string(), float: pa.float64(), int: pa.int64(), bool: pa.bool_(),
               list: pa.list_(pa.string())}


def schema(n_fingers: int, labels=()) -> pa.Schema:
    """The Arrow schema of ``writers.csv_header(n_fingers, labels)``: every column nullable."""
    return _schema(writers.csv_header(n_fingers, labels), writers.column_types(n_fingers, labels))


def _schema(names, kinds) -> pa.Schema:
    return pa.schema([pa.field(name, ARROW_TYPES[kind]) for name, kind in zip(names, kinds)])


class _Sink:
    """The stream pyarrow writes into; once ``cut``, bytes are dropped, so that closing an
    abandoned writer (pyarrow writes its footer on close) adds nothing to the output."""

    def __init__(self, stream):
        self.stream = stream
        self.cut = False

    closed = False

    def write(self, data) -> int:
        if not self.cut:
            self.stream.write(data)
        return len(data)

    def flush(self) -> None:
        if not self.cut:
            self.stream.flush()


class ParquetRows:
    """Writes rows of plain values into a binary stream as one Parquet file.

    Parameters
    ----------
    stream : binary stream
        Written in order, never sought (a pipe will do).
    n_fingers : int
        Finger column groups.
    labels : sequence of str
        Label names, one column each.
    row_group : int
        Rows per row group.
    flush : bool
        Flush ``stream`` after each row group (a pipe's reader gets them as they come).
    columns : (names, kinds), optional
        The columns' names and plain types, for records of another type than
        ``GraspRecord`` (``writers.Layout``); default ``schema(n_fingers, labels)``'s.
    """

    def __init__(self, stream, n_fingers: int, labels=(), *, row_group: int = ROW_GROUP,
                 flush: bool = False, columns=None):
        if row_group < 1:
            raise ValueError(f"row_group must be >= 1, got {row_group}")
        if columns is None:
            columns = writers.csv_header(n_fingers, labels), writers.column_types(n_fingers, labels)
        names, self._kinds = columns
        self.schema = _schema(names, self._kinds)
        self._row_group = row_group
        self._flush = flush
        self._columns = [[] for _ in self._kinds]
        self._sink = _Sink(stream)
        self._writer = pq.ParquetWriter(self._sink, self.schema)

    def append(self, values) -> None:
        """Add one row (``writers.flat_values``); a full row group is written out."""
        if len(values) != len(self._columns):
            raise ValueError(f"a row of {len(values)} values for {len(self._columns)} columns")
        for column, kind, value in zip(self._columns, self._kinds, values):
            # labels may come as int or bool into a float column: 1, True -> 1.0
            column.append(value if value is None or kind is list else kind(value))
        if len(self._columns[0]) >= self._row_group:
            self._write_group()

    def _write_group(self) -> None:
        if not self._columns[0]:
            return
        arrays = [pa.array(column, type=field.type)
                  for column, field in zip(self._columns, self.schema)]
        self._writer.write_table(pa.Table.from_arrays(arrays, schema=self.schema))
        self._columns = [[] for _ in self._kinds]
        if self._flush:
            self._sink.flush()

    def close(self) -> None:
        """Write the last row group and the footer: the file is complete."""
        self._write_group()
        self._writer.close()
        self._sink.flush()

    def abort(self) -> None:
        """Stop without a footer: what was written is no Parquet file a reader accepts."""
        self._sink.cut = True
        try:
            self._writer.close()
        except Exception:  # the error that stopped the writer is the one to report
            pass


def read_rows(source, columns=None):
    """Yield the rows of a Parquet file as dicts of plain values, a row group at a time.

    Parameters
    ----------
    source : str, Path or bytes
        A file, or a whole file's bytes (standard input read in full).
    columns : sequence of str, optional
        Only these columns (those the file lacks are left out of the dicts).

    Yields
    ------
    row : dict

    Raises
    ------
    ValueError
        When ``source`` is not a Parquet file.
    """
    where = pa.BufferReader(source) if isinstance(source, bytes) else str(source)
    try:
        f = pq.ParquetFile(where)
    except (pa.ArrowException, OSError) as exc:
        raise ValueError(f"not a Parquet file ({exc})") from None
    present = [c for c in columns if c in f.schema_arrow.names] if columns is not None else None
    try:
        for batch in f.iter_batches(batch_size=ROW_GROUP, columns=present):
            yield from batch.to_pylist()
    except (pa.ArrowException, OSError) as exc:
        raise ValueError(f"a damaged Parquet file ({exc})") from None
