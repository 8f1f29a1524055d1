"""Checks at the library's public entry points: coerce, check, or raise ``ValueError``.

Each check is defined once here; input files wrap them to name the file and the field
(``input``), inner loops skip them. Messages say what was expected and what came.
"""

from __future__ import annotations

import math
import stat
from pathlib import Path

import numpy as np

from . import tolerances


def array(value, shape: tuple, name: str) -> np.ndarray:
    """Coerce to a finite float64 array of ``shape`` (``None`` matches any length).

    Raises
    ------
    ValueError
        The shape differs or a value is not finite.
    """
    arr = np.asarray(value, dtype=np.float64)
    if arr.ndim != len(shape) or any(s is not None and s != a for s, a in zip(shape, arr.shape)):
        want = "(" + ", ".join("m" if s is None else str(s) for s in shape) + ("," if len(shape) == 1 else "") + ")"
        raise ValueError(f"Expected {name} with shape {want}, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"Expected finite {name}, got {arr.tolist()!r}")
    return arr


def unit_rows(value, name: str) -> np.ndarray:
    """(..., k) rows normalised to unit length, each within ``tolerances.UNIT`` of it.

    Raises
    ------
    ValueError
        A row's length is off by more than the tolerance (the first such row is named).
    """
    arr = np.asarray(value, dtype=np.float64)
    # one vector: the plain 2-norm, as every caller of a single vector computes it
    norms = np.linalg.norm(arr) if arr.ndim == 1 else np.linalg.norm(arr, axis=-1)
    bad = ~(np.abs(norms - 1.0) <= tolerances.UNIT)
    if np.any(bad):
        k = int(np.argmax(bad.ravel()))
        where = "" if arr.ndim == 1 else f" at row {k}"
        raise ValueError(f"Expected unit {name} (length within {tolerances.UNIT:g} of 1), "
                         f"got length {float(norms.flat[k]):.9g}{where}")
    return arr / norms[..., None]


def unit(value, name: str, n: int = 3) -> np.ndarray:
    """A finite (n,) unit vector, normalised (see ``unit_rows``)."""
    return unit_rows(array(value, (n,), name), name)


def positive(value, name: str) -> float:
    """A finite float > 0 (booleans and non-numbers rejected).

    Raises
    ------
    ValueError
        Not a number, not finite or not > 0.
    """
    if isinstance(value, bool):
        raise ValueError(f"Expected {name} > 0 and finite, got {value!r}")
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"Expected {name} > 0 and finite, got {value!r}") from None
    if not (math.isfinite(v) and v > 0.0):
        raise ValueError(f"Expected {name} > 0 and finite, got {value!r}")
    return v


def readonly(value) -> np.ndarray:
    """A read-only float or int array (a copy when ``value`` is not already an array)."""
    arr = np.array(value) if not isinstance(value, np.ndarray) else value
    arr.flags.writeable = False
    return arr


def special_file(path) -> str | None:
    """What ``path`` is when it exists but is neither a regular file nor a folder (e.g.
    ``'a named pipe'``), else None.

    Found by ``stat`` alone: opening a named pipe waits for a writer, and reading a device
    (``/dev/zero``) may never end.
    """
    try:
        mode = Path(path).stat().st_mode
    except (OSError, ValueError):  # missing or unreadable: the caller's open says which
        return None
    if stat.S_ISREG(mode) or stat.S_ISDIR(mode):
        return None
    return next((what for test, what in _SPECIAL_FILES if test(mode)), "not a regular file")


_SPECIAL_FILES = (
    (stat.S_ISFIFO, "a named pipe"),
    (stat.S_ISCHR, "a character device"),
    (stat.S_ISBLK, "a block device"),
    (stat.S_ISSOCK, "a socket"),
)
