"""Write the bundled franka-panda gripper's finger mesh from the Franka hand's URDF: a
reproducible build, numpy + trimesh only (package data, softgrasp_cli/data/franka/).

    python meshes/grippers/make_franka.py [FRANKA_HAND_DIR]

FRANKA_HAND_DIR holds franka_hand.urdf, meshes/hand_collision.stl and LICENSE (default:
meshes/grippers/franka_hand/, the hand's description as published, with its
attribution). Each finger link's four collision
boxes (screw mount, carriage sledge, diagonal finger, rubber tip) become one triangle soup
in the finger frame of docs/CONVENTIONS.md ("Gripper frame"): origin at the centre of the
rubber tip's inner face (the pad, 17.5 x 18.5 mm), +z its outward normal (the pressing
direction), +x the pad's 17.5 mm side (the hand's x), +y its 18.5 mm side (the hand's z,
the approach). Both fingers give the same mesh in that frame (checked), so one file serves
both. It is written as OBJ with every coordinate to 17 digits (float64), metres, so the
pad face is exact. The hand body's collision mesh and the licence are copied unchanged.
"""

from __future__ import annotations

import shutil
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import trimesh

ROOT = Path(__file__).resolve().parents[2]
OUT = ROOT / "softgrasp_cli" / "data" / "franka"
FINGERS = {"panda_leftfinger": -1.0, "panda_rightfinger": 1.0}  # sign of y of the pressing direction


def rpy_matrix(r: float, p: float, y: float) -> np.ndarray:
    """URDF roll-pitch-yaw: R = Rz(y) Ry(p) Rx(r)."""
    cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    return rz @ ry @ rx


def link_boxes(urdf: Path, link: str) -> list[trimesh.Trimesh]:
    """The link's collision boxes in its link frame, in URDF order."""
    node = next(n for n in ET.parse(urdf).getroot().iter("link") if n.get("name") == link)
    out = []
    for collision in node.iter("collision"):
        origin = collision.find("origin")
        xyz = np.array(origin.get("xyz").split(), float)
        rpy = np.array(origin.get("rpy").split(), float)
        size = np.array(collision.find("geometry/box").get("size").split(), float)
        box = trimesh.creation.box(extents=size)
        transform = np.eye(4)
        transform[:3, :3], transform[:3, 3] = rpy_matrix(*rpy), xyz
        box.apply_transform(transform)
        out.append(box)
    return out


def finger_mesh(urdf: Path, link: str, side: float) -> tuple[np.ndarray, np.ndarray]:
    """(vertices, faces) of a finger link in its finger frame."""
    boxes = link_boxes(urdf, link)
    tip = boxes[-1]  # the rubber tip, last in the URDF
    normal = np.array([0.0, side, 0.0])
    inner = tip.vertices[np.isclose(tip.vertices @ normal, np.max(tip.vertices @ normal))]
    assert len(inner) == 4, inner
    centre = inner.mean(axis=0)
    t1 = np.array([-side, 0.0, 0.0])  # the hand's x on the left finger, -x on the right
    t2 = np.cross(normal, t1)
    rot = np.column_stack([t1, t2, normal])  # finger frame axes in the link frame
    vertices = np.vstack([b.vertices for b in boxes])
    faces = np.vstack([b.faces + 8 * k for k, b in enumerate(boxes)])
    return (vertices - centre) @ rot, faces


def write_obj(path: Path, vertices, faces, comment: str) -> None:
    lines = [f"# {line}" for line in comment.splitlines()]
    lines += [f"v {x!r} {y!r} {z!r}" for x, y, z in vertices.tolist()]
    lines += [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in faces.tolist()]
    path.write_text("\n".join(lines) + "\n")


def main(source: Path) -> None:
    urdf = source / "franka_hand.urdf"
    meshes = [finger_mesh(urdf, link, side) for link, side in FINGERS.items()]
    (vl, fl), (vr, fr) = meshes
    # the same boxes, their corners listed in another order
    corners = [np.unique(np.round(v, 12).reshape(-1, 8, 3)[k], axis=0) for v in (vl, vr) for k in range(4)]
    assert all(np.array_equal(a, b) for a, b in zip(corners[:4], corners[4:])), "fingers differ"
    OUT.mkdir(parents=True, exist_ok=True)
    write_obj(OUT / "finger.obj", vl, fl,
              "Franka hand finger (panda_leftfinger's four collision boxes of franka_description),\n"
              "in the finger frame: origin at the rubber tip's inner face centre, +z its normal, m.\n"
              "Made by meshes/grippers/make_franka.py; Apache-2.0, see LICENSE and NOTICE.md.")
    shutil.copyfile(source / "meshes" / "hand_collision.stl", OUT / "hand_collision.stl")
    shutil.copyfile(source / "LICENSE", OUT / "LICENSE")


if __name__ == "__main__":
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else ROOT / "meshes" / "grippers" / "franka_hand")
