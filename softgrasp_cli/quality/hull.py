"""Convex hulls about the origin: the inradius of a point set's hull (at once, or of a set
that grows), and the near-uniform directions that probe one (docs/quality.md, "The lower
bound").

The hull is built by a compiled quickhull (outside sets as linked lists; a growing set's new
points join the hull it has). Its inradius is used as a proven lower bound, so each hull is
certified before it is used (`_certify`): its triangles, whose vertices are input points,
pair every directed edge with its reverse (a closed oriented surface) and their signed solid
angles about 0 add up to 4 pi (winding number 1). Then every ray from 0 meets a triangle, at a
distance from 0 no less than that triangle's plane distance; the triangles lie in the points'
hull, which is convex and so holds the whole segment from 0: the hull contains the ball of
radius min_f d_f about 0 whether or not the surface is exactly convex. A point within
`HULL_EPS` (relative) of a facet's plane counts as inside: that only shrinks the hull. So
that the bound is Qhull's to rounding, the certificate also asks for each facet's own
vertices on its plane and its neighbours' below it (to `FOLD_EPS`), every facet turned
away from 0.
Where any of it fails (fewer than 4 non-coplanar points, 0 on or outside the hull, facets
that rounding turns over, as near-coincident or many coplanar points can) scipy's Qhull
does the work as before.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import ConvexHull, QhullError

from ..compiled import kernel

#: Below this many points the hull is built from all of them: dropping the inner ones only
#: pays where the hull has many points to sort.
KEEP_ABOVE_FROM = 64

#: A point nearer a facet's plane than this share of the largest |p| counts as inside (a
#: hull of fewer points: still inside the true one). Some 30 times the rounding of a plane
#: distance (a few 1e-16 of |p|): the inradius is Qhull's to about this share of |p|.
HULL_EPS = 1e-14

#: A facet's own vertices may lie this share of the largest |p| off its plane, and its
#: neighbours' above it: the rounding of a sliver's plane and a fold of the points within
#: HULL_EPS. More is a hull that rounding has turned (triangles of near-coincident or many
#: coplanar points): Qhull then builds it.
FOLD_EPS = 1e-12

#: Tolerance of the certificate's solid-angle sum about 4 pi (rad): the sum is a multiple
#: of 4 pi, so anything short of 2 pi would do; a sum this far off is a near-degenerate hull.
SOLID_ANGLE_TOL = 1e-8

_DEGENERATE, _FULL, _PINCHED = 1, 2, 3  # `_grow`'s failures (0: done)
# a compiled hull's meta slots, and the columns of its facet rows: fi (int) the vertex ids,
# the neighbours across the edges from vertex k to k + 1, the outside set's first and
# farthest points, the queue mark and the seen and visible stamps; ff (float) the unit
# normal, distance from 0, the farthest point's distance and the solid angle about 0 (a
# row of each per facet: one facet's data in one or two cache lines)
_TOP, _NFREE, _STAMP, _LAST, _ALIVE = range(5)
_NBR, _HEAD, _FAR, _QUEUED, _SEEN, _VISIBLE, _FI = 3, 6, 7, 8, 9, 10, 11
_FARDIST, _SOLID, _FF = 4, 5, 8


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
    hull = _Hull(len(points))
    found = hull.add(points)
    return found if found is not None else _qhull_inradius(points)


class GrowingHull:
    """The convex hull of a point set that only grows, for its inradius about 0 after each
    growth (`inradius`'s returns).

    The new points join the hull it has rather than building it again: where a few dozen
    points join several hundred, that is the cheaper. Where a hull fails its certificate,
    Qhull (incremental mode) holds the points from then on. Call `close` when done.
    """

    def __init__(self):
        self._hull, self._qhull, self._count = None, None, 0

    def update(self, points, keep_above=None):
        """Inradius, facet normals, distances and centroids (as `inradius`) of the hull of
        ``points`` (k, 3), whose first rows are the points of the previous call. With
        ``keep_above`` (a radius r) the new points with ``|x| < r`` are left out: the hull
        of any of the points is inside theirs, so its inradius is still a lower bound, and
        it is the same where the others' hull reaches r."""
        new = points[self._count :]
        started = self._hull is not None or self._qhull is not None
        if keep_above is not None and len(points) > KEEP_ABOVE_FROM:
            far = (new * new).sum(1) >= keep_above * keep_above
            if started or far.sum() >= 4:
                new = new[far]
        if not started and len(new) < 4:
            return 0.0, None, None, None
        if self._qhull is None:
            if self._hull is None:
                self._hull = _Hull(len(new))
            found = self._hull.add(new)
            if found is not None:
                self._count = len(points)
                return found
            new, self._hull = self._hull.points(), None  # all of them, to Qhull from here on
        try:
            if self._qhull is None:
                if len(new) < 4:
                    return 0.0, None, None, None
                self._qhull = ConvexHull(new, incremental=True)
            elif len(new):
                self._qhull.add_points(new)
        except (QhullError, ValueError):
            self.close()  # the next call builds it afresh from all the points
            return 0.0, None, None, None
        self._count = len(points)
        return _qhull_returns(self._qhull.points, self._qhull.simplices, self._qhull.equations)

    def close(self):
        """Free the hull's memory; the next `update` builds the hull afresh."""
        if self._qhull is not None:
            self._qhull.close()
        self._hull, self._qhull, self._count = None, None, 0


def _qhull_inradius(points):
    """`inradius` of (k >= 4, 3) points by scipy's Qhull (the reference and the fallback)."""
    try:
        hull = ConvexHull(points)
    except (QhullError, ValueError):
        return 0.0, None, None, None
    return _qhull_returns(points, hull.simplices, hull.equations)


def _qhull_returns(points, simplices, equations):
    """`inradius`'s four values from a Qhull hull's simplices and equations."""
    normals, dist = equations[:, :3], -equations[:, 3]
    centroids = points[simplices].mean(axis=1)
    return max(0.0, float(np.min(dist))), normals, dist, centroids


class _Hull:
    """The compiled hull's arrays: per point its coordinates, |p| and the next point of its
    outside set; per facet slot a row of ``fi`` and of ``ff`` (the columns above; the
    solid angle NaN until certified). Freed slots are reused (a free list), so a hull of n
    points needs at most 3 n + 16 slots (2 n - 4 facets and a horizon of new ones)."""

    def __init__(self, n):
        self._n, self._scale = 0, 0.0
        self._walk = False  # the last hull was certified with 0 strictly inside
        self._allocate(max(2 * n, 16))  # room to grow before the first copy

    def _allocate(self, ncap):
        cap = 3 * ncap + 16
        old = getattr(self, "P", None)
        # slots from meta[_TOP] on and points from n on are never read before written; the
        # queue marks and stamps start at 0 (no stamp is 0)
        arrays = {
            "P": np.empty((ncap, 3)), "radius": np.empty(ncap), "nxt": np.empty(ncap, dtype=np.int64),
            "start": np.zeros((ncap, 2), dtype=np.int64), "fi": np.zeros((cap, _FI), dtype=np.int64),
            "ff": np.empty((cap, _FF)), "work": np.empty((4, cap), dtype=np.int64),
            "horizon": np.empty((cap, 2), dtype=np.int64),
        }
        if old is not None:
            for name, a in arrays.items():
                b = getattr(self, name)
                if name == "work":
                    a[:, : b.shape[1]] = b
                else:
                    a[: len(b)] = b
        else:
            self.meta = np.zeros(5, dtype=np.int64)
        for name, a in arrays.items():
            setattr(self, name, a)

    def points(self):
        """(n, 3) the points added so far, those of a failed `add` too (a copy)."""
        return self.P[: self._n].copy()

    def add(self, new):
        """Add points (k, 3) and return `inradius`'s four values, or None where the build or
        the certificate fails (the hull is then unusable)."""
        new = np.asarray(new, dtype=np.float64)
        n0, n1 = self._n, self._n + len(new)
        if n1 > len(self.P):
            self._allocate(max(n1, 2 * len(self.P)))
        self.P[n0:n1] = new
        self._n = n1
        if len(new):
            radius = np.sqrt((new * new).sum(1))
            if not np.isfinite(radius).all():  # Qhull's error, and so no hull
                return None
            self.radius[n0:n1] = radius
            self._scale = max(self._scale, float(radius.max()))
        eps = HULL_EPS * self._scale
        status = _grow(self.P, n0, n1, eps, self._walk, self.fi, self.ff, self.nxt, self.start, self.work,
                       self.horizon, self.meta)
        if status != 0:
            return None
        ok, lowest, normals, dist, centroids = _certify(self.P, self.radius, self.fi, self.ff, self.meta,
                                                        FOLD_EPS * self._scale)
        if not ok or not lowest > -np.inf:
            return None
        self._walk = lowest > eps
        return max(0.0, float(lowest)), normals, dist, centroids


# --------------------------------------------------------------------------- kernels


@kernel
def _plane_dist(P, q, ff, f):
    """Signed distance of point q (row of P) above facet f's plane."""
    return ff[f, 0] * P[q, 0] + ff[f, 1] * P[q, 1] + ff[f, 2] * P[q, 2] - ff[f, 3]


@kernel
def _plane(P, a, b, c):
    """Unit normal and distance from 0 of triangle (a, b, c)'s plane (rows of P), and the
    length of the cross product it was normalised by (0: no plane). On a sliver the cross
    product is of the two edges at the vertex opposite the longest (the least rounding;
    each cyclic pair gives the same normal)."""
    ux, uy, uz = P[b, 0] - P[a, 0], P[b, 1] - P[a, 1], P[b, 2] - P[a, 2]
    wx, wy, wz = P[c, 0] - P[a, 0], P[c, 1] - P[a, 1], P[c, 2] - P[a, 2]
    nx, ny, nz = uy * wz - uz * wy, uz * wx - ux * wz, ux * wy - uy * wx
    uu, ww = ux * ux + uy * uy + uz * uz, wx * wx + wy * wy + wz * wz
    if nx * nx + ny * ny + nz * nz < 1e-6 * uu * ww:  # an angle at a below 1e-3 rad
        vv = (P[c, 0] - P[b, 0]) ** 2 + (P[c, 1] - P[b, 1]) ** 2 + (P[c, 2] - P[b, 2]) ** 2
        o, i, j = a, b, c
        if uu >= ww and uu >= vv:
            o, i, j = c, a, b
        elif ww >= vv:
            o, i, j = b, c, a
        ux, uy, uz = P[i, 0] - P[o, 0], P[i, 1] - P[o, 1], P[i, 2] - P[o, 2]
        wx, wy, wz = P[j, 0] - P[o, 0], P[j, 1] - P[o, 1], P[j, 2] - P[o, 2]
        nx, ny, nz = uy * wz - uz * wy, uz * wx - ux * wz, ux * wy - uy * wx
    norm = np.sqrt(nx * nx + ny * ny + nz * nz)
    if not (norm > 0.0 and norm < np.inf):
        return 0.0, 0.0, 0.0, 0.0, 0.0
    nx, ny, nz = nx / norm, ny / norm, nz / norm
    d = (nx * (P[a, 0] + P[b, 0] + P[c, 0]) + ny * (P[a, 1] + P[b, 1] + P[c, 1])
         + nz * (P[a, 2] + P[b, 2] + P[c, 2])) / 3.0
    return nx, ny, nz, d, norm


@kernel
def _simplex(P, n, eps, fi, ff, meta, corner):
    """The first tetrahedron of points [0, n) in slots 0-3 (no neighbour, solid angle or
    outside set yet): its corners in ``corner`` (4,), and 0, or _DEGENERATE where the
    points span no volume (eps)."""
    ext = np.empty(6, dtype=np.int64)
    for k in range(3):
        lo, hi = 0, 0
        for i in range(n):
            if P[i, k] < P[lo, k]:
                lo = i
            if P[i, k] > P[hi, k]:
                hi = i
        ext[2 * k], ext[2 * k + 1] = lo, hi
    best = -1.0
    for s in range(6):
        for t in range(s + 1, 6):
            i, j = ext[s], ext[t]
            d2 = (P[i, 0] - P[j, 0]) ** 2 + (P[i, 1] - P[j, 1]) ** 2 + (P[i, 2] - P[j, 2]) ** 2
            if d2 > best:
                best, corner[0], corner[1] = d2, i, j
    if not np.sqrt(best) > eps:
        return _DEGENERATE
    a, b = corner[0], corner[1]
    ux, uy, uz = P[b, 0] - P[a, 0], P[b, 1] - P[a, 1], P[b, 2] - P[a, 2]
    un = np.sqrt(ux * ux + uy * uy + uz * uz)
    best = -1.0
    for i in range(n):
        wx, wy, wz = P[i, 0] - P[a, 0], P[i, 1] - P[a, 1], P[i, 2] - P[a, 2]
        cx, cy, cz = uy * wz - uz * wy, uz * wx - ux * wz, ux * wy - uy * wx
        d2 = cx * cx + cy * cy + cz * cz
        if d2 > best:
            best, corner[2] = d2, i
    if not np.sqrt(best) / un > eps:
        return _DEGENERATE
    nx, ny, nz, d, norm = _plane(P, a, b, corner[2])
    best = -1.0
    for i in range(n):
        h = abs(nx * P[i, 0] + ny * P[i, 1] + nz * P[i, 2] - d)
        if h > best:
            best, corner[3] = h, i
    if not best > eps:
        return _DEGENERATE
    for s in range(4):  # the face opposite corner s, turned so that corner s lies below
        m = 0
        for t in range(4):
            if t != s:
                fi[s, m] = corner[t]
                m += 1
        nx, ny, nz, d, norm = _plane(P, fi[s, 0], fi[s, 1], fi[s, 2])
        if norm == 0.0:
            return _DEGENERATE
        if nx * P[corner[s], 0] + ny * P[corner[s], 1] + nz * P[corner[s], 2] > d:
            fi[s, 1], fi[s, 2] = fi[s, 2], fi[s, 1]
            nx, ny, nz, d = -nx, -ny, -nz, -d
        ff[s, 0], ff[s, 1], ff[s, 2], ff[s, 3] = nx, ny, nz, d
    for f in range(4):
        for k in range(3):
            a, b = fi[f, k], fi[f, (k + 1) % 3]
            for g in range(4):
                for j in range(3):
                    if fi[g, j] == b and fi[g, (j + 1) % 3] == a:
                        fi[f, _NBR + k] = g
    meta[_TOP], meta[_ALIVE] = 4, 4
    return 0


@kernel
def _locate(P, q, eps, walk, fi, ff, meta):
    """A facet that point q lies more than eps above, or -1 where q is inside the hull.

    With ``walk`` (0 strictly inside the hull) it walks the triangles towards the ray from
    0 through q: q below the triangle the ray meets lies in the hull of 0 and that triangle.
    Otherwise, or where the walk does not settle, it tries every facet."""
    top = meta[_TOP]
    if walk:
        t = meta[_LAST]
        if t < 0 or t >= top or fi[t, 0] < 0:
            t = 0
            while fi[t, 0] < 0:
                t += 1
        came = -1
        settled = False
        for _ in range(top):
            moved = False
            for k in range(3):
                g = fi[t, _NBR + k]
                if g == came:
                    continue
                a, b = fi[t, k], fi[t, (k + 1) % 3]
                det = (P[q, 0] * (P[a, 1] * P[b, 2] - P[a, 2] * P[b, 1])
                       + P[q, 1] * (P[a, 2] * P[b, 0] - P[a, 0] * P[b, 2])
                       + P[q, 2] * (P[a, 0] * P[b, 1] - P[a, 1] * P[b, 0]))
                if det < 0.0:
                    came, t, moved = t, g, True
                    break
            if not moved:
                settled = True
                break
        if settled:
            meta[_LAST] = t
            if _plane_dist(P, q, ff, t) > eps:
                return t
            if ff[t, 3] > eps:
                return -1
    for f in range(top):
        if fi[f, 0] >= 0 and _plane_dist(P, q, ff, f) > eps:
            return f
    return -1


@kernel
def _grow(P, n_from, n_to, eps, walk, fi, ff, nxt, start, work, horizon, meta):
    """Add points [n_from, n_to) of P to the hull (built from the first tetrahedron when it
    has no facets): 0, or a failure (_DEGENERATE, _FULL, _PINCHED).

    Quickhull: each point outside lies in the outside set of a facet it is above; the
    farthest point of a queued facet joins the hull (the facets it sees give way to a cone
    from it over their horizon) and their points are shared among the cone's facets. Work
    rows: 0 the queue of facets, 1 the free slots, 2 the visible facets, 3 the cone.
    (Written as one loop: numba's calls with array arguments cost more than this work.)"""
    stack, pending, nc = 0, -1, 0  # pending: points (a list through nxt) to share among work[3, :nc]
    corner = np.full(4, -1, dtype=np.int64)
    if meta[_ALIVE] == 0:
        status = _simplex(P, n_to, eps, fi, ff, meta, corner)
        if status != 0:
            return status
        for f in range(4):
            ff[f, _SOLID], fi[f, _HEAD], fi[f, _SEEN], fi[f, _VISIBLE] = np.nan, -1, 0, 0
            work[3, f] = f
        nc = 4
        first = 0
    else:
        first = n_from  # nc == 0: each point finds its facet by `_locate`
    for q in range(n_to - 1, first - 1, -1):
        if nc == 0 or (q != corner[0] and q != corner[1] and q != corner[2] and q != corner[3]):
            nxt[q] = pending
            pending = q
    while True:
        q = pending
        while q >= 0:
            qn = nxt[q]
            best, bd = -1, eps
            if nc == 0:
                best = _locate(P, q, eps, walk, fi, ff, meta)
                if best >= 0:
                    bd = _plane_dist(P, q, ff, best)
            else:
                for e in range(nc):  # the first facet it is above will do (quickhull's invariant)
                    d = _plane_dist(P, q, ff, work[3, e])
                    if d > bd:
                        best, bd = work[3, e], d
                        break
            if best >= 0:
                nxt[q] = fi[best, _HEAD]
                if fi[best, _HEAD] < 0 or bd > ff[best, _FARDIST]:
                    fi[best, _FAR], ff[best, _FARDIST] = q, bd
                fi[best, _HEAD] = q
                if fi[best, _QUEUED] != 1:  # at most once in the queue (a reused slot stays)
                    fi[best, _QUEUED] = 1
                    work[0, stack] = best
                    stack += 1
            q = qn
        f = -1
        while stack > 0:
            stack -= 1
            g = work[0, stack]
            fi[g, _QUEUED] = 0
            if fi[g, 0] >= 0 and fi[g, _HEAD] >= 0:
                f = g
                break
        if f < 0:
            return 0
        p = fi[f, _FAR]
        # the facets p sees: connected, found from f across edges (stamped seen, visible).
        # Those p is within eps of count too (no sliver over their edges, as a point on
        # the line of an edge would make) unless that pinches the horizon at a vertex.
        pinched = False
        for strict in range(2):
            meta[_STAMP] += 1
            stamp = meta[_STAMP]
            below = eps if strict else -eps
            work[2, 0] = f
            fi[f, _SEEN], fi[f, _VISIBLE] = stamp, stamp
            nq, qi, nh = 1, 0, 0
            while qi < nq:
                g = work[2, qi]
                qi += 1
                for k in range(3):
                    h = fi[g, _NBR + k]
                    if fi[h, _SEEN] != stamp:
                        fi[h, _SEEN] = stamp
                        if _plane_dist(P, p, ff, h) > below:
                            fi[h, _VISIBLE] = stamp
                            work[2, nq] = h
                            nq += 1
                    if fi[h, _VISIBLE] != stamp:
                        horizon[nh, 0], horizon[nh, 1] = g, k
                        nh += 1
            pinched = False
            for e in range(nh):  # a vertex twice on the horizon: not a disc
                a = fi[horizon[e, 0], horizon[e, 1]]
                if start[a, 1] == stamp:
                    pinched = True
                    break
                start[a, 0], start[a, 1] = e, stamp
            e, steps = 0, 0
            while not pinched and steps < nh:  # nor one with a hole: the horizon one cycle
                b = fi[horizon[e, 0], (horizon[e, 1] + 1) % 3]
                if start[b, 1] != stamp:
                    pinched = True
                    break
                e = start[b, 0]
                steps += 1
                if e == 0:
                    break
            if not pinched and steps == nh:
                break
            pinched = True
        if pinched:
            return _PINCHED
        # the cone from p over the horizon: facet (a, b, p) over horizon edge a -> b
        for e in range(nh):
            g, k = horizon[e, 0], horizon[e, 1]
            a, b, h = fi[g, k], fi[g, (k + 1) % 3], fi[g, _NBR + k]
            nx, ny, nz, d, norm = _plane(P, a, b, p)
            if norm == 0.0:
                return _DEGENERATE
            if meta[_NFREE] > 0:
                meta[_NFREE] -= 1
                t = work[1, meta[_NFREE]]
            else:
                t = meta[_TOP]
                if t >= len(fi):
                    return _FULL
                meta[_TOP] += 1
            meta[_ALIVE] += 1
            fi[t, 0], fi[t, 1], fi[t, 2] = a, b, p
            ff[t, 0], ff[t, 1], ff[t, 2], ff[t, 3] = nx, ny, nz, d
            ff[t, _SOLID], fi[t, _HEAD], fi[t, _SEEN], fi[t, _VISIBLE] = np.nan, -1, 0, 0
            fi[t, _NBR + 0] = h
            for j in range(3):
                if fi[h, j] == b and fi[h, (j + 1) % 3] == a:
                    fi[h, _NBR + j] = t
            start[a, 0] = t
            work[3, e] = t
        for e in range(nh):
            t = work[3, e]
            b = fi[t, 1]
            if start[b, 1] != stamp:
                return _PINCHED
            u = start[b, 0]
            fi[t, _NBR + 1], fi[u, _NBR + 2] = u, t
        nc = nh
        meta[_LAST] = work[3, 0]
        # the visible facets' outside points, to share among the cone; their slots freed
        pending = -1
        for s in range(nq):
            g = work[2, s]
            q = fi[g, _HEAD]
            while q >= 0:
                qn = nxt[q]
                if q != p:
                    nxt[q] = pending
                    pending = q
                q = qn
            fi[g, _HEAD], fi[g, 0] = -1, -1
            work[1, meta[_NFREE]] = g
            meta[_NFREE] += 1
            meta[_ALIVE] -= 1


@kernel
def _certify(P, radius, fi, ff, meta, fold):
    """The hull's certificate (module docstring) and its facets: whether it holds (and
    no vertex of a facet or of its neighbours lies more than ``fold`` off its plane), the least
    plane distance less each facet's vertices' distance off their plane, the unit normals
    (f, 3), distances (f,) and centroids (f, 3). ``radius``: the points' |p|."""
    top, nf = meta[_TOP], meta[_ALIVE]
    normals, dist, centroids = np.empty((nf, 3)), np.empty(nf), np.empty((nf, 3))
    total, lowest, m = 0.0, np.inf, 0
    for f in range(top):
        if fi[f, 0] < 0:
            continue
        for k in range(3):
            a, b, g = fi[f, k], fi[f, (k + 1) % 3], fi[f, _NBR + k]
            if g < 0 or g >= top or fi[g, 0] < 0:
                return False, lowest, normals, dist, centroids
            j = -1
            for i in range(3):
                if fi[g, i] == b and fi[g, (i + 1) % 3] == a and fi[g, _NBR + i] == f:
                    j = i
            if j < 0 or _plane_dist(P, fi[g, (j + 2) % 3], ff, f) > fold:  # unpaired, or folded
                return False, lowest, normals, dist, centroids
        a, b, c = fi[f, 0], fi[f, 1], fi[f, 2]
        if np.isnan(ff[f, _SOLID]):  # Van Oosterom and Strackee's formula
            det = (P[a, 0] * (P[b, 1] * P[c, 2] - P[b, 2] * P[c, 1])
                   + P[a, 1] * (P[b, 2] * P[c, 0] - P[b, 0] * P[c, 2])
                   + P[a, 2] * (P[b, 0] * P[c, 1] - P[b, 1] * P[c, 0]))
            la, lb, lc = radius[a], radius[b], radius[c]
            ab = P[a, 0] * P[b, 0] + P[a, 1] * P[b, 1] + P[a, 2] * P[b, 2]
            ac = P[a, 0] * P[c, 0] + P[a, 1] * P[c, 1] + P[a, 2] * P[c, 2]
            bc = P[b, 0] * P[c, 0] + P[b, 1] * P[c, 1] + P[b, 2] * P[c, 2]
            ff[f, _SOLID] = 2.0 * np.arctan2(det, la * lb * lc + ab * lc + ac * lb + bc * la)
        total += ff[f, _SOLID]
        off = max(abs(_plane_dist(P, a, ff, f)), abs(_plane_dist(P, b, ff, f)),
                  abs(_plane_dist(P, c, ff, f)))
        if off > fold:  # a plane rounding has turned off its own triangle
            return False, lowest, normals, dist, centroids
        lowest = min(lowest, ff[f, 3] - off)
        for i in range(3):
            normals[m, i] = ff[f, i]
            centroids[m, i] = (P[a, i] + P[b, i] + P[c, i]) / 3.0
        dist[m] = ff[f, 3]
        m += 1
    # every triangle turned to 0's outside (a fold within a plane keeps the edges convex)
    ok = m == nf and nf >= 4 and abs(total - 4.0 * np.pi) <= SOLID_ANGLE_TOL and lowest > 0.0
    return ok, lowest, normals, dist, centroids
