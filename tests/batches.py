"""Shared by the CLI and reliability tests: a batch of grasps on the robosuite can, and ways
to run softgrasp on it in this process or in a child process."""

from __future__ import annotations

import math
import os
import sys
from pathlib import Path

from click.testing import CliRunner

from softgrasp_cli.cli.main import cli

ROOT = Path(__file__).resolve().parents[1]
CAN = ROOT / "meshes" / "objects" / "robosuite_can.ply"


def env() -> dict:
    """The environment of a child ``python -m softgrasp_cli`` that imports this checkout."""
    old = os.environ.get("PYTHONPATH")
    return {**os.environ, "PYTHONPATH": str(ROOT) + (os.pathsep + old if old else "")}


def softgrasp_argv(*args) -> list:
    return [sys.executable, "-m", "softgrasp_cli", *map(str, args)]


def invoke(*args):
    return CliRunner().invoke(cli, [str(a) for a in args])


def can_batch(n: int, **contact) -> dict:
    """``n`` two-pad grasps around the can, 1.2 to 3.2 cm above its centre of mass (seconds
    of work for 120); ``contact`` fields, if any, as the file's ``contact``."""
    cands = []
    for i in range(n):
        a = 2.0 * math.pi * i / n
        d = [math.cos(a), math.sin(a), 0.0]
        z = 0.012 + 0.02 * ((7 * i) % n) / n
        cands.append({"id": f"c{i:03d}", "contacts": [
            {"point": [-0.04 * d[0], -0.04 * d[1], z], "normal": d},
            {"point": [0.04 * d[0], 0.04 * d[1], z], "normal": [-d[0], -d[1], 0.0]}]})
    doc = {"version": 1, "object": {"mesh": str(CAN), "units": "m", "mass": 0.3},
           "gripper": {"pad": {"rectangle": [0.01, 0.02]}}, "candidates": cands}
    if contact:
        doc["contact"] = contact
    return doc


def pool_workers(pid: int) -> list:
    """Process ids whose parent is ``pid`` (from /proc), but multiprocessing's resource
    tracker: the pool's workers."""
    out = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                stat = (entry / "stat").read_text()
                command = (entry / "cmdline").read_bytes()
            except OSError:
                continue
            if int(stat.rsplit(")", 1)[1].split()[1]) == pid and b"resource_tracker" not in command:
                out.append(int(entry.name))
    return sorted(out)
