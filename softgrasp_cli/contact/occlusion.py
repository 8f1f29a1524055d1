"""Hidden-surface removal for pieces in the pad plane, in padded (N, C, 2) polygon form.

Each piece is a convex polygon of ``polygon``'s batches with an affine depth
``z = alpha + beta x + gamma y`` along the pressing direction (``plane`` rows
``(alpha, beta, gamma)``). Where pieces overlap in the pad plane, only the nearest (least
``z``) is reached by the pad (docs/CONVENTIONS.md, "A pad"); the rest of each
piece is kept as convex sub-pieces with the same parent. Only folded or layered surface
(scan defects, surfaces behind a thin part) ever overlaps, so this is the slow path.
"""

from __future__ import annotations

import math

import numpy as np

from ..compiled import kernel
from .integrate import numpy_sum
from .polygon import KEEP_ALL, clip_one, copy_into

#: Pieces closer than this (m) across an edge line only touch: rounding of shared edges.
TOUCH = 1e-13

#: Area (m^2) below which an overlap is rounding between neighbours, not a fold: far below
#: any contact's area, far above float64 noise on pieces of millimetres.
OVERLAP_AREA = 1e-16


def visible(pieces, counts, parent, plane, occluders=None):
    """The parts of each piece that no other piece (nor any extra occluder) hides.

    Parameters
    ----------
    pieces : (N, C, 2) float
        Counter-clockwise convex rows.
    counts : (N,) int
    parent : (N,) int
        Parent face row of each piece (kept for the sub-pieces).
    plane : (N, 3) float
        Depth plane of each piece.
    occluders : tuple of (M, C2, 2), (M,) and (M, 3) arrays, optional
        Pieces that hide others but are not kept themselves (surface facing away).

    Returns
    -------
    pieces, counts, parent
        In the same form; rows of unhidden pieces unchanged and in order.
    """
    n = len(counts)
    if occluders is not None and len(occluders[1]):
        width = max(pieces.shape[1], occluders[0].shape[1])
        every = np.concatenate([_widen(pieces, width), _widen(occluders[0], width)])
        every_counts = np.concatenate([counts, occluders[1]])
        every_plane = np.concatenate([plane, occluders[2]])
    else:
        every, every_counts, every_plane = pieces, counts, plane
    if len(every_counts) < 2:
        return pieces, counts, parent
    live = np.arange(every.shape[1])[None, :] < every_counts[:, None]
    lo = np.where(live[..., None], every, np.inf).min(axis=1)
    hi = np.where(live[..., None], every, -np.inf).max(axis=1)
    rows, cols = _overlapping_boxes(lo, hi)
    # only kept pieces are cut; any piece may hide them
    mine = rows < n
    rows, cols = rows[mine], cols[mine]
    keep = _interiors_meet(every, every_counts, rows, cols)
    rows, cols = rows[keep], cols[keep]
    if len(rows) == 0:
        return pieces, counts, parent

    out, out_parent, changed = [], [], set()
    by_row = {}
    for i, j in zip(rows, cols):
        by_row.setdefault(int(i), []).append(int(j))
    every = np.ascontiguousarray(every, dtype=np.float64)
    every_plane = np.ascontiguousarray(every_plane, dtype=np.float64)
    for i, others in by_row.items():
        subject = pieces[i, : counts[i]]
        hiding = []
        for j in others:
            poly, n_poly = _occluder(every, every_counts, every_plane, i, j)
            if n_poly:
                hiding.append(poly[:n_poly])
        if not hiding:
            continue
        remaining = [np.ascontiguousarray(subject, dtype=np.float64)]
        for occ in hiding:
            remaining = [part for piece in remaining for part in _subtract(piece, occ)]
            if not remaining:
                break
        changed.add(i)
        out.extend(remaining)
        out_parent.extend([parent[i]] * len(remaining))
    if not changed:
        return pieces, counts, parent
    keep = np.ones(n, dtype=bool)
    keep[list(changed)] = False
    width = max([pieces.shape[1]] + [len(p) for p in out])
    extra = np.zeros((len(out), width, 2))
    for k, p in enumerate(out):
        extra[k, : len(p)] = p
    base = np.pad(pieces[keep], ((0, 0), (0, width - pieces.shape[1]), (0, 0)))
    return (
        np.concatenate([base, extra]),
        np.concatenate([counts[keep], np.array([len(p) for p in out], dtype=np.int64)]),
        np.concatenate([parent[keep], np.array(out_parent, dtype=np.int64)]),
    )


def _widen(pieces, width):
    return np.pad(pieces, ((0, 0), (0, width - pieces.shape[1]), (0, 0)))


def _overlapping_boxes(lo, hi):
    """Pairs ``(i, j)``, ``i != j``, whose bounding boxes overlap with positive area."""
    rows, cols = _sweep(np.ascontiguousarray(lo), np.ascontiguousarray(hi))
    return np.concatenate([rows, cols]), np.concatenate([cols, rows])


@kernel
def _sweep(lo, hi):
    # along x: each box meets only the boxes that start before it ends
    order = np.argsort(lo[:, 0], kind="mergesort")
    starts = lo[order, 0]
    ends = np.searchsorted(starts, hi[order, 0], side="left")
    rows = np.empty(16, dtype=np.int64)
    cols = np.empty(16, dtype=np.int64)
    found = 0
    for a in range(len(order)):
        i = order[a]
        for b in range(a + 1, ends[a]):
            j = order[b]
            if lo[j, 1] < hi[i, 1] and hi[j, 1] > lo[i, 1] and lo[j, 0] < hi[i, 0]:
                if found == len(rows):
                    rows = np.concatenate((rows, np.empty(found, dtype=np.int64)))
                    cols = np.concatenate((cols, np.empty(found, dtype=np.int64)))
                rows[found] = i
                cols[found] = j
                found += 1
    return rows[:found], cols[:found]


def _interiors_meet(pieces, counts, rows, cols) -> np.ndarray:
    """Whether each pair of convex pieces overlaps beyond touching (separating-axis test).

    Neighbours that share an edge or a vertex only touch: some edge line of one has the
    other wholly on its outer side, within ``TOUCH`` (m).
    """
    return _meet(np.ascontiguousarray(pieces, dtype=np.float64), np.asarray(counts, dtype=np.int64),
                 np.asarray(rows, dtype=np.int64), np.asarray(cols, dtype=np.int64), TOUCH)


@kernel
def _meet(pieces, counts, rows, cols, touch):
    out = np.empty(len(rows), dtype=np.bool_)
    for p in range(len(rows)):
        i, j = rows[p], cols[p]
        out[p] = not (_separated_by_edges_of(pieces, counts, i, j, touch)
                      or _separated_by_edges_of(pieces, counts, j, i, touch))
    return out


@kernel
def _separated_by_edges_of(pieces, counts, i, j, touch):
    """Whether some edge line of piece ``i`` has piece ``j`` wholly outside, within ``touch``."""
    n = counts[i]
    for e in range(n):
        f = e + 1 if e + 1 < n else 0
        ex = pieces[i, f, 0] - pieces[i, e, 0]
        ey = pieces[i, f, 1] - pieces[i, e, 1]
        length = math.hypot(ex, ey)
        if not length > 0.0:
            continue
        nx, ny = ey / length, -ex / length  # outward unit normal
        nearest = np.inf
        for v in range(counts[j]):
            dist = nx * (pieces[j, v, 0] - pieces[i, e, 0]) + ny * (pieces[j, v, 1] - pieces[i, e, 1])
            nearest = min(nearest, dist)
        if nearest >= -touch:
            return True
    return False


@kernel
def _occluder(pieces, counts, plane, i, j):
    """The convex part of piece ``j`` lying over piece ``i`` and nearer the pad, as a
    ``(k, 2)`` buffer and its vertex count (0: none)."""
    d0 = plane[j, 0] - plane[i, 0]
    d1 = plane[j, 1] - plane[i, 1]
    d2 = plane[j, 2] - plane[i, 2]
    cuts = _halfplanes(pieces[i], counts[i])
    # j nearer than i where d0 + d1 x + d2 y < 0; coplanar duplicates: the lower index wins
    nearer = np.empty((1, 3))
    if abs(d1) + abs(d2) == 0.0:
        if d0 < 0.0 or (d0 == 0.0 and j < i):
            nearer[0, 0], nearer[0, 1], nearer[0, 2] = KEEP_ALL[0], KEEP_ALL[1], KEEP_ALL[2]
        else:
            return np.zeros((0, 2)), 0
    else:
        nearer[0, 0], nearer[0, 1], nearer[0, 2] = d1, d2, -d0
    poly, n = clip_one(pieces[j], counts[j], _appended(cuts, nearer))
    if n < 3 or _area(poly, n) <= OVERLAP_AREA:
        return poly, 0
    return poly, n


def _subtract(piece, occluder):
    """Convex pieces of ``piece`` outside the convex ``occluder``."""
    parts, counts = _outside(piece, occluder)
    return [parts[k, : counts[k]] for k in range(len(counts))]


@kernel
def _outside(piece, occluder):
    planes = _halfplanes(occluder, len(occluder))
    cuts = np.empty_like(planes)
    parts = []
    for e in range(len(planes)):
        # outside this edge, inside every earlier one: the pieces are disjoint
        for q in range(3):
            cuts[e, q] = -planes[e, q]
            if e:
                cuts[e - 1, q] = planes[e - 1, q]
        poly, n = clip_one(piece, len(piece), cuts[: e + 1])
        if n >= 3 and _area(poly, n) > OVERLAP_AREA:
            parts.append(poly[:n].copy())
    width = 3
    for poly in parts:
        width = max(width, len(poly))
    out = np.zeros((len(parts), width, 2))
    counts = np.zeros(len(parts), dtype=np.int64)
    for k in range(len(parts)):
        copy_into(parts[k], len(parts[k]), out[k])
        counts[k] = len(parts[k])
    return out, counts


@kernel
def _appended(planes, more):
    out = np.empty((len(planes) + len(more), 3))
    for r in range(len(planes)):
        for q in range(3):
            out[r, q] = planes[r, q]
    for r in range(len(more)):
        for q in range(3):
            out[len(planes) + r, q] = more[r, q]
    return out


@kernel
def _area(poly, n):
    """``polygon.signed_areas`` of one polygon of ``n`` vertices, summed as numpy does."""
    terms = np.empty(n)
    for k in range(n):
        m = k + 1 if k + 1 < n else 0
        terms[k] = poly[k, 0] * poly[m, 1] - poly[m, 0] * poly[k, 1]
    return 0.5 * numpy_sum(terms, 0, n)


@kernel
def _halfplanes(poly, n):
    """``polygon.halfplanes`` of a convex CCW polygon's ``n`` first vertices, without those
    of repeated vertices (clipping leaves them): their complement would be the whole plane."""
    planes = np.empty((n, 3))
    kept = 0
    for k in range(n):
        m = k + 1 if k + 1 < n else 0
        a = poly[m, 1] - poly[k, 1]
        b = -(poly[m, 0] - poly[k, 0])
        if a != 0.0 or b != 0.0:
            planes[kept, 0], planes[kept, 1] = a, b
            planes[kept, 2] = a * poly[k, 0] + b * poly[k, 1]
            kept += 1
    return planes[:kept]
