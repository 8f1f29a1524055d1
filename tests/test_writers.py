"""Records -> CSV / JSON / JSON Lines: exact round trips, streaming, atomic files, and
where records go (regular files through links, pipes, devices, unwritable paths)."""

from __future__ import annotations

import csv
import io
import json
import os

import hypothesis
import numpy as np
import pytest

from softgrasp_cli.output import writers as sio
from softgrasp_cli.output.records import FingerRecord, GraspRecord, Status
from softgrasp_cli.reasons import Reason

# Floats that a short or fixed-precision format would not bring back exactly.
AWKWARD = (0.1 + 0.2, 1e-300, 5e-324, 1.7976931348623157e308, -0.0, 2.0 / 3.0, 123456.789e-9)


def finger(k: int, force=True) -> FingerRecord:
    return FingerRecord(e_n=AWKWARD[k % 7] * 1e-3 + 1e-3, contact_area=(k + 1) * 2.1e-4 / 3,
                        force=(0.1 + 0.2) * (k + 1) if force else None,
                        cop=(AWKWARD[(k + 1) % 7], -1.0 / 3.0, 0.1 * k), depth=0.001)


def sample_records() -> list:
    return [
        GraspRecord("g001", Status.OK, q=np.float64(12.345678901234567), q_lower=12.3,
                    q_upper=12.4, mg=0.5 * 9.81, stable=np.bool_(True), margin=7.4,
                    worst_gravity=(np.float64(-0.0), 1.0 / 3.0, -np.sqrt(8.0 / 9.0)),
                    fingers=(finger(0), finger(1)), warnings=("centre of mass guessed",)),
        GraspRecord("g002", Status.NO_CONTACT, q=0.0, mg=4.905, stable=False, margin=-4.905,
                    fingers=(finger(2, force=False), FingerRecord(0.0, 0.0, None, None, 0.0),
                             finger(3)),
                    reason="finger 2 touches nothing", reason_code=Reason.NO_CONTACT,
                    warnings=("a", "b; c")),
        GraspRecord("g,003 \"quoted\"", Status.ERROR, reason_code=Reason.INVALID_INPUT,
                    error="candidates[2].contacts[0].normal: must be a unit vector, got length 0, "
                          "not 1"),
    ]


def test_record_to_dict_plain_types():
    d = sio.record_to_dict(sample_records()[0])
    assert list(d) == ["id", "status", "object", "source", "q", "q_lower", "q_upper", "mg", "stable", "margin",
                       "worst_gravity", "max_weight", "holding_gap", "q_linearised", "epsilon", "fingers",
                       "reason", "reason_code", "error", "settle_angle", "settle_axis", "settle_translation",
                       "labels", "warnings"]
    assert d["reason_code"] is None
    assert sio.record_to_dict(sample_records()[1])["reason_code"] == "no_contact"
    assert d["status"] == "ok" and type(d["status"]) is str
    assert type(d["q"]) is float and d["q"] == 12.345678901234567
    assert d["stable"] is True
    assert d["worst_gravity"] == [-0.0, 1.0 / 3.0, -np.sqrt(8.0 / 9.0)]
    assert type(d["worst_gravity"]) is list
    assert d["fingers"][0] == {"e_n": finger(0).e_n, "contact_area": finger(0).contact_area,
                               "force": finger(0).force, "cop": list(finger(0).cop),
                               "depth": 0.001, "hold_f_n": None, "hold_f_t": None,
                               "hold_tau": None}
    assert d["warnings"] == ["centre of mass guessed"]
    json.dumps(d, allow_nan=False)


def test_to_jsonable_hook():
    assert sio.to_jsonable(np.arange(3, dtype=np.int32)) == [0, 1, 2]
    assert sio.to_jsonable(np.eye(2)) == [[1.0, 0.0], [0.0, 1.0]]
    assert sio.to_jsonable(np.float32(0.5)) == 0.5 and type(sio.to_jsonable(np.int64(3))) is int
    assert sio.to_jsonable((Status.COLLISION, np.bool_(False))) == ["collision", False]
    assert sio.to_jsonable(float("nan")) is None and sio.to_jsonable(np.inf) is None
    assert sio.to_jsonable({"a": (1, 2)}) == {"a": [1, 2]}
    with pytest.raises(TypeError, match="cannot convert object to JSON"):
        sio.to_jsonable(object())


@pytest.mark.parametrize("name,fmt", [("out.csv", "csv"), ("out.json", "json"),
                                      ("out.jsonl", "jsonl"), ("out.ndjson", "jsonl"),
                                      ("OUT.CSV", "csv"), ("-", "csv")])
def test_format_from_suffix(name, fmt):
    assert sio.format_from_path(name) == fmt


def test_format_errors():
    assert sio.format_from_path("out.txt", "JSON") == "json"
    with pytest.raises(ValueError, match=r"cannot tell the output format from 'out.txt'"):
        sio.format_from_path("out.txt")
    with pytest.raises(ValueError, match="unknown output format 'xml'"):
        sio.format_from_path("out.csv", "xml")


def test_json_round_trip(tmp_path):
    records = sample_records()
    path = tmp_path / "out.json"
    with sio.open_writer(path) as w:
        w.write_all(records)
    back = json.loads(path.read_text())
    assert back == [sio.record_to_dict(r) for r in records]
    assert back[0]["q"] == 12.345678901234567 and back[0]["worst_gravity"][2] == -np.sqrt(8 / 9)


def test_json_empty_is_an_empty_list(tmp_path):
    path = tmp_path / "out.json"
    with sio.open_writer(path):
        pass
    assert json.loads(path.read_text()) == []


def test_jsonl_round_trip_and_flush_per_record(tmp_path):
    records = sample_records()
    path = tmp_path / "out.jsonl"
    with sio.open_writer(path) as w:
        w.write(records[0])
        on_disk = path.read_text()  # already there, before the writer closes
        assert on_disk.count("\n") == 1 and json.loads(on_disk)["id"] == "g001"
        for r in records[1:]:
            w.write(r)
    lines = path.read_text().splitlines()
    assert [json.loads(line) for line in lines] == [sio.record_to_dict(r) for r in records]


def parse_csv(text: str) -> list:
    return list(csv.DictReader(io.StringIO(text)))


def check_csv_rows(rows: list, records: list, n_fingers: int) -> None:
    assert len(rows) == len(records)
    for row, rec in zip(rows, records):
        assert row["id"] == rec.id and row["status"] == rec.status.value
        assert row["reason_code"] == ("" if rec.reason_code is None else rec.reason_code.value)
        for name in ("q", "q_lower", "q_upper", "mg", "margin", "reason", "error"):
            value = getattr(rec, name)
            if value is None:
                assert row[name] == ""
            elif isinstance(value, str):
                assert row[name] == value
            else:
                assert float(row[name]) == value  # exact
        assert row["stable"] == {None: "", True: "true", False: "false"}[
            None if rec.stable is None else bool(rec.stable)]
        gravity = rec.worst_gravity or (None,) * 3
        for axis, value in zip("xyz", gravity):
            cell = row[f"worst_gravity_{axis}"]
            assert (cell == "") if value is None else (float(cell) == value)
        assert row["warnings"] == "; ".join(rec.warnings)
        for k in range(1, n_fingers + 1):
            f = rec.fingers[k - 1] if k <= len(rec.fingers) else None
            cop = (f.cop if f is not None and f.cop is not None else (None,) * 3)
            values = {"e_n": f and f.e_n, "contact_area": f and f.contact_area,
                      "force": f and f.force, "cop_x": cop[0], "cop_y": cop[1],
                      "cop_z": cop[2], "depth": f and f.depth, "hold_f_n": f and f.hold_f_n,
                      "hold_tau": f and f.hold_tau}
            for name, value in values.items():
                cell = row[f"{name}_{k}"]
                if value is None:
                    assert cell == "", (rec.id, name, k)
                else:
                    assert float(cell) == value, (rec.id, name, k)
                    assert repr(float(cell)) == cell  # repr precision, nothing longer


def test_csv_round_trip_to_file(tmp_path):
    records = sample_records()
    path = tmp_path / "out.csv"
    with sio.open_writer(path) as w:  # finger count taken from the batch: 3
        w.write_all(records)
    text = path.read_text()
    header = text.splitlines()[0].split(",")
    assert header == sio.csv_header(3)
    assert header[:28] == ["id", "status", "object", "source", "q", "q_lower", "q_upper", "mg",
                           "stable", "margin", "worst_gravity_x", "worst_gravity_y",
                           "worst_gravity_z", "max_weight", "holding_gap", "q_linearised",
                           "epsilon", "reason", "reason_code", "error", "settle_angle",
                           "settle_axis_x", "settle_axis_y", "settle_axis_z", "settle_translation_x",
                           "settle_translation_y", "settle_translation_z", "warnings"]
    assert header[28:40] == ["e_n_1", "contact_area_1", "force_1", "cop_x_1", "cop_y_1",
                             "cop_z_1", "depth_1", "hold_f_n_1", "hold_f_t_x_1", "hold_f_t_y_1",
                             "hold_f_t_z_1", "hold_tau_1"]
    assert header[-1] == "hold_tau_3"
    check_csv_rows(parse_csv(text), records, 3)
    assert "\r" not in text


def test_csv_awkward_floats_exact(tmp_path):
    recs = [GraspRecord(f"r{i}", Status.OK, q=x, margin=np.float64(x)) for i, x in
            enumerate(AWKWARD)]
    buf = io.StringIO()
    with sio.open_writer("-", "csv", n_fingers=0, stdout=buf) as w:
        w.write_all(recs)
    rows = parse_csv(buf.getvalue())
    assert [float(r["q"]) for r in rows] == list(AWKWARD)
    assert [r["margin"] for r in rows] == [repr(x) for x in AWKWARD]
    assert rows[4]["q"] == "-0.0"


def test_csv_streams_with_n_fingers():
    buf = io.StringIO()
    records = sample_records()
    with sio.open_writer("-", "csv", n_fingers=4, stdout=buf) as w:
        assert buf.getvalue() == ",".join(sio.csv_header(4)) + "\n"  # header up front
        w.write(records[0])
        assert buf.getvalue().count("\n") == 2
        for r in records[1:]:
            w.write(r)
    check_csv_rows(parse_csv(buf.getvalue()), records, 4)


def test_csv_too_many_fingers_is_refused():
    with pytest.raises(ValueError, match="has 3 fingers, more than the 2 finger columns"):
        with sio.open_writer("-", "csv", n_fingers=2, stdout=io.StringIO()) as w:
            w.write(sample_records()[1])


def test_csv_stream_without_n_fingers_waits_for_close():
    buf = io.StringIO()
    with sio.open_writer("-", stdout=buf) as w:
        w.write_all(sample_records())
        assert buf.getvalue() == ""
    check_csv_rows(parse_csv(buf.getvalue()), sample_records(), 3)


def test_json_streams_to_stdout():
    buf = io.StringIO()
    with sio.open_writer("-", "json", stdout=buf) as w:
        w.write(sample_records()[0])
        assert '"g001"' in buf.getvalue()
    assert json.loads(buf.getvalue())[0]["id"] == "g001"


def test_jsonl_to_stdout_flushes_each_record():
    class Counting(io.StringIO):
        flushes = 0

        def flush(self):
            Counting.flushes += 1
            super().flush()

    buf = Counting()
    with sio.open_writer("-", "jsonl", stdout=buf) as w:
        w.write_all(sample_records())
        assert Counting.flushes == 3
    assert [json.loads(x)["id"] for x in buf.getvalue().splitlines()] == \
        [r.id for r in sample_records()]


def failing_records(n_before: int):
    records = sample_records()
    for i in range(n_before):
        yield records[i % len(records)]
    raise RuntimeError("worker died")


@pytest.mark.parametrize("name", ["out.csv", "out.json"])
def test_atomic_write_keeps_old_file_on_failure(tmp_path, name):
    path = tmp_path / name
    path.write_text("old contents\n")
    with pytest.raises(RuntimeError, match="worker died"):
        with sio.open_writer(path, n_fingers=3) as w:
            for rec in failing_records(2):
                w.write(rec)
    assert path.read_text() == "old contents\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == [name]  # no temporary left


@pytest.mark.parametrize("name", ["out.csv", "out.json"])
def test_atomic_write_leaves_no_file_on_failure(tmp_path, name):
    with pytest.raises(RuntimeError):
        with sio.open_writer(tmp_path / name) as w:
            w.write_all(failing_records(5))
    assert list(tmp_path.iterdir()) == []


def test_atomic_write_replaces_and_respects_umask(tmp_path):
    path = tmp_path / "out.csv"
    path.write_text("old\n")
    old = os.umask(0o022)
    try:
        with sio.open_writer(path) as w:
            w.write_all(sample_records())
    finally:
        os.umask(old)
    assert path.read_text().startswith("id,status,")
    assert os.stat(path).st_mode & 0o777 == 0o644
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.csv"]


def test_read_jsonl_ids_ignores_truncated_last_line(tmp_path):
    path = tmp_path / "out.jsonl"
    with sio.open_writer(path) as w:
        w.write_all(sample_records()[:2])
    text = path.read_text()
    path.write_text(text + text.splitlines()[0][:25])  # a kill in the middle of a line
    assert sio.read_jsonl_ids(path) == {"g001", "g002"}
    assert sio.read_jsonl_ids(tmp_path / "missing.jsonl") == set()


def test_read_jsonl_ids_rejects_corrupt_middle_line(tmp_path):
    path = tmp_path / "out.jsonl"
    path.write_text('{"id": "a"}\n{"id": \n{"id": "b"}\n')
    with pytest.raises(ValueError, match="out.jsonl: line 2: not valid JSON"):
        sio.read_jsonl_ids(path)
    path.write_text('{"id": "a"}\n[1]\n')
    with pytest.raises(ValueError, match="line 2: not a record with an 'id'"):
        sio.read_jsonl_ids(path)


def test_jsonl_append_drops_partial_line(tmp_path):
    records = sample_records()
    path = tmp_path / "out.jsonl"
    with sio.open_writer(path) as w:
        w.write(records[0])
    with open(path, "a") as f:
        f.write('{"id": "g002", "sta')  # killed here
    assert sio.read_jsonl_ids(path) == {"g001"}
    with sio.open_writer(path, append=True) as w:
        w.write_all(records[1:])
    lines = path.read_text().splitlines()
    assert [json.loads(x)["id"] for x in lines] == [r.id for r in records]


def test_append_only_for_jsonl(tmp_path):
    with pytest.raises(ValueError, match="only JSON Lines output can be appended"):
        sio.open_writer(tmp_path / "out.csv", append=True)


def test_stdout_default_is_sys_stdout(capsys):
    with sio.open_writer("-", "jsonl") as w:
        w.write(sample_records()[2])
    out = capsys.readouterr().out
    assert json.loads(out)["error"].endswith("got length 0, not 1")


def test_csv_floats_round_trip_property():
    st = hypothesis.strategies

    @hypothesis.given(st.lists(st.floats(allow_nan=False, allow_infinity=False), min_size=1,
                               max_size=20))
    @hypothesis.settings(max_examples=100, deadline=None)
    def check(values):
        buf = io.StringIO()
        recs = [GraspRecord(str(i), Status.OK, q=v,
                            fingers=(FingerRecord(v, abs(v), None, (v, -v, 0.0), 0.0),))
                for i, v in enumerate(values)]
        with sio.open_writer("-", "csv", n_fingers=1, stdout=buf) as w:
            w.write_all(recs)
        rows = parse_csv(buf.getvalue())
        assert [float(r["q"]) for r in rows] == values
        assert [float(r["cop_y_1"]) for r in rows] == [-v for v in values]
        back = [json.loads(json.dumps(sio.record_to_dict(r)))["q"] for r in recs]
        assert back == values

    check()


# --------------------------------------------------------------------------------------
# Label columns


def labelled_records() -> list:
    return [
        GraspRecord("a", Status.OK, q=1.5, fingers=(finger(0),),
                    labels={"flex/object_in_gripper": 1, "flex/motion": 0.1 + 0.2}),
        GraspRecord("b", Status.OK, q=2.5, labels={"flex/motion": np.float64(-0.0),
                                                  "simple/ok": np.bool_(True)}),
        GraspRecord("c", Status.ERROR, reason_code=Reason.INVALID_INPUT, error="bad"),
    ]


def test_csv_label_columns_come_after_the_fingers_and_read_back():
    names = ("flex/object_in_gripper", "flex/motion", "simple/ok")
    buf = io.StringIO()
    with sio.open_writer("-", "csv", n_fingers=1, labels=names, stdout=buf) as w:
        w.write_all(labelled_records())
    header, *rows = list(csv.reader(io.StringIO(buf.getvalue())))
    assert header[-4:] == ["hold_tau_1", "label_flex_object_in_gripper", "label_flex_motion",
                           "label_simple_ok"]
    cells = [dict(zip(header, row)) for row in rows]
    assert [c["label_flex_object_in_gripper"] for c in cells] == ["1", "", ""]
    assert [c["label_flex_motion"] for c in cells] == [repr(0.1 + 0.2), "-0.0", ""]
    assert [c["label_simple_ok"] for c in cells] == ["", "true", ""]
    assert float(cells[0]["label_flex_motion"]) == 0.1 + 0.2


def test_json_keeps_labels_a_mapping(tmp_path):
    path = tmp_path / "out.jsonl"
    with sio.open_writer(path) as w:
        w.write_all(labelled_records())
    got = [json.loads(line)["labels"] for line in path.read_text().splitlines()]
    assert got == [{"flex/object_in_gripper": 1, "flex/motion": 0.1 + 0.2},
                   {"flex/motion": -0.0, "simple/ok": True}, None]


def test_csv_labels_without_a_finger_count_are_taken_from_the_records():
    buf = io.StringIO()
    with sio.open_writer("-", "csv", labels=("simple/ok",), stdout=buf) as w:
        w.write_all(labelled_records())
    header = buf.getvalue().splitlines()[0].split(",")
    assert header[-3:] == ["label_simple_ok", "label_flex_object_in_gripper", "label_flex_motion"]


def test_a_label_with_no_column_and_two_labels_on_one_column_are_refused():
    with pytest.raises(ValueError, match=r"has labels \['flex/object_in_gripper', 'flex/motion'\]"):
        with sio.open_writer("-", "csv", n_fingers=1, labels=(), stdout=io.StringIO()) as w:
            w.write(labelled_records()[0])
    with pytest.raises(sio.OutputError, match="'a/b' and 'a_b' would both be column 'label_a_b'"):
        sio.open_writer("-", "csv", n_fingers=0, labels=("a/b", "a_b"), stdout=io.StringIO())
    with sio.open_writer("-", "jsonl", labels=("a/b", "a_b"), stdout=io.StringIO()):
        pass  # JSON keeps labels by name: no clash
