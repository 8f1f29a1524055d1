"""``softgrasp render``: the pictures looked at pixel by pixel, the glTF scene read back by
trimesh, several candidates into a folder, a missing id.

The box grasp: a 60 x 40 x 100 mm box (12 faces) squeezed across x by two 10 x 20 mm pads
pressed 1 mm. Its two side faces are the clusters (flat, wholly within the press depth), the
pads' footprints the contact areas: from each finger the pad's rectangle is red inside the
yellow face, beyond the face is background.
"""

from __future__ import annotations

import io
import json
from pathlib import Path

import matplotlib.image
import numpy as np
import pytest
import shapely.geometry
import trimesh
import yaml

from batches import invoke
from softgrasp_cli import pipeline
from softgrasp_cli.render import contact as grasp
from softgrasp_cli.render import picture

HALF = np.array([0.03, 0.02, 0.05])  # the box's half extents, m
PAD = (0.01, 0.02)  # m


def box_file(folder: Path) -> Path:
    trimesh.creation.box(extents=2 * HALF).export(folder / "box.stl")
    doc = {"version": 1, "object": {"mesh": "box.stl", "units": "m", "mass": 0.2},
           "gripper": {"pad": {"rectangle": list(PAD)}},
           "contact": {"mu": 0.8, "f_max": 15.0, "h_max": 0.001, "stiffness": 2.0e7},
           "candidates": [
               {"id": "side", "contacts": [{"point": [-0.03, 0.0, 0.01], "normal": [1, 0, 0]},
                                           {"point": [0.03, 0.0, 0.01], "normal": [-1, 0, 0]}]},
               {"id": "miss", "contacts": [{"point": [-0.03, 0.0, 0.2], "normal": [1, 0, 0]},
                                           {"point": [0.03, 0.0, 0.2], "normal": [-1, 0, 0]}]}]}
    path = folder / "box.yaml"
    path.write_text(yaml.safe_dump(doc))
    return path


@pytest.fixture(scope="module")
def box(tmp_path_factory):
    path = box_file(tmp_path_factory.mktemp("box"))
    jobs, scenes = pipeline.prepare([path])
    return path, {cid: grasp.grasp_contact(*found) for cid, found in grasp.find(jobs, scenes, None).items()}


def drawn(contact):
    out = io.BytesIO()
    pic = picture.draw(contact, out)
    out.seek(0)
    image = matplotlib.image.imread(out, format="png")[..., :3]  # PNG read back by matplotlib
    assert image.shape[:2] == pic.shape
    return pic, image


def colour_at(pic, image, view, points):
    rows, cols = np.rint(pic.pixels(view, points)).astype(int).T
    return image[rows, cols]


def is_red(rgb):
    return (rgb[..., 0] > 0.9) & (rgb[..., 1] < 0.1) & (rgb[..., 2] < 0.1)


def is_yellow(rgb):
    return (rgb[..., 0] > 0.9) & (np.abs(rgb[..., 1] - picture.COLOURS["cluster"][1]) < 0.05) & (rgb[..., 2] < 0.1)


def test_box_pixels(box):
    pic, image = drawn(box[1]["side"])
    for view, x in (("finger 1", -HALF[0]), ("finger 2", HALF[0])):
        # inside the pad's footprint (3 mm in from the centre, 2 mm clear of its edges)
        inside = [[x, dy, 0.01 + dz] for dy in (-0.003, 0.003) for dz in (-0.003, 0.003)]
        # on the side face, clear of the pad (its half sizes are 5 and 10 mm), of its outline
        ring = [[x, 0.016, 0.01], [x, -0.016, 0.01], [x, 0.0, 0.035], [x, 0.0, -0.015]]
        # beside the box (|y| > 20 mm), still in the view
        far = [[x, 0.028, 0.01], [x, -0.028, 0.01]]
        assert is_red(colour_at(pic, image, view, inside)).all(), view
        assert is_yellow(colour_at(pic, image, view, ring)).all(), view
        assert np.allclose(colour_at(pic, image, view, far), picture.COLOURS["background"]), view


def test_no_contact_has_no_red(box):
    contact = box[1]["miss"]
    assert contact.record.status.value == "no_contact"
    pic, image = drawn(contact)
    assert len(pic.views) == 3
    for v in pic.views:  # the legend's swatch aside, nothing is red
        rows, cols = pic.region(v.name)
        assert rows.stop - rows.start > 100
        assert not is_red(image[rows, cols]).any(), v.name
    assert not is_red(image[image.shape[0] // 2:]).any()  # the pressure maps' row
    side, side_image = drawn(box[1]["side"])
    rows, cols = side.region("finger 1")
    scale = side.views[1].to_pixels[0, 0]  # pixels per metre
    footprint = PAD[0] * PAD[1] * scale ** 2  # less the pad's outline and centre of pressure drawn over it
    assert 0.75 * footprint < is_red(side_image[rows, cols]).sum() <= footprint


def test_glb_faces(box, tmp_path):
    path, contacts = box
    out = tmp_path / "side.glb"
    result = invoke("render", path, "--id", "side", "-o", out)
    assert result.exit_code == 0, result.output
    scene = trimesh.load(out, process=False)  # the face order as written
    obj = scene.geometry["object"]
    mesh = trimesh.load(path.parent / "box.stl")
    assert len(obj.faces) == len(mesh.faces)
    colours = obj.visual.face_colors[:, :3]
    red = np.flatnonzero((colours == [255, 0, 0]).all(axis=1))
    # independent: the faces on the two side planes whose triangle meets a pad's footprint
    expected = []
    for k, tri in enumerate(mesh.vertices[mesh.faces]):
        if np.allclose(np.abs(tri[:, 0]), HALF[0]):
            footprint = shapely.geometry.box(-PAD[0] / 2, 0.01 - PAD[1] / 2, PAD[0] / 2, 0.01 + PAD[1] / 2)
            if shapely.geometry.Polygon(tri[:, 1:]).intersection(footprint).area > 1e-12:
                expected.append(k)
    assert red.tolist() == expected
    patch_faces = np.concatenate([f.patch.faces for f in contacts["side"].fingers])
    assert red.tolist() == sorted(patch_faces.tolist())
    assert {"pad 1", "pad 2", "gravity"} <= set(scene.geometry)


def test_several_into_folder(box, tmp_path):
    path, _ = box
    result = invoke("render", path, "--all", "-o", f"{tmp_path}/pics/")
    assert result.exit_code == 0, result.output
    assert sorted(p.name for p in (tmp_path / "pics").iterdir()) == ["miss.png", "side.png"]
    image = matplotlib.image.imread(tmp_path / "pics" / "side.png")
    assert is_red(image[..., :3]).any()
    result = invoke("render", path, "--id", "side", "--id", "miss", "--format", "glb", "-o", f"{tmp_path}/scenes/")
    assert result.exit_code == 0, result.output
    assert sorted(p.name for p in (tmp_path / "scenes").iterdir()) == ["miss.glb", "side.glb"]


def test_missing_id(box, tmp_path):
    path, _ = box
    result = invoke("render", path, "--id", "side", "--id", "nowhere", "-o", f"{tmp_path}/p/")
    assert result.exit_code == 2
    assert "'nowhere'" in result.output and str(path) in result.output
    assert not (tmp_path / "p").exists()


def test_usage(box, tmp_path):
    path, _ = box
    assert invoke("render", path, "-o", tmp_path / "a.png").exit_code == 2  # no --id nor --all
    assert invoke("render", path, "--all", "-o", tmp_path / "a.png").exit_code == 2  # a folder needed
    assert invoke("render", path, "--id", "side", "-o", tmp_path / "a.txt").exit_code == 2


def test_png_without_matplotlib(box, tmp_path, monkeypatch):
    import sys

    path, _ = box
    monkeypatch.setitem(sys.modules, "matplotlib", None)  # import matplotlib fails as if absent
    monkeypatch.delitem(sys.modules, "softgrasp_cli.render.picture")
    monkeypatch.delattr(sys.modules["softgrasp_cli.render"], "picture")
    result = invoke("render", path, "--id", "side", "-o", tmp_path / "a.png")
    assert result.exit_code == 2, result.output
    assert "pip install 'softgrasp-cli[pictures]'" in result.output
    assert not (tmp_path / "a.png").exists()
    # a scene needs trimesh only
    assert invoke("render", path, "--id", "side", "-o", tmp_path / "a.glb").exit_code == 0
