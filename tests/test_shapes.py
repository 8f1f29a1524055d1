"""The benchmark's thin-walled shapes are what they claim: closed walls of the stated
thickness (measured by ray casting), plausible volume and mass, a handle with a hole."""

import numpy as np
import pytest

from benchmarks import shapes

R, H, WALL = 0.04, 0.095, 0.0025


@pytest.fixture(scope="module")
def cup():
    return shapes.cup()


@pytest.fixture(scope="module")
def plain_cup():
    return shapes.cup(handle=False)


def _hits(mesh, origin, direction):
    """Distances along the ray to every crossing of the surface, nearest first."""
    direction = np.asarray(direction, float) / np.linalg.norm(direction)
    where, _, _ = mesh.ray.intersects_location([origin], [direction], multiple_hits=True)
    return np.sort((where - origin) @ direction)


@pytest.mark.parametrize("make", [shapes.cup, shapes.bowl, shapes.open_box])
@pytest.mark.parametrize("noise", [0.0, 1e-4])
def test_closed_solid(make, noise):
    mesh = make(noise=noise, seed=3)
    assert mesh.is_watertight and mesh.is_winding_consistent
    assert mesh.volume > 0.0


def test_cup_size_and_mass(cup, plain_cup):
    assert 100_000 <= len(cup.faces) <= 200_000
    # revolved wall, the bottom disc, and the half-round rim (Pappus), all closed form
    wall = np.pi * (R ** 2 - (R - WALL) ** 2) * (H - WALL) + np.pi * R ** 2 * WALL
    rim = 2 * np.pi * (R - WALL / 2) * np.pi * (WALL / 2) ** 2 / 2
    assert plain_cup.volume == pytest.approx(wall + rim, rel=2e-3)
    # the handle adds a 5 mm tube of about 40-130 mm of arc outside the wall
    extra = cup.volume - plain_cup.volume
    assert np.pi * 0.005 ** 2 * 0.04 < extra < np.pi * 0.005 ** 2 * 0.13
    assert 0.12 < cup.mass < 0.4  # kg: a ceramic mug


def test_cup_wall_thickness_by_rays(plain_cup):
    # through the wall at a revolve section (a vertex column), towards the axis
    for z in (0.02, 0.05, 0.08):
        hits = _hits(plain_cup, np.array([0.1, 0.0, z]), [-1.0, 0.0, 0.0])
        assert hits[1] - hits[0] == pytest.approx(WALL, abs=2e-6)
        assert hits[0] == pytest.approx(0.1 - R, abs=2e-6)
    bottom = _hits(plain_cup, np.array([0.01, 0.003, -0.05]), [0.0, 0.0, 1.0])
    assert bottom[1] - bottom[0] == pytest.approx(WALL, abs=1e-9)


def test_noisy_wall_thickness_stays_within_amplitude():
    amplitude = 1e-4
    mesh = shapes.cup(handle=False, noise=amplitude, seed=7)
    for z in (0.02, 0.05, 0.08):
        hits = _hits(mesh, np.array([0.1, 0.0, z]), [-1.0, 0.0, 0.0])
        assert abs(hits[1] - hits[0] - WALL) <= 2 * amplitude + 2e-6


def test_handle_has_a_hole(cup, plain_cup):
    # genus from Euler's formula: a cup 0, a mug 1
    assert plain_cup.euler_number == 2 and cup.euler_number == 0
    # the handle's ring centre sits 12 mm out at mid-height: a ray along y through it
    # misses everything, one through the tube's middle crosses it twice
    assert len(_hits(cup, np.array([R + 0.012, -0.2, H / 2]), [0, 1, 0])) == 0
    assert len(_hits(cup, np.array([R + 0.012 + 0.025, -0.2, H / 2]), [0, 1, 0])) == 2
    assert len(_hits(plain_cup, np.array([R + 0.012 + 0.025, -0.2, H / 2]), [0, 1, 0])) == 0


def test_bowl_wall_thickness_by_rays():
    radius, depth, wall = 0.07, 0.05, 0.003
    bowl = shapes.bowl()
    curvature = (radius ** 2 + depth ** 2) / (2 * depth)
    centre = np.array([0.0, 0.0, curvature])
    for tilt in (0.1, 0.4, 0.7):  # rad from straight down, along a revolve section
        hits = _hits(bowl, centre, [np.sin(tilt), 0.0, -np.cos(tilt)])
        assert hits[0] == pytest.approx(curvature - wall, rel=1e-3)
        assert hits[1] - hits[0] == pytest.approx(wall, rel=1e-3)
    assert bowl.euler_number == 2
    assert 0.1 < bowl.mass < 0.6


def test_open_box_walls_and_opening():
    size, wall = np.array([0.12, 0.08, 0.06]), 0.002
    box = shapes.open_box()
    # the boolean engine (manifold3d) rounds vertices to a few nm
    side = _hits(box, np.array([0.2, 0.01, 0.03]), [-1.0, 0.0, 0.0])
    assert len(side) == 4 and side[1] - side[0] == pytest.approx(wall, abs=1e-8)
    assert side[3] - side[0] == pytest.approx(size[0], abs=1e-8)
    # open on top: straight down from above meets only the floor, wall thick
    down = _hits(box, np.array([0.01, 0.01, 0.2]), [0.0, 0.0, -1.0])
    assert len(down) == 2 and down[1] - down[0] == pytest.approx(wall, abs=1e-8)
    inner = (size - 2 * wall) * [1, 1, 0] + [0, 0, size[2] - wall]
    assert box.volume == pytest.approx(np.prod(size) - np.prod(inner), rel=1e-6)
    assert box.euler_number == 2
    assert 0.02 < box.mass < 0.2


def test_seeded():
    a, b = shapes.bowl(noise=1e-4, seed=2), shapes.bowl(noise=1e-4, seed=2)
    assert np.array_equal(a.vertices, b.vertices)
    assert not np.array_equal(a.vertices, shapes.bowl(noise=1e-4, seed=3).vertices)
