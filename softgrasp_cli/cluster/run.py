"""The client side of a cluster run: connect, hand out chunks, yield records in order."""

from __future__ import annotations

import contextlib
import itertools
import logging
import math
import os
from collections import deque
from concurrent.futures import CancelledError
from dataclasses import replace
from typing import Iterator

from distributed import Client, KilledWorker, LocalCluster

from ..errors import SoftgraspError, WorkerLost
from ..output.records import GraspRecord
from ..pipeline import Comparisons
from .tasks import chunk_task, pieces, sliced

__all__ = ["connect", "records"]

log = logging.getLogger(__name__)

#: Candidates per task at most: 5 to 10 s of work at 50 to 100 candidates per second, which
#: amortises a worker's preparation of the object (a mesh and a gripper, ~0.1 to 1 s) and is
#: all a lost worker costs.
CHUNK_MAX = 500
#: Candidates per task at least: below it, a task's overhead (~1 ms) is felt.
CHUNK_MIN = 8
#: A batch is cut into at least this many chunks per worker thread (when CHUNK_MIN allows),
#: so that a small batch still keeps every worker busy.
CHUNKS_PER_THREAD = 4
#: Chunks in flight per worker thread: one running, one waiting in its queue.
IN_FLIGHT = 2
#: Reruns of a chunk whose task raised (a file system's hiccup); a worker that dies is not
#: one: the scheduler reruns its tasks elsewhere, up to its ``allowed-failures``.
RETRIES = 1
#: Seconds to wait for a first worker (a batch system's queue) before giving up.
WORKER_WAIT = 600.0

#: Seconds to wait for a scheduler to answer.
CONNECT_WAIT = 30.0

#: ``--cluster`` values that start a cluster of worker processes on this machine.
LOCAL = "local"


@contextlib.contextmanager
def connect(address: str) -> Iterator[Client]:
    """A client of a running scheduler (``tcp://host:8786``), or of a ``LocalCluster`` of N
    worker processes (``local`` or ``local:N``, default the cores) started and closed here.

    Raises
    ------
    SoftgraspError
        A malformed ``local:N``, or a scheduler that does not answer.
    """
    if address == LOCAL or address.startswith(LOCAL + ":"):
        count = address[len(LOCAL) + 1:]
        if count and not (count.isdigit() and int(count) > 0):
            raise SoftgraspError(f"--cluster {address}: expected local or local:N with N >= 1 workers")
        n = int(count) if count else os.cpu_count() or 1
        # one thread per process: scoring holds the GIL (the nannies keep BLAS to one thread too)
        with LocalCluster(n_workers=n, threads_per_worker=1, processes=True, dashboard_address=None) as cluster, \
                Client(cluster) as client:
            yield client
        return
    try:
        client = Client(address, timeout=CONNECT_WAIT)
    except (OSError, TimeoutError, ValueError) as exc:
        raise SoftgraspError(f"--cluster {address}: no scheduler answers ({exc})") from None
    with client:
        yield client


def records(jobs, client: Client, *, skip: int = 0, compare: Comparisons = Comparisons(),
            overrides=(), mesh_root=None, digests: dict | None = None,
            chunk: int | None = None) -> Iterator[GraspRecord]:
    """Records of every candidate of ``jobs`` after the first ``skip``, in input order,
    scored by the workers of ``client``.

    Parameters
    ----------
    jobs : list of Job
        As the client read them (``pipeline.prepare``) with ``overrides`` and ``mesh_root``:
        counts, ids and standard input's candidates come from them.
    client : distributed.Client
    skip : int
        Leading records not to score (already written: ``--resume``).
    compare : Comparisons
    overrides : iterable of str
        The ``--set`` items the jobs were read with.
    mesh_root : str or Path, optional
        The ``--mesh-root`` they were read with.
    digests : dict, optional
        sha256 of input files by path, as the run hashed them already (``tasks.pieces``).
    chunk : int, optional
        Candidates per task; default: the batch cut into ``CHUNKS_PER_THREAD`` chunks per
        worker thread, within ``CHUNK_MIN`` to ``CHUNK_MAX``.

    The records are the bytes an in-process run writes: a record depends on its candidate
    and its job's files alone, never on the worker.

    Raises
    ------
    WorkerLost
        The cluster went away (the scheduler lost), or a chunk's workers kept dying
        (``KilledWorker``); every record before the chunk's was yielded.
    """
    jobs = list(jobs)
    parts = pieces(jobs, overrides, mesh_root, compare, digests)
    total = max(sum(p.n for p in parts) - skip, 0)
    if total == 0:
        return
    try:
        client.wait_for_workers(1, timeout=WORKER_WAIT)
    except TimeoutError:
        raise SoftgraspError(f"no worker joined the cluster in {WORKER_WAIT:.0f} s") from None
    threads = max(sum(client.nthreads().values()), 1)
    size = chunk or min(CHUNK_MAX, max(CHUNK_MIN, math.ceil(total / (CHUNKS_PER_THREAD * threads))))
    todo = _chunks(parts, skip, size)
    pending: deque = deque()
    handed = 0
    try:
        while True:
            future = None
            try:
                while len(pending) < IN_FLIGHT * threads and (item := next(todo, None)) is not None:
                    j, start, stop = item
                    piece = parts[j]
                    if piece.job is not None:  # no file to read again: the chunk's candidates go with it
                        piece = replace(piece, job=sliced(jobs[j], start, stop))
                    pending.append((item, client.submit(chunk_task, piece, start, stop, retries=RETRIES, pure=False,
                                                        key=f"softgrasp-{piece.key[:24]}-{start}-{stop}")))
                    handed += stop - start
                if not pending:
                    return
                future = pending[0][1]
                done = future.result()
                # the workers may have grown (a batch system's scaling): fill their queues too
                threads = max(sum(client.nthreads().values()), 1)
            except Exception as exc:
                if _raised_by_task(future, exc):  # a fault of softgrasp or of an input: its own exit
                    raise
                log.debug("the cluster failed", exc_info=True)
                lost = [cid for (j, a, b), _ in pending for cid in _ids(jobs[j], a, b)]
                what = "a worker process died" if isinstance(exc, KilledWorker) else "the cluster was lost"
                raise WorkerLost(lost, len(lost) + total - handed, f"{type(exc).__name__}: {exc}",
                                 what=what) from None
            pending.popleft()
            yield from done
    finally:
        if pending:  # stopped early: nothing left running for this run
            with contextlib.suppress(Exception):  # a client closed already has nothing to cancel
                client.cancel([f for _, f in pending])


def _raised_by_task(future, exc: Exception) -> bool:
    """Whether ``exc`` is what a chunk's task raised, rather than the cluster failing under it
    (a lost scheduler, a closed client, or the chunk's workers killed, ``KilledWorker``)."""
    return (future is not None and not isinstance(exc, (KilledWorker, CancelledError))
            and future.status == "error")


def _chunks(parts, skip: int, size: int):
    """``(job position, start, stop)`` of every chunk after the first ``skip`` candidates;
    a chunk never spans two jobs."""
    for j, piece in enumerate(parts):
        if skip >= piece.n:
            skip -= piece.n
            continue
        for start in range(skip, piece.n, size):
            yield j, start, min(start + size, piece.n)
        skip = 0


def _ids(job, start: int, stop: int) -> list[str]:
    return list(itertools.islice(job.ids(), start, stop))

