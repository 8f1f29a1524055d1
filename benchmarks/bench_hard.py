"""Hard cases of issue 14: a thin-walled 130k-face cup, 2,000 Franka poses on a small mesh
from an ``.npz`` file, three- and four-finger grasps; each timed and profiled by stage.

Every figure is the median of repeated runs (``time.perf_counter``) through the CLI's engine
(``score_jobs``, one worker, the scene prepared beforehand). The profile (``cProfile``) is
reported as shares of the profiled time, applied to the unprofiled median. Results print and
are saved in ``benchmarks/results/hard.json``; docs/performance.md reads them.
"""

from __future__ import annotations

import argparse
import cProfile
import json
import os
import platform
import pstats
import statistics
import subprocess
import sys
import tempfile
import time
from collections import Counter
from pathlib import Path

import numpy as np

from benchmarks import meshes, shapes
from benchmarks.run import FRANKA_MESHES, PAD, franka_grasps, median_time
from softgrasp_cli.contact.mesh import load_mesh
from softgrasp_cli.contact.patch import press_pad
from softgrasp_cli.input import job_from_mapping
from softgrasp_cli.pipeline import prepare_scenes, score_jobs
from softgrasp_cli.quality import grasp_quality

RESULTS = Path(__file__).resolve().parent / "results"
H_MAX, MU, F_MAX = 0.001, 0.8, 15.0
#: Issue 14's targets: candidates/s, or ms for ``Q`` alone.
TARGETS = {"cup": 100.0, "franka": 300.0, "q_multi_ms": 5.0, "multi": 100.0}

#: (file suffix, function) -> stage; ``clip`` counts only the pad clip of the pressed faces
#: (placement clips too, inside ``place``).
STAGES = {
    ("contact/patch.py", "press_pad"): "patches",
    ("contact/placement.py", "place"): "placement",
    ("contact/placement.py", "touch_along_path"): "placement",
    ("contact/collision.py", "faces_in_box"): "placement: slab queries",
    ("contact/patch.py", "_visible"): "occlusion",
    ("contact/occlusion.py", "visible"): "occlusion: hidden-surface removal",
    ("contact/patch.py", "_integrals"): "integration",
    ("quality/measure.py", "grasp_quality"): "Q",
    ("quality/twofinger/search.py", "solve"): "Q: two-finger solver",
    ("quality/general/solver.py", "solve"): "Q: general solver",
    ("contact/collision.py", "collides_with"): "link collisions",
    ("contact/gripper.py", "placements"): "gripper kinematics",
}


def antipodal_grasps(centre, n: int, seed: int = 5, reach: float = 0.12):
    """Two pads pressing towards ``centre`` from opposite sides along random directions."""
    rng = np.random.default_rng(seed)
    axes = rng.normal(size=(n, 3))
    axes /= np.linalg.norm(axes, axis=1, keepdims=True)
    return [((centre + reach * a, -a), (centre - reach * a, a)) for a in axes]


def multi_grasps(fingers: int, n: int, seed: int = 5, reach: float = 0.06, placement: str = "regular"):
    """Pads pressing towards the origin: three at 120 deg in a random plane, or four at the
    corners of a randomly turned regular tetrahedron (the hardest for the general solver:
    a dozen minima of nearly one value); ``placement="random"``: each grasp's pads along
    random directions no two within 60 deg of each other."""
    from scipy.spatial.transform import Rotation

    if placement == "random":
        rng = np.random.default_rng(seed)
        grasps = []
        while len(grasps) < n:
            a = rng.normal(size=(fingers, 3))
            a /= np.linalg.norm(a, axis=1, keepdims=True)
            if np.max(a @ a.T - 2 * np.eye(fingers)) < 0.5:
                grasps.append([(reach * d, -d) for d in a])
        return grasps
    if fingers == 3:
        t = 2 * np.pi * np.arange(3) / 3
        base = np.column_stack([np.cos(t), np.sin(t), np.zeros(3)])
    else:
        base = np.array([[1, 1, 1], [1, -1, -1], [-1, 1, -1], [-1, -1, 1]]) / np.sqrt(3)
    turns = Rotation.random(n, random_state=np.random.default_rng(seed)).as_matrix()
    return [[(reach * a, -a) for a in base @ r.T] for r in turns]


def contact_job(path: Path, grasps, mass: float):
    mapping = {
        "version": 1,
        "object": {"mesh": str(path), "units": "m", "mass": mass},
        "gripper": {"pad": {"rectangle": [0.02, 0.03]}},
        "candidates": [
            {"id": f"g{k}", "contacts": [{"point": [float(v) for v in p], "normal": [float(v) for v in n]} for p, n in g]}
            for k, g in enumerate(grasps)
        ],
    }
    return job_from_mapping(mapping, source="bench", base_dir=path.parent)


def franka_job(path: Path, n: int, folder: Path):
    """``n`` franka-panda poses of ``benchmarks.run.franka_grasps``, read from an ``.npz``."""
    poses = np.array([c["pose"]["matrix"] for c in franka_grasps(path, n)])
    array = folder / f"{path.stem}-{n}.npz"
    np.savez(array, poses=poses)
    mapping = {"version": 1, "object": {"mesh": str(path), "units": "m", "mass": 0.3}, "gripper": "franka-panda",
               "candidates": {"file": str(array), "transforms": "poses", "widths": 0.08}}
    return job_from_mapping(mapping, source="bench", base_dir=folder)


def engine(job, repeats: int) -> dict:
    """Candidates/s through ``score_jobs`` (one worker), how they ended, and a profile."""
    scenes = prepare_scenes([job])

    def run():
        return list(score_jobs([job], scenes=scenes))

    seconds = median_time(run, repeats)
    records = run()
    n = len(records)
    return {"faces": len(scenes[0].mesh.faces), "candidates": n, "per_s": n / seconds,
            "ms_per_candidate": 1e3 * seconds / n,
            "statuses": dict(sorted(Counter(r.status.value for r in records).items())),
            "stages_ms": stages(run, seconds / n), "patches": sum(len(r.fingers) for r in records)}


def stages(fn, per_candidate_s: float) -> dict:
    """Milliseconds per candidate by stage: cProfile's shares of the profiled run, scaled to
    the unprofiled time (the profiler's own per-call cost inflates small calls), and how
    many times the exact hidden-surface removal ran."""
    profile = cProfile.Profile()
    profile.enable()
    fn()
    profile.disable()
    table = pstats.Stats(profile).stats
    total = sum(row[2] for row in table.values())
    out, removals = Counter(), 0
    for (file, _, name), (_, calls, _, cumulative, callers) in table.items():
        stage = next((s for (suffix, f), s in STAGES.items() if file.endswith(suffix) and name == f), None)
        if stage:
            out[stage] += cumulative
        if file.endswith("contact/pads.py") and name == "clip":  # the pressed faces' clip alone
            out["clipping"] += sum(c[3] for (cf, _, cn), c in callers.items() if cn == "press_pad")
        if file.endswith("contact/occlusion.py") and name == "visible":
            removals = calls
    top = out["patches"] + out["Q"] + out["link collisions"] + out["gripper kinematics"]
    out["rest (pipeline, records, Python)"] = total - top
    ms = {k: round(1e3 * per_candidate_s * v / total, 3) for k, v in sorted(out.items())}
    return ms | {"hidden-surface removals": removals}


def q_alone(mesh, grasps, repeats: int) -> dict:
    """Median ms of ``grasp_quality`` alone on grasps whose pads all touch."""
    times, kept = [], 0
    for g in grasps:
        ps = [press_pad(mesh, p, n, PAD, H_MAX) for p, n in g]
        if not all(p.in_contact for p in ps):
            continue
        kept += 1
        args = (np.array([p.cop for p in ps]), np.array([n for _, n in g]), np.array([p.e_n for p in ps]))
        times.append(median_time(lambda a=args: grasp_quality(*a, mu=MU, f_max=F_MAX, center=mesh.center_of_mass),
                                 repeats))
    return {"grasps": kept, "q_ms": 1e3 * statistics.median(times),
            "q_ms_range": [1e3 * min(times), 1e3 * max(times)]}


def _cpu_name() -> str:
    try:
        return next(l.split(":", 1)[1].strip() for l in open("/proc/cpuinfo") if l.startswith("model name"))
    except (OSError, StopIteration):
        return platform.processor()


def _commit() -> str:
    out = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True,
                         cwd=Path(__file__).resolve().parents[1])
    return out.stdout.strip() or "unknown"


def main(argv=None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--quick", action="store_true", help="fewer candidates and repeats")
    args = parser.parse_args(argv)
    repeats = 2 if args.quick else args.repeats
    scale = 5 if args.quick else 1
    work = Path(tempfile.gettempdir()) / "softgrasp-bench-meshes"
    work.mkdir(parents=True, exist_ok=True)
    result = {}

    cup = shapes.cup(noise=1e-4, seed=1)
    cup_path = meshes.write(cup, work, "cup-130k")
    start = time.perf_counter()
    load_mesh(cup_path)
    prepare_s = time.perf_counter() - start
    grasps = antipodal_grasps(cup.center_mass, 200 // scale)
    result["cup"] = engine(contact_job(cup_path, grasps, float(cup.mass)), repeats) | {"prepare_s": prepare_s}
    print(f"cup: {result['cup']}", file=sys.stderr)

    duck = FRANKA_MESHES[0]
    result["franka"] = engine(franka_job(duck, 2000 // scale, work), max(3, repeats // 2 + 1))
    print(f"franka: {result['franka']}", file=sys.stderr)

    sphere_path = meshes.write(meshes.sphere(meshes.SPHERES["sphere-20k"]), work, "sphere-20k")
    sphere = load_mesh(sphere_path)
    for fingers in (2, 3, 4):
        grasps = multi_grasps(fingers, 60 // scale) if fingers > 2 else meshes.sphere_grasps(60 // scale)
        row = q_alone(sphere, grasps[:12], 5 * repeats)
        row.update(engine(contact_job(sphere_path, grasps, 0.5), repeats))
        result[f"sphere-20k, {fingers} fingers"] = row
        print(f"{fingers} fingers: {row}", file=sys.stderr)
    # planner-like: four pads along random directions (not the symmetric worst case)
    grasps = multi_grasps(4, 60 // scale, placement="random")
    row = q_alone(sphere, grasps[:12], 5 * repeats)
    row.update(engine(contact_job(sphere_path, grasps, 0.5), repeats))
    result["sphere-20k, 4 fingers, random directions"] = row
    print(f"4 fingers, random directions: {row}", file=sys.stderr)

    result = {"date": time.strftime("%Y-%m-%d"), "commit": _commit(), "repeats": repeats, "targets": TARGETS,
              "machine": {"cpu_count": os.cpu_count(), "processor": _cpu_name(), "python": platform.python_version(),
                          "shared": True}, "cases": result}
    RESULTS.mkdir(exist_ok=True)
    (RESULTS / ("hard-quick.json" if args.quick else "hard.json")).write_text(json.dumps(result, indent=1))
    print(json.dumps(result, indent=1))
    return result


if __name__ == "__main__":
    main()
