"""Convex hulls about the origin: the inradius of a point set's hull, and the near-uniform
directions that probe one (docs/quality.md, "The lower bound")."""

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
