"""Grippers from URDF: the one module that reads URDF (yourdfpy).

A URDF gripper (docs/input.md, "URDF grippers") is its base link, one actuated joint (prismatic
or revolute; mimic joints follow it) and the links that are its fingers. Read here into plain
arrays: each finger's :class:`~softgrasp_cli.contact.gripper.Chain` (its pad frame by joint
value, in the candidate frame), its pad found on its link's collision geometry, its link
mesh in the pad frame; the links that never move (the palm) in the candidate frame; the other
links the joint moves. Faults are ``fields.Invalid`` with ``at`` below the gripper mapping.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import trimesh

from .. import tolerances
from ..contact import pads
from ..contact.gripper import Actuation, Chain, Joint
from ..errors import clip
from ..frames import default_t1
from .fields import Invalid, suggestion

__all__ = ["UrdfFinger", "UrdfGripper", "read_urdf"]

#: A flat face is a finger's pad only when its normal is within this angle of the direction
#: the finger moves at the open limit: a face turned further does not face the motion.
PAD_TILT = math.radians(45.0)

#: Facets of a URDF cylinder's side (collision only: a curved surface has no flat pad).
CYLINDER_SECTIONS = 64

#: Joint values are stepped this fraction of the joint's range to find the direction a
#: finger's link moves at the open limit.
MOTION_STEP = 1e-6

#: URDF joint types read as one of contact.gripper's kinds.
KINDS = {"fixed": "fixed", "prismatic": "prismatic", "revolute": "revolute",
         "continuous": "revolute"}


@dataclass(frozen=True, slots=True, eq=False)
class UrdfFinger:
    """One finger of a URDF gripper.

    Attributes
    ----------
    name : str
        Its link's name.
    chain : Chain
        Its pad frame (origin at the pad centre, +z its normal) in the candidate frame.
    pad : PadShape
    vertices, faces : (n, 3) float, (m, 3) int
        Its link's collision geometry in the pad frame, m.
    straight : bool
        Whether the pad slides along its own normal.
    """

    name: str
    chain: Chain
    pad: pads.PadShape
    vertices: np.ndarray
    faces: np.ndarray
    straight: bool


@dataclass(frozen=True, slots=True, eq=False)
class UrdfGripper:
    """A URDF gripper, read.

    Attributes
    ----------
    name : str
    fingers : tuple of UrdfFinger
    palm : tuple of ((n, 3) float, (m, 3) int) or None
        The links that never move, candidate frame, m.
    links : tuple of (str, Chain, (n, 3) float, (m, 3) int)
        The other links the joint moves, each in its link frame.
    actuation : Actuation
    max_width, min_width : float
        The opening at the open limit and the narrowest a width may ask for, m.
    """

    name: str
    fingers: tuple
    palm: tuple | None
    links: tuple
    actuation: Actuation
    max_width: float
    min_width: float


def read_urdf(path: Path, joint: str, fingers, frame) -> UrdfGripper:
    """Read a URDF gripper.

    Parameters
    ----------
    path : Path
        The URDF file.
    joint : str
        The actuated joint.
    fingers : sequence of str
        The finger links.
    frame : (4, 4) float
        The candidate frame in the base link's frame.

    Raises
    ------
    Invalid
        A URDF that cannot be read, an unknown or unfit joint or link, a finger with no flat
        face facing its motion; ``at`` is ``('urdf',)``, ``('joint',)`` or ``('fingers', k)``.
    """
    robot = _load(path)
    joints = {j.name: j for j in robot.robot.joints}
    links = {link.name: link for link in robot.robot.links}
    if joint not in joints:
        raise Invalid(f"no joint {clip(repr(joint))} in {clip(path)}{suggestion(joint, joints)}"
                      f" (joints: {', '.join(joints) or 'none'})", ("joint",))
    actuated = joints[joint]
    if actuated.type not in ("prismatic", "revolute"):
        raise Invalid(f"the actuated joint must be prismatic or revolute with limits; "
                      f"{clip(repr(joint))} is {actuated.type}", ("joint",))
    if actuated.mimic is not None:
        raise Invalid(f"the actuated joint must not mimic another; {clip(repr(joint))} mimics "
                      f"{clip(repr(actuated.mimic.joint))}", ("joint",))
    limit = actuated.limit
    if limit is None or limit.lower is None or limit.upper is None or not limit.lower < limit.upper:
        raise Invalid(f"the actuated joint {clip(repr(joint))} needs limits lower < upper",
                      ("joint",))
    parent_joint = {j.child: j for j in robot.robot.joints}
    bases = [name for name in links if name not in parent_joint]
    if len(bases) != 1:
        raise Invalid(f"expected one base link (a link that is no joint's child) in "
                      f"{clip(path)}, got {len(bases)}", ("urdf",))
    head = np.linalg.inv(np.asarray(frame, dtype=np.float64))
    coupling = {j.name: _coupling(j, joints, joint) for j in robot.robot.joints}

    def chain_of(name: str, tail=None) -> Chain:
        path_joints = []
        while name in parent_joint:
            j = parent_joint[name]
            path_joints.append(_joint(j, coupling[j.name]))
            name = j.parent
        return Chain(head, tuple(reversed(path_joints)), np.eye(4) if tail is None else tail)

    names = list(fingers)
    for k, name in enumerate(names):
        if name not in links:
            raise Invalid(f"no link {clip(repr(name))} in {clip(path)}"
                          f"{suggestion(name, links)} (links: {', '.join(links)})", ("fingers", k))
        if not any(j.kind != "fixed" and j.multiplier != 0.0 for j in chain_of(name).joints):
            raise Invalid(f"link {clip(repr(name))} does not move with joint "
                          f"{clip(repr(joint))}", ("fingers", k))
        if names.index(name) != k:
            raise Invalid(f"link {clip(repr(name))} is given twice", ("fingers", k))
    if len(names) < 2:
        raise Invalid("a URDF gripper needs two or more finger links", ("fingers",))

    lower, upper = float(limit.lower), float(limit.upper)
    geometry = {name: _geometry(links[name], path, (("fingers", names.index(name))
                                                    if name in names else ("urdf",)))
                for name in links}
    # the pads are found facing the motion at the open limit: the upper one, unless the
    # fingers found so are wider apart at the lower
    for q_open, q_closed in ((upper, lower), (lower, upper)):
        made = [_finger(name, chain_of(name), geometry[name], q_open, q_closed, ("fingers", k))
                for k, name in enumerate(names)]
        chains = [Chain(head, c.joints, tail) for c, tail, _, _, _ in made]
        actuation = Actuation(joint, q_open, q_closed)
        if actuation.opening(chains, q_open) >= actuation.opening(chains, q_closed):
            break
    out = []
    for k, (name, chain, (_, tail, pad, vertices, faces)) in enumerate(zip(names, chains, made)):
        straight = _slides_along_normal(chain, actuation)
        out.append(UrdfFinger(name, chain, pad, vertices, faces, straight))
    max_width = actuation.opening(chains, actuation.open)
    min_width = actuation.narrowest(chains)
    if not max_width > min_width:
        raise Invalid(f"joint {clip(repr(joint))} does not open the fingers: their opening is "
                      f"{max_width:.6g} m at both limits", ("joint",))

    palm_parts, moving = [], []
    for name, (vertices, faces, _) in geometry.items():
        if name in names or len(faces) == 0:
            continue
        chain = chain_of(name)
        if any(j.kind != "fixed" and j.multiplier != 0.0 for j in chain.joints):
            moving.append((name, chain, vertices, faces))
        else:
            link2grasp = chain.finger2grasp(0.0)
            palm_parts.append((vertices @ link2grasp[:3, :3].T + link2grasp[:3, 3], faces))
    palm = _concatenate(palm_parts) if palm_parts else None
    return UrdfGripper(robot.robot.name or path.stem, tuple(out), palm, tuple(moving), actuation,
                       max_width, min_width)


def _load(path: Path):
    import yourdfpy

    try:
        return yourdfpy.URDF.load(str(path), build_scene_graph=False, load_meshes=False,
                                  load_collision_meshes=False)
    except Exception as exc:  # lxml, a missing mimic target, a bad number: all one fault
        raise Invalid(f"not a readable URDF: {clip(path)}: {clip(str(exc) or type(exc).__name__)}",
                      ("urdf",)) from None


def _coupling(j, joints: dict, actuated: str, depth: int = 0) -> tuple:
    """``(multiplier, offset)`` of a joint's value from the actuated one's."""
    if j.name == actuated:
        return 1.0, 0.0
    if j.mimic is None or j.mimic.joint not in joints or depth > len(joints):
        return 0.0, 0.0  # held still: it is neither the actuated joint nor follows it
    m, o = _coupling(joints[j.mimic.joint], joints, actuated, depth + 1)
    mult = 1.0 if j.mimic.multiplier is None else float(j.mimic.multiplier)
    off = 0.0 if j.mimic.offset is None else float(j.mimic.offset)
    return mult * m, mult * o + off


def _joint(j, coupling: tuple) -> Joint:
    kind = KINDS.get(j.type)
    if kind is None:
        raise Invalid(f"joint {clip(repr(j.name))} is {j.type}: a gripper's joints are fixed, "
                      f"prismatic, revolute or continuous", ("urdf",))
    axis = np.array([1.0, 0.0, 0.0]) if j.axis is None else np.asarray(j.axis, dtype=np.float64)
    axis = axis / np.linalg.norm(axis)
    origin = np.eye(4) if j.origin is None else np.asarray(j.origin, dtype=np.float64)
    mult, off = coupling if kind != "fixed" else (0.0, 0.0)
    return Joint(j.name, origin, axis, kind, mult, off)


def _geometry(link, urdf: Path, at: tuple):
    """A link's collision geometry: vertices (link frame), faces, and which faces are flat."""
    parts = []
    for collision in link.collisions:
        g = collision.geometry
        if g.box is not None:
            mesh, flat = trimesh.creation.box(extents=np.asarray(g.box.size, float)), True
        elif g.cylinder is not None:
            mesh = trimesh.creation.cylinder(radius=g.cylinder.radius, height=g.cylinder.length,
                                             sections=CYLINDER_SECTIONS)
            # the caps are flat, the side is not
            flat = np.abs(mesh.face_normals[:, 2]) > 1.0 - 1e-12
        elif g.sphere is not None:
            mesh, flat = trimesh.creation.icosphere(subdivisions=3, radius=g.sphere.radius), False
        elif g.mesh is not None:
            mesh, flat = _mesh_file(g.mesh, urdf, link.name, at), True
        else:
            continue
        origin = np.eye(4) if collision.origin is None else np.asarray(collision.origin, float)
        vertices = np.asarray(mesh.vertices, float) @ origin[:3, :3].T + origin[:3, 3]
        parts.append((vertices, np.asarray(mesh.faces, np.int64),
                      np.broadcast_to(flat, (len(mesh.faces),))))
    if not parts:
        return np.zeros((0, 3)), np.zeros((0, 3), np.int64), np.zeros(0, bool)
    vertices, faces = _concatenate([(v, f) for v, f, _ in parts])
    return vertices, faces, np.concatenate([fl for _, _, fl in parts])


def _mesh_file(mesh, urdf: Path, link: str, at: tuple):
    name = mesh.filename
    for prefix in ("file://",):
        if name.startswith(prefix):
            name = name[len(prefix):]
    if name.startswith("package://"):
        # package://PKG/rest: rest is looked for from the URDF's folder up
        rest = name[len("package://"):].partition("/")[2]
        found = [p / rest for p in (urdf.parent, *urdf.parent.parents) if (p / rest).is_file()]
        file = found[0] if found else urdf.parent / rest
    else:
        file = urdf.parent / name
    try:
        loaded = trimesh.load(file, force="mesh", process=False)
    except Exception as exc:
        raise Invalid(f"link {clip(repr(link))}: cannot read collision mesh {clip(file)} "
                      f"(named in {clip(urdf)}): {clip(str(exc) or type(exc).__name__)}",
                      at) from None
    if len(loaded.faces) == 0 or not np.all(np.isfinite(loaded.vertices)):
        raise Invalid(f"link {clip(repr(link))}: collision mesh {clip(file)} has no faces or "
                      f"a non-finite vertex", at)
    if mesh.scale is not None:
        loaded.apply_scale(np.broadcast_to(np.asarray(mesh.scale, float), (3,)))
    return loaded


def _concatenate(parts):
    vertices = np.vstack([v for v, _ in parts])
    offsets = np.cumsum([0] + [len(v) for v, _ in parts[:-1]])
    return vertices, np.vstack([f + o for (_, f), o in zip(parts, offsets)])


def _motion(chain: Chain, q: float, towards: float, point) -> np.ndarray:
    """Unit direction (link frame at ``q``) in which ``point`` of the link moves as the joint
    goes from ``q`` towards ``towards``; zero when it does not move."""
    step = q + MOTION_STEP * (towards - q)
    now, then = chain.finger2grasp(q), chain.finger2grasp(step)
    moved = now[:3, :3].T @ (then[:3, :3] @ point + then[:3, 3] - now[:3, 3]) - point
    length = float(np.linalg.norm(moved))
    return moved / length if length > 0.0 else moved


def _finger(name, chain: Chain, geometry, start: float, end: float, at: tuple):
    """``(chain, tail, pad, vertices, faces)`` of a finger link, its pad found at ``start``."""
    vertices, faces, flat = geometry
    if len(faces) == 0:
        raise Invalid(f"link {clip(repr(name))} has no collision geometry", at)
    tri = vertices[faces]
    cross = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    norm = np.linalg.norm(cross, axis=1)
    solid = flat & (norm > 0.0)
    normals = np.zeros_like(cross)
    normals[solid] = cross[solid] / norm[solid, None]
    point = vertices.mean(axis=0)
    seen = None
    for _ in range(3):  # the pad centre moves the seed; it settles at once on a flat face
        motion = _motion(chain, start, end, point)
        facing = np.where(solid, normals @ motion, -np.inf)
        best = int(np.argmax(facing))
        if not facing[best] >= math.cos(PAD_TILT):
            raise Invalid(f"link {clip(repr(name))} has no flat face facing its motion "
                          f"{np.round(motion, 6).tolist()} (link frame): its flat collision "
                          f"faces turn more than {math.degrees(PAD_TILT):g} degrees from it; "
                          f"spheres and cylinder sides are not flat", at)
        normal = normals[best]
        if seen is not None and np.array_equal(normal, seen):
            break
        t1 = _pad_axis(chain, normal)
        try:
            pad, centre = pads.pad_from_link(vertices, faces[flat], normal, t1)
        except ValueError as exc:
            raise Invalid(f"link {clip(repr(name))}: no flat pad face found: {exc}", at) from None
        seen, point = normal, centre
    u1 = t1 - (t1 @ normal) * normal
    u1 /= np.linalg.norm(u1)
    tail = np.eye(4)
    tail[:3, :3] = np.column_stack([u1, np.cross(normal, u1), normal])
    tail[:3, 3] = centre
    local = (vertices - centre) @ tail[:3, :3]
    return chain, tail, pad, local, faces


def _pad_axis(chain: Chain, normal) -> np.ndarray:
    """``t1`` of a finger's pad (link frame): its last revolute joint's axis made orthogonal
    to the normal (a pad turning about it is long across its arc); else the default rule."""
    for joint in reversed(chain.joints):
        if joint.kind == "revolute" and joint.multiplier != 0.0:
            # the axis in the link frame: joints after it turn it
            axis = joint.axis
            for later in chain.joints[chain.joints.index(joint) + 1:]:
                axis = later.child2parent(0.0)[:3, :3].T @ axis
            if np.linalg.norm(np.cross(axis, normal)) > tolerances.PARALLEL:
                return axis
            break
    return default_t1(normal[None])[0]


def _slides_along_normal(chain: Chain, actuation: Actuation) -> bool:
    if any(j.kind == "revolute" and j.multiplier != 0.0 for j in chain.joints):
        return False
    start, end = chain.finger2grasp(actuation.open), chain.finger2grasp(actuation.closed)
    moved = end[:3, 3] - start[:3, 3]
    length = float(np.linalg.norm(moved))
    return length > 0.0 and float(np.linalg.norm(np.cross(moved / length, start[:3, 2]))) < \
        tolerances.PARALLEL and float(moved @ start[:3, 2]) > 0.0

