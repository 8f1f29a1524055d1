"""Two local Dask workers against one in-process worker on a four-object batch.

``python -m benchmarks.bench_cluster [--grasps 150] [--runs 3]`` writes four candidate files
(two-pad grasps around the robosuite can, each file its own object, ``--grasps`` each) and
scores them ``--runs`` times each way: in this process (``pipeline.score``, one worker), and on
a ``LocalCluster`` of two worker processes of one thread (``pipeline.score`` with its client);
the process pool of ``--workers 2`` is timed beside them for comparison.
The cluster is started once, its start timed apart; the three ways alternate, and before
each cluster run the workers forget the objects they prepared, so that every run prepares
each object again, as a fresh run does. Prints the medians, their ratio and the per-core rate, and the figures as JSON;
every cluster run's records are checked equal to the in-process run's.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import tempfile
import time
from pathlib import Path

import yaml

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from batches import can_batch  # noqa: E402

OBJECTS = 4


def write_batch(folder: Path, grasps: int) -> list[Path]:
    paths = []
    for k in range(OBJECTS):
        doc = can_batch(grasps + k)  # files of slightly different lengths, as a data set's
        doc["object"]["name"] = f"can-{k}"
        path = folder / f"can{k}.yaml"
        path.write_text(yaml.safe_dump(doc, sort_keys=False))
        paths.append(path)
    return paths


def forget() -> None:
    """On a worker: drop the jobs and scenes it keeps."""
    from softgrasp_cli.cluster import tasks
    tasks._KEPT.clear()


def timed(run) -> tuple[float, list]:
    start = time.perf_counter()
    out = run()
    return time.perf_counter() - start, out


def main(argv=None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--grasps", type=int, default=150, help="candidates per object")
    parser.add_argument("--runs", type=int, default=3)
    args = parser.parse_args(argv)

    from distributed import Client, LocalCluster

    from softgrasp_cli.pipeline import score

    with tempfile.TemporaryDirectory() as tmp:
        paths = write_batch(Path(tmp), args.grasps)
        n = sum(args.grasps + k for k in range(OBJECTS))
        start = time.perf_counter()
        with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster, \
                Client(cluster) as client:
            client.wait_for_workers(2)
            started = time.perf_counter() - start
            one, pool, two = [], [], []
            for _ in range(args.runs):  # interleaved: each run's three under the same load
                seconds, reference = timed(lambda: list(score(paths)))
                one.append(seconds)
                pool.append(timed(lambda: list(score(paths, workers=2)))[0])
                client.run(forget)
                seconds, records = timed(lambda: list(score(paths, client=client)))
                assert records == reference, "a cluster run's records differ from the in-process run's"
                two.append(seconds)
    result = {
        "candidates": n, "objects": OBJECTS, "runs": args.runs,
        "in_process_s": statistics.median(one), "cluster_2_s": statistics.median(two),
        "pool_2_s": statistics.median(pool),
        "cluster_start_s": started,
    }
    result["speedup"] = result["in_process_s"] / result["cluster_2_s"]
    result["per_core_per_s"] = n / result["in_process_s"]
    print(f"{n} candidates on {OBJECTS} objects, median of {args.runs} runs")
    print(f"  in process, 1 worker : {result['in_process_s']:7.2f} s  ({result['per_core_per_s']:.1f} candidates/s)")
    print(f"  LocalCluster, 2      : {result['cluster_2_s']:7.2f} s  (speed-up {result['speedup']:.2f}x; "
          f"start {started:.1f} s, not counted)")
    print(f"  --workers 2 (a pool) : {result['pool_2_s']:7.2f} s  (for comparison)")
    print(json.dumps(result))
    return result


if __name__ == "__main__":
    main()
