"""Tilings of the sphere of directions by spherical triangles, and the bound they give
(docs/quality.md, "Which method").

A triangle is refined by its edges' great-circle midpoints; an edge split once keeps its
midpoint for the neighbour (T-junctions are allowed: the children of a triangle tile it,
whatever its neighbours do). With a point ``rho_j u_j`` of a convex set ``K`` containing 0
on each vertex direction, the tetrahedron of 0 and a triangle's three points lies in ``K``,
so along every direction of the triangle the radial function of ``K`` is at least the
distance from 0 to the triangle of its three points (`triangle_distances`): the least
distance over a tiling bounds the inradius of ``K`` about 0 from below.
"""

from __future__ import annotations

import numpy as np

from ...frames import cross_rows


def triangle_distances(P, F):
    """Distance from 0 to each triangle F (k, 3) of points P (n, 3) (the closest point of
    the triangle: its plane's foot when inside, else the nearest edge)."""
    A, B, C = P[F[:, 0]], P[F[:, 1]], P[F[:, 2]]
    ab, ac = B - A, C - A
    nrm = cross_rows(ab, ac)
    ln2 = (nrm * nrm).sum(1)
    with np.errstate(invalid="ignore", divide="ignore"):
        # barycentric coordinates of the foot of 0 on the plane
        bb = (cross_rows(ac, A) * nrm).sum(1) / ln2
        cc = (cross_rows(A, ab) * nrm).sum(1) / ln2
        out = np.abs((nrm * A).sum(1)) / np.sqrt(ln2)
    outside = ~((bb >= 0.0) & (cc >= 0.0) & (bb + cc <= 1.0) & (ln2 > 0.0))
    if outside.any():
        k = int(outside.sum())
        S = np.concatenate([A[outside], B[outside], C[outside]])
        E = np.concatenate([B[outside], C[outside], A[outside]])
        out[outside] = _segment_distances(S, E).reshape(3, k).min(axis=0)
    return out


def _segment_distances(A, B):
    d = B - A
    dd = (d * d).sum(1)
    with np.errstate(invalid="ignore", divide="ignore"):
        t = np.clip(np.where(dd > 0.0, -(A * d).sum(1) / dd, 0.0), 0.0, 1.0)
    x = A + t[:, None] * d
    return np.sqrt((x * x).sum(1))


class SphereTiling:
    """A tiling of the sphere by spherical triangles, refined by edge midpoints.

    ``V`` (n, 3) unit directions, ``F`` (k, 3) triangles; an edge split once keeps its
    midpoint, so a neighbour split later reuses it (T-junctions are allowed: the children
    of a triangle tile it whatever its neighbours do).
    """

    def __init__(self, V, F):
        self.V, self.F = V, F
        self._mid = {}  # edge key lo * 2^31 + hi -> midpoint vertex

    def split(self, F):
        """Children (4k, 3) of the triangles F (k, 3), the new midpoints' vertex indices
        (3k,) (edges 01, 12, 20 in turn) and their edges' ends (3k, 2); new midpoints are
        appended to V."""
        a = F.T.ravel()
        b = F[:, [1, 2, 0]].T.ravel()
        uk, inv = np.unique((np.minimum(a, b) << 31) | np.maximum(a, b), return_inverse=True)
        mid_of, n = self._mid, len(self.V)
        ids, fresh = [], []
        for x in uk.tolist():
            j = mid_of.get(x)
            if j is None:
                j = mid_of[x] = n + len(fresh)
                fresh.append(x)
            ids.append(j)
        mids = np.array(ids, dtype=np.int64)[inv.ravel()]
        if fresh:
            fk = np.array(fresh, dtype=np.int64)
            m = self.V[fk >> 31] + self.V[fk & ((1 << 31) - 1)]
            self.V = np.concatenate([self.V, m / np.sqrt((m * m).sum(1, keepdims=True))])
        k = len(F)
        m01, m12, m20 = mids[:k], mids[k:2 * k], mids[2 * k:]
        child = np.empty((4 * k, 3), dtype=np.int64)
        child[:k, 0], child[:k, 1], child[:k, 2] = F[:, 0], m01, m20
        child[k:2 * k, 0], child[k:2 * k, 1], child[k:2 * k, 2] = m01, F[:, 1], m12
        child[2 * k:3 * k, 0], child[2 * k:3 * k, 1], child[2 * k:3 * k, 2] = m20, m12, F[:, 2]
        child[3 * k:, 0], child[3 * k:, 1], child[3 * k:, 2] = m01, m12, m20
        return child, mids, np.stack([a, b], axis=1)


def icosphere(level):
    """Unit vertices (n, 3) and triangles (k, 3) of a subdivided icosahedron."""
    g = (1.0 + 5.0**0.5) / 2.0
    v = np.array([[-1, g, 0], [1, g, 0], [-1, -g, 0], [1, -g, 0], [0, -1, g], [0, 1, g],
                  [0, -1, -g], [0, 1, -g], [g, 0, -1], [g, 0, 1], [-g, 0, -1], [-g, 0, 1]], dtype=float)
    f = np.array([[0, 11, 5], [0, 5, 1], [0, 1, 7], [0, 7, 10], [0, 10, 11], [1, 5, 9], [5, 11, 4],
                  [11, 10, 2], [10, 7, 6], [7, 1, 8], [3, 9, 4], [3, 4, 2], [3, 2, 6], [3, 6, 8],
                  [3, 8, 9], [4, 9, 5], [2, 4, 11], [6, 2, 10], [8, 6, 7], [9, 8, 1]])
    v /= np.linalg.norm(v, axis=1, keepdims=True)
    tiling = SphereTiling(v, f)
    for _ in range(level):
        tiling.F = tiling.split(tiling.F)[0]
    return tiling.V, tiling.F


def _generic_rotation():
    """A fixed rotation (quaternion w, x, y, z below) turning the grid off the coordinate axes,
    along which hand-made grasps put their symmetry axes: there the cones degenerate."""
    w, x, y, z = np.array([0.9, 0.31, -0.27, 0.17]) / np.linalg.norm([0.9, 0.31, -0.27, 0.17])
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


#: The starting tiling: the icosahedron subdivided twice (162 directions), and a coarser one
#: (42), both turned off the coordinate axes by a fixed rotation.
START_V, START_F = icosphere(2)
START_V = START_V @ _generic_rotation().T
COARSE_V, COARSE_F = icosphere(1)
COARSE_V = COARSE_V @ _generic_rotation().T
for _a in (START_V, START_F, COARSE_V, COARSE_F):
    _a.setflags(write=False)
