"""A grasp as a trimesh scene (``softgrasp render -o grasp.glb`` or ``.ply``): the object with
its faces coloured as the pictures colour them, each pad as a thin plate, the worst gravity
direction as an arrow through the centre of mass."""

from __future__ import annotations

import numpy as np
import trimesh

from . import layers

#: RGBA of each kind of object face (``layers.OBJECT``, ``CLUSTER``, ``CONTACT``), and of the
#: pads and the gravity arrow.
FACE_RGBA = np.array([[184, 184, 191, 255], [255, 217, 0, 255], [255, 0, 0, 255]], dtype=np.uint8)
PAD_RGBA = (26, 51, 204, 255)
GRAVITY_RGBA = (0, 115, 0, 255)

#: Thickness of a pad's plate behind its first-touch plane, in pad radii.
PAD_THICKNESS = 0.05


def grasp_scene(contact) -> trimesh.Scene:
    """The scene: geometry ``object``, ``pad 1`` ... and ``gravity`` (when known)."""
    mesh = contact.scene.mesh
    kinds = layers.face_kinds(len(mesh.faces), contact.fingers)
    scene = trimesh.Scene()
    # three vertices of its own per face: glTF colours vertices, and each face keeps its colour
    obj = trimesh.Trimesh(mesh.vertices[mesh.faces].reshape(-1, 3), np.arange(3 * len(mesh.faces)).reshape(-1, 3),
                          process=False, vertex_colors=np.repeat(FACE_RGBA[kinds], 3, axis=0))
    scene.add_geometry(obj, geom_name="object")
    for k, finger in enumerate(contact.fingers, start=1):
        plate = _pad_plate(finger.patch)
        if plate is not None:
            scene.add_geometry(plate, geom_name=f"pad {k}")
    worst = contact.record.worst_gravity
    if worst is not None:
        scene.add_geometry(_arrow(contact.scene.center_of_mass, np.asarray(worst, float), 0.6 * mesh.radius),
                           geom_name="gravity")
    return scene


def export(contact, path, file_type: str) -> bytes:
    """The scene as ``glb`` or ``ply`` bytes (a PLY holds one mesh: the parts concatenated)."""
    scene = grasp_scene(contact)
    if file_type == "ply":
        return trimesh.util.concatenate(list(scene.dump())).export(file_type="ply")
    return scene.export(file_type="glb")


def _pad_plate(patch):
    """The pad's flat area as a plate from its first-touch plane back towards the finger."""
    if not patch.in_contact or patch.pad is None:
        return None
    n, t1, t2 = patch.frame
    z = patch.touch - n @ patch.origin
    thick = PAD_THICKNESS * layers.pad_radius(patch)
    parts = []
    for piece in patch.pad.pieces:
        k = len(piece)
        ring = patch.origin + np.outer(piece[:, 0], t1) + np.outer(piece[:, 1], t2) + z * n
        vertices = np.vstack([ring, ring - thick * n])
        # the fan of each convex face, the sides as quads; the front faces the object (+n)
        front = [(0, j + 1, j) for j in range(1, k - 1)]
        back = [(k, k + j, k + j + 1) for j in range(1, k - 1)]
        sides = [f for j in range(k) for f in ((j, (j + 1) % k, k + (j + 1) % k), (j, k + (j + 1) % k, k + j))]
        plate = trimesh.Trimesh(vertices, np.array(front + back + sides), process=False)
        plate.fix_normals()
        parts.append(plate)
    plate = trimesh.util.concatenate(parts)
    plate.visual.face_colors = PAD_RGBA
    return plate


def _arrow(center, direction, length: float):
    """An arrow of ``length`` (m) along unit ``direction``, its middle at ``center``."""
    shaft_r, head_r, head_l = 0.02 * length, 0.06 * length, 0.2 * length
    shaft = trimesh.creation.cylinder(radius=shaft_r, height=length - head_l, sections=16)
    shaft.apply_translation((0.0, 0.0, (length - head_l) / 2.0))
    head = trimesh.creation.cone(radius=head_r, height=head_l, sections=16)
    head.apply_translation((0.0, 0.0, length - head_l))
    arrow = trimesh.util.concatenate([shaft, head])
    arrow.apply_translation((0.0, 0.0, -length / 2.0))
    arrow.apply_transform(trimesh.geometry.align_vectors((0.0, 0.0, 1.0), direction))
    arrow.apply_translation(center)
    arrow.visual.face_colors = GRAVITY_RGBA
    return arrow
