"""Thin-walled benchmark objects made by code: a cup with a handle, a bowl, an open box.

Every shape is a closed solid in metres (its walls have an inside and an outside surface),
seeded, and carries a density so that ``mesh.mass`` is that of the real object.
"""

from __future__ import annotations

import numpy as np
import trimesh

#: kg/m^3: glazed ceramic (cup, bowl) and polypropylene (box)
CERAMIC, PLASTIC = 2400.0, 900.0


def _arc(centre, radius, start, stop, count):
    """Points (r, z) on a circular arc from angle ``start`` to ``stop`` (rad)."""
    t = np.linspace(start, stop, count)
    return np.column_stack([centre[0] + radius * np.cos(t), centre[1] + radius * np.sin(t)])


def _revolve(profile, sections: int) -> trimesh.Trimesh:
    """A solid of revolution about z from an (r, z) profile that starts and ends on the axis.

    Keep ``sections`` at 128 or so: at 200 and more trimesh's revolve leaves the rings next
    to the axis unjoined, and the solid is open there.
    """
    mesh = trimesh.creation.revolve(profile, sections=sections)
    mesh.merge_vertices()
    f = mesh.faces  # the axis rows collapse to one vertex: drop the faces that lost a corner
    mesh.update_faces((f[:, 0] != f[:, 1]) & (f[:, 1] != f[:, 2]) & (f[:, 2] != f[:, 0]))
    mesh.remove_unreferenced_vertices()
    trimesh.repair.fix_normals(mesh)
    return mesh


def _wall_profile(outer, inner, rim_count: int):
    """Close a wall between an outer and an inner (r, z) path (both bottom to rim) with a
    half-round rim; both paths start on the axis."""
    a, b = outer[-1], inner[-1]
    centre, radius = (a + b) / 2, np.linalg.norm(a - b) / 2
    start = np.arctan2(*(a - centre)[::-1])
    rim = _arc(centre, radius, start, start + np.pi, rim_count)[1:-1]
    return np.vstack([outer, rim, inner[::-1]])


def scanned_noise(mesh: trimesh.Trimesh, amplitude: float, seed: int) -> trimesh.Trimesh:
    """Displace vertices along their normals by a smooth field plus a fine one (at most
    ``amplitude``, m), as a scan's surface looks; moving shared vertices keeps it closed."""
    rng = np.random.default_rng(seed)
    v = mesh.vertices
    waves = rng.normal(size=(6, 3)) * 80.0  # wavelengths of a few cm
    phase = rng.uniform(0, 2 * np.pi, 6)
    smooth = np.sin(v @ waves.T + phase).sum(axis=1) / 6.0
    fine = rng.uniform(-1.0, 1.0, len(v))
    out = mesh.copy()
    out.vertices = v + mesh.vertex_normals * (amplitude * (0.7 * smooth + 0.3 * fine))[:, None]
    return out


def cup(radius=0.04, height=0.095, wall=0.0025, edge=0.005, handle=True,
        noise=0.0, seed=0) -> trimesh.Trimesh:
    """A mug: cylindrical wall ``wall`` thick (m), a bottom as thick, a round rim, and a
    handle (a torus arc of 5 mm tube) joined to the outside, refined to triangle edges of
    about ``edge`` (m): about 130k faces by default."""
    rows = 24
    outer = np.vstack([[0.0, 0.0], np.column_stack([np.full(rows, radius), np.linspace(0, height, rows)])])
    inner = np.vstack([[0.0, wall], np.column_stack([np.full(rows, radius - wall), np.linspace(wall, height, rows)])])
    body = _revolve(_wall_profile(outer, inner, 12), 128)
    if handle:
        ring = trimesh.creation.torus(major_radius=0.025, minor_radius=0.005,
                                      major_sections=96, minor_sections=24)
        ring.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, [1, 0, 0]))
        ring.apply_translation([radius + 0.012, 0.0, height / 2])
        # keep the arc outside the cavity: cut inside the wall, which the union then swallows
        keep = trimesh.creation.box(bounds=[[radius - wall / 2, -0.1, -0.1], [radius + 0.1, 0.1, 0.3]])
        body = trimesh.boolean.union([body, trimesh.boolean.intersection([ring, keep])])
    body = trimesh.Trimesh(*trimesh.remesh.subdivide_to_size(body.vertices, body.faces, edge))
    if noise:
        body = scanned_noise(body, noise, seed)
    body.density = CERAMIC
    return body


def bowl(radius=0.07, depth=0.05, wall=0.003, sections=128, rows=120, noise=0.0, seed=0) -> trimesh.Trimesh:
    """A bowl: a spherical shell, ``wall`` thick (m), curved so that its outside reaches
    ``radius`` at ``depth`` (m), with a round rim."""
    curvature = (radius ** 2 + depth ** 2) / (2 * depth)
    stop = np.arcsin(radius / curvature)
    centre = np.array([0.0, curvature])
    t = np.linspace(0.0, stop, rows)
    outer = centre + curvature * np.column_stack([np.sin(t), -np.cos(t)])
    inner = centre + (curvature - wall) * np.column_stack([np.sin(t), -np.cos(t)])
    mesh = _revolve(_wall_profile(outer, inner, 12), sections)
    if noise:
        mesh = scanned_noise(mesh, noise, seed)
    mesh.density = CERAMIC
    return mesh


def open_box(size=(0.12, 0.08, 0.06), wall=0.002, edge=0.003, noise=0.0, seed=0) -> trimesh.Trimesh:
    """An open-topped box, outer ``size`` (m), walls and floor ``wall`` thick, refined to
    triangles of about ``edge`` (m)."""
    size = np.asarray(size, float)
    outer = trimesh.creation.box(bounds=[-size / 2 * [1, 1, 0], size / 2 * [1, 1, 2]])
    inner_lo = -size / 2 * [1, 1, 0] + [wall, wall, wall]
    inner_hi = size / 2 * [1, 1, 2] - [wall, wall, -wall]  # through the top: open
    shell = trimesh.boolean.difference([outer, trimesh.creation.box(bounds=[inner_lo, inner_hi])])
    vertices, faces = trimesh.remesh.subdivide_to_size(shell.vertices, shell.faces, edge)
    mesh = trimesh.Trimesh(vertices, faces)
    if noise:
        mesh = scanned_noise(mesh, noise, seed)
    mesh.density = PLASTIC
    return mesh
