"""Where ``-o`` writes: a regular file through its symbolic link, a named pipe, a character
device, and paths that cannot be written (exit 2, one line naming the path).

The expected behaviour is that of a shell redirection (``> path``): a link is followed and
stays a link, a pipe's reader gets the records, a device stays a device; the file system
itself is the independent witness (``os.lstat``, the pipe's reader, the link's target).
"""

from __future__ import annotations

import errno
import io
import json
import os
import stat
import subprocess
import sys
import threading
from pathlib import Path

import pytest
import trimesh
import yaml
from click.testing import CliRunner

from softgrasp_cli.cli.main import cli
from softgrasp_cli.errors import OutputError
from softgrasp_cli.output import writers
from softgrasp_cli.output.records import GraspRecord, Status

ROOT = Path(__file__).resolve().parents[1]
IS_ROOT = hasattr(os, "geteuid") and os.geteuid() == 0

RECORDS = [GraspRecord("a", Status.OK, q=1.5, mg=0.5, stable=True, margin=1.0),
           GraspRecord("b", Status.ERROR, error="bad, really bad")]


def expected_text(fmt: str) -> str:
    """The records as ``open_writer`` gives them on standard output (no path involved)."""
    buf = io.StringIO()
    with writers.open_writer("-", fmt, n_fingers=0, stdout=buf) as w:
        w.write_all(RECORDS)
    return buf.getvalue()


def invoke(*args):
    return CliRunner().invoke(cli, [str(a) for a in args])


@pytest.fixture(scope="module")
def candidates(tmp_path_factory) -> Path:
    """One two-pad grasp on a box, about its centre of mass."""
    folder = tmp_path_factory.mktemp("in")
    trimesh.creation.box([0.06, 0.04, 0.10]).export(folder / "box.stl")
    doc = {"version": 1, "object": {"mesh": str(folder / "box.stl"), "units": "m", "mass": 0.3},
           "gripper": {"pad": {"rectangle": [0.02, 0.02]}},
           "candidates": [{"id": "sym", "contacts": [
               {"point": [-0.03, 0.0, 0.0], "normal": [1.0, 0.0, 0.0]},
               {"point": [0.03, 0.0, 0.0], "normal": [-1.0, 0.0, 0.0]}]}]}
    path = folder / "sym.yaml"
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    return path


# --------------------------------------------------------------------------------------
# Symbolic links: the target is replaced, the link stays


@pytest.mark.parametrize("fmt", ["csv", "json", "jsonl"])
def test_symlink_to_a_file_stays_a_link_and_its_target_gets_the_records(tmp_path, fmt):
    real = tmp_path / "data" / f"real.{fmt}"
    real.parent.mkdir()
    real.write_text("old\n")
    link = tmp_path / f"link.{fmt}"
    link.symlink_to(real)
    with writers.open_writer(link) as w:
        w.write_all(RECORDS)
    assert stat.S_ISLNK(os.lstat(link).st_mode)
    assert os.readlink(link) == str(real)
    assert real.read_text() == expected_text(fmt)
    assert sorted(p.name for p in real.parent.iterdir()) == [real.name]  # no temporary left


def test_dangling_symlink_creates_its_target(tmp_path):
    real = tmp_path / "new.csv"
    link = tmp_path / "link.csv"
    link.symlink_to(real)
    with writers.open_writer(link) as w:
        w.write_all(RECORDS)
    assert stat.S_ISLNK(os.lstat(link).st_mode) and real.read_text() == expected_text("csv")


def test_symlink_target_kept_when_the_run_fails(tmp_path):
    real = tmp_path / "real.csv"
    real.write_text("old\n")
    link = tmp_path / "link.csv"
    link.symlink_to(real)
    with pytest.raises(RuntimeError):
        with writers.open_writer(link) as w:
            w.write(RECORDS[0])
            raise RuntimeError("worker died")
    assert real.read_text() == "old\n" and stat.S_ISLNK(os.lstat(link).st_mode)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["link.csv", "real.csv"]


# --------------------------------------------------------------------------------------
# Pipes and devices: streamed into, never replaced


@pytest.mark.parametrize("fmt", ["csv", "json", "jsonl"])
def test_named_pipe_reader_gets_every_record(tmp_path, fmt):
    fifo = tmp_path / f"pipe.{fmt}"
    os.mkfifo(fifo)
    got = []
    reader = threading.Thread(target=lambda: got.append(fifo.read_text()), daemon=True)
    reader.start()
    with writers.open_writer(fifo) as w:
        w.write_all(RECORDS)
    reader.join(timeout=30)
    assert not reader.is_alive(), "the pipe's reader got no end of file"
    assert got == [expected_text(fmt)]
    assert stat.S_ISFIFO(os.lstat(fifo).st_mode)
    assert [p.name for p in tmp_path.iterdir()] == [fifo.name]


def test_dev_null_with_overwrite_stays_a_character_device(candidates):
    before = os.stat("/dev/null")
    assert stat.S_ISCHR(before.st_mode)
    # checked first: a wrong answer here would have a root run replace /dev/null
    assert writers.output_target("/dev/null").kind == "stream"
    result = invoke("score", candidates, "-o", "/dev/null", "--overwrite", "--format", "csv")
    assert result.exit_code == 0, result.output
    after = os.lstat("/dev/null")
    assert stat.S_ISCHR(after.st_mode) and after.st_rdev == before.st_rdev
    assert after.st_ino == before.st_ino
    # nothing is replaced, so no --overwrite is needed
    assert invoke("score", candidates, "-o", "/dev/null", "--format", "jsonl").exit_code == 0
    # a device has no suffix to name a format: CSV, as on standard output
    assert writers.format_from_path("/dev/null") == "csv"
    assert invoke("score", candidates, "-o", "/dev/null").exit_code == 0


def test_dev_stdout_into_a_redirected_file_writes_through_the_descriptor(candidates, tmp_path):
    assert writers.output_target("/dev/stdout").kind == "stream"  # also here, under pytest
    link_before = os.lstat("/dev/stdout")
    out = tmp_path / "redirected.jsonl"
    with open(out, "w") as f:
        proc = subprocess.run([sys.executable, "-m", "softgrasp_cli", "score", str(candidates),
                               "-o", "/dev/stdout", "--overwrite", "--format", "jsonl"],
                              stdout=f, stderr=subprocess.PIPE, text=True, timeout=120,
                              env={**os.environ, "PYTHONPATH": str(ROOT)})
    assert proc.returncode == 0, proc.stderr
    (record,) = map(json.loads, out.read_text().splitlines())
    assert record["id"] == "sym" and record["status"] == "ok"
    link_after = os.lstat("/dev/stdout")
    assert stat.S_ISLNK(link_after.st_mode) and link_after.st_ino == link_before.st_ino


def test_resume_needs_a_regular_file(tmp_path):
    fifo = tmp_path / "pipe.jsonl"
    os.mkfifo(fifo)
    with pytest.raises(OutputError, match="pipe.jsonl: only a regular file can be continued"):
        writers.open_writer(fifo, append=True)


# --------------------------------------------------------------------------------------
# Paths that cannot be written: exit 2, one line naming the path, nothing left behind


def _unusable(tmp_path, case: str) -> tuple[Path, str]:
    """An output path that cannot be written, and words its message must hold."""
    if case == "missing-folder":
        return tmp_path / "no" / "such" / "out", "folder"
    if case == "folder-is-a-file":
        (tmp_path / "plain.txt").write_text("")
        return tmp_path / "plain.txt" / "out", "Not a directory"
    if case == "is-a-folder":
        (tmp_path / "out.csv").mkdir()
        return tmp_path / "out.csv", "is a folder"
    if case == "read-only-folder":
        if IS_ROOT:  # root writes into a chmod 555 folder; sysfs refuses new files even to root
            return Path("/sys/softgrasp-out"), "Permission denied"
        folder = tmp_path / "ro"
        folder.mkdir()
        folder.chmod(0o555)
        return folder / "out", "Permission denied"
    raise AssertionError(case)


@pytest.mark.parametrize("fmt", ["csv", "json", "jsonl"])
@pytest.mark.parametrize("case", ["missing-folder", "folder-is-a-file", "is-a-folder",
                                  "read-only-folder"])
def test_unwritable_output_exits_2_with_one_line_naming_it(candidates, tmp_path, case, fmt):
    path, words = _unusable(tmp_path, case)
    if case != "is-a-folder":
        path = path.with_suffix(f".{fmt}")
    try:
        result = invoke("score", candidates, "-o", path, "--format", fmt)
        assert result.exit_code == 2, result.output
        assert result.stdout == ""
        lines = result.stderr.splitlines()
        assert len(lines) == 1, result.stderr
        assert lines[0].startswith(f"softgrasp: error: {path}: ") and words in lines[0]
        assert "Traceback" not in result.stderr
        with pytest.raises(OutputError, match=words):
            writers.open_writer(path, fmt)
    finally:
        if case == "read-only-folder":
            path.parent.chmod(0o755)
    assert not path.is_file()


def test_unwritable_output_in_a_real_run_has_no_traceback(candidates, tmp_path):
    path = tmp_path / "missing" / "out.csv"
    proc = subprocess.run([sys.executable, "-m", "softgrasp_cli", "score", str(candidates),
                           "-o", str(path)], capture_output=True, text=True, timeout=120,
                          env={**os.environ, "PYTHONPATH": str(ROOT)})
    assert proc.returncode == 2
    assert proc.stdout == ""
    assert proc.stderr == (f"softgrasp: error: {path}: cannot write here: folder "
                           f"{path.parent} does not exist\n")


def test_a_failed_write_is_an_output_error_naming_the_path():
    """Linux's /dev/full fails every write with ENOSPC: a full disk, midway through a run."""
    if not os.path.exists("/dev/full"):
        pytest.skip("no /dev/full")
    with pytest.raises(OutputError, match=r"^/dev/full: cannot write: No space left on device"):
        with writers.open_writer("/dev/full", "jsonl") as w:
            w.write_all(RECORDS)


def test_a_failed_rename_is_an_output_error_and_leaves_the_old_file(tmp_path, monkeypatch):
    path = tmp_path / "out.csv"
    path.write_text("old\n")

    def read_only(src, dst):
        raise OSError(errno.EROFS, os.strerror(errno.EROFS))

    monkeypatch.setattr(writers.os, "replace", read_only)
    with pytest.raises(OutputError, match=f"^{path}: cannot write: Read-only file system$"):
        with writers.open_writer(path) as w:
            w.write_all(RECORDS)
    assert path.read_text() == "old\n"
    assert [p.name for p in tmp_path.iterdir()] == ["out.csv"]  # the temporary is gone
