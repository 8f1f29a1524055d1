"""Output records (``records.GraspRecord``) -> CSV, JSON, JSON Lines or Parquet.

Data form: one ``GraspRecord`` per candidate in, one row / object / line per record out,
in the order written. JSON values are plain (numpy scalars and arrays, enums and tuples
become numbers, strings and lists; a non-finite float becomes null, JSON having no NaN).
CSV and Parquet hold the same flat columns (``csv_header``, ``column_types``,
``flat_values``): CSV floats are written with ``repr`` so they read back exactly, an empty
cell is None; Parquet keeps each column's type (``output.parquet``). The columns and fields
are documented in docs/output.md.

Where records go (``output_target``): ``-`` is standard output; a named pipe or a character
device (``/dev/null``, a terminal, ``/dev/stdout``) is streamed into, never replaced; a
regular file, or a new one, is written in place of its real path (symlinks followed, so a
link stays a link). Whole files (CSV, JSON, Parquet) are written there atomically: into a temporary
file in the same folder, fsync'ed, then renamed over the target, so an interrupted run
leaves the old file or none, never half of one. JSON Lines is written and flushed record by
record (so that ``--resume`` can continue it). An output that cannot be written raises
``errors.OutputError`` naming the path.
"""

from __future__ import annotations

import contextlib
import csv
import enum
import functools
import json
import math
import os
import re
import secrets
import signal
import stat
import sys
import threading
import typing
from dataclasses import dataclass, fields, is_dataclass
from pathlib import Path

import numpy as np

from ..errors import OutputError
from .records import FingerRecord, GraspRecord

__all__ = ["FORMATS", "SUFFIXES", "CSV_COLUMNS", "FINGER_COLUMNS", "to_jsonable", "record_to_dict",
           "label_column", "label_columns", "text_cell", "csv_cell", "csv_header", "column_types",
           "flat_values", "csv_row", "format_from_path", "Target", "output_target", "open_writer",
           "RecordWriter", "OutputLock", "lock_output", "lock_path", "read_jsonl_ids",
           "read_jsonl_id_list", "read_jsonl_records", "settings_path", "write_settings",
           "read_settings", "AtomicFile", "CsvRows", "signals_deferred", "truncate_partial_line",
           "Layout", "GRASP_LAYOUT"]

#: Output formats and the file suffixes that select them.
FORMATS = {"csv": (".csv",), "json": (".json",), "jsonl": (".jsonl", ".ndjson"),
           "parquet": (".parquet",)}

#: The formats of flat rows, the columns of ``csv_header`` (the others nest fingers and labels).
FLAT_FORMATS = ("csv", "parquet")

#: Every suffix that selects a format, in the order of ``FORMATS``.
SUFFIXES = tuple(suffix for suffixes in FORMATS.values() for suffix in suffixes)


def _kind(hint) -> type:
    """The plain type of one column of a field's type hint: ``str`` (for text and str
    enums), ``float``, ``int``, ``bool``, or ``list`` (a tuple of texts, ``warnings``)."""
    args = [a for a in typing.get_args(hint) if a is not type(None)]
    if typing.get_origin(hint) is tuple:
        return float if args[-1] is not Ellipsis else list
    if args:  # ``X | None``
        return _kind(args[0])
    for kind in (bool, int, float, str):  # bool first: a bool is an int
        if isinstance(hint, type) and issubclass(hint, kind):
            return kind
    raise TypeError(f"no flat column type for {hint!r}")


def _typed_columns(record_type, skip=()) -> tuple:
    """``(name, kind)`` of the flat columns of a record type's fields, in order: a 3-vector
    field (``VECTOR`` metadata) gives ``<name>_x``, ``_y``, ``_z``; kinds as ``_kind``."""
    hints = typing.get_type_hints(record_type)
    columns = []
    for f in fields(record_type):
        if f.name in skip:
            continue
        kind = _kind(hints[f.name])
        if f.metadata.get("vector"):
            columns.extend((f"{f.name}_{a}", kind) for a in "xyz")
        else:
            columns.append((f.name, kind))
    return tuple(columns)


def _values(record, skip=()) -> list:
    """The record's values in the order of ``_columns`` (None for an unset vector)."""
    values = []
    for f in fields(record):
        if f.name in skip:
            continue
        v = getattr(record, f.name)
        if f.metadata.get("vector"):
            values.extend(v if v is not None else (None, None, None))
        else:
            values.append(v)
    return values


#: Fields of ``GraspRecord`` that are not fixed columns: fingers and labels are spread
#: over columns of their own, after the fixed ones.
_SPREAD = ("fingers", "labels")

_GRASP_COLUMNS = _typed_columns(GraspRecord, skip=_SPREAD)
_FINGER_COLUMNS = _typed_columns(FingerRecord)

#: Fixed CSV columns, before the per-finger ones: the fields of ``GraspRecord``.
CSV_COLUMNS = tuple(name for name, _ in _GRASP_COLUMNS)

#: Per-finger CSV columns; finger ``k`` (1-based) adds ``<name>_k`` for each.
FINGER_COLUMNS = tuple(name for name, _ in _FINGER_COLUMNS)

#: Label columns, after the finger ones: ``LABEL_PREFIX`` and the label's path.
LABEL_PREFIX = "label_"

#: The type of every label column: a data set's labels are numbers, or booleans as 0/1.
LABEL_KIND = float

#: How the ``warnings`` tuple is joined in one CSV cell.
WARNINGS_SEPARATOR = "; "


# --------------------------------------------------------------------------------------
# Plain values


@functools.singledispatch
def to_jsonable(value):
    """Convert a value to plain JSON data (dict, list, str, int, float, bool, None).

    Dataclasses become dicts of their fields; numpy scalars and arrays, enums, tuples and
    sets are converted; a NaN or infinite float becomes None.

    Raises
    ------
    TypeError
        For a value with no JSON form.
    """
    if is_dataclass(value) and not isinstance(value, type):
        return {f.name: to_jsonable(getattr(value, f.name)) for f in fields(value)}
    raise TypeError(f"cannot convert {type(value).__name__} to JSON: {value!r}")


@to_jsonable.register(type(None))
def _(value):
    return None


@to_jsonable.register(bool)
def _(value):
    return bool(value)


@to_jsonable.register(int)
def _(value):
    if isinstance(value, enum.Enum):
        return to_jsonable(value.value)
    return int(value)


@to_jsonable.register(float)
def _(value):
    value = float(value)  # np.float64 is a float subclass
    return value if math.isfinite(value) else None


@to_jsonable.register(str)
def _(value):
    if isinstance(value, enum.Enum):  # str-valued enums such as records.Status
        return to_jsonable(value.value)
    return str(value)


@to_jsonable.register(enum.Enum)
def _(value):
    return to_jsonable(value.value)


@to_jsonable.register(np.generic)
def _(value):
    return to_jsonable(value.item())


@to_jsonable.register(np.ndarray)
def _(value):
    return to_jsonable(value.tolist())


@to_jsonable.register(list)
@to_jsonable.register(tuple)
def _(value):
    return [to_jsonable(v) for v in value]


@to_jsonable.register(set)
@to_jsonable.register(frozenset)
def _(value):
    return [to_jsonable(v) for v in sorted(value)]


@to_jsonable.register(dict)
def _(value):
    return {str(k): to_jsonable(v) for k, v in value.items()}


@to_jsonable.register(Path)
def _(value):
    return str(value)


def record_to_dict(rec: GraspRecord) -> dict:
    """The JSON form of one record: its fields in order, ``fingers`` a list of dicts.

    Parameters
    ----------
    rec : GraspRecord

    Returns
    -------
    record : dict
        Plain JSON data, e.g. ``{"id": "g001", "status": "ok", "q": 11.3, ...,
        "fingers": [{"e_n": ..., "contact_area": ..., "force": ..., "cop": [x, y, z],
        "depth": ...}], ..., "warnings": []}``.
    """
    if not isinstance(rec, GraspRecord):
        raise TypeError(f"expected a GraspRecord, got {type(rec).__name__}")
    return to_jsonable(rec)


# --------------------------------------------------------------------------------------
# CSV rows


def label_column(name: str) -> str:
    """The column of a label: ``label_`` and its path with ``/`` written ``_``
    (``flex/object_in_gripper`` -> ``label_flex_object_in_gripper``)."""
    return LABEL_PREFIX + str(name).replace("/", "_")


def label_columns(labels) -> list:
    """The columns of ``labels``, in order.

    Raises
    ------
    OutputError
        When two labels would share a column (``a/b`` and ``a_b``).
    """
    columns = {}
    for name in labels:
        column = label_column(name)
        if column in columns:
            raise OutputError(f"labels {columns[column]!r} and {name!r} would both be column "
                              f"{column!r}; write JSON Lines, which keeps labels by name")
        columns[column] = name
    return list(columns)


def csv_header(n_fingers: int, labels=()) -> list:
    """Column names: ``CSV_COLUMNS``, then ``FINGER_COLUMNS`` for fingers 1..n_fingers,
    then one column per label name (``label_column``)."""
    return list(CSV_COLUMNS) + [f"{name}_{k}" for k in range(1, n_fingers + 1)
                                for name in FINGER_COLUMNS] + label_columns(labels)


def column_types(n_fingers: int, labels=()) -> list:
    """The plain type of each column of ``csv_header(n_fingers, labels)``: ``str``,
    ``float``, ``int``, ``bool``, or ``list`` (of texts: ``warnings``)."""
    return ([kind for _, kind in _GRASP_COLUMNS]
            + [kind for _ in range(n_fingers) for _, kind in _FINGER_COLUMNS]
            + [LABEL_KIND] * len(labels))


def flat_values(rec: GraspRecord, n_fingers: int, labels=()) -> list:
    """One record's values in the columns of ``csv_header(n_fingers, labels)``, plain
    (``to_jsonable``): None where empty, ``warnings`` a list of texts, a label as the data
    set gave it.

    Raises
    ------
    ValueError
        When the record has more than ``n_fingers`` fingers, or a label not in ``labels``.
    """
    if len(rec.fingers) > n_fingers:
        raise ValueError(f"record {rec.id!r} has {len(rec.fingers)} fingers, more than the "
                         f"{n_fingers} finger columns of this output")
    own = rec.labels or {}
    extra = [name for name in own if name not in labels]
    if extra:
        raise ValueError(f"record {rec.id!r} has labels {extra} that this output has no "
                         f"columns for")
    values = [to_jsonable(v) for v in _values(rec, skip=_SPREAD)]
    for k in range(n_fingers):
        values.extend(to_jsonable(_values(rec.fingers[k])) if k < len(rec.fingers)
                      else [None] * len(FINGER_COLUMNS))
    values.extend(to_jsonable(own.get(name)) for name in labels)
    return values


#: First characters that make a spreadsheet read a cell as a formula (OWASP, "CSV
#: Injection"); a text cell starting with one gets ``FORMULA_ESCAPE`` in front.
FORMULA_STARTS = ("=", "+", "-", "@", "\t", "\r")

#: What goes in front of such a cell: a spreadsheet shows the rest as text.
FORMULA_ESCAPE = "'"


def text_cell(text: str) -> str:
    """A text cell that no spreadsheet runs as a formula: one starting with a character of
    ``FORMULA_STARTS`` gets ``FORMULA_ESCAPE`` in front, unless the whole text is a number
    (``-1.5``, which a spreadsheet reads as the number it is)."""
    if not text.startswith(FORMULA_STARTS):
        return text
    try:
        float(text)
    except ValueError:
        return FORMULA_ESCAPE + text
    return text


def csv_cell(value) -> str:
    """One plain value of ``flat_values`` as CSV text: a list of texts joined."""
    if isinstance(value, list):
        return text_cell(WARNINGS_SEPARATOR.join(value))
    if value is None:
        return ""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value)  # numbers are never escaped: -1.79 stays a number
    if isinstance(value, int):
        return str(value)
    return text_cell(str(value))


class CsvRows:
    """RFC 4180 rows ending in ``\\n``. The csv module quotes a cell holding a character of
    the line terminator only, so a lone ``\\r`` would go out bare and a reader would end
    the row there: a row with one is written with every cell quoted."""

    def __init__(self, stream):
        self._minimal = csv.writer(stream, lineterminator="\n")
        self._quoted = csv.writer(stream, lineterminator="\n", quoting=csv.QUOTE_ALL)

    def writerow(self, cells) -> None:
        quoted = any("\r" in c for c in cells)
        (self._quoted if quoted else self._minimal).writerow(cells)


def csv_row(rec: GraspRecord, n_fingers: int, labels=()) -> list:
    """One record as CSV cells matching ``csv_header(n_fingers, labels)``.

    Raises
    ------
    ValueError
        As ``flat_values``.
    """
    return [csv_cell(v) for v in flat_values(rec, n_fingers, labels)]


@dataclass(frozen=True, slots=True)
class Layout:
    """How one record type is written: ``header(n_fingers, labels)`` and ``types(n_fingers,
    labels)`` name and type the flat columns (CSV, Parquet), ``values(record, n_fingers,
    labels)`` gives a record's plain values in them, ``to_dict(record)`` its JSON form."""

    header: typing.Callable
    types: typing.Callable
    values: typing.Callable
    to_dict: typing.Callable

    @classmethod
    def of(cls, record_type) -> "Layout":
        """The layout of a flat record type (no fingers, no labels): a column per field, a
        3-vector field as ``_x/_y/_z`` (as ``GraspRecord``'s fixed columns)."""
        columns = _typed_columns(record_type)
        return cls(header=lambda n_fingers, labels=(): [name for name, _ in columns],
                   types=lambda n_fingers, labels=(): [kind for _, kind in columns],
                   values=lambda rec, n_fingers, labels=(): [to_jsonable(v) for v in _values(rec)],
                   to_dict=to_jsonable)


#: The layout of ``GraspRecord``: the columns of ``csv_header``.
GRASP_LAYOUT = Layout(csv_header, column_types, flat_values, record_to_dict)


# --------------------------------------------------------------------------------------
# Writers


def format_from_path(path_or_dash, fmt: str | None = None) -> str:
    """The output format: ``fmt`` when given, else from the suffix; ``-`` means CSV.

    Raises
    ------
    ValueError
        For an unknown ``fmt`` or a suffix that names no format.
    """
    if fmt is not None:
        fmt = fmt.lower()
        if fmt not in FORMATS:
            raise ValueError(f"unknown output format {fmt!r}; use one of "
                             f"{', '.join(FORMATS)}")
        return fmt
    if str(path_or_dash) == "-":
        return "csv"
    suffix = Path(path_or_dash).suffix.lower()
    for name, suffixes in FORMATS.items():
        if suffix in suffixes:
            return name
    if not suffix and _is_stream(path_or_dash):  # a pipe or a device is read as stdout is
        return "csv"
    raise ValueError(f"cannot tell the output format from {str(path_or_dash)!r}; name the "
                     f"file {', '.join(SUFFIXES[:-1])} or {SUFFIXES[-1]}, or give --format "
                     f"{'|'.join(FORMATS)}")


def _is_stream(path) -> bool:
    try:
        mode = os.stat(path).st_mode
    except OSError:
        return False
    return stat.S_ISFIFO(mode) or stat.S_ISCHR(mode)


#: How messages name standard output as a target.
STDOUT = "<stdout>"


def _cannot_write(name: str) -> str:
    """The start of a message for an output that refuses bytes (the reason follows)."""
    return "cannot write to standard output" if name == STDOUT else f"{name}: cannot write"


#: Folders whose entries are a process's open descriptors (``/dev/stdout``, ``/dev/fd/N``
#: lead there): a name there is a descriptor to write through, not a file to replace.
_DESCRIPTOR_FOLDER = re.compile(r"/proc/(self|thread-self|\d+)(/task/\d+)?/fd")

#: Symbolic links followed before giving up, as the Linux kernel does (ELOOP).
_MAX_LINKS = 40


@dataclass(frozen=True, slots=True)
class Target:
    """Where records go.

    Attributes
    ----------
    kind : {'stdout', 'stream', 'file'}
        ``stdout`` for ``-``; ``stream`` for a named pipe or a character device, written
        into as it is; ``file`` for a regular file or a new one.
    path : Path or None
        As the user named it (None for ``stdout``); messages use it.
    real : Path or None
        ``file`` only: the path with every symbolic link followed, where the file is written.
    exists : bool
        ``file`` only: whether the file exists already.
    """

    kind: str
    path: Path | None = None
    real: Path | None = None
    exists: bool = False

    @property
    def name(self) -> str:
        """The target as messages name it."""
        return STDOUT if self.path is None else str(self.path)


def _through_descriptor(path: str) -> bool:
    """Whether ``path`` reaches its file through a descriptor link (``/proc/<pid>/fd/N``)."""
    p = os.path.abspath(path)
    for _ in range(_MAX_LINKS):
        if _DESCRIPTOR_FOLDER.fullmatch(os.path.realpath(os.path.dirname(p))):
            return True
        if not os.path.islink(p):
            return False
        p = os.path.join(os.path.dirname(p), os.readlink(p))
    return False


def output_target(path_or_dash) -> Target:
    """Classify an output path: standard output, a stream, or a regular (or new) file.

    Raises
    ------
    OutputError
        For a folder, a socket or block device, a path whose folder is missing or not a
        folder, or one that cannot be inspected; for ``-`` when standard output is closed.
    """
    if str(path_or_dash) == "-":
        if sys.stdout is None:  # started with descriptor 1 closed (``>&-``)
            raise OutputError(f"{_cannot_write(STDOUT)}: it is closed")
        return Target("stdout")
    path = Path(path_or_dash)
    try:
        mode = os.stat(path).st_mode  # follows symbolic links
    except FileNotFoundError:
        mode = None
    except OSError as exc:
        raise OutputError(f"{path}: cannot write here: {exc.strerror}") from exc
    real = Path(os.path.realpath(path))
    if mode is None:  # a new file (or a dangling link: its target is created)
        if not real.parent.is_dir():
            what = "is not a folder" if real.parent.exists() else "does not exist"
            raise OutputError(f"{path}: cannot write here: folder {real.parent} {what}")
        return Target("file", path, real, exists=False)
    if stat.S_ISFIFO(mode) or stat.S_ISCHR(mode):
        return Target("stream", path)
    if stat.S_ISDIR(mode):
        raise OutputError(f"{path}: is a folder; name a file in it, or write {path}/ for a "
                          f"file per object")
    if not stat.S_ISREG(mode):
        raise OutputError(f"{path}: not a regular file, a named pipe or a character device")
    if _through_descriptor(str(path)):
        return Target("stream", path)
    return Target("file", path, real, exists=True)


@contextlib.contextmanager
def signals_deferred():
    """Hold SIGINT and SIGTERM until the block ends, then act on them as before.

    Creating, renaming and removing the temporary file each take several steps; a signal
    between two of them (its handler raising) would leave the file behind for ever.
    """
    if threading.current_thread() is not threading.main_thread():
        yield  # only the main thread runs Python's signal handlers
        return
    held = []
    previous = {}
    for number in (signal.SIGINT, signal.SIGTERM):
        previous[number] = signal.signal(number, lambda signum, frame: held.append(signum))
    try:
        yield
    finally:
        for number, handler in previous.items():
            signal.signal(number, handler)
        for number in dict.fromkeys(held):
            signal.raise_signal(number)


#: Temporary files of ``AtomicFile`` neither committed nor discarded yet, by path.
_LIVE: dict = {}


def discard_temporaries() -> None:
    """Remove every temporary file this process still holds: the CLI's last act, so that a
    signal landing between two steps of the writer's own clean-up leaves nothing behind."""
    for atomic in list(_LIVE.values()):
        atomic.discard()


class AtomicFile:
    """A text (or ``binary``) file written under a temporary name in the target's folder and
    renamed over the target on ``commit``; ``discard`` removes it. A signal (Ctrl-C,
    SIGTERM) during either step is acted on once the step is done, and the file is listed in
    ``_LIVE`` from its creation to its end, so it never outlives the run."""

    def __init__(self, target: Path, name: str, binary: bool = False):
        self.target = target
        self.name = name
        folder = target.parent
        with signals_deferred():
            while True:
                tmp = folder / f".{target.name}.{secrets.token_hex(6)}.tmp"
                try:  # 0o666 & ~umask, like an ordinary new file
                    fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)
                    break
                except FileExistsError:
                    continue
                except OSError as exc:
                    raise OutputError(f"{name}: cannot write in folder {folder}: "
                                      f"{exc.strerror}") from exc
            self.tmp = tmp
            _LIVE[tmp] = self
            self.file = (os.fdopen(fd, "wb") if binary
                         else os.fdopen(fd, "w", encoding="utf-8", newline=""))

    def commit(self) -> None:
        try:
            with signals_deferred():
                try:
                    self.file.flush()
                    os.fsync(self.file.fileno())
                    self.file.close()
                    os.replace(self.tmp, self.target)
                    _LIVE.pop(self.tmp, None)
                except BaseException:
                    self.discard()
                    raise
        except OSError as exc:
            raise OutputError(f"{self.name}: cannot write: {exc.strerror}") from exc
        try:  # make the rename itself durable
            dir_fd = os.open(self.target.parent, os.O_RDONLY)
        except OSError:
            return
        try:
            os.fsync(dir_fd)
        except OSError:
            pass
        finally:
            os.close(dir_fd)

    def discard(self) -> None:
        with signals_deferred():
            try:
                self.file.close()
            finally:
                try:
                    os.unlink(self.tmp)
                except FileNotFoundError:
                    pass
                _LIVE.pop(self.tmp, None)


def truncate_partial_line(path: Path) -> None:
    """Cut a JSON Lines file after its last newline (drop a line cut short by a kill)."""
    with open(path, "rb+") as f:
        size = f.seek(0, os.SEEK_END)
        if size == 0:
            return
        f.seek(size - 1)
        if f.read(1) == b"\n":
            return
        pos = size
        block = 65536
        while pos > 0:
            start = max(0, pos - block)
            f.seek(start)
            chunk = f.read(pos - start)
            i = chunk.rfind(b"\n")
            if i >= 0:
                f.truncate(start + i + 1)
                return
            pos = start
        f.truncate(0)


class RecordWriter:
    """Writes records in one format to a stream or a file; use ``open_writer``.

    Use as a context manager: on a normal exit the output is completed (and, for an atomic
    file, renamed into place); when the block raises, an atomic file is discarded and the
    target left as it was.
    """

    def __init__(self, fmt: str, stream, *, atomic: AtomicFile | None = None,
                 own_stream: bool = False, n_fingers: int | None = None, labels=(),
                 flush_each: bool = False, name: str = STDOUT, layout: Layout = GRASP_LAYOUT):
        self.format = fmt
        self.name = name
        self._layout = layout
        self._stream = stream  # binary for Parquet, text for the others
        self._atomic = atomic
        self._own = own_stream
        self._n_fingers = n_fingers
        self._labels = tuple(labels)
        self._flush_each = flush_each
        self._buffer: list | None = None
        self._csv = None
        self._parquet = None
        self._count = 0
        self._closed = False
        if fmt in FLAT_FORMATS:
            if n_fingers is None:
                self._buffer = []  # finger count unknown: rows wait for close()
            else:
                self._open_rows(n_fingers, self._labels)
        elif fmt == "json":
            with self._writing():
                stream.write("[")

    def _open_rows(self, n_fingers: int, labels: tuple) -> None:
        """Start the flat rows of CSV or Parquet: the columns are fixed from here on."""
        self._n_fingers, self._labels = n_fingers, labels
        with self._writing():
            if self.format == "csv":
                self._csv = CsvRows(self._stream)
                self._csv.writerow(self._layout.header(n_fingers, labels))
            else:
                from . import parquet  # pyarrow is loaded only for a Parquet output

                columns = (self._layout.header(n_fingers, labels), self._layout.types(n_fingers, labels))
                self._parquet = parquet.ParquetRows(self._stream, n_fingers, labels,
                                                    flush=self._flush_each, columns=columns)

    def _write_row(self, record: GraspRecord) -> None:
        values = self._layout.values(record, self._n_fingers, self._labels)
        if self.format == "csv":
            self._csv.writerow([csv_cell(v) for v in values])
        else:
            self._parquet.append(values)

    @contextlib.contextmanager
    def _writing(self):
        """Turn a failed write (disk full, device gone) into an ``OutputError``."""
        try:
            yield
        except BrokenPipeError:
            raise  # the reader left: not a fault of the output path
        except OSError as exc:
            raise OutputError(f"{_cannot_write(self.name)}: {exc.strerror}") from exc

    @property
    def count(self) -> int:
        """Records written so far."""
        return self._count

    def write(self, record: GraspRecord) -> None:
        """Write one record."""
        if self._closed:
            raise ValueError("write to a closed RecordWriter")
        with self._writing():
            if self._buffer is not None:
                self._buffer.append(record)
            elif self.format in FLAT_FORMATS:
                self._write_row(record)
            else:
                text = json.dumps(self._layout.to_dict(record), allow_nan=False)
                if self.format == "json":
                    self._stream.write(("\n" if self._count == 0 else ",\n") + text)
                else:
                    self._stream.write(text + "\n")
            self._count += 1
            if self._flush_each and self._parquet is None:  # Parquet flushes by row group
                self._stream.flush()

    def write_all(self, records) -> int:
        """Write every record of an iterable; return how many."""
        n = 0
        for rec in records:
            self.write(rec)
            n += 1
        return n

    def close(self) -> None:
        """Finish the output (CSV header and rows, JSON's closing bracket, Parquet's last row
        group and footer) and commit it."""
        if self._closed:
            return
        try:
            with self._writing():
                if self._buffer is not None:
                    n = max((len(r.fingers) for r in self._buffer), default=0)
                    seen = dict.fromkeys(name for r in self._buffer for name in r.labels or ())
                    extra = tuple(name for name in seen if name not in self._labels)
                    self._open_rows(n, self._labels + extra)
                    for rec in self._buffer:
                        self._write_row(rec)
                    self._buffer = None
                if self.format == "json":
                    self._stream.write("\n]\n" if self._count else "]\n")
                elif self._parquet is not None:
                    self._parquet.close()
        except BaseException:
            self.abort()  # no temporary file left behind
            raise
        self._closed = True
        if self._atomic is not None:
            self._atomic.commit()
            return
        with self._writing():
            if self._own:
                self._stream.close()
            else:
                self._stream.flush()

    def abort(self) -> None:
        """Stop without completing: an atomic file is discarded, a stream is flushed."""
        if self._closed:
            return
        self._closed = True
        if self._parquet is not None:
            self._parquet.abort()  # no footer: a stream's reader sees no complete file
        if self._atomic is not None:
            self._atomic.discard()
            return
        try:  # the error that stopped the writer is the one to report, not this one
            if self._own:
                self._stream.close()
            else:
                self._stream.flush()
        except (OSError, ValueError):
            pass

    def __enter__(self) -> "RecordWriter":
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is None:
            self.close()
        else:
            self.abort()


def open_writer(path_or_dash, fmt: str | None = None, *, n_fingers: int | None = None,
                labels=(), append: bool = False, whole: bool = False,
                stdout=None, layout: Layout = GRASP_LAYOUT) -> RecordWriter:
    """Open a record writer.

    Parameters
    ----------
    path_or_dash : str or Path
        Output file, or ``-`` for standard output.
    fmt : {'csv', 'json', 'jsonl', 'parquet'}, optional
        Default from the suffix (``.csv``, ``.json``, ``.jsonl``/``.ndjson``, ``.parquet``);
        CSV for ``-``.
    n_fingers : int, optional
        CSV and Parquet: the number of finger column groups. Given, rows are written as they
        come; omitted, they are held until ``close`` and the largest finger count is used.
    labels : sequence of str
        CSV and Parquet: the label names of the run, one column each after the finger
        columns (``label_column``); with ``n_fingers`` omitted, labels first seen in the
        records are added after them. JSON and JSON Lines keep each record's ``labels``.
    append : bool
        JSON Lines to a file only: continue an existing file (``--resume``); a last line cut
        short is dropped first.
    whole : bool
        JSON Lines to a file too is written whole, as the other formats (a temporary file
        renamed into place on close): a partitioned output's object files.
    stdout : stream, optional
        Used for ``-``; default ``sys.stdout``. Parquet goes to its ``buffer`` when it has
        one (else it must be binary), never to a terminal.
    layout : Layout
        The record type's columns and JSON form; default ``GraspRecord``'s.

    Returns
    -------
    RecordWriter
        A context manager with ``.write(record)``.

    Raises
    ------
    ValueError
        Unknown format, or ``append`` with a format other than JSON Lines.
    OutputError
        The output cannot be written (see ``output_target``), ``append`` to a stream,
        Parquet to a terminal, or two labels with one column.
    """
    fmt = format_from_path(path_or_dash, fmt)
    if n_fingers is not None and n_fingers < 0:
        raise ValueError(f"n_fingers must be >= 0, got {n_fingers}")
    if append and fmt != "jsonl":
        raise ValueError(f"only JSON Lines output can be appended to, not {fmt}")
    binary = fmt == "parquet"
    if fmt in FLAT_FORMATS:
        label_columns(labels)  # two labels on one column: refused before any byte
    target = output_target(path_or_dash)
    if append and target.kind != "file":
        raise OutputError(f"{target.name}: only a regular file can be continued")
    if target.kind == "stdout":
        stream = sys.stdout if stdout is None else stdout
        if binary:
            stream = _binary(stream, target.name)
        return RecordWriter(fmt, stream, n_fingers=n_fingers, labels=labels,
                            flush_each=fmt == "jsonl", layout=layout)
    if target.kind == "file" and (fmt != "jsonl" or whole):
        atomic = AtomicFile(target.real, target.name, binary=binary)
        try:
            return RecordWriter(fmt, atomic.file, atomic=atomic, n_fingers=n_fingers,
                                labels=labels, name=target.name, layout=layout)
        except BaseException:
            atomic.discard()
            raise
    # JSON Lines to a file, or any format into a pipe or device: written as it comes.
    # Appending to a stream leaves a descriptor link's file (``>> f -o /dev/stdout``) whole.
    where = target.real if target.kind == "file" else target.path
    mode = "a" if append or target.kind == "stream" else "w"
    try:
        if append and target.exists:
            truncate_partial_line(where)
        stream = (open(where, mode + "b") if binary
                  else open(where, mode, encoding="utf-8", newline=""))
    except OSError as exc:
        raise OutputError(f"{target.name}: cannot write: {exc.strerror}") from exc
    try:
        if binary:
            _binary(stream, target.name)
        return RecordWriter(fmt, stream, own_stream=True, n_fingers=n_fingers, labels=labels,
                            flush_each=fmt == "jsonl" or target.kind == "stream",
                            name=target.name, layout=layout)
    except BaseException:
        stream.close()
        raise


def _binary(stream, name: str):
    """The binary stream under ``stream`` (its ``buffer``, or itself), never a terminal,
    which would show Parquet's bytes as garbage."""
    try:
        terminal = stream.isatty()
    except (AttributeError, ValueError, OSError):
        terminal = False
    if terminal:
        where = "standard output" if name == STDOUT else name
        raise OutputError(f"refusing to write Parquet, a binary format, to a terminal "
                          f"({where}): give -o FILE.parquet, or redirect it")
    buffer = getattr(stream, "buffer", None)
    if buffer is None:
        return stream
    stream.flush()  # text written before comes first
    return buffer


# --------------------------------------------------------------------------------------
# One run per output


def lock_path(target: Target) -> Path:
    """The lock file of a file target: ``.<name>.lock`` beside the file it names."""
    return target.real.parent / f".{target.real.name}.lock"


class OutputLock:
    """An exclusive lock on a file target, held from before the first byte is read or
    written until the run ends: a second run on the same output is refused.

    The lock is ``flock`` on ``lock_path(target)``, which holds the holder's pid. The kernel
    drops the lock of a process that dies (even by SIGKILL), so a stale file never blocks;
    the file is removed on release, and a run that locked a file since removed tries again.
    """

    def __init__(self, target: Target):
        self.target = target
        self.path = lock_path(target)
        self._fd: int | None = None

    def acquire(self) -> "OutputLock":
        """Take the lock or raise ``OutputError`` naming its holder."""
        import fcntl  # POSIX only; imported here so that the writers load anywhere

        while True:
            try:
                fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o666)
            except OSError as exc:
                raise OutputError(f"{self.target.name}: cannot write in folder "
                                  f"{self.path.parent}: {exc.strerror}") from exc
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                holder = _read_pid(fd)
                os.close(fd)
                who = f"pid {holder}" if holder else "another process"
                raise OutputError(f"{self.target.name}: in use by another softgrasp run "
                                  f"({who}, lock {self.path}); wait for it to end or write "
                                  f"elsewhere") from None
            except OSError as exc:
                os.close(fd)
                raise OutputError(f"{self.target.name}: cannot lock {self.path}: "
                                  f"{exc.strerror}") from exc
            if _same_file(fd, self.path):
                break
            os.close(fd)  # removed by the run that held it: lock the new one
        os.ftruncate(fd, 0)
        os.write(fd, f"{os.getpid()}\n".encode())
        self._fd = fd
        return self

    def release(self) -> None:
        """Remove the lock file and drop the lock (removed first, while still held)."""
        if self._fd is None:
            return
        fd, self._fd = self._fd, None
        try:
            os.unlink(self.path)
        except OSError:
            pass
        finally:
            os.close(fd)

    def __enter__(self) -> "OutputLock":
        return self.acquire()

    def __exit__(self, exc_type, exc, tb) -> None:
        self.release()


def lock_output(target: Target) -> contextlib.AbstractContextManager:
    """A context manager holding ``OutputLock(target)`` for a file target; nothing for
    standard output, a pipe or a device (there is no file to keep whole)."""
    return OutputLock(target) if target.kind == "file" else contextlib.nullcontext()


def _read_pid(fd: int) -> int | None:
    try:
        text = os.pread(fd, 32, 0).decode("ascii", "replace").strip()
    except OSError:
        return None
    return int(text) if text.isdigit() else None


def _same_file(fd: int, path: Path) -> bool:
    try:
        st = os.stat(path)
    except FileNotFoundError:
        return False
    here = os.fstat(fd)
    return (st.st_dev, st.st_ino) == (here.st_dev, here.st_ino)


def read_jsonl_ids(path) -> set:
    """The ids of the records in a JSON Lines file.

    See ``read_jsonl_id_list`` for the rules.
    """
    return set(read_jsonl_id_list(path))


def read_jsonl_id_list(path) -> list:
    """The ids of the records in a JSON Lines file, in file order (for ``--resume``).

    See ``read_jsonl_records`` for the rules.
    """
    return [str(obj["id"]) for obj in read_jsonl_records(path)]


def read_jsonl_records(path):
    """Yield the records of a JSON Lines file as dicts, in file order (for ``--resume``).

    A last line without its newline (a run killed while writing it) is ignored. A missing
    file has no records.

    Parameters
    ----------
    path : str or Path

    Yields
    ------
    record : dict
        With an ``id``.

    Raises
    ------
    ValueError
        When a complete line is not a JSON object with an ``id``.
    """
    path = Path(path)
    try:
        f = open(path, "rb")
    except FileNotFoundError:
        return
    with f:
        for number, line in enumerate(f, start=1):
            if not line.endswith(b"\n"):
                break  # cut short: that record was not finished
            if not line.strip():
                continue
            try:
                obj = json.loads(line)
            except ValueError:
                raise ValueError(f"{path}: line {number}: not valid JSON") from None
            if not isinstance(obj, dict) or "id" not in obj:
                raise ValueError(f"{path}: line {number}: not a record with an 'id'")
            yield obj


# --------------------------------------------------------------------------------------
# The settings a JSON Lines file was written with (``--resume``)


def settings_path(target: Target) -> Path:
    """The settings sidecar of a file target: ``<name>.meta.json`` beside the file."""
    return target.real.parent / f"{target.real.name}.meta.json"


def write_settings(target: Target, settings: dict) -> None:
    """Write the settings sidecar of ``target`` (atomically, as a whole file).

    Raises
    ------
    OutputError
        The sidecar cannot be written.
    """
    path = settings_path(target)
    atomic = AtomicFile(path, str(path))
    try:
        json.dump(to_jsonable(settings), atomic.file, indent=2, allow_nan=False)
        atomic.file.write("\n")
    except BaseException:
        atomic.discard()
        raise
    atomic.commit()


def read_settings(target: Target) -> dict | None:
    """The settings sidecar of ``target``, or None when there is none.

    Raises
    ------
    OutputError
        The sidecar cannot be read or is not a JSON object.
    """
    path = settings_path(target)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        return None
    except (OSError, UnicodeDecodeError) as exc:
        raise OutputError(f"{path}: cannot read: {getattr(exc, 'strerror', None) or exc}") from exc
    try:
        settings = json.loads(text)
    except ValueError:
        settings = None
    if not isinstance(settings, dict):
        raise OutputError(f"{path}: not a settings file (a JSON object); remove it to resume "
                          f"without checking the settings")
    return settings
