"""The general solver's entry points: Q with its bracket, and the radial function
(docs/quality.md, "The general solver")."""

from __future__ import annotations

import numpy as np

from ...frames import default_t1
from ...reasons import Reason
from ...tolerances import ZERO_FORCE
from ..hull import inradius
from .bound import lower_bound
from .dual import newton
from .grasp import exact_value, make_grasp
from .kkt import EPS_CLASSIFY, polish
from .search import EPS_COARSE, minimise

#: With ``tol >= 1`` (no refinement) a bracket wider than this (the default ``tol``) is
#: reported as not refined.
OPEN_GAP = 1e-6
#: The radial function's last smoothing level: where no structure verifies, its dual value
#: there is within about this (relative to f_max) of the exact one.
FINEST_EPS = 1e-8


def solve(points, normals, e_n, center, mu, f_max, l1, tol):
    """Q of a grasp of m >= 2 contacts (checked arrays, see `grasp_quality`).

    Returns
    -------
    found : tuple
        ``(q, q_lower, q_upper, u, reason)``: newtons, the unit dual direction ``u*``
        (gravity ``-u*`` is the worst) and a `Reason` or None. ``q = 0`` with
        NO_ZERO_MOMENT_RESISTANCE where some direction has no resistance.
    """
    gr = make_grasp(points, normals, default_t1(normals), e_n, center, mu, f_max, l1)
    S = minimise(gr)
    u_best = S.best_W[:3] / np.linalg.norm(S.best_W[:3])
    if S.best_val <= ZERO_FORCE * gr.f_max:
        return 0.0, 0.0, 0.0, u_best, Reason.NO_ZERO_MOMENT_RESISTANCE
    if tol >= 1.0:  # no bracket asked for: the points met so far
        q_lower, isolated, in_valley = min(inradius(np.concatenate(S.points))[0], S.best_val), True, False
    else:
        q_lower, isolated, in_valley = lower_bound(gr, S, tol)
    q_upper = S.best_val
    u_best = S.best_W[:3] / np.linalg.norm(S.best_W[:3])
    code = None
    if tol >= 1.0:
        code = Reason.BRACKET_NOT_REFINED if q_lower < q_upper * (1 - OPEN_GAP) else None
    elif q_lower < q_upper * (1 - tol):
        if not isolated:
            code = Reason.CURVE_OF_MINIMISERS
        elif in_valley:
            code = Reason.NEAR_SYMMETRIC
        elif S.optimum() is None:
            code = Reason.UNVERIFIED_OPTIMUM
        else:
            code = Reason.BRACKET_CAPPED
    return float(q_upper), float(q_lower), float(q_upper), u_best, code


def radial_value(points, normals, e_n, center, mu, f_max, l1, a):
    """The radial function of W_int along the unit vector a (3,), N: smoothed, then exact
    (0 where only the zero force lies along a)."""
    gr = make_grasp(points, normals, default_t1(normals), e_n, center, mu, f_max, l1)
    fixed = a[None]
    W = np.concatenate([a, np.zeros(3)])[None]
    best = np.inf
    for eps in (EPS_COARSE,) + EPS_CLASSIFY + (FINEST_EPS,):
        W, _, _ = newton(gr, W, eps, "radial", fixed=fixed)
        best = min(best, float(exact_value(gr, W)[0]))
        if best <= ZERO_FORCE * gr.f_max:
            return 0.0
        if eps >= EPS_CLASSIFY[-1]:
            opt = polish(gr, W, eps, mode="radial", a=fixed)[0]
            if opt is not None:
                return float(min(opt.point @ a, opt.value))
    # no structure verified: the dual value at the finest smoothing (within ~FINEST_EPS f_max)
    return float(best)
