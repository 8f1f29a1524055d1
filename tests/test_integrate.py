"""Polygon clipping (polygon.py) and exact polygon integrals (integrate.py).

References: shapely for intersections, the edge-midpoint rule (exact for quadratics on a
triangle) for the polynomial moments, polar quadrature with ``scipy.integrate.quad`` and
``scipy.integrate.dblquad`` for the radial moments, and closed forms for a square and a
regular polygon.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import integrate as sint
from scipy.spatial import ConvexHull
from shapely.geometry import Polygon

from softgrasp_cli.contact import integrate, polygon


# --------------------------------------------------------------------------
# helpers and references
# --------------------------------------------------------------------------


def pack(polys, fill=np.nan):
    """Padded (N, C, 2) batch of a list of (k, 2) polygons; unused slots hold ``fill``."""
    cap = max(len(p) for p in polys)
    out = np.full((len(polys), cap, 2), fill, dtype=np.float64)
    for i, p in enumerate(polys):
        out[i, : len(p)] = p
    return out, np.array([len(p) for p in polys], dtype=np.int64)


def halfplanes_of(poly):
    """(k, 3) half-planes ``a x + b y <= c`` of a CCW convex polygon, written independently."""
    p, q = poly, np.roll(poly, -1, axis=0)
    normal = np.stack([q[:, 1] - p[:, 1], p[:, 0] - q[:, 0]], axis=1)  # right of the edge
    return np.column_stack([normal, np.einsum("ij,ij->i", normal, p)])


def halfplane_polygon(plane, size=100.0):
    """A big shapely square standing for the half-plane ``a x + b y <= c`` near the origin."""
    a, b, c = plane
    n = np.array([a, b]) / math.hypot(a, b)
    t = np.array([-n[1], n[0]])
    p0 = n * c / math.hypot(a, b)
    return Polygon([p0 - size * t, p0 + size * t, p0 + size * t - size * n, p0 - size * t - size * n])


def random_convex(rng, n_points, center=(0.0, 0.0), scale=1.0):
    pts = np.asarray(center) + scale * rng.uniform(-1.0, 1.0, size=(n_points, 2))
    return pts[ConvexHull(pts).vertices]  # counter-clockwise in 2-D


def random_ccw_triangle(rng, scale=1.0, center=(0.0, 0.0)):
    while True:
        tri = np.asarray(center) + scale * rng.uniform(-1.0, 1.0, size=(3, 2))
        cross = (tri[1, 0] - tri[0, 0]) * (tri[2, 1] - tri[0, 1]) - (tri[1, 1] - tri[0, 1]) * (tri[2, 0] - tri[0, 0])
        if abs(cross) > 0.05 * scale**2:
            return tri if cross > 0 else tri[::-1].copy()


def shoelace(poly):
    x, y = poly[:, 0], poly[:, 1]
    return 0.5 * float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))


def assert_same_vertex_set(ours, theirs, atol):
    """Every vertex of one is within atol of a vertex of the other, both ways."""
    ours, theirs = np.asarray(ours), np.asarray(theirs)
    dist = np.linalg.norm(ours[:, None, :] - theirs[None, :, :], axis=2)
    assert dist.min(axis=1).max() <= atol
    assert dist.min(axis=0).max() <= atol


def shapely_vertices(geom):
    return np.asarray(geom.exterior.coords)[:-1]


def triangle_quadratic_moments(tri):
    """[A, Sx, Sy, Sxx, Sxy, Syy] of one triangle by the edge-midpoint rule (exact for degree 2)."""
    area = shoelace(tri)
    mids = (tri + np.roll(tri, -1, axis=0)) / 2.0
    x, y = mids[:, 0], mids[:, 1]
    return area / 3.0 * np.array([3.0, x.sum(), y.sum(), (x * x).sum(), (x * y).sum(), (y * y).sum()])


def polygon_quadratic_moments(poly):
    return sum(triangle_quadratic_moments(np.array([poly[0], poly[k], poly[k + 1]])) for k in range(1, len(poly) - 1))


def polar_radial(poly, origin):
    """[int r, int r x, int r y] about ``origin`` by polar quadrature over the signed fan.

    Triangle (O, A, B): r from 0 to rho(theta), the distance to line AB along theta;
    int r dA = int rho^3 / 3, int r x dA = int rho^4 / 4 cos(theta), likewise y.
    """
    poly = np.asarray(poly, dtype=np.float64) - np.asarray(origin, dtype=np.float64)
    total = np.zeros(3)
    for a, b in zip(poly, np.roll(poly, -1, axis=0)):
        cross = a[0] * b[1] - a[1] * b[0]
        if abs(cross) <= 1e-15 * (np.dot(a, a) + np.dot(b, b)):
            continue  # edge on a line through the origin: zero-area triangle
        theta0 = math.atan2(a[1], a[0])
        sweep = math.atan2(cross, float(np.dot(a, b)))
        e = b - a
        num = a[0] * e[1] - a[1] * e[0]

        def rho(theta):
            return num / (math.cos(theta) * e[1] - math.sin(theta) * e[0])

        opts = dict(epsabs=0.0, epsrel=1e-13, limit=200)
        total[0] += sint.quad(lambda t: rho(t) ** 3 / 3.0, theta0, theta0 + sweep, **opts)[0]
        total[1] += sint.quad(lambda t: rho(t) ** 4 / 4.0 * math.cos(t), theta0, theta0 + sweep, **opts)[0]
        total[2] += sint.quad(lambda t: rho(t) ** 4 / 4.0 * math.sin(t), theta0, theta0 + sweep, **opts)[0]
    return total


def dblquad_radial(tri, origin):
    """[int r, int r x, int r y] over a triangle by dblquad on its barycentric map."""
    tri = np.asarray(tri, dtype=np.float64) - np.asarray(origin, dtype=np.float64)
    p0, e1, e2 = tri[0], tri[1] - tri[0], tri[2] - tri[0]
    jac = abs(e1[0] * e2[1] - e1[1] * e2[0])
    out = []
    for k in range(3):

        def f(v, u, k=k):
            x = p0[0] + u * e1[0] + v * e2[0]
            y = p0[1] + u * e1[1] + v * e2[1]
            r = math.hypot(x, y)
            return r * (1.0, x, y)[k]

        out.append(jac * sint.dblquad(f, 0.0, 1.0, 0.0, lambda u: 1.0 - u, epsabs=0.0, epsrel=1e-12)[0])
    return np.array(out)


def regular_polygon(n, radius, phase=0.0, center=(0.0, 0.0)):
    t = phase + 2.0 * np.pi * np.arange(n) / n
    return np.asarray(center) + radius * np.column_stack([np.cos(t), np.sin(t)])


# --------------------------------------------------------------------------
# clip: one half-plane
# --------------------------------------------------------------------------


@pytest.mark.parametrize("seed", range(4))
def test_clip_triangle_by_halfplane_matches_shapely(seed):
    rng = np.random.default_rng(seed)
    n = 200
    tris = [random_ccw_triangle(rng) for _ in range(n)]
    angles = rng.uniform(0, 2 * np.pi, n)
    planes = np.column_stack([np.cos(angles), np.sin(angles), rng.uniform(-0.8, 0.8, n)]) * rng.uniform(0.5, 3.0, (n, 1))
    polys, counts = pack(tris)
    out, new_counts = polygon.clip(polys, counts, planes)
    assert out.shape == (n, 4, 2)
    areas = polygon.signed_areas(out, new_counts)
    for i in range(n):
        expected = Polygon(tris[i]).intersection(halfplane_polygon(planes[i]))
        assert areas[i] == pytest.approx(expected.area, rel=1e-12, abs=1e-13)
        if expected.area > 1e-9:
            assert new_counts[i] in (3, 4)
            assert_same_vertex_set(out[i, : new_counts[i]], shapely_vertices(expected), atol=1e-12)
        else:
            assert new_counts[i] == 0


def test_clip_edge_on_the_line():
    # x <= 0 with the triangle's edge on x = 0
    inside = np.array([[0.0, -1.0], [0.0, 1.0], [-2.0, 0.0]])
    outside = np.array([[0.0, 1.0], [0.0, -1.0], [2.0, 0.0]])
    polys, counts = pack([inside, outside])
    planes = np.array([[1.0, 0.0, 0.0], [1.0, 0.0, 0.0]])
    out, new = polygon.clip(polys, counts, planes)
    assert new.tolist() == [3, 0]
    assert np.array_equal(out[0, :3], inside)
    assert polygon.signed_areas(out, new).tolist() == [2.0, 0.0]


def test_clip_vertex_on_the_line():
    # y <= 1: the whole triangle, one vertex on the line, is kept unchanged
    tri = np.array([[0.0, -1.0], [1.0, 0.0], [0.0, 1.0]])
    out, new = polygon.clip(*pack([tri]), np.array([[0.0, 1.0, 1.0]]))
    assert new.tolist() == [3]
    assert np.array_equal(out[0, :3], tri)
    # x <= 0 through a vertex and across the opposite edge: a triangle, no duplicated vertex
    tri = np.array([[0.0, -1.0], [1.0, 1.0], [-1.0, 1.0]])
    out, new = polygon.clip(*pack([tri]), np.array([[1.0, 0.0, 0.0]]))
    assert new.tolist() == [3]
    assert_same_vertex_set(out[0, :3], [[0.0, -1.0], [0.0, 1.0], [-1.0, 1.0]], atol=0.0)
    assert polygon.signed_areas(out, new)[0] == 1.0
    # only the vertex touches the kept side: nothing left
    out, new = polygon.clip(*pack([tri]), np.array([[0.0, 1.0, -1.0]]))
    assert new.tolist() == [0]


def test_clip_entirely_inside_and_outside_and_keep_all():
    square = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
    polys, counts = pack([square, square, square])
    planes = np.array([[1.0, 1.0, 5.0], [1.0, 1.0, -0.5], polygon.KEEP_ALL])
    out, new = polygon.clip(polys, counts, planes)
    assert new.tolist() == [4, 0, 4]
    assert np.array_equal(out[0, :4], square)
    assert np.array_equal(out[2, :4], square)
    assert polygon.signed_areas(out, new).tolist() == [1.0, 0.0, 1.0]


def test_clip_empty_batch_and_degenerate_rows():
    out, new = polygon.clip(np.zeros((0, 3, 2)), np.zeros(0, dtype=np.int64), np.zeros((0, 3)))
    assert out.shape == (0, 4, 2) and new.shape == (0,)
    # rows with fewer than three vertices are empty, whatever their slots hold
    polys = np.array([[[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]], [[0.0, 0.0], [1.0, 0.0], [9.0, 9.0]]])
    out, new = polygon.clip(polys, np.array([0, 2]), np.array([polygon.KEEP_ALL, polygon.KEEP_ALL]))
    assert new.tolist() == [0, 0]


def test_clip_and_signed_areas_ignore_nan_in_unused_slots():
    tri = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]])
    square = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
    polys, counts = pack([tri, square], fill=np.nan)
    planes = np.array([[[1.0, 0.0, 0.5], [0.0, 1.0, 0.5]]] * 2)  # x <= 1/2, y <= 1/2
    out, new = polygon.clip_many(polys, counts, planes)
    assert new.tolist() == [4, 4]
    assert polygon.signed_areas(out, new).tolist() == [0.25, 0.25]
    # without counts every slot is a vertex; clockwise rows are negative
    assert polygon.signed_areas(np.stack([square, square[::-1]])).tolist() == [1.0, -1.0]
    assert np.all(np.isfinite(out[0, :4])) and np.all(np.isfinite(out[1, :4]))


def test_clip_collinear_vertices_on_the_line_stay_within_capacity():
    # five collinear vertices on the clip line (to rounding) and an apex on the kept side
    poly = np.array(
        [
            [0.16996536045135668, -0.04682315658845915],
            [0.2789503539806823, -0.2718170924743244],
            [0.3879353475100079, -0.4968110283601897],
            [0.4969203410393336, -0.721804964246055],
            [0.6059053345686591, -0.9467989001319203],
            [1.0179183679904307, -0.19165304647807796],
        ]
    )
    plane = np.array([[-0.8999757435434611, -0.4359399741173025, -0.1325526159775788]])
    out, new = polygon.clip(*pack([poly]), plane)
    area = polygon.signed_areas(out, new)[0]  # IndexError: count 8 > capacity 7
    assert new[0] <= out.shape[1]
    assert area == pytest.approx(shoelace(poly), rel=1e-12)


# --------------------------------------------------------------------------
# clip_many / halfplanes
# --------------------------------------------------------------------------


@pytest.mark.parametrize("seed", range(3))
def test_clip_many_random_triangles_by_convex_polygons_matches_shapely(seed):
    rng = np.random.default_rng(100 + seed)
    n = 150
    tris = [random_ccw_triangle(rng, scale=1.0) for _ in range(n)]
    convex = [random_convex(rng, int(rng.integers(3, 12)), center=rng.uniform(-0.5, 0.5, 2), scale=0.9) for _ in range(n)]
    width = max(len(p) for p in convex)
    planes = np.tile(polygon.KEEP_ALL, (n, width, 1))
    for i, p in enumerate(convex):
        planes[i, : len(p)] = halfplanes_of(p)
    out, new = polygon.clip_many(*pack(tris), planes)
    assert out.shape[0] == n and out.shape[1] >= new.max()
    areas = polygon.signed_areas(out, new)
    m = integrate.moments(out, new)
    for i in range(n):
        expected = Polygon(tris[i]).intersection(Polygon(convex[i]))
        scale = Polygon(tris[i]).area
        assert abs(areas[i] - expected.area) <= 1e-12 * scale
        assert m[i, 0] == pytest.approx(areas[i], rel=1e-12, abs=1e-15)
        if expected.area > 1e-9 * scale:
            assert shoelace(out[i, : new[i]]) > 0.0  # still counter-clockwise
            assert_same_vertex_set(out[i, : new[i]], shapely_vertices(expected), atol=1e-12)
            np.testing.assert_allclose(m[i, 1:3] / m[i, 0], np.asarray(expected.centroid.coords)[0], atol=1e-12)


@pytest.mark.parametrize("unit", [False, True])
def test_halfplanes_of_triangles_keep_the_triangle(unit):
    rng = np.random.default_rng(7)
    tris = np.stack([random_ccw_triangle(rng) for _ in range(50)])
    planes = polygon.halfplanes(tris, unit=unit)
    assert planes.shape == (50, 3, 3)
    if unit:
        np.testing.assert_allclose(np.hypot(planes[..., 0], planes[..., 1]), 1.0, rtol=0, atol=1e-15)
    # every vertex on its two edges' lines and strictly inside the third
    lhs = np.einsum("nvk,npk->nvp", tris, planes[..., :2]) - planes[:, None, :, 2]
    scale = np.abs(planes[..., 2]).max()
    for k in range(3):
        assert np.all(np.abs(lhs[:, k, k]) <= 1e-14 * scale)
        assert np.all(np.abs(lhs[:, (k + 1) % 3, k]) <= 1e-14 * scale)
        assert np.all(lhs[:, (k + 2) % 3, k] < 0.0)
    # the centroid is inside
    centroid = tris.mean(axis=1)
    assert np.all(np.einsum("nk,npk->np", centroid, planes[..., :2]) < planes[..., 2])
    # a big square clipped by a triangle's half-planes is the triangle
    square = np.array([[-5.0, -5.0], [5.0, -5.0], [5.0, 5.0], [-5.0, 5.0]])
    polys = np.repeat(square[None], 50, axis=0)
    out, new = polygon.clip_many(polys, np.full(50, 4), planes)
    for i in range(50):
        assert_same_vertex_set(out[i, : new[i]], tris[i], atol=1e-12)
        assert polygon.signed_areas(out, new)[i] == pytest.approx(shoelace(tris[i]), rel=1e-12)


def test_axis_aligned_pad_on_a_triangulated_grid_gives_the_pad_area():
    # issue 2's pitfall: a 40 x 40 mm pad whose edges run along the grid lines of a face
    h = 0.005
    n = 20
    ii, jj = np.meshgrid(np.arange(n), np.arange(n), indexing="ij")
    x0, y0 = (ii.ravel() - n / 2) * h, (jj.ravel() - n / 2) * h
    lower = np.stack([np.c_[x0, y0], np.c_[x0 + h, y0], np.c_[x0 + h, y0 + h]], axis=1)
    upper = np.stack([np.c_[x0, y0], np.c_[x0 + h, y0 + h], np.c_[x0, y0 + h]], axis=1)
    tris = np.concatenate([lower, upper])
    pad = np.array([[-0.02, -0.02], [0.02, -0.02], [0.02, 0.02], [-0.02, 0.02]])
    planes = np.repeat(halfplanes_of(pad)[None], len(tris), axis=0)
    out, new = polygon.clip_many(tris, np.full(len(tris), 3), planes)
    assert polygon.signed_areas(out, new).sum() == pytest.approx(0.04**2, rel=1e-12)
    m = integrate.moments(out, new)
    assert m[:, 0].sum() == pytest.approx(0.04**2, rel=1e-12)
    assert abs(m[:, 1].sum()) < 1e-18 and abs(m[:, 2].sum()) < 1e-18
    assert m[:, 3].sum() == pytest.approx(0.04**4 / 12, rel=1e-12)
    # exactly the triangles inside the pad survive, all unchanged
    inside = np.all(np.abs(tris) <= 0.02, axis=(1, 2))
    assert np.array_equal(new > 0, inside)


def test_zero_area_triangle_clips_and_integrates_to_zero():
    # a side face perpendicular to the pad projects onto a segment
    seg = np.array([[0.0, 0.0], [1.0, 1.0], [0.5, 0.5]])
    polys, counts = pack([seg])
    out, new = polygon.clip_many(polys, counts, np.array([[[1.0, 0.0, 0.7], [0.0, -1.0, 0.0]]]))
    assert np.all(np.isfinite(polygon.signed_areas(out, new)))
    assert abs(polygon.signed_areas(out, new)[0]) <= 1e-16
    assert np.all(np.isfinite(integrate.moments(out, new)))
    assert np.all(np.abs(integrate.radial_moments(polys, counts, [0.2, -0.1])) <= 1e-15)


# --------------------------------------------------------------------------
# moments
# --------------------------------------------------------------------------


def test_moments_of_random_triangles_match_the_midpoint_rule():
    rng = np.random.default_rng(21)
    # sizes comparable to the distance from the origin (Green's sums about a far origin
    # cancel: a 0.01 triangle at distance 2 keeps only ~1e-12 relative)
    tris = [random_ccw_triangle(rng, scale=rng.uniform(0.3, 3.0), center=rng.uniform(-2, 2, 2)) for _ in range(300)]
    got = integrate.moments(*pack(tris))
    expected = np.stack([triangle_quadratic_moments(t) for t in tris])
    scale = np.abs(expected).max(axis=1, keepdims=True)
    assert np.all(np.abs(got - expected) <= 1e-12 * scale)


def test_moments_of_convex_polygons_and_closed_forms():
    rng = np.random.default_rng(22)
    polys = [random_convex(rng, int(rng.integers(3, 20)), center=rng.uniform(-1, 1, 2)) for _ in range(100)]
    got = integrate.moments(*pack(polys, fill=1e6))
    expected = np.stack([polygon_quadratic_moments(p) for p in polys])
    scale = np.abs(expected).max(axis=1, keepdims=True)
    assert np.all(np.abs(got - expected) <= 1e-12 * scale)
    # rectangle [a, b] x [c, d]: closed forms
    a, b, c, d = -0.3, 1.1, 0.2, 0.9
    rect = np.array([[a, c], [b, c], [b, d], [a, d]])
    m = integrate.moments(*pack([rect]))[0]
    w, h = b - a, d - c
    closed = [w * h, (b * b - a * a) / 2 * h, (d * d - c * c) / 2 * w, (b**3 - a**3) / 3 * h, (b * b - a * a) * (d * d - c * c) / 4, (d**3 - c**3) / 3 * w]
    np.testing.assert_allclose(m, closed, rtol=1e-13, atol=1e-16)


@pytest.mark.filterwarnings("ignore::scipy.integrate.IntegrationWarning")
def test_moments_against_dblquad():
    tri = np.array([[0.1, -0.2], [0.9, 0.3], [-0.4, 0.7]])
    got = integrate.moments(*pack([tri]))[0]
    p0, e1, e2 = tri[0], tri[1] - tri[0], tri[2] - tri[0]
    jac = abs(e1[0] * e2[1] - e1[1] * e2[0])
    funcs = [lambda x, y: 1.0, lambda x, y: x, lambda x, y: y, lambda x, y: x * x, lambda x, y: x * y, lambda x, y: y * y]
    for k, g in enumerate(funcs):
        val = sint.dblquad(lambda v, u: g(*(p0 + u * e1 + v * e2)), 0, 1, 0, lambda u: 1 - u, epsabs=0, epsrel=1e-13)[0]
        assert got[k] == pytest.approx(jac * val, rel=1e-12, abs=1e-15)


def test_moments_clockwise_rows_are_negative_and_translation_follows_parallel_axis():
    rng = np.random.default_rng(23)
    poly = random_convex(rng, 9)
    m_ccw = integrate.moments(*pack([poly]))[0]
    m_cw = integrate.moments(*pack([poly[::-1]]))[0]
    np.testing.assert_allclose(m_cw, -m_ccw, rtol=1e-13)
    shift = np.array([0.7, -1.3])
    m_moved = integrate.moments(*pack([poly + shift]))[0]
    area, sx, sy, sxx, sxy, syy = m_ccw
    dx, dy = shift
    expected = [area, sx + dx * area, sy + dy * area, sxx + 2 * dx * sx + dx * dx * area, sxy + dx * sy + dy * sx + dx * dy * area, syy + 2 * dy * sy + dy * dy * area]
    np.testing.assert_allclose(m_moved, expected, rtol=1e-12)


# --------------------------------------------------------------------------
# radial_moments
# --------------------------------------------------------------------------


RADIAL_CASES = {
    # polygon, origin
    "origin inside": (np.array([[-0.3, -0.4], [0.8, -0.1], [0.5, 0.6], [-0.2, 0.5]]), (0.1, 0.05)),
    "origin outside": (np.array([[0.4, 0.2], [1.3, 0.3], [0.9, 1.1]]), (-0.5, -0.3)),
    "origin on a vertex": (np.array([[0.0, 0.0], [1.0, 0.2], [0.6, 0.9], [-0.1, 0.5]]), (0.6, 0.9)),
    "origin on an edge": (np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]]), (0.3, 0.0)),
    "origin on an edge's extension": (np.array([[0.2, 0.1], [1.0, 0.1], [0.4, 0.8]]), (-0.7, 0.1)),
}


@pytest.mark.parametrize("case", list(RADIAL_CASES))
def test_radial_moments_match_polar_quadrature(case):
    poly, origin = RADIAL_CASES[case]
    got = integrate.radial_moments(*pack([poly]), origin)[0]
    expected = polar_radial(poly, origin)
    scale = np.abs(expected).max()
    assert np.all(np.abs(got - expected) <= 1e-9 * scale), (got, expected)
    assert got[0] == pytest.approx(expected[0], rel=1e-9)


@pytest.mark.filterwarnings("ignore::scipy.integrate.IntegrationWarning")  # the kink of r at an inside origin
@pytest.mark.parametrize(
    "tri,origin",
    [
        ([[0.0, 0.0], [1.0, 0.1], [0.2, 0.8]], (-0.5, -0.3)),
        ([[0.0, 0.0], [1.0, 0.1], [0.2, 0.8]], (2.0, 0.4)),
        ([[0.0, 0.0], [1.0, 0.1], [0.2, 0.8]], (0.3, 0.25)),
        # small and far (5000 sizes away): the fan's triangles cancel to 4 digits
        ([[0.0, 0.0], [0.01, 0.0], [0.0, 0.01]], (30.0, -40.0)),
    ],
)
def test_radial_moments_of_a_triangle_match_dblquad(tri, origin):
    tri = np.array(tri)
    got = integrate.radial_moments(*pack([tri]), origin)[0]
    expected = dblquad_radial(tri, origin)
    np.testing.assert_allclose(got, expected, rtol=1e-9, atol=1e-9 * np.abs(expected).max())


def test_radial_moments_random_batch_match_polar_quadrature():
    rng = np.random.default_rng(31)
    polys = [random_convex(rng, int(rng.integers(3, 9)), center=rng.uniform(-1, 1, 2), scale=0.6) for _ in range(12)]
    origin = rng.uniform(-1, 1, 2)
    got = integrate.radial_moments(*pack(polys, fill=-7.5), origin)
    for i, p in enumerate(polys):
        expected = polar_radial(p, origin)
        assert np.all(np.abs(got[i] - expected) <= 1e-9 * np.abs(expected).max())


@pytest.mark.parametrize("which", ["moments", "radial_moments"])
def test_nan_in_unused_slots_is_ignored(which):
    tri = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]])
    square = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
    polys, counts = pack([tri, square], fill=np.nan)
    assert polygon.signed_areas(polys, counts).tolist() == [0.5, 1.0]
    if which == "moments":
        got, expected = integrate.moments(polys, counts)[0], polygon_quadratic_moments(tri)
    else:
        got, expected = integrate.radial_moments(polys, counts, (0.2, 0.2))[0], polar_radial(tri, (0.2, 0.2))
    np.testing.assert_allclose(got, expected, rtol=1e-12)


def test_radial_mean_of_a_square_pad_is_the_closed_form():
    s = 0.04
    square = np.array([[-s / 2, -s / 2], [s / 2, -s / 2], [s / 2, s / 2], [-s / 2, s / 2]])
    got = integrate.radial_moments(*pack([square]), (0.0, 0.0))[0]
    assert got[0] / s**2 == pytest.approx(s / 6 * (math.sqrt(2) + math.log(1 + math.sqrt(2))), rel=1e-13)
    assert abs(got[1]) < 1e-20 and abs(got[2]) < 1e-20
    # the same square split into its four quarter triangles, as a batch
    quarters = [np.array([[0.0, 0.0], square[k], square[(k + 1) % 4]]) for k in range(4)]
    parts = integrate.radial_moments(*pack(quarters), (0.0, 0.0))
    np.testing.assert_allclose(parts.sum(axis=0)[0], got[0], rtol=1e-13)


@pytest.mark.parametrize("n", [6, 64, 2048])
def test_radial_mean_of_regular_polygon_and_disc_limit(n):
    a = 0.01
    poly = regular_polygon(n, a, phase=0.3)
    got = integrate.radial_moments(*pack([poly]), (0.0, 0.0))[0]
    # N isosceles triangles of apothem h: int r dA = N h^3 / 3 * int sec^3 over (-pi/N, pi/N)
    alpha = math.pi / n
    h = a * math.cos(alpha)
    sec, tan = 1 / math.cos(alpha), math.tan(alpha)
    exact = n * h**3 / 3 * (sec * tan + math.log(sec + tan))
    assert got[0] == pytest.approx(exact, rel=1e-12)
    area = 0.5 * n * a * a * math.sin(2 * alpha)
    if n >= 2048:
        assert got[0] / area == pytest.approx(2 * a / 3, rel=1e-5)
    # off-centre disc: int r about the centre is unchanged by moving both
    moved = integrate.radial_moments(*pack([poly + [0.3, -0.2]]), (0.3, -0.2))[0]
    np.testing.assert_allclose(moved, got, rtol=1e-9, atol=1e-9 * got[0])


def test_radial_moments_rotation_invariance():
    rng = np.random.default_rng(41)
    poly = random_convex(rng, 8, center=(0.4, 0.1))
    for origin in [np.zeros(2), np.array([1.7, -0.6])]:
        base = integrate.radial_moments(*pack([poly]), origin)[0]
        for angle in rng.uniform(0, 2 * np.pi, 5):
            c, s = math.cos(angle), math.sin(angle)
            rot = np.array([[c, -s], [s, c]])
            turned = (poly - origin) @ rot.T + origin
            got = integrate.radial_moments(*pack([turned]), origin)[0]
            assert got[0] == pytest.approx(base[0], rel=1e-12)
            np.testing.assert_allclose(got[1:], rot @ base[1:], rtol=0, atol=1e-12 * np.abs(base).max())


def test_radial_moments_additive_over_a_split_and_ignore_padding():
    rng = np.random.default_rng(42)
    poly = random_convex(rng, 10)
    origin = rng.uniform(-1, 1, 2)
    whole = integrate.radial_moments(*pack([poly]), origin)[0]
    # the polygon and its fan triangles in one batch, padded with garbage
    fan = [np.array([poly[0], poly[k], poly[k + 1]]) for k in range(1, len(poly) - 1)]
    batch = integrate.radial_moments(*pack([poly] + fan, fill=123.0), origin)
    np.testing.assert_allclose(batch[0], whole, rtol=1e-14)
    np.testing.assert_allclose(batch[1:].sum(axis=0), whole, rtol=1e-12, atol=1e-13)
    # a repeated vertex (zero-length edge) changes nothing
    doubled = np.insert(poly, 3, poly[3], axis=0)
    np.testing.assert_allclose(integrate.radial_moments(*pack([doubled]), origin)[0], whole, rtol=1e-13)
