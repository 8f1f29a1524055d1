"""Records of a run -> one file per object in a folder, and an index of the finished ones.

Data form: in, the run's jobs (``input.candidates.Job``, in input order) and their records
in the same order; out, ``DIR/<object><suffix>`` per object, written whole (a temporary
file renamed into place) once the records have passed the object's last job, and
``DIR/index.jsonl``, one line per finished object appended after its file is in place:
``{"object", "file", "format", "records", "bytes", "sha256", "settings"}``. A file the
index does not list is not finished. Layout, names and resume rules: docs/output.md,
"Partitioned output".
"""

from __future__ import annotations

import hashlib
import json
import os
import re
import unicodedata
from dataclasses import asdict, dataclass
from pathlib import Path

from ..digests import sha256_file
from ..errors import OutputError
from . import writers

__all__ = ["INDEX", "DEFAULT_FORMAT", "Entry", "is_directory", "index_target", "object_file",
           "object_files", "read_index", "Partition"]

#: The index of a partitioned output, in its folder.
INDEX = "index.jsonl"

#: The format of the object files when ``--format`` is not given.
DEFAULT_FORMAT = "jsonl"

#: Characters written ``%XX`` in a file name: ``%`` itself (so that every name decodes back
#: and two objects never share a file), folder separators, control characters, and those
#: Windows refuses in a name.
_ESCAPED = re.compile(r'[%/\\\x00-\x1f\x7f<>:"|?*]')

#: Names Windows gives to devices, whatever the suffix; also the index's own name.
_RESERVED = frozenset({"CON", "PRN", "AUX", "NUL", "INDEX", *(f"COM{i}" for i in range(10)),
                       *(f"LPT{i}" for i in range(10))})

#: The longest stem (bytes) of an object's file: NAME_MAX (255) less the suffix (at most
#: 8, ``.parquet``) and the 18 bytes the temporary file adds (``.NAME.<12 hex>.tmp``).
MAX_STEM = 229

#: Hex digits of the object name's SHA-256 that end a stem cut to ``MAX_STEM``.
_HASH_DIGITS = 12


def _escape(char: str) -> str:
    return "".join(f"%{b:02X}" for b in char.encode("utf-8"))


def is_directory(output) -> bool:
    """Whether ``-o`` names a partitioned output: a path ending in ``/``, or an existing
    folder whose name has no format's suffix (``out.csv`` as a folder is a mistake for a
    file, and refused as one)."""
    text = str(output)
    if text == "-":
        return False
    if text.endswith(("/", os.sep)):
        return True
    return Path(text).is_dir() and Path(text).suffix.lower() not in writers.SUFFIXES


def index_target(output) -> writers.Target:
    """The index of the partitioned output ``output`` as a file target, its folder made
    (not its parents) when missing; the run's lock is beside it, in the folder.

    Raises
    ------
    OutputError
        The folder's parent does not exist, the path is not a folder, or the folder cannot
        be made.
    """
    folder = Path(str(output).rstrip("/" + os.sep) or "/")
    try:
        folder.mkdir()
    except FileExistsError:
        if not folder.is_dir():
            raise OutputError(f"{output}: is not a folder; give a folder for one file per "
                              f"object, or drop the trailing /") from None
    except FileNotFoundError:
        raise OutputError(f"{output}: cannot write here: folder {folder.parent} does not "
                          f"exist") from None
    except OSError as exc:
        raise OutputError(f"{output}: cannot make the folder: {exc.strerror}") from exc
    return writers.output_target(folder / INDEX)


def object_file(name, fmt: str) -> str:
    """The file name of an object's records: its name, made safe, and the format's suffix.

    ``%``, ``/``, ``\\``, control characters and ``<>:"|?*`` are written ``%XX`` (their
    UTF-8 bytes), as are a leading ``.`` (no hidden file, no ``..``), a trailing ``.`` or
    space, and the first letter of a Windows device name or of ``index`` (``CON`` ->
    ``%43ON``); a name of none is ``%``. A stem longer than ``MAX_STEM`` bytes is cut and
    ends in ``~`` and 12 hex digits of the name's SHA-256.

    Parameters
    ----------
    name : str or None
        The object's name (records' ``object``).
    fmt : str
        A format of ``writers.FORMATS``.

    Returns
    -------
    file : str
        E.g. ``object_file("mug/1", "jsonl") == "mug%2F1.jsonl"``.
    """
    name = "" if name is None else str(name)
    stem = _ESCAPED.sub(lambda m: _escape(m.group()), name)
    if stem.startswith("."):
        stem = "%2E" + stem[1:]
    if stem.endswith((".", " ")):
        stem = stem[:-1] + _escape(stem[-1])
    if stem.split(".")[0].upper() in _RESERVED:
        stem = _escape(stem[0]) + stem[1:]
    if len(stem.encode("utf-8")) > MAX_STEM:
        digest = hashlib.sha256(name.encode("utf-8", "surrogatepass")).hexdigest()[:_HASH_DIGITS]
        cut = stem.encode("utf-8")[:MAX_STEM - _HASH_DIGITS - 1].decode("utf-8", "ignore")
        stem = cut + "~" + digest
    return (stem or "%") + writers.FORMATS[fmt][0]


def object_files(names, fmt: str) -> dict:
    """``object_file`` of each name, by name.

    Raises
    ------
    OutputError
        When two names give files that a case-insensitive or normalising file system (macOS,
        Windows) would take for one (``Mug`` and ``mug``): the data set would not copy there.
    """
    files, seen = {}, {}
    for name in names:
        file = object_file(name, fmt)
        key = unicodedata.normalize("NFC", file).casefold()
        if key in seen:
            raise OutputError(f"objects {seen[key]!r} and {name!r} would be one file ({file}) on a "
                              f"case-insensitive file system; give one of them another object.name")
        seen[key] = name
        files[name] = file
    return files


@dataclass(frozen=True, slots=True)
class Entry:
    """One finished object of the index.

    Attributes
    ----------
    object : str
    file : str
        Its records' file, in the index's folder.
    format : str
    records : int
        Records in the file.
    bytes : int
        The file's size, B.
    sha256 : str
        The file's SHA-256, hex.
    settings : dict
        What its records depend on (``--resume``'s settings for the object's jobs).
    """

    object: str
    file: str
    format: str
    records: int
    bytes: int
    sha256: str
    settings: dict



def read_index(target: writers.Target) -> dict:
    """The entries of an index, by object (a later line for one object wins); a last line
    cut short by a kill is dropped, a missing index has none.

    Raises
    ------
    OutputError
        A complete line that is not an entry, naming the index and the line.
    """
    entries = {}
    try:
        f = open(target.real, "rb")
    except FileNotFoundError:
        return entries
    with f:
        for number, line in enumerate(f, start=1):
            if not line.endswith(b"\n"):
                break  # cut short: its object is not finished
            try:
                entry = Entry(**json.loads(line))
            except (ValueError, TypeError):
                raise OutputError(f"{target.name}: line {number}: not an index entry; remove "
                                  f"the line to score that object again") from None
            entries[entry.object] = entry
    return entries


class Partition:
    """A partitioned output for the jobs of one run, under the lock of its folder.

    Parameters
    ----------
    target : writers.Target
        The index (``index_target``).
    jobs : list of Job
        In input order.
    fmt : str
        The format of the object files.
    settings : callable
        ``settings(jobs) -> dict``: what the records of those jobs depend on.
    n_fingers : int
    labels : sequence of str
        CSV and Parquet: the run's finger count and labels, the same columns in every file.
    """

    def __init__(self, target, jobs, fmt: str, settings, *, n_fingers: int, labels=()):
        self.target = target
        self.folder = target.real.parent
        self.shown = target.path.parent  # as the user named it, for messages
        self.format = fmt
        self.n_fingers, self.labels = n_fingers, tuple(labels)
        self.jobs = list(jobs)
        groups = {}
        for job in self.jobs:
            groups.setdefault(job.object.name, []).append(job)
        self.files = object_files(groups, fmt)
        self.settings = {name: settings(group) for name, group in groups.items()}
        self.finished = {}  # object -> Entry, skipped by this run

    def name(self) -> str:
        """The output as messages name it: the folder with a trailing ``/``."""
        return str(self.shown) + "/"

    def refuse_existing(self) -> None:
        """Refuse to write over a file of this run's objects that no index lists: it is not
        softgrasp's to replace without ``--overwrite``."""
        for name, file in self.files.items():
            if (self.folder / file).exists():
                raise OutputError(f"{self.shown / file} already exists, and {self.target.name} does not "
                                  f"list it. Use --overwrite to replace it")

    def clear(self) -> None:
        """``--overwrite``: remove the index, then the files it lists (no other file)."""
        entries = read_index(self.target)
        try:
            self.target.real.unlink(missing_ok=True)
            for entry in entries.values():
                if entry.format in writers.FORMATS and entry.file == object_file(entry.object, entry.format):
                    (self.folder / entry.file).unlink(missing_ok=True)
        except OSError as exc:
            raise OutputError(f"{self.name()}: cannot remove {exc.filename}: {exc.strerror}") from exc

    def resume(self, differences, fail_on: bool = False) -> set:
        """Take the objects the index lists as finished (skipped by this run), checked.

        Parameters
        ----------
        differences : callable
            ``differences(before, now) -> list of str``: what differs between two settings.
        fail_on : bool
            Read the finished files' records for ``--fail-on``.

        Returns
        -------
        failed : set
            The ``--fail-on`` conditions the finished objects' records meet (with ``fail_on``).

        Raises
        ------
        OutputError
            A finished object's file is missing, or its SHA-256 or format is not the index's,
            or its settings differ from this run's: naming the file and what differs.
        """
        from .summary import read_results

        failed = set()
        entries = read_index(self.target)
        for name, file in self.files.items():
            entry = entries.get(name)
            if entry is None:
                continue
            path, shown = self.folder / entry.file, self.shown / entry.file
            if entry.format != self.format:
                raise OutputError(f"cannot --resume: {shown} was written as {entry.format}, not "
                                  f"{self.format}; give --format {entry.format}")
            if entry.file != file:  # an index edited by hand names no file outside the folder
                raise OutputError(f"cannot --resume: {self.target.name} lists {entry.file!r} for "
                                  f"object {name!r}, not {file!r}")
            found = differences(entry.settings, self.settings[name])
            if found:
                raise OutputError(f"cannot --resume: {shown} was written with other settings: "
                                  f"{'; '.join(found)}. Resume with the same ones, or start again "
                                  f"with --overwrite")
            try:
                digest = sha256_file(path)
            except OSError as exc:
                raise OutputError(f"cannot --resume: {shown}, listed in {self.target.name}: "
                                  f"{exc.strerror}") from exc
            if digest != entry.sha256:
                raise OutputError(f"cannot --resume: {shown} is not the file {self.target.name} lists "
                                  f"(its SHA-256 differs): it was changed after softgrasp wrote it")
            if fail_on:
                for row in read_results(path):
                    if row["status"] == "error":
                        failed.add("error")
                    if row["stable"] is not True:
                        failed.add("unstable")
            self.finished[name] = entry
        return failed

    def _unfinished(self) -> list:
        """Positions of the jobs of the objects not finished."""
        return [j for j, job in enumerate(self.jobs) if job.object.name not in self.finished]

    def todo(self, scenes: dict) -> tuple[list, dict]:
        """The jobs of the objects not finished, and their scenes, by their new position."""
        keep = self._unfinished()
        return [self.jobs[j] for j in keep], {k: scenes[j] for k, j in enumerate(keep) if j in scenes}

    def writer(self) -> "PartitionWriter":
        """A writer of the unfinished objects' records, in the order of their jobs."""
        return PartitionWriter(self, [self.jobs[j] for j in self._unfinished()])


#: A temporary file of ``writers.AtomicFile`` for the file ``NAME``.
_TEMPORARY = re.compile(r"\.(?P<file>.+)\.[0-9a-f]{12}\.tmp")


class PartitionWriter:
    """Writes the records of ``jobs`` (in order) into one file per object, each committed
    with its index entry when the records pass the object's last job; use as a context
    manager, like ``writers.RecordWriter``.

    An object whose records stop short (an interrupt, a dead worker) leaves no file and no
    temporary file; the objects finished before it keep their files and entries.
    """

    def __init__(self, partition: Partition, jobs):
        self.partition = partition
        self.jobs = list(jobs)
        self.name = partition.name()
        self._last = {job.object.name: j for j, job in enumerate(self.jobs)}
        self._open = {}  # object -> RecordWriter
        self._job = 0  # the job the next record belongs to
        self._in_job = 0  # its records written so far
        self._count = 0
        self._closed = False
        self._sweep()
        index = partition.target.real
        try:
            if index.exists():
                writers.truncate_partial_line(index)
            self._index = open(index, "a", encoding="utf-8", newline="")
        except OSError as exc:
            raise OutputError(f"{partition.target.name}: cannot write: {exc.strerror}") from exc
        self._advance()

    def _sweep(self) -> None:
        """Remove temporary files of this run's objects that a killed run left behind."""
        mine = {self.partition.files[job.object.name] for job in self.jobs}
        for path in self.partition.folder.iterdir():
            found = _TEMPORARY.fullmatch(path.name)
            if found and found["file"] in mine:
                path.unlink(missing_ok=True)

    @property
    def count(self) -> int:
        """Records written so far."""
        return self._count

    def write(self, record) -> None:
        """Write one record, the next of the jobs' records in order."""
        if self._closed or self._job >= len(self.jobs):
            raise ValueError("write past the last record of the jobs")
        name = self.jobs[self._job].object.name
        if record.object != name:
            raise ValueError(f"record {record.id!r} of object {record.object!r} where one of "
                             f"{name!r} comes next")
        self._writer(name).write(record)
        self._in_job += 1
        self._count += 1
        self._advance()

    def _writer(self, name):
        if name not in self._open:
            path = self.partition.folder / self.partition.files[name]
            self._open[name] = writers.open_writer(
                path, self.partition.format, n_fingers=self.partition.n_fingers,
                labels=self.partition.labels, whole=True)
        return self._open[name]

    def _advance(self) -> None:
        """Pass the jobs whose records are all written, finishing each object at its last."""
        while self._job < len(self.jobs) and self._in_job >= len(self.jobs[self._job].candidates):
            name = self.jobs[self._job].object.name
            if self._last[name] == self._job:
                self._finish(name)
            self._job += 1
            self._in_job = 0

    def _finish(self, name) -> None:
        """Commit an object's file, then its index entry: a signal waits for both."""
        part = self.partition
        writer = self._writer(name)
        with writers.signals_deferred():
            writer.close()
            del self._open[name]
            path = part.folder / part.files[name]
            entry = Entry(name, part.files[name], part.format, writer.count, path.stat().st_size,
                          sha256_file(path), part.settings[name])
            try:
                self._index.write(json.dumps(writers.to_jsonable(asdict(entry)), allow_nan=False) + "\n")
                self._index.flush()
                os.fsync(self._index.fileno())
            except OSError as exc:
                raise OutputError(f"{part.target.name}: cannot write: {exc.strerror}") from exc

    def close(self) -> None:
        """End the run: every object must be finished (else it is aborted)."""
        if self._closed:
            return
        if self._open or self._job < len(self.jobs):
            self.abort()
            raise ValueError("the records ended before the jobs' last")
        self._closed = True
        self._index.close()

    def abort(self) -> None:
        """Stop: the unfinished objects' temporary files are removed, the index kept."""
        if self._closed:
            return
        self._closed = True
        for writer in self._open.values():
            writer.abort()
        self._open.clear()
        self._index.close()

    def __enter__(self) -> "PartitionWriter":
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is None:
            self.close()
        else:
            self.abort()
