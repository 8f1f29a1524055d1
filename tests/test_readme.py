"""The README's examples, run: its printed tables against today's output, its Python blocks.

A fenced block whose first line is ``$ softgrasp ...`` holds a shell command and what it
prints. The command is run as ``softgrasp`` (click's runner, working directory the checkout),
its ``| cut`` and ``| column -t`` stages are applied as those tools would, and the printed
table must match: numbers to 1e-12 relative, every other cell exactly. ``python -m
tests.test_readme`` prints today's blocks (``--write`` puts them into README.md).
"""

import contextlib
import io
import math
import os
import re
import shlex
import sys
from pathlib import Path

import pytest
from click.testing import CliRunner

from softgrasp_cli.cli.main import cli

REPO = Path(__file__).resolve().parents[1]
README = REPO / "README.md"
RTOL = 1e-12
# column(1) of util-linux: cells padded to the widest of their column, two spaces between
_GAP = "  "


def fenced_blocks(text):
    """The fenced blocks of a Markdown text.

    Returns
    -------
    list of (str, int, list of str)
        Each block's info string, the line number of its first line (1-based) and its lines.
    """
    blocks, lines, i = [], text.splitlines(), 0
    while i < len(lines):
        m = re.match(r"^(\s*)(`{3,}|~{3,})(.*)$", lines[i])
        if m is None:
            i += 1
            continue
        fence, start = m.group(2), i + 1
        end = start
        while end < len(lines) and not lines[end].strip().startswith(fence):
            end += 1
        blocks.append((m.group(3).strip(), start + 1, lines[start:end]))
        i = end + 1
    return blocks


def command_blocks(text):
    """The blocks that show a ``softgrasp`` command and its output: (line number, lines)."""
    return [(n, lines) for info, n, lines in fenced_blocks(text)
            if lines and lines[0].startswith("$ softgrasp ")]


def cut_fields(spec):
    """The 0-based field indices of a ``cut -f`` list, in the order cut prints them.

    Returns
    -------
    callable
        Of the number of fields in a line, the sorted indices selected.
    """
    ranges = []
    for item in spec.split(","):
        lo, dash, hi = item.partition("-")
        first = int(lo) if lo else 1
        last = (int(hi) if hi else math.inf) if dash else first
        ranges.append((first, last))
    # cut prints each field once, in input order, whatever the order of the list
    return lambda n: [k for k in range(n) if any(a <= k + 1 <= b for a, b in ranges)]


def _option(args, short, long):
    """The value of ``-x VALUE``, ``-xVALUE`` or ``--long=VALUE`` among the args, or None."""
    for k, a in enumerate(args):
        if a == short or a == long:
            return args[k + 1]
        if a.startswith(short) and not a.startswith("--"):
            return a[len(short):]
        if a.startswith(long + "="):
            return a[len(long) + 1:]
    return None


def pipeline(command):
    """A shell line ``softgrasp ... [| cut ...] [| column -t ...]`` split into its stages.

    Returns
    -------
    args : list of str
        The ``softgrasp`` arguments.
    stages : list of (str, dict)
        ``("cut", {"delimiter", "fields"})`` and ``("column", {"separator"})``.
    """
    first, *rest = [shlex.split(s) for s in command.split("|")]
    assert first[0] == "softgrasp", command
    stages = []
    for words in rest:
        tool, options = words[0], words[1:]
        if tool == "cut":
            stages.append(("cut", {"delimiter": _option(options, "-d", "--delimiter") or "\t",
                                   "fields": cut_fields(_option(options, "-f", "--fields"))}))
        elif tool == "column" and ("-t" in options or "--table" in options):
            stages.append(("column", {"separator": _option(options, "-s", "--separator")}))
        else:
            raise ValueError(f"README command stage not understood: {' '.join(words)!r}")
    return first[1:], stages


def run(args):
    """What ``softgrasp ARGS`` prints on stdout, run from the checkout."""
    cwd = os.getcwd()
    os.chdir(REPO)
    try:
        result = CliRunner().invoke(cli, args, catch_exceptions=False)
    finally:
        os.chdir(cwd)
    assert result.exit_code == 0, result.output
    return result.stdout


def table(command):
    """The cells the README's command prints today: column's cells, or else the CSV's."""
    args, stages = pipeline(command)
    lines = run(args).splitlines()
    for tool, o in stages:
        if tool == "cut":
            d = o["delimiter"]
            lines = [d.join(cells[k] for k in o["fields"](len(cells)))
                     for cells in (line.split(d) for line in lines)]
        else:  # column -t splits on its separator, else on whitespace
            return [line.split(o["separator"]) if o["separator"] else line.split()
                    for line in lines]
    return [line.split(",") for line in lines]


def aligned(rows):
    """``column -t``'s layout of the rows: each cell padded to its column's widest."""
    widths = [max(len(r[k]) for r in rows if k < len(r)) for k in range(max(map(len, rows)))]
    return [_GAP.join(c.ljust(w) for c, w in zip(r, widths)).rstrip() for r in rows]


def read_aligned(lines):
    """The cells of a ``column -t`` table, cut at the columns its header starts."""
    starts = [m.start() for m in re.finditer(r"\S+", lines[0])]
    bounds = list(zip(starts, starts[1:] + [None]))
    return [[line[a:b].strip() for a, b in bounds] for line in lines]


def mismatches(printed, fresh):
    """The cells where the README's table differs from today's output, as messages."""
    if len(printed) != len(fresh):
        return [f"{len(printed)} rows in the README, {len(fresh)} printed today"]
    out = []
    for i, (a, b) in enumerate(zip(printed, fresh)):
        if len(a) != len(b):
            out.append(f"row {i}: {len(a)} cells in the README, {len(b)} printed today")
            continue
        for k, (x, y) in enumerate(zip(a, b)):
            try:
                same = x == y or math.isclose(float(x), float(y), rel_tol=RTOL, abs_tol=0.0)
            except ValueError:
                same = False
            if not same:
                out.append(f"row {i} ({a[0]}), column {k + 1} ({printed[0][k]}): "
                           f"README {x!r}, today {y!r}")
    return out


def _uses_column(command):
    return any(tool == "column" for tool, _ in pipeline(command)[1])


def fresh_block(lines):
    """A command block's lines as today's code prints them (the command line kept)."""
    command = lines[0][2:]
    rows = table(command)
    body = aligned(rows) if _uses_column(command) else [",".join(r) for r in rows]
    return [lines[0]] + body


def fields_for(command, names):
    """The ``cut -f`` list that selects the named columns from today's CSV, or None."""
    header = run(pipeline(command)[0]).splitlines()[0].split(",")
    if not set(names) <= set(header):
        return None
    picked, runs = sorted(header.index(n) + 1 for n in names), []
    for k in picked:
        if runs and k == runs[-1][1] + 1:
            runs[-1][1] = k
        else:
            runs.append([k, k])
    return ",".join(f"{a}-{b}" if b > a else f"{a}" for a, b in runs)


def regenerate(text):
    """The README text with every command block printed afresh."""
    lines = text.splitlines(keepends=True)
    for n, block in reversed(command_blocks(text)):
        lines[n - 1:n - 1 + len(block)] = [line + "\n" for line in fresh_block(block)]
    return "".join(lines)


BLOCKS = command_blocks(README.read_text())
PYTHON = [(n, lines) for info, n, lines in fenced_blocks(README.read_text())
          if info.split()[:1] == ["python"]]


def test_the_readme_shows_a_command_and_a_python_block():
    assert BLOCKS and PYTHON


@pytest.mark.parametrize("block", [b for _, b in BLOCKS],
                         ids=[f"README.md:{n}" for n, _ in BLOCKS])
def test_a_command_block_prints_what_the_code_prints(block):
    command, printed = block[0][2:], block[1:]
    cells = (read_aligned(printed) if _uses_column(command)
             else [line.split(",") for line in printed])
    fresh = table(command)
    problems = mismatches(cells, fresh)
    if cells[0] != fresh[0]:
        problems.insert(0, "the columns moved: the README's header is cut "
                           f"-f{fields_for(command, cells[0])}")
    assert not problems, "\n".join(problems[:20])


def test_the_column_layout_is_columns_own():
    # column -t keeps an empty cell as blanks; read_aligned reads it back empty
    rows = [["id", "q", "reason"], ["a", "", "no pad shape"], ["long-id", "1.5", ""]]
    assert aligned(rows) == ["id       q    reason", "a             no pad shape", "long-id  1.5"]
    assert read_aligned(aligned(rows)) == rows


def test_cut_selects_fields_as_cut_does():
    assert cut_fields("1-3,6-8,18")(20) == [0, 1, 2, 5, 6, 7, 17]
    assert cut_fields("5,2")(6) == [1, 4]
    assert cut_fields("-2,4-")(6) == [0, 1, 3, 4, 5]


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
            fresh = fresh_block(block)
            if _uses_column(block[0][2:]) and fresh[1].split() != block[1].split():
                print(f"README.md:{n}: the columns moved; the README's header is cut "
                      f"-f{fields_for(block[0][2:], block[1].split())}", file=sys.stderr)
            print("\n".join(["```"] + fresh + ["```"]))
