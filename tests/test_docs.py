"""docs/output.md against the code: every CSV column and JSON field the writers produce,
every reason code with its description, every exit code, and its shell examples run.

``python -m tests.test_docs`` prints the reason-code table from ``reasons.DESCRIPTIONS``,
to paste into docs/output.md when a code is added.
"""

from __future__ import annotations

import os
import re
import shlex
import shutil
import subprocess
import sys
from pathlib import Path

import click
import pytest

from softgrasp_cli.cli.main import EXIT_CODES
from softgrasp_cli.output import writers
from softgrasp_cli.output.records import FingerRecord, GraspRecord, Status
from softgrasp_cli.reasons import DESCRIPTIONS, Reason

ROOT = Path(__file__).resolve().parents[1]
DOC = ROOT / "docs" / "output.md"


def section(title: str) -> str:
    """The text of the ``## title`` section of docs/output.md."""
    text = DOC.read_text()
    match = re.search(rf"^## {re.escape(title)}\n(.*?)(?=^## |\Z)", text, re.S | re.M)
    assert match, f"docs/output.md has no section {title!r}"
    return match.group(1)


def table(title: str) -> list:
    """The rows of the first Markdown table of a section, as lists of cell texts."""
    rows = [line.strip().strip("|").split("|") for line in section(title).splitlines()
            if line.startswith("|")]
    return [[cell.strip() for cell in row] for row in rows[2:]]  # after header and rule


def names(cell: str) -> list:
    """The names in a cell: `worst_gravity_x`, `_y`, `_z` -> worst_gravity_x, _y, _z."""
    out = []
    for name in re.findall(r"`([^`]+)`", cell):
        out.append(out[-1][: out[-1].rindex("_")] + name if name.startswith("_") else name)
    return out


def reason_table() -> str:
    """The reason-code table as docs/output.md should hold it."""
    lines = ["| code | meaning |", "|---|---|"]
    lines += [f"| `{code.value}` | {text} |" for code, text in DESCRIPTIONS.items()]
    return "\n".join(lines)


def test_every_csv_column_is_documented_in_order():
    documented = [n for row in table("Record fields") for n in names(row[0])]
    produced = [re.sub(r"_1$", "_k", c) for c in writers.csv_header(1)]
    assert documented == produced
    # the writers number finger groups 1, 2, ... as the _k of the table
    assert writers.csv_header(2)[-len(writers.FINGER_COLUMNS):] == [
        c.replace("_k", "_2") for c in produced[-len(writers.FINGER_COLUMNS):]]


def test_the_label_columns_follow_the_documented_rule():
    row = next(r for r in table("Record fields") if r[0].startswith("label_PATH"))
    assert "after the finger columns" in row[0] and names(row[1]) == ["labels"]
    path, column = re.search(r"`([\w/]+)` in JSON .*? the column (label_\w+)", row[3]).groups()
    header = writers.csv_header(2, [path, "b"])
    assert header[:-2] == writers.csv_header(2)  # after every finger column
    assert header[-2:] == [column, "label_b"]


def test_the_parquet_types_are_those_the_writer_declares():
    from softgrasp_cli.output import parquet

    documented, other = {}, None
    for columns, kind in table("Parquet"):
        arrow = names(kind)[0]
        if columns == "every other column":
            other = arrow
        elif columns == "the label columns":
            documented["label_a"] = arrow
        else:
            documented.update(dict.fromkeys(names(columns), arrow))
    schema = parquet.schema(1, ["a"])
    assert set(documented) <= set(schema.names)
    assert {f.name: str(f.type).replace("<item: ", "<").replace("<element: ", "<")
            for f in schema} == {name: documented.get(name, other) for name in schema.names}
    assert all(f.nullable for f in schema)
    assert f"row groups of {parquet.ROW_GROUP:,} records" in " ".join(section("Parquet").split())


def test_the_summary_columns_are_documented_in_order():
    from softgrasp_cli.output.summary import ObjectSummary

    documented = [n for row in table("Summary") for n in names(row[0])]
    assert documented == list(ObjectSummary("x").as_dict())


def test_every_json_field_is_documented():
    finger = FingerRecord(e_n=0.001, contact_area=1e-4, force=None, cop=(0, 0, 0), depth=0.001)
    record = writers.record_to_dict(GraspRecord("a", Status.OK, fingers=(finger,)))
    documented = [n for row in table("Record fields") for n in names(row[1])]
    top = [n for n in documented if not n.startswith("fingers[")]
    assert top == [k for k in record if k != "fingers"]
    assert [n.split(".", 1)[1] for n in documented if n.startswith("fingers[")] == \
        list(record["fingers"][0])


def test_every_column_has_meaning_and_empty_rule():
    for row in table("Record fields"):
        assert len(row) == 5, row
        assert row[3] and row[4], row


def test_reason_codes_match_descriptions():
    rows = table("Reason codes")
    assert {names(code)[0]: text for code, text in rows} == \
        {code.value: text for code, text in DESCRIPTIONS.items()}
    assert set(DESCRIPTIONS) == set(Reason)  # every member has its description
    assert reason_table() in section("Reason codes")


def test_exit_codes_match_the_table_in_main():
    documented = {int(code) for code, _ in table("Exit codes")}
    assert documented == {0, click.UsageError.exit_code, *EXIT_CODES.values()}


# --------------------------------------------------------------------------------------
# The shell examples, run


def examples() -> list:
    """``(command, printed lines)`` of every ``console`` block: ``$ `` starts a command that
    runs on over the next lines while a quote is open."""
    found = []
    for block in re.findall(r"```console\n(.*?)```", DOC.read_text(), re.S):
        lines = block.splitlines()
        assert lines[0].startswith("$ "), block
        command = lines.pop(0)[2:]
        while True:
            try:
                shlex.split(command)
                break
            except ValueError:  # a quote still open
                command += "\n" + lines.pop(0)
        found.append((command, lines))
    return found


def test_examples_split_no_csv_on_commas():
    assert examples()
    for command, _ in examples():
        assert not re.search(r"(-F|-d|-t) ?(,|',')", command), command


@pytest.mark.skipif(shutil.which("jq") is None or shutil.which("bash") is None,
                    reason="needs bash and jq")
@pytest.mark.parametrize("command,printed", examples(), ids=lambda v: str(v)[:60])
def test_example_prints_what_the_doc_shows(command, printed):
    shell = (f"softgrasp() {{ {shlex.quote(sys.executable)} -m softgrasp_cli \"$@\"; }}\n"
             f"set -o pipefail\n{command}\n")
    proc = subprocess.run(["bash", "-c", shell], capture_output=True, text=True, cwd=ROOT,
                          timeout=300, env={**os.environ, "PYTHONPATH": str(ROOT)})
    assert proc.returncode == 0, proc.stderr
    assert [line.split() for line in proc.stdout.splitlines()] == \
        [line.split() for line in printed]


if __name__ == "__main__":
    print(reason_table())
