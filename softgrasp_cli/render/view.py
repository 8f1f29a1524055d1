"""Orthographic cameras and what they see of a mesh: pure numpy, no plotting library.

A camera looks along ``direction`` (unit, from the eye into the scene); a point ``X``
projects to ``(u, v) = ((X - center) . right, (X - center) . up)`` in metres, at depth
``(X - center) . direction`` (larger is farther).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True, slots=True)
class Camera:
    """An orthographic camera.

    Attributes
    ----------
    center : (3,) float
        The point at the middle of the view, m.
    direction : (3,) float
        Unit viewing direction.
    up : (3,) float
        Unit, perpendicular to ``direction``: up in the picture.
    half_width : float
        Half the extent shown on each side of ``center``, m.
    """

    center: np.ndarray
    direction: np.ndarray
    up: np.ndarray
    half_width: float

    @property
    def right(self) -> np.ndarray:
        return np.cross(self.direction, self.up)

    def project(self, points) -> np.ndarray:
        """(..., 3) points -> (..., 2) picture coordinates ``(u, v)``, m."""
        d = np.asarray(points, float) - self.center
        return np.stack([d @ self.right, d @ self.up], axis=-1)

    def depth(self, points) -> np.ndarray:
        return (np.asarray(points, float) - self.center) @ self.direction


def look_along(direction, center, half_width: float, up_hint=(0.0, 0.0, 1.0)) -> Camera:
    """A camera along ``direction`` with ``up_hint`` (else the object's y axis) as near up as it goes."""
    d = np.asarray(direction, float)
    d = d / np.linalg.norm(d)
    for hint in (up_hint, (0.0, 1.0, 0.0)):
        up = np.asarray(hint, float) - d * (d @ hint)
        if np.linalg.norm(up) > 1e-3:
            break
    return Camera(np.asarray(center, float), d, up / np.linalg.norm(up), float(half_width))


def shade(normals, camera: Camera, ambient: float = 0.45) -> np.ndarray:
    """Lambert brightness of faces lit from the camera: 1 facing it (either side), ``ambient`` edge-on."""
    return ambient + (1.0 - ambient) * np.clip(np.abs(normals @ camera.direction), 0.0, 1.0)


def cluster_vertices(vertices, faces, cell: float):
    """A coarser mesh of the same surface: vertices snapped to cubes of side ``cell`` (m)
    merged into their mean, faces that collapse dropped (vertex clustering).

    Returns
    -------
    vertices : (n', 3) float
    faces : (m', 3) int
    """
    keys = np.floor(vertices / cell).astype(np.int64)
    _, which = np.unique(keys, axis=0, return_inverse=True)
    which = which.ravel()
    n = which.max() + 1
    merged = np.stack([np.bincount(which, vertices[:, k], n) for k in range(3)], axis=1)
    merged /= np.bincount(which, minlength=n)[:, None]
    new = which[faces]
    keep = (new[:, 0] != new[:, 1]) & (new[:, 1] != new[:, 2]) & (new[:, 0] != new[:, 2])
    new = new[keep]
    # one copy of faces that collapsed onto the same three vertices
    _, first = np.unique(np.sort(new, axis=1), axis=0, return_index=True)
    return merged, new[np.sort(first)]


def face_normals(vertices, faces) -> np.ndarray:
    n = np.cross(vertices[faces[:, 1]] - vertices[faces[:, 0]], vertices[faces[:, 2]] - vertices[faces[:, 0]])
    length = np.linalg.norm(n, axis=1, keepdims=True)
    return n / np.where(length > 0.0, length, 1.0)
