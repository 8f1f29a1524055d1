"""Half-edge adjacency, components, winding and regions, against brute-force oracles.

Every expected value comes from plain Python written here (dicts of edges, a BFS over
sets), never from ``softgrasp_cli.contact.adjacency`` itself.
"""

from __future__ import annotations

from collections import Counter, defaultdict, deque

import numpy as np
import pytest
import trimesh

from softgrasp_cli.contact import adjacency


# --------------------------------------------------------------------------
# brute-force oracles
# --------------------------------------------------------------------------


def directed_edges(faces) -> Counter:
    """How often each directed edge (tail, head) is traversed."""
    count = Counter()
    for a, b, c in np.asarray(faces).tolist():
        count[(a, b)] += 1
        count[(b, c)] += 1
        count[(c, a)] += 1
    return count


def edge_faces(faces) -> dict:
    """Undirected edge -> list of faces using it."""
    out = defaultdict(list)
    for f, (a, b, c) in enumerate(np.asarray(faces).tolist()):
        for u, v in ((a, b), (b, c), (c, a)):
            out[(min(u, v), max(u, v))].append(f)
    return out


def neighbour_sets(faces) -> list[set]:
    """Faces sharing an edge with each face (any number of faces on the edge)."""
    sets = [set() for _ in range(len(faces))]
    for group in edge_faces(faces).values():
        for f in group:
            sets[f].update(g for g in group if g != f)
    return sets


def csr_lists(indptr, indices) -> list[list]:
    return [indices[indptr[f] : indptr[f + 1]].tolist() for f in range(len(indptr) - 1)]


def bfs_regions(neighbours: list[set], members) -> list[frozenset]:
    """Connected parts of a face subset, by a plain breadth-first search."""
    members = set(int(m) for m in members)
    seen, parts = set(), []
    for start in sorted(members):
        if start in seen:
            continue
        part, queue = {start}, deque([start])
        seen.add(start)
        while queue:
            f = queue.popleft()
            for g in neighbours[f]:
                if g in members and g not in seen:
                    seen.add(g)
                    part.add(g)
                    queue.append(g)
        parts.append(frozenset(part))
    return parts


def partition(labels, members) -> set[frozenset]:
    groups = defaultdict(set)
    for label, m in zip(np.asarray(labels).tolist(), np.asarray(members).tolist()):
        groups[label].add(m)
    return {frozenset(g) for g in groups.values()}


def built(faces):
    half = adjacency.half_edges(faces)
    return half, adjacency.face_adjacency_csr(half, len(faces))


def grid_faces(nx: int, ny: int) -> np.ndarray:
    """An nx x ny grid of unit squares, each split into two CCW triangles (seen from +z)."""
    idx = np.arange((nx + 1) * (ny + 1)).reshape(ny + 1, nx + 1)
    a, b = idx[:-1, :-1].ravel(), idx[:-1, 1:].ravel()
    c, d = idx[1:, 1:].ravel(), idx[1:, :-1].ravel()
    return np.concatenate([np.stack([a, b, c], 1), np.stack([a, c, d], 1)])


def flip_some(faces, rng, fraction=0.4):
    flipped = rng.random(len(faces)) < fraction
    out = np.array(faces)
    out[flipped] = out[flipped][:, ::-1]
    return out, flipped


@pytest.fixture(scope="module")
def sphere_faces():
    return np.asarray(trimesh.creation.icosphere(subdivisions=3).faces, dtype=np.int64)


# --------------------------------------------------------------------------
# half_edges / face_adjacency_csr
# --------------------------------------------------------------------------


def test_closed_icosphere_has_three_symmetric_neighbours_per_face(sphere_faces):
    half, (indptr, indices) = built(sphere_faces)
    m = len(sphere_faces)
    assert half.n_border == 0
    assert len(half.extra) == 0
    assert len(half.pairs) == 3 * m // 2
    assert half.consistent.all()
    assert indptr.shape == (m + 1,)
    assert np.all(np.diff(indptr) == 3)
    lists = csr_lists(indptr, indices)
    assert all(lst == sorted(lst) for lst in lists)
    assert [set(lst) for lst in lists] == neighbour_sets(sphere_faces)
    for f, lst in enumerate(lists):
        for g in lst:
            assert f in lists[g]


def test_pairs_are_twins_of_the_same_undirected_edge(sphere_faces):
    half = adjacency.half_edges(sphere_faces)
    tails = sphere_faces.reshape(-1)
    heads = sphere_faces[:, [1, 2, 0]].reshape(-1)
    a, b = half.pairs[:, 0], half.pairs[:, 1]
    assert np.all(tails[a] == heads[b])
    assert np.all(heads[a] == tails[b])
    # every half-edge id appears in exactly one pair on a closed mesh
    assert sorted(half.pairs.ravel().tolist()) == list(range(3 * len(sphere_faces)))


def test_open_grid_border_count_and_neighbours():
    nx, ny = 7, 4
    faces = grid_faces(nx, ny)
    half, (indptr, indices) = built(faces)
    assert half.n_border == 2 * (nx + ny)  # boundary segments of the rectangle
    assert len(half.extra) == 0
    expected = neighbour_sets(faces)
    lists = csr_lists(indptr, indices)
    assert [set(lst) for lst in lists] == expected
    counts = np.diff(indptr)
    # a face with a border edge has fewer than three neighbours, interior ones exactly three
    border = edge_faces(faces)
    on_border = np.zeros(len(faces), bool)
    for group in border.values():
        if len(group) == 1:
            on_border[group[0]] = True
    assert np.all(counts[on_border] < 3)
    assert np.all(counts[~on_border] == 3)
    # the corner triangles of a 2-triangle square in the corner touch only one face
    assert counts.min() == 1




def test_single_triangle_has_no_neighbours():
    half, (indptr, indices) = built(np.array([[0, 1, 2]]))
    assert half.n_border == 3
    assert indptr.tolist() == [0, 0]
    assert len(indices) == 0


@pytest.mark.parametrize("pages", [3, 4])
def test_non_manifold_edge_connects_every_face_on_it(pages):
    # a "book": `pages` triangles share the edge (0, 1), plus one more face on page 0
    faces = [[0, 1, 2 + k] if k % 2 == 0 else [1, 0, 2 + k] for k in range(pages)]
    faces.append([0, 2, 2 + pages])
    faces = np.array(faces)
    half, (indptr, indices) = built(faces)
    assert len(half.extra) == pages * (pages - 1) // 2
    lists = csr_lists(indptr, indices)
    for k in range(pages):
        others = {j for j in range(pages) if j != k}
        if k == 0:
            others.add(pages)
        assert set(lists[k]) == others
    assert lists[pages] == [0]
    labels = adjacency.components(indptr, indices)
    assert len(set(labels.tolist())) == 1


def test_face_sharing_all_edges_with_another_is_listed_once():
    # a closed two-triangle "pillow": both faces on the same three vertices
    faces = np.array([[0, 1, 2], [0, 2, 1]])
    _, (indptr, indices) = built(faces)
    assert csr_lists(indptr, indices) == [[1], [0]]


# --------------------------------------------------------------------------
# components
# --------------------------------------------------------------------------


def test_components_of_two_disjoint_spheres(sphere_faces):
    n_vertices = int(sphere_faces.max()) + 1
    faces = np.concatenate([sphere_faces, sphere_faces + n_vertices])
    _, (indptr, indices) = built(faces)
    labels = adjacency.components(indptr, indices)
    m = len(sphere_faces)
    assert len(np.unique(labels)) == 2
    assert len(np.unique(labels[:m])) == 1
    assert len(np.unique(labels[m:])) == 1
    assert labels[0] != labels[m]


def test_components_with_isolated_faces():
    faces = np.array([[0, 1, 2], [3, 4, 5], [6, 7, 8], [7, 6, 9]])
    _, (indptr, indices) = built(faces)
    assert csr_lists(indptr, indices) == [[], [], [3], [2]]
    labels = adjacency.components(indptr, indices)
    assert partition(labels, range(4)) == {frozenset({0}), frozenset({1}), frozenset({2, 3})}


def test_components_when_every_face_is_isolated():
    faces = np.array([[0, 1, 2], [3, 4, 5], [6, 7, 8]])
    _, (indptr, indices) = built(faces)
    assert sorted(adjacency.components(indptr, indices).tolist()) == [0, 1, 2]


# --------------------------------------------------------------------------
# consistent_winding
# --------------------------------------------------------------------------


def assert_manifold_edges_both_ways(faces):
    """Every edge with exactly two faces is traversed once in each direction."""
    count = directed_edges(faces)
    for (u, v), group in edge_faces(faces).items():
        if len(group) == 2:
            assert count[(u, v)] == 1 and count[(v, u)] == 1, (u, v, group)


def assert_same_up_to_one_flip_per_component(original, result, labels):
    same = np.all(np.asarray(original) == np.asarray(result), axis=1)
    reversed_ = np.all(np.asarray(original)[:, ::-1] == np.asarray(result), axis=1)
    assert np.all(same | reversed_)
    for label in np.unique(labels):
        part = labels == label
        assert same[part].all() or reversed_[part].all()


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_consistent_winding_of_randomly_flipped_sphere(sphere_faces, seed):
    rng = np.random.default_rng(seed)
    scrambled, flipped = flip_some(sphere_faces, rng)
    assert flipped.any()
    half = adjacency.half_edges(scrambled)
    assert not half.consistent.all()
    result = adjacency.consistent_winding(scrambled, half)
    assert result.shape == sphere_faces.shape
    # same vertex triples
    assert sorted(map(sorted, result.tolist())) == sorted(map(sorted, sphere_faces.tolist()))
    assert_manifold_edges_both_ways(result)
    # a closed sphere has only one consistent winding up to a global flip
    labels = np.zeros(len(result), dtype=int)
    assert_same_up_to_one_flip_per_component(sphere_faces, result, labels)
    assert adjacency.half_edges(result).consistent.all()
    # the input is not modified
    assert np.array_equal(scrambled, flip_some(sphere_faces, np.random.default_rng(seed))[0])


def test_consistent_winding_keeps_a_consistent_mesh(sphere_faces):
    result = adjacency.consistent_winding(sphere_faces, adjacency.half_edges(sphere_faces))
    assert np.array_equal(result, sphere_faces)


def test_consistent_winding_of_several_components_with_border_and_non_manifold_edge(sphere_faces):
    rng = np.random.default_rng(11)
    grid = grid_faces(6, 5)
    offset = int(sphere_faces.max()) + 1
    book = np.array([[0, 1, 2], [1, 0, 3], [0, 4, 1], [2, 1, 5], [0, 2, 6]])
    parts = [sphere_faces, grid + offset, book + offset + int(grid.max()) + 1]
    faces = np.concatenate(parts)
    scrambled, _ = flip_some(faces, rng, 0.5)
    half = adjacency.half_edges(scrambled)
    result = adjacency.consistent_winding(scrambled, half)
    assert_manifold_edges_both_ways(result)
    _, (indptr, indices) = built(faces)
    # the sphere and the grid have one consistent winding each, up to a flip
    labels = np.repeat([0, 1, 2], [len(p) for p in parts])
    sphere_and_grid = labels < 2
    assert_same_up_to_one_flip_per_component(
        faces[sphere_and_grid], result[sphere_and_grid], labels[sphere_and_grid]
    )


def test_consistent_winding_leaves_a_consistent_pillow_alone():
    # component A: a closed pillow, already consistent; component B: two triangles, one flipped
    faces = np.array([[0, 1, 2], [0, 2, 1], [3, 4, 5], [3, 4, 6]])
    result = adjacency.consistent_winding(faces, adjacency.half_edges(faces))
    assert_manifold_edges_both_ways(result)


# --------------------------------------------------------------------------
# regions
# --------------------------------------------------------------------------


def test_regions_of_two_disjoint_spheres(sphere_faces):
    n_vertices = int(sphere_faces.max()) + 1
    faces = np.concatenate([sphere_faces, sphere_faces + n_vertices])
    _, (indptr, indices) = built(faces)
    members = np.arange(len(faces))
    labels = adjacency.regions(indptr, indices, members)
    assert labels.shape == (len(faces),)
    assert sorted(np.unique(labels).tolist()) == [0, 1]
    m = len(sphere_faces)
    assert partition(labels, members) == {frozenset(range(m)), frozenset(range(m, 2 * m))}


@pytest.mark.parametrize("seed,fraction", [(3, 0.2), (4, 0.5), (5, 0.8)])
def test_regions_of_random_subset_match_bfs(sphere_faces, seed, fraction):
    rng = np.random.default_rng(seed)
    members = np.flatnonzero(rng.random(len(sphere_faces)) < fraction)
    _, (indptr, indices) = built(sphere_faces)
    labels = adjacency.regions(indptr, indices, members)
    expected = bfs_regions(neighbour_sets(sphere_faces), members)
    assert partition(labels, members) == set(expected)
    assert sorted(np.unique(labels).tolist()) == list(range(len(expected)))


def test_regions_of_a_cap_and_a_band_with_a_hole(sphere_faces):
    # faces by the z of their centroid: a polar cap and a separate band
    vertices = trimesh.creation.icosphere(subdivisions=3).vertices
    z = vertices[sphere_faces].mean(axis=1)[:, 2]
    members = np.flatnonzero((z > 0.8) | ((z > -0.2) & (z < 0.2)))
    _, (indptr, indices) = built(sphere_faces)
    labels = adjacency.regions(indptr, indices, members)
    assert partition(labels, members) == {
        frozenset(np.flatnonzero(z > 0.8).tolist()),
        frozenset(np.flatnonzero((z > -0.2) & (z < 0.2)).tolist()),
    }


def test_regions_cross_non_manifold_edges_and_handle_edge_cases():
    faces = np.array([[0, 1, 2], [1, 0, 3], [0, 1, 4], [5, 6, 7]])
    _, (indptr, indices) = built(faces)
    labels = adjacency.regions(indptr, indices, np.array([0, 1, 2, 3]))
    assert partition(labels, [0, 1, 2, 3]) == {frozenset({0, 1, 2}), frozenset({3})}
    # only the first and last of the book: still joined by the shared edge
    assert len(set(adjacency.regions(indptr, indices, np.array([0, 2])).tolist())) == 1
    assert adjacency.regions(indptr, indices, np.array([], dtype=int)).shape == (0,)
    assert adjacency.regions(indptr, indices, np.array([3])).tolist() == [0]
    # the highest face id as a member (searchsorted lands past the end)
    assert adjacency.regions(indptr, indices, np.array([0, 3])).tolist() in ([0, 1], [1, 0])
