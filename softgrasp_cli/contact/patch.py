"""The contact patch of one soft pad: placement, penetrated faces, regions, integrals.

Coordinates are taken in the pad frame about the contact point ``o``: ``(x, y)`` along
``(t1, t2)`` in the pad plane and ``z = n . (X - o)`` along the pressing direction. A face is
handled as its projected triangle ``(3, 2)`` with its depth as an affine function
``z = alpha + beta x + gamma y``, so the displacement ``u = touch + depth - z`` is affine on
every clipped piece and every integral is exact (``integrate``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq

from .. import tolerances
from . import adjacency as graph, integrate, occlusion, polygon
from ..frames import pad_frame
from .mesh import PreparedMesh
from .pads import PadShape

#: A triangle cut by more pad edges than this is handled the other way round: the pad
#: piece is clipped by the triangle's three edges (a big face under a round pad).
MAX_CUTS = 6

#: Depth of the first slab searched for the first touch, in units of h_max; it widens 4x
#: per step. Thin, because the distance bound is usually within a few micrometres of it.
FIRST_SLAB = 0.1

#: Slack (m) on FCL query boxes; exact clipping follows, so extra faces are harmless.
QUERY_SLACK = 1e-7


@dataclass(frozen=True, slots=True)
class Patch:
    """The contact patch of one soft pad pressed into the object.

    Attributes
    ----------
    contact_area : float
        Area in the pad plane where ``u > 0`` inside the pad, m^2.
    volume : float
        ``integral(u dA)`` over the patch, m^3; the normal force is ``k * volume``.
    cop : (3,) float
        Centre of pressure on the object surface, object frame, m.
    e_n : float
        Torsional-friction parameter of eq. 6, m.
    depth : float
        Press depth used beyond first touch, m.
    touch : float
        First-touch plane offset ``s`` (the pad plane is ``n . x = s``), m.
    n_faces : int
        Object faces that contributed to the patch.
    n_regions : int
        Separate connected regions pressed by the pad.
    """

    contact_area: float
    volume: float
    cop: np.ndarray
    e_n: float
    depth: float
    touch: float
    n_faces: int
    n_regions: int

    @property
    def in_contact(self) -> bool:
        return self.contact_area > 0.0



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


def press_pad(
    mesh: PreparedMesh,
    point,
    normal,
    pad: PadShape,
    h_max: float,
    *,
    pad_axis=None,
    press: str = "depth",
    stiffness: float | None = None,
    f_max: float | None = None,
    start: float | None = None,
    travel: float | None = None,
) -> Patch:
    """Slide a pad along ``normal`` to first touch, press it, and integrate its patch.

    Parameters
    ----------
    mesh : PreparedMesh
    point : (3,) float
        A point of the pad's centre line, object frame, m.
    normal : (3,) float
        Unit pressing direction, from the finger into the object.
    pad : PadShape
        Flat area in ``(t1, t2)`` about the centre line.
    h_max : float
        Press depth (``press='depth'``) or its upper bound (``press='force'``), m.
    pad_axis : (3,) float, optional
        Direction of ``t1`` (see ``frames.pad_frame``).
    press : {'depth', 'force'}
        ``force`` presses until ``stiffness * volume == f_max``, never deeper than ``h_max``.
    stiffness : float, optional
        ``k = K / h``, N/m^3; needed by ``press='force'``.
    f_max : float, optional
        N; needed by ``press='force'``.
    start : float, optional
        Depth ``z`` (m, along ``normal`` from ``point``) where the pad starts; surface behind
        it is never touched. By default the pad starts outside the whole mesh.
    travel : float, optional
        Farthest the pad may slide from ``start`` before touching, m (a finger closing
        fully); no contact beyond it.

    Returns
    -------
    patch : Patch
        ``contact_area == 0`` and ``n_regions == 0`` when the pad touches nothing.
    """
    h_max = float(h_max)
    if not h_max > 0.0:
        raise ValueError(f"h_max must be positive, got {h_max}")
    if press not in ("depth", "force"):
        raise ValueError(f"press must be 'depth' or 'force', got {press!r}")
    if press == "force" and not (stiffness and stiffness > 0 and f_max and f_max > 0):
        raise ValueError("press='force' needs a positive stiffness and f_max")
    o = np.asarray(point, dtype=np.float64)
    if o.shape != (3,) or not np.all(np.isfinite(o)):
        raise ValueError(f"expected a finite point with shape (3,), got {o!r}")
    frame = pad_frame(normal, pad_axis)

    z_mid = float(frame[0] @ (mesh.center - o))
    z_far = z_mid + mesh.radius * (1.0 + 1e-9)
    z_near = z_mid - mesh.radius * (1.0 + 1e-9) if start is None else float(start)
    if travel is not None:
        z_far = min(z_far, z_near + float(travel))
    if z_near >= z_far:
        return _no_contact()

    touch, pressed = _place(mesh, o, frame, pad, z_near, z_far, h_max)
    if touch is None:
        return _no_contact()

    pieces, counts, parent = clip_to_pad(pressed.triangles, pad)
    pieces, counts, parent, labelled = _visible(mesh, pressed, pieces, counts, parent, touch + h_max, frame, o, pad)
    if len(parent) == 0:
        return _no_contact()

    depth = h_max
    if press == "force":
        def excess(d):
            return stiffness * _integrals(pressed, pieces, counts, parent, touch, d)[1] - f_max

        if excess(h_max) > 0.0:
            depth = brentq(excess, 0.0, h_max, xtol=1e-15, rtol=1e-13)

    area, volume, cop, e_n, faces = _integrals(pressed, pieces, counts, parent, touch, depth, full=True)
    if not volume > 0.0:
        return _no_contact()
    if depth == h_max:
        # the regions found at full press, among the faces still pressed
        n_regions = len(np.unique(labelled[1][np.searchsorted(labelled[0], faces)]))
    else:
        n_regions = int(graph.regions(*mesh.adjacency, faces).max() + 1)
    cop_obj = o + frame[1] * cop[0] + frame[2] * cop[1] + frame[0] * cop[2]
    return Patch(
        contact_area=area,
        volume=volume,
        cop=cop_obj,
        e_n=e_n,
        depth=depth,
        touch=float(frame[0] @ o + touch),
        n_faces=len(faces),
        n_regions=n_regions,
    )


def _place(mesh, origin, frame, pad, z_near, z_far, h_max):
    """First-touch depth, and the facing faces that the pad pressed ``h_max`` may reach.

    The distance from the pad at its start to the mesh bounds the free travel from below
    (a surface point in the pad's prism at depth ``z`` is within ``z - z_near`` of it), so
    the search starts there and looks through thin slabs, widening them, instead of
    collecting every face of the pad's whole swept prism.
    """
    z_lo = z_near + mesh.bvh.distance_to_box(*_box(origin, frame, pad, z_near - 1e-9, z_near))
    # the bound is often tight: a thin first slab finds the touch among few faces
    width = FIRST_SLAB * h_max
    while z_lo < z_far:
        z_hi = min(z_lo + width, z_far)
        found = _faces_in_slab(mesh, origin, frame, pad, z_lo, z_hi)
        touch = first_touch(found, pad, z_near)
        # faces reaching into the slab elsewhere may touch deeper: only a touch inside counts
        if touch is not None and touch <= z_hi:
            if touch + h_max > z_hi:
                found = _faces_in_slab(mesh, origin, frame, pad, touch, touch + h_max)
            return touch, found
        z_lo, width = z_hi, 4.0 * width
    return None, None


def _faces_in_slab(mesh, origin, frame, pad, z0, z1) -> Projected:
    """Facing faces that meet the box over the pad's bounds from depth z0 to z1 (FCL)."""
    return project(mesh, mesh.bvh.faces_in_box(*_box(origin, frame, pad, z0, z1)), origin, frame)


def project(mesh: PreparedMesh, faces, origin, frame, away: bool = False) -> Projected:
    """Faces that face the pad (or, with ``away``, that face away), in pad coordinates about ``origin``.

    Parameters
    ----------
    mesh : PreparedMesh
    faces : (k,) int
    origin : (3,) float
    frame : (3, 3) float
        Rows ``n, t1, t2``.
    """
    faces = np.asarray(faces, dtype=np.int64)
    facing = mesh.face_normals[faces] @ frame[0]
    faces = faces[facing > tolerances.FACING] if away else faces[facing < -tolerances.FACING]
    corners = mesh.vertices[mesh.faces[faces]] - origin
    local = corners @ frame.T  # (k, 3, [z, x, y])
    z, xy = local[..., 0], local[..., 1:]
    d1, d2 = xy[:, 1] - xy[:, 0], xy[:, 2] - xy[:, 0]
    det = d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0]
    keep = det != 0.0
    faces, z, xy, d1, d2, det = faces[keep], z[keep], xy[keep], d1[keep], d2[keep], det[keep]
    dz1, dz2 = z[:, 1] - z[:, 0], z[:, 2] - z[:, 0]
    beta = (dz1 * d2[:, 1] - dz2 * d1[:, 1]) / det
    gamma = (d1[:, 0] * dz2 - d2[:, 0] * dz1) / det
    alpha = z[:, 0] - beta * xy[:, 0, 0] - gamma * xy[:, 0, 1]
    cw = det < 0.0
    xy[cw] = xy[cw][:, [0, 2, 1]]
    z[cw] = z[cw][:, [0, 2, 1]]
    return Projected(faces, xy, z, np.stack([alpha, beta, gamma], axis=1))


def clip_to_pad(triangles, pad: PadShape):
    """Clip projected triangles by the pad's flat area.

    Parameters
    ----------
    triangles : (k, 3, 2) float
        Counter-clockwise.
    pad : PadShape

    Returns
    -------
    pieces : (N, C, 2) float
        Non-empty clipped pieces.
    counts : (N,) int
    parent : (N,) int
        Row of ``triangles`` each piece came from.
    """
    out = []
    for piece, planes in zip(pad.pieces, pad.halfplanes):
        dist = triangles[..., 0, None] * planes[:, 0] + triangles[..., 1, None] * planes[:, 1] - planes[:, 2]
        outside = dist > 0.0  # (k, 3, E)
        dropped = outside.all(axis=1).any(axis=1)
        cuts = outside.any(axis=1) & ~dropped[:, None]
        n_cuts = cuts.sum(axis=1)
        rows = np.flatnonzero(~dropped & (n_cuts == 0))
        out.append((triangles[rows], np.full(len(rows), 3), rows))
        rows = np.flatnonzero(~dropped & (n_cuts > 0) & (n_cuts <= MAX_CUTS))
        if len(rows):
            width = int(n_cuts[rows].max())
            # per row, its cutting edges first; the rest of the list keeps everything
            order = np.argsort(~cuts[rows], axis=1, kind="stable")[:, :width]
            chosen = planes[order]
            chosen[np.arange(width)[None, :] >= n_cuts[rows][:, None]] = polygon.KEEP_ALL
            out.append((*polygon.clip_many(triangles[rows], np.full(len(rows), 3), chosen), rows))
        rows = np.flatnonzero(~dropped & (n_cuts > MAX_CUTS))
        if len(rows):
            subject = np.repeat(piece[None], len(rows), axis=0)
            clipped = polygon.clip_many(subject, np.full(len(rows), subject.shape[1]), polygon.triangle_halfplanes(triangles[rows]))
            out.append((*clipped, rows))
    return _stack(out)


def first_touch(swept: Projected, pad: PadShape, z_near: float) -> float | None:
    """Depth ``z`` where the sliding pad first meets the facing surface, or None.

    Only faces that may hold the minimum are clipped: a face whose lowest vertex lies
    deeper than some vertex already inside the pad cannot.
    """
    if len(swept.faces) == 0:
        return None
    z = np.maximum(swept.z, z_near) if np.isfinite(z_near) else swept.z
    inside = np.zeros(swept.z.shape, dtype=bool)
    for planes in pad.halfplanes:
        dist = swept.triangles[..., 0, None] * planes[:, 0] + swept.triangles[..., 1, None] * planes[:, 1] - planes[:, 2]
        inside |= (dist <= 0.0).all(axis=-1)
    bound = np.min(np.where(inside, z, np.inf))
    rows = np.flatnonzero(z.min(axis=1) <= bound)
    pieces, counts, parent = clip_to_pad(swept.triangles[rows], pad)
    if len(parent) == 0:
        return None
    plane = swept.plane[rows][parent]
    depth = plane[:, 0:1] + plane[:, 1:2] * pieces[..., 0] + plane[:, 2:3] * pieces[..., 1]
    live = np.arange(pieces.shape[1])[None, :] < counts[:, None]
    touch = float(np.min(np.where(live, depth, np.inf)))
    return max(touch, z_near)


def _visible(mesh, pressed: Projected, pieces, counts, parent, z_limit, frame, origin, pad):
    """Drop pieces above no pressed surface, and the parts hidden behind nearer surface.

    Pieces of one region of facing faces never overlap unless the surface folds back
    inside the pressed band (a silhouette: a pressed face next to one that does not face
    the pad); two regions may lie one behind the other. Only then is the (slow, exact)
    hidden-surface removal run.

    Returns the kept pieces, and the pressed faces (sorted) with their region labels.
    """
    plane = pressed.plane[parent]
    depth = plane[:, 0:1] + plane[:, 1:2] * pieces[..., 0] + plane[:, 2:3] * pieces[..., 1]
    live = np.arange(pieces.shape[1])[None, :] < counts[:, None]
    rows = np.min(np.where(live, depth, np.inf), axis=1) < z_limit
    pieces, counts, parent = pieces[rows], counts[rows], parent[rows]
    faces = np.unique(pressed.faces[parent])
    if len(faces) == 0:
        return pieces, counts, parent, (faces, np.zeros(0, dtype=np.int64))
    labels = graph.regions(*mesh.adjacency, faces)
    several = labels.max() > 0
    if several or _folds(mesh, faces, frame, origin, z_limit):
        # faces that face away hide what lies behind them too (folds of defective scans)
        touch = float(np.min(np.where(live[rows], depth[rows], np.inf)))
        back = project(mesh, mesh.bvh.faces_in_box(*_box(origin, frame, pad, touch, z_limit)), origin, frame, away=True)
        hiding, n_hiding, hiding_parent = clip_to_pad(back.triangles, pad)
        pieces, counts, parent = occlusion.visible(
            pieces, counts, parent, pressed.plane[parent],
            occluders=(hiding, n_hiding, back.plane[hiding_parent]),
        )
    return pieces, counts, parent, (faces, labels)


def _folds(mesh, faces, frame, origin, z_limit) -> bool:
    """Whether a pressed face borders a face that does not face the pad within the band."""
    neighbours = graph.neighbour_pairs(*mesh.adjacency, faces)[1]
    away = neighbours[mesh.face_normals[neighbours] @ frame[0] >= -tolerances.FACING]
    if len(away) == 0:
        return False
    z = (mesh.vertices[mesh.faces[away]] - origin) @ frame[0]
    return bool(np.any(z.min(axis=1) < z_limit))


def _integrals(pressed: Projected, pieces, counts, parent, touch, depth, full=False):
    """Area, volume, centre of pressure (pad coordinates) and ``e_n`` at a press depth."""
    plane = pressed.plane[parent]
    # u = a + b x + c y on each piece
    a, b, c = touch + depth - plane[:, 0], -plane[:, 1], -plane[:, 2]
    cut, n_cut = polygon.clip(pieces, counts, np.stack([-b, -c, a], axis=1))
    m = integrate.moments(cut, n_cut)
    area_, sx, sy, sxx, sxy, syy = m.T
    volume = a * area_ + b * sx + c * sy
    total = float(volume.sum())
    if not full:
        return None, total
    alive = n_cut > 0
    if not total > 0.0:
        return 0.0, 0.0, np.full(3, np.nan), 0.0, np.zeros(0, dtype=np.int64)
    mx = float(np.sum(a * sx + b * sxx + c * sxy))
    my = float(np.sum(a * sy + b * sxy + c * syy))
    u2 = a * a * area_ + 2 * a * b * sx + 2 * a * c * sy + b * b * sxx + 2 * b * c * sxy + c * c * syy
    mz = (touch + depth) * total - float(u2.sum())
    cop = np.array([mx, my, mz]) / total
    radial = integrate.radial_moments(cut, n_cut, cop[:2])
    shifted = a + b * cop[0] + c * cop[1]
    torsion = float(np.sum(shifted * radial[:, 0] + b * radial[:, 1] + c * radial[:, 2]))
    faces = np.unique(pressed.faces[parent[alive]])
    return float(area_.sum()), total, cop, torsion / total, faces


def _box(origin, frame, pad, z0, z1):
    """Centre, rotation and half extents of the box over the pad's bounds from z0 to z1."""
    lo, hi = pad.bounds
    mid = (lo + hi) / 2.0
    centre = origin + frame[1] * mid[0] + frame[2] * mid[1] + frame[0] * (z0 + z1) / 2.0
    half = np.array([(hi[0] - lo[0]) / 2.0, (hi[1] - lo[1]) / 2.0, (z1 - z0) / 2.0]) + QUERY_SLACK
    return centre, frame[[1, 2, 0]].T, half


def _stack(parts):
    parts = [p for p in parts if len(p[2])]
    if not parts:
        return np.zeros((0, 3, 2)), np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)
    cap = max(p[0].shape[1] for p in parts)
    pieces = np.concatenate([np.pad(p[0], ((0, 0), (0, cap - p[0].shape[1]), (0, 0))) for p in parts])
    counts = np.concatenate([p[1] for p in parts])
    parent = np.concatenate([p[2] for p in parts])
    keep = counts >= 3
    return pieces[keep], counts[keep], parent[keep]


def _no_contact() -> Patch:
    return Patch(
        contact_area=0.0, volume=0.0, cop=np.full(3, np.nan), e_n=0.0,
        depth=0.0, touch=float("nan"), n_faces=0, n_regions=0,
    )
