"""Slow, simple, independent references for the contact-patch tests.

Nothing here uses FCL, the half-edge walk or any code of ``softgrasp_cli``: it is
the definition of docs/CONVENTIONS.md ("A pad") written out as plainly as possible, so
that the fast path can be held to it.

* :func:`reference_patch` -- brute force over *every* triangle of a mesh (a plain
  Python loop; a vectorised bounding-box rejection in front of it changes no result):

  - first touch ``s``: every triangle, whatever its orientation, clipped in 3-D to
    the pad's prism (Sutherland-Hodgman against the prism's side planes); ``s`` is
    the least ``n.x`` over all clipped polygons' vertices;
  - every facing triangle (``m.n < -1e-9``) projected on the pad plane and clipped
    (2-D Sutherland-Hodgman, convex against convex) by each convex pad piece and by
    the half-plane ``u > 0`` of the triangle's own plane;
  - "reached first along n": where pieces overlap in the pad plane only the nearest
    surface counts (convex differences): a facing piece behind a nearer facing piece,
    or behind a nearer face that faces away (a fold of a defective scan), is not
    reached first.  On a clean closed mesh this only matters where the object is
    thinner than the press depth; on the YCB scans it matters at tunnels and folds;
  - area, ``int u dA``, ``int x u dA``: exact polygon moments up to second order
    (Green's theorem); ``int rho u dA``: a different, numerical method -- each piece
    fanned from the centre of pressure, radial integral in closed form, angular
    integral by adaptive ``scipy.integrate.quad``.

  Why not shapely for the clipping: GEOS 3.14.1 (shapely 2.2.0 here) returns the
  whole of A for ``A.intersection(B)`` with two clockwise triangles that merely share
  a (nearly coincident) edge -- see ``GEOS_BUG`` below; neighbouring clipped pieces are
  exactly that.  Shapely is kept as an independent cross-check of the clipping
  (:func:`shapely_area_volume`, inputs oriented counter-clockwise).
* Closed forms and 1-D/2-D quadratures of the exact surfaces: sphere cap, cylinder
  strip, flat face (square, disc, any polygon), tilted pad on a flat face (wedge),
  two caps under one pad, force-mode depths.

All lengths in metres.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy import integrate, optimize

# A face faces the pad when its outward unit normal m has m . n < FACING_EPS.
FACING_EPS = -1e-9

# Reproducer of the GEOS overlay bug that keeps shapely out of the main path:
# Polygon(A).intersection(Polygon(B)).area == Polygon(A).area although A and B lie on
# either side of their common edge (relate() says their interiors are disjoint).
GEOS_BUG = (
    [(-0.0020165462176719127, -0.0020126247471023936),
     (0.0022748851165762442, -0.006338893242580592),
     (-0.0034062145235700153, -0.004449085091076003)],
    [(0.006365582336924033, -0.006220217888516523),
     (0.002274885116576244, -0.006338893242580591),
     (-0.0020165462176719127, -0.0020126247471023936),
     (0.00938147879743267, -0.0016819562616495324)],
)


# --------------------------------------------------------------------------
# pad frame and pad polygons
# --------------------------------------------------------------------------

def pad_axes(normal, pad_axis=None):
    """(n, t1, t2) per docs/CONVENTIONS.md, written independently."""
    n = np.asarray(normal, float)
    n = n / np.linalg.norm(n)
    if pad_axis is None:
        k = int(np.argmin(np.abs(n)))     # argmin: lowest index on ties
        axis = np.zeros(3)
        axis[k] = 1.0
    else:
        axis = np.asarray(pad_axis, float)
    t1 = axis - np.dot(axis, n) * n
    t1 = t1 / np.linalg.norm(t1)
    t2 = np.cross(n, t1)
    return n, t1, t2


def rectangle_polygon(l1, l2):
    """CCW rectangle of sizes l1 (along t1) x l2 (along t2), centred at 0."""
    a, b = l1 / 2.0, l2 / 2.0
    return np.array([[-a, -b], [a, -b], [a, b], [-a, b]], float)


def regular_polygon(radius, k, area=None):
    """CCW regular k-gon about 0 (optionally scaled to the given area)."""
    th = 2 * np.pi * np.arange(k) / k
    p = radius * np.c_[np.cos(th), np.sin(th)]
    if area is not None:
        p *= math.sqrt(area / _ring_moments(p)[0])
    return p


def as_pieces(pad_polygon):
    """CCW pieces from a (k,2) polygon, a sequence of them, or an object with ``.pieces``."""
    if hasattr(pad_polygon, "pieces"):
        pad_polygon = pad_polygon.pieces
    try:
        arr = np.asarray(pad_polygon, float)
    except (ValueError, TypeError):
        arr = None
    raw = [arr] if (arr is not None and arr.ndim == 2 and arr.shape[1] == 2) else \
        [np.asarray(p, float) for p in pad_polygon]
    out = []
    for p in raw:
        if np.allclose(p[0], p[-1]) and len(p) > 3:
            p = p[:-1]
        out.append(p[::-1].copy() if _ring_moments(p)[0] < 0 else p.copy())
    return out


# --------------------------------------------------------------------------
# 2-D convex clipping, polygon moments, polar integration of rho*u
# --------------------------------------------------------------------------

def _clip(poly, f):
    """Sutherland-Hodgman step: the part of the convex polygon ``poly`` (k,2) where the
    linear function with vertex values ``f`` is >= 0; None when it has no area."""
    if f.min() >= 0:
        return poly
    if f.max() < 0:
        return None
    out = []
    k = len(poly)
    for i in range(k):
        j = (i + 1) % k
        fp, fq = f[i], f[j]
        if fp >= 0:
            out.append(poly[i])
        if (fp >= 0) != (fq >= 0):
            t = fp / (fp - fq)
            out.append(poly[i] + t * (poly[j] - poly[i]))
    if len(out) < 3:
        return None
    out = np.array(out)
    # drop (nearly) repeated points: a zero-length edge has no direction to clip by
    tol = 1e-12 * float(np.ptp(out, axis=0).max())
    keep = np.linalg.norm(out - np.roll(out, -1, axis=0), axis=1) > tol
    out = out[keep]
    if len(out) < 3:
        return None
    return out if _area(out) > 0 else None


def _area(xy):
    x, y = xy[:, 0], xy[:, 1]
    return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(np.roll(x, -1), y))


def _edge_values(poly, p0, p1):
    """cross(p1 - p0, q - p0) at every vertex q: >= 0 left of the directed edge."""
    e = p1 - p0
    return e[0] * (poly[:, 1] - p0[1]) - e[1] * (poly[:, 0] - p0[0])


def _clip_by_convex(poly, piece):
    """poly (convex) intersected with a CCW convex piece."""
    m = len(piece)
    tol = 1e-12 * float(np.ptp(piece, axis=0).max())
    for k in range(m):
        p0, p1 = piece[k], piece[(k + 1) % m]
        if np.linalg.norm(p1 - p0) <= tol:
            continue
        poly = _clip(poly, _edge_values(poly, p0, p1))
        if poly is None:
            return None
    return poly


def _subtract_convex(poly, cut):
    """poly minus the CCW convex ``cut``: disjoint convex pieces, and the removed area."""
    pieces = []
    cur = poly
    m = len(cut)
    tol = 1e-12 * float(np.ptp(cut, axis=0).max())
    for k in range(m):
        if np.linalg.norm(cut[(k + 1) % m] - cut[k]) <= tol:
            continue
        f = _edge_values(cur, cut[k], cut[(k + 1) % m])
        outside = _clip(cur, -f)
        if outside is not None:
            pieces.append(outside)
        cur = _clip(cur, f)
        if cur is None:
            return pieces, 0.0
    return pieces, _area(cur)


def _ring_moments(xy):
    """Signed (A, Sx, Sy, Sxx, Sxy, Syy) of a closed ring (first point not repeated)."""
    x = xy[:, 0]
    y = xy[:, 1]
    x1 = np.roll(x, -1)
    y1 = np.roll(y, -1)
    c = x * y1 - x1 * y
    A = c.sum() / 2.0
    Sx = ((x + x1) * c).sum() / 6.0
    Sy = ((y + y1) * c).sum() / 6.0
    Sxx = ((x * x + x * x1 + x1 * x1) * c).sum() / 12.0
    Syy = ((y * y + y * y1 + y1 * y1) * c).sum() / 12.0
    Sxy = ((x * y1 + 2 * x * y + 2 * x1 * y1 + x1 * y) * c).sum() / 24.0
    return np.array([A, Sx, Sy, Sxx, Sxy, Syy])


def _polar_fan_integral(ring, c, u_c, g):
    """int over the polygon ``ring`` (oriented) of rho * (u_c + g.(q - c)) dA,
    rho = |q - c|: signed fan of triangles (c, p_k, p_k+1), each integrated in
    polar coordinates about c: radial part exact, angular part by quad."""
    total = 0.0
    m = len(ring)
    for k in range(m):
        p = ring[k] - c
        q = ring[(k + 1) % m] - c
        cr = p[0] * q[1] - p[1] * q[0]
        if abs(cr) <= 1e-15 * math.hypot(*p) * math.hypot(*q):
            continue        # angular width <= 1e-15: contributes nothing measurable
        e = q - p
        num = p[0] * e[1] - p[1] * e[0]            # cross(p, e) == cross(p, q)
        th0 = math.atan2(p[1], p[0])
        dth = math.atan2(cr, p[0] * q[0] + p[1] * q[1])

        def f(th, num=num, e=e):
            ct, st = math.cos(th), math.sin(th)
            R = num / (ct * e[1] - st * e[0])      # distance to the edge's line along th
            return u_c * R ** 3 / 3.0 + (g[0] * ct + g[1] * st) * R ** 4 / 4.0

        if abs(dth) < 1e-8:
            # c (nearly) on the edge's line: a sliver; the integrand is smooth and the
            # interval tiny, so the midpoint rule is exact to ~dth^3
            total += f(th0 + dth / 2) * dth
            continue
        rmax = max(math.hypot(*p), math.hypot(*q))
        scale = (abs(u_c) + math.hypot(*g) * rmax) * rmax ** 3 * abs(dth)
        val, _ = integrate.quad(f, th0, th0 + dth, epsabs=1e-14 * scale, epsrel=1e-12,
                                limit=200)
        total += val
    return total


# --------------------------------------------------------------------------
# the brute-force patch
# --------------------------------------------------------------------------

def _clip3d_convex_prism(tri, t1, t2, piece):
    """Sutherland-Hodgman of a 3-D polygon against the prism over a CCW convex
    2-D piece (in the pad axes).  Works for triangles perpendicular to the pad."""
    poly = [np.asarray(v, float) for v in tri]
    m = len(piece)
    for k in range(m):
        p0 = piece[k]
        e = piece[(k + 1) % m] - p0
        out = []
        L = len(poly)
        sides = [e[0] * (x @ t2 - p0[1]) - e[1] * (x @ t1 - p0[0]) for x in poly]
        for i in range(L):
            P, Q = poly[i], poly[(i + 1) % L]
            sp, sq = sides[i], sides[(i + 1) % L]
            if sp >= 0:
                out.append(P)
            if (sp >= 0) != (sq >= 0):
                out.append(P + sp / (sp - sq) * (Q - P))
        poly = out
        if not poly:
            return []
    return poly


@dataclass
class _Setup:
    V: np.ndarray          # vertices relative to `point`
    F: np.ndarray
    n: np.ndarray
    t1: np.ndarray
    t2: np.ndarray
    pieces: list           # CCW convex pad pieces (k,2), centre at the origin
    cand: np.ndarray       # triangles whose projected bbox meets the pad's
    facing: np.ndarray     # bool per face: m.n < -1e-9
    back: np.ndarray       # bool per face: m.n > 1e-9 (faces away from the pad)
    touch_local: float | None
    vid: np.ndarray = field(default=None)   # vertex ids by position (for regions)


def _setup(vertices, faces, point, normal, t1, pad_polygon):
    point = np.asarray(point, float)
    V = np.asarray(vertices, float) - point
    F = np.asarray(faces, np.int64)
    n = np.asarray(normal, float)
    n = n / np.linalg.norm(n)
    t1 = np.asarray(t1, float)
    t1 = t1 - np.dot(t1, n) * n
    t1 = t1 / np.linalg.norm(t1)
    t2 = np.cross(n, t1)
    pieces = as_pieces(pad_polygon)
    allp = np.vstack(pieces)
    lo, hi = allp.min(0), allp.max(0)

    tri = V[F]                                   # (m,3,3)
    a = tri @ t1
    b = tri @ t2
    margin = 1e-9 * max(float(np.linalg.norm(hi - lo)), 1e-3)
    # conservative bounding-box rejection (changes no result)
    cand = np.nonzero((a.max(1) >= lo[0] - margin) & (a.min(1) <= hi[0] + margin)
                      & (b.max(1) >= lo[1] - margin) & (b.min(1) <= hi[1] + margin))[0]
    m = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    ln = np.linalg.norm(m, axis=1)
    ln[ln == 0] = np.inf
    facing = (m @ n) / ln < FACING_EPS
    back = (m @ n) / ln > -FACING_EPS

    # first touch: min of n.x over every triangle clipped to the pad prism
    s = None
    for f in cand:
        for piece in pieces:
            poly = _clip3d_convex_prism(tri[f], t1, t2, piece)
            if poly:
                z = min(float(x @ n) for x in poly)
                s = z if s is None else min(s, z)
    _, vid = np.unique(np.asarray(vertices, float), axis=0, return_inverse=True)
    return _Setup(V, F, n, t1, t2, pieces, cand, facing, back, s, vid.ravel())


def _facing_pieces(st: _Setup, level, backfaces=True):
    """[face, [convex CCW pieces], w, c1, c2, facing] for every triangle facing the pad
    (and, with ``backfaces``, every triangle facing away from it: those only hide what
    lies behind them) with u > 0 somewhere inside the pad; z = n.x = w + c1 a + c2 b."""
    tri = st.V[st.F]
    items = []
    for f in st.cand:
        if not (st.facing[f] or (backfaces and st.back[f])):
            continue
        P = tri[f]
        z = P @ st.n
        if z.min() >= level:                   # at or beyond the u = 0 level
            continue
        q = np.stack([P @ st.t1, P @ st.t2], axis=1)
        u = level - z                          # exact at the vertices
        w, c1, c2 = np.linalg.solve(np.column_stack([np.ones(3), q]), z)
        if _ring_moments(q)[0] < 0:
            q = q[::-1].copy()
            u = u[::-1].copy()
        # the u > 0 half-plane of the triangle's own plane, then the pad
        base = _clip(q, u)
        if base is None:
            continue
        polys = []
        for piece in st.pieces:
            p = _clip_by_convex(base, piece)
            if p is not None:
                polys.append(p)
        if polys:
            items.append([int(f), polys, w, c1, c2, bool(st.facing[f])])
    return items


def _bbox(polys):
    allp = np.vstack(polys)
    return np.r_[allp.min(0), allp.max(0)]


def _apart(st: _Setup, fa, fb):
    """Two triangles sharing an edge lie, in the pad plane, on either side of it."""
    ia, ib = st.vid[st.F[fa]], st.vid[st.F[fb]]
    common = [v for v in ia if v in ib]
    if len(common) != 2:
        return False
    pos = {int(st.vid[k]): st.V[k] for k in np.r_[st.F[fa], st.F[fb]]}
    p0, p1 = (np.array([pos[c] @ st.t1, pos[c] @ st.t2]) for c in common)
    oa = [v for v in ia if v not in common][0]
    ob = [v for v in ib if v not in common][0]
    e = p1 - p0

    def side(v):
        q = np.array([pos[v] @ st.t1, pos[v] @ st.t2]) - p0
        return e[0] * q[1] - e[1] * q[0]

    return side(oa) * side(ob) < 0


def _occlude(st: _Setup, items):
    """Keep, in the pad plane, only facing surface that is the surface nearest the pad
    (least n.x): hidden behind a nearer facing face, or behind a nearer face that faces
    away (a fold of a defective mesh), it is not reached first."""
    if len(items) < 2:
        return 0.0
    boxes = np.array([_bbox(it[1]) for it in items])
    orig = [list(it[1]) for it in items]
    zs = np.array([st.V[st.F[it[0]]] @ st.n for it in items])
    zlo, zhi = zs.min(1), zs.max(1)
    occluded = 0.0
    for i, it in enumerate(items):
        fi, _, wi, c1i, c2i, fac = it
        if not fac:
            continue
        bi = boxes[i]
        hits = np.nonzero((boxes[:, 0] <= bi[2]) & (boxes[:, 2] >= bi[0])
                          & (boxes[:, 1] <= bi[3]) & (boxes[:, 3] >= bi[1]))[0]
        vi = set(st.vid[st.F[fi]].tolist())
        cur = it[1]
        for j in hits:
            if j == i:
                continue
            fj, _, wj, c1j, c2j, _ = items[j]
            if len(vi & set(st.vid[st.F[fj]].tolist())) >= 2 and _apart(st, fi, fj):
                continue        # edge neighbours on either side of their common edge
            if zlo[j] >= zhi[i]:
                continue        # j lies wholly behind i
            coincident = (wi == wj and c1i == c1j and c2i == c2j)
            if coincident and not j < i:
                continue        # identical planes: the lower index wins
            for pj in orig[j]:
                # the part of piece j nearer than face i: z_i - z_j > 0
                if coincident:
                    cut = pj
                else:
                    d = (wi - wj) + (c1i - c1j) * pj[:, 0] + (c2i - c2j) * pj[:, 1]
                    cut = _clip(pj, d)
                if cut is None:
                    continue
                new = []
                for p in cur:
                    inter = _clip_by_convex(p, cut)
                    if inter is None or _area(inter) <= 1e-13 * _area(p):
                        new.append(p)
                        continue
                    rest, removed = _subtract_convex(p, cut)
                    occluded += removed
                    new.extend(rest)
                cur = new
        it[1] = cur
    return occluded


def _integrate(st: _Setup, depth, touch_local, occlusion=True):
    level = touch_local + depth                # u = level - z
    items = _facing_pieces(st, level, backfaces=occlusion)
    occluded = _occlude(st, items) if occlusion else 0.0
    items = [it for it in items if it[5]]
    area = vol = 0.0
    Iau = Ibu = Izu = 0.0
    stored = []                                # (ring, w, c1, c2)
    faces_used = []
    for f, polys, w, c1, c2, _ in items:
        U0 = level - w                         # u = U0 - c1 a - c2 b ; z = w + c1 a + c2 b
        used = False
        for ring in polys:
            A, Sa, Sb, Saa, Sab, Sbb = _ring_moments(ring)
            area += A
            vol += U0 * A - c1 * Sa - c2 * Sb
            Iau += U0 * Sa - c1 * Saa - c2 * Sab
            Ibu += U0 * Sb - c1 * Sab - c2 * Sbb
            # z u = (w + c1 a + c2 b)(U0 - c1 a - c2 b)
            Izu += (w * U0 * A + (c1 * U0 - w * c1) * Sa + (c2 * U0 - w * c2) * Sb
                    - c1 * c1 * Saa - 2 * c1 * c2 * Sab - c2 * c2 * Sbb)
            stored.append((ring, w, c1, c2))
            used = used or A > 0
        if used:
            faces_used.append(int(f))
    return dict(area=area, vol=vol, Iau=Iau, Ibu=Ibu, Izu=Izu, stored=stored,
                faces=faces_used, occluded=occluded, items=items)


def _count_regions(st: _Setup, faces_used):
    """Connected components of the contributing faces (shared vertex positions)."""
    parent = {}

    def find(x):
        while parent.setdefault(x, x) != x:
            parent[x] = parent[parent[x]]
            x = parent[x]
        return x

    for f in faces_used:
        i, j, k = (int(v) for v in st.vid[st.F[f]])
        for v in (j, k):
            ri, rv = find(i), find(v)
            if ri != rv:
                parent[rv] = ri
    return len({find(int(st.vid[st.F[f][0]])) for f in faces_used})


def reference_patch(vertices, faces, point, normal, t1, pad_polygon, depth, touch=None,
                    *, occlusion=True, check_overlap=False):
    """Brute-force contact patch (the definitions of docs/CONVENTIONS.md).

    ``t1`` is the pad's first axis (made orthogonal to ``normal``), ``pad_polygon`` the
    pad's flat area in (t1, t2) about the pad centre (a (k,2) CCW convex polygon, a list
    of them, or an object with ``.pieces``).  ``touch`` given: used instead of the
    brute-force first-touch offset ``s``.

    Returns a dict: contact_area, volume, cop (3,), e_n, touch (``s``; None when the pad
    misses), n_faces, n_regions (components of the contributing faces, joined through
    shared vertices), occluded (pad-plane area of facing surface hidden behind nearer
    facing surface, removed by the "reached first" rule) and, with ``check_overlap``,
    overlap (pad-plane area still counted twice: 0 -- a self-check).
    """
    point = np.asarray(point, float)
    st = _setup(vertices, faces, point, normal, t1, pad_polygon)
    n = st.n
    if touch is None:
        s_loc = st.touch_local
        s_abs = None if s_loc is None else s_loc + float(n @ point)
    else:
        s_abs = float(touch)
        s_loc = s_abs - float(n @ point)
    out = dict(contact_area=0.0, volume=0.0, cop=np.full(3, np.nan), e_n=0.0,
               touch=s_abs, n_faces=0, n_regions=0, occluded=0.0, overlap=0.0)
    if s_loc is None:
        return out
    r = _integrate(st, depth, s_loc, occlusion)
    out.update(contact_area=r["area"], occluded=r["occluded"])
    vol = r["vol"]
    if vol <= 0:
        return out
    ac, bc, zc = r["Iau"] / vol, r["Ibu"] / vol, r["Izu"] / vol
    cop = point + ac * st.t1 + bc * st.t2 + zc * n
    c = np.array([ac, bc])
    level = s_loc + depth
    Irho = 0.0
    for ring, w, c1, c2 in r["stored"]:
        Irho += _polar_fan_integral(ring, c, level - w - c1 * ac - c2 * bc, (-c1, -c2))
    out.update(volume=vol, cop=cop, e_n=Irho / vol, n_faces=len(r["faces"]),
               n_regions=_count_regions(st, r["faces"]))
    if check_overlap:
        polys = [(k, p) for k, it in enumerate(r["items"]) for p in it[1]]
        boxes = np.array([np.r_[p.min(0), p.max(0)] for _, p in polys])
        ov = 0.0
        for a, (ka, pa) in enumerate(polys):
            ba = boxes[a]
            for b in np.nonzero((boxes[:, 0] <= ba[2]) & (boxes[:, 2] >= ba[0])
                                & (boxes[:, 1] <= ba[3]) & (boxes[:, 3] >= ba[1]))[0]:
                if b > a and polys[b][0] != ka:
                    inter = _clip_by_convex(pa, polys[b][1])
                    if inter is not None:
                        ov += _ring_moments(inter)[0]
        out["overlap"] = ov
    return out


def shapely_area_volume(vertices, faces, point, normal, t1, pad_polygon, depth, touch):
    """Cross-check of the clipping with shapely/GEOS (no occlusion): contact area and
    volume, every polygon oriented counter-clockwise before the overlay (the GEOS bug
    above needs clockwise input).  ``touch`` is the absolute first-touch offset."""
    from shapely.geometry import Polygon
    from shapely.geometry.polygon import orient

    st = _setup(vertices, faces, point, normal, t1, pad_polygon)
    level = float(touch) - float(st.n @ np.asarray(point, float)) + depth
    pads = [orient(Polygon(p), 1.0) for p in st.pieces]
    tri = st.V[st.F]
    area = vol = 0.0
    for f in st.cand:
        if not st.facing[f]:
            continue
        P = tri[f]
        z = P @ st.n
        if z.min() >= level:
            continue
        q = np.stack([P @ st.t1, P @ st.t2], axis=1)
        w, c1, c2 = np.linalg.solve(np.column_stack([np.ones(3), q]), z)
        gn = math.hypot(c1, c2)
        if z.max() < level:
            half = None                       # u > 0 on the whole triangle
        else:
            # the half-plane u > 0, as a large polygon around the triangle
            gh = np.array([c1, c2]) / gn
            ctr = q.mean(0)
            diam = 4 * float(np.max(np.linalg.norm(q - ctr, axis=1)))
            q0 = ctr + ((level - w) / gn - ctr @ gh) * gh
            et = np.array([-gh[1], gh[0]])
            L = diam + float(np.linalg.norm(q0 - ctr))
            half = orient(Polygon([q0 - L * et, q0 + L * et, q0 + L * et - L * gh,
                                   q0 - L * et - L * gh]), 1.0)
        tp = orient(Polygon(q), 1.0)
        for pp in pads:
            g = tp.intersection(pp)
            if half is not None and not g.is_empty:
                g = g.intersection(half)
            geoms = [g] if g.geom_type == "Polygon" else list(getattr(g, "geoms", []))
            for poly in geoms:
                if poly.geom_type != "Polygon" or poly.is_empty:
                    continue
                ring = np.asarray(orient(poly, 1.0).exterior.coords)[:-1]
                A, Sa, Sb = _ring_moments(ring)[:3]
                area += A
                vol += (level - w) * A - c1 * Sa - c2 * Sb
    return area, vol


def reference_force_depth(vertices, faces, point, normal, t1, pad_polygon, stiffness,
                          f_max, h_max):
    """Depth d <= h_max with stiffness * volume(d) == f_max (brute force + brentq)."""
    st = _setup(vertices, faces, point, normal, t1, pad_polygon)
    if st.touch_local is None:
        return 0.0

    def g(d):
        return stiffness * _integrate(st, d, st.touch_local)["vol"] - f_max

    if g(h_max) <= 0:
        return h_max
    return optimize.brentq(g, 0.0, h_max, xtol=1e-16, rtol=1e-13, maxiter=200)


# --------------------------------------------------------------------------
# exact surfaces
# --------------------------------------------------------------------------

def sphere_cap(R, h):
    """Exact sphere of radius R pressed h by a pad covering the whole cap.
    Returns dict(a, contact_area, volume, e_n, cop_depth) -- cop_depth is the
    distance of the cop below the pole, along n."""
    a = math.sqrt(2 * R * h - h * h)

    def u(r):
        return h - R + math.sqrt(max(R * R - r * r, 0.0))

    kw = dict(epsabs=0.0, epsrel=1e-13, limit=200)
    V = 2 * math.pi * integrate.quad(lambda r: u(r) * r, 0, a, **kw)[0]
    M = 2 * math.pi * integrate.quad(lambda r: r * u(r) * r, 0, a, **kw)[0]
    # depth below the pole of the surface point at radius r: R - sqrt(R^2 - r^2) = h - u
    Z = 2 * math.pi * integrate.quad(lambda r: (h - u(r)) * u(r) * r, 0, a, **kw)[0]
    return dict(a=a, contact_area=math.pi * a * a, volume=V, e_n=M / V, cop_depth=Z / V)


def sphere_cap_volume(R, d):
    return math.pi * d * d * (3 * R - d) / 3.0


def _rect_rho_u(u, a_lo, a_hi, b_lo, b_hi, ca, cb, pts_a=()):
    """int int sqrt((a-ca)^2+(b-cb)^2) u(a) da db and int int u, a-profile u(a) only."""
    kw = dict(epsabs=0.0, epsrel=1e-12, limit=200)

    def inner(a):
        da = a - ca
        # int sqrt(da^2 + y^2) dy in closed form
        def F(y):
            r = math.hypot(da, y)
            if da == 0:
                return 0.5 * y * abs(y)
            return 0.5 * (y * r + da * da * math.asinh(y / abs(da)))
        return u(a) * (F(b_hi - cb) - F(b_lo - cb))

    brk = [p for p in (ca, *pts_a) if a_lo < p < a_hi]
    num = integrate.quad(inner, a_lo, a_hi, points=brk or None, **kw)[0]
    den = (b_hi - b_lo) * integrate.quad(u, a_lo, a_hi, points=list(pts_a) or None, **kw)[0]
    return num, den


def cylinder_strip(Rc, h, pad_across, pad_along):
    """Exact cylinder radius Rc, pad pressing h perpendicular to its axis, the pad
    of width ``pad_across`` (perpendicular to the axis) and length ``pad_along``
    (along the axis, shorter than the cylinder: clipped by the pad's ends),
    centred on the first-touch generatrix.  u(y) = h - Rc + sqrt(Rc^2 - y^2)."""
    a = math.sqrt(2 * Rc * h - h * h)
    ya = min(a, pad_across / 2.0)

    def u(y):
        return max(h - Rc + math.sqrt(max(Rc * Rc - y * y, 0.0)), 0.0)

    num, den = _rect_rho_u(u, -ya, ya, -pad_along / 2, pad_along / 2, 0.0, 0.0)
    return dict(a=a, contact_area=2 * ya * pad_along, volume=den, e_n=num / den)


def flat_square_e_n(side):
    return side / 6.0 * (math.sqrt(2) + math.log(1 + math.sqrt(2)))


def flat_disc_e_n(radius):
    return 2.0 * radius / 3.0


def polygon_uniform_e_n(poly):
    """Mean distance from the centroid over a polygon (uniform pressure), by 2-D
    quadrature in polar coordinates (via the fan integral with u = 1)."""
    ring = np.asarray(poly, float)
    A, Sa, Sb, *_ = _ring_moments(ring)
    c = np.array([Sa / A, Sb / A])
    return _polar_fan_integral(ring, c, 1.0, (0.0, 0.0)) / A


def tilted_flat(alpha, d, l1, l2):
    """Flat face, pad of l1 (along t1, the tilt direction) x l2 tilted by alpha and
    pressed d beyond first touch (at its low edge a = -l1/2).  In pad coords
    u(a) = d - (a + l1/2) tan(alpha) where positive: a wedge (d < l1 tan alpha) or a
    trapezoid.  Returns contact_area, volume, e_n, a_c (cop's t1 coordinate)."""
    ta = math.tan(alpha)
    a_lo = -l1 / 2.0
    a_hi = min(l1 / 2.0, a_lo + d / ta) if ta > 0 else l1 / 2.0

    def u(a):
        return max(d - (a - a_lo) * ta, 0.0)

    kw = dict(epsabs=0.0, epsrel=1e-13, limit=200)
    V1 = integrate.quad(u, a_lo, a_hi, **kw)[0]
    Ma = integrate.quad(lambda a: a * u(a), a_lo, a_hi, **kw)[0]
    ac = Ma / V1
    num, den = _rect_rho_u(u, a_lo, a_hi, -l2 / 2, l2 / 2, ac, 0.0)
    return dict(contact_area=(a_hi - a_lo) * l2, volume=den, e_n=num / den, a_c=ac)


def tilted_flat_force_depth(alpha, l1, l2, stiffness, f_max, h_max):
    ta = math.tan(alpha)

    def vol(d):
        if d <= l1 * ta:
            return l2 * d * d / (2 * ta)
        return l2 * l1 * (d - l1 * ta / 2)

    if stiffness * vol(h_max) <= f_max:
        return h_max
    return optimize.brentq(lambda d: stiffness * vol(d) - f_max, 0, h_max,
                           xtol=1e-16, rtol=1e-14)


def sphere_force_depth(R, stiffness, f_max, h_max):
    if stiffness * sphere_cap_volume(R, h_max) <= f_max:
        return h_max
    return optimize.brentq(lambda d: stiffness * sphere_cap_volume(R, d) - f_max, 0, h_max,
                           xtol=1e-16, rtol=1e-14)


def two_caps(R1, h1, R2, h2, D):
    """Two exact spherical caps (pressed h1, h2) whose centres are D apart in the
    pad plane.  Returns contact_area, volume, e_n about the combined cop, and the
    cop's in-plane distance from cap 1's centre."""
    c1 = sphere_cap(R1, h1)
    c2 = sphere_cap(R2, h2)
    V = c1["volume"] + c2["volume"]
    x1 = D * c2["volume"] / V          # cop from cap 1 centre, towards cap 2
    x2 = D - x1

    def rho_int(R, h, a, dist):
        def u(r):
            return h - R + math.sqrt(max(R * R - r * r, 0.0))

        def ring(r):
            # int_0^{2pi} sqrt(r^2 + dist^2 - 2 r dist cos t) dt
            g = lambda t: math.sqrt(max(r * r + dist * dist - 2 * r * dist * math.cos(t), 0.0))
            return integrate.quad(g, 0, 2 * math.pi, epsabs=0, epsrel=1e-12, limit=200)[0]

        return integrate.quad(lambda r: ring(r) * u(r) * r, 0, a, epsabs=0, epsrel=1e-11,
                              limit=200)[0]

    M = rho_int(R1, h1, c1["a"], x1) + rho_int(R2, h2, c2["a"], x2)
    return dict(contact_area=c1["contact_area"] + c2["contact_area"], volume=V, e_n=M / V,
                x1=x1)


# --------------------------------------------------------------------------
# a third, cruder method: z-buffer rasterisation of the pad window
# --------------------------------------------------------------------------

def zbuffer_area(vertices, faces, point, normal, pad_axis, l1, l2, depth, touch, spacing=2e-5):
    """Contact area of a rectangular pad (l1 x l2) by ray casting on a grid of cell
    centres: the first surface along n at each cell (any face), counted when it faces
    the pad and u = touch + depth - n.x > 0 there.  Accuracy ~ perimeter * spacing / A
    at worst; independent of all the clipping above (checks "reached first")."""
    n, t1, t2 = pad_axes(normal, pad_axis)
    point = np.asarray(point, float)
    V = np.asarray(vertices, float) - point
    F = np.asarray(faces, np.int64)
    A, B, Z = V @ t1, V @ t2, V @ n
    ga = np.arange(-l1 / 2 + spacing / 2, l1 / 2, spacing)
    gb = np.arange(-l2 / 2 + spacing / 2, l2 / 2, spacing)
    zbuf = np.full((len(ga), len(gb)), np.inf)
    fid = np.full(zbuf.shape, -1)
    a3, b3, z3 = A[F], B[F], Z[F]
    sel = np.nonzero((a3.max(1) >= -l1 / 2) & (a3.min(1) <= l1 / 2)
                     & (b3.max(1) >= -l2 / 2) & (b3.min(1) <= l2 / 2))[0]
    for f in sel:
        a, b, z = a3[f], b3[f], z3[f]
        i0 = max(0, int(np.floor((a.min() + l1 / 2) / spacing)))
        i1 = min(len(ga), int(np.ceil((a.max() + l1 / 2) / spacing)) + 1)
        j0 = max(0, int(np.floor((b.min() + l2 / 2) / spacing)))
        j1 = min(len(gb), int(np.ceil((b.max() + l2 / 2) / spacing)) + 1)
        if i1 <= i0 or j1 <= j0:
            continue
        det = (b[1] - b[2]) * (a[0] - a[2]) + (a[2] - a[1]) * (b[0] - b[2])
        if det == 0:
            continue
        GA, GB = np.meshgrid(ga[i0:i1], gb[j0:j1], indexing="ij")
        w0 = ((b[1] - b[2]) * (GA - a[2]) + (a[2] - a[1]) * (GB - b[2])) / det
        w1 = ((b[2] - b[0]) * (GA - a[2]) + (a[0] - a[2]) * (GB - b[2])) / det
        w2 = 1 - w0 - w1
        zz = w0 * z[0] + w1 * z[1] + w2 * z[2]
        sub, subf = zbuf[i0:i1, j0:j1], fid[i0:i1, j0:j1]
        better = (w0 >= 0) & (w1 >= 0) & (w2 >= 0) & (zz < sub)
        sub[better] = zz[better]
        subf[better] = f
    m = np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]])
    facing = (m @ n) / np.maximum(np.linalg.norm(m, axis=1), 1e-300) < FACING_EPS
    level = float(touch) - float(n @ point) + depth
    hit = fid >= 0
    contact = hit & (zbuf < level) & facing[np.maximum(fid, 0)]
    return float(contact.sum()) * spacing * spacing


# --------------------------------------------------------------------------
# holding a Patch to the reference
# --------------------------------------------------------------------------

def assert_patch_matches(p, r, *, depth, what="", rel_exact=1e-9, rel_en=1e-5,
                         touch_abs=1e-12):
    """Issue 2's tolerances: area, volume, cop to 1e-9 relative, e_n to 1e-5, the touch
    plane to 1e-12 m (1e-9 of a 1 mm press: an error ds moves the area by ~ A ds / h)."""
    def rel(a, b):
        return abs(a - b) / abs(b)

    assert r["touch"] is not None, f"{what}: the reference finds no contact"
    assert abs(p.touch - r["touch"]) <= touch_abs, \
        f"{what}: touch {p.touch!r} vs {r['touch']!r} (diff {p.touch - r['touch']:.3e} m)"
    assert abs(p.depth - depth) <= 1e-12 * depth, f"{what}: depth {p.depth!r} vs {depth!r}"
    assert rel(p.contact_area, r["contact_area"]) <= rel_exact, \
        f"{what}: area {p.contact_area!r} vs {r['contact_area']!r} " \
        f"(rel {rel(p.contact_area, r['contact_area']):.2e}; reference hid " \
        f"{r['occluded']:.3e} m^2 not reached first)"
    assert rel(p.volume, r["volume"]) <= rel_exact, \
        f"{what}: volume {p.volume!r} vs {r['volume']!r} (rel {rel(p.volume, r['volume']):.2e})"
    cop = np.asarray(p.cop, float)
    scale = max(float(np.linalg.norm(r["cop"])), math.sqrt(r["contact_area"]))
    d = float(np.linalg.norm(cop - r["cop"]))
    assert d <= rel_exact * scale, f"{what}: cop {cop} vs {r['cop']} (|diff| {d:.3e} m)"
    assert rel(p.e_n, r["e_n"]) <= rel_en, \
        f"{what}: e_n {p.e_n!r} vs {r['e_n']!r} (rel {rel(p.e_n, r['e_n']):.2e})"
