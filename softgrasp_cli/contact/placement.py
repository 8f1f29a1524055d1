"""Placement of a pad: where a pad sliding along its pressing direction first touches.

Data form: a pad frame is a (3, 3) float array of rows ``n, t1, t2`` (``frames.pad_frame``;
docs/CONVENTIONS.md, "A pad") about an origin ``o`` (3,), object frame, metres. A depth is
``z = n . (X - o)``. The faces found are handed on as :class:`Projected`: each face as its
triangle ``(3, 2)`` projected on ``(t1, t2)``, counter-clockwise, with its depth as the
affine function ``z = alpha + beta x + gamma y``.

The distance from the pad at its start to the mesh (FCL) bounds the free travel from below;
the first touch is then looked for through thin slabs of the pad's swept prism, widening
them, instead of collecting every face of the whole prism.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .. import tolerances
from ..compiled import kernel
from . import pads
from .mesh import PreparedMesh

#: Depth of the first slab searched for the first touch, in units of h_max; it widens 4x
#: per step. Thin, because the distance bound is usually within a few micrometres of it.
FIRST_SLAB = 0.1

#: Slack (m) on FCL query boxes; exact clipping follows, so extra faces are harmless.
QUERY_SLACK = 1e-7


@dataclass(frozen=True, slots=True)
class Projected:
    """Faces facing the pad, projected to the pad plane.

    Attributes
    ----------
    faces : (k,) int
        Mesh face ids.
    triangles : (k, 3, 2) float
        Counter-clockwise in ``(t1, t2)``, m.
    z : (k, 3) float
        Vertex depths along ``n``, m.
    plane : (k, 3) float
        ``(alpha, beta, gamma)`` of ``z = alpha + beta x + gamma y``.
    """

    faces: np.ndarray
    triangles: np.ndarray
    z: np.ndarray
    plane: np.ndarray


def place(mesh: PreparedMesh, origin, frame, pad: pads.PadShape, h_max: float, *,
          start: float | None = None, travel: float | None = None):
    """First-touch depth, and the facing faces that the pad pressed ``h_max`` may reach.

    Parameters
    ----------
    mesh : PreparedMesh
    origin : (3,) float
        A point of the pad's centre line, m.
    frame : (3, 3) float
        Rows ``n, t1, t2``.
    pad : PadShape
    h_max : float
        Press depth beyond first touch, m.
    start : float, optional
        Depth where the pad starts; surface behind it is never touched. By default the pad
        starts outside the whole mesh.
    travel : float, optional
        Farthest the pad may slide from ``start`` before touching, m.

    Returns
    -------
    touch : float or None
        Depth ``z`` of the first touch; None when the pad touches nothing.
    pressed : Projected or None
        Facing faces that meet the pad's prism from ``touch`` to ``touch + h_max``.
    """
    z_mid = float(frame[0] @ (mesh.center - origin))
    z_far = z_mid + mesh.radius * (1.0 + 1e-9)
    z_near = z_mid - mesh.radius * (1.0 + 1e-9) if start is None else float(start)
    if travel is not None:
        z_far = min(z_far, z_near + float(travel))
    if z_near >= z_far:
        return None, None
    # a surface point in the pad's prism at depth z is within z - z_near of the pad at start
    z_lo = z_near + mesh.bvh.distance_to_box(*_box(origin, frame, pad, z_near - 1e-9, z_near))
    # the bound is often tight: a thin first slab finds the touch among few faces
    width = FIRST_SLAB * h_max
    while z_lo < z_far:
        z_hi = min(z_lo + width, z_far)
        found = faces_in_slab(mesh, origin, frame, pad, z_lo, z_hi)
        touch = first_touch(found, pad, z_near)
        # faces reaching into the slab elsewhere may touch deeper: only a touch inside counts
        if touch is not None and touch <= z_hi:
            if touch + h_max > z_hi:
                found = faces_in_slab(mesh, origin, frame, pad, touch, touch + h_max)
            return touch, found
        z_lo, width = z_hi, 4.0 * width
    return None, None


def first_touch(swept: Projected, pad: pads.PadShape, z_near: float) -> float | None:
    """Depth ``z`` where the sliding pad first meets the facing surface, or None.

    Only faces that may hold the minimum are clipped: a face whose lowest vertex lies
    deeper than some vertex already inside the pad cannot.
    """
    if len(swept.faces) == 0:
        return None
    z = np.maximum(swept.z, z_near) if np.isfinite(z_near) else swept.z
    inside = np.zeros(swept.z.shape, dtype=bool)
    for planes in pad.halfplanes:
        _mark_inside(swept.triangles, planes, inside)
    rows = _may_hold_minimum(z, inside)
    pieces, counts, parent = pads.clip(swept.triangles[rows], pad)
    if len(parent) == 0:
        return None
    touch = float(lowest_depths(swept.plane, rows[parent], pieces, counts).min())
    return max(touch, z_near)


@kernel
def _mark_inside(triangles, planes, inside):
    """Set ``inside`` at the corners within one convex pad piece (closed)."""
    for f in range(len(triangles)):
        for v in range(3):
            within = True
            for e in range(len(planes)):
                if triangles[f, v, 0] * planes[e, 0] + triangles[f, v, 1] * planes[e, 1] - planes[e, 2] > 0.0:
                    within = False
                    break
            if within:
                inside[f, v] = True


@kernel
def _may_hold_minimum(z, inside):
    """Rows whose lowest corner is no deeper than the shallowest corner inside the pad."""
    bound = np.inf
    for f in range(len(z)):
        for v in range(3):
            if inside[f, v] and z[f, v] < bound:
                bound = z[f, v]
    rows = np.empty(len(z), dtype=np.int64)
    found = 0
    for f in range(len(z)):
        if min(z[f, 0], z[f, 1], z[f, 2]) <= bound:
            rows[found] = f
            found += 1
    return rows[:found]


@kernel
def lowest_depths(plane, rows, pieces, counts):
    """Shallowest depth ``z`` over each piece's corners, each on the plane ``plane[rows[i]]``
    (``inf`` for an empty piece)."""
    out = np.full(len(rows), np.inf)
    for i in range(len(rows)):
        alpha, beta, gamma = plane[rows[i], 0], plane[rows[i], 1], plane[rows[i], 2]
        for c in range(counts[i]):
            depth = alpha + beta * pieces[i, c, 0] + gamma * pieces[i, c, 1]
            if depth < out[i]:
                out[i] = depth
    return out


def faces_in_slab(mesh: PreparedMesh, origin, frame, pad: pads.PadShape, z0: float, z1: float,
                  away: bool = False) -> Projected:
    """Facing faces (or, with ``away``, faces facing away) that meet the box over the pad's
    bounds from depth ``z0`` to ``z1`` (FCL), projected."""
    return project(mesh, mesh.bvh.faces_in_box(*_box(origin, frame, pad, z0, z1)), origin, frame, away)


def project(mesh: PreparedMesh, faces, origin, frame, away: bool = False) -> Projected:
    """Faces that face the pad (or, with ``away``, that face away), in pad coordinates about ``origin``.

    Parameters
    ----------
    mesh : PreparedMesh
    faces : (k,) int
    origin : (3,) float
    frame : (3, 3) float
        Rows ``n, t1, t2``.
    away : bool
        Keep the faces with ``m . n > FACING`` instead of ``m . n < -FACING``.
    """
    faces = np.asarray(faces, dtype=np.int64)
    facing = mesh.face_normals[faces] @ frame[0]
    faces = faces[facing > tolerances.FACING] if away else faces[facing < -tolerances.FACING]
    # numpy's matrix product (BLAS's rounding, which a kernel's loop would not repeat), as one
    # (3k, 3) product: a stack of k products is k BLAS calls, each element rounded the same
    corners = mesh.vertices[mesh.faces[faces]] - origin
    local = (corners.reshape(-1, 3) @ frame.T).reshape(-1, 3, 3)  # (k, 3, [z, x, y])
    return Projected(*_planes(faces, local))


@kernel
def _planes(faces, local):
    """The faces of non-zero projected area: counter-clockwise corners, depths, planes."""
    k = len(faces)
    kept = np.empty(k, dtype=np.int64)
    xy = np.empty((k, 3, 2))
    z = np.empty((k, 3))
    plane = np.empty((k, 3))
    found = 0
    for f in range(k):
        d1x, d1y = local[f, 1, 1] - local[f, 0, 1], local[f, 1, 2] - local[f, 0, 2]
        d2x, d2y = local[f, 2, 1] - local[f, 0, 1], local[f, 2, 2] - local[f, 0, 2]
        det = d1x * d2y - d1y * d2x
        if det == 0.0:
            continue
        dz1, dz2 = local[f, 1, 0] - local[f, 0, 0], local[f, 2, 0] - local[f, 0, 0]
        beta = (dz1 * d2y - dz2 * d1y) / det
        gamma = (d1x * dz2 - d2x * dz1) / det
        plane[found, 0] = local[f, 0, 0] - beta * local[f, 0, 1] - gamma * local[f, 0, 2]
        plane[found, 1] = beta
        plane[found, 2] = gamma
        # clockwise in (t1, t2): the last two corners swap
        order = (0, 2, 1) if det < 0.0 else (0, 1, 2)
        for slot in range(3):
            v = order[slot]
            xy[found, slot, 0] = local[f, v, 1]
            xy[found, slot, 1] = local[f, v, 2]
            z[found, slot] = local[f, v, 0]
        kept[found] = faces[f]
        found += 1
    return kept[:found], xy[:found], z[:found], plane[:found]


def _box(origin, frame, pad, z0, z1):
    """Centre, rotation and half extents of the box over the pad's bounds from z0 to z1."""
    centre, half = _box_parts(origin, frame, pad.bounds, float(z0), float(z1), QUERY_SLACK)
    return centre, frame[[1, 2, 0]].T, half


@kernel
def _box_parts(origin, frame, bounds, z0, z1, slack):
    """``_box``'s centre and half extents, in numpy's order of operations."""
    centre = np.empty(3)
    mid0, mid1 = (bounds[0, 0] + bounds[1, 0]) / 2.0, (bounds[0, 1] + bounds[1, 1]) / 2.0
    for i in range(3):
        centre[i] = origin[i] + frame[1, i] * mid0 + frame[2, i] * mid1 + frame[0, i] * (z0 + z1) / 2.0
    half = np.empty(3)
    half[0] = (bounds[1, 0] - bounds[0, 0]) / 2.0 + slack
    half[1] = (bounds[1, 1] - bounds[0, 1]) / 2.0 + slack
    half[2] = (z1 - z0) / 2.0 + slack
    return centre, half


#: A pad closing along a path touches when its sheet is this close to the surface (m).
PATH_TOUCH = 1e-12

#: Most advancement steps along a path: a pad grazing the surface advances by ever smaller
#: steps; past this many it is taken as touching where it is.
PATH_STEPS = 100_000


def touch_along_path(mesh: PreparedMesh, path, sheet, corners) -> float | None:
    """Actuated joint value where a pad closing along its path first touches the mesh.

    Conservative advancement: the pad's sheet may move as far as its distance to the mesh
    (FCL) before it can touch, and no point of it moves faster than ``path.chain.speed``;
    a step that lands inside the mesh is halved back to the touch.

    Parameters
    ----------
    mesh : PreparedMesh
    path : contact.gripper.FingerPath
    sheet : MeshBVH
        The pad area in the finger frame (``gripper.pad_sheet``).
    corners : (k, 3) float
        The pad's corners in the finger frame (``gripper.pad_corners``).

    Returns
    -------
    q : float or None
        Within ``PATH_TOUCH`` of the first touch; None when the finger closes fully
        without touching.
    """
    q, end = float(path.start), float(path.end)
    distance = mesh.bvh.distance_to(sheet, path.finger2obj(q))
    for _ in range(PATH_STEPS):
        if distance <= PATH_TOUCH:
            return q
        if q == end:
            return None
        speed = path.chain.speed(q, corners)
        step = distance / speed if speed > 0.0 else abs(end - q)
        nxt = end if step >= abs(end - q) else q + np.copysign(step, end - q)
        ahead = mesh.bvh.distance_to(sheet, path.finger2obj(nxt))
        while ahead == 0.0 and speed * abs(nxt - q) > PATH_TOUCH:
            mid = 0.5 * (q + nxt)
            if (gap := mesh.bvh.distance_to(sheet, path.finger2obj(mid))) == 0.0:
                nxt = mid
            else:
                q, distance = mid, gap
        if ahead == 0.0:
            return q
        q, distance = nxt, ahead
    return q
