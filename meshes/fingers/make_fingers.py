"""Write the finger link meshes the bundled grippers use: a reproducible build, numpy +
trimesh only. They are package data (softgrasp_cli/data/fingers/), next to the grippers.

    python meshes/fingers/make_fingers.py        # rewrites softgrasp_cli/data/fingers/*.stl

All files are binary STL in MILLIMETRES (every vertex coordinate used here is a multiple of
1/4 mm or an exact float32 of a circle point, so the flat pad face is exact in float32; a
gripper file that uses them says ``units: mm``).

Link frames (each mesh is written in its own link frame):

- flat_pad_finger.stl, round_tip_finger.stl: origin at the centre of the flat pad face,
  +z the pad face's outward normal = the finger's pressing direction n (from the finger
  into the object); the pad face is the plane z = 0 and the body lies in z <= 0. For the
  flat finger, +x is the pad's width (22 mm, t1) and +y its length (45 mm, t2 = n x t1 =
  z x x = y), so (x, y, z) = (t1, t2, n).
- palm.stl: origin at the centre of the palm's front face (the face the fingers stand
  on), +z its outward normal (the approach direction), the palm lies in z <= 0.

Faces are wound counter-clockwise seen from outside (outward normals); every mesh is
closed (watertight) and consistently wound; the script checks both.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import trimesh

OUT = Path(__file__).resolve().parents[2] / "softgrasp_cli" / "data" / "fingers"

# Flat-pad finger (mm).
BLOCK = (22.0, 45.0, 12.0)     # width (x), length (y), thickness (z)
FLAT = (18.0, 40.0)            # flat pad face, x by y
CHAMFER_DEPTH = 2.0            # the chamfer ring runs from z = 0 to z = -2
SIDE_STEPS = 4                 # vertices per side of the rectangular rings

# Round-tip finger (mm).
TIP_RADIUS = 8.0               # cylinder radius
TIP_FLAT_RADIUS = 6.0          # circumradius of the flat pad face (a regular polygon)
TIP_CHAMFER_DEPTH = 2.0        # 45-degree chamfer: r 6 -> 8 over z 0 -> -2
TIP_LENGTH = 25.0              # along -z
TIP_SEGMENTS = 64              # polygon sides of every ring

# Palm (mm): x by y by z; the fingers close along y.
PALM = (30.0, 120.0, 40.0)


def ring_solid(rings: list[np.ndarray]) -> trimesh.Trimesh:
    """Closed solid from stacked rings, top (largest z) first.

    Parameters
    ----------
    rings : list of (k, 3) float
        Rings of equal length k, each counter-clockwise seen from +z, each centred on the
        z axis; ring j and ring j+1 are joined by quads (i, i+1). The first and the last
        ring are closed by fans from their centre points.

    Returns
    -------
    trimesh.Trimesh
        Outward-wound triangles.
    """
    k = len(rings[0])
    verts = [np.array([0.0, 0.0, rings[0][0, 2]])]
    verts += list(rings)
    verts.append(np.array([0.0, 0.0, rings[-1][0, 2]]))
    v = np.vstack([np.atleast_2d(x) for x in verts])
    top, bottom = 0, len(v) - 1

    def ring(j):
        return 1 + j * k + np.arange(k)

    faces = []
    r0 = ring(0)
    faces += [[top, r0[i], r0[(i + 1) % k]] for i in range(k)]
    for j in range(len(rings) - 1):
        up, lo = ring(j), ring(j + 1)
        for i in range(k):
            i2 = (i + 1) % k
            faces.append([up[i], lo[i], lo[i2]])
            faces.append([up[i], lo[i2], up[i2]])
    rl = ring(len(rings) - 1)
    faces += [[bottom, rl[(i + 1) % k], rl[i]] for i in range(k)]
    return trimesh.Trimesh(v, np.array(faces), process=False)


def rectangle_ring(size_x: float, size_y: float, z: float, steps: int) -> np.ndarray:
    """(4*steps, 3) points on a centred rectangle at height z, CCW from +z, from (-x, -y)."""
    a, b = size_x / 2.0, size_y / 2.0
    corners = np.array([[-a, -b], [a, -b], [a, b], [-a, b]])
    s = np.arange(steps)[:, None] / steps
    pts = np.vstack([corners[i] + s * (corners[(i + 1) % 4] - corners[i]) for i in range(4)])
    return np.column_stack([pts, np.full(len(pts), z)])


def circle_ring(radius: float, z: float, segments: int) -> np.ndarray:
    """(segments, 3) vertices of a regular polygon of circumradius `radius` at height z."""
    angle = 2.0 * math.pi * np.arange(segments) / segments
    return np.column_stack([radius * np.cos(angle), radius * np.sin(angle),
                            np.full(segments, z)])


def flat_pad_finger() -> trimesh.Trimesh:
    """22 x 45 x 12 mm block, flat pad face 18 x 40 mm at z = 0, chamfered 2 mm deep."""
    w, l, t = BLOCK
    return ring_solid([
        rectangle_ring(FLAT[0], FLAT[1], 0.0, SIDE_STEPS),
        rectangle_ring(w, l, -CHAMFER_DEPTH, SIDE_STEPS),
        rectangle_ring(w, l, -t, SIDE_STEPS),
    ])


def round_tip_finger() -> trimesh.Trimesh:
    """Cylinder r = 8 mm, 25 mm long, flat pad face r = 6 mm at z = 0, 45-degree chamfer."""
    return ring_solid([
        circle_ring(TIP_FLAT_RADIUS, 0.0, TIP_SEGMENTS),
        circle_ring(TIP_RADIUS, -TIP_CHAMFER_DEPTH, TIP_SEGMENTS),
        circle_ring(TIP_RADIUS, -TIP_LENGTH, TIP_SEGMENTS),
    ])


def palm() -> trimesh.Trimesh:
    """30 x 120 x 40 mm box, front face centred on the origin, facing +z."""
    box = trimesh.creation.box(extents=PALM)
    box.apply_translation([0.0, 0.0, -PALM[2] / 2.0])
    return box


def check(mesh: trimesh.Trimesh, name: str) -> None:
    """Fail unless the mesh is closed, consistently and outward wound."""
    if not (mesh.is_watertight and mesh.is_winding_consistent and mesh.volume > 0.0):
        raise SystemExit(f"{name}: not a closed outward-wound solid")


def main() -> None:
    for name, make in (("flat_pad_finger.stl", flat_pad_finger),
                       ("round_tip_finger.stl", round_tip_finger),
                       ("palm.stl", palm)):
        mesh = make()
        # Round-trip through float32, as STL stores it, before checking.
        mesh = trimesh.Trimesh(mesh.vertices.astype(np.float32).astype(np.float64),
                               mesh.faces, process=False)
        check(mesh, name)
        path = OUT / name
        path.write_bytes(mesh.export(file_type="stl"))
        lo, hi = mesh.bounds
        print(f"{name}: {len(mesh.faces)} faces, bounds {lo.tolist()} .. {hi.tolist()} mm, "
              f"volume {mesh.volume:.4f} mm^3")


if __name__ == "__main__":
    main()
