"""Large candidate files (issue 10): a file beyond ``MAX_BYTES`` is refused without being
read whole, and one within it parses in well under 1 GB."""

from __future__ import annotations

import io
import json
import subprocess
import sys
from pathlib import Path

import pytest
import trimesh
from click.testing import CliRunner

from softgrasp_cli.cli.main import EXIT_CODES, cli
from softgrasp_cli.errors import SoftgraspError
from softgrasp_cli.input import InputError, load_job
from softgrasp_cli.input import documents
from softgrasp_cli.input.documents import MAX_BYTES

HEADER = ("version: 1\nobject:\n  mesh: box.stl\n  mass: 0.3\ngripper:\n  pad:\n"
          "    circle: 0.008\ncandidates:\n")
ONE_MIB = 2**20


@pytest.fixture
def folder(tmp_path, monkeypatch):
    box = trimesh.creation.box([0.06, 0.04, 0.10])
    (tmp_path / "box.stl").write_bytes(box.export(file_type="stl"))
    monkeypatch.chdir(tmp_path)
    return tmp_path


def candidate(i: int) -> dict:
    """A two-contact candidate across the box's 4 cm side."""
    return {"id": f"g{i:07d}", "contacts": [
        {"point": [round(i % 1000 * 1e-6, 6), y, 0.0], "normal": [0, n, 0]}
        for y, n in ((-0.02, 1), (0.02, -1))]}


def block_candidate(c: dict) -> str:
    """``c`` in block style, as configs/examples lay files out, one number a line."""
    lines = [f"  - id: {c['id']}", "    contacts:"]
    for k in c["contacts"]:
        lines += ["      - point:"] + [f"          - {v}" for v in k["point"]]
        lines += ["        normal:"] + [f"          - {v}" for v in k["normal"]]
    return "\n".join(lines) + "\n"


def block_file(size: int) -> tuple[str, list]:
    """A valid block-style candidate file of at most ``size`` bytes, and its candidates."""
    parts, n, cands = [HEADER], len(HEADER), []
    while True:
        c = candidate(len(cands))
        text = block_candidate(c)
        if n + len(text) > size:
            return "".join(parts), cands
        parts.append(text)
        cands.append(c)
        n += len(text)


def padded(size: int) -> str:
    """A valid one-candidate file of exactly ``size`` bytes (a long comment)."""
    text = HEADER + block_candidate(candidate(0)) + "# "
    return text + "x" * (size - len(text) - 1) + "\n"


class Counting:
    """A binary stream that counts the bytes read from it."""

    def __init__(self, stream):
        self.stream = stream
        self.read_bytes = 0

    def read(self, n=-1):
        data = self.stream.read(n)
        self.read_bytes += len(data)
        return data

    def fileno(self):
        return self.stream.fileno()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.stream.close()


@pytest.fixture
def opened(monkeypatch):
    """The streams ``documents`` opens, counting what is read of them."""
    streams = []

    def counting_open(path, mode="r", *args, **kwargs):
        streams.append(Counting(open(path, mode, *args, **kwargs)))
        return streams[-1]

    monkeypatch.setattr(documents, "open", counting_open, raising=False)
    return streams


def test_a_file_one_byte_over_the_bound_is_refused_unread(folder, opened):
    (folder / "input.yaml").write_text(padded(MAX_BYTES + 1))
    result = CliRunner().invoke(cli, ["score", "input.yaml", "--format", "json"])
    assert result.exit_code == EXIT_CODES[SoftgraspError] == 2, result.output[:300]
    assert result.stdout == ""
    assert result.stderr == (
        f"softgrasp: error: input.yaml: larger than the limit of {MAX_BYTES} bytes (10 MiB); "
        f"split the candidates over several files (JSON takes a quarter of the memory YAML "
        f"does)\n")
    assert [s.read_bytes for s in opened] == [0]  # refused on its size, before reading


def test_a_file_at_the_bound_is_read(folder, opened):
    (folder / "input.yaml").write_text(padded(MAX_BYTES))
    job = load_job(folder / "input.yaml")
    assert [c.id for c in job.candidates] == ["g0000000"]
    assert [s.read_bytes for s in opened] == [MAX_BYTES]


def test_stdin_over_the_bound_stops_reading_at_the_bound(folder):
    stdin = Counting(io.BytesIO(padded(MAX_BYTES + 5 * ONE_MIB).encode()))
    with pytest.raises(InputError, match=f"<stdin>: larger than the limit of {MAX_BYTES} "
                                         f"bytes"):
        load_job("-", stdin=stdin)
    assert MAX_BYTES < stdin.read_bytes <= MAX_BYTES + ONE_MIB


# VmHWM, not ru_maxrss: Linux carries ru_maxrss across exec, so a child of a large pytest
# would report the parent's memory
PEAK = """
import re, sys
from softgrasp_cli.input import load_job
job = load_job(sys.argv[1])
with open("/proc/self/status") as f:
    kib = int(re.search(r"VmHWM:\\s*(\\d+) kB", f.read()).group(1))
print(len(job.candidates), kib * 1024)
"""


def peak_memory(path) -> tuple[int, int]:
    """Candidates read and peak resident bytes of a fresh interpreter loading ``path``."""
    out = subprocess.run([sys.executable, "-c", PEAK, str(path)], capture_output=True,
                         text=True, check=True, cwd=path.parent).stdout.split()
    return int(out[0]), int(out[1])


@pytest.mark.skipif(not Path("/proc/self/status").exists(), reason="peak memory from /proc")
def test_a_yaml_file_at_the_bound_parses_in_under_1_gb_and_json_in_less(folder):
    text, cands = block_file(MAX_BYTES)
    (folder / "big.yaml").write_text(text)
    (folder / "big.json").write_text(json.dumps(
        {"version": 1, "object": {"mesh": "box.stl", "mass": 0.3},
         "gripper": {"pad": {"circle": 0.008}}, "candidates": cands}))
    count, yaml_peak = peak_memory(folder / "big.yaml")
    assert count == len(cands) > 30_000
    assert yaml_peak < 2**30, yaml_peak / ONE_MIB
    # the same candidates as JSON: what the refusal's message promises, for the reading
    # itself (above what the interpreter and the imports hold with a one-candidate file)
    small, _ = block_file(4096)
    (folder / "small.yaml").write_text(small)
    _, base = peak_memory(folder / "small.yaml")
    count_json, json_peak = peak_memory(folder / "big.json")
    assert count_json == count
    assert json_peak - base < (yaml_peak - base) / 2, [p / ONE_MIB for p in (json_peak, yaml_peak, base)]
