"""Candidate files -> a checked ``Job`` (docs/input.md, "Candidate file").

The file is read (``documents``), overridden (``overrides``, ``--set``), checked against its
declaration (``schema.CandidateFile``) and against its gripper (``fit``). A fault of the
whole file raises an ``InputError`` naming the file and the dotted field; a fault of one
candidate becomes an ``InputError`` entry of ``Job.candidates`` (naming the candidate by id,
or by ``#<index>`` when it has no usable id) and the others go on.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Iterable

from pydantic import ValidationError

from ..errors import InputError, clip
from .documents import MAX_ALIAS_NODES, MAX_BYTES, STDIN_NAME, read_document
from .fields import Invalid, identifier, index_id, join
from .gripper import GripperSpec, resolve_gripper
from .overrides import apply_overrides
from .schema import Candidate, CandidateFile, ContactParams, ObjectSpec, first_error

__all__ = ["Job", "load_job", "job_from_mapping", "fit"]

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
    candidates : tuple of (Candidate or InputError)
        In input order; an ``InputError`` stands for a candidate that failed its checks.
    """

    source: Path | str
    object: ObjectSpec
    gripper: GripperSpec
    contact: ContactParams
    gravity: float
    candidates: tuple

    @property
    def valid(self) -> tuple:
        """The candidates that passed their checks."""
        return tuple(c for c in self.candidates if isinstance(c, Candidate))

    @property
    def errors(self) -> tuple:
        """The ``InputError`` entries of ``candidates``."""
        return tuple(c for c in self.candidates if isinstance(c, InputError))


def fit(candidate: Candidate, gripper: GripperSpec) -> None:
    """Check a candidate against the file's gripper: what scoring needs before it presses
    a pad, so that ``validate`` and ``score`` agree.

    Raises
    ------
    Invalid
        An explicit contact without a pad (its own or ``gripper.pad``; a gripper with
        fingers gives none), a pose without a gripper with fingers, a width above the
        gripper's ``max_width``.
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
        return
    if not gripper.has_fingers:
        raise Invalid("a pose needs a gripper with fingers (a bundled name or a gripper "
                      "file); this file's gripper has none", ("pose",))
    widest = gripper.file.max_width
    if widest is not None and candidate.width > widest * (1.0 + MAX_WIDTH_SLACK):
        raise Invalid(f"must be at most the gripper's max_width {widest:.6g} m, got "
                      f"{candidate.width:.6g} m", ("width",))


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
        fit(candidate, gripper)
    except Invalid as e:
        field = where
        for part in e.at:
            field = join(field, part)
        raise _Fault(field, e.message) from None
    return candidate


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
    head = {**mapping, "candidates": []} if isinstance(raw, list) else mapping
    try:
        checked = CandidateFile.model_validate(head, context=context)
    except ValidationError as e:
        field, message = first_error(e)
        raise InputError(file, None, field or None, message) from None
    gripper = resolve_gripper(checked.gripper, mapping.get("gripper"), file, base,
                              max_bytes=max_bytes, max_alias_nodes=max_alias_nodes)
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


def load_job(path_or_dash, overrides: Iterable[str] = (), stdin=None, *,
             max_bytes: int = MAX_BYTES, max_alias_nodes: int = MAX_ALIAS_NODES) -> Job:
    """Read, override and check one candidate file.

    Parameters
    ----------
    path_or_dash : str or Path
        The file (``.json`` read as JSON, anything else as YAML), or ``-`` for stdin.
    overrides : iterable of str
        ``key=value`` items applied before the checks (see ``apply_overrides``).
    stdin : file-like, optional
        Read for ``-``; default ``sys.stdin``. Relative paths in it start from the working
        directory.
    max_bytes : int
        Largest file accepted.
    max_alias_nodes : int
        Most nodes YAML aliases may expand to.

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
    data = read_document(path_or_dash, stdin=stdin, max_bytes=max_bytes,
                         max_alias_nodes=max_alias_nodes)
    overrides = tuple(overrides)
    if overrides:
        data = apply_overrides({} if data is None else data, overrides, file=str(source))
    return job_from_mapping(data, source=source, base_dir=base, max_bytes=max_bytes,
                            max_alias_nodes=max_alias_nodes)
