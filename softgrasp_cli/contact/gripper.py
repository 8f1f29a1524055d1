"""Grippers: finger pads, link meshes and the closing motion, in the gripper frame.

Gripper frame (docs/CONVENTIONS.md, "Gripper frame"): origin on the closing centre, where
the pads meet at width 0; a pose ``grasp2obj`` (4, 4) maps it into the object frame.
Finger ``k`` presses along its unit ``closing`` direction; at opening ``width`` its pad
centre is at ``offset - closing * width / 2``, and it may travel ``width / 2`` before it has
closed fully. A finger's link mesh is in its own finger frame: origin at the pad centre,
``+z`` the pressing direction, ``+x`` the pad's ``t1`` (``pad_axis`` in the gripper frame).
Gripper files are read by ``input.gripper``.

A gripper from a URDF (``input.urdf``) moves its fingers by one actuated joint value ``q``
instead: each finger's frame is a :class:`Chain` of joints from the gripper frame, and the
gripper's :class:`Actuation` maps an opening to ``q``. A finger whose pad slides along its
own normal (prismatic joints) closes as a straight finger does; any other closes along its
path (``placement.touch_along_path``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq

from . import pads
from .collision import MeshBVH
from .mesh import PreparedMesh

#: Joint values an opening is bracketed on between the open and closed limits: the first
#: crossing from the open limit is the one taken, so an opening that is not monotonic in
#: ``q`` still maps to the nearest joint value a closing finger reaches first.
OPENING_SAMPLES = 64

#: A width this fraction above the open limit's opening is the open limit: the rounding of
#: a width printed to as many digits as the gripper's max_width.
WIDTH_SLACK = 1e-9

JOINT_KINDS = ("fixed", "prismatic", "revolute")


@dataclass(frozen=True, slots=True, eq=False)
class Joint:
    """One joint of a chain: a fixed origin, then a motion by ``multiplier * q + offset``.

    Attributes
    ----------
    name : str
    origin : (4, 4) float
        Joint frame in its parent link's frame.
    axis : (3,) float
        Unit axis in the joint frame.
    kind : {'fixed', 'prismatic', 'revolute'}
    multiplier, offset : float
        The joint's value from the actuated one's ``q`` (1, 0 for the actuated joint; 0, 0
        for a joint held still), m or rad.
    """

    name: str
    origin: np.ndarray
    axis: np.ndarray
    kind: str
    multiplier: float = 1.0
    offset: float = 0.0

    def child2parent(self, q: float) -> np.ndarray:
        """(4, 4) child link frame in the parent link frame at actuated value ``q``."""
        value = self.multiplier * q + self.offset
        motion = np.eye(4)
        if self.kind == "prismatic":
            motion[:3, 3] = self.axis * value
        elif self.kind == "revolute":
            motion[:3, :3] = axis_angle(self.axis, value)
        return self.origin @ motion


def axis_angle(axis, angle: float) -> np.ndarray:
    """(3, 3) rotation by ``angle`` (rad) about a unit ``axis`` (Rodrigues)."""
    x, y, z = axis
    k = np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])
    return np.eye(3) + np.sin(angle) * k + (1.0 - np.cos(angle)) * (k @ k)


@dataclass(frozen=True, slots=True, eq=False)
class Chain:
    """A finger frame as a function of the actuated joint value ``q``.

    Attributes
    ----------
    head : (4, 4) float
        The first joint's parent link (the base link) in the gripper frame.
    joints : tuple of Joint
        From the base link to the finger's link.
    tail : (4, 4) float
        The finger frame in the finger's link frame.
    """

    head: np.ndarray
    joints: tuple
    tail: np.ndarray

    def finger2grasp(self, q: float) -> np.ndarray:
        """(4, 4) finger frame in the gripper frame at actuated value ``q``."""
        out = self.head
        for joint in self.joints:
            out = out @ joint.child2parent(q)
        return out @ self.tail

    def speed(self, q: float, points) -> float:
        """A bound on how fast (m per unit of ``q``) any of ``points`` (finger frame) moves
        at ``q``: each joint's rate times the points' reach from its axis.

        Exact for one moving joint; with several, later joints may carry the points further
        from an earlier axis within a step, which ``placement.touch_along_path`` backs off.
        """
        points = np.asarray(points, dtype=np.float64)
        link = self.head
        frames = []
        for joint in self.joints:
            link = link @ joint.child2parent(q)
            frames.append(link)
        finger = link @ self.tail
        placed = points @ finger[:3, :3].T + finger[:3, 3]
        bound = 0.0
        for joint, frame in zip(self.joints, frames):
            if joint.kind == "prismatic":
                bound += abs(joint.multiplier)
            elif joint.kind == "revolute":
                # the joint's axis passes through its frame's origin
                reach = float(np.max(np.linalg.norm(placed - frame[:3, 3], axis=1)))
                bound += abs(joint.multiplier) * reach
        return bound


@dataclass(frozen=True, slots=True, eq=False)
class Actuation:
    """The actuated joint's range, and the opening it gives (docs/CONVENTIONS.md, "Path
    closing").

    The opening at ``q`` is twice the mean distance of the pad centres from their centroid:
    for two fingers, the distance between the pad centres.

    Attributes
    ----------
    joint : str
    open, closed : float
        Joint values of the widest and the narrowest opening (the joint's limits), m or rad.
    """

    joint: str
    open: float
    closed: float

    def opening(self, chains, q: float) -> float:
        """Opening (m) of fingers ``chains`` at ``q``."""
        centres = np.array([c.finger2grasp(q)[:3, 3] for c in chains])
        return 2.0 * float(np.mean(np.linalg.norm(centres - centres.mean(axis=0), axis=1)))

    def samples(self, chains) -> tuple[np.ndarray, np.ndarray]:
        """Joint values from the open to the closed limit and their openings (m)."""
        qs = np.linspace(self.open, self.closed, OPENING_SAMPLES + 1)
        return qs, np.array([self.opening(chains, q) for q in qs])

    def narrowest(self, chains) -> float:
        """The narrowest opening (m) a width may ask for: the least of the samples'."""
        return float(np.min(self.samples(chains)[1]))

    def joint_value(self, chains, width: float) -> float:
        """The joint value nearest the open limit whose opening is ``width`` (m).

        Raises
        ------
        ValueError
            ``width`` beyond the opening at the open limit or below every opening reached.
        """
        qs, openings = self.samples(chains)
        gap = openings - width
        if gap[0] < -WIDTH_SLACK * width:
            raise ValueError(f"width {width:.6g} m is wider than the gripper opens "
                             f"({gap[0] + width:.6g} m)")
        if gap[0] <= 0.0:
            return float(qs[0])
        below = np.flatnonzero(gap <= 0.0)
        if len(below) == 0:
            raise ValueError(f"width {width:.6g} m is narrower than the gripper closes "
                             f"({float(np.min(gap)) + width:.6g} m)")
        k = int(below[0])
        return float(brentq(lambda q: self.opening(chains, q) - width, qs[k - 1], qs[k],
                            xtol=1e-15, rtol=4 * np.finfo(float).eps))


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
    chain : Chain or None
        A URDF finger's frame by joint value; then ``closing``, ``pad_axis`` and
        ``offset`` are its frame's at the open limit.
    straight : bool
        Whether a chain finger's pad slides along its own normal.
    sheet : MeshBVH or None
        The pad area as a flat sheet (finger frame, ``z = 0``), for the first touch along a
        path.
    """

    name: str
    closing: np.ndarray
    pad_axis: np.ndarray
    offset: np.ndarray
    pad: pads.PadShape
    link: PreparedMesh | None
    chain: Chain | None = None
    straight: bool = True
    sheet: MeshBVH | None = None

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
    actuation : Actuation or None
        The joint that moves chain fingers (a URDF gripper).
    links : tuple of (str, Chain, PreparedMesh)
        Other links the joint moves, link mesh in the chain's end frame; checked at the
        open pose.
    """

    name: str
    fingers: tuple
    palm: PreparedMesh | None
    max_width: float | None
    actuation: Actuation | None = None
    links: tuple = ()

    @property
    def chains(self) -> tuple:
        return tuple(f.chain for f in self.fingers)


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
    path : FingerPath or None
        How a chain finger that does not slide along its normal closes; None for a straight
        finger (``travel`` along ``normal``).
    """

    point: np.ndarray
    normal: np.ndarray
    pad_axis: np.ndarray
    travel: float
    finger2obj: np.ndarray
    path: "FingerPath | None" = None

    def moved(self, distance: float) -> np.ndarray:
        """(4, 4) finger frame after closing ``distance`` (m) along the pressing direction."""
        out = self.finger2obj.copy()
        out[:3, 3] += self.normal * distance
        return out


def pad_sheet(pad: pads.PadShape) -> MeshBVH:
    """The pad area as a flat triangle mesh at ``z = 0`` (finger frame): a fan per piece."""
    vertices, faces = [], []
    for piece in pad.pieces:
        base = len(vertices)
        vertices.extend((x, y, 0.0) for x, y in piece)
        faces.extend((base, base + i, base + i + 1) for i in range(1, len(piece) - 1))
    return MeshBVH(np.array(vertices), np.array(faces))


def pad_corners(pad: pads.PadShape) -> np.ndarray:
    """(k, 3) float: every corner of the pad's pieces in the finger frame (``z = 0``)."""
    xy = np.vstack(pad.pieces)
    return np.column_stack([xy, np.zeros(len(xy))])


@dataclass(frozen=True, slots=True, eq=False)
class FingerPath:
    """A chain finger's frame in the object frame as its joint goes from ``start`` to ``end``.

    Attributes
    ----------
    chain : Chain
    grasp2obj : (4, 4) float
    start, end : float
        Actuated joint values: where the finger starts (the candidate's width) and the
        closed limit.
    """

    chain: Chain
    grasp2obj: np.ndarray
    start: float
    end: float

    def finger2obj(self, q: float) -> np.ndarray:
        """(4, 4) finger frame at actuated value ``q``."""
        return self.grasp2obj @ self.chain.finger2grasp(q)


def placements(gripper: Gripper, grasp2obj, width: float) -> list[PadPlacement]:
    """Each finger's pad at opening ``width`` of a gripper posed by ``grasp2obj`` (4, 4)."""
    grasp2obj = np.asarray(grasp2obj, dtype=np.float64)
    if gripper.actuation is not None:
        return _chain_placements(gripper, grasp2obj, width)
    out = []
    for finger in gripper.fingers:
        finger2obj = grasp2obj @ finger.finger2grasp(width)
        rot = finger2obj[:3, :3]
        out.append(PadPlacement(finger2obj[:3, 3].copy(), rot[:, 2].copy(), rot[:, 0].copy(), width / 2.0, finger2obj))
    return out


def _chain_placements(gripper: Gripper, grasp2obj, width: float) -> list[PadPlacement]:
    act = gripper.actuation
    q = act.joint_value(gripper.chains, width)
    out = []
    for finger in gripper.fingers:
        finger2obj = grasp2obj @ finger.chain.finger2grasp(q)
        rot = finger2obj[:3, :3]
        path = None
        if finger.straight:
            closed = grasp2obj @ finger.chain.finger2grasp(act.closed)
            travel = float(rot[:, 2] @ (closed[:3, 3] - finger2obj[:3, 3]))
        else:
            path = FingerPath(finger.chain, grasp2obj, q, act.closed)
            travel = 0.0
        out.append(PadPlacement(finger2obj[:3, 3].copy(), rot[:, 2].copy(), rot[:, 0].copy(),
                                travel, finger2obj, path))
    return out
