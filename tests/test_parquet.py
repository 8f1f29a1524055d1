"""Parquet output read back with pyarrow: the CSV's columns with their types and nulls, the
same values as JSON Lines bit for bit, row groups, pipes and standard output, atomic files."""

from __future__ import annotations

import json
import os
import re
import signal
import struct
import subprocess
import threading
import time

import pyarrow as pa
import pyarrow.parquet as pq
import pytest
import yaml

from batches import ROOT, can_batch, env, invoke, softgrasp_argv
from softgrasp_cli.output import parquet as spq
from softgrasp_cli.output import writers
from softgrasp_cli.output.records import FingerRecord, GraspRecord, Status
from softgrasp_cli.reasons import Reason

EXAMPLES = [ROOT / "configs" / "examples" / name for name in ("bottle_poses.yaml", "bar_fig10.yaml")]

LABELS = ("flex/object_in_gripper", "flex/motion")


def records() -> list:
    """An ok record with two fingers and labels, a no-contact one and an error."""
    finger = FingerRecord(e_n=0.004, contact_area=1.2e-4, force=None, cop=(0.1 + 0.2, -0.0, 1e-300),
                          depth=0.001)
    return [
        GraspRecord("g1", Status.OK, object="mug", source="mug.yaml", q=12.345678901234567,
                    q_lower=12.3, q_upper=12.4, mg=4.905, stable=True, margin=7.44,
                    worst_gravity=(0.0, 0.6, -0.8), fingers=(finger, finger),
                    labels={"flex/object_in_gripper": True, "flex/motion": 0.25},
                    warnings=("centre of mass estimated", "b; c")),
        GraspRecord("g2", Status.NO_CONTACT, object="mug", q=0.0, mg=4.905, stable=False,
                    margin=-4.905, fingers=(finger,), reason="finger 2 touches nothing",
                    reason_code=Reason.NO_CONTACT, labels={"flex/object_in_gripper": 3}),
        GraspRecord("=g3", Status.ERROR, reason_code=Reason.INVALID_INPUT, error="bad, very"),
    ]


def write(path, recs, **kwargs) -> pa.Table:
    with writers.open_writer(path, **kwargs) as w:
        w.write_all(recs)
    return pq.read_table(path)


def same_bits(a, b) -> bool:
    """Equal values, floats equal to the bit (-0.0 is not 0.0), None only for None."""
    if isinstance(a, float) or isinstance(b, float):
        return (type(a) is float and type(b) is float
                and struct.pack("<d", a) == struct.pack("<d", b))
    return type(a) is type(b) and a == b


def test_types_and_nulls(tmp_path):
    table = write(tmp_path / "s.parquet", records(), n_fingers=2, labels=LABELS)
    types = dict(zip(table.schema.names, table.schema.types))
    assert table.schema.names == writers.csv_header(2, LABELS)
    assert types["id"] == types["status"] == types["reason_code"] == types["object"] == pa.string()
    assert types["q"] == types["worst_gravity_x"] == types["cop_z_2"] == pa.float64()
    assert types["stable"] == pa.bool_()
    assert types["warnings"] == pa.list_(pa.string())
    assert types["label_flex_object_in_gripper"] == types["label_flex_motion"] == pa.float64()
    rows = table.to_pylist()
    assert rows[0]["status"] == "ok" and rows[1]["reason_code"] == "no_contact"
    assert rows[0]["warnings"] == ["centre of mass estimated", "b; c"] and rows[2]["warnings"] == []
    assert rows[0]["label_flex_object_in_gripper"] == 1.0  # True as 1
    assert rows[1]["label_flex_object_in_gripper"] == 3.0 and rows[1]["label_flex_motion"] is None
    assert same_bits(rows[0]["cop_y_1"], -0.0) and rows[0]["cop_z_1"] == 1e-300
    assert rows[0]["force_1"] is None  # no stiffness: null, not NaN
    assert rows[1]["e_n_2"] is None  # a record with one finger
    error = rows[2]
    assert error["id"] == "=g3"  # no spreadsheet escape: Parquet keeps text as it is
    assert error["q"] is None and error["stable"] is None and error["object"] is None
    assert error["error"] == "bad, very" and error["reason_code"] == "invalid_input"
    assert table.column("q").null_count == 1


def test_a_batch_of_errors_only_has_the_same_schema(tmp_path):
    errors_only = write(tmp_path / "e.parquet", records()[2:], n_fingers=2, labels=LABELS)
    assert errors_only.schema == write(tmp_path / "all.parquet", records(), n_fingers=2,
                                       labels=LABELS).schema
    assert errors_only.num_rows == 1
    empty = write(tmp_path / "none.parquet", [], n_fingers=2, labels=LABELS)
    assert empty.num_rows == 0 and empty.schema == errors_only.schema


def test_without_a_finger_count_the_columns_come_from_the_records(tmp_path):
    table = write(tmp_path / "b.parquet", records())  # held until close, as CSV is
    assert table.schema.names == writers.csv_header(2, LABELS[:1] + LABELS[1:])


def test_rows_are_written_in_row_groups(tmp_path):
    n = 2 * spq.ROW_GROUP + 1
    stream = (GraspRecord(f"c{i}", Status.OK, q=i / 7.0, stable=i % 2 == 0) for i in range(n))
    path = tmp_path / "big.parquet"
    with writers.open_writer(path, n_fingers=0) as w:
        w.write_all(stream)
    f = pq.ParquetFile(path)
    assert f.metadata.num_row_groups == 3
    assert [f.metadata.row_group(k).num_rows for k in range(3)] == [spq.ROW_GROUP] * 2 + [1]
    table = f.read(columns=["id", "q", "stable"])
    assert table.column("id").to_pylist() == [f"c{i}" for i in range(n)]
    assert table.column("q").to_pylist() == [i / 7.0 for i in range(n)]
    assert table.column("stable").to_pylist() == [i % 2 == 0 for i in range(n)]


def flatten(record: dict, columns) -> list:
    """A JSON record's value for each flat column, by the column naming of docs/output.md
    (``<vector>_x``, ``<field>_<k>`` for finger k, ``label_<path with / as _>``)."""
    labels = {"label_" + k.replace("/", "_"): v for k, v in (record.get("labels") or {}).items()}
    out = []
    for name in columns:
        if name in record and name not in ("fingers", "labels"):
            out.append(record[name])
        elif name in labels or name.startswith("label_"):
            out.append(labels.get(name))
        elif (m := re.fullmatch(r"(\w+)_([xyz])", name)) and m.group(1) in record:
            vector = record[m.group(1)]
            out.append(None if vector is None else vector["xyz".index(m.group(2))])
        else:
            field, k = re.fullmatch(r"(\w+)_(\d+)", name).groups()
            fingers = record["fingers"]
            finger = fingers[int(k) - 1] if int(k) <= len(fingers) else None
            vector = re.fullmatch(r"(\w+)_([xyz])", field)
            if finger is None:
                out.append(None)
            elif vector and vector.group(1) in finger:
                value = finger[vector.group(1)]
                out.append(None if value is None else value["xyz".index(vector.group(2))])
            else:
                out.append(finger[field])
    return out


def test_the_values_are_those_of_json_lines_bit_for_bit(tmp_path):
    jsonl = tmp_path / "r.jsonl"
    assert invoke("score", *EXAMPLES, "-o", jsonl).exit_code == 0
    out = tmp_path / "r.parquet"
    assert invoke("score", *EXAMPLES, "-o", out).exit_code == 0
    expected = [json.loads(line) for line in jsonl.read_text().splitlines()]
    table = pq.read_table(out)
    assert table.num_rows == len(expected) == 15
    for row, record in zip(table.to_pylist(), expected):
        for name, want in zip(table.schema.names, flatten(record, table.schema.names)):
            got = row[name]
            assert same_bits(got, want), (record["id"], name, got, want)


def test_to_standard_output_and_into_a_pipe(tmp_path):
    reference = tmp_path / "r.parquet"
    assert invoke("score", EXAMPLES[1], "-o", reference).exit_code == 0
    want = pq.read_table(reference)
    proc = subprocess.run(softgrasp_argv("score", EXAMPLES[1], "--format", "parquet"),
                          capture_output=True, env=env(), timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert pq.read_table(pa.BufferReader(proc.stdout)).equals(want)
    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)
    got = {}
    reader = threading.Thread(target=lambda: got.update(data=fifo.read_bytes()))
    reader.start()
    proc = subprocess.run(softgrasp_argv("score", EXAMPLES[1], "-o", fifo, "--format", "parquet"),
                          capture_output=True, env=env(), timeout=120)
    reader.join(timeout=60)
    assert proc.returncode == 0, proc.stderr
    assert pq.read_table(pa.BufferReader(got["data"])).equals(want)
    assert fifo.is_fifo()  # streamed into, never replaced
    proc = subprocess.run(softgrasp_argv("score", EXAMPLES[1], "-o", "/dev/null", "--format", "parquet"),
                          capture_output=True, env=env(), timeout=120)
    assert proc.returncode == 0 and proc.stdout == b"", proc.stderr


def test_a_parquet_stdout_without_format_is_csv_and_a_terminal_is_refused(tmp_path):
    proc = subprocess.run(softgrasp_argv("score", EXAMPLES[1]), capture_output=True, env=env(),
                          timeout=120)
    assert proc.stdout.startswith(b"id,status,")
    main, terminal = os.openpty()
    try:
        proc = subprocess.run(softgrasp_argv("score", EXAMPLES[1], "--format", "parquet"),
                              stdout=terminal, stderr=subprocess.PIPE, env=env(), timeout=120)
    finally:
        os.close(terminal)
        os.close(main)
    assert proc.returncode == 2
    assert b"refusing to write Parquet, a binary format, to a terminal" in proc.stderr


def test_resume_is_refused_and_overwrite_needed(tmp_path):
    out = tmp_path / "r.parquet"
    result = invoke("score", EXAMPLES[1], "-o", out, "--resume")
    assert result.exit_code == 2 and "--resume continues a JSON Lines file" in result.output
    assert not out.exists()
    assert invoke("score", EXAMPLES[1], "-o", out).exit_code == 0
    before = out.read_bytes()
    result = invoke("score", EXAMPLES[0], "-o", out)
    assert result.exit_code == 2 and "already exists" in result.output
    assert out.read_bytes() == before
    assert invoke("score", EXAMPLES[0], "-o", out, "--overwrite").exit_code == 0
    assert pq.read_table(out).num_rows == 7


def interrupted(n_before: int):
    for i in range(n_before):
        yield GraspRecord(f"c{i}", Status.OK, q=1.0)
    raise KeyboardInterrupt


@pytest.mark.parametrize("n_before", [0, 3, spq.ROW_GROUP + 5])
def test_an_interrupt_leaves_the_old_file_or_none(tmp_path, n_before):
    folder = tmp_path / "out"
    folder.mkdir()
    with pytest.raises(KeyboardInterrupt):
        with writers.open_writer(folder / "new.parquet", n_fingers=0) as w:
            w.write_all(interrupted(n_before))
    assert list(folder.iterdir()) == []
    old = folder / "old.parquet"
    write(old, records(), n_fingers=2, labels=LABELS)
    before = old.read_bytes()
    with pytest.raises(KeyboardInterrupt):
        with writers.open_writer(old, n_fingers=0) as w:
            w.write_all(interrupted(n_before))
    assert old.read_bytes() == before and [p.name for p in folder.iterdir()] == ["old.parquet"]


def test_an_interrupted_stream_gets_no_footer(tmp_path):
    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)
    got = {}
    reader = threading.Thread(target=lambda: got.update(data=fifo.read_bytes()))
    reader.start()
    with pytest.raises(KeyboardInterrupt):
        with writers.open_writer(fifo, "parquet", n_fingers=0) as w:
            w.write_all(interrupted(spq.ROW_GROUP + 5))  # one row group went out
    reader.join(timeout=60)
    assert got["data"].startswith(b"PAR1") and len(got["data"]) > 1000
    with pytest.raises(pa.ArrowInvalid):  # a reader sees a cut file, not a shorter whole one
        pq.read_table(pa.BufferReader(got["data"]))


def test_ctrl_c_mid_run_leaves_no_file(tmp_path):
    batch = tmp_path / "batch.yaml"
    batch.write_text(yaml.safe_dump(can_batch(2000)))  # still scoring when the signal comes
    folder = tmp_path / "out"
    folder.mkdir()
    proc = subprocess.Popen(softgrasp_argv("score", batch, "-o", folder / "s.parquet"),
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, env=env())
    try:
        deadline = time.monotonic() + 60
        while not any(folder.iterdir()) and time.monotonic() < deadline and proc.poll() is None:
            time.sleep(0.02)
        time.sleep(0.5)  # records are being scored
        assert proc.poll() is None, "the batch ended before the signal"
        os.kill(proc.pid, signal.SIGINT)
        proc.wait(timeout=60)
    finally:
        proc.kill()
        proc.wait(timeout=30)
        proc.stderr.close()
    assert proc.returncode == 130
    assert list(folder.iterdir()) == []


def test_the_file_is_the_same_byte_for_byte_for_any_number_of_workers(tmp_path):
    batch = tmp_path / "batch.yaml"
    batch.write_text(yaml.safe_dump(can_batch(24)))
    outs = [tmp_path / f"w{n}.parquet" for n in (1, 2)]
    for n, out in zip((1, 2), outs):
        assert invoke("score", batch, "-o", out, "--workers", n).exit_code == 0
    assert outs[0].read_bytes() == outs[1].read_bytes()
    assert pq.read_table(outs[0]).num_rows == 24
