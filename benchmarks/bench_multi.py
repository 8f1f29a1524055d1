"""``Q`` alone of three- and four-finger grasps: bench_hard's multi-finger case, by phase.

The pads of ``bench_hard.multi_grasps`` pressed on the 20,160-face sphere (three at 120 deg,
four at a tetrahedron's corners); ``grasp_quality`` on each of the first ``--grasps`` that
touch, ``--repeats`` times. Per grasp the median; the table shows the median and range over
the grasps, both as wall time (``time.perf_counter``) and as the process's CPU time
(``time.process_time``, less moved by other work on a shared machine), in milliseconds, for
``gws`` "linf" and "l1", and the general solver's phases (the search for ``q``, the lower
bound, and of it the convex hulls and the exact chart points; the hulls built per grasp).
Results print and are saved in ``benchmarks/results/multi.json``.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from benchmarks import meshes
from benchmarks.bench_hard import F_MAX, H_MAX, MU, multi_grasps
from benchmarks.run import PAD
from softgrasp_cli.contact.mesh import load_mesh
from softgrasp_cli.contact.patch import press_pad
from softgrasp_cli.frames import default_t1
from softgrasp_cli.quality import grasp_quality
from softgrasp_cli.quality.general import bound, search
from softgrasp_cli.quality.general.grasp import make_grasp
from softgrasp_cli.quality.hull import GrowingHull

RESULTS = Path(__file__).resolve().parent / "results"


def contacts(mesh, fingers: int, count: int):
    """(points, normals, e_n) of the first ``count`` grasps whose pads all touch."""
    out = []
    for g in multi_grasps(fingers, 4 * count):
        ps = [press_pad(mesh, p, n, PAD, H_MAX) for p, n in g]
        if all(p.in_contact for p in ps):
            out.append((np.array([p.cop for p in ps]), np.array([n for _, n in g]), np.array([p.e_n for p in ps])))
        if len(out) == count:
            break
    return out


def _median_of(fn, repeats, clock):
    times = []
    for _ in range(repeats):
        start = clock()
        fn()
        times.append(clock() - start)
    return statistics.median(times)


def q_times(grasps, center, gws, repeats):
    """Per grasp: median wall and CPU ms of ``grasp_quality``, and the reason code."""
    rows = []
    for p, n, e in grasps:
        call = lambda: grasp_quality(p, n, e, mu=MU, f_max=F_MAX, center=center, gws=gws)  # noqa: E731
        code = call().reason_code
        rows.append((1e3 * _median_of(call, repeats, time.perf_counter), 1e3 * _median_of(call, repeats, time.process_time),
                     None if code is None else str(code)))
    return rows


def phases(grasps, center, repeats):
    """Median CPU ms per grasp of the general solver's search, lower bound, and of the lower
    bound the hulls and the exact chart points (linf), and the mean number of hulls."""
    spent = {"search": [], "lower bound": [], "of which hulls": [], "of which exact chart points": [], "hulls per grasp": []}
    clocked = {"of which hulls": (GrowingHull, "update"), "of which exact chart points": (bound, "chart_points")}
    used = {k: [0.0, 0] for k in clocked}

    def timed(key, fn):
        def run(*args, **kwargs):
            start = time.process_time()
            out = fn(*args, **kwargs)
            used[key][0] += time.process_time() - start
            used[key][1] += 1
            return out
        return run

    originals = {k: getattr(owner, name) for k, (owner, name) in clocked.items()}
    for k, (owner, name) in clocked.items():
        setattr(owner, name, timed(k, originals[k]))
    try:
        for p, n, e in grasps:
            per = {k: [] for k in spent}
            for _ in range(repeats):
                gr = make_grasp(p, n, default_t1(n), e, center, MU, F_MAX, False)
                for u in used.values():
                    u[:] = [0.0, 0]
                t0 = time.process_time()
                S = search.minimise(gr)
                t1 = time.process_time()
                bound.lower_bound(gr, S, 1e-6)
                t2 = time.process_time()
                per["search"].append(1e3 * (t1 - t0))
                per["lower bound"].append(1e3 * (t2 - t1))
                for k in clocked:
                    per[k].append(1e3 * used[k][0])
                per["hulls per grasp"].append(used["of which hulls"][1])
            for k in spent:
                spent[k].append(statistics.median(per[k]))
    finally:
        for k, (owner, name) in clocked.items():
            setattr(owner, name, originals[k])
    out = {k: round(statistics.median(v), 3) for k, v in spent.items()}
    out["hulls per grasp"] = round(statistics.mean(spent["hulls per grasp"]), 2)
    return out


def main(argv=None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--grasps", type=int, default=12)
    parser.add_argument("--repeats", type=int, default=7)
    args = parser.parse_args(argv)
    work = Path(tempfile.gettempdir()) / "softgrasp-bench-meshes"
    work.mkdir(parents=True, exist_ok=True)
    sphere = load_mesh(meshes.write(meshes.sphere(meshes.SPHERES["sphere-20k"]), work, "sphere-20k"))
    center = sphere.center_of_mass
    result = {}
    for fingers in (3, 4):
        grasps = contacts(sphere, fingers, args.grasps)
        grasp_quality(*grasps[0], mu=MU, f_max=F_MAX, center=center)  # compiled kernels loaded
        row = {"grasps": len(grasps)}
        for gws in ("linf", "l1"):
            rows = q_times(grasps, center, gws, args.repeats)
            wall, cpu = [r[0] for r in rows], [r[1] for r in rows]
            row[gws] = {"q_ms": round(statistics.median(wall), 3), "q_ms_range": [round(min(wall), 3), round(max(wall), 3)],
                        "q_cpu_ms": round(statistics.median(cpu), 3), "q_cpu_ms_range": [round(min(cpu), 3), round(max(cpu), 3)],
                        "reasons": {str(c): sum(r[2] == c for r in rows) for c in sorted({r[2] for r in rows}, key=str)}}
        row["phases_cpu_ms (linf)"] = phases(grasps, center, max(3, args.repeats // 2))
        result[f"{fingers} fingers"] = row
        print(f"{fingers} fingers: {row}", file=sys.stderr)
    out = {"date": time.strftime("%Y-%m-%d"), "repeats": args.repeats, "shared machine": True, "cases": result}
    RESULTS.mkdir(exist_ok=True)
    (RESULTS / "multi.json").write_text(json.dumps(out, indent=1))
    print(json.dumps(out, indent=1))
    return out


if __name__ == "__main__":
    main()
