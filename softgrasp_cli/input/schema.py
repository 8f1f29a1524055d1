"""The declaration of the input files, version 1: the candidate file and the gripper file.

Each part of a file is a pydantic model here, its fields typed with ``fields`` (the check and
its JSON Schema fragment together). Validation, the JSON Schema (``candidate_schema``,
``gripper_schema``), the key tree ``--set`` walks (``overrides``) and the field tables of
docs/input.md all derive from these models; the defaults of ``contact`` and ``gravity``
come from the one defaults file of the package (``data/defaults.yaml``).

A validated model is the record the pipeline reads: vectors are read-only float64 arrays
in the object frame, SI units (metres, kilograms, newtons), a pose is its (4, 4) matrix.
"""

from __future__ import annotations

import functools
from pathlib import Path
from typing import Annotated, Any, ClassVar

import numpy as np
from pydantic import (AfterValidator, BaseModel, BeforeValidator, ConfigDict, Field,
                      PrivateAttr, ValidationError, ValidationInfo, model_validator)
from pydantic import PlainValidator
from pydantic.json_schema import GenerateJsonSchema, WithJsonSchema

from .. import checks, tolerances
from ..contact.mesh import UNITS
from ..frames import matrix_from_quaternion, nearest_rotation
from . import bundled
from .documents import read_document
from ..errors import InputError, clip
from .fields import (SUPPORTED_VERSION, ArrayFile, Choice, Direction, Identifier, Invalid,
                     KeyOrPositive, Matrix, MeshFile, PadSize, Positive, Quaternion,
                     QuaternionXYZW, Rectangle, Text, Unit, Vector, Version, describe, join,
                     kind_of, listing, suggestion, Bounded, within)

__all__ = [
    "PadSpec", "ContactSpec", "PoseSpec", "Candidate", "ObjectSpec", "ContactParams",
    "InlineGripper", "PalmSpec", "FingerSpec", "GripperFile", "UrdfSpec", "UrdfFrame",
    "gripper_model", "CandidateFile", "ArrayReference",
    "candidate_schema", "gripper_schema", "first_error", "defaults", "load_defaults",
    "PRESS_MODES", "GWS_NORMS", "SUPPORTED_VERSION",
]

PRESS_MODES = ("depth", "force")
GWS_NORMS = ("linf", "l1")
Units = Choice(tuple(UNITS))


@functools.cache
def defaults() -> dict:
    """The package's defaults file as read: ``{'contact': {...}, 'gravity': float}``."""
    return read_document(bundled.defaults_file())


class Model(BaseModel):
    """A mapping of a file: known keys only, each checked by its field's type.

    Before its fields, a mapping is checked as a whole (a mapping at all, unknown keys with a
    suggestion, required keys), then by the model's own ``_form`` rules; so a file's author
    reads the first fault in the order the file is read.
    """

    model_config = ConfigDict(extra="forbid", frozen=True, arbitrary_types_allowed=True,
                              revalidate_instances="never")

    #: Extra JSON Schema rules of a model (the ones ``_form`` and ``_check`` enforce).
    rules: ClassVar[dict] = {}
    #: The kind of file a model is the whole of (``'gripper file'``), or None.
    document: ClassVar[str | None] = None
    #: The keys, all and required, in declaration order (set once per model: read for
    #: every mapping of a file).
    keys: ClassVar[tuple] = ()
    required: ClassVar[tuple] = ()

    @classmethod
    def __pydantic_init_subclass__(cls, **kwargs):
        super().__pydantic_init_subclass__(**kwargs)
        cls.keys = tuple(cls.model_fields)
        cls.required = tuple(k for k, f in cls.model_fields.items() if f.is_required())

    @classmethod
    def __get_pydantic_json_schema__(cls, core_schema, handler):
        schema = handler.resolve_ref_schema(handler(core_schema))
        schema.update(cls.rules)
        return schema

    @model_validator(mode="before")
    @classmethod
    def _mapping(cls, value: Any) -> Any:
        if isinstance(value, cls):
            return value
        keys = cls.keys
        if cls.document is not None and (not isinstance(value, dict) or (
                value and not any(k in keys for k in value))):
            # a file of another kind (/etc/passwd): say so, and never echo its text
            got = (kind_of(value) if not isinstance(value, dict)
                   else "a mapping none of whose keys is one of them")
            raise Invalid(f"not a {cls.document}: expected a mapping with keys "
                          f"{', '.join(keys)}; got {got}")
        if not isinstance(value, dict):
            raise Invalid(f"expected a mapping with keys {', '.join(keys)}; got "
                          f"{describe(value)}")
        for k in value:
            if k not in keys:
                raise Invalid(f"unknown key {clip(repr(k))}{suggestion(k, keys)} (valid "
                              f"keys: {', '.join(keys)})")
        for k in cls.required:
            if k not in value:
                raise Invalid(f"missing required key {k!r}")
        return cls._form(value)

    @classmethod
    def _form(cls, value: dict) -> dict:
        """Rules between the keys of the mapping, before its fields are checked."""
        return value


def _present(key: str) -> dict:
    """JSON Schema: ``key`` is given and not null (null is as good as absent)."""
    return {"required": [key], "properties": {key: {"not": {"type": "null"}}}}


def _absent(key: str) -> dict:
    return {"not": _present(key)}


# --------------------------------------------------------------------------------------
# Candidate file


class PadSpec(Model):
    """A simple pad shape (docs/CONVENTIONS.md, "A pad"): exactly one of its keys."""

    rectangle: Rectangle = Field(None, description="side lengths along t1 and t2, m")
    circle: PadSize = Field(None, description="radius, m")

    rules: ClassVar[dict] = {"minProperties": 1, "maxProperties": 1}

    @classmethod
    def _form(cls, value):
        if len(value) != 1:
            raise Invalid("give exactly one of 'rectangle: [a, b]' or 'circle: r'")
        return value

    @property
    def shape(self) -> str:
        """``'rectangle'`` or ``'circle'``."""
        return "circle" if self.circle is not None else "rectangle"

    @property
    def size(self) -> tuple:
        """``(a, b)`` of a rectangle, ``(r,)`` of a circle, metres."""
        return (self.circle,) if self.circle is not None else tuple(self.rectangle)


class ContactSpec(Model):
    """One explicit pad placement, object frame."""

    point: Vector = Field(description="a point on the pad's centre line, m")
    normal: Unit = Field(description="unit pressing direction, from the finger into the object")
    pad_axis: Direction | None = Field(
        None, description="direction of the pad's t1 (made orthogonal to normal, not "
                          "parallel to it); default: the world axis least aligned with normal")
    pad: PadSpec | None = Field(None, description="this contact's pad; default: the "
                                                  "candidate file's gripper.pad")

    @model_validator(mode="after")
    def _check(self):
        if (self.pad_axis is not None
                and float(np.linalg.norm(np.cross(self.pad_axis, self.normal)))
                < tolerances.PARALLEL):
            raise Invalid(f"must not be parallel to normal {self.normal.tolist()}, got "
                          f"{self.pad_axis.tolist()}", ("pad_axis",))
        return self


def rotation_deviations(r: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(max |R^T R - I| entry, |det R - 1|)`` of each (..., 3, 3) matrix: how far from a
    rotation."""
    off = np.max(np.abs(np.swapaxes(r, -1, -2) @ r - np.eye(3)), axis=(-2, -1))
    return off, np.abs(np.linalg.det(r) - 1.0)


def rotation_deviation(r: np.ndarray) -> tuple[float, float]:
    """``rotation_deviations`` of one (3, 3) matrix, as floats."""
    off, det_off = rotation_deviations(r)
    return float(off), float(det_off)


def matrix_fault(m: np.ndarray) -> Invalid | None:
    """Why a finite (4, 4) pose matrix is refused, or None: its last row is not ``0 0 0 1``
    within ``ROTATION``, or its rotation part is further than ``ROTATION_PROJECT`` from a
    rotation. The fault's ``at`` is below the matrix (``(3,)``: its last row)."""
    if np.max(np.abs(m[3] - [0.0, 0.0, 0.0, 1.0])) > tolerances.ROTATION:
        return Invalid(f"last row must be [0, 0, 0, 1], got {m[3].tolist()}", (3,))
    off, det_off = rotation_deviation(m[:3, :3])
    if off > tolerances.ROTATION_PROJECT:
        return Invalid(f"rotation part must be orthonormal (max |R^T R - I| within "
                       f"{tolerances.ROTATION_PROJECT:g}), got {off:.3g}")
    if det_off > tolerances.ROTATION_PROJECT:
        det = float(np.linalg.det(m[:3, :3]))
        return Invalid(f"rotation part must have determinant +1, got {det:.6g}"
                       + (" (a reflection)" if det < 0 else
                          f" (|det R - 1| = {det_off:.3g}, beyond "
                          f"{tolerances.ROTATION_PROJECT:g})"))
    return None


def projection_note(off: float, det_off: float, field: str = "pose.matrix") -> str | None:
    """The warning of a rotation projected from ``rotation_deviation`` ``(off, det_off)``
    beyond ``ROTATION``, naming ``field``; None within it."""
    if max(off, det_off) <= tolerances.ROTATION:
        return None
    return (f"{field}: rotation part projected to the nearest rotation (max |R^T R - I| "
            f"{off:.3g}; |det R - 1| {det_off:.3g}; silent within {tolerances.ROTATION:g})")


def _grasp2obj(pose: "PoseSpec") -> np.ndarray:
    """The (4, 4) ``grasp2obj`` of a pose, read-only; a matrix's rotation is made exactly
    orthonormal (its nearest rotation, the polar factor)."""
    out = np.eye(4)
    if pose.matrix is not None:
        m = pose.matrix
        if (fault := matrix_fault(m)) is not None:
            raise Invalid(fault.message, ("matrix", *fault.at))
        out[:3, :3] = nearest_rotation(m[:3, :3])
        out[:3, 3] = m[:3, 3]
    else:
        out[:3, :3] = matrix_from_quaternion(pose.rotation)
        out[:3, 3] = pose.position
    return checks.readonly(out)


def projection_warning(pose) -> str | None:
    """The warning of a pose matrix whose rotation was projected beyond ``ROTATION``, or None.

    ``pose`` is the pose mapping as given, already valid (``_grasp2obj`` accepted it).
    """
    if not isinstance(pose, dict) or pose.get("matrix") is None:
        return None
    return projection_note(*rotation_deviation(
        np.array(pose["matrix"], dtype=np.float64)[:3, :3]))


#: The keys that give a pose's rotation; exactly one of them.
ROTATION_KEYS = ("quaternion", "wxyz", "xyzw", "matrix")


class PoseSpec(Model):
    """grasp2obj, gripper-frame points to the object frame (x_obj = R x + t): position and
    one quaternion key, or matrix."""

    position: Vector = Field(None, description="t, m")
    quaternion: Quaternion = Field(None, description="R as a unit quaternion (w, x, y, z), "
                                                     "scalar first")
    wxyz: Quaternion = Field(None, description="R as a unit quaternion (w, x, y, z), as "
                                               "quaternion")
    xyzw: QuaternionXYZW = Field(None, description="R as a unit quaternion (x, y, z, w), "
                                                   "scalar last (ROS, scipy)")
    matrix: Matrix = Field(None, description="4x4 grasp2obj, rows; last row 0 0 0 1")

    rules: ClassVar[dict] = {"oneOf": [
        *({"required": ["position", k],
           "not": {"anyOf": [{"required": [o]} for o in ROTATION_KEYS if o != k]}}
          for k in ROTATION_KEYS[:-1]),
        {"required": ["matrix"],
         "not": {"anyOf": [{"required": [o]} for o in ("position", *ROTATION_KEYS[:-1])]}}]}

    @classmethod
    def _form(cls, value):
        given = [k for k in ROTATION_KEYS if k in value]
        if len(given) != 1:
            which = ("none" if not given else ("both " if len(given) == 2 else "all of ")
                     + " and ".join(repr(k) for k in given))
            raise Invalid(f"give exactly one rotation key of {', '.join(ROTATION_KEYS)}, not "
                          f"{which}")
        if "matrix" in value:
            if "position" in value:
                raise Invalid("give either {position, quaternion} or {matrix}, not both")
        elif "position" not in value:
            raise Invalid("missing required key 'position' (or give 'matrix')")
        return value

    @property
    def rotation(self) -> np.ndarray | None:
        """The quaternion ``(w, x, y, z)`` of the one quaternion key given, or None."""
        return next((q for q in (self.quaternion, self.wxyz, self.xyzw) if q is not None), None)


#: A pose in the file; its record is the (4, 4) matrix.
Pose = Annotated[PoseSpec, AfterValidator(_grasp2obj)]


def _non_empty(what: str):
    return BeforeValidator(lambda v: listing(v, what))


class Candidate(Model):
    """One grasp to score: explicit contacts, or a gripper pose and width."""

    id: Identifier = Field(description="unique in the file, not starting with '#' (the mark "
                                       "of a candidate without an id); an integer is read as "
                                       "a string")
    contacts: Annotated[tuple[ContactSpec, ...], Field(min_length=1),
                        _non_empty("contacts")] | None = Field(
        None, description="explicit pads, one per finger")
    pose: Pose | None = Field(None, description="the gripper's pose (a gripper with fingers)")
    width: Positive | None = Field(None, description="opening the fingers close from, m; "
                                                     "with pose only; default: the "
                                                     "gripper's default_width")
    gravity_direction: Unit | None = Field(
        None, description="a known unit gravity direction, object frame: adds max_weight")

    # a pose's width may be left to its gripper's default_width: a rule of the gripper, a
    # file the schema of this one cannot see (input.candidates.fit checks it)
    rules: ClassVar[dict] = {"oneOf": [
        {"allOf": [_present("contacts"), _absent("pose"), _absent("width")]},
        {"allOf": [_present("pose"), _absent("contacts")]}]}

    @classmethod
    def _form(cls, value):
        has_contacts = value.get("contacts") is not None
        has_pose = value.get("pose") is not None
        if has_contacts == has_pose:
            raise Invalid("give exactly one of 'contacts' or 'pose', got "
                          + ("both" if has_contacts else "neither"))
        if has_contacts and value.get("width") is not None:
            raise Invalid("applies to pose candidates only; explicit contacts have no width",
                          ("width",))
        return value

    _warnings: tuple = PrivateAttr(())

    @model_validator(mode="wrap")
    @classmethod
    def _warn(cls, value, handler):
        candidate = handler(value)
        if isinstance(value, dict) and (note := projection_warning(value.get("pose"))):
            candidate._warnings = (note,)
        return candidate

    @property
    def kind(self) -> str:
        """``'contacts'`` or ``'pose'``."""
        return "pose" if self.pose is not None else "contacts"

    @property
    def warnings(self) -> tuple:
        """What was amended in this candidate to score it (a projected pose matrix)."""
        return self._warnings


class ArrayReference(Model):
    """``candidates`` as a reference to an array file (docs/input.md, "candidates: {file}"):
    pose candidates, one a row, read as they are scored."""

    file: ArrayFile = Field(description="the array file (.npz, .npy, .h5), relative to this "
                                        "file; numeric arrays only, never unpickled")
    transforms: Text | None = Field(None, description="key of the (N, 4, 4) grasp2obj poses, "
                                                      "m (an .npz name, an .h5 dataset path); "
                                                      "not for .npy, which holds them alone")
    widths: KeyOrPositive | None = Field(None, description="key of the (N,) widths, m, or one "
                                                           "width for every row; default: "
                                                           "the gripper's default_width")
    ids: Text | None = Field(None, description="key of the (N,) ids; default: the row index "
                                               "(0, 1, ...)")
    frame: Pose | None = Field(None, description="the pose of the arrays' frame in the object "
                                                 "frame (e.g. a camera's), applied to every "
                                                 "row; default: the object frame")


def _candidates(value: Any, info: ValidationInfo) -> Any:
    """A list of candidates, or a reference to an array file, named in its own terms."""
    if isinstance(value, dict) and "file" in value:
        return ArrayReference.model_validate(value, context=info.context)
    if not isinstance(value, list):
        raise Invalid(f"expected a list of candidates, or a reference to an array file "
                      f"{{file: ..., transforms: ...}}; got {describe(value)}")
    return value


class ObjectSpec(Model):
    """The object: its name, its mesh (the object frame is the mesh frame, scaled) and mass."""

    name: Text | None = Field(None, description="the name its records carry (object); "
                                                "default: the mesh file's stem")
    mesh: MeshFile = Field(description="mesh file (STL, OBJ, PLY, OFF, GLB...), relative to "
                                       "this file; read as an absolute path")
    units: Units = Field("m", description="units of the mesh file's coordinates (scales the "
                                          "mesh alone)")
    scale: Bounded("scale") = Field(1.0, description="factor the mesh is multiplied by, after "
                                                     "units (a data set's scale)")
    mass: Bounded("mass") = Field(description="kg")
    center_of_mass: Vector | None = Field(
        None, description="object frame, m; default: the mesh's volume centroid (watertight) "
                          "or its area centroid, with a warning")

    @model_validator(mode="after")
    def _named(self):
        # declared once: a nameless object is its mesh's, for every record of the file
        return self if self.name is not None else self.model_copy(update={"name": self.mesh.stem})

    @property
    def metres(self) -> float:
        """What a mesh coordinate is multiplied by to be in metres (``units`` and ``scale``)."""
        return UNITS[self.units] * self.scale


def _default(key: str, section: str | None = "contact"):
    table = defaults()[section] if section else defaults()
    return table.get(key)


def _flag(value) -> bool:
    if not isinstance(value, bool):
        raise Invalid(f"expected true or false, got {describe(value)}")
    return value


Flag = Annotated[Any, PlainValidator(_flag), WithJsonSchema({"type": "boolean"})]


class ContactParams(Model):
    """Contact and friction parameters, shared by every finger of the file."""

    mu: Bounded("mu") = Field(_default("mu"), description="friction coefficient")
    f_max: Bounded("f_max") = Field(_default("f_max"), description="largest normal force per finger "
                                                           "(linf) or in total (l1), N")
    h_max: Bounded("h_max") = Field(_default("h_max"), description="press depth beyond first touch "
                                                           "(the pad's soft layer), m")
    stiffness: Bounded("stiffness") | None = Field(_default("stiffness"),
                                       description="k = K/h, N/m^3; without it no forces are "
                                                   "reported")
    press: Choice(PRESS_MODES) = Field(_default("press"),
                                       description="depth: press exactly h_max; force: press "
                                                   "until the normal force is f_max (needs "
                                                   "stiffness)")
    gws: Choice(GWS_NORMS) = Field(_default("gws"), description="grasp wrench set norm "
                                                                "(eq. 7): linf per finger, "
                                                                "l1 summed")
    e_n: Bounded("e_n") | None = Field(_default("e_n"), description="m; when given, replaces "
                                                                 "every patch's e_n")
    settle: Flag = Field(_default("settle"), description="let the object come to rest between "
                                                         "the pads before Q is judged "
                                                         "(docs/quality.md)")

    rules: ClassVar[dict] = {
        "if": {"required": ["press"], "properties": {"press": {"const": "force"}}},
        "then": _present("stiffness")}

    @model_validator(mode="after")
    def _check(self):
        if self.press == "force" and self.stiffness is None:
            raise Invalid("'force' needs contact.stiffness (N/m^3) to tell the force from "
                          "the depth", ("press",))
        return self


class InlineGripper(Model):
    """The smallest gripper: the pad every explicit contact uses unless it has its own."""

    pad: PadSpec = Field(description="the default pad of explicit contacts")


# --------------------------------------------------------------------------------------
# Gripper file (docs/CONVENTIONS.md, "Gripper frame")


class PalmSpec(Model):
    """The palm, checked for collision with the object."""

    mesh: MeshFile = Field(description="mesh file, relative to the gripper file")
    position: Vector = Field((0.0, 0.0, 0.0), description="palm frame origin in the gripper "
                                                          "frame, m")
    quaternion: Quaternion = Field((1.0, 0.0, 0.0, 0.0),
                                   description="palm frame orientation (w, x, y, z)")


class FingerSpec(Model):
    """One finger: its pad (a link mesh's flat face, or a simple shape) and closing motion."""

    name: Text | None = Field(None, description="default: finger<k>, 1-based")
    mesh: MeshFile | None = Field(None, description="link mesh in the finger frame, relative "
                                                    "to the gripper file")
    pad: PadSpec | None = Field(None, description="pad shape; default: the flat face of the "
                                                  "link mesh")
    closing: Unit = Field(description="unit pressing direction n, gripper frame")
    pad_axis: Unit = Field(description="unit t1, gripper frame, orthogonal to closing")
    offset: Vector = Field((0.0, 0.0, 0.0), description="pad centre at width 0, gripper "
                                                        "frame, m")

    rules: ClassVar[dict] = {"anyOf": [_present("mesh"), _present("pad")]}

    @model_validator(mode="after")
    def _check(self):
        cos = float(self.pad_axis @ self.closing)
        if abs(cos) > tolerances.PARALLEL:
            raise Invalid(f"must be orthogonal to closing, got cosine {cos:.3g}", ("pad_axis",))
        if self.mesh is None and self.pad is None:
            raise Invalid("give a link 'mesh' or a 'pad' shape")
        return self


class GripperFile(Model):
    """A gripper: fingers in the gripper frame, each closing from a candidate's width."""

    document: ClassVar[str] = "gripper file"

    version: Version = Field(description="file format version")
    name: Text = Field(description="the gripper's name")
    description: str | None = Field(None, description="free text")
    units: Units = Field("m", description="units of the mesh files' coordinates only")
    max_width: Positive | None = Field(None, description="widest opening, m")
    palm: PalmSpec | None = Field(None, description="default: no palm")
    fingers: Annotated[tuple[FingerSpec, ...], Field(min_length=1), _non_empty("fingers")] = \
        Field(description="one or more; each closes along its own direction")


def _urdf_file(value, info: ValidationInfo) -> Path:
    from .fields import readable_file

    return readable_file(value, (info.context or {}).get("base_dir") or Path.cwd(), "URDF file")


class UrdfFrame(Model):
    """The candidate frame in the URDF's base link frame."""

    position: Vector = Field((0.0, 0.0, 0.0), description="origin, m")
    quaternion: Quaternion = Field((1.0, 0.0, 0.0, 0.0), description="orientation (w, x, y, z)")

    @property
    def matrix(self) -> np.ndarray:
        """(4, 4) candidate frame in the base link frame."""
        out = np.eye(4)
        out[:3, :3] = matrix_from_quaternion(self.quaternion)
        out[:3, 3] = self.position
        return out


class UrdfSpec(Model):
    """A gripper from a URDF (docs/input.md, "URDF grippers"): its actuated joint and finger
    links; pads, opening and collision geometry come from the URDF."""

    document: ClassVar[str] = "gripper file"

    version: Version = Field(None, description="file format version (a gripper file)")
    name: Text | None = Field(None, description="default: the URDF robot's name")
    urdf: Annotated[Any, PlainValidator(_urdf_file),
                    WithJsonSchema({"type": "string", "pattern": r"\S"})] = Field(
        description="URDF file, relative to the file that names it")
    joint: Text = Field(description="the actuated joint (prismatic or revolute); mimic "
                                    "joints follow it")
    fingers: Annotated[tuple[Text, ...], Field(min_length=2), _non_empty("finger links")] = \
        Field(description="the finger links, two or more")
    frame: UrdfFrame | None = Field(None, description="the candidate frame in the base "
                                                      "link's frame; default: the base link's")

    _max_width: float | None = PrivateAttr(None)

    @property
    def frame_matrix(self) -> np.ndarray:
        """(4, 4) candidate frame in the base link frame."""
        return np.eye(4) if self.frame is None else self.frame.matrix

    @property
    def max_width(self) -> float | None:
        """The opening at the joint's open limit, m (set when the URDF is read)."""
        return self._max_width


def _gripper(value: Any, info: ValidationInfo) -> Any:
    """The form of ``gripper`` that applies, so that a fault is named in its terms."""
    if value is None or isinstance(value, str):
        if isinstance(value, str) and not value.strip():
            raise Invalid("must be a non-empty string, got ''")
        return value
    if not isinstance(value, dict):
        raise Invalid(f"expected a bundled gripper name, a path to a gripper file or a "
                      f"mapping {{pad: ...}}; got {describe(value)}")
    return gripper_model(value).model_validate(value, context=info.context)


def gripper_model(value: dict):
    """The model of a gripper mapping: URDF, gripper file, or the inline ``{pad: ...}``."""
    return UrdfSpec if "urdf" in value else GripperFile if "fingers" in value else InlineGripper


class CandidateFile(Model):
    """One object and the grasp candidates to score on it. SI units (metres, kilograms,
    newtons); vectors in the object frame; paths relative to the file."""

    document: ClassVar[str] = "candidate file"

    version: Version = Field(description="file format version")
    object: ObjectSpec
    # UrdfSpec before GripperFile: the key tree (--set) of `fingers` is the gripper file's
    gripper: Annotated[str | InlineGripper | UrdfSpec | GripperFile | None,
                       BeforeValidator(_gripper)] = \
        Field(None, description="a bundled gripper's name, a path to a gripper file, a "
                                "gripper written inline, a URDF gripper, or {pad: ...}")
    contact: ContactParams | None = Field(None, description="defaults: data/defaults.yaml")
    gravity: Bounded("gravity") = Field(_default("gravity", None), description="m/s^2")
    candidates: Annotated[list[Candidate] | ArrayReference, BeforeValidator(_candidates)] = \
        Field(description="the grasps to score: a list, or a reference to an array file")


def load_defaults(path: Path | str | None = None) -> dict:
    """A defaults file, checked: ``{'contact': {...}, 'gravity': float}``, every key given.

    Parameters
    ----------
    path : Path, optional
        Default: the package's (``data/defaults.yaml``).

    Raises
    ------
    InputError
    """
    path = bundled.defaults_file() if path is None else Path(path)
    data = read_document(path)
    try:
        if not isinstance(data, dict) or set(data) != {"contact", "gravity"}:
            raise Invalid(f"expected a mapping with keys contact and gravity, got "
                          f"{describe(data)}")
        missing = [k for k in ContactParams.model_fields if k not in (data["contact"] or {})]
        if missing:
            raise Invalid(f"missing required key {missing[0]!r}", ("contact",))
        within(data["gravity"], "gravity")
    except Invalid as e:
        raise InputError(str(path), None, ".".join(map(str, e.at)) or None, e.message) from None
    try:
        ContactParams.model_validate(data["contact"])
    except ValidationError as e:
        raise InputError(str(path), None, *first_error(e, "contact")) from None
    return data


# --------------------------------------------------------------------------------------
# Errors and schemas


def first_error(error: ValidationError, where: str = "") -> tuple[str, str]:
    """The first fault of a validation: ``(dotted field path, message)``.

    Faults are found in the order the file is read; one is enough to fix at a time, and
    the rest often follow from it.
    """
    item = error.errors(include_url=False)[0]
    path = where
    for part in item["loc"]:
        path = join(path, part)
    cause = (item.get("ctx") or {}).get("error")
    if isinstance(cause, ValidationError):
        return first_error(cause, path)
    if isinstance(cause, Invalid):
        for part in cause.at:
            path = join(path, part)
        return path, cause.message
    return path, item["msg"]


class _Schema(GenerateJsonSchema):
    """JSON Schema without pydantic's generated titles and with only meaningful defaults."""

    def field_title_should_be_set(self, schema) -> bool:
        return False

    def generate(self, schema, mode="validation"):
        out = super().generate(schema, mode)
        _tidy(out)
        return out


def _tidy(node) -> None:
    if isinstance(node, dict):
        node.pop("title", None)
        if "default" in node and node["default"] is None and "anyOf" not in node:
            del node["default"]  # a field that may be left out, not one that may be null
        for v in node.values():
            _tidy(v)
    elif isinstance(node, list):
        for v in node:
            _tidy(v)


def _schema(model, name: str, title: str) -> dict:
    body = model.model_json_schema(schema_generator=_Schema)
    return {"$schema": "https://json-schema.org/draft/2020-12/schema",
            "$id": f"https://softgrasp.invalid/schema/{name}-v{SUPPORTED_VERSION}.json",
            "title": title, **body}


def candidate_schema() -> dict:
    """JSON Schema (draft 2020-12) of a candidate file, version 1.

    It states what can be said of one file's text; the rest is checked on reading (files
    that exist, unique ids, the gripper a candidate needs, meshes that load).
    """
    return _schema(CandidateFile, "candidates", f"softgrasp candidate file, version "
                                                f"{SUPPORTED_VERSION}")


def gripper_schema() -> dict:
    """JSON Schema (draft 2020-12) of a gripper file, version 1: fingers of its own, or a
    URDF's."""
    from pydantic import TypeAdapter

    body = TypeAdapter(GripperFile | UrdfSpec).json_schema(schema_generator=_Schema)
    body["oneOf"] = body.pop("anyOf")  # a URDF gripper has `urdf`, which a gripper file has not
    return {"$schema": "https://json-schema.org/draft/2020-12/schema",
            "$id": f"https://softgrasp.invalid/schema/gripper-v{SUPPORTED_VERSION}.json",
            "title": f"softgrasp gripper file, version {SUPPORTED_VERSION}", **body}
