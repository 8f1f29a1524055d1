"""Meshes a hostile user may give (issue 10): files that are not regular files, files that
are not the format their name says, meshes far from the origin and in the wrong units.

Expected values: the file's kind from ``os.stat`` (a named pipe, a device, a folder), the
STL layout (80-byte header, a triangle count, 50 bytes per triangle), and invariance of
q and of the mass properties under translation.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import trimesh
import yaml
from click.testing import CliRunner

from softgrasp_cli.cli.main import cli
from softgrasp_cli.contact.mesh import MeshError, implausible, load_mesh, prepare_mesh

ROOT = Path(__file__).resolve().parents[1]
BOTTLE_EXAMPLE = ROOT / "configs" / "examples" / "bottle.yaml"
BOTTLE = ROOT / "meshes" / "objects" / "ycb_021_bleach_cleanser.ply"


def score(*args, timeout=60) -> subprocess.CompletedProcess:
    """``softgrasp score ARGS`` in a subprocess, bounded in time: a hang is a failure."""
    return subprocess.run([sys.executable, "-m", "softgrasp_cli", "score", *map(str, args)],
                          capture_output=True, text=True, timeout=timeout)


def bottle_doc(mesh) -> dict:
    doc = yaml.safe_load(BOTTLE_EXAMPLE.read_text())
    doc["object"]["mesh"] = str(mesh)
    return doc


# --------------------------------------------------------------------------------------
# Item 7: a named pipe, a device or a folder is refused at once


@pytest.fixture
def fifo(tmp_path):
    path = tmp_path / "pipe.stl"
    os.mkfifo(path)
    return path


def test_named_pipe_is_refused_without_blocking(fifo):
    # nothing ever writes to the pipe: an open() for reading would wait for ever
    with pytest.raises(MeshError, match=r"pipe\.stl: is a named pipe, not a mesh file$"):
        load_mesh(fifo)


@pytest.mark.parametrize("path,kind", [("/dev/zero", "a character device"),
                                       ("/dev/null", "a character device")])
def test_device_is_refused_by_its_kind(path, kind):
    if not os.path.exists(path):
        pytest.skip(f"{path} is not on this system")
    with pytest.raises(MeshError, match=f"{path}: is {kind}, not a mesh file$"):
        load_mesh(path)


def test_folder_is_refused_as_a_folder(tmp_path):
    folder = tmp_path / "part.stl"
    folder.mkdir()
    with pytest.raises(MeshError, match=r"part\.stl: is a folder, not a mesh file$"):
        load_mesh(folder)


def test_score_refuses_a_named_pipe_mesh_at_once(fifo, tmp_path):
    config = tmp_path / "c.yaml"
    config.write_text(yaml.safe_dump(bottle_doc(fifo)))
    done = score(config, timeout=60)
    assert done.returncode == 2, done.stderr
    assert "is a named pipe, not a mesh file" in done.stderr
    assert done.stdout == ""


def test_score_refuses_dev_zero_as_a_device(tmp_path):
    config = tmp_path / "c.yaml"
    config.write_text(yaml.safe_dump(bottle_doc("/dev/zero")))
    done = score(config, timeout=60)
    assert done.returncode == 2, done.stderr
    assert "is a character device, not a mesh file" in done.stderr
    assert "not found" not in done.stderr


# --------------------------------------------------------------------------------------
# Item 17: what is wrong with a file that is not the format its name says


def box_stl() -> bytes:
    return trimesh.creation.box().export(file_type="stl")


def test_obj_text_named_stl_is_said_not_an_stl(tmp_path):
    path = tmp_path / "part.stl"
    path.write_text("".join(f"v {i} 0 {i % 2}\n" for i in range(40)) + "f 1 2 3\n")
    with pytest.raises(MeshError) as excinfo:
        load_mesh(path)
    assert "not an STL file: text, but not an ASCII STL" in excinfo.value.why
    assert "empty" not in excinfo.value.why


@pytest.mark.parametrize("cut", [1, 20, 49])
def test_truncated_binary_stl_names_the_size_its_count_implies(tmp_path, cut):
    data = box_stl()
    count = int.from_bytes(data[80:84], "little")
    assert len(data) == 84 + 50 * count  # the layout the message relies on
    path = tmp_path / "cut.stl"
    path.write_bytes(data[:-cut])
    with pytest.raises(MeshError) as excinfo:
        load_mesh(path)
    why = excinfo.value.why
    assert f"a binary STL of {count} triangles would be {len(data)} bytes, not {len(data) - cut}" in why
    assert "charset" not in why and "module" not in why


def test_random_bytes_as_stl_or_xyz_say_the_format_not_a_missing_module(tmp_path):
    noise = bytes((i * 167 + 13) % 256 for i in range(2000))
    stl, xyz = tmp_path / "noise.stl", tmp_path / "noise.xyz"
    stl.write_bytes(noise)
    xyz.write_bytes(noise)
    with pytest.raises(MeshError) as excinfo:
        load_mesh(stl)
    assert "not an STL file: binary" in excinfo.value.why
    with pytest.raises(MeshError) as excinfo:
        load_mesh(xyz)
    assert "not a valid XYZ file: its bytes are not text" in excinfo.value.why
    assert "charset" not in excinfo.value.why


def test_truncated_ascii_stl_is_said_truncated_not_empty(tmp_path):
    text = trimesh.creation.box().export(file_type="stl_ascii")
    path = tmp_path / "half.stl"
    path.write_text(text[: len(text) // 2])
    with pytest.raises(MeshError, match=r"half\.stl: cannot read mesh: an ASCII STL with no complete"):
        load_mesh(path)


def test_binary_stl_whose_header_begins_solid_still_loads(tmp_path):
    data = box_stl()
    path = tmp_path / "solid_header.stl"
    path.write_bytes(b"solid " + data[6:])  # some exporters write this header
    assert load_mesh(path).faces.shape == (12, 3)


# --------------------------------------------------------------------------------------
# Item 10: a mesh far from the origin has the mass properties and the q of the same mesh
# at the origin (translation invariance)

FAR = np.array([1000.0, -500.0, 250.0])  # about 1.1 km


@pytest.fixture(scope="module")
def bottle():
    return trimesh.load(BOTTLE, process=False)


@pytest.mark.parametrize("scale", [1.0, 10.0])
def test_mass_properties_do_not_depend_on_where_the_mesh_lies(bottle, scale):
    near = prepare_mesh(bottle)
    far = prepare_mesh(trimesh.Trimesh(bottle.vertices + scale * FAR, bottle.faces, process=False))
    assert far.watertight and near.watertight
    assert far.volume == pytest.approx(near.volume, rel=1e-9)
    # about the origin, the 1 km mesh's centre of mass was 4 cm off
    np.testing.assert_allclose(far.center_of_mass - scale * FAR, near.center_of_mass, rtol=0, atol=1e-9)


def _bottle_q(tmp_path, bottle, shift) -> list:
    """q of two of the bottle example's candidates, mesh and contacts moved by ``shift``."""
    name = "far" if np.any(shift) else "near"
    mesh = tmp_path / f"{name}.obj"
    moved = trimesh.Trimesh(bottle.vertices + shift, bottle.faces, process=False)
    # 17 digits: the moved float64 vertices exactly (a PLY's float32 would round them)
    mesh.write_text(trimesh.exchange.obj.export_obj(moved, digits=17, include_normals=False))
    doc = bottle_doc(mesh)
    doc["candidates"] = [c for c in doc["candidates"] if c["id"] in ("mid-y", "mid-x")]
    for candidate in doc["candidates"]:
        for contact in candidate["contacts"]:
            contact["point"] = (np.asarray(contact["point"]) + shift).tolist()
    config = tmp_path / f"{name}.yaml"
    config.write_text(yaml.safe_dump(doc))
    result = CliRunner().invoke(cli, ["score", str(config), "--format", "jsonl"])
    assert result.exit_code == 0, result.output
    records = [json.loads(line) for line in result.stdout.splitlines()]
    assert [r["status"] for r in records] == ["ok", "ok"]
    return [r["q"] for r in records]


def test_q_of_a_mesh_1_km_away_is_the_q_at_the_origin(tmp_path, bottle):
    near = _bottle_q(tmp_path, bottle, np.zeros(3))
    far = _bottle_q(tmp_path, bottle, FAR)
    assert near[0] == pytest.approx(10.09, abs=0.01)  # the example's value (mid-y)
    np.testing.assert_allclose(far, near, rtol=1e-9)


# --------------------------------------------------------------------------------------
# Item 18: an object of implausible size or density is warned about, naming the unit


def cube(side) -> trimesh.Trimesh:
    return trimesh.creation.box(extents=[side, side, side])


def test_a_plausible_object_has_no_warning():
    # 10 cm cube of 1 kg: 1000 kg/m^3, 0.173 m across
    assert implausible(prepare_mesh(cube(0.1)), 1.0) == ()


def test_a_mesh_in_mm_read_as_m_is_warned_for_size_and_density():
    # a 10 cm cube in mm read as metres: 100 m across, 1 kg in 1e6 m^3
    warnings = implausible(prepare_mesh(cube(100.0)), 1.0)
    assert len(warnings) == 2
    size, density = warnings
    assert "173 m across" in size and "in mm or cm but read as m" in size
    assert "1e-06 kg/m^3" in density and "lighter than any solid" in density


def test_a_mesh_in_m_read_as_mm_is_warned_as_small():
    # 2 mm across: the 10 cm cube's 1000-fold shrink plus a bit
    (size, density) = implausible(prepare_mesh(cube(0.1 / 1000 * 11.5)), 1.0)
    assert "small for a grasped object" in size and "in m but read as mm or cm" in size
    assert "denser than any solid" in density


def test_a_mass_in_grams_is_warned_as_too_dense():
    (density,) = implausible(prepare_mesh(cube(0.1)), 500.0)  # 500 g given as kg
    assert "5e+05 kg/m^3" in density and "mass in g but read as kg" in density


def test_density_is_not_judged_for_an_open_mesh():
    box = cube(0.1)
    open_box = trimesh.Trimesh(box.vertices, box.faces[:-2], process=False)
    assert implausible(prepare_mesh(open_box), 500.0) == ()


def test_the_record_carries_the_density_warning(tmp_path):
    doc = bottle_doc((BOTTLE_EXAMPLE.parent / "../../meshes/objects/ycb_021_bleach_cleanser.ply").resolve())
    doc["candidates"] = doc["candidates"][:1]
    doc["object"]["mass"] = 500.0  # the bottle's 500 g given as kg
    config = tmp_path / "grams.yaml"
    config.write_text(yaml.safe_dump(doc))
    result = CliRunner().invoke(cli, ["score", str(config), "--format", "jsonl"])
    assert result.exit_code == 0, result.output
    (record,) = [json.loads(line) for line in result.stdout.splitlines()]
    volume = load_mesh(BOTTLE).volume
    assert any(f"{500.0 / volume:.3g} kg/m^3" in w and "mass in g" in w for w in record["warnings"])
