"""Grippers: finger pads, link meshes and the closing motion, in the gripper frame.

Gripper frame (docs/CONVENTIONS.md): origin on the closing centre, where the pads meet at
width 0; a pose ``grasp2obj`` (4, 4) maps it into the object frame. Finger ``k`` presses
along its unit ``closing`` direction; at opening ``width`` its pad centre is at
``offset - closing * width / 2``, and it may travel ``width / 2`` before it has closed
fully. A finger's link mesh is in its own finger frame: origin at the pad centre, ``+z``
the pressing direction, ``+x`` the pad's ``t1`` (``pad_axis`` in the gripper frame).
"""

from __future__ import annotations

import difflib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .. import tolerances
from ..input import fields
from . import pads
from ..errors import GripperError
from ..frames import matrix_from_quaternion
from .mesh import UNITS, PreparedMesh, load_mesh

FINGER_KEYS = ("name", "mesh", "pad", "closing", "pad_axis", "offset")
PALM_KEYS = ("mesh", "position", "quaternion")
GRIPPER_KEYS = ("version", "name", "description", "units", "max_width", "palm", "fingers")


@dataclass(frozen=True, slots=True, eq=False)
class Finger:
    """One finger, in the gripper frame.

    Attributes
    ----------
    name : str
    closing : (3,) float
        Unit pressing direction ``n``.
    pad_axis : (3,) float
        Unit ``t1``, orthogonal to ``closing``.
    offset : (3,) float
        Pad centre at width 0, m.
    pad : PadShape
        The flat pad area about the pad centre in ``(t1, t2)``.
    link : PreparedMesh or None
        Link mesh in the finger frame, for the collision check; None for a bare pad.
    """

    name: str
    closing: np.ndarray
    pad_axis: np.ndarray
    offset: np.ndarray
    pad: pads.PadShape
    link: PreparedMesh | None

    def finger2grasp(self, width: float) -> np.ndarray:
        """(4, 4) finger frame in the gripper frame at an opening ``width`` (m)."""
        t2 = np.cross(self.closing, self.pad_axis)
        out = np.eye(4)
        out[:3, :3] = np.column_stack([self.pad_axis, t2, self.closing])
        out[:3, 3] = self.offset - self.closing * width / 2.0
        return out


@dataclass(frozen=True, slots=True, eq=False)
class Gripper:
    """A gripper: its fingers and the parts checked for collision.

    Attributes
    ----------
    name : str
    fingers : tuple of Finger
    palm : PreparedMesh or None
        In the gripper frame (its pose applied).
    max_width : float or None
        Widest opening, m.
    """

    name: str
    fingers: tuple
    palm: PreparedMesh | None
    max_width: float | None


@dataclass(frozen=True, slots=True)
class PadPlacement:
    """Where one finger's pad starts, in the object frame.

    Attributes
    ----------
    point : (3,) float
        Pad centre at the open width, m.
    normal : (3,) float
        Unit pressing direction.
    pad_axis : (3,) float
        Unit ``t1``.
    travel : float
        Farthest the pad may close, m.
    finger2obj : (4, 4) float
        The finger frame at the open width.
    """

    point: np.ndarray
    normal: np.ndarray
    pad_axis: np.ndarray
    travel: float
    finger2obj: np.ndarray

    def moved(self, distance: float) -> np.ndarray:
        """(4, 4) finger frame after closing ``distance`` (m) along the pressing direction."""
        out = self.finger2obj.copy()
        out[:3, 3] += self.normal * distance
        return out


def placements(gripper: Gripper, grasp2obj, width: float) -> list[PadPlacement]:
    """Each finger's pad at opening ``width`` of a gripper posed by ``grasp2obj`` (4, 4)."""
    grasp2obj = np.asarray(grasp2obj, dtype=np.float64)
    out = []
    for finger in gripper.fingers:
        finger2obj = grasp2obj @ finger.finger2grasp(width)
        rot = finger2obj[:3, :3]
        out.append(PadPlacement(finger2obj[:3, 3].copy(), rot[:, 2].copy(), rot[:, 0].copy(), width / 2.0, finger2obj))
    return out


def gripper_from_mapping(data: dict, base_dir: Path) -> Gripper:
    """Build a gripper from its file's mapping.

    Parameters
    ----------
    data : dict
        The gripper file (``version``, ``name`` and ``fingers`` already checked).
    base_dir : Path
        Folder that mesh paths are relative to.

    Raises
    ------
    GripperError
        Naming the field at fault.
    """
    _keys(data, GRIPPER_KEYS, "")
    units = data.get("units", "m")
    if units not in UNITS:
        raise GripperError("units", f"expected one of {sorted(UNITS)}, got {units!r}")
    max_width = data.get("max_width")
    if max_width is not None:
        max_width = _positive(max_width, "max_width")
    palm = None
    if data.get("palm") is not None:
        spec = data["palm"]
        _keys(spec, PALM_KEYS, "palm")
        mesh = _link(spec.get("mesh"), base_dir, units, "palm.mesh")
        palm2grasp = np.eye(4)
        palm2grasp[:3, :3] = _rotation(spec.get("quaternion", [1, 0, 0, 0]), "palm.quaternion")
        palm2grasp[:3, 3] = _vector(spec.get("position", [0, 0, 0]), "palm.position")
        palm = _transformed(mesh, palm2grasp)
    fingers = tuple(_finger(f, k, base_dir, units) for k, f in enumerate(data["fingers"]))
    return Gripper(name=str(data["name"]), fingers=fingers, palm=palm, max_width=max_width)


def _finger(spec, k: int, base_dir: Path, units: str) -> Finger:
    where = f"fingers[{k}]"
    _keys(spec, FINGER_KEYS, where)
    closing = _unit(spec.get("closing"), f"{where}.closing")
    axis = _unit(spec.get("pad_axis"), f"{where}.pad_axis")
    if abs(float(axis @ closing)) > 1e-6:
        raise GripperError(f"{where}.pad_axis", f"must be orthogonal to closing, got cosine {float(axis @ closing):.3g}")
    offset = _vector(spec.get("offset", [0, 0, 0]), f"{where}.offset")
    link = None
    if spec.get("mesh") is not None:
        link = _link(spec["mesh"], base_dir, units, f"{where}.mesh")
    if spec.get("pad") is not None:
        pad = _pad(spec["pad"], f"{where}.pad")
    elif link is not None:
        try:
            pad, centre = pads.pad_from_link(link.vertices, link.faces, [0.0, 0.0, 1.0], [1.0, 0.0, 0.0])
        except ValueError as exc:
            raise GripperError(f"{where}.mesh", f"no flat pad face found: {exc}") from exc
        if np.linalg.norm(centre) > 1e-6:
            raise GripperError(f"{where}.mesh", f"the flat pad area must be centred on the finger frame origin, found its centre at {np.round(centre, 6).tolist()} m")
    else:
        raise GripperError(where, "give a link 'mesh' or a 'pad' shape")
    return Finger(str(spec.get("name", f"finger{k + 1}")), closing, axis, offset, pad, link)


def _pad(spec, where: str) -> pads.PadShape:
    if not isinstance(spec, dict) or len(spec) != 1:
        raise GripperError(where, f"expected {{rectangle: [a, b]}} or {{circle: r}}, got {spec!r}")
    (kind, size), = spec.items()
    try:
        return pads.from_spec(kind, size)
    except (TypeError, ValueError) as exc:
        raise GripperError(f"{where}.{kind}", str(exc)) from exc


def _link(value, base_dir: Path, units: str, where: str) -> PreparedMesh:
    if not isinstance(value, str):
        raise GripperError(where, f"expected a mesh path, got {value!r}")
    try:
        return load_mesh(base_dir / value, units)
    except ValueError as exc:
        raise GripperError(where, str(exc)) from exc


def _transformed(mesh: PreparedMesh, transform) -> PreparedMesh:
    import trimesh

    from .mesh import prepare_mesh

    vertices = mesh.vertices @ transform[:3, :3].T + transform[:3, 3]
    return prepare_mesh(trimesh.Trimesh(vertices, mesh.faces, process=False), name=mesh.name)


def _keys(spec, allowed, where):
    if not isinstance(spec, dict):
        raise GripperError(where or "gripper", f"expected a mapping, got {spec!r}")
    for key in spec:
        if key not in allowed:
            close = difflib.get_close_matches(str(key), allowed, n=1)
            hint = f"; did you mean {close[0]!r}?" if close else ""
            raise GripperError(f"{where}.{key}" if where else str(key),
                               f"unknown key {key!r}{hint} (valid keys: {', '.join(allowed)})")


def _field(check, value, where: str, *args):
    """A shared field check (`fields`), its complaint raised as a GripperError."""
    try:
        return check(value, where, *args)
    except fields.Invalid as exc:
        raise GripperError(exc.field, exc.message) from None


def _vector(value, where: str) -> np.ndarray:
    return _field(fields.vector, value, where)


def _unit(value, where: str) -> np.ndarray:
    return _field(fields.unit, value, where)


def _positive(value, where: str) -> float:
    return _field(fields.positive, value, where)


def _rotation(quaternion, where: str) -> np.ndarray:
    q = np.asarray(quaternion, dtype=np.float64)
    if q.shape != (4,) or not np.all(np.isfinite(q)) or abs(np.linalg.norm(q) - 1.0) > tolerances.UNIT:
        raise GripperError(where, f"expected a unit quaternion (w, x, y, z), got {quaternion!r}")
    return matrix_from_quaternion(q / np.linalg.norm(q))
