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
#: Bounding-box diagonals (m) and mass densities (kg/m^3) of graspable objects: outside
#: them a unit is likely wrong (a factor of 10 to 1000 in size, 10^3 to 10^9 in density).
#: Densities span expanded foam (about 15) to tungsten (19,300).
PLAUSIBLE_SIZE = (0.005, 2.0)
PLAUSIBLE_DENSITY = (10.0, 25_000.0)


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


def load_mesh(path, units: str = "m", scale: float = 1.0) -> PreparedMesh:
    """Load a mesh file (STL, OBJ, PLY, OFF, GLB, ...) and prepare it.

    Parameters
    ----------
    path : str or Path
    units : {'m', 'cm', 'mm'}
        Units the file's coordinates are in.
    scale : float
        Factor the mesh is multiplied by after ``units`` (a data set's object scale), > 0.

    Raises
    ------
    MeshError
        Unreadable, empty or non-finite meshes, and unknown units.
    """
    path = Path(path)
    if units not in UNITS:
        raise MeshError(path, f"units must be one of {sorted(UNITS)}, got {units!r}")
    if not (np.isfinite(scale) and scale > 0.0):
        raise MeshError(path, f"scale must be a finite number > 0, got {scale!r}")
    special = checks.special_file(path)  # before any open: a named pipe would block it
    if special is not None:
        raise MeshError(path, f"is {special}, not a mesh file")
    if path.is_dir():
        raise MeshError(path, "is a folder, not a mesh file")
    if not path.is_file():
        raise MeshError(path, "no such file")
    if path.suffix.lower() == ".stl":
        fault = _stl_fault(path)
        if fault is not None:
            raise MeshError(path, f"cannot read mesh: {fault}")
    if path.suffix.lower() in _TEXT_FORMATS and _has_nul(path):
        raise MeshError(path, f"cannot read mesh: not a valid {_format(path)} file: its bytes are not "
                              f"text, where {_format(path)} is read as text")
    try:
        # materials and textures are not needed, and would need optional image packages; a
        # non-finite vertex is refused below, not warned about by the STL reader's normals
        with np.errstate(invalid="ignore", over="ignore", divide="ignore"):
            loaded = trimesh.load(path, force="mesh", process=False, skip_materials=True)
    except ImportError as exc:
        if exc.name == _TEXT_GUESSER:
            why = f"not a valid {_format(path)} file: its bytes are not text, where {_format(path)} is read as text"
        else:
            why = f"not a valid mesh file, or one that needs an optional package ({exc})"
        raise MeshError(path, f"cannot read mesh: {why}") from exc
    except Exception as exc:  # trimesh raises many types for bad files
        raise MeshError(path, f"cannot read mesh: {exc}") from exc
    if not isinstance(loaded, trimesh.Trimesh):
        raise MeshError(path, "file holds no triangle mesh")
    if len(loaded.faces) == 0 and path.suffix.lower() == ".stl":
        raise MeshError(path, "cannot read mesh: an ASCII STL with no complete 'facet ... endfacet' triangle (truncated?)")
    scaled = trimesh.Trimesh(np.asarray(loaded.vertices) * (UNITS[units] * scale), loaded.faces, process=False)
    return prepare_mesh(scaled, name=str(path))


#: trimesh's fallback for text that is not UTF-8; absent, the import fails on binary bytes
#: given to a text reader.
_TEXT_GUESSER = "charset_normalizer"
#: Formats that trimesh reads as text only; a NUL byte in one is binary data, whatever an
#: installed charset guesser would make of it.
_TEXT_FORMATS = (".xyz", ".obj", ".off")
#: Binary STL: an 80-byte header, a uint32 triangle count, then 50 bytes per triangle.
_STL_HEADER, _STL_TRIANGLE = 84, 50


def _has_nul(path, size: int = 1 << 16) -> bool:
    with open(path, "rb") as f:
        return b"\0" in f.read(size)


def _format(path) -> str:
    return path.suffix.lstrip(".").upper() or "mesh"


def _stl_fault(path) -> str | None:
    """Why a .stl file is neither a binary nor an ASCII STL, or None when it may be one.

    A binary STL's size follows from its triangle count; an ASCII STL begins with
    ``solid``. Anything else (an OBJ renamed, a truncated download) is said as such, not
    read as an STL with no triangles.
    """
    size = path.stat().st_size
    with open(path, "rb") as f:
        head = f.read(_STL_HEADER)
    count = int.from_bytes(head[80:84], "little") if size >= _STL_HEADER else 0
    expected = _STL_HEADER + _STL_TRIANGLE * count
    if size == expected:
        return None
    if _is_text(head):
        if head.lstrip().lower().startswith(b"solid"):
            return None
        return "not an STL file: text, but not an ASCII STL (one begins with 'solid'): another format named .stl?"
    if size < _STL_HEADER:
        return f"not an STL file: {size} bytes, shorter than a binary STL's {_STL_HEADER}-byte header"
    return (f"not an STL file: binary, but a binary STL of {count} triangles would be {expected} "
            f"bytes, not {size} (truncated, or another format)")


def _is_text(head: bytes) -> bool:
    try:
        text = head.decode("utf-8")
    except UnicodeDecodeError:  # also a character cut by the read: the size check then speaks
        return False
    return all(c.isprintable() or c.isspace() for c in text)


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
    lo, hi = vertices.min(axis=0), vertices.max(axis=0)
    center = (lo + hi) / 2.0
    # tetrahedra to the box centre, not to the origin: their volumes stay the size of the
    # mesh's, which sum without cancellation however far the mesh lies from the origin
    local = vertices - center
    cross, signed = _crosses(local, faces)
    doubled = np.linalg.norm(cross, axis=1)
    normals = cross / doubled[:, None]
    areas = doubled / 2.0

    warnings = []
    watertight = bool(half.n_border == 0 and len(half.extra) == 0 and adjacency.half_edges(faces).consistent.all())
    volume = float(signed.sum() / 6.0)
    if watertight and volume > 0.0:
        tri = local[faces]
        com = center + ((tri.sum(axis=1) / 4.0) * signed[:, None]).sum(axis=0) / (6.0 * volume)
    else:
        volume = float("nan")
        com = center + (local[faces].mean(axis=1) * areas[:, None]).sum(axis=0) / areas.sum()
        warnings.append("mesh is not watertight: centre of mass taken as the area-weighted surface centroid")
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
        center=checks.readonly(center),
        radius=float(np.linalg.norm(hi - lo) / 2.0),
        warnings=tuple(warnings),
    )


def implausible(mesh: PreparedMesh, mass: float) -> tuple:
    """Warnings when the object's size or mass density is not a graspable object's.

    The size is the bounding-box diagonal (``PLAUSIBLE_SIZE``); the density ``mass /
    volume`` is judged for watertight meshes only (``PLAUSIBLE_DENSITY``). Each message
    names the likely unit mistake.
    """
    out = []
    size = 2.0 * mesh.radius
    small, large = PLAUSIBLE_SIZE
    if size > large:
        out.append(f"the object is {size:.3g} m across (bounding-box diagonal), large for a grasped "
                   f"object: is the mesh in mm or cm but read as m (object.units)?")
    elif size < small:
        out.append(f"the object is {size:.3g} m across (bounding-box diagonal), small for a grasped "
                   f"object: is the mesh in m but read as mm or cm (object.units)?")
    if mesh.watertight:
        density = mass / mesh.volume
        low, high = PLAUSIBLE_DENSITY
        if density < low:
            out.append(f"mass / mesh volume is {density:.3g} kg/m^3, lighter than any solid: is the "
                       f"mesh in mm or cm but read as m (object.units), or the mass not in kg?")
        elif density > high:
            out.append(f"mass / mesh volume is {density:.3g} kg/m^3, denser than any solid: is the "
                       f"mass in g but read as kg (object.mass), or the mesh in m but read as mm or cm?")
    return tuple(out)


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

