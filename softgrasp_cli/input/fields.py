"""Field checks of input mappings: each returns the value or raises `Invalid` naming the
field, for the caller that knows the file (and the candidate) to report.

Shared by the candidate files (`config`) and the gripper files (`gripper`), so that both
word their complaints alike.
"""

from __future__ import annotations

import math

import numpy as np

from .. import tolerances


class Invalid(Exception):
    """A field-level problem; the caller that knows the file and the candidate reports it."""

    def __init__(self, field: str, message: str):
        super().__init__(field, message)
        self.field = field
        self.message = message


def join(parent: str, key) -> str:
    if isinstance(key, int):
        return f"{parent}[{key}]"
    return f"{parent}.{key}" if parent else str(key)


def describe(value) -> str:
    if value is None:
        return "null"
    if isinstance(value, bool):
        return f"{'true' if value else 'false'} (bool)"
    text = repr(value)
    if len(text) > 60:
        text = text[:57] + "..."
    return f"{text} ({type(value).__name__})"


def fmt(x: float) -> str:
    return f"{x:.6g}"


_NONFINITE_WORDS = {"nan", ".nan", "inf", ".inf", "infinity", "-inf", "-.inf", "+inf",
                    "+.inf", "-infinity", "+infinity"}


def number(value, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        if isinstance(value, str) and value.strip().lower() in _NONFINITE_WORDS:
            raise Invalid(where, f"must be a finite number, got {value!r}")
        raise Invalid(where, f"must be a number, got {describe(value)}")
    try:
        x = float(value)
    except OverflowError:
        raise Invalid(where, "must be a finite number, got an integer too large "
                             "for a float") from None
    if not math.isfinite(x):
        raise Invalid(where, f"must be a finite number, got {x}")
    return x


def positive(value, where: str) -> float:
    x = number(value, where)
    if not x > 0.0:
        raise Invalid(where, f"must be > 0, got {fmt(x)}")
    return x


def readonly(a: np.ndarray) -> np.ndarray:
    a.setflags(write=False)
    return a


def floats(value, where: str, n: int) -> np.ndarray:
    if not isinstance(value, (list, tuple)):
        raise Invalid(where, f"expected a list of {n} numbers, got {describe(value)}")
    if len(value) != n:
        raise Invalid(where, f"expected a list of {n} numbers, got {len(value)}")
    if all(v.__class__ is float or v.__class__ is int for v in value):  # the common case
        try:
            if all(map(math.isfinite, value)):
                return np.array(value, dtype=np.float64)
        except OverflowError:
            pass
    return np.array([number(v, join(where, i)) for i, v in enumerate(value)],
                    dtype=np.float64)


def vector(value, where: str, n: int = 3) -> np.ndarray:
    return readonly(floats(value, where, n))


def unit(value, where: str, what: str = "a unit vector", n: int = 3) -> np.ndarray:
    v = floats(value, where, n)
    length = math.hypot(*v)
    if length == 0.0:
        raise Invalid(where, f"must be {what}, got length 0")
    if abs(length - 1.0) > tolerances.UNIT:
        raise Invalid(where, f"must be {what} (length within {tolerances.UNIT:g} of 1), "
                             f"got length {length:.9g}")
    return readonly(v / length)
