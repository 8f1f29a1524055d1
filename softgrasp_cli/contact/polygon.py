"""Batches of convex polygons in the pad plane, in padded (N, C, 2) float form.

Row ``i`` holds ``counts[i]`` counter-clockwise vertices in ``polygons[i, :counts[i]]``, in the
pad axes ``(t1, t2)``, metres (docs/CONVENTIONS.md, "A pad"); the slots after them are
unused. Rows with fewer than three vertices are empty. A half-plane is a row ``(a, b, c)``:
inside when ``a x + b y <= c``.
"""

from __future__ import annotations

import numpy as np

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
    n, cap, _ = polygons.shape
    if n == 0:
        return np.zeros((0, cap + 1, 2)), np.zeros(0, dtype=np.int64)
    slots = np.arange(cap)
    valid = slots[None, :] < counts[:, None]
    nxt = (slots[None, :] + 1) % np.maximum(counts, 1)[:, None]
    f = polygons[..., 0] * planes[:, 0:1] + polygons[..., 1] * planes[:, 1:2] - planes[:, 2:3]
    f_next = np.take_along_axis(f, nxt, axis=1)
    inside = (f <= 0.0) & valid
    # strict sign change: a vertex on the line is kept once, never duplicated
    cross = valid & (((f < 0.0) & (f_next > 0.0)) | ((f > 0.0) & (f_next < 0.0)))
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.where(cross, f / (f - f_next), 0.0)
    following = np.take_along_axis(polygons, nxt[..., None], axis=1)
    points = np.empty((n, 2 * cap, 2))
    points[:, 0::2] = polygons
    points[:, 1::2] = polygons + t[..., None] * (following - polygons)
    keep = np.empty((n, 2 * cap), dtype=bool)
    keep[:, 0::2] = inside
    keep[:, 1::2] = cross
    new_counts = keep.sum(axis=1)
    # a convex row gains at most one vertex; near-collinear vertices that straddle the line
    # in rounding can add more, so the width follows the data
    width = max(int(new_counts.max()), 3)
    order = np.argsort(~keep, axis=1, kind="stable")[:, :width]
    out = np.take_along_axis(points, order[..., None], axis=1)
    new_counts[new_counts < 3] = 0
    return out, new_counts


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
    for r in range(planes.shape[1]):
        polygons, counts = clip(polygons, counts, planes[:, r])
    return polygons, counts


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
