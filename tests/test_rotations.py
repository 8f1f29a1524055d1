"""A pose's rotation given four ways (``quaternion``, ``wxyz``, ``xyzw``, ``matrix``) scores the
same grasp; a matrix printed to 4 decimals is projected with a warning, one further off is
refused with its deviation (docs/input.md, "candidates[i].pose")."""

from __future__ import annotations

import json
from pathlib import Path

import jsonschema
import numpy as np
import pytest

from softgrasp_cli import score, tolerances
from softgrasp_cli.input import candidate_schema, safe_load

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "configs" / "examples" / "bottle_poses.yaml"


def rotation(q) -> np.ndarray:
    """R of a unit quaternion (w, x, y, z): the closed form, written here independently of
    softgrasp's."""
    w, x, y, z = q
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                     [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                     [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])


def quaternion(r) -> np.ndarray:
    """A unit quaternion (w, x, y, z) of a rotation matrix, from its largest component
    (Shepperd's rule: no division by a small one)."""
    t = np.trace(r)
    k = int(np.argmax([t, r[0, 0], r[1, 1], r[2, 2]]))
    if k == 0:
        w = np.sqrt(1.0 + t) / 2
        return np.array([w, (r[2, 1] - r[1, 2]) / (4 * w), (r[0, 2] - r[2, 0]) / (4 * w),
                         (r[1, 0] - r[0, 1]) / (4 * w)])
    i, j, m = k - 1, k % 3, (k + 1) % 3
    v = np.empty(3)
    v[i] = np.sqrt(1.0 + r[i, i] - r[j, j] - r[m, m]) / 2
    v[j] = (r[i, j] + r[j, i]) / (4 * v[i])
    v[m] = (r[i, m] + r[m, i]) / (4 * v[i])
    return np.r_[(r[m, j] - r[j, m]) / (4 * v[i]), v]


def matrix(pose: dict) -> np.ndarray:
    """The (4, 4) grasp2obj of an example pose (either form)."""
    if "matrix" in pose:
        return np.array(pose["matrix"], float)
    out = np.eye(4)
    out[:3, :3] = rotation(np.array(pose["quaternion"], float))
    out[:3, 3] = pose["position"]
    return out


def example() -> dict:
    doc = safe_load(EXAMPLE.read_text())
    doc["object"]["mesh"] = str((EXAMPLE.parent / doc["object"]["mesh"]).resolve())
    return doc


def scored(tmp_path, candidates: list, name: str = "c.json") -> dict:
    """``{id: record}`` of the example's object and gripper with these candidates."""
    doc = example()
    doc["candidates"] = candidates
    path = tmp_path / name
    path.write_text(json.dumps(doc))
    return {r.id: r for r in score([path])}


def as_form(pose: dict, form: str) -> dict:
    m = matrix(pose)
    if form == "matrix":
        return {"matrix": m.tolist()}
    q = quaternion(m[:3, :3])
    return {"position": m[:3, 3].tolist(), form: (np.roll(q, -1) if form == "xyzw" else q).tolist()}


FORMS = ("matrix", "quaternion", "wxyz", "xyzw")


def test_every_form_scores_the_same_grasp(tmp_path):
    poses = example()["candidates"]
    cands = [{"id": f"{c['id']}/{form}", "pose": as_form(c["pose"], form), "width": c["width"]}
             for c in poses for form in FORMS]
    records = scored(tmp_path, cands)
    statuses = set()
    for c in poses:
        first = records[f"{c['id']}/matrix"]
        statuses.add(first.status.value)
        for form in FORMS[1:]:
            r = records[f"{c['id']}/{form}"]
            assert r.status == first.status, (c["id"], form)
            assert r.q == pytest.approx(first.q, rel=1e-12, abs=1e-12 * 15.0), (c["id"], form)
            assert r.warnings == first.warnings
    assert {"ok", "collision", "no_contact"} <= statuses  # the example's grasps, every kind


def test_xyzw_is_scalar_last(tmp_path):
    # the same four numbers as (w, x, y, z) are another rotation: the key decides the order
    tilted = next(c for c in example()["candidates"] if c["id"] == "front-tilted")
    q = quaternion(matrix(tilted["pose"])[:3, :3])
    pos = tilted["pose"]["position"]
    records = scored(tmp_path, [
        {"id": "xyzw", "pose": {"position": pos, "xyzw": np.roll(q, -1).tolist()}, "width": 0.085},
        {"id": "misread", "pose": {"position": pos, "wxyz": np.roll(q, -1).tolist()}, "width": 0.085},
        {"id": "wxyz", "pose": {"position": pos, "wxyz": q.tolist()}, "width": 0.085}])
    assert records["xyzw"].q == pytest.approx(records["wxyz"].q, rel=1e-12)
    assert records["misread"].q != pytest.approx(records["wxyz"].q, rel=1e-3)


def test_four_decimal_matrix_is_projected_with_a_warning(tmp_path):
    # front-mid-matrix's approach turned -12 degrees about the closing axis, at front-tilted's
    # position: its 4-decimal print is 1e-4 off orthonormal
    front = np.array(example()["candidates"][2]["pose"]["matrix"], float)[:3, :3]
    c, s = np.cos(np.radians(-12.0)), np.sin(np.radians(-12.0))
    exact = np.eye(4)
    exact[:3, :3] = front @ [[1, 0, 0], [0, c, -s], [0, s, c]]
    exact[:3, 3] = [-0.046, 0.0118, 0.10]
    printed = exact.copy()
    printed[:3, :3] = np.round(exact[:3, :3], 4)
    r = printed[:3, :3]
    off = np.abs(r.T @ r - np.eye(3)).max()
    assert tolerances.ROTATION < off <= tolerances.ROTATION_PROJECT  # the case at hand
    records = scored(tmp_path, [{"id": "exact", "pose": {"matrix": exact.tolist()}, "width": 0.085},
                                {"id": "printed", "pose": {"matrix": printed.tolist()}, "width": 0.085}])
    assert records["exact"].status.value == records["printed"].status.value == "ok"
    assert records["printed"].q == pytest.approx(records["exact"].q, rel=1e-3)
    assert not any("pose.matrix" in w for w in records["exact"].warnings)
    notes = [w for w in records["printed"].warnings if "pose.matrix" in w]
    assert len(notes) == 1 and "nearest rotation" in notes[0] and f"{off:.3g}" in notes[0]


def test_matrix_off_by_a_percent_is_refused_with_its_deviation(tmp_path):
    m = np.array(example()["candidates"][2]["pose"]["matrix"], float)  # front-mid-matrix
    m[0, 2] += 1e-2
    r = m[:3, :3]
    off = np.abs(r.T @ r - np.eye(3)).max()  # 0.0201: the shear's own square term
    records = scored(tmp_path, [{"id": "sheared", "pose": {"matrix": m.tolist()}, "width": 0.08}])
    rec = records["sheared"]
    assert rec.status.value == "error" and rec.reason_code.value == "invalid_input"
    assert "pose.matrix" in rec.error and "orthonormal" in rec.error
    assert f"got {off:.3g}" in rec.error and off == pytest.approx(0.0201, rel=1e-9)


def test_scaled_matrix_is_refused_by_its_determinant(tmp_path):
    # scaled by 1.0004: R^T R - I is 8e-4 (within 1e-3) but det R - 1 is 1.2e-3 (beyond)
    m = np.eye(4)
    m[:3, :3] *= 1.0004
    m[:3, 3] = [-0.044, 0.0118, 0.10]
    rec = scored(tmp_path, [{"id": "scaled", "pose": {"matrix": m.tolist()}, "width": 0.08}])["scaled"]
    assert rec.status.value == "error" and "determinant +1" in rec.error
    assert f"|det R - 1| = {1.0004 ** 3 - 1:.3g}" in rec.error


@pytest.mark.parametrize("keys", [("quaternion", "wxyz"), ("wxyz", "xyzw"), ("xyzw", "matrix"),
                                  ("quaternion", "wxyz", "xyzw")])
def test_two_rotation_keys_are_refused(tmp_path, keys):
    pose = {"position": [0.005, 0.0118, 0.10]} if "matrix" not in keys else {}
    for k in keys:
        pose[k] = np.eye(4).tolist() if k == "matrix" else [0.5, -0.5, -0.5, 0.5]
    rec = scored(tmp_path, [{"id": "two", "pose": pose, "width": 0.085}])["two"]
    assert rec.status.value == "error" and "exactly one rotation key" in rec.error
    assert all(repr(k) in rec.error for k in keys)
    doc = example()
    doc["candidates"] = [{"id": "two", "pose": pose, "width": 0.085}]
    with pytest.raises(jsonschema.ValidationError):
        jsonschema.validate(doc, candidate_schema())


@pytest.mark.parametrize("form", FORMS)
def test_json_schema_accepts_every_form(form):
    doc = example()
    doc["candidates"] = [{"id": form, "pose": as_form(c["pose"], form), "width": c["width"]}
                         for c in doc["candidates"][:2]]
    jsonschema.validate(doc, candidate_schema())
    no_position = {k: v for k, v in doc["candidates"][0]["pose"].items() if k != "position"}
    doc["candidates"] = [{"id": form, "pose": no_position, "width": 0.085}]
    if form == "matrix":  # a matrix holds its position
        jsonschema.validate(doc, candidate_schema())
    else:
        with pytest.raises(jsonschema.ValidationError):
            jsonschema.validate(doc, candidate_schema())
