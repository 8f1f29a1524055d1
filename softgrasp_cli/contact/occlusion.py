"""Hidden-surface removal for pieces in the pad plane, in padded (N, C, 2) polygon form.

Each piece is a convex polygon of ``polygon``'s batches with an affine depth
``z = alpha + beta x + gamma y`` along the pressing direction (``plane`` rows
``(alpha, beta, gamma)``). Where pieces overlap in the pad plane, only the nearest (least
``z``) is reached by the pad (docs/CONVENTIONS.md, "A pad"); the rest of each
piece is kept as convex sub-pieces with the same parent. Only folded or layered surface
(scan defects, surfaces behind a thin part) ever overlaps, so this is the slow path.
"""

from __future__ import annotations

import numpy as np

from . import polygon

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
    for i, others in by_row.items():
        subject = pieces[i, : counts[i]]
        hiding = [o for j in others if (o := _occluder(every, every_counts, every_plane, i, j)) is not None]
        if not hiding:
            continue
        remaining = [subject]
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
    order = np.argsort(lo[:, 0], kind="stable")
    rows, cols = [], []
    # sweep along x: each box meets only the boxes that start before it ends
    starts = lo[order, 0]
    ends = np.searchsorted(starts, hi[order, 0], side="left")
    for a in range(len(order)):
        b = np.arange(a + 1, ends[a])
        if len(b) == 0:
            continue
        i, j = order[a], order[b]
        meet = (lo[j, 1] < hi[i, 1]) & (hi[j, 1] > lo[i, 1]) & (lo[j, 0] < hi[i, 0])
        j = j[meet]
        rows.append(np.full(len(j), i))
        cols.append(j)
    if not rows:
        return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)
    rows, cols = np.concatenate(rows), np.concatenate(cols)
    return np.concatenate([rows, cols]), np.concatenate([cols, rows])


def _interiors_meet(pieces, counts, rows, cols) -> np.ndarray:
    """Whether each pair of convex pieces overlaps beyond touching (separating-axis test).

    Neighbours that share an edge or a vertex only touch: some edge line of one has the
    other wholly on its outer side, within ``TOUCH`` (m).
    """
    out = np.zeros(len(rows), dtype=bool)
    for start in range(0, len(rows), 20000):
        i, j = rows[start : start + 20000], cols[start : start + 20000]
        separated = _separated_by_edges_of(pieces, counts, i, j) | _separated_by_edges_of(pieces, counts, j, i)
        out[start : start + 20000] = ~separated
    return out


def _separated_by_edges_of(pieces, counts, i, j) -> np.ndarray:
    cap = pieces.shape[1]
    slots = np.arange(cap)
    live_i = slots[None, :] < counts[i][:, None]
    live_j = slots[None, :] < counts[j][:, None]
    a = pieces[i]
    nxt = np.take_along_axis(a, ((slots[None, :] + 1) % counts[i][:, None])[..., None], axis=1)
    edge = nxt - a
    length = np.hypot(edge[..., 0], edge[..., 1])
    with np.errstate(divide="ignore", invalid="ignore"):
        nx, ny = edge[..., 1] / length, -edge[..., 0] / length  # outward unit normals
    b = pieces[j]
    # signed distance of every vertex of j outside every edge of i: (P, C_i, C_j)
    dist = nx[..., None] * (b[:, None, :, 0] - a[..., 0:1]) + ny[..., None] * (b[:, None, :, 1] - a[..., 1:2])
    dist = np.where(live_j[:, None, :], dist, np.inf)
    outside = dist.min(axis=2) >= -TOUCH
    return np.any(outside & live_i & (length > 0), axis=1)


def _occluder(pieces, counts, plane, i, j):
    """The convex part of piece ``j`` lying over piece ``i`` and nearer the pad, or None."""
    d = plane[j] - plane[i]
    # j nearer than i where d0 + d1 x + d2 y < 0; coplanar duplicates: the lower index wins
    if abs(d[1]) + abs(d[2]) == 0.0:
        if d[0] < 0.0 or (d[0] == 0.0 and j < i):
            nearer = polygon.KEEP_ALL
        else:
            return None
    else:
        nearer = np.array([d[1], d[2], -d[0]])
    planes = np.concatenate([_halfplanes(pieces[i, : counts[i]]), [nearer]])
    clipped, n = polygon.clip_many(pieces[j : j + 1, : counts[j]], counts[j : j + 1], planes[None])
    if n[0] < 3:
        return None
    poly = clipped[0, : n[0]]
    if polygon.signed_areas(poly[None], np.array([len(poly)]))[0] <= OVERLAP_AREA:
        return None
    return poly


def _subtract(piece, occluder):
    """Convex pieces of ``piece`` outside the convex ``occluder``."""
    planes = _halfplanes(occluder)
    parts = []
    inside = np.zeros((0, 3))
    for plane in planes:
        # outside this edge, inside every earlier one: the pieces are disjoint
        cut = np.concatenate([inside, [-plane]])
        clipped, n = polygon.clip_many(piece[None], np.array([len(piece)]), cut[None])
        if n[0] >= 3:
            poly = clipped[0, : n[0]]
            if polygon.signed_areas(poly[None], n)[0] > OVERLAP_AREA:
                parts.append(poly)
        inside = np.concatenate([inside, [plane]])
    return parts


def _halfplanes(poly):
    """Half-planes of a convex CCW polygon, without those of repeated vertices (clipping
    leaves them): their complement would be the whole plane."""
    planes = polygon.halfplanes(poly)
    return planes[(planes[:, 0] != 0.0) | (planes[:, 1] != 0.0)]
