"""Mesh preparation (mesh.py) and the FCL queries on its BVH (collision.py).

Expected values come from closed forms (boxes, tetrahedra), scipy's convex hull (icosphere
area and volume), brute-force oracles written here (triangle-box separating axes, parity of
|p| < R) and invariance (file format, units, flipped faces).
"""

from __future__ import annotations

import csv
import dataclasses
import math
import re
from pathlib import Path

import numpy as np
import pytest
import trimesh
from scipy.spatial import ConvexHull
from scipy.spatial.transform import Rotation

from softgrasp_cli.contact.mesh import UNITS, MeshError, PreparedMesh, load_mesh, prepare_mesh

OBJECTS = Path(__file__).resolve().parents[1] / "meshes" / "objects"
FORMATS = ["stl", "obj", "ply", "off", "glb"]

# dyadic sizes and offsets: exact in the float32 that STL, PLY and GLB store
EXTENTS = np.array([0.125, 0.25, 0.5])
OFFSET = np.array([1.5, -2.25, 0.75])


# --------------------------------------------------------------------------
# helpers
# --------------------------------------------------------------------------


def offset_box(extents=EXTENTS, offset=OFFSET) -> trimesh.Trimesh:
    box = trimesh.creation.box(extents=extents)
    box.apply_translation(offset)
    return box


def export(mesh: trimesh.Trimesh, path: Path) -> Path:
    if path.suffix == ".glb":
        trimesh.Scene(mesh).export(path)
    else:
        mesh.export(path)
    return path


def raw(vertices, faces) -> trimesh.Trimesh:
    return trimesh.Trimesh(np.asarray(vertices, dtype=np.float64), np.asarray(faces), process=False)


def outward_fraction(pm: PreparedMesh, center) -> float:
    """Share of faces whose normal points away from ``center`` (a star-shaped body)."""
    centroids = pm.vertices[pm.faces].mean(axis=1)
    return float(np.mean(np.einsum("ij,ij->i", pm.face_normals, centroids - np.asarray(center)) > 0.0))


def directed_edges_once_each_way(faces) -> bool:
    edges = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    forward = {tuple(e) for e in edges.tolist()}
    return len(forward) == len(edges) and all((b, a) in forward for a, b in forward)


def box_face_rectangles(extents, offset):
    """(normal axis, sign, area, centre) of each of a box's six rectangles."""
    half = np.asarray(extents) / 2
    out = []
    for axis in range(3):
        others = [k for k in range(3) if k != axis]
        area = float(np.prod(np.asarray(extents)[others]))
        for sign in (-1.0, 1.0):
            centre = np.array(offset, dtype=np.float64)
            centre[axis] += sign * half[axis]
            out.append((axis, sign, area, centre))
    return out


@pytest.fixture(scope="module")
def sphere():
    return trimesh.creation.icosphere(subdivisions=3, radius=0.05)


# --------------------------------------------------------------------------
# formats and units
# --------------------------------------------------------------------------


@pytest.mark.parametrize("fmt", FORMATS)
def test_box_from_every_format_has_closed_form_properties(tmp_path, fmt):
    pm = load_mesh(export(offset_box(), tmp_path / f"box.{fmt}"))
    a, b, c = EXTENTS
    assert pm.name == str(tmp_path / f"box.{fmt}")
    assert pm.faces.shape == (12, 3) and pm.vertices.shape == (8, 3)
    assert pm.watertight
    assert pm.warnings == ()
    assert pm.face_areas.sum() == pytest.approx(2 * (a * b + b * c + c * a), rel=1e-14)
    assert pm.volume == pytest.approx(a * b * c, rel=1e-13)
    np.testing.assert_allclose(pm.center_of_mass, OFFSET, rtol=0, atol=1e-13)
    np.testing.assert_allclose(pm.center, OFFSET, rtol=0, atol=0)
    assert pm.radius == pytest.approx(np.linalg.norm(EXTENTS) / 2, rel=1e-15)
    assert outward_fraction(pm, OFFSET) == 1.0
    np.testing.assert_allclose(np.linalg.norm(pm.face_normals, axis=1), 1.0, rtol=1e-15)


def test_icosphere_is_the_same_from_every_format(tmp_path, sphere):
    hull = ConvexHull(sphere.vertices)  # independent area and volume of the polyhedron
    results = {fmt: load_mesh(export(sphere, tmp_path / f"s.{fmt}")) for fmt in FORMATS}
    for fmt, pm in results.items():
        assert len(pm.faces) == len(sphere.faces), fmt
        assert len(pm.vertices) == len(sphere.vertices), fmt
        assert pm.watertight, fmt
        # float32 (STL, PLY, GLB) and 8 printed digits (OBJ, OFF) of 0.05 m coordinates
        assert pm.face_areas.sum() == pytest.approx(hull.area, rel=2e-6), fmt
        assert pm.volume == pytest.approx(hull.volume, rel=2e-6), fmt
        np.testing.assert_allclose(pm.center_of_mass, 0.0, atol=1e-8)
        assert outward_fraction(pm, [0, 0, 0]) == 1.0, fmt


def test_glb_scene_transform_is_applied(tmp_path):
    box = trimesh.creation.box(extents=EXTENTS)
    transform = np.eye(4)
    transform[:3, :3] = Rotation.from_euler("z", 90, degrees=True).as_matrix()
    transform[:3, 3] = OFFSET
    scene = trimesh.Scene()
    scene.add_geometry(box, transform=transform)
    path = tmp_path / "placed.glb"
    scene.export(path)
    pm = load_mesh(path)
    np.testing.assert_allclose(pm.center_of_mass, OFFSET, atol=1e-6)
    # a quarter turn about z swaps the x and y extents
    np.testing.assert_allclose(np.ptp(pm.vertices, axis=0), EXTENTS[[1, 0, 2]], atol=1e-6)


@pytest.mark.parametrize("units", sorted(UNITS))
def test_units_scale_the_mesh(tmp_path, units):
    path = export(offset_box(), tmp_path / "box.obj")
    metres = load_mesh(path)
    scaled = load_mesh(path, units=units)
    k = {"m": 1.0, "cm": 1e-2, "mm": 1e-3}[units]
    assert UNITS[units] == k
    np.testing.assert_allclose(scaled.vertices, metres.vertices * k, rtol=1e-15, atol=0)
    assert scaled.volume == pytest.approx(metres.volume * k**3, rel=1e-13)
    assert scaled.face_areas.sum() == pytest.approx(metres.face_areas.sum() * k**2, rel=1e-14)
    np.testing.assert_allclose(scaled.center_of_mass, OFFSET * k, rtol=1e-13)
    np.testing.assert_allclose(scaled.face_normals, metres.face_normals, atol=1e-15)


def test_mm_file_is_metres_times_1e_3(tmp_path):
    box_mm = offset_box(extents=EXTENTS * 1000, offset=OFFSET * 1000)
    pm = load_mesh(export(box_mm, tmp_path / "box_mm.stl"), units="mm")
    assert pm.volume == pytest.approx(np.prod(EXTENTS), rel=1e-12)  # 1e9 mm^3 -> 1e-9
    np.testing.assert_allclose(pm.center_of_mass, OFFSET, rtol=1e-12)


# --------------------------------------------------------------------------
# cleaning: merging, degenerate faces, winding
# --------------------------------------------------------------------------


def test_triangle_soup_is_welded(sphere):
    soup = np.asarray(sphere.vertices)[sphere.faces]
    pm = prepare_mesh(raw(soup.reshape(-1, 3), np.arange(soup.size // 3).reshape(-1, 3)))
    assert len(pm.vertices) == len(sphere.vertices)
    assert len(pm.faces) == len(sphere.faces)
    assert pm.watertight
    indptr, _ = pm.adjacency
    assert np.all(np.diff(indptr) == 3)
    assert pm.volume == pytest.approx(ConvexHull(sphere.vertices).volume, rel=1e-12)


def test_soup_with_noise_below_the_merge_tolerance_is_welded():
    box = offset_box()
    soup = np.asarray(box.vertices)[box.faces]
    noisy = soup + np.random.default_rng(5).uniform(-5e-11, 5e-11, soup.shape)
    pm = prepare_mesh(raw(noisy.reshape(-1, 3), np.arange(36).reshape(-1, 3)))
    assert len(pm.vertices) == 8
    assert pm.watertight
    assert pm.volume == pytest.approx(np.prod(EXTENTS), rel=1e-8)


@pytest.mark.xfail(
    strict=True,
    reason="known limitation: trimesh merges by rounding to a 1e-8 m grid, so copies 2e-11 m apart"
    " on both sides of a rounding step stay apart",
)
def test_copies_closer_than_merge_tolerance_across_a_rounding_step_are_welded():
    box = trimesh.creation.box(extents=[0.1, 0.1, 0.1])
    soup = np.asarray(box.vertices)[box.faces] + (0.05 + 0.5e-8)  # corners at 0.5e-8 and 0.1 + 0.5e-8
    soup[::2] += 2e-11
    pm = prepare_mesh(raw(soup.reshape(-1, 3), np.arange(36).reshape(-1, 3)))
    assert len(pm.vertices) == 8
    assert pm.watertight


TET_OBJ_VERTICES = ["v 0 0 0", "v 1 0 0", "v 0 1 0", "v 0 0 1"]
TET_OBJ_FACES = [(1, 3, 2), (1, 2, 4), (1, 4, 3), (2, 3, 4)]


def check_unit_tetrahedron(pm):
    assert len(pm.vertices) == 4 and len(pm.faces) == 4
    assert pm.watertight
    assert pm.volume == pytest.approx(1 / 6, rel=1e-14)
    np.testing.assert_allclose(pm.center_of_mass, [0.25, 0.25, 0.25], atol=1e-15)


def test_obj_with_normal_seams_is_welded(tmp_path):
    # a tetrahedron with one normal per face: loaders split corners by normal
    text = TET_OBJ_VERTICES + ["vn 0 0 -1", "vn 0 -1 0", "vn -1 0 0", "vn 1 1 1"]
    text += ["f " + " ".join(f"{v}//{k + 1}" for v in f) for k, f in enumerate(TET_OBJ_FACES)]
    path = tmp_path / "tet.obj"
    path.write_text("\n".join(text) + "\n")
    check_unit_tetrahedron(load_mesh(path))


def test_obj_with_uv_seams_is_welded(tmp_path):
    text = TET_OBJ_VERTICES + [f"vt {u} {v}" for u, v in [(0, 0), (1, 0), (0, 1), (1, 1)] * 3]
    text += ["f " + " ".join(f"{v}/{3 * k + j + 1}" for j, v in enumerate(f)) for k, f in enumerate(TET_OBJ_FACES)]
    path = tmp_path / "tet_uv.obj"
    path.write_text("\n".join(text) + "\n")
    check_unit_tetrahedron(load_mesh(path))


def test_zero_area_faces_are_dropped():
    box = offset_box()
    v = np.asarray(box.vertices)
    f = np.asarray(box.faces)
    a, b = f[0, 0], f[0, 1]
    midpoint = (v[a] + v[b]) / 2  # exactly on the edge: a needle of zero area
    vertices = np.vstack([v, midpoint])
    faces = np.vstack([f, [[a, a, b]], [[a, b, 8]], [[b, 3, 3]]])
    pm = prepare_mesh(raw(vertices, faces))
    assert len(pm.faces) == 12
    assert len(pm.vertices) == 8  # the needle's own vertex is unused afterwards
    assert pm.watertight
    assert np.all(pm.face_areas > 0)
    assert pm.volume == pytest.approx(np.prod(EXTENTS), rel=1e-13)


@pytest.mark.parametrize("seed", [0, 1])
def test_randomly_flipped_faces_become_outward(sphere, seed):
    rng = np.random.default_rng(seed)
    faces = np.array(sphere.faces)
    flip = rng.random(len(faces)) < 0.5
    faces[flip] = faces[flip][:, ::-1]
    pm = prepare_mesh(raw(sphere.vertices, faces))
    assert pm.watertight
    assert directed_edges_once_each_way(pm.faces)
    assert pm.volume == pytest.approx(ConvexHull(sphere.vertices).volume, rel=1e-12)
    assert outward_fraction(pm, [0, 0, 0]) == 1.0
    centroids = pm.vertices[pm.faces].mean(axis=1)
    np.testing.assert_allclose(pm.face_normals, centroids / np.linalg.norm(centroids, axis=1)[:, None], atol=0.1)


def test_inside_out_mesh_is_turned_outward(sphere):
    pm = prepare_mesh(raw(sphere.vertices, np.array(sphere.faces)[:, ::-1]))
    assert pm.volume == pytest.approx(ConvexHull(sphere.vertices).volume, rel=1e-12)
    assert outward_fraction(pm, [0, 0, 0]) == 1.0
    box = prepare_mesh(raw(offset_box().vertices, np.array(offset_box().faces)[:, ::-1]))
    assert box.volume == pytest.approx(np.prod(EXTENTS), rel=1e-13)
    assert outward_fraction(box, OFFSET) == 1.0


def test_each_component_is_turned_outward_and_centre_of_mass_is_the_weighted_centroid():
    big = offset_box()
    small_extents, small_offset = np.array([0.25, 0.25, 0.125]), np.array([-3.0, 1.0, 0.5])
    small = offset_box(small_extents, small_offset)
    vertices = np.vstack([big.vertices, small.vertices])
    # the small box inside out, the big one with a few faces flipped
    faces_big = np.array(big.faces)
    faces_big[[1, 4, 7]] = faces_big[[1, 4, 7]][:, ::-1]
    faces = np.vstack([faces_big, np.array(small.faces)[:, ::-1] + 8])
    pm = prepare_mesh(raw(vertices, faces))
    v_big, v_small = np.prod(EXTENTS), np.prod(small_extents)
    assert pm.watertight
    assert pm.volume == pytest.approx(v_big + v_small, rel=1e-13)
    np.testing.assert_allclose(pm.center_of_mass, (v_big * OFFSET + v_small * small_offset) / (v_big + v_small), atol=1e-13)
    assert outward_fraction(prepare_mesh(raw(vertices[:8], faces[:12])), OFFSET) == 1.0
    centroids = pm.vertices[pm.faces].mean(axis=1)
    owner = np.where(np.linalg.norm(centroids - OFFSET, axis=1) < 1.0, 0, 1)
    centres = np.array([OFFSET, small_offset])[owner]
    assert np.all(np.einsum("ij,ij->i", pm.face_normals, centroids - centres) > 0)


def test_centre_of_mass_of_a_random_tetrahedron():
    rng = np.random.default_rng(9)
    corners = rng.uniform(-1, 1, (4, 3)) + [0.3, -0.2, 0.9]
    pm = prepare_mesh(raw(corners, [[0, 1, 2], [0, 1, 3], [0, 2, 3], [1, 2, 3]]))  # winding arbitrary
    assert pm.watertight
    volume = abs(np.linalg.det(corners[1:] - corners[0])) / 6
    assert pm.volume == pytest.approx(volume, rel=1e-12)
    np.testing.assert_allclose(pm.center_of_mass, corners.mean(axis=0), atol=1e-13)
    assert outward_fraction(pm, corners.mean(axis=0)) == 1.0


def test_hollow_box_keeps_its_cavity():
    outer, inner = offset_box(), offset_box(EXTENTS / 2)
    vertices = np.vstack([outer.vertices, inner.vertices])
    faces = np.vstack([outer.faces, np.array(inner.faces)[:, ::-1] + 8])  # cavity wound inward
    pm = prepare_mesh(raw(vertices, faces))
    assert pm.volume == pytest.approx(np.prod(EXTENTS) * (1 - 1 / 8), rel=1e-13)


def open_box(offset):
    box = offset_box(offset=offset)
    keep = ~(np.asarray(box.face_normals)[:, 2] > 0.5)  # drop the +z rectangle
    return raw(box.vertices, np.asarray(box.faces)[keep])


def test_open_mesh_is_not_watertight_and_uses_the_area_weighted_centroid():
    offset = np.array([0.1, -0.2, 0.0])
    pm = prepare_mesh(open_box(offset))
    assert not pm.watertight
    assert math.isnan(pm.volume)
    assert len(pm.warnings) == 1 and "not watertight" in pm.warnings[0]
    rects = [r for r in box_face_rectangles(EXTENTS, offset) if not (r[0] == 2 and r[1] > 0)]
    areas = np.array([r[2] for r in rects])
    expected = sum(r[2] * r[3] for r in rects) / areas.sum()
    assert pm.face_areas.sum() == pytest.approx(areas.sum(), rel=1e-14)
    np.testing.assert_allclose(pm.center_of_mass, expected, atol=1e-14)
    assert outward_fraction(pm, offset) == 1.0


def test_open_mesh_orientation_does_not_depend_on_the_origin():
    offset = np.array([0.0, 0.0, 2.0])
    pm = prepare_mesh(open_box(offset))
    assert outward_fraction(pm, offset) == 1.0


def test_lone_triangle_loads_as_an_open_mesh(tmp_path):
    path = tmp_path / "lone.obj"
    path.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    pm = load_mesh(path)
    assert not pm.watertight
    assert pm.face_areas.sum() == pytest.approx(0.5, rel=1e-15)
    np.testing.assert_allclose(pm.center_of_mass, [1 / 3, 1 / 3, 0], atol=1e-15)


# --------------------------------------------------------------------------
# errors and immutability
# --------------------------------------------------------------------------


def assert_mesh_error(excinfo, path, why_pattern):
    err = excinfo.value
    assert isinstance(err, ValueError)
    assert err.source == str(path)
    assert str(path) in str(err)
    assert re.search(why_pattern, err.why)


def test_missing_file(tmp_path):
    path = tmp_path / "nowhere" / "missing.stl"
    with pytest.raises(MeshError, match=r"missing\.stl: no such file") as excinfo:
        load_mesh(path)
    assert_mesh_error(excinfo, path, "no such file")
    with pytest.raises(MeshError, match="is a folder, not a mesh file"):
        load_mesh(tmp_path)


@pytest.mark.parametrize(
    "name,content",
    [
        ("truncated.stl", offset_box().export(file_type="stl")[:-20]),
        ("garbage.ply", b"not a ply at all\n\x00\x01\x02"),
        ("garbage.off", b"OFF\n3 1 0\n1 2\n"),
    ],
)
def test_unreadable_file(tmp_path, name, content):
    path = tmp_path / name
    path.write_bytes(content)
    with pytest.raises(MeshError, match=rf"{name.replace('.', '[.]')}: cannot read mesh") as excinfo:
        load_mesh(path)
    assert_mesh_error(excinfo, path, "cannot read mesh")


@pytest.mark.parametrize(
    "name,text",
    [
        ("empty.obj", ""),
        ("only_vertices.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\n"),
        ("words.obj", "hello world\n"),
    ],
)
def test_empty_mesh(tmp_path, name, text):
    path = tmp_path / name
    path.write_text(text)
    with pytest.raises(MeshError, match=rf"{name.replace('.', '[.]')}: mesh is empty") as excinfo:
        load_mesh(path)
    assert_mesh_error(excinfo, path, "empty")


@pytest.mark.parametrize("bad", ["nan", "inf", "-inf"])
def test_non_finite_vertex(tmp_path, bad):
    path = tmp_path / f"bad_{bad}.obj"
    path.write_text(f"v 0 0 0\nv 1 0 0\nv 0 {bad} 0\nv 0 0 1\nf 1 3 2\nf 1 2 4\nf 1 4 3\nf 2 3 4\n")
    with pytest.raises(MeshError, match=r"bad_.*\.obj: 1 vertices are not finite") as excinfo:
        load_mesh(path)
    assert_mesh_error(excinfo, path, "not finite")


def test_bad_units(tmp_path):
    path = export(offset_box(), tmp_path / "box.stl")
    with pytest.raises(MeshError, match=r"box\.stl: units must be one of \['cm', 'm', 'mm'\], got 'inch'"):
        load_mesh(path, units="inch")
    with pytest.raises(MeshError, match="units must be one of"):
        load_mesh(path, units="MM")


def test_prepare_mesh_errors_name_the_source():
    with pytest.raises(MeshError, match=r"^<memory>: mesh is empty$"):
        prepare_mesh(raw(np.zeros((0, 3)), np.zeros((0, 3), dtype=int)))
    with pytest.raises(MeshError, match=r"^part\.stl: 2 vertices are not finite$"):
        prepare_mesh(raw([[0, 0, 0], [np.nan, 0, 0], [0, np.inf, 0]], [[0, 1, 2]]), name="part.stl")
    with pytest.raises(MeshError, match="faces index missing vertices"):
        prepare_mesh(raw([[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 1, 5]]))
    with pytest.raises(MeshError, match="no face of non-zero area"):
        prepare_mesh(raw([[0, 0, 0], [1, 0, 0], [2, 0, 0]], [[0, 1, 2], [0, 0, 1]]))


def test_arrays_are_read_only_and_the_record_frozen(sphere):
    pm = prepare_mesh(sphere)
    arrays = {
        "vertices": pm.vertices,
        "faces": pm.faces,
        "face_normals": pm.face_normals,
        "face_areas": pm.face_areas,
        "center_of_mass": pm.center_of_mass,
        "center": pm.center,
        "indptr": pm.adjacency[0],
        "indices": pm.adjacency[1],
    }
    for name, array in arrays.items():
        assert not array.flags.writeable, name
        with pytest.raises(ValueError, match="read-only"):
            array[0] = 0
    assert pm.vertices.dtype == np.float64 and pm.faces.dtype == np.int64
    with pytest.raises(dataclasses.FrozenInstanceError):
        pm.volume = 1.0
    # preparing does not modify the caller's mesh
    assert np.array_equal(sphere.faces, trimesh.creation.icosphere(subdivisions=3).faces)


# --------------------------------------------------------------------------
# the real meshes of meshes/objects
# --------------------------------------------------------------------------


def manifest_rows():
    with open(OBJECTS / "MANIFEST.tsv", newline="") as fh:
        return list(csv.DictReader(fh, delimiter="\t"))


@pytest.mark.parametrize("row", manifest_rows(), ids=lambda r: r["file"])
def test_real_meshes_match_their_manifest(row):
    pm = load_mesh(OBJECTS / row["file"])
    assert pm.watertight == (row["watertight"] == "True")
    assert pm.warnings == ()
    assert len(pm.faces) == int(row["faces"])
    assert len(pm.vertices) == int(row["vertices"])
    # printed to 0.1 cm^3
    assert abs(pm.volume * 1e6 - float(row["volume_cm3"])) <= 0.05 + 1e-9
    extents = [float(x) for x in row["extents_m"].split("x")]
    np.testing.assert_allclose(np.ptp(pm.vertices, axis=0), extents, atol=0.5e-4 + 1e-12)
    assert outward_fraction(pm, pm.center_of_mass) > 0.5
    lo, hi = pm.vertices.min(axis=0), pm.vertices.max(axis=0)
    assert np.all(pm.center_of_mass > lo) and np.all(pm.center_of_mass < hi)


# --------------------------------------------------------------------------
# collision.py: FCL queries against brute force
# --------------------------------------------------------------------------


def sat_gap(triangles, center, rotation, half):
    """Largest separating gap between each triangle and a box over the 13 SAT axes.

    Positive: separated by at least that much; negative: they overlap.
    """
    m = len(triangles)
    edges = [triangles[:, 1] - triangles[:, 0], triangles[:, 2] - triangles[:, 1], triangles[:, 0] - triangles[:, 2]]
    axes = [np.broadcast_to(rotation[:, k], (m, 3)) for k in range(3)]
    axes.append(np.cross(edges[0], edges[1]))
    axes += [np.cross(rotation[:, k], e) for k in range(3) for e in edges]
    best = np.full(m, -np.inf)
    for axis in axes:
        length = np.linalg.norm(axis, axis=1)
        ok = length > 1e-14
        unit = axis / np.where(ok, length, 1.0)[:, None]
        proj = np.einsum("mvk,mk->mv", triangles, unit)
        c = unit @ np.asarray(center)
        r = np.abs(unit @ rotation) @ np.asarray(half)
        gap = np.maximum(proj.min(axis=1) - (c + r), (c - r) - proj.max(axis=1))
        best = np.where(ok, np.maximum(best, gap), best)
    return best


@pytest.fixture(scope="module")
def prepared_sphere():
    return prepare_mesh(trimesh.creation.icosphere(subdivisions=3, radius=0.05))


@pytest.fixture(scope="module")
def prepared_box():
    return prepare_mesh(trimesh.creation.box(extents=[0.1, 0.2, 0.3]))


@pytest.mark.parametrize("which", ["prepared_sphere", "prepared_box"])
def test_faces_in_box_matches_separating_axes(request, which):
    pm = request.getfixturevalue(which)
    triangles = pm.vertices[pm.faces]
    rng = np.random.default_rng(17)
    checked = 0
    for _ in range(120):
        rotation = Rotation.random(random_state=int(rng.integers(1 << 31))).as_matrix()
        center = rng.uniform(-0.12, 0.12, 3)
        half = rng.uniform(0.002, 0.05, 3)
        got = pm.bvh.faces_in_box(center, rotation, half)
        assert got.dtype.kind == "i" and np.all(np.diff(got) > 0)
        gap = sat_gap(triangles, center, rotation, half)
        clear = np.abs(gap) > 1e-9
        hit = np.zeros(len(triangles), bool)
        hit[got] = True
        assert np.array_equal(hit[clear], gap[clear] < 0)
        checked += int(clear.sum())
    assert checked > 0


def test_faces_in_box_axis_aligned_cases(prepared_box):
    pm = prepared_box
    top = np.flatnonzero(pm.face_normals[:, 2] > 0.5)
    half = [0.01, 0.01, 0.005]
    # pressed into the top face, and resting exactly on it: touching counts
    for sink in (1e-3, 1e-9, 0.0):
        got = pm.bvh.faces_in_box([0.01, 0.02, 0.155 - sink], np.eye(3), half)
        assert np.array_equal(got, top), sink
    assert len(pm.bvh.faces_in_box([0.01, 0.02, 0.155 + 1e-9], np.eye(3), half)) == 0
    assert len(pm.bvh.faces_in_box([0.0, 0.0, 0.0], np.eye(3), half)) == 0  # inside the solid
    assert len(pm.bvh.faces_in_box([0.0, 0.0, 0.0], np.eye(3), [1.0, 1.0, 1.0])) == 12  # around it


def test_distance_to_box_from_a_box_is_the_gap(prepared_box):
    rng = np.random.default_rng(3)
    bounds = np.array([0.05, 0.1, 0.15])
    for _ in range(30):
        center = rng.uniform(-0.4, 0.4, 3)
        half = rng.uniform(0.005, 0.05, 3)
        gap = np.maximum(np.abs(center) - bounds - half, 0.0)
        if not gap.any():
            continue
        assert prepared_box.bvh.distance_to_box(center, np.eye(3), half) == pytest.approx(np.linalg.norm(gap), rel=1e-9, abs=1e-12)
    assert prepared_box.bvh.distance_to_box([0.05, 0, 0], np.eye(3), [0.01, 0.01, 0.01]) == 0.0


def test_distance_to_box_from_a_sphere_is_bracketed(prepared_sphere):
    pm, radius = prepared_sphere, 0.05
    # the mesh lies between its inscribed sphere and the true sphere
    inradius = float(np.min(np.einsum("ij,ij->i", pm.face_normals, pm.vertices[pm.faces[:, 0]])))
    assert 0.99 * radius < inradius < radius
    rng = np.random.default_rng(4)
    for _ in range(20):
        rotation = Rotation.random(random_state=int(rng.integers(1 << 31))).as_matrix()
        half = rng.uniform(0.002, 0.02, 3)
        direction = rng.normal(size=3)
        center = direction / np.linalg.norm(direction) * rng.uniform(0.08, 0.2)
        local = rotation.T @ (-center)  # sphere centre in the box frame
        to_box = float(np.linalg.norm(local - np.clip(local, -half, half)))
        got = pm.bvh.distance_to_box(center, rotation, half)
        assert to_box - radius - 1e-9 <= got <= to_box - inradius + 1e-9


def test_contains_against_the_radius(prepared_sphere):
    pm, radius = prepared_sphere, 0.05
    rng = np.random.default_rng(8)
    points = rng.uniform(-1.3 * radius, 1.3 * radius, (400, 3))
    r = np.linalg.norm(points, axis=1)
    sure = (r < 0.98 * radius) | (r > radius)
    got = np.array([pm.bvh.contains(p) for p in points[sure]])
    assert np.array_equal(got, r[sure] < 0.98 * radius)
    assert got.any() and not got.all()
    assert pm.bvh.contains([0.0, 0.0, 0.0])
    assert not pm.bvh.contains([0.0, 0.0, 2.0])


def test_contains_two_disjoint_boxes():
    a, b = offset_box(offset=[0, 0, 0]), offset_box(offset=[1.0, 0, 0])
    pm = prepare_mesh(raw(np.vstack([a.vertices, b.vertices]), np.vstack([a.faces, np.asarray(b.faces) + 8])))
    half = EXTENTS / 2
    rng = np.random.default_rng(12)
    for centre in ([0, 0, 0], [1.0, 0, 0]):
        inside = centre + rng.uniform(-0.95, 0.95, (50, 3)) * half
        assert all(pm.bvh.contains(p) for p in inside)
    # between them, along the ray's way out of the first box
    assert not pm.bvh.contains([0.5, 0.0, 0.0])
    assert not pm.bvh.contains([0.5, 0.1, 0.2])
    # exactly on the planes of symmetry and on vertex coordinates
    assert pm.bvh.contains([0.0, 0.0, 0.0]) and pm.bvh.contains([1.0, 0.0, 0.0])
    assert not pm.bvh.contains([-0.1, 0.0, 0.0])


def at(translation, rotation=np.eye(3)):
    transform = np.eye(4)
    transform[:3, :3] = rotation
    transform[:3, 3] = translation
    return transform


def test_collides_with_two_boxes():
    big = prepare_mesh(trimesh.creation.box(extents=[0.2, 0.2, 0.2]))
    small = prepare_mesh(trimesh.creation.box(extents=[0.02, 0.02, 0.02]))
    turn = Rotation.from_euler("xyz", [30, 40, 50], degrees=True).as_matrix()
    assert big.bvh.collides_with(small.bvh, at([0.1, 0.0, 0.0]))  # straddling a face
    assert big.bvh.collides_with(small.bvh, at([0.105, 0.105, 0.0], turn))  # over an edge
    assert not big.bvh.collides_with(small.bvh, at([0.2, 0.0, 0.0]))  # apart
    assert not big.bvh.collides_with(small.bvh, at([0.112, 0.112, 0.112]))  # near a corner, apart
    assert big.bvh.collides_with(small.bvh, at([0.01, 0.02, 0.03], turn))  # wholly inside


def test_collides_with_when_this_mesh_is_inside_the_other():
    big = prepare_mesh(trimesh.creation.box(extents=[0.2, 0.2, 0.2]))
    small = prepare_mesh(trimesh.creation.box(extents=[0.02, 0.02, 0.02]))
    assert small.bvh.collides_with(big.bvh, at([0.01, 0.02, 0.03]))
