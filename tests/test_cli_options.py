"""Every option of ``softgrasp score`` exercised, each with a value from outside the CLI:

- ``--compare linearised`` / ``ferrari-canny``, ``--edges``, ``--soft-samples``,
  ``--torque-length``: the record's ``q_linearised`` and ``epsilon`` equal the library's
  ``linearised_quality`` and ``ferrari_canny`` on the same patches (the record's centres of
  pressure and ``e_n``, the file's normals), with the torque length the option names (by
  default the box's largest radius about its centre, a closed form);
- ``-v`` / ``-q``: the log lines on stderr, by level;
- ``--progress`` / ``--no-progress``: the bar on a terminal (a pseudo-terminal) and off it;
- ``--format``: each format parsed back, and the option winning over the suffix of ``-o``.
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
import pty
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import trimesh
import yaml
from click.testing import CliRunner

from softgrasp_cli.cli.main import cli
from softgrasp_cli.frames import pad_frame
from softgrasp_cli.quality import ferrari_canny, grasp_quality, linearised_quality

ROOT = Path(__file__).resolve().parents[1]
SIZE = (0.06, 0.04, 0.10)  # the box, m, about the origin
MU, F_MAX = 0.7, 12.0
#: The box's largest radius about its centre, the default torque length of epsilon: its
#: corner's distance, the corner as an STL file stores it (float32).
BOX_RADIUS = math.sqrt(sum(float(np.float32(s / 2)) ** 2 for s in SIZE))

NORMALS = [[1.0, 0.0, 0.0], [-1.0, 0.0, 0.0]]


def contacts(z: float, y: float = 0.0) -> list:
    return [{"point": [-0.03, y, z], "normal": NORMALS[0]},
            {"point": [0.03, y, z], "normal": NORMALS[1]}]


CANDIDATES = [{"id": "sym", "contacts": contacts(0.0)},
              {"id": "high", "contacts": contacts(0.025, 0.004)}]


def write_doc(folder: Path, mesh: Path, candidates=CANDIDATES, **object_extra) -> Path:
    doc = {"version": 1,
           "object": {"mesh": str(mesh), "units": "m", "mass": 0.3, **object_extra},
           "gripper": {"pad": {"rectangle": [0.02, 0.02]}},
           "contact": {"mu": MU, "f_max": F_MAX},
           "candidates": candidates}
    path = folder / "f.yaml"
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    return path


@pytest.fixture(scope="module")
def folder(tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("opts")
    trimesh.creation.box(SIZE).export(folder / "box.stl")
    return folder


@pytest.fixture(scope="module")
def path(folder) -> Path:
    return write_doc(folder, folder / "box.stl", center_of_mass=[0.0, 0.0, 0.0])


def invoke(*args):
    return CliRunner().invoke(cli, [str(a) for a in args])


def records(*args) -> list:
    result = invoke("score", *args, "--format", "json")
    assert result.exit_code == 0, result.output
    return json.loads(result.stdout)


def grasp(record) -> dict:
    """The library's arguments for a record's grasp: its patches and the file's contact."""
    normals = np.array(NORMALS)
    return dict(points=np.array([f["cop"] for f in record["fingers"]]), normals=normals,
                e_n=np.array([f["e_n"] for f in record["fingers"]]), mu=MU,
                center=np.zeros(3), t1=np.array([pad_frame(n, None)[1] for n in normals]))


# --------------------------------------------------------------------------------------
# --compare, --edges, --soft-samples, --torque-length


def test_without_compare_the_comparison_fields_are_empty(path):
    for rec in records(path):
        assert rec["q_linearised"] is None and rec["epsilon"] is None


@pytest.mark.parametrize("edges", [4, 16])
def test_compare_linearised_equals_the_library_and_stays_below_q(path, edges):
    for rec in records(path, "--compare", "linearised", "--edges", edges):
        g = grasp(rec)
        t1 = g.pop("t1")
        expected = linearised_quality(**g, t1=t1, f_max=F_MAX, edges=edges)
        assert rec["q_linearised"] == pytest.approx(expected, rel=1e-12)
        assert 0 < rec["q_linearised"] <= rec["q"]
        assert rec["q"] == grasp_quality(**g, f_max=F_MAX).q  # the same patches
        assert rec["epsilon"] is None


def test_more_edges_give_a_larger_inner_approximation(path):
    """Edges at multiples of 2 pi / 4 are among those of 2 pi / 16: the 4-edge set is inside."""
    few = records(path, "--compare", "linearised", "--edges", 4)
    many = records(path, "--compare", "linearised", "--edges", 16)
    for a, b in zip(few, many):
        assert a["q_linearised"] <= b["q_linearised"] * (1 + 1e-9) <= b["q"] * (1 + 1e-9)
    assert few[1]["q_linearised"] < many[1]["q_linearised"]


def test_compare_ferrari_canny_defaults_to_the_object_radius(path):
    for rec in records(path, "--compare", "ferrari-canny"):
        expected = ferrari_canny(**grasp(rec), torque_length=BOX_RADIUS, edges=8,
                                 soft_samples=20, gws="l1")
        assert rec["epsilon"] == pytest.approx(expected, rel=1e-12)
        assert rec["epsilon"] > 0 and rec["q_linearised"] is None


@pytest.mark.parametrize("length", [0.01, 0.2])
def test_torque_length_changes_epsilon_as_the_library_says(path, length):
    default = records(path, "--compare", "ferrari-canny")
    scaled = records(path, "--compare", "ferrari-canny", "--torque-length", length)
    for d, s in zip(default, scaled):
        expected = ferrari_canny(**grasp(s), torque_length=length, edges=8, soft_samples=20,
                                 gws="l1")
        assert s["epsilon"] == pytest.approx(expected, rel=1e-12)
        assert s["epsilon"] != pytest.approx(d["epsilon"], rel=1e-6)
        assert s["q"] == d["q"]  # Q does not depend on it


@pytest.mark.parametrize("samples,edges", [(6, 3), (40, 12)])
def test_soft_samples_and_edges_reach_ferrari_canny(path, samples, edges):
    both = records(path, "--compare", "ferrari-canny", "--compare", "linearised",
                   "--soft-samples", samples, "--edges", edges)
    for rec in both:
        g = grasp(rec)
        assert rec["epsilon"] == pytest.approx(
            ferrari_canny(**g, torque_length=BOX_RADIUS, edges=edges, soft_samples=samples,
                          gws="l1"), rel=1e-12)
        assert rec["q_linearised"] == pytest.approx(
            linearised_quality(**g, f_max=F_MAX, edges=edges), rel=1e-12)


def test_soft_samples_matter(path):
    coarse = records(path, "--compare", "ferrari-canny", "--soft-samples", 6)
    fine = records(path, "--compare", "ferrari-canny", "--soft-samples", 40)
    assert coarse[1]["epsilon"] != pytest.approx(fine[1]["epsilon"], rel=1e-6)


@pytest.mark.parametrize("args,words", [
    (["--edges", "2"], "--edges"), (["--soft-samples", "3"], "--soft-samples"),
    (["--torque-length", "0"], "--torque-length"), (["--compare", "volume"], "--compare"),
    (["--format", "xml"], "--format")])
def test_bad_option_values_exit_2(path, args, words):
    result = invoke("score", path, *args)
    assert result.exit_code == 2 and words in result.stderr


# --------------------------------------------------------------------------------------
# -v / -q: log lines on stderr by level


@pytest.fixture(scope="module")
def open_box(folder) -> Path:
    """The box without one face: not watertight, so its centre of mass is estimated (a
    warning), with a pose candidate and no fingered gripper (an error record)."""
    mesh = trimesh.creation.box(SIZE)
    mesh.update_faces(np.arange(len(mesh.faces)) > 0)
    mesh.export(folder / "open.stl")
    sub = folder / "open"
    sub.mkdir()
    pose = {"id": "posed", "width": 0.08,
            "pose": {"position": [0, 0, 0.1], "quaternion": [0, 1, 0, 0]}}
    return write_doc(sub, folder / "open.stl", [CANDIDATES[0], pose])


def log_lines(*args) -> dict:
    """stderr of ``softgrasp ARGS`` grouped by level (a traceback's lines go with theirs)."""
    result = invoke(*args)
    assert result.exit_code == 0, result.output
    levels, level = {}, None
    for line in result.stderr.splitlines():
        if line.startswith("softgrasp: "):
            _, level, line = line.split(": ", 2)
        assert level is not None, result.stderr
        levels.setdefault(level, []).append(line)
    return levels


def test_default_log_shows_warnings_only(open_box, path):
    assert log_lines("score", path) == {}
    levels = log_lines("score", open_box)
    assert list(levels) == ["WARNING"]
    assert levels["WARNING"] == [f"{open_box}: mesh is not watertight: centre of mass taken "
                                 "as the area-weighted surface centroid"]


def test_verbose_adds_info_then_debug(open_box, monkeypatch):
    info = log_lines("-v", "score", open_box)
    assert set(info) == {"WARNING", "INFO"}
    # the pose candidate has no fingered gripper: invalid, found before scoring
    assert info["INFO"] == [f"{open_box}: 2 candidates, 1 invalid",
                            "wrote 2 records to <stdout> (0 already there)"]
    assert log_lines("-vv", "score", open_box) == info  # nothing failed while scoring

    def broken(*args, **kwargs):
        raise RuntimeError("solver exploded")

    monkeypatch.setattr("softgrasp_cli.pipeline.grasp_quality", broken)
    debug = log_lines("-vv", "score", open_box)
    assert set(debug) == {"WARNING", "INFO", "DEBUG"}
    assert debug["DEBUG"][0] == "candidate sym failed"  # with its traceback below
    assert any("RuntimeError: solver exploded" in line for line in debug["DEBUG"][1:])
    assert "DEBUG" not in log_lines("-v", "score", open_box)


def test_quiet_hides_warnings_and_counts_against_verbose(open_box):
    assert log_lines("-q", "score", open_box) == {}
    assert log_lines("score", "-q", open_box) == {}
    assert list(log_lines("-v", "-q", "score", open_box)) == ["WARNING"]
    assert log_lines("-vv", "score", "-q", open_box) == {}


# --------------------------------------------------------------------------------------
# --progress / --no-progress


def run_on_terminal(*args) -> tuple[int, str]:
    """``softgrasp ARGS`` with stderr on a pseudo-terminal; its exit code and what it shows."""
    leader, follower = pty.openpty()
    proc = subprocess.Popen([sys.executable, "-m", "softgrasp_cli", *map(str, args)],
                            stdout=subprocess.DEVNULL, stderr=follower,
                            env={**os.environ, "PYTHONPATH": str(ROOT)})
    os.close(follower)
    shown = b""
    while True:
        try:
            chunk = os.read(leader, 4096)
        except OSError:  # the terminal's last writer is gone
            break
        if not chunk:
            break
        shown += chunk
    os.close(leader)
    return proc.wait(timeout=120), shown.decode(errors="replace")


def test_progress_bar_by_default_on_a_terminal_only(path):
    code, shown = run_on_terminal("score", path)
    assert code == 0 and "scoring" in shown and "100%" in shown
    code, shown = run_on_terminal("score", path, "--no-progress")
    assert code == 0 and shown == ""
    assert invoke("score", path).stderr == ""  # not a terminal: no bar


def test_progress_forced_off_a_terminal(path):
    result = invoke("score", path, "--progress")
    assert result.exit_code == 0 and result.stderr.strip() == "scoring"
    assert invoke("score", path, "--no-progress").stderr == ""
    assert invoke("-q", "score", path, "--progress").stderr == ""  # quiet wins


# --------------------------------------------------------------------------------------
# --format


def test_each_format_reads_back_to_the_same_records(path, tmp_path):
    as_json = records(path)
    lines = invoke("score", path, "--format", "jsonl").stdout.splitlines()
    assert [json.loads(line) for line in lines] == as_json
    rows = list(csv.DictReader(io.StringIO(invoke("score", path, "--format", "csv").stdout)))
    assert [r["id"] for r in rows] == [r["id"] for r in as_json]
    assert [float(r["q"]) for r in rows] == [r["q"] for r in as_json]
    assert [float(r["cop_z_2"]) for r in rows] == [r["fingers"][1]["cop"][2] for r in as_json]
    assert invoke("score", path).stdout == invoke("score", path, "--format", "csv").stdout


def test_format_wins_over_the_suffix(path, tmp_path):
    out = tmp_path / "scores.txt"
    assert invoke("score", path, "-o", out).exit_code == 2  # a suffix that names no format
    assert invoke("score", path, "-o", out, "--format", "json").exit_code == 0
    assert json.loads(out.read_text()) == records(path)
    odd = tmp_path / "scores.csv"
    assert invoke("score", path, "-o", odd, "--format", "jsonl").exit_code == 0
    assert [json.loads(line) for line in odd.read_text().splitlines()] == records(path)
