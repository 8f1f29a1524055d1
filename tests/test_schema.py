"""The JSON Schemas (``softgrasp schema``, ``softgrasp schema --gripper``) checked by the
``jsonschema`` library against what softgrasp reads, the files read as YAML 1.2 readers
(editors) read them: ruamel.yaml, not softgrasp's own reader.

Every bundled example and gripper passes; every bad input of the suite (``bad_inputs.BAD``)
whose fault a schema can state fails; the rest are listed with the reason a schema cannot
see them, and the schema must pass those (else they belong to the first group).
"""

from __future__ import annotations

import json
import math
import re
from pathlib import Path

import jsonschema
import pytest
import trimesh
from click.testing import CliRunner
from ruamel.yaml import YAML

from bad_inputs import BAD, INPUT
from softgrasp_cli.cli.main import cli
from softgrasp_cli.input import candidate_schema, gripper_schema, safe_load, schema

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = sorted((ROOT / "configs" / "examples").glob("*.yaml"))
GRIPPERS = sorted((ROOT / "softgrasp_cli" / "data" / "grippers").glob("*.yaml"))


def yaml12(text: str):
    """A document as a YAML 1.2 reader reads it."""
    return YAML(typ="safe", pure=True).load(text)


def validator(name: str):
    schema = gripper_schema() if name.endswith("jaw.yaml") else candidate_schema()
    cls = jsonschema.validators.validator_for(schema)
    cls.check_schema(schema)
    return cls(schema)


@pytest.fixture
def folder(tmp_path, monkeypatch):
    box = trimesh.creation.box([0.06, 0.04, 0.10])
    (tmp_path / "obj.ply").write_bytes(box.export(file_type="ply"))
    (tmp_path / "box.stl").write_bytes(box.export(file_type="stl"))
    (tmp_path / "broken.ply").write_bytes(b"ply\nthis is not a mesh\n")
    monkeypatch.chdir(tmp_path)
    return tmp_path


def test_the_schemas_are_valid_draft_2020_12_and_printed_by_the_cli():
    for declared, args in ((candidate_schema(), ["schema"]),
                           (gripper_schema(), ["schema", "--gripper"])):
        jsonschema.Draft202012Validator.check_schema(declared)
        result = CliRunner().invoke(cli, args)
        assert result.exit_code == 0 and json.loads(result.stdout) == declared


@pytest.mark.parametrize("path", EXAMPLES, ids=lambda p: p.name)
def test_every_example_passes(path):
    document = yaml12(path.read_text())
    assert list(validator(path.name).iter_errors(document)) == []
    # and the schema does see a fault in it
    document["candidates"][0]["normals"] = [0, 0, 1]
    assert not validator(path.name).is_valid(document)


@pytest.mark.parametrize("path", GRIPPERS, ids=lambda p: p.stem)
def test_every_bundled_gripper_passes(path):
    schema = gripper_schema()
    document = yaml12(path.read_text())
    jsonschema.validate(document, schema)
    document["fingers"][0]["closing"] = "inwards"
    assert not jsonschema.Draft202012Validator(schema).is_valid(document)


SCHEMA_CAN = [b for b in BAD if b.beyond_schema is None]
BEYOND = [b for b in BAD if b.beyond_schema is not None]


def test_most_bad_inputs_are_faults_a_schema_states():
    assert len(SCHEMA_CAN) >= 50 and len(BEYOND) >= 25
    # the reasons a schema cannot see the rest, each named
    assert {b.beyond_schema for b in BEYOND} >= {
        "a unit length is not a JSON Schema rule", "files on disk are not in the text",
        "NaN and infinity are numbers to a JSON Schema",
        "what a candidate needs depends on its gripper, another document"}


@pytest.mark.parametrize("case", SCHEMA_CAN, ids=lambda b: b.name)
def test_the_schema_rejects_what_softgrasp_rejects(case, folder):
    case.build(folder)
    document = yaml12((folder / case.faulty).read_text())
    assert not validator(case.faulty).is_valid(document)


def _readable(text: str):
    try:
        return True, yaml12(text)
    except Exception:  # ruamel's own errors: not a document a schema could see
        return False, None


@pytest.mark.parametrize("case", BEYOND, ids=lambda b: b.name)
def test_what_is_beyond_a_schema_passes_it(case, folder):
    case.build(folder)
    try:
        text = (folder / case.faulty).read_text()
    except UnicodeDecodeError:
        return  # not text at all
    ok, document = _readable(text)
    if not ok:
        assert case.beyond_schema in ("the text is not a readable document",
                                      "YAML 1.2 readers refuse duplicate keys before a "
                                      "schema sees them")
        return
    assert list(validator(case.faulty).iter_errors(document)) == [], case.beyond_schema


YAML12 = [
    # (text of a value, what YAML 1.2 reads)
    ("yes", "yes"), ("no", "no"), ("on", "on"), ("1e-3", 1e-3), ("2.0e7", 2e7),
    ("1.5E+1", 15.0), ("017", 17), ("0o17", 15), ("0x1f", 31), ("12:30", "12:30"),
    ("+.5e+3", 500.0), ("-.inf", -math.inf), ("~", None), ("Null", None), ("TRUE", True),
    ("1_000", 1000), ("3.", 3.0),
]


@pytest.mark.parametrize("text,value", YAML12, ids=[t for t, _ in YAML12])
def test_softgrasp_reads_yaml_as_yaml_12_readers_do(text, value):
    assert yaml12(f"v: {text}")["v"] == value
    assert safe_load(f"v: {text}")["v"] == value


@pytest.mark.parametrize("cid", ["yes", "12:30", "017", "off"])
def test_tool_and_schema_accept_the_same_tricky_ids(cid, folder):
    (folder / INPUT).write_text(
        f"version: 1\nobject: {{mesh: box.stl, mass: 0.3}}\ngripper: {{pad: {{circle: 0.01}}}}\n"
        f"contact: {{h_max: 1e-3}}\n"
        f"candidates:\n  - {{id: {cid}, contacts: [{{point: [-0.04, 0, 0], normal: [1, 0, 0]}}]}}\n")
    document = yaml12((folder / INPUT).read_text())
    assert validator(INPUT).is_valid(document)
    result = CliRunner().invoke(cli, ["score", INPUT, "--format", "json"])
    assert result.exit_code == 0, result.output
    (record,) = json.loads(result.stdout)
    assert record["id"] == str(document["candidates"][0]["id"]) and record["status"] == "ok"


# --------------------------------------------------------------------------------------
# docs/input.md: one table per part of a file, the declaration's fields in order


DOC_TABLES = {
    ("Candidate file", "The file"): schema.CandidateFile,
    ("Candidate file", "`object`"): schema.ObjectSpec,
    ("Candidate file", "`contact`"): schema.ContactParams,
    ("Candidate file", "`gripper: {pad: ...}`"): schema.InlineGripper,
    ("Candidate file", "A pad"): schema.PadSpec,
    ("Candidate file", "`candidates[i]`"): schema.Candidate,
    ("Candidate file", "`candidates[i].contacts[k]`"): schema.ContactSpec,
    ("Candidate file", "`candidates[i].pose`"): schema.PoseSpec,
    ("Candidate file", "`candidates: {file: ...}`"): schema.ArrayReference,
    ("Gripper file", "The file"): schema.GripperFile,
    ("Gripper file", "`palm`"): schema.PalmSpec,
    ("Gripper file", "`fingers[k]`"): schema.FingerSpec,
    ("URDF grippers", "The gripper"): schema.UrdfSpec,
    ("URDF grippers", "`frame`"): schema.UrdfFrame,
}


def doc_tables() -> dict:
    """``{(section, subsection): [(field, default), ...]}`` of docs/input.md."""
    out: dict = {}
    section = sub = None
    for line in (ROOT / "docs" / "input.md").read_text().splitlines():
        if line.startswith("## "):
            section, sub = line[3:], None
        elif line.startswith("### "):
            sub = line[4:]
        elif line.startswith("| `") and sub is not None:
            cells = [c.strip() for c in line.strip("|").split("|")]
            out.setdefault((section, sub), []).append((cells[0].strip("`"), cells[1]))
    return out


def documented_default(field) -> str:
    if field.is_required():
        return "required"
    value = field.default
    if value is None:
        return "—"
    return f"`{json.dumps(list(value) if isinstance(value, tuple) else value)}`"


def test_docs_list_every_field_with_its_default():
    tables = doc_tables()
    assert set(tables) == set(DOC_TABLES)
    for key, model in DOC_TABLES.items():
        expected = [(n, documented_default(f)) for n, f in model.model_fields.items()]
        assert tables[key] == expected, key


def test_docs_list_every_bundled_gripper():
    text = (ROOT / "docs" / "input.md").read_text()
    rows = text.split("## Bundled grippers", 1)[1]
    assert sorted(re.findall(r"^\| `([\w-]+)` \|", rows, re.M)) == [p.stem for p in GRIPPERS]
    for path in GRIPPERS:
        widest = yaml12(path.read_text())["max_width"]
        assert f"| {widest:g} m |" in rows
