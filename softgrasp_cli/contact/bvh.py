"""A bounding-volume hierarchy of a mesh's faces in arrays, and box queries on it.

The broad and narrow phase of "which faces meet this box" in one compiled call
(``softgrasp_cli.compiled``), returning face ids as an array: no per-face Python object.

Data form: the tree is implicit and complete. Faces are sorted along a Morton curve of
their centroids and grouped ``LEAF`` at a time into leaves; the leaves, padded with empty
boxes to a power of two, are the last level of a binary heap (node ``i`` has children
``2i + 1`` and ``2i + 2``). ``lo``/``hi`` are (nodes, 3) float box corners, object frame, m;
an empty box has ``lo = +inf``, ``hi = -inf``. A box query is a centre (3,), a rotation
(3, 3) whose columns are the box axes and half extents (3,), as ``collision.MeshBVH``'s.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..compiled import kernel

#: Faces per leaf: few, so that the exact triangle test runs on few faces per leaf reached.
LEAF = 4

#: Bits per axis of the Morton code (3 x 10 bits fit an int64 with room).
MORTON_BITS = 10

#: A face this close (m) to a box touches it: the rounding of taking corners into the box's
#: frame (1e-17 m on objects of decimetres), far below any query's own slack.
TOUCH = 1e-12


@dataclass(frozen=True, slots=True)
class FaceTree:
    """The faces of a mesh in a complete binary tree of boxes.

    Attributes
    ----------
    lo, hi : (nodes, 3) float
        Node boxes, m; the last ``leaves`` rows are the leaves.
    triangles : (m, 3, 3) float
        Face corners in leaf order, m.
    ids : (m,) int
        Mesh face id of each row of ``triangles``.
    leaves : int
        A power of two; leaf ``k`` holds rows ``LEAF k`` to ``LEAF (k + 1)``.
    """

    lo: np.ndarray
    hi: np.ndarray
    triangles: np.ndarray
    ids: np.ndarray
    leaves: int


def build(vertices, faces) -> FaceTree:
    """The tree of a (n, 3) float vertex and (m, 3) int face array (trimesh's form)."""
    triangles = np.asarray(vertices, dtype=np.float64)[np.asarray(faces, dtype=np.int64)]
    m = len(triangles)
    centre = triangles.mean(axis=1)
    span = np.ptp(centre, axis=0) if m else np.zeros(3)
    cells = (1 << MORTON_BITS) - 1
    grid = np.zeros((m, 3), dtype=np.int64) if m == 0 else np.floor(
        (centre - centre.min(axis=0)) / np.where(span > 0.0, span, 1.0) * cells).astype(np.int64)
    code = np.zeros(m, dtype=np.int64)
    for bit in range(MORTON_BITS):
        for axis in range(3):
            code |= ((grid[:, axis] >> bit) & 1) << (3 * bit + axis)
    order = np.argsort(code, kind="stable")
    triangles = np.ascontiguousarray(triangles[order])
    n_leaves = max(-(-m // LEAF), 1)
    leaves = 1 << (n_leaves - 1).bit_length()
    lo = np.full((2 * leaves - 1, 3), np.inf)
    hi = np.full((2 * leaves - 1, 3), -np.inf)
    if m:
        starts = np.arange(0, m, LEAF)
        first = leaves - 1
        lo[first : first + len(starts)] = np.minimum.reduceat(triangles.min(axis=1), starts)
        hi[first : first + len(starts)] = np.maximum.reduceat(triangles.max(axis=1), starts)
    level = leaves // 2
    while level >= 1:
        parents = np.arange(level - 1, 2 * level - 1)
        lo[parents] = np.minimum(lo[2 * parents + 1], lo[2 * parents + 2])
        hi[parents] = np.maximum(hi[2 * parents + 1], hi[2 * parents + 2])
        level //= 2
    return FaceTree(lo, hi, triangles, order.astype(np.int64), leaves)


def faces_in_box(tree: FaceTree, center, rotation, half_extents) -> np.ndarray:
    """Faces that meet a solid box (touching or inside it), sorted ids, (k,) int."""
    found = _query(tree.lo, tree.hi, tree.triangles, tree.ids, tree.leaves,
                   np.ascontiguousarray(center, dtype=np.float64),
                   np.ascontiguousarray(rotation, dtype=np.float64),
                   np.ascontiguousarray(half_extents, dtype=np.float64))
    found.sort()  # numpy's sort: numba's takes seconds to compile
    return found


@kernel
def _query(lo, hi, triangles, ids, leaves, center, rotation, half):
    m = len(ids)
    # the box's own bounds in the object frame cull nodes on the way down (cheap); its axes
    # then cull the leaves reached, before their faces' exact tests
    ext = np.empty(3)
    for i in range(3):
        ext[i] = (abs(rotation[i, 0]) * half[0] + abs(rotation[i, 1]) * half[1]
                  + abs(rotation[i, 2]) * half[2])
    out = np.empty(m, dtype=np.int64)
    found = 0
    stack = np.empty(64, dtype=np.int64)
    stack[0] = 0
    top = 1
    first_leaf = leaves - 1
    local = np.empty((3, 3))
    scratch = np.empty((3, 3))
    while top > 0:
        top -= 1
        node = stack[top]
        if not _bounds_meet(lo, hi, node, center, ext):
            continue
        if node < first_leaf:
            stack[top] = 2 * node + 1
            stack[top + 1] = 2 * node + 2
            top += 2
            continue
        if not _axes_meet(lo, hi, node, center, rotation, half):
            continue
        start = (node - first_leaf) * LEAF
        for row in range(start, min(start + LEAF, m)):
            for k in range(3):
                for a in range(3):
                    local[k, a] = ((triangles[row, k, 0] - center[0]) * rotation[0, a]
                                   + (triangles[row, k, 1] - center[1]) * rotation[1, a]
                                   + (triangles[row, k, 2] - center[2]) * rotation[2, a])
            if _triangle_meets(local, half, scratch):
                out[found] = ids[row]
                found += 1
    return out[:found]


@kernel
def _bounds_meet(lo, hi, node, center, ext):
    """Whether a node box meets the query box's bounds in the object frame (an empty node
    never does)."""
    if lo[node, 0] > hi[node, 0]:
        return False
    for i in range(3):
        if lo[node, i] > center[i] + ext[i] + TOUCH or hi[node, i] < center[i] - ext[i] - TOUCH:
            return False
    return True


@kernel
def _axes_meet(lo, hi, node, center, rotation, half):
    """Whether a node box is separated from the query box along none of the query box's
    axes (conservative: the cross-product axes are left out)."""
    for a in range(3):
        mid = 0.0
        reach = 0.0
        for i in range(3):
            mid += (0.5 * (lo[node, i] + hi[node, i]) - center[i]) * rotation[i, a]
            reach += 0.5 * (hi[node, i] - lo[node, i]) * abs(rotation[i, a])
        if abs(mid) > half[a] + reach + TOUCH:
            return False
    return True


@kernel
def _triangle_meets(v, half, e):
    """Separating-axis test of a triangle (rows in box coordinates) against the box
    ``|x_a| <= half_a``: the box's three axes, the triangle's normal and the nine
    products of an edge with an axis; touching (within ``TOUCH``) counts as meeting."""
    for a in range(3):
        if min(v[0, a], v[1, a], v[2, a]) > half[a] + TOUCH or max(v[0, a], v[1, a], v[2, a]) < -half[a] - TOUCH:
            return False
    for k in range(3):  # edges, into the caller's scratch (k, 3)
        for a in range(3):
            e[k, a] = v[(k + 1) % 3, a] - v[k, a]
    normal0 = e[0, 1] * e[1, 2] - e[0, 2] * e[1, 1]
    normal1 = e[0, 2] * e[1, 0] - e[0, 0] * e[1, 2]
    normal2 = e[0, 0] * e[1, 1] - e[0, 1] * e[1, 0]
    offset = normal0 * v[0, 0] + normal1 * v[0, 1] + normal2 * v[0, 2]
    size = math.sqrt(normal0 * normal0 + normal1 * normal1 + normal2 * normal2)
    if abs(offset) > abs(normal0) * half[0] + abs(normal1) * half[1] + abs(normal2) * half[2] + TOUCH * size:
        return False
    for k in range(3):
        for a in range(3):
            # axis = unit_a x edge_k
            b, c = (a + 1) % 3, (a + 2) % 3
            ab, ac = -e[k, c], e[k, b]
            p0 = ab * v[0, b] + ac * v[0, c]
            p1 = ab * v[1, b] + ac * v[1, c]
            p2 = ab * v[2, b] + ac * v[2, c]
            reach = abs(ab) * half[b] + abs(ac) * half[c] + TOUCH * math.sqrt(ab * ab + ac * ac)
            if min(p0, p1, p2) > reach or max(p0, p1, p2) < -reach:
                return False
    return True
