"""``softgrasp_cli.score_grasps``: arrays in, the CLI's records out."""

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import trimesh
from scipy.spatial.transform import Rotation

import softgrasp_cli
from softgrasp_cli.errors import InputError
from softgrasp_cli.output.writers import record_to_dict

SOFTGRASP = [sys.executable, "-m", "softgrasp_cli"]


def box_grasps(n: int, seed: int = 1) -> np.ndarray:
    """Franka-frame poses from above a 60 x 80 x 100 mm box: some hold, some collide."""
    rng = np.random.default_rng(seed)
    out = np.tile(np.eye(4), (n, 1, 1))
    out[:, :3, :3] = (Rotation.from_euler("z", rng.uniform(-0.3, 0.3, (n, 1))).as_matrix()
                      @ Rotation.from_euler("x", 180, degrees=True).as_matrix())
    out[:, :3, 3] = np.column_stack([rng.uniform(-0.005, 0.005, (n, 2)),
                                     0.13 - rng.uniform(0.0, 0.03, n)])
    return out


@pytest.fixture(scope="module")
def scene(tmp_path_factory):
    """A box written losslessly, its grasps as an array file, and the CLI's records of them."""
    folder = tmp_path_factory.mktemp("api")
    trimesh.creation.box((0.06, 0.08, 0.1)).export(folder / "box.obj", digits=17)
    grasps = box_grasps(8)
    np.savez(folder / "grasps.npz", transforms=grasps)
    (folder / "c.yaml").write_text(
        "version: 1\nobject: {mesh: box.obj, mass: 0.3}\ngripper: franka-panda\n"
        "contact: {mu: 0.6}\ncandidates: {file: grasps.npz, transforms: transforms, widths: 0.08}\n")
    run = subprocess.run([*SOFTGRASP, "score", "c.yaml", "--format", "jsonl", "-q"], cwd=folder,
                         capture_output=True, text=True, check=True)
    records = [json.loads(line) for line in run.stdout.splitlines()]
    return folder, grasps, records


def plain(records, drop=("source",)) -> list:
    out = [record_to_dict(r) if not isinstance(r, dict) else dict(r) for r in records]
    for r in out:
        for key in drop:
            r.pop(key)
    return out


def test_a_path_gives_the_cli_records(scene):
    folder, grasps, cli = scene
    records = softgrasp_cli.score_grasps(folder / "box.obj", grasps, 0.08, gripper="franka-panda",
                                         mass=0.3, contact={"mu": 0.6})
    statuses = {r.status.value for r in records}
    assert {"ok", "collision"} <= statuses  # both kinds of grasp are compared
    assert plain(records) == plain(cli)
    assert {r.source for r in records} == {"score_grasps"}


@pytest.mark.parametrize("form", ["trimesh", "arrays"])
def test_a_mesh_in_memory_gives_the_cli_records(scene, form):
    folder, grasps, cli = scene
    loaded = trimesh.load(folder / "box.obj", process=False)
    mesh = loaded if form == "trimesh" else (loaded.vertices.copy(), loaded.faces.copy())
    records = softgrasp_cli.score_grasps(mesh, grasps, np.full(len(grasps), 0.08),
                                         gripper="franka-panda", mass=0.3, contact={"mu": 0.6})
    assert plain(records, ("source", "object")) == plain(cli, ("source", "object"))


def test_workers_ids_and_the_default_width(scene):
    folder, grasps, cli = scene
    ids = [f"g{k}" for k in range(len(grasps))]
    # franka-panda's default width is its widest opening, 0.08 m, as the file gave
    records = softgrasp_cli.score_grasps(str(folder / "box.obj"), grasps, gripper="franka-panda",
                                         mass=0.3, contact={"mu": 0.6}, ids=ids, workers=2)
    assert [r.id for r in records] == ids
    assert plain(records, ("source", "id")) == plain(cli, ("source", "id"))


def test_a_bad_row_is_an_error_record_and_the_others_go_on(scene):
    folder, grasps, cli = scene
    bent = grasps.copy()
    bent[2, :3, :3] *= 1.1  # not a rotation: beyond the projection tolerance
    records = softgrasp_cli.score_grasps(folder / "box.obj", bent, 0.08, gripper="franka-panda",
                                         mass=0.3, contact={"mu": 0.6})
    assert records[2].status.value == "error" and "transforms[2]" in records[2].error
    assert plain(records[:2] + records[3:]) == plain(cli[:2] + cli[3:])


@pytest.mark.parametrize("change, field", [
    ({"transforms": np.eye(4)}, "transforms"),
    ({"widths": [0.08, 0.08]}, "widths"),
    ({"widths": -0.01}, "widths"),
    ({"mass": -1.0}, "mass"),
    ({"center_of_mass": [0.0, 0.0]}, "center_of_mass"),
    ({"gripper": "franka-pand"}, "gripper"),
    ({"contact": {"mu": 100.0}}, "contact.mu"),
    ({"gravity": 0.0}, "gravity"),
    ({"mesh": "missing.stl"}, "mesh"),
    ({"mesh": (np.zeros((3, 2)), np.zeros((1, 3), int))}, "mesh"),
    ({"ids": [1, 1, 2, 3, 4, 5, 6]}, "ids"),
])
def test_a_bad_argument_is_named(scene, change, field):
    folder, grasps, _ = scene
    args = dict(mesh=folder / "box.obj", transforms=grasps, widths=0.08, gripper="franka-panda",
                mass=0.3)
    args.update(change)
    with pytest.raises(InputError) as excinfo:
        softgrasp_cli.score_grasps(args.pop("mesh"), args.pop("transforms"), args.pop("widths"),
                                   **args)
    assert excinfo.value.field is not None and excinfo.value.field.startswith(field.split(".")[0])
    assert field in str(excinfo.value)
