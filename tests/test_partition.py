"""Partitioned output (``-o DIR/``): one file per object, an index of the finished ones,
``--resume`` that skips them (docs/output.md, "Partitioned output")."""

from __future__ import annotations

import hashlib
import json
import os
import signal
import subprocess
import time
import urllib.parse
from pathlib import Path

import pyarrow.parquet as pq
import pytest
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st

from batches import can_batch, env, invoke, pool_workers, softgrasp_argv
from softgrasp_cli.errors import OutputError
from softgrasp_cli.output import partition, writers

BAD = {"point": [0.0, 0.0, 0.0], "normal": [0.0, 0.0, 0.0]}  # no unit normal: an error record


def write_file(folder: Path, file: str, name: str, n: int, first: int, mass: float = 0.3,
               bad: bool = False) -> Path:
    """``n`` can grasps as object ``name``, ids from ``first`` (one invalid when ``bad``)."""
    doc = can_batch(n)
    doc["object"].update(name=name, mass=mass)
    for i, c in enumerate(doc["candidates"]):
        c["id"] = f"g{first + i:04d}"
    if bad:
        doc["candidates"][1]["contacts"][0] = BAD
    path = folder / file
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    return path


@pytest.fixture(scope="module")
def three(tmp_path_factory) -> list:
    """Three files, two objects among them sharing one (its files apart), a third object with
    a `/` in its name; an error record and unstable grasps (a heavy object) among them."""
    folder = tmp_path_factory.mktemp("three")
    return [write_file(folder, "a1.yaml", "can-a", 5, 0, bad=True),
            write_file(folder, "b.yaml", "can/b", 4, 100, mass=2.0),
            write_file(folder, "a2.yaml", "can-a", 3, 200),
            write_file(folder, "c.yaml", "can-c", 3, 300)]


@pytest.fixture(scope="module")
def single(three, tmp_path_factory) -> Path:
    """The same batch as one JSON Lines file."""
    out = tmp_path_factory.mktemp("single") / "all.jsonl"
    result = invoke("score", *three, "-o", out)
    assert result.exit_code == 0, result.output
    return out


def split(jsonl: Path) -> dict:
    """The lines of a JSON Lines file, joined per object in file order."""
    parts = {}
    for line in jsonl.read_text().splitlines(keepends=True):
        parts.setdefault(json.loads(line)["object"], []).append(line)
    return {name: "".join(lines) for name, lines in parts.items()}


def index(folder: Path) -> list:
    return [json.loads(line) for line in (folder / partition.INDEX).read_text().splitlines()]


def sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def test_partitioned_jsonl_is_the_single_file_split_by_object(three, single, tmp_path):
    out = tmp_path / "parts"
    result = invoke("score", *three, "-o", f"{out}/")
    assert result.exit_code == 0, result.output
    expected = split(single)
    files = {"can-a": "can-a.jsonl", "can/b": "can%2Fb.jsonl", "can-c": "can-c.jsonl"}
    assert sorted(os.listdir(out)) == sorted([*files.values(), partition.INDEX])
    for name, file in files.items():
        assert (out / file).read_text() == expected[name]
    entries = index(out)
    # in the order the objects finish: can/b at the second file, can-a at the third
    assert [e["object"] for e in entries] == ["can/b", "can-a", "can-c"]
    for e in entries:
        path = out / e["file"]
        assert e["file"] == files[e["object"]] and e["format"] == "jsonl"
        assert e["records"] == len(path.read_text().splitlines())
        assert e["bytes"] == path.stat().st_size
        assert e["sha256"] == sha256(path)
    by = {e["object"]: e for e in entries}
    inputs = {Path(i["path"]).name for i in by["can-a"]["settings"]["inputs"]}
    assert inputs == {"a1.yaml", "a2.yaml", "robosuite_can.ply"}  # the object's own inputs


def test_an_existing_folder_without_the_slash_is_partitioned_too(three, single, tmp_path):
    out = tmp_path / "parts"
    out.mkdir()
    assert invoke("score", *three[:2], "-o", out).exit_code == 0
    assert (out / "can%2Fb.jsonl").read_text() == split(single)["can/b"]


def flat(record: dict) -> dict:
    """A JSON record in the CSV's columns, by the table of docs/output.md."""
    row = {}
    for key, value in record.items():
        if key == "fingers":
            for k, finger in enumerate(value, start=1):
                for name, v in finger.items():
                    if isinstance(v, list) or (v is None and name in ("cop", "hold_f_t")):
                        row.update({f"{name}_{a}_{k}": (v or [None] * 3)[i] for i, a in enumerate("xyz")})
                    else:
                        row[f"{name}_{k}"] = v
        elif key in ("worst_gravity", "settle_axis", "settle_translation"):
            row.update({f"{key}_{a}": (value or [None] * 3)[i] for i, a in enumerate("xyz")})
        elif key != "labels":
            row[key] = value
    return row


def test_parquet_partitions_read_back_as_the_jsonl_values(three, single, tmp_path):
    out = tmp_path / "parts"
    result = invoke("score", *three, "-o", f"{out}/", "--format", "parquet")
    assert result.exit_code == 0, result.output
    expected = split(single)
    schemas = set()
    for e in index(out):
        path = out / e["file"]
        assert path.suffix == ".parquet" and e["sha256"] == sha256(path)
        table = pq.read_table(path)
        schemas.add(table.schema)
        rows = table.to_pylist()
        records = [flat(json.loads(line)) for line in expected[e["object"]].splitlines()]
        assert len(rows) == len(records) == e["records"]
        for row, record in zip(rows, records):
            assert {k: row[k] for k in record} == record
            assert all(row[k] is None for k in set(row) - set(record))
    assert len(schemas) == 1  # the run's columns in every file: one data set


@pytest.mark.parametrize("stop", ["ctrl-c", "dead-worker"])
def test_interrupted_then_resumed_scores_every_object_once(tmp_path, stop):
    folder = tmp_path / "in"
    folder.mkdir()
    files = [write_file(folder, "first.yaml", "first", 4, 0),
             write_file(folder, "second.yaml", "second", 160, 100),
             write_file(folder, "third.yaml", "third", 4, 300)]
    reference = tmp_path / "all.jsonl"
    assert invoke("score", *files, "-o", reference).exit_code == 0
    expected = split(reference)

    out = tmp_path / "parts"
    workers = ("--workers", "2") if stop == "dead-worker" else ()
    proc = subprocess.Popen(softgrasp_argv("score", *files, "-o", f"{out}/", *workers), env=env(),
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and proc.poll() is None:
            if (out / partition.INDEX).exists() and (out / partition.INDEX).read_bytes().count(b"\n"):
                break
            time.sleep(0.01)
        assert proc.poll() is None, "the batch ended before it could be interrupted"
        if stop == "ctrl-c":
            proc.send_signal(signal.SIGINT)
        else:  # as the OOM killer would
            os.kill(pool_workers(proc.pid)[0], signal.SIGKILL)
        _, stderr = proc.communicate(timeout=60)
    finally:
        proc.kill()
        proc.wait(timeout=30)
    assert proc.returncode == (130 if stop == "ctrl-c" else 4), stderr
    if stop == "dead-worker":
        assert f"every object finished before them is in {out}" in stderr
    # the first object whole and listed; the second neither there nor half there
    assert sorted(os.listdir(out)) == ["first.jsonl", partition.INDEX]
    [entry] = index(out)
    assert entry["object"] == "first" and entry["sha256"] == sha256(out / "first.jsonl")
    before = os.stat(out / "first.jsonl")

    resumed = subprocess.run(softgrasp_argv("-v", "score", *files, "-o", f"{out}/", "--resume", *workers),
                             env=env(), capture_output=True, text=True, timeout=120)
    assert resumed.returncode == 0, resumed.stderr
    assert "1 objects finished already, 2 to score" in resumed.stderr
    assert f"wrote {160 + 4} records" in resumed.stderr
    after = os.stat(out / "first.jsonl")
    assert (after.st_ino, after.st_mtime_ns) == (before.st_ino, before.st_mtime_ns)  # not rescored
    for name in ("first", "second", "third"):
        assert (out / f"{name}.jsonl").read_text() == expected[name]
    assert [e["object"] for e in index(out)] == ["first", "second", "third"]  # each once
    assert sorted(os.listdir(out)) == ["first.jsonl", partition.INDEX, "second.jsonl", "third.jsonl"]


def test_resume_skips_finished_objects_and_counts_them_for_fail_on(three, tmp_path):
    out = tmp_path / "parts"
    assert invoke("score", *three, "-o", f"{out}/").exit_code == 0
    stamps = {f: os.stat(out / f).st_mtime_ns for f in os.listdir(out)}
    # nothing is scored again, yet the error of can-a and the unstable can/b are counted
    assert invoke("score", *three, "-o", f"{out}/", "--resume", "--fail-on", "error").exit_code == 1
    assert invoke("score", *three, "-o", f"{out}/", "--resume", "--fail-on", "unstable").exit_code == 1
    assert invoke("score", three[3], "-o", f"{out}/", "--resume", "--fail-on", "error").exit_code == 0
    assert {f: os.stat(out / f).st_mtime_ns for f in os.listdir(out)} == stamps


def test_a_finished_file_changed_since_is_refused_on_resume(three, tmp_path):
    out = tmp_path / "parts"
    assert invoke("score", *three, "-o", f"{out}/").exit_code == 0
    file = out / "can%2Fb.jsonl"
    text = file.read_text()
    file.write_text(text.replace('"stable": false', '"stable": true', 1))
    result = invoke("score", *three, "-o", f"{out}/", "--resume")
    assert result.exit_code == 2
    assert f"{out}/can%2Fb.jsonl is not the file" in result.output and "SHA-256" in result.output
    file.unlink()
    result = invoke("score", *three, "-o", f"{out}/", "--resume")
    assert result.exit_code == 2 and f"{out}/can%2Fb.jsonl" in result.output


def test_resume_with_other_settings_names_the_object_file(three, tmp_path):
    out = tmp_path / "parts"
    assert invoke("score", *three, "-o", f"{out}/").exit_code == 0
    result = invoke("score", *three, "-o", f"{out}/", "--resume", "--set", "contact.mu=0.9")
    assert result.exit_code == 2
    assert "can-a.jsonl was written with other settings: --set (was [], now ['contact.mu=0.9'])" in result.output
    result = invoke("score", *three, "-o", f"{out}/", "--resume", "--format", "parquet")
    assert result.exit_code == 2 and "was written as jsonl, not parquet" in result.output


def test_an_existing_index_or_object_file_needs_overwrite_which_keeps_other_files(three, tmp_path):
    out = tmp_path / "parts"
    assert invoke("score", *three, "-o", f"{out}/").exit_code == 0
    (out / "notes.txt").write_text("mine")
    result = invoke("score", *three, "-o", f"{out}/")
    assert result.exit_code == 2 and f"{out}/index.jsonl already exists" in result.output
    # --overwrite with fewer files: the old run's objects go, the user's file stays
    result = invoke("score", three[2], "-o", f"{out}/", "--overwrite")
    assert result.exit_code == 0, result.output
    assert sorted(os.listdir(out)) == ["can-a.jsonl", partition.INDEX, "notes.txt"]
    assert (out / "notes.txt").read_text() == "mine"
    assert [e["records"] for e in index(out)] == [3]
    # an object's file that no index lists is not softgrasp's to replace
    fresh = tmp_path / "fresh"
    fresh.mkdir()
    (fresh / "can-c.jsonl").write_text("mine\n")
    result = invoke("score", three[3], "-o", f"{fresh}/")
    assert result.exit_code == 2 and "can-c.jsonl already exists" in result.output
    assert (fresh / "can-c.jsonl").read_text() == "mine\n"


def test_one_run_per_folder(three, tmp_path):
    out = tmp_path / "parts"
    with writers.OutputLock(partition.index_target(f"{out}/")):
        result = invoke("score", *three, "-o", f"{out}/")
    assert result.exit_code == 2 and "in use by another softgrasp run" in result.output
    assert os.listdir(out) == []


def test_a_missing_parent_or_a_file_is_refused(three, tmp_path):
    result = invoke("score", three[0], "-o", f"{tmp_path}/no/parts/")
    assert result.exit_code == 2 and "does not exist" in result.output
    (tmp_path / "plain").write_text("")
    result = invoke("score", three[0], "-o", f"{tmp_path}/plain/")
    assert result.exit_code == 2 and "is not a folder" in result.output


# --------------------------------------------------------------------------------------
# Object names as file names


@pytest.mark.parametrize("name, file", [
    ("mug", "mug.jsonl"),
    ("../etc/passwd", "%2E.%2Fetc%2Fpasswd.jsonl"),
    ("..", "%2E%2E.jsonl"),
    (".hidden", "%2Ehidden.jsonl"),
    ("a\x00b", "a%00b.jsonl"),
    ("50% off", "50%25 off.jsonl"),
    ("CON", "%43ON.jsonl"),
    ("lpt1.x", "%6Cpt1.x.jsonl"),
    ("index", "%69ndex.jsonl"),
    ("ends.", "ends%2E.jsonl"),
    ("", "%.jsonl"),
    ("tasse à café", "tasse à café.jsonl"),
])
def test_object_names_become_safe_file_names(name, file):
    assert partition.object_file(name, "jsonl") == file


@settings(max_examples=300, deadline=None)
@given(st.text(min_size=1, max_size=60))
def test_every_name_decodes_back_from_its_file_name(name):
    file = partition.object_file(name, "parquet")
    stem = file[: -len(".parquet")]
    assert "/" not in file and "\x00" not in file and not file.startswith(".")
    # URL percent-decoding (an independent decoder) gives the name back: no two names meet
    assert urllib.parse.unquote(stem, errors="strict") == name


def test_a_long_name_is_cut_to_fit_with_its_temporary_file(tmp_path):
    names = ["é" * 300, "é" * 299 + "e"]
    files = [partition.object_file(n, "parquet") for n in names]
    assert files[0] != files[1]
    for file in files:
        assert len(f".{file}.0123456789ab.tmp".encode()) <= 255
        (tmp_path / f".{file}.0123456789ab.tmp").write_text("")  # the file system takes it


def test_names_one_case_insensitive_file_system_would_merge_are_refused(tmp_path):
    with pytest.raises(OutputError, match="'Mug' and 'mug' would be one file"):
        partition.object_files(["Mug", "mug"], "jsonl")
    files = [write_file(tmp_path, "u.yaml", "Mug", 2, 0), write_file(tmp_path, "l.yaml", "mug", 2, 10)]
    result = invoke("score", *files, "-o", f"{tmp_path}/parts/")
    assert result.exit_code == 2 and "'Mug' and 'mug'" in result.output
    assert os.listdir(tmp_path / "parts") == []


def test_an_unsafe_name_stays_in_the_folder(tmp_path):
    file = write_file(tmp_path, "evil.yaml", "../evil", 2, 0)
    out = tmp_path / "deep" / "parts"
    out.parent.mkdir()
    assert invoke("score", file, "-o", f"{out}/").exit_code == 0
    assert sorted(os.listdir(out)) == ["%2E.%2Fevil.jsonl", partition.INDEX]
    assert sorted(os.listdir(out.parent)) == ["parts"]


def test_the_index_fields_are_documented_in_order():
    from dataclasses import fields

    doc = (Path(__file__).resolve().parents[1] / "docs" / "output.md").read_text()
    section = doc[doc.index("## Partitioned output"):]
    section = section[: section.index("\n## ")]
    rows = [line.split("|")[1].strip().strip("`") for line in section.splitlines()
            if line.startswith("| `")]
    assert rows == [f.name for f in fields(partition.Entry)]


def test_a_kill_while_the_index_line_was_written_leaves_that_object_unfinished(three, tmp_path):
    out = tmp_path / "parts"
    assert invoke("score", *three, "-o", f"{out}/").exit_code == 0
    whole = (out / partition.INDEX).read_text()
    last = whole.splitlines(keepends=True)[-1]
    (out / partition.INDEX).write_text(whole[: len(whole) - len(last) // 2])  # cut short
    (out / ".can-c.jsonl.0123456789ab.tmp").write_text("left by a killed run")
    (out / ".mine.0123456789ab.tmp").write_text("not softgrasp's")
    kept = os.stat(out / "can-a.jsonl").st_ino
    redone = os.stat(out / "can-c.jsonl").st_ino
    assert invoke("score", *three, "-o", f"{out}/", "--resume").exit_code == 0
    assert (out / partition.INDEX).read_text() == whole  # the cut line dropped, written again
    assert os.stat(out / "can-a.jsonl").st_ino == kept
    assert os.stat(out / "can-c.jsonl").st_ino != redone  # scored again, renamed into place
    assert sorted(f for f in os.listdir(out) if f.endswith(".tmp")) == [".mine.0123456789ab.tmp"]
