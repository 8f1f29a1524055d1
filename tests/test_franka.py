"""The bundled franka-panda gripper against the Franka hand's own description.

The facts come from the hand's README and URDF (``meshes/grippers/franka_hand/``, the
numbers restated here): the rubber tips' inner faces are 17.5 x 18.5 mm (x by z of
``panda_hand``), centred 0.10365 m ahead of the base, and the bundled frame is ``panda_hand``
turned 90 degrees about z, so the fingers close along x and the pads of an opening ``w`` are
at ``x = +-w/2``. The same grasps through the URDF loader give the same records.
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
from scipy.spatial.transform import Rotation

from softgrasp_cli.cli.main import cli
from softgrasp_cli.input import bundled
from softgrasp_cli.input.gripper import build_gripper, resolve_gripper
from softgrasp_cli.pipeline import MeshCache

from test_gripper import mean_distance_in_rectangle

ROOT = Path(__file__).resolve().parents[1]
HAND = ROOT / "meshes" / "grippers" / "franka_hand"
BOTTLE = ROOT / "meshes" / "objects" / "ycb_006_mustard_bottle.ply"

TIP = (0.0175, 0.0185)  # m, the rubber tip's inner face: across the fingers' plane, along z
PAD_AHEAD = 0.10365  # m, pad centres ahead of the hand's base
DOWN = [0.0, 1.0, 0.0, 0.0]  # (w, x, y, z): half a turn about x, the approach +z -> -z
#: The Franka URDF in the bundled frame: panda_hand is the candidate frame turned -90 deg.
URDF_GRIPPER = {"urdf": str(HAND / "franka_hand.urdf"), "joint": "panda_finger_joint1",
                "fingers": ["panda_leftfinger", "panda_rightfinger"],
                "frame": {"quaternion": [math.sqrt(0.5), 0.0, 0.0, math.sqrt(0.5)]}}


def write_obj(path: Path, mesh: trimesh.Trimesh) -> Path:
    """An OBJ with every coordinate to 17 digits: the faces are where the test says."""
    path.write_text(trimesh.exchange.obj.export_obj(mesh, digits=17, include_normals=False))
    return path


def score(path: Path) -> list:
    result = CliRunner().invoke(cli, ["score", str(path), "--format", "json"])
    assert result.exit_code == 0, result.output
    return json.loads(result.stdout)


def job(mesh: Path, candidates: list, gripper="franka-panda", mass: float = 0.3) -> dict:
    return {"version": 1, "object": {"mesh": str(mesh), "mass": mass}, "gripper": gripper,
            "contact": {"stiffness": 2.0e7}, "candidates": candidates}


def write_job(path: Path, *args, **kwargs) -> Path:
    path.write_text(yaml.safe_dump(job(*args, **kwargs), sort_keys=False))
    return path


def test_the_pads_found_are_the_rubber_tips_inner_faces():
    spec = resolve_gripper("franka-panda", "franka-panda", "<test>", Path.cwd())
    gripper = build_gripper(spec, "<test>", MeshCache().get)
    assert spec.default_width == gripper.max_width == 0.08
    for finger, side in zip(gripper.fingers, (1.0, -1.0)):
        # one rectangle: not the screw mount's 22 x 20 mm face behind it
        (piece,) = finger.pad.pieces
        assert np.ptp(piece, axis=0) == pytest.approx(TIP, rel=1e-12)
        assert finger.pad.area == pytest.approx(TIP[0] * TIP[1], rel=1e-12)
        # open at 80 mm, the pad centre is 40 mm out along x, pressing inwards
        frame = finger.finger2grasp(0.08)
        assert frame[:3, 3] == pytest.approx([side * 0.04, 0.0, PAD_AHEAD], abs=1e-15)
        assert frame[:3, 2] == pytest.approx([-side, 0.0, 0.0], abs=0)
        # the 18.5 mm side along the approach
        assert abs(frame[:3, 1] @ [0.0, 0.0, 1.0]) == pytest.approx(1.0, abs=1e-15)
    with open(bundled.data_path("franka", "NOTICE.md")) as f:
        notice = f.read()
    assert "Apache" in notice and "c11f000c2737acc22ed8dfeff40555b2644a4294" in notice
    assert bundled.data_path("franka", "LICENSE").read_text().lstrip().startswith("Apache License")


@pytest.mark.parametrize("gripper", ["franka-panda", URDF_GRIPPER], ids=["bundled", "urdf"])
def test_a_grasp_straight_across_a_60_mm_box_touches_both_faces_with_the_whole_tip(gripper, tmp_path):
    box = write_obj(tmp_path / "box.obj", trimesh.creation.box(extents=[0.06, 0.08, 0.10]))
    # the hand straight down, pads 20 mm below the box's top (z = 0.05)
    z_pads = 0.03
    path = write_job(tmp_path / "in.yaml", box, [
        {"id": "across", "pose": {"position": [0.0, 0.0, z_pads + PAD_AHEAD], "quaternion": DOWN},
         "width": 0.0799},
        {"id": "explicit", "contacts": [
            {"point": [s * 0.0399, 0.0, z_pads], "normal": [-s, 0.0, 0.0],
             "pad_axis": [0.0, 1.0, 0.0], "pad": {"rectangle": list(TIP)}} for s in (1.0, -1.0)]},
    ], gripper=gripper)
    posed, explicit = score(path)
    assert posed["status"] == "ok", posed
    area = TIP[0] * TIP[1]
    for finger, side in zip(posed["fingers"], (1.0, -1.0)):
        assert finger["contact_area"] == pytest.approx(area, rel=1e-9)
        assert finger["cop"] == pytest.approx([side * 0.03, 0.0, z_pads], abs=1e-12)
        assert finger["depth"] == pytest.approx(1e-3, rel=1e-12)
        assert finger["e_n"] == pytest.approx(mean_distance_in_rectangle(*TIP), rel=1e-9)
        assert finger["force"] == pytest.approx(2.0e7 * area * 1e-3, rel=1e-9)
    assert posed["q"] == pytest.approx(explicit["q"], rel=1e-9)


def test_the_hand_body_and_the_finger_parts_are_checked_for_collision(tmp_path):
    box = write_obj(tmp_path / "box.obj", trimesh.creation.box(extents=[0.06, 0.08, 0.10]))
    # a 10 x 10 x 10 mm block 10 to 20 mm out along x, 80 to 90 mm ahead of the base: above
    # the tips (from 94.4 mm), in the way of the left finger's diagonal part as it closes
    block = trimesh.creation.box(extents=[0.01, 0.01, 0.01],
                                 transform=trimesh.transformations.translation_matrix([0.015, 0.0, 0.085]))
    block_path = write_obj(tmp_path / "block.obj", block)
    up = {"position": [0.0, 0.0, 0.0], "quaternion": [1.0, 0.0, 0.0, 0.0]}
    low = {"position": [0.0, 0.0, 0.10], "quaternion": DOWN}  # the hand body in the box's top
    (palm,) = score(write_job(tmp_path / "palm.yaml", box, [{"id": "low", "pose": low, "width": 0.08}]))
    assert palm["status"] == "collision" and palm["reason"] == "in collision with the object: palm"
    # the pads touch nothing, so the finger closes fully: its diagonal part is in the block
    (diagonal, narrow) = score(write_job(tmp_path / "diag.yaml", block_path, [
        {"id": "diagonal", "pose": up, "width": 0.08},
        {"id": "shifted", "pose": {"position": [0.0, 0.03, 0.0], "quaternion": [1.0, 0.0, 0.0, 0.0]},
         "width": 0.08}], mass=0.01))
    assert diagonal["status"] == "collision", diagonal
    assert diagonal["reason"] == "in collision with the object: finger left"
    # moved 30 mm along y, past the 17.5 mm wide finger: nothing touches, nothing collides
    assert narrow["status"] == "no_contact", narrow


#: (yaw of the approach about z, degrees; pads this far short of the bottle's axis, m;
#: their height, m): holding grasps, and ones where the palm, a finger or nothing touches.
BOTTLE_GRASPS = [(-60, 0.02, 0.06), (-30, 0.02, 0.12), (0, 0.035, 0.06), (0, 0.0, 0.12),
                 (30, 0.02, 0.06), (60, 0.035, 0.12), (90, 0.035, 0.06), (180, 0.02, 0.06)]


def _bottle_grasps() -> list:
    """Grasps of the mustard bottle, the hand approaching horizontally towards its axis,
    closing horizontally across it."""
    mesh = trimesh.load(BOTTLE)
    centre = mesh.bounds.mean(axis=0)
    out = []
    for k, (yaw, short, height) in enumerate(BOTTLE_GRASPS):
        yaw = math.radians(yaw)
        approach = np.array([math.cos(yaw), math.sin(yaw), 0.0])
        closing = np.array([-math.sin(yaw), math.cos(yaw), 0.0])
        rot = np.column_stack([closing, np.cross(approach, closing), approach])
        pads = np.array([centre[0], centre[1], height]) - approach * short
        out.append({"id": f"g{k}", "pose": {
            "position": (pads - approach * PAD_AHEAD).tolist(),
            "quaternion": np.roll(Rotation.from_matrix(rot).as_quat(), 1).tolist()},
            "width": 0.0799})
    return out


def test_the_hands_urdf_gives_the_bundled_grippers_records_on_a_real_mesh(tmp_path):
    grasps = _bottle_grasps()
    bundled_records = score(write_job(tmp_path / "b.yaml", BOTTLE, grasps, mass=0.4))
    urdf_records = score(write_job(tmp_path / "u.yaml", BOTTLE, grasps, gripper=URDF_GRIPPER, mass=0.4))
    statuses = [r["status"] for r in bundled_records]
    assert statuses.count("ok") >= 4 and set(statuses) == {"ok", "collision", "no_contact"}, statuses
    for b, u in zip(bundled_records, urdf_records):
        # a URDF finger is named by its link
        reason = (u["reason"] or "").replace("panda_leftfinger", "left").replace("panda_rightfinger", "right")
        assert (u["id"], u["status"], reason) == (b["id"], b["status"], b["reason"] or "")
        assert u["q"] == pytest.approx(b["q"], rel=1e-9, abs=1e-12)
        for fb, fu in zip(b["fingers"], u["fingers"]):
            assert fu["contact_area"] == pytest.approx(fb["contact_area"], rel=1e-9, abs=1e-15)
            assert fu["e_n"] == pytest.approx(fb["e_n"], rel=1e-9, abs=1e-15)
            if fb["cop"] is not None:
                assert fu["cop"] == pytest.approx(fb["cop"], abs=1e-12)
