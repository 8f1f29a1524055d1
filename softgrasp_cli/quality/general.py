"""Grasp quality against gravity of unknown direction, exact for the soft-finger ellipsoid.

Data form: a grasp is ``m`` contacts given as ``points`` (m, 3) float (centres of pressure,
object frame, metres), ``normals`` (m, 3) float (unit pressing directions, finger -> object)
and ``e_n`` (m,) float (torsional-friction parameter of eq. 6, metres), with the scalars
``mu``, ``f_max`` (newtons) and the centre of mass ``center`` (3,) float. Moments are taken
about ``center``. Only touching fingers are passed; "no contact" is the caller's business.

Mathematics (DESIGN.md, Conventions). Finger ``i`` applies ``f = f_n n + f_t`` and a torsion
``tau`` about ``n`` with ``|f_t|^2 + tau^2 / e_n^2 <= mu^2 f_n^2`` and ``0 <= f_n <= f_max``
(``gws="linf"``; ``gws="l1"``: ``sum f_n <= f_max``). Its wrench about ``c`` is
``(f, (p - c) x f + tau n)``. ``W_int`` is the set of net forces of zero net moment, and
``Q = min_{|u|=1} h(u)``, ``h`` the support function of ``W_int``. For a dual direction
``(u, lam)`` finger ``i`` sees ``v = u + lam x (p - c)``, ``c_n = v.n``, ``c_t`` the part of
``v`` in the pad plane and ``c_tau = lam.n``; its support value is
``f_max * max(0, g)`` with ``g = c_n + mu * sqrt(|c_t|^2 + e_n^2 c_tau^2)``, and
``h(u) = min_lam H(u, lam)``, ``H`` the sum (linf) or the maximum (l1) of those values.

Two contacts go first to `softgrasp_cli.twofinger` (the radial function in closed form and
a certified triangulation of the sphere, several times faster); the method below takes
three or more fingers and the two-finger grasps that module leaves (a point contact, or an
optimum that does not verify).

Method (why: DESIGN.md asks for the exact ellipsoid, 1e-6, determinism and speed; the
force space is only 3-D and each inner problem has 3 unknowns, but the minimum over the
sphere is non-convex and the support function has kinks, so a smooth search finds the
basin and the exact optimum is reached by solving its non-smooth optimality conditions;
at these sizes numpy calls, not arithmetic, are the cost, so every stage is one batched
computation over all its candidates, whatever their structures):

1. search: a smoothed dual ``H_eps`` (softplus / log-sum-exp for ``max(0, .)``,
   ``sqrt(|z|^2 + eps^2)`` for the norm) is minimised over ``lam`` at 32 fixed directions
   (the coarse map, started from a least-squares ``lam`` and converged), then over
   ``(u, lam)`` with ``|u| = 1`` by saddle-free trust-region Newton steps from the coarse
   map's best local minima;
2. polish: the smoothed minimisers tell which fingers are at ``f_max``, in between or idle,
   and which slide (force on the cone) or stick (inside it); the exact optimality conditions
   for that structure are a square system in a fixed layout (unknowns a structure fixes are
   held by identity rows), so candidates of different structures are solved together by
   Newton's method to rounding and checked (force bounds, dual signs), a finger in the
   wrong state being moved and the system solved again. ``q`` is the exact value
   ``H(u, lam)`` there: a support value of ``W_int``, hence also ``q_upper``;
3. bound: every point used for the lower bound is a set of finger forces inside the friction
   sets with zero net moment (to rounding), so its net force lies in ``W_int``. Around each
   verified local minimum (within MINIMA_SPAN of the best: thin directions of ``W_int``),
   rings of points on the boundary piece of its structure, from a second-order expansion of
   the exact conditions in the two tangent coordinates of the net force (no solve per
   point); the finger forces read off it are moved to zero net moment along their cones
   (`_project`, least-norm steps). The far field: the converged coarse map's smoothed
   maximisers, projected the same way. ``q_lower`` is the inradius about 0 of their convex
   hull; where it falls short, points above the facets too close (near a minimum: from its
   exact conditions; elsewhere: smoothed support points, and a local search where they come low,
   which also finds minima the search missed and lowers ``q`` when it does). Where the
   minimisers form a curve (symmetric grasps: a circle of directions) the hull closes
   slowly; the work is capped and ``reason`` says so.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import linprog
from scipy.spatial import ConvexHull, QhullError
from scipy.special import expit

from . import twofinger
from .twofinger import radial
from ..frames import tangent_basis as _tangent_basis

__all__ = ["Quality", "grasp_quality", "max_weight", "linearised_quality", "ferrari_canny"]

#: Unit vectors (normals, pad axes, directions) may be off unit length by this much; they
#: are then normalised. Six printed digits in an input file pass, anything worse is a mistake.
UNIT_TOL = 1e-6
#: Relative distance (to the grasp's size) under which contact points count as collinear.
COLLINEAR_TOL = 1e-9
#: Smoothing of the coarse map and of the first search on the sphere (dimensionless, g is O(1)).
EPS_COARSE = 1e-2
#: Newton steps of the coarse map (at most; it is converged to FAR_GTOL) before the search on
#: the sphere starts from its best local minima (at most SEARCH_STARTS of them).
COARSE_STEPS = 12
SEARCH_STARTS = 6
#: Newton steps of the first search on the sphere before the minima are polished.
SPHERE_STEPS = 10
#: Smoothing levels at which the exact structure is read off, tried in turn.
EPS_CLASSIFY = (1e-3, 1e-4, 1e-5, 1e-6)
#: A finger whose |g| (or |z|) is below this many eps is read as "in between" (or "sticking")
#: (f_n / f_max between 1e-3 and 1 - 1e-3); wrong guesses are corrected by `_polish`.
BAND = 7.0
#: Net-moment residual, relative to f_max, below which a smoothed maximiser counts as a point
#: of W_int (rounding level; the residual of a converged Newton solve is ~1e-15).
MOMENT_TOL = 1e-11
#: Upper bounds below this fraction of f_max are reported as exactly zero.
ZERO_TOL = 1e-12
#: Radii (relative to Q; the first is replaced by 2 sqrt(tol)) of the rings of CHART_PER_RING
#: boundary points put around each minimum for the lower bound.
CHART_RADII = (0.002, 0.006, 0.03, 0.1, 0.25, 0.5, 0.8)
CHART_PER_RING = 8
#: Local minima within this fraction of the best are polished by the search and, when
#: verified, get rings for the lower bound (at most CHART_MAX of them): W_int is often a
#: thin slab with a second minimum opposite, or has several thin directions.
MINIMA_SPAN = 0.4
CHART_MAX = 8
#: Facets whose normal is within this angle (rad) of a minimiser's get a boundary point of
#: its structure above their centroid; the others a support point.
NEAR_ANGLE = 0.45
#: Cap on the refinement rounds of the lower bound, and facets refined per round.
MAX_BRACKET_ROUNDS = 4
BAD_FACETS = 24
#: A verified minimum within LOW_SPAN of the best whose boundary piece is curved, in some
#: tangent direction, to within this fraction of the ball of radius Q (``|1 - Q kappa| <
#: FLAT_TOL``, ``kappa`` a principal curvature: h is nearly constant along a curve of
#: directions, as for a near-symmetric grasp) leaves the lower bound unrefined: the hull
#: would need hundreds of points along that valley. (Grasps whose bracket closes have
#: ``|1 - Q kappa| > 0.06``; 20 um off symmetric about the centre of mass gives ~1e-3.)
FLAT_TOL = 1e-2
#: The valley must run within this (cosine) of orthogonal to the fingers' axis, and is
#: searched from this many directions on each of its two circles.
VALLEY_AXIS_TOL = 0.05
VALLEY_SAMPLES = 16
#: Smoothing levels and Newton steps (each) of the support solves of the refinement.
SUPPORT_LEVELS = (1e-2, 1e-3, 1e-4)
SUPPORT_STEPS = 12
#: A support value of the refinement within this fraction of the best starts a local search
#: even near a known minimum (two minima can share a basin of the coarse map).
LOW_SPAN = 0.02
#: Two-finger grasps close their bracket (`twofinger`) to at most this relative width, also
#: when ``tol`` asks for less: there q alone costs as much as the bracket.
PAIR_TOL = 1e-6
#: Net moment (relative to f_max) to which the coarse map is converged for the far-field
#: points of the lower bound (`_project` then removes the rest).
FAR_GTOL = 1e-6

_ALPHAS = np.array([1.0])

_solve = np.linalg.solve
_EYE3 = np.eye(3)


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
        None otherwise.
    """

    q: float
    q_lower: float
    q_upper: float
    worst_gravity: np.ndarray
    reason: str | None


# ----------------------------------------------------------------------------- validation


def _as_array(value, shape, name):
    arr = np.asarray(value, dtype=np.float64)
    ok = arr.ndim == len(shape) and all(s is None or s == a for s, a in zip(shape, arr.shape))
    if not ok:
        want = "(" + ", ".join("m" if s is None else str(s) for s in shape) + ("," if len(shape) == 1 else "") + ")"
        raise ValueError(f"Expected {name} with shape {want}, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"Expected finite {name}, got {arr!r}")
    return arr


def _unit_rows(arr, name):
    norms = np.linalg.norm(arr, axis=-1)
    bad = np.abs(norms - 1.0) > UNIT_TOL
    if np.any(bad):
        k = int(np.argmax(bad))
        raise ValueError(f"Expected unit {name} (length within {UNIT_TOL} of 1), got length {norms.flat[k]!r} at row {k}")
    return arr / norms[..., None]


def _positive(value, name):
    v = float(value)
    if not (np.isfinite(v) and v > 0.0):
        raise ValueError(f"Expected {name} > 0 and finite, got {value!r}")
    return v


def _check_gws(gws, allowed=("linf", "l1")):
    if gws not in allowed:
        raise ValueError(f"Expected gws in {allowed}, got {gws!r}")
    return gws == "l1"


def _check_grasp(points, normals, e_n, center, t1=None):
    points = _as_array(points, (None, 3), "points")
    m = len(points)
    normals = _unit_rows(_as_array(normals, (m, 3), "normals"), "normals")
    e_n = _as_array(e_n, (m,), "e_n")
    if np.any(e_n < 0):
        raise ValueError(f"Expected e_n >= 0, got {e_n!r}")
    center = _as_array(center, (3,), "center")
    if t1 is None:
        return points, normals, e_n, center
    t1 = _as_array(t1, (m, 3), "t1")
    t1 = t1 - (t1 * normals).sum(1, keepdims=True) * normals
    nt = np.linalg.norm(t1, axis=1)
    if np.any(nt < 1e-6):
        raise ValueError(f"Expected t1 not parallel to the normals, got {t1!r}")
    return points, normals, e_n, center, t1 / nt[:, None]


def _default_t1(normals):
    """Pad axis t1: the world axis least aligned with n (lowest index on ties), made orthogonal."""
    idx = np.argmin(np.abs(normals), axis=1)
    axis = np.eye(3)[idx]
    t1 = axis - (axis * normals).sum(1, keepdims=True) * normals
    return t1 / np.linalg.norm(t1, axis=1, keepdims=True)


def _degenerate_reason(points, e_n):
    m = len(points)
    if m == 0:
        return "no fingers"
    if m == 1:
        return "one finger"
    if np.all(e_n == 0.0):
        d = points - points[0]
        size = max(float(np.max(np.linalg.norm(d, axis=1))), 1e-300)
        k = int(np.argmax(np.linalg.norm(d, axis=1)))
        axis = d[k] / size
        off = np.linalg.norm(np.cross(d, axis), axis=1)
        if np.all(off <= COLLINEAR_TOL * size) or size <= 1e-300:
            return "point contacts on one line (all e_n = 0): no resistance to moments about it"
    return None


# ------------------------------------------------------------------------ the dual function

#: Finger states at an exact optimum: idle (f_n = 0), at its bound (linf f_n = f_max) and
#: free (linf 0 < f_n < f_max with g = 0; l1 attaining the common maximum g = t).
_N, _P, _F = 0, 1, 2


@dataclass(frozen=True, slots=True)
class _Grasp:
    """Per-grasp constant arrays of the dual function (internal).

    ``G[i]`` (4, 6) maps a dual direction ``(u, lam / length)`` to finger ``i``'s
    ``(c_n, c_t1, c_t2, e_n c_tau)``; its transpose maps ``(f_n, f_t1, f_t2, tau / e_n)`` to
    the wrench ``(f, ((p - c) x f + tau n) / length)``. The ``T`` tables hold the products
    ``G[i, a] G[i, b]^T`` so that a sum of per-finger quadratic forms is one matrix product.
    """

    G: np.ndarray  # (m, 4, 6)
    Gt: np.ndarray  # (6, 4m)
    Gf: np.ndarray  # (4m, 6)
    G0: np.ndarray  # (m, 6)
    Gz: np.ndarray  # (m, 3, 6)
    T_full: np.ndarray  # (16m, 36)
    T_ll: np.ndarray  # (16m, 9): the lam block only
    T_z: np.ndarray  # (9m, 36): the friction rows only
    pin_w: np.ndarray  # (m, 3) bool: friction components that do not exist (e_n = 0 torsion)
    lam0: np.ndarray  # (3, 3): a first lam for u, lam0 @ u, least squares over the rows of G
    m: int
    mu: float
    f_max: float
    l1: bool
    length: float


def _make_grasp(points, normals, t1, e_n, center, mu, f_max, l1):
    r = points - center
    length = max(float(np.max(np.linalg.norm(r, axis=1))), float(np.max(e_n)), 1e-300)
    rt = r / length
    et = e_n / length
    t2 = np.cross(normals, t1)
    m = len(points)
    G = np.zeros((m, 4, 6))
    for row, t in enumerate((normals, t1, t2)):
        G[:, row, :3] = t
        G[:, row, 3:] = np.cross(rt, t)
    G[:, 3, 3:] = et[:, None] * normals
    Gz = G[:, 1:, :]
    pin_w = np.zeros((m, 3), dtype=bool)
    pin_w[:, 2] = e_n == 0
    Gr = G.reshape(-1, 6)
    A = Gr[:, 3:].T @ Gr[:, 3:]
    lam0 = -np.linalg.solve(A + (1e-12 * np.trace(A) + 1e-300) * np.eye(3), Gr[:, 3:].T @ Gr[:, :3])
    return _Grasp(
        G=G,
        Gt=np.ascontiguousarray(G.reshape(-1, 6).T),
        Gf=np.ascontiguousarray(G.reshape(-1, 6)),
        G0=np.ascontiguousarray(G[:, 0, :]),
        Gz=np.ascontiguousarray(Gz),
        T_full=np.einsum("mai,mbj->mabij", G, G).reshape(16 * m, 36),
        T_ll=np.einsum("mai,mbj->mabij", G[..., 3:], G[..., 3:]).reshape(16 * m, 9),
        T_z=np.einsum("mai,mbj->mabij", Gz, Gz).reshape(9 * m, 36),
        pin_w=pin_w,
        lam0=lam0,
        m=m,
        mu=mu,
        f_max=f_max,
        l1=l1,
        length=length,
    )


def _exact_value(gr, W):
    """H(W) exactly, W (K, 6) dual directions -> (K,) newtons."""
    C = (W @ gr.Gt).reshape(len(W), gr.m, 4)
    z = C[..., 1:]
    g = C[..., 0] + gr.mu * np.sqrt((z * z).sum(2))
    if gr.l1:
        return gr.f_max * np.maximum(0.0, g.max(axis=1))
    return gr.f_max * np.maximum(0.0, g).sum(axis=1)


def _smooth(gr, W, eps, hess=None):
    """H_eps (K,), its gradient (K, 6) and, with ``hess`` "full" or "ll", its Hessian
    (K, 6, 6) or its lam block (K, 3, 3).

    The gradient is a net wrench of finger forces strictly inside the friction sets (forces
    ``f_max * theta`` along ``(1, mu z / s)``), so where its moment part vanishes its force
    part is a point of ``W_int``. Per finger the Hessian is ``G^T M G`` with ``M`` (4, 4)
    ``a j j^T + b (P - zh zh^T)``, ``j = (1, mu zh)``, ``zh = z / s``; the sum over fingers is
    one product with the table ``T``.
    """
    K, m, mu = len(W), gr.m, gr.mu
    C = (W @ gr.Gt).reshape(K, m, 4)
    z = C[..., 1:]
    s = np.sqrt((z * z).sum(2) + eps * eps)
    g = C[..., 0] + mu * s
    if gr.l1:
        top = np.maximum(g.max(axis=1), 0.0)
        ex = np.exp((g - top[:, None]) / eps)
        den = np.exp(-top / eps) + ex.sum(axis=1)
        val = gr.f_max * (top + eps * np.log(den))
        th = ex / den[:, None]
    else:
        x = g / eps
        val = gr.f_max * eps * np.logaddexp(0.0, x).sum(axis=1)
        th = expit(x)
    ms = mu / s
    y = np.empty((K, m, 4))
    y[..., 0] = th
    y[..., 1:] = (th * ms)[..., None] * z
    grad = gr.f_max * (y.reshape(K, 4 * m) @ gr.Gf)
    if hess is None:
        return val, grad, None
    a = th / eps if gr.l1 else th * (1.0 - th) / eps
    b = th * ms
    j = np.empty((K, m, 4))
    j[..., 0] = 1.0
    j[..., 1:] = ms[..., None] * z
    zh = z / s[..., None]
    M = a[..., None, None] * (j[..., :, None] * j[..., None, :])
    M[..., 1:, 1:] += b[..., None, None] * (_EYE3 - zh[..., :, None] * zh[..., None, :])
    if hess == "ll":
        H = (M.reshape(K, 16 * m) @ gr.T_ll).reshape(K, 3, 3)
        if gr.l1:
            gl = grad[:, 3:] / gr.f_max
            H -= gl[:, :, None] * gl[:, None, :] / eps
    else:
        H = (M.reshape(K, 16 * m) @ gr.T_full).reshape(K, 6, 6)
        if gr.l1:
            gg = grad / gr.f_max
            H -= gg[:, :, None] * gg[:, None, :] / eps
    return val, grad, gr.f_max * H


def _newton_smooth(gr, W, eps, mode, fixed=None, tol=1e-15, gtol=1e-13, max_iter=40, prune=None, free=None, free_tol=None):
    """Minimise H_eps by damped Newton steps, batched over rows of W (K, 6).

    mode ``"lam"``: over lam, u fixed; ``"radial"``: over (u, lam) with ``u . a = 1``,
    ``a = fixed`` (K, 3); ``"sphere"``: over (u, lam) with ``|u| = 1``. On the sphere the
    curvature in u, reduced over lam (a 2 x 2 Schur complement), has its eigenvalues replaced
    by their absolute values (saddle-free Newton); rows where ``free`` (K,) is False keep
    their u. A row with u fixed stops when its lam-gradient (the net moment) is below
    ``gtol * f_max``, a free row when its Newton decrement is below ``tol * f_max``
    (``free_tol`` if given); a row without an acceptable step stops too. With ``prune``,
    after eight steps a free row stops when its value less its decrement exceeds the best
    free row's value by that fraction (it is heading for a worse minimum). Steps are capped
    by a per-row trust length; the step is evaluated with its derivatives (they serve the
    next step when it is accepted, Armijo) and a rejected step only shrinks the trust
    length (the retry needs no evaluation of its own). All rows are evaluated at every
    step (numpy calls, not arithmetic, are the cost at these sizes); stopped rows keep
    their point.

    Returns
    -------
    W : (K, 6) float
        Final dual points.
    val : (K,) float
        H_eps there.
    grad : (K, 6) float
        Its gradient: net force and moment of finger forces inside the friction sets.
    """
    W = W.copy()
    K = len(W)
    moves = mode != "lam"
    sphere = mode == "sphere"
    hess = "full" if moves else "ll"
    free = np.full(K, moves) if free is None else np.asarray(free, dtype=bool)
    row_tol = np.where(free, tol if free_tol is None else free_tol, tol) * gr.f_max
    delta = np.full(K, 1.0)
    active = np.ones(K, dtype=bool)
    freef = free.astype(float)
    all_free, no_free = bool(free.all()), not free.any()
    B = None
    if moves and not sphere:
        B = _tangent_basis(fixed) * freef[:, None, None]
    val, grad, H = _smooth(gr, W, eps, hess)
    for it in range(max_iter):
        gl = grad[:, 3:]
        Hll = H[:, 3:, 3:] if moves else H
        Hll = Hll + (1e-13 * (Hll[:, 0, 0] + Hll[:, 1, 1] + Hll[:, 2, 2]) + 1e-300)[:, None, None] * _EYE3
        if moves:
            if sphere:
                B = _tangent_basis(W[:, :3]) * freef[:, None, None]
            Bt = np.swapaxes(B, 1, 2)
            gx = (Bt @ grad[:, :3, None])[..., 0]
            Hxx = Bt @ H[:, :3, :3] @ B
            if sphere:
                hu = (grad[:, :3] * W[:, :3]).sum(1) * freef
                Hxx[:, 0, 0] -= hu
                Hxx[:, 1, 1] -= hu
            Hxl = Bt @ H[:, :3, 3:]
            rhs = np.empty((K, 3, 3))
            rhs[:, :, 0] = gl
            rhs[:, :, 1:] = np.swapaxes(Hxl, 1, 2)
            Y = _solve(Hll, rhs)
            dx = -_abs_inverse_2x2(Hxx - Hxl @ Y[:, :, 1:], gx - (Hxl @ Y[:, :, :1])[..., 0])
            dl = -(Y[:, :, 0] + (Y[:, :, 1:] @ dx[..., None])[..., 0])
            dec = -(gx * dx).sum(1) - (gl * dl).sum(1)
            d = np.concatenate([dx, dl], axis=1)
        else:
            d = -_solve(Hll, gl[..., None])[..., 0]
            dec = -(gl * d).sum(1)
        nd = np.sqrt((d * d).sum(1))
        scale = np.minimum(1.0, delta / np.maximum(nd, 1e-300))
        d *= scale[:, None]
        dec *= scale
        if all_free:
            going = active & (dec > row_tol)
        elif no_free:
            going = active & (np.abs(gl).max(axis=1) > gtol * gr.f_max)
        else:
            going = active & np.where(free, dec > row_tol, np.abs(gl).max(axis=1) > gtol * gr.f_max)
        if prune is not None and it >= 8:
            fa = free & active
            if fa.any():
                # a free row whose Newton model cannot come near the best row's value is
                # converging to a worse local minimum
                going &= ~fa | (val - dec <= val[fa].min() * (1.0 + prune))
        if it == max_iter - 1 or not going.any():
            break
        trial = _retract1(W, d, B, mode)
        vt, gt, Ht = _smooth(gr, trial, eps, hess)
        ok = going & ((vt <= val - 0.1 * dec) | ((dec <= 1e-9 * np.abs(val)) & (vt <= val * (1 + 1e-12))))
        # trust region: a rejected step shrinks the row's trust length (its point and
        # derivatives are kept, so the retry costs no evaluation of its own)
        m2 = ok[:, None]
        W = np.where(m2, trial, W)
        val = np.where(ok, vt, val)
        grad = np.where(m2, gt, grad)
        H = np.where(m2[:, :, None], Ht, H)
        sd = nd * scale
        delta = np.where(ok, np.minimum(np.maximum(4.0 * delta, 4.0 * sd), 1e3), np.where(going, 0.25 * sd, delta))
        active = going & (ok | (delta > 1e-9))
    return W, val, grad


def _abs_inverse_2x2(S, r):
    """|S|^-1 r for symmetric (K, 2, 2) S: eigenvalues replaced by max(|l|, floor)."""
    a, b, c = S[:, 0, 0], S[:, 0, 1], S[:, 1, 1]
    m = 0.5 * (a + c)
    rad = np.hypot(0.5 * (a - c), b)
    phi = 0.5 * np.arctan2(2.0 * b, a - c)
    cs, sn = np.cos(phi), np.sin(phi)
    floor = 1e-12 * (np.abs(m) + rad) + 1e-300
    l1 = np.maximum(np.abs(m + rad), floor)
    l2 = np.maximum(np.abs(m - rad), floor)
    p1 = (cs * r[:, 0] + sn * r[:, 1]) / l1
    p2 = (-sn * r[:, 0] + cs * r[:, 1]) / l2
    return np.stack([cs * p1 - sn * p2, sn * p1 + cs * p2], axis=1)


def _retract1(W, d, B, mode):
    """`_retract` for the single step length 1: trial points (K, 6)."""
    if mode == "lam":
        out = W.copy()
        out[:, 3:] += d
        return out
    u = W[:, :3] + (B @ d[:, :2, None])[..., 0]
    if mode == "sphere":
        u = u / np.sqrt((u * u).sum(1))[:, None]
    out = np.empty_like(W)
    out[:, :3] = u
    out[:, 3:] = W[:, 3:] + d[:, 2:]
    return out


def _retract(W, d, B, mode, alphas):
    """Trial points (K, len(alphas), 6) along the steps d (on the sphere for mode "sphere")."""
    steps = alphas[None, :, None] * d[:, None, :]
    if mode == "lam":
        out = np.repeat(W[:, None, :], len(alphas), axis=1)
        out[:, :, 3:] += steps
        return out
    u = W[:, None, :3] + (B[:, None] @ steps[..., :2, None])[..., 0]
    if mode == "sphere":
        u = u / np.sqrt((u * u).sum(2))[..., None]
    return np.concatenate([u, W[:, None, 3:] + steps[..., 2:]], axis=2)


# -------------------------------------------------------------- exact optimality conditions
#
# The unknowns of the exact conditions, one row per candidate, in a fixed layout so that rows
# of different structures are solved together:
#     X = (u (3), lam (3), kappa, t, phi (m), w (m, 3)),
# ``kappa`` the length of the net force along u (mode "sphere") or along a ("radial"),
# ``t`` the common g of the free fingers (l1; 0 for linf), ``phi_i`` the normal force (linf)
# or its share theta_i = f_n / f_max (l1), ``w_i`` the friction vector of a sticking finger.
# A structure is ``kind`` (K, m) in {_N, _P, _F} and ``stick`` (K, m) bool (the finger's force
# is strictly inside its friction set, rather than on the cone). Unknowns that a structure
# fixes (phi of an idle or bound finger, w of a sliding one) are held at their values by
# identity rows, so the system stays square: per finger one condition for phi (g = t for a
# sliding free finger, c_n = t for a sticking one) and one per component of w (z = 0), plus
# the net wrench (6), the normalisation of u and, for l1, sum theta = 1 (else t = 0).


def _layout(m):
    return 8 + 4 * m


def _masks(gr, kind, stick):
    """(sticking (K, m), phi held (K, m), w held (K, m, 3))."""
    stk = stick & (kind != _N)
    return stk, kind != _F, ~stk[..., None] | gr.pin_w[None]


def _hold(gr, kind, stick, X, kappa=None):
    """Set the held unknowns of X (K, n) to their values, in place."""
    m = gr.m
    stk, pin_phi, pin_w = _masks(gr, kind, stick)
    phi_c = np.where(kind == _P, gr.f_max, 0.0)
    X[:, 8 : 8 + m] = np.where(pin_phi, phi_c, X[:, 8 : 8 + m])
    X[:, 8 + m :] = np.where(pin_w.reshape(len(X), 3 * m), 0.0, X[:, 8 + m :])
    if not gr.l1:
        X[:, 7] = 0.0
    if kappa is not None:
        X[:, 6] = kappa
    return X


def _kkt(gr, kind, stick, mode, X, fixed):
    """Residuals (K, n) and Jacobians (K, n, n) of the exact conditions, per-row structures.

    ``mode`` "sphere": net force ``kappa u``, ``|u| = 1``; "radial": net force ``kappa a``,
    ``u . a = 1``, ``a = fixed`` (K, 3); "chart": ``|u| = 1`` and the net force's
    coordinates along ``fixed = (e1, e2, zeta)`` ((K, 3), (K, 3), (K, 2)) prescribed
    (kappa held). Net moment 0 in every mode. Also returns the net wrench (K, 6) of the
    finger forces and their normal forces (K, m).
    """
    K, n = X.shape
    m, mu, f_max, l1 = gr.m, gr.mu, gr.f_max, gr.l1
    sig = f_max if l1 else 1.0
    stk, pin_phi, pin_w = _masks(gr, kind, stick)
    sl = ~stk
    u = X[:, :3]
    phi = X[:, 8 : 8 + m]
    w = X[:, 8 + m :].reshape(K, m, 3)
    C = (X[:, :6] @ gr.Gt).reshape(K, m, 4)
    z = C[..., 1:]
    nz = np.sqrt((z * z).sum(2))
    nzs = np.maximum(nz, 1e-300)
    zh = z / nzs[..., None]
    fn = sig * phi
    y = np.empty((K, m, 4))
    y[..., 0] = fn
    y[..., 1:] = np.where(sl[..., None], (mu * fn)[..., None] * zh, w)
    wr = y.reshape(K, 4 * m) @ gr.Gf
    coef = np.where(sl, mu * fn / nzs, 0.0)
    Mz = coef[..., None, None] * (_EYE3 - zh[..., :, None] * zh[..., None, :])
    musl = mu * sl
    Jg = gr.G0[None] + ((musl[..., None] * zh)[..., None, :] @ gr.Gz[None])[:, :, 0, :]  # (K, m, 6)
    R = np.zeros((K, n))
    J = np.zeros((K, n, n))
    R[:, :6] = wr
    J[:, :6, :6] = (Mz.reshape(K, 9 * m) @ gr.T_z).reshape(K, 6, 6)
    J[:, :6, 8 : 8 + m] = sig * np.swapaxes(Jg, 1, 2)
    J[:, :6, 8 + m :] = np.swapaxes((stk[..., None, None] * gr.Gz[None]).reshape(K, 3 * m, 6), 1, 2)
    # per finger: the phi condition, then the z = 0 conditions
    ia = np.arange(8, 8 + m)
    R[:, 8 : 8 + m] = np.where(pin_phi, phi - np.where(kind == _P, f_max, 0.0), C[..., 0] + musl * nz - X[:, 7:8])
    J[:, 8 : 8 + m, :6] = np.where(pin_phi[..., None], 0.0, Jg)
    J[:, ia, ia] = pin_phi
    J[:, 8 : 8 + m, 7] = np.where(pin_phi, 0.0, -1.0)
    pwf = pin_w.reshape(K, 3 * m)
    ib = np.arange(8 + m, n)
    R[:, 8 + m :] = np.where(pwf, X[:, 8 + m :], z.reshape(K, 3 * m))
    J[:, 8 + m :, :6] = np.where(pwf[..., None], 0.0, gr.Gz.reshape(1, 3 * m, 6))
    J[:, ib, ib] = pwf
    if l1:
        R[:, 7] = np.where(kind == _F, phi, 0.0).sum(1) - 1.0
        J[:, 7, 8 : 8 + m] = kind == _F
    else:
        R[:, 7] = X[:, 7]
        J[:, 7, 7] = 1.0
    if mode == "sphere":
        kap = X[:, 6]
        R[:, :3] -= kap[:, None] * u
        J[:, :3, :3] -= kap[:, None, None] * _EYE3
        J[:, :3, 6] = -u
        R[:, 6] = (u * u).sum(1) - 1.0
        J[:, 6, :3] = 2.0 * u
    elif mode == "radial":
        R[:, :3] -= X[:, 6:7] * fixed
        J[:, :3, 6] = -fixed
        R[:, 6] = (u * fixed).sum(1) - 1.0
        J[:, 6, :3] = fixed
    else:  # chart: the 3 force rows become |u| = 1 and two prescribed coordinates
        e1, e2, zeta = fixed
        JF = J[:, :3, :].copy()
        F = wr[:, :3]
        R[:, 0] = (u * u).sum(1) - 1.0
        R[:, 1] = (F * e1).sum(1) - zeta[:, 0]
        R[:, 2] = (F * e2).sum(1) - zeta[:, 1]
        J[:, 0, :] = 0.0
        J[:, 0, :3] = 2.0 * u
        J[:, 1, :] = (e1[:, :, None] * JF).sum(1)
        J[:, 2, :] = (e2[:, :, None] * JF).sum(1)
        J[:, 6, 6] = 1.0
    return R, J, wr, fn


def _solve_rows(J, R):
    """Newton steps J^-1 R for a stack (K, n, n); singular or ill-posed rows get the
    minimum-norm least-squares step (regularised normal equations, batched)."""
    with np.errstate(all="ignore"):
        try:
            d = _solve(J, R[..., None])[..., 0]
            if np.all(np.isfinite(d)) and np.all(np.abs(d) < 1e8):
                return d
        except np.linalg.LinAlgError:
            pass
        Jt = np.swapaxes(J, 1, 2)
        N = Jt @ J
        reg = 1e-14 * np.maximum(np.trace(N, axis1=1, axis2=2), 1e-300)
        d = np.linalg.solve(N + reg[:, None, None] * np.eye(J.shape[1]), (Jt @ R[..., None]))[..., 0]
    return np.where(np.isfinite(d), d, 0.0)


def _newton_exact(gr, kind, stick, mode, X, fixed, max_iter=8):
    """Newton's method on the exact conditions, batched over rows of any structures.

    Returns X, the residual norms (K,) relative to f_max, the net wrenches (K, 6), the normal
    forces (K, m) and the last Jacobians (K, n, n).
    """
    X = _hold(gr, kind, stick, X.copy())
    going = np.ones(len(X), dtype=bool)
    for it in range(max_iter + 1):
        R, J, wr, fn = _kkt(gr, kind, stick, mode, X, fixed)
        r = np.abs(R).max(axis=1) / gr.f_max
        res = np.where(np.isfinite(r), r, np.inf)
        going &= r >= 1e-14
        if it >= 4:  # quadratic convergence shows by now; rows still far off will not verify
            going &= r < 1e-4
        if it == max_iter or not going.any():
            break
        g = np.flatnonzero(going)
        X[g] -= _solve_rows(J[g], R[g])
        X[g] = _hold(gr, kind[g], stick[g], X[g])
    return X, res, wr, fn, J


def _classify(gr, W, eps):
    """Finger states read off smoothed optima W (K, 6): kind, stick (K, m), f_n (K, m), w (K, m, 3)."""
    K = len(W)
    C = (W @ gr.Gt).reshape(K, gr.m, 4)
    cn, z = C[..., 0], C[..., 1:]
    nzr = np.sqrt((z * z).sum(2))
    s = np.sqrt(nzr**2 + eps * eps)
    g = cn + gr.mu * s
    stick = nzr < BAND * eps
    if gr.l1:
        gmax = g.max(axis=1, keepdims=True)
        top = np.maximum(gmax, 0.0)
        ex = np.exp((g - top) / eps)
        th = ex / (np.exp(-top / eps) + ex.sum(axis=1, keepdims=True))
        kind = np.where(g > gmax - BAND * eps, _F, _N)
    else:
        th = expit(g / eps)
        kind = np.where(np.abs(g) < BAND * eps, _F, np.where(g > 0, _P, _N))
    fn = gr.f_max * th
    return kind, stick, fn, (gr.mu * fn / s)[..., None] * z


def _unknowns(gr, kind, stick, head, t, fn, w):
    """X (K, n) from the dual part ``head`` (K, 7) = (u, lam, kappa), t (K,), normal forces
    and friction vectors of the fingers."""
    K, m = len(head), gr.m
    X = np.zeros((K, _layout(m)))
    X[:, :7] = head
    X[:, 7] = t if gr.l1 else 0.0
    X[:, 8 : 8 + m] = fn / gr.f_max if gr.l1 else fn
    X[:, 8 + m :] = w.reshape(K, 3 * m)
    return _hold(gr, kind, stick, X)


def _finger_forces(gr, kind, stick, X, fns):
    """Per finger at exact solutions: g (K, m) and the friction vectors w (K, m, 3)."""
    K, m = len(X), gr.m
    C = (X[:, :6] @ gr.Gt).reshape(K, m, 4)
    z = C[..., 1:]
    nz = np.sqrt((z * z).sum(2))
    g = C[..., 0] + gr.mu * nz
    stk = stick & (kind != _N)
    slide_w = (gr.mu * fns / np.maximum(nz, 1e-300))[..., None] * z
    w = np.where(stk[..., None], X[:, 8 + m :].reshape(K, m, 3), np.where((nz > 0)[..., None], slide_w, 0.0))
    return g, w


def _changes(gr, kind, stick, X, fns, tol=1e-9, primal_only=False):
    """The first structure change each exact solution asks for.

    Primal ones first (a force outside its finger's set), then, unless ``primal_only``, dual
    ones (a sign of g disagreeing with the finger's state), fingers in order. Returns
    ``(finger, new_kind, new_stick)`` (K,) arrays; ``finger`` is -1 where the solution is
    optimal (no change) and -2 where none can help (l1 with t < 0).
    """
    K, m, f_max = len(X), gr.m, gr.f_max
    g, w = _finger_forces(gr, kind, stick, X, fns)
    stk = stick & (kind != _N)
    fric = stk & (np.sqrt((w * w).sum(2)) > gr.mu * np.maximum(fns, 0.0) * (1 + tol) + tol * f_max)
    low = (kind == _F) & (fns < -tol * f_max)
    high = (kind == _F) & (fns > f_max * (1 + tol)) & (not gr.l1)
    pr = np.stack([fric, low | high], axis=2).reshape(K, 2 * m)
    has_pr = pr.any(axis=1)
    kp = np.argmax(pr, axis=1)
    ip = kp // 2
    rows = np.arange(K)
    pk = np.where(kp % 2 == 0, kind[rows, ip], np.where(low[rows, ip], _N, _P))
    ps = np.where(kp % 2 == 0, False, stick[rows, ip])
    finger = np.where(has_pr, ip, -1)
    new_kind, new_stick = pk, ps
    if not primal_only:
        if gr.l1:
            t = X[:, 7]
            dual = (kind == _N) & (g > t[:, None] + tol)
        else:
            dual = ((kind == _P) & (g < -tol)) | ((kind == _N) & (g > tol))
        has_d = dual.any(axis=1) & ~has_pr
        idl = np.argmax(dual, axis=1)
        finger = np.where(has_d, idl, finger)
        new_kind = np.where(has_d, _F, new_kind)
        new_stick = np.where(has_d, stick[rows, idl], new_stick)
        if gr.l1:
            finger = np.where((finger == -1) & (X[:, 7] < -tol), -2, finger)
    return finger, new_kind, new_stick


def _primal_feasible(gr, kind, stick, X, fns, tol=1e-9):
    """Rows (K,) whose finger forces lie in the friction sets (sliding ones do by construction)."""
    m, f_max = gr.m, gr.f_max
    live = kind != _N
    ok = ~live | ((fns >= -tol * f_max) & (fns <= f_max * (1 + tol)))
    stk = stick & live
    w = X[:, 8 + m :].reshape(len(X), m, 3)
    ok &= ~stk | (np.sqrt((w * w).sum(2)) <= gr.mu * np.maximum(fns, 0.0) * (1 + tol) + tol * f_max)
    ok = ok.all(axis=1)
    if gr.l1:
        ok &= np.where(live, fns, 0.0).sum(1) <= f_max * (1 + tol)
    return ok


def _apply_changes(gr, kind, stick, X, fns, finger, new_kind, new_stick):
    """Rows (r,) with a change: their new structures, and unknowns rebuilt from the solution."""
    r = np.flatnonzero(finger >= 0)
    kind2, stick2 = kind[r].copy(), stick[r].copy()
    f = finger[r]
    kind2[np.arange(len(r)), f] = new_kind[r]
    stick2[np.arange(len(r)), f] = new_stick[r]
    _, w = _finger_forces(gr, kind[r], stick[r], X[r], fns[r])
    fn = fns[r].copy()
    fn[np.arange(len(r)), f] = np.clip(fn[np.arange(len(r)), f], 0.0, gr.f_max)
    X2 = _unknowns(gr, kind2, stick2, X[r, :7], X[r, 7], fn, w)
    return r, kind2, stick2, X2


# ------------------------------------------------------------------------- the algorithm


def _fibonacci_sphere(n):
    """(n, 3) nearly uniform unit directions (deterministic)."""
    i = np.arange(n) + 0.5
    z = 1.0 - 2.0 * i / n
    phi = i * np.pi * (3.0 - np.sqrt(5.0))
    r = np.sqrt(1.0 - z * z)
    return np.stack([r * np.cos(phi), r * np.sin(phi), z], axis=1)


_COARSE = _fibonacci_sphere(32)
_COARSE_NEIGHBOURS = (_COARSE @ _COARSE.T) > np.cos(0.75)
for _a in (_COARSE, _COARSE_NEIGHBOURS, _ALPHAS, _EYE3):
    _a.setflags(write=False)  # constants


def _valid_points(gr, grad):
    """Force parts of smoothed gradients whose net moment vanishes: points of W_int."""
    ok = np.all(np.isfinite(grad), axis=1) & (np.abs(grad[:, 3:]).max(axis=1) <= MOMENT_TOL * gr.f_max)
    return grad[ok, :3]


def _inradius(points, keep_above=None):
    """Inradius about 0 of the convex hull of points (k, 3).

    Returns the inradius (0 when 0 is not strictly inside), and per facet the outward unit
    normals (f, 3), distances from 0 (f,) and centroids (f, 3); None without a hull.
    With ``keep_above`` (a radius r), points with ``|x| < r`` are left out first: if the
    hull of the others reaches r they lie inside it and the hull is the same; if not, its
    inradius (below r) is still a lower bound.
    """
    if keep_above is not None and len(points) > 64:
        far = (points * points).sum(1) >= keep_above * keep_above
        if far.sum() >= 4:
            points = points[far]
    if len(points) < 4:
        return 0.0, None, None, None
    try:
        hull = ConvexHull(points)
    except (QhullError, ValueError):
        return 0.0, None, None, None
    normals, dist = hull.equations[:, :3], -hull.equations[:, 3]
    centroids = points[hull.simplices].mean(axis=1)
    return max(0.0, float(np.min(dist))), normals, dist, centroids


@dataclass(frozen=True, slots=True)
class _Optimum:
    """An exact solution: a dual point with its active structure and primal point (internal).

    ``X`` holds the unknowns of `_kkt` (mode "sphere" or "radial"), ``value`` the exact H at
    the dual point, ``point`` the net force of the finger forces (a point of W_int),
    ``isolated`` whether the conditions' Jacobian (without the held unknowns) is regular.
    """

    X: np.ndarray
    W: np.ndarray
    kind: np.ndarray
    stick: np.ndarray
    value: float
    point: np.ndarray
    isolated: bool


def _isolated(gr, kind, stick, J):
    stk, pin_phi, pin_w = _masks(gr, kind, stick)
    keep = np.concatenate([np.ones(7, dtype=bool), [gr.l1], ~pin_phi, ~pin_w.ravel()])
    sv = np.linalg.svd(J[np.ix_(keep, keep)], compute_uv=False)
    return bool(sv[-1] > 1e-7 * sv[0])


def _polish(gr, W, eps, mode="sphere", a=None, max_changes=4):
    """Exact optima near the smoothed ones W (K, 6): a list of `_Optimum` or None per row.

    mode "sphere": KKT points of min h on the sphere; "radial": the boundary points along
    ``a`` (K, 3), the dual points having ``u . a = 1``. The finger states read off the
    smoothed solutions fix square systems (`_kkt`), solved together whatever their
    structures; after Newton's method, a finger whose force leaves its bounds or whose dual
    sign disagrees is moved to the neighbouring state and the row solved again.
    """
    K = len(W)
    out = [None] * K
    kind, stick, fn, w = _classify(gr, W, eps)
    _, grad, _ = _smooth(gr, W, eps)
    kappa = (grad[:, :3] * (W[:, :3] if mode == "sphere" else a)).sum(1)
    C = (W @ gr.Gt).reshape(K, gr.m, 4)
    t = (C[..., 0] + gr.mu * np.sqrt((C[..., 1:] ** 2).sum(2))).max(axis=1)
    X = _unknowns(gr, kind, stick, np.concatenate([W, kappa[:, None]], axis=1), t, fn, w)
    rows = np.arange(K)
    for _ in range(max_changes + 1):
        live = (kind != _N).any(axis=1)
        rows, kind, stick, X = rows[live], kind[live], stick[live], X[live]
        if not len(rows):
            break
        fixed = None if a is None else a[rows]
        X, res, wr, fns, Js = _newton_exact(gr, kind, stick, mode, X, fixed)
        conv = res < 1e-10
        rows, kind, stick, X, wr, fns, Js = rows[conv], kind[conv], stick[conv], X[conv], wr[conv], fns[conv], Js[conv]
        if not len(rows):
            break
        finger, nk, ns = _changes(gr, kind, stick, X, fns)
        done = np.flatnonzero(finger == -1)
        if len(done):
            values = _exact_value(gr, X[done, :6])
            for j, v in zip(done, values):
                if np.isfinite(v) and abs(v - X[j, 6]) <= 1e-9 * gr.f_max:
                    out[rows[j]] = _Optimum(
                        X=X[j], W=X[j, :6].copy(), kind=kind[j], stick=stick[j], value=float(v),
                        point=wr[j, :3].copy(), isolated=_isolated(gr, kind[j], stick[j], Js[j]),
                    )
        r, kind, stick, X = _apply_changes(gr, kind, stick, X, fns, finger, nk, ns)
        rows = rows[r]
        if not len(rows):
            break
    return out


def _chart_points(gr, opts, dzs, switches=1):
    """Points of W_int on the boundary around exact minimisers, all solved together.

    dzs[k] (j, 2): offsets of the net force from minimiser ``opts[k]``'s along a basis
    (e1, e2) of the plane orthogonal to its u*. Each point solves the exact conditions with
    those two coordinates prescribed (Newton's method from a first-order prediction), first
    with the minimiser's finger states; where the finger forces leave their sets, the
    offending finger moves to the neighbouring state (at most ``switches`` times). Points
    still outside are dropped. Returns the points (j, 3) and, per minimiser, which offsets
    gave one (bool arrays).
    """
    n = _layout(gr.m)
    sizes = [len(dz) for dz in dzs]
    if not sum(sizes):
        return np.zeros((0, 3)), [np.zeros(0, dtype=bool) for _ in dzs]
    Ws = np.array([o.W for o in opts])
    B = _tangent_basis(Ws[:, :3])
    e1, e2 = B[:, :, 0], B[:, :, 1]
    Xc = np.array([o.X for o in opts])
    kind = np.array([o.kind for o in opts])
    stick = np.array([o.stick for o in opts])
    z0 = np.array([[o.point @ e1[k], o.point @ e2[k]] for k, o in enumerate(opts)])
    _, J, _, _ = _kkt(gr, kind, stick, "chart", Xc, (e1, e2, z0))
    E = np.zeros((n, 2))
    E[1, 0] = E[2, 1] = 1.0
    sens = np.linalg.pinv(J, rcond=1e-12) @ E  # dX / dzeta, (k, n, 2)
    own = np.repeat(np.arange(len(opts)), sizes)
    dz = np.concatenate(dzs)
    X0 = Xc[own] + (sens[own] @ dz[..., None])[..., 0]
    X0[:, 6] = Xc[own, 6]
    zeta = z0[own] + dz
    idx = np.arange(len(dz))
    kind, stick = kind[own], stick[own]
    E1, E2 = e1[own], e2[own]
    out, done = [], np.zeros(len(dz), dtype=bool)
    for rnd in range(switches + 1):
        Xs, res, wr, fns, _ = _newton_exact(gr, kind, stick, "chart", X0, (E1[idx], E2[idx], zeta[idx]), max_iter=5)
        conv = res < 1e-10
        ok = conv & _primal_feasible(gr, kind, stick, Xs, fns)
        out.append(wr[ok, :3])
        done[idx[ok]] = True
        if rnd == switches:
            break
        bad = np.flatnonzero(conv & ~ok)
        if not len(bad):
            break
        finger, nk, ns = _changes(gr, kind[bad], stick[bad], Xs[bad], fns[bad], primal_only=True)
        r, kind, stick, X0 = _apply_changes(gr, kind[bad], stick[bad], Xs[bad], fns[bad], finger, nk, ns)
        X0[:, 6] = Xs[bad[r], 6]
        idx = idx[bad[r]]
        if not len(idx):
            break
    return np.concatenate(out), np.split(done, np.cumsum(sizes)[:-1])


def _project(gr, fn, fr, slide, fix_fn, iters=6):
    """Finger forces moved to zero net moment (to rounding) inside their sets: points of W_int.

    fn (K, m) normal forces, fr (K, m, 3) friction vectors (the coordinates of G's rows
    1-3); ``slide`` (K, m): on the cone (``|fr| = mu fn``; moved along it, so it stays on it),
    else inside (moved freely, and put on the cone where it would leave it); ``fix_fn``
    (K, m): normal force held. Least-norm steps on the three moment equations, normal forces
    clipped to their bounds (l1: all scaled down to the budget at the end). Returns the net
    forces (K, 3) and which rows reached zero moment (K,) bool.
    """
    K, m, mu, f_max = len(fn), gr.m, gr.mu, gr.f_max
    mask = (~gr.pin_w).astype(float)[None]  # (1, m, 3)
    A0 = gr.G[:, 0, 3:]  # (m, 3): moment per unit fn
    A1 = gr.G[:, 1:, 3:]  # (m, 3, 3): per unit friction component (rows)
    A1m = A1 * mask[0][:, :, None]
    fn = np.maximum(fn, 0.0)
    if not gr.l1:
        fn = np.minimum(fn, f_max)
    fr = fr * mask
    nfr = np.sqrt((fr * fr).sum(2))
    out = nfr > mu * fn
    fr = np.where(out[..., None], (mu * fn / np.maximum(nfr, 1e-300))[..., None] * fr, fr)
    slide = (slide | out) & (fn > 0)
    fix_fn = fix_fn | (fn <= 0)
    y = np.empty((K, m, 4))
    for it in range(iters + 1):
        y[..., 0] = fn
        y[..., 1:] = fr
        M = (y.reshape(K, 4 * m) @ gr.Gf)[:, 3:]
        res = np.abs(M).max(axis=1) / f_max
        if it == iters or not (res > 1e-13).any():
            break
        live = fn > 0
        sl = slide & live
        om = fr / np.maximum(mu * fn, 1e-300)[..., None]
        Tb = _tangent_basis(np.where(slide[..., None], om, _Z1).reshape(-1, 3)).reshape(K, m, 3, 2) * mask[..., None]
        # knob rows (K, m, 4, 3), their moments: normal force (along the cone when sliding),
        # then two tangents (sliding) or the three friction components (sticking)
        Dt = np.empty((K, m, 4, 3))
        c0 = A0 + mu * (om[:, :, None, :] @ A1)[:, :, 0, :]
        Dt[:, :, 0, :] = np.where(slide[..., None], c0, A0) * (live & ~fix_fn)[..., None]
        Dt[:, :, 1:, :] = A1m * (live & ~slide)[..., None, None]
        Dt[:, :, 1:3, :] += (np.swapaxes(Tb, 2, 3) @ A1) * sl[..., None, None]
        Dt = Dt.reshape(K, 4 * m, 3)
        N = np.swapaxes(Dt, 1, 2) @ Dt
        N += (1e-14 * (N[:, 0, 0] + N[:, 1, 1] + N[:, 2, 2]) + 1e-300)[:, None, None] * _EYE3
        step = -(Dt @ _solve(N, M[..., None]))[..., 0].reshape(K, m, 4)
        fn_new = fn + step[..., 0]
        if not gr.l1:
            fix_fn = fix_fn | (fn_new >= f_max)
            fn_new = np.minimum(fn_new, f_max)
        fix_fn = fix_fn | (fn_new <= 0)
        fn_new = np.maximum(fn_new, 0.0)
        # sliding: a step along the cone's tangent plane, back onto the unit circle/sphere
        om_new = om * (mu * fn)[..., None] + (Tb @ step[..., 1:3, None])[..., 0]
        om_new = om_new / np.maximum(np.sqrt((om_new * om_new).sum(2)), 1e-300)[..., None]
        fr_slide = (mu * fn_new)[..., None] * om_new
        fr_stick = fr + step[..., 1:] * mask
        nst = np.sqrt((fr_stick * fr_stick).sum(2))
        hit = ~slide & (nst > mu * fn_new)
        fr_stick = np.where(hit[..., None], (mu * fn_new / np.maximum(nst, 1e-300))[..., None] * fr_stick, fr_stick)
        fr = np.where(slide[..., None], fr_slide, fr_stick)
        slide = (slide | hit) & (fn_new > 0)
        fn = fn_new
        fr = np.where((fn > 0)[..., None], fr, 0.0)
    scale = np.minimum(1.0, f_max / np.maximum(fn.sum(1), 1e-300)) if gr.l1 else np.ones(K)
    F = (y.reshape(K, 4 * m) @ gr.Gf)[:, :3] * scale[:, None]
    ok = np.isfinite(res) & (res * scale <= MOMENT_TOL) & np.all(np.isfinite(F), axis=1)
    return F, ok


_Z1 = np.array([0.0, 0.0, 1.0])
_E0 = np.array([1.0, 0.0, 0.0, 0.0])


def _smoothed_forces(gr, W, eps):
    """Finger forces (normal (K, m), friction (K, m, 3)) of smoothed dual points W (K, 6),
    strictly inside the friction sets."""
    K = len(W)
    C = (W @ gr.Gt).reshape(K, gr.m, 4)
    z = C[..., 1:]
    s = np.sqrt((z * z).sum(2) + eps * eps)
    g = C[..., 0] + gr.mu * s
    if gr.l1:
        top = np.maximum(g.max(axis=1), 0.0)
        ex = np.exp((g - top[:, None]) / eps)
        th = ex / (np.exp(-top / eps) + ex.sum(axis=1))[:, None]
    else:
        th = expit(g / eps)
    fn = gr.f_max * th
    fr = (gr.mu * fn / s)[..., None] * z
    return fn, fr


def _smoothed_points(gr, W, eps):
    """Points of W_int from smoothed dual points W (K, 6): their finger forces (strictly
    inside the friction sets), moved to zero net moment by `_project`."""
    fn, fr = _smoothed_forces(gr, W, eps)
    F, ok = _project(gr, fn, fr, np.zeros(fn.shape, dtype=bool), np.zeros(fn.shape, dtype=bool))
    return F[ok]


class _Charts:
    """Second-order models of the boundary pieces around exact minimisers (internal).

    For minimiser ``opts[k]`` the exact conditions with the net force's coordinates along a
    basis (e1, e2) of the plane orthogonal to its u* prescribed (mode "chart") define the
    boundary piece of its structure; its unknowns X are expanded to second order in the
    offsets ``dz`` of those coordinates (first derivatives from the Jacobian, second ones
    from central differences of the residual). `points` reads the finger forces off the
    expansion (on the cone for sliding fingers) and moves them to zero net moment
    (`_project`): points of W_int on or just inside the boundary, without a solve per point.
    """

    def __init__(self, gr):
        self.gr, self.opts = gr, []
        n = _layout(gr.m)
        self.Xc, self.V, self.X2 = np.zeros((0, n)), np.zeros((0, n, 2)), np.zeros((0, n, 3))
        self.E1, self.E2 = np.zeros((0, 3)), np.zeros((0, 3))

    def add(self, opts):
        gr, n = self.gr, _layout(self.gr.m)
        k = len(opts)
        Xc = np.array([o.X for o in opts])
        kind = np.array([o.kind for o in opts])
        stick = np.array([o.stick for o in opts])
        B = _tangent_basis(Xc[:, :3])
        e1, e2 = B[:, :, 0], B[:, :, 1]
        F0 = np.array([o.point for o in opts])
        z0 = np.stack([(F0 * e1).sum(1), (F0 * e2).sum(1)], axis=1)
        R0, J, _, _ = _kkt(gr, kind, stick, "chart", Xc, (e1, e2, z0))
        P = np.linalg.pinv(J, rcond=1e-12)
        V = P[:, :, 1:3]  # dX / dzeta (k, n, 2)
        h = 1e-3 * np.array([o.value for o in opts])
        dirs = np.stack([V[:, :, 0], V[:, :, 1], V[:, :, 0] + V[:, :, 1]], axis=1)  # (k, 3, n)
        Xp = np.concatenate([Xc[:, None] + h[:, None, None] * dirs, Xc[:, None] - h[:, None, None] * dirs], axis=1)
        rep = np.repeat(np.arange(k), 6)
        Rp, _, _, _ = _kkt(gr, kind[rep], stick[rep], "chart", Xp.reshape(-1, n), (e1[rep], e2[rep], z0[rep]))
        Rp = Rp.reshape(k, 2, 3, n)
        D2 = (Rp[:, 0] + Rp[:, 1] - 2.0 * R0[:, None]) / (h * h)[:, None, None]  # (k, 3, n)
        D2 = np.stack([D2[:, 0], 0.5 * (D2[:, 2] - D2[:, 0] - D2[:, 1]), D2[:, 1]], axis=2)  # (k, n, 3)
        self.opts += list(opts)
        self.Xc = np.concatenate([self.Xc, Xc])
        self.V = np.concatenate([self.V, V])
        self.X2 = np.concatenate([self.X2, -(P @ D2)])  # second derivatives: (00, 01, 11)
        self.E1, self.E2 = np.concatenate([self.E1, e1]), np.concatenate([self.E2, e2])
        return list(range(len(self.opts) - k, len(self.opts)))

    def flatness(self, i):
        """``min |1 - value * kappa|`` over the principal curvatures ``kappa`` of the boundary
        piece at minimiser ``i`` (the Gauss map's derivative ``du / dzeta`` of the expansion,
        in the basis (e1, e2)): near 0 where h is nearly constant along a tangent direction,
        and that direction (3,) (unit, orthogonal to u*)."""
        B = np.stack([self.E1[i], self.E2[i]], axis=1)
        S = B.T @ self.V[i, :3, :]
        if not np.all(np.isfinite(S)):
            return np.inf, B[:, 0]
        kap, vec = np.linalg.eigh(0.5 * (S + S.T))
        flat = np.abs(1.0 - self.opts[i].value * kap)
        j = int(np.argmin(flat))
        return float(flat[j]), B @ vec[:, j]

    def forces(self, idx, dzs):
        """The finger forces read off the expansion for offsets dzs[i] (j_i, 2) around
        minimisers ``idx[i]``, before `_project`: (fn, fr, slide, fix_fn, ok_in, sizes)."""
        gr, m = self.gr, self.gr.m
        sizes = [len(dz) for dz in dzs]
        own = np.repeat(np.asarray(idx, dtype=int), sizes)
        dz = np.concatenate(dzs)
        quad = np.stack([dz[:, 0] ** 2, 2.0 * dz[:, 0] * dz[:, 1], dz[:, 1] ** 2], axis=1)
        X = self.Xc[own] + (self.V[own] @ dz[..., None])[..., 0] + 0.5 * (self.X2[own] @ quad[..., None])[..., 0]
        kd = np.array([self.opts[i].kind for i in idx])[np.repeat(np.arange(len(idx)), sizes)]
        sk = np.array([self.opts[i].stick for i in idx])[np.repeat(np.arange(len(idx)), sizes)]
        stk, _, _ = _masks(gr, kd, sk)
        K = len(X)
        C = (X[:, :6] @ gr.Gt).reshape(K, m, 4)
        z = C[..., 1:]
        nz = np.maximum(np.sqrt((z * z).sum(2)), 1e-300)
        live = kd != _N
        fn = np.where(live, X[:, 8 : 8 + m] * (gr.f_max if gr.l1 else 1.0), 0.0)
        slide = live & ~stk
        fr = np.where(slide[..., None], (gr.mu * fn / nz)[..., None] * z, X[:, 8 + m :].reshape(K, m, 3))
        ok_in = np.all(np.isfinite(X), axis=1) & np.all(fn >= 0, axis=1)
        return fn, fr, slide, kd == _P, ok_in, sizes

    def points(self, idx, dzs):
        """Points (j, 3) for offsets dzs[i] (j_i, 2) around minimisers ``idx[i]``, and which
        offsets gave one (bool arrays)."""
        sizes = [len(dz) for dz in dzs]
        if not sum(sizes):
            return np.zeros((0, 3)), [np.zeros(0, dtype=bool) for _ in dzs]
        fn, fr, slide, fix_fn, ok_in, sizes = self.forces(idx, dzs)
        F, ok = _project(self.gr, fn, fr, slide, fix_fn)
        ok &= ok_in
        return F[ok], np.split(ok, np.cumsum(sizes)[:-1])


class _ProjectBatch:
    """Sets of finger forces collected for one `_project` call (internal): `add` returns a
    slot standing for the set's points, `resolve` replaces the slots of a list by them."""

    def __init__(self, gr):
        self.gr, self.sets = gr, []

    def add(self, fn, fr, slide=None, fix_fn=None, ok_in=None):
        z = np.zeros(fn.shape, dtype=bool)
        self.sets.append((fn, fr, z if slide is None else slide, z if fix_fn is None else fix_fn,
                          np.ones(len(fn), dtype=bool) if ok_in is None else ok_in))
        return _Slot(len(self.sets) - 1)

    def resolve(self, items):
        if not self.sets:
            return list(items)
        cat = [np.concatenate([t[k] for t in self.sets]) for k in range(5)]
        F, ok = _project(self.gr, *cat[:4])
        ok &= cat[4]
        cuts = np.cumsum([len(t[0]) for t in self.sets])[:-1]
        parts = [f[o] for f, o in zip(np.split(F, cuts), np.split(ok, cuts))]
        return [parts[x.k] if isinstance(x, _Slot) else x for x in items]


@dataclass(frozen=True, slots=True)
class _Slot:
    k: int


def _rings(radii, per_ring):
    """(len(radii) * per_ring, 2) points on concentric circles, alternate rings rotated."""
    out = []
    for k, r in enumerate(radii):
        ang = 2 * np.pi * (np.arange(per_ring) + 0.5 * (k % 2)) / per_ring
        out.append(r * np.stack([np.cos(ang), np.sin(ang)], axis=1))
    return np.concatenate(out)


def _support_points(gr, dirs, duals):
    """Points of W_int near the support points of unit directions dirs (k, 3), and upper bounds.

    Smoothed solves through SUPPORT_LEVELS warm-started from the nearest known dual points
    (n, 6), their finger forces moved to zero net moment (`_project`; within about
    ``SUPPORT_LEVELS[-1] * f_max`` per finger of the boundary). Returns points (j, 3), the exact
    support values (k,) (upper bounds of Q) and the dual points.
    """
    forces, values, W = _support_forces(gr, dirs, duals)
    fn, fr = forces
    F, ok = _project(gr, fn, fr, np.zeros(fn.shape, dtype=bool), np.zeros(fn.shape, dtype=bool))
    return F[ok], values, W


def _support_forces(gr, dirs, duals):
    """`_support_points` before `_project`: the finger forces (fn, fr) instead of the points."""
    lam0 = duals[np.argmax(duals[:, :3] @ dirs.T, axis=0), 3:]
    W = np.concatenate([dirs, lam0], axis=1)
    for eps in SUPPORT_LEVELS:
        W, _, _ = _newton_smooth(gr, W, eps, "lam", max_iter=SUPPORT_STEPS, gtol=FAR_GTOL)
    return _smoothed_forces(gr, W, SUPPORT_LEVELS[-1]), _exact_value(gr, W), W


def _local_minima(values, count):
    order = np.argsort(values, kind="stable")
    picked = []
    for k in order:
        if np.all(values[k] <= values[_COARSE_NEIGHBOURS[k]]):
            picked.append(int(k))
        if len(picked) == count:
            break
    return picked or [int(order[0])]


class _Search:
    """Working state of one Q computation (internal): points of W_int, dual points met,
    verified local minima, and the best exact support value with its dual point."""

    def __init__(self, gr):
        self.gr = gr
        self.points, self.duals, self.optima = [], [], []
        self.best_val, self.best_W = np.inf, None
        self.coarse = None
        self.all_minima = True

    def offer(self, W, grad=None):
        """Record smoothed dual points W (k, 6): warm starts, upper bounds and, with their
        gradients, points of W_int."""
        self.duals.append(W)
        if grad is not None:
            self.points.append(_valid_points(self.gr, grad))
        ex = _exact_value(self.gr, W)
        k = int(np.argmin(ex))
        if ex[k] < self.best_val:
            self.best_val, self.best_W = float(ex[k]), W[k]
        return ex

    def local(self, W, smoothed=False, eps_levels=None):
        """Local minima of h on the sphere from dual points W (k, 6), polished.

        Smooths at EPS_COARSE (unless ``smoothed``) and polishes, together, the best row and
        the rows in other directions within MINIMA_SPAN of it (other minima the lower bound
        needs); where no structure verifies, smooths further (EPS_CLASSIFY) and tries again.
        """
        gr = self.gr
        found = []
        for level, eps in enumerate(((EPS_COARSE,) + EPS_CLASSIFY) if eps_levels is None else eps_levels):
            if level or not smoothed:
                W, _, grad = _newton_smooth(gr, W, eps, "sphere", free_tol=1e-4 if level == 0 else 1e-6, max_iter=SPHERE_STEPS if level == 0 else 30, prune=MINIMA_SPAN)
                ex = self.offer(W, grad)
            else:
                ex = self.offer(W)
            if self.best_val <= ZERO_TOL * gr.f_max:
                return
            U = W[:, :3] / np.linalg.norm(W[:, :3], axis=1, keepdims=True)
            known = [o.W[:3] for o in self.optima]
            picked = []
            for k in np.argsort(ex, kind="stable"):
                if ex[k] > ex.min() * (1 + MINIMA_SPAN):
                    break
                if any(U[k] @ v > np.cos(0.05) for v in known):
                    continue
                picked.append(k)
                known.append(U[k])
            found = [c for c in _polish(gr, W[picked], eps) if c is not None] if picked else []
            if found:
                break
        for cand in found:
            if all(cand.W[:3] @ o.W[:3] < 1.0 - 1e-8 for o in self.optima):
                self.optima.append(cand)
                self.points.append(cand.point[None])
            if cand.value <= self.best_val * (1 + 1e-12):
                self.best_val, self.best_W = min(self.best_val, cand.value), cand.W

    def optimum(self):
        """The verified optimum attaining the best value, or None."""
        good = [o for o in self.optima if o.value <= self.best_val * (1 + 1e-12)]
        return min(good, key=lambda o: o.value) if good else None


def _minimise(gr, all_minima=True):
    """Global search for min h on the sphere; returns the `_Search` state.

    A coarse map (smoothed support solves at 32 fixed directions, COARSE_STEPS Newton steps)
    ranks the directions; a saddle-free Newton search on the sphere starts from its best
    local minima, and the minima are polished. A coarse direction whose exact support value
    beats the result restarts the search from there. The coarse map is kept (``S.coarse``)
    for the lower bound, which converges it.
    """
    S = _Search(gr)
    S.all_minima = all_minima
    W0 = np.concatenate([_COARSE, _COARSE @ gr.lam0.T], axis=1)
    W0, val0, _ = _newton_smooth(gr, W0, EPS_COARSE, "lam", max_iter=COARSE_STEPS, gtol=FAR_GTOL)
    coarse = S.offer(W0)
    S.local(W0[_local_minima(val0, SEARCH_STARTS)])
    k = int(np.argmin(coarse))
    if S.best_val > ZERO_TOL * gr.f_max and (coarse[k] < S.best_val * (1 - 1e-9) or S.optimum() is None):
        S.local(W0[[k]])
    S.coarse = W0
    return S


def _ring_offsets(o, best, tol):
    """Offsets (j, 2) of the rings around minimiser o: the first at ``2 sqrt(s + tol) q``,
    ``s`` its excess over the best value (a higher minimum needs no fine rings), then the
    CHART_RADII rings farther out."""
    slack = max(o.value / best - 1.0, 0.0)
    r0 = 2.0 * np.sqrt(slack + tol)
    radii = [r0] + [r for r in CHART_RADII[1:] if r > 1.5 * r0]
    return _rings(o.value * np.array(radii), CHART_PER_RING)


def _valley(gr, S, charts):
    """Whether h has a nearly flat valley of directions at a ringed minimum (`_Charts.flatness`
    below FLAT_TOL, within LOW_SPAN of the best) of a two-finger grasp, the valley running
    around the fingers' axis ``a`` (its direction orthogonal to ``a``): a near-symmetric
    grasp, whose minimisers nearly form the two circles ``u . a = +-c`` of the symmetric one.
    Then the lowest minima along those circles are found (local searches from VALLEY_SAMPLES
    directions on each, which may lower q) and True is returned; else False, nothing done.
    """
    if gr.m != 2:
        return False
    a = gr.G[0, 0, :3] - gr.G[1, 0, :3]
    if np.linalg.norm(a) < 1.0:  # pads not opposed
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
    b1 = u - (u @ a) * a
    if ca > 0.99 or np.linalg.norm(b1) < 1e-3:
        return False
    b1 = b1 / np.linalg.norm(b1)
    b2 = np.cross(a, b1)
    th = 2.0 * np.pi * np.arange(VALLEY_SAMPLES) / VALLEY_SAMPLES
    ring = np.sqrt(1.0 - ca * ca) * (np.cos(th)[:, None] * b1 + np.sin(th)[:, None] * b2)
    dirs = np.concatenate([ca * a + ring, -ca * a + ring])
    duals = np.concatenate(S.duals)
    lam0 = duals[np.argmax(duals[:, :3] @ dirs.T, axis=0), 3:]
    W = np.concatenate([dirs, lam0], axis=1)
    W, _, _ = _newton_smooth(gr, W, EPS_COARSE, "lam", max_iter=COARSE_STEPS, gtol=FAR_GTOL)
    S.local(W)
    return True


def _lower_bound(gr, S, tol):
    """q_lower: the inradius of the hull of the points of W_int, refined where it falls short.

    The points: those met in the search, the coarse map converged (far field), and rings of
    boundary points around every verified local minimum within MINIMA_SPAN of the best
    (`_Charts`). Then, up to MAX_BRACKET_ROUNDS times, for the facets closer than
    ``q_upper * (1 - tol)``: near a ringed minimum, the boundary point above the facet's
    centroid (solved exactly, `_chart_points`); elsewhere points near the support points in
    the facets' normal directions,
    and where those come within MINIMA_SPAN of the best value away from the known minima
    (LOW_SPAN near them), a local search there (a minimum found gets its own rings; a better one lowers q).
    """
    charts = _Charts(gr)
    ringed = []

    def ring_new(batch=None):
        new = [o for o in sorted(S.optima, key=lambda o: o.value)
               if o.value <= S.best_val * (1 + MINIMA_SPAN) and not any(o is c for c in ringed)][: CHART_MAX - len(ringed)]
        if not new:
            return []
        idx = charts.add(new)
        ringed.extend(new)
        dzs = [_ring_offsets(o, S.best_val, tol) for o in new]
        if batch is None:
            return [charts.points(idx, dzs)[0]]
        if not sum(len(dz) for dz in dzs):
            return []
        fn, fr, slide, fix_fn, ok_in, _ = charts.forces(idx, dzs)
        return [batch.add(fn, fr, slide, fix_fn, ok_in)]

    # the far field and the first rings: their finger forces projected together (one batch)
    fn, fr = _smoothed_forces(gr, S.coarse, EPS_COARSE)
    slide, fix_fn = np.zeros(fn.shape, dtype=bool), np.zeros(fn.shape, dtype=bool)
    ok_in = np.ones(len(fn), dtype=bool)
    first = [o for o in sorted(S.optima, key=lambda o: o.value) if o.value <= S.best_val * (1 + MINIMA_SPAN)][:CHART_MAX]
    if first:
        idx = charts.add(first)
        ringed.extend(first)
        dzs = [_ring_offsets(o, S.best_val, tol) for o in first]
        if sum(len(dz) for dz in dzs):
            cf = charts.forces(idx, dzs)
            fn, fr = np.concatenate([fn, cf[0]]), np.concatenate([fr, cf[1]])
            slide, fix_fn = np.concatenate([slide, cf[2]]), np.concatenate([fix_fn, cf[3]])
            ok_in = np.concatenate([ok_in, cf[4]])
    F, ok = _project(gr, fn, fr, slide, fix_fn)
    pts = np.concatenate(S.points + [F[ok & ok_in]])
    q_lower, normals, dist, centroids = _inradius(pts, 0.5 * S.best_val)
    isolated = all(o.isolated for o in ringed)
    valley = False
    for _ in range(MAX_BRACKET_ROUNDS if isolated else 0):
        target = S.best_val * (1 - tol)
        if normals is None or q_lower >= target:
            break
        n_pts = len(S.points)
        if _valley(gr, S, charts):  # its minima found and ringed; the hull would need hundreds of points
            valley = True
            pts = np.concatenate([pts] + S.points[n_pts:] + ring_new())
            q_lower = _inradius(pts, 0.5 * S.best_val)[0]
            isolated = all(o.isolated for o in ringed)
            break
        bad = np.argsort(dist)[:BAD_FACETS]
        bad = bad[dist[bad] < target]
        new, far = [], np.ones(len(bad), dtype=bool)
        near_idx, near_dz, near_sel = [], [], []
        for j, o in enumerate(ringed):
            near = far & ((normals[bad] @ o.W[:3]) > np.cos(NEAR_ANGLE))
            if np.any(near):
                B = _tangent_basis(o.W[None, :3])[0]
                near_idx.append(j)
                near_dz.append((centroids[bad[near]] - o.point) @ B)
                near_sel.append(np.flatnonzero(near))
                far[near] = False
        if near_idx:  # exact boundary points (the expansion is what left these facets short)
            cp, dones = _chart_points(gr, [ringed[j] for j in near_idx], near_dz)
            new.append(cp)
            for sel, dn in zip(near_sel, dones):
                far[sel[~dn]] = True
        batch = _ProjectBatch(gr)  # the finger forces of this round, projected together
        if np.any(far):
            dirs = normals[bad[far]]
            (fn, fr), values, Ws = _support_forces(gr, dirs, np.concatenate(S.duals))
            new.append(batch.add(fn, fr))
            S.duals.append(Ws)
            known = np.array([o.W[:3] for o in S.optima]).reshape(-1, 3)
            away = (dirs @ known.T).max(axis=1, initial=-1.0) < np.cos(NEAR_ANGLE)
            low = (values < S.best_val * (1 + MINIMA_SPAN)) & away | (values < S.best_val * (1 + LOW_SPAN))
            if np.any(low):  # near another minimum: find it, then ring it too
                n_opt = len(S.optima)
                S.local(Ws[low])
                new += ring_new(batch) + S.points[-1:]
                if len(S.optima) == n_opt and np.any(values[low] < S.best_val):
                    S.offer(Ws[low])
        pts = np.concatenate([pts] + batch.resolve(new))
        q_lower, normals, dist, centroids = _inradius(pts, 0.5 * S.best_val)
        isolated = all(o.isolated for o in ringed)
        if not isolated:
            break
    return min(q_lower, S.best_val), isolated, valley


def _quality(gr, tol):
    S = _minimise(gr, all_minima=tol < 1.0)
    u_best = S.best_W[:3] / np.linalg.norm(S.best_W[:3])
    if S.best_val <= ZERO_TOL * gr.f_max:
        where = np.round(-u_best, 6).tolist()
        return Quality(0.0, 0.0, 0.0, -u_best, f"no zero-moment force resists gravity along {where}")
    if tol >= 1.0:  # no bracket asked for: the points met so far
        q_lower, isolated, valley = min(_inradius(np.concatenate(S.points))[0], S.best_val), True, False
    else:
        q_lower, isolated, valley = _lower_bound(gr, S, tol)
    q_upper = S.best_val
    u_best = S.best_W[:3] / np.linalg.norm(S.best_W[:3])
    reason = None
    if tol >= 1.0:
        reason = "bracket not refined (tol >= 1)" if q_lower < q_upper * (1 - 1e-6) else None
    elif q_lower < q_upper * (1 - tol):
        if not isolated:
            reason = "minimisers form a curve of directions (e.g. a circle): the lower bound converges slowly and was capped"
        elif valley:
            reason = "minimisers nearly form a curve of directions (near-symmetric grasp): the lower bound was not refined"
        elif S.optimum() is None:
            reason = "no exact optimum verified: q is the best support value found"
        else:
            reason = f"lower bound capped after {MAX_BRACKET_ROUNDS} refinement rounds"
    return Quality(float(q_upper), float(q_lower), float(q_upper), -u_best, reason)


def _radial(gr, a):
    """Radial function of W_int along the unit vector a (3,): smoothed, then exact."""
    fixed = a[None]
    W = np.concatenate([a, np.zeros(3)])[None]
    best = np.inf
    for eps in (EPS_COARSE,) + EPS_CLASSIFY + (1e-8,):
        W, _, grad = _newton_smooth(gr, W, eps, "radial", fixed=fixed, tol=1e-15, max_iter=40)
        best = min(best, float(_exact_value(gr, W)[0]))
        if best <= ZERO_TOL * gr.f_max:
            return 0.0
        if eps >= EPS_CLASSIFY[-1]:
            opt = _polish(gr, W, eps, mode="radial", a=fixed)[0]
            if opt is not None:
                return float(min(opt.point @ a, opt.value))
    # no structure verified: the dual value at the finest smoothing (within ~1e-8 f_max)
    return float(best)


def _degenerate_gravity(points, center):
    m = len(points)
    if m == 0:
        return np.array([0.0, 0.0, -1.0])
    if m == 1:
        return None
    d = points - points[0]
    k = int(np.argmax(np.linalg.norm(d, axis=1)))
    axis = d[k] / max(np.linalg.norm(d[k]), 1e-300)
    if np.linalg.norm(d[k]) == 0:
        axis = np.array([1.0, 0.0, 0.0])
    off = center - points[0]
    off = off - (off @ axis) * axis
    v = np.cross(axis, off) if np.linalg.norm(off) > 1e-12 * (1 + np.linalg.norm(d[k])) else np.cross(axis, np.eye(3)[int(np.argmin(np.abs(axis)))])
    return v / np.linalg.norm(v)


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
        a valley), in about a third of the time. Two fingers (`twofinger`) close their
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
        than 1e-6, negative ``e_n``, ``mu`` or ``f_max`` not positive, or an unknown ``gws``.
    """
    points, normals, e_n, center = _check_grasp(points, normals, e_n, center)
    mu, f_max, tol = _positive(mu, "mu"), _positive(f_max, "f_max"), _positive(tol, "tol")
    l1 = _check_gws(gws)
    reason = _degenerate_reason(points, e_n)
    if reason is not None:
        g = _degenerate_gravity(points, center)
        if g is None:
            g = normals[0].copy()
        return Quality(0.0, 0.0, 0.0, g, reason)
    if len(points) == 2:  # the exact radial function and a certified triangulation
        found = twofinger.solve(points, normals, e_n, center, mu, f_max, l1, min(tol, PAIR_TOL))
        if found is not None:
            q, q_lower, q_upper, u, reason = found
            if q_upper <= ZERO_TOL * f_max:
                where = np.round(-u, 6).tolist()
                return Quality(0.0, 0.0, 0.0, -u, f"no zero-moment force resists gravity along {where}")
            return Quality(q, q_lower, q_upper, -u, reason)
    gr = _make_grasp(points, normals, _default_t1(normals), e_n, center, mu, f_max, l1)
    return _quality(gr, tol)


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
        On invalid input, as in `grasp_quality`; ``direction`` must be unit within 1e-6.
    """
    d = _unit_rows(_as_array(direction, (3,), "direction")[None], "direction")[0]
    points, normals, e_n, center = _check_grasp(points, normals, e_n, center)
    mu, f_max = _positive(mu, "mu"), _positive(f_max, "f_max")
    l1 = _check_gws(gws)
    if _degenerate_reason(points, e_n) is not None:
        return 0.0
    if len(points) == 2:
        pair = radial.make_pair(points, normals, e_n, center, mu, f_max, l1)
        w = None if pair is None else radial.weight_along(pair, -d)
        if w is not None:
            return w
    gr = _make_grasp(points, normals, _default_t1(normals), e_n, center, mu, f_max, l1)
    return _radial(gr, -d)


# ------------------------------------------------------------------- classical comparisons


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
    sphere = _fibonacci_sphere(samples_sphere) if np.ndim(samples_sphere) == 0 else samples_sphere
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
        Friction-cone edges (and meridians) per contact, >= 3.

    Returns
    -------
    q : float
        N; 0 for degenerate grasps.
    """
    points, normals, e_n, center, t1 = _check_grasp(points, normals, e_n, center, t1)
    mu, f_max = _positive(mu, "mu"), _positive(f_max, "f_max")
    l1 = _check_gws(gws)
    if int(edges) != edges or edges < 3:
        raise ValueError(f"Expected edges an integer >= 3, got {edges!r}")
    if _degenerate_reason(points, e_n) is not None:
        return 0.0
    gens = _finger_generators(normals, t1, e_n, mu, int(edges), _latlong_sphere(int(edges)))
    F, M, owner = [], [], []
    for i, (f, tau) in enumerate(gens):
        F.append(f_max * f)
        M.append(f_max * (np.cross(points[i] - center, f) + tau[:, None] * normals[i][None]))
        owner += [i] * len(f)
    return _polytope_inradius(np.concatenate(F), np.concatenate(M), np.array(owner), len(points), l1, f_max)


def _polytope_inradius(F, M, owner, m, l1, f_max, max_lps=400):
    """Inradius about 0 of {sum a_j F_j : sum a_j M_j = 0, a >= 0, budgets <= 1}."""
    k = len(F)
    scale = max(float(np.abs(M).max()), 1e-300)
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

    dirs = np.concatenate([np.eye(3), -np.eye(3), _fibonacci_sphere(14)])
    pts, vals = [], []
    for u in dirs:
        h, x = support(u)
        pts.append(x)
        vals.append(h)
    if min(vals) <= ZERO_TOL * f_max:
        return 0.0
    tol = 1e-9 * f_max
    for _ in range(max_lps):
        q, normals, dist, _ = _inradius(np.array(pts))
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
    per-finger hulls of 0 and the primitives, supported while it has at most 5000 vertices.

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
        Primitives per point contact and per soft contact.
    gws : {"l1", "linf"}

    Returns
    -------
    epsilon : float
        Dimensionless (per unit normal force); 0.0 when the origin is not strictly inside.

    Raises
    ------
    ValueError
        On invalid input, or ``gws="linf"`` with more than 5000 Minkowski-sum vertices.
    """
    points, normals, e_n, center, t1 = _check_grasp(points, normals, e_n, center, t1)
    mu, rho = _positive(mu, "mu"), _positive(torque_length, "torque_length")
    l1 = _check_gws(gws)
    for name, v in (("edges", edges), ("soft_samples", soft_samples)):
        if int(v) != v or v < 3:
            raise ValueError(f"Expected {name} an integer >= 3, got {v!r}")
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
        if count > 5000:
            raise ValueError(f"Expected at most 5000 Minkowski-sum vertices for gws='linf', got {count}")
        wrenches = np.zeros((1, 6))
        for s in sets:
            opts = np.concatenate([np.zeros((1, 6)), s])
            wrenches = (wrenches[:, None, :] + opts[None, :, :]).reshape(-1, 6)
    if np.linalg.matrix_rank(wrenches - wrenches.mean(0), tol=1e-9) < 6:
        return 0.0
    try:
        hull = ConvexHull(wrenches)
    except QhullError:
        return 0.0
    eps = float(np.min(-hull.equations[:, -1]))
    return eps if eps > 1e-12 else 0.0
