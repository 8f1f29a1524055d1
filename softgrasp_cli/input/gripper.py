"""Gripper files: a candidate file's ``gripper`` -> its ``GripperSpec``, and a gripper file ->
the ``contact.gripper.Gripper`` it describes (docs/input.md, "Gripper file").

A gripper is a bundled name (``data/grippers/<name>.yaml``), a path to a gripper file, a
gripper written inline, a URDF gripper (``{urdf: ...}``, read by ``input.urdf``), or
``{pad: ...}``. Its file is read and checked with the candidate
file (``schema.GripperFile``), so ``softgrasp validate --no-mesh`` sees its faults too; its
meshes are loaded when the scene is prepared (``build_gripper``). Faults name the gripper
file, or ``gripper.<field>`` of the candidate file when it is written inline.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import trimesh
from pydantic import ValidationError

from ..contact import pads
from ..contact.gripper import Finger, Gripper, pad_sheet
from ..contact.mesh import PreparedMesh, load_mesh, prepare_mesh
from ..errors import InputError, MeshError, clip
from ..frames import matrix_from_quaternion
from . import bundled
from .documents import MAX_ALIAS_NODES, MAX_BYTES, read_document
from .fields import Invalid, join, readable_file, suggestion
from .schema import GripperFile, InlineGripper, PadSpec, UrdfSpec, first_error, gripper_model
from .urdf import UrdfGripper, read_urdf

__all__ = ["GripperSpec", "resolve_gripper", "build_gripper", "pad_shape"]

#: A flat pad found on a link mesh must be centred on the finger frame's origin within this
#: (m): the finger frame is defined by the pad centre (docs/CONVENTIONS.md, "Gripper frame").
PAD_CENTRE_TOL = 1e-6


@dataclass(frozen=True, slots=True)
class GripperSpec:
    """The gripper of a candidate file, resolved.

    Attributes
    ----------
    pad : PadSpec or None
        ``gripper: {pad: ...}``: the pad every explicit contact uses unless it has its own.
    name : str or None
        The bundled name given, or the gripper file's own ``name``.
    path : Path or None
        The gripper file read (bundled or given as a path); None when written inline.
    file : GripperFile, UrdfSpec or None
        The checked gripper file, for pose candidates.
    mapping : dict or None
        The gripper file as read (plain data). Treat it as read-only.
    urdf : UrdfGripper or None
        A URDF gripper, read.

    All None when the candidate file has no ``gripper``.
    """

    pad: PadSpec | None = None
    name: str | None = None
    path: Path | None = None
    file: GripperFile | UrdfSpec | None = None
    mapping: dict | None = None
    urdf: UrdfGripper | None = None

    @property
    def has_fingers(self) -> bool:
        """Whether a gripper with fingers was given, as pose candidates need."""
        return self.file is not None

    @property
    def default_width(self) -> float | None:
        """The width of a pose that gives none, m: a URDF joint's open limit's opening, a
        gripper file's ``max_width``."""
        return None if self.file is None else self.file.max_width

    @property
    def min_width(self) -> float | None:
        """The narrowest width a pose may give, m: a URDF joint's (None for others)."""
        return None if self.urdf is None else self.urdf.min_width


def _looks_like_path(value: str) -> bool:
    return "/" in value or "\\" in value or Path(value).suffix.lower() in (".yaml", ".yml",
                                                                           ".json")


def resolve_gripper(value, raw, source: str, base_dir: Path, *, max_bytes: int = MAX_BYTES,
                    max_alias_nodes: int = MAX_ALIAS_NODES) -> GripperSpec:
    """The ``GripperSpec`` of a candidate file's checked ``gripper`` field.

    Parameters
    ----------
    value : None, str, InlineGripper or GripperFile
        The field as checked by ``schema.CandidateFile``.
    raw : object
        The field as written (kept as ``GripperSpec.mapping`` for an inline gripper).
    source : str
        The candidate file, for messages.
    base_dir : Path
        Where a relative gripper path starts.

    Raises
    ------
    InputError
        An unknown bundled name, a missing file, a gripper file that is not valid.
    """
    if value is None:
        return GripperSpec()
    if isinstance(value, InlineGripper):
        return GripperSpec(pad=value.pad)
    if isinstance(value, GripperFile):
        return GripperSpec(name=value.name, file=value, mapping=raw)
    if isinstance(value, UrdfSpec):
        return _with_urdf(GripperSpec(file=value, mapping=raw), source, "gripper")
    if _looks_like_path(value):
        try:
            path = readable_file(value, base_dir, "gripper file")
        except Invalid as e:
            raise InputError(source, None, "gripper", e.message) from None
        name = None
    else:
        path = bundled.gripper_file(value)
        if path is None:
            names = bundled.gripper_names()
            raise InputError(source, None, "gripper", (
                f"unknown bundled gripper {clip(repr(value))}{suggestion(value, names)}"
                + (f" (bundled: {', '.join(names)})" if names else " (none is bundled)")
                + "; or give a path to a gripper file"))
        name = value
    data = read_document(path, max_bytes=max_bytes, max_alias_nodes=max_alias_nodes)
    model = gripper_model(data) if isinstance(data, dict) and "urdf" in data else GripperFile
    try:
        file = model.model_validate(data, context={"base_dir": path.parent})
    except ValidationError as e:
        raise InputError(str(path), None, *_field(first_error(e))) from None
    spec = GripperSpec(name=name or file.name, path=path, file=file, mapping=data)
    return _with_urdf(spec, str(path), "") if model is UrdfSpec else spec


def _with_urdf(spec: GripperSpec, source: str, where: str) -> GripperSpec:
    """``spec`` with its URDF read; faults name ``source`` and the field below ``where``."""
    file = spec.file
    try:
        urdf = read_urdf(file.urdf, file.joint, file.fingers, file.frame_matrix)
    except Invalid as e:
        field = where
        for part in e.at:
            field = join(field, part)
        raise InputError(source, None, field or None, e.message) from None
    file._max_width = urdf.max_width
    return GripperSpec(name=spec.name or file.name or urdf.name, path=spec.path, file=file,
                       mapping=spec.mapping, urdf=urdf)


def _field(fault: tuple) -> tuple:
    field, message = fault
    return field or None, message


def pad_shape(spec: PadSpec) -> pads.PadShape:
    """The ``PadShape`` of a pad given in a file."""
    return pads.from_spec(spec.shape, spec.size)


def build_gripper(spec: GripperSpec, source, load=load_mesh) -> Gripper:
    """The gripper of a ``GripperSpec`` with fingers: link meshes loaded, pads found.

    Parameters
    ----------
    spec : GripperSpec
        ``spec.has_fingers``.
    source : str
        The candidate file, named in faults of a gripper written inline.
    load : callable
        ``load(path, units) -> PreparedMesh`` (a cache's, to load each link mesh once).

    Raises
    ------
    InputError
        A link mesh that cannot be loaded, or whose flat pad face is missing or off centre.
    """
    if spec.urdf is not None:
        return _urdf_gripper(spec)
    file = spec.file
    try:
        palm = None
        if file.palm is not None:
            mesh = _link(load, file.palm.mesh, file.units, ("palm", "mesh"))
            palm2grasp = np.eye(4)
            palm2grasp[:3, :3] = matrix_from_quaternion(file.palm.quaternion)
            palm2grasp[:3, 3] = file.palm.position
            palm = _transformed(mesh, palm2grasp)
        fingers = tuple(_finger(load, f, k, file.units) for k, f in enumerate(file.fingers))
    except Invalid as e:
        field = "" if spec.path is not None else "gripper"
        for part in e.at:
            field = join(field, part)
        raise InputError(spec.path or source, None, field, e.message) from None
    return Gripper(name=file.name, fingers=fingers, palm=palm, max_width=file.max_width)


def _finger(load, spec, k: int, units: str) -> Finger:
    at = ("fingers", k)
    link = None if spec.mesh is None else _link(load, spec.mesh, units, (*at, "mesh"))
    if spec.pad is not None:
        pad = pad_shape(spec.pad)
    else:
        try:
            pad, centre = pads.pad_from_link(link.vertices, link.faces, [0.0, 0.0, 1.0],
                                             [1.0, 0.0, 0.0])
        except ValueError as exc:
            raise Invalid(f"no flat pad face found: {exc}", (*at, "mesh")) from exc
        if np.linalg.norm(centre) > PAD_CENTRE_TOL:
            raise Invalid(f"the flat pad area must be centred on the finger frame origin, "
                          f"found its centre at {np.round(centre, 6).tolist()} m", (*at, "mesh"))
    return Finger(spec.name or f"finger{k + 1}", spec.closing, spec.pad_axis, spec.offset,
                  pad, link)


def _link(load, path: Path, units: str, at: tuple) -> PreparedMesh:
    try:
        return load(path, units)
    except MeshError as exc:
        raise Invalid(str(exc), at) from exc


def _transformed(mesh: PreparedMesh, transform) -> PreparedMesh:
    vertices = mesh.vertices @ transform[:3, :3].T + transform[:3, 3]
    return prepare_mesh(trimesh.Trimesh(vertices, mesh.faces, process=False), name=mesh.name)


def _urdf_gripper(spec: GripperSpec) -> Gripper:
    urdf = spec.urdf
    fingers = []
    for f in urdf.fingers:
        link = _prepared(f.vertices, f.faces, f.name)
        start = f.chain.finger2grasp(urdf.actuation.open)
        fingers.append(Finger(f.name, start[:3, 2].copy(), start[:3, 0].copy(),
                              start[:3, 3].copy(), f.pad, link, chain=f.chain,
                              straight=f.straight, sheet=None if f.straight else pad_sheet(f.pad)))
    palm = None if urdf.palm is None else _prepared(*urdf.palm, "palm")
    links = tuple((name, chain, _prepared(v, f, name)) for name, chain, v, f in urdf.links)
    return Gripper(name=spec.name, fingers=tuple(fingers), palm=palm, max_width=urdf.max_width,
                   actuation=urdf.actuation, links=links)


def _prepared(vertices, faces, name: str) -> PreparedMesh:
    return prepare_mesh(trimesh.Trimesh(vertices, faces, process=False), name=name)
