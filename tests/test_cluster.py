"""Scoring on a Dask cluster (docs/output.md, "Cluster runs"): the bytes of the in-process
run for any cluster, a worker killed mid-run repeated elsewhere, the cluster gone, --resume,
a scheduler's address, progress lines, and the message when Dask is absent.

The reference of every comparison is the same batch scored in this process without Dask.
"""

from __future__ import annotations

import json
import os
import re
import signal
import socket
import sys

import distributed  # the cluster extra, installed by `make install`
import numpy as np
import pytest
import trimesh
import yaml
from click.testing import CliRunner

from batches import can_batch
from softgrasp_cli.cli.main import cli
from softgrasp_cli.cluster import MISSING, load
from softgrasp_cli.errors import InputError, WorkerLost
from softgrasp_cli.output.writers import record_to_dict
from softgrasp_cli.pipeline import prepare, score_jobs

# two clusters at once (the module's, a test's own) both try the default HTTP port: harmless
pytestmark = pytest.mark.filterwarnings("ignore:Port 8787 is already in use:UserWarning")


def invoke(*args, input=None):
    return CliRunner().invoke(cli, [str(a) for a in args], input=input)


def write(path, doc):
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    return path


def top_pose(k: int) -> dict:
    """The parallel jaw from above the box, lower to higher: palm collisions low, no contact high."""
    return {"id": f"p{k:02d}", "width": [0.08, 0.05, 0.09][k % 3],
            "pose": {"position": [0.0, 0.002 * (k % 4), 0.005 * k], "quaternion": [0, 1, 0, 0]}}


@pytest.fixture(scope="module")
def batch(tmp_path_factory) -> list:
    """Three objects in three files, every status among their records, an array file too."""
    folder = tmp_path_factory.mktemp("batch")
    trimesh.creation.box([0.06, 0.04, 0.10]).export(folder / "box.stl")
    head = {"version": 1, "object": {"name": "box", "mesh": str(folder / "box.stl"), "mass": 0.3},
            "gripper": "parallel-jaw"}
    poses = [top_pose(k) for k in range(16)]
    poses.append({"id": "bad-quat", "width": 0.08, "pose": {"position": [0, 0, 0.025], "quaternion": [0, 2, 0, 0]}})
    poses.append({"id": "wide", "width": 0.2, "pose": {"position": [0, 0, 0.025], "quaternion": [0, 1, 0, 0]}})
    a = write(folder / "a.yaml", {**head, "candidates": poses})
    can = can_batch(30)
    can["candidates"][3]["contacts"][0]["normal"] = [0.0, 0.0, 0.0]
    b = write(folder / "b.yaml", can)
    rows = np.tile(np.diag([1.0, -1.0, -1.0, 1.0]), (16, 1, 1))  # half a turn about x, as above
    rows[:, :3, 3] = [p["pose"]["position"] for p in poses[:16]]
    rows[5, 0, 0] = np.nan  # one row that is not a pose: an error record
    np.save(folder / "rows.npy", rows)
    c = write(folder / "c.yaml", {**head, "object": {**head["object"], "name": "box-array"},
                                  "candidates": {"file": "rows.npy", "widths": 0.08}})
    return [a, b, c]


@pytest.fixture(scope="module")
def client():
    """Two worker processes, one thread each, shared by the tests of this module."""
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster, distributed.Client(cluster) as c:
        yield c


def in_process(files, *extra) -> bytes:
    result = invoke("score", *files, "--format", "jsonl", *extra)
    assert result.exit_code == 0, result.output
    return result.stdout_bytes


def test_local_two_workers_give_the_in_process_bytes(batch, tmp_path):
    reference = in_process(batch)
    records = [json.loads(line) for line in reference.splitlines()]
    assert {r["status"] for r in records} == {"ok", "collision", "no_contact", "error"}
    assert {r["object"] for r in records} == {"box", "robosuite_can", "box-array"}
    codes = {r["id"]: r.get("reason_code") for r in records if r["status"] == "error"}
    assert codes["bad-quat"] == codes["5"] == "invalid_input"  # a bad candidate, a bad row
    out = tmp_path / "local.jsonl"
    result = invoke("score", *batch, "-o", out, "--cluster", "local:2")
    assert result.exit_code == 0, result.output
    assert out.read_bytes() == reference


def test_a_scheduler_address_gives_the_in_process_bytes_in_every_format(batch, tmp_path, client):
    for fmt in ("csv", "json"):
        reference = in_process(batch, "--format", fmt)
        result = invoke("score", *batch, "--format", fmt, "--cluster", client.scheduler.address)
        assert result.exit_code == 0, result.output
        assert result.stdout_bytes == reference
        # stderr is no terminal: a line of progress at the end at least, as in a job's log
        assert re.fullmatch(r"softgrasp: scored 64 of 64 candidates \(\d+\.\d/s\)", result.stderr.splitlines()[-1])


def test_standard_input_and_one_candidate_per_chunk(batch, client):
    text = batch[1].read_text()
    result = invoke("score", "-", "--format", "jsonl", input=text)
    assert result.exit_code == 0, result.output
    jobs, _ = prepare(batch)
    engine = load()
    lines = [json.dumps(record_to_dict(r)) for r in engine.records(jobs, client, chunk=1)]
    assert lines == [json.dumps(record_to_dict(r)) for r in score_jobs(jobs)]
    on_cluster = invoke("score", "-", "--format", "jsonl", "--cluster", client.scheduler.address, input=text)
    assert on_cluster.exit_code == 0, on_cluster.output
    assert on_cluster.stdout_bytes == result.stdout_bytes


def test_a_worker_killed_mid_run_loses_and_repeats_nothing(tmp_path, client):
    path = write(tmp_path / "can.yaml", can_batch(120))
    jobs, scenes = prepare([path])
    reference = [json.dumps(record_to_dict(r)) for r in score_jobs(jobs, scenes=scenes)]
    before = client.run(os.getpid)
    records = load().records(jobs, client, chunk=6)
    lines = [json.dumps(record_to_dict(next(records))) for _ in range(6)]
    busy = [address for address, keys in client.processing().items() if keys]
    assert busy, "no worker holds a chunk: nothing to kill"
    os.kill(before[busy[0]], signal.SIGKILL)
    lines += [json.dumps(record_to_dict(r)) for r in records]
    assert lines == reference
    client.wait_for_workers(2, timeout=60)  # the nanny started a new one
    after = client.run(os.getpid)
    assert before[busy[0]] not in after.values()


def test_resume_after_an_interrupted_cluster_run(batch, tmp_path, client):
    out = tmp_path / "run.jsonl"
    address = client.scheduler.address
    assert invoke("score", *batch, "-o", out, "--cluster", address).exit_code == 0
    whole = out.read_bytes()
    assert whole == in_process(batch)
    for cut in (7, 40):  # in the first file, and in the array file
        out.write_bytes(b"".join(whole.splitlines(keepends=True)[:cut]))
        result = invoke("score", *batch, "-o", out, "--resume", "--cluster", address)
        assert result.exit_code == 0, result.output
        assert out.read_bytes() == whole


def test_the_cluster_gone_stops_the_run_with_what_was_written(tmp_path):
    path = write(tmp_path / "can.yaml", can_batch(60))
    jobs, _ = prepare([path])
    ids = [f"c{i:03d}" for i in range(60)]
    with distributed.LocalCluster(n_workers=1, processes=False, dashboard_address=None) as cluster, \
            distributed.Client(cluster) as client:
        records = load().records(jobs, client, chunk=6)
        assert [next(records).id for _ in range(6)] == ids[:6]
        cluster.close()
        with pytest.raises(WorkerLost) as lost:
            next(records)
    # the candidates in flight first, then those not yet handed out: all without a record
    assert lost.value.lost[0] == "c006" and lost.value.remaining == 54
    assert str(lost.value).startswith("the cluster was lost while scoring candidates 'c006'")


def test_a_file_changed_under_the_run_is_named(tmp_path, client):
    path = write(tmp_path / "can.yaml", can_batch(20))
    jobs, _ = prepare([path])
    write(path, can_batch(19))
    with pytest.raises(InputError, match="changed during the run: 19 candidates, 20"):
        list(load().records(jobs, client))


def test_a_scheduler_that_does_not_answer_exits_2(batch, monkeypatch):
    monkeypatch.setattr(load(), "CONNECT_WAIT", 0.5)
    with socket.socket() as s:  # a port no one listens on
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    result = invoke("score", *batch, "--cluster", f"tcp://127.0.0.1:{port}")
    assert result.exit_code == 2 and "no scheduler answers" in result.output


def test_cluster_excludes_workers_and_a_bad_local_count(batch):
    result = invoke("score", *batch, "--cluster", "local:2", "--workers", "2")
    assert result.exit_code == 2 and "exclude each other" in result.output
    result = invoke("score", *batch, "--cluster", "local:two")
    assert result.exit_code == 2 and "local:N" in result.output


def test_without_dask_the_run_says_what_to_install(batch, monkeypatch):
    import softgrasp_cli.cluster as package
    monkeypatch.delitem(sys.modules, "softgrasp_cli.cluster.run", raising=False)
    monkeypatch.delattr(package, "run", raising=False)
    monkeypatch.setitem(sys.modules, "distributed", None)  # import distributed raises ImportError
    result = invoke("score", *batch, "--cluster", "local:2")
    assert result.exit_code == 2
    assert "pip install 'softgrasp-cli[cluster]'" in result.output and MISSING in result.output


def test_progress_lines_in_a_log(monkeypatch, capsys):
    from softgrasp_cli.cli import score
    clock = iter([0.0, 3.0, 9.0, 10.5, 12.0, 25.0]).__next__
    ticker = score._Ticker(5, clock=clock)
    for _ in range(5):
        ticker.update(1)
    lines = capsys.readouterr().err.splitlines()
    # at 10.5 s (3 done), then the last at 25 s: 5 in 25 s
    assert lines == ["softgrasp: scored 3 of 5 candidates (0.3/s)", "softgrasp: scored 5 of 5 candidates (0.2/s)"]
