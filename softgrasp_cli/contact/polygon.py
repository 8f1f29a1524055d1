"""Batches of convex polygons in the pad plane, in padded (N, C, 2) float form.

Row ``i`` holds ``counts[i]`` counter-clockwise vertices in ``polygons[i, :counts[i]]``, in the
pad axes ``(t1, t2)``, metres (docs/CONVENTIONS.md, "A pad"); the slots after them are
unused. Rows with fewer than three vertices are empty. A half-plane is a row ``(a, b, c)``:
inside when ``a x + b y <= c``. Clipping runs compiled (``clip_into``: one Sutherland-Hodgman
step of one polygon), row by row.
"""

from __future__ import annotations

import numpy as np

from ..compiled import kernel

#: The half-plane that keeps everything: pads plane lists of unequal length.
KEEP_ALL = np.array([0.0, 0.0, 1.0])


def clip(polygons, counts, planes) -> tuple[np.ndarray, np.ndarray]:
    """Clip each polygon by its own half-plane (one Sutherland-Hodgman step per row).

    Parameters
    ----------
    polygons : (N, C, 2) float
    counts : (N,) int
    planes : (N, 3) float
        One half-plane per row.

    Returns
    -------
    polygons : (N, C', 2) float
        ``C'`` is ``C + 1`` but for rounding on near-collinear rows.
    counts : (N,) int
    """
    polygons, counts, planes = _batch(polygons, counts, planes[:, None, :])
    if len(counts) == 0:
        return np.zeros((0, polygons.shape[1] + 1, 2)), np.zeros(0, dtype=np.int64)
    return _clip_rows(polygons, counts, planes)


def clip_many(polygons, counts, planes) -> tuple[np.ndarray, np.ndarray]:
    """Clip each polygon by a list of half-planes.

    Parameters
    ----------
    polygons : (N, C, 2) float
    counts : (N,) int
    planes : (N, R, 3) float
        Pad short lists with ``KEEP_ALL``.

    Returns
    -------
    polygons : (N, C + R, 2) float
    counts : (N,) int
    """
    if planes.shape[1] == 0:
        return polygons, counts
    polygons, counts, planes = _batch(polygons, counts, planes)
    if len(counts) == 0:
        return np.zeros((0, polygons.shape[1] + planes.shape[1], 2)), np.zeros(0, dtype=np.int64)
    return _clip_rows(polygons, counts, planes)


def _batch(polygons, counts, planes):
    return (np.asarray(polygons, dtype=np.float64), np.asarray(counts, dtype=np.int64),
            np.ascontiguousarray(planes, dtype=np.float64))


@kernel
def clip_into(source, n, a, b, c, target) -> int:
    """One Sutherland-Hodgman step of the ``n`` first rows of ``source`` (k, 2) by
    ``a x + b y <= c`` into ``target`` (at least 2n rows); the vertex count it wrote."""
    m = 0
    for i in range(n):
        j = i + 1 if i + 1 < n else 0
        f = source[i, 0] * a + source[i, 1] * b - c
        g = source[j, 0] * a + source[j, 1] * b - c
        if f <= 0.0:
            target[m, 0] = source[i, 0]
            target[m, 1] = source[i, 1]
            m += 1
        # strict sign change: a vertex on the line is kept once, never duplicated
        if (f < 0.0 and g > 0.0) or (f > 0.0 and g < 0.0):
            t = f / (f - g)
            target[m, 0] = source[i, 0] + t * (source[j, 0] - source[i, 0])
            target[m, 1] = source[i, 1] + t * (source[j, 1] - source[i, 1])
            m += 1
    return m


@kernel
def clip_one(polygon, n, planes):
    """``clip_many`` of one polygon, its ``n`` first rows of ``polygon`` (k, 2) by the rows
    of ``planes`` (R, 3), R >= 1: a buffer of vertices and their count (0 when empty)."""
    # a convex polygon gains at most one vertex a step; near-collinear vertices that
    # straddle the line in rounding can add more, so the buffers grow with the data
    size = 2 * (n + len(planes)) + 2
    front = np.empty((size, 2))
    back = np.empty((size, 2))
    copy_into(polygon, n, front)
    for s in range(len(planes)):
        if n == 0:
            break
        if len(back) < 2 * n:
            back = np.empty((2 * n, 2))
        n = clip_into(front, n, planes[s, 0], planes[s, 1], planes[s, 2], back)
        front, back = back, front
        if n < 3:
            n = 0
    return front, n


@kernel
def copy_into(source, n, target):
    """``target[:n] = source[:n]`` of (k, 2) vertex arrays (a loop: numba's slice
    assignment costs seconds of compilation)."""
    for i in range(n):
        target[i, 0] = source[i, 0]
        target[i, 1] = source[i, 1]


@kernel
def widened(batch, width):
    """A copy of a (N, C, 2) batch padded with zeros to ``width`` slots."""
    out = np.zeros((batch.shape[0], width, 2))
    for r in range(batch.shape[0]):
        copy_into(batch[r], batch.shape[1], out[r])
    return out


@kernel
def _clip_rows(polygons, counts, planes):
    rows, cap, _ = polygons.shape
    out = np.zeros((rows, cap + planes.shape[1] + 1, 2))
    new = np.zeros(rows, dtype=np.int64)
    widest = 3
    for r in range(rows):
        poly, n = clip_one(polygons[r], min(counts[r], cap), planes[r])
        widest = max(widest, n)
        if n > out.shape[1]:
            out = widened(out, 2 * n)
        copy_into(poly, n, out[r])
        new[r] = n
    return out[:, :widest], new


def halfplanes(polygons, unit: bool = False) -> np.ndarray:
    """Half-planes of the edges of counter-clockwise convex polygons.

    Parameters
    ----------
    polygons : (..., k, 2) float
        Every vertex live (no padded slots).
    unit : bool
        Scale each row so that ``(a, b)`` is the unit outward normal.

    Returns
    -------
    planes : (..., k, 3) float
        Edge ``j`` runs from vertex ``j`` to ``j + 1``; inside is to its left. A zero-length
        edge gives ``(0, 0, 0)`` (or NaN with ``unit``): it cuts nothing.
    """
    polygons = np.asarray(polygons, dtype=np.float64)
    edge = np.roll(polygons, -1, axis=-2) - polygons
    a, b = edge[..., 1], -edge[..., 0]
    if unit:
        length = np.hypot(edge[..., 0], edge[..., 1])
        a, b = a / length, b / length
    return np.stack([a, b, a * polygons[..., 0] + b * polygons[..., 1]], axis=-1)


def signed_areas(polygons, counts=None) -> np.ndarray:
    """Shoelace areas, positive for counter-clockwise rows; (N,) float.

    ``counts`` defaults to every slot live.
    """
    polygons = np.asarray(polygons, dtype=np.float64)
    if counts is None:
        counts = np.full(len(polygons), polygons.shape[1])
    x, y, x1, y1, live = edges(polygons, counts)
    return 0.5 * np.sum(np.where(live, x * y1 - x1 * y, 0.0), axis=1)


def edges(polygons, counts):
    """Edge endpoints of every row and which edges exist."""
    cap = polygons.shape[1]
    slots = np.arange(cap)
    live = slots[None, :] < counts[:, None]
    nxt = (slots[None, :] + 1) % np.maximum(counts, 1)[:, None]
    following = np.take_along_axis(polygons, nxt[..., None], axis=1)
    # unused slots read as zeros, whatever they hold
    polygons = np.where(live[..., None], polygons, 0.0)
    following = np.where(live[..., None], following, 0.0)
    return polygons[..., 0], polygons[..., 1], following[..., 0], following[..., 1], live
