"""Pad shapes: rectangle, circle, and the flat area clustered from a finger link mesh."""

from __future__ import annotations

import math
import pickle
from pathlib import Path

import numpy as np
import pytest
import trimesh
from scipy.spatial.transform import Rotation
from shapely.geometry import Polygon
from shapely.ops import unary_union

import softgrasp_cli
from softgrasp_cli.contact import pads
from softgrasp_cli.contact.pads import PadShape, circle, pad_from_link, rectangle
from softgrasp_cli.frames import pad_frame

FINGERS = Path(softgrasp_cli.__file__).parent / "data" / "fingers"   # the bundled finger meshes
MM = 1e-3


def load_mm(name: str) -> trimesh.Trimesh:
    mesh = trimesh.load(FINGERS / name, force="mesh")
    mesh.apply_scale(MM)
    return mesh


def shoelace(poly: np.ndarray) -> float:
    x, y = poly[:, 0], poly[:, 1]
    return 0.5 * float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))


def assert_convex_ccw(poly: np.ndarray) -> None:
    assert poly.ndim == 2 and poly.shape[1] == 2 and len(poly) >= 3
    e = np.roll(poly, -1, axis=0) - poly
    turn = e[:, 0] * np.roll(e[:, 1], -1) - e[:, 1] * np.roll(e[:, 0], -1)
    assert shoelace(poly) > 0.0
    assert np.all(turn > -1e-12 * float(np.max(np.abs(poly))) ** 2)


def assert_halfplanes(shape: PadShape) -> None:
    assert len(shape.halfplanes) == len(shape.pieces)
    for poly, h in zip(shape.pieces, shape.halfplanes):
        assert h.shape == (len(poly), 3)
        np.testing.assert_allclose(np.hypot(h[:, 0], h[:, 1]), 1.0, rtol=0, atol=1e-12)
        scale = float(np.max(np.abs(poly)))
        lhs = poly @ h[:, :2].T - h[:, 2]          # (vertex, plane)
        assert np.all(lhs <= 1e-12 * scale)
        # Each edge's line passes through its two end vertices.
        k = len(poly)
        for i in range(k):
            assert abs(lhs[i, i]) <= 1e-12 * scale
            assert abs(lhs[(i + 1) % k, i]) <= 1e-12 * scale
        centroid = poly.mean(axis=0)
        assert np.all(h[:, :2] @ centroid - h[:, 2] < -1e-6 * scale)


def same_cycle(a: np.ndarray, b: np.ndarray, atol: float) -> bool:
    """Same polygon up to the choice of the first vertex."""
    if a.shape != b.shape:
        return False
    return any(np.max(np.abs(np.roll(a, s, axis=0) - b)) <= atol for s in range(len(a)))


def prism(outline: np.ndarray, top_tris: np.ndarray, height: float) -> trimesh.Trimesh:
    """Closed extrusion of a CCW outline (k, 2) triangulated by `top_tris`, z in [0, height]."""
    k = len(outline)
    v = np.vstack([np.column_stack([outline, np.zeros(k)]),
                   np.column_stack([outline, np.full(k, height)])])
    faces = [t + k for t in top_tris] + [t[::-1] for t in top_tris]
    for i in range(k):
        j = (i + 1) % k
        faces += [[i, j, j + k], [i, j + k, i + k]]
    mesh = trimesh.Trimesh(v, np.array(faces), process=False)
    assert mesh.is_watertight and mesh.is_winding_consistent and mesh.volume > 0
    return mesh


# --------------------------------------------------------------------------- simple shapes


@pytest.mark.parametrize("size1, size2", [(0.02, 0.04), (0.001, 0.003), (0.05, 0.05)])
def test_rectangle(size1, size2):
    pad = rectangle(size1, size2)
    assert len(pad.pieces) == 1
    assert pad.area == pytest.approx(size1 * size2, rel=1e-15)
    np.testing.assert_allclose(pad.bounds, [[-size1 / 2, -size2 / 2], [size1 / 2, size2 / 2]],
                               rtol=0, atol=0)
    assert_convex_ccw(pad.pieces[0])
    assert_halfplanes(pad)


@pytest.mark.parametrize("radius, segments", [(0.01, 128), (0.004, 3), (0.02, 7), (0.006, 1000)])
def test_circle_area_is_the_disc(radius, segments):
    pad = circle(radius, segments)
    assert len(pad.pieces) == 1 and len(pad.pieces[0]) == segments
    assert abs(pad.area - math.pi * radius**2) <= 1e-12 * math.pi * radius**2
    poly = pad.pieces[0]
    assert abs(shoelace(poly) - math.pi * radius**2) <= 1e-12 * math.pi * radius**2
    # A regular polygon: every vertex at the same radius, equal angles, first one on t1.
    r = np.hypot(poly[:, 0], poly[:, 1])
    np.testing.assert_allclose(r, r[0], rtol=1e-14)
    assert poly[0, 1] == 0.0 and poly[0, 0] > radius
    assert_convex_ccw(poly)
    assert_halfplanes(pad)


def test_circle_default_segments():
    pad = circle(0.01)
    assert len(pad.pieces[0]) == 128


@pytest.mark.parametrize("args", [(0.0, 0.01), (-0.01, 0.01), (float("nan"), 0.01),
                                  (0.01, float("inf")), (True, 0.01), ("a", 0.01)])
def test_rectangle_rejects_bad_sizes(args):
    with pytest.raises(ValueError, match=r"Expected size[12] \(m\) > 0"):  # names the unit
        rectangle(*args)


@pytest.mark.parametrize("radius, segments", [(0.0, 128), (-1.0, 128), (float("nan"), 128),
                                              (0.01, 2), (0.01, 12.5), (0.01, True)])
def test_circle_rejects_bad_input(radius, segments):
    with pytest.raises(ValueError, match=r"(?i)expected (radius \(m\)|segments)"):
        circle(radius, segments)


def test_padshape_rejects_bad_pieces():
    square = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
    with pytest.raises(ValueError, match="counter-clockwise"):
        PadShape((square[::-1],))
    with pytest.raises(ValueError, match="convex"):
        PadShape((np.array([[0.0, 0.0], [2.0, 0.0], [2.0, 2.0], [1.8, 0.2], [0.0, 2.0]]),))
    with pytest.raises(ValueError, match="shape"):
        PadShape((square[:2],))
    with pytest.raises(ValueError, match="finite"):
        PadShape((np.array([[0.0, 0.0], [1.0, np.nan], [1.0, 1.0]]),))
    with pytest.raises(ValueError, match="none"):
        PadShape(())
    with pytest.raises(ValueError, match="tuple"):
        PadShape(square)


def test_padshape_is_frozen_and_picklable():
    pad = rectangle(0.02, 0.04)
    with pytest.raises(Exception):
        pad.pieces = ()
    with pytest.raises(ValueError):
        pad.pieces[0][0, 0] = 1.0          # read-only arrays
    again = pickle.loads(pickle.dumps(pad))
    assert again == pad and hash(again) == hash(pad)
    assert again.area == pad.area
    assert_halfplanes(again)
    assert rectangle(0.02, 0.04) != rectangle(0.04, 0.02)


# --------------------------------------------------------------------------- link meshes


def test_flat_pad_finger_is_the_modelled_pad_face():
    mesh = load_mm("flat_pad_finger.stl")
    assert mesh.is_watertight and mesh.is_winding_consistent and mesh.volume > 0
    pad, center = pad_from_link(mesh.vertices, mesh.faces, [0.0, 0.0, 1.0], [1.0, 0.0, 0.0])
    assert len(pad.pieces) == 1
    assert len(pad.pieces[0]) == 4                       # collinear ring vertices dropped
    expected = 18 * MM * 40 * MM
    assert abs(pad.area - expected) <= 1e-9 * expected
    np.testing.assert_allclose(pad.bounds, [[-9 * MM, -20 * MM], [9 * MM, 20 * MM]],
                               rtol=0, atol=1e-15)
    np.testing.assert_allclose(center, [0.0, 0.0, 0.0], atol=1e-15)
    # Smaller than the link's bounding box, which is 22 x 45 mm across the pad plane.
    extent = mesh.extents
    assert np.all(pad.bounds[1] - pad.bounds[0] < extent[:2] - 3 * MM)
    assert pad.area < 0.75 * extent[0] * extent[1]
    assert_convex_ccw(pad.pieces[0])
    assert_halfplanes(pad)


def test_flat_pad_finger_with_t1_along_its_length():
    mesh = load_mm("flat_pad_finger.stl")
    pad, _ = pad_from_link(mesh.vertices, mesh.faces, [0, 0, 1.0], [0, 1.0, 0])
    # t1 = +y, t2 = n x t1 = -x: the rectangle turned a quarter.
    np.testing.assert_allclose(pad.bounds, [[-20 * MM, -9 * MM], [20 * MM, 9 * MM]], atol=1e-15)
    assert abs(pad.area - 720 * MM**2) <= 1e-9 * 720 * MM**2


def test_flat_pad_finger_slightly_tilted_normal():
    # A pressing direction 0.2 degree off the pad normal still finds the pad face; its area
    # in the pad plane is the face's times cos(tilt).
    mesh = load_mm("flat_pad_finger.stl")
    tilt = math.radians(0.2)
    n = np.array([0.0, math.sin(tilt), math.cos(tilt)])
    pad, center = pad_from_link(mesh.vertices, mesh.faces, n, [1.0, 0, 0])
    assert len(pad.pieces) == 1
    expected = 720 * MM**2 * math.cos(tilt)
    assert abs(pad.area - expected) <= 1e-9 * expected
    # The pad plane goes through the front-most point of the face (y = +20 mm).
    assert float(center @ n) == pytest.approx(20 * MM * math.sin(tilt), rel=1e-9)


def test_round_tip_finger_is_the_modelled_disc():
    mesh = load_mm("round_tip_finger.stl")
    assert mesh.is_watertight and mesh.is_winding_consistent and mesh.volume > 0
    pad, center = pad_from_link(mesh.vertices, mesh.faces, [0.0, 0.0, 1.0], [1.0, 0.0, 0.0])
    # make_fingers.py: the flat face is a regular 64-gon of circumradius 6 mm.
    sides, r = 64, 6 * MM
    expected = 0.5 * sides * r * r * math.sin(2 * math.pi / sides)
    assert len(pad.pieces) == 1 and len(pad.pieces[0]) == sides
    # The STL stores float32: circle points are rounded to 6e-8 of their size.
    assert abs(pad.area - expected) <= 1e-6 * expected
    assert pad.area < math.pi * r * r                   # inscribed polygon
    assert pad.area < 0.6 * math.pi * (8 * MM) ** 2     # far below the cylinder's section
    np.testing.assert_allclose(center, 0.0, atol=1e-9)
    np.testing.assert_allclose(pad.bounds, [[-r, -r], [r, r]], rtol=0, atol=1e-9)
    assert_halfplanes(pad)


def test_palm_front_face():
    mesh = load_mm("palm.stl")
    assert mesh.is_watertight and mesh.volume > 0
    pad, center = pad_from_link(mesh.vertices, mesh.faces, [0, 0, 1.0], [1.0, 0, 0])
    assert pad.area == pytest.approx(30 * MM * 120 * MM, rel=1e-12)
    np.testing.assert_allclose(center, 0.0, atol=1e-15)


FACES_OF_A_BOX = [(axis, sign) for axis in range(3) for sign in (1.0, -1.0)]


@pytest.mark.parametrize("axis, sign", FACES_OF_A_BOX)
def test_box_face_gives_exactly_the_rectangle(axis, sign):
    extents = np.array([0.03, 0.05, 0.07])
    box = trimesh.creation.box(extents=extents)
    n = np.zeros(3)
    n[axis] = sign
    t1 = np.zeros(3)
    t1[(axis + 1) % 3] = 1.0
    t2 = np.cross(n, t1)
    pad, center = pad_from_link(box.vertices, box.faces, n, t1)
    size1, size2 = float(abs(extents @ t1)), float(abs(extents @ t2))
    assert len(pad.pieces) == 1
    assert same_cycle(pad.pieces[0], rectangle(size1, size2).pieces[0], atol=1e-15)
    assert pad.area == pytest.approx(size1 * size2, rel=1e-14)
    np.testing.assert_allclose(center, n * extents[axis] / 2, atol=1e-15)


def test_rigid_motion_of_the_link_gives_the_same_pad():
    mesh = load_mm("flat_pad_finger.stl")
    n0, t0 = np.array([0.0, 0.0, 1.0]), np.array([1.0, 0.0, 0.0])
    pad0, c0 = pad_from_link(mesh.vertices, mesh.faces, n0, t0)
    rng = np.random.default_rng(7)
    for _ in range(5):
        rot = Rotation.random(random_state=rng).as_matrix()
        shift = rng.uniform(-0.2, 0.2, 3)
        v = mesh.vertices @ rot.T + shift
        pad, c = pad_from_link(v, mesh.faces, rot @ n0, rot @ t0)
        assert len(pad.pieces) == 1
        assert same_cycle(pad.pieces[0], pad0.pieces[0], atol=1e-14)
        assert pad.area == pytest.approx(pad0.area, rel=1e-12)
        np.testing.assert_allclose(c, rot @ c0 + shift, atol=1e-14)


def test_pad_centre_is_the_area_centroid():
    # An off-centre flat face: a box whose +z face spans x in [0.01, 0.04], y in [-0.02, 0.0].
    box = trimesh.creation.box(extents=[0.03, 0.02, 0.01])
    box.apply_translation([0.025, -0.01, 0.003])
    pad, center = pad_from_link(box.vertices, box.faces, [0, 0, 1.0], [1.0, 0, 0])
    np.testing.assert_allclose(center, [0.025, -0.01, 0.008], atol=1e-15)
    np.testing.assert_allclose(pad.bounds, [[-0.015, -0.01], [0.015, 0.01]], atol=1e-15)


def test_front_most_face_is_the_seed():
    # A small block standing on a big one: both top faces face +z; the front one is the pad.
    big = trimesh.creation.box(extents=[0.06, 0.06, 0.01])
    small = trimesh.creation.box(extents=[0.01, 0.02, 0.004])
    small.apply_translation([0.01, 0.0, 0.007])
    link = trimesh.util.concatenate([big, small])
    pad, center = pad_from_link(link.vertices, link.faces, [0, 0, 1.0], [1.0, 0, 0])
    assert pad.area == pytest.approx(0.01 * 0.02, rel=1e-12)
    np.testing.assert_allclose(center, [0.01, 0.0, 0.009], atol=1e-15)


def test_unindexed_triangle_soup_is_merged():
    mesh = load_mm("flat_pad_finger.stl")
    soup = mesh.vertices[mesh.faces].reshape(-1, 3)
    faces = np.arange(len(soup)).reshape(-1, 3)
    pad, _ = pad_from_link(soup, faces, [0, 0, 1.0], [1.0, 0, 0])
    assert abs(pad.area - 720 * MM**2) <= 1e-9 * 720 * MM**2


L_OUTLINE = 0.01 * np.array([[0, 0], [3, 0], [3, 1], [1, 1], [1, 2], [0, 2]], dtype=float)
L_TRIS = np.array([[0, 1, 2], [0, 2, 3], [0, 3, 4], [0, 4, 5]])
L_AREA = 0.01**2 * (3 * 1 + 1 * 1)   # the 3 x 1 bar plus the 1 x 1 arm


def assert_tiles(pad: PadShape, target: Polygon, center_2d: np.ndarray, max_pieces: int):
    """Disjoint convex CCW pieces whose union is `target` shifted by -center_2d."""
    area = target.area
    assert 2 <= len(pad.pieces) <= max_pieces      # merged, not one piece per triangle
    assert abs(pad.area - area) <= 1e-12 * area
    for piece in pad.pieces:
        assert_convex_ccw(piece)
    assert_halfplanes(pad)
    polys = [Polygon(p) for p in pad.pieces]
    for i in range(len(polys)):
        for j in range(i + 1, len(polys)):
            assert polys[i].intersection(polys[j]).area <= 1e-12 * area
    shifted = Polygon(np.asarray(target.exterior.coords) - center_2d,
                      [np.asarray(r.coords) - center_2d for r in target.interiors])
    assert unary_union(polys).symmetric_difference(shifted).area <= 1e-12 * area


@pytest.mark.parametrize("subdivisions", [0, 1, 3])
@pytest.mark.parametrize("axis_angle", [0.0, 30.0, 90.0])
def test_non_convex_flat_face_gives_convex_pieces(subdivisions, axis_angle):
    mesh = prism(L_OUTLINE, L_TRIS, 0.005)
    for _ in range(subdivisions):
        mesh = mesh.subdivide()
    a = math.radians(axis_angle)
    t1 = np.array([math.cos(a), math.sin(a), 0.0])
    t2 = np.array([-math.sin(a), math.cos(a), 0.0])        # z x t1
    pad, center = pad_from_link(mesh.vertices, mesh.faces, [0, 0, 1.0], t1)
    # Area centroid of the L: the 3 x 1 bar at (1.5, 0.5), the 1 x 1 arm at (0.5, 1.5).
    centroid = (3 * np.array([1.5, 0.5, 0.0]) + 1 * np.array([0.5, 1.5, 0.0])) / 4 * 0.01
    np.testing.assert_allclose(center, centroid + [0, 0, 0.005], atol=1e-15)
    frame = np.stack([t1[:2], t2[:2]])
    target = Polygon(L_OUTLINE @ frame.T)
    assert abs(pad.area - L_AREA) <= 1e-12 * L_AREA
    assert_tiles(pad, target, frame @ centroid[:2], max_pieces=4)


def annulus_prism(outer: np.ndarray, inner: np.ndarray, height: float) -> trimesh.Trimesh:
    """Closed plate z in [0, height] between two CCW rings of equal vertex count."""
    k = len(outer)
    ring = np.vstack([outer, inner])
    v = np.vstack([np.column_stack([ring, np.zeros(2 * k)]),
                   np.column_stack([ring, np.full(2 * k, height)])])
    o, i, top = np.arange(k), k + np.arange(k), 2 * k
    faces = []
    for a in range(k):
        b = (a + 1) % k
        tri = [[o[a], o[b], i[b]], [o[a], i[b], i[a]]]
        faces += [[x + top for x in t] for t in tri] + [t[::-1] for t in tri]
        faces += [[o[a], o[b], o[b] + top], [o[a], o[b] + top, o[a] + top]]
        faces += [[i[a], i[b] + top, i[b]], [i[a], i[a] + top, i[b] + top]]
    mesh = trimesh.Trimesh(v, np.array(faces), process=False)
    assert mesh.is_watertight and mesh.is_winding_consistent and mesh.volume > 0
    return mesh


@pytest.mark.parametrize("subdivisions", [0, 2])
def test_flat_face_with_a_hole(subdivisions):
    # A 40 x 40 mm pad face with an off-centre 10 x 14 mm hole (a screw pocket, say).
    outer = MM * np.array([[-20, -20], [20, -20], [20, 20], [-20, 20]], dtype=float)
    inner = MM * np.array([[-2, -4], [8, -4], [8, 10], [-2, 10]], dtype=float)
    mesh = annulus_prism(outer, inner, 0.004)
    for _ in range(subdivisions):
        mesh = mesh.subdivide()
    pad, center = pad_from_link(mesh.vertices, mesh.faces, [0, 0, 1.0], [1.0, 0, 0])
    area = (40 * 40 - 10 * 14) * MM**2
    centroid = -(10 * 14 * MM**2) * MM * np.array([3.0, 3.0]) / area
    np.testing.assert_allclose(center, [*centroid, 0.004], atol=1e-15)
    assert_tiles(pad, Polygon(outer, [inner]), centroid, max_pieces=4)


def test_open_sheet_and_the_wrong_side():
    v = np.array([[0, 0, 0], [0.02, 0, 0], [0.02, 0.01, 0], [0, 0.01, 0]], dtype=float)
    f = np.array([[0, 1, 2], [0, 2, 3]])
    pad, center = pad_from_link(v, f, [0, 0, 1.0], [1.0, 0, 0])
    assert pad.area == pytest.approx(2e-4, rel=1e-14)
    np.testing.assert_allclose(center, [0.01, 0.005, 0.0], atol=1e-16)
    with pytest.raises(ValueError, match="no face of the link faces the pressing direction"):
        pad_from_link(v, f, [0, 0, -1.0], [1.0, 0, 0])


def test_thin_plate_back_face_is_not_in_the_pad():
    # Front and back faces of a plate thinner than plane_tol are coplanar but face away.
    plate = trimesh.creation.box(extents=[0.02, 0.02, 2e-6])
    pad, _ = pad_from_link(plate.vertices, plate.faces, [0, 0, 1.0], [1.0, 0, 0])
    assert pad.area == pytest.approx(4e-4, rel=1e-12)


@pytest.mark.parametrize("kwargs, message", [
    (dict(normal=[0, 0, 2.0]), "unit normal"),
    (dict(normal=[0, 0, np.nan]), "normal"),
    (dict(normal=[0, 1.0]), "normal"),
    (dict(t1=[0, 0, 3.0]), "not parallel"),
    (dict(t1=[0, 0, 0.0]), "not parallel"),
    (dict(t1=[1.0, np.inf, 0]), "t1"),
    (dict(angle_tol=0.0), "angle_tol"),
    (dict(angle_tol=2.0), "angle_tol"),
    (dict(plane_tol=-1.0), "plane_tol"),
])
def test_pad_from_link_rejects_bad_arguments(kwargs, message):
    box = trimesh.creation.box(extents=[0.01, 0.01, 0.01])
    args = dict(vertices=box.vertices, faces=box.faces, normal=[0, 0, 1.0], t1=[1.0, 0, 0])
    args.update(kwargs)
    with pytest.raises(ValueError, match=message):
        pad_from_link(**args)


@pytest.mark.parametrize("sine, accepted", [(1e-5, True), (1e-7, False)])
def test_t1_nearly_parallel_to_the_normal_follows_the_pad_axis_rule(sine, accepted):
    # one rule (tolerances.PARALLEL) for a link's t1 and an input file's pad_axis
    box = trimesh.creation.box(extents=[0.01, 0.02, 0.01])
    t1 = [sine, 0.0, 1.0]
    if not accepted:
        with pytest.raises(ValueError, match="parallel"):
            pad_from_link(box.vertices, box.faces, [0, 0, 1.0], t1)
        with pytest.raises(ValueError, match="parallel"):
            pad_frame([0, 0, 1.0], t1)
        return
    pad, _ = pad_from_link(box.vertices, box.faces, [0, 0, 1.0], t1)
    np.testing.assert_allclose(pad.bounds, [[-0.005, -0.01], [0.005, 0.01]], atol=1e-15)
    np.testing.assert_allclose(pad_frame([0, 0, 1.0], t1)[1], [1.0, 0.0, 0.0], atol=1e-15)


def test_pad_from_link_rejects_bad_meshes():
    box = trimesh.creation.box(extents=[0.01, 0.01, 0.01])
    v = box.vertices.copy()
    v[3, 1] = np.nan
    with pytest.raises(ValueError, match="finite vertices"):
        pad_from_link(v, box.faces, [0, 0, 1.0], [1.0, 0, 0])
    with pytest.raises(ValueError, match="face indices"):
        pad_from_link(box.vertices, box.faces + 5, [0, 0, 1.0], [1.0, 0, 0])
    with pytest.raises(ValueError, match=r"shape \(n, 3\)"):
        pad_from_link(box.vertices[:, :2], box.faces, [0, 0, 1.0], [1.0, 0, 0])
    with pytest.raises(ValueError, match=r"shape \(m, 3\)"):
        pad_from_link(box.vertices, box.faces[:, :2], [0, 0, 1.0], [1.0, 0, 0])
    with pytest.raises(ValueError, match="degenerate"):
        pad_from_link(np.zeros((3, 3)), [[0, 1, 2]], [0, 0, 1.0], [1.0, 0, 0])


def test_default_tolerances_are_documented():
    assert pads.ANGLE_TOL == pytest.approx(math.radians(0.5))
    assert pads.PLANE_TOL == 1e-5
