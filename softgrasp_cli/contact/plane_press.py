"""A pad pressed to a given plane: the patch ``press_pad`` gives, found without its search.

``patch.press_pad`` presses a pad a depth beyond its first touch, which it must first find:
a distance bound (FCL) and slabs of the pad's prism widened until a touch lies inside. A pad
whose pressed plane is known (settled contact, docs/quality.md "Settled contact": depth mode
keeps each pad's plane while the object moves) needs no search: every face that can matter
meets the pad's prism from where the pad starts down to that plane, so one box query holds
the first touch and every pressed face, and ``patch.pressed_patch`` makes the patch from them
as ``press_pad`` does. The result is ``press_pad``'s with the depth ``plane - touch``.
"""

from __future__ import annotations

import numpy as np

from . import adjacency, pads, placement
from .mesh import PreparedMesh
from .patch import Patch, pressed_patch


def press_to_plane(mesh: PreparedMesh, origin, frame, pad: pads.PadShape, plane: float, *,
                   start: float | None = None, travel: float | None = None, torsion: bool = True,
                   memo: "PadMemo | None" = None) -> Patch | None:
    """The patch of a pad slid to first touch and pressed on to the depth ``plane``.

    Parameters
    ----------
    mesh : PreparedMesh
    origin : (3,) float
        A point of the pad's centre line, object frame, m.
    frame : (3, 3) float
        Rows ``n, t1, t2`` (``frames.pad_frame``).
    pad : PadShape
    plane : float
        Depth ``z`` (m, along ``n`` from ``origin``) the pad is pressed to.
    start, travel : float, optional
        As ``press_pad``'s; ``travel`` needs ``start``.
    torsion : bool
        Integrate ``e_n`` (else NaN: ``patch.with_e_n`` adds it).
    memo : PadMemo, optional
        What the pad's last pressing found (one per pad pressed at nearby poses).

    Returns
    -------
    patch : Patch or None
        ``press_pad(mesh, origin, n, pad, plane - touch, pad_axis=t1, start=start,
        travel=travel)`` for the first touch ``touch``, to rounding; None when the pad first
        touches at or beyond ``plane``, beyond its travel, or not at all.
    """
    if travel is not None and start is None:
        raise ValueError("travel needs start")
    origin = np.asarray(origin, dtype=np.float64)
    # without a start the pad comes from outside the mesh: nothing lies nearer than this
    near = float(frame[0] @ (mesh.center - origin)) - 2.0 * mesh.radius if start is None else float(start)
    if not near < plane or (travel is not None and not travel > 0.0):
        return None  # the pad starts at or beyond its plane, or cannot slide
    column = placement.faces_in_slab(mesh, origin, frame, pad, near, plane)
    # press_pad's first touch: the same faces hold it (a face reaching behind the start
    # touches at the start, there as here)
    touch = placement.first_touch(column, pad, -np.inf if start is None else near)
    if touch is None or not touch < plane or (travel is not None and not touch <= near + travel):
        return None
    memo = PadMemo() if memo is None else memo
    patch = pressed_patch(mesh, origin, frame, pad, touch, column, plane - touch, torsion=torsion,
                          regions=memo.regions, neighbours=memo.neighbours)
    return patch if patch.in_contact else None


class LastAnswer:
    """A function of the mesh's adjacency and some faces, ``fn(indptr, indices, faces)``,
    that keeps its last answer: a pad pressed again at nearby poses mostly presses the same
    faces."""

    __slots__ = ("_fn", "_faces", "_answer")

    def __init__(self, fn):
        self._fn, self._faces, self._answer = fn, None, None

    def __call__(self, indptr, indices, faces):
        if self._faces is None or not np.array_equal(faces, self._faces):
            self._faces, self._answer = faces, self._fn(indptr, indices, faces)
        return self._answer


class PadMemo:
    """What a pad pressed at one pose found that the next pose may reuse: its pressed faces'
    regions (``adjacency.regions``) and neighbours (``adjacency.neighbour_pairs``)."""

    __slots__ = ("regions", "neighbours")

    def __init__(self):
        self.regions, self.neighbours = LastAnswer(adjacency.regions), LastAnswer(adjacency.neighbour_pairs)
