"""Candidate files: YAML or JSON text -> a validated, frozen ``Job``.

Data form: the file is a nested mapping (DESIGN.md, input version 1); the result is a tree
of frozen dataclasses whose vectors are read-only float64 arrays in the object frame, SI
units (metres, kilograms, newtons). Unit vectors and quaternions are normalised within
``tolerances.UNIT`` and rejected beyond it (docs/CONVENTIONS.md).

Reading is safe: ``yaml`` safe loaders only (the C one when present), a bound on the size
of the text and on the nodes that aliases expand to (a "billion laughs" file fails at once),
and ``json`` for ``.json`` files. Every problem is an ``InputError`` that names the file,
the candidate and the dotted field. A problem in one candidate does not stop the others:
it becomes an ``InputError`` entry in ``Job.candidates``; only problems with the whole file
raise.
"""

from __future__ import annotations

import difflib
import gc
import json
import os
import re
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterable, Mapping

import numpy as np
import yaml

from .fields import Invalid as _Invalid
from .fields import describe as _describe
from .fields import floats as _floats
from .fields import fmt as _fmt
from .fields import join as _join
from .fields import number as _number
from .fields import positive as _positive
from .fields import readonly as _readonly
from .fields import unit as _unit
from .fields import vector as _vector
from ..errors import InputError
from ..frames import matrix_from_quaternion

__all__ = [
    "InputError", "PadSpec", "ObjectSpec", "ContactParams", "ContactSpec", "Candidate",
    "GripperSpec", "Job", "load_job", "job_from_mapping", "apply_overrides",
    "read_document", "safe_load", "load_defaults", "candidate_schema",
    "SUPPORTED_VERSION", "MAX_BYTES", "MAX_ALIAS_NODES",
    "DEFAULTS_FILE", "BUNDLED_GRIPPERS",
]

#: The only input version this reader understands.
SUPPORTED_VERSION = 1

#: Largest candidate (or gripper) file read, bytes: far above any planner's output for one
#: object, far below what would hurt the machine once parsed.
MAX_BYTES = 64 * 2**20

#: Most nodes that aliases may expand to, summed over every alias of a document. A normal
#: file reuses a pad or a pose a few thousand times; "billion laughs" needs 10^9.
MAX_ALIAS_NODES = 1_000_000

#: A ``pad_axis`` is parallel to the normal when the sine of their angle is below this.
PARALLEL_SIN = 1e-6

#: Largest ``|R^T R - I|`` entry (and ``|det R - 1|``) accepted in a pose matrix, and
#: largest deviation of its last row from ``0 0 0 1``.
ROTATION_TOL = 1e-6

#: Where the packaged defaults are (its twin for users to read: configs/defaults.yaml).
DEFAULTS_FILE = Path(__file__).resolve().parents[1] / "data" / "defaults.yaml"

#: Bundled grippers: ``configs/grippers/<name>.yaml`` at the repository root.
BUNDLED_GRIPPERS = Path(__file__).resolve().parents[2] / "configs" / "grippers"

UNITS = ("m", "cm", "mm")
PRESS_MODES = ("depth", "force")
GWS_NORMS = ("linf", "l1")

# Accepted keys, in documented order. ``candidate_schema`` and ``apply_overrides`` agree
# with these (tests/test_config.py holds them to it).
TOP_KEYS = ("version", "object", "gripper", "contact", "gravity", "candidates")
OBJECT_KEYS = ("mesh", "units", "mass", "center_of_mass")
CONTACT_PARAM_KEYS = ("mu", "f_max", "h_max", "stiffness", "press", "gws", "e_n")
CANDIDATE_KEYS = ("id", "contacts", "pose", "width", "gravity_direction")
CONTACT_KEYS = ("point", "normal", "pad_axis", "pad")
POSE_KEYS = ("position", "quaternion", "matrix")
PAD_KEYS = ("rectangle", "circle")
INLINE_GRIPPER_KEYS = ("pad",)
GRIPPER_FILE_REQUIRED = ("version", "name", "fingers")
DEFAULTS_KEYS = ("contact", "gravity")

_STDIN_NAME = "<stdin>"


# --------------------------------------------------------------------------------------
# Records


@dataclass(frozen=True, slots=True)
class PadSpec:
    """A simple pad shape from a candidate file.

    Attributes
    ----------
    shape : {'rectangle', 'circle'}
    size : tuple of float
        ``(a, b)``, the side lengths along ``t1`` and ``t2``, for a rectangle;
        ``(r,)``, the radius, for a circle. Metres, positive.
    """

    shape: str
    size: tuple

    def to_mapping(self) -> dict:
        """The file form: ``{'rectangle': [a, b]}`` or ``{'circle': r}``."""
        if self.shape == "circle":
            return {"circle": self.size[0]}
        return {"rectangle": list(self.size)}


@dataclass(frozen=True, slots=True, eq=False)
class ObjectSpec:
    """The object of a job.

    Attributes
    ----------
    mesh : Path
        Absolute path of the mesh file (given relative to the candidate file's folder, or
        to the working directory for standard input). It existed and was readable.
    units : {'m', 'cm', 'mm'}
        Units of the mesh file's coordinates (scales the mesh alone).
    mass : float
        Kilograms, positive.
    center_of_mass : (3,) float or None
        Object frame, metres; None: computed from the mesh.
    """

    mesh: Path
    units: str
    mass: float
    center_of_mass: np.ndarray | None


@dataclass(frozen=True, slots=True)
class ContactParams:
    """Contact and friction parameters, shared by every finger of a job.

    Attributes
    ----------
    mu : float
        Friction coefficient, positive.
    f_max : float
        Largest normal force per finger (L-infinity) or in total (L1), newtons, positive.
    h_max : float
        Press depth beyond first touch (the pad layer), metres, positive.
    stiffness : float or None
        ``k = K/h``, N/m^3, positive; None: no forces are reported.
    press : {'depth', 'force'}
        Press exactly ``h_max``, or until the normal force is ``f_max`` (needs stiffness).
    gws : {'linf', 'l1'}
        Grasp wrench set norm (eq. 7).
    e_n : float or None
        When given (metres, >= 0), overrides every patch's computed ``e_n`` (paper Fig. 10).
    """

    mu: float
    f_max: float
    h_max: float
    stiffness: float | None
    press: str
    gws: str
    e_n: float | None


@dataclass(frozen=True, slots=True, eq=False)
class ContactSpec:
    """One explicit pad placement.

    Attributes
    ----------
    point : (3,) float
        A point on the pad's centre line, object frame, metres.
    normal : (3,) float
        Unit pressing direction, from the finger into the object.
    pad_axis : (3,) float or None
        Unit direction for ``t1`` (not yet made orthogonal to ``normal``; not parallel to
        it); None: the documented default (docs/CONVENTIONS.md).
    pad : PadSpec or None
        This contact's own pad; None: the gripper's.
    """

    point: np.ndarray
    normal: np.ndarray
    pad_axis: np.ndarray | None
    pad: PadSpec | None


@dataclass(frozen=True, slots=True, eq=False)
class Candidate:
    """One grasp to score: explicit contacts, or a gripper pose and opening width.

    Attributes
    ----------
    id : str
    contacts : tuple of ContactSpec, or None
    pose : (4, 4) float or None
        ``grasp2obj``: gripper-frame points to the object frame, ``x_obj = R x + t``;
        ``R`` a proper rotation, last row ``0 0 0 1``.
    width : float or None
        Opening the fingers close from, metres, positive; set exactly when ``pose`` is.
    gravity_direction : (3,) float or None
        A known unit gravity direction (object frame) for this candidate.
    """

    id: str
    contacts: tuple | None
    pose: np.ndarray | None
    width: float | None
    gravity_direction: np.ndarray | None

    @property
    def kind(self) -> str:
        """``'contacts'`` or ``'pose'``."""
        return "pose" if self.pose is not None else "contacts"


@dataclass(frozen=True, slots=True)
class GripperSpec:
    """The gripper of a job, in one of three forms.

    Attributes
    ----------
    pad : PadSpec or None
        Inline ``gripper: {pad: ...}``: the pad every explicit contact uses by default.
    name : str or None
        The bundled name given, or the gripper file's own ``name``.
    path : Path or None
        The gripper file that was loaded (bundled or given as a path).
    mapping : dict or None
        The gripper file's content, checked only for ``version``, ``name`` and a non-empty
        ``fingers`` list; the gripper module validates the rest. Treat it as read-only.

    All None when the candidate file has no ``gripper``.
    """

    pad: PadSpec | None = None
    name: str | None = None
    path: Path | None = None
    mapping: dict | None = None

    @property
    def has_fingers(self) -> bool:
        """Whether a full gripper (with fingers) was given, as pose candidates need."""
        return self.mapping is not None


@dataclass(frozen=True, slots=True, eq=False)
class Job:
    """One validated candidate file.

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
        In input order; an ``InputError`` stands for a candidate that failed validation.
    """

    source: Path | str
    object: ObjectSpec
    gripper: GripperSpec
    contact: ContactParams
    gravity: float
    candidates: tuple

    @property
    def valid(self) -> tuple:
        """The candidates that passed validation."""
        return tuple(c for c in self.candidates if isinstance(c, Candidate))

    @property
    def errors(self) -> tuple:
        """The ``InputError`` entries of ``candidates``."""
        return tuple(c for c in self.candidates if isinstance(c, InputError))


# --------------------------------------------------------------------------------------
# Safe loading

_BaseLoader = getattr(yaml, "CSafeLoader", yaml.SafeLoader)


class _Loader(_BaseLoader):
    """The safe loader, plus YAML 1.2 floats that YAML 1.1 leaves as strings: ``1e-3``,
    ``2.0e7`` (no dot or no exponent sign), and duplicate mapping keys refused. Resolvers
    are copied to this class, the base class is untouched."""

    source = "<string>"

    def construct_mapping(self, node, deep=False):
        if isinstance(node, yaml.MappingNode):
            _check_duplicate_keys(node, self.source)
        return super().construct_mapping(node, deep=deep)


_Loader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?(?:[0-9][0-9_]*(?:\.[0-9_]*)?|\.[0-9_]+)[eE][-+]?[0-9]+$"),
    list("-+0123456789."))


def _mark_position(error: yaml.YAMLError) -> tuple:
    mark = getattr(error, "problem_mark", None) or getattr(error, "context_mark", None)
    if mark is None:
        return None, None
    return mark.line + 1, mark.column + 1


def _yaml_error(source: str, error: yaml.YAMLError) -> InputError:
    line, column = _mark_position(error)
    if isinstance(error, yaml.MarkedYAMLError):
        what = error.problem or "invalid YAML"
        if error.context:
            what = f"{error.context}: {what}"
    else:
        what = str(error)
    return InputError(source, None, None, f"invalid YAML: {what}", line, column)


def _kids(node) -> list:
    if node.__class__ is yaml.MappingNode:
        return [n for pair in node.value for n in pair]
    return node.value


def _check_nodes(root, source: str, max_alias_nodes: int) -> None:
    """Reject recursive aliases and alias expansion beyond ``max_alias_nodes`` nodes.

    One pass over the distinct collection nodes (aliases share them), no recursion. A
    node reached again after it was finished is an alias: it adds its expanded size (the
    nodes a naive copy would make). Aliases of single scalars are not counted: they cannot
    multiply, and the size bound on the text limits their number.
    """
    if root.__class__ is yaml.ScalarNode:
        return
    scalar = yaml.ScalarNode
    size: dict[int, int] = {}
    active: set[int] = set()
    expanded = 0
    aliases = 0
    stack: list = [root]
    while stack:
        item = stack.pop()
        if item.__class__ is tuple:  # all children done: the node's expanded size
            node, kids = item
            total = 1
            for c in kids:
                total += size.get(id(c), 1)
            size[id(node)] = total
            active.discard(id(node))
            continue
        key = id(item)
        if key in size:
            aliases += 1
            expanded += size[key]
            if expanded > max_alias_nodes:
                raise InputError(
                    source, None, None,
                    f"aliases expand to more than {max_alias_nodes} nodes (after {aliases} "
                    f"aliases); refusing a file that would blow up in memory",
                    item.start_mark.line + 1, item.start_mark.column + 1)
            continue
        if key in active:
            raise InputError(source, None, None, "recursive alias (an anchor used inside "
                             "itself)", item.start_mark.line + 1, item.start_mark.column + 1)
        active.add(key)
        kids = _kids(item)
        stack.append((item, kids))
        stack.extend(c for c in reversed(kids) if c.__class__ is not scalar)


def _check_duplicate_keys(node, source: str) -> None:
    keys = [(k.tag, k.value) for k, _ in node.value
            if k.__class__ is yaml.ScalarNode and k.tag != "tag:yaml.org,2002:merge"]
    if len(set(keys)) == len(keys):
        return
    first: dict = {}
    for k, _ in node.value:
        if k.__class__ is not yaml.ScalarNode or k.tag == "tag:yaml.org,2002:merge":
            continue
        if (k.tag, k.value) in first:
            raise InputError(source, None, None, f"duplicate key {k.value!r} (first at line "
                                                 f"{first[(k.tag, k.value)]})",
                             k.start_mark.line + 1, k.start_mark.column + 1)
        first[(k.tag, k.value)] = k.start_mark.line + 1


def safe_load(text: str, source: str = "<string>", *,
              max_alias_nodes: int = MAX_ALIAS_NODES) -> Any:
    """Parse one YAML document safely.

    Parameters
    ----------
    text : str
    source : str
        Name for messages.
    max_alias_nodes : int
        Most nodes that aliases may expand to, in total.

    Returns
    -------
    data : object
        Plain Python data (dict, list, str, int, float, bool, None); None for an empty
        document.

    Raises
    ------
    InputError
        Bad YAML (with line and column), several documents, duplicate keys, recursive or
        exploding aliases, nesting too deep.

    Notes
    -----
    The garbage collector is paused while the document is parsed (and restored after):
    the millions of small objects of a large file otherwise trigger collections that
    make parsing several times slower.
    """
    loader = _Loader(text)
    loader.source = source
    collecting = gc.isenabled()
    gc.disable()
    try:
        node = loader.get_single_node()
        if node is None:
            return None
        if "*" in text:  # no alias without a '*'
            _check_nodes(node, source, max_alias_nodes)
        return loader.construct_document(node)
    except yaml.reader.ReaderError as e:
        pos = e.position if isinstance(e.position, int) else None
        line = column = None
        if pos is not None and pos <= len(text):
            line = text.count("\n", 0, pos) + 1
            column = pos - (text.rfind("\n", 0, pos) + 1) + 1
        char = e.character if isinstance(e.character, int) else ord(str(e.character)[:1] or "?")
        raise InputError(source, None, None, f"invalid YAML: unacceptable character "
                                             f"#x{char:04x}: {e.reason}", line, column) from None
    except yaml.YAMLError as e:
        raise _yaml_error(source, e) from None
    except RecursionError:
        raise InputError(source, None, None, "invalid YAML: nested too deeply") from None
    finally:
        loader.dispose()
        if collecting:
            gc.enable()


def _json_load(text: str, source: str) -> Any:
    def pairs(items):
        out = {}
        for k, v in items:
            if k in out:
                raise InputError(source, None, None, f"duplicate key {k!r}")
            out[k] = v
        return out

    try:
        return json.loads(text, object_pairs_hook=pairs)
    except json.JSONDecodeError as e:
        raise InputError(source, None, None, f"invalid JSON: {e.msg}", e.lineno,
                         e.colno) from None
    except RecursionError:
        raise InputError(source, None, None, "invalid JSON: nested too deeply") from None


def _read_bytes(stream, source: str, max_bytes: int) -> bytes:
    data = stream.read(max_bytes + 1)
    if isinstance(data, str):
        data = data.encode("utf-8")
    if len(data) > max_bytes:
        raise InputError(source, None, None, f"larger than the limit of {max_bytes} bytes "
                         f"({max_bytes / 2**20:.4g} MiB); split the candidates over "
                         f"several files")
    return data


def _decode(data: bytes, source: str) -> str:
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as e:
        raise InputError(source, None, None, f"not UTF-8 text: byte 0x{data[e.start]:02x} "
                         f"at offset {e.start}") from None


def read_document(path_or_dash, *, stdin=None, max_bytes: int = MAX_BYTES,
                  max_alias_nodes: int = MAX_ALIAS_NODES) -> Any:
    """Read and parse a YAML or JSON file.

    A ``.json`` file is read as JSON; anything else (and stdin, ``-``) as YAML, trying JSON
    first when the text starts with ``{`` or ``[`` (JSON is valid YAML, and faster to read).

    Parameters
    ----------
    path_or_dash : str or Path
    stdin : file-like, optional
        Read for ``-`` (text or bytes); default ``sys.stdin``.
    max_bytes, max_alias_nodes : int
        Size bounds (see ``MAX_BYTES``, ``MAX_ALIAS_NODES``).

    Returns
    -------
    data : object
        Plain Python data; None for an empty file.

    Raises
    ------
    InputError
    """
    if str(path_or_dash) == "-":
        source = _STDIN_NAME
        if stdin is None:
            stdin = getattr(sys.stdin, "buffer", sys.stdin)
        text = _decode(_read_bytes(stdin, source, max_bytes), source)
        is_json = False
    else:
        path = Path(path_or_dash)
        source = str(path_or_dash)
        try:
            with open(path, "rb") as f:
                text = _decode(_read_bytes(f, source, max_bytes), source)
        except FileNotFoundError:
            raise InputError(source, None, None, "file not found") from None
        except IsADirectoryError:
            raise InputError(source, None, None, "is a folder, not a file") from None
        except OSError as e:
            raise InputError(source, None, None, f"cannot read: {e.strerror}") from None
        is_json = path.suffix.lower() == ".json"
    if is_json:
        return _json_load(text, source)
    if text.lstrip()[:1] in ("{", "["):  # JSON is YAML too, and json reads it 5x faster
        try:
            return _json_load(text, source)
        except InputError as e:
            if not e.message.startswith("invalid JSON"):
                raise
    return safe_load(text, source, max_alias_nodes=max_alias_nodes)


# --------------------------------------------------------------------------------------
# Field validators (raise _Invalid)


def _unknown_key(key, allowed: Iterable[str], where: str = "") -> str:
    allowed = list(allowed)
    text = f"unknown key {key!r}"
    if where:
        text += f" in {where}"
    close = difflib.get_close_matches(str(key), allowed, n=1)
    if close:
        text += f"; did you mean {close[0]!r}?"
    return text + f" (valid keys: {', '.join(allowed)})"


def _mapping(value, where: str, allowed: tuple, required: tuple = ()) -> dict:
    if not isinstance(value, dict):
        raise _Invalid(where, f"expected a mapping with keys {', '.join(allowed)}; "
                              f"got {_describe(value)}")
    for k in value:
        if k not in allowed:
            raise _Invalid(where, _unknown_key(k, allowed))
    for k in required:
        if k not in value:
            raise _Invalid(where, f"missing required key {k!r}")
    return value


def _optional_positive(value, where: str) -> float | None:
    return None if value is None else _positive(value, where)


def _choice(value, where: str, choices: tuple) -> str:
    if not isinstance(value, str) or value not in choices:
        text = f"must be one of {', '.join(repr(c) for c in choices)}; got {_describe(value)}"
        close = difflib.get_close_matches(str(value), choices, n=1)
        if close:
            text += f"; did you mean {close[0]!r}?"
        raise _Invalid(where, text)
    return value


def _pad(value, where: str) -> PadSpec:
    _mapping(value, where, PAD_KEYS)
    if len(value) != 1:
        raise _Invalid(where, "give exactly one of 'rectangle: [a, b]' or 'circle: r'")
    if "rectangle" in value:
        size = _floats(value["rectangle"], _join(where, "rectangle"), 2)
        for i, s in enumerate(size):
            if not s > 0.0:
                raise _Invalid(_join(_join(where, "rectangle"), i),
                               f"must be > 0, got {_fmt(s)}")
        return PadSpec("rectangle", (float(size[0]), float(size[1])))
    return PadSpec("circle", (_positive(value["circle"], _join(where, "circle")),))


def _pose(value, where: str) -> np.ndarray:
    _mapping(value, where, POSE_KEYS)
    has_matrix = "matrix" in value
    if has_matrix and ("position" in value or "quaternion" in value):
        raise _Invalid(where, "give either {position, quaternion} or {matrix}, not both")
    pose = np.eye(4)
    if has_matrix:
        rows = value["matrix"]
        mwhere = _join(where, "matrix")
        if not isinstance(rows, (list, tuple)) or len(rows) != 4:
            raise _Invalid(mwhere, f"expected a 4x4 matrix (4 rows of 4 numbers), "
                                   f"got {_describe(rows)}")
        m = np.stack([_floats(r, _join(mwhere, i), 4) for i, r in enumerate(rows)])
        if np.max(np.abs(m[3] - [0.0, 0.0, 0.0, 1.0])) > ROTATION_TOL:
            raise _Invalid(_join(mwhere, 3), f"last row must be [0, 0, 0, 1], "
                                             f"got {m[3].tolist()}")
        r = m[:3, :3]
        off = float(np.max(np.abs(r.T @ r - np.eye(3))))
        if off > ROTATION_TOL:
            raise _Invalid(mwhere, f"rotation part must be orthonormal (max |R^T R - I| "
                                   f"within {ROTATION_TOL:g}), got {off:.3g}")
        det = float(np.linalg.det(r))
        if abs(det - 1.0) > ROTATION_TOL:
            raise _Invalid(mwhere, f"rotation part must have determinant +1, got "
                                   f"{_fmt(det)}" + (" (a reflection)" if det < 0 else ""))
        u, _, vt = np.linalg.svd(r)  # nearest rotation: removes the tolerated rounding
        pose[:3, :3] = u @ vt
        pose[:3, 3] = m[:3, 3]
    else:
        for k in ("position", "quaternion"):
            if k not in value:
                raise _Invalid(where, f"missing required key {k!r} (or give 'matrix')")
        pose[:3, 3] = _floats(value["position"], _join(where, "position"), 3)
        q = _unit(value["quaternion"], _join(where, "quaternion"),
                  "a unit quaternion (w, x, y, z)", 4)
        pose[:3, :3] = matrix_from_quaternion(q)
    return _readonly(pose)


def _contact(value, where: str, gripper: GripperSpec) -> ContactSpec:
    _mapping(value, where, CONTACT_KEYS, ("point", "normal"))
    point = _vector(value["point"], _join(where, "point"))
    normal = _unit(value["normal"], _join(where, "normal"))
    axis = value.get("pad_axis")
    if axis is not None:
        awhere = _join(where, "pad_axis")
        a = _floats(axis, awhere, 3)
        length = float(np.linalg.norm(a))
        if length == 0.0:
            raise _Invalid(awhere, "must be a non-zero vector, got length 0")
        a = a / length
        if float(np.linalg.norm(np.cross(a, normal))) < PARALLEL_SIN:
            raise _Invalid(awhere, f"must not be parallel to normal {normal.tolist()}, "
                                   f"got {a.tolist()}")
        axis = _readonly(a)
    pad = value.get("pad")
    if pad is not None:
        pad = _pad(pad, _join(where, "pad"))
    elif gripper.pad is None and not gripper.has_fingers:
        raise _Invalid(where, "no pad for this contact: give it a 'pad' or give the file "
                              "'gripper: {pad: ...}'")
    return ContactSpec(point, normal, axis, pad)


def _candidate_id(value):
    """The id of a raw candidate, or None when it has no usable one."""
    if not isinstance(value, dict):
        return None
    cid = value.get("id")
    if isinstance(cid, bool) or not isinstance(cid, (str, int)):
        return None
    cid = str(cid)
    return cid if cid.strip() else None


def _candidate(value, where: str, gripper: GripperSpec) -> Candidate:
    _mapping(value, where, CANDIDATE_KEYS, ("id",))
    cid = _candidate_id(value)
    if cid is None:
        raise _Invalid(_join(where, "id"), f"must be a non-empty string, got "
                                           f"{_describe(value['id'])}")
    has_contacts = value.get("contacts") is not None
    has_pose = value.get("pose") is not None
    if has_contacts == has_pose:
        raise _Invalid(where, "give exactly one of 'contacts' or 'pose', got "
                              + ("both" if has_contacts else "neither"))
    contacts = pose = width = None
    if has_contacts:
        raw = value["contacts"]
        cwhere = _join(where, "contacts")
        if not isinstance(raw, (list, tuple)) or not raw:
            raise _Invalid(cwhere, f"expected a non-empty list of contacts, got "
                                   f"{_describe(raw)}")
        contacts = tuple(_contact(c, _join(cwhere, i), gripper) for i, c in enumerate(raw))
        if value.get("width") is not None:
            raise _Invalid(_join(where, "width"), "applies to pose candidates only; "
                                                  "explicit contacts have no width")
    else:
        pose = _pose(value["pose"], _join(where, "pose"))
        if value.get("width") is None:
            raise _Invalid(where, "missing required key 'width' (a pose needs the opening "
                                  "width, metres)")
        width = _positive(value["width"], _join(where, "width"))
        if not gripper.has_fingers:
            raise _Invalid(_join(where, "pose"), "a pose needs a gripper with fingers (a "
                                                 "bundled name or a gripper file); this "
                                                 "file's gripper has none")
    gdir = value.get("gravity_direction")
    if gdir is not None:
        gdir = _unit(gdir, _join(where, "gravity_direction"))
    return Candidate(cid, contacts, pose, width, gdir)


def _object(value, base_dir: Path) -> ObjectSpec:
    _mapping(value, "object", OBJECT_KEYS, ("mesh", "mass"))
    mesh = value["mesh"]
    if not isinstance(mesh, str) or not mesh.strip():
        raise _Invalid("object.mesh", f"must be a file path, got {_describe(mesh)}")
    path = (base_dir / Path(mesh).expanduser()).resolve()
    try:
        with open(path, "rb") as f:
            f.read(1)
    except FileNotFoundError:
        raise _Invalid("object.mesh", f"mesh file not found: {path} ({mesh!r} relative "
                                      f"to {base_dir})") from None
    except IsADirectoryError:
        raise _Invalid("object.mesh", f"is a folder, not a mesh file: {path}") from None
    except OSError as e:
        raise _Invalid("object.mesh", f"cannot read mesh file {path}: {e.strerror}") from None
    units = _choice(value.get("units", "m"), "object.units", UNITS)
    mass = _positive(value["mass"], "object.mass")
    com = value.get("center_of_mass")
    if com is not None:
        com = _vector(com, "object.center_of_mass")
    return ObjectSpec(path, units, mass, com)


def _contact_params(value, defaults: Mapping) -> ContactParams:
    if value is None:
        value = {}
    _mapping(value, "contact", CONTACT_PARAM_KEYS)
    merged = {**defaults, **value}
    for k in ("mu", "f_max", "h_max", "press", "gws"):
        if merged.get(k) is None:
            raise _Invalid("contact", f"missing required key {k!r} (and no default)")
    stiffness = _optional_positive(merged.get("stiffness"), "contact.stiffness")
    press = _choice(merged["press"], "contact.press", PRESS_MODES)
    if press == "force" and stiffness is None:
        raise _Invalid("contact.press", "'force' needs contact.stiffness (N/m^3) to tell "
                                        "the force from the depth")
    e_n = merged.get("e_n")
    if e_n is not None:
        e_n = _number(e_n, "contact.e_n")
        if e_n < 0.0:
            raise _Invalid("contact.e_n", f"must be >= 0, got {_fmt(e_n)}")
    return ContactParams(
        mu=_positive(merged["mu"], "contact.mu"),
        f_max=_positive(merged["f_max"], "contact.f_max"),
        h_max=_positive(merged["h_max"], "contact.h_max"),
        stiffness=stiffness, press=press,
        gws=_choice(merged["gws"], "contact.gws", GWS_NORMS), e_n=e_n)


def _bundled_names() -> list:
    if not BUNDLED_GRIPPERS.is_dir():
        return []
    return sorted(p.stem for p in BUNDLED_GRIPPERS.glob("*.yaml"))


def _gripper(value, source: str, base_dir: Path, max_bytes: int,
             max_alias_nodes: int) -> GripperSpec:
    if value is None:
        return GripperSpec()
    if isinstance(value, dict):
        if "fingers" in value:  # a whole gripper written inline
            return GripperSpec(name=_gripper_mapping(value, source, "gripper"),
                               mapping=value)
        _mapping(value, "gripper", INLINE_GRIPPER_KEYS, ("pad",))
        return GripperSpec(pad=_pad(value["pad"], "gripper.pad"))
    if not isinstance(value, str) or not value.strip():
        raise _Invalid("gripper", f"expected a bundled gripper name, a path to a gripper "
                                  f"file or a mapping {{pad: ...}}; got {_describe(value)}")
    looks_like_path = ("/" in value or "\\" in value
                       or Path(value).suffix.lower() in (".yaml", ".yml", ".json"))
    if looks_like_path:
        path = (base_dir / Path(value).expanduser()).resolve()
        if not path.is_file():
            raise _Invalid("gripper", f"gripper file not found: {path} ({value!r} "
                                      f"relative to {base_dir})")
        name = None
    else:
        path = BUNDLED_GRIPPERS / f"{value}.yaml"
        if not path.is_file():
            names = _bundled_names()
            text = f"unknown bundled gripper {value!r}"
            close = difflib.get_close_matches(value, names, n=1)
            if close:
                text += f"; did you mean {close[0]!r}?"
            text += (f" (bundled: {', '.join(names)})" if names else " (none is bundled)")
            raise _Invalid("gripper", text + "; or give a path to a gripper file")
        name = value
    data = read_document(path, max_bytes=max_bytes, max_alias_nodes=max_alias_nodes)
    file_name = _gripper_mapping(data, str(path), "")
    return GripperSpec(name=name or file_name, path=path, mapping=data)


def _gripper_mapping(data, file: str, where: str) -> str:
    """Check the parts of a gripper definition this module owns; return its name."""
    try:
        if not isinstance(data, dict):
            raise _Invalid(where, f"expected a gripper mapping with keys "
                                  f"{', '.join(GRIPPER_FILE_REQUIRED)}, got {_describe(data)}")
        for k in GRIPPER_FILE_REQUIRED:
            if k not in data:
                raise _Invalid(where, f"missing required key {k!r}")
        version = data["version"]
        if isinstance(version, bool) or version != SUPPORTED_VERSION:
            raise _Invalid(_join(where, "version"), f"unsupported gripper file version "
                                                    f"{version!r}; this softgrasp reads "
                                                    f"version {SUPPORTED_VERSION}")
        name = data["name"]
        if not isinstance(name, str) or not name.strip():
            raise _Invalid(_join(where, "name"), f"must be a non-empty string, got "
                                                 f"{_describe(name)}")
        fingers = data["fingers"]
        if not isinstance(fingers, list) or not fingers:
            raise _Invalid(_join(where, "fingers"), f"expected a non-empty list of fingers, "
                                                    f"got {_describe(fingers)}")
    except _Invalid as e:
        raise InputError(file, None, e.field or None, e.message) from None
    return name


# --------------------------------------------------------------------------------------
# Defaults and overrides


def load_defaults(path: Path | str | None = None) -> dict:
    """The packaged defaults: ``{'contact': {...}, 'gravity': float}``.

    Parameters
    ----------
    path : Path, optional
        Another defaults file; default ``DEFAULTS_FILE``.

    Returns
    -------
    defaults : dict
        A fresh, checked copy (mapping ``contact`` valid as ``ContactParams``).

    Raises
    ------
    InputError
    """
    path = DEFAULTS_FILE if path is None else Path(path)
    data = read_document(path)
    try:
        _mapping(data, "", DEFAULTS_KEYS, DEFAULTS_KEYS)
        _contact_params(data["contact"], {})
        _positive(data["gravity"], "gravity")
    except _Invalid as e:
        raise InputError(str(path), None, e.field or None, e.message) from None
    return data


_PATH_PART = re.compile(r"^([A-Za-z_][\w-]*)?((?:\[-?\d+\])*)$")


def _split_key(key: str) -> list:
    parts: list = []
    for piece in key.split("."):
        if re.fullmatch(r"-?\d+", piece):
            parts.append(int(piece))
            continue
        m = _PATH_PART.match(piece)
        if not m or (m.group(1) is None and not m.group(2)):
            raise ValueError(piece)
        if m.group(1):
            parts.append(m.group(1))
        parts.extend(int(i) for i in re.findall(r"-?\d+", m.group(2)))
    return parts


def _leaf(names: tuple) -> dict:
    return {k: None for k in names}


_PAD_TREE = _leaf(PAD_KEYS)
#: The key tree overrides may walk: a dict for a mapping, a one-element list for a list of
#: items, None for a value (lists of numbers may still be indexed).
_OVERRIDE_TREE = {
    "version": None,
    "object": _leaf(OBJECT_KEYS),
    "gripper": {"pad": _PAD_TREE},
    "contact": _leaf(CONTACT_PARAM_KEYS),
    "gravity": None,
    "candidates": [{
        "id": None,
        "contacts": [{"point": None, "normal": None, "pad_axis": None, "pad": _PAD_TREE}],
        "pose": _leaf(POSE_KEYS),
        "width": None,
        "gravity_direction": None,
    }],
}


def _override_one(root: dict, item: str, file) -> None:
    key, sep, raw = item.partition("=")
    key = key.strip()
    if not sep or not key:
        raise InputError(file, None, "--set", f"expected key=value, got {item!r}")
    try:
        parts = _split_key(key)
    except ValueError as e:
        raise InputError(file, None, key, f"bad key in --set {item!r}: cannot read "
                                          f"{e.args[0]!r} (write e.g. contact.mu or "
                                          f"candidates[0].width)") from None
    try:
        value = safe_load(raw, "--set") if raw.strip() else None
    except InputError as e:
        raise InputError(file, None, key, f"cannot read the value {raw!r} of --set "
                                          f"{item!r} as YAML: {e.message}") from None
    container, schema, where = root, _OVERRIDE_TREE, ""
    for depth, part in enumerate(parts):
        last = depth == len(parts) - 1
        if isinstance(part, str):
            if not isinstance(schema, dict):
                kind = "a list" if isinstance(schema, list) else "a value"
                raise InputError(file, None, key, f"{where} is {kind}; it has no key "
                                                  f"{part!r} (in --set {item!r})")
            if part not in schema:
                raise InputError(file, None, key, _unknown_key(part, schema,
                                                               f"--set {item!r}"))
            if not isinstance(container, dict):
                raise InputError(file, None, key, f"{where} is {_describe(container)}, not a "
                                                  f"mapping; set {where}=... to replace it")
            sub = schema[part]
        else:
            if not isinstance(container, list):
                raise InputError(file, None, key, f"{where or 'the top level'} is not a "
                                                  f"list; cannot index it with [{part}]")
            if not -len(container) <= part < len(container):
                raise InputError(file, None, key, f"index {part} out of range: {where} has "
                                                  f"{len(container)} entries")
            sub = schema[0] if isinstance(schema, list) else None
        where = _join(where, part)
        if last:
            container[part] = value
            break
        child = container.get(part) if isinstance(part, str) else container[part]
        if child is None and isinstance(sub, dict):
            child = {}
        elif isinstance(child, dict):
            child = dict(child)  # copy on write: the caller's data and aliases stay intact
        elif isinstance(child, list):
            child = list(child)
        container[part] = child
        container, schema = child, sub


def apply_overrides(mapping, overrides: Iterable[str] = (), *, file=None) -> dict:
    """Apply ``key=value`` overrides (``--set``) to a raw candidate-file mapping.

    Parameters
    ----------
    mapping : dict
        The raw file content; not changed (containers along each path are copied).
    overrides : iterable of str
        ``"contact.mu=0.5"``, ``"gravity=9.8"``, ``"candidates[0].width=0.08"``,
        ``"candidates[1].contacts[0].normal=[0, 1, 0]"``. The value is parsed as a YAML
        scalar or flow collection; an empty value is null.
    file : str, optional
        Name for messages.

    Returns
    -------
    mapping : dict
        A new mapping, to be validated as usual.

    Raises
    ------
    InputError
        Malformed ``key=value``, unknown keys (with a suggestion and the valid keys), an
        index out of range, a value that is not YAML.
    """
    if not isinstance(mapping, dict):
        raise InputError(file, None, None, f"expected a mapping at the top level, got "
                                           f"{_describe(mapping)}")
    root = dict(mapping)
    for item in overrides:
        _override_one(root, item, file)
    return root


# --------------------------------------------------------------------------------------
# Jobs


def job_from_mapping(mapping, *, source: Path | str = "<mapping>",
                     base_dir: Path | str | None = None, max_bytes: int = MAX_BYTES,
                     max_alias_nodes: int = MAX_ALIAS_NODES) -> Job:
    """Validate a raw candidate-file mapping.

    Parameters
    ----------
    mapping : dict
        Candidate file content (DESIGN.md input version 1).
    source : Path or str
        Name for messages and ``Job.source``.
    base_dir : Path, optional
        Folder that relative paths (mesh, gripper file) start from; default the working
        directory.
    max_bytes, max_alias_nodes : int
        Bounds for a gripper file it loads.

    Returns
    -------
    Job

    Raises
    ------
    InputError
        For problems with the whole file; a bad candidate is an entry of
        ``Job.candidates`` instead.
    """
    file = str(source)
    base = Path(os.path.abspath(Path.cwd() if base_dir is None else base_dir))
    try:
        if mapping is None:
            raise _Invalid("", "file is empty; expected a candidate file (version: 1, "
                               "object, candidates)")
        _mapping(mapping, "", TOP_KEYS, ("version", "object", "candidates"))
        version = mapping["version"]
        if isinstance(version, bool) or version != SUPPORTED_VERSION:
            raise _Invalid("version", f"unsupported version {version!r}; this softgrasp "
                                      f"reads version {SUPPORTED_VERSION}")
        defaults = load_defaults()
        obj = _object(mapping["object"], base)
        contact = _contact_params(mapping.get("contact"), defaults["contact"])
        gravity = _positive(mapping.get("gravity", defaults["gravity"]), "gravity")
        gripper = _gripper(mapping.get("gripper"), file, base, max_bytes, max_alias_nodes)
        raw = mapping["candidates"]
        if not isinstance(raw, (list, tuple)):
            raise _Invalid("candidates", f"expected a list of candidates, got "
                                         f"{_describe(raw)}")
    except _Invalid as e:
        raise InputError(file, None, e.field or None, e.message) from None
    candidates: list = []
    first: dict[str, int] = {}
    for i, item in enumerate(raw):
        where = f"candidates[{i}]"
        cid = _candidate_id(item)
        if cid is not None and cid in first:
            candidates.append(InputError(file, cid, _join(where, "id"),
                                         f"duplicate id {cid!r}; first used by "
                                         f"candidates[{first[cid]}]"))
            continue
        if cid is not None:
            first[cid] = i
        try:
            candidates.append(_candidate(item, where, gripper))
        except _Invalid as e:
            candidates.append(InputError(file, cid if cid is not None else i, e.field,
                                         e.message))
    return Job(source, obj, gripper, contact, gravity, tuple(candidates))


def load_job(path_or_dash, overrides: Iterable[str] = (), stdin=None, *,
             max_bytes: int = MAX_BYTES, max_alias_nodes: int = MAX_ALIAS_NODES) -> Job:
    """Read, override and validate one candidate file.

    Parameters
    ----------
    path_or_dash : str or Path
        The file (``.json`` read as JSON, anything else as YAML), or ``-`` for stdin.
    overrides : iterable of str
        ``key=value`` items applied before validation (see ``apply_overrides``).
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
        For problems with the whole file (see ``job_from_mapping``).
    """
    if str(path_or_dash) == "-":
        source: Path | str = _STDIN_NAME
        base = Path.cwd()
    else:
        source = Path(path_or_dash)
        base = Path(os.path.abspath(source)).parent
    data = read_document(path_or_dash, stdin=stdin, max_bytes=max_bytes,
                         max_alias_nodes=max_alias_nodes)
    overrides = tuple(overrides)
    if overrides:
        if data is None:
            data = {}
        data = apply_overrides(data, overrides, file=str(source))
    return job_from_mapping(data, source=source, base_dir=base, max_bytes=max_bytes,
                            max_alias_nodes=max_alias_nodes)


# --------------------------------------------------------------------------------------
# Schema


def candidate_schema() -> dict:
    """JSON Schema (draft 2020-12) of a candidate file, version 1.

    It states the structure; some checks are only in the Python validator (unit lengths,
    orthonormal rotations, files that exist, unique ids, ``press: force`` needing
    ``stiffness``).

    Returns
    -------
    schema : dict
        A fresh, JSON-serialisable dict.
    """
    number = {"type": "number"}
    positive = {"type": "number", "exclusiveMinimum": 0}

    def vec(n, description):
        return {"type": "array", "items": number, "minItems": n, "maxItems": n,
                "description": description}

    return {
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "$id": "https://softgrasp.invalid/schema/candidates-v1.json",
        "title": "softgrasp candidate file, version 1",
        "description": "One object and the grasp candidates to score on it. SI units "
                       "(metres, kilograms, newtons); vectors in the object frame; paths "
                       "relative to the file.",
        "type": "object",
        "additionalProperties": False,
        "required": ["version", "object", "candidates"],
        "properties": {
            "version": {"const": SUPPORTED_VERSION},
            "object": {
                "type": "object", "additionalProperties": False,
                "required": ["mesh", "mass"],
                "properties": {
                    "mesh": {"type": "string", "minLength": 1,
                             "description": "mesh file, relative to this file"},
                    "units": {"enum": list(UNITS), "default": "m",
                              "description": "units of the mesh file's coordinates"},
                    "mass": {**positive, "description": "kg"},
                    "center_of_mass": vec(3, "object frame, m; default from the mesh"),
                },
            },
            "gripper": {
                "description": "a bundled gripper name, a path to a gripper file, or "
                               "{pad: ...}",
                "oneOf": [
                    {"type": "string", "minLength": 1},
                    {"type": "object", "additionalProperties": False, "required": ["pad"],
                     "properties": {"pad": {"$ref": "#/$defs/pad"}}},
                    {"type": "object", "required": list(GRIPPER_FILE_REQUIRED),
                     "description": "a whole gripper definition written inline"},
                ],
            },
            "contact": {
                "type": "object", "additionalProperties": False,
                "description": "defaults in configs/defaults.yaml",
                "properties": {
                    "mu": {**positive, "description": "friction coefficient"},
                    "f_max": {**positive, "description": "N"},
                    "h_max": {**positive, "description": "press depth, m"},
                    "stiffness": {"type": ["number", "null"], "exclusiveMinimum": 0,
                                  "description": "k = K/h, N/m^3"},
                    "press": {"enum": list(PRESS_MODES)},
                    "gws": {"enum": list(GWS_NORMS)},
                    "e_n": {"type": ["number", "null"], "minimum": 0,
                            "description": "m; overrides the computed e_n"},
                },
            },
            "gravity": {**positive, "default": 9.81, "description": "m/s^2"},
            "candidates": {"type": "array", "items": {"$ref": "#/$defs/candidate"}},
        },
        "$defs": {
            "pad": {
                "type": "object", "additionalProperties": False,
                "minProperties": 1, "maxProperties": 1,
                "properties": {
                    "rectangle": {"type": "array", "items": positive, "minItems": 2,
                                  "maxItems": 2, "description": "sizes along t1, t2, m"},
                    "circle": {**positive, "description": "radius, m"},
                },
            },
            "contact": {
                "type": "object", "additionalProperties": False,
                "required": ["point", "normal"],
                "properties": {
                    "point": vec(3, "a point on the pad's centre line, m"),
                    "normal": vec(3, "unit pressing direction, into the object"),
                    "pad_axis": vec(3, "direction of t1, not parallel to normal"),
                    "pad": {"$ref": "#/$defs/pad"},
                },
            },
            "pose": {
                "type": "object", "additionalProperties": False,
                "properties": {
                    "position": vec(3, "m"),
                    "quaternion": vec(4, "unit, (w, x, y, z)"),
                    "matrix": {"type": "array", "minItems": 4, "maxItems": 4,
                               "items": vec(4, "row"),
                               "description": "4x4 grasp2obj, last row 0 0 0 1"},
                },
                "oneOf": [{"required": ["position", "quaternion"]},
                          {"required": ["matrix"]}],
            },
            "candidate": {
                "type": "object", "additionalProperties": False,
                "required": ["id"],
                "properties": {
                    "id": {"type": ["string", "integer"]},
                    "contacts": {"type": "array", "minItems": 1,
                                 "items": {"$ref": "#/$defs/contact"}},
                    "pose": {"$ref": "#/$defs/pose"},
                    "width": {**positive, "description": "opening, m"},
                    "gravity_direction": vec(3, "unit, object frame"),
                },
                "oneOf": [{"required": ["contacts"], "not": {"required": ["pose"]}},
                          {"required": ["pose", "width"],
                           "not": {"required": ["contacts"]}}],
            },
        },
    }
