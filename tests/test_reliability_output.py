"""The output file under hostile use (issue 10): CSV cells a spreadsheet would run as
formulas, two runs on one output at once, and ``--resume`` with other settings or a
``--fail-on`` gate.

Expected values come from outside the writer: Python's ``csv`` module reading the file
back, the OWASP rule for CSV injection (a cell starting with ``=``, ``+``, ``-``, ``@``, tab
or carriage return is prefixed with ``'``), the lines of an uninterrupted run, and the
records already in a file.
"""

from __future__ import annotations

import csv
import io
import json
import os
import subprocess
import time
from pathlib import Path

import pytest
import yaml


from batches import CAN, can_batch, env, invoke, softgrasp_argv
from softgrasp_cli.errors import OutputError
from softgrasp_cli.output import writers
from softgrasp_cli.output.records import GraspRecord, Status
from softgrasp_cli.reasons import Reason

ROOT = Path(__file__).resolve().parents[1]


# --------------------------------------------------------------------------------------
# CSV injection (item 19)

#: Text cells as written -> as a CSV reader must get them back (OWASP's rule).
HOSTILE = {
    "=cmd|' /C calc'!A0": "'=cmd|' /C calc'!A0",
    "+1+2": "'+1+2",
    "-2+3+cmd|' /C calc'!A0": "'-2+3+cmd|' /C calc'!A0",
    "@SUM(1,2)": "'@SUM(1,2)",
    "\tleading tab": "'\tleading tab",
    "\rleading return": "'\rleading return",
    "plain": "plain",
    "a=b": "a=b",  # only a leading character counts
    "-1.79": "-1.79",  # a number is no formula: left as it is
}


def read_csv(text: str) -> list:
    return list(csv.DictReader(io.StringIO(text, newline="")))


@pytest.mark.parametrize("given,expected", HOSTILE.items())
def test_csv_text_cells_are_escaped_for_spreadsheets(given, expected):
    rec = GraspRecord(given, Status.ERROR, reason_code=Reason.INVALID_INPUT, error=given,
                      warnings=(given,))
    buf = io.StringIO(newline="")
    with writers.open_writer("-", "csv", n_fingers=0, stdout=buf) as w:
        w.write(rec)
    (row,) = read_csv(buf.getvalue())
    assert row["id"] == row["error"] == expected
    assert row["warnings"] == expected
    assert row["status"] == "error"


def test_csv_negative_numbers_stay_numbers():
    rec = GraspRecord("-g", Status.NO_CONTACT, q=0.0, q_lower=0.0, q_upper=0.0, mg=1.79,
                      stable=False, margin=-1.79, worst_gravity=None, reason="-x",
                      reason_code=Reason.NO_CONTACT)
    buf = io.StringIO(newline="")
    with writers.open_writer("-", "csv", n_fingers=0, stdout=buf) as w:
        w.write(rec)
    (row,) = read_csv(buf.getvalue())
    assert row["margin"] == "-1.79" and float(row["margin"]) == -1.79
    assert row["id"] == "'-g" and row["reason"] == "'-x"


def test_json_lines_keep_the_text_as_given(tmp_path):
    given = "=cmd|' /C calc'!A0"
    out = tmp_path / "out.jsonl"
    with writers.open_writer(out) as w:
        w.write(GraspRecord(given, Status.ERROR, reason_code=Reason.INVALID_INPUT, error=given))
    assert json.loads(out.read_text())["id"] == given  # the escape is CSV's alone


# --------------------------------------------------------------------------------------
# One run per output (item 2)


def write_yaml(path: Path, doc: dict) -> Path:
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    return path


@pytest.fixture(scope="module")
def batch(tmp_path_factory) -> Path:
    """200 candidates on the can: a run of several seconds, long enough to meet a second."""
    return write_yaml(tmp_path_factory.mktemp("batch") / "can200.yaml", can_batch(200))


@pytest.fixture(scope="module")
def reference(batch, tmp_path_factory) -> str:
    """The batch's JSON Lines from one uninterrupted run."""
    out = tmp_path_factory.mktemp("ref") / "reference.jsonl"
    proc = subprocess.run(softgrasp_argv("score", batch, "-o", out), capture_output=True,
                          text=True, env=env(), timeout=300)
    assert proc.returncode == 0, proc.stderr
    return out.read_text()


def start_and_wait(argv: list, out: Path, lines: int) -> subprocess.Popen:
    """Start a run and return once its output has ``lines`` lines (it holds the lock)."""
    proc = subprocess.Popen(argv, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, env=env())
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and proc.poll() is None:
        if out.exists() and out.read_bytes().count(b"\n") >= lines:
            return proc
        time.sleep(0.02)
    proc.kill()
    raise AssertionError(f"the first run ended or stalled: {proc.communicate()[1]}")


def finish(proc: subprocess.Popen) -> None:
    _, err = proc.communicate(timeout=300)
    assert proc.returncode == 0, err


def test_a_second_run_on_one_json_lines_output_is_refused(batch, reference, tmp_path):
    out = tmp_path / "out.jsonl"
    first = start_and_wait(softgrasp_argv("score", batch, "-o", out), out, lines=3)
    try:
        second = invoke("score", batch, "-o", out, "--overwrite")
        assert first.poll() is None, "the first run ended before the second met it"
    finally:
        finish(first)
    assert second.exit_code == 2, second.output
    assert second.stderr.splitlines() == [second.stderr.strip()]  # one line
    assert str(out) in second.stderr and f"pid {first.pid}" in second.stderr
    assert out.read_text() == reference  # the first run's records, whole
    # the lock file is gone with its run; the settings stay for a --resume
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.jsonl", "out.jsonl.meta.json"]


def test_two_resumes_at_once_one_refused(batch, reference, tmp_path):
    out = tmp_path / "out.jsonl"
    lines = reference.splitlines(keepends=True)
    out.write_text("".join(lines[:10]))
    first = start_and_wait(softgrasp_argv("score", batch, "-o", out, "--resume"), out, lines=13)
    try:
        second = invoke("score", batch, "-o", out, "--resume")
        assert first.poll() is None, "the first run ended before the second met it"
    finally:
        finish(first)
    assert second.exit_code == 2, second.output
    assert f"pid {first.pid}" in second.stderr
    assert out.read_text() == reference  # no line twice, none lost


def test_a_lock_left_by_a_dead_run_does_not_block(tmp_path):
    out = tmp_path / "out.jsonl"
    target = writers.output_target(out)
    writers.lock_path(target).write_text("999999999\n")  # a killed run's: no flock held
    with writers.lock_output(target):
        assert writers.lock_path(target).read_text() == f"{os.getpid()}\n"
        with pytest.raises(OutputError, match=rf"in use .*pid {os.getpid()}"):
            writers.OutputLock(target).acquire()  # another open of the file: refused
    assert not writers.lock_path(target).exists()


# --------------------------------------------------------------------------------------
# --resume: the records already written count, and the settings must be the same (item 3)


@pytest.fixture()
def small(tmp_path) -> Path:
    """Six can grasps, the second invalid (a zero normal): status error."""
    doc = can_batch(6)
    doc["candidates"][1]["contacts"][0]["normal"] = [0.0, 0.0, 0.0]
    return write_yaml(tmp_path / "small.yaml", doc)


def scored(path: Path, out: Path, *args) -> str:
    result = invoke("score", path, "-o", out, *args)
    assert result.exit_code == 0, result.output
    return out.read_text()


def test_resume_fail_on_error_counts_the_records_already_written(small, tmp_path):
    full = scored(small, tmp_path / "full.jsonl")
    assert [json.loads(line)["status"] for line in full.splitlines()][1] == "error"
    out = tmp_path / "out.jsonl"
    head = "".join(full.splitlines(keepends=True)[:3])  # the error record among them
    scored(small, out)
    out.write_text(head)  # as if killed after three records
    result = invoke("score", small, "-o", out, "--resume", "--fail-on", "error")
    assert result.exit_code == 1, result.output  # the gate sees the error already there
    assert out.read_text() == full
    out.write_text(head.splitlines(keepends=True)[0])  # the first record only: ok
    result = invoke("score", small, "-o", out, "--resume", "--fail-on", "error")
    assert result.exit_code == 1  # the error is in the part scored now
    assert out.read_text() == full


def unstable_in(text: str) -> bool:
    return any(json.loads(line)["stable"] is not True for line in text.splitlines())


def test_resume_fail_on_unstable_counts_the_records_already_written(small, tmp_path):
    full = scored(small, tmp_path / "full.jsonl")
    lines = full.splitlines(keepends=True)
    assert unstable_in(lines[1]) and not unstable_in("".join(lines[3:]))
    out = tmp_path / "out.jsonl"
    scored(small, out)
    out.write_text("".join(lines[:3]))
    result = invoke("score", small, "-o", out, "--resume", "--fail-on", "unstable")
    assert result.exit_code == 1, result.output
    assert out.read_text() == full


@pytest.mark.parametrize("change,named", [
    (("--set", "contact.mu=0.5"), "--set"),
    (("--compare", "linearised"), "--compare"),
    ("file", "content of"),
])
def test_resume_with_other_settings_is_refused_naming_what_differs(small, tmp_path, change, named):
    out = tmp_path / "out.jsonl"
    full = scored(small, out)
    head = "".join(full.splitlines(keepends=True)[:2])
    out.write_text(head)
    args = ()
    if change == "file":  # the same ids, another mass
        doc = yaml.safe_load(small.read_text())
        doc["object"]["mass"] = 0.6
        write_yaml(small, doc)
    else:
        args = change
    result = invoke("score", small, "-o", out, "--resume", *args)
    assert result.exit_code == 2, result.output
    assert "cannot --resume" in result.stderr and named in result.stderr
    if change == "file":
        assert str(small) in result.stderr
    assert out.read_text() == head  # nothing appended
    if change != "file":  # the same settings again: resumed
        assert invoke("score", small, "-o", out, "--resume").exit_code == 0
        assert out.read_text() == full


def test_the_settings_sidecar_names_version_overrides_compare_and_hashes(small, tmp_path):
    import hashlib

    from softgrasp_cli import __version__

    out = tmp_path / "out.jsonl"
    scored(small, out, "--set", "contact.mu=0.7", "--compare", "linearised")
    meta = json.loads((tmp_path / "out.jsonl.meta.json").read_text())
    assert meta["softgrasp"] == __version__
    assert meta["overrides"] == ["contact.mu=0.7"]
    assert meta["compare"]["linearised"] is True and meta["compare"]["ferrari_canny"] is False
    hashes = {Path(i["path"]).name: i["sha256"] for i in meta["inputs"]}
    assert hashes["small.yaml"] == hashlib.sha256(small.read_bytes()).hexdigest()
    assert hashes[CAN.name] == hashlib.sha256(CAN.read_bytes()).hexdigest()
