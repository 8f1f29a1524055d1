"""``Q`` and the largest weight along a known direction: the result type, the input checks
and the dispatch (docs/quality.md).

Data form: a grasp is ``m`` contacts given as ``points`` (m, 3) float (centres of pressure,
object frame, metres), ``normals`` (m, 3) float (unit pressing directions, finger -> object)
and ``e_n`` (m,) float (torsional-friction parameter of eq. 6, metres), with the scalars
``mu``, ``f_max`` (newtons) and the centre of mass ``center`` (3,) float. Moments are taken
about ``center``. Only touching fingers are passed; "no contact" is the caller's business.

Degenerate grasps give ``q = 0`` here; two contacts go to `twofinger` (the radial function
in closed form over a certified tiling of the sphere), which leaves to `general` what it
does not take (a point contact, an optimum that does not verify); three or more contacts go
to `general`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .. import checks
from ..errors import OutOfRange
from ..reasons import Reason
from ..tolerances import TINY, ZERO_FORCE
from . import general, twofinger
from .general.bound import MAX_BRACKET_ROUNDS
from .twofinger import radial

#: Relative distance (to the grasp's size) under which contact points count as collinear.
COLLINEAR_TOL = 1e-9
#: Two-finger grasps close their bracket (`twofinger`) to at most this relative width, also
#: when ``tol`` asks for less: there q alone costs as much as the bracket.
PAIR_TOL = 1e-6
#: The centre of mass counts as on the line of collinear contacts when it is off it by less
#: than this (metres, plus this share of the contacts' spread): the worst gravity is then any
#: direction across the line.
OFF_LINE = 1e-12
#: Largest ``e_n`` accepted, as a multiple of the contacts' spread. A pad's ``e_n`` is about
#: its radius, and a pad is no wider than the object it lies on; beyond this the torsion
#: terms swamp the force terms in the solver's rounding (measured on two opposed pads 6 cm
#: apart: the same digits up to e_n = 1e4 m, 18% off from 1e5 m, the bracket closed at 1e10).
E_N_SPREAD = 1e3
#: Largest distance of the centre of mass from a contact, as a multiple of the contacts'
#: spread: beyond it moments swamp forces in the solver's rounding (measured on opposed pads
#: offset across their axis: 3e-10 relative at 1e5, 2e-3 at 1e6, overflow near 1e154 m).
REACH_SPREAD = 1e4
#: The grasp wrench sets.
GWS = ("linf", "l1")

#: The free text of each reason the solvers give (no commas: CSV-safe).
TEXT = {
    Reason.NO_ZERO_MOMENT_RESISTANCE: "no zero-moment force resists gravity along worst_gravity",
    Reason.BRACKET_NOT_REFINED: "bracket not refined (tol >= 1)",
    Reason.CURVE_OF_MINIMISERS: ("minimisers form a curve of directions (e.g. a circle): the lower bound "
                                 "converges slowly and was capped"),
    Reason.NEAR_SYMMETRIC: ("minimisers nearly form a curve of directions (near-symmetric grasp): "
                            "the lower bound was not refined"),
    Reason.UNVERIFIED_OPTIMUM: "no exact optimum verified: q is the best support value found",
    Reason.BRACKET_CAPPED: f"lower bound capped after {MAX_BRACKET_ROUNDS} refinement rounds",
}


@dataclass(frozen=True, slots=True)
class Quality:
    """Result of `grasp_quality`.

    Attributes
    ----------
    q : float
        Q in newtons: the radius of the largest ball about 0 inside ``W_int``, within ``tol``
        relative of the exact ellipsoid value.
    q_lower : float
        Proven lower bound, N: the inradius of the convex hull of points of ``W_int``.
    q_upper : float
        Proven upper bound, N: a support value of ``W_int``.
    worst_gravity : (3,) float
        Unit gravity direction of least resistance, ``-u*`` (object frame).
    reason : str or None
        Why ``q`` is 0, or why the bracket ``[q_lower, q_upper]`` is left wider than ``tol``;
        None otherwise. Free text without commas; it may be reworded between releases.
    reason_code : Reason or None
        The stable code of ``reason`` (`softgrasp_cli.reasons`); None exactly when
        ``reason`` is.
    """

    q: float
    q_lower: float
    q_upper: float
    worst_gravity: np.ndarray
    reason: str | None
    reason_code: Reason | None = None


def grasp_quality(points, normals, e_n, *, mu, f_max, center, gws="linf", tol=1e-6) -> Quality:
    """Quality Q of a soft-finger grasp against gravity of unknown direction.

    Parameters
    ----------
    points : (m, 3) float
        Centres of pressure, object frame, m.
    normals : (m, 3) float
        Unit pressing directions, finger -> object.
    e_n : (m,) float
        Torsional-friction parameters (eq. 6), m; 0 is a point contact.
    mu : float
        Friction coefficient, > 0.
    f_max : float
        Largest normal force per finger (linf) or in total (l1), N.
    center : (3,) float
        Centre of mass; moments are taken about it.
    gws : {"linf", "l1"}
        Grasp wrench set: Minkowski sum (``f_n <= f_max`` per finger) or union
        (``sum f_n <= f_max``).
    tol : float
        Relative width aimed at for the bracket ``[q_lower, q_upper]``. With three or more
        fingers ``tol >= 1`` skips refining the lower bound: ``q`` alone (the same digits
        when the search finds the global minimum, as it does unless two minima lie close in
        a valley), in a third to a half of the time. Two fingers (`twofinger`) close their
        bracket to at most PAIR_TOL (1e-6) whatever ``tol`` is: there the bracket is what
        finds q.

    Returns
    -------
    quality : Quality
        ``q`` (N), the proven bracket, the worst gravity direction ``-u*`` and a reason.
        Degenerate grasps (fewer than two fingers, point contacts on one line, no
        zero-moment resistance in some direction) give ``q = 0`` with the reason. Two
        point contacts count as degenerate even when the centre of mass lies on their line:
        nothing resists a spin about it.

    Raises
    ------
    ValueError
        On arrays of the wrong shape, non-finite values, normals off unit length by more
        than ``tolerances.UNIT``, negative ``e_n``, ``mu`` or ``f_max`` not positive, an
        unknown ``gws``, or, for a grasp that is not degenerate, ``e_n`` above
        ``E_N_SPREAD`` times the contacts' spread or the centre of mass farther than
        ``REACH_SPREAD`` times it from a contact (`check_scale`).
    """
    points, normals, e_n, center = check_grasp(points, normals, e_n, center)
    mu, f_max, tol = checks.positive(mu, "mu"), checks.positive(f_max, "f_max"), checks.positive(tol, "tol")
    l1 = check_gws(gws)
    degenerate = degenerate_reason(points, e_n)
    if degenerate is not None:
        code, text = degenerate
        return Quality(0.0, 0.0, 0.0, _degenerate_gravity(points, normals, center), text, code)
    check_scale(points, e_n, center)
    found = None
    if len(points) == 2:  # the exact radial function and a certified triangulation
        found = twofinger.solve(points, normals, e_n, center, mu, f_max, l1, min(tol, PAIR_TOL))
    if found is None:
        found = general.solve(points, normals, e_n, center, mu, f_max, l1, tol)
    q, q_lower, q_upper, u, code = found
    if q_upper <= ZERO_FORCE * f_max:
        code = Reason.NO_ZERO_MOMENT_RESISTANCE
        return Quality(0.0, 0.0, 0.0, -u, TEXT[code], code)
    return Quality(q, q_lower, q_upper, -u, None if code is None else TEXT[code], code)


def max_weight(direction, points, normals, e_n, *, mu, f_max, center, gws="linf") -> float:
    """The largest weight m g (N) the grasp holds with gravity along a known direction.

    Gravity ``m g d`` acts at the centre of mass, so the fingers must supply the net force
    ``-m g d`` with zero net moment: the answer is the radial function of ``W_int`` in the
    direction ``-d``, ``max{t : -t d in W_int}``. Its minimum over all ``d`` is Q, reached at
    ``d = worst_gravity``.

    Parameters
    ----------
    direction : (3,) float
        Unit gravity direction ``d`` (object frame).
    points, normals, e_n, mu, f_max, center, gws
        As in `grasp_quality`.

    Returns
    -------
    weight : float
        N; exact to rounding where the optimal finger forces are verified (as in
        `grasp_quality`), else the dual value at the finest smoothing (within about
        1e-8 f_max); 0 for degenerate grasps (see `grasp_quality`).

    Raises
    ------
    ValueError
        On invalid input, as in `grasp_quality`; ``direction`` must be unit within
        ``tolerances.UNIT``.
    """
    d = checks.unit(direction, "direction")
    points, normals, e_n, center = check_grasp(points, normals, e_n, center)
    mu, f_max = checks.positive(mu, "mu"), checks.positive(f_max, "f_max")
    l1 = check_gws(gws)
    if degenerate_reason(points, e_n) is not None:
        return 0.0
    check_scale(points, e_n, center)
    if len(points) == 2:
        pair = radial.make_pair(points, normals, e_n, center, mu, f_max, l1)
        w = None if pair is None else radial.weight_along(pair, -d)
        if w is not None:
            return w
    return general.radial_value(points, normals, e_n, center, mu, f_max, l1, -d)


# ------------------------------------------------------------------------- input and degenerate


def check_gws(gws) -> bool:
    """True for "l1", False for "linf"; ValueError otherwise."""
    if gws not in GWS:
        raise ValueError(f"Expected gws in {GWS}, got {gws!r}")
    return gws == "l1"


def check_grasp(points, normals, e_n, center):
    """The grasp arrays checked (`softgrasp_cli.checks`) and the normals normalised."""
    points = checks.array(points, (None, 3), "points")
    m = len(points)
    normals = checks.unit_rows(checks.array(normals, (m, 3), "normals"), "normals")
    e_n = checks.array(e_n, (m,), "e_n")
    if np.any(e_n < 0):
        raise ValueError(f"Expected e_n >= 0, got {e_n.tolist()!r}")
    center = checks.array(center, (3,), "center")
    return points, normals, e_n, center


def check_scale(points, e_n, center) -> None:
    """ValueError when the grasp's lengths span more than the solvers honour: ``e_n`` above
    ``E_N_SPREAD`` times the contacts' spread, or the centre of mass farther than
    ``REACH_SPREAD`` times it from a contact. The spread is the largest distance of a
    contact from the first one."""
    spread = float(np.max(np.linalg.norm(points - points[0], axis=1)))
    # relative to the spread, so that a huge value cannot overflow on the way
    largest = float(np.max(e_n))
    if largest > E_N_SPREAD * spread:
        raise OutOfRange(f"Expected e_n at most {E_N_SPREAD:g} times the contacts' spread "
                         f"({spread:.6g} m), got {largest:.6g} m")
    offsets = np.abs(center - points) / max(spread, TINY)
    reach = float(np.max(np.linalg.norm(offsets, axis=1))) if np.all(offsets < 1e150) else np.inf
    if reach > REACH_SPREAD:
        raise OutOfRange(f"Expected the centre of mass within {REACH_SPREAD:g} times the "
                         f"contacts' spread ({spread:.6g} m) of every contact, got "
                         f"{reach * spread:.6g} m")


def degenerate_reason(points, e_n):
    """``(Reason, text)`` of a grasp that holds nothing whatever its forces, or None:
    fewer than two contacts, or point contacts on one line (nothing resists a spin about
    it)."""
    m = len(points)
    if m == 0:
        return Reason.TOO_FEW_FINGERS, "no fingers"
    if m == 1:
        return Reason.TOO_FEW_FINGERS, "one finger"
    if np.all(e_n == 0.0):
        d = points - points[0]
        size = max(float(np.max(np.linalg.norm(d, axis=1))), TINY)
        k = int(np.argmax(np.linalg.norm(d, axis=1)))
        axis = d[k] / size
        off = np.linalg.norm(np.cross(d, axis), axis=1)
        if np.all(off <= COLLINEAR_TOL * size) or size <= TINY:
            return Reason.COLLINEAR_POINT_CONTACTS, "point contacts on one line (all e_n = 0): no resistance to moments about it"
    return None


def _degenerate_gravity(points, normals, center):
    """A worst gravity direction of a degenerate grasp: down without fingers, along the
    normal of a single finger (pulling it off), else across the contacts' line and the
    centre of mass (the spin about the line)."""
    m = len(points)
    if m == 0:
        return np.array([0.0, 0.0, -1.0])
    if m == 1:
        return normals[0].copy()
    d = points - points[0]
    k = int(np.argmax(np.linalg.norm(d, axis=1)))
    axis = d[k] / max(np.linalg.norm(d[k]), TINY)
    if np.linalg.norm(d[k]) == 0:
        axis = np.array([1.0, 0.0, 0.0])
    off = center - points[0]
    off = off - (off @ axis) * axis
    off = off / max(float(np.max(np.abs(off))), 1.0)  # a far centre must not overflow the norm
    if np.linalg.norm(off) > OFF_LINE * (1 + np.linalg.norm(d[k])):
        v = np.cross(axis, off)
    else:
        v = np.cross(axis, np.eye(3)[int(np.argmin(np.abs(axis)))])
    return v / np.linalg.norm(v)
