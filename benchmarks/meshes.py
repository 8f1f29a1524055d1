"""Benchmark meshes: spheres of about 20k, 130k and 500k faces, and a real scan refined to ~130k."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import trimesh

ROOT = Path(__file__).resolve().parents[1]
SCAN = ROOT / "meshes" / "objects" / "ycb_021_bleach_cleanser.ply"

#: name -> (uv-sphere count, faces): radius 5 cm; the same contact size on every mesh
SPHERES = {"sphere-20k": 71, "sphere-130k": 180, "sphere-500k": 354}


def sphere(count: int) -> trimesh.Trimesh:
    return trimesh.creation.uv_sphere(radius=0.05, count=[count, count])


def scan_130k() -> trimesh.Trimesh:
    """The YCB bleach bottle scan, subdivided (keeping its shape and defects) to ~130k faces."""
    mesh = trimesh.load(SCAN, force="mesh")
    return mesh.subdivide_to_size(0.0017)


def write(mesh: trimesh.Trimesh, folder: Path, name: str) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / f"{name}.ply"
    if not path.exists():
        mesh.export(path)
    return path


def sphere_grasps(n: int, seed: int = 5):
    """Two opposed pads through the sphere centre along random axes: (n, 2) contacts."""
    rng = np.random.default_rng(seed)
    axes = rng.normal(size=(n, 3))
    axes /= np.linalg.norm(axes, axis=1, keepdims=True)
    return [((0.06 * a, -a), (-0.06 * a, a)) for a in axes]


def scan_grasps(n: int, seed: int = 5):
    """Two pads across the bottle's thin side (y) at random heights and offsets along x."""
    rng = np.random.default_rng(seed)
    xs = rng.uniform(-0.04, 0.005, n)
    zs = rng.uniform(0.04, 0.2, n)
    y = np.array([0.0, 1.0, 0.0])
    return [((np.array([x, -0.1, z]), y), (np.array([x, 0.1, z]), -y)) for x, z in zip(xs, zs)]
