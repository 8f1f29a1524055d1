"""Many objects in one run: several files, globs and manifests (``input.manifest``), the
``object`` and ``source`` of every record, and ``object.scale`` (docs/input.md, "Many
objects", "`object`").

Each expected value comes from another run of the same candidates: a manifest or a glob
gives the records of its files named one by one; a mesh in mm with scale 0.5 the records of
the mesh pre-scaled in metres; two opposed pads on a box the closed form of test_cli.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import trimesh
import yaml
from click.testing import CliRunner

from softgrasp_cli.cli.main import cli
from test_cli import pair, q_symmetric


def invoke(*args, input=None):
    return CliRunner().invoke(cli, [str(a) for a in args], input=input)


def records(result) -> list:
    assert result.exit_code == 0, result.output
    return [json.loads(line) for line in result.stdout.splitlines()]


def candidate_file(path: Path, mesh: str, ids=("sym", "high"), **object_fields) -> Path:
    """Two-pad grasps at heights 0 and 0.03 m on a box of ``mesh`` (relative to ``path``)."""
    heights = {"sym": 0.0, "high": 0.03, "low": -0.02}
    doc = {"version": 1, "object": {"mesh": mesh, "mass": 0.3, **object_fields},
           "gripper": {"pad": {"rectangle": [0.02, 0.02]}},
           "candidates": [{"id": i, "contacts": pair(heights[i])} for i in ids]}
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    return path


@pytest.fixture
def objects(tmp_path, monkeypatch):
    """``objects/mug.yaml`` and ``objects/bottle.yaml`` on two boxes, the same ids; the
    working directory is ``tmp_path``."""
    meshes = tmp_path / "objects" / "meshes"
    meshes.mkdir(parents=True)
    trimesh.creation.box([0.06, 0.04, 0.10]).export(meshes / "mug.stl")
    trimesh.creation.box([0.06, 0.05, 0.12]).export(meshes / "bottle.stl")
    candidate_file(tmp_path / "objects" / "mug.yaml", "meshes/mug.stl")
    candidate_file(tmp_path / "objects" / "bottle.yaml", "meshes/bottle.stl")
    monkeypatch.chdir(tmp_path)
    return tmp_path


def by_key(rows) -> dict:
    return {(r["object"], r["id"]): r for r in rows}


def test_records_name_their_object_and_source(objects):
    rows = records(invoke("score", "objects/mug.yaml", "objects/bottle.yaml", "--format", "jsonl"))
    assert [(r["object"], r["source"], r["id"]) for r in rows] == [
        ("mug", "objects/mug.yaml", "sym"), ("mug", "objects/mug.yaml", "high"),
        ("bottle", "objects/bottle.yaml", "sym"), ("bottle", "objects/bottle.yaml", "high")]
    # the same ids on two objects, told apart by object; the pads are 0.08 m apart on
    # both boxes, symmetric about their centres of mass
    assert len(by_key(rows)) == 4
    assert by_key(rows)[("mug", "sym")]["q"] == pytest.approx(q_symmetric(0.8), rel=1e-6)
    assert by_key(rows)[("bottle", "sym")]["q"] == pytest.approx(q_symmetric(0.8), rel=1e-6)


def test_a_manifest_stands_for_the_files_it_lists(objects):
    (objects / "objects" / "all.yaml").write_text("manifest: [mug.yaml, bottle.yaml]\n")
    listed = records(invoke("score", "objects/all.yaml", "--format", "jsonl"))
    named = records(invoke("score", "objects/mug.yaml", "objects/bottle.yaml", "--format", "jsonl"))
    assert listed == named
    # the entries are joined to the manifest's folder as it was typed
    assert {r["source"] for r in listed} == {"objects/mug.yaml", "objects/bottle.yaml"}
    absolute = records(invoke("score", objects / "objects" / "all.yaml", "--format", "jsonl"))
    assert {r["source"] for r in absolute} == {str(objects / "objects" / "mug.yaml"),
                                               str(objects / "objects" / "bottle.yaml")}


def test_a_json_manifest_of_manifests_and_globs(objects):
    (objects / "objects" / "inner.json").write_text(json.dumps({"manifest": ["b*.yaml"]}))
    (objects / "top.yaml").write_text("manifest: [objects/mug.yaml, objects/inner.json]\n")
    rows = records(invoke("score", "top.yaml", "--format", "jsonl"))
    assert [(r["source"], r["id"]) for r in rows] == [
        ("objects/mug.yaml", "sym"), ("objects/mug.yaml", "high"),
        ("objects/bottle.yaml", "sym"), ("objects/bottle.yaml", "high")]


def test_a_glob_is_expanded_sorted(objects):
    rows = records(invoke("score", "objects/*.yaml", "--format", "jsonl"))
    named = records(invoke("score", "objects/bottle.yaml", "objects/mug.yaml", "--format", "jsonl"))
    assert rows == named  # bottle before mug: sorted by path
    deep = records(invoke("score", "**/m*.yaml", "--format", "jsonl"))
    assert [r["source"] for r in deep] == ["objects/mug.yaml"] * 2


def test_a_glob_matching_nothing_exits_2_naming_it(objects):
    for command in ("score", "validate"):
        result = invoke(command, "objects/*.yml")
        assert result.exit_code == 2
        assert result.stderr == "softgrasp: error: objects/*.yml: no file matches the pattern\n"
    (objects / "m.yaml").write_text("manifest: [objects/mug.yaml, 'nothing/*.yaml']\n")
    result = invoke("score", "m.yaml")
    assert result.exit_code == 2
    assert "nothing/*.yaml: no file matches the pattern (in m.yaml, manifest[1])" in result.stderr


@pytest.mark.parametrize("text, message", [
    ("manifest: []\n", "m.yaml: manifest: expected a non-empty list of files or glob patterns"),
    ("manifest: objects/mug.yaml\n", "m.yaml: manifest: expected a non-empty list"),
    ("manifest: [objects/mug.yaml, 3]\n",
     "m.yaml: manifest[1]: must be a file path or a glob pattern, got 3 (int)"),
    ("manifest: ['-']\n", "m.yaml: manifest[0]: standard input cannot be listed"),
    ("manifest: [objects/mug.yaml]\nversion: 1\n",
     "m.yaml: a manifest holds the one key 'manifest'; got also 'version'"),
    ("manifest: [objects/missing.yaml]\n",
     "objects/missing.yaml: file not found (listed by m.yaml, manifest[0])"),
])
def test_bad_manifests_exit_2_naming_the_entry(objects, text, message):
    (objects / "m.yaml").write_text(text)
    for command in ("score", "validate"):
        result = invoke(command, "m.yaml")
        assert result.exit_code == 2, result.output
        assert result.stderr.startswith(f"softgrasp: error: {message}"), result.stderr


def test_manifests_in_a_cycle_are_refused(objects):
    (objects / "a.yaml").write_text("manifest: [objects/mug.yaml, b.yaml]\n")
    (objects / "b.yaml").write_text("manifest: [a.yaml]\n")
    result = invoke("score", "a.yaml")
    assert result.exit_code == 2
    assert "a.yaml: manifest: manifests list each other in a cycle: " in result.stderr
    assert result.stdout == ""  # nothing written before the whole run is read
    (objects / "self.yaml").write_text("manifest: [self.yaml]\n")
    assert "cycle" in invoke("validate", "self.yaml").stderr


def test_a_manifest_on_stdin_lists_files_from_the_working_directory(objects):
    rows = records(invoke("score", "-", "--format", "jsonl",
                          input="manifest: [objects/mug.yaml]\n"))
    assert [r["source"] for r in rows] == ["objects/mug.yaml"] * 2
    doc = (objects / "objects" / "mug.yaml").read_text().replace("meshes/", "objects/meshes/")
    rows = records(invoke("score", "-", "--format", "jsonl", input=doc))
    assert [(r["object"], r["source"]) for r in rows] == [("mug", "<stdin>")] * 2


def test_validate_reads_a_manifest_file_by_file(objects):
    (objects / "all.yaml").write_text("manifest: [objects/*.yaml]\n")
    result = invoke("validate", "all.yaml")
    assert result.exit_code == 0, result.output
    assert result.stdout == ("objects/bottle.yaml: 2 candidates, 0 invalid\n"
                             "objects/mug.yaml: 2 candidates, 0 invalid\n")


def test_error_records_carry_object_and_source(objects):
    path = candidate_file(objects / "objects" / "bad.yaml", "meshes/mug.stl", name="cup")
    doc = yaml.safe_load(path.read_text())
    doc["candidates"][1]["contacts"][0]["normal"] = [0, 0, 0]
    path.write_text(yaml.safe_dump(doc))
    rows = records(invoke("score", "objects/bad.yaml", "--format", "jsonl"))
    assert [(r["object"], r["source"], r["status"]) for r in rows] == [
        ("cup", "objects/bad.yaml", "ok"), ("cup", "objects/bad.yaml", "error")]
    assert "candidates[1].contacts[0].normal" in rows[1]["error"]


def test_two_files_of_one_object_with_shared_ids_are_scored_with_a_warning(objects):
    candidate_file(objects / "objects" / "mug2.yaml", "meshes/mug.stl", ids=("low", "sym"))
    result = invoke("score", "objects/mug.yaml", "objects/mug2.yaml", "--format", "jsonl")
    rows = records(result)
    assert [(r["source"], r["id"], r["status"]) for r in rows] == [
        ("objects/mug.yaml", "sym", "ok"), ("objects/mug.yaml", "high", "ok"),
        ("objects/mug2.yaml", "low", "ok"), ("objects/mug2.yaml", "sym", "ok")]
    assert rows[3]["q"] == rows[0]["q"]
    assert ("objects/mug2.yaml: 1 candidate ids of object 'mug' also in an earlier file "
            "(e.g. 'sym', first in objects/mug.yaml)") in result.stderr
    # another object.name keeps (object, id) a key, and silences it
    candidate_file(objects / "objects" / "mug2.yaml", "meshes/mug.stl", ids=("low", "sym"),
                   name="mug-planner-b")
    result = invoke("score", "objects/mug.yaml", "objects/mug2.yaml", "--format", "jsonl")
    assert len(by_key(records(result))) == 4 and "earlier file" not in result.stderr


def test_object_name_defaults_to_the_mesh_stem_and_may_be_set(objects):
    candidate_file(objects / "objects" / "named.yaml", "meshes/mug.stl", name="mug 1/2")
    rows = records(invoke("score", "objects/named.yaml", "objects/mug.yaml", "--format", "jsonl"))
    assert [r["object"] for r in rows] == ["mug 1/2"] * 2 + ["mug"] * 2
    (objects / "bad.yaml").write_text((objects / "objects" / "named.yaml").read_text()
                                      .replace("name: mug 1/2", "name: ''"))
    result = invoke("validate", "bad.yaml")
    assert result.exit_code == 2
    assert result.stderr == ("softgrasp: error: bad.yaml: object.name: must be a non-empty "
                             "string, got '' (str)\n")


# --------------------------------------------------------------------------------------
# object.scale


def test_a_mesh_in_mm_with_scale_equals_the_mesh_pre_scaled(tmp_path):
    box = trimesh.creation.box([120.0, 80.0, 200.0])  # mm: a 60 x 40 x 100 mm box at 0.5
    write_obj(tmp_path / "big_mm.obj", box.vertices, box.faces)
    write_obj(tmp_path / "small_m.obj", box.vertices * 0.5 * 0.001, box.faces)
    # pads off the centre of mass, tilted: every part of the record depends on the size
    cands = [{"id": "sym", "contacts": pair(0.0)}, {"id": "high", "contacts": pair(0.03)},
             {"id": "tilt", "contacts": [
                 {"point": [-0.04, 0.005, 0.01], "normal": [1.0, 0.0, 0.0]},
                 {"point": [0.04, -0.005, 0.012], "normal": [-1.0, 0.0, 0.0]}]}]
    common = {"version": 1, "gripper": {"pad": {"rectangle": [0.02, 0.02]}},
              "contact": {"stiffness": 2.0e7}, "candidates": cands}
    scaled = dict(common, object={"name": "box", "mesh": "big_mm.obj", "units": "mm",
                                  "scale": 0.5, "mass": 0.3})
    plain = dict(common, object={"name": "box", "mesh": "small_m.obj", "mass": 0.3})
    (tmp_path / "scaled.yaml").write_text(yaml.safe_dump(scaled))
    (tmp_path / "plain.yaml").write_text(yaml.safe_dump(plain))
    a = records(invoke("score", tmp_path / "scaled.yaml", "--format", "jsonl"))
    b = records(invoke("score", tmp_path / "plain.yaml", "--format", "jsonl"))
    assert [r["status"] for r in a] == ["ok"] * 3
    for x, y in zip(a, b):
        for key in ("q", "q_lower", "q_upper", "margin"):
            assert x[key] == pytest.approx(y[key], rel=1e-9, abs=1e-12), key
        for fx, fy in zip(x["fingers"], y["fingers"]):
            for key in ("contact_area", "force", "e_n", "depth"):
                assert fx[key] == pytest.approx(fy[key], rel=1e-9, abs=1e-15), key
            np.testing.assert_allclose(fx["cop"], fy["cop"], rtol=1e-9, atol=1e-12)
    # 40 x 100 mm faces fully under the 20 x 20 mm pads: the area is the pad's
    assert a[0]["fingers"][0]["contact_area"] == pytest.approx(4e-4, rel=1e-9)


def write_obj(path: Path, vertices, faces) -> None:
    """An OBJ file with every digit of float64 vertices (STL and PLY store float32)."""
    lines = [f"v {x!r} {y!r} {z!r}" for x, y, z in np.asarray(vertices, float).tolist()]
    lines += [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in np.asarray(faces).tolist()]
    path.write_text("\n".join(lines) + "\n")


@pytest.mark.parametrize("scale, message", [
    ("0", "must be > 0, got 0"), ("-1", "must be > 0, got -1"),
    ("1e7", "must be from 1e-06 to 1e+06, got 1e+07"), ("'2'", "must be a number, got '2'")])
def test_a_bad_scale_is_a_fault_of_the_file(tmp_path, scale, message):
    trimesh.creation.box([0.06, 0.04, 0.10]).export(tmp_path / "box.stl")
    path = candidate_file(tmp_path / "in.yaml", "box.stl")
    path.write_text(path.read_text().replace("mass: 0.3", f"mass: 0.3\n  scale: {scale}"))
    result = invoke("validate", path)
    assert result.exit_code == 2
    assert f"object.scale: {message}" in result.stderr
