"""Candidate files -> a checked ``Job`` (docs/input.md, "Candidate file").

The file is read (``documents``; an ACRONYM grasp file by ``acronym``, as the candidate
file it stands for), overridden (``overrides``, ``--set``), checked against its declaration
(``schema.CandidateFile``) and against its gripper (``fit``). A fault of the whole file
raises an ``InputError`` naming the file and the dotted field; a fault of one candidate
becomes an ``InputError`` entry of ``Job.candidates`` (naming the candidate by id, or by
``#<index>`` when it has no usable id) and the others go on.

A list of candidates is checked when the file is read; an array file's candidates
(``arrays``) are checked as they are read, one at a time, so that a million of them take no
more memory than a block of them.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Iterable, Iterator

from pydantic import ValidationError

from ..errors import InputError, clip
from . import arrays
from .documents import MAX_ALIAS_NODES, MAX_BYTES, STDIN_NAME, read_document
from .fields import INDEX_MARK, Invalid, identifier, index_id, join
from .gripper import GripperSpec, resolve_gripper
from .overrides import apply_overrides
from .schema import Candidate, CandidateFile, ContactParams, ObjectSpec, first_error

__all__ = ["Job", "Checked", "load_job", "job_from_mapping", "fit", "shared_ids",
           "candidate_id"]

#: Suffixes of array files: candidates of a candidate file, not candidate files themselves.
ARRAY_SUFFIXES = tuple(arrays.SUFFIXES)

#: A pose's width may exceed the gripper's ``max_width`` by this fraction: the rounding of a
#: width printed to as many digits as ``max_width``.
MAX_WIDTH_SLACK = 1e-9


@dataclass(frozen=True, slots=True, eq=False)
class Job:
    """One checked candidate file.

    Attributes
    ----------
    source : Path or str
        The file (as named by the user), or ``'<stdin>'``.
    object : ObjectSpec
    gripper : GripperSpec
    contact : ContactParams
    gravity : float
        m/s^2, positive.
    candidates : sequence of (Candidate or InputError)
        In input order; an ``InputError`` stands for a candidate that failed its checks. A
        tuple for a list of the file, a ``Checked`` (read and checked item by item) for an
        array file.
    """

    source: Path | str
    object: ObjectSpec
    gripper: GripperSpec
    contact: ContactParams
    gravity: float
    candidates: Sequence

    @property
    def valid(self) -> tuple:
        """The candidates that passed their checks (every one read: for a batch, iterate
        ``candidates`` instead)."""
        return tuple(c for c in self.candidates if isinstance(c, Candidate))

    @property
    def errors(self) -> tuple:
        """The ``InputError`` entries of ``candidates`` (every one read)."""
        return tuple(c for c in self.candidates if isinstance(c, InputError))

    @property
    def lazy(self) -> bool:
        """Whether the candidates are read as they are asked for (an array file)."""
        return isinstance(self.candidates, Checked)

    def labels(self, k: int) -> dict | None:
        """The data set's labels of candidate ``k`` (an ACRONYM file's), or None."""
        return self.candidates.labels(k) if self.lazy else None

    @property
    def label_names(self) -> tuple:
        """The names of the labels its candidates carry (``labels``), in order."""
        return tuple(self.candidates.label_names) if self.lazy else ()

    def ids(self) -> Iterator[str]:
        """The ids its records carry, in order (``candidate_id``), read lazily."""
        if self.lazy:
            return self.candidates.ids()
        return (candidate_id(c) for c in self.candidates)

    @property
    def files(self) -> tuple:
        """Files its candidates are read from besides ``source`` (an array file)."""
        return (self.candidates.path,) if self.lazy and self.candidates.path else ()


class Checked(Sequence):
    """The candidates of an array file, each checked against the gripper (``fit``) as it is
    read: a sequence of ``Candidate`` or ``InputError`` that holds none of them.

    Parameters
    ----------
    source : arrays.ArrayCandidates
        The rows, read in blocks (``arrays.open_reference``).
    gripper : GripperSpec
    file : str
        The candidate file, for messages.
    """

    def __init__(self, source, gripper: GripperSpec, file: str):
        self.source, self.gripper, self.file = source, gripper, file

    @property
    def path(self) -> Path:
        """The array file read."""
        return self.source.path

    @property
    def label_names(self) -> tuple:
        return self.source.label_names

    def labels(self, k: int) -> dict | None:
        return self.source.labels(k)

    def __len__(self) -> int:
        return len(self.source)

    def __getitem__(self, k):
        if isinstance(k, slice):
            return [self[i] for i in range(*k.indices(len(self)))]
        if k < 0:
            k += len(self)
        return self._checked(k, self.source[k])

    def __iter__(self) -> Iterator:
        for k, item in enumerate(self.source):
            yield self._checked(k, item)

    def ids(self) -> Iterator[str]:
        """The ids of its records, in order, without reading the rows' poses."""
        return self.source.ids()

    def _checked(self, k: int, item):
        if isinstance(item, InputError):
            return item
        # a row's fault is named as the array reader names it: by the array and the row
        try:
            return fit(item, self.gripper)
        except Invalid as e:
            role = "widths" if e.at[:1] in ((), ("width",)) else "transforms"
            return InputError(self.file, item.id, self.source.fields[role].format(k=k),
                              e.message)


def fit(candidate: Candidate, gripper: GripperSpec) -> Candidate:
    """Check a candidate against the file's gripper: what scoring needs before it presses
    a pad, so that ``validate`` and ``score`` agree.

    Returns
    -------
    Candidate
        The candidate as scored: a pose without a ``width`` gets the gripper's
        ``default_width``.

    Raises
    ------
    Invalid
        An explicit contact without a pad (its own or ``gripper.pad``; a gripper with
        fingers gives none), a pose without a gripper with fingers, a pose without a width
        where the gripper has no ``default_width``, a width above the gripper's
        ``max_width``.
    """
    if candidate.contacts is not None:
        if gripper.pad is None:
            for k, contact in enumerate(candidate.contacts):
                if contact.pad is None:
                    why = ("a gripper with fingers gives none to explicit contacts"
                           if gripper.has_fingers else "this file's gripper has none")
                    raise Invalid(f"no pad for this contact: give it a 'pad' or give the "
                                  f"file 'gripper: {{pad: ...}}' ({why})",
                                  ("contacts", k, "pad"))
        return candidate
    if not gripper.has_fingers:
        raise Invalid("a pose needs a gripper with fingers (a bundled name or a gripper "
                      "file); this file's gripper has none", ("pose",))
    if candidate.width is None:
        default = gripper.default_width
        if default is None:
            raise Invalid("missing required key 'width' (a pose needs the opening width, "
                          "metres; this file's gripper has no default_width)")
        candidate = candidate.model_copy(update={"width": float(default)})
    widest = gripper.file.max_width
    if widest is not None and candidate.width > widest * (1.0 + MAX_WIDTH_SLACK):
        raise Invalid(f"must be at most the gripper's max_width {widest:.6g} m, got "
                      f"{candidate.width:.6g} m", ("width",))
    narrowest = getattr(gripper, "min_width", None)
    if narrowest is not None and candidate.width < narrowest:
        raise Invalid(f"must be at least {narrowest:.6g} m, the narrowest opening of the "
                      f"gripper's joint, got {candidate.width:.6g} m", ("width",))
    return candidate


def _candidate_id(value):
    """The id of a candidate as written, or None when it has no usable one."""
    if not isinstance(value, dict):
        return None
    try:
        return identifier(value.get("id"))
    except Invalid:
        return None


def _candidate(item, where: str, context: dict, gripper: GripperSpec) -> Candidate:
    """A checked candidate; raises ``(field, message)`` as an ``Invalid`` with ``at=where``."""
    try:
        candidate = Candidate.model_validate(item, context=context)
    except ValidationError as e:
        field, message = first_error(e, where)
        raise _Fault(field, message) from None
    try:
        return fit(candidate, gripper)
    except Invalid as e:
        field = where
        for part in e.at:
            field = join(field, part)
        raise _Fault(field, e.message) from None


class _Fault(Exception):
    def __init__(self, field: str, message: str):
        super().__init__(field, message)
        self.field, self.message = field, message


def job_from_mapping(mapping, *, source: Path | str = "<mapping>",
                     base_dir: Path | str | None = None, max_bytes: int = MAX_BYTES,
                     max_alias_nodes: int = MAX_ALIAS_NODES) -> Job:
    """Check a candidate file's content.

    Parameters
    ----------
    mapping : dict
        The file as read (docs/input.md).
    source : Path or str
        Name for messages and ``Job.source``.
    base_dir : Path, optional
        Folder that relative paths (mesh, gripper file) start from; default the working
        directory.
    max_bytes, max_alias_nodes : int
        Bounds for a gripper file it reads.

    Returns
    -------
    Job

    Raises
    ------
    InputError
        For faults of the whole file; a bad candidate is an entry of ``Job.candidates``.
    """
    file = str(source)
    base = Path(os.path.abspath(Path.cwd() if base_dir is None else base_dir))
    context = {"base_dir": base}
    if mapping is None:
        raise InputError(file, None, None, "file is empty; expected a candidate file "
                                           "(version: 1, object, candidates)")
    raw = mapping.get("candidates") if isinstance(mapping, dict) else None
    opened = _opened(raw)  # an ACRONYM file's, read already
    # the candidates are checked one by one below, each fault its own
    head = {**mapping, "candidates": []} if isinstance(raw, list) or opened else mapping
    try:
        checked = CandidateFile.model_validate(head, context=context)
    except ValidationError as e:
        field, message = first_error(e)
        raise InputError(file, None, field or None, message) from None
    gripper = resolve_gripper(checked.gripper, mapping.get("gripper"), file, base,
                              max_bytes=max_bytes, max_alias_nodes=max_alias_nodes)
    if not isinstance(raw, list):
        fits_arrays(gripper, raw, file)
        rows = raw if opened else arrays.open_reference(raw, base, file)
        return Job(source, checked.object, gripper, checked.contact or ContactParams(),
                   checked.gravity, Checked(rows, gripper, file))
    candidates: list = []
    first: dict[str, int] = {}
    for i, item in enumerate(raw):
        where = f"candidates[{i}]"
        cid = _candidate_id(item)
        if cid is not None and cid in first:
            candidates.append(InputError(file, cid, join(where, "id"),
                                         f"duplicate id {clip(repr(cid))}; first used by "
                                         f"candidates[{first[cid]}]"))
            continue
        if cid is not None:
            first[cid] = i
        try:
            candidates.append(_candidate(item, where, context, gripper))
        except _Fault as e:
            candidates.append(InputError(file, cid if cid is not None else index_id(i),
                                         e.field, e.message))
    return Job(source, checked.object, gripper, checked.contact or ContactParams(),
               checked.gravity, tuple(candidates))


def fits_arrays(gripper: GripperSpec, raw, file: str) -> None:
    """Refuse, as a fault of the file, what every row of an array file would be refused
    for: poses without a gripper with fingers, or without widths where the gripper has no
    default."""
    if not gripper.has_fingers:
        raise InputError(file, None, "gripper", "an array file's candidates are poses: they "
                         "need a gripper with fingers (a bundled name or a gripper file)")
    if isinstance(raw, dict) and raw.get("widths") is None and gripper.default_width is None:
        raise InputError(file, None, "candidates.widths", "missing: this file's gripper has "
                         "no default_width; give an array's key or one width for every row, m")


def _opened(raw) -> bool:
    """Whether ``candidates`` is an array file's rows, opened already (an ACRONYM file's)."""
    return isinstance(raw, arrays.ArrayCandidates)


def is_acronym(path) -> bool:
    """Whether a file named on the command line is an ACRONYM grasp file (an HDF5 file of
    that layout, ``acronym.is_acronym``)."""
    if str(path) == "-" or Path(path).suffix.lower() not in (".h5", ".hdf5"):
        return False
    from . import acronym
    return acronym.is_acronym(path)


#: ``load_job``'s ``document`` when the file is still to be read.
UNREAD = object()


def acronym_mapping(path, mesh_root=None) -> dict:
    """The candidate file an ACRONYM grasp file stands for (docs/input.md, "ACRONYM
    files"): its object, the bundled ``franka-panda``, ``contact.mu`` its friction (when it
    has one), and its grasps as the candidates (an ``arrays.ArrayCandidates``)."""
    from . import acronym
    data = acronym.read_acronym(path, mesh_root=mesh_root)
    return {"version": 1, "object": dict(data.object), "gripper": data.gripper,
            "contact": {} if data.mu is None else {"mu": data.mu},
            "candidates": data.candidates}


def load_job(path_or_dash, overrides: Iterable[str] = (), stdin=None, *,
             max_bytes: int = MAX_BYTES, max_alias_nodes: int = MAX_ALIAS_NODES,
             mesh_root=None, document=UNREAD) -> Job:
    """Read, override and check one candidate file.

    Parameters
    ----------
    path_or_dash : str or Path
        The file (``.json`` read as JSON, an ACRONYM grasp file by its reader, anything
        else as YAML), or ``-`` for stdin.
    overrides : iterable of str
        ``key=value`` items applied before the checks (see ``apply_overrides``).
    stdin : file-like, optional
        Read for ``-``; default ``sys.stdin``. Relative paths in it start from the working
        directory.
    max_bytes : int
        Largest file accepted.
    max_alias_nodes : int
        Most nodes YAML aliases may expand to.
    mesh_root : str or Path, optional
        The data set root an ACRONYM file's mesh path starts from (default: the folder
        above its ``grasps/``).
    document : object, optional
        The file's content, read already (``manifest.expand`` reads each file once).

    Returns
    -------
    Job

    Raises
    ------
    InputError
        For faults of the whole file (see ``job_from_mapping``).
    """
    if str(path_or_dash) == "-":
        source: Path | str = STDIN_NAME
        base = Path.cwd()
    else:
        source = Path(path_or_dash)
        base = Path(os.path.abspath(source)).parent
    if document is not UNREAD:
        data = document
    elif is_acronym(source):
        data = acronym_mapping(source, mesh_root)
    elif source != STDIN_NAME and source.suffix.lower() in ARRAY_SUFFIXES and source.is_file():
        raise InputError(str(source), None, None,
                         "an array file, not a candidate file: name it from a candidate "
                         "file's 'candidates: {file: ...}' with the object and gripper it is "
                         "for (docs/input.md, \"candidates: {file: ...}\")")
    else:
        data = read_document(path_or_dash, stdin=stdin, max_bytes=max_bytes,
                             max_alias_nodes=max_alias_nodes)
    overrides = tuple(overrides)
    if overrides:
        data = apply_overrides({} if data is None else data, overrides, file=str(source))
    return job_from_mapping(data, source=source, base_dir=base, max_bytes=max_bytes,
                            max_alias_nodes=max_alias_nodes)


def candidate_id(candidate) -> str:
    """The id a candidate's record will carry (also for one that failed its checks)."""
    if isinstance(candidate, InputError):
        return str(candidate.candidate) if candidate.candidate is not None else ""
    return candidate.id


def shared_ids(jobs) -> list[str]:
    """Warnings for files of one run that hold the same object (``object.name``) and share
    candidate ids: their records are told apart by ``source`` only.

    Both files are scored as they are (a file's own ids are unique; ``(object, id)`` is
    unique where each object's candidates come from one file). Only files that share an
    object name are compared, their ids held in a set.
    """
    jobs = list(jobs)
    by_name: dict = {}
    for job in jobs:
        by_name.setdefault(job.object.name, []).append(job)
    notes = []
    for name, members in by_name.items():
        if len(members) < 2:
            continue
        first: dict[str, str] = {}  # id -> the file that holds it first
        for job in members:
            here = str(job.source)
            shared = []
            for cid in job.ids():
                if cid.startswith(INDEX_MARK):  # a candidate without an id, named by index
                    continue
                if first.setdefault(cid, here) != here:
                    shared.append(cid)
            if shared:
                notes.append(f"{here}: {len(shared)} candidate ids of object {clip(repr(name))} "
                             f"also in an earlier file (e.g. {clip(repr(shared[0]))}, first in "
                             f"{clip(first[shared[0]])}); their records differ in source only: "
                             f"give one file another object.name")
    return notes
