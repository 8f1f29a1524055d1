"""Mesh preparation: everything that depends only on a mesh, built once per mesh.

A ``PreparedMesh`` holds float64 (n, 3) vertices and int64 (m, 3) faces in metres with
consistent, outward winding, their face normals and areas, the half-edge face adjacency,
the FCL BVH and the mass properties. Its arrays are read-only.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import trimesh

from . import graph, tolerances
from .collision import MeshBVH

#: Scale of each accepted ``units`` value to metres.
UNITS = {"m": 1.0, "cm": 0.01, "mm": 0.001}


class MeshError(ValueError):
    """A mesh that cannot be used, with the file it came from."""

    def __init__(self, source, why: str):
        self.source = str(source)
        self.why = why
        super().__init__(f"{source}: {why}")


@dataclass(frozen=True, slots=True, eq=False)
class PreparedMesh:
    """A mesh ready for every candidate of a batch.

    Attributes
    ----------
    name : str
        Where it came from (a path or ``<memory>``).
    vertices : (n, 3) float
        Metres.
    faces : (m, 3) int
        Counter-clockwise seen from outside.
    face_normals : (m, 3) float
        Outward unit normals.
    face_areas : (m,) float
        m^2.
    adjacency : tuple of (m + 1,) int and (k,) int
        CSR face neighbours (``graph.face_adjacency_csr``).
    bvh : MeshBVH
    watertight : bool
    volume : float
        m^3; NaN when the mesh is not watertight.
    center_of_mass : (3,) float
        Volume centroid when watertight, else the area-weighted surface centroid.
    center : (3,) float
        Centre of the axis-aligned bounding box.
    radius : float
        Half the bounding box diagonal: every vertex lies within it of ``center``.
    warnings : tuple of str
    """

    name: str
    vertices: np.ndarray
    faces: np.ndarray
    face_normals: np.ndarray
    face_areas: np.ndarray
    adjacency: tuple
    bvh: MeshBVH
    watertight: bool
    volume: float
    center_of_mass: np.ndarray
    center: np.ndarray
    radius: float
    warnings: tuple


def load_mesh(path, units: str = "m") -> PreparedMesh:
    """Load a mesh file (STL, OBJ, PLY, OFF, GLB, ...) and prepare it.

    Parameters
    ----------
    path : str or Path
    units : {'m', 'cm', 'mm'}
        Units the file's coordinates are in.

    Raises
    ------
    MeshError
        Unreadable, empty or non-finite meshes, and unknown units.
    """
    path = Path(path)
    if units not in UNITS:
        raise MeshError(path, f"units must be one of {sorted(UNITS)}, got {units!r}")
    if not path.is_file():
        raise MeshError(path, "no such file")
    try:
        loaded = trimesh.load(path, force="mesh", process=False)
    except Exception as exc:  # trimesh raises many types for bad files
        raise MeshError(path, f"cannot read mesh: {exc}") from exc
    if not isinstance(loaded, trimesh.Trimesh):
        raise MeshError(path, "file holds no triangle mesh")
    scaled = trimesh.Trimesh(np.asarray(loaded.vertices) * UNITS[units], loaded.faces, process=False)
    return prepare_mesh(scaled, name=str(path))


def prepare_mesh(mesh: trimesh.Trimesh, name: str = "<memory>") -> PreparedMesh:
    """Clean a triangle mesh and build its adjacency, BVH and mass properties.

    Duplicate vertices are merged, zero-area faces dropped and the winding made consistent
    and outward (per connected component, by the sign of its enclosed volume).

    Raises
    ------
    MeshError
        Empty or non-finite meshes.
    """
    vertices = np.asarray(mesh.vertices, dtype=np.float64)
    faces = np.asarray(mesh.faces, dtype=np.int64)
    if len(faces) == 0 or len(vertices) == 0:
        raise MeshError(name, "mesh is empty")
    if not np.all(np.isfinite(vertices)):
        raise MeshError(name, f"{int(np.sum(~np.isfinite(vertices).all(axis=1)))} vertices are not finite")
    if faces.min() < 0 or faces.max() >= len(vertices):
        raise MeshError(name, "faces index missing vertices")

    tm = trimesh.Trimesh(vertices, faces, process=False)
    tm.merge_vertices(merge_tex=True, merge_norm=True)
    tm.update_faces(tm.area_faces > 0.0)
    tm.remove_unreferenced_vertices()
    if len(tm.faces) == 0:
        raise MeshError(name, "mesh has no face of non-zero area")

    half = graph.half_edges(tm.faces)
    adjacency = graph.face_adjacency_csr(half, len(tm.faces))
    faces = graph.consistent_winding(tm.faces, half)
    faces = _outward(tm.vertices, faces, adjacency)
    tm = trimesh.Trimesh(tm.vertices, faces, process=False)

    warnings = []
    watertight = bool(half.n_border == 0 and len(half.extra) == 0 and tm.is_watertight)
    if watertight and tm.volume > 0:
        volume = float(tm.volume)
        com = np.asarray(tm.center_mass, dtype=np.float64)
    else:
        volume = float("nan")
        com = np.asarray(tm.triangles_center.T @ tm.area_faces / tm.area.sum())
        warnings.append("mesh is not watertight: centre of mass taken as the area-weighted surface centroid")
    lo, hi = tm.bounds
    return PreparedMesh(
        name=name,
        vertices=_frozen(tm.vertices),
        faces=_frozen(faces),
        face_normals=_frozen(tm.face_normals),
        face_areas=_frozen(tm.area_faces),
        adjacency=(_frozen(adjacency[0]), _frozen(adjacency[1])),
        bvh=MeshBVH(tm.vertices, faces),
        watertight=watertight,
        volume=volume,
        center_of_mass=_frozen(com),
        center=_frozen((lo + hi) / 2.0),
        radius=float(np.linalg.norm(hi - lo) / 2.0),
        warnings=tuple(warnings),
    )


def _outward(vertices, faces, adjacency) -> np.ndarray:
    """Flip each connected component whose signed enclosed volume is negative."""
    labels = graph.regions(*adjacency, np.arange(len(faces)))
    tri = vertices[faces]
    # signed volume of each face's tetrahedron with the component's centroid
    counts = np.bincount(labels)
    centroid = np.stack([np.bincount(labels, tri[:, :, k].mean(axis=1)) for k in range(3)], axis=1) / counts[:, None]
    rel = tri - centroid[labels][:, None, :]
    signed = np.einsum("ij,ij->i", rel[:, 0], np.cross(rel[:, 1], rel[:, 2]))
    flip = np.bincount(labels, signed) < 0
    faces = faces.copy()
    faces[flip[labels]] = faces[flip[labels]][:, ::-1]
    return faces


def _frozen(array) -> np.ndarray:
    array = np.array(array)
    array.flags.writeable = False
    return array
