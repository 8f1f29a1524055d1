"""Grippers: finger pads, link meshes and the closing motion, in the gripper frame.

Gripper frame (docs/CONVENTIONS.md, "Gripper frame"): origin on the closing centre, where
the pads meet at width 0; a pose ``grasp2obj`` (4, 4) maps it into the object frame.
Finger ``k`` presses along its unit ``closing`` direction; at opening ``width`` its pad
centre is at ``offset - closing * width / 2``, and it may travel ``width / 2`` before it has
closed fully. A finger's link mesh is in its own finger frame: origin at the pad centre,
``+z`` the pressing direction, ``+x`` the pad's ``t1`` (``pad_axis`` in the gripper frame).
Gripper files are read by ``input.gripper``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import pads
from .mesh import PreparedMesh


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
