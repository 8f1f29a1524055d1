"""ACRONYM grasp files read as they are (docs/input.md, "ACRONYM files"): files made here
with h5py in the data set's layout (NVlabs' ``acronym_tools.load_grasps`` and
``load_mesh``: ``grasps/transforms``, ``grasps/qualities/flex/object_in_gripper``,
``object/file`` below the data set root, ``gripper/configuration``)."""

from __future__ import annotations

import itertools
import shutil
from pathlib import Path

import h5py
import numpy as np
import pytest
import trimesh

from softgrasp_cli.errors import InputError
from softgrasp_cli.input.acronym import is_acronym, read_acronym
from softgrasp_cli.input.schema import Candidate

from test_arrays import open_files, poses

MESH = "meshes/Box/8d2ea6b3.obj"
N = 6
#: A new file name for each file written (a file read stays open in its reader).
_VERSIONS = itertools.count()


def write(root: Path, **change) -> Path:
    """``root/grasps/Box_8d2ea6b3_0.5_<n>.h5`` and its mesh ``root/meshes/Box/8d2ea6b3.obj``;
    ``change`` replaces (or, as None, removes) datasets."""
    mesh = root / MESH
    mesh.parent.mkdir(parents=True, exist_ok=True)
    if not mesh.exists():
        trimesh.creation.box((0.06, 0.06, 0.06)).export(mesh)
    data = {
        "object/file": np.bytes_(MESH),       # fixed-length bytes, as the data set stores it
        "object/scale": 0.5,
        "object/mass": 0.125,
        "object/com": np.array([0.001, -0.002, 0.003]),
        "object/friction": 0.9,
        "object/density": 150.0,
        "gripper/type": np.bytes_("panda"),
        "gripper/configuration": 0.04,
        "grasps/transforms": poses(N),
        "grasps/qualities/flex/object_in_gripper": np.array([1, 0, 1, 1, 0, 1]),
        "grasps/qualities/flex/object_motion_during_shaking_linear": np.linspace(0, 0.5, N),
        "grasps/qualities/flex/stable": np.array([True, False, True, False, True, True]),
    }
    data.update(change)
    path = root / "grasps" / f"Box_8d2ea6b3_0.5_{next(_VERSIONS)}.h5"
    path.parent.mkdir(parents=True, exist_ok=True)
    with h5py.File(path, "w") as f:
        for key, value in data.items():
            if value is not None:
                f[key] = value
    return path


def fault(path, *args, **kwargs) -> InputError:
    with pytest.raises(InputError) as info:
        read_acronym(path, *args, **kwargs)
    assert info.value.file == str(path) and info.value.candidate is None
    return info.value


def test_the_object_gripper_and_friction(tmp_path):
    path = write(tmp_path)
    got = read_acronym(path)
    assert got.object == {"name": path.stem, "mesh": str((tmp_path / MESH).resolve()),
                          "scale": 0.5, "mass": 0.125,
                          "center_of_mass": [0.001, -0.002, 0.003]}
    assert got.mu == 0.9 and got.gripper == "franka-panda"
    assert got.path == path


def test_the_grasps_their_ids_and_widths(tmp_path):
    t = poses(N)
    got = read_acronym(write(tmp_path))
    items = list(got.candidates)
    assert [c.id for c in items] == [str(k) for k in range(N)]
    assert all(isinstance(c, Candidate) for c in items)
    assert max(np.abs(c.pose - p).max() for c, p in zip(items, t)) < 4e-15
    assert {c.width for c in items} == {0.08}                      # twice the joint value
    per_grasp = np.linspace(0.01, 0.04, N)
    got = read_acronym(write(tmp_path, **{"gripper/configuration": per_grasp}))
    assert [c.width for c in got.candidates] == (2 * per_grasp).tolist()
    got = read_acronym(write(tmp_path, **{"gripper/configuration": np.array([0.03])}))
    assert {c.width for c in got.candidates} == {0.06}
    got = read_acronym(write(tmp_path, **{"gripper/configuration": None}))
    assert {c.width for c in got.candidates} == {None}             # the gripper's default


def test_the_labels_of_every_grasp(tmp_path):
    got = read_acronym(write(tmp_path))
    assert got.labels == ("flex/object_in_gripper", "flex/object_motion_during_shaking_linear",
                          "flex/stable")
    shaking = np.linspace(0, 0.5, N)
    for k in range(N):
        labels = got.candidates.labels(k)
        assert labels == {"flex/object_in_gripper": [1, 0, 1, 1, 0, 1][k],
                          "flex/object_motion_during_shaking_linear": shaking[k],
                          "flex/stable": [True, False, True, False, True, True][k]}
        assert type(labels["flex/object_in_gripper"]) is int
        assert type(labels["flex/object_motion_during_shaking_linear"]) is float
        assert type(labels["flex/stable"]) is bool
    nan = read_acronym(write(tmp_path, **{"grasps/qualities/flex/object_motion_during_"
                                          "shaking_linear": np.full(N, np.nan)}))
    assert nan.candidates.labels(0)["flex/object_motion_during_shaking_linear"] is None
    bare = read_acronym(write(tmp_path, **{k: None for k in (
        "grasps/qualities/flex/object_in_gripper",
        "grasps/qualities/flex/object_motion_during_shaking_linear",
        "grasps/qualities/flex/stable")}))
    assert bare.labels == () and bare.candidates.labels(0) is None


def test_the_mesh_is_found_below_the_root_or_the_mesh_root(tmp_path):
    path = write(tmp_path / "acronym")
    moved = tmp_path / "elsewhere" / path.name
    moved.parent.mkdir()
    shutil.copy(path, moved)
    e = fault(moved)
    assert e.field == "object/file"
    assert str(tmp_path / MESH) in e.message and "--mesh-root" in e.message
    got = read_acronym(moved, mesh_root=tmp_path / "acronym")
    assert got.object["mesh"] == str((tmp_path / "acronym" / MESH).resolve())
    e = fault(moved, mesh_root=tmp_path / "nowhere")
    assert str(tmp_path / "nowhere" / MESH) in e.message and "--mesh-root" in e.message


def test_faults_name_the_dataset(tmp_path):
    for change, field, words in [
        ({"gripper/type": np.bytes_("robotiq_2f85")}, "gripper/type",
         "no gripper for type 'robotiq_2f85'; the types softgrasp knows: panda"),
        ({"object/mass": None}, "object/mass", "missing dataset object/mass"),
        ({"object/mass": np.nan}, "object/mass", "finite"),
        ({"object/com": np.zeros(2)}, "object/com", "3 numbers"),
        ({"grasps/transforms": np.zeros((N, 3, 4))}, "grasps/transforms", "shape (N, 4, 4)"),
        ({"gripper/configuration": np.ones(N + 1)}, "gripper/configuration", f"({N},)"),
        ({"gripper/configuration": -0.01}, "gripper/configuration", "> 0"),
        ({"grasps/qualities/flex/object_in_gripper": np.ones(N - 1)},
         "grasps/qualities/flex/object_in_gripper", f"({N},)"),
        ({"object/file": np.bytes_("")}, "object/file", "non-empty"),
    ]:
        e = fault(write(tmp_path, **change))
        assert e.field == field and words in e.message, (change, e)


def test_a_bad_grasp_is_an_error_of_its_row(tmp_path):
    t = poses(N)
    t[2, :3, :3] *= 1.01
    items = list(read_acronym(write(tmp_path, **{"grasps/transforms": t})).candidates)
    e = items[2]
    assert isinstance(e, InputError) and (e.candidate, e.field) == ("2", "grasps/transforms[2]")
    assert "orthonormal" in e.message
    assert sum(isinstance(c, Candidate) for c in items) == N - 1


def test_an_acronym_file_is_recognised(tmp_path):
    path = write(tmp_path)
    assert is_acronym(path)
    with h5py.File(tmp_path / "other.h5", "w") as f:
        f["grasps/transforms"] = poses(2)
    assert not is_acronym(tmp_path / "other.h5")           # no object/file
    renamed = tmp_path / "grasps.bin"
    shutil.copy(path, renamed)
    assert not is_acronym(renamed)
    (tmp_path / "text.h5").write_text("version: 1\n")
    assert not is_acronym(tmp_path / "text.h5") and not is_acronym(tmp_path / "missing.h5")
    e = fault(tmp_path / "text.h5")
    assert "not an HDF5 file" in e.message


def test_the_file_is_closed_until_its_grasps_are_read(tmp_path):
    path = str(write(tmp_path).resolve())
    assert is_acronym(path) and path not in open_files()
    got = read_acronym(path)
    assert path not in open_files()
    got.candidates.labels(3)
    assert path in open_files()
    assert len(list(got.candidates)) == N and path not in open_files()
