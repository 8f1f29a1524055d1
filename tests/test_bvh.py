"""The array tree of a mesh's faces (``contact.bvh``) against independent box queries.

Two references, sharing no code with the tree: FCL's own collision of the mesh with a box
(``fcl.collide``, every contact listed), and brute force (every face tested against the box
by linear programming: a point of the triangle inside the box exists).
"""

from __future__ import annotations

import numpy as np
import pytest
import trimesh
from scipy.optimize import linprog
from scipy.spatial.transform import Rotation

import fcl
from softgrasp_cli.contact import bvh


def fcl_faces_in_box(vertices, faces, center, rotation, half):
    model = fcl.BVHModel()
    model.beginModel(len(vertices), len(faces))
    model.addSubModel(np.asarray(vertices, dtype=np.float64), np.asarray(faces, dtype=np.int32))
    model.endModel()
    box = fcl.CollisionObject(fcl.Box(*(2.0 * np.asarray(half))), fcl.Transform(rotation, center))
    request = fcl.CollisionRequest(num_max_contacts=len(faces), enable_contact=False)
    result = fcl.CollisionResult()
    fcl.collide(fcl.CollisionObject(model, fcl.Transform()), box, request, result)
    return np.unique([c.b1 for c in result.contacts]).astype(np.int64)


def lp_meets(triangle, center, rotation, half) -> bool:
    """Whether a convex combination of the corners lies in the box, by linear programming."""
    local = (triangle - center) @ rotation  # corners in box coordinates, (3, 3)
    # unknowns: barycentric weights w >= 0, sum w = 1, |local.T w| <= half
    a_ub = np.vstack([local.T, -local.T])
    b_ub = np.concatenate([half, half])
    res = linprog(np.zeros(3), A_ub=a_ub, b_ub=b_ub, A_eq=np.ones((1, 3)), b_eq=[1.0], bounds=[(0, None)] * 3,
                  method="highs")
    return res.status == 0


@pytest.fixture(scope="module")
def bumpy():
    """A 20k-face sphere with bumps (no symmetry the tree could lean on), 5 cm."""
    mesh = trimesh.creation.icosphere(subdivisions=5, radius=0.05)
    rng = np.random.default_rng(3)
    v = mesh.vertices * (1.0 + 0.02 * rng.uniform(-1, 1, (len(mesh.vertices), 1)))
    return v, np.asarray(mesh.faces)


def test_tree_matches_fcl_on_random_boxes(bumpy):
    vertices, faces = bumpy
    tree = bvh.build(vertices, faces)
    rng = np.random.default_rng(0)
    sizes = []
    for _ in range(300):
        center = rng.normal(size=3) * 0.03
        rotation = Rotation.random(random_state=rng).as_matrix()
        # pad-like slabs, thin slabs and needles (a ray's box)
        half = np.array([0.01, 0.015, 10 ** rng.uniform(-9, -2)]) * (rng.uniform(0.01, 1.0) if rng.random() < 0.3 else 1.0)
        found = bvh.faces_in_box(tree, center, rotation, half)
        assert np.array_equal(found, fcl_faces_in_box(vertices, faces, center, rotation, half))
        sizes.append(len(found))
    assert np.count_nonzero(sizes) > 100  # most boxes met the surface


def test_tree_matches_brute_force_on_a_small_mesh():
    mesh = trimesh.creation.box(extents=[0.04, 0.03, 0.02])
    mesh = mesh.subdivide().subdivide()
    vertices, faces = np.asarray(mesh.vertices), np.asarray(mesh.faces)
    tree = bvh.build(vertices, faces)
    rng = np.random.default_rng(1)
    for _ in range(60):
        center = rng.uniform(-0.025, 0.025, 3)
        rotation = Rotation.random(random_state=rng).as_matrix()
        half = rng.uniform(0.0005, 0.01, 3)
        expected = [f for f in range(len(faces)) if lp_meets(vertices[faces[f]], center, rotation, half)]
        assert bvh.faces_in_box(tree, center, rotation, half).tolist() == expected


def test_box_wholly_inside_a_face_and_face_wholly_inside_a_box():
    vertices = np.array([[-1.0, -1.0, 0.0], [1.0, -1.0, 0.0], [0.0, 1.0, 0.0]])
    faces = np.array([[0, 1, 2]])
    tree = bvh.build(vertices, faces)
    eye = np.eye(3)
    assert bvh.faces_in_box(tree, [0.0, 0.0, 0.0], eye, [0.01, 0.01, 0.01]).tolist() == [0]
    assert bvh.faces_in_box(tree, [0.0, 0.0, 0.0], eye, [5.0, 5.0, 5.0]).tolist() == [0]
    # touching counts: the box's top face on the triangle's plane
    assert bvh.faces_in_box(tree, [0.0, 0.0, -0.5], eye, [0.1, 0.1, 0.5]).tolist() == [0]
    assert bvh.faces_in_box(tree, [0.0, 0.0, -0.5 - 1e-9], eye, [0.1, 0.1, 0.5]).tolist() == []
    # beside the slanted edge, inside its bounding box
    assert bvh.faces_in_box(tree, [0.8, 0.8, 0.0], eye, [0.05, 0.05, 0.05]).tolist() == []


def test_leaf_order_covers_every_face_once(bumpy):
    vertices, faces = bumpy
    tree = bvh.build(vertices, faces)
    assert sorted(tree.ids.tolist()) == list(range(len(faces)))
    assert tree.leaves & (tree.leaves - 1) == 0 and tree.leaves * bvh.LEAF >= len(faces)
    # every node's box holds its faces
    first = tree.leaves - 1
    for leaf in range(0, -(-len(faces) // bvh.LEAF), 97):
        rows = tree.triangles[leaf * bvh.LEAF:(leaf + 1) * bvh.LEAF].reshape(-1, 3)
        assert np.all(rows >= tree.lo[first + leaf]) and np.all(rows <= tree.hi[first + leaf])
    assert np.allclose(tree.lo[0], vertices.min(axis=0), rtol=0, atol=0)
    assert np.allclose(tree.hi[0], vertices.max(axis=0), rtol=0, atol=0)
