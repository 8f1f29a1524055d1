"""The general solver's search for ``min h`` on the sphere: the coarse map, the local
searches and their polish, and the valley search of near-symmetric grasps
(docs/quality.md, "Search").
"""

from __future__ import annotations

import numpy as np

from ...compiled import kernel
from ...tolerances import ZERO_FORCE
from ..hull import fibonacci_sphere
from .dual import newton, valid_points
from .grasp import exact_value
from .kkt import EPS_CLASSIFY, polish

#: Directions of the coarse map. Grasps of three or four fingers near a symmetric placement
#: have a dozen minima, pairs of them some 10 degrees apart (measured on pads at 120 degrees
#: and at a tetrahedron's corners): fewer directions find them later, in the refinement
#: rounds of the lower bound, which cost more than the search.
COARSE_DIRECTIONS = 64
#: Smoothing of the coarse map and of the first search on the sphere (dimensionless, g is O(1)).
EPS_COARSE = 1e-2
#: Newton steps of the coarse map (at most; it is converged to FAR_GTOL) before the search on
#: the sphere starts from its SEARCH_STARTS lowest directions (the minima of a coarse map
#: this fine are not yet those of h: close pairs share one basin of it).
COARSE_STEPS = 12
SEARCH_STARTS = 32
#: Net moment (relative to f_max) to which the coarse map is converged for the far-field
#: points of the lower bound (`bound.project` then removes the rest).
FAR_GTOL = 1e-6
#: The search on the sphere: Newton steps and decrement (relative to f_max) at EPS_COARSE,
#: where it only finds the basin; steps and decrement at the finer EPS_CLASSIFY levels,
#: where the structure is read off.
SPHERE_STEPS = 10
SPHERE_DECREMENT = 1e-4
FINE_STEPS = 30
FINE_DECREMENT = 1e-6
#: Local minima within this fraction of the best are polished by the search and, when
#: verified, get rings for the lower bound: W_int is often a thin slab with a second
#: minimum opposite, or has several thin directions.
MINIMA_SPAN = 0.4
#: A support value of the refinement within this fraction of the best starts a local search
#: even near a known minimum (two minima can share a basin of the coarse map); a valley is
#: only looked for at minima this close to the best.
LOW_SPAN = 0.02
#: Directions within this angle (rad) of a verified minimum are not polished again, and
#: minima whose directions' cosine is within DISTINCT of 1 are the same minimum.
SAME_DIRECTION = 0.05
DISTINCT = 1e-8
#: Exact values within this fraction of each other are ties (rounding).
TIE = 1e-12
#: A coarse direction whose exact support value is below the search's result by more than
#: this fraction restarts the search there.
RESTART = 1e-9
#: A valley (near-symmetric grasp, `valley`) is one where a minimum's boundary piece is
#: curved, in some tangent direction, to within FLAT_TOL of the ball of radius Q (``|1 - Q
#: kappa| < FLAT_TOL``, ``kappa`` a principal curvature: h is nearly constant along a curve
#: of directions); the hull would need hundreds of points along it. (Grasps whose bracket
#: closes have ``|1 - Q kappa| > 0.06``; 20 um off symmetric about the centre of mass gives
#: ~1e-3.)
FLAT_TOL = 1e-2
#: The valley must run within this (cosine) of orthogonal to the fingers' axis, and is
#: searched from this many directions on each of its two circles.
VALLEY_AXIS_TOL = 0.05
VALLEY_SAMPLES = 16
#: The fingers' axis (difference of the two normals) must be at least this long (normals
#: within 60 degrees of opposite), and the minimiser's cosine to it at most VALLEY_MAX_COS
#: (its circles of directions are then not a point).
OPPOSED = 1.0
VALLEY_MAX_COS = 0.99

COARSE = fibonacci_sphere(COARSE_DIRECTIONS)
COARSE.setflags(write=False)


class Search:
    """Working state of one Q computation: points of W_int, dual points met, verified local
    minima, and the best exact support value with its dual point."""

    def __init__(self, gr):
        self.gr = gr
        self.points, self.duals, self.optima = [], [], []
        self.best_val, self.best_W = np.inf, None
        self.coarse = None

    def offer(self, W, grad=None):
        """Record smoothed dual points W (k, 6): warm starts, upper bounds and, with their
        gradients, points of W_int."""
        self.duals.append(W)
        if grad is not None:
            self.points.append(valid_points(self.gr, grad))
        ex = exact_value(self.gr, W)
        k = int(np.argmin(ex))
        if ex[k] < self.best_val:
            self.best_val, self.best_W = float(ex[k]), W[k]
        return ex

    def local(self, W):
        """Local minima of h on the sphere from dual points W (k, 6), polished.

        Smooths at EPS_COARSE and polishes, together, the best row and the rows in other
        directions within MINIMA_SPAN of it (other minima the lower bound needs); where no
        structure verifies, smooths further (EPS_CLASSIFY) and tries again.
        """
        gr = self.gr
        found = []
        for level, eps in enumerate((EPS_COARSE,) + EPS_CLASSIFY):
            W, _, grad = newton(gr, W, eps, "sphere", free_tol=FINE_DECREMENT if level else SPHERE_DECREMENT,
                                max_iter=FINE_STEPS if level else SPHERE_STEPS, prune=MINIMA_SPAN)
            ex = self.offer(W, grad)
            if self.best_val <= ZERO_FORCE * gr.f_max:
                return
            U = W[:, :3] / np.linalg.norm(W[:, :3], axis=1, keepdims=True)
            # rows near a known minimum or a row picked before (a lower one) are not polished
            near = (U @ np.array([o.W[:3] for o in self.optima]).reshape(-1, 3).T > np.cos(SAME_DIRECTION)).any(axis=1)
            close = U @ U.T > np.cos(SAME_DIRECTION)
            picked = _distinct_lowest(ex, near, close, MINIMA_SPAN)
            found = [c for c in polish(gr, W[picked], eps) if c is not None] if len(picked) else []
            if found:
                break
        if not found:
            return
        known = np.array([o.W[:3] for o in self.optima]).reshape(-1, 3)
        fresh = _fresh_rows(known, np.array([c.W[:3] for c in found]), DISTINCT)
        for cand, new in zip(found, fresh):
            if new:
                self.optima.append(cand)
                self.points.append(cand.point[None])
            if cand.value <= self.best_val * (1 + TIE):
                self.best_val, self.best_W = min(self.best_val, cand.value), cand.W

    def optimum(self):
        """The verified optimum attaining the best value, or None."""
        good = [o for o in self.optima if o.value <= self.best_val * (1 + TIE)]
        return min(good, key=lambda o: o.value) if good else None


def minimise(gr):
    """Global search for min h on the sphere; returns the `Search` state.

    A coarse map (smoothed support solves at COARSE_DIRECTIONS fixed directions,
    COARSE_STEPS Newton steps) ranks the directions; a saddle-free Newton search on the
    sphere starts from the SEARCH_STARTS lowest, and the minima are polished. A coarse
    direction whose exact support value beats the result restarts the search from there.
    The coarse map is kept (``S.coarse``) for the lower bound, which converges it.
    """
    S = Search(gr)
    W0 = np.concatenate([COARSE, COARSE @ gr.lam0.T], axis=1)
    W0, val0, _ = newton(gr, W0, EPS_COARSE, "lam", max_iter=COARSE_STEPS, gtol=FAR_GTOL)
    coarse = S.offer(W0)
    S.local(W0[np.argsort(val0, kind="stable")[:SEARCH_STARTS]])
    k = int(np.argmin(coarse))
    if S.best_val > ZERO_FORCE * gr.f_max and (coarse[k] < S.best_val * (1 - RESTART) or S.optimum() is None):
        S.local(W0[[k]])
    S.coarse = W0
    return S


@kernel
def _distinct_lowest(ex, near, close, span):
    """Rows by rising ``ex`` (stable order) within ``span`` of its minimum, skipping those
    ``near`` a known minimum and those ``close`` to a row taken before: their indices."""
    order = np.argsort(ex, kind="mergesort")
    top = ex.min() * (1.0 + span)
    picked = np.empty(len(ex), dtype=np.int64)
    n = 0
    for k in order:
        if ex[k] > top:
            break
        if near[k]:
            continue
        clash = False
        for j in range(n):
            if close[k, picked[j]]:
                clash = True
                break
        if not clash:
            picked[n] = k
            n += 1
    return picked[:n]


@kernel
def _fresh_rows(known, U, distinct):
    """Which directions of U (j, 3), in order, are new: none of ``known`` (k, 3) nor of
    the new ones before it has a cosine with it within ``distinct`` of 1 (j,) bool."""
    fresh = np.zeros(len(U), dtype=np.bool_)
    for i in range(len(U)):
        new = True
        for k in range(len(known)):
            if known[k, 0] * U[i, 0] + known[k, 1] * U[i, 1] + known[k, 2] * U[i, 2] >= 1.0 - distinct:
                new = False
                break
        for j in range(i):
            if new and fresh[j] and U[j, 0] * U[i, 0] + U[j, 1] * U[i, 1] + U[j, 2] * U[i, 2] >= 1.0 - distinct:
                new = False
        fresh[i] = new
    return fresh


def valley(gr, S, charts):
    """Whether h has a nearly flat valley of directions at a ringed minimum (`Charts.flatness`
    below FLAT_TOL, within LOW_SPAN of the best) of a two-finger grasp, the valley running
    around the fingers' axis ``a`` (its direction orthogonal to ``a``): a near-symmetric
    grasp, whose minimisers nearly form the two circles ``u . a = +-c`` of the symmetric one.
    Then the lowest minima along those circles are found (local searches from VALLEY_SAMPLES
    directions on each, which may lower q) and True is returned; else False, nothing done.
    """
    if gr.m != 2:
        return False
    a = gr.G[0, 0, :3] - gr.G[1, 0, :3]
    if np.linalg.norm(a) < OPPOSED:
        return False
    a = a / np.linalg.norm(a)
    hit = None
    for i, o in enumerate(charts.opts):
        if o.value > S.best_val * (1 + LOW_SPAN):
            continue
        flat, t = charts.flatness(i)
        if flat < FLAT_TOL and abs(t @ a) < VALLEY_AXIS_TOL:
            hit = o
            break
    if hit is None:
        return False
    u = hit.W[:3] / np.linalg.norm(hit.W[:3])
    ca = abs(float(u @ a))
    if ca > VALLEY_MAX_COS:
        return False
    b1 = u - (u @ a) * a
    b1 = b1 / np.linalg.norm(b1)
    b2 = np.cross(a, b1)
    th = 2.0 * np.pi * np.arange(VALLEY_SAMPLES) / VALLEY_SAMPLES
    ring = np.sqrt(1.0 - ca * ca) * (np.cos(th)[:, None] * b1 + np.sin(th)[:, None] * b2)
    dirs = np.concatenate([ca * a + ring, -ca * a + ring])
    duals = np.concatenate(S.duals)
    lam0 = duals[np.argmax(duals[:, :3] @ dirs.T, axis=0), 3:]
    W = np.concatenate([dirs, lam0], axis=1)
    W, _, _ = newton(gr, W, EPS_COARSE, "lam", max_iter=COARSE_STEPS, gtol=FAR_GTOL)
    S.local(W)
    return True
