"""Planner output as it is, end to end through the CLI: array files (``candidates: {file:
...}``), ACRONYM grasp files, ``--mesh-root``, the labels of records, and memory that stays
bounded however many rows a file holds (docs/input.md, "candidates: {file: ...}", "ACRONYM
files").

Each expected value comes from another form of the same grasps: a YAML list of ``matrix``
poses is the reference the arrays, ``wxyz`` and ``xyzw`` quaternions (made from the angles by
an independent Rodrigues formula) must match; labels are read back with ``csv`` and
``json``; an ACRONYM file is the YAML candidate file it stands for.
"""

from __future__ import annotations

import csv
import io
import json
import math
import pickle
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import h5py
import numpy as np
import pytest
import trimesh
import yaml
from click.testing import CliRunner

from batches import env, softgrasp_argv
from softgrasp_cli.cli.main import cli

#: The bundled parallel jaw's closing axis is the gripper's x, its approach +z: a top grasp
#: turns the approach to -z (half a turn about x) above a 60 x 40 x 100 mm box.
TURN_X = np.diag([1.0, -1.0, -1.0])


def invoke(*args, input=None):
    return CliRunner().invoke(cli, [str(a) for a in args], input=input)


def records(result) -> list:
    assert result.exit_code == 0, result.output
    return [json.loads(line) for line in result.stdout.splitlines()]


def axis_angle(axis, angle) -> np.ndarray:
    """Rodrigues' rotation matrix: independent of the package's quaternion conversion."""
    k = np.asarray(axis, float) / np.linalg.norm(axis)
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + math.sin(angle) * K + (1 - math.cos(angle)) * K @ K


def quaternion_wxyz(axis, angle) -> list:
    k = np.asarray(axis, float) / np.linalg.norm(axis)
    return [math.cos(angle / 2), *(math.sin(angle / 2) * k)]


#: Top grasps turned about z and tilted about the closing axis: (z angle, tilt, height).
GRASPS = [(0.0, 0.0, 0.025), (0.2, 0.0, 0.03), (-0.3, 0.05, 0.02), (0.5, -0.08, 0.035),
          (1.2, 0.0, 0.028)]


def grasp_axes(z_angle, tilt):
    """The grasp's rotation as one axis-angle: the product of the three turns."""
    r = axis_angle([0, 0, 1], z_angle) @ axis_angle([1, 0, 0], tilt) @ TURN_X
    angle = math.acos(max(-1.0, min(1.0, (np.trace(r) - 1) / 2)))
    if abs(angle - math.pi) < 1e-9:  # half a turn: the axis is the eigenvector of +1
        w, v = np.linalg.eigh(r + r.T)
        axis = v[:, np.argmax(w)]
    else:
        axis = np.array([r[2, 1] - r[1, 2], r[0, 2] - r[2, 0], r[1, 0] - r[0, 1]])
    return axis, angle


def poses() -> np.ndarray:
    out = np.tile(np.eye(4), (len(GRASPS), 1, 1))
    for i, (za, tilt, h) in enumerate(GRASPS):
        axis, angle = grasp_axes(za, tilt)
        out[i, :3, :3] = axis_angle(axis, angle)
        out[i, :3, 3] = [0.0, 0.0, h]
    return out


def header(mesh: str = "box.stl", gripper: str = "parallel-jaw") -> dict:
    return {"version": 1, "object": {"name": "box", "mesh": mesh, "mass": 0.3},
            "gripper": gripper, "contact": {"stiffness": 2.0e7}}


def write(path: Path, doc: dict) -> Path:
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    return path


@pytest.fixture
def folder(tmp_path, monkeypatch):
    trimesh.creation.box([0.06, 0.04, 0.10]).export(tmp_path / "box.stl")
    monkeypatch.chdir(tmp_path)
    return tmp_path


def close(x, y, abs_tol: float) -> bool:
    return x is y is None or x == pytest.approx(y, rel=1e-9, abs=abs_tol)


def same_scores(a: list, b: list) -> None:
    """Every number of two runs' records within 1e-9 (relative), ids and status alike."""
    assert [(r["id"], r["status"]) for r in a] == [(r["id"], r["status"]) for r in b]
    for x, y in zip(a, b):
        for key in ("q", "q_lower", "q_upper", "margin"):
            assert close(x[key], y[key], 1e-12), (x["id"], key, x[key], y[key])
        for fx, fy in zip(x["fingers"], y["fingers"]):
            for key in ("contact_area", "force", "e_n"):
                assert close(fx[key], fy[key], 1e-15), (x["id"], key, fx[key], fy[key])


# --------------------------------------------------------------------------------------
# Arrays, quaternions and matrices: one set of grasps, five forms


def test_matrix_list_npz_npy_h5_wxyz_and_xyzw_give_the_same_q(folder):
    t = poses()
    widths = np.full(len(t), 0.08)
    write(folder / "matrix.yaml", {**header(), "candidates": [
        {"id": str(i), "pose": {"matrix": m.tolist()}, "width": 0.08} for i, m in enumerate(t)]})
    forms = {}
    for key in ("wxyz", "xyzw"):
        cands = []
        for i, (za, tilt, h) in enumerate(GRASPS):
            q = [float(v) for v in quaternion_wxyz(*grasp_axes(za, tilt))]
            q = q if key == "wxyz" else q[1:] + q[:1]
            cands.append({"id": str(i), "pose": {"position": [0.0, 0.0, h], key: q},
                          "width": 0.08})
        forms[key] = write(folder / f"{key}.yaml", {**header(), "candidates": cands})
    np.savez(folder / "g.npz", transforms=t, widths=widths)
    np.savez_compressed(folder / "gz.npz", transforms=t, widths=widths)
    np.save(folder / "g.npy", t)
    with h5py.File(folder / "g.h5", "w") as f:
        f["grasps/transforms"] = t
        f["grasps/widths"] = widths
    refs = {"npz": {"file": "g.npz", "transforms": "transforms", "widths": "widths"},
            "npz-compressed": {"file": "gz.npz", "transforms": "transforms", "widths": "widths"},
            "npy": {"file": "g.npy", "widths": 0.08},
            "h5": {"file": "g.h5", "transforms": "grasps/transforms", "widths": "grasps/widths"}}
    for name, ref in refs.items():
        forms[name] = write(folder / f"{name}.yaml", {**header(), "candidates": ref})
    reference = records(invoke("score", "matrix.yaml", "--format", "jsonl"))
    assert [r["status"] for r in reference].count("ok") >= 4
    for name, path in forms.items():
        same_scores(records(invoke("score", path, "--format", "jsonl")), reference)


def test_an_array_scores_alike_with_workers_and_resumes(folder):
    t = np.repeat(poses(), 3, axis=0)
    np.save(folder / "g.npy", t)
    write(folder / "in.yaml", {**header(), "candidates": {"file": "g.npy", "widths": 0.08}})
    one = invoke("score", "in.yaml", "--format", "jsonl")
    two = invoke("score", "in.yaml", "--format", "jsonl", "--workers", "2")
    assert one.exit_code == two.exit_code == 0 and one.stdout == two.stdout
    assert [r["id"] for r in records(one)] == [str(i) for i in range(len(t))]
    # a run cut after 7 records continues from the eighth
    lines = one.stdout.splitlines(keepends=True)
    run = folder / "run.jsonl"
    assert invoke("score", "in.yaml", "-o", run).exit_code == 0
    run.write_text("".join(lines[:7]))
    assert invoke("score", "in.yaml", "-o", run, "--resume").exit_code == 0
    assert run.read_text() == one.stdout


def test_frame_maps_the_arrays_frame_into_the_object_frame(folder):
    t = poses()
    camera = np.eye(4)
    camera[:3, :3] = axis_angle([1, 1, 0], 0.7)
    camera[:3, 3] = [0.1, -0.2, 0.3]
    in_camera = np.linalg.inv(camera) @ t  # the planner's poses, in the camera frame
    np.savez(folder / "cam.npz", poses=in_camera)
    write(folder / "cam.yaml", {**header(), "candidates": {
        "file": "cam.npz", "transforms": "poses", "widths": 0.08,
        "frame": {"matrix": camera.tolist()}}})
    write(folder / "matrix.yaml", {**header(), "candidates": [
        {"id": str(i), "pose": {"matrix": m.tolist()}, "width": 0.08} for i, m in enumerate(t)]})
    same_scores(records(invoke("score", "cam.yaml", "--format", "jsonl")),
                records(invoke("score", "matrix.yaml", "--format", "jsonl")))


def test_ids_from_the_file_and_the_width_from_the_gripper(folder):
    t = poses()[:3]
    np.savez(folder / "g.npz", transforms=t, names=np.array(["top", "turned", "tilted"]))
    write(folder / "in.yaml", {**header(), "candidates": {
        "file": "g.npz", "transforms": "transforms", "ids": "names"}})
    rows = records(invoke("score", "in.yaml", "--format", "jsonl"))
    assert [r["id"] for r in rows] == ["top", "turned", "tilted"]
    # no widths: the parallel jaw's default_width, its max_width (0.09 m)
    write(folder / "wide.yaml", {**header(), "candidates": [
        {"id": n, "pose": {"matrix": m.tolist()}, "width": 0.09}
        for n, m in zip(["top", "turned", "tilted"], t)]})
    same_scores(rows, records(invoke("score", "wide.yaml", "--format", "jsonl")))
    # and a YAML pose without a width takes it too
    write(folder / "nowidth.yaml", {**header(), "candidates": [
        {"id": n, "pose": {"matrix": m.tolist()}} for n, m in zip(["top", "turned", "tilted"], t)]})
    same_scores(rows, records(invoke("score", "nowidth.yaml", "--format", "jsonl")))


def test_bad_rows_are_error_records_and_validate_lists_them(folder):
    t = np.tile(poses()[0], (4, 1, 1))
    t[1, 0, 0] += 0.01  # beyond 1e-3 of a rotation: refused
    t[2, 0, 0] += 2e-4  # within it: projected, with a warning
    np.savez(folder / "g.npz", transforms=t, widths=np.array([0.08, 0.08, 0.08, 0.5]))
    write(folder / "in.yaml", {**header(), "candidates": {
        "file": "g.npz", "transforms": "transforms", "widths": "widths"}})
    rows = records(invoke("score", "in.yaml", "--format", "jsonl"))
    assert [r["status"] for r in rows] == ["ok", "error", "ok", "error"]
    assert rows[1]["error"].startswith("in.yaml: candidate 1: candidates[1].transforms")
    assert "orthonormal" in rows[1]["error"]
    assert any("projected" in w for w in rows[2]["warnings"])
    assert rows[3]["error"] == ("in.yaml: candidate 3: candidates[3].widths: must be at most "
                                "the gripper's max_width 0.09 m, got 0.5 m")
    assert all(r["object"] == "box" and r["source"] == "in.yaml" for r in rows)
    result = invoke("validate", "in.yaml")
    assert result.exit_code == 1
    assert result.stdout.splitlines() == ["in.yaml: 4 candidates, 2 invalid",
                                          "  " + rows[1]["error"], "  " + rows[3]["error"]]


class Touch:
    """Unpickled, it creates ``path``: a file that exists tells that something unpickled."""

    def __init__(self, path: Path):
        self.path = path

    def __reduce__(self):
        return (Path.touch, (self.path,))


def test_a_pickled_array_is_refused_with_the_way_to_convert_it(folder):
    marker = folder / "unpickled"
    # as Contact-GraspNet saves pred_grasps_cam: a dictionary of arrays per segment
    grasps = {1: poses()[:2], 2: poses()[2:], 3: Touch(marker)}
    np.savez(folder / "cgn.npz", pred_grasps_cam=grasps, allow_pickle=True)
    np.save(folder / "obj.npy", np.array([Touch(marker)], dtype=object), allow_pickle=True)
    (folder / "raw.npy").write_bytes(pickle.dumps(Touch(marker)))
    pickle.loads(pickle.dumps(Touch(folder / "works")))
    assert (folder / "works").exists()  # the marker is made by unpickling, as meant
    for name, key in (("cgn.npz", "pred_grasps_cam"), ("obj.npy", None), ("raw.npy", None)):
        ref = {"file": name, "widths": 0.08, **({"transforms": key} if key else {})}
        write(folder / "in.yaml", {**header(), "candidates": ref})
        for command in ("score", "validate"):
            proc = subprocess.run(softgrasp_argv(command, "in.yaml"), cwd=folder, env=env(),
                                  capture_output=True, text=True, timeout=120)
            assert proc.returncode == 2, proc.stderr
            assert proc.stderr.startswith("softgrasp: error: in.yaml: candidates"), proc.stderr
            assert "pickled" in proc.stderr and "np.savez" in proc.stderr
            assert proc.stdout == "" and len(proc.stderr.splitlines()) == 1
    assert not marker.exists()


def test_an_array_file_named_as_a_candidate_file_points_to_the_reference(folder):
    np.save(folder / "g.npy", poses())
    result = invoke("validate", "g.npy")
    assert result.exit_code == 2
    assert result.stderr.startswith("softgrasp: error: g.npy: an array file, not a candidate "
                                    "file: name it from a candidate file's 'candidates: {file:")


@pytest.mark.parametrize("name", ["missing.h5", "missing.npz"])
def test_a_missing_array_file_is_said_missing_not_an_array_file(folder, name):
    result = invoke("score", name)
    assert result.exit_code == 2
    assert result.stderr.strip() == f"softgrasp: error: {name}: file not found"


# --------------------------------------------------------------------------------------
# Memory: a bound, not a time


PEAK = textwrap.dedent("""
    import resource, subprocess, sys
    subprocess.run(sys.argv[1:], stdout=subprocess.DEVNULL, check=True)
    print(resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss)
""")


def peak_kib(*args, cwd) -> int:
    """ru_maxrss (KiB) of ``softgrasp ARGS`` run as a child."""
    proc = subprocess.run([sys.executable, "-c", PEAK, *softgrasp_argv(*args)], cwd=cwd,
                          env=env(), capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    return int(proc.stdout)


def test_200k_rows_validate_in_the_memory_of_ten(folder):
    rows = 200_000
    t = np.tile(poses()[0], (rows, 1, 1))
    np.save(folder / "big.npy", t)
    np.save(folder / "small.npy", t[:10])
    for name in ("big", "small"):
        write(folder / f"{name}.yaml", {**header(), "candidates": {"file": f"{name}.npy",
                                                                  "widths": 0.08}})
    small = peak_kib("validate", "small.yaml", cwd=folder)
    big = peak_kib("validate", "big.yaml", cwd=folder)
    # every row held (a Candidate, its pose and its record fields) costs about 1 KiB:
    # 200,000 rows would add some 200 MiB (measured 208 MiB); streamed they add a block's
    assert big - small < 40 * 1024, (big, small)


# --------------------------------------------------------------------------------------
# ACRONYM files, as the data set lays them out: ROOT/grasps/NAME.h5, ROOT/meshes/...

#: The bundled franka-panda's pads are 0.10365 m ahead of the hand's base along its
#: approach (+z): a top grasp (approach -z) with its pads 20 mm below the box's top face.
PADS_AHEAD = 0.10365
SCALE = 0.5  # the mesh file is twice the box scored (120 x 80 x 200 mm, in metres)


def franka_poses() -> np.ndarray:
    """Top grasps across the 60 mm sides of the box, turned about z, at three heights."""
    out = []
    for turn, below_top in ((0.0, 0.02), (0.15, 0.03), (-0.1, 0.025), (0.0, 0.06)):
        t = np.eye(4)
        t[:3, :3] = axis_angle([0, 0, 1], turn) @ TURN_X
        t[:3, 3] = [0.0, 0.0, 0.05 - below_top + PADS_AHEAD]
        out.append(t)
    return np.array(out)


LABELS = {"flex/object_in_gripper": np.array([1, 1, 0, 1], dtype=np.int64),
          "flex/object_motion_during_shaking": np.array([0.01, 0.25, np.nan, 0.5]),
          "object_in_gripper": np.array([True, False, True, True])}


def acronym_file(root: Path, name: str = "Box_abc123_0.5", friction: float = 1.0) -> Path:
    """An ACRONYM-format grasp file and its mesh below ``root``."""
    mesh = root / "meshes" / "Box" / "abc123.obj"
    mesh.parent.mkdir(parents=True, exist_ok=True)
    trimesh.creation.box([0.12, 0.08, 0.20]).export(mesh)
    path = root / "grasps" / f"{name}.h5"
    path.parent.mkdir(parents=True, exist_ok=True)
    with h5py.File(path, "w") as f:
        f["object/file"] = "meshes/Box/abc123.obj"
        f["object/scale"] = SCALE
        f["object/mass"] = 0.3
        f["object/com"] = np.zeros(3)
        f["object/friction"] = friction
        f["gripper/type"] = "panda"
        f["gripper/configuration"] = 0.04  # each finger 40 mm out: 80 mm open
        f["grasps/transforms"] = franka_poses()
        for label, values in LABELS.items():
            f[f"grasps/qualities/{label}"] = values
    return path


def the_yaml_it_stands_for(folder: Path, mu: float = 1.0) -> Path:
    """The candidate file of ``acronym_file``, written by hand."""
    return write(folder / "same.yaml", {
        "version": 1, "object": {"name": "Box_abc123_0.5", "mesh": str(folder / "meshes" / "Box" / "abc123.obj"),
                                 "scale": SCALE, "mass": 0.3, "center_of_mass": [0.0, 0.0, 0.0]},
        "gripper": "franka-panda", "contact": {"mu": mu},
        "candidates": [{"id": str(i), "pose": {"matrix": m.tolist()}, "width": 0.08}
                       for i, m in enumerate(franka_poses())]})


def test_an_acronym_file_scores_as_the_candidate_file_it_stands_for(folder):
    path = acronym_file(folder)
    rows = records(invoke("score", path, "--format", "jsonl"))
    same = records(invoke("score", the_yaml_it_stands_for(folder), "--format", "jsonl"))
    same_scores(rows, same)
    assert [r["status"] for r in rows][:3] == ["ok"] * 3
    # straight across the 60 mm sides: each rubber tip (17.5 x 18.5 mm) wholly on a face
    assert [f["contact_area"] for f in rows[0]["fingers"]] == pytest.approx([17.5e-3 * 18.5e-3] * 2,
                                                                          rel=1e-12)
    assert {r["object"] for r in rows} == {"Box_abc123_0.5"} and {r["source"] for r in rows} == {str(path)}
    # the labels, by their path below grasps/qualities/; NaN is no value
    assert [r["labels"] for r in rows] == [
        {"flex/object_in_gripper": v, "flex/object_motion_during_shaking": s, "object_in_gripper": b}
        for v, s, b in zip([1, 1, 0, 1], [0.01, 0.25, None, 0.5], [True, False, True, True])]
    assert all(r["labels"] is None for r in same)
    assert invoke("validate", path).stdout == f"{path}: 4 candidates, 0 invalid\n"


def test_acronym_labels_are_csv_columns(folder):
    path = acronym_file(folder)
    result = invoke("score", path, "--format", "csv")
    assert result.exit_code == 0, result.output
    rows = list(csv.DictReader(io.StringIO(result.stdout)))
    assert [r["label_flex_object_in_gripper"] for r in rows] == ["1", "1", "0", "1"]
    assert [float(r["label_flex_object_motion_during_shaking"] or "nan") for r in rows][:2] == [0.01, 0.25]
    assert rows[2]["label_flex_object_motion_during_shaking"] == ""
    assert [r["id"] for r in rows] == ["0", "1", "2", "3"]
    assert [r["object"] for r in rows] == ["Box_abc123_0.5"] * 4


def test_set_contact_mu_overrides_the_files_friction(folder):
    path = acronym_file(folder, friction=1.0)
    by_set = records(invoke("score", path, "--set", "contact.mu=0.5", "--format", "jsonl"))
    same_scores(by_set, records(invoke("score", the_yaml_it_stands_for(folder, mu=0.5),
                                       "--format", "jsonl")))
    as_is = records(invoke("score", path, "--format", "jsonl"))
    assert by_set[0]["q"] < as_is[0]["q"]


def test_a_moved_acronym_file_finds_its_mesh_with_mesh_root(folder):
    path = acronym_file(folder / "acronym")
    expected = records(invoke("score", path, "--format", "jsonl"))
    moved = folder / "elsewhere" / path.name
    moved.parent.mkdir()
    shutil.move(path, moved)
    for command in ("score", "validate"):
        result = invoke(command, moved)
        assert result.exit_code == 2
        assert "object/file: mesh not found" in result.stderr and "--mesh-root" in result.stderr
    rows = records(invoke("score", moved, "--mesh-root", folder / "acronym", "--format", "jsonl"))
    assert [{k: v for k, v in r.items() if k != "source"} for r in rows] == \
        [{k: v for k, v in r.items() if k != "source"} for r in expected]
    assert invoke("validate", moved, "--mesh-root", folder / "acronym").exit_code == 0


def test_a_glob_of_acronym_files_and_a_manifest_name_each_object(folder):
    acronym_file(folder / "acronym", "Box_abc123_0.5")
    acronym_file(folder / "acronym", "Box_abc123_0.25")
    rows = records(invoke("score", "acronym/grasps/*.h5", "--format", "jsonl"))
    assert [(r["object"], r["id"]) for r in rows] == [
        (n, str(i)) for n in ("Box_abc123_0.25", "Box_abc123_0.5") for i in range(4)]
    (folder / "all.yaml").write_text("manifest: [acronym/grasps/Box_abc123_0.5.h5]\n")
    listed = records(invoke("score", "all.yaml", "--format", "jsonl"))
    assert listed == rows[4:]
