"""What a worker runs: one object's chunk of candidates, from the job and scene it keeps.

Imports no Dask: a task is a plain function of plain, picklable values.
"""

from __future__ import annotations

import hashlib
import os
import threading
import uuid
from collections import OrderedDict
from dataclasses import dataclass, replace
from typing import Any

from ..digests import input_sha256
from ..errors import InputError
from ..input import load_job
from ..input.documents import STDIN_NAME
from ..pipeline import Comparisons, MeshCache, _Context, scene_for

#: Objects (job and prepared scene) a worker keeps: enough for the chunks of the few objects
#: in flight around it, few enough that a data set of thousands of meshes fits in memory.
KEPT = 4


@dataclass(frozen=True, slots=True)
class Piece:
    """One job as a task names it.

    Attributes
    ----------
    key : str
        sha256 of everything its records depend on besides the candidates' indices: the
        input files' contents, the file's name, the overrides, the mesh root, the comparisons.
    path : str
        The candidate file as the run names it (``Job.source``).
    cwd : str
        The client's working directory, which relative paths start from.
    overrides : tuple of str
    mesh_root : str or None
    compare : Comparisons
    n : int
        Candidates of the job, as the client read it.
    job : Job or None
        The job itself, candidates sliced to the chunk, when there is no file to read again
        (standard input).
    """

    key: str
    path: str
    cwd: str
    overrides: tuple
    mesh_root: str | None
    compare: Comparisons
    n: int
    job: Any = None


def pieces(jobs, overrides=(), mesh_root=None, compare: Comparisons = Comparisons(),
           digests: dict | None = None) -> list[Piece]:
    """The ``Piece`` of every job.

    Parameters
    ----------
    jobs : list of Job
    overrides : iterable of str
    mesh_root : str or Path, optional
    compare : Comparisons
    digests : dict, optional
        sha256 by file path, as the run hashed them already (``--resume`` settings); files
        not in it are hashed here.
    """
    digests = dict(digests or {})
    overrides = tuple(overrides)
    cwd = os.getcwd()
    out = []
    for job in jobs:
        files = (job.source, *job.files, job.object.mesh, job.gripper.path)
        stdin = str(job.source) == STDIN_NAME
        parts = [str(job.source), repr(overrides), repr(mesh_root), repr(compare)]
        for path in files:
            if path is not None and str(path) != STDIN_NAME:
                if str(path) not in digests:
                    digests[str(path)] = input_sha256(path)
                parts.append(f"{os.path.abspath(str(path))}:{digests[str(path)]}")
        if stdin:  # nothing to hash: unique to this run
            parts.append(uuid.uuid4().hex)
        key = hashlib.sha256("\n".join(parts).encode()).hexdigest()
        out.append(Piece(key, str(job.source), cwd, overrides, None if mesh_root is None else str(mesh_root),
                         compare, len(job.candidates), job if stdin else None))
    return out


def chunk_task(piece: Piece, start: int, stop: int) -> list:
    """Records of candidates ``start`` to ``stop`` of a job, in order.

    A candidate that raises is an error record (``pipeline.score_candidate``); a job that no
    longer loads as the client loaded it raises ``InputError``.
    """
    if piece.job is not None:
        job = piece.job  # sliced to this chunk by the client
        offset = start
    else:
        job, offset = None, 0
    job, scene = _kept(piece, job)
    with _LOCK:  # an array file's reader keeps its open file and last block: one thread at a time
        items = [(0, k, job.candidates[k - offset], job.labels(k - offset)) for k in range(start, stop)]
    context = _Context([job], {0: scene}, None, piece.compare)
    return [context.record(item) for item in items]


def sliced(job, start: int, stop: int):
    """A job of a list of candidates cut to a chunk (what a ``Piece.job`` task carries)."""
    return replace(job, candidates=tuple(job.candidates[start:stop]))


# The worker's jobs and scenes, most recently used last; a lock, as a worker may run
# several tasks at once in threads.
_KEPT: OrderedDict = OrderedDict()
_LOCK = threading.Lock()


def _kept(piece: Piece, job=None):
    with _LOCK:
        if piece.key in _KEPT:
            _KEPT.move_to_end(piece.key)
            kept_job, scene = _KEPT[piece.key]
            return (kept_job if job is None else job), scene
        if job is None:
            job = _load(piece)
        scene = scene_for(job, MeshCache(), piece.compare)
        _KEPT[piece.key] = (None if piece.job is not None else job, scene)
        while len(_KEPT) > KEPT:
            _KEPT.popitem(last=False)
        return job, scene


def _load(piece: Piece):
    """The job of a candidate file, read as the client read it."""
    here = os.getcwd()
    # the names records carry are the client's: a worker elsewhere cannot resolve them
    if not os.path.isabs(piece.path) and os.path.realpath(here) != os.path.realpath(piece.cwd):
        raise InputError(piece.path, None, None, f"a relative path, and this worker runs in {here}, "
                         f"not in {piece.cwd}: start the workers there, or name the files by absolute paths")
    job = load_job(piece.path, piece.overrides, mesh_root=piece.mesh_root)
    if len(job.candidates) != piece.n:
        raise InputError(piece.path, None, None, f"changed during the run: {len(job.candidates)} "
                         f"candidates, {piece.n} when the run started")
    return job

