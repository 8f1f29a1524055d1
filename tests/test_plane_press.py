"""A pad pressed to a given plane (contact/plane_press.py, docs/quality.md "Settled contact"):
the patch press_pad gives with the depth ``plane - touch``, at random poses near the surface
of a thin-walled cup and of a scan; the closed form of a tilted pad on a flat face; and the
settled patches against fresh press_pad pressings at the settled pose."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import trimesh
from scipy.spatial.transform import Rotation

from benchmarks import shapes
from softgrasp_cli.contact import adjacency, pads
from softgrasp_cli.contact.mesh import load_mesh, prepare_mesh
from softgrasp_cli.contact.patch import press_pad, with_e_n
from softgrasp_cli.contact.plane_press import LastAnswer, PadMemo, press_to_plane
from softgrasp_cli.contact.settle import Press, settle
from softgrasp_cli.frames import pad_frame

ROOT = Path(__file__).resolve().parents[1]
H = 0.001


@pytest.fixture(scope="module")
def cup():
    return prepare_mesh(shapes.cup(handle=False, edge=0.004))


@pytest.fixture(scope="module")
def duck():
    return load_mesh(ROOT / "meshes" / "objects" / "collada_duck.ply")


def same_patch(got, want, rel=1e-12):
    """Every field of two patches, to ``rel`` of its size (areas of the pad's, lengths of h_max)."""
    assert got.n_faces == want.n_faces and got.n_regions == want.n_regions
    np.testing.assert_array_equal(got.faces, want.faces)
    assert got.contact_area == pytest.approx(want.contact_area, rel=rel)
    assert got.volume == pytest.approx(want.volume, rel=rel)
    assert got.depth == pytest.approx(want.depth, rel=rel, abs=rel * H)
    assert got.touch == pytest.approx(want.touch, abs=rel * H)
    np.testing.assert_allclose(got.cop, want.cop, rtol=0, atol=rel * np.linalg.norm(want.cop))
    assert got.e_n == pytest.approx(want.e_n, rel=rel)


def nearby_poses(mesh, rng, count, pad):
    """Pads pressed h_max at random faces, and each turned up to about 3 degrees and moved up
    to about 0.5 mm: the pose, and the plane (pad depth) it was pressed to."""
    out = []
    while len(out) < count:
        face = int(rng.integers(len(mesh.faces)))
        n = -mesh.face_normals[face]
        point = mesh.vertices[mesh.faces[face]].mean(axis=0) - 0.004 * n
        axis = np.cross(n, rng.normal(size=3))
        first = press_pad(mesh, point, n, pad, H, pad_axis=axis)
        if not first.in_contact:
            continue
        plane = first.touch - n @ point + H
        turn = Rotation.from_rotvec(rng.normal(size=3) * 0.03).as_matrix()
        origin = point + rng.normal(size=3) * 3e-4
        out.append((origin, pad_frame(turn @ n, turn @ axis), plane))
    return out


@pytest.mark.parametrize("which", ["cup", "duck"])
def test_the_patch_is_press_pads(which, request):
    mesh = request.getfixturevalue(which)
    pad = pads.rectangle(0.012, 0.018)
    rng = np.random.default_rng(7)
    checked, regions = 0, set()
    for origin, frame, plane in nearby_poses(mesh, rng, 24, pad):
        got = press_to_plane(mesh, origin, frame, pad, plane)
        if got is None:  # the moved pad no longer reaches its plane: press_pad says so too
            deep = press_pad(mesh, origin, frame[0], pad, H, pad_axis=frame[1])
            assert not deep.in_contact or deep.touch - frame[0] @ origin >= plane
            continue
        touch = got.touch - frame[0] @ origin
        want = press_pad(mesh, origin, frame[0], pad, plane - touch, pad_axis=frame[1])
        same_patch(got, want)
        light = press_to_plane(mesh, origin, frame, pad, plane, torsion=False, memo=PadMemo())
        assert np.isnan(light.e_n) and light.volume == got.volume
        assert with_e_n(light).e_n == pytest.approx(want.e_n, rel=1e-12)
        checked += 1
        regions.add(got.n_regions)
    assert checked >= 15
    assert which == "cup" or max(regions) > 1  # the scan's pads press separate regions too


def test_a_pad_that_starts_and_travels(cup):
    # a pose's pad: it starts 3 mm before the wall and may slide 5 mm; short of the wall by
    # its travel, or starting beyond its plane, it touches nothing
    pad = pads.rectangle(0.01, 0.02)
    n, up = np.array([-1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0])
    point = np.array([0.043, 0.0, 0.06])  # the outer wall is at x = 0.04
    frame = pad_frame(n, up)
    first = press_pad(cup, point, n, pad, H, pad_axis=up, start=0.0, travel=0.005)
    plane = first.touch - n @ point + H
    for turn in (0.0, 0.02, -0.03):
        r = Rotation.from_rotvec([0.0, 0.0, turn]).as_matrix()
        got = press_to_plane(cup, point, frame @ r.T, pad, plane, start=0.0, travel=0.005)
        touch = got.touch - (r @ n) @ point
        want = press_pad(cup, point, r @ n, pad, plane - touch, pad_axis=r @ up, start=0.0, travel=0.005)
        same_patch(got, want)
    assert press_to_plane(cup, point, frame, pad, plane, start=0.0, travel=0.002) is None
    assert press_to_plane(cup, point, frame, pad, plane, start=plane + 1e-4) is None
    assert press_to_plane(cup, point, frame, pad, plane - 2 * H) is None  # its plane short of the wall
    with pytest.raises(ValueError, match="travel needs start"):
        press_to_plane(cup, point, frame, pad, plane, travel=0.005)


def test_a_tilted_pad_on_a_flat_face():
    # A pad of half sides a, b tilted by th about t2 over the face z = 0 of a box, pressed to
    # the plane at depth p beyond the face's depth at its centre: u = p - x tan th wherever
    # positive, so wholly in contact (p > a tan th) its force is 4ab p and its centre of
    # pressure at x = -tan th (a^2 / 3) / p.
    mesh = prepare_mesh(trimesh.creation.box([0.1, 0.1, 0.02]))
    a, b, th, p = 0.006, 0.004, 0.05, 0.0008
    pad = pads.rectangle(2 * a, 2 * b)
    n = np.array([np.sin(th), 0.0, -np.cos(th)])
    t1 = np.array([np.cos(th), 0.0, np.sin(th)])
    origin = np.array([0.0, 0.0, 0.03])  # over the top face z = 0.01
    frame = pad_frame(n, t1)
    centre_depth = (0.01 - 0.03) / n[2]
    got = press_to_plane(mesh, origin, frame, pad, centre_depth + p)
    assert got.volume == pytest.approx(4 * a * b * p, rel=1e-12)
    assert got.contact_area == pytest.approx(4 * a * b, rel=1e-12)
    x = frame[1] @ (got.cop - origin)
    assert x == pytest.approx(-np.tan(th) * a * a / 3 / p, rel=1e-10)


@pytest.mark.parametrize("fn", [adjacency.regions, adjacency.neighbour_pairs])
def test_last_answer_is_the_function(cup, fn):
    memo = LastAnswer(fn)
    faces = np.arange(0, 4000, 3)
    for members in (faces, faces, faces[:-5], np.concatenate([faces, [4001]]), faces[:-5]):
        np.testing.assert_array_equal(np.concatenate(np.atleast_2d(memo(*cup.adjacency, members))),
                                      np.concatenate(np.atleast_2d(fn(*cup.adjacency, members))))


def test_settled_patches_are_fresh_pressings(cup):
    # the rim pinch of tests/test_settle.py: at the settled pose every pad pressed afresh by
    # press_pad, to the depth the settled patch has, gives the settled patch
    tm = shapes.cup(handle=False, edge=0.004)
    center = np.asarray(tm.center_mass)
    pad = pads.rectangle(0.01, 0.02)
    up = np.array([0.0, 1.0, 0.0])
    placed = [((0.06, 0, 0.080), (-1, 0, 0)), ((0.02, 0, 0.074), (1, 0, 0))]
    patches = [press_pad(cup, p, n, pad, H, pad_axis=up, start=0.0, travel=0.03) for p, n in placed]
    settled = settle(cup, patches, [Press(pad, 0.0, 0.03)] * 2, center, h_max=H)
    assert settled.failure is None and settled.angle > 0.0
    r, t = settled.rotation, settled.translation
    for (p, n), got in zip(placed, settled.patches):
        point = center + r.T @ (np.asarray(p, float) - center - t)
        want = press_pad(cup, point, r.T @ np.asarray(n, float), pad, got.depth, pad_axis=r.T @ up,
                         start=0.0, travel=0.03)
        same_patch(got, want, rel=1e-10)
