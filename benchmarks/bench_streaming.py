"""Peak memory and time of reading array files of grasp candidates, row by row.

``python -m benchmarks.bench_streaming [--sizes 10000 100000 1000000] [--no-trace]``
writes ``(N, 4, 4)`` transforms (128 bytes a row) as ``.npy``, stored ``.npz``
(``numpy.savez``), compressed ``.npz`` (``numpy.savez_compressed``) and HDF5 (chunks of
``arrays.BLOCK`` rows) into a temporary folder, then iterates every candidate of each
(``arrays.open_reference``: checked, projected, a ``schema.Candidate`` each) in a fresh
process, twice: once untraced, for the time and the peak resident memory, once under
``tracemalloc`` for the peak of Python and numpy allocations (slower: tracing costs some
60 us a row). Prints a table and the figures as JSON.

Resident memory is the process's peak (``ru_maxrss``, and ``VmHWM`` of /proc/self/status)
and its growth over the peak before the file is opened (the imports, about 150 MiB, left
out). Linux carries ``ru_maxrss`` over from the forking parent, so the files are written by
another child: the parent never holds an array.
"""

from __future__ import annotations

import argparse
import json
import resource
import subprocess
import sys
import tempfile
import time
import tracemalloc
from pathlib import Path

import h5py
import numpy as np

KINDS = {"npy": "t.npy", "npz": "t.npz", "npz-compressed": "tc.npz", "h5": "t.h5"}


def write(folder: Path, n: int) -> None:
    """The transforms of ``n`` grasps in every kind of file: rotations about z, spread
    positions (a compressed member holds some entropy)."""
    from softgrasp_cli.input.arrays import BLOCK

    angle = np.linspace(0.0, 2 * np.pi, n)
    t = np.zeros((n, 4, 4))
    t[:, 0, 0] = t[:, 1, 1] = np.cos(angle)
    t[:, 0, 1], t[:, 1, 0] = -np.sin(angle), np.sin(angle)
    t[:, 2, 2] = t[:, 3, 3] = 1.0
    t[:, :3, 3] = np.random.default_rng(5).uniform(-0.1, 0.1, (n, 3))
    np.save(folder / KINDS["npy"], t)
    np.savez(folder / KINDS["npz"], transforms=t)
    np.savez_compressed(folder / KINDS["npz-compressed"], transforms=t)
    with h5py.File(folder / KINDS["h5"], "w") as f:
        f.create_dataset("transforms", data=t, chunks=(min(BLOCK, n), 4, 4))


def peak_kib() -> int:
    """VmHWM: this process's peak resident memory since it started (exec), KiB."""
    with open("/proc/self/status") as f:
        return next(int(line.split()[1]) for line in f if line.startswith("VmHWM:"))


def measure(file: Path, trace: bool) -> dict:
    """Iterate every candidate of ``file`` (in this process); the figures."""
    from softgrasp_cli.input.arrays import open_reference
    from softgrasp_cli.input.schema import Candidate

    before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    hwm = peak_kib()
    if trace:
        tracemalloc.start()
    start = time.perf_counter()
    rows = open_reference({"file": file.name, "transforms": "transforms"}, file.parent,
                          "bench.yaml")
    valid = sum(isinstance(c, Candidate) for c in rows)
    seconds = time.perf_counter() - start
    out = {"rows": len(rows), "valid": valid, "seconds": seconds}
    if trace:
        out["traced_peak_mib"] = tracemalloc.get_traced_memory()[1] / 2**20
        tracemalloc.stop()
    else:
        after = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
        out["maxrss_mib"] = after / 1024
        out["maxrss_growth_mib"] = (after - before) / 1024
        out["vmhwm_growth_mib"] = (peak_kib() - hwm) / 1024
    return out


def run(sizes=(10_000, 100_000, 1_000_000), trace: bool = True) -> list:
    results = []
    with tempfile.TemporaryDirectory() as tmp:
        for n in sizes:
            folder = Path(tmp) / str(n)
            folder.mkdir()
            subprocess.run([sys.executable, "-m", "benchmarks.bench_streaming", "--write",
                            str(folder), str(n)], check=True)
            for kind, name in KINDS.items():
                row = {"kind": kind, "n": n, "array_mib": n * 128 / 2**20,
                       "file_mib": (folder / name).stat().st_size / 2**20}
                for traced in (False, True) if trace else (False,):
                    out = subprocess.run(
                        [sys.executable, "-m", "benchmarks.bench_streaming", "--measure",
                         str(folder / name)] + (["--trace"] if traced else []),
                        capture_output=True, text=True, check=True)
                    got = json.loads(out.stdout)
                    assert got["valid"] == n, got
                    row.update({k: v for k, v in got.items() if k != "seconds"} if traced
                               else got)
                results.append(row)
                print(_line(row), flush=True)
    return results


def _line(row: dict) -> str:
    traced = row.get("traced_peak_mib")
    return (f"{row['kind']:>15} {row['n']:>9,} rows  array {row['array_mib']:7.1f} MiB  "
            f"file {row['file_mib']:7.1f} MiB  {row['seconds']:6.1f} s "
            f"({row['seconds'] / row['n'] * 1e6:5.1f} us/row)  ru_maxrss {row['maxrss_mib']:6.1f} "
            f"MiB (+{row['maxrss_growth_mib']:5.1f}, VmHWM +{row['vmhwm_growth_mib']:5.1f})  "
            f"traced peak "
            + ("-" if traced is None else f"{traced:5.1f} MiB"))


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--sizes", type=int, nargs="+", default=[10_000, 100_000, 1_000_000])
    parser.add_argument("--no-trace", action="store_true", help="skip the tracemalloc runs")
    parser.add_argument("--measure", type=Path, help=argparse.SUPPRESS)
    parser.add_argument("--trace", action="store_true", help=argparse.SUPPRESS)
    parser.add_argument("--write", nargs=2, help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.write is not None:
        write(Path(args.write[0]), int(args.write[1]))
        return
    if args.measure is not None:
        print(json.dumps(measure(args.measure, args.trace)))
        return
    results = run(tuple(args.sizes), trace=not args.no_trace)
    print(json.dumps(results, indent=1))


if __name__ == "__main__":
    main()
