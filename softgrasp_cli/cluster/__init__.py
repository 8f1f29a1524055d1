"""Scoring on a Dask cluster (``distributed``): the only package that imports it.

A task is one object's chunk of candidates (``tasks.Piece`` and a ``(start, stop)`` range):
the candidate file's path (or, for standard input, the checked job itself), the ``--set``
overrides, ``--mesh-root`` and the comparisons. A worker loads the job and prepares its scene
once, keeps both for later chunks of the object (keyed by the input files' contents), and
reads its rows from the file itself: no pose goes through the scheduler (``tasks``). The
client hands out a bounded window of chunks and yields their records in input order
(``run``), whatever the cluster's size and whichever worker scored them (docs/output.md,
"Cluster runs").
"""

from __future__ import annotations

from ..errors import SoftgraspError

__all__ = ["MISSING", "load"]

#: What to do when ``distributed`` is not installed.
MISSING = "--cluster needs Dask: pip install 'softgrasp-cli[cluster]'"


def load():
    """The client side (``cluster.run``), or a ``SoftgraspError`` saying what to install."""
    try:
        from . import run
    except ImportError as exc:
        raise SoftgraspError(f"{MISSING} ({exc})") from None
    return run
