"""Candidate files -> Job: safe loading, validation messages, overrides, schema."""

from __future__ import annotations

import io
import json
import math
import pickle
import re
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest

from pydantic import TypeAdapter

from softgrasp_cli.input import (Candidate, ContactParams, GripperSpec, InputError, PadSpec,
                                 apply_overrides, bundled, candidate_schema, key_tree,
                                 load_defaults, load_job, safe_load, schema)

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = sorted((ROOT / "configs" / "examples").glob("*.yaml"))

HEADER = """\
version: 1
object: {mesh: obj.ply, units: m, mass: 0.5}
gripper: {pad: {rectangle: [0.02, 0.03]}}
"""

TWO_PADS = """\
    contacts:
      - {point: [0, -0.03, 0.1], normal: [0, 1, 0]}
      - {point: [0, 0.03, 0.1], normal: [0, -1, 0]}
"""


@pytest.fixture
def folder(tmp_path, monkeypatch):
    """A folder with a mesh file, made the working directory so that messages name files
    as the user typed them (``bottle.yaml``)."""
    (tmp_path / "obj.ply").write_bytes(b"ply\n")  # only has to exist
    monkeypatch.chdir(tmp_path)
    return tmp_path


def write(folder: Path, text: str, name: str = "bottle.yaml") -> Path:
    """Write a file; return its path relative to the working directory when it can."""
    path = folder / name
    path.write_text(textwrap.dedent(text))
    try:
        return path.relative_to(Path.cwd())
    except ValueError:
        return path


def candidates(*bodies: str) -> str:
    """A candidates list: each body is the YAML of one candidate after `- `."""
    return "candidates:\n" + "".join(f"  - {textwrap.dedent(b).strip()}\n"
                                     .replace("\n", "\n    ").rstrip(" ") for b in bodies)


def job_text(*bodies: str, header: str = HEADER) -> str:
    return header + candidates(*bodies)


def good(cid: str = "g001") -> str:
    return f"id: {cid}\n" + textwrap.dedent(TWO_PADS)


def only_error(job) -> InputError:
    errors = job.errors
    assert len(errors) == 1, [str(e) for e in errors]
    return errors[0]


# --------------------------------------------------------------------------------------
# Examples and defaults


@pytest.mark.parametrize("path", EXAMPLES, ids=lambda p: p.name)
def test_examples_load_without_errors(path):
    job = load_job(path)
    assert job.errors == ()
    assert len(job.candidates) >= 4
    assert job.object.mesh.is_file()
    for cand in job.candidates:
        assert isinstance(cand, Candidate)


def test_bottle_example_contents():
    job = load_job(ROOT / "configs" / "examples" / "bottle.yaml")
    assert job.object.mesh == (ROOT / "meshes" / "objects" / "ycb_021_bleach_cleanser.ply")
    assert job.object.units == "m" and job.object.mass == 0.5
    assert job.gripper.pad == PadSpec(rectangle=(0.02, 0.03))
    assert (job.gripper.pad.shape, job.gripper.pad.size) == ("rectangle", (0.02, 0.03))
    ids = [c.id for c in job.candidates]
    assert len(set(ids)) == len(ids)
    for cand in job.candidates:
        assert len(cand.contacts) == 2
        a, b = cand.contacts
        # opposed pads pressing towards each other
        assert np.dot(a.normal, b.normal) == pytest.approx(-1.0)
        assert np.dot(b.point - a.point, a.normal) > 0.05


def test_one_defaults_file_in_the_package_with_the_paper_values():
    packaged = bundled.defaults_file()
    assert packaged == ROOT / "softgrasp_cli" / "data" / "defaults.yaml"
    assert not (ROOT / "configs" / "defaults.yaml").exists()
    d = load_defaults()
    assert d["contact"] == {"mu": 0.8, "f_max": 15.0, "h_max": 0.001, "stiffness": None,
                            "press": "depth", "gws": "linf", "e_n": None, "settle": False}
    assert d["gravity"] == 9.81
    # the schema shows the same defaults (they are read from the file, not written twice)
    contact = candidate_schema()["$defs"]["ContactParams"]["properties"]
    assert {k: v.get("default") for k, v in contact.items()} == d["contact"]
    assert candidate_schema()["properties"]["gravity"]["default"] == d["gravity"]


@pytest.mark.parametrize("text,match", [
    ("contact: {mu: 0.8}\ngravity: 9.81\n", r"contact: missing required key 'f_max'"),
    ("contact: {mu: 0, f_max: 15, h_max: 0.001, stiffness: null, press: depth, gws: linf, "
     "e_n: null, settle: false}\ngravity: 9.81\n", r"contact.mu: must be > 0, got 0"),
    ("contact: {}\n", "expected a mapping with keys contact and gravity"),
])
def test_bad_defaults_file(tmp_path, text, match):
    path = tmp_path / "defaults.yaml"
    path.write_text(text)
    with pytest.raises(InputError, match=match):
        load_defaults(path)


def test_contact_defaults_and_partial_contact(folder):
    job = load_job(write(folder, job_text(good())))
    assert job.contact == ContactParams(mu=0.8, f_max=15.0, h_max=0.001, stiffness=None,
                                        press="depth", gws="linf", e_n=None)
    assert job.gravity == 9.81
    text = HEADER + "contact: {mu: 0.5, stiffness: 2.0e7, press: force}\ngravity: 9.8\n" \
        + candidates(good())
    job = load_job(write(folder, text))
    assert job.contact == ContactParams(mu=0.5, f_max=15.0, h_max=0.001, stiffness=2.0e7,
                                        press="force", gws="linf", e_n=None)
    assert job.gravity == 9.8


def test_yaml_12_floats(folder):
    text = HEADER + "contact: {h_max: 1e-3, stiffness: 2.0e7, f_max: 1.5E+1}\n" \
        + candidates(good())
    job = load_job(write(folder, text))
    assert job.contact.h_max == 1e-3 and job.contact.stiffness == 2e7
    assert job.contact.f_max == 15.0


# --------------------------------------------------------------------------------------
# Whole-file errors


def test_bad_yaml_names_line_and_column(folder):
    path = write(folder, "version: 1\nobject:\n  mesh: obj.ply\n mass: 0.5\n")
    with pytest.raises(InputError, match=r"^.*bottle\.yaml: line 4, column 2: invalid YAML"):
        load_job(path)
    try:
        load_job(path)
    except InputError as e:
        assert (e.line, e.column, e.candidate, e.field) == (4, 2, None, None)


def test_bad_json_names_line_and_column(folder):
    path = write(folder, '{"version": 1,\n "object": {]}\n', "cands.json")
    with pytest.raises(InputError, match=r"cands\.json: line 2, column 13: invalid JSON"):
        load_job(path)


def test_empty_and_not_a_mapping(folder):
    with pytest.raises(InputError, match="bottle.yaml: file is empty"):
        load_job(write(folder, ""))
    with pytest.raises(InputError, match="expected a mapping with keys version, object"):
        load_job(write(folder, "- 1\n- 2\n"))


def test_file_not_found(folder):
    with pytest.raises(InputError, match="nope.yaml: file not found"):
        load_job(folder / "nope.yaml")


def test_missing_version(folder):
    text = job_text(good()).replace("version: 1\n", "")
    with pytest.raises(InputError, match="bottle.yaml: missing required key 'version'"):
        load_job(write(folder, text))


@pytest.mark.parametrize("value", ["2", "true", "'1'"])
def test_wrong_version(folder, value):
    text = job_text(good()).replace("version: 1", f"version: {value}")
    with pytest.raises(InputError, match=r"bottle.yaml: version: unsupported version .*"
                                         r"reads version 1"):
        load_job(write(folder, text))


def test_unknown_top_level_key_with_suggestion(folder):
    text = job_text(good()).replace("candidates:", "candidate:")
    with pytest.raises(InputError, match=r"unknown key 'candidate'; did you mean "
                                         r"'candidates'\? \(valid keys: version, object, "
                                         r"gripper, contact, gravity, candidates\)"):
        load_job(write(folder, text))


def test_missing_mesh(folder):
    text = job_text(good()).replace("mesh: obj.ply", "mesh: missing.stl")
    with pytest.raises(InputError, match=r"bottle.yaml: object.mesh: mesh file not found: "
                                         r".*missing\.stl"):
        load_job(write(folder, text))


def test_mesh_is_a_folder(folder):
    (folder / "d.ply").mkdir()
    text = job_text(good()).replace("mesh: obj.ply", "mesh: d.ply")
    with pytest.raises(InputError, match="object.mesh: is a folder"):
        load_job(write(folder, text))


def test_mesh_relative_to_yaml_folder(folder, monkeypatch):
    sub = folder / "a" / "b"
    sub.mkdir(parents=True)
    text = job_text(good()).replace("mesh: obj.ply", "mesh: ../../obj.ply")
    monkeypatch.chdir(sub)  # the working directory must not matter
    job = load_job(write(sub, text))
    assert job.object.mesh == (folder / "obj.ply").resolve()


def test_stdin_paths_relative_to_cwd(folder, monkeypatch):
    monkeypatch.chdir(folder)
    job = load_job("-", stdin=io.StringIO(job_text(good())))
    assert job.source == "<stdin>"
    assert job.object.mesh == (folder / "obj.ply").resolve()
    job = load_job("-", stdin=io.BytesIO(job_text(good()).encode()))
    assert len(job.valid) == 1
    with pytest.raises(InputError, match="<stdin>: object.mass: must be > 0, got -1"):
        load_job("-", stdin=io.StringIO(job_text(good()).replace("mass: 0.5", "mass: -1")))


def test_stdin_json_and_flow_yaml(folder):
    doc = {"version": 1, "object": {"mesh": "obj.ply", "mass": 0.5},
           "gripper": {"pad": {"circle": 0.01}},
           "candidates": [{"id": "j", "contacts": [{"point": [0, 0, 0],
                                                    "normal": [0, 0, 1e-0]}]}]}
    job = load_job("-", stdin=io.StringIO(json.dumps(doc)))
    assert [c.id for c in job.valid] == ["j"]
    flow = ("{version: 1, object: {mesh: obj.ply, mass: 0.5}, gripper: {pad: {circle: 0.01}},"
            " candidates: [{id: f, contacts: [{point: [0, 0, 0], normal: [0, 0, 1]}]}]}")
    assert [c.id for c in load_job("-", stdin=io.StringIO(flow)).valid] == ["f"]
    with pytest.raises(InputError, match=r"<stdin>: line 1, column \d+: invalid YAML"):
        load_job("-", stdin=io.StringIO("{version: 1, object: [}"))


UNITS_ERRORS = [
    ("inch", r"object.units: must be one of 'm', 'cm', 'mm'; got 'inch' \(str\)"),
    ("mmm", r"object.units: must be one of .*; did you mean 'mm'\?"),
]


@pytest.mark.parametrize("units,match", UNITS_ERRORS)
def test_wrong_units(folder, units, match):
    text = job_text(good()).replace("units: m", f"units: {units}")
    with pytest.raises(InputError, match=match):
        load_job(write(folder, text))


MASS_ERRORS = [
    ("-0.5", "object.mass: must be > 0, got -0.5"),
    ("0", "object.mass: must be > 0, got 0"),
    (".inf", "object.mass: must be a finite number, got inf"),
    (".nan", "object.mass: must be a finite number, got nan"),
    ("heavy", r"object.mass: must be a number, got 'heavy' \(str\)"),
    ("true", r"object.mass: must be a number, got true \(bool\)"),
]


@pytest.mark.parametrize("mass,match", MASS_ERRORS)
def test_bad_mass(folder, mass, match):
    text = job_text(good()).replace("mass: 0.5", f"mass: {mass}")
    with pytest.raises(InputError, match=match):
        load_job(write(folder, text))


CONTACT_PARAM_ERRORS = [
    ("{mu: 0}", "contact.mu: must be > 0, got 0"),
    ("{mu: -0.2}", "contact.mu: must be > 0, got -0.2"),
    ("{h_max: 0}", "contact.h_max: must be > 0, got 0"),
    ("{f_max: -1}", "contact.f_max: must be > 0, got -1"),
    ("{stiffness: 0}", "contact.stiffness: must be > 0, got 0"),
    ("{press: force}", r"contact.press: 'force' needs contact.stiffness"),
    ("{press: deep}", r"contact.press: must be one of 'depth', 'force'; got 'deep'"),
    ("{gws: l2}", r"contact.gws: must be one of 'linf', 'l1'; got 'l2'"),
    ("{e_n: -0.001}", r"contact.e_n: must be >= 0, got -0.001"),
    ("{muu: 0.5}", r"contact: unknown key 'muu'; did you mean 'mu'\? \(valid keys: mu, "
                   r"f_max, h_max, stiffness, press, gws, e_n, settle\)"),
    ("{h_max: .nan}", "contact.h_max: must be a finite number, got nan"),
    ("[0.8]", "contact: expected a mapping"),
]


@pytest.mark.parametrize("contact,match", CONTACT_PARAM_ERRORS)
def test_bad_contact_params(folder, contact, match):
    text = HEADER + f"contact: {contact}\n" + candidates(good())
    with pytest.raises(InputError, match=f"^bottle.yaml: {match}"):
        load_job(write(folder, text))


def test_contact_e_n_override_is_kept(folder):
    text = HEADER + "contact: {e_n: 0.002}\n" + candidates(good())
    assert load_job(write(folder, text)).contact.e_n == 0.002


GRAVITY_ERRORS = [
    ("0", "gravity: must be > 0, got 0"),
    ("-9.81", "gravity: must be > 0, got -9.81"),
    (".inf", "gravity: must be a finite number"),
]


@pytest.mark.parametrize("gravity,match", GRAVITY_ERRORS)
def test_bad_gravity(folder, gravity, match):
    text = HEADER + f"gravity: {gravity}\n" + candidates(good())
    with pytest.raises(InputError, match=match):
        load_job(write(folder, text))


def test_candidates_must_be_a_list(folder):
    with pytest.raises(InputError, match="candidates: expected a list of candidates"):
        load_job(write(folder, HEADER + "candidates: {id: g001}\n"))


def test_size_bound(folder):
    path = write(folder, job_text(good()))
    with pytest.raises(InputError, match="larger than the limit of 100 bytes"):
        load_job(path, max_bytes=100)
    with pytest.raises(InputError, match="<stdin>: larger than the limit of 100 bytes"):
        load_job("-", stdin=io.StringIO(job_text(good())), max_bytes=100)


def test_not_utf8(folder):
    path = folder / "bottle.yaml"
    path.write_bytes(b"version: 1\nobject: \xff\n")
    with pytest.raises(InputError, match="not UTF-8 text: byte 0xff at offset 19"):
        load_job(path)


def test_control_character_is_located():
    with pytest.raises(InputError, match=r"^x.yaml: line 2, column 5: invalid YAML: "
                                         r"unacceptable character #x0007"):
        safe_load("a: 1\nb: x\x07y\n", "x.yaml")


def test_duplicate_yaml_key_is_rejected(folder):
    text = HEADER.replace("mass: 0.5}", "mass: 0.5, mass: 5}") + candidates(good())
    with pytest.raises(InputError, match=r"line 2, column \d+: duplicate key 'mass'"):
        load_job(write(folder, text))


def test_duplicate_json_key_is_rejected(folder):
    path = write(folder, '{"version": 1, "version": 1}', "c.json")
    with pytest.raises(InputError, match="c.json: duplicate key 'version'"):
        load_job(path)


# --------------------------------------------------------------------------------------
# Alias bounds


def billion_laughs(levels: int = 9) -> str:
    lines = ['a0: &a0 ["lol","lol","lol","lol","lol","lol","lol","lol","lol","lol"]']
    for i in range(1, levels + 1):
        refs = ",".join([f"*a{i - 1}"] * 10)
        lines.append(f"a{i}: &a{i} [{refs}]")
    return "\n".join(lines) + "\n"


def test_billion_laughs_fails_fast(folder):
    path = write(folder, billion_laughs())
    start = time.perf_counter()
    with pytest.raises(InputError, match=r"bottle.yaml: line \d+, column \d+: aliases expand "
                                         r"to more than 1000000 nodes"):
        load_job(path)
    assert time.perf_counter() - start < 2.0


def test_alias_bound_is_a_parameter(folder):
    text = billion_laughs(levels=2)  # 10 + 10*11 + 10*111 nodes: about 1,200
    assert isinstance(safe_load(text), dict)
    with pytest.raises(InputError, match="aliases expand to more than 100 nodes"):
        safe_load(text, max_alias_nodes=100)


def test_recursive_alias_rejected():
    with pytest.raises(InputError, match="recursive alias"):
        safe_load("a: &a [1, *a]\n")


def test_reasonable_aliases_work(folder):
    text = HEADER + textwrap.dedent("""\
        candidates:
          - id: a
            contacts:
              - {point: [0, 0, 0], normal: [0, 0, 1], pad: &pad {circle: 0.01}}
              - {point: [0, 0, 1], normal: [0, 0, -1], pad: *pad}
          - id: b
            contacts:
              - {point: [0, 0, 0], normal: [0, 0, 1], pad: *pad}
        """)
    job = load_job(write(folder, text))
    assert [c.contacts[-1].pad for c in job.candidates] == [PadSpec(circle=0.01)] * 2


def test_deep_nesting_is_an_input_error():
    with pytest.raises(InputError, match="invalid YAML"):
        safe_load("[" * 100000 + "]" * 100000)


# --------------------------------------------------------------------------------------
# Candidate errors: isolated, named by file, candidate and field


def test_zero_normal_message_exactly(folder):
    bad = textwrap.dedent("""\
        id: g002
        contacts:
          - {point: [0, -0.03, 0.1], normal: [0, 0, 0]}
          - {point: [0, 0.03, 0.1], normal: [0, -1, 0]}
        """)
    job = load_job(write(folder, job_text(good("g001"), bad, good("g003"))))
    assert [type(c).__name__ for c in job.candidates] == ["Candidate", "InputError", "Candidate"]
    err = job.candidates[1]
    assert str(err) == ("bottle.yaml: candidate g002: candidates[1].contacts[0].normal: "
                        "must be a unit vector, got length 0")
    assert (err.candidate, err.field) == ("g002", "candidates[1].contacts[0].normal")
    assert err.file.endswith("bottle.yaml")


def contact_error(folder, contact_yaml: str, extra: str = "") -> InputError:
    bad = f"id: bad\n{extra}contacts:\n  - {contact_yaml}\n"
    return only_error(load_job(write(folder, job_text(good(), bad))))


CONTACT_FIELD_ERRORS = [
    ("{point: [0, 0, 0], normal: [0, 2, 0]}", "normal",
     r"must be a unit vector \(length within 0.0001 of 1\), got length 2"),
    ("{point: [0, 0, 0], normal: [0, 0.99, 0]}", "normal", r"got length 0.99"),
    ("{point: [0, .nan, 0], normal: [0, 1, 0]}", "point[1]", "must be a finite number, got nan"),
    ("{point: [0, 0, 0], normal: [0, -.inf, 0]}", "normal[1]",
     "must be a finite number, got -inf"),
    ("{point: [0, 0], normal: [0, 1, 0]}", "point", "expected a list of 3 numbers, got 2"),
    ("{point: 1, normal: [0, 1, 0]}", "point", r"expected a list of 3 numbers, got 1 \(int\)"),
    ("{point: [0, '1', 0], normal: [0, 1, 0]}", "point[1]", r"must be a number, got '1'"),
    ("{point: [0, 0, 0], normal: [0, 1, 0], pad_axis: [0, -3, 0]}", "pad_axis",
     "must not be parallel to normal"),
    ("{point: [0, 0, 0], normal: [0, 1, 0], pad_axis: [0, 0, 0]}", "pad_axis",
     "must be a non-zero vector"),
    ("{point: [0, 0, 0], normal: [0, 1, 0], pad: {rectangle: [0.01, -0.02]}}",
     "pad.rectangle[1]", "must be a pad size from 1e-06 to 1 m, got -0.02"),
    # pad sizes a finger can have (fields.PAD_SIZE): beyond them the pad's polygon lost its
    # area to rounding or overflowed, a traceback in score (issue 10)
    ("{point: [0, 0, 0], normal: [0, 1, 0], pad: {circle: 1.0e300}}", "pad.circle",
     "must be a pad size from 1e-06 to 1 m, got 1e[+]300"),
    ("{point: [0, 0, 0], normal: [0, 1, 0], pad: {rectangle: [1e-300, 1e-300]}}",
     "pad.rectangle[0]", "must be a pad size from 1e-06 to 1 m, got 1e-300"),
    ("{point: [0, 0, 0], normal: [0, 1, 0], pad: {circle: []}}", "pad.circle",
     r"must be a number, got \[\] \(list\)"),
    ("{point: [0, 0, 0], normal: [0, 1, 0], pad: {circle: 0.01, rectangle: [1, 1]}}", "pad",
     "give exactly one of"),
    ("{point: [0, 0, 0], normal: [0, 1, 0], pad: {square: 0.01}}", "pad",
     r"unknown key 'square'.*\(valid keys: rectangle, circle\)"),
]


@pytest.mark.parametrize("contact,field,match", CONTACT_FIELD_ERRORS)
def test_contact_field_errors(folder, contact, field, match):
    err = contact_error(folder, contact)
    assert err.candidate == "bad"
    assert err.field == f"candidates[1].contacts[0].{field}"
    assert str(err).startswith(f"bottle.yaml: candidate bad: {err.field}: ")
    assert re.search(match, err.message), str(err)


def test_unknown_contact_key_suggests(folder):
    err = contact_error(folder, "{point: [0, 0, 0], normals: [0, 1, 0]}")
    assert str(err) == ("bottle.yaml: candidate bad: candidates[1].contacts[0]: unknown key "
                        "'normals'; did you mean 'normal'? (valid keys: point, normal, "
                        "pad_axis, pad)")


def test_missing_normal(folder):
    err = contact_error(folder, "{point: [0, 0, 0]}")
    assert err.message == "missing required key 'normal'"


def test_normal_normalised_within_tolerance(folder):
    bad = ("id: n\ncontacts:\n  - {point: [0, 0, 0], normal: [0, 0.6000003, 0.8]}\n")
    job = load_job(write(folder, job_text(bad)))
    n = job.candidates[0].contacts[0].normal
    assert np.linalg.norm(n) == pytest.approx(1.0, abs=1e-15)
    assert n[1] / n[2] == pytest.approx(0.6000003 / 0.8, rel=1e-15)


def test_contact_without_any_pad(folder):
    header = HEADER.replace("gripper: {pad: {rectangle: [0.02, 0.03]}}\n", "")
    job = load_job(write(folder, job_text(good(), header=header)))
    err = only_error(job)
    assert "no pad for this contact" in str(err)
    assert err.field == "candidates[0].contacts[0].pad"
    own = ("id: own\ncontacts:\n  - {point: [0, 0, 0], normal: [0, 0, 1], pad: {circle: 0.01}}")
    job = load_job(write(folder, job_text(own, header=header)))
    assert job.errors == () and job.gripper == GripperSpec()


def test_unknown_candidate_key_suggests(folder):
    bad = good("x") + "widht: 0.1\n"
    err = only_error(load_job(write(folder, job_text(bad))))
    assert str(err) == ("bottle.yaml: candidate x: candidates[0]: unknown key 'widht'; did you "
                        "mean 'width'? (valid keys: id, contacts, pose, width, "
                        "gravity_direction)")


def test_candidate_without_id_is_named_by_index(folder):
    bad = textwrap.dedent(TWO_PADS)
    err = only_error(load_job(write(folder, job_text(good(), bad))))
    assert str(err) == ("bottle.yaml: candidate #1: candidates[1]: missing required key "
                        "'id'")
    assert err.candidate == "#1"  # no id can start with "#"


def test_candidate_not_a_mapping(folder):
    err = only_error(load_job(write(folder, job_text(good(), "[1, 2]"))))
    assert err.candidate == "#1" and "expected a mapping" in err.message


def test_integer_id_becomes_string(folder):
    job = load_job(write(folder, job_text(good("17"))))
    assert job.candidates[0].id == "17"


def test_duplicate_ids(folder):
    job = load_job(write(folder, job_text(good("a"), good("b"), good("a"), good("a"))))
    kinds = [type(c).__name__ for c in job.candidates]
    assert kinds == ["Candidate", "Candidate", "InputError", "InputError"]
    for i in (2, 3):
        err = job.candidates[i]
        assert str(err) == (f"bottle.yaml: candidate a: candidates[{i}].id: duplicate id 'a'; "
                            f"first used by candidates[0]")


def test_both_or_neither_contacts_pose(folder):
    both = good("both") + "pose: {position: [0, 0, 0], quaternion: [1, 0, 0, 0]}\nwidth: 0.1\n"
    neither = "id: neither\n"
    job = load_job(write(folder, job_text(both, neither)))
    msgs = [str(e) for e in job.errors]
    assert msgs == [
        "bottle.yaml: candidate both: candidates[0]: give exactly one of 'contacts' or "
        "'pose', got both",
        "bottle.yaml: candidate neither: candidates[1]: give exactly one of 'contacts' or "
        "'pose', got neither",
    ]


def test_width_with_contacts_rejected(folder):
    err = only_error(load_job(write(folder, job_text(good("w") + "width: 0.1\n"))))
    assert err.field == "candidates[0].width" and "pose candidates only" in err.message


def test_gravity_direction(folder):
    job = load_job(write(folder, job_text(good("g") + "gravity_direction: [0, 0, -1]\n",
                                          good("h") + "gravity_direction: [0, 0, 0]\n")))
    assert job.candidates[0].gravity_direction.tolist() == [0.0, 0.0, -1.0]
    assert str(job.candidates[1]).endswith("candidates[1].gravity_direction: must be a unit "
                                           "vector, got length 0")


def test_json_nan_names_the_field(folder):
    doc = {"version": 1, "object": {"mesh": "obj.ply", "mass": 0.5},
           "gripper": {"pad": {"circle": 0.01}},
           "candidates": [{"id": "j", "contacts": [{"point": [0, 0, float("nan")],
                                                    "normal": [0, 0, 1]}]}]}
    path = Path("c.json")
    path.write_text(json.dumps(doc))  # writes NaN, which Python's json reads back
    err = only_error(load_job(path))
    assert str(err) == ("c.json: candidate j: candidates[0].contacts[0].point[2]: must be a "
                        "finite number, got nan")
    # NaN written as a string, as some JSON writers do, is named too
    path.write_text(json.dumps(doc).replace("NaN", '"NaN"'))
    assert "must be a finite number, got 'NaN'" in str(only_error(load_job(path)))


def test_arrays_are_read_only(folder):
    job = load_job(write(folder, job_text(good())))
    with pytest.raises(ValueError):
        job.candidates[0].contacts[0].normal[0] = 1.0


def test_input_error_pickles():
    err = InputError("f.yaml", "g1", "candidates[0].id", "bad", 3, 4)
    back = pickle.loads(pickle.dumps(err))
    assert str(back) == str(err) == "f.yaml: line 3, column 4: candidate g1: candidates[0].id: bad"
    assert (back.file, back.candidate, back.field, back.message) == err.args[:4]


# --------------------------------------------------------------------------------------
# Poses and grippers


GRIPPER_FILE = """\
version: 1
name: test-jaw
fingers:
  - {pad: {rectangle: [0.02, 0.02]}, closing: [1, 0, 0], pad_axis: [0, 1, 0]}
  - {pad: {rectangle: [0.02, 0.02]}, closing: [-1, 0, 0], pad_axis: [0, -1, 0]}
"""


def pose_header(folder) -> str:
    (folder / "grippers").mkdir(exist_ok=True)
    (folder / "grippers" / "jaw.yaml").write_text(GRIPPER_FILE)
    return HEADER.replace("gripper: {pad: {rectangle: [0.02, 0.03]}}", "gripper: grippers/jaw.yaml")


def test_gripper_file_by_path(folder):
    job = load_job(write(folder, job_text(good(), header=pose_header(folder))))
    g = job.gripper
    assert g.has_fingers and g.name == "test-jaw" and g.pad is None
    assert g.path == (folder / "grippers" / "jaw.yaml").resolve()
    assert len(g.mapping["fingers"]) == 2


GRIPPER_FILE_ERRORS = [
    ("version: 1\nname: x\n", "jaw.yaml: missing required key 'fingers'"),
    ("version: 2\nname: x\nfingers: [{}]\n", "jaw.yaml: version: unsupported version 2"),
    ("version: 1\nname: x\nfingers: []\n", "jaw.yaml: fingers: expected a non-empty list"),
    ("version: 1\nname: [x]\nfingers: [{}]\n", "jaw.yaml: name: must be a non-empty string"),
    ("version: 1\nname: x\n fingers: []\n", r"jaw.yaml: line 3, column \d+: invalid YAML"),
]


@pytest.mark.parametrize("content,match", GRIPPER_FILE_ERRORS)
def test_bad_gripper_file(folder, content, match):
    header = pose_header(folder)
    (folder / "grippers" / "jaw.yaml").write_text(content)
    with pytest.raises(InputError, match=match):
        load_job(write(folder, job_text(good(), header=header)))


def test_missing_gripper_file(folder):
    header = HEADER.replace("gripper: {pad: {rectangle: [0.02, 0.03]}}", "gripper: no/such.yaml")
    with pytest.raises(InputError, match=r"bottle.yaml: gripper: gripper file not found: "
                                         r".*no/such\.yaml"):
        load_job(write(folder, job_text(good(), header=header)))


def test_unknown_bundled_gripper(folder):
    header = HEADER.replace("gripper: {pad: {rectangle: [0.02, 0.03]}}",
                            "gripper: no-such-gripper-name")
    with pytest.raises(InputError, match=r"bottle.yaml: gripper: unknown bundled gripper "
                                         r"'no-such-gripper-name'.*or give a path"):
        load_job(write(folder, job_text(good(), header=header)))


@pytest.mark.parametrize("path", sorted((ROOT / "softgrasp_cli" / "data" / "grippers")
                                       .glob("*.yaml")), ids=lambda p: p.stem)
def test_bundled_grippers_load_by_name(folder, path):
    header = HEADER.replace("{pad: {rectangle: [0.02, 0.03]}}", path.stem)
    body = "id: p\npose: {position: [0, 0, 0.1], quaternion: [1, 0, 0, 0]}\nwidth: 0.08\n"
    own = good("c").replace("0, 1, 0]}", "0, 1, 0], pad: {circle: 0.01}}").replace(
        "0, -1, 0]}", "0, -1, 0], pad: {circle: 0.01}}")
    job = load_job(write(folder, job_text(body, own, good("no-pad"), header=header)))
    assert job.gripper.has_fingers and job.gripper.path == path
    assert job.gripper.name == path.stem
    # a gripper with fingers gives explicit contacts no pad (which finger's would it be?)
    assert [e.field for e in job.errors] == ["candidates[2].contacts[0].pad"]


def test_inline_gripper_unknown_key(folder):
    header = HEADER.replace("gripper: {pad:", "gripper: {pads:")
    with pytest.raises(InputError, match=r"gripper: unknown key 'pads'; did you mean 'pad'\?"):
        load_job(write(folder, job_text(good(), header=header)))


def pose_job(folder, pose_yaml: str, width: str = "width: 0.08\n"):
    body = f"id: p\npose: {pose_yaml}\n{width}"
    return load_job(write(folder, job_text(body, header=pose_header(folder))))


def test_quaternion_pose(folder):
    s = math.sqrt(0.5)
    job = pose_job(folder, f"{{position: [0.1, 0.2, 0.3], quaternion: [{s}, 0, 0, {s}]}}")
    cand = job.candidates[0]
    assert cand.kind == "pose" and cand.width == 0.08 and cand.contacts is None
    expected = np.array([[0, -1, 0, 0.1], [1, 0, 0, 0.2], [0, 0, 1, 0.3], [0, 0, 0, 1.0]])
    np.testing.assert_allclose(cand.pose, expected, atol=1e-15)


def test_quaternion_normalised_within_tolerance(folder):
    k = 1.0 + 8e-7
    q = np.array([0.5, 0.5, -0.5, 0.5]) * k
    job = pose_job(folder, f"{{position: [0, 0, 0], quaternion: {q.tolist()}}}")
    r = job.candidates[0].pose[:3, :3]
    np.testing.assert_allclose(r.T @ r, np.eye(3), atol=1e-15)
    assert np.linalg.det(r) == pytest.approx(1.0, abs=1e-15)


QUATERNION_ERRORS = [
    ("[1.1, 0, 0, 0]", r"pose.quaternion: must be a unit quaternion \(w, x, y, z\) \(length "
                       r"within 0.0001 of 1\), got length 1.1"),
    ("[0, 0, 0, 0]", r"pose.quaternion: must be a unit quaternion \(w, x, y, z\), got length 0"),
    ("[1, 0, 0]", "pose.quaternion: expected a list of 4 numbers, got 3"),
]


@pytest.mark.parametrize("q,match", QUATERNION_ERRORS)
def test_bad_quaternion(folder, q, match):
    err = only_error(pose_job(folder, f"{{position: [0, 0, 0], quaternion: {q}}}"))
    assert err.candidate == "p"
    assert re.search(match, str(err)), str(err)


def test_matrix_pose(folder):
    m = [[0, -1, 0, 0.1], [1, 0, 0, 0.2], [0, 0, 1, 0.3], [0, 0, 0, 1]]
    job = pose_job(folder, f"{{matrix: {m}}}")
    np.testing.assert_allclose(job.candidates[0].pose, m, atol=1e-15)


MATRIX_ERRORS = [
    ([[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, -1, 0], [0, 0, 0, 1]],
     "pose.matrix: rotation part must have determinant \\+1, got -1 \\(a reflection\\)"),
    ([[1, 0.1, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]],
     "pose.matrix: rotation part must be orthonormal"),
    ([[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 1, 1]],
     r"pose.matrix\[3\]: last row must be \[0, 0, 0, 1\]"),
    ([[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0]], "pose.matrix: expected a 4x4 matrix"),
]


@pytest.mark.parametrize("m,match", MATRIX_ERRORS)
def test_bad_matrix(folder, m, match):
    err = only_error(pose_job(folder, f"{{matrix: {m}}}"))
    assert re.search(match, str(err)), str(err)


def test_pose_needs_width(folder):
    err = only_error(pose_job(folder, "{position: [0, 0, 0], quaternion: [1, 0, 0, 0]}",
                              width=""))
    assert "missing required key 'width'" in str(err)
    err = only_error(pose_job(folder, "{position: [0, 0, 0], quaternion: [1, 0, 0, 0]}",
                              width="width: 0\n"))
    assert str(err).endswith("candidates[0].width: must be > 0, got 0")


def test_pose_with_both_forms(folder):
    err = only_error(pose_job(folder, "{position: [0, 0, 0], quaternion: [1, 0, 0, 0], "
                                      "matrix: [[1]]}"))
    assert "not both" in err.message


def test_pose_needs_a_gripper_with_fingers(folder):
    body = "id: p\npose: {position: [0, 0, 0], quaternion: [1, 0, 0, 0]}\nwidth: 0.08\n"
    err = only_error(load_job(write(folder, job_text(body))))
    assert err.field == "candidates[0].pose" and "gripper with fingers" in err.message


# --------------------------------------------------------------------------------------
# Overrides


def test_overrides_applied_before_validation(folder):
    path = write(folder, job_text(good()))
    job = load_job(path, ["contact.mu=0.5", "gravity=9.8", "contact.stiffness=2e7",
                          "object.center_of_mass=[0, 0, 0.1]"])
    assert job.contact.mu == 0.5 and job.gravity == 9.8 and job.contact.stiffness == 2e7
    assert job.object.center_of_mass.tolist() == [0.0, 0.0, 0.1]


def test_override_fixes_a_candidate_field(folder):
    bad = good("b").replace("normal: [0, 1, 0]", "normal: [0, 0, 0]")
    path = write(folder, job_text(bad))
    assert len(load_job(path).errors) == 1
    job = load_job(path, ["candidates[0].contacts[0].normal=[0,1,0]"])
    assert job.errors == () and job.candidates[0].contacts[0].normal.tolist() == [0, 1, 0]
    job = load_job(path, ["candidates.0.contacts.0.normal.1=1"])
    assert job.errors == ()


def test_override_does_not_touch_the_input_or_aliases():
    raw = {"version": 1, "contact": {"mu": 0.8}, "candidates": []}
    shared = [0, 0, 1]
    raw["candidates"] = [{"id": "a", "contacts": [{"point": shared, "normal": shared}]},
                         {"id": "b", "contacts": [{"point": shared, "normal": shared}]}]
    out = apply_overrides(raw, ["contact.mu=0.3", "candidates[1].contacts[0].normal=[1,0,0]"])
    assert raw["contact"]["mu"] == 0.8 and shared == [0, 0, 1]
    assert out["contact"]["mu"] == 0.3
    assert out["candidates"][0]["contacts"][0]["normal"] == [0, 0, 1]
    assert out["candidates"][1]["contacts"][0]["normal"] == [1, 0, 0]


def test_override_creates_missing_sections():
    out = apply_overrides({"version": 1}, ["contact.press=force", "gripper.pad.circle=0.01"])
    assert out["contact"] == {"press": "force"}
    assert out["gripper"] == {"pad": {"circle": 0.01}}


@pytest.mark.parametrize("item,match", [
    ("contact.muu=0.5", r"contact.muu: unknown key 'muu' in --set 'contact.muu=0.5'; did you "
                        r"mean 'mu'\? \(valid keys: mu, f_max"),
    ("gravty=9", r"gravty: unknown key 'gravty' .*did you mean 'gravity'\?"),
    ("contact.mu", r"--set: expected key=value, got 'contact.mu'"),
    ("=3", r"--set: expected key=value"),
    ("candidates[5].width=0.1", r"index 5 out of range: candidates has 1 entries"),
    ("candidates.width=0.1", r"candidates is a list; it has no key 'width'"),
    ("gravity.x=1", r"gravity is a value; it has no key 'x'"),
    ("contact..mu=1", r"bad key in --set"),
    ("contact.mu=[1, 2", r"^bottle.yaml: contact.mu: cannot read the value '\[1, 2' of --set "
                         r"'contact.mu=\[1, 2' as YAML: invalid YAML"),
])
def test_bad_overrides(folder, item, match):
    path = write(folder, job_text(good()))
    with pytest.raises(InputError, match=match):
        load_job(path, [item])


def test_override_into_a_gripper_name_is_refused():
    with pytest.raises(InputError, match=r"gripper is 'parallel-jaw' \(str\), not a mapping; "
                                         r"set gripper=\.\.\. to replace it"):
        apply_overrides({"gripper": "parallel-jaw"}, ["gripper.pad.circle=0.01"])


def test_override_values_then_validated(folder):
    path = write(folder, job_text(good()))
    with pytest.raises(InputError, match="bottle.yaml: contact.mu: must be > 0, got -1"):
        load_job(path, ["contact.mu=-1"])


# --------------------------------------------------------------------------------------
# Schema


def _schema_tree(node: dict, root: dict):
    """The key tree a JSON Schema states: a dict for an object, a one-item list for an
    array of objects, None for a value (the form of ``overrides.key_tree``)."""
    if "$ref" in node:
        return _schema_tree(root["$defs"][node["$ref"].rsplit("/", 1)[-1]], root)
    arms = node.get("anyOf") or node.get("oneOf")
    if arms and "properties" not in node:
        merged: dict = {}
        for arm in arms:
            sub = _schema_tree(arm, root)
            if isinstance(sub, list):
                return sub
            merged.update(sub or {})
        return merged or None
    if node.get("type") == "array" and isinstance(node.get("items"), dict):
        sub = _schema_tree(node["items"], root)
        return [sub] if sub is not None else None
    if "properties" in node:
        return {k: _schema_tree(v, root) for k, v in node["properties"].items()}
    return None


def test_schema_and_set_tree_name_the_same_keys_in_the_same_order():
    schema_ = json.loads(json.dumps(candidate_schema()))  # serialisable
    assert schema_["$schema"] == "https://json-schema.org/draft/2020-12/schema"
    assert _schema_tree(schema_, schema_) == key_tree()
    assert list(key_tree()) == ["version", "object", "gripper", "contact", "gravity",
                                "candidates"]
    assert schema_["required"] == ["version", "object", "candidates"]
    props = schema_["properties"]
    assert props["object"]["$ref"].endswith("ObjectSpec")
    obj = schema_["$defs"]["ObjectSpec"]["properties"]
    assert obj["units"]["enum"] == ["m", "cm", "mm"] and obj["units"]["default"] == "m"
    contact = schema_["$defs"]["ContactParams"]["properties"]
    assert contact["press"]["enum"] == ["depth", "force"]
    assert contact["gws"]["enum"] == ["linf", "l1"]


def test_set_reaches_an_inline_gripper_file():
    out = apply_overrides({"gripper": {"version": 1, "name": "g", "fingers": [{}]}},
                          ["gripper.fingers[0].closing=[1, 0, 0]", "gripper.max_width=0.1"])
    assert out["gripper"]["fingers"][0]["closing"] == [1, 0, 0]
    assert out["gripper"]["max_width"] == 0.1


# --------------------------------------------------------------------------------------
# Properties


def _hamilton(a, b):
    w1, x1, y1, z1 = a
    w2, x2, y2, z2 = b
    return np.array([w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
                     w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
                     w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
                     w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2])


def test_quaternion_matrix_matches_hamilton_product():
    rng = np.random.default_rng(483)
    for _ in range(200):
        q = rng.normal(size=4)
        q /= np.linalg.norm(q)
        scaled = q * (1.0 + rng.uniform(-9e-7, 9e-7))  # inside the tolerance
        pose = TypeAdapter(schema.Pose).validate_python({"position": [0, 0, 0],
                                                          "quaternion": scaled.tolist()})
        v = rng.normal(size=3)
        rotated = _hamilton(_hamilton(q, np.r_[0.0, v]), q * [1, -1, -1, -1])[1:]
        np.testing.assert_allclose(pose[:3, :3] @ v, rotated, atol=1e-12)
        np.testing.assert_allclose(pose[:3, :3].T @ pose[:3, :3], np.eye(3), atol=1e-14)
