"""Queries against a triangle mesh's bounding-volume hierarchies.

The only module that imports ``fcl``: distances and mesh-mesh collisions are FCL's; which
faces meet a box is asked of the array tree of ``contact.bvh`` (one compiled call, no
per-face Python object). A mesh is given as (n, 3) float vertices and (m, 3)
int faces (trimesh's form), in the object frame, metres (docs/CONVENTIONS.md, "Frames").
Boxes are given as a centre (3,), a rotation (3, 3) whose columns are the box axes in the
mesh frame, and half extents (3,); results are face indices of the mesh, (k,) int, sorted
and unique.
"""

from __future__ import annotations

import numpy as np

from . import bvh

try:
    import fcl
except ImportError as exc:  # pragma: no cover - a declared dependency
    raise ImportError("softgrasp needs python-fcl: pip install python-fcl") from exc


#: Direction of the inside test's ray: unit, along no axis, diagonal or simple ratio.
_RAY = np.array([0.5773502691896258, 0.5773502691896258, 0.5773502691896258]) + np.array([0.0123, -0.0271, 0.0059])
_RAY = _RAY / np.linalg.norm(_RAY)


def _ray_basis() -> np.ndarray:
    """A right-handed rotation whose first column is ``_RAY``: the axes of a ray's box."""
    basis = np.linalg.qr(np.column_stack([_RAY, [0.0, 0.0, 1.0], [0.0, 1.0, 0.0]]))[0]
    basis[:, 0] *= np.sign(basis[:, 0] @ _RAY)
    if np.linalg.det(basis) < 0:
        basis[:, 2] *= -1.0
    return np.ascontiguousarray(basis)


_RAY_BASIS = _ray_basis()


class MeshBVH:
    """A triangle mesh's FCL BVH and array tree (``contact.bvh``), built once and queried by
    every candidate.

    Parameters
    ----------
    vertices : (n, 3) float
    faces : (m, 3) int
    """

    __slots__ = ("_model", "_object", "n_faces", "_triangles", "_reach", "_tree")

    def __init__(self, vertices, faces):
        vertices = np.ascontiguousarray(vertices, dtype=np.float64)
        faces = np.ascontiguousarray(faces, dtype=np.int32)
        model = fcl.BVHModel()
        model.beginModel(len(vertices), len(faces))
        model.addSubModel(vertices, faces)
        model.endModel()
        self._model = model
        self._object = fcl.CollisionObject(model, fcl.Transform())
        self.n_faces = len(faces)
        self._triangles = vertices[faces]
        lo, hi = vertices.min(axis=0), vertices.max(axis=0)
        self._reach = (lo, hi)
        self._tree = bvh.build(vertices, faces)

    def faces_in_box(self, center, rotation, half_extents) -> np.ndarray:
        """Faces that intersect a solid box (touching or inside it).

        Returns
        -------
        faces : (k,) int
            Sorted face indices.
        """
        return bvh.faces_in_box(self._tree, center, rotation, half_extents)

    def distance_to_box(self, center, rotation, half_extents) -> float:
        """Euclidean distance (m) from the mesh surface to a solid box; 0 when they meet."""
        box = fcl.CollisionObject(
            fcl.Box(*(2.0 * np.asarray(half_extents, dtype=np.float64))),
            fcl.Transform(np.asarray(rotation, dtype=np.float64), np.asarray(center, dtype=np.float64)),
        )
        result = fcl.DistanceResult()
        distance = fcl.distance(self._object, box, fcl.DistanceRequest(enable_nearest_points=False), result)
        return max(float(distance), 0.0)

    def distance_to(self, other: "MeshBVH", other2self) -> float:
        """Euclidean distance (m) between the surfaces of this mesh and another placed by a
        (4, 4) transform into this mesh's frame; 0 when they meet."""
        other2self = np.asarray(other2self, dtype=np.float64)
        placed = fcl.CollisionObject(other._model, fcl.Transform(other2self[:3, :3], other2self[:3, 3]))
        result = fcl.DistanceResult()
        distance = fcl.distance(self._object, placed, fcl.DistanceRequest(enable_nearest_points=False), result)
        return max(float(distance), 0.0)

    def contains(self, point) -> bool:
        """Whether a point lies inside a closed mesh, by the parity of ray crossings."""
        return bool(len(self.ray_faces(point)) % 2)

    def ray_faces(self, point) -> np.ndarray:
        """Faces crossed by a ray from ``point``, (k,) int.

        The ray leaves along a fixed direction of no symmetry, so that it meets edges and
        vertices of ordinary meshes with probability zero.
        """
        point = np.asarray(point, dtype=np.float64)
        lo, hi = self._reach
        if np.any(point < lo) or np.any(point > hi):
            return np.zeros(0, dtype=np.int64)
        length = float(np.linalg.norm(hi - lo)) * 1.01 + 1e-9
        faces = self.faces_in_box(point + _RAY * length / 2.0, _RAY_BASIS, [length / 2.0, 1e-9, 1e-9])
        tri = self._triangles[faces]
        e1, e2 = tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]
        p = np.cross(_RAY, e2)
        det = np.einsum("ij,ij->i", e1, p)
        with np.errstate(divide="ignore", invalid="ignore"):
            inv = 1.0 / det
            s = point - tri[:, 0]
            u = np.einsum("ij,ij->i", s, p) * inv
            q = np.cross(s, e1)
            v = (q @ _RAY) * inv
            t = np.einsum("ij,ij->i", e2, q) * inv
        hits = (det != 0) & (u >= 0) & (v >= 0) & (u + v <= 1) & (t > 0)
        return faces[hits]

    def collides_with(self, other: "MeshBVH", other2self) -> bool:
        """Whether another closed mesh, placed by a (4, 4) transform into this mesh's frame,
        intersects it or lies wholly inside it."""
        other2self = np.asarray(other2self, dtype=np.float64)
        placed = fcl.CollisionObject(other._model, fcl.Transform(other2self[:3, :3], other2self[:3, 3]))
        request = fcl.CollisionRequest(num_max_contacts=1, enable_contact=False)
        if fcl.collide(self._object, placed, request, fcl.CollisionResult()) > 0:
            return True
        # no surfaces cross: one wholly inside the other, or apart
        corner = other2self[:3, :3] @ other._triangles[0, 0] + other2self[:3, 3]
        mine = other2self[:3, :3].T @ (self._triangles[0, 0] - other2self[:3, 3])
        return self.contains(corner) or other.contains(mine)
