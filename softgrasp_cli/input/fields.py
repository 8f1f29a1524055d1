"""Field types of the input files: each a check worded for the file's author and the JSON
Schema fragment that states the same rule, declared together so that the two agree.

A check returns the value in its record form (a float, a read-only float64 array, a
``Path``) or raises ``Invalid``; ``schema.first_error`` turns that into the dotted field
path of the file. Unit vectors and quaternions are normalised within ``tolerances.UNIT``
and rejected beyond it (docs/CONVENTIONS.md).
"""

from __future__ import annotations

import difflib
import math
from pathlib import Path
from typing import Annotated, Any

import numpy as np
from pydantic import PlainValidator, ValidationInfo, WithJsonSchema

from .. import checks, tolerances
from ..errors import clip
from ..tolerances import TINY

#: Every input version this softgrasp reads (candidate and gripper files alike).
SUPPORTED_VERSION = 1


class Invalid(ValueError):
    """A field's value is wrong: ``message`` says what was expected and what came; ``at``
    is the path below the field (an element index, a key) where the fault is."""

    def __init__(self, message: str, at: tuple = ()):
        super().__init__(message)
        self.message = message
        self.at = tuple(at)


def join(parent: str, key) -> str:
    """The dotted path ``parent.key`` or ``parent[key]``."""
    if isinstance(key, int):
        return f"{parent}[{key}]"
    return f"{parent}.{key}" if parent else str(key)


def describe(value) -> str:
    """A value as a message shows it: its repr, shortened, and its YAML-side type."""
    if value is None:
        return "null"
    if isinstance(value, bool):
        return f"{'true' if value else 'false'} (bool)"
    return f"{clip(repr(value))} ({type(value).__name__})"


def kind_of(value) -> str:
    """What a value is, not what it says: for a whole file of another kind, whose text a
    message must not repeat (it may be ``/etc/passwd``)."""
    if isinstance(value, str):
        return f"a string of {len(value)} characters"
    if isinstance(value, (list, tuple)):
        return f"a list of {len(value)} items"
    if value is None or isinstance(value, bool):
        return describe(value)
    return f"a {type(value).__name__}"


def fmt(x: float) -> str:
    return f"{x:.6g}"


def suggestion(word, choices) -> str:
    """``"; did you mean 'x'?"`` for the closest of ``choices``, or nothing."""
    close = difflib.get_close_matches(str(word), list(choices), n=1)
    return f"; did you mean {close[0]!r}?" if close else ""


# --------------------------------------------------------------------------------------
# Checks (raise Invalid)

_NONFINITE_WORDS = {"nan", ".nan", "inf", ".inf", "infinity", "-inf", "-.inf", "+inf",
                    "+.inf", "-infinity", "+infinity"}


def number(value) -> float:
    """A finite float from an int or a float (not a bool, not a string)."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        if isinstance(value, str) and value.strip().lower() in _NONFINITE_WORDS:
            raise Invalid(f"must be a finite number, got {value!r}")
        raise Invalid(f"must be a number, got {describe(value)}")
    try:
        x = float(value)
    except OverflowError:
        raise Invalid("must be a finite number, got an integer too large for a float") from None
    if not math.isfinite(x):
        raise Invalid(f"must be a finite number, got {x}")
    return x


def positive(value) -> float:
    x = number(value)
    if not x > 0.0:
        raise Invalid(f"must be > 0, got {fmt(x)}")
    return x


def non_negative(value) -> float:
    x = number(value)
    if x < 0.0:
        raise Invalid(f"must be >= 0, got {fmt(x)}")
    return x


def floats(value, n: int) -> np.ndarray:
    """A (n,) float64 array from a list of ``n`` finite numbers."""
    if not isinstance(value, (list, tuple)):
        raise Invalid(f"expected a list of {n} numbers, got {describe(value)}")
    if len(value) != n:
        raise Invalid(f"expected a list of {n} numbers, got {len(value)}")
    if all(v.__class__ is float or v.__class__ is int for v in value):  # the common case
        try:
            if all(map(math.isfinite, value)):
                return np.array(value, dtype=np.float64)
        except OverflowError:
            pass
    out = []
    for i, v in enumerate(value):
        try:
            out.append(number(v))
        except Invalid as e:
            raise Invalid(e.message, (i,)) from None
    return np.array(out, dtype=np.float64)


def unit(value, n: int = 3, what: str = "a unit vector") -> np.ndarray:
    """A (n,) unit vector, normalised within ``tolerances.UNIT``."""
    v = floats(value, n)
    length = math.hypot(*v)
    if length == 0.0:
        raise Invalid(f"must be {what}, got length 0")
    if abs(length - 1.0) > tolerances.UNIT:
        raise Invalid(f"must be {what} (length within {tolerances.UNIT:g} of 1), "
                      f"got length {length:.9g}")
    return v / length


def direction(value) -> np.ndarray:
    """A (3,) non-zero vector, normalised (its length carries no meaning)."""
    v = floats(value, 3)
    length = float(np.linalg.norm(v))
    if length == 0.0:
        raise Invalid("must be a non-zero vector, got length 0")
    return v / length


def choice(value, choices: tuple) -> str:
    if not isinstance(value, str) or value not in choices:
        raise Invalid(f"must be one of {', '.join(repr(c) for c in choices)}; got "
                      f"{describe(value)}" + suggestion(value, choices))
    return value


def text(value) -> str:
    if not isinstance(value, str) or not value.strip():
        raise Invalid(f"must be a non-empty string, got {describe(value)}")
    return value


#: A candidate without a usable id is named ``#<index>`` (0-based) in messages and in its
#: error record; no id may start with this, so that name is never a candidate's id.
INDEX_MARK = "#"


def index_id(index: int) -> str:
    """The id of the candidate at ``index`` that has no usable id of its own."""
    return f"{INDEX_MARK}{index}"


def identifier(value) -> str:
    """A candidate id: a non-empty string not starting with ``INDEX_MARK``, or an integer
    (written as a string)."""
    if isinstance(value, bool) or not isinstance(value, (str, int)) or not str(value).strip():
        raise Invalid(f"must be a non-empty string, got {describe(value)}")
    if str(value).startswith(INDEX_MARK):
        raise Invalid(f"must not start with {INDEX_MARK!r} (the mark of a candidate without "
                      f"an id, named by its index), got {describe(value)}")
    return str(value)


def version(value) -> int:
    if isinstance(value, bool) or value != SUPPORTED_VERSION:
        raise Invalid(f"unsupported version {clip(repr(value))}; this softgrasp reads version "
                      f"{SUPPORTED_VERSION}")
    return SUPPORTED_VERSION


#: Longest file path accepted, characters: Linux's PATH_MAX. A longer one cannot be opened.
MAX_PATH_CHARS = 4096


def file_path(value, base_dir: Path, what: str = "a file path") -> Path:
    """The absolute path a file names, ``~`` expanded, symbolic links followed, relative
    to ``base_dir``; whether it exists is not checked."""
    if not isinstance(value, str) or not value.strip():
        raise Invalid(f"must be {what}, got {describe(value)}")
    if "\0" in value:
        raise Invalid(f"must be {what}, got a string with a NUL character")
    if len(value) > MAX_PATH_CHARS:
        raise Invalid(f"must be {what} of at most {MAX_PATH_CHARS} characters, got "
                      f"{len(value)}")
    try:
        given = Path(value).expanduser()
    except RuntimeError:  # ~name of no user on this machine
        raise Invalid(f"must be {what}: cannot expand {clip(repr(value.split('/')[0]))} (no "
                      f"such user)") from None
    try:
        return (base_dir / given).resolve()
    except (RuntimeError, OSError):  # a symbolic link loop (RuntimeError up to Python 3.12)
        raise Invalid(f"must be {what}: {clip(repr(value))} is a loop of symbolic "
                      f"links") from None


def readable_file(value, base_dir: Path, kind: str = "mesh file") -> Path:
    """An existing, readable file, given relative to ``base_dir``; its absolute path.
    Whether it holds what ``kind`` says is found when it is read."""
    path = file_path(value, base_dir, f"a {kind} path")
    special = checks.special_file(path)  # before open: a named pipe would block it
    if special is not None:
        raise Invalid(f"is {special}, not a {kind}: {clip(path)}")
    try:
        with open(path, "rb") as f:
            f.read(1)
    except FileNotFoundError:
        raise Invalid(f"{kind} not found: {clip(path)} ({clip(repr(value))} relative to "
                      f"{clip(base_dir)})") from None
    except IsADirectoryError:
        raise Invalid(f"is a folder, not a {kind}: {clip(path)}") from None
    except OSError as e:
        raise Invalid(f"cannot read {kind} {clip(path)}: {e.strerror}") from None
    return path


def listing(value, what: str) -> list:
    """A non-empty list (of ``what``); the items are checked by their own type."""
    if not isinstance(value, (list, tuple)) or not value:
        raise Invalid(f"expected a non-empty list of {what}, got {describe(value)}")
    return list(value)


# --------------------------------------------------------------------------------------
# Annotated types: the check and its schema


def _field(check, schema: dict, *, info: bool = False):
    """A pydantic type from a check and the JSON Schema that says the same."""
    if info:
        return Annotated[Any, PlainValidator(check), WithJsonSchema(schema)]
    return Annotated[Any, PlainValidator(lambda v: check(v)), WithJsonSchema(schema)]


def _array(n: int, items: dict | None = None, **extra) -> dict:
    return {"type": "array", "items": items or {"type": "number"}, "minItems": n,
            "maxItems": n, **extra}


_POSITIVE = {"type": "number", "exclusiveMinimum": 0}
_NON_EMPTY = {"type": "string", "pattern": r"\S"}


def _base_dir(info: ValidationInfo) -> Path:
    return (info.context or {}).get("base_dir") or Path.cwd()


def _mesh_file(value, info: ValidationInfo) -> Path:
    return readable_file(value, _base_dir(info))


def _array_file(value, info: ValidationInfo) -> Path:
    return readable_file(value, _base_dir(info), "array file")


def key_or_positive(value):
    """An array's key (a non-empty string) or a number > 0 (one value for every row)."""
    if isinstance(value, str):
        return text(value)
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise Invalid(f"must be an array's key or a number > 0, got {describe(value)}")
    return positive(value)


#: Pad sizes accepted (a circle's radius, a rectangle's sides), m: from a micrometre, below
#: which no mesh resolves the patch and the pad's area rounds away, to a metre, above any
#: finger's pad and far from where its polygon's area overflows.
PAD_SIZE = (1e-6, 1.0)


def pad_size(value) -> float:
    x = number(value)
    low, high = PAD_SIZE
    if not low <= x <= high:
        raise Invalid(f"must be a pad size from {low:g} to {high:g} m, got {fmt(x)}")
    return x


def _rectangle(value) -> tuple:
    size = floats(value, 2)
    for i, s in enumerate(size):
        try:
            pad_size(float(s))
        except Invalid as e:
            raise Invalid(e.message, (i,)) from None
    return float(size[0]), float(size[1])


def _rows(value) -> np.ndarray:
    if not isinstance(value, (list, tuple)) or len(value) != 4:
        raise Invalid(f"expected a 4x4 matrix (4 rows of 4 numbers), got {describe(value)}")
    rows = []
    for i, row in enumerate(value):
        try:
            rows.append(floats(row, 4))
        except Invalid as e:
            raise Invalid(e.message, (i, *e.at)) from None
    return np.stack(rows)


#: The ranges of the physical scalars of a candidate file, each (low, high, unit): wide
#: enough for any graspable object on any planet, narrow enough that products such as
#: ``mass * gravity`` stay finite and the solvers see lengths and forces they resolve
#: (docs/quality.md; ``quality.measure`` bounds the grasp's own length ratios).
RANGES = {
    "mass": (1e-6, 1e4, "kg"),            # a milligram to ten tonnes
    "gravity": (1e-6, 1e3, "m/s^2"),      # microgravity to beyond any planet's surface
    "mu": (1e-3, 10.0, ""),               # near frictionless to glued rubber
    "f_max": (1e-6, 1e6, "N"),
    "h_max": (1e-7, 1.0, "m"),            # no deeper than the largest pad (PAD_SIZE)
    "stiffness": (1.0, 1e16, "N/m^3"),    # k = K/h: a foam over a thick layer to steel over 1 um
    "e_n": (0.0, 1.0, "m"),               # about a pad's radius: at most the largest pad
    "scale": (1e-6, 1e6, ""),             # a mesh in micrometres to one in megametres
}


def within(value, name: str) -> float:
    """A finite number inside ``RANGES[name]``; a sign fault is named as such."""
    x = positive(value) if RANGES[name][0] > 0.0 else non_negative(value)
    low, high, unit = RANGES[name]
    if not low <= x <= high:
        raise Invalid(f"must be from {low:g} to {high:g}{' ' + unit if unit else ''}, got "
                      f"{fmt(x)}")
    return x


def Bounded(name: str):
    """The field of a physical scalar, checked against ``RANGES[name]``."""
    low, high, _ = RANGES[name]
    return _field(lambda v: within(v, name), {"type": "number", "minimum": low, "maximum": high})


#: Farthest a given centre of mass may lie from the mesh's bounding-box centre, in the box's
#: half diagonals: a rigid body's centre of mass lies in its convex hull, inside one; the
#: margin leaves room for a mesh that is part of the object. Beyond it the moments of the
#: fingers' forces swamp the forces in the solvers' rounding (a centre 1e155 m away gave a
#: stable q = f_max).
CENTER_REACH = 10.0


def center_fault(center_of_mass, mesh_center, radius: float) -> str | None:
    """Why a given centre of mass cannot be the mesh's object's, or None: it lies more than
    ``CENTER_REACH`` half diagonals of the mesh's bounding box from its centre."""
    # divided first, so that a huge centre does not overflow the squares of the norm
    off = np.abs(np.asarray(center_of_mass, float) - mesh_center) / max(radius, TINY)
    if np.all(off <= CENTER_REACH):
        far = float(np.linalg.norm(off))
        if far <= CENTER_REACH:
            return None
    return (f"must lie within {CENTER_REACH:g} times the mesh's half diagonal "
            f"({radius:.6g} m) of its bounding-box centre {fmt_vector(mesh_center)}, got "
            f"{fmt_vector(center_of_mass)}")


def fmt_vector(v) -> str:
    return "[" + ", ".join(fmt(float(x)) for x in v) + "]"


Number = _field(number, {"type": "number"})
Positive = _field(positive, _POSITIVE)
NonNegative = _field(non_negative, {"type": "number", "minimum": 0})
Text = _field(text, _NON_EMPTY)
Identifier = _field(identifier, {"anyOf": [
    {"allOf": [_NON_EMPTY, {"not": {"pattern": f"^{INDEX_MARK}"}}]}, {"type": "integer"}]})
Version = _field(version, {"const": SUPPORTED_VERSION})
MeshFile = _field(_mesh_file, {**_NON_EMPTY, "minLength": 1}, info=True)
ArrayFile = _field(_array_file, {**_NON_EMPTY, "minLength": 1}, info=True)
KeyOrPositive = _field(key_or_positive, {"anyOf": [_NON_EMPTY, _POSITIVE]})
Vector = _field(lambda v: checks.readonly(floats(v, 3)), _array(3))
Unit = _field(lambda v: checks.readonly(unit(v)), _array(3))
Direction = _field(lambda v: checks.readonly(direction(v)), _array(3))
Quaternion = _field(lambda v: checks.readonly(unit(v, 4, "a unit quaternion (w, x, y, z)")),
                    _array(4))
#: A scalar-last quaternion (ROS, scipy); its record is scalar first, as ``Quaternion``'s.
QuaternionXYZW = _field(
    lambda v: checks.readonly(np.roll(unit(v, 4, "a unit quaternion (x, y, z, w)"), 1)),
    _array(4))
_PAD_SIZE = {"type": "number", "minimum": PAD_SIZE[0], "maximum": PAD_SIZE[1]}
PadSize = _field(pad_size, _PAD_SIZE)
Rectangle = _field(_rectangle, _array(2, _PAD_SIZE))
Matrix = _field(_rows, _array(4, _array(4)))


def Choice(choices: tuple):
    """One of ``choices`` (strings), with a suggestion for a near miss."""
    return _field(lambda v: choice(v, choices), {"enum": list(choices)})
