"""Random candidate files and random meshes through ``softgrasp score`` (issue 10, "Tests").

The property is the CLI's contract (docs/output.md, "Exit codes"): a run either scores,
exit 0 with one record per candidate, or refuses the whole input, exit 2 with one line on
stderr; never a traceback, never an internal error (exit 3). Documents are a valid file
with random edits (fields dropped, replaced by any value, unknown keys, lists one item
short or long, numbers replaced by nan, inf, huge or subnormal ones); meshes are a box or
an icosphere with random edits (faces removed, flipped, duplicated or collapsed, a few
left; vertices moved, merged, flattened or made non-finite), written as PLY or STL.
Examples are drawn from a fixed seed (``derandomize``) so that CI runs the same ones every
time; about half the documents score and half are refused.
"""

from __future__ import annotations

import copy
import json
import math
import subprocess
import sys
import tempfile
import warnings
from pathlib import Path

import numpy as np
import pytest
import trimesh
import yaml
from click.testing import CliRunner
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from softgrasp_cli.cli.main import cli

FUZZ = settings(max_examples=50, deadline=None, derandomize=True, database=None,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])

#: Half the side of the box, m: the two contacts press on its faces x = -H and x = +H.
H = 0.03

#: Numbers the numerics must refuse or survive.
EXTREME = [math.nan, math.inf, -math.inf, 1e308, -1e308, 1e300, 1e-300, 5e-324, 0.0, -0.0,
           -1.0, 10**400, 2**63, -(2**63)]

SCALARS = st.one_of(st.floats(), st.sampled_from(EXTREME), st.integers(), st.booleans(),
                    st.none(), st.text(max_size=12))

VALUES = st.recursive(SCALARS, lambda inner: st.lists(inner, max_size=5)
                      | st.dictionaries(st.text(max_size=8), inner, max_size=4),
                      max_leaves=8)


def contacts(pad=True) -> list:
    """Two pads pressing on the box's faces x = -H and x = +H."""
    left = {"point": [-H, 0.0, 0.0], "normal": [1.0, 0.0, 0.0], "pad_axis": [0.0, 1.0, 0.0]}
    right = {"point": [H, 0.0, 0.0], "normal": [-1.0, 0.0, 0.0]}
    if pad:
        right["pad"] = {"circle": 0.008}
    return [left, right]


def base_document(mesh: str) -> dict:
    """A valid candidate file that scores: three candidates on the box."""
    return {
        "version": 1,
        "object": {"mesh": mesh, "units": "m", "mass": 0.2, "center_of_mass": [0.0, 0.0, 0.0]},
        "gripper": {"pad": {"rectangle": [0.02, 0.02]}},
        "contact": {"mu": 0.8, "f_max": 15.0, "h_max": 0.001, "stiffness": 2.0e7,
                    "press": "depth", "gws": "linf", "e_n": 0.002},
        "gravity": 9.81,
        "candidates": [
            {"id": "c0", "contacts": contacts()},
            {"id": "c1", "contacts": contacts(pad=False), "gravity_direction": [0.0, 0.0, -1.0]},
            {"id": "c2", "pose": {"position": [0.0, 0.0, -0.05],
                                  "quaternion": [1.0, 0.0, 0.0, 0.0]}, "width": 0.085},
        ],
    }


def node_paths(value, path=()) -> list:
    """The path (keys and indices) of every node of a document below its root."""
    children = (value.items() if isinstance(value, dict)
                else enumerate(value) if isinstance(value, list) else ())
    out = []
    for key, item in children:
        out.append(path + (key,))
        out.extend(node_paths(item, path + (key,)))
    return out


#: Ways to edit one node of a document.
EDITS = ("replace", "extreme", "drop", "extra")


@st.composite
def edited(draw, doc):
    """``doc`` with a few random edits at random places (none is what shrinking leads to)."""
    doc = copy.deepcopy(doc)
    paths = node_paths(doc)
    for _ in range(draw(st.integers(0, 3), label="edits")):
        path = draw(st.sampled_from(paths))
        edit = draw(st.sampled_from(EDITS))
        parent = doc
        try:
            for key in path[:-1]:
                parent = parent[key]
            node = parent[path[-1]]
        except (KeyError, IndexError, TypeError):
            continue  # gone with an earlier edit
        if edit == "replace":
            parent[path[-1]] = draw(VALUES)
        elif edit == "extreme":
            parent[path[-1]] = draw(st.sampled_from(EXTREME))
        elif edit == "drop":
            del parent[path[-1]]  # a field left out, a list one item short
        elif edit == "extra" and isinstance(node, dict):
            node[draw(st.text(max_size=10))] = draw(VALUES)  # an unknown key
        elif edit == "extra" and isinstance(node, list):
            node.append(draw(SCALARS))  # one item too many
    return doc


@pytest.fixture(scope="module")
def box_stl(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("fuzz") / "box.stl"
    trimesh.creation.box(extents=[2 * H] * 3).export(path)
    return path


def run_score(path: Path) -> tuple:
    """``softgrasp score PATH`` in this process: the result and the Python warnings raised
    (which a real run prints on stderr; pytest would take them from the CLI's stderr)."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("default")
        result = CliRunner().invoke(cli, ["score", str(path), "--format", "jsonl"],
                                    catch_exceptions=False)
    return result, [f"{w.category.__name__}: {w.message}" for w in caught]


def check_contract(result, caught: list, n_candidates: int | None) -> list:
    """Exit 0 with ``n_candidates`` records, or exit 2 with one line (and no Python warning
    before it); the records."""
    assert "Traceback" not in result.stderr, result.stderr
    assert result.exit_code in (0, 2), (result.exit_code, result.stderr)
    if result.exit_code == 2:
        lines = result.stderr.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("softgrasp: error: "), result.stderr
        assert caught == [], (caught, result.stderr)
        return []
    records = [json.loads(line) for line in result.stdout.splitlines()]
    if n_candidates is not None:
        assert len(records) == n_candidates
    return records


@FUZZ
@given(data=st.data())
def test_random_documents_score_or_exit_2_with_one_line(box_stl, data):
    doc = data.draw(edited(base_document(str(box_stl))), label="document")
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "candidates.yaml"
        path.write_text(yaml.safe_dump(doc, allow_unicode=True))
        outcome = run_score(path)
    candidates = doc.get("candidates") if isinstance(doc, dict) else None
    check_contract(*outcome, len(candidates) if isinstance(candidates, list) else None)


def test_the_unedited_document_scores_every_candidate(box_stl, tmp_path):
    """The base of the random documents is valid: its edits are what the test explores."""
    path = tmp_path / "candidates.yaml"
    path.write_text(yaml.safe_dump(base_document(str(box_stl))))
    records = check_contract(*run_score(path), 3)
    assert [r["status"] for r in records[:2]] == ["ok", "ok"]


# --------------------------------------------------------------------------------------
# Random meshes


#: Ways to edit a mesh; "spoil" (a nan, inf or huge coordinate) last.
MESH_EDITS = ("remove", "flip", "duplicate", "collapse", "move", "merge", "flatten", "strip",
              "spoil")


@st.composite
def broken_meshes(draw):
    """A box or an icosphere (radius H, so the contacts touch it) with random edits: faces
    removed, flipped, duplicated or collapsed, vertices moved, merged, flattened or given a
    nan, inf or huge coordinate."""
    if draw(st.booleans()):
        base = trimesh.creation.box(extents=[2 * H] * 3)
    else:
        base = trimesh.creation.icosphere(subdivisions=1, radius=H)
    vertices = np.array(base.vertices, dtype=float)
    faces = np.array(base.faces)
    suffix = draw(st.sampled_from([".ply", ".stl"]))
    # a non-finite STL vertex is test_stl_with_a_non_finite_vertex_is_refused_in_one_line's
    edits = MESH_EDITS if suffix == ".ply" else MESH_EDITS[:-1]
    for _ in range(draw(st.integers(0, 4))):
        edit = draw(st.sampled_from(edits))
        if edit == "remove" and len(faces) > 1:
            faces = np.delete(faces, draw(st.integers(0, len(faces) - 1)), axis=0)
        elif edit == "flip":
            k = draw(st.integers(0, len(faces) - 1))
            faces[k] = faces[k][::-1]
        elif edit == "duplicate":
            k = draw(st.integers(0, len(faces) - 1))
            faces = np.vstack([faces, faces[k:k + 1]])
        elif edit == "collapse":  # a face with a repeated vertex: zero area
            k = draw(st.integers(0, len(faces) - 1))
            faces[k, 2] = faces[k, 1]
        elif edit == "move":
            v = draw(st.integers(0, len(vertices) - 1))
            vertices[v] += draw(st.sampled_from([0.5 * H, -0.5 * H, 1e-12, 10 * H]))
        elif edit == "merge":  # two vertices at one place: degenerate faces around them
            a, b = draw(st.integers(0, len(vertices) - 1)), draw(st.integers(0, len(vertices) - 1))
            vertices[a] = vertices[b]
        elif edit == "flatten":  # every vertex onto z = 0: no volume at all
            vertices[:, 2] = 0.0
        elif edit == "strip":  # a few faces left of the surface
            faces = faces[: draw(st.integers(1, 3))]
        elif edit == "spoil":  # a coordinate no mesh may hold
            v = draw(st.integers(0, len(vertices) - 1))
            spoilt = draw(st.sampled_from([math.nan, math.inf, 1e300]))
            vertices[v, draw(st.integers(0, 2))] = spoilt
    return vertices, faces, suffix


@FUZZ
@given(mesh=broken_meshes())
def test_random_meshes_give_a_record_per_candidate_or_exit_2(mesh):
    with tempfile.TemporaryDirectory() as folder:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)  # the export's, of a spoilt vertex
            path = write_mesh_document(Path(folder), *mesh)
        check_contract(*run_score(path), 2)


def write_mesh_document(folder: Path, vertices, faces, suffix: str) -> Path:
    """A candidate file with the first two base candidates on the given mesh."""
    path = folder / f"object{suffix}"
    trimesh.Trimesh(vertices, faces, process=False).export(path)
    doc = base_document(str(path))
    doc["object"].pop("center_of_mass")  # the mesh's own centroid: its mass properties
    doc["candidates"] = doc["candidates"][:2]
    candidates = folder / "candidates.yaml"
    candidates.write_text(yaml.safe_dump(doc))
    return candidates


def test_stl_with_a_non_finite_vertex_is_refused_in_one_line(tmp_path):
    box = trimesh.creation.box(extents=[2 * H] * 3)
    vertices = np.array(box.vertices)
    vertices[0, 0] = math.inf
    with pytest.warns(RuntimeWarning):  # the test's own export meets it as well
        path = write_mesh_document(tmp_path, vertices, box.faces, ".stl")
    result = subprocess.run([sys.executable, "-m", "softgrasp_cli", "score", str(path)],
                            capture_output=True, text=True, timeout=60)
    assert result.returncode == 2
    assert result.stderr.splitlines() == [
        f"softgrasp: error: {path}: object.mesh: {tmp_path / 'object.stl'}: "
        f"4 vertices are not finite"]
