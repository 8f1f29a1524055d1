"""The classical measures, for comparison with Q: Q over polyhedral friction sets
(`linearised_quality`) and the epsilon of Ferrari and Canny (`ferrari_canny`)
(docs/quality.md, "The classical measures")."""

from __future__ import annotations

import numpy as np
from scipy.optimize import linprog
from scipy.spatial import ConvexHull, QhullError

from .. import checks, tolerances
from ..tolerances import TINY, ZERO_FORCE
from .hull import fibonacci_sphere, inradius
from .measure import check_grasp, check_gws, degenerate_reason

#: `linearised_quality`: support directions of the first inner hull (besides the six axis
#: directions), linear programs at most, and the slack (relative to f_max) within which a
#: support value at a facet's normal shows the facet is one of the polytope's.
FIRST_DIRECTIONS = 14
MAX_LPS = 400
LP_TOL = 1e-9
#: `ferrari_canny` with gws="linf": the Minkowski sum's vertices at most (their number is
#: the product of the per-finger counts; Qhull in 6-D slows past this).
MAX_VERTICES = 5000
#: Upper bounds of ``edges`` and ``soft_samples``: the cost grows with them (Qhull in 6-D,
#: one LP column per generator) and, past them, Qhull's exact hull of the soft samples fails
#: (400 samples per finger on the bleach bottle) while the value has long converged.
MAX_EDGES = 64
MAX_SOFT_SAMPLES = 200
#: The primitive wrenches must span 6-D to this (singular-value) tolerance, and an epsilon
#: below EPSILON_ZERO is 0: rounding of the hull.
RANK_TOL = 1e-9
EPSILON_ZERO = 1e-12


def _check_t1(t1, normals):
    """Pad axes (m, 3) made unit and orthogonal to the normals; ValueError where parallel
    to them (``tolerances.PARALLEL``)."""
    t1 = checks.array(t1, normals.shape, "t1")
    t1 = t1 - (t1 * normals).sum(1, keepdims=True) * normals
    nt = np.linalg.norm(t1, axis=1)
    if np.any(nt < tolerances.PARALLEL):
        raise ValueError(f"Expected t1 not parallel to the normals, got {t1.tolist()!r}")
    return t1 / nt[:, None]


def _check_count(name, value, most):
    if int(value) != value or not 3 <= value <= most:
        raise ValueError(f"Expected {name} an integer in [3, {most}], got {value!r}")


def _finger_generators(normals, t1, e_n, mu, samples_circle, samples_sphere):
    """Unit-normal-force generators per finger: list of ((k, 3) forces, (k,) torsions).

    Point contacts (e_n = 0): ``samples_circle`` friction-cone edges
    ``n + mu (cos th t1 + sin th t2)``. Soft contacts: ``samples_sphere`` (an int, points of
    a Fibonacci sphere) or a (k, 3) array of unit vectors ``s`` giving
    ``f = n + mu (s1 t1 + s2 t2)``, ``tau = mu e_n s3``.
    """
    t2 = np.cross(normals, t1)
    th = 2.0 * np.pi * np.arange(samples_circle) / samples_circle
    circle = np.stack([np.cos(th), np.sin(th), np.zeros_like(th)], axis=1)
    sphere = fibonacci_sphere(samples_sphere) if np.ndim(samples_sphere) == 0 else samples_sphere
    out = []
    for i in range(len(normals)):
        S = circle if e_n[i] == 0 else sphere
        f = normals[i][None] + mu * (S[:, :1] * t1[i][None] + S[:, 1:2] * t2[i][None])
        out.append((f, mu * e_n[i] * S[:, 2]))
    return out


def _latlong_sphere(edges):
    """Unit vectors on ``edges`` meridians at latitudes -90..90 deg in steps of 360/edges."""
    L = max(2, edges // 2)
    pts = [[0.0, 0.0, -1.0], [0.0, 0.0, 1.0]]
    for k in range(1, L):
        phi = -0.5 * np.pi + np.pi * k / L
        th = 2.0 * np.pi * np.arange(edges) / edges
        pts += np.stack([np.cos(phi) * np.cos(th), np.cos(phi) * np.sin(th), np.full(edges, np.sin(phi))], axis=1).tolist()
    return np.array(pts)


def linearised_quality(points, normals, t1, e_n, *, mu, f_max, center, edges=8, gws="linf") -> float:
    """Our Q with each soft-finger set replaced by a polyhedral inner approximation.

    Same definition as `grasp_quality` (the inradius about 0 of the zero-moment intersection
    ``W_int``), but each finger's friction set is the convex hull of 0 and ``f_max`` times
    generators with unit normal force: the ``edges`` edges ``n + mu (cos th t1 + sin th t2)``
    of the inscribed friction pyramid for point contacts, and for ``e_n > 0`` points of the
    sphere ``|(f_t, tau / e_n)| = mu`` on ``edges`` meridians at latitudes spaced by
    ``360 / edges`` degrees (the (f_t, tau / e_n) ellipses sampled). Every generator lies on
    the exact set, so the value is never above Q and tends to it as ``edges`` grows. Computed
    exactly for the polytope: support values by linear programs (HiGHS) at the facet normals
    of an expanding inner hull until its nearest facet is a facet of the polytope.

    Parameters
    ----------
    points, normals, e_n, mu, f_max, center, gws
        As in `grasp_quality`.
    t1 : (m, 3) float
        Pad axes fixing the phase of the edges (made orthogonal to the normals).
    edges : int
        Friction-cone edges (and meridians) per contact, 3 to MAX_EDGES (64).

    Returns
    -------
    q : float
        N; 0 for degenerate grasps.
    """
    points, normals, e_n, center = check_grasp(points, normals, e_n, center)
    t1 = _check_t1(t1, normals)
    mu, f_max = checks.positive(mu, "mu"), checks.positive(f_max, "f_max")
    l1 = check_gws(gws)
    _check_count("edges", edges, MAX_EDGES)
    if degenerate_reason(points, e_n) is not None:
        return 0.0
    gens = _finger_generators(normals, t1, e_n, mu, int(edges), _latlong_sphere(int(edges)))
    F, M, owner = [], [], []
    for i, (f, tau) in enumerate(gens):
        F.append(f_max * f)
        M.append(f_max * (np.cross(points[i] - center, f) + tau[:, None] * normals[i][None]))
        owner += [i] * len(f)
    return _polytope_inradius(np.concatenate(F), np.concatenate(M), np.array(owner), len(points), l1, f_max)


def _polytope_inradius(F, M, owner, m, l1, f_max, max_lps=MAX_LPS):
    """Inradius about 0 of {sum a_j F_j : sum a_j M_j = 0, a >= 0, budgets <= 1}."""
    k = len(F)
    scale = max(float(np.abs(M).max()), TINY)
    if l1:
        A_ub, b_ub = np.ones((1, k)), np.ones(1)
    else:
        A_ub = np.zeros((m, k))
        A_ub[owner, np.arange(k)] = 1.0
        b_ub = np.ones(m)

    def support(u):
        r = linprog(-(F @ u), A_ub=A_ub, b_ub=b_ub, A_eq=M.T / scale, b_eq=np.zeros(3), bounds=(0, None), method="highs")
        if r.status != 0:
            raise RuntimeError(f"linear program failed: {r.message}")
        return -r.fun, F.T @ r.x

    dirs = np.concatenate([np.eye(3), -np.eye(3), fibonacci_sphere(FIRST_DIRECTIONS)])
    pts, vals = [], []
    for u in dirs:
        h, x = support(u)
        pts.append(x)
        vals.append(h)
    if min(vals) <= ZERO_FORCE * f_max:
        return 0.0
    tol = LP_TOL * f_max
    for _ in range(max_lps):
        q, normals, dist, _ = inradius(np.array(pts))
        if normals is None or q <= 0.0:
            return 0.0
        j = int(np.argmin(dist))
        h, x = support(normals[j])
        if h <= dist[j] + tol:
            return float(dist[j])
        pts.append(x)
    return float(q)


def ferrari_canny(points, normals, t1, e_n, *, mu, center, torque_length, edges=8, soft_samples=20, gws="l1") -> float:
    """The classical epsilon quality of Ferrari and Canny, for comparison.

    The distance from the origin to the boundary of the convex hull of the primitive 6-D
    wrenches ``[e_j ; ((p - c) x e_j + tau_j n) / rho]`` with unit normal force: ``edges``
    cone edges ``e_j = n + mu (cos th_j t1 + sin th_j t2)`` per point contact, and for
    ``e_n > 0`` ``soft_samples`` points of the ellipsoid ``|(f_t, tau / e_n)| = mu`` (a
    Fibonacci sphere) instead of the circle, as GraspIt samples soft contacts. ``gws="l1"``
    is the classical union (hull of all primitives); ``"linf"`` the Minkowski sum of the
    per-finger hulls of 0 and the primitives, supported while it has at most MAX_VERTICES (5000) vertices.

    How it differs from Q: it measures the ball of disturbance *wrenches* (forces and
    torques mixed through ``rho``) the grasp resists, in 6-D, with no centre of mass and no
    gravity; Q is the ball of *forces through the centre of mass* (zero moment) in the 3-D
    slice of the wrench set, in newtons, with the exact ellipsoid and ``f_max``. Epsilon
    depends on ``rho`` and on the sampling, and is 0 whenever some torque cannot be
    resisted (e.g. two point contacts, free to spin about their axis), where Q may not be.

    Parameters
    ----------
    points, normals, e_n, mu, center
        As in `grasp_quality`.
    t1 : (m, 3) float
        Pad axes fixing the phase of the edges.
    torque_length : float
        ``rho`` in m, > 0 (GraspIt: the object's largest radius about the centre of mass).
    edges, soft_samples : int
        Primitives per point contact (3 to MAX_EDGES, 64) and per soft contact (3 to
        MAX_SOFT_SAMPLES, 200).
    gws : {"l1", "linf"}

    Returns
    -------
    epsilon : float
        Dimensionless (per unit normal force); 0.0 when the origin is not strictly inside.

    Raises
    ------
    ValueError
        On invalid input, or ``gws="linf"`` with more than 5000 Minkowski-sum vertices.
    RuntimeError
        Qhull fails on the wrenches, exact and joggled: no epsilon is known.
    """
    points, normals, e_n, center = check_grasp(points, normals, e_n, center)
    t1 = _check_t1(t1, normals)
    mu, rho = checks.positive(mu, "mu"), checks.positive(torque_length, "torque_length")
    l1 = check_gws(gws)
    _check_count("edges", edges, MAX_EDGES)
    _check_count("soft_samples", soft_samples, MAX_SOFT_SAMPLES)
    if len(points) == 0:
        return 0.0
    gens = _finger_generators(normals, t1, e_n, mu, int(edges), int(soft_samples))
    sets = []
    for i, (f, tau) in enumerate(gens):
        torque = (np.cross(points[i] - center, f) + tau[:, None] * normals[i][None]) / rho
        sets.append(np.concatenate([f, torque], axis=1))
    if l1:
        wrenches = np.concatenate(sets)
    else:
        count = int(np.prod([len(s) + 1 for s in sets]))
        if count > MAX_VERTICES:
            raise ValueError(f"Expected at most {MAX_VERTICES} Minkowski-sum vertices for gws='linf', got {count}")
        wrenches = np.zeros((1, 6))
        for s in sets:
            opts = np.concatenate([np.zeros((1, 6)), s])
            wrenches = (wrenches[:, None, :] + opts[None, :, :]).reshape(-1, 6)
    if np.linalg.matrix_rank(wrenches - wrenches.mean(0), tol=RANK_TOL) < 6:
        return 0.0
    eps = float(np.min(-_hull(wrenches).equations[:, -1]))
    return eps if eps > EPSILON_ZERO else 0.0


def _hull(points) -> ConvexHull:
    """Convex hull of full-rank points; joggled (``QJ``) when Qhull fails on the exact ones.

    A failure is never a value: the hull bounds epsilon, and a missing hull is not a hull
    that misses the origin.

    Raises
    ------
    RuntimeError
        Qhull fails with the joggle too.
    """
    try:
        return ConvexHull(points)
    except QhullError as exact:
        try:
            return ConvexHull(points, qhull_options="QJ")
        except QhullError as joggled:
            raise RuntimeError(f"Qhull cannot build the hull of {len(points)} wrenches: "
                               f"{_first_line(joggled)}") from exact


def _first_line(exc) -> str:
    return next((line.strip() for line in str(exc).splitlines() if line.strip()), type(exc).__name__)
