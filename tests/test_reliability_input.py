"""Hostile input files (issue 10): each gets exit 2 or an invalid-candidate record with a
message naming the file, the candidate and the field; never a traceback, never a flood.

The cases are ``bad_inputs.BAD`` entries (so test_validate runs them through validate and
score as well); here their messages are checked word for word.
"""

from __future__ import annotations

import json
import tracemalloc
from pathlib import Path

import jsonschema
import pytest
import trimesh
from click.testing import CliRunner

from bad_inputs import BAD, INPUT
from softgrasp_cli.cli.main import cli
from softgrasp_cli.input import InputError, candidate_schema, safe_load
from softgrasp_cli.input.documents import MAX_ALIAS_CHARS

CASES = {b.name: b for b in BAD}


@pytest.fixture
def folder(tmp_path, monkeypatch):
    box = trimesh.creation.box([0.06, 0.04, 0.10])
    (tmp_path / "obj.ply").write_bytes(box.export(file_type="ply"))
    (tmp_path / "box.stl").write_bytes(box.export(file_type="stl"))
    monkeypatch.chdir(tmp_path)
    return tmp_path


def run(*args):
    return CliRunner().invoke(cli, [str(a) for a in args])


# --------------------------------------------------------------------------------------
# Paths no file system opens, pad sizes no finger has (item 6)

WHOLE_FILE = {
    "mesh-symlink-loop": "input.yaml: object.mesh: must be a mesh file path: 'loop.a' is a "
                         "loop of symbolic links",
    "gripper-symlink-loop": "input.yaml: gripper: must be a gripper file path: './loop.a' is "
                            "a loop of symbolic links",
    "mesh-nul-byte": "input.yaml: object.mesh: must be a mesh file path, got a string with a "
                     "NUL character",
    "gripper-nul-byte": "input.yaml: gripper: must be a gripper file path, got a string with "
                        "a NUL character",
    "mesh-unknown-user": "input.yaml: object.mesh: must be a mesh file path: cannot expand "
                         "'~no-such-user-x9' (no such user)",
    "gripper-unknown-user": "input.yaml: gripper: must be a gripper file path: cannot expand "
                            "'~no-such-user-x9' (no such user)",
    "gripper-path-5000-characters": "input.yaml: gripper: must be a gripper file path of at "
                                    "most 4096 characters, got 5008",
    "gripper-pad-circle-1e300": "input.yaml: gripper.pad.circle: must be a pad size from "
                                "1e-06 to 1 m, got 1e+300",
    "gripper-pad-rectangle-1e-300": "input.yaml: gripper.pad.rectangle[0]: must be a pad "
                                    "size from 1e-06 to 1 m, got 1e-300",
    "gripper-pad-circle-empty-list": "input.yaml: gripper.pad.circle: must be a number, got "
                                     "[] (list)",
    "gripper-palm-quaternion-of-strings": "my-jaw.yaml: palm.quaternion[0]: must be a number, "
                                          "got '1' (str)",
    "gripper-units-a-list": "my-jaw.yaml: units: must be one of 'm', 'cm', 'mm'; got ['m'] "
                            "(list)",
    "gripper-finger-pad-circle-empty-list": "my-jaw.yaml: fingers[0].pad.circle: must be a "
                                            "number, got [] (list)",
    "gripper-finger-pad-circle-1e300": "my-jaw.yaml: fingers[0].pad.circle: must be a pad "
                                       "size from 1e-06 to 1 m, got 1e+300",
}


@pytest.mark.parametrize("name", sorted(WHOLE_FILE))
def test_whole_file_faults_exit_2_naming_file_and_field(name, folder):
    CASES[name].build(folder)
    for command in ("validate", "score"):
        result = run(command, INPUT)
        assert isinstance(result.exception, SystemExit), repr(result.exception)
        assert result.exit_code == 2, result.output
        line = result.stderr.strip()
        assert line.startswith("softgrasp: error: ") and line.endswith(WHOLE_FILE[name]), line
        assert "\n" not in line and "Traceback" not in result.output


@pytest.mark.parametrize("pad,field", [("{circle: 1.0e300}", "pad.circle"),
                                       ("{rectangle: [1e-300, 1e-300]}", "pad.rectangle[0]"),
                                       ("{rectangle: [0.01, 1.5]}", "pad.rectangle[1]")])
def test_a_candidates_pad_beyond_the_range_is_its_error_record(pad, field, folder):
    (folder / INPUT).write_text(
        "version: 1\nobject: {mesh: box.stl, mass: 0.3}\ncandidates:\n"
        f"  - {{id: big, contacts: [{{point: [-0.03, 0, 0], normal: [1, 0, 0], pad: {pad}}}, "
        f"{{point: [0.03, 0, 0], normal: [-1, 0, 0], pad: {{circle: 0.01}}}}]}}\n")
    result = run("validate", INPUT)
    assert result.exit_code == 1
    assert result.stdout.splitlines()[1].strip().startswith(
        f"input.yaml: candidate big: candidates[0].contacts[0].{field}: must be a pad size "
        f"from 1e-06 to 1 m, got ")


# --------------------------------------------------------------------------------------
# The id of a candidate without one (item 14)

PAIR = ("contacts: [{point: [-0.03, 0, 0], normal: [1, 0, 0], pad: {circle: 0.01}}, "
        "{point: [0.03, 0, 0], normal: [-1, 0, 0], pad: {circle: 0.01}}]")


def test_an_id_less_candidate_gets_an_id_no_candidate_can_have(folder):
    (folder / INPUT).write_text(
        "version: 1\nobject: {mesh: box.stl, mass: 0.3}\ncandidates:\n"
        f"  - {{id: 1, {PAIR}}}\n  - {{{PAIR}}}\n  - {{id: '#0', {PAIR}}}\n")
    result = run("score", INPUT, "--format", "json")
    assert result.exit_code == 0, result.output
    records = json.loads(result.stdout)
    assert [(r["id"], r["status"]) for r in records] == [("1", "ok"), ("#1", "error"),
                                                         ("#2", "error")]
    assert records[1]["error"] == ("input.yaml: candidate #1: candidates[1]: missing "
                                   "required key 'id'")
    assert records[2]["error"] == ("input.yaml: candidate #2: candidates[2].id: must not "
                                   "start with '#' (the mark of a candidate without an id, "
                                   "named by its index), got '#0' (str)")
    validated = run("validate", INPUT)
    assert [line.strip() for line in validated.stdout.splitlines()[1:]] == [
        records[1]["error"], records[2]["error"]]


def test_the_schema_refuses_an_id_starting_with_the_mark():
    schema = candidate_schema()
    doc = {"version": 1, "object": {"mesh": "box.stl", "mass": 0.3}, "candidates": [
        {"id": None, "contacts": [{"point": [0, 0, 0], "normal": [1, 0, 0]}]}]}
    for cid, valid in (("#1", False), ("a#1", True), (1, True), ("1", True)):
        doc["candidates"][0]["id"] = cid
        assert jsonschema.Draft202012Validator(schema).is_valid(doc) is valid, cid


# --------------------------------------------------------------------------------------
# Files of another kind, long values (item 9)

OTHER_KIND = {
    "gripper-file-of-another-kind": (
        "grippers/jaw.yaml: not a gripper file: expected a mapping with keys version, name, "
        "description, units, max_width, palm, fingers; got a string of 79 characters"),
    "gripper-file-a-mapping-of-other-keys": (
        "grippers/jaw.yaml: not a gripper file: expected a mapping with keys version, name, "
        "description, units, max_width, palm, fingers; got a mapping none of whose keys is "
        "one of them"),
    "candidate-file-of-another-kind": (
        "input.yaml: not a candidate file: expected a mapping with keys version, object, "
        "gripper, contact, gravity, candidates; got a string of 79 characters"),
    "candidate-file-a-mapping-of-other-keys": (
        "input.yaml: not a candidate file: expected a mapping with keys version, object, "
        "gripper, contact, gravity, candidates; got a mapping none of whose keys is one of "
        "them"),
}


@pytest.mark.parametrize("name", sorted(OTHER_KIND))
def test_a_file_of_another_kind_is_named_never_echoed(name, folder):
    CASES[name].build(folder)
    for command in ("validate", "score"):
        result = run(command, INPUT)
        assert result.exit_code == 2, result.output
        assert result.stderr.strip().endswith(OTHER_KIND[name]), result.stderr
        shown = result.output.replace(str(folder), "<folder>")
        for word in ("root", "daemon", "bash", "services", "password", "hunter2"):
            assert word not in shown


def test_gripper_etc_passwd(folder):
    passwd = Path("/etc/passwd")
    if not passwd.is_file():
        pytest.skip("no /etc/passwd")
    (folder / INPUT).write_text("version: 1\nobject: {mesh: box.stl, mass: 0.3}\n"
                                "gripper: /etc/passwd\ncandidates: []\n")
    result = run("validate", INPUT)
    assert result.exit_code == 2
    assert "/etc/passwd: not a gripper file: " in result.stderr
    first = passwd.read_text().split(":")[0]
    assert f"{first}:" not in result.output


LONG = "x" * 5000


@pytest.mark.parametrize("where", ["unknown-key", "duplicate-id", "bundled-name",
                                   "missing-mesh", "choice"])
def test_every_echoed_value_is_cut_to_200_characters(where, folder):
    header = "version: 1\nobject: {mesh: box.stl, mass: 0.3}\n"
    body = f"candidates:\n  - {{id: a, {PAIR}}}\n"
    text = {"unknown-key": header + f"{LONG[:1000]}: 1\n" + body,  # YAML keys: <= 1024
            "duplicate-id": header + f"candidates:\n  - {{id: {LONG}, {PAIR}}}\n"
                                     f"  - {{id: {LONG}, {PAIR}}}\n",
            "bundled-name": header + f"gripper: {LONG}\n" + body,
            "missing-mesh": header.replace("box.stl", LONG[:250]) + body,
            "choice": header.replace("mass: 0.3", f"mass: 0.3, units: {LONG}") + body}[where]
    (folder / INPUT).write_text(text)
    result = run("validate", INPUT)
    assert result.exit_code in (1, 2), result.output
    out = result.output
    assert "x" * 200 not in out and "x" * 196 + "..." in out  # 'xxx... or xxx...
    assert len(out) < 1500, len(out)


# --------------------------------------------------------------------------------------
# Scalar aliases (item 8)

def aliased_id_file(size: int, aliases: int) -> str:
    big = "x" * size
    return ("version: 1\nobject: {mesh: box.stl, mass: 0.3}\ncandidates:\n"
            f"  - {{id: &big {big}, {PAIR}}}\n" + f"  - {{id: *big, {PAIR}}}\n" * aliases)


def test_a_1_mb_id_aliased_1500_times_gives_one_short_line(folder):
    (folder / INPUT).write_text(aliased_id_file(2**20, 1500))
    tracemalloc.start()
    try:
        result = run("score", INPUT, "--format", "json")
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert result.exit_code == 2, result.output[:300]
    assert result.stdout == ""
    # the characters bound is the file size bound: the first alias of 2^20 beyond it
    # refuses the file; the line is the anchor's
    assert result.stderr == (
        f"softgrasp: error: input.yaml: line 4, column 10: aliases expand to more than "
        f"{MAX_ALIAS_CHARS} characters (after {MAX_ALIAS_CHARS // 2**20 + 1} aliases); "
        f"refusing a file that would blow "
        f"up in memory or output\n")
    assert peak < 40 * 2**20, peak  # the 1 MB text a few times over, not 1.5 GB


@pytest.mark.parametrize("aliases,refused", [(9, False), (10, False), (11, True)])
def test_scalar_aliases_count_their_characters(aliases, refused):
    # 1,000 characters, aliased in a list and through a mapping that holds it
    text = "a: &s " + "y" * 1000 + "\nb: &m {k: *s}\nc: [" + ", ".join(["*s"] * (aliases - 1)) \
        + "]\n"
    expected = 1000 * aliases  # the mapping holds one alias and adds no other text
    if refused:
        with pytest.raises(InputError, match="aliases expand to more than 10000 characters"):
            safe_load(text, max_alias_chars=10_000)
    else:
        data = safe_load(text, max_alias_chars=10_000)
        assert sum(len(v) for v in data["c"]) + len(data["b"]["k"]) == expected
    # a mapping aliased again repeats its text, key included: 1000 + 5 * 1001 characters
    again = "a: &s " + "y" * 1000 + "\nb: &m {k: *s}\nc: [*m, *m, *m, *m, *m]\n"
    with pytest.raises(InputError, match="more than 6004 characters"):
        safe_load(again, max_alias_chars=6_004)
    assert safe_load(again, max_alias_chars=6_005)["c"][4] == {"k": "y" * 1000}
