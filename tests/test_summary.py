"""``softgrasp summary``: counts per object equal to a count made here from the JSON Lines;
the same summary from JSON Lines, JSON, CSV and Parquet, files and stdin; bad files exit 2
naming the file and the line, record or row."""

from __future__ import annotations

import collections
import csv
import io
import json
import re

import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from batches import ROOT, invoke
from click.testing import CliRunner
from softgrasp_cli.cli.main import cli
from softgrasp_cli.output import writers
from softgrasp_cli.output.records import GraspRecord, Status
from softgrasp_cli.reasons import Reason

EXAMPLES = [ROOT / "configs" / "examples" / name for name in ("bottle_poses.yaml", "bar_fig10.yaml")]


def records() -> list:
    """Three objects, every status, a tie for the best q, an object without a q, and
    records without ``object`` (counted under their source) or without either."""
    out = []
    for i, (obj, status, q, stable) in enumerate([
            ("mug", "ok", 3.5, True), ("mug", "no_contact", 0.0, False), ("mug", "ok", 7.25, True),
            ("box", "collision", 0.0, False), ("mug", "ok", 7.25, False), ("box", "ok", 1.0, False),
            ("mug", "error", None, None), ("=cup", "error", None, None), (None, "ok", 2.0, True),
            (None, "ok", 9.0, True)]):
        source = None if i == 9 else f"{obj or 'old'}.yaml"
        out.append(GraspRecord(f"g{i}", Status(status), object=obj, source=source, q=q,
                               stable=stable, mg=None if q is None else 4.905,
                               reason_code=Reason.INVALID_INPUT if status == "error" else None,
                               error="bad" if status == "error" else None))
    return out


def expected(jsonl_text: str) -> list:
    """The summary computed here from the JSON Lines records."""
    by, order = collections.defaultdict(list), []
    for line in jsonl_text.splitlines():
        r = json.loads(line)
        key = r["object"] or r["source"] or "-"
        if key not in by:
            order.append(key)
        by[key].append(r)
    out = []
    for key in order:
        rs = by[key]
        counts = collections.Counter(r["status"] for r in rs)
        scored = [r for r in rs if r["q"] is not None]
        best = max(scored, key=lambda r: r["q"]) if scored else None  # max keeps the first
        out.append({"object": key, "candidates": len(rs),
                    **{s: counts[s] for s in ("ok", "no_contact", "collision", "error")},
                    "stable": sum(r["stable"] is True for r in rs),
                    "best_q": best and best["q"], "best_id": best and best["id"]})
    return out


def summary(*args, input=None):
    result = CliRunner().invoke(cli, ["summary", *map(str, args)], input=input)
    return result


@pytest.fixture
def written(tmp_path):
    """The records as JSON Lines, JSON, CSV and Parquet files."""
    paths = {}
    for fmt, suffix in (("jsonl", "jsonl"), ("json", "json"), ("csv", "csv"), ("parquet", "parquet")):
        paths[fmt] = tmp_path / f"r.{suffix}"
        with writers.open_writer(paths[fmt], n_fingers=0) as w:
            w.write_all(records())
    return paths


def test_counts_equal_a_count_of_the_json_lines(written):
    result = summary(written["jsonl"], "--format", "json")
    assert result.exit_code == 0, result.output
    got = json.loads(result.output)
    assert got == expected(written["jsonl"].read_text())
    assert [g["object"] for g in got] == ["mug", "box", "=cup", "old.yaml", "-"]
    mug = got[0]
    assert (mug["candidates"], mug["ok"], mug["stable"], mug["best_q"], mug["best_id"]) == \
        (5, 3, 2, 7.25, "g2")  # the tie goes to the first


def test_every_format_gives_the_same_summary(written):
    want = json.loads(summary(written["jsonl"], "--format", "json").output)
    for fmt, path in written.items():
        got = summary(path, "--format", "json")
        assert got.exit_code == 0, (fmt, got.output)
        # standard input, the format told by its first bytes
        piped = summary("-", "--format", "json", input=path.read_bytes())
        assert piped.exit_code == 0, (fmt, piped.output)
        assert piped.output == got.output, fmt
        rows = json.loads(got.output)
        if fmt == "csv":  # CSV keeps an object name starting with '=' as it wrote it: '=cup
            assert rows[2]["object"] == "'=cup"
            rows[2]["object"] = "=cup"
        assert rows == want, fmt


def test_csv_and_text_renderings(written):
    want = json.loads(summary(written["jsonl"], "--format", "json").output)
    rows = list(csv.DictReader(io.StringIO(summary(written["jsonl"], "--format", "csv").output)))
    assert list(rows[0]) == list(want[0])
    assert rows[2]["object"] == "'=cup" and rows[4]["object"] == "-"  # escaped; '-' stays '-'
    assert [float(r["best_q"]) if r["best_q"] else None for r in rows] == [w["best_q"] for w in want]
    text = summary(written["jsonl"]).output.splitlines()
    assert text[0].split() == list(want[0])
    table = [line.split() for line in text[1:]]
    assert table[0] == ["mug", "5", "3", "1", "0", "1", "2", "7.25", "g2"]
    assert table[2] == ["=cup", "1", "0", "0", "0", "1", "0", "-", "-"]
    # aligned under the header: names to the left, numbers to the right
    spans = [[m.span() for m in re.finditer(r"\S+", line)] for line in text]
    for row in spans[1:]:
        for k, ((start, end), (head_start, head_end)) in enumerate(zip(row, spans[0])):
            assert (start == head_start) if k in (0, 8) else (end == head_end), (row, k)


def test_a_real_run_summarised(tmp_path):
    out = tmp_path / "r.jsonl"
    assert invoke("score", *EXAMPLES, "-o", out).exit_code == 0
    result = summary(out, "--format", "json")
    assert result.exit_code == 0, result.output
    assert json.loads(result.output) == expected(out.read_text())
    parquet = tmp_path / "r.parquet"
    assert invoke("score", *EXAMPLES, "-o", parquet).exit_code == 0
    assert summary(parquet, "--format", "json").output == result.output
    assert sum(s["candidates"] for s in json.loads(result.output)) == 15


def test_an_empty_file_has_no_objects(tmp_path):
    (tmp_path / "e.jsonl").write_text("")
    result = summary(tmp_path / "e.jsonl", "--format", "json")
    assert result.exit_code == 0 and json.loads(result.output) == []


@pytest.mark.parametrize("name,content,message", [
    ("a.jsonl", '{"id": "a", "status": "ok"}\n\n{"id": "b", "status": "ok", "q": 1}\n{"id": "c"',
     "a.jsonl: line 4: not valid JSON"),
    ("b.jsonl", '{"id": "a", "status": "ok"}\n{"id": "b"}\n', "b.jsonl: line 2: no 'status'"),
    ("c.jsonl", '{"id": "a", "status": "done"}\n',
     "c.jsonl: line 1: status: must be one of ok, no_contact, collision, error, got 'done'"),
    ("d.jsonl", '{"id": "a", "status": "ok", "q": "high"}\n',
     "d.jsonl: line 1: q: must be a finite number or empty, got 'high'"),
    ("e.jsonl", '{"id": "a", "status": "ok", "stable": 1}\n',
     "e.jsonl: line 1: stable: must be true, false or empty, got 1"),
    ("f.json", '[{"id": "a", "status": "ok"}, 3]', "f.json: record 2: not a record"),
    ("g.json", '[{"id": "a", "status": "ok"},', "g.json: line 1: not valid JSON"),
    ("h.csv", "id,status,q\na,ok,1.5\nb,ok,x\n", "h.csv: line 3: q: not a number: 'x'"),
    ("i.csv", "id,status,q,stable\na,ok,1.5,maybe\n",
     "i.csv: line 2: stable: must be true, false or empty, got 'maybe'"),
    ("j.csv", "id,q\na,1.5\n", "j.csv: line 1: not a results file: no column 'status'"),
    ("k.csv", "id,status\na,ok,extra\n", "k.csv: line 2: 3 cells for 2 columns"),
    ("l.jsonl", b'{"id": "a", "status": "ok"}\n{"id": "\xff"}\n', "l.jsonl: line 2: not UTF-8 text"),
])
def test_a_bad_file_exits_2_naming_the_file_and_the_line(tmp_path, name, content, message):
    path = tmp_path / name
    path.write_bytes(content if isinstance(content, bytes) else content.encode())
    result = summary(path)
    assert result.exit_code == 2
    lines = result.output.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"softgrasp: error: {path}"[: -len(name)] + message), \
        result.output


def test_a_bad_parquet_file_names_the_file_and_the_row(tmp_path):
    path = tmp_path / "p.parquet"
    pq.write_table(pa.table({"id": ["a", None], "status": ["ok", "ok"]}), path)
    result = summary(path)
    assert result.exit_code == 2 and "p.parquet: row 2: no 'id'" in result.output
    cut = tmp_path / "cut.parquet"
    cut.write_bytes(b"PAR1" + b"\0" * 100)
    result = summary(cut)
    assert result.exit_code == 2 and "cut.parquet: not a Parquet file" in result.output


def test_a_missing_file_and_a_folder_exit_2(tmp_path):
    result = summary(tmp_path / "none.jsonl")
    assert result.exit_code == 2 and "none.jsonl: cannot read: No such file" in result.output
    result = summary(tmp_path)
    assert result.exit_code == 2 and "is a folder" in result.output


def test_help_names_the_formats_and_the_columns():
    result = CliRunner().invoke(cli, ["summary", "--help"])
    assert result.exit_code == 0
    for word in ("RESULTS", "Parquet", "no_contact", "best q", "--format", "text|csv|json"):
        assert word in result.output, word
