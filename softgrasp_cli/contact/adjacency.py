"""Face adjacency of triangle meshes, in trimesh's (m, 3) int face form.

Faces are vertex-index triples, counter-clockwise seen from outside once wound consistently
(docs/CONVENTIONS.md, "Signs"). The adjacency is built from half-edges: every face contributes its three directed edges
``(v0, v1), (v1, v2), (v2, v0)``; half-edges on the same undirected edge are twins. Open
borders (one half-edge) simply have no neighbour; non-manifold edges (three or more
half-edges) connect every pair of their faces, so a walk can still cross them. The result is
a CSR neighbour list ``(indptr (m + 1,) int, indices (k,) int)``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.sparse import coo_matrix, csr_matrix
from scipy.sparse.csgraph import breadth_first_order, connected_components

from ..compiled import kernel


@dataclass(frozen=True, slots=True)
class HalfEdges:
    """Twin structure of a mesh's half-edges.

    Attributes
    ----------
    pairs : (p, 2) int
        Half-edge ids (``3 * face + corner``) of the manifold twins.
    consistent : (p,) bool
        Whether each twin pair runs in opposite directions (consistent winding).
    extra : (q, 2) int
        Face pairs joined across non-manifold edges.
    n_border : int
        Half-edges without a twin.
    """

    pairs: np.ndarray
    consistent: np.ndarray
    extra: np.ndarray
    n_border: int


def half_edges(faces) -> HalfEdges:
    """Pair the half-edges of a triangle mesh.

    Parameters
    ----------
    faces : (m, 3) int
        Vertex indices of each triangle.

    Returns
    -------
    half : HalfEdges
        Twins of manifold edges, joins across non-manifold edges and the border count.
    """
    faces = np.asarray(faces, dtype=np.int64)
    tails = faces.reshape(-1)
    heads = faces[:, [1, 2, 0]].reshape(-1)
    lo = np.minimum(tails, heads)
    hi = np.maximum(tails, heads)
    key = lo * (int(faces.max(initial=0)) + 1) + hi
    order = np.argsort(key, kind="stable")
    key_sorted = key[order]
    starts = np.flatnonzero(np.r_[True, key_sorted[1:] != key_sorted[:-1]])
    sizes = np.diff(np.r_[starts, len(key_sorted)])

    two = starts[sizes == 2]
    pairs = np.stack([order[two], order[two + 1]], axis=1) if len(two) else np.zeros((0, 2), np.int64)
    consistent = tails[pairs[:, 0]] == heads[pairs[:, 1]]

    extra = []
    for start, size in zip(starts[sizes > 2], sizes[sizes > 2]):
        group = order[start : start + size] // 3
        ii, jj = np.triu_indices(size, k=1)
        extra.append(np.stack([group[ii], group[jj]], axis=1))
    extra = np.concatenate(extra) if extra else np.zeros((0, 2), np.int64)
    return HalfEdges(pairs, consistent, extra, int(np.sum(sizes == 1)))


def face_adjacency_csr(half: HalfEdges, n_faces: int) -> tuple[np.ndarray, np.ndarray]:
    """Neighbour lists of every face, from its half-edge twins.

    Returns
    -------
    indptr : (n_faces + 1,) int
    indices : (k,) int
        Neighbours of face ``f`` are ``indices[indptr[f]:indptr[f + 1]]``, sorted; a face
        sharing two edges with another lists it once.
    """
    pairs = np.concatenate([half.pairs // 3, half.extra])
    pairs = pairs[pairs[:, 0] != pairs[:, 1]]
    key = np.concatenate([pairs[:, 0] * n_faces + pairs[:, 1], pairs[:, 1] * n_faces + pairs[:, 0]])
    key.sort()
    key = key[np.r_[True, key[1:] != key[:-1]]] if len(key) else key
    rows, cols = np.divmod(key, n_faces)
    indptr = np.zeros(n_faces + 1, dtype=np.int64)
    np.cumsum(np.bincount(rows, minlength=n_faces), out=indptr[1:])
    return indptr, cols


def components(indptr, indices) -> np.ndarray:
    """Connected component label of every face, (m,) int."""
    n = len(indptr) - 1
    graph = csr_matrix((np.ones(len(indices), dtype=np.int8), indices, indptr), shape=(n, n))
    return connected_components(graph, directed=False)[1]


def consistent_winding(faces, half: HalfEdges) -> np.ndarray:
    """Faces flipped as needed so that every manifold edge is traversed both ways.

    A breadth-first tree over the twin pairs fixes, for each face, whether it is flipped
    relative to its component's root; the flip parity along tree paths is accumulated by
    pointer jumping, so the work is vectorised.

    Parameters
    ----------
    faces : (m, 3) int
    half : HalfEdges
        Of ``faces``.

    Returns
    -------
    faces : (m, 3) int
        Consistently wound copy (each component keeps its root face's orientation).
    """
    faces = np.array(faces, dtype=np.int64)
    if half.consistent.all():
        return faces
    m = len(faces)
    fa, fb = half.pairs[:, 0] // 3, half.pairs[:, 1] // 3
    keep = fa != fb
    fa, fb, flip = fa[keep], fb[keep], (~half.consistent[keep]).astype(np.int8)
    # faces sharing several edges: one entry per face pair, flipped if any twin says so
    lo, hi = np.minimum(fa, fb), np.maximum(fa, fb)
    pair_key, inverse = np.unique(lo * m + hi, return_inverse=True)
    merged = np.zeros(len(pair_key), dtype=np.int8)
    np.maximum.at(merged, inverse, flip)
    fa, fb, flip = pair_key // m, pair_key % m, merged
    # a virtual root (index m) joined to one face per component makes one BFS reach all
    n_comp, labels = connected_components(
        coo_matrix((np.ones(len(fa)), (fa, fb)), shape=(m, m)), directed=False
    )
    roots = np.unique(labels, return_index=True)[1]
    rows = np.concatenate([fa, fb, np.full(n_comp, m), roots])
    cols = np.concatenate([fb, fa, roots, np.full(n_comp, m)])
    # stored as flip + 1 so that consistent pairs stay explicit entries
    data = np.concatenate([flip, flip, np.zeros(2 * n_comp, np.int8)]).astype(np.float64) + 1.0
    graph = csr_matrix((data, (rows, cols)), shape=(m + 1, m + 1))
    order, pred = breadth_first_order(graph, m, directed=False, return_predecessors=True)
    pred = pred.copy()
    pred[m] = m
    nodes = np.arange(m + 1)
    parity = np.zeros(m + 1, dtype=np.int8)
    has = pred >= 0
    parity[has] = np.asarray(graph[nodes[has], pred[has]]).ravel().astype(np.int8) - 1
    parity[m] = 0
    jump = np.where(has, pred, m)
    while np.any(jump != m):
        parity ^= parity[jump]
        jump = jump[jump]
    flipped = parity[:m].astype(bool)
    faces[flipped] = faces[flipped][:, ::-1]
    return faces


def neighbour_pairs(indptr, indices, faces) -> tuple[np.ndarray, np.ndarray]:
    """Every (face, neighbour) pair of some faces, flattened from the CSR lists.

    Returns
    -------
    rows : (p,) int
        Position in ``faces`` of each pair's face.
    neighbours : (p,) int
        The neighbour's face id.
    """
    faces = np.asarray(faces, dtype=np.int64)
    starts = indptr[faces]
    counts = indptr[faces + 1] - starts
    offsets = np.arange(counts.sum()) - np.repeat(np.cumsum(counts) - counts, counts)
    return np.repeat(np.arange(len(faces)), counts), indices[np.repeat(starts, counts) + offsets]


def regions(indptr, indices, members) -> np.ndarray:
    """Connected regions of a face subset, walking the adjacency (paper Algorithm 1).

    Parameters
    ----------
    indptr, indices : CSR neighbour lists (see ``face_adjacency_csr``).
    members : (k,) int
        Sorted, unique face ids of the subset.

    Returns
    -------
    labels : (k,) int
        Region label of each member, ``0 .. n_regions - 1``.
    """
    members = np.asarray(members, dtype=np.int64)
    if len(members) == 0:
        return np.zeros(0, dtype=np.int64)
    return _region_labels(np.asarray(indptr, dtype=np.int64), np.asarray(indices, dtype=np.int64), members)


@kernel
def _region_labels(indptr, indices, members):
    """Labels numbered by each region's first member (scipy's ``connected_components``
    order), by union-find over the members' neighbour lists."""
    k = len(members)
    # each member's position by face id, looked up instead of searched for per neighbour;
    # left uninitialised elsewhere (no pass over the whole mesh): a hit is checked
    position = np.empty(len(indptr) - 1, dtype=np.int64)
    for i in range(k):
        position[members[i]] = i
    root = np.arange(k)
    for i in range(k):
        face = members[i]
        for e in range(indptr[face], indptr[face + 1]):
            j = position[indices[e]]
            if 0 <= j < k and members[j] == indices[e]:
                a, b = i, j
                while root[a] != a:
                    a = root[a]
                while root[b] != b:
                    b = root[b]
                if a != b:
                    root[max(a, b)] = min(a, b)
    labels = np.empty(k, dtype=np.int64)
    count = 0
    for i in range(k):
        # roots are every region's smallest member: each is met before the rest of its region
        if root[i] == i:
            labels[i] = count
            count += 1
        else:
            r = root[i]
            while root[r] != r:
                r = root[r]
            labels[i] = labels[r]
    return labels
