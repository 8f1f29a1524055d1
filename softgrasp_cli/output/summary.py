"""Results files (what ``softgrasp score`` wrote) -> one summary per object.

Data form: in, a results file in any output format (JSON Lines, JSON, CSV, Parquet: told
by its first bytes, so a pipe needs no name), read record by record as dicts of the fields
a summary needs (``FIELDS``); out, one ``ObjectSummary`` per object in the order objects
first appear, rendered as an aligned text table, CSV or JSON (docs/output.md, "Summary").
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
import stat
import sys
from dataclasses import dataclass, field

from ..errors import ResultsError, clip
from . import writers
from .records import Status

__all__ = ["FIELDS", "FORMATS", "NO_OBJECT", "ObjectSummary", "read_results", "summarise",
           "render"]

#: Ways to print a summary.
FORMATS = ("text", "csv", "json")

#: The object of a record with neither ``object`` nor ``source`` (written by hand).
NO_OBJECT = "-"

#: Name of standard input in messages.
STDIN = "<stdin>"

#: What a Parquet file starts with.
PARQUET_MAGIC = b"PAR1"

#: Bytes read to tell the format: enough to pass leading blank lines.
HEAD = 65536

#: Significant digits of ``best_q`` in the text table (CSV and JSON give it exactly).
TEXT_DIGITS = 6

#: Columns of the text table aligned left; the counts and ``best_q`` are aligned right.
TEXT_COLUMNS = ("object", "best_id")


@dataclass(slots=True)
class ObjectSummary:
    """The records of one object: ``candidates`` of them, ``counts`` by status (every
    ``Status`` value, 0 included), how many are ``stable``, and the largest ``q`` (N) with
    the id of its record (the first such, on a tie; None when no record has a ``q``)."""

    object: str
    candidates: int = 0
    counts: dict = field(default_factory=lambda: dict.fromkeys((s.value for s in Status), 0))
    stable: int = 0
    best_q: float | None = None
    best_id: str | None = None

    def add(self, row: dict) -> None:
        """Count one record (a dict checked by ``read_results``)."""
        self.candidates += 1
        self.counts[row["status"]] += 1
        self.stable += row.get("stable") is True
        q = row.get("q")
        if q is not None and (self.best_q is None or q > self.best_q):
            self.best_q, self.best_id = q, row["id"]

    def as_dict(self) -> dict:
        """Flat and plain: ``object``, ``candidates``, one count per status, ``stable``,
        ``best_q``, ``best_id`` (the columns of ``render``)."""
        return {"object": self.object, "candidates": self.candidates, **self.counts,
                "stable": self.stable, "best_q": self.best_q, "best_id": self.best_id}


def summarise(rows) -> list:
    """The ``ObjectSummary`` of each object of ``rows``, in order of first appearance.

    Parameters
    ----------
    rows : iterable of dict
        Records as ``read_results`` yields them. A record without ``object`` (written by an
        older softgrasp) counts under its ``source``, one without either under ``NO_OBJECT``.

    Returns
    -------
    summaries : list of ObjectSummary
    """
    by_object = {}
    for row in rows:
        key = row.get("object") or row.get("source") or NO_OBJECT
        if key not in by_object:
            by_object[key] = ObjectSummary(key)
        by_object[key].add(row)
    return list(by_object.values())


# --------------------------------------------------------------------------------------
# Reading results


def read_results(path_or_dash, stdin=None):
    """Yield the records of a results file as dicts of ``FIELDS``, checked, in file order.

    The format is told by the first bytes: ``PAR1`` Parquet, ``{`` JSON Lines, ``[`` JSON,
    anything else CSV. Streams record by record except JSON (one document) and Parquet from
    standard input (read whole: the format needs its footer).

    Parameters
    ----------
    path_or_dash : str or Path
        The file, or ``-`` for standard input.
    stdin : binary stream, optional
        Used for ``-``; default ``sys.stdin.buffer``.

    Yields
    ------
    row : dict
        ``id`` and ``status`` (str), ``object`` and ``source`` (str or None), ``q`` (float
        or None), ``stable`` (bool or None).

    Raises
    ------
    ResultsError
        Naming the file and the line, record or row: the file cannot be read, or a record
        lacks a field or holds a value of the wrong kind.
    """
    name = STDIN if str(path_or_dash) == "-" else str(path_or_dash)
    raw, regular = _open(path_or_dash, name, stdin)
    with raw:
        head = b""
        try:  # a pipe may hand over a few bytes at a time
            while len(head.lstrip()) < len(PARQUET_MAGIC) and len(head) < HEAD:
                more = raw.read(HEAD - len(head))
                if not more:
                    break
                head += more
        except OSError as exc:
            raise ResultsError(name, None, f"cannot read: {exc.strerror}") from exc
        stream = io.BufferedReader(_Prefixed(head, raw))
        start = head.lstrip()[:1]
        if head.startswith(PARQUET_MAGIC):
            yield from _parquet_rows(path_or_dash if regular else stream.read(), name)
        elif start == b"{":
            yield from _jsonl_rows(stream, name)
        elif start == b"[":
            yield from _json_rows(stream, name)
        else:
            yield from _csv_rows(stream, name)


def _open(path_or_dash, name: str, stdin):
    """A binary stream of the input, and whether it is a regular file (which Parquet can
    read in place)."""
    if name == STDIN:
        stream = sys.stdin.buffer if stdin is None else stdin
        return _Borrowed(stream), False
    try:
        mode = os.stat(path_or_dash).st_mode
    except OSError as exc:
        raise ResultsError(name, None, f"cannot read: {exc.strerror}") from exc
    if stat.S_ISDIR(mode):
        raise ResultsError(name, None, "is a folder; name a results file in it")
    try:
        return open(path_or_dash, "rb"), stat.S_ISREG(mode)
    except OSError as exc:
        raise ResultsError(name, None, f"cannot read: {exc.strerror}") from exc


class _Borrowed:
    """Standard input as the reader's stream: read, never closed."""

    def __init__(self, stream):
        self.read = stream.read

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return False


class _Prefixed(io.RawIOBase):
    """The bytes read to tell the format, then the rest of the stream."""

    def __init__(self, head: bytes, rest):
        self._head = memoryview(head)
        self._rest = rest

    def readable(self) -> bool:
        return True

    def readinto(self, buffer) -> int:
        if self._head:
            n = min(len(buffer), len(self._head))
            buffer[:n] = self._head[:n]
            self._head = self._head[n:]
            return n
        data = self._rest.read(len(buffer))
        buffer[:len(data)] = data
        return len(data)


def _lines(stream, name: str):
    """``(line number, text)`` of a UTF-8 stream."""
    for number, raw in enumerate(stream, start=1):
        try:
            yield number, raw.decode("utf-8")
        except UnicodeDecodeError:
            raise ResultsError(name, f"line {number}", "not UTF-8 text") from None


def _jsonl_rows(stream, name: str):
    for number, line in _lines(stream, name):
        if not line.strip():
            continue
        try:
            obj = json.loads(line)
        except ValueError:
            raise ResultsError(name, f"line {number}", "not valid JSON") from None
        yield _checked(obj, name, f"line {number}")


def _json_rows(stream, name: str):
    try:
        document = json.load(io.TextIOWrapper(stream, encoding="utf-8"))
    except UnicodeDecodeError:
        raise ResultsError(name, None, "not UTF-8 text") from None
    except ValueError as exc:
        raise ResultsError(name, f"line {exc.lineno}", "not valid JSON") from None
    if not isinstance(document, list):
        raise ResultsError(name, None, "not a list of records")
    for number, obj in enumerate(document, start=1):
        yield _checked(obj, name, f"record {number}")


def _csv_rows(stream, name: str):
    text = io.TextIOWrapper(stream, encoding="utf-8", newline="")
    reader = csv.reader(text)
    try:
        header = next(reader, None)
        if header is None:
            return  # an empty file: no records
        missing = [f for f in ("id", "status") if f not in header]
        if missing:
            raise ResultsError(name, "line 1", f"not a results file: no column "
                                               f"{', '.join(map(repr, missing))}")
        where = {f: header.index(f) for f in FIELDS if f in header}
        for cells in reader:
            line = f"line {reader.line_num}"
            if len(cells) != len(header):
                raise ResultsError(name, line, f"{len(cells)} cells for {len(header)} columns")
            yield _checked({f: _from_cell(f, cells[i], name, line) for f, i in where.items()},
                           name, line)
    except UnicodeDecodeError:  # decoded a block at a time: the line is not known
        raise ResultsError(name, None, "not UTF-8 text") from None
    except csv.Error as exc:
        raise ResultsError(name, f"line {reader.line_num}", f"not CSV: {exc}") from None


def _from_cell(name_of_field: str, cell: str, name: str, line: str):
    """A CSV cell as the JSON value of its field (``writers``' rules read backwards)."""
    if cell == "":
        return None
    if name_of_field == "q":
        try:
            return float(cell)
        except ValueError:
            raise ResultsError(name, line, f"q: not a number: {cell!r}") from None
    if name_of_field == "stable":
        return {"true": True, "false": False}.get(cell, cell)  # anything else is refused
    return cell


def _parquet_rows(source, name: str):
    from . import parquet  # pyarrow is loaded only for a Parquet input

    try:
        for number, row in enumerate(parquet.read_rows(source, FIELDS), start=1):
            yield _checked(row, name, f"row {number}")
    except ValueError as exc:
        if isinstance(exc, ResultsError):
            raise
        raise ResultsError(name, None, str(exc)) from None


#: The values each field may hold, as ``(check, what it must be)``.
_KINDS = {
    "id": (lambda v: isinstance(v, str), "a text"),
    "status": (lambda v: v in {s.value for s in Status},
               f"one of {', '.join(s.value for s in Status)}"),
    "object": (lambda v: v is None or isinstance(v, str), "a text or empty"),
    "source": (lambda v: v is None or isinstance(v, str), "a text or empty"),
    "q": (lambda v: v is None or (isinstance(v, (int, float)) and not isinstance(v, bool)
                                  and math.isfinite(v)), "a finite number or empty"),
    "stable": (lambda v: v is None or isinstance(v, bool), "true, false or empty"),
}

#: The record fields a summary reads.
FIELDS = tuple(_KINDS)


def _checked(obj, name: str, where: str) -> dict:
    """The ``FIELDS`` of one record, each checked; ``id`` and ``status`` are required."""
    if not isinstance(obj, dict):
        raise ResultsError(name, where, "not a record (an object with 'id' and 'status')")
    for required in ("id", "status"):
        if obj.get(required) is None:
            raise ResultsError(name, where, f"no {required!r}")
    row = {}
    for f in FIELDS:
        value = obj.get(f)
        check, what = _KINDS[f]
        if not check(value):
            raise ResultsError(name, where, f"{f}: must be {what}, got {_shown(value)}")
        row[f] = float(value) if f == "q" and value is not None else value
    return row


def _shown(value) -> str:
    return clip(json.dumps(value) if not isinstance(value, str) else repr(value))


# --------------------------------------------------------------------------------------
# Printing


def _columns() -> list:
    return list(ObjectSummary("").as_dict())


def render(summaries, fmt: str = "text") -> str:
    """The summaries as text: an aligned table (``text``), CSV or JSON (a list of objects).

    Every format has the columns of ``ObjectSummary.as_dict``; the text table rounds
    ``best_q`` to ``TEXT_DIGITS`` significant digits and shows an empty value as ``-``.
    """
    if fmt not in FORMATS:
        raise ValueError(f"unknown summary format {fmt!r}; use one of {', '.join(FORMATS)}")
    rows = [s.as_dict() for s in summaries]
    if fmt == "json":
        return json.dumps(rows, indent=2, allow_nan=False) + "\n"
    if fmt == "csv":
        out = io.StringIO()
        w = csv.writer(out, lineterminator="\n")
        w.writerow(_columns())
        for row in rows:  # a lone '-' is no formula: NO_OBJECT stays as it is
            w.writerow([v if v == NO_OBJECT else writers.csv_cell(v) for v in row.values()])
        return out.getvalue()
    cells = [_columns()] + [[_text(v) for v in row.values()] for row in rows]
    widths = [max(len(r[i]) for r in cells) for i in range(len(cells[0]))]
    right = [c not in TEXT_COLUMNS for c in cells[0]]
    lines = ["  ".join(c.rjust(w) if right[i] else c.ljust(w)
                       for i, (c, w) in enumerate(zip(r, widths))).rstrip() for r in cells]
    return "\n".join(lines) + "\n"


def _text(value) -> str:
    if value is None:
        return NO_OBJECT
    if isinstance(value, float):
        return f"{value:.{TEXT_DIGITS}g}"
    return " ".join(str(value).split())  # a line break in an id would break the table
