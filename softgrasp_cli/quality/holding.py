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

__all__ = ["Holding", "holding_forces", "friction_generators", "friction_facets"]

#: OSQP settings, tried in turn until one solves the problem or certifies it infeasible.
#: The problem is scaled to O(1) (forces over the weight, moments over the grasp size), so
#: 1e-9 leaves the equilibrium residual far below tolerances.HOLD_EQUILIBRIUM even where
#: polishing (the active set's KKT system, to rounding) fails. On a few grasps OSQP's
#: adaptive step size cycles; updated rarely it converges, more slowly. Infeasibility is
#: declared at 1e-6 because the certificate is checked here (stricter, it takes 10x the
#: iterations near the largest weight).
OSQP_TRIES = (
    dict(eps_abs=1e-9, eps_rel=1e-9, max_iter=20_000),
    dict(eps_abs=1e-9, eps_rel=1e-9, max_iter=100_000, adaptive_rho_interval=1000),
)
OSQP_COMMON = dict(eps_prim_inf=1e-6, eps_dual_inf=1e-9, polishing=True, polish_refine_iter=10,
                   verbose=False, raise_error=False)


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
    if np.any(length < tolerances.UNIT):
        k = int(np.argmin(length))
        raise ValueError(f"Expected t1 not parallel to the normals, got row {k} with "
                         f"{float(length[k]):.3g} of it orthogonal to its normal")
    return t1 / length[:, None]


def _finger_parts(normals, t1, e_n, mu, edges):
    """Per finger, the (k_i, 4) unit-normal-force generators ``(1, mu s)`` in the pad frame:
    ``(f_n, f_t . t1, f_t . t2, tau / e_n)``, the last 0 for point contacts."""
    parts = []
    for e in e_n:
        S = friction_generators(edges, bool(e > 0.0))
        row = np.zeros((len(S), 4))
        row[:, 0] = 1.0
        row[:, 1:1 + S.shape[1]] = mu * S
        parts.append(row)
    return parts


def _infeasibility_certified(y, A, lo, hi, size):
    """True when ``y`` proves that no ``x`` with ``|x|_1 <= size`` has ``lo <= A x <= hi``.

    Every such ``x`` has ``y . A x <= hi . y+ + lo . y-`` (the support) and
    ``y . A x >= -|A^T y|_inf size``; the certificate holds when the second bound is above the
    first (Farkas' lemma with the rounding of ``A^T y = 0`` accounted for).
    """
    with np.errstate(invalid="ignore"):
        support = float(np.sum(np.where(y > 0, hi * y, 0.0)) + np.sum(np.where(y < 0, lo * y, 0.0)))
    return float(np.max(np.abs(A.T @ y))) * size < -support


def holding_forces(direction, weight, points, normals, t1, e_n, *, mu, f_max, center,
                   gws="linf", edges=8) -> Holding | None:
    """Finger forces with the least ``sum f_n^2`` that hold ``weight`` along ``direction``.

    Each finger's force is a combination ``a_ij >= 0`` of its generators (unit normal force,
    ``s = mu v_j`` with ``v_j`` from `friction_generators`), so ``f_n_i = sum_j a_ij``, and the
    quadratic program is::

        minimise    sum_i (sum_j a_ij)^2
        subject to  sum_ij a_ij w_ij + (W g, 0) = 0        (w_ij the generators' wrenches)
                    sum_j a_ij <= f_max   (gws "linf";  "l1": sum_ij a_ij <= f_max)
                    a >= 0

    Why the inner polyhedron: the exact soft-finger set is a second-order cone, which a QP
    cannot hold; inside it, every force returned obeys the exact friction law, so a gripper
    commanded with it does not slip under the model, at the price of up to ``gap`` more
    friction than the exact set needs (module docstring). Why this form: the generators
    make the friction sets plain bounds ``a >= 0``, which OSQP handles far more reliably
    than the polyhedra's facets, and which a solution off by rounding meets exactly once
    clipped. Why OSQP (through qpsolvers): the problem is a small sparse convex QP with a
    singular objective (many combinations give the same normal forces); OSQP needs no rank
    assumption, its polishing step solves the active set's KKT system to rounding, and on
    an infeasible problem it returns a Farkas certificate, checked here before answering None.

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
        OSQP neither solved the problem nor certified it infeasible, or its solution fails
        the equilibrium check.
    """
    g = checks.unit(direction, "direction")
    W = checks.positive(weight, "weight")
    points = checks.array(points, (None, 3), "points")
    m = len(points)
    normals = checks.unit_rows(checks.array(normals, (m, 3), "normals"), "normals")
    e_n = checks.array(e_n, (m,), "e_n")
    if np.any(e_n < 0.0):
        raise ValueError(f"Expected e_n >= 0, got {e_n.tolist()!r}")
    center = checks.array(center, (3,), "center")
    t1 = _check_t1(t1, normals)
    mu, f_max = checks.positive(mu, "mu"), checks.positive(f_max, "f_max")
    if gws not in ("linf", "l1"):
        raise ValueError(f"Expected gws in ('linf', 'l1'), got {gws!r}")
    if isinstance(edges, bool) or int(edges) != edges or edges < 3:
        raise ValueError(f"Expected edges an integer >= 3, got {edges!r}")
    edges = int(edges)
    if m == 0:
        return None

    # unknowns a / W; moments over the grasp size: every entry O(1)
    length = max(float(np.max(np.linalg.norm(points - center, axis=1))), float(np.max(e_n)), 1e-300)
    frame = np.stack([normals, t1, frames.cross_rows(normals, t1)], axis=1)  # (m, 3, 3) rows n, t1, t2
    parts = _finger_parts(normals, t1, e_n, mu, edges)
    owner = np.concatenate([np.full(len(p), i) for i, p in enumerate(parts)])
    local = np.concatenate(parts)  # (k, 4)
    force = np.einsum("ka,kad->kd", local[:, :3], frame[owner])
    moment = frames.cross_rows((points - center)[owner], force) + (e_n[owner] * local[:, 3])[:, None] * normals[owner]
    E = np.vstack([force.T, moment.T / length])  # (6, k)
    k = len(owner)
    S = np.zeros((m, k))
    S[owner, np.arange(k)] = 1.0  # S a = normal forces
    budget = (S, np.full(m, f_max / W)) if gws == "linf" else (np.ones((1, k)), np.array([f_max / W]))
    rhs = np.concatenate([-g, np.zeros(3)])
    problem = qpsolvers.Problem(sp.csc_matrix(2.0 * S.T @ S), np.zeros(k), sp.csc_matrix(budget[0]), budget[1],
                                sp.csc_matrix(E), rhs, np.zeros(k), None)

    for settings in OSQP_TRIES:
        with warnings.catch_warnings():
            warnings.filterwarnings("ignore", message="OSQP exited")  # the status is checked below
            solution = qpsolvers.solve_problem(problem, solver="osqp", **settings, **OSQP_COMMON)
        status = solution.extras["info"].status
        if status == "primal infeasible":
            # osqp stacks the inequalities, the equalities and the bounds (identity), in order
            A_all = np.vstack([budget[0], E, np.eye(k)])
            lo = np.concatenate([np.full(len(budget[1]), -np.inf), rhs, np.zeros(k)])
            hi = np.concatenate([budget[1], rhs, np.full(k, np.inf)])
            size = f_max / W * (m if gws == "linf" else 1)  # |a|_1 of any feasible a
            if _infeasibility_certified(solution.extras["prim_inf_cert"], A_all, lo, hi, size):
                return None
        elif status == "solved":
            break
    else:
        raise ArithmeticError(f"osqp neither solved the holding QP nor certified it infeasible "
                              f"(last status {status!r})")

    a = np.maximum(solution.x, 0.0)  # in the cones exactly; osqp meets a >= 0 to its tolerance
    f_n = S @ a
    over = f_n / (f_max / W) if gws == "linf" else np.full(m, np.sum(f_n) / (f_max / W))
    a = a / np.maximum(over, 1.0)[owner]
    residual = float(np.max(np.abs(E @ a - rhs)))
    if not residual <= tolerances.HOLD_EQUILIBRIUM:
        raise ArithmeticError(f"holding forces fail equilibrium: residual {residual:.3g} of the weight "
                              f"(expected <= {tolerances.HOLD_EQUILIBRIUM:g})")
    pad = W * (S * a) @ local  # (m, 4) per finger: f_n, f_t . t1, f_t . t2, tau / e_n
    f_t = pad[:, 1:2] * frame[:, 1] + pad[:, 2:3] * frame[:, 2]
    return Holding(f_n=checks.readonly(pad[:, 0]), f_t=checks.readonly(f_t), tau=checks.readonly(e_n * pad[:, 3]),
                   objective=float(np.sum(pad[:, 0] ** 2)), gap=_gap(e_n, edges), residual=residual)


def _gap(e_n, edges):
    """The largest gap over the fingers' polyhedra (soft ones are the coarser)."""
    return 1.0 - min(float(np.min(friction_facets(edges, soft)[1])) for soft in {bool(e > 0.0) for e in e_n})
