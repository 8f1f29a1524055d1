"""Pose candidates on the bundled grippers: the same pads as explicit contacts, collisions,
no contact, three fingers, and gripper files that are wrong.

Where each pad lands is worked out here from the conventions the gripper files document
(``softgrasp_cli/data/grippers/*.yaml``, ``meshes/fingers/README.md``): a pose maps gripper-frame points
into the object frame, ``x_obj = R x + t`` with ``R`` from the quaternion ``(w, x, y, z)``
(scipy, scalar last, does the conversion); finger ``k``'s pad centre at opening ``w`` is
``offset_k - closing_k w / 2``, it presses along ``closing_k``, its ``t1`` is ``pad_axis_k``,
and the flat finger's pad is the 18 x 40 mm rectangle with ``t1`` along the 18 mm side.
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


ROOT = Path(__file__).resolve().parents[1]
GRIPPERS = ROOT / "softgrasp_cli" / "data" / "grippers"
FINGERS = ROOT / "softgrasp_cli" / "data" / "fingers"
BOTTLE = ROOT / "meshes" / "objects" / "ycb_021_bleach_cleanser.ply"
BOTTLE_POSES = ROOT / "configs" / "examples" / "bottle_poses.yaml"

FLAT_PAD = (0.018, 0.040)  # m, along t1 and t2 (meshes/fingers/README.md)
STIFFNESS = 2.0e7  # N/m^3
H_MAX = 0.001  # m, the default press depth
TOP = [0.0, 1.0, 0.0, 0.0]  # (w, x, y, z): half a turn about x, the approach +z -> -z


# --------------------------------------------------------------------------------------
# Independent geometry


def grasp2obj(pose: dict) -> np.ndarray:
    """(4, 4) from a candidate's pose, without the package's own conversion."""
    if "matrix" in pose:
        return np.array(pose["matrix"], dtype=float)
    w, x, y, z = pose["quaternion"]
    out = np.eye(4)
    out[:3, :3] = Rotation.from_quat([x, y, z, w]).as_matrix()
    out[:3, 3] = pose["position"]
    return out


def explicit_contacts(gripper_file: Path, pose: dict, width: float) -> list:
    """The explicit contacts of a pose: each pad centre at the open width, its pressing
    direction and t1 in the object frame, and the flat finger's pad."""
    spec = yaml.safe_load(gripper_file.read_text())
    m = grasp2obj(pose)
    r, t = m[:3, :3], m[:3, 3]
    out = []
    for finger in spec["fingers"]:
        closing = np.array(finger["closing"], dtype=float)
        offset = np.array(finger.get("offset", [0.0, 0.0, 0.0]), dtype=float)
        out.append({"point": (r @ (offset - closing * width / 2.0) + t).tolist(),
                    "normal": (r @ closing).tolist(),
                    "pad_axis": (r @ np.array(finger["pad_axis"], dtype=float)).tolist(),
                    "pad": {"rectangle": list(FLAT_PAD)}})
    return out


def mean_distance_in_rectangle(a: float, b: float) -> float:
    """Mean distance from the centre of an a x b rectangle: e_n of a uniform pressure."""
    p, q = a / 2.0, b / 2.0
    d = math.hypot(p, q)
    quarter = p * q * d / 3.0 + p ** 3 / 6.0 * math.log((q + d) / p) + q ** 3 / 6.0 * math.log((p + d) / q)
    return 4.0 * quarter / (a * b)


# --------------------------------------------------------------------------------------
# Helpers


def score_json(path: Path, *args) -> list:
    result = CliRunner().invoke(cli, ["score", str(path), "--format", "json", *map(str, args)])
    assert result.exit_code == 0, result.output
    return json.loads(result.stdout)


def write_yaml(path: Path, doc: dict) -> Path:
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    return path


def job(mesh: Path, candidates: list, gripper="parallel-jaw", mass: float = 0.3) -> dict:
    return {"version": 1, "object": {"mesh": str(mesh), "units": "m", "mass": mass},
            "gripper": gripper, "contact": {"stiffness": STIFFNESS}, "candidates": candidates}


def pose_and_explicit(gripper_file: Path, cid: str, pose: dict, width: float) -> list:
    return [{"id": cid, "pose": pose, "width": width},
            {"id": cid + "-explicit", "contacts": explicit_contacts(gripper_file, pose, width)}]


def assert_same_grasp(posed: dict, explicit: dict, rel: float = 1e-9) -> None:
    assert posed["status"] == explicit["status"] == "ok", (posed, explicit)
    assert posed["q"] == pytest.approx(explicit["q"], rel=rel)
    assert len(posed["fingers"]) == len(explicit["fingers"])
    for fp, fe in zip(posed["fingers"], explicit["fingers"]):
        assert fp["contact_area"] > 0
        assert fp["e_n"] == pytest.approx(fe["e_n"], rel=rel)
        assert fp["contact_area"] == pytest.approx(fe["contact_area"], rel=rel)
        assert fp["force"] == pytest.approx(fe["force"], rel=rel)
        assert fp["depth"] == pytest.approx(fe["depth"], rel=rel)
        scale = max(np.abs(fe["cop"]))
        assert np.allclose(fp["cop"], fe["cop"], rtol=0, atol=rel * scale)


@pytest.fixture(scope="module")
def meshes(tmp_path_factory) -> dict:
    """A 60 x 40 x 100 mm box and a 64-sided cylinder of radius 30 mm, 100 mm long, about
    the origin (their centres of mass), metres."""
    folder = tmp_path_factory.mktemp("meshes")
    trimesh.creation.box([0.06, 0.04, 0.10]).export(folder / "box.stl")
    trimesh.creation.cylinder(radius=0.03, height=0.10, sections=64).export(folder / "cyl.stl")
    return {"box": folder / "box.stl", "cyl": folder / "cyl.stl"}


# --------------------------------------------------------------------------------------
# Pose candidates = explicit contacts of the same pads


def test_pose_on_a_box_matches_explicit_contacts_and_closed_forms(meshes, tmp_path):
    jaw = GRIPPERS / "parallel-jaw.yaml"
    top = {"position": [0.0, 0.0, 0.025], "quaternion": TOP}
    top_matrix = {"matrix": grasp2obj(top).tolist()}
    # approach along -y from the +y side: the pads (40 mm along the approach) run off the
    # box's face at y = 0.02, 3 mm short of their end; the palm is 10.5 mm clear
    side = {"position": [0.0, 0.003, 0.01], "quaternion": [math.sqrt(0.5), math.sqrt(0.5), 0.0, 0.0]}
    cands = (pose_and_explicit(jaw, "top", top, 0.08)
             + pose_and_explicit(jaw, "matrix", top_matrix, 0.08)
             + pose_and_explicit(jaw, "side", side, 0.09))
    records = score_json(write_yaml(tmp_path / "box.yaml", job(meshes["box"], cands)))
    by_id = {r["id"]: r for r in records}
    for cid in ("top", "matrix", "side"):
        assert_same_grasp(by_id[cid], by_id[cid + "-explicit"])
    # a flat face under a flat pad: uniform pressure u = h_max over the whole pad
    for cid, (a, b) in (("top", FLAT_PAD), ("side", (0.018, 0.037))):
        for finger in by_id[cid]["fingers"]:
            assert finger["contact_area"] == pytest.approx(a * b, rel=1e-6)
            assert finger["e_n"] == pytest.approx(mean_distance_in_rectangle(a, b), rel=1e-6)
            assert finger["force"] == pytest.approx(STIFFNESS * H_MAX * a * b, rel=1e-6)
            assert finger["depth"] == pytest.approx(H_MAX)
    left, right = by_id["top"]["fingers"]
    assert left["cop"] == pytest.approx([-0.03, 0.0, 0.025], abs=1e-8)  # left presses along +x
    assert right["cop"] == pytest.approx([0.03, 0.0, 0.025], abs=1e-8)
    assert by_id["side"]["fingers"][0]["cop"] == pytest.approx([-0.03, 0.0015, 0.01], abs=1e-8)
    assert by_id["matrix"]["q"] == pytest.approx(by_id["top"]["q"], rel=1e-12)


def test_pose_on_a_cylinder_matches_explicit_contacts(meshes, tmp_path):
    jaw = GRIPPERS / "parallel-jaw.yaml"
    turned = Rotation.from_euler("z", 25, degrees=True) * Rotation.from_quat([1, 0, 0, 0])
    x, y, z, w = (float(v) for v in turned.as_quat())
    cands = (pose_and_explicit(jaw, "top", {"position": [0.0, 0.0, 0.025], "quaternion": TOP}, 0.08)
             + pose_and_explicit(jaw, "turned", {"position": [0.0, 0.0, 0.024],
                                                 "quaternion": [w, x, y, z]}, 0.07))
    records = score_json(write_yaml(tmp_path / "cyl.yaml", job(meshes["cyl"], cands)))
    by_id = {r["id"]: r for r in records}
    for cid in ("top", "turned"):
        assert_same_grasp(by_id[cid], by_id[cid + "-explicit"])
        # pressed 1 mm into a radius of 30 mm: a strip 2 sqrt(2 R h - h^2) = 15.4 mm wide on
        # the round cylinder, give or take the facets (0.04 mm deep)
        strip = 2.0 * math.sqrt(2.0 * 0.03 * H_MAX - H_MAX ** 2) * FLAT_PAD[1]
        for finger in by_id[cid]["fingers"]:
            assert finger["contact_area"] == pytest.approx(strip, rel=0.05)


def test_pose_on_the_bottle_matches_explicit_contacts(tmp_path):
    """Two collision-free poses of configs/examples/bottle_poses.yaml (one a 4x4 matrix)."""
    jaw = GRIPPERS / "parallel-jaw.yaml"
    example = {c["id"]: c for c in yaml.safe_load(BOTTLE_POSES.read_text())["candidates"]}
    cands = []
    for cid in ("back-mid", "front-mid-matrix"):
        cands += pose_and_explicit(jaw, cid, example[cid]["pose"], example[cid]["width"])
    records = score_json(write_yaml(tmp_path / "bottle.yaml", job(BOTTLE, cands, mass=0.5)))
    by_id = {r["id"]: r for r in records}
    for cid in ("back-mid", "front-mid-matrix"):
        assert_same_grasp(by_id[cid], by_id[cid + "-explicit"])


def test_bottle_poses_example():
    records = {r["id"]: r for r in score_json(BOTTLE_POSES)}
    statuses = {cid: r["status"] for cid, r in records.items()}
    assert statuses == {"back-mid": "ok", "back-high": "ok", "front-mid-matrix": "ok",
                        "front-tilted": "ok", "top-shoulder": "ok",
                        "back-too-deep": "collision", "above-cap": "no_contact"}
    assert "palm" in records["back-too-deep"]["reason"]
    assert records["above-cap"]["q"] == 0.0
    assert records["back-mid"]["stable"] is True  # Q about 10 N against m g = 4.9 N
    assert records["top-shoulder"]["stable"] is False  # small patches under the cap
    for r in records.values():
        assert r["mg"] == pytest.approx(0.5 * 9.81)
        if r["status"] == "ok":
            assert r["q"] > 0 and all(f["contact_area"] > 0 for f in r["fingers"])


# --------------------------------------------------------------------------------------
# Collision, no contact, width


def test_collision_no_contact_and_width(meshes, tmp_path):
    def at(z, width=0.08):
        return {"pose": {"position": [0.0, 0.0, z], "quaternion": TOP}, "width": width}

    cands = [
        {"id": "clear", **at(0.025)},
        # the palm's front face is 27.5 mm behind the pad centres: at z = 0.0375, inside
        # the box (top at z = 0.05)
        {"id": "palm-inside", **at(0.01)},
        # opening 50 mm on a 60 mm box: the finger links start inside it
        {"id": "too-narrow", **at(0.025, width=0.05)},
        # the pads span z in [0.1, 0.14], above the box: they close fully on nothing
        {"id": "above", **at(0.12)},
        {"id": "too-wide", **at(0.025, width=0.1)},  # max_width 0.09
    ]
    records = {r["id"]: r for r in score_json(write_yaml(tmp_path / "f.yaml",
                                                          job(meshes["box"], cands)))}
    assert records["clear"]["status"] == "ok"
    palm = records["palm-inside"]
    assert palm["status"] == "collision" and "palm" in palm["reason"]
    assert palm["q"] == 0.0 and palm["stable"] is False
    narrow = records["too-narrow"]
    assert narrow["status"] == "collision"
    assert "finger left" in narrow["reason"] and "finger right" in narrow["reason"]
    assert "palm" not in narrow["reason"]
    above = records["above"]
    assert above["status"] == "no_contact" and above["q"] == 0.0
    assert "touches nothing" in above["reason"]
    assert [f["contact_area"] for f in above["fingers"]] == [0.0, 0.0]
    wide = records["too-wide"]
    assert wide["status"] == "error" and "max_width" in wide["error"]


def test_fingertip_gripper_on_a_cylinder_has_three_contacts(meshes, tmp_path):
    """Fingers at 0, 120, 240 degrees close on the cylinder's axis at mid height."""
    spec = yaml.safe_load((GRIPPERS / "fingertip.yaml").read_text())
    cands = [{"id": "mid", "pose": {"position": [0, 0, 0], "quaternion": [1, 0, 0, 0]},
              "width": 0.08}]
    (rec,) = score_json(write_yaml(tmp_path / "f.yaml",
                                   job(meshes["cyl"], cands, gripper="fingertip")))
    assert rec["status"] == "ok" and rec["q"] > 0
    assert len(rec["fingers"]) == 3
    # the 6 mm pad pressed 1 mm into a radius of 30 mm: the whole flat 64-gon touches
    # (the cylinder falls away by 0.6 mm at its rim)
    sixty_four_gon = 64 / 2 * 0.006 ** 2 * math.sin(2 * math.pi / 64)
    for finger, f_spec in zip(rec["fingers"], spec["fingers"]):
        assert finger["contact_area"] == pytest.approx(sixty_four_gon, rel=1e-6)
        closing = np.array(f_spec["closing"])
        assert np.allclose(finger["cop"], -0.03 * closing, atol=5e-4)


# --------------------------------------------------------------------------------------
# Gripper files


def jaw_copy(folder: Path, change=None) -> Path:
    """The bundled parallel-jaw gripper, its meshes named by absolute path, changed."""
    spec = yaml.safe_load((GRIPPERS / "parallel-jaw.yaml").read_text())
    spec["palm"]["mesh"] = str(FINGERS / "palm.stl")
    for finger in spec["fingers"]:
        finger["mesh"] = str(FINGERS / "flat_pad_finger.stl")
    if change is not None:
        change(spec)
    return write_yaml(folder / "my-jaw.yaml", spec)


def test_gripper_by_path_equals_the_bundled_one(meshes, tmp_path):
    jaw_copy(tmp_path)
    cands = [{"id": "top", "pose": {"position": [0.0, 0.0, 0.025], "quaternion": TOP}, "width": 0.08}]
    by_name = write_yaml(tmp_path / "named.yaml", job(meshes["box"], cands))
    by_path = write_yaml(tmp_path / "path.yaml", job(meshes["box"], cands, gripper="my-jaw.yaml"))
    assert [dict(r, source=None) for r in score_json(by_name)] == \
        [dict(r, source=None) for r in score_json(by_path)]  # but the file each came from


GRIPPER_ERRORS = {
    # name: (change to the gripper mapping, field, words of the message)
    "unknown-key": (lambda s: s.update(max_widht=0.09), None,
                    "unknown key 'max_widht'; did you mean 'max_width'?"),
    "unknown-finger-key": (lambda s: s["fingers"][1].update(pad_axs=[0, 1, 0]),
                           "fingers[1]", "unknown key 'pad_axs'; did you mean 'pad_axis'?"),
    "non-unit-closing": (lambda s: s["fingers"][0].update(closing=[1.0, 0.1, 0.0]),
                         "fingers[0].closing", "unit vector"),
    "zero-closing": (lambda s: s["fingers"][0].update(closing=[0.0, 0.0, 0.0]),
                     "fingers[0].closing", "unit vector"),
    "pad-axis-not-orthogonal": (lambda s: s["fingers"][0].update(pad_axis=[0.6, 0.8, 0.0]),
                                "fingers[0].pad_axis", "orthogonal to closing"),
    "missing-link-mesh": (lambda s: s["fingers"][0].update(mesh=str(FINGERS / "nothere.stl")),
                          "fingers[0].mesh", "nothere.stl"),
    "bad-palm-quaternion": (lambda s: s["palm"].update(quaternion=[1, 1, 0, 0]),
                            "palm.quaternion", "unit quaternion"),
}


@pytest.mark.parametrize("case", sorted(GRIPPER_ERRORS))
def test_bad_gripper_file_exits_2_naming_the_file_and_field(case, meshes, tmp_path):
    change, field, words = GRIPPER_ERRORS[case]
    gripper = jaw_copy(tmp_path, change)
    cands = [{"id": "top", "pose": {"position": [0.0, 0.0, 0.025], "quaternion": TOP}, "width": 0.08}]
    path = write_yaml(tmp_path / "f.yaml", job(meshes["box"], cands, gripper="my-jaw.yaml"))
    for command in ("score", "validate"):
        result = CliRunner().invoke(cli, [command, str(path)])
        assert result.exit_code == 2, (command, result.output)
        assert f"{gripper}: {field + ': ' if field else ''}{'' if field else words}" in result.stderr, result.stderr
        assert words in result.stderr


def test_bad_inline_gripper_names_the_candidate_file(meshes, tmp_path):
    spec = yaml.safe_load(jaw_copy(tmp_path).read_text())
    spec["fingers"][0]["pad_axis"] = [1.0, 0.0, 0.0]  # along its closing direction
    cands = [{"id": "top", "pose": {"position": [0.0, 0.0, 0.025], "quaternion": TOP}, "width": 0.08}]
    path = write_yaml(tmp_path / "f.yaml", job(meshes["box"], cands, gripper=spec))
    result = CliRunner().invoke(cli, ["score", str(path)])
    assert result.exit_code == 2
    assert f"{path}: gripper.fingers[0].pad_axis: must be orthogonal to closing" in result.stderr
