"""``make bench``: mesh preparation, per-candidate times, throughput and peak memory.

Every figure is the median of repeated runs (``time.perf_counter``). Results print as a
table and are saved as JSON in ``benchmarks/results/latest.json``.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from benchmarks import bench_quality, meshes
from softgrasp_cli.contact import pads
from softgrasp_cli.contact.mesh import load_mesh
from softgrasp_cli.contact.patch import press_pad
from softgrasp_cli.quality import grasp_quality

RESULTS = Path(__file__).resolve().parent / "results"
PAD = pads.rectangle(0.02, 0.03)
#: Real meshes of about 4k and 16k faces, for whole-gripper pose candidates.
FRANKA_MESHES = [meshes.ROOT / "meshes" / "objects" / name
                 for name in ("collada_duck.ply", "ycb_006_mustard_bottle.ply")]
H_MAX, MU, F_MAX = 0.001, 0.8, 15.0


def median_time(fn, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def per_candidate(mesh, grasps, repeats: int) -> dict:
    """Median seconds per two-finger candidate: patches, Q, and both."""
    def patches(g):
        return [press_pad(mesh, p, n, PAD, H_MAX) for p, n in g]

    def quality(ps, g):
        return grasp_quality(np.array([p.cop for p in ps]), np.array([n for _, n in g]),
                             np.array([p.e_n for p in ps]), mu=MU, f_max=F_MAX, center=mesh.center_of_mass)

    done = [(g, patches(g)) for g in grasps]
    done = [(g, ps) for g, ps in done if all(p.in_contact for p in ps)]
    t_patch = [median_time(lambda g=g: patches(g), repeats) for g, _ in done]
    t_q = [median_time(lambda g=g, ps=ps: quality(ps, g), repeats) for g, ps in done]
    t_all = [median_time(lambda g=g: quality(patches(g), g), repeats) for g, _ in done]
    faces = [sum(p.n_faces for p in ps) for _, ps in done]
    return {
        "candidates": len(done),
        "patch_ms": 1e3 * statistics.median(t_patch),
        "quality_ms": 1e3 * statistics.median(t_q),
        "candidate_ms": 1e3 * statistics.median(t_all),
        "candidates_per_s": 1.0 / statistics.median(t_all),
        "patch_faces": statistics.median(faces),
    }


def peak_memory_mb(path: Path, grasps) -> float:
    """Peak resident memory of a fresh process that prepares the mesh and scores grasps."""
    code = (
        "import numpy as np\n"
        "from softgrasp_cli.contact.mesh import load_mesh\nfrom softgrasp_cli.contact.patch import press_pad\n"
        "from softgrasp_cli.contact import pads\n"
        f"m = load_mesh({str(path)!r})\npad = pads.rectangle(0.02, 0.03)\n"
        f"for g in {[[(list(map(float, p)), list(map(float, n))) for p, n in g] for g in grasps]!r}:\n"
        "    [press_pad(m, p, n, pad, 0.001) for p, n in g]\n"
        # VmHWM is this process's own high-water mark (ru_maxrss would carry the parent's)
        "print([int(l.split()[1]) / 1024.0 for l in open('/proc/self/status') if l.startswith('VmHWM')][0])\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    return float(out.stdout.strip().splitlines()[-1])


def throughput(path: Path, grasps, workers: int, repeats: int) -> float:
    """Candidates per second through the CLI's engine (``score_jobs``): mesh prepared once
    beforehand (as the CLI does before any output), pool start-up included."""
    from softgrasp_cli.input import job_from_mapping
    from softgrasp_cli.pipeline import prepare_scenes, score_jobs

    mapping = {
        "version": 1,
        "object": {"mesh": str(path), "units": "m", "mass": 0.5},
        "gripper": {"pad": {"rectangle": [0.02, 0.03]}},
        "candidates": [
            {"id": f"g{k}", "contacts": [{"point": [float(v) for v in p], "normal": [float(v) for v in n]} for p, n in g]}
            for k, g in enumerate(grasps)
        ],
    }
    job = job_from_mapping(mapping, source="bench", base_dir=path.parent)
    scenes = prepare_scenes([job])
    seconds = median_time(lambda: list(score_jobs([job], workers=workers, scenes=scenes)), repeats)
    return len(grasps) / seconds


def franka_grasps(path: Path, n: int, seed: int = 5) -> list:
    """Pose candidates of the franka-panda hand approaching the object's centre from random
    directions, rolled at random about the approach, pads up to 20 mm short of the centre."""
    from scipy.spatial.transform import Rotation

    rng = np.random.default_rng(seed)
    centre = load_mesh(path).center
    out = []
    for k in range(n):
        rot = Rotation.random(random_state=rng).as_matrix()
        pads_at = centre - rot[:, 2] * rng.uniform(0.0, 0.02)
        pose = np.eye(4)
        pose[:3, :3], pose[:3, 3] = rot, pads_at - rot[:, 2] * 0.10365
        out.append({"id": f"g{k}", "pose": {"matrix": pose.tolist()}, "width": 0.08})
    return out


def franka_throughput(path: Path, n: int, repeats: int) -> dict:
    """Pose candidates per second with the bundled franka-panda (one worker, the scene and
    its gripper prepared beforehand), and how the candidates ended."""
    from collections import Counter

    from softgrasp_cli.input import job_from_mapping
    from softgrasp_cli.pipeline import prepare_scenes, score_jobs

    mapping = {"version": 1, "object": {"mesh": str(path), "units": "m", "mass": 0.3},
               "gripper": "franka-panda", "candidates": franka_grasps(path, n)}
    job = job_from_mapping(mapping, source="bench", base_dir=path.parent)
    scenes = prepare_scenes([job])
    seconds = median_time(lambda: list(score_jobs([job], scenes=scenes)), repeats)
    records = list(score_jobs([job], scenes=scenes))
    ended = Counter(r.status.value for r in records)
    # the holding grasps alone: both pads pressed and Q solved, no early stop at a collision
    held = {r.id for r in records if r.status.value == "ok"}
    mapping["candidates"] = [c for c in mapping["candidates"] if c["id"] in held]
    job = job_from_mapping(mapping, source="bench", base_dir=path.parent)
    ok_seconds = median_time(lambda: list(score_jobs([job], scenes=scenes)), repeats)
    return {"faces": len(scenes[0].mesh.faces), "candidates": n, "per_s": n / seconds,
            "statuses": dict(sorted(ended.items())), "ok_per_s": len(held) / ok_seconds}


def same_patch_faces(mesh, grasps, h_max: float, repeats: int) -> dict:
    """Per-candidate patch time with the press depth scaled so that every sphere's patch
    holds about the same number of faces (the contact cap's area is about 2 pi R h)."""
    def patches(g):
        return [press_pad(mesh, p, n, PAD, h_max) for p, n in g]

    times = [median_time(lambda g=g: patches(g), repeats) for g in grasps]
    faces = [sum(p.n_faces for p in patches(g)) for g in grasps]
    return {"h_max": h_max, "patch_ms": 1e3 * statistics.median(times), "patch_faces": statistics.median(faces)}


def main(argv=None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--candidates", type=int, default=20)
    parser.add_argument("--quick", action="store_true", help="fewer repeats and no 500k mesh")
    args = parser.parse_args(argv)
    repeats = 2 if args.quick else args.repeats
    work = Path(tempfile.gettempdir()) / "softgrasp-bench-meshes"

    cases = [(name, meshes.write(meshes.sphere(count), work, name), meshes.sphere_grasps(args.candidates))
             for name, count in meshes.SPHERES.items() if not (args.quick and name == "sphere-500k")]
    cases.append(("scan-130k", meshes.write(meshes.scan_130k(), work, "scan-130k"), meshes.scan_grasps(args.candidates)))

    rows = []
    for name, path, grasps in cases:
        prep = median_time(lambda: load_mesh(path), max(3, repeats // 2))
        mesh = load_mesh(path)
        row = {"mesh": name, "faces": len(mesh.faces), "prepare_s": prep}
        row.update(per_candidate(mesh, grasps, repeats))
        row["peak_memory_mb"] = peak_memory_mb(path, grasps[:3])
        if name.startswith("sphere"):
            row["same_patch_faces"] = same_patch_faces(mesh, grasps, H_MAX * 20160 / len(mesh.faces), repeats)
        rows.append(row)
        print(f"{name}: {row}", file=sys.stderr)

    scan = next(c for c in cases if c[0] == "scan-130k")
    many = meshes.scan_grasps(24 * args.candidates)  # enough that pool start-up is a small share
    tp1 = throughput(scan[1], many, 1, max(2, repeats // 2))
    tp2 = throughput(scan[1], many, 2, max(2, repeats // 2))

    franka = {path.stem: franka_throughput(path, 10 * args.candidates, max(3, repeats))
              for path in FRANKA_MESHES}

    q_figures = bench_quality.run(repeats=10 if args.quick else 50)
    result = {
        "machine": {"cpu_count": os.cpu_count(), "platform": platform.platform(), "python": platform.python_version(),
                    "processor": _cpu_name()},
        "date": time.strftime("%Y-%m-%d"),
        "repeats": repeats,
        "meshes": rows,
        "throughput_scan_130k": {"workers_1_per_s": tp1, "workers_2_per_s": tp2, "speedup": tp2 / tp1,
                                 "candidates": len(many), "includes_mesh_preparation": False},
        "throughput_franka_panda": franka,
        "quality": q_figures,
    }
    RESULTS.mkdir(exist_ok=True)
    (RESULTS / "latest.json").write_text(json.dumps(result, indent=2) + "\n")
    _print(result)
    bench_quality.print_table(q_figures)
    return result


def _cpu_name() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor()


def _print(result: dict) -> None:
    head = f"{'mesh':<12}{'faces':>9}{'prep s':>9}{'patch ms':>10}{'Q ms':>8}{'cand ms':>9}{'cand/s':>8}{'peak MB':>9}"
    print(head)
    for r in result["meshes"]:
        print(f"{r['mesh']:<12}{r['faces']:>9}{r['prepare_s']:>9.3f}{r['patch_ms']:>10.2f}{r['quality_ms']:>8.2f}"
              f"{r['candidate_ms']:>9.2f}{r['candidates_per_s']:>8.1f}{r['peak_memory_mb']:>9.0f}")
    spheres = [r for r in result["meshes"] if "same_patch_faces" in r]
    if spheres:
        print("same patch size in faces (h_max scaled with 1/faces):")
        for r in spheres:
            x = r["same_patch_faces"]
            print(f"  {r['mesh']:<12} h_max {x['h_max'] * 1e3:.4f} mm: {x['patch_faces']:.0f} faces, "
                  f"{x['patch_ms']:.2f} ms per candidate (x{x['patch_ms'] / spheres[0]['same_patch_faces']['patch_ms']:.2f})")
    t = result["throughput_scan_130k"]
    print(f"throughput on scan-130k (whole pipeline; mesh prepared beforehand, pool start-up included): "
          f"1 worker {t['workers_1_per_s']:.1f}/s, 2 workers {t['workers_2_per_s']:.1f}/s, x{t['speedup']:.2f}")
    for name, f in result.get("throughput_franka_panda", {}).items():
        print(f"franka-panda pose candidates on {name} ({f['faces']} faces, 1 worker): {f['per_s']:.1f}/s "
              f"({', '.join(f'{k} {v}' for k, v in f['statuses'].items())}); the ok ones alone "
              f"{f['ok_per_s']:.1f}/s")


if __name__ == "__main__":
    main()
