"""FCL queries against a triangle mesh's bounding-volume hierarchy.

The only module that imports ``fcl``. Boxes are given as a centre (3,), a rotation (3, 3)
whose columns are the box axes in the mesh frame, and half extents (3,); results are face
indices of the mesh, (k,) int, sorted and unique.
"""

from __future__ import annotations

import numpy as np

try:
    import fcl
except ImportError as exc:  # pragma: no cover - a declared dependency
    raise ImportError("softgrasp needs python-fcl: pip install python-fcl") from exc


class MeshBVH:
    """An FCL BVH of a triangle mesh, built once and queried by every candidate.

    Parameters
    ----------
    vertices : (n, 3) float
    faces : (m, 3) int
    """

    __slots__ = ("_model", "_object", "n_faces")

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

    def faces_in_box(self, center, rotation, half_extents) -> np.ndarray:
        """Faces that intersect a solid box (touching or inside it).

        Returns
        -------
        faces : (k,) int
            Sorted face indices.
        """
        box = fcl.CollisionObject(
            fcl.Box(*(2.0 * np.asarray(half_extents, dtype=np.float64))),
            fcl.Transform(np.asarray(rotation, dtype=np.float64), np.asarray(center, dtype=np.float64)),
        )
        # every intersected triangle is one contact; capping at the face count loses none
        request = fcl.CollisionRequest(num_max_contacts=max(self.n_faces, 1), enable_contact=False)
        result = fcl.CollisionResult()
        fcl.collide(self._object, box, request, result)
        return np.unique(np.fromiter((c.b1 for c in result.contacts), dtype=np.int64, count=len(result.contacts)))

    def distance_to_box(self, center, rotation, half_extents) -> float:
        """Euclidean distance (m) from the mesh surface to a solid box; 0 when they meet."""
        box = fcl.CollisionObject(
            fcl.Box(*(2.0 * np.asarray(half_extents, dtype=np.float64))),
            fcl.Transform(np.asarray(rotation, dtype=np.float64), np.asarray(center, dtype=np.float64)),
        )
        result = fcl.DistanceResult()
        distance = fcl.distance(self._object, box, fcl.DistanceRequest(enable_nearest_points=False), result)
        return max(float(distance), 0.0)

    def collides_with(self, other: "MeshBVH", other2self) -> bool:
        """Whether another mesh, placed by a (4, 4) transform into this mesh's frame, intersects it."""
        other2self = np.asarray(other2self, dtype=np.float64)
        placed = fcl.CollisionObject(other._model, fcl.Transform(other2self[:3, :3], other2self[:3, 3]))
        request = fcl.CollisionRequest(num_max_contacts=1, enable_contact=False)
        return fcl.collide(self._object, placed, request, fcl.CollisionResult()) > 0
