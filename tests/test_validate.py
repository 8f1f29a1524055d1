"""``softgrasp validate`` says what ``softgrasp score`` finds: every bad input of the suite
(``bad_inputs.BAD``) through both, in-process.

A whole-file fault: both exit 2 with the same line on stderr. A candidate's fault: validate
exits 1 and lists it; score exits 0 and writes an error record for it with the same message.
Nothing validate passes fails in score before the solver (issue 9: an explicit contact
without a pad on a bundled gripper passed validate and failed in score).
"""

from __future__ import annotations

import json

import pytest
import trimesh
from click.testing import CliRunner

from bad_inputs import BAD, INPUT
from softgrasp_cli.cli.main import cli


@pytest.fixture(scope="module")
def box_bytes(tmp_path_factory) -> dict:
    box = trimesh.creation.box([0.06, 0.04, 0.10])
    return {"obj.ply": box.export(file_type="ply"), "box.stl": box.export(file_type="stl")}


@pytest.fixture
def folder(tmp_path, monkeypatch, box_bytes):
    for name, data in box_bytes.items():
        (tmp_path / name).write_bytes(data)
    (tmp_path / "broken.ply").write_bytes(b"ply\nthis is not a mesh\n")
    monkeypatch.chdir(tmp_path)
    return tmp_path


def run(*args):
    return CliRunner().invoke(cli, [str(a) for a in args])


def test_the_list_is_long_and_covers_every_source():
    assert len(BAD) >= 90
    names = {b.name for b in BAD}
    for prefix in ("cli-", "gripper-", "contact-field-", "matrix-", "quaternion-"):
        assert any(n.startswith(prefix) for n in names), prefix


@pytest.mark.parametrize("case", BAD, ids=lambda b: b.name)
def test_validate_and_score_agree(case, folder):
    case.build(folder)
    validated = run("validate", INPUT)
    scored = run("score", INPUT, "--format", "json")
    for result in (validated, scored):  # an exit, never an exception
        assert result.exception is None or isinstance(result.exception, SystemExit), \
            repr(result.exception)
    assert validated.exit_code in (1, 2), (validated.exit_code, validated.output)
    if validated.exit_code == 2:
        assert scored.exit_code == 2, scored.output
        assert scored.stderr == validated.stderr != ""
        assert scored.stdout == ""
        return
    assert scored.exit_code == 0, scored.output
    records = json.loads(scored.stdout)
    lines = validated.stdout.splitlines()
    assert lines[0] == f"{INPUT}: {len(records)} candidates, {len(lines) - 1} invalid"
    listed = [line.strip() for line in lines[1:]]
    errors = [r["error"] for r in records if r["status"] == "error"]
    assert errors == listed
    assert all(r["reason_code"] == "invalid_input" for r in records if r["status"] == "error")
    # without the meshes, validate finds the same candidates (their checks need no mesh)
    assert run("validate", "--no-mesh", INPUT).stdout == validated.stdout


def test_a_passing_file_scores_without_errors(folder):
    """The other direction: what validate passes, score scores (every status but error)."""
    (folder / INPUT).write_text(
        "version: 1\nobject: {mesh: box.stl, mass: 0.3}\ngripper: parallel-jaw\n"
        "candidates:\n"
        "  - {id: top, pose: {position: [0, 0, 0.025], quaternion: [0, 1, 0, 0]}, width: 0.08}\n"
        "  - {id: palm, pose: {position: [0, 0, 0.01], quaternion: [0, 1, 0, 0]}, width: 0.08}\n"
        "  - {id: own-pads, contacts: [{point: [-0.04, 0, 0], normal: [1, 0, 0], "
        "pad: {circle: 0.01}}, {point: [0.04, 0, 0], normal: [-1, 0, 0], pad: {circle: 0.01}}]}\n")
    validated = run("validate", INPUT)
    assert validated.exit_code == 0, validated.output
    records = json.loads(run("score", INPUT, "--format", "json").stdout)
    assert [r["status"] for r in records] == ["ok", "collision", "ok"]
