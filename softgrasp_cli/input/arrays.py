"""Grasp candidates from array files: ``(N, 4, 4)`` poses in ``.npy``, ``.npz`` or HDF5
(docs/input.md, "Array files").

Data form: a *column* is an ``(N, ...)`` numeric array of a file, read ``BLOCK`` rows at a
time and never whole (a ``.npy`` file and a stored ``.npz`` member by offset, a compressed
member streamed from the zip, an HDF5 dataset by slices) and never unpickled.
``ArrayCandidates`` makes each row a ``schema.Candidate`` (or the ``InputError`` of a bad
row) as it is asked for, checking a block of rows at once; a million rows take a block's
memory.
"""

from __future__ import annotations

import os
import struct
import zipfile
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from numpy.lib import format as npy_format
from pydantic import TypeAdapter, ValidationError

from .. import checks, tolerances
from ..errors import InputError, clip
from ..frames import nearest_rotation
from .fields import (INDEX_MARK, Invalid, describe, fmt, index_id, positive, readable_file,
                     suggestion)
from .schema import (Candidate, Pose, first_error, matrix_fault, projection_note,
                     rotation_deviation, rotation_deviations)

__all__ = ["ArrayCandidates", "ArrayFault", "Column", "Scaled", "open_reference", "npy_column",
           "npz_columns", "h5_column", "numeric", "read_ids", "BLOCK", "REFERENCE_KEYS",
           "SUFFIXES"]

#: Rows read and checked at once: big enough that the vectorised checks dominate, small
#: enough that a block of poses (4096 x 128 B = 512 KiB) never counts.
BLOCK = 4096

#: The keys of an array reference (``candidates: {file: ..., ...}``).
REFERENCE_KEYS = ("file", "transforms", "widths", "ids", "frame")

#: Array file kinds by suffix.
SUFFIXES = {".npy": "npy", ".npz": "npz", ".h5": "hdf5", ".hdf5": "hdf5"}

_LAST_ROW = np.array([0.0, 0.0, 0.0, 1.0])


class ArrayFault(Exception):
    """A fault of a whole array file: ``key``, the field (below the reference; a dataset
    path of an ACRONYM file) or ``''``, and the message."""

    def __init__(self, key: str, message: str):
        super().__init__(key, message)
        self.key, self.message = key, message


# --------------------------------------------------------------------------------------
# Columns


class Column:
    """An ``(N, ...)`` array of a file, read by blocks of ``BLOCK`` rows; the last block
    read is kept, so that rows asked for in order cost one read a block.

    Attributes
    ----------
    file : Path
    key : str
        Its name in the file (an ``.npz`` member, an HDF5 dataset path; ``''`` for ``.npy``).
    shape : tuple
    dtype : numpy.dtype
    """

    def __init__(self, file: Path, key: str, shape: tuple, dtype):
        self.file, self.key, self.shape, self.dtype = Path(file), key, tuple(shape), np.dtype(dtype)
        self._cached = None

    def __len__(self) -> int:
        return self.shape[0]

    def __getstate__(self):
        state = dict(self.__dict__)
        state["_cached"] = None
        return state

    def _read(self, start: int, stop: int) -> np.ndarray:
        raise NotImplementedError

    def block(self, b: int) -> np.ndarray:
        """Rows ``b * BLOCK`` to ``(b + 1) * BLOCK`` (fewer at the end)."""
        if self._cached is None or self._cached[0] != b:
            self._cached = (b, self._read(b * BLOCK, min((b + 1) * BLOCK, len(self))))
        return self._cached[1]

    def row(self, k: int):
        return self.block(k // BLOCK)[k % BLOCK]

    def whole(self) -> np.ndarray:
        """Every row (for the ids, which are checked for duplicates together)."""
        return self._read(0, len(self))

    def close(self) -> None:
        """Let go of the file and the block kept; both come back on next use."""
        self._cached = None


class _Bytes(Column):
    """A C-ordered array stored raw at ``offset`` of its file (a ``.npy`` file, a stored
    ``.npz`` member), read with ``pread``: no file position is shared across ``fork``."""

    def __init__(self, file, key, shape, dtype, offset: int):
        super().__init__(file, key, shape, dtype)
        self.offset = offset
        self._fd = None

    def __getstate__(self):
        state = super().__getstate__()
        state["_fd"] = None
        return state

    def _read(self, start, stop):
        if self._fd is None or self._fd[0] != os.getpid():
            self._fd = (os.getpid(), os.open(self.file, os.O_RDONLY))
        row = self.dtype.itemsize * int(np.prod(self.shape[1:], dtype=np.int64))
        data = os.pread(self._fd[1], (stop - start) * row, self.offset + start * row)
        return np.frombuffer(data, self.dtype).reshape((stop - start, *self.shape[1:]))

    def close(self):
        super().close()
        if self._fd is not None and self._fd[0] == os.getpid():
            os.close(self._fd[1])
        self._fd = None

    __del__ = close


class _Zipped(Column):
    """A compressed ``.npz`` member, decompressed as it is read: in order it streams;
    asked for an earlier row, it starts again from the member's beginning."""

    def __init__(self, file, key, shape, dtype, member: str, header: int):
        super().__init__(file, key, shape, dtype)
        self.member, self.header = member, header
        self._open = None

    def __getstate__(self):
        state = super().__getstate__()
        state["_open"] = None
        return state

    def _read(self, start, stop):
        if self._open is None or self._open[0] != os.getpid():
            archive = zipfile.ZipFile(self.file)
            self._open = (os.getpid(), archive, archive.open(self.member))
        stream = self._open[2]
        row = self.dtype.itemsize * int(np.prod(self.shape[1:], dtype=np.int64))
        stream.seek(self.header + start * row)
        data = stream.read((stop - start) * row)
        return np.frombuffer(data, self.dtype).reshape((stop - start, *self.shape[1:]))

    def close(self):
        super().close()
        if self._open is not None and self._open[0] == os.getpid():
            self._open[2].close()
            self._open[1].close()
        self._open = None


class _Dataset(Column):
    """An HDF5 dataset, read by slices."""

    def __init__(self, h5, key, shape, dtype):
        super().__init__(h5.path, key, shape, dtype)
        self.h5 = h5

    def _read(self, start, stop):
        return self.h5.read(self.key, start, stop)

    def close(self):
        super().close()
        self.h5.close()


class Held(Column):
    """An array already in memory, given by a caller of the Python API."""

    def __init__(self, array, key: str):
        array = np.asarray(array)
        super().__init__(Path("<memory>"), key, array.shape, array.dtype)
        self._array = array

    def _read(self, start, stop):
        return self._array[start:stop]


class Scaled(Column):
    """A numeric column multiplied by ``factor`` (ACRONYM's opening: twice the joint value)."""

    def __init__(self, column: Column, factor: float):
        super().__init__(column.file, column.key, column.shape, np.float64)
        self.column, self.factor = column, float(factor)

    def _read(self, start, stop):
        return np.asarray(self.column._read(start, stop), np.float64) * self.factor

    def close(self):
        super().close()
        self.column.close()


# --------------------------------------------------------------------------------------
# Opening files


def _pickled(name: str, where: str, key: str | None) -> str:
    """The message of an array of pickled objects, with the lines that convert it."""
    stem = Path(name).stem
    get = f"d[{key!r}]" if key else "d"
    return (f"{where} holds pickled Python objects (an object array, as Contact-GraspNet "
            f"stores its dictionary of grasps per segment), which softgrasp never loads "
            f"(unpickling runs code); if you trust the file, re-save its grasps as a plain "
            f"(N, 4, 4) array: d = np.load({name!r}, allow_pickle=True); a = {get}; "
            f"T = np.concatenate([np.reshape(v, (-1, 4, 4)) for v in (a.item().values() if "
            f"a.ndim == 0 else a)]); np.savez('{stem}_plain.npz', transforms=T)")


def _npy_header(stream, name: str, where: str, key: str | None) -> tuple:
    """``(shape, dtype)`` of a ``.npy`` stream, leaving it at the first byte of data."""
    start = stream.read(1)
    if start == b"\x80":  # a pickle protocol mark, not the NUMPY magic
        raise ArrayFault("", _pickled(name, where, key))
    try:
        stream.seek(0)
        version = npy_format.read_magic(stream)
        read = (npy_format.read_array_header_1_0 if version == (1, 0)
                else npy_format.read_array_header_2_0)
        shape, fortran, dtype = read(stream)
    except ValueError as e:
        raise ArrayFault("", f"{where} is not a .npy array ({e})") from None
    if dtype.hasobject:
        raise ArrayFault("", _pickled(name, where, key))
    if fortran and len(shape) > 1:
        raise ArrayFault("", f"{where} is stored in Fortran order, which cannot be read by rows; "
                         f"re-save it C-ordered: np.save(..., np.ascontiguousarray(a))")
    return tuple(shape), dtype


def _nbytes(shape, dtype) -> int:
    return int(np.prod(shape, dtype=np.int64)) * dtype.itemsize


def npy_column(path: Path, name: str | None = None) -> Column:
    """The array of a ``.npy`` file, read by offset.

    Raises
    ------
    ArrayFault
        Not a ``.npy`` array, pickled objects, Fortran order, a truncated file.
    """
    name = name or path.name
    with open(path, "rb") as f:
        shape, dtype = _npy_header(f, name, name, None)
        offset = f.tell()
    if os.path.getsize(path) < offset + _nbytes(shape, dtype):
        raise ArrayFault("", f"{name} is truncated: its header says {shape} {dtype}")
    return _Bytes(path, "", shape, dtype, offset)


def npz_columns(path: Path, name: str | None = None) -> dict[str, Column | ArrayFault]:
    """The arrays of an ``.npz`` file by key (its member names without ``.npy``), each a
    column, or the fault that keeps it from being one (pickled objects...): a fault counts
    only for the key asked for.

    Raises
    ------
    ArrayFault
        Not a zip archive.
    """
    name = name or path.name
    try:
        archive = zipfile.ZipFile(path)
    except (zipfile.BadZipFile, OSError) as e:
        raise ArrayFault("file", f"{name} is not an .npz (zip) archive: {e}") from None
    out: dict = {}
    with archive, open(path, "rb") as raw:
        for info in archive.infolist():
            if not info.filename.endswith(".npy"):
                continue
            key = info.filename[:-4]
            where = f"array {key!r} of {name}"
            try:
                out[key] = _member(archive, raw, info, path, name, key, where)
            except ArrayFault as fault:
                out[key] = fault
            except (zipfile.BadZipFile, OSError, EOFError) as e:
                out[key] = ArrayFault("", f"{where} cannot be read: {e}")
    return out


def _member(archive, raw, info, path, name, key, where) -> Column:
    if info.flag_bits & 0x1:
        raise ArrayFault("", f"{where} is encrypted")
    with archive.open(info) as stream:
        shape, dtype = _npy_header(stream, name, where, key)
        header = stream.tell()
    if info.file_size != header + _nbytes(shape, dtype):
        raise ArrayFault("", f"{where} is truncated: its header says {shape} {dtype}")
    if info.compress_type != zipfile.ZIP_STORED:
        return _Zipped(path, key, shape, dtype, info.filename, header)
    raw.seek(info.header_offset)
    local = raw.read(30)  # the member's local header: its data follows name and extra
    if local[:4] != b"PK\x03\x04":
        raise ArrayFault("", f"{where}: a corrupt zip entry")
    name_len, extra_len = struct.unpack("<HH", local[26:30])
    return _Bytes(path, key, shape, dtype,
                  info.header_offset + 30 + name_len + extra_len + header)


def h5_column(h5, key: str) -> Column:
    """An HDF5 dataset as a column (``hdf5.H5File``).

    Raises
    ------
    ArrayFault
        No such dataset (naming the datasets there), or one of strings.
    """
    kind = h5.kind(key)
    if kind != "dataset":
        there = h5.datasets()
        shown = ", ".join(there[:20]) + (f" and {len(there) - 20} more" if len(there) > 20 else "")
        what = "a group, not a dataset" if kind == "group" else "no such dataset"
        raise ArrayFault("", f"{clip(repr(key))}: {what} in {h5.path.name}"
                         f"{suggestion(key, there)} (its datasets: {shown or 'none'})")
    if h5.is_text(key):
        return _Dataset(h5, key, h5.shape(key), np.dtype(object))
    dtype = h5.dtype(key)
    if dtype.hasobject:
        raise ArrayFault("", f"dataset {key!r} of {h5.path.name} holds objects (variable-length "
                         f"data), not numbers")
    return _Dataset(h5, key, h5.shape(key), dtype)


def numeric(column: Column, what: str, shape: tuple, key: str = "") -> Column:
    """``column`` when it holds real numbers of ``shape`` (``None``: any length); else an
    ``ArrayFault`` of ``key``."""
    where = f"{column.key!r} of {column.file.name}" if column.key else column.file.name
    if column.dtype.kind not in "fiu":
        raise ArrayFault(key, f"{where} must hold real numbers ({what}), got dtype "
                         f"{_dtype(column)}")
    if len(column.shape) != len(shape) or any(
            s is not None and s != a for s, a in zip(shape, column.shape)):
        want = "(" + ", ".join("N" if s is None else str(s) for s in shape) + \
            ("," if len(shape) == 1 else "") + ")"
        raise ArrayFault(key, f"{where} must have shape {want} ({what}), got {column.shape}")
    return column


def _dtype(column: Column) -> str:
    return "string" if column.dtype.hasobject else str(column.dtype)


# --------------------------------------------------------------------------------------
# The reference of a candidate file


def open_reference(ref: dict, base_dir: Path, source: str,
                   field: str = "candidates") -> "ArrayCandidates":
    """The candidates of an array reference ``{file, transforms, widths, ids, frame}``
    (docs/input.md, "Array files"); the transforms are read as the rows are asked for.

    Parameters
    ----------
    ref : dict
        ``file`` (``.npz``, ``.npy``, ``.h5``/``.hdf5``, relative to ``base_dir``);
        ``transforms``: the key of the ``(N, 4, 4)`` ``grasp2obj`` poses (not needed for a
        ``.npy`` file, which holds them alone); ``widths``: a key of ``(N,)`` openings, m,
        or one number for all; ``ids``: a key of ``(N,)`` integers or strings; ``frame``: a
        pose (``{matrix: 4x4}``, or position and quaternion) taking the grasp frame of the
        poses into the object frame.
    base_dir : Path
        The folder the candidate file is in.
    source : str
        The candidate file, as messages name it.
    field : str
        The reference's field in the candidate file.

    Returns
    -------
    ArrayCandidates

    Raises
    ------
    InputError
        ``(source, None, '<field>.<key>', message)``: a missing or unreadable file, a
        missing key (naming the keys there), pickled objects (with the lines that convert
        them), a wrong shape or dtype, widths or ids of another length than the transforms,
        a width number that is not finite and > 0. (A bad row, a repeated id among
        them, is an item of the result.)
    """
    try:
        return _open(ref, Path(base_dir), source, field)
    except ArrayFault as fault:
        at = f"{field}.{fault.key}" if fault.key else field
        raise InputError(source, None, at, fault.message) from None


def _open(ref, base_dir: Path, source: str, field: str) -> "ArrayCandidates":
    if not isinstance(ref, dict):
        raise ArrayFault("", f"expected a list of candidates or a mapping {{file: ..., transforms: "
                         f"...}}, got {describe(ref)}")
    for k in ref:
        if k not in REFERENCE_KEYS:
            raise ArrayFault("", f"unknown key {clip(repr(k))}{suggestion(k, REFERENCE_KEYS)} "
                             f"(valid keys: {', '.join(REFERENCE_KEYS)})")
    if ref.get("file") is None:
        raise ArrayFault("", "missing required key 'file' (the array file)")
    try:
        path = readable_file(ref["file"], base_dir, "array file")
    except Invalid as e:
        raise ArrayFault("file", e.message) from None
    name = str(ref["file"])
    kind = SUFFIXES.get(path.suffix.lower())
    if kind is None:
        raise ArrayFault("file", f"{clip(name)}: an array file ends in "
                             f"{', '.join(SUFFIXES)}, got {clip(repr(path.suffix))}")
    keys = {k: ref.get(k) for k in ("transforms", "widths", "ids")}
    for k, v in keys.items():
        if v is not None and (k != "widths" or isinstance(v, str)) and (
                not isinstance(v, str) or not v.strip()):
            raise ArrayFault(k, f"must be the key of an array in {clip(name)}, got {describe(v)}")
    column = _lookup(path, name, kind)
    if kind == "npy":
        for k in ("widths", "ids"):
            if isinstance(keys[k], str):
                raise ArrayFault(k, f"{clip(name)} is a .npy file, which holds one array (the "
                                f"transforms); give {k} in an .npz or HDF5 file beside them"
                             + (", or one number for every width" if k == "widths" else ""))
    elif keys["transforms"] is None:
        raise ArrayFault("", "missing required key 'transforms' (the key of the (N, 4, 4) "
                         "poses in the file)")
    transforms = numeric(column(keys["transforms"], "transforms"), "grasp2obj poses",
                         (None, 4, 4), "transforms")
    n = len(transforms)
    widths = ref.get("widths")
    if isinstance(widths, str):
        widths = numeric(column(widths, "widths"), "openings, m", (n,), "widths")
    elif widths is not None:
        try:
            widths = positive(widths)
        except Invalid as e:
            raise ArrayFault("widths", f"{e.message} (one opening for every row, m; or the key "
                                   f"of an (N,) array)") from None
    ids = None if keys["ids"] is None else read_ids(column(keys["ids"], "ids"), n)
    frame, note = (None, None) if ref.get("frame") is None else _frame(ref["frame"], field)
    rows = {role: f"{field}[{{k}}].{role}" for role in ("transforms", "widths", "ids")}
    out = ArrayCandidates(source, transforms, widths=widths, ids=ids, frame=frame,
                          frame_note=note, fields=rows)
    out.close()
    return out


def _lookup(path: Path, name: str, kind: str):
    """``column(key, role)`` of a file: its array ``key`` (a ``ArrayFault`` of ``role`` when
    it has none)."""
    if kind == "npy":
        try:
            only = npy_column(path, name)
        except ArrayFault as fault:
            raise ArrayFault("file", fault.message) from None
        return lambda key, role: only
    if kind == "npz":
        members = npz_columns(path, name)

        def column(key, role):
            found = members.get(key, members.get(key[:-4] if key.endswith(".npy") else None))
            if found is None:
                raise ArrayFault(role, f"no array {clip(repr(key))} in {clip(name)}"
                                   f"{suggestion(key, members)} (its arrays: "
                                   f"{', '.join(members) or 'none'})")
            if isinstance(found, ArrayFault):
                raise ArrayFault(role, found.message)
            return found
        return column
    from .hdf5 import H5File, is_hdf5
    if not is_hdf5(path):
        raise ArrayFault("file", f"{clip(name)} is not an HDF5 file")
    h5 = H5File(path)

    def dataset(key, role):
        try:
            return h5_column(h5, key)
        except ArrayFault as fault:
            raise ArrayFault(role, fault.message) from None
    return dataset


def read_ids(column: Column, n: int, key: str = "ids") -> np.ndarray:
    """The ``(n,)`` ids of a column, integers or strings (``str`` dtype), read whole.

    Raises
    ------
    ArrayFault
        Of ``key``: another length, or another dtype (floats, booleans).
    """
    where = f"{column.key!r} of {column.file.name}" if column.key else column.file.name
    if column.shape != (n,):
        raise ArrayFault(key, f"{where} must have shape ({n},) (one id a row, as the transforms), "
                         f"got {column.shape}")
    kind = column.dtype.kind
    if kind not in "iuSUO":
        raise ArrayFault(key, f"{where} must hold integers or strings (ids), got dtype "
                         f"{column.dtype}")
    ids = column.whole()
    if kind == "S":
        try:
            return np.char.decode(ids, "utf-8")
        except UnicodeDecodeError as e:
            raise ArrayFault(key, f"{where} holds bytes that are not UTF-8 text: {e}") from None
    if kind == "O":  # HDF5 strings, decoded already
        return np.array([str(v) for v in ids], dtype=str) if len(ids) else np.array([], str)
    return ids


def _frame(value, field: str) -> tuple:
    """The checked ``(4, 4)`` frame matrix and the warning of its projection (or None)."""
    try:
        matrix = TypeAdapter(Pose).validate_python(value)
    except ValidationError as e:
        at, message = first_error(e, "frame")
        raise ArrayFault(at, message) from None
    note = None
    if isinstance(value, dict) and value.get("matrix") is not None:
        note = projection_note(*rotation_deviation(np.array(value["matrix"], float)[:3, :3]),
                               field=f"{field}.frame.matrix")
    return matrix, note


# --------------------------------------------------------------------------------------
# The candidates


class ArrayCandidates(Sequence):
    """The rows of an array file as candidates, read and checked block by block.

    Each item is a pose ``schema.Candidate`` (read-only ``(4, 4)`` float64 ``pose``,
    ``frame @ T`` with ``T``'s rotation made its nearest rotation; ``width`` a float, m,
    or None; ``id`` a string) or the ``InputError`` of its row: an id that is empty, starts
    with ``#`` or repeats an earlier row's; a pose that is not finite, whose last row is not
    ``0 0 0 1`` or whose rotation is beyond ``tolerances.ROTATION_PROJECT`` of a rotation
    (one within it is projected, with the warning a YAML matrix gets); a width that is not
    a finite number > 0.

    Parameters
    ----------
    source : str
        The file messages name (the candidate file, or an ACRONYM file).
    transforms : Column
        ``(N, 4, 4)`` numbers.
    widths : Column, float or None
        ``(N,)`` openings, m, one for all, or none (the gripper's default).
    ids : (N,) int or str array, optional
        Default: the row index (``'0'``, ``'1'``, ...).
    frame : (4, 4) float, optional
        Maps the poses' frame into the object frame.
    frame_note : str, optional
        A warning every candidate carries (the frame's rotation projected).
    labels : dict of str to Column, optional
        ``(N,)`` per-row values by name (``labels(k)``).
    fields : dict, optional
        The field of a row's fault for ``transforms``, ``widths`` and ``ids``, a format of
        ``k``; default ``candidates[{k}].<role>``.
    """

    def __init__(self, source, transforms: Column, widths=None, ids=None, frame=None,
                 frame_note=None, labels=None, fields=None):
        self.source = str(source)
        self.transforms = transforms
        self.widths = widths
        self.frame = None if frame is None else np.asarray(frame, np.float64)
        self.notes = () if frame_note is None else (frame_note,)
        self._labels = dict(labels or {})
        self.fields = {role: f"candidates[{{k}}].{role}" for role in
                       ("transforms", "widths", "ids")} | dict(fields or {})
        self._ids = ids
        self._id_faults = {} if ids is None else self._check_ids(ids)
        self._checked = None

    @property
    def path(self) -> Path:
        """The array file read."""
        return self.transforms.file

    @property
    def label_names(self) -> tuple:
        """The names of ``labels(k)``, in order (none for a plain array file)."""
        return tuple(self._labels)

    def labels(self, k: int) -> dict | None:
        """Row ``k``'s labels as Python values (a non-finite float as None), or None."""
        if not self._labels:
            return None
        return {name: _plain(column.row(k)) for name, column in self._labels.items()}

    def id(self, k: int) -> str:
        """The id of row ``k``, as written (usable or not)."""
        if self._ids is None:
            return str(k)
        value = self._ids[k]
        return str(int(value)) if self._ids.dtype.kind in "iu" else str(value)

    def ids(self):
        """The ids of the rows' records, in order: an unusable id gives ``#<row>``."""
        for k in range(len(self)):
            fault = self._id_faults.get(k)
            yield fault[0] if fault is not None else self.id(k)

    def __len__(self) -> int:
        return len(self.transforms)

    def __getitem__(self, k):
        if not isinstance(k, (int, np.integer)):
            raise TypeError(f"rows are indexed by integers, got {type(k).__name__}")
        n = len(self)
        if not -n <= k < n:
            raise IndexError(f"row {k} of {n}")
        k = int(k) % n
        b = k // BLOCK
        if self._checked is None or self._checked[0] != b:
            self._checked = (b, self._block(b))
        return self._checked[1][k % BLOCK]

    def __iter__(self):
        try:
            for b in range(-(-len(self) // BLOCK)):
                yield from self._block(b)
        finally:
            self.close()

    def close(self) -> None:
        """Close its files (each opens again on next use): a run of many array files
        holds open only the one it reads. Iterating to the end closes them."""
        for column in (self.transforms, self.widths, *self._labels.values()):
            if isinstance(column, Column):
                column.close()

    def __getstate__(self):
        state = dict(self.__dict__)
        state["_checked"] = None
        return state

    def _check_ids(self, ids: np.ndarray) -> dict:
        """``{row: (record id, field, message)}`` of the rows whose id is unusable: empty,
        starting with ``#``, or a repeat (the first row with it keeps it)."""
        faults: dict = {}
        field = self.fields["ids"]
        if ids.dtype.kind == "U":
            stripped = np.char.str_len(np.char.strip(ids)) == 0
            marked = np.char.startswith(ids, INDEX_MARK)
            for k in np.flatnonzero(stripped | marked):
                k = int(k)
                why = ("must be a non-empty string, got " + describe(str(ids[k])) if stripped[k]
                       else f"must not start with {INDEX_MARK!r} (the mark of a candidate "
                            f"without an id, named by its index), got {describe(str(ids[k]))}")
                faults[k] = (index_id(k), field.format(k=k), why)
        # a stable sort puts each id's first row at the head of its run of equal ids
        order = np.argsort(ids, kind="stable")
        ranked = ids[order]
        repeats = np.flatnonzero(ranked[1:] == ranked[:-1]) + 1
        heads = order[np.searchsorted(ranked, ranked[repeats], side="left")]
        for k, owner in zip(order[repeats].tolist(), heads.tolist()):
            if k not in faults:
                cid = self.id(k)
                faults[k] = (cid, field.format(k=k), f"duplicate id {clip(repr(cid))}; first "
                                                     f"used by row {owner}")
        return faults

    def _block(self, b: int) -> list:
        """The items of block ``b``, checked together."""
        start = b * BLOCK
        t = np.asarray(self.transforms.block(b), dtype=np.float64)
        n = len(t)
        finite = np.isfinite(t).all(axis=(1, 2))
        r = np.where(finite[:, None, None], t[:, :3, :3], np.eye(3))
        off, det_off = rotation_deviations(r)
        last = np.where(finite, np.abs(t[:, 3] - _LAST_ROW).max(axis=1), 0.0)
        refused = ~finite | (last > tolerances.ROTATION) | (
            off > tolerances.ROTATION_PROJECT) | (det_off > tolerances.ROTATION_PROJECT)
        poses = np.zeros_like(t)
        poses[:, :3, :3] = nearest_rotation(r)
        poses[:, :3, 3] = np.where(finite[:, None], t[:, :3, 3], 0.0)
        poses[:, 3, 3] = 1.0
        if self.frame is not None:
            poses = self.frame @ poses
        if isinstance(self.widths, Column):
            w = np.asarray(self.widths.block(b), dtype=np.float64)
        elif self.widths is not None:
            w = np.full(n, float(self.widths))
        else:
            w = None
        bad_width = np.zeros(n, bool) if w is None else ~(np.isfinite(w) & (w > 0.0))
        noisy = np.maximum(off, det_off) > tolerances.ROTATION
        out = []
        for i in range(n):
            k = start + i
            fault = self._id_faults.get(k)
            if fault is not None:
                out.append(InputError(self.source, *fault))
                continue
            cid = self.id(k)
            if refused[i] and (why := self._pose_fault(t[i], finite[i])) is not None:
                at, message = why
                out.append(InputError(self.source, cid,
                                      self.fields["transforms"].format(k=k) + at, message))
                continue
            if bad_width[i]:
                out.append(InputError(self.source, cid, self.fields["widths"].format(k=k),
                                      _width_fault(float(w[i]))))
                continue
            candidate = Candidate.model_construct(
                id=cid, pose=checks.readonly(poses[i].copy()),
                width=None if w is None else float(w[i]))
            notes = self.notes
            if noisy[i]:
                notes = (projection_note(float(off[i]), float(det_off[i]), "transforms"),
                         *notes)
            if notes:
                candidate._warnings = notes
            out.append(candidate)
        return out

    @staticmethod
    def _pose_fault(m: np.ndarray, finite: bool) -> tuple | None:
        """``(field suffix, message)`` of a refused pose, or None (within the tolerances
        after all: the block's screen and ``schema.matrix_fault`` round alike but for the
        last bit)."""
        if not finite:
            i, j = (int(x) for x in np.argwhere(~np.isfinite(m))[0])
            return "", f"must be finite numbers, got {m[i, j]} at [{i}, {j}]"
        fault = matrix_fault(m)
        if fault is None:
            return None
        return "".join(f"[{a}]" for a in fault.at), fault.message


def _width_fault(width: float) -> str:
    """The message of a width that is not finite and > 0 (``fields.positive``'s)."""
    if not np.isfinite(width):
        return f"must be a finite number, got {width}"
    return f"must be > 0, got {fmt(width)}"


def _plain(value):
    """A numpy scalar as the Python value a record carries (a non-finite float as None)."""
    value = value.item() if isinstance(value, np.generic) else value
    if isinstance(value, float) and not np.isfinite(value):
        return None
    if isinstance(value, bytes):
        return value.decode("utf-8", "replace")
    return value
