"""Grippers from URDF: a revolute finger's arc against a hand computation, the opening, the
links checked for collision, and URDF faults named by file and field.

``tests/data/revolute_gripper.urdf`` (its comment says what it holds): the left finger
turns by ``theta`` about the y axis through its hinge ``J = (0.05, 0, 0)``, so a point ``p``
of its link frame is at ``J + Ry(theta) p`` with ``Ry(theta) = [[c, 0, s], [0, 1, 0],
[-s, 0, c]]``; its pad is the 20 x 30 mm face ``x = -0.009`` of the link frame (y in
+-0.01, z from 0.07 to 0.1), normal ``-x``. The right finger is the left turned half a turn
about z (its hinge mimics the left's with multiplier -1).
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
import trimesh
import yaml
from click.testing import CliRunner

from softgrasp_cli.cli.main import cli
from softgrasp_cli.contact.gripper import FingerPath
from softgrasp_cli.contact.placement import touch_along_path
from softgrasp_cli.contact.gripper import pad_corners
from softgrasp_cli.errors import InputError
from softgrasp_cli.pipeline import pose_patches, prepare

DATA = Path(__file__).resolve().parent / "data"
URDF = DATA / "revolute_gripper.urdf"
GRIPPER = {"urdf": str(URDF), "joint": "hinge_left", "fingers": ["left", "right"]}
HINGE = np.array([0.05, 0.0, 0.0])
PAD_CENTRE = np.array([-0.009, 0.0, 0.085])  # link frame
PAD = (0.02, 0.03)  # m, along y and along the bar
H_MAX = 1e-3
IDENTITY = {"position": [0.0, 0.0, 0.0], "quaternion": [1.0, 0.0, 0.0, 0.0]}


def ry(theta: float) -> np.ndarray:
    c, s = math.cos(theta), math.sin(theta)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def left_pad(theta: float):
    """The left pad's centre and normal (gripper frame) at hinge angle ``theta``."""
    return HINGE + ry(theta) @ PAD_CENTRE, ry(theta) @ [-1.0, 0.0, 0.0]


def opening(theta: float) -> float:
    """Distance between the two pad centres: the pads are mirror images across x = 0."""
    return 2.0 * abs(float(left_pad(theta)[0][0]))


def write_obj(path: Path, mesh: trimesh.Trimesh) -> Path:
    path.write_text(trimesh.exchange.obj.export_obj(mesh, digits=17, include_normals=False))
    return path


def write_job(folder: Path, mesh: Path, candidates, gripper=None) -> Path:
    path = folder / "in.yaml"
    path.write_text(yaml.safe_dump({
        "version": 1, "object": {"mesh": str(mesh), "mass": 0.2},
        "gripper": gripper or GRIPPER, "contact": {"h_max": H_MAX}, "candidates": candidates},
        sort_keys=False))
    return path


def patches(path: Path) -> list:
    jobs, scenes = prepare([path])
    return [pose_patches(scenes[0], c) for c in jobs[0].candidates]


def test_the_opening_is_the_distance_between_the_turned_pads(tmp_path):
    box = write_obj(tmp_path / "box.obj", trimesh.creation.box(extents=[0.01, 0.01, 0.01]))
    jobs, scenes = prepare([write_job(tmp_path, box, [{"id": "a", "pose": IDENTITY, "width": 0.1}])])
    spec, gripper = jobs[0].gripper, scenes[0].gripper
    # the open limit is the upper one, +0.3 rad: there the pads are farthest apart
    assert gripper.actuation.open == 0.3 and gripper.actuation.closed == -0.6
    assert spec.default_width == spec.file.max_width == pytest.approx(opening(0.3), rel=1e-12)
    for theta in (0.25, 0.1, -0.05, -0.2):
        q = gripper.actuation.joint_value(gripper.chains, opening(theta))
        assert q == pytest.approx(theta, abs=1e-12)
    assert not any(f.straight for f in gripper.fingers)


def test_a_revolute_finger_first_touches_a_face_where_its_arc_says(tmp_path):
    # a 62.5 mm wide box: the left pad's leading corner meets its face x = a first
    a = 0.03125
    box = trimesh.creation.box(extents=[2 * a, 0.1, 0.15],
                               transform=trimesh.transformations.translation_matrix([0, 0, 0.075]))
    mesh = write_obj(tmp_path / "box.obj", box)
    width = opening(0.3)
    path = write_job(tmp_path, mesh, [{"id": "a", "pose": IDENTITY, "width": width}])
    # hand computation: corner p reaches x = a where J_x + p_x cos(t) + p_z sin(t) = a; the
    # first to (the largest root below the open limit) touches first
    roots = []
    for z in (0.07, 0.1):
        amp, phase = math.hypot(PAD_CENTRE[0], z), math.atan2(z, PAD_CENTRE[0])
        for sign in (1.0, -1.0):
            t = phase + sign * math.acos((a - HINGE[0]) / amp)
            t = (t + math.pi) % (2 * math.pi) - math.pi
            if -0.6 <= t <= 0.3:
                roots.append(t)
    touch = max(roots)
    centre, normal = left_pad(touch)

    jobs, scenes = prepare([path])
    scene, candidate = scenes[0], jobs[0].candidates[0]
    finger = scene.gripper.fingers[0]
    q = touch_along_path(scene.mesh, FingerPath(finger.chain, candidate.pose, 0.3, -0.6),
                         finger.sheet, pad_corners(finger.pad))
    assert q == pytest.approx(touch, abs=1e-10)
    frame = finger.chain.finger2grasp(q)
    assert frame[:3, 3] == pytest.approx(centre, abs=1e-11)
    assert frame[:3, 2] == pytest.approx(normal, abs=1e-10)

    (found, hits), = patches(path)
    assert hits == []
    for (patch, n, t1), side in zip(found, (1.0, -1.0)):
        assert n == pytest.approx([side * normal[0], 0.0, normal[2]], abs=1e-10)
        # pressed h_max along the pad's normal into a face at angle |touch| to the pad: a
        # strip of the pad's 20 mm by h_max / tan|touch| from the touching edge
        assert patch.contact_area == pytest.approx(PAD[0] * H_MAX / math.tan(abs(touch)), rel=1e-9)
        assert patch.cop[0] == pytest.approx(side * a, abs=1e-12)


def test_a_revolute_pad_meeting_a_face_square_on_touches_with_all_of_it(tmp_path):
    # faces lying where the pads are at theta0: every point of a pad arrives at once
    theta0 = -0.05
    centre, normal = left_pad(theta0)
    slab = trimesh.creation.box(extents=[0.02, 0.1, 0.1])
    place = np.eye(4)
    place[:3, :3], place[:3, 3] = ry(theta0), centre + 0.01 * normal
    left = slab.copy().apply_transform(place)
    right = left.copy().apply_transform(trimesh.transformations.rotation_matrix(math.pi, [0, 0, 1]))
    mesh = write_obj(tmp_path / "slabs.obj", trimesh.util.concatenate([left, right]))
    path = write_job(tmp_path, mesh, [{"id": "a", "pose": IDENTITY, "width": opening(0.3)}])
    (found, hits), = patches(path)
    assert hits == []
    for (patch, n, t1), side in zip(found, (1.0, -1.0)):
        assert patch.contact_area == pytest.approx(PAD[0] * PAD[1], rel=1e-9)
        assert patch.cop == pytest.approx([side * centre[0], 0.0, centre[2]], abs=1e-10)
        assert n == pytest.approx([side * normal[0], 0.0, normal[2]], abs=1e-10)
    result = CliRunner().invoke(cli, ["score", str(path), "--format", "json"])
    (record,) = json.loads(result.stdout)
    assert record["status"] == "ok" and record["q"] > 0


def test_a_link_the_joint_moves_is_checked_for_collision(tmp_path):
    # the left finger's marker cube, 110 mm up its bar, where the finger starts
    theta = 0.2
    marker = HINGE + ry(theta) @ [0.0, 0.0, 0.11]
    cube = trimesh.creation.box(extents=[0.004] * 3,
                                transform=trimesh.transformations.translation_matrix(marker))
    mesh = write_obj(tmp_path / "cube.obj", cube)
    path = write_job(tmp_path, mesh, [{"id": "a", "pose": IDENTITY, "width": opening(theta)},
                                      {"id": "b", "pose": IDENTITY, "width": opening(0.1)}])
    result = CliRunner().invoke(cli, ["score", str(path), "--format", "json"])
    at, away = json.loads(result.stdout)
    assert at["status"] == "collision" and at["reason"] == "in collision with the object: link marker"
    assert away["status"] != "collision", away


def test_a_urdf_gripper_file_gives_the_inline_grippers_records(tmp_path):
    box = write_obj(tmp_path / "box.obj", trimesh.creation.box(extents=[0.0625, 0.1, 0.15]))
    cands = [{"id": "a", "pose": {"position": [0.0, 0.0, -0.075], "quaternion": [1, 0, 0, 0]},
              "width": 0.12}]
    (tmp_path / "hinged.yaml").write_text(yaml.safe_dump({"version": 1, **GRIPPER}))
    inline = CliRunner().invoke(cli, ["score", str(write_job(tmp_path, box, cands)), "--format", "json"])
    by_file = CliRunner().invoke(cli, ["score", str(write_job(tmp_path, box, cands, "hinged.yaml")),
                                       "--format", "json"])
    (a,), (b,) = json.loads(inline.stdout), json.loads(by_file.stdout)
    assert a["status"] == "ok" and a["q"] == b["q"] and a["fingers"] == b["fingers"]


# --------------------------------------------------------------------------------------
# Faults: (change to the inline gripper, field, words of the message); bad_inputs runs them
# through validate and score too

URDF_ERRORS = {
    "missing-file": ({"urdf": "nothere.urdf"}, "gripper.urdf", "URDF file not found"),
    "not-a-urdf": ({"urdf": str(DATA / "not_a_urdf.urdf")}, "gripper.urdf", "not a readable URDF"),
    "unknown-joint": ({"joint": "hinge_lft"}, "gripper.joint", "did you mean 'hinge_left'?"),
    "fixed-joint": ({"joint": "mount"}, "gripper.joint", "mount' is fixed"),
    "mimic-joint": ({"joint": "hinge_right"}, "gripper.joint", "must not mimic"),
    "unknown-link": ({"fingers": ["left", "rigth"]}, "gripper.fingers[1]", "did you mean 'right'?"),
    "still-link": ({"fingers": ["left", "palm"]}, "gripper.fingers[1]", "does not move with joint"),
    "no-flat-face": ({"fingers": ["left", "knob"]}, "gripper.fingers[1]",
                     "has no flat face facing its motion"),
    "one-finger": ({"fingers": ["left"]}, "gripper.fingers", "at least 2"),
}


def bad_gripper(change: dict) -> dict:
    return {**GRIPPER, **change}


@pytest.mark.parametrize("name", sorted(URDF_ERRORS))
def test_a_bad_urdf_gripper_is_an_input_error_naming_file_and_field(name, tmp_path, monkeypatch):
    change, field, words = URDF_ERRORS[name]
    monkeypatch.chdir(tmp_path)
    box = write_obj(tmp_path / "box.obj", trimesh.creation.box(extents=[0.01] * 3))
    path = write_job(tmp_path, box, [{"id": "a", "pose": IDENTITY, "width": 0.1}], bad_gripper(change))
    with pytest.raises(InputError) as caught:
        prepare([path])
    error = caught.value
    assert (error.file, error.field) == (str(path), field), str(error)
    assert words in error.message
    result = CliRunner().invoke(cli, ["validate", str(path)])
    assert result.exit_code == 2 and f"{path}: {field}: " in result.stderr


def test_a_width_the_joint_cannot_reach_is_an_invalid_candidate(tmp_path):
    box = write_obj(tmp_path / "box.obj", trimesh.creation.box(extents=[0.01] * 3))
    narrowest = min(opening(t) for t in np.linspace(0.3, -0.6, 65))  # the joint's samples
    path = write_job(tmp_path, box, [{"id": "narrow", "pose": IDENTITY, "width": narrowest / 2},
                                     {"id": "wide", "pose": IDENTITY, "width": 0.14}])
    result = CliRunner().invoke(cli, ["validate", str(path)])
    lines = result.stdout.splitlines()
    assert lines[0].endswith("2 candidates, 2 invalid")
    assert f"candidate narrow: candidates[0].width: must be at least {narrowest:.6g} m" in lines[1]
    assert "candidates[1].width: must be at most the gripper's max_width 0.133042 m" in lines[2]
