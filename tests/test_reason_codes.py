"""Every ``q = 0`` and every error has a stable ``reason_code`` (softgrasp_cli.reasons), in
JSON, JSON Lines and CSV (the column after ``reason``).

The expected code follows from how each grasp is built, not from the code under test: a pad
placed beside the box touches nothing; one finger is too few; two point contacts
(``contact.e_n: 0``) on one line cannot resist a spin about it; two pads pushing the same way
resist no gravity pointing that way; a zero normal is invalid input; a solver that raises is
an internal error. For every ``ok`` record the code is also the library's
(``grasp_quality(...).reason_code``) on the record's patches.
"""

from __future__ import annotations

import csv
import io
import json
from pathlib import Path

import numpy as np
import pytest
import trimesh
import yaml
from click.testing import CliRunner

from softgrasp_cli.cli.main import cli
from softgrasp_cli.output.writers import CSV_COLUMNS
from softgrasp_cli.quality import grasp_quality
from softgrasp_cli.reasons import Reason

ROOT = Path(__file__).resolve().parents[1]
MU, F_MAX = 0.8, 15.0


def pad(x: float, y: float, z: float, nx: float) -> dict:
    return {"point": [x, y, z], "normal": [nx, 0.0, 0.0]}


#: id: (contacts, the reason code expected, or None)
CASES = {
    "sym": ([pad(-0.03, 0, 0, 1), pad(0.03, 0, 0, -1)], None),
    "beside": ([pad(-0.03, 0, 0, 1), pad(0.03, 0, 0.3, -1)], Reason.NO_CONTACT),
    "one": ([pad(-0.03, 0, 0, 1)], Reason.TOO_FEW_FINGERS),
    "same-side": ([pad(-0.03, 0.01, 0, 1), pad(-0.03, -0.01, 0, 1)],
                  Reason.NO_ZERO_MOMENT_RESISTANCE),
    "zero-normal": ([pad(-0.03, 0, 0, 0), pad(0.03, 0, 0, -1)], Reason.INVALID_INPUT),
}


def write(folder: Path, name: str, cases: dict, **top) -> Path:
    doc = {"version": 1,
           "object": {"mesh": str(folder / "box.stl"), "units": "m", "mass": 0.3,
                      "center_of_mass": [0, 0, 0]},
           "gripper": {"pad": {"rectangle": [0.02, 0.02]}},
           "contact": {"mu": MU, "f_max": F_MAX, **top.pop("contact", {})},
           "candidates": [{"id": k, "contacts": c} for k, (c, _) in cases.items()]}
    doc.update(top)
    path = folder / name
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    return path


@pytest.fixture(scope="module")
def folder(tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("reasons")
    trimesh.creation.box([0.06, 0.04, 0.10]).export(folder / "box.stl")
    return folder


def score(*args, fmt="jsonl") -> str:
    result = CliRunner().invoke(cli, ["score", *map(str, args), "--format", fmt])
    assert result.exit_code == 0, result.output
    return result.stdout


def jsonl(*args) -> dict:
    return {r["id"]: r for r in map(json.loads, score(*args).splitlines())}


def check_every_zero_and_error_has_a_code(records) -> None:
    for r in records:
        if r["q"] == 0 or r["status"] == "error":
            assert r["reason_code"] in {c.value for c in Reason}, r
        assert (r["reason_code"] is None) == (r["reason"] is None and r["error"] is None), r


def test_each_cause_has_its_code(folder):
    records = jsonl(write(folder, "f.yaml", CASES))
    for name, (_, code) in CASES.items():
        assert records[name]["reason_code"] == (code and code.value), records[name]
    assert records["beside"]["status"] == "no_contact" and records["beside"]["q"] == 0.0
    assert records["zero-normal"]["status"] == "error"
    assert "candidates[4].contacts[0].normal" in records["zero-normal"]["error"]
    check_every_zero_and_error_has_a_code(records.values())


def test_point_contacts_on_one_line(folder):
    cases = {"points": CASES["sym"]}
    (rec,) = jsonl(write(folder, "points.yaml", cases, contact={"e_n": 0.0})).values()
    assert rec["q"] == 0.0 and rec["reason_code"] == Reason.COLLINEAR_POINT_CONTACTS.value


def test_ok_records_carry_the_library_code_of_their_patches(folder):
    records = jsonl(write(folder, "f.yaml", CASES))
    for name in ("sym", "one", "same-side"):
        rec, (contacts, _) = records[name], CASES[name]
        quality = grasp_quality(np.array([f["cop"] for f in rec["fingers"]]),
                                np.array([c["normal"] for c in contacts], float),
                                np.array([f["e_n"] for f in rec["fingers"]]),
                                mu=MU, f_max=F_MAX, center=np.zeros(3))
        assert rec["q"] == quality.q
        assert rec["reason_code"] == (quality.reason_code and quality.reason_code.value)


def test_a_failure_inside_softgrasp_is_an_internal_error(folder, monkeypatch):
    def broken(*args, **kwargs):
        raise RuntimeError("solver exploded")

    monkeypatch.setattr("softgrasp_cli.pipeline.grasp_quality", broken)
    records = jsonl(write(folder, "f.yaml", CASES))
    assert records["sym"]["status"] == "error"
    assert records["sym"]["reason_code"] == Reason.INTERNAL_ERROR.value
    assert records["sym"]["error"] == "RuntimeError: solver exploded"
    assert records["zero-normal"]["reason_code"] == Reason.INVALID_INPUT.value  # found first
    assert records["beside"]["reason_code"] == Reason.NO_CONTACT.value  # before the solver


def test_a_contact_without_pad_shape_is_invalid_input(folder):
    doc = yaml.safe_load(write(folder, "f.yaml", {"sym": CASES["sym"]}).read_text())
    doc["gripper"] = "parallel-jaw"  # fingers, but no default pad for explicit contacts
    path = folder / "nopad.yaml"
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    (rec,) = jsonl(path).values()
    assert rec["status"] == "error" and "pad" in rec["error"]
    assert rec["reason_code"] == Reason.INVALID_INPUT.value


def test_collision_and_no_contact_of_posed_grippers():
    example = ROOT / "configs" / "examples" / "bottle_poses.yaml"
    records = jsonl(example)
    by_status = {}
    for r in records.values():
        by_status.setdefault(r["status"], set()).add(r["reason_code"])
    assert by_status["collision"] == {Reason.COLLISION.value}
    assert by_status["no_contact"] == {Reason.NO_CONTACT.value}
    check_every_zero_and_error_has_a_code(records.values())


def test_csv_column_after_reason_and_json_agree(folder):
    path = write(folder, "f.yaml", CASES)
    assert CSV_COLUMNS.index("reason_code") == CSV_COLUMNS.index("reason") + 1
    rows = list(csv.DictReader(io.StringIO(score(path, fmt="csv"))))
    records = jsonl(path)
    assert [r["reason_code"] for r in rows] == [
        records[r["id"]]["reason_code"] or "" for r in rows]
    as_json = json.loads(score(path, fmt="json"))
    assert [r["reason_code"] for r in as_json] == [r["reason_code"] for r in records.values()]

