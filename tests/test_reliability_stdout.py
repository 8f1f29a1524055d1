"""Standard output that refuses records (issue 10, item 6): a full device (``> /dev/full``)
and a closed descriptor (``>&-``).

Each run goes through bash, as a user's shell sets the descriptor up; the expected outcome
is the exit table of docs/output.md (2: an output that cannot be used) and one line on
stderr, the reason as the kernel gives it (``ENOSPC``) or the descriptor's absence.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
BOTTLE = ROOT / "configs" / "examples" / "bottle.yaml"
POSES = ROOT / "configs" / "examples" / "bottle_poses.yaml"

#: Each redirection -> the reason the message must give.
REDIRECTIONS = {
    "> /dev/full": "No space left on device",
    ">&-": "it is closed",
}


def score_through_bash(redirection: str, *args) -> subprocess.CompletedProcess:
    """``softgrasp score ARGS REDIRECTION`` run by bash; stderr captured."""
    line = '"$0" -m softgrasp_cli score "$@" ' + redirection
    return subprocess.run(["bash", "-c", line, sys.executable, *map(str, args)],
                          stdout=subprocess.DEVNULL if redirection == ">&-" else None,
                          stderr=subprocess.PIPE, text=True, timeout=120)


@pytest.mark.skipif(not os.path.exists("/dev/full"), reason="no /dev/full")
@pytest.mark.parametrize("fmt", ["csv", "json", "jsonl"])
@pytest.mark.parametrize("redirection", REDIRECTIONS)
def test_unwritable_stdout_exits_2_with_one_line(redirection, fmt):
    run = score_through_bash(redirection, BOTTLE, "--format", fmt)
    assert run.returncode == 2, run.stderr
    assert run.stderr.splitlines() == [
        f"softgrasp: error: cannot write to standard output: {REDIRECTIONS[redirection]}"]


@pytest.mark.skipif(not os.path.exists("/dev/full"), reason="no /dev/full")
def test_full_stdout_with_workers_exits_2_and_leaves_no_worker():
    """Records flushed one by one from a pool: the first refused write stops the run. A
    worker left running would hold stderr open, and the run would time out."""
    run = score_through_bash("> /dev/full", POSES, "--format", "jsonl", "--workers", "2")
    assert run.returncode == 2, run.stderr
    assert run.stderr.splitlines() == [
        "softgrasp: error: cannot write to standard output: No space left on device"]
