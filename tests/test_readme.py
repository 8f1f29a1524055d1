"""The README's examples, run: its printed output against today's, its Python blocks.

A fenced block whose first line is ``$ softgrasp ...`` holds a shell command and what it
prints. The command is run by bash from the checkout, with this interpreter's ``softgrasp``
first on the PATH, and what it prints must match the block: numbers to 1e-12 relative,
every other word exactly. ``python -m tests.test_readme`` prints today's blocks
(``--write`` puts them into README.md).
"""

import contextlib
import io
import math
import os
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
README = REPO / "README.md"
RTOL = 1e-12


def fenced_blocks(text):
    """The fenced blocks of a Markdown text: (info string, 1-based first line, lines)."""
    blocks, lines, i = [], text.splitlines(), 0
    while i < len(lines):
        if not lines[i].lstrip().startswith("```"):
            i += 1
            continue
        info, start = lines[i].strip()[3:].strip(), i + 1
        end = start
        while end < len(lines) and not lines[end].strip().startswith("```"):
            end += 1
        blocks.append((info, start + 1, lines[start:end]))
        i = end + 1
    return blocks


def command_blocks(text):
    """The blocks that show a ``softgrasp`` command and its output: (line number, lines)."""
    return [(n, lines) for _, n, lines in fenced_blocks(text)
            if lines and lines[0].startswith("$ softgrasp ")]


def run(command):
    """What the shell command prints on stdout, run by bash from the checkout."""
    env = dict(os.environ, PATH=os.pathsep.join([str(Path(sys.executable).parent),
                                                 os.environ.get("PATH", "")]))
    proc = subprocess.run(["bash", "-o", "pipefail", "-c", command], cwd=REPO, env=env,
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, f"{command}\n{proc.stderr}"
    return proc.stdout.splitlines()


def mismatches(printed, fresh):
    """Where the README's lines differ from today's output, word by word, as messages."""
    if len(printed) != len(fresh):
        return [f"{len(printed)} lines in the README, {len(fresh)} printed today"]
    out = []
    for i, (a, b) in enumerate(zip(printed, fresh)):
        a, b = a.split(), b.split()
        if len(a) != len(b):
            out.append(f"line {i + 1}: {len(a)} words in the README, {len(b)} printed today")
            continue
        for k, (x, y) in enumerate(zip(a, b)):
            try:
                same = x == y or math.isclose(float(x), float(y), rel_tol=RTOL, abs_tol=0.0)
            except ValueError:
                same = False
            if not same:
                out.append(f"line {i + 1}, word {k + 1}: README {x!r}, today {y!r}")
    return out


def regenerate(text):
    """The README text with every command block printed afresh."""
    lines = text.splitlines(keepends=True)
    for n, block in reversed(command_blocks(text)):
        fresh = [block[0]] + run(block[0][2:])
        lines[n - 1:n - 1 + len(block)] = [line + "\n" for line in fresh]
    return "".join(lines)


BLOCKS = command_blocks(README.read_text())
PYTHON = [(n, lines) for info, n, lines in fenced_blocks(README.read_text())
          if info.split()[:1] == ["python"]]


def test_the_readme_shows_a_command_and_a_python_block():
    assert BLOCKS and PYTHON


@pytest.mark.parametrize("block", [b for _, b in BLOCKS], ids=[f"README.md:{n}" for n, _ in BLOCKS])
def test_a_command_block_prints_what_the_code_prints(block):
    problems = mismatches(block[1:], run(block[0][2:]))
    assert not problems, "\n".join(problems[:20])


def test_mismatches_sees_the_eighth_digit_and_nothing_less():
    assert mismatches(["a  10.09127928535986"], ["a  10.09127929447386"])
    assert not mismatches(["a  10.09127928535986"], ["a  10.091279285359861"])
    assert mismatches(["a  ok"], ["a  error"]) and mismatches(["a"], ["a", "b"])


@pytest.mark.parametrize("first, block", PYTHON, ids=[f"README.md:{n}" for n, _ in PYTHON])
def test_a_python_block_runs(first, block):
    # blank lines above the block, so that a traceback names the README's own line numbers
    source = "\n" * (first - 1) + "\n".join(block)
    cwd, out = os.getcwd(), io.StringIO()
    os.chdir(REPO)
    try:
        with contextlib.redirect_stdout(out):
            exec(compile(source, str(README), "exec"), {"__name__": "__readme__"})
    finally:
        os.chdir(cwd)
    assert out.getvalue().strip(), "the block printed nothing"


if __name__ == "__main__":
    text = README.read_text()
    if sys.argv[1:] == ["--write"]:
        README.write_text(regenerate(text))
    else:
        for n, block in command_blocks(text):
            print("\n".join(["```"] + [block[0]] + run(block[0][2:]) + ["```"]))
