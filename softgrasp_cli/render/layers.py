"""What a picture of a grasp is made of, in the object frame: the faces by kind, the contact
areas and pad outlines in 3-D, the object simplified away from the contacts. Pure numpy."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import view

#: Kinds of object faces, as the paper colours them (Figs. 6-9).
OBJECT, CLUSTER, CONTACT = 0, 1, 2

#: Meshes with more faces than this are drawn simplified away from the contacts.
FULL_FACES = 20_000

#: About this many faces are left of the part of a large mesh away from the contacts.
SIMPLIFIED_FACES = 12_000

#: Faces with a vertex within this many pad radii of a centre of pressure are drawn in full.
NEAR_PADS = 2.5


def face_kinds(n_faces: int, fingers) -> np.ndarray:
    """(m,) int8: ``CONTACT`` on every patch's faces, ``CLUSTER`` on the other cluster faces."""
    kinds = np.full(n_faces, OBJECT, dtype=np.int8)
    for finger in fingers:
        kinds[finger.cluster] = CLUSTER
    for finger in fingers:
        kinds[finger.patch.faces] = CONTACT
    return kinds


def contact_polygons(patch) -> tuple[list, np.ndarray]:
    """The contact area on the object surface: one (k, 3) polygon per piece (object frame,
    m), and the face each lies on."""
    if patch.pieces is None:
        return [], np.zeros(0, dtype=np.int64)
    p = patch.pieces
    n, t1, t2 = patch.frame
    top = patch.touch - n @ patch.origin + patch.depth  # u = top - z on the pressed surface
    out = []
    for poly, count, (a, b, c) in zip(p.polygons, p.counts, p.u):
        xy = poly[:count]
        z = top - (a + b * xy[:, 0] + c * xy[:, 1])
        out.append(patch.origin + np.outer(xy[:, 0], t1) + np.outer(xy[:, 1], t2) + np.outer(z, n))
    return out, p.faces


def pad_outlines(patch) -> list:
    """Each piece of the pad's outline, closed (k + 1, 3), in the first-touch plane (object
    frame, m); none without contact."""
    if not patch.in_contact or patch.pad is None:
        return []
    n, t1, t2 = patch.frame
    z = patch.touch - n @ patch.origin
    return [patch.origin + np.outer(q[:, 0], t1) + np.outer(q[:, 1], t2) + z * n
            for q in (np.vstack([piece, piece[:1]]) for piece in patch.pad.pieces)]


def pad_radius(patch) -> float:
    if patch.pad is None:
        return 0.0
    return float(max(np.linalg.norm(piece, axis=1).max() for piece in patch.pad.pieces))


@dataclass(frozen=True, slots=True)
class Surface:
    """The object as drawn: faces in full near the contacts, simplified elsewhere.

    Attributes
    ----------
    vertices : (n, 3) float
    faces : (m, 3) int
    normals : (m, 3) float
    kinds : (m,) int8
    source : (m,) int
        The object face each drawn face is (-1 for a simplified face).
    """

    vertices: np.ndarray
    faces: np.ndarray
    normals: np.ndarray
    kinds: np.ndarray
    source: np.ndarray


def surface(mesh, fingers) -> Surface:
    """The object as drawn (``FULL_FACES``, ``NEAR_PADS``, ``SIMPLIFIED_FACES``)."""
    kinds = face_kinds(len(mesh.faces), fingers)
    m = len(mesh.faces)
    if m <= FULL_FACES:
        return Surface(mesh.vertices, mesh.faces, mesh.face_normals, kinds, np.arange(m))
    near = kinds != OBJECT
    for finger in fingers:
        if finger.patch.in_contact:
            r = NEAR_PADS * max(pad_radius(finger.patch), 1e-9)
            close = np.linalg.norm(mesh.vertices - finger.patch.cop, axis=1) <= r
            near |= close[mesh.faces].any(axis=1)
    keep = np.flatnonzero(near)
    far = mesh.faces[~near]
    cell = np.sqrt(2.0 * mesh.face_areas[~near].sum() / SIMPLIFIED_FACES)
    fv, ff = view.cluster_vertices(mesh.vertices, far, cell) if len(far) and cell > 0 else (np.zeros((0, 3)), far[:0])
    n_full = len(mesh.vertices)
    vertices = np.vstack([mesh.vertices, fv])
    faces = np.vstack([mesh.faces[keep], ff + n_full])
    normals = np.vstack([mesh.face_normals[keep], view.face_normals(fv, ff)])
    return Surface(vertices, faces, normals, np.concatenate([kinds[keep], np.zeros(len(ff), np.int8)]),
                   np.concatenate([keep, np.full(len(ff), -1)]))
