"""Convex hulls about the origin: the inradius of a point set's hull (at once, or of a set
that grows), and the near-uniform directions that probe one (docs/quality.md, "The lower
bound")."""

from __future__ import annotations

import numpy as np
from scipy.spatial import ConvexHull, QhullError

#: Below this many points the hull is built from all of them: dropping the inner ones only
#: pays where Qhull has many points to sort.
KEEP_ABOVE_FROM = 64


def fibonacci_sphere(n):
    """(n, 3) nearly uniform unit directions (deterministic)."""
    i = np.arange(n) + 0.5
    z = 1.0 - 2.0 * i / n
    phi = i * np.pi * (3.0 - np.sqrt(5.0))
    r = np.sqrt(1.0 - z * z)
    return np.stack([r * np.cos(phi), r * np.sin(phi), z], axis=1)


def inradius(points, keep_above=None):
    """Inradius about 0 of the convex hull of points (k, 3).

    Returns the inradius (0 when 0 is not strictly inside), and per facet the outward unit
    normals (f, 3), distances from 0 (f,) and centroids (f, 3); None without a hull.
    With ``keep_above`` (a radius r), points with ``|x| < r`` are left out first: if the
    hull of the others reaches r they lie inside it and the hull is the same; if not, its
    inradius (below r) is still a lower bound.
    """
    if keep_above is not None and len(points) > KEEP_ABOVE_FROM:
        far = (points * points).sum(1) >= keep_above * keep_above
        if far.sum() >= 4:
            points = points[far]
    if len(points) < 4:
        return 0.0, None, None, None
    try:
        hull = ConvexHull(points)
    except (QhullError, ValueError):
        return 0.0, None, None, None
    normals, dist = hull.equations[:, :3], -hull.equations[:, 3]
    centroids = points[hull.simplices].mean(axis=1)
    return max(0.0, float(np.min(dist))), normals, dist, centroids


class GrowingHull:
    """The convex hull of a point set that only grows, for its inradius about 0 after each
    growth (`inradius`'s returns).

    Qhull adds the new points to the hull it has (incremental mode) rather than building it
    again: where a few dozen points join several hundred, that is the cheaper. Call `close`
    when done (it frees Qhull's memory).
    """

    def __init__(self):
        self._hull, self._count = None, 0

    def update(self, points, keep_above=None):
        """Inradius, facet normals, distances and centroids (as `inradius`) of the hull of
        ``points`` (k, 3), whose first rows are the points of the previous call. With
        ``keep_above`` (a radius r) the new points with ``|x| < r`` are left out: the hull
        of any of the points is inside theirs, so its inradius is still a lower bound, and
        it is the same where the others' hull reaches r."""
        new = points[self._count :]
        if keep_above is not None and len(points) > KEEP_ABOVE_FROM:
            far = (new * new).sum(1) >= keep_above * keep_above
            if self._hull is not None or far.sum() >= 4:
                new = new[far]
        try:
            if self._hull is None:
                if len(new) < 4:
                    return 0.0, None, None, None
                self._hull = ConvexHull(new, incremental=True)
            elif len(new):
                self._hull.add_points(new)
        except (QhullError, ValueError):
            self.close()  # the next call builds it afresh from all the points
            return 0.0, None, None, None
        self._count = len(points)
        eq = self._hull.equations
        normals, dist = eq[:, :3], -eq[:, 3]
        centroids = self._hull.points[self._hull.simplices].mean(axis=1)
        return max(0.0, float(np.min(dist))), normals, dist, centroids

    def close(self):
        """Free Qhull's memory; the next `update` builds the hull afresh."""
        if self._hull is not None:
            self._hull.close()
        self._hull, self._count = None, 0
