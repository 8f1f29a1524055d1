"""The compiled convex hull of `quality/hull.py` against scipy's Qhull: the same inradius
about 0, the same facet planes (as sets), every point inside every facet; its certificate
against surfaces broken on purpose; degenerate inputs as scipy's path gives them.

No timing is asserted here (the hull's speed is measured with the general solver's).
"""

import numpy as np
import pytest
from scipy.spatial import ConvexHull, QhullError

from softgrasp_cli.quality import hull as H
from softgrasp_cli.quality.hull import GrowingHull, inradius


def shell(rng, n, lo=0.9, hi=1.0):
    """(n, 3) points of random directions at radii in [lo, hi]."""
    u = rng.normal(size=(n, 3))
    return u / np.linalg.norm(u, axis=1)[:, None] * rng.uniform(lo, hi, (n, 1))


def cube_grid(k, centre=(0.1, -0.2, 0.05)):
    """The k x k x k grid on the cube [-1, 1]^3 shifted by ``centre``: many coplanar and
    collinear points on each face and edge."""
    t = np.linspace(-1.0, 1.0, k)
    g = np.stack(np.meshgrid(t, t, t), axis=-1).reshape(-1, 3)
    return g + np.array(centre)


def qhull(points):
    """scipy's inradius about 0 and its (f, 4) facet planes (unit normal, distance)."""
    eq = ConvexHull(points).equations
    return max(0.0, float(np.min(-eq[:, 3]))), np.column_stack([eq[:, :3], -eq[:, 3]])


def distinct(planes, tol=1e-9):
    """The distinct rows of (f, 4) planes (equal within tol), lexicographically sorted."""
    out = []
    for p in planes[np.lexsort(planes.T[::-1])]:
        if not any(np.abs(p - q).max() <= tol for q in out):
            out.append(p)
    return np.array(out)


def assert_is_qhulls(points, found):
    """The four returns of `inradius` or `GrowingHull.update` against scipy's hull of points."""
    q, normals, dist, centroids = found
    q_ref, planes_ref = qhull(points)
    scale = np.abs(points).max()
    assert q == pytest.approx(q_ref, rel=1e-12, abs=1e-15 * scale)
    assert np.allclose(np.linalg.norm(normals, axis=1), 1.0, rtol=0, atol=1e-14)
    mine = distinct(np.column_stack([normals, dist / scale]))
    ref = distinct(np.column_stack([planes_ref[:, :3], planes_ref[:, 3] / scale]))
    assert mine.shape == ref.shape and np.abs(mine - ref).max() <= 1e-9
    # every point below every facet, every centroid on its own
    assert np.max(points @ normals.T - dist) <= 1e-12 * scale
    assert np.abs((normals * centroids).sum(1) - dist).max() <= 1e-13 * scale


def compiled(points):
    """`inradius`'s returns from the compiled hull alone (None where it declines)."""
    return H._Hull(len(points)).add(points)


@pytest.mark.parametrize("n", [4, 7, 12, 60, 700, 3000])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_shell_is_qhulls(n, seed):
    rng = np.random.default_rng(seed)
    if n == 4:  # a tetrahedron about 0
        points = np.array([[1, 1, 1], [1, -1, -1], [-1, 1, -1], [-1, -1, 1]]) + rng.uniform(-0.1, 0.1, (4, 3))
    elif n < 60:  # a turned octahedron's corners keep 0 inside
        turn, _ = np.linalg.qr(rng.normal(size=(3, 3)))
        points = np.concatenate([np.eye(3), -np.eye(3)]) @ turn.T * 0.95
        points = np.concatenate([points, shell(rng, n - 6)])
    else:
        points = shell(rng, n)
    found = compiled(points)
    assert found is not None
    assert_is_qhulls(points, found)
    assert_is_qhulls(points, inradius(points))


@pytest.mark.parametrize("axes", [(1.0, 0.3, 0.1), (1.0, 1e-2, 1e-3), (5e-3, 1.0, 2e-3)])
@pytest.mark.parametrize("scale", [1e-4, 1.0, 30.0])
def test_ellipsoids_are_qhulls(axes, scale):
    rng = np.random.default_rng(7)
    points = shell(rng, 800, 0.5, 1.0) * np.array(axes) * scale
    found = compiled(points)
    assert found is not None
    assert_is_qhulls(points, found)


@pytest.mark.parametrize("k", [2, 3, 5, 9])
def test_cube_with_coplanar_points_is_qhulls(k):
    # the faces' planes are exact (grid coordinates), so the planes agree as sets however
    # each face is cut into triangles; the inradius is the nearest face's distance
    points = cube_grid(k)
    found = inradius(points)
    assert_is_qhulls(points, found)
    assert found[0] == pytest.approx(0.8, rel=1e-14)
    assert compiled(points) is not None


def test_duplicated_points_are_qhulls():
    rng = np.random.default_rng(3)
    base = shell(rng, 300)
    points = np.concatenate([base, base[::3], base[:50], base[::7]])
    rng.shuffle(points)
    found = compiled(points)
    assert found is not None
    assert_is_qhulls(points, found)


@pytest.mark.parametrize("thickness", [1e-3, 1e-6, 1e-9])
def test_points_near_a_plane_are_qhulls(thickness):
    # a thin slab about 0: the inradius is about the slab's half thickness
    rng = np.random.default_rng(11)
    xy = rng.uniform(-1, 1, (600, 2))
    points = np.column_stack([xy, thickness * rng.uniform(-1, 1, 600)])
    points[:2, 2] = [-thickness, thickness]
    assert_is_qhulls(points, inradius(points))


def reference_growth(steps, keep_above):
    """The points `GrowingHull.update` keeps after each step, chosen as its docstring says."""
    kept, count = None, 0
    for pts in steps:
        new = pts[count:]
        if keep_above is not None and len(pts) > H.KEEP_ABOVE_FROM:
            far = (new * new).sum(1) >= keep_above * keep_above
            if kept is not None or far.sum() >= 4:
                new = new[far]
        kept = new if kept is None else np.concatenate([kept, new])
        count = len(pts)
        yield kept


@pytest.mark.parametrize("keep_above", [None, 0.7])
@pytest.mark.parametrize("walk", [True, False])
def test_growing_hull_in_steps_is_qhulls(keep_above, walk, monkeypatch):
    # new points inside, just outside, far outside and on the hull's planes; the walk to
    # the facet above a new point and the plain search give the same hulls
    if not walk:
        monkeypatch.setattr(H._Hull, "add", lambda self, new, add=H._Hull.add: (setattr(self, "_walk", False), add(self, new))[1])
    rng = np.random.default_rng(5)
    pts = shell(rng, 400, 0.5, 1.0)
    steps = [pts]
    for r in [(0.3, 0.8), (0.95, 1.05), (1.0, 1.2), (1.1, 1.15), (0.2, 1.3)]:
        pts = np.concatenate([pts, shell(rng, 60, *r)])
        steps.append(pts)
    pts = np.concatenate([pts, pts[-10:], 1.3 * cube_grid(3)])  # duplicates, coplanar points
    steps.append(pts)
    hull = GrowingHull()
    try:
        for pts, kept in zip(steps, reference_growth(steps, keep_above)):
            found = hull.update(pts, keep_above)
            assert hull._qhull is None  # the compiled hull held them all
            assert_is_qhulls(kept, found)
    finally:
        hull.close()


def test_growing_hull_from_too_few_points():
    # below 4 points no hull and no count kept: the next call starts from all the points
    rng = np.random.default_rng(8)
    pts = shell(rng, 30)
    hull = GrowingHull()
    assert hull.update(pts[:3]) == (0.0, None, None, None)
    assert_is_qhulls(pts[:10], hull.update(pts[:10]))
    assert_is_qhulls(pts, hull.update(pts))


def test_coplanar_and_too_few_points_as_scipy():
    # Qhull fails on these: no hull and no bound, as before
    rng = np.random.default_rng(4)
    flat = np.column_stack([rng.uniform(-1, 1, (50, 2)), np.zeros(50)])
    with pytest.raises(QhullError):
        ConvexHull(flat)
    assert inradius(flat) == (0.0, None, None, None)
    assert compiled(flat) is None
    assert inradius(flat[:3]) == (0.0, None, None, None)
    line = np.outer(np.linspace(-1, 1, 20), [1.0, 2.0, 3.0])
    assert inradius(line) == (0.0, None, None, None)
    assert GrowingHull().update(flat) == (0.0, None, None, None)
    bad = shell(rng, 50)
    bad[40, 1] = np.nan  # not a point: Qhull refuses, and so no bound
    with pytest.raises(ValueError):
        ConvexHull(bad)
    assert inradius(bad) == (0.0, None, None, None)
    hull = GrowingHull()
    assert_is_qhulls(bad[:20], hull.update(bad[:20]))
    assert hull.update(bad) == (0.0, None, None, None)


@pytest.mark.parametrize("shift", [1.0, 1.5, 3.0])
def test_origin_on_or_outside_is_scipys(shift):
    # 0 on a face (shift 1) or outside: the certificate's winding number fails, Qhull's
    # hull is returned, its inradius 0
    points = cube_grid(3) - np.array([0.1, -0.2, 0.05]) + np.array([shift, 0.0, 0.0])
    assert compiled(points) is None
    q, normals, dist, centroids = inradius(points)
    q_ref, planes = qhull(points)
    assert q == q_ref == 0.0
    assert np.array_equal(np.column_stack([normals, dist]), planes)


def test_certificate_rejects_broken_surfaces():
    # the winding number about 0 and the edge pairing, each broken on purpose
    rng = np.random.default_rng(9)
    points = shell(rng, 200)
    hull = H._Hull(len(points))
    assert hull.add(points) is not None

    def certified():
        return H._certify(hull.P, hull.radius, hull.fi, hull.ff, hull.meta, H.FOLD_EPS)[0]

    live = np.flatnonzero(hull.fi[: hull.meta[H._TOP], 0] >= 0)
    assert certified()
    f = live[0]
    saved = hull.fi[f].copy(), hull.ff[f].copy()
    hull.fi[f, [1, 2]] = hull.fi[f, [2, 1]]  # one triangle turned over
    hull.ff[f, H._SOLID] = np.nan
    assert not certified()
    hull.fi[f], hull.ff[f] = saved
    assert certified()
    hull.fi[f, H._NBR] = live[-1]  # one neighbour wrong
    assert not certified()
    hull.fi[f] = saved[0]
    assert certified()
    hull.P[: len(points)] += np.array([3.0, 0.0, 0.0])  # 0 outside: winding number 0
    hull.radius[: len(points)] = np.linalg.norm(hull.P[: len(points)], axis=1)
    hull.ff[:, H._SOLID] = np.nan
    assert not certified()


@pytest.mark.parametrize("seed", range(6))
def test_inradius_is_a_lower_bound_of_the_support(seed):
    # independent of any hull code: the ball of the returned radius lies in the hull, so
    # every direction's support value max_i u . p_i is at least the radius
    rng = np.random.default_rng(seed)
    points = shell(rng, 500, 0.2, 1.0) * rng.uniform(0.1, 1.0, 3) + rng.uniform(-0.05, 0.05, 3)
    q = inradius(points)[0]
    dirs = H.fibonacci_sphere(4000)
    assert q > 0 and np.min((points @ dirs.T).max(axis=0)) >= q * (1 - 1e-12)
