"""``score --patches``: each finger's faces integrate back to its record; on a box the faces'
areas are the pad's footprint clipped to each triangle (shapely) and the pressure is ``k h``."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import shapely.geometry
import trimesh
import yaml

from batches import invoke
from softgrasp_cli import pipeline
from softgrasp_cli.output import patches
from softgrasp_cli.render import contact as grasp
from test_render import HALF, PAD, box_file

ROOT = Path(__file__).resolve().parents[1]
BOTTLE = ROOT / "configs" / "examples" / "bottle.yaml"


def run(tmp_path, *args, name="p"):
    out, patches = tmp_path / f"{name}.jsonl", tmp_path / f"{name}.patches.jsonl"
    result = invoke("score", *args, "-o", out, "--patches", patches)
    assert result.exit_code == 0, result.output
    records = [json.loads(line) for line in out.read_text().splitlines()]
    return records, [json.loads(line) for line in patches.read_text().splitlines()]


def test_faces_integrate_to_the_record(tmp_path):
    records, lines = run(tmp_path, BOTTLE)
    assert [r["id"] for r in records] == [p["id"] for p in lines]
    for record, line in zip(records, lines):
        assert line["pressure_unit"] == "Pa" and line["object"] == record["object"]
        for finger, entry in zip(record["fingers"], line["fingers"]):
            area, pressure = np.array(entry["area"]), np.array(entry["pressure"])
            assert entry["faces"] == sorted(set(entry["faces"]))
            assert np.all(area > 0)
            assert abs(area.sum() - finger["contact_area"]) <= 1e-9 * finger["contact_area"]
            assert abs((area * pressure).sum() - finger["force"]) <= 1e-9 * finger["force"]


def test_same_for_any_workers(tmp_path):
    _, one = run(tmp_path, BOTTLE, name="one")
    _, two = run(tmp_path, BOTTLE, "--workers", "2", name="two")
    assert one == two


def test_box_faces(tmp_path):
    path = box_file(tmp_path)
    records, lines = run(tmp_path, path)
    mesh = trimesh.load(tmp_path / "box.stl")
    footprint = shapely.geometry.box(-PAD[0] / 2, 0.01 - PAD[1] / 2, PAD[0] / 2, 0.01 + PAD[1] / 2)
    side = lines[0]
    for k, (entry, x) in enumerate(zip(side["fingers"], (-HALF[0], HALF[0]))):
        on_side = [f for f, tri in enumerate(mesh.vertices[mesh.faces]) if np.allclose(tri[:, 0], x)]
        shares = {f: shapely.geometry.Polygon(mesh.vertices[mesh.faces[f]][:, 1:]).intersection(footprint).area
                  for f in on_side}
        expected = {f: a for f, a in shares.items() if a > 1e-12}
        assert entry["faces"] == sorted(expected)
        assert np.allclose(entry["area"], [expected[f] for f in entry["faces"]], rtol=1e-9, atol=0)
        assert np.allclose(entry["pressure"], 2.0e7 * 0.001, rtol=1e-9)  # k h_max on a flat face
        assert entry["cluster"] == on_side  # the whole flat side lies within the press depth
    miss = lines[1]
    assert miss["status"] == "no_contact"
    assert miss["fingers"][0] == {"faces": [], "area": [], "pressure": [], "cluster": []}


def test_displacement_without_stiffness(tmp_path):
    path = box_file(tmp_path)
    doc = yaml.safe_load(path.read_text())
    del doc["contact"]["stiffness"]
    path.write_text(yaml.safe_dump(doc))
    records, lines = run(tmp_path, path)
    assert lines[0]["pressure_unit"] == "m"
    for entry in lines[0]["fingers"]:
        assert np.allclose(entry["pressure"], 0.001, rtol=1e-9)  # u = h_max everywhere


def test_not_with_resume(tmp_path):
    result = invoke("score", BOTTLE, "-o", tmp_path / "a.jsonl", "--resume", "--patches", tmp_path / "p.jsonl")
    assert result.exit_code == 2 and "--patches" in result.output


def test_the_fields_are_documented(tmp_path):
    def box_contacts():
        jobs, scenes = pipeline.prepare([box_file(tmp_path)])
        return [grasp.grasp_contact(*found) for found in grasp.find(jobs, scenes, None).values()]

    text = (ROOT / "docs" / "output.md").read_text()
    section = re.search(r"^## Patches file\n(.*?)(?=^## )", text, re.S | re.M).group(1)
    documented = re.findall(r"^\| `([^`]+)` \|", section, re.M)
    lines = [patches.patch_line(contact.record, contact) for contact in box_contacts()]
    finger = lines[0]["fingers"][0]
    written = list(lines[0]) + [f"fingers[].{key}" for key in finger]
    assert documented == written
