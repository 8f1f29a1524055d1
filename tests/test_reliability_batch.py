"""How a batch ends when something outside the candidates goes wrong: exit codes of
interrupts and internal faults, bad option values, ``-q``, signals during a whole-file
write, a worker process killed mid-batch.

Expected values come from outside the code under test: the shells' convention of 128 + the
signal's number, the folder's listing (no file but the outputs), an uninterrupted run of the
same batch (byte for byte).
"""

from __future__ import annotations

import json
import multiprocessing
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
import yaml

from softgrasp_cli.cli import score as score_command

from batches import can_batch, env, invoke, pool_workers, softgrasp_argv

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def small(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("small") / "can4.yaml"
    path.write_text(yaml.safe_dump(can_batch(4), sort_keys=False))
    return path


@pytest.fixture(scope="module")
def batch(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("batch") / "can120.yaml"
    path.write_text(yaml.safe_dump(can_batch(120), sort_keys=False))
    return path


@pytest.fixture(scope="module")
def long_batch(tmp_path_factory) -> Path:
    """Long enough (some seconds on two workers) to be still scoring when a test signals it."""
    path = tmp_path_factory.mktemp("long") / "can2000.yaml"
    path.write_text(yaml.safe_dump(can_batch(2000), sort_keys=False))
    return path


# --------------------------------------------------------------------------------------
# Exit codes (issue 10, item 4)


def _raising(exc):
    def prepare(*args, **kwargs):
        raise exc
    return prepare


def test_an_unexpected_exception_exits_3_with_one_line(small, monkeypatch):
    monkeypatch.setattr(score_command, "prepare", _raising(RuntimeError("boom\nsecond line")))
    result = invoke("score", small)
    assert result.exit_code == 3
    assert result.stderr.splitlines() == [
        "softgrasp: internal error: RuntimeError: boom second line (run with -v for the traceback)"]
    verbose = invoke("-v", "score", small)
    assert verbose.exit_code == 3
    assert "Traceback (most recent call last)" in verbose.stderr
    assert verbose.stderr.splitlines()[-1] == "softgrasp: internal error: RuntimeError: boom second line"


def test_ctrl_c_exits_130_not_1(small, monkeypatch):
    monkeypatch.setattr(score_command, "prepare", _raising(KeyboardInterrupt()))
    result = invoke("score", small)
    assert result.exit_code == 128 + signal.SIGINT == 130
    assert result.stderr == ""  # click said "Aborted!" and exited 1


def test_fail_on_stays_1_and_usage_stays_2(small):
    assert invoke("score", small, "--fail-on", "unstable", "--set", "object.mass=100").exit_code == 1
    assert invoke("score", small, "--no-such-option").exit_code == 2


# --------------------------------------------------------------------------------------
# Option values (item 13)


@pytest.mark.parametrize("value", ["nan", "inf", "-inf", "NaN", "0", "-1", "metre"])
def test_torque_length_not_finite_and_positive_is_a_usage_error(small, value):
    result = invoke("score", small, "--compare", "ferrari-canny", "--torque-length", value)
    assert result.exit_code == 2, result.output
    assert "--torque-length" in result.stderr and result.stdout == ""


def test_a_finite_torque_length_is_used(small):
    result = invoke("score", small, "--compare", "ferrari-canny", "--torque-length", "0.05",
                    "--format", "jsonl")
    assert result.exit_code == 0, result.output
    records = [json.loads(line) for line in result.stdout.splitlines()]
    assert len(records) == 4 and all(r["status"] == "ok" and r["epsilon"] > 0 for r in records)


# --------------------------------------------------------------------------------------
# -q (item 15)

#: softgrasp with a scorer that divides by zero in numpy first, as an ill-conditioned
#: candidate's numerics would.
WARNING_SCORER = """
import sys
import numpy as np
from softgrasp_cli import pipeline
original = pipeline.score_candidate
def score_candidate(scene, candidate, *rest):
    np.float64(1.0) / np.float64(0.0)
    return original(scene, candidate, *rest)
pipeline.score_candidate = score_candidate
from softgrasp_cli.cli.main import cli
cli(sys.argv[1:], prog_name="softgrasp")
"""


@pytest.mark.parametrize("quiet", [(), ("-q",), ("score-q",)])
def test_quiet_silences_numpy_runtime_warnings(small, quiet):
    args = ["score", small, "--format", "jsonl"]
    if quiet == ("-q",):
        args.insert(0, "-q")
    elif quiet:
        args.append("-q")
    proc = subprocess.run([sys.executable, "-c", WARNING_SCORER, *map(str, args)],
                          capture_output=True, text=True, env=env(), timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert len(proc.stdout.splitlines()) == 4
    if quiet:
        assert proc.stderr == ""
    else:  # the injected warning does reach stderr without -q
        assert "RuntimeWarning: divide by zero" in proc.stderr


# --------------------------------------------------------------------------------------
# Signals during a whole-file write (item 5)


def _wait_for(predicate, timeout=60.0, proc=None) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return
        if proc is not None and proc.poll() is not None:
            pytest.fail(f"the run ended first (exit {proc.returncode})")
        time.sleep(0.02)
    pytest.fail("timed out")


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
@pytest.mark.parametrize("suffix,workers", [(".csv", 1), (".json", 2)])
def test_a_signal_mid_write_exits_128_plus_it_and_leaves_no_temporary_file(long_batch, tmp_path, sig,
                                                                           suffix, workers):
    folder = tmp_path / "out"
    folder.mkdir()
    out = folder / f"scores{suffix}"
    proc = subprocess.Popen(softgrasp_argv("score", long_batch, "-o", out, "--workers", workers),
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, env=env())
    try:
        _wait_for(lambda: any(folder.iterdir()), proc=proc)  # the temporary file is open
        time.sleep(0.5)  # and records are going into it
        assert proc.poll() is None, "the batch ended before the signal"
        os.kill(proc.pid, sig)
        proc.wait(timeout=60)
    finally:
        proc.kill()
        proc.wait(timeout=30)
        proc.stderr.close()
    assert proc.returncode == 128 + sig  # 130 for SIGINT, 143 for SIGTERM
    assert list(folder.iterdir()) == []  # no temporary file, and no half output


def test_a_signal_while_the_temporary_file_is_made_is_acted_on_after_it_is_listed(tmp_path,
                                                                                  monkeypatch):
    """Ctrl-C between creating the temporary file and handing it over: the interrupt still
    comes, and the command group's last act removes the file."""
    from softgrasp_cli.output import writers

    real_fdopen = os.fdopen

    def fdopen_interrupted(*args, **kwargs):
        os.kill(os.getpid(), signal.SIGINT)  # delivered here, before the file object exists
        return real_fdopen(*args, **kwargs)

    monkeypatch.setattr(writers.os, "fdopen", fdopen_interrupted)
    with pytest.raises(KeyboardInterrupt):
        writers.open_writer(tmp_path / "out.csv")
    assert len(list(tmp_path.iterdir())) == 1  # created, not yet handed over
    writers.discard_temporaries()
    assert list(tmp_path.iterdir()) == []


# --------------------------------------------------------------------------------------
# A worker killed mid-batch (item 1)


def test_score_jobs_names_the_candidates_a_killed_worker_held(batch):
    from softgrasp_cli.pipeline import WorkerLost, candidate_id, prepare, score_jobs

    jobs, scenes = prepare([batch])
    ids = [candidate_id(c) for c in jobs[0].candidates]
    records = score_jobs(jobs, workers=2, scenes=scenes)
    got = [next(records).id]  # the pool is up and working
    victims = [p.pid for p in multiprocessing.active_children()]  # the pool's workers
    assert len(victims) == 2
    killer = threading.Thread(target=os.kill, args=(victims[0], signal.SIGKILL))
    killer.start()
    killer.join()
    start = time.monotonic()
    with pytest.raises(WorkerLost) as caught:
        for record in records:
            got.append(record.id)
    assert time.monotonic() - start < 60
    lost = caught.value.lost
    assert lost and lost[0] not in got
    assert got == ids[:len(got)]  # in order, no gap
    assert lost == ids[len(got):len(got) + len(lost)]  # the next ones, in order
    assert caught.value.remaining == len(ids) - len(got)
    assert repr(lost[0]) in str(caught.value)
    assert {p.pid for p in multiprocessing.active_children()} & set(victims) == set()  # none left


def test_a_killed_worker_ends_the_run_and_resume_loses_and_repeats_nothing(batch, tmp_path):
    reference = tmp_path / "reference.jsonl"
    proc = subprocess.run(softgrasp_argv("score", batch, "-o", reference), capture_output=True,
                          text=True, env=env(), timeout=300)
    assert proc.returncode == 0, proc.stderr
    out = tmp_path / "out.jsonl"
    run = subprocess.Popen(softgrasp_argv("score", batch, "-o", out, "--workers", "2"),
                           stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, env=env())
    try:
        _wait_for(lambda: out.exists() and out.read_bytes().count(b"\n") >= 10, proc=run)
        workers = pool_workers(run.pid)
        assert len(workers) == 2, workers
        # as the OOM killer would, from another thread
        killer = threading.Thread(target=os.kill, args=(workers[0], signal.SIGKILL))
        killer.start()
        killer.join()
        _, stderr = run.communicate(timeout=60)  # never hangs
    finally:
        run.kill()
        run.wait(timeout=30)
    assert run.returncode == 4, stderr
    (line,) = stderr.splitlines()
    assert line.startswith("softgrasp: error: a worker process died while scoring candidates 'c")
    assert "--resume scores the rest" in line
    written = [json.loads(x)["id"] for x in out.read_text().splitlines()]
    assert written == [f"c{i:03d}" for i in range(len(written))] and len(written) < 120
    assert f"'c{len(written):03d}'" in line  # the first lost candidate is named

    proc = subprocess.run(softgrasp_argv("score", batch, "-o", out, "--resume", "--workers", "2"),
                          capture_output=True, text=True, env=env(), timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert out.read_text() == reference.read_text()  # nothing lost, nothing twice, byte for byte


def test_a_reader_that_leaves_is_exit_141_and_no_internal_error(batch):
    """``softgrasp score ... | head -1``: the catch-all of internal errors stays out of it."""
    proc = subprocess.Popen(softgrasp_argv("score", batch, "--format", "jsonl"),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=env())
    try:
        assert json.loads(proc.stdout.readline())["id"] == "c000"
        proc.stdout.close()  # the reader leaves
        _, stderr = proc.communicate(timeout=120)
    finally:
        proc.kill()
        proc.wait(timeout=30)
    assert proc.returncode == 128 + signal.SIGPIPE and stderr == b""


@pytest.mark.filterwarnings("ignore::pytest.PytestUnraisableExceptionWarning")  # Python's own report of the drop
def test_a_signal_that_python_dropped_in_a_ctypes_callback_is_raised_by_check():
    # numba compiling a kernel calls back into Python through ctypes (llvmlite); a signal
    # handler's exception raised there is printed and dropped by Python itself
    import ctypes

    from softgrasp_cli.cli import interrupts

    def body():
        signal.raise_signal(signal.SIGTERM)
        sum(range(10))  # bytecodes after the signal: its handler runs here, in the callback

    callback = ctypes.CFUNCTYPE(None)(body)
    with interrupts.raised_as_interrupts():
        callback()  # no exception comes out: Python dropped it
        with pytest.raises(interrupts.Terminated):
            interrupts.check()
    interrupts.check()  # the command's end clears what it received
