"""Conventions of docs/CONVENTIONS.md: quaternion order and sense, pad frames."""

import numpy as np
import pytest

from softgrasp_cli.checks import unit as check_unit
from softgrasp_cli.frames import matrix_from_quaternion, pad_frame


def test_quaternion_is_scalar_first_and_active():
    theta = 0.7
    r = matrix_from_quaternion([np.cos(theta / 2), 0.0, 0.0, np.sin(theta / 2)])
    # an active rotation about +z by theta carries +x to (cos, sin, 0)
    np.testing.assert_allclose(r @ [1.0, 0.0, 0.0], [np.cos(theta), np.sin(theta), 0.0], atol=1e-15)


def test_quaternion_matrices_are_rotations_and_q_equals_minus_q():
    rng = np.random.default_rng(483)
    for q in rng.normal(size=(50, 4)):
        q /= np.linalg.norm(q)
        r = matrix_from_quaternion(q)
        np.testing.assert_allclose(r @ r.T, np.eye(3), atol=1e-14)
        assert np.linalg.det(r) == pytest.approx(1.0, abs=1e-14)
        np.testing.assert_allclose(matrix_from_quaternion(-q), r, atol=1e-15)


def test_pad_frame_is_right_handed_and_follows_the_pad_axis():
    rng = np.random.default_rng(7)
    for _ in range(50):
        n = rng.normal(size=3)
        n /= np.linalg.norm(n)
        axis = rng.normal(size=3)
        frame = pad_frame(n, axis)
        np.testing.assert_allclose(frame @ frame.T, np.eye(3), atol=1e-14)
        n_, t1, t2 = frame
        np.testing.assert_allclose(np.cross(t1, t2), n_, atol=1e-14)  # (t1, t2, n) right-handed
        projected = axis - axis @ n * n
        np.testing.assert_allclose(t1, projected / np.linalg.norm(projected), atol=1e-12)


def test_default_t1_is_the_least_aligned_world_axis_x_first():
    np.testing.assert_allclose(pad_frame([0, -1, 0])[1], [1, 0, 0])   # x and z tie: x
    np.testing.assert_allclose(pad_frame([1, 0, 0])[1], [0, 1, 0])    # y and z tie: y
    np.testing.assert_allclose(pad_frame([0, 0, 1])[1], [1, 0, 0])


def test_bad_vectors_are_rejected():
    with pytest.raises(ValueError, match="shape"):
        check_unit([1, 0], "normal")
    with pytest.raises(ValueError, match="unit normal"):
        check_unit([0, 0, 2], "normal")
    with pytest.raises(ValueError, match="parallel"):
        pad_frame([0, 0, 1], [0, 0, 3])
