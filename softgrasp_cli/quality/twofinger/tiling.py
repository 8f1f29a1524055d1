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

from ...compiled import kernel


def triangle_distances(P, F):
    """Distance from 0 to each triangle F (k, 3) of points P (n, 3) (the closest point of
    the triangle: its plane's foot when inside, else the nearest edge)."""
    out = np.empty(len(F))
    _triangle_distances(np.ascontiguousarray(P, dtype=np.float64), np.ascontiguousarray(F, dtype=np.int64), out)
    return out


# Compiled (`softgrasp_cli.compiled`): a round's few hundred triangles cost a few dozen
# numpy calls of a few microseconds each, the arithmetic far less.
@kernel
def _triangle_distances(P, F, out):
    for k in range(F.shape[0]):
        a, b, c = F[k, 0], F[k, 1], F[k, 2]
        A0, A1, A2 = P[a, 0], P[a, 1], P[a, 2]
        ab0, ab1, ab2 = P[b, 0] - A0, P[b, 1] - A1, P[b, 2] - A2
        ac0, ac1, ac2 = P[c, 0] - A0, P[c, 1] - A1, P[c, 2] - A2
        n0, n1, n2 = ab1 * ac2 - ab2 * ac1, ab2 * ac0 - ab0 * ac2, ab0 * ac1 - ab1 * ac0
        ln2 = n0 * n0 + n1 * n1 + n2 * n2
        if ln2 > 0.0:
            # barycentric coordinates of the foot of 0 on the plane
            bb = ((ac1 * A2 - ac2 * A1) * n0 + (ac2 * A0 - ac0 * A2) * n1 + (ac0 * A1 - ac1 * A0) * n2) / ln2
            cc = ((A1 * ab2 - A2 * ab1) * n0 + (A2 * ab0 - A0 * ab2) * n1 + (A0 * ab1 - A1 * ab0) * n2) / ln2
            if bb >= 0.0 and cc >= 0.0 and bb + cc <= 1.0:
                out[k] = np.abs(n0 * A0 + n1 * A1 + n2 * A2) / np.sqrt(ln2)
                continue
        d = _segment_distance(P, a, b)
        d = min(d, _segment_distance(P, b, c))
        out[k] = min(d, _segment_distance(P, c, a))


@kernel
def _segment_distance(P, i, j):
    """Distance from 0 to the segment from P[i] to P[j]."""
    d0, d1, d2 = P[j, 0] - P[i, 0], P[j, 1] - P[i, 1], P[j, 2] - P[i, 2]
    dd = d0 * d0 + d1 * d1 + d2 * d2
    t = 0.0
    if dd > 0.0:
        t = -(P[i, 0] * d0 + P[i, 1] * d1 + P[i, 2] * d2) / dd
        t = 0.0 if t < 0.0 else (1.0 if t > 1.0 else t)
    x0, x1, x2 = P[i, 0] + t * d0, P[i, 1] + t * d1, P[i, 2] + t * d2
    return np.sqrt(x0 * x0 + x1 * x1 + x2 * x2)


class SphereTiling:
    """A tiling of the sphere by spherical triangles, refined by edge midpoints.

    ``V`` (n, 3) unit directions, ``F`` (k, 3) triangles; an edge split once keeps its
    midpoint, so a neighbour split later reuses it (T-junctions are allowed: the children
    of a triangle tile it whatever its neighbours do). The directions live in a buffer
    that grows by doubling, so that compiled code (`split_into`) can append to it.
    """

    def __init__(self, V, F):
        n = len(V)
        self._V = np.empty((2 * n, 3))
        self._V[:n] = V
        self.n, self.F = n, F
        # split edges: keys lo * 2^31 + hi (sorted) and their midpoints' vertex indices
        self.edge_keys, self.edge_mids = np.empty(2 * n, dtype=np.int64), np.empty(2 * n, dtype=np.int64)
        self.n_keys = 0

    @property
    def V(self):
        """The unit directions (n, 3) (a view of the buffer)."""
        return self._V[:self.n]

    @property
    def buffer(self):
        """The directions' buffer (capacity, 3): rows past ``n`` are free."""
        return self._V

    def reserve(self, extra):
        """Room for ``extra`` more directions (and as many split edges)."""
        need = self.n + extra
        if need > len(self._V):
            size = max(need, 2 * len(self._V))
            V = np.empty((size, 3))
            V[:self.n] = self._V[:self.n]
            keys, mids = np.empty(size, dtype=np.int64), np.empty(size, dtype=np.int64)
            keys[:self.n_keys], mids[:self.n_keys] = self.edge_keys[:self.n_keys], self.edge_mids[:self.n_keys]
            self._V, self.edge_keys, self.edge_mids = V, keys, mids

    def split(self, F):
        """Children (4k, 3) of the triangles F (k, 3), the new midpoints' vertex indices
        (3k,) (edges 01, 12, 20 in turn) and their edges' ends (3k, 2); new midpoints are
        appended to V."""
        F = np.ascontiguousarray(F, dtype=np.int64)
        self.reserve(3 * len(F))
        child, mids = np.empty((4 * len(F), 3), dtype=np.int64), np.empty(3 * len(F), dtype=np.int64)
        self.n, self.n_keys = split_into(self._V, self.n, self.edge_keys, self.edge_mids, self.n_keys, F, child, mids)
        return child, mids, np.stack([F.T.ravel(), F[:, [1, 2, 0]].T.ravel()], axis=1)


@kernel
def split_into(V, n, keys, kmids, nk, F, child, mids):
    """`SphereTiling.split` on its arrays: children into child (4k, 3), midpoints into mids
    (3k,), new midpoints appended to V (past row n) and their edges to the sorted keys[:nk]
    (kmids their vertices). New midpoints are numbered in the order of their edges' keys.
    Returns the new (n, nk)."""
    k = F.shape[0]
    edge = np.empty(3 * k, dtype=np.int64)
    for j in range(3):
        for t in range(k):
            a, b = F[t, j], F[t, (j + 1) % 3]
            edge[j * k + t] = (min(a, b) << 31) | max(a, b)
    order = np.argsort(edge)
    fresh = np.empty(3 * k, dtype=np.int64)
    n_fresh, last, j_last = 0, -1, -1
    for e in order:
        key = edge[e]
        if key != last:
            at = np.searchsorted(keys[:nk], key)
            if at < nk and keys[at] == key:
                j_last = kmids[at]
            else:
                j_last = n + n_fresh
                fresh[n_fresh] = key
                n_fresh += 1
            last = key
        mids[e] = j_last
    # the fresh keys (sorted) merged into the sorted store, from the back
    i, f, w = nk - 1, n_fresh - 1, nk + n_fresh - 1
    while f >= 0:
        if i >= 0 and keys[i] > fresh[f]:
            keys[w], kmids[w] = keys[i], kmids[i]
            i -= 1
        else:
            keys[w], kmids[w] = fresh[f], n + f
            f -= 1
        w -= 1
    lo_mask = (1 << 31) - 1
    for f in range(n_fresh):
        lo, hi = fresh[f] >> 31, fresh[f] & lo_mask
        m0, m1, m2 = V[lo, 0] + V[hi, 0], V[lo, 1] + V[hi, 1], V[lo, 2] + V[hi, 2]
        norm = np.sqrt(m0 * m0 + m1 * m1 + m2 * m2)
        V[n + f, 0], V[n + f, 1], V[n + f, 2] = m0 / norm, m1 / norm, m2 / norm
    for t in range(k):
        m01, m12, m20 = mids[t], mids[k + t], mids[2 * k + t]
        child[t, 0], child[t, 1], child[t, 2] = F[t, 0], m01, m20
        child[k + t, 0], child[k + t, 1], child[k + t, 2] = m01, F[t, 1], m12
        child[2 * k + t, 0], child[2 * k + t, 1], child[2 * k + t, 2] = m20, m12, F[t, 2]
        child[3 * k + t, 0], child[3 * k + t, 1], child[3 * k + t, 2] = m01, m12, m20
    return n + n_fresh, nk + n_fresh


@kernel
def local_minima(values, F):
    """(n,) bool: True at each vertex that no triangle of F (k, 3) holds a lower vertex of
    (values (n,) at the vertices); vertices of no triangle count as minima."""
    higher = np.zeros(len(values), dtype=np.bool_)
    for t in range(F.shape[0]):
        low = min(values[F[t, 0]], values[F[t, 1]], values[F[t, 2]])
        for j in range(3):
            if values[F[t, j]] > low:
                higher[F[t, j]] = True
    return ~higher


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
    return tiling.V.copy(), tiling.F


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
