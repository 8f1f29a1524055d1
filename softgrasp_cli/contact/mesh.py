"""Mesh preparation: everything that depends only on a mesh, built once per mesh.

A ``PreparedMesh`` holds float64 (n, 3) vertices and int64 (m, 3) faces (trimesh's form) in
metres, in the object frame, wound counter-clockwise seen from outside so that face normals
point out of the object (docs/CONVENTIONS.md, "Units" and "Signs"); with them their face
normals and areas, the half-edge face adjacency (``adjacency``), the FCL BVH
(``collision``) and the mass properties. Its arrays are read-only.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import trimesh

from .. import checks
from . import adjacency
from ..errors import MeshError
from .collision import MeshBVH

#: Scale of each accepted ``units`` value to metres.
UNITS = {"m": 1.0, "cm": 0.01, "mm": 0.001}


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
        CSR face neighbours (``adjacency.face_adjacency_csr``).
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
        # materials and textures are not needed, and would need optional image packages
        loaded = trimesh.load(path, force="mesh", process=False, skip_materials=True)
    except ImportError as exc:
        raise MeshError(path, f"cannot read mesh: not a valid mesh file, or one that needs an optional package ({exc})") from exc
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
    # owned copies (trimesh may share the caller's arrays): the record freezes them
    vertices, faces = np.array(tm.vertices, dtype=np.float64), np.array(tm.faces, dtype=np.int64)
    faces = faces[_doubled_areas(vertices, faces) > 0.0]
    if len(faces) == 0:
        raise MeshError(name, "mesh has no face of non-zero area")
    used = np.zeros(len(vertices), dtype=bool)
    used[faces] = True
    if not used.all():
        remap = np.cumsum(used) - 1
        vertices, faces = vertices[used], remap[faces]

    half = adjacency.half_edges(faces)
    neighbours = adjacency.face_adjacency_csr(half, len(faces))
    labels = adjacency.components(*neighbours)
    faces = adjacency.consistent_winding(faces, half)
    bvh = MeshBVH(vertices, faces)
    flip = _inward(vertices, faces, labels, bvh)
    if flip.any():
        faces = faces.copy()
        faces[flip] = faces[flip][:, ::-1]
    cross, signed = _crosses(vertices, faces)
    doubled = np.linalg.norm(cross, axis=1)
    normals = cross / doubled[:, None]
    areas = doubled / 2.0

    warnings = []
    watertight = bool(half.n_border == 0 and len(half.extra) == 0 and adjacency.half_edges(faces).consistent.all())
    volume = float(signed.sum() / 6.0)
    if watertight and volume > 0.0:
        tri = vertices[faces]
        com = ((tri.sum(axis=1) / 4.0) * signed[:, None]).sum(axis=0) / (6.0 * volume)
    else:
        volume = float("nan")
        com = (vertices[faces].mean(axis=1) * areas[:, None]).sum(axis=0) / areas.sum()
        warnings.append("mesh is not watertight: centre of mass taken as the area-weighted surface centroid")
    lo, hi = vertices.min(axis=0), vertices.max(axis=0)
    return PreparedMesh(
        name=name,
        vertices=checks.readonly(vertices),
        faces=checks.readonly(faces),
        face_normals=checks.readonly(normals),
        face_areas=checks.readonly(areas),
        adjacency=(checks.readonly(neighbours[0]), checks.readonly(neighbours[1])),
        bvh=bvh,
        watertight=watertight,
        volume=volume,
        center_of_mass=checks.readonly(com),
        center=checks.readonly((lo + hi) / 2.0),
        radius=float(np.linalg.norm(hi - lo) / 2.0),
        warnings=tuple(warnings),
    )


def _inward(vertices, faces, labels, bvh) -> np.ndarray:
    """Faces to flip so that every shell faces out of the material, (m,) bool.

    A shell is turned to enclose positive volume, measured about its own centroid so that
    an open shell (a scan with holes) does not depend on where the origin is; then a shell
    lying inside an odd number of others is a cavity and is turned inward.
    """
    n_shells = int(labels.max()) + 1
    counts = np.bincount(labels, minlength=n_shells)
    centroid = np.stack([np.bincount(labels, vertices[faces[:, 0], k], n_shells) for k in range(3)], axis=1)
    centroid /= counts[:, None]
    ref = centroid[labels]
    a, b, c = vertices[faces[:, 0]] - ref, vertices[faces[:, 1]] - ref, vertices[faces[:, 2]] - ref
    signed = np.bincount(labels, np.einsum("ij,ij->i", a, np.cross(b, c)), n_shells)
    flip_shell = signed < 0.0
    if n_shells > 1:
        first_face = np.unique(labels, return_index=True)[1]
        for shell, face in enumerate(first_face):
            crossed = bvh.ray_faces(vertices[faces[face, 0]] + 1e-9 * (centroid[shell] - vertices[faces[face, 0]]))
            if np.count_nonzero(labels[crossed] != shell) % 2:
                flip_shell[shell] = not flip_shell[shell]
    return flip_shell[labels]


def _doubled_areas(vertices, faces) -> np.ndarray:
    return np.linalg.norm(_crosses(vertices, faces)[0], axis=1)


def _crosses(vertices, faces):
    """Edge cross products (m, 3) and six times each face's signed tetra volume (m,)."""
    a, b, c = vertices[faces[:, 0]], vertices[faces[:, 1]], vertices[faces[:, 2]]
    cross = np.cross(b - a, c - a)
    return cross, np.einsum("ij,ij->i", a, np.cross(b, c))

