"""The contact patch of one soft pad: pressing, clipping, visibility, regions, integrals.

Coordinates are taken in the pad frame about the contact point ``o``: ``(x, y)`` along
``(t1, t2)`` in the pad plane and ``z = n . (X - o)`` along the pressing direction
(docs/CONVENTIONS.md, "A pad"). The faces come from ``placement`` as projected triangles
``(k, 3, 2)`` with their depth as an affine function ``z = alpha + beta x + gamma y``; the
pad clips them into padded ``(N, C, 2)`` pieces (``polygon`` form), so the displacement
``u = touch + depth - z`` is affine on every piece and every integral is exact
(``integrate``). The result is a :class:`Patch`.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from scipy.optimize import brentq

from .. import checks, tolerances
from . import adjacency, integrate, occlusion, pads, placement, polygon
from ..compiled import kernel
from ..frames import pad_frame
from .integrate import numpy_sum
from .mesh import PreparedMesh
from .placement import Projected


#: Faces whose vertices reach this far (m) beyond the press band still belong to the cluster:
#: a flat face at the first-touch plane has its vertices there only to rounding.
CLUSTER_SLACK = 1e-9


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
    pieces : ContactPieces or None
        The contact area itself, as the convex pieces where ``u > 0``; None without contact.
    origin : (3,) float or None
        The point ``o`` of the pad's centre line the pad coordinates are taken about, m.
    frame : (3, 3) float or None
        Rows ``n, t1, t2`` of the pad frame.
    pad : PadShape or None
        The pad's flat area in ``(t1, t2)``.
    """

    contact_area: float
    volume: float
    cop: np.ndarray
    e_n: float
    depth: float
    touch: float
    n_faces: int
    n_regions: int
    pieces: ContactPieces | None = None
    origin: np.ndarray | None = None
    frame: np.ndarray | None = None
    pad: pads.PadShape | None = None

    @property
    def in_contact(self) -> bool:
        return self.contact_area > 0.0

    @property
    def faces(self) -> np.ndarray:
        """Sorted ids of the object faces in contact."""
        return np.zeros(0, dtype=np.int64) if self.pieces is None else np.unique(self.pieces.faces)


@dataclass(frozen=True, slots=True)
class ContactPieces:
    """The contact area of a patch: convex pieces in the pad plane, each on one object face.

    Attributes
    ----------
    polygons : (N, C, 2) float
        Padded pieces (``polygon`` form) in pad coordinates ``(x, y)``, m.
    counts : (N,) int
        Vertices of each piece.
    faces : (N,) int
        The object face each piece lies on.
    u : (N, 3) float
        ``(a, b, c)`` of the displacement ``u = a + b x + c y`` on each piece, m.
    moments : (N, 6) float or None
        ``integrate.moments`` of the pieces (m^2 to m^4), as the press integrated them.
    """

    polygons: np.ndarray
    counts: np.ndarray
    faces: np.ndarray
    u: np.ndarray
    moments: np.ndarray | None = None


def face_table(patch: Patch) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Each contact face's share of a patch.

    Returns
    -------
    faces : (k,) int
        Sorted object face ids (``patch.faces``).
    area : (k,) float
        Contact area of each face in the pad plane, m^2; sums to ``contact_area``.
    volume : (k,) float
        ``integral(u dA)`` over each face's contact, m^3; sums to ``volume`` (the mean
        displacement on a face is ``volume / area``).
    """
    if patch.pieces is None:
        empty = np.zeros(0)
        return np.zeros(0, dtype=np.int64), empty, empty
    p = patch.pieces
    m = integrate.moments(p.polygons, p.counts)
    volume = p.u[:, 0] * m[:, 0] + p.u[:, 1] * m[:, 1] + p.u[:, 2] * m[:, 2]
    faces, which = np.unique(p.faces, return_inverse=True)
    return (faces, np.bincount(which, m[:, 0], len(faces)), np.bincount(which, volume, len(faces)))


def cluster_faces(mesh: PreparedMesh, patch: Patch) -> np.ndarray:
    """The object cluster of a patch (paper, section IV-B): facing faces lying wholly
    within the press depth of the first-touch plane, joined to the contact faces.

    The contact faces themselves are members only when they too lie within the band.

    Returns
    -------
    faces : (k,) int
        Sorted face ids; empty without contact.
    """
    if not patch.in_contact:
        return np.zeros(0, dtype=np.int64)
    n = patch.frame[0]
    z = mesh.vertices[mesh.faces] @ n  # (m, 3): depths n . x
    slack = CLUSTER_SLACK
    inside = ((mesh.face_normals @ n < -tolerances.FACING)
              & (z.min(axis=1) >= patch.touch - slack) & (z.max(axis=1) <= patch.touch + patch.depth + slack))
    contact = patch.faces
    members = np.union1d(np.flatnonzero(inside), contact)
    labels = adjacency.regions(*mesh.adjacency, members)
    joined = np.isin(labels, labels[np.searchsorted(members, contact)])
    return members[joined & inside[members]]


def press_pad(
    mesh: PreparedMesh,
    point,
    normal,
    pad: pads.PadShape,
    h_max: float,
    *,
    pad_axis=None,
    press: str = "depth",
    stiffness: float | None = None,
    f_max: float | None = None,
    start: float | None = None,
    travel: float | None = None,
    torsion: bool = True,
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
    torsion : bool
        Integrate ``e_n``; without, it is NaN (``with_e_n`` adds it).

    Returns
    -------
    patch : Patch
        ``contact_area == 0`` and ``n_regions == 0`` when the pad touches nothing.
    """
    h_max = checks.positive(h_max, "h_max (m)")
    if press not in ("depth", "force"):
        raise ValueError(f"press must be 'depth' or 'force', got {press!r}")
    if press == "force" and not (stiffness and stiffness > 0 and f_max and f_max > 0):
        raise ValueError("press='force' needs a positive stiffness and f_max")
    o = checks.array(point, (3,), "point")
    frame = pad_frame(normal, pad_axis)

    touch, pressed = placement.place(mesh, o, frame, pad, h_max, start=start, travel=travel)
    if touch is None:
        return _no_contact(o, frame, pad)
    return pressed_patch(mesh, o, frame, pad, touch, pressed, h_max, press=press, stiffness=stiffness, f_max=f_max,
                         torsion=torsion)


def pressed_patch(mesh: PreparedMesh, o, frame, pad: pads.PadShape, touch: float, pressed: Projected,
                  h_max: float, *, press: str = "depth", stiffness: float | None = None,
                  f_max: float | None = None, torsion: bool = True, regions=adjacency.regions,
                  neighbours=adjacency.neighbour_pairs) -> Patch:
    """``press_pad`` after placement: the patch of a pad pressed from its first touch.

    Parameters
    ----------
    o : (3,) float
    frame : (3, 3) float
        Rows ``n, t1, t2``.
    touch : float
        Depth ``z`` of the first touch (``placement.place``).
    pressed : Projected
        Facing faces, sorted, among them every face that meets the pad's prism from
        ``touch`` to ``touch + h_max``; more faces add nothing unless they reach shallower
        than ``touch`` within the pad.
    h_max, press, stiffness, f_max
        As ``press_pad``.
    torsion : bool
        Integrate ``e_n``; without, it is NaN (``with_e_n`` adds it).
    regions : callable
        ``adjacency.regions``, or a function giving its labels (a memo of it).
    neighbours : callable
        ``adjacency.neighbour_pairs``, or a memo of it.
    """
    pieces, counts, parent = pads.clip(pressed.triangles, pad)
    pieces, counts, parent, labelled = _visible(mesh, pressed, pieces, counts, parent, touch + h_max, frame, o, pad,
                                                regions, neighbours)
    if len(parent) == 0:
        return _no_contact(o, frame, pad)

    depth = h_max
    if press == "force":
        def excess(d):
            return stiffness * _integrals(pressed, pieces, counts, parent, touch, d)[1] - f_max

        if excess(h_max) > 0.0:
            depth = brentq(excess, 0.0, h_max, xtol=1e-15, rtol=1e-13)

    area, volume, cop, e_n, faces, kept = _integrals(pressed, pieces, counts, parent, touch, depth, full=True,
                                                     torsion=torsion)
    if not volume > 0.0:
        return _no_contact(o, frame, pad)
    if depth == h_max:
        # the regions found at full press, among the faces still pressed
        n_regions = len(np.unique(labelled[1][np.searchsorted(labelled[0], faces)]))
    else:
        n_regions = int(adjacency.regions(*mesh.adjacency, faces).max() + 1)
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
        pieces=kept,
        origin=o,
        frame=frame,
        pad=pad,
    )


def _visible(mesh, pressed: Projected, pieces, counts, parent, z_limit, frame, origin, pad,
             regions=adjacency.regions, neighbours=adjacency.neighbour_pairs):
    """Drop pieces above no pressed surface, and the parts hidden behind nearer surface.

    Pieces of one region of facing faces never overlap unless the surface folds back
    inside the pressed band (a silhouette: a pressed face next to one that does not face
    the pad); two regions may lie one behind the other. Only then is the (slow, exact)
    hidden-surface removal run.

    Returns the kept pieces, and the pressed faces (sorted) with their region labels (by
    ``regions``: ``adjacency.regions`` or a memo of it; ``neighbours`` likewise).
    """
    lowest = placement.lowest_depths(pressed.plane, parent, pieces, counts)
    rows = lowest < z_limit
    pieces, counts, parent = pieces[rows], counts[rows], parent[rows]
    faces = _faces_of(pressed, parent)
    if len(faces) == 0:
        return pieces, counts, parent, (faces, np.zeros(0, dtype=np.int64))
    labels = regions(*mesh.adjacency, faces)
    several = labels.max() > 0
    if several or _folds(mesh, faces, frame, origin, z_limit, neighbours):
        # faces that face away hide what lies behind them too (folds of defective scans)
        touch = float(lowest[rows].min())
        back = placement.faces_in_slab(mesh, origin, frame, pad, touch, z_limit, away=True)
        hiding, n_hiding, hiding_parent = pads.clip(back.triangles, pad)
        pieces, counts, parent = occlusion.visible(
            pieces, counts, parent, pressed.plane[parent],
            occluders=(hiding, n_hiding, back.plane[hiding_parent]),
        )
    return pieces, counts, parent, (faces, labels)


def _folds(mesh, faces, frame, origin, z_limit, neighbour_pairs=adjacency.neighbour_pairs) -> bool:
    """Whether a pressed face borders a face that does not face the pad within the band."""
    neighbours = neighbour_pairs(*mesh.adjacency, faces)[1]
    away = neighbours[mesh.face_normals[neighbours] @ frame[0] >= -tolerances.FACING]
    if len(away) == 0:
        return False
    # one (3k, 3) product, not a stack of k (see placement.project)
    z = (mesh.vertices[mesh.faces[away]] - origin).reshape(-1, 3) @ frame[0]
    return bool(np.any(z < z_limit))


def _integrals(pressed: Projected, pieces, counts, parent, touch, depth, full=False, torsion=True):
    """Area, volume, centre of pressure (pad coordinates) and ``e_n`` (NaN without
    ``torsion``) at a press depth."""
    plane = pressed.plane[parent]
    # u = a + b x + c y on each piece
    a, b, c = touch + depth - plane[:, 0], -plane[:, 1], -plane[:, 2]
    cut, n_cut = polygon.clip(pieces, counts, np.stack([-b, -c, a], axis=1))
    m = integrate.moments(cut, n_cut)
    total, mx, my, u2, area = _load(a, b, c, m, full)
    if not full:
        return None, total
    alive = n_cut > 0
    if not total > 0.0:
        return 0.0, 0.0, np.full(3, np.nan), 0.0, np.zeros(0, dtype=np.int64), None
    mz = (touch + depth) * total - u2
    cop = np.array([mx, my, mz]) / total
    e_n = _torsion(cut, n_cut, a, b, c, cop[:2]) / total if torsion else np.nan
    faces = _faces_of(pressed, parent[alive])
    kept = ContactPieces(cut[alive], n_cut[alive], pressed.faces[parent[alive]],
                         np.stack([a, b, c], axis=1)[alive], m[alive])
    return area, total, cop, e_n, faces, kept


def _torsion(polygons, counts, a, b, c, cop) -> float:
    """``integral(|r - cop| u dA)`` over pieces with ``u = a + b x + c y`` (``e_n`` times the
    volume), ``cop`` (2,) in pad coordinates."""
    radial = integrate.radial_moments(polygons, counts, cop)
    shifted = a + b * cop[0] + c * cop[1]
    return float(np.sum(shifted * radial[:, 0] + b * radial[:, 1] + c * radial[:, 2]))


def with_e_n(patch: Patch) -> Patch:
    """A patch pressed without ``torsion`` (``pressed_patch``), with its ``e_n``: the pressed
    one's to rounding."""
    if not patch.in_contact:
        return patch
    p = patch.pieces
    cop = patch.frame[1:] @ (patch.cop - patch.origin)
    return replace(patch, e_n=_torsion(p.polygons, p.counts, p.u[:, 0], p.u[:, 1], p.u[:, 2], cop) / patch.volume)


@kernel
def _load(a, b, c, m, full):
    """Sums over the pieces of ``u dA``, ``u x dA``, ``u y dA``, ``u^2 dA`` and ``dA``, with
    ``u = a + b x + c y`` and ``m`` their area moments (numpy's sums: ``numpy_sum``); only
    the first without ``full``."""
    k = len(a)
    terms = np.empty((5, k))
    for i in range(k):
        area_, sx, sy, sxx, sxy, syy = m[i, 0], m[i, 1], m[i, 2], m[i, 3], m[i, 4], m[i, 5]
        terms[0, i] = a[i] * area_ + b[i] * sx + c[i] * sy
        terms[1, i] = a[i] * sx + b[i] * sxx + c[i] * sxy
        terms[2, i] = a[i] * sy + b[i] * sxy + c[i] * syy
        terms[3, i] = (a[i] * a[i] * area_ + 2 * a[i] * b[i] * sx + 2 * a[i] * c[i] * sy + b[i] * b[i] * sxx
                       + 2 * b[i] * c[i] * sxy + c[i] * c[i] * syy)
        terms[4, i] = area_
    total = numpy_sum(terms[0], 0, k)
    if not full:
        return total, 0.0, 0.0, 0.0, 0.0
    return (total, numpy_sum(terms[1], 0, k), numpy_sum(terms[2], 0, k), numpy_sum(terms[3], 0, k),
            numpy_sum(terms[4], 0, k))


def _faces_of(pressed: Projected, parent) -> np.ndarray:
    """``np.unique(pressed.faces[parent])``: the faces of ``pressed`` are sorted and distinct,
    so marking the rows used keeps them sorted."""
    used = np.zeros(len(pressed.faces), dtype=np.bool_)
    used[parent] = True
    return pressed.faces[used]


def _no_contact(origin, frame, pad) -> Patch:
    return Patch(
        contact_area=0.0, volume=0.0, cop=np.full(3, np.nan), e_n=0.0,
        depth=0.0, touch=float("nan"), n_faces=0, n_regions=0, origin=origin, frame=frame, pad=pad,
    )
