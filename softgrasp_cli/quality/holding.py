"""Holding forces: the finger forces of least squared normal force that hold a known weight.

Data form: the grasp arrays of `softgrasp_cli.quality` (``points``, ``normals``, ``e_n``
(m,), ``center``) with the pad axes ``t1`` (m, 3), and gravity as a unit ``direction``
(3,) and a ``weight`` (N). Finger ``i`` applies ``f = f_n n + f_t`` and a torsion ``tau``
about ``n``; its wrench about the centre of mass ``c`` is ``(f, (p - c) x f + tau n)``
(docs/CONVENTIONS.md). The exact friction set is the soft-finger ellipsoid
``|f_t|^2 + tau^2 / e_n^2 <= mu^2 f_n^2``; here it is replaced by a polyhedron inside it.

The inner polyhedron (docs/holding.md). With ``s = (f_t . t1, f_t . t2, tau / e_n)`` the
exact set is the ball ``|s| <= mu f_n``. The polyhedron is the convex hull of ``mu f_n``
times the unit vectors of `friction_generators`: ``edges`` meridians (azimuth
``2 pi j / edges`` from ``t1``) at the latitudes ``-pi/2 + k dphi``, ``dphi = pi /
max(2, edges // 2)``, the generators of `softgrasp_cli.quality.linearised_quality`. Its
facets are the trapezoids between two meridians ``2 alpha = 2 pi / edges`` apart and two
latitudes ``dphi`` apart (triangles at the poles). By the mirror symmetry about the middle
meridian ``th``, the facet centred at latitude ``phi`` has unit normal
``(cos phi cos th, cos phi sin th, cos alpha sin phi) / D`` and distance
``cos alpha cos(dphi / 2) / D`` from 0, where ``D = sqrt(cos^2 phi + cos^2 alpha sin^2 phi)``.
Point contacts (``e_n = 0``, no torsion) use the regular ``edges``-gon in the disc
``|f_t| <= mu f_n``, at distance ``cos alpha``. The smallest distance ``1 - gap`` is the
radius of the largest ball inside the polyhedron. So the polyhedron contains the exact set
of friction coefficient ``(1 - gap) mu`` and lies inside the exact set of ``mu``.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np
import qpsolvers
import scipy.sparse as sp

from .. import checks, frames, tolerances
from ..tolerances import TINY
from .measure import check_grasp

__all__ = ["Holding", "holding_forces", "friction_generators", "friction_facets"]

#: The QP is solved by Clarabel (an interior-point method) through qpsolvers. OSQP (ADMM)
#: was tried first and does not converge on it: on a plain two-pad bottle grasp holding its
#: weight it stops at its iteration cap even at eps 1e-5 for 12 or more meridians (the
#: equilibrium residual still 1e-3 of the weight after 8,000 iterations), the zero-cost
#: friction variables and the many nearly active facets being the worst case of ADMM. The
#: problem is scaled to O(1) (forces over the weight, moments over the grasp size), so these
#: tolerances leave the equilibrium residual far below tolerances.HOLD_EQUILIBRIUM.
SOLVER = "clarabel"
SOLVER_SETTINGS = dict(tol_gap_abs=1e-10, tol_gap_rel=1e-10, tol_feas=1e-10, verbose=False)


@dataclass(frozen=True, slots=True)
class Holding:
    """Result of `holding_forces` (object frame, SI).

    Attributes
    ----------
    f_n : (m,) float
        Normal forces, N (>= 0).
    f_t : (m, 3) float
        Tangential forces, N, in each pad plane.
    tau : (m,) float
        Torsions about the pressing directions, N m (0 for point contacts).
    objective : float
        ``sum f_n^2``, N^2: the least over forces inside the inner polyhedra.
    gap : float
        Relative gap of the inner polyhedra to the exact sets: each finger's polyhedron
        contains the exact set of friction coefficient ``(1 - gap) mu``.
    residual : float
        Measured equilibrium error relative to the weight: the largest component of
        ``(sum f + W g) / W`` and of ``sum ((p - c) x f + tau n) / (W L)``, ``L`` the grasp
        size (the largest ``|p - c|`` or ``e_n``).
    """

    f_n: np.ndarray
    f_t: np.ndarray
    tau: np.ndarray
    objective: float
    gap: float
    residual: float


def friction_generators(edges: int, soft: bool) -> np.ndarray:
    """Vertices of the inner polyhedron of the unit ball (or disc), all on its boundary.

    Parameters
    ----------
    edges : int
        Meridians (polygon vertices), >= 3.
    soft : bool
        The 3-D ball of ``s = (s1, s2, s3)`` (``e_n > 0``); else the disc of ``(s1, s2)``.

    Returns
    -------
    vertices : (k, 3) or (k, 2) float
        Unit rows: the poles, then the rings south to north, each from azimuth 0.
    """
    theta = 2.0 * np.pi * np.arange(edges) / edges
    if not soft:
        return np.stack([np.cos(theta), np.sin(theta)], axis=1)
    steps = max(2, edges // 2)
    phi = -0.5 * np.pi + np.pi * np.arange(1, steps) / steps
    ph, th = np.meshgrid(phi, theta, indexing="ij")
    rings = np.stack([np.cos(ph) * np.cos(th), np.cos(ph) * np.sin(th), np.sin(ph)], axis=-1)
    return np.vstack([[[0.0, 0.0, -1.0], [0.0, 0.0, 1.0]], rings.reshape(-1, 3)])


def friction_facets(edges: int, soft: bool) -> tuple[np.ndarray, np.ndarray]:
    """Facets ``A s <= b`` of the hull of `friction_generators` (module docstring).

    Returns
    -------
    A : (k, 3) or (k, 2) float
        Unit outward facet normals.
    b : (k,) float
        Distances of the facets from 0; ``1 - min(b)`` is the gap.
    """
    alpha = np.pi / edges
    theta = 2.0 * np.pi * (np.arange(edges) + 0.5) / edges  # between two meridians
    if not soft:
        return np.stack([np.cos(theta), np.sin(theta)], axis=1), np.full(edges, np.cos(alpha))
    steps = max(2, edges // 2)
    dphi = np.pi / steps
    phi = -0.5 * np.pi + dphi * (np.arange(steps) + 0.5)  # between two latitudes
    D = np.sqrt(np.cos(phi) ** 2 + (np.cos(alpha) * np.sin(phi)) ** 2)
    ph, th = np.meshgrid(phi, theta, indexing="ij")
    Dm = D[:, None]
    A = np.stack([np.cos(ph) * np.cos(th) / Dm, np.cos(ph) * np.sin(th) / Dm,
                  np.broadcast_to(np.cos(alpha) * np.sin(phi)[:, None] / Dm, ph.shape)], axis=-1)
    b = np.broadcast_to(np.cos(alpha) * np.cos(0.5 * dphi) / Dm, ph.shape)
    return A.reshape(-1, 3), b.reshape(-1).copy()


def _check_t1(t1, normals):
    if t1 is None:
        return frames.default_t1(normals) if len(normals) else np.zeros((0, 3))
    t1 = checks.array(t1, (len(normals), 3), "t1")
    t1 = t1 - (t1 * normals).sum(1, keepdims=True) * normals
    length = np.linalg.norm(t1, axis=1)
    if np.any(length < tolerances.PARALLEL):
        k = int(np.argmin(length))
        raise ValueError(f"Expected t1 not parallel to the normals, got row {k} with "
                         f"{float(length[k]):.3g} of it orthogonal to its normal")
    return t1 / length[:, None]


def holding_forces(direction, weight, points, normals, t1, e_n, *, mu, f_max, center,
                   gws="linf", edges=8) -> Holding | None:
    """Finger forces with the least ``sum f_n^2`` that hold ``weight`` along ``direction``.

    Each finger's unknowns are its normal force ``f_n`` and ``s = (f_t . t1, f_t . t2,
    tau / e_n)`` (no ``tau`` for a point contact); the quadratic program is::

        minimise    sum_i f_n_i^2
        subject to  sum_i (f_i, (p_i - c) x f_i + tau_i n_i) + (W g, 0) = 0
                    A s_i <= mu f_n_i b          (the facets of `friction_facets`)
                    0 <= f_n_i <= f_max          (gws "linf";  "l1": sum_i f_n_i <= f_max)

    Why the inner polyhedron: the exact soft-finger set is a second-order cone, which a QP
    cannot hold; inside it, every force returned obeys the exact friction law, so a gripper
    commanded with it does not slip under the model, at the price of up to ``gap`` more
    friction than the exact set needs (module docstring). The solver's answer is checked
    here, not trusted: each ``s_i`` is brought inside the ball ``|s_i| <= mu f_n_i`` and each
    ``f_n_i`` within its bound (a rounding's worth), then the equilibrium is measured.

    Parameters
    ----------
    direction : (3,) float
        Unit gravity direction ``g``, object frame.
    weight : float
        ``W = m g``, N, > 0.
    points, normals, e_n, mu, f_max, center, gws
        As in `softgrasp_cli.quality.grasp_quality`.
    t1 : (m, 3) float or None
        Pad axes fixing the phase of the polyhedra (made orthogonal to the normals);
        None takes the default rule of docs/CONVENTIONS.md.
    edges : int
        Meridians of each polyhedron, >= 3; the gap falls as ``edges^-2``.

    Returns
    -------
    holding : Holding or None
        The forces, or None when no forces inside the inner polyhedra hold the weight
        (infeasibility certified); the exact sets may still hold up to
        `softgrasp_cli.quality.max_weight`.

    Raises
    ------
    ValueError
        On invalid input (shapes, non-unit vectors, ``e_n < 0``, ``mu``, ``f_max`` or
        ``weight`` not positive, unknown ``gws``, ``edges`` not an integer >= 3).
    ArithmeticError
        The solver neither solved the problem nor found it infeasible, or its solution fails
        the equilibrium check.
    """
    g = checks.unit(direction, "direction")
    W = checks.positive(weight, "weight")
    points, normals, e_n, center = check_grasp(points, normals, e_n, center)
    m = len(points)
    t1 = _check_t1(t1, normals)
    mu, f_max = checks.positive(mu, "mu"), checks.positive(f_max, "f_max")
    if gws not in ("linf", "l1"):
        raise ValueError(f"Expected gws in ('linf', 'l1'), got {gws!r}")
    if isinstance(edges, bool) or int(edges) != edges or edges < 3:
        raise ValueError(f"Expected edges an integer >= 3, got {edges!r}")
    edges = int(edges)
    if m == 0:
        return None

    # unknowns over W, moments over the grasp size: every entry O(1)
    length = max(float(np.max(np.linalg.norm(points - center, axis=1))), float(np.max(e_n)), TINY)
    t2 = frames.cross_rows(normals, t1)
    arm = points - center
    n_var = 4 * m
    E = np.zeros((6, n_var))
    for j, d in enumerate((normals, t1, t2)):
        E[:3, j::4] = d.T
        E[3:, j::4] = frames.cross_rows(arm, d).T / length
    E[3:, 3::4] = (e_n[:, None] * normals).T / length
    rhs = np.concatenate([-g, np.zeros(3)])
    rows = []
    for i, e in enumerate(e_n):
        A, b = friction_facets(edges, bool(e > 0.0))
        block = np.zeros((len(b), n_var))
        block[:, 4 * i] = -mu * b
        block[:, 4 * i + 1:4 * i + 1 + A.shape[1]] = A
        rows.append(block)
    G, h = np.vstack(rows), np.zeros(sum(len(r) for r in rows))
    budget = f_max / W
    lb, ub = np.full(n_var, -np.inf), np.full(n_var, np.inf)
    lb[0::4] = 0.0
    point = e_n == 0.0
    lb[3::4][point] = 0.0  # no torsion without a contact area
    ub[3::4][point] = 0.0
    if gws == "linf":
        ub[0::4] = budget
    else:
        total = np.zeros((1, n_var))
        total[0, 0::4] = 1.0
        G, h = np.vstack([G, total]), np.append(h, budget)
    diagonal = np.arange(0, n_var, 4)
    P = sp.csc_matrix((np.full(m, 2.0), (diagonal, diagonal)), shape=(n_var, n_var))
    problem = qpsolvers.Problem(P, np.zeros(n_var), sp.csc_matrix(G), h, sp.csc_matrix(E), rhs, lb, ub)
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message="Clarabel.rs terminated")  # the status is checked below
        solution = qpsolvers.solve_problem(problem, solver=SOLVER, **SOLVER_SETTINGS)
    status = str(solution.extras.get("status"))
    if status == "PrimalInfeasible":
        return None
    if status not in ("Solved", "AlmostSolved") or solution.x is None:
        raise ArithmeticError(f"{SOLVER} neither solved the holding QP nor found it infeasible "
                              f"(status {status!r})")

    x = solution.x.reshape(m, 4).copy()
    x[point, 3] = 0.0
    x[:, 0] = np.clip(x[:, 0], 0.0, budget)
    if gws == "l1" and x[:, 0].sum() > budget:
        x[:, 0] *= budget / x[:, 0].sum()
    radius = np.linalg.norm(x[:, 1:], axis=1)
    allowed = mu * x[:, 0]
    x[:, 1:] *= np.where(radius > allowed, allowed / np.maximum(radius, TINY), 1.0)[:, None]
    residual = float(np.max(np.abs(E @ x.ravel() - rhs)))
    if not residual <= tolerances.HOLD_EQUILIBRIUM:
        raise ArithmeticError(f"holding forces fail equilibrium: residual {residual:.3g} of the weight "
                              f"(expected <= {tolerances.HOLD_EQUILIBRIUM:g})")
    pad = W * x  # per finger: f_n, f_t . t1, f_t . t2, tau / e_n
    f_t = pad[:, 1:2] * t1 + pad[:, 2:3] * t2
    return Holding(f_n=checks.readonly(pad[:, 0]), f_t=checks.readonly(f_t), tau=checks.readonly(e_n * pad[:, 3]),
                   objective=float(np.sum(pad[:, 0] ** 2)), gap=_gap(e_n, edges), residual=residual)


def _gap(e_n, edges):
    """The largest gap over the fingers' polyhedra (soft ones are the coarser)."""
    return 1.0 - min(float(np.min(friction_facets(edges, soft)[1])) for soft in {bool(e > 0.0) for e in e_n})
