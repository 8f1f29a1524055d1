"""Pad flat areas: unions of convex polygons in the pad plane, and clipping by them.

Data form
---------
A pad's flat area is a :class:`PadShape`: a tuple of disjoint convex polygons, each a
``(k, 2)`` float64 array of vertices listed counter-clockwise in the pad axes ``(t1, t2)``,
in metres, with the pad centre at the origin (docs/CONVENTIONS.md, "A pad"). Each polygon
also carries its half-planes, ``(k, 3)`` rows ``(a, b, c)`` with ``a*x + b*y <= c`` inside and
``(a, b)`` the unit outward normal of one edge (``polygon.halfplanes``), computed once at
construction so that :func:`clip` can use them for every candidate.

Three ways to make one:

- :func:`rectangle` and :func:`circle`: the simple pad shapes of the input file;
- :func:`pad_from_link`: the flat area of a finger link mesh, found by clustering the link's
  own faces (paper, end of section IV-B).

:func:`clip` cuts projected triangles ``(k, 3, 2)`` by a pad into the padded ``(N, C, 2)``
pieces of ``polygon``. Everything here is a pure function of its arguments; no mesh is
loaded in this module.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .. import checks, tolerances
from ..tolerances import TINY
from ..compiled import kernel
from . import adjacency, polygon
from .polygon import clip_one, copy_into, widened

__all__ = [
    "PadShape",
    "rectangle",
    "circle",
    "pad_from_link",
    "from_spec",
    "clip",
    "ANGLE_TOL",
    "PLANE_TOL",
]

# --------------------------------------------------------------------------- tolerances

#: Default ``angle_tol`` of :func:`pad_from_link`, radians (0.5 degree). Faces of one flat CAD
#: face stored in float32 differ in normal by about 1e-6 rad for millimetre-sized triangles,
#: far below this; neighbouring facets of a tessellated fillet or chamfer differ by 2 degrees
#: or more (a quarter-round in 45 steps), far above it.
ANGLE_TOL = math.radians(0.5)

#: Default ``plane_tol`` of :func:`pad_from_link`, metres (10 micrometres). Every face of the
#: flat area lies within this of the seed plane: 1 % of the shallowest press depth the paper
#: uses (h_max = 1 mm), so the pad surface is flat on the scale of its own deformation.
PLANE_TOL = 1e-5

#: Relative slack of the convexity test of a clustered pad (hull area equals cluster area),
#: for meshes whose coordinates are exact.
CONVEX_REL = 1e-9

#: Relative precision of float32, in which STL stores vertices (2**-24 = 6e-8, rounded up).
#: A vertex of such a mesh is off its true position by up to this times its largest
#: coordinate; lengths below ``FLOAT32_REL * extent`` are treated as noise (a vertex that far
#: off a straight edge is collinear, a hull that much larger than the cluster is convex).
FLOAT32_REL = 1e-7

#: A polygon vertex is reflex (the polygon not convex) when the sine of its turn is below
#: ``-TURN_SIN``; collinear vertices (sine within it of 0) are allowed in a ``PadShape``.
TURN_SIN = 1e-9

#: An edge shorter than this times the piece's largest coordinate has no direction (float64
#: noise on coordinates is 1e-16 of them); such a piece is rejected.
ZERO_EDGE_REL = 1e-12

#: Faces whose doubled area is below this times the squared extent of the mesh have no
#: reliable normal; they never seed a cluster and join one only by the plane test.
DEGENERATE_REL = 1e-14

#: A triangle cut by more pad edges than this is clipped the other way round by
#: :func:`clip`: the pad piece by the triangle's three edges (a big face under a round pad).
MAX_CUTS = 6


# --------------------------------------------------------------------------- polygons


def _cross2(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """z component of the cross product of (..., 2) vectors."""
    return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


def _area(poly: np.ndarray) -> float:
    """Signed area of one (k, 2) polygon; positive when counter-clockwise."""
    return float(polygon.signed_areas(poly[None])[0])


def _check_piece(poly, index: int) -> np.ndarray:
    """Coerce one piece to a read-only (k, 2) float64 array; check it is convex and CCW."""
    p = np.array(poly, dtype=np.float64, copy=True)
    if p.ndim != 2 or p.shape[1] != 2 or p.shape[0] < 3:
        raise ValueError(f"pad piece {index}: expected shape (k, 2) with k >= 3, got {p.shape}")
    if not np.all(np.isfinite(p)):
        raise ValueError(f"pad piece {index}: expected finite vertices, got non-finite values")
    edge = np.roll(p, -1, axis=0) - p
    length = np.hypot(edge[:, 0], edge[:, 1])
    scale = float(np.max(np.abs(p)))
    if scale == 0.0 or np.any(length <= ZERO_EDGE_REL * scale):
        raise ValueError(f"pad piece {index}: expected distinct consecutive vertices, "
                         f"got a zero-length edge")
    area = _area(p)
    if not area > 0.0:
        raise ValueError(f"pad piece {index}: expected counter-clockwise vertices in (t1, t2) "
                         f"(positive signed area), got signed area {area:.6g} m^2")
    turn = _cross2(edge, np.roll(edge, -1, axis=0)) / (length * np.roll(length, -1))
    if np.any(turn < -TURN_SIN):
        k = int(np.argmin(turn))
        raise ValueError(f"pad piece {index}: expected a convex polygon, got a reflex vertex "
                         f"{(k + 1) % len(p)} (turn sine {turn[k]:.3g})")
    # Winding number: a convex CCW polygon turns exactly once.
    if np.sum(np.arctan2(turn, np.einsum("ij,ij->i", edge, np.roll(edge, -1, axis=0))
                         / (length * np.roll(length, -1)))) > 2.0 * math.pi + 1e-6:
        raise ValueError(f"pad piece {index}: expected a simple convex polygon, "
                         f"got one that winds more than once")
    return checks.readonly(p)


@dataclass(frozen=True, slots=True, eq=False)
class PadShape:
    """The flat area of a pad: disjoint convex polygons in the pad axes ``(t1, t2)``.

    Parameters
    ----------
    pieces : tuple of (k, 2) float arrays
        Disjoint convex polygons, vertices counter-clockwise in ``(t1, t2)``, metres, pad
        centre at the origin. Stored as read-only float64 copies.

    Attributes
    ----------
    area : float
        Sum of the piece areas, m^2.
    bounds : (2, 2) float
        ``[[min1, min2], [max1, max2]]`` over all pieces, m.
    halfplanes : tuple of (k, 3) float arrays
        Per piece, one row ``(a, b, c)`` per edge with ``a*x + b*y <= c`` inside and
        ``(a, b)`` the unit outward normal; computed at construction.

    Raises
    ------
    ValueError
        When there is no piece, or a piece is not a finite, convex, counter-clockwise
        ``(k, 2)`` polygon with ``k >= 3``.
    """

    pieces: tuple[np.ndarray, ...]
    _area: float = field(init=False, repr=False)
    _bounds: np.ndarray = field(init=False, repr=False)
    _halfplanes: tuple = field(init=False, repr=False)

    def __post_init__(self) -> None:
        if isinstance(self.pieces, np.ndarray) and self.pieces.ndim == 2:
            raise ValueError("expected pieces as a tuple of (k, 2) arrays, got one (k, 2) array; "
                             "wrap it: PadShape((polygon,))")
        pieces = tuple(_check_piece(p, i) for i, p in enumerate(self.pieces))
        if not pieces:
            raise ValueError("expected at least one pad piece, got none")
        stacked = np.concatenate(pieces)
        bounds = np.stack([stacked.min(axis=0), stacked.max(axis=0)])
        object.__setattr__(self, "pieces", pieces)
        object.__setattr__(self, "_area", float(sum(_area(p) for p in pieces)))
        object.__setattr__(self, "_bounds", checks.readonly(bounds))
        object.__setattr__(self, "_halfplanes",
                           tuple(checks.readonly(polygon.halfplanes(p, unit=True)) for p in pieces))

    @property
    def area(self) -> float:
        """Sum of the piece areas, m^2."""
        return self._area

    @property
    def bounds(self) -> np.ndarray:
        """(2, 2) ``[[min1, min2], [max1, max2]]``, m."""
        return self._bounds

    @property
    def halfplanes(self) -> tuple:
        """Per piece, (k, 3) rows ``(a, b, c)``: ``a*x + b*y <= c`` inside, ``(a, b)`` unit."""
        return self._halfplanes

    def __eq__(self, other):
        if not isinstance(other, PadShape):
            return NotImplemented
        return len(self.pieces) == len(other.pieces) and all(
            np.array_equal(a, b) for a, b in zip(self.pieces, other.pieces))

    def __hash__(self) -> int:
        return hash(tuple((p.shape, p.tobytes()) for p in self.pieces))

    def __repr__(self) -> str:
        lo, hi = self._bounds
        return (f"PadShape({len(self.pieces)} piece(s), area={self._area:.6g} m^2, "
                f"bounds=[{lo[0]:.6g}, {lo[1]:.6g}]..[{hi[0]:.6g}, {hi[1]:.6g}])")


def rectangle(size1: float, size2: float) -> PadShape:
    """A rectangular pad centred on the origin.

    Parameters
    ----------
    size1, size2 : float
        Side lengths along ``t1`` and ``t2``, metres, positive and finite.

    Returns
    -------
    PadShape
        One piece, vertices ``(-a, -b), (a, -b), (a, b), (-a, b)`` with ``a = size1/2``,
        ``b = size2/2``; area ``size1 * size2``.
    """
    a = 0.5 * checks.positive(size1, "size1 (m)")
    b = 0.5 * checks.positive(size2, "size2 (m)")
    return PadShape((np.array([[-a, -b], [a, -b], [a, b], [-a, b]]),))


def circle(radius: float, segments: int = 128) -> PadShape:
    """A round pad: a regular polygon of the same area as the disc, centred on the origin.

    The vertices are at angles ``2 pi j / segments`` from ``t1``, at the radius
    ``R = radius * sqrt(2 pi / (segments * sin(2 pi / segments)))``, slightly larger than
    ``radius`` (by 0.02 % for 128 segments), so that the polygon's area
    ``segments/2 * R^2 * sin(2 pi / segments)`` equals ``pi * radius^2`` exactly: the
    contact area of a pad inside a flat face is then the disc's.

    Parameters
    ----------
    radius : float
        Disc radius, metres, positive and finite.
    segments : int, default 128
        Number of polygon vertices, at least 3.

    Returns
    -------
    PadShape
        One piece of ``segments`` vertices, counter-clockwise.
    """
    r = checks.positive(radius, "radius (m)")
    if isinstance(segments, bool) or not isinstance(segments, (int, np.integer)) or segments < 3:
        raise ValueError(f"expected segments as an integer >= 3, got {segments!r}")
    n = int(segments)
    step = 2.0 * math.pi / n
    vertex_radius = r * math.sqrt(2.0 * math.pi / (n * math.sin(step)))
    angle = step * np.arange(n)
    return PadShape((vertex_radius * np.column_stack([np.cos(angle), np.sin(angle)]),))


def from_spec(kind: str, size) -> PadShape:
    """A pad from its file form: ``('rectangle', (a, b))`` or ``('circle', r)`` (metres).

    Raises
    ------
    ValueError
        Unknown kinds and bad sizes.
    """
    if kind == "rectangle":
        a, b = size
        return rectangle(a, b)
    if kind == "circle":
        return circle(size[0] if isinstance(size, (tuple, list)) else size)
    raise ValueError(f"unknown pad shape {kind!r}; expected 'rectangle' or 'circle'")


# --------------------------------------------------------------------------- clipping


def clip(triangles, pad: PadShape):
    """Clip projected triangles by the pad's flat area.

    Parameters
    ----------
    triangles : (k, 3, 2) float
        Counter-clockwise in ``(t1, t2)``, m.
    pad : PadShape

    Returns
    -------
    pieces : (N, C, 2) float
        Non-empty clipped pieces (``polygon`` form).
    counts : (N,) int
    parent : (N,) int
        Row of ``triangles`` each piece came from.
    """
    triangles = np.ascontiguousarray(triangles, dtype=np.float64)
    parts = [_clip_by_piece(triangles, planes, piece, MAX_CUTS)
             for piece, planes in zip(pad.pieces, pad.halfplanes)]
    return parts[0] if len(parts) == 1 else _stack(parts)


@kernel
def _clip_by_piece(triangles, planes, piece, max_cuts):
    """``clip`` by one convex pad piece: the triangles wholly inside it, then those cut by
    at most ``max_cuts`` of its edges (clipped by those edges in order), then the rest (the
    piece clipped by the triangle); each group in row order, empty pieces dropped."""
    k = len(triangles)
    edges = len(planes)
    group = np.zeros(k, dtype=np.int64)  # 0 dropped, 1 inside, 2 few cuts, 3 many cuts
    cuts = np.zeros((k, edges), dtype=np.bool_)
    for r in range(k):
        n_cuts = 0
        dropped = False
        for e in range(edges):
            outside = 0
            for v in range(3):
                if triangles[r, v, 0] * planes[e, 0] + triangles[r, v, 1] * planes[e, 1] - planes[e, 2] > 0.0:
                    outside += 1
            if outside == 3:
                dropped = True
            elif outside > 0:
                cuts[r, e] = True
                n_cuts += 1
        if not dropped:
            group[r] = 1 if n_cuts == 0 else (2 if n_cuts <= max_cuts else 3)
    cap = max(3 + edges, len(piece) + 3) + 1
    out = np.zeros((k, cap, 2))
    counts = np.zeros(k, dtype=np.int64)
    parent = np.zeros(k, dtype=np.int64)
    sides = np.empty((3, 3))
    found = 0
    widest = 3
    for kind in range(1, 4):
        for r in range(k):
            if group[r] != kind:
                continue
            corners = len(triangles[r])  # not the literal 3: one compiled clip_one for all
            if kind == 1:
                poly, n = triangles[r], corners
            elif kind == 2:
                poly, n = clip_one(triangles[r], corners, planes[cuts[r]])
            else:
                for v in range(3):
                    w = (v + 1) % 3
                    sides[v, 0] = triangles[r, w, 1] - triangles[r, v, 1]
                    sides[v, 1] = -(triangles[r, w, 0] - triangles[r, v, 0])
                    sides[v, 2] = sides[v, 0] * triangles[r, v, 0] + sides[v, 1] * triangles[r, v, 1]
                poly, n = clip_one(piece, len(piece), sides)
            if n < 3:
                continue
            if n > out.shape[1]:
                out = widened(out, 2 * n)
            copy_into(poly, n, out[found])
            counts[found] = n
            parent[found] = r
            found += 1
            widest = max(widest, n)
    return out[:found, :widest], counts[:found], parent[:found]


def _stack(parts):
    """One padded batch of the (pieces, counts, parent) parts; empty pieces dropped."""
    parts = [p for p in parts if len(p[2])]
    if not parts:
        return np.zeros((0, 3, 2)), np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)
    cap = max(p[0].shape[1] for p in parts)
    pieces = np.concatenate([np.pad(p[0], ((0, 0), (0, cap - p[0].shape[1]), (0, 0))) for p in parts])
    counts = np.concatenate([p[1] for p in parts])
    parent = np.concatenate([p[2] for p in parts])
    keep = counts >= 3
    return pieces[keep], counts[keep], parent[keep]


# --------------------------------------------------------------------------- hulls


def _drop_collinear(poly: np.ndarray, tol: float) -> np.ndarray:
    """Remove vertices within ``tol`` (a length) of the chord of their neighbours."""
    pts = list(poly)
    changed = True
    while changed and len(pts) > 3:
        changed = False
        i = 0
        while i < len(pts) and len(pts) > 3:
            u, v, w = pts[i - 1], pts[i], pts[(i + 1) % len(pts)]
            chord = w - u
            span = math.hypot(chord[0], chord[1])
            height = abs(float(_cross2(chord, v - u))) / span if span > 0.0 else 0.0
            if height <= tol:
                del pts[i]
                changed = True
            else:
                i += 1
    return np.asarray(pts)


def _convex_hull(points: np.ndarray) -> np.ndarray:
    """Counter-clockwise convex hull of (p, 2) points, monotone chain; collinear dropped."""
    pts = np.unique(points, axis=0)  # lexicographic: by x, then y
    if len(pts) < 3:
        return pts

    def chain(seq):
        out = []
        for q in seq:
            while len(out) >= 2 and _cross2(out[-1] - out[-2], q - out[-2]) <= 0.0:
                out.pop()
            out.append(q)
        return out

    lower = chain(pts)
    upper = chain(pts[::-1])
    return np.asarray(lower[:-1] + upper[:-1])


def _perimeter(poly: np.ndarray) -> float:
    edge = np.roll(poly, -1, axis=0) - poly
    return float(np.sum(np.hypot(edge[:, 0], edge[:, 1])))


def _union_is_convex(hull: np.ndarray, area: float, tol: float) -> bool:
    """Whether disjoint pieces of total ``area`` fill their convex ``hull``.

    True when the hull exceeds them by at most ``CONVEX_REL`` of their area, or by the
    float noise ``tol`` (a length) along the hull's perimeter.
    """
    return _area(hull) - area <= max(CONVEX_REL * area, tol * _perimeter(hull))


def _outline_edges(tris: np.ndarray) -> np.ndarray:
    """(e, 2) directed boundary edges of a set of CCW triangles.

    Interior edges appear once in each direction and cancel; what is left runs
    counter-clockwise around the region and clockwise around its holes. Edges of a
    T-junction do not cancel, but they coincide with their opposites and cancel in the
    winding count of :func:`_trapezoids`.
    """
    edges = np.concatenate([tris[:, [0, 1]], tris[:, [1, 2]], tris[:, [2, 0]]])
    key, count = np.unique(edges, axis=0, return_counts=True)
    forward = {(int(a), int(b)): int(c) for (a, b), c in zip(key, count)}
    out = []
    for (a, b), c in forward.items():
        out += [(a, b)] * max(c - forward.get((b, a), 0), 0)
    return np.asarray(out, dtype=np.int64).reshape(-1, 2)


def _trapezoids(uv: np.ndarray, edges: np.ndarray, tol: float) -> list:
    """Slab decomposition of the region bounded by directed ``edges``: convex trapezoids.

    The region is cut along ``t2`` at every distinct outline ``t1`` coordinate (values
    within ``tol`` are one cut), so no outline vertex lies inside a slab; inside a slab the
    region is a stack of trapezoids between edges, found by the winding number (an edge
    running toward +t1 has the region above it).

    Returns
    -------
    list of (slab, lower, upper) with lower and upper (2, 2) arrays: the (t1, t2) end points
    of the trapezoid's lower and upper sides at the slab's left and right cuts.
    """
    x = uv[:, 0]
    order = np.argsort(x, kind="stable")
    cut_of = np.empty(len(x), dtype=np.int64)
    cuts = []
    for i in order:
        if not cuts or x[i] - cuts[-1][-1] > tol:
            cuts.append([x[i]])
        else:
            cuts[-1].append(x[i])
        cut_of[i] = len(cuts) - 1
    cut_x = np.array([np.mean(c) for c in cuts])
    i0, i1 = cut_of[edges[:, 0]], cut_of[edges[:, 1]]
    sloped = i0 != i1
    edges, i0, i1 = edges[sloped], i0[sloped], i1[sloped]
    sign = np.where(i1 > i0, 1, -1)
    lo_cut, hi_cut = np.minimum(i0, i1), np.maximum(i0, i1)
    p, q = uv[edges[:, 0]], uv[edges[:, 1]]
    xp, xq = cut_x[i0], cut_x[i1]

    def y_at(idx, xs):
        w = (xs - xp[idx]) / (xq[idx] - xp[idx])
        return p[idx, 1] + w * (q[idx, 1] - p[idx, 1])

    out = []
    for k in range(len(cut_x) - 1):
        idx = np.flatnonzero((lo_cut <= k) & (hi_cut >= k + 1))
        if len(idx) == 0:
            continue
        xa, xb = cut_x[k], cut_x[k + 1]
        ya, yb = y_at(idx, xa), y_at(idx, xb)
        mid = 0.5 * (ya + yb)
        rank = np.lexsort((-sign[idx], mid))   # entering edges first on ties
        winding, start = 0, None
        for r in rank:
            before = winding
            winding += int(sign[idx[r]])
            if before <= 0 < winding:
                start = r
            elif winding <= 0 < before:
                lower = np.array([[xa, ya[start]], [xb, yb[start]]])
                upper = np.array([[xa, ya[r]], [xb, yb[r]]])
                out.append((k, lower, upper))
    return out


def _trapezoid_polygon(lower: np.ndarray, upper: np.ndarray, tol: float) -> np.ndarray:
    """CCW vertices of a trapezoid from its lower and upper sides; coincident corners merged."""
    pts = [lower[0], lower[1]]
    if upper[1, 1] - lower[1, 1] > tol:
        pts.append(upper[1])
    pts.append(upper[0])
    if upper[0, 1] - lower[0, 1] <= tol:
        pts.pop()
    return np.asarray(pts)


def _convex_pieces(tris: np.ndarray, uv: np.ndarray, tol: float) -> list:
    """Cover the region of disjoint CCW triangles by few disjoint convex pieces.

    The region's outline is cut into slab trapezoids (:func:`_trapezoids`); sweeping the
    slabs along ``t1``, each trapezoid joins the piece it touches in the previous slab when
    their union is convex (:func:`_union_is_convex`); then any two pieces whose union is
    convex are merged. Interior vertices of the triangulation play no part.

    Parameters
    ----------
    tris : (t, 3) int
        Triangles as indices into ``uv``, counter-clockwise, disjoint interiors.
    uv : (p, 2) float
        Vertex coordinates.
    tol : float
        Float noise on the coordinates, a length.

    Returns
    -------
    list of (k, 2) float
        Counter-clockwise convex pieces.
    """
    pieces = []           # [hull, area, open_side] with open_side (slab, y0, y1) or None
    previous = []         # indices of pieces whose right side is at the current cut
    current = []
    slab = None
    for k, lower, upper in _trapezoids(uv, _outline_edges(tris), tol):
        if k != slab:
            previous = [i for i in current if pieces[i][2][0] == k - 1] if slab == k - 1 else []
            current, slab = [], k
        poly = _trapezoid_polygon(lower, upper, tol)
        if len(poly) < 3:
            continue
        area = _area(poly)
        if area <= 0.0:
            continue
        y0, y1 = lower[0, 1], upper[0, 1]
        placed = False
        for i in previous:
            hull, total, side = pieces[i]
            if min(side[2], y1) - max(side[1], y0) <= tol:
                continue              # does not touch along the cut
            candidate = _convex_hull(np.vstack([hull, poly]))
            if _union_is_convex(candidate, total + area, tol):
                pieces[i] = [candidate, total + area, (k, lower[1, 1], upper[1, 1])]
                previous.remove(i)
                current.append(i)
                placed = True
                break
        if not placed:
            pieces.append([_convex_hull(poly), area, (k, lower[1, 1], upper[1, 1])])
            current.append(len(pieces) - 1)

    merged = True
    while merged:
        merged = False
        for i in range(len(pieces)):
            for j in range(i + 1, len(pieces)):
                candidate = _convex_hull(np.vstack([pieces[i][0], pieces[j][0]]))
                total = pieces[i][1] + pieces[j][1]
                if _union_is_convex(candidate, total, tol):
                    pieces[i] = [candidate, total, None]
                    del pieces[j]
                    merged = True
                    break
            if merged:
                break
    return [hull for hull, _, _ in pieces]


# --------------------------------------------------------------------------- link meshes


def _check_link_inputs(vertices, faces, normal, t1):
    v = np.asarray(vertices, dtype=np.float64)
    if v.ndim != 2 or v.shape[1] != 3 or len(v) < 3:
        raise ValueError(f"expected vertices with shape (n, 3), n >= 3, got {v.shape}")
    if not np.all(np.isfinite(v)):
        bad = int(np.flatnonzero(~np.all(np.isfinite(v), axis=1))[0])
        raise ValueError(f"expected finite vertices, got non-finite vertex {bad}: "
                         f"{v[bad].tolist()}")
    f_raw = np.asarray(faces)
    if f_raw.ndim != 2 or f_raw.shape[1] != 3 or len(f_raw) < 1:
        raise ValueError(f"expected faces with shape (m, 3), m >= 1, got {f_raw.shape}")
    if f_raw.dtype.kind not in "iu":
        if f_raw.dtype.kind != "f" or not np.all(np.isfinite(f_raw)) or \
                np.any(f_raw != np.round(f_raw)):
            raise ValueError(f"expected integer vertex indices in faces, got dtype {f_raw.dtype}")
    f = f_raw.astype(np.int64)
    if f.min() < 0 or f.max() >= len(v):
        raise ValueError(f"expected face indices in [0, {len(v) - 1}], "
                         f"got [{int(f.min())}, {int(f.max())}]")
    n = checks.unit(normal, "normal")
    a = checks.array(t1, (3,), "t1")
    a_len = float(np.linalg.norm(a))
    perp = a - np.dot(a, n) * n
    perp_len = float(np.linalg.norm(perp))
    # the rule of a pad_axis in an input file (frames.pad_frame)
    if a_len == 0.0 or perp_len < tolerances.PARALLEL * a_len:
        angle = math.degrees(math.atan2(perp_len, abs(float(np.dot(a, n))))) if a_len else 0.0
        raise ValueError(f"expected t1 not parallel to the normal, got t1 = {a.tolist()} at "
                         f"{angle:.3g} degrees from normal = {n.tolist()}")
    return v, f, n, perp / perp_len


def pad_from_link(vertices, faces, normal, t1, *, angle_tol: float = ANGLE_TOL,
                  plane_tol: float = PLANE_TOL) -> tuple[PadShape, np.ndarray]:
    """The flat pad area of a finger link mesh, by clustering the link's own faces.

    The paper (end of section IV-B) clusters the polygon model of each finger link to find
    the boundary of the flat area on the finger surface. Here:

    1. Seed: the pad face looks toward the object, so its outward normal ``m`` points along
       the pressing direction (``m . normal > 0``; docs/CONVENTIONS.md: the object's faces
       that face the pad have ``m . n < 0``). Among the faces whose normal is within
       ``angle_tol`` of the best-aligned one, the seed is the front-most (largest centroid
       height along ``normal``), the largest of those within ``plane_tol`` of that height.
    2. Grow over edge-adjacent faces (shared vertex indices; exact duplicate vertices are
       merged first) whose normal is within ``angle_tol`` of the seed's and whose three
       vertices lie within ``plane_tol`` of the seed plane.
    3. Project the cluster on the pad axes ``(t1, t2 = normal x t1)``. When its convex hull
       has the cluster's area (within ``CONVEX_REL``, or float32 noise along its perimeter,
       see ``FLOAT32_REL``) the pad is that hull; otherwise the cluster's triangles are
       cut into slab trapezoids along ``t1``, merged while convex into disjoint convex
       pieces (few, not provably the fewest).

    The pad plane is perpendicular to ``normal`` through the front-most cluster vertex; the
    pad centre is the area centroid of the projected cluster (areas measured in the pad
    plane).

    Parameters
    ----------
    vertices : (n, 3) float
        Link mesh vertices in the link frame, metres (apply the mesh's units first).
    faces : (m, 3) int
        Triangles, counter-clockwise seen from outside (outward normals).
    normal : (3,) float
        Unit pressing direction in the link frame, from the finger into the object.
    t1 : (3,) float
        Direction of the pad's first axis; made orthogonal to ``normal`` and normalised.
    angle_tol : float, default ``ANGLE_TOL``
        Largest angle between coplanar face normals, radians.
    plane_tol : float, default ``PLANE_TOL``
        Largest distance of a flat-area vertex from the seed plane, metres.

    Returns
    -------
    pad : PadShape
        The flat area in ``(t1, t2)``, origin at its area centroid.
    center : (3,) float
        Link-frame point of the pad origin on the pad plane:
        ``c1 * t1 + c2 * t2 + s * normal``.

    Raises
    ------
    ValueError
        On malformed input (shapes, non-finite values, indices out of range, a non-unit
        normal, ``t1`` parallel to ``normal``, non-positive tolerances), and when no face of
        the link faces the pressing direction.
    """
    v, f, n, u1 = _check_link_inputs(vertices, faces, normal, t1)
    angle_tol = checks.positive(angle_tol, "angle_tol (rad)")
    plane_tol = checks.positive(plane_tol, "plane_tol (m)")
    if not angle_tol < math.pi / 2:
        raise ValueError(f"expected angle_tol below pi/2 rad, got {angle_tol!r}")
    u2 = np.cross(n, u1)

    extent = float(np.max(np.abs(v)))
    noise = FLOAT32_REL * max(extent, TINY)

    # Merge exact duplicates so that the adjacency sees shared edges of unindexed meshes.
    v, inverse = np.unique(v, axis=0, return_inverse=True)
    f = inverse.reshape(-1)[f]

    tri = v[f]
    cross = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    twice_area = np.linalg.norm(cross, axis=1)
    span = float(np.linalg.norm(v.max(axis=0) - v.min(axis=0)))
    solid = twice_area > DEGENERATE_REL * span * span
    if not np.any(solid):
        raise ValueError("expected a link mesh with faces of non-zero area, "
                         "got only degenerate faces")
    unit = np.zeros_like(cross)
    unit[solid] = cross[solid] / twice_area[solid, None]
    facing = unit @ n
    facing[~solid] = -np.inf
    best = float(np.max(facing))
    if not best > tolerances.FACING:
        raise ValueError(
            f"no face of the link faces the pressing direction normal = {n.tolist()}: expected "
            f"a face with outward normal m . normal > {tolerances.FACING:g}, got at most "
            f"{best:.6g}; check the normal's sign and the mesh's winding")

    # Seed: aligned to within angle_tol of the best face, then front-most, then largest.
    best_angle = math.acos(min(best, 1.0))
    aligned = solid & (facing >= math.cos(min(best_angle + angle_tol, math.pi / 2)))
    height = tri.mean(axis=1) @ n
    front = float(np.max(height[aligned]))
    near_front = np.flatnonzero(aligned & (height >= front - plane_tol))
    seed = int(near_front[np.argmax(twice_area[near_front])])

    m_s = unit[seed]
    d = (v - tri[seed].mean(axis=0)) @ m_s
    on_plane = np.abs(d) <= plane_tol
    coplanar = np.all(on_plane[f], axis=1) & (~solid | (unit @ m_s >= math.cos(angle_tol)))
    # shared edges found on undirected vertex pairs: the winding of a link mesh is not trusted
    members = np.flatnonzero(coplanar)
    label = adjacency.regions(*adjacency.face_adjacency_csr(adjacency.half_edges(f), len(f)), members)
    cluster = members[label == label[np.searchsorted(members, seed)]]

    # Project on the pad plane.
    used, local = np.unique(f[cluster], return_inverse=True)
    local = local.reshape(-1, 3)
    uv = np.column_stack([v[used] @ u1, v[used] @ u2])
    t = uv[local]
    area2 = _cross2(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0])
    keep = area2 > 0.0
    if not np.any(keep):
        raise ValueError(f"the link's flat face is edge-on to the pressing direction "
                         f"normal = {n.tolist()}: its projection on the pad plane has no area")
    local, t, area2 = local[keep], t[keep], area2[keep]
    cluster_area = 0.5 * float(np.sum(area2))
    centroid = (area2 @ t.mean(axis=1)) / float(np.sum(area2))
    s = float(np.max(v[used] @ n))
    center = centroid[0] * u1 + centroid[1] * u2 + s * n

    uv = uv - centroid
    hull = _convex_hull(uv[np.unique(local)])
    if _union_is_convex(hull, cluster_area, noise):
        pieces = [_drop_collinear(hull, noise)]
    else:
        pieces = [_drop_collinear(p, noise) for p in _convex_pieces(local, uv, noise)]
        pieces.sort(key=lambda p: (-_area(p), tuple(p.mean(axis=0))))
    return PadShape(tuple(pieces)), center
