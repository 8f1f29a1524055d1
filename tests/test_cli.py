"""``softgrasp`` on the command line: pipelines, streaming, kill and resume, workers, input
errors and exit codes, ``validate``, ``schema``, help, ``--set``.

Expected values come from outside the code under test: the closed form of two opposed pads
placed symmetrically about the centre of mass (L-infinity budget, docs/quality.md:
``Q = mu f_max / sqrt(mu^2 + 1/4)``), the paper's Fig. 10 ordering, an uninterrupted run of
the same batch, the same file written another way (``--set`` vs. the file itself).
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
import shlex
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import trimesh
import yaml
from click.testing import CliRunner

from softgrasp_cli.cli.main import cli

from batches import can_batch, env, softgrasp_argv

ROOT = Path(__file__).resolve().parents[1]
BAR_EXAMPLE = ROOT / "configs" / "examples" / "bar_fig10.yaml"

MU, F_MAX = 0.8, 15.0  # the defaults (softgrasp_cli/data/defaults.yaml)


def q_symmetric(mu: float, f_max: float = F_MAX) -> float:
    """Q of two opposed pads symmetric about the centre of mass (L-infinity budget)."""
    return mu * f_max / math.sqrt(mu * mu + 0.25)


# --------------------------------------------------------------------------------------
# Helpers


def run(*args, input=None, cwd=None, timeout=120) -> subprocess.CompletedProcess:
    """``softgrasp ARGS`` in a subprocess."""
    return subprocess.run(softgrasp_argv(*args), input=input, capture_output=True, text=True,
                          cwd=cwd, env=env(), timeout=timeout)


def invoke(*args, input=None):
    """``softgrasp ARGS`` in-process; the result has ``exit_code``, ``stdout``, ``stderr``."""
    return CliRunner().invoke(cli, [str(a) for a in args], input=input)


def write_yaml(path: Path, doc: dict) -> Path:
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    return path


def pair(z: float, half: float = 0.04, pad=None) -> list:
    """Two opposed pads along x at height z, about the box's centre of mass (the origin)."""
    a = {"point": [-half, 0.0, z], "normal": [1.0, 0.0, 0.0]}
    b = {"point": [half, 0.0, z], "normal": [-1.0, 0.0, 0.0]}
    if pad is not None:
        a["pad"] = b["pad"] = pad
    return [a, b]


def box_doc(mesh: Path, candidates: list, **top) -> dict:
    doc = {"version": 1, "object": {"mesh": str(mesh), "units": "m", "mass": 0.3},
           "gripper": {"pad": {"rectangle": [0.02, 0.02]}}}
    doc.update(top)
    doc["candidates"] = candidates
    return doc


def records_by_id(jsonl_text: str) -> dict:
    return {r["id"]: r for r in map(json.loads, jsonl_text.splitlines())}


@pytest.fixture(scope="module")
def box(tmp_path_factory) -> Path:
    """A 60 x 40 x 100 mm box about the origin (its centre of mass), metres."""
    path = tmp_path_factory.mktemp("mesh") / "box.stl"
    trimesh.creation.box([0.06, 0.04, 0.10]).export(path)
    return path


@pytest.fixture(scope="module")
def batch(tmp_path_factory) -> Path:
    """120 candidates on the can: long enough (seconds) to kill a run midway."""
    return write_yaml(tmp_path_factory.mktemp("batch") / "can120.yaml", can_batch(120))


# --------------------------------------------------------------------------------------
# Pipelines


def test_stdin_dash_with_absolute_mesh_to_stdout(box):
    doc = box_doc(box, [{"id": "sym", "contacts": pair(0.0)},
                        {"id": "high", "contacts": pair(0.03)}])
    proc = run("score", "-", input=yaml.safe_dump(doc, sort_keys=False))
    assert proc.returncode == 0, proc.stderr
    assert proc.stderr == ""  # no progress bar, no log, in a pipeline
    rows = list(csv.DictReader(io.StringIO(proc.stdout)))
    assert [r["id"] for r in rows] == ["sym", "high"]
    assert [r["status"] for r in rows] == ["ok", "ok"]
    assert float(rows[0]["q"]) == pytest.approx(q_symmetric(MU), rel=1e-6)
    assert float(rows[0]["contact_area_1"]) == pytest.approx(0.02 * 0.02, rel=1e-9)
    assert float(rows[1]["q"]) < float(rows[0]["q"])  # off the centre of mass: weaker


def test_stdin_mesh_path_is_relative_to_the_working_directory(box, tmp_path, monkeypatch):
    shutil.copy(box, tmp_path / "box.stl")
    text = yaml.safe_dump(box_doc(Path("box.stl"), [{"id": "sym", "contacts": pair(0.0)}]))
    proc = run("score", "-", "--format", "jsonl", input=text, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    (rec,) = map(json.loads, proc.stdout.splitlines())
    assert rec["status"] == "ok" and rec["q"] == pytest.approx(q_symmetric(MU), rel=1e-6)
    # elsewhere, the same text names a mesh that is not there
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)
    result = invoke("score", "-", input=text)
    assert result.exit_code == 2
    assert "<stdin>: object.mesh: mesh file not found" in result.stderr
    assert str(elsewhere) in result.stderr
    assert result.stdout == ""


#: Reads CSV on stdin with the csv module and prints "id<TAB>q" for the stable rows.
STABLE_IDS_AND_Q = ("import csv, sys\n"
                    "for row in csv.DictReader(sys.stdin):\n"
                    "    if row['stable'] == 'true':\n"
                    "        print(row['id'], row['q'], sep='\\t')\n")


@pytest.mark.skipif(shutil.which("bash") is None, reason="needs bash")
def test_pipeline_through_a_csv_reader_and_sort(tmp_path):
    """The paper's Fig. 10 bar: Q falls as the grasp moves out from the centre of mass.

    The bar's file gains a candidate whose id holds a comma and a quote, and one whose error
    text holds commas: a reader that split lines on commas would misplace their columns.
    """
    doc = yaml.safe_load(BAR_EXAMPLE.read_text())
    doc["object"]["mesh"] = str((BAR_EXAMPLE.parent / doc["object"]["mesh"]).resolve())
    doc["candidates"].insert(1, {"id": 'at 0, "centre"', "contacts": doc["candidates"][0]["contacts"]})
    doc["candidates"].append({"id": "bad", "contacts": [{"point": [0, 0.05, 0], "normal": [0, 0, 0]},
                                                       {"point": [0, -0.05, 0], "normal": [0, 1, 0]}]})
    source = write_yaml(tmp_path / "bar.yaml", doc)
    cmd = shlex.join(softgrasp_argv("score", "-"))
    reader = shlex.join([sys.executable, "-c", STABLE_IDS_AND_Q])
    rows = tmp_path / "rows.csv"
    script = (f"set -o pipefail; {cmd} < {shlex.quote(str(source))} "
              f"| tee {shlex.quote(str(rows))} | {reader} | sort -t \"$(printf '\\t')\" -k2,2 -g -r")
    proc = subprocess.run(["bash", "-c", script], capture_output=True, text=True, env=env(),
                          cwd=tmp_path, timeout=120)
    assert proc.returncode == 0, proc.stderr
    stable = [line.split("\t") for line in proc.stdout.splitlines()]
    # m g = 4.9 N: the grasps out to 6 cm hold the bar (Q 12.7, 8.6, 6.4, 5.1 N), 8 cm and beyond do not
    assert [i for i, _ in stable][2:] == ["d020mm", "d040mm", "d060mm"]
    assert sorted(i for i, _ in stable[:2]) == sorted(['at 0, "centre"', "d000mm"])
    assert float(stable[0][1]) == pytest.approx(q_symmetric(0.8), rel=1e-6)  # 12.72 N
    # every row has the header's width, quoted fields and all
    table = list(csv.reader(io.StringIO(rows.read_text())))
    assert {len(row) for row in table} == {len(table[0])}
    bad = dict(zip(table[0], table[-1]))
    assert bad["status"] == "error" and bad["reason_code"] == "invalid_input" and "," in bad["error"]


def test_json_is_a_list_in_input_order(box, tmp_path):
    doc = box_doc(box, [{"id": f"z{k}", "contacts": pair(0.01 * k)} for k in range(3)])
    path = write_yaml(tmp_path / "three.yaml", doc)
    result = invoke("score", path, "--format", "json")
    assert result.exit_code == 0, result.output
    data = json.loads(result.stdout)
    assert isinstance(data, list) and [r["id"] for r in data] == ["z0", "z1", "z2"]
    assert data[0]["q"] == pytest.approx(q_symmetric(MU), rel=1e-6)
    assert data[0]["mg"] == pytest.approx(0.3 * 9.81)
    assert len(data[0]["fingers"]) == 2 and len(data[0]["fingers"][0]["cop"]) == 3
    # to a file (its suffix picks the format), the same document
    out = tmp_path / "out.json"
    assert invoke("score", path, "-o", out).exit_code == 0
    assert json.loads(out.read_text()) == data


def test_jsonl_one_object_per_line(box, tmp_path):
    doc = box_doc(box, [{"id": f"z{k}", "contacts": pair(0.01 * k)} for k in range(4)])
    path = write_yaml(tmp_path / "four.yaml", doc)
    result = invoke("score", path, "--format", "jsonl")
    assert result.exit_code == 0, result.output
    assert result.stdout.endswith("\n")
    lines = result.stdout.splitlines()
    assert len(lines) == 4
    records = [json.loads(line) for line in lines]
    assert all(isinstance(r, dict) for r in records)
    assert [r["id"] for r in records] == ["z0", "z1", "z2", "z3"]
    as_json = json.loads(invoke("score", path, "--format", "json").stdout)
    assert records == as_json


def test_jsonl_to_stdout_is_flushed_record_by_record(batch):
    proc = subprocess.Popen(softgrasp_argv("score", batch, "--format", "jsonl"),
                            stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True,
                            env=env())
    try:
        first = proc.stdout.readline()
        still_running = proc.poll() is None
    finally:
        proc.kill()
        proc.wait(timeout=30)
        proc.stdout.close()
    assert json.loads(first)["id"] == "c000"
    assert still_running, "the first record came only when the whole batch was done"


# --------------------------------------------------------------------------------------
# Kill, resume, workers


def test_sigkill_midway_then_resume_loses_and_repeats_nothing(batch, tmp_path):
    total = 120
    reference = tmp_path / "reference.jsonl"
    proc = run("score", batch, "-o", reference, "--workers", "2")
    assert proc.returncode == 0, proc.stderr
    ref_lines = reference.read_text().splitlines(keepends=True)
    assert len(ref_lines) == total

    out = tmp_path / "out.jsonl"
    killed = subprocess.Popen(softgrasp_argv("score", batch, "-o", out),
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env())
    try:
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and killed.poll() is None:
            if out.exists() and out.read_bytes().count(b"\n") >= 15:
                break
            time.sleep(0.02)
        assert killed.poll() is None, "the batch ended before it could be killed"
        os.kill(killed.pid, signal.SIGKILL)
    finally:
        killed.kill()  # no-op when it is already dead
        killed.wait(timeout=30)
    assert killed.returncode == -signal.SIGKILL
    written = out.read_bytes()
    done = written.count(b"\n")
    assert 15 <= done < total
    if written.endswith(b"\n"):  # as if killed while writing the next record
        with open(out, "ab") as f:
            f.write(ref_lines[done].encode()[: len(ref_lines[done]) // 2])

    proc = run("score", batch, "-o", out, "--resume", "--workers", "2")
    assert proc.returncode == 0, proc.stderr
    text = out.read_text()
    assert text.endswith("\n")
    ids = [json.loads(line)["id"] for line in text.splitlines()]
    assert sorted(ids) == sorted(set(ids)) and len(ids) == total
    assert ids == [f"c{i:03d}" for i in range(total)]
    assert records_by_id(text) == records_by_id(reference.read_text())
    assert text == reference.read_text()  # byte for byte


def test_workers_give_byte_identical_output(box, tmp_path):
    """40 candidates over two files (two meshes), every status: same bytes for 1 and 2."""
    poses = []
    for k in range(16):
        z = 0.0 + 0.005 * k  # up to z = 0.075: palm collisions low, no contact high
        poses.append({"id": f"p{k:02d}", "width": [0.08, 0.05, 0.09][k % 3],
                      "pose": {"position": [0.0, 0.002 * (k % 4), z], "quaternion": [0, 1, 0, 0]}})
    poses.append({"id": "bad-quat", "width": 0.08,
                  "pose": {"position": [0, 0, 0.025], "quaternion": [0, 2, 0, 0]}})
    poses.append({"id": "bad-key", "width": 0.08, "widht": 0.08,
                  "pose": {"position": [0, 0, 0.025], "quaternion": [0, 1, 0, 0]}})
    poses.append({"id": "pad", "contacts": pair(0.0, pad={"rectangle": [0.018, 0.04]})})
    poses.append({"id": "wide", "width": 0.2,
                  "pose": {"position": [0, 0, 0.025], "quaternion": [0, 1, 0, 0]}})
    a = write_yaml(tmp_path / "a.yaml", box_doc(box, poses, gripper="parallel-jaw"))
    b_doc = can_batch(20)
    b_doc["candidates"][3]["contacts"][0]["normal"] = [0.0, 0.0, 0.0]
    b = write_yaml(tmp_path / "b.yaml", b_doc)
    outputs = {}
    for fmt in ("csv", "jsonl"):
        for workers in (1, 2):
            out = tmp_path / f"w{workers}.{fmt}"
            result = invoke("score", a, b, "-o", out, "--workers", workers)
            assert result.exit_code == 0, result.output
            outputs[fmt, workers] = out.read_bytes()
        assert outputs[fmt, 1] == outputs[fmt, 2]
    records = [json.loads(line) for line in outputs["jsonl", 1].decode().splitlines()]
    assert [r["id"] for r in records] == ([p["id"] for p in poses]
                                          + [c["id"] for c in b_doc["candidates"]])
    statuses = {r["status"] for r in records}
    assert statuses == {"ok", "collision", "no_contact", "error"}
    rows = list(csv.DictReader(io.StringIO(outputs["csv", 1].decode())))
    assert [r["id"] for r in rows] == [r["id"] for r in records]


# --------------------------------------------------------------------------------------
# Whole-file input errors: exit 2, the message on stderr, no records


WHOLE_FILE_ERRORS = {
    # name: (mutation of the good document, or raw text; substrings of the message)
    "bad-yaml": ("version: 1\nobject: {mesh: box.stl, mass: 0.3\ncandidates: []\n",
                 ["line 3, column", "invalid YAML"]),
    "missing-mesh": (lambda d: d["object"].update(mesh="nothere.stl"),
                     ["object.mesh", "mesh file not found", "nothere.stl"]),
    "unreadable-mesh": (lambda d: d["object"].update(mesh="broken.ply"),
                        ["object.mesh", "cannot read mesh"]),
    "wrong-units": (lambda d: d["object"].update(units="inch"),
                    ["object.units", "'m', 'cm', 'mm'", "inch"]),
    "negative-mass": (lambda d: d["object"].update(mass=-0.3),
                      ["object.mass", "must be > 0", "-0.3"]),
    "nan-mass": (lambda d: d["object"].update(mass=float("nan")),
                 ["object.mass", "finite"]),
    "inf-f_max": (lambda d: d.update(contact={"f_max": float("inf")}),
                  ["contact.f_max", "finite"]),
    "zero-mu": (lambda d: d.update(contact={"mu": 0}), ["contact.mu", "must be > 0, got 0"]),
    "negative-mu": (lambda d: d.update(contact={"mu": -0.5}),
                    ["contact.mu", "must be > 0, got -0.5"]),
    "zero-h_max": (lambda d: d.update(contact={"h_max": 0.0}),
                   ["contact.h_max", "must be > 0, got 0"]),
    "negative-h_max": (lambda d: d.update(contact={"h_max": -0.001}),
                       ["contact.h_max", "must be > 0, got -0.001"]),
    "unknown-top-key": (lambda d: d.update(gravty=9.8),
                        ["unknown key 'gravty'", "did you mean 'gravity'?"]),
    "unknown-object-key": (lambda d: d["object"].update(unit="m"),
                           ["object: unknown key 'unit'", "did you mean 'units'?"]),
    "unknown-contact-key": (lambda d: d.update(contact={"muu": 0.5}),
                            ["contact: unknown key 'muu'", "did you mean 'mu'?"]),
}


@pytest.mark.parametrize("case", sorted(WHOLE_FILE_ERRORS))
def test_whole_file_errors_exit_2_with_the_message_on_stderr(case, box, tmp_path):
    change, expected = WHOLE_FILE_ERRORS[case]
    shutil.copy(box, tmp_path / "box.stl")
    (tmp_path / "broken.ply").write_bytes(b"ply\nthis is not a mesh\n")
    path = tmp_path / "input.yaml"
    if isinstance(change, str):
        path.write_text(change)
    else:
        doc = box_doc(Path("box.stl"), [{"id": "sym", "contacts": pair(0.0)}])
        change(doc)
        write_yaml(path, doc)
    for command in (["score"], ["validate"]):
        result = invoke(*command, path)
        assert result.exit_code == 2, (command, result.output)
        assert str(path) in result.stderr
        for text in expected:
            assert text in result.stderr, (command, result.stderr)
    out = tmp_path / "out.jsonl"
    assert invoke("score", path, "-o", out).exit_code == 2


def test_unknown_set_key_and_bad_set_value_exit_2(box, tmp_path):
    path = write_yaml(tmp_path / "f.yaml", box_doc(box, [{"id": "sym", "contacts": pair(0.0)}]))
    result = invoke("score", path, "--set", "contact.muu=0.5")
    assert result.exit_code == 2
    assert "unknown key 'muu'" in result.stderr and "did you mean 'mu'?" in result.stderr
    result = invoke("score", path, "--set", "contact.mu=-1")
    assert result.exit_code == 2 and "contact.mu: must be > 0, got -1" in result.stderr
    result = invoke("score", path, "--set", "contact.mu")
    assert result.exit_code == 2 and "expected key=value" in result.stderr


def test_whole_file_error_found_while_scoring_leaves_no_output(box, tmp_path):
    (tmp_path / "broken.ply").write_bytes(b"ply\nthis is not a mesh\n")
    path = write_yaml(tmp_path / "f.yaml",
                      box_doc(Path("broken.ply"), [{"id": "sym", "contacts": pair(0.0)}]))
    out = tmp_path / "out.jsonl"
    assert invoke("score", path, "-o", out).exit_code == 2
    assert not out.exists()
    result = invoke("score", path, "--format", "json")
    assert result.exit_code == 2 and result.stdout == ""


# --------------------------------------------------------------------------------------
# Per-candidate errors: an error record each, the batch goes on


def test_bad_candidates_become_error_records_and_the_batch_goes_on(box, tmp_path):
    pad = {"rectangle": [0.02, 0.02]}
    top = {"position": [0.0, 0.0, 0.025], "quaternion": [0.0, 1.0, 0.0, 0.0]}

    def contacts(**change):
        c = pair(0.0, pad=pad)
        for k, v in change.items():
            c[0][k] = v
        return c

    cands = [
        {"id": "good", "contacts": contacts()},
        {"id": "zero-normal", "contacts": contacts(normal=[0, 0, 0])},
        {"id": "long-normal", "contacts": contacts(normal=[1.1, 0, 0])},
        {"id": "nan-point", "contacts": contacts(point=[-0.04, float("nan"), 0.0])},
        {"id": "inf-point", "contacts": contacts(point=[-0.04, 0.0, float("inf")])},
        {"id": "pose", "pose": top, "width": 0.08},
        {"id": "quat-off", "pose": {**top, "quaternion": [0.0, 1.0002, 0.0, 0.0]}, "width": 0.08},
        {"id": "good", "contacts": contacts()},
        {"id": "typo", "contacts": [{**pair(0.0, pad=pad)[0], "pad_axs": [0, 1, 0]},
                                    pair(0.0, pad=pad)[1]]},
        {"id": "width-typo", "pose": top, "widht": 0.08},
        {"id": "not-a-rotation", "width": 0.08,
         "pose": {"matrix": [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 2, 0.1], [0, 0, 0, 1]]}},
        {"id": "last", "contacts": contacts()},
    ]
    path = write_yaml(tmp_path / "mixed.yaml", box_doc(box, cands, gripper="parallel-jaw"))
    expected = {  # index: (field, words of the message)
        1: ("candidates[1].contacts[0].normal", "must be a unit vector, got length 0"),
        2: ("candidates[2].contacts[0].normal", "got length 1.1"),
        3: ("candidates[3].contacts[0].point[1]", "must be a finite number, got nan"),
        4: ("candidates[4].contacts[0].point[2]", "must be a finite number, got inf"),
        6: ("candidates[6].pose.quaternion", "got length 1.0002"),
        7: ("candidates[7].id", "duplicate id 'good'; first used by candidates[0]"),
        8: ("candidates[8].contacts[0]", "unknown key 'pad_axs'; did you mean 'pad_axis'?"),
        9: ("candidates[9]", "unknown key 'widht'; did you mean 'width'?"),
        10: ("candidates[10].pose.matrix", "orthonormal"),
    }
    result = invoke("score", path, "--format", "json")
    assert result.exit_code == 0, result.output
    records = json.loads(result.stdout)
    assert [r["id"] for r in records] == [c["id"] for c in cands]
    for k, rec in enumerate(records):
        if k in expected:
            field, words = expected[k]
            assert rec["status"] == "error", rec
            assert rec["error"].startswith(f"{path}: candidate {cands[k]['id']}: {field}: "), rec["error"]
            assert words in rec["error"]
            assert rec["q"] is None and rec["fingers"] == []
        else:
            assert rec["status"] == "ok" and rec["error"] is None, rec
    assert records[0]["q"] == pytest.approx(q_symmetric(MU), rel=1e-6)
    assert records[-1]["q"] == records[0]["q"]

    assert invoke("score", path, "--fail-on", "error").exit_code == 1
    listing = invoke("validate", path)
    assert listing.exit_code == 1
    assert f"{path}: {len(cands)} candidates, {len(expected)} invalid" in listing.stdout
    for k, (field, words) in expected.items():
        assert f"candidate {cands[k]['id']}: {field}: " in listing.stdout
    assert invoke("validate", "--no-mesh", path).exit_code == 1


def test_quaternion_normalised_within_tolerance(box, tmp_path):
    top = {"position": [0.0, 0.0, 0.025], "quaternion": [0.0, 1.0, 0.0, 0.0]}
    c, s = math.cos(0.3), math.sin(0.3)  # a turn about the approach axis
    turned = [0.0, c, s, 0.0]
    cands = [{"id": "unit", "pose": top, "width": 0.08},
             {"id": "long", "pose": {**top, "quaternion": [0.0, 1.00008, 0.0, 0.0]}, "width": 0.08},
             {"id": "turned", "pose": {**top, "quaternion": turned}, "width": 0.08},
             {"id": "turned-short", "width": 0.08,
              "pose": {**top, "quaternion": [v * (1 - 9e-5) for v in turned]}}]
    path = write_yaml(tmp_path / "q.yaml", box_doc(box, cands, gripper="parallel-jaw"))
    result = invoke("score", path, "--format", "json")
    assert result.exit_code == 0, result.output
    unit, long, turned_rec, short = json.loads(result.stdout)
    assert unit["status"] == long["status"] == turned_rec["status"] == short["status"] == "ok"
    for exact, scaled in ((unit, long), (turned_rec, short)):
        assert scaled["q"] == pytest.approx(exact["q"], rel=1e-9)
        for fa, fb in zip(exact["fingers"], scaled["fingers"]):
            assert fb["e_n"] == pytest.approx(fa["e_n"], rel=1e-9)
            assert fb["contact_area"] == pytest.approx(fa["contact_area"], rel=1e-9)
            assert fb["cop"] == pytest.approx(fa["cop"], abs=1e-12)


def test_fail_on_unstable(box, tmp_path):
    path = write_yaml(tmp_path / "sym.yaml", box_doc(box, [{"id": "sym", "contacts": pair(0.0)}]))
    # Q = 12.72 N against m g = 0.3 * 9.81 = 2.94 N: stable
    assert invoke("score", path, "--fail-on", "unstable").exit_code == 0
    assert invoke("score", path, "--fail-on", "error").exit_code == 0
    # 2 kg: m g = 19.6 N > Q
    heavy = invoke("score", path, "--fail-on", "unstable", "--set", "object.mass=2", "--format", "json")
    assert heavy.exit_code == 1
    (rec,) = json.loads(heavy.stdout)  # the records are written all the same
    assert rec["status"] == "ok" and rec["stable"] is False
    assert rec["margin"] == pytest.approx(q_symmetric(MU) - 2 * 9.81, rel=1e-6)
    assert invoke("score", path, "--fail-on", "error", "--set", "object.mass=2").exit_code == 0
    # a candidate that is not ok is not stable either
    empty = write_yaml(tmp_path / "miss.yaml",
                       box_doc(box, [{"id": "miss", "contacts": pair(0.2)}]))
    assert invoke("score", empty).exit_code == 0
    assert invoke("score", empty, "--fail-on", "unstable").exit_code == 1


def test_existing_output_needs_overwrite(box, tmp_path):
    path = write_yaml(tmp_path / "sym.yaml", box_doc(box, [{"id": "sym", "contacts": pair(0.0)}]))
    for name in ("out.csv", "out.json", "out.jsonl"):
        out = tmp_path / name
        out.write_text("keep me\n")
        result = invoke("score", path, "-o", out)
        assert result.exit_code == 2
        assert str(out) in result.stderr and "--overwrite" in result.stderr
        assert out.read_text() == "keep me\n"
        result = invoke("score", path, "-o", out, "--overwrite")
        assert result.exit_code == 0, result.output
        assert "sym" in out.read_text() and "keep me" not in out.read_text()
    result = invoke("score", path, "-o", tmp_path / "out.csv", "--resume")
    assert result.exit_code == 2 and "--resume" in result.stderr
    assert list(tmp_path.glob(".*.tmp")) == []  # no temporary files left


def test_resume_on_a_damaged_file_is_a_usage_error(box, tmp_path):
    path = write_yaml(tmp_path / "sym.yaml", box_doc(box, [{"id": "sym", "contacts": pair(0.0)}]))
    out = tmp_path / "out.jsonl"
    out.write_text("not json\n")
    result = invoke("score", path, "-o", out, "--resume")
    assert result.exit_code == 2
    assert str(out) in result.stderr and "line 1" in result.stderr


def test_resume_keeps_the_error_record_of_a_duplicate_id(box, tmp_path):
    cands = [{"id": "a", "contacts": pair(0.0)}, {"id": "a", "contacts": pair(0.01)},
             {"id": "b", "contacts": pair(0.02)}]
    path = write_yaml(tmp_path / "dup.yaml", box_doc(box, cands))
    full, part = tmp_path / "full.jsonl", tmp_path / "part.jsonl"
    assert invoke("score", path, "-o", full).exit_code == 0
    part.write_text(full.read_text().splitlines(keepends=True)[0])
    assert invoke("score", path, "-o", part, "--resume").exit_code == 0
    assert part.read_text() == full.read_text()


# --------------------------------------------------------------------------------------
# --set


def test_set_mu_equals_the_file_with_that_mu(box, tmp_path):
    cands = [{"id": "sym", "contacts": pair(0.0)}, {"id": "high", "contacts": pair(0.03)}]
    path = write_yaml(tmp_path / "f.yaml", box_doc(box, cands))
    in_file = write_yaml(tmp_path / "mu.yaml", box_doc(box, cands, contact={"mu": 0.5}))
    by_set = invoke("score", path, "--set", "contact.mu=0.5")
    by_file = invoke("score", in_file)
    default = invoke("score", path)
    assert by_set.exit_code == by_file.exit_code == default.exit_code == 0
    assert by_set.stdout == by_file.stdout.replace(str(in_file), str(path))  # but the source
    rows = {r["id"]: r for r in csv.DictReader(io.StringIO(by_set.stdout))}
    base = {r["id"]: r for r in csv.DictReader(io.StringIO(default.stdout))}
    assert float(rows["sym"]["q"]) == pytest.approx(q_symmetric(0.5), rel=1e-6)  # 10.61 N
    assert float(base["sym"]["q"]) == pytest.approx(q_symmetric(0.8), rel=1e-6)  # 12.72 N
    assert float(rows["high"]["q"]) < float(base["high"]["q"])
    # the patches do not depend on mu
    for col in ("e_n_1", "contact_area_1", "cop_z_2"):
        assert rows["high"][col] == base["high"][col]


# --------------------------------------------------------------------------------------
# validate, schema, help


def test_validate_exit_codes(box, tmp_path):
    good = write_yaml(tmp_path / "good.yaml", box_doc(box, [{"id": "sym", "contacts": pair(0.0)}]))
    result = invoke("validate", good)
    assert result.exit_code == 0, result.output
    assert result.stdout == f"{good}: 1 candidates, 0 invalid\n"
    bad = write_yaml(tmp_path / "bad.yaml", box_doc(box, [
        {"id": "sym", "contacts": pair(0.0)},
        {"id": "zero", "contacts": [{"point": [0, 0, 0], "normal": [0, 0, 0]}]}]))
    result = invoke("validate", good, bad)
    assert result.exit_code == 1
    assert f"{bad}: 2 candidates, 1 invalid" in result.stdout
    assert f"{bad}: candidate zero: candidates[1].contacts[0].normal: " in result.stdout
    broken = tmp_path / "broken.yaml"
    broken.write_text("version: 1\ncandidates: [\n")
    result = invoke("validate", good, broken)
    assert result.exit_code == 2
    assert str(broken) in result.stderr and "invalid YAML" in result.stderr
    # a mesh that cannot be read: found unless --no-mesh
    (tmp_path / "broken.ply").write_bytes(b"ply\nthis is not a mesh\n")
    nomesh = write_yaml(tmp_path / "nomesh.yaml",
                        box_doc(Path("broken.ply"), [{"id": "sym", "contacts": pair(0.0)}]))
    assert invoke("validate", nomesh).exit_code == 2
    assert invoke("validate", "--no-mesh", nomesh).exit_code == 0


def test_schema_is_json_and_lists_the_top_level_keys():
    result = invoke("schema")
    assert result.exit_code == 0
    schema = json.loads(result.stdout)
    assert schema["type"] == "object" and schema["additionalProperties"] is False
    assert list(schema["properties"]) == ["version", "object", "gripper", "contact", "gravity",
                                          "candidates"]
    assert set(schema["required"]) == {"version", "object", "candidates"}
    assert "json-schema.org" in schema["$schema"]


@pytest.mark.parametrize("command", [[], ["score"], ["validate"], ["schema"]],
                         ids=lambda c: " ".join(c) or "softgrasp")
def test_help_has_examples(command):
    result = invoke(*command, "--help")
    assert result.exit_code == 0
    text = result.stdout
    assert text.startswith("Usage: ")
    lines = text.splitlines()
    heading = next(i for i, line in enumerate(lines) if line.strip() in ("Examples:", "Example:"))
    examples = []
    for line in lines[heading + 1:]:
        if not line.strip():
            break
        examples.append(line.strip())
    assert examples, text
    for example in examples:
        assert example.split()[0] in ("softgrasp", "cat"), example
        assert ("softgrasp " + " ".join(command)).strip() in example, example


def test_every_command_has_help():
    for name in cli.commands:
        result = invoke(name, "--help")
        assert result.exit_code == 0 and "Usage: " in result.stdout, name
    assert invoke("--version").stdout.startswith("softgrasp, version ")


# --------------------------------------------------------------------------------------
# Exit codes: one table (cli.main.EXIT_CODES), one line on stderr


def test_each_error_kind_exits_2_with_one_line(box, tmp_path, monkeypatch):
    from softgrasp_cli import errors

    path = write_yaml(tmp_path / "sym.yaml", box_doc(box, [{"id": "sym", "contacts": pair(0.0)}]))
    kinds = [errors.InputError(path, None, "object.mass", "must be > 0, got -1"),
             errors.MeshError(box, "cannot read mesh"),
             errors.GripperError("fingers[0].pad", "unknown pad shape"),
             errors.OutputError("out.csv: cannot write: No space left on device")]
    for exc in kinds:
        def fail(*args, exc=exc, **kwargs):
            raise exc

        monkeypatch.setattr("softgrasp_cli.cli.score.prepare", fail)
        result = invoke("score", path)
        assert result.exit_code == 2, (exc, result.output)
        assert result.stderr == f"softgrasp: error: {exc}\n"
        assert result.stdout == ""


def test_a_new_kind_is_one_entry_in_the_table(box, tmp_path, monkeypatch):
    """As a later issue will add Ctrl-C (130) and unexpected errors: the table is all it takes."""
    from softgrasp_cli.cli import main
    from softgrasp_cli.errors import OutputError

    class Locked(OutputError):
        pass

    assert main.exit_code(Locked("locked")) == 2  # found along the class hierarchy
    assert main.exit_code(ValueError("not ours")) == 3  # the catch-all: an internal error
    assert main.exit_code(SystemExit(0)) is None
    path = write_yaml(tmp_path / "sym.yaml", box_doc(box, [{"id": "sym", "contacts": pair(0.0)}]))

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    with monkeypatch.context() as patch:
        patch.setattr("softgrasp_cli.cli.score.prepare", interrupted)
        patch.setitem(main.EXIT_CODES, KeyboardInterrupt, 130)
        result = invoke("score", path)
        assert result.exit_code == 130 and result.stderr == ""
    # a catch-all entry leaves click's own exits and the more specific entries alone
    monkeypatch.setitem(main.EXIT_CODES, Exception, 3)
    assert invoke("score", path).exit_code == 0
    assert invoke("score", path, "--fail-on", "unstable", "--set", "object.mass=2").exit_code == 1
    assert invoke("score", path, "--edges", "1").exit_code == 2
    assert invoke("score", path, "-o", tmp_path / "no" / "out.csv").exit_code == 2
