"""The compiled contact kernels against independent references: numpy's own sums, the
Green's-theorem and radial moments written with numpy, scipy's connected components, and shapely's
polygon differences for the hidden-surface removal.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from shapely.geometry import Polygon, box
from shapely.ops import unary_union

import trimesh
from softgrasp_cli.contact import adjacency, integrate, occlusion


@pytest.mark.parametrize("n", list(range(0, 40)) + [127, 128, 129, 200, 1000, 4097])
def test_numpy_sum_is_numpys_to_the_bit(n):
    rng = np.random.default_rng(n)
    values = rng.normal(size=n) * 10.0 ** rng.uniform(-8, 8, n)
    assert integrate.numpy_sum(values, 0, n) == values.sum()
    rows = rng.normal(size=(7, n))
    assert [integrate.numpy_sum(r, 0, n) for r in rows] == rows.sum(axis=1).tolist()


def green_moments(polygons, counts):
    """The moments as numpy adds them, slot by slot over the padded width."""
    cap = polygons.shape[1]
    live = np.arange(cap)[None, :] < counts[:, None]
    nxt = (np.arange(cap)[None, :] + 1) % np.maximum(counts, 1)[:, None]
    p = np.where(live[..., None], polygons, 0.0)
    q = np.where(live[..., None], np.take_along_axis(polygons, nxt[..., None], axis=1), 0.0)
    x0, y0, x1, y1 = p[..., 0], p[..., 1], q[..., 0], q[..., 1]
    cr = np.where(live, x0 * y1 - x1 * y0, 0.0)
    return np.stack([cr.sum(axis=1) / 2.0, ((x0 + x1) * cr).sum(axis=1) / 6.0, ((y0 + y1) * cr).sum(axis=1) / 6.0,
                     ((x0 * x0 + x0 * x1 + x1 * x1) * cr).sum(axis=1) / 12.0,
                     ((x0 * y1 + 2.0 * x0 * y0 + 2.0 * x1 * y1 + x1 * y0) * cr).sum(axis=1) / 24.0,
                     ((y0 * y0 + y0 * y1 + y1 * y1) * cr).sum(axis=1) / 12.0], axis=1)


@pytest.mark.parametrize("cap", [3, 7, 8, 9, 20, 140])
def test_moments_equal_greens_theorem_in_numpy_to_the_bit(cap):
    rng = np.random.default_rng(cap)
    counts = rng.integers(0, cap + 1, 300)
    angles = np.sort(rng.uniform(0, 2 * np.pi, (300, cap)), axis=1)
    polygons = 0.01 * np.stack([np.cos(angles), np.sin(angles)], axis=-1) + rng.normal(size=(300, 1, 2)) * 0.003
    polygons[np.arange(cap)[None, :] >= counts[:, None]] = 7.0  # unused slots hold anything
    assert np.array_equal(integrate.moments(polygons, counts), green_moments(polygons, counts))



def polar_radial_in_numpy(polygons, counts, origin):
    """The radial moments as numpy computes them, every edge at once: ``r l + d^2 asinh(l/d)``
    along each edge, times the edge line's signed distance (signed polar triangles)."""
    cap = polygons.shape[1]
    live = np.arange(cap)[None, :] < counts[:, None]
    nxt = (np.arange(cap)[None, :] + 1) % np.maximum(counts, 1)[:, None]
    shifted = polygons - origin
    p = np.where(live[..., None], shifted, 0.0)
    q = np.where(live[..., None], np.take_along_axis(shifted, nxt[..., None], axis=1), 0.0)
    x0, y0, x1, y1 = p[..., 0], p[..., 1], q[..., 0], q[..., 1]
    ex, ey = x1 - x0, y1 - y0
    length = np.hypot(ex, ey)
    live = live & (length > 0.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        ex, ey = np.where(live, ex / length, 0.0), np.where(live, ey / length, 0.0)
        l0, l1 = x0 * ex + y0 * ey, x1 * ex + y1 * ey
        ds = x0 * ey - y0 * ex
        d, d2 = np.abs(ds), ds * ds
        r0, r1 = np.hypot(x0, y0), np.hypot(x1, y1)
        big = live & (d > 0.0)
        asinh = [np.arcsinh(np.where(big, l / d, 0.0)) for l in (l0, l1)]
        delta = np.where(big, (r1 * l1 + d2 * asinh[1]) - (r0 * l0 + d2 * asinh[0]), 0.0)
        cubes = np.where(big, r1**3 - r0**3, 0.0)
    fx, fy = x0 - l0 * ex, y0 - l0 * ey
    return np.stack([(ds * delta).sum(axis=1) / 6.0, (ds * (delta * fx / 8.0 + cubes * ex / 12.0)).sum(axis=1),
                     (ds * (delta * fy / 8.0 + cubes * ey / 12.0)).sum(axis=1)], axis=1)


@pytest.mark.parametrize("cap", [3, 7, 8, 9, 20, 140])
def test_radial_moments_equal_numpys_to_the_bit(cap):
    rng = np.random.default_rng(100 + cap)
    counts = rng.integers(0, cap + 1, 300)
    angles = np.sort(rng.uniform(0, 2 * np.pi, (300, cap)), axis=1)
    polygons = 0.01 * np.stack([np.cos(angles), np.sin(angles)], axis=-1) + rng.normal(size=(300, 1, 2)) * 0.003
    polygons[:, 1] = np.where(rng.random((300, 1)) < 0.1, polygons[:, 0], polygons[:, 1])  # repeated corners
    polygons[np.arange(cap)[None, :] >= counts[:, None]] = -3.0
    for origin in (np.zeros(2), polygons[0, 0].copy(), np.array([0.004, -0.002])):
        got = integrate.radial_moments(polygons, counts, origin)
        assert np.array_equal(got, polar_radial_in_numpy(polygons, counts, origin))


@pytest.mark.parametrize("k", [0, 1, 2, 5, 33, 260, 5000])
def test_one_product_rounds_as_a_stack_of_products(k):
    """placement.project and patch._folds take a (k, 3, 3) stack through one (3k, 3) product:
    BLAS rounds each element the same either way."""
    rng = np.random.default_rng(k)
    corners = rng.normal(size=(k, 3, 3)) * 0.05
    frame = np.linalg.qr(rng.normal(size=(3, 3)))[0]
    assert np.array_equal((corners.reshape(-1, 3) @ frame.T).reshape(-1, 3, 3), corners @ frame.T)
    assert np.array_equal((corners.reshape(-1, 3) @ frame[0]).reshape(-1, 3), corners @ frame[0])


def test_press_sums_equal_numpys_to_the_bit():
    from softgrasp_cli.contact.patch import _load

    rng = np.random.default_rng(4)
    for k in (0, 1, 7, 8, 9, 130, 1000):
        a, b, c = rng.normal(size=(3, k)) * np.array([[1e-3], [0.5], [0.5]])
        m = rng.normal(size=(k, 6)) * 1e-6
        area_, sx, sy, sxx, sxy, syy = m.T
        expected = ((a * area_ + b * sx + c * sy).sum(), np.sum(a * sx + b * sxx + c * sxy),
                    np.sum(a * sy + b * sxy + c * syy),
                    (a * a * area_ + 2 * a * b * sx + 2 * a * c * sy + b * b * sxx + 2 * b * c * sxy
                     + c * c * syy).sum(), area_.sum())
        assert _load(a, b, c, m, True) == expected
        assert _load(a, b, c, m, False)[0] == expected[0]

def test_region_labels_equal_scipys_components():
    mesh = trimesh.creation.icosphere(subdivisions=4)
    faces = np.asarray(mesh.faces)
    indptr, indices = adjacency.face_adjacency_csr(adjacency.half_edges(faces), len(faces))
    rng = np.random.default_rng(2)
    for _ in range(100):
        members = np.flatnonzero(rng.random(len(faces)) < rng.uniform(0.05, 0.9))
        if len(members) == 0:
            continue
        where = {f: i for i, f in enumerate(members)}
        pairs = [(where[f], where[g]) for f in members for g in indices[indptr[f]:indptr[f + 1]] if g in where]
        a, b = np.array(pairs, dtype=np.int64).reshape(-1, 2).T
        graph = coo_matrix((np.ones(len(a)), (a, b)), shape=(len(members), len(members)))
        expected = connected_components(graph, directed=False)[1]
        assert np.array_equal(adjacency.regions(indptr, indices, members), expected)


def _nearer(plane_j, plane_i, bound=10.0):
    """Shapely half-plane where piece j's depth is below piece i's."""
    d = np.asarray(plane_j) - np.asarray(plane_i)
    if abs(d[1]) + abs(d[2]) == 0.0:
        return box(-bound, -bound, bound, bound) if d[0] < 0.0 else Polygon()
    # d0 + d1 x + d2 y < 0: a big square cut by the line
    corners = np.array([[-bound, -bound], [bound, -bound], [bound, bound], [-bound, bound]])
    keep = corners @ d[1:] + d[0] < 0.0
    pts = []
    for k in range(4):
        p, q = corners[k], corners[(k + 1) % 4]
        fp, fq = p @ d[1:] + d[0], q @ d[1:] + d[0]
        if keep[k]:
            pts.append(p)
        if (fp < 0.0) != (fq < 0.0):
            pts.append(p + fp / (fp - fq) * (q - p))
    return Polygon(pts) if len(pts) >= 3 else Polygon()


@pytest.mark.parametrize("seed", range(4))
def test_hidden_surface_removal_matches_shapely(seed):
    rng = np.random.default_rng(seed)
    n = 12
    pieces = np.zeros((n, 3, 2))
    for i in range(n):
        tri = rng.uniform(-1.0, 1.0, (3, 2)) * 0.01 + rng.uniform(-0.005, 0.005, 2)
        d1, d2 = tri[1] - tri[0], tri[2] - tri[0]
        if d1[0] * d2[1] - d1[1] * d2[0] < 0:
            tri = tri[[0, 2, 1]]
        pieces[i] = tri
    counts = np.full(n, 3)
    plane = np.column_stack([rng.uniform(0.0, 0.002, n), rng.uniform(-0.2, 0.2, (n, 2))])
    kept, kept_counts, parent = occlusion.visible(pieces, counts, np.arange(n), plane)
    area = np.zeros(n)
    np.add.at(area, parent, [Polygon(p[:c]).area if c >= 3 else 0.0 for p, c in zip(kept, kept_counts)])
    for i in range(n):
        own = Polygon(pieces[i])
        hidden = unary_union([Polygon(pieces[j]).intersection(own).intersection(_nearer(plane[j], plane[i]))
                              for j in range(n) if j != i])
        assert area[i] == pytest.approx(own.difference(hidden).area, rel=1e-9, abs=1e-16)
