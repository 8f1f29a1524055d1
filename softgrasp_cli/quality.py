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

Method (why: DESIGN.md asks for the exact ellipsoid, 1e-6, determinism and speed; the
force space is only 3-D and each inner problem has 3 unknowns, but the minimum over the
sphere is non-convex and the support function has kinks, so a smooth search finds the
basin and the exact optimum is reached by solving its non-smooth optimality conditions):

1. search: a smoothed dual ``H_eps`` (softplus / log-sum-exp for ``max(0, .)``,
   ``sqrt(|z|^2 + eps^2)`` for the norm) is minimised over ``lam`` at 32 fixed directions
   (the coarse map), then over ``(u, lam)`` with ``|u| = 1`` by saddle-free Newton steps
   from the coarse map's best local minima;
2. polish: the smoothed minimiser tells which fingers are at ``f_max``, in between or idle,
   and which slide (force on the cone) or stick (inside it); the exact optimality conditions
   for that structure are a small square system, solved by Newton's method to rounding and
   checked (force bounds, dual signs), a finger in the wrong state being moved and the
   system solved again. ``q`` is the exact value ``H(u, lam)`` there: a support value of
   ``W_int``, hence also ``q_upper``;
3. bound: every point used for the lower bound is a set of finger forces inside the friction
   sets with zero net moment (to rounding), so its net force lies in ``W_int``: the converged
   smoothed maximisers of the coarse map, the exact minima, boundary points around each
   minimum of the same structure (neighbouring structures where it ends), and support
   points where the hull still falls short. ``q_lower`` is the inradius about 0 of their
   convex hull. Where the minimisers form a curve (symmetric grasps: a circle of directions)
   the hull closes slowly; the work is capped and ``reason`` says so. The refinement also
   finds minima the search missed (it lowers ``q`` when it does).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import linprog
from scipy.spatial import ConvexHull, QhullError
from scipy.special import expit

__all__ = ["Quality", "grasp_quality", "max_weight", "linearised_quality", "ferrari_canny"]

#: Unit vectors (normals, pad axes, directions) may be off unit length by this much; they
#: are then normalised. Six printed digits in an input file pass, anything worse is a mistake.
UNIT_TOL = 1e-6
#: Relative distance (to the grasp's size) under which contact points count as collinear.
COLLINEAR_TOL = 1e-9
#: Smoothing of the coarse map and of the first search on the sphere (dimensionless, g is O(1)).
EPS_COARSE = 1e-2
#: Newton steps of the coarse map before the search on the sphere starts from its best
#: local minima (at most SEARCH_STARTS of them).
COARSE_STEPS = 6
SEARCH_STARTS = 6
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
#: Smoothing levels of the support points added where the lower bound falls short.
SUPPORT_LEVELS = (1e-2, 1e-3, 1e-4)
#: Radii (relative to Q; the first is replaced by 2 sqrt(tol)) of the rings of CHART_PER_RING
#: boundary points put around each minimum for the lower bound.
CHART_RADII = (0.002, 0.006, 0.03, 0.1, 0.25, 0.5, 0.8)
CHART_PER_RING = 8
#: Verified local minima within this fraction of the best get boundary rings for the bound,
#: at most CHART_MAX of them.
CHART_SPAN = 0.02
CHART_MAX = 6
#: Facets whose normal is within this angle (rad) of a minimiser's get a boundary point of
#: its structure above their centroid; the others a support point.
NEAR_ANGLE = 0.45
#: Cap on the refinement rounds of the lower bound.
MAX_BRACKET_ROUNDS = 2

_ALPHAS = np.array([1.0, 0.5, 0.25, 0.1, 0.03, 0.01, 0.003, 0.001])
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


@dataclass(frozen=True, slots=True)
class _Grasp:
    """Per-grasp constant arrays of the dual function (internal).

    ``G[i]`` (4, 6) maps a dual direction ``(u, lam / length)`` to finger ``i``'s
    ``(c_n, c_t1, c_t2, e_n c_tau)``; its transpose maps ``(f_n, f_t1, f_t2, tau / e_n)`` to
    the wrench ``(f, ((p - c) x f + tau n) / length)``.
    """

    G: np.ndarray
    Gt: np.ndarray
    Gz: np.ndarray
    GzTGz: np.ndarray
    nz: tuple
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
    return _Grasp(
        G=G,
        Gt=np.ascontiguousarray(G.reshape(-1, 6).T),
        Gz=Gz,
        GzTGz=np.einsum("mji,mjk->mik", Gz, Gz),
        nz=tuple(3 if e > 0 else 2 for e in e_n),
        mu=mu,
        f_max=f_max,
        l1=l1,
        length=length,
    )


def _exact_value(gr, W):
    """H(W) exactly, W (K, 6) dual directions -> (K,) newtons."""
    C = (W @ gr.Gt).reshape(len(W), -1, 4)
    g = C[..., 0] + gr.mu * np.sqrt(np.einsum("kmi,kmi->km", C[..., 1:], C[..., 1:]))
    if gr.l1:
        return gr.f_max * np.maximum(0.0, g.max(axis=1))
    return gr.f_max * np.maximum(0.0, g).sum(axis=1)


def _smooth_value(gr, W, eps):
    """H_eps(W) (K,), an upper bound of H within f_max * m * eps * (log 2 + mu)."""
    C = (W @ gr.Gt).reshape(len(W), -1, 4)
    z = C[..., 1:]
    g = C[..., 0] + gr.mu * np.sqrt(np.einsum("kmi,kmi->km", z, z) + eps * eps)
    if gr.l1:
        top = np.maximum(g.max(axis=1), 0.0)
        return gr.f_max * (top + eps * np.log(np.exp(-top / eps) + np.exp((g - top[:, None]) / eps).sum(axis=1)))
    return gr.f_max * eps * np.logaddexp(0.0, g / eps).sum(axis=1)


def _smooth(gr, W, eps, cols):
    """H_eps, its gradient (K, 6) and its Hessian restricted to ``cols`` (K, c, c).

    The gradient is a net wrench of finger forces strictly inside the friction sets (forces
    ``f_max * theta`` along ``(1, mu z / s)``), so where its moment part vanishes its force
    part is a point of ``W_int``.
    """
    K = len(W)
    C = (W @ gr.Gt).reshape(K, -1, 4)
    z = C[..., 1:]
    s = np.sqrt(np.einsum("kmi,kmi->km", z, z) + eps * eps)
    g = C[..., 0] + gr.mu * s
    a = (z / s[..., None])[:, :, None, :] @ gr.Gz[None]
    a = a[:, :, 0, :]
    J = gr.G[None, :, 0, :] + gr.mu * a
    if gr.l1:
        top = np.maximum(g.max(axis=1), 0.0)
        ex = np.exp((g - top[:, None]) / eps)
        den = np.exp(-top / eps) + ex.sum(axis=1)
        val = gr.f_max * (top + eps * np.log(den))
        th = ex / den[:, None]
    else:
        val = gr.f_max * eps * np.logaddexp(0.0, g / eps).sum(axis=1)
        th = expit(g / eps)
    grad = gr.f_max * np.einsum("km,kmc->kc", th, J)
    Jc = J[..., cols]
    ac = a[..., cols]
    if gr.l1:
        tJ = np.einsum("km,kmc->kc", th, Jc)
        H = (np.swapaxes(th[..., None] * Jc, 1, 2) @ Jc - tJ[:, :, None] * tJ[:, None, :]) / eps
    else:
        H = np.swapaxes((th * (1.0 - th) / eps)[..., None] * Jc, 1, 2) @ Jc
    w2 = th * gr.mu / s
    GG = gr.GzTGz[:, cols][:, :, cols]
    nc = GG.shape[1]
    H = H + (w2 @ GG.reshape(len(GG), -1)).reshape(K, nc, nc) - np.swapaxes(w2[..., None] * ac, 1, 2) @ ac
    return val, grad, gr.f_max * H


def _tangent_basis(u):
    """(K, 3, 2) orthonormal bases (b1, b2) of the planes orthogonal to the unit rows of u.

    The branch-free construction of Duff et al. (2017), right-handed: b1 x b2 = u.
    """
    x, y, z = u[:, 0], u[:, 1], u[:, 2]
    sgn = np.where(z >= 0.0, 1.0, -1.0)
    a = -1.0 / (sgn + z)
    b = x * y * a
    return np.stack(
        [np.stack([1.0 + sgn * x * x * a, sgn * b, -sgn * x], axis=1), np.stack([b, sgn + y * y * a, -y], axis=1)], axis=2
    )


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
    by a per-row trust length and backtracked (Armijo).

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
    cols = slice(0, 6) if moves else slice(3, 6)
    free = np.full(K, moves) if free is None else np.asarray(free, dtype=bool)
    row_tol = np.where(free, tol if free_tol is None else free_tol, tol) * gr.f_max
    delta = np.full(K, 1.0)
    act = np.arange(K)
    val_all, grad_all = np.zeros(K), np.zeros((K, 6))
    for it in range(max_iter):
        Wa = W[act]
        fa = free[act]
        val, grad, H = _smooth(gr, Wa, eps, cols)
        val_all[act] = val
        grad_all[act] = grad
        gl = grad[:, 3:]
        Hll = H[:, -3:, -3:]
        Hll += (1e-13 * (Hll[:, 0, 0] + Hll[:, 1, 1] + Hll[:, 2, 2]) + 1e-300)[:, None, None] * _EYE3
        B = None
        if moves:
            B = _tangent_basis(Wa[:, :3] if mode == "sphere" else fixed[act]) * fa[:, None, None]
            Bt = np.swapaxes(B, 1, 2)
            gx = (Bt @ grad[:, :3, None])[..., 0]
            Hxx = Bt @ H[:, :3, :3] @ B
            if mode == "sphere":
                hu = (grad[:, :3] * Wa[:, :3]).sum(1) * fa
                Hxx[:, 0, 0] -= hu
                Hxx[:, 1, 1] -= hu
            Hxl = Bt @ H[:, :3, 3:]
            Y = np.linalg.solve(Hll, np.concatenate([gl[..., None], np.swapaxes(Hxl, 1, 2)], axis=2))
            dx = -_abs_inverse_2x2(Hxx - Hxl @ Y[:, :, 1:], gx - (Hxl @ Y[:, :, :1])[..., 0])
            dl = -(Y[:, :, 0] + (Y[:, :, 1:] @ dx[..., None])[..., 0])
            dec = -(gx * dx).sum(1) - (gl * dl).sum(1)
            d = np.concatenate([dx, dl], axis=1)
        else:
            d = -np.linalg.solve(Hll, gl[..., None])[..., 0]
            dec = -(gl * d).sum(1)
        nd = np.sqrt((d * d).sum(1))
        scale = np.minimum(1.0, delta[act] / np.maximum(nd, 1e-300))
        d *= scale[:, None]
        dec *= scale
        going = np.where(fa, dec > row_tol[act], np.abs(gl).max(axis=1) > gtol * gr.f_max)
        if prune is not None and it >= 8 and np.any(fa):
            # a free row whose Newton model cannot come near the best row's value is
            # converging to a worse local minimum
            going &= ~fa | (val - dec <= val[fa].min() * (1.0 + prune))
        if not np.any(going) or it == max_iter - 1:
            act = act[:0]
            break
        # full steps first; backtracking only where they fail
        trial = _retract(Wa, d, B, mode, _ALPHAS[:1])[:, 0]
        vt = _smooth_value(gr, trial, eps)
        ok = (vt <= val - 0.1 * dec) | ((dec <= 1e-9 * np.abs(val)) & (vt <= val * (1 + 1e-12)))
        step = ok.astype(float)
        back = np.flatnonzero(going & ~ok)
        if len(back):
            tb = _retract(Wa[back], d[back], None if B is None else B[back], mode, _ALPHAS[1:])
            vb = _smooth_value(gr, tb.reshape(-1, 6), eps).reshape(len(back), -1)
            okb = vb <= val[back, None] - 0.1 * _ALPHAS[None, 1:] * dec[back, None]
            fb = okb.any(axis=1)
            first = np.argmax(okb, axis=1)
            step[back] = np.where(fb, _ALPHAS[1:][first], 0.0)
            trial[back[fb]] = tb[fb, first[fb]]
        moved = going & (step > 0)
        W[act[moved]] = trial[moved]
        sd = nd * scale
        delta[act] = np.where(step == 1.0, np.minimum(np.maximum(4.0 * delta[act], 4.0 * sd), 1e3), np.maximum(step * sd, 1e-6))
        act = act[moved]
        if len(act) == 0:
            break
    return W, val_all, grad_all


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


@dataclass(frozen=True, slots=True)
class _Structure:
    """Which constraints of each finger are active at an optimum (internal).

    ``kind[i]``: linf ``"P"`` (f_n = f_max), ``"Z"`` (0 < f_n < f_max, g = 0) or ``"N"``
    (f_n = 0); l1 ``"A"`` (attains the maximum g, share theta) or ``"N"``. ``stick[i]``: the
    finger's force is strictly inside its friction set (its dual z is 0) rather than on the
    cone. Unknowns ("params") per finger: f_n (linf Z) or theta (l1 A), and the friction
    vector w (``nz`` components) when it sticks. The remaining fields are index plans for
    `_kkt`.
    """

    kind: tuple
    stick: tuple
    fn_index: tuple
    w_slice: tuple
    n_par: int
    fn_const: np.ndarray  # (m,) f_n of fingers without an f_n unknown
    free: np.ndarray  # fingers with an f_n unknown, and its column
    free_cols: np.ndarray
    free_slide: np.ndarray  # of those, the sliding ones (bool)
    slide: np.ndarray  # fingers on their cone (not idle)
    stick_idx: np.ndarray  # fingers inside their friction set (not idle)
    w_cols: np.ndarray  # param columns of their w, and positions in (len(stick_idx), 3)
    w_dst: np.ndarray
    JP_const: np.ndarray  # (6, n_par): wrench per unit w
    z_rows: np.ndarray  # (finger, component) of the z = 0 conditions
    z_dW: np.ndarray  # (len(z_rows), 6)
    cn_fingers: np.ndarray  # sticking fingers with an f_n unknown: c_n (- t) = 0

    @staticmethod
    def build(gr, kind, stick):
        G, l1 = gr.G, gr.l1
        fn_index, w_slice, k = [], [], 0
        for kd, st, n in zip(kind, stick, gr.nz):
            free_fn = kd == "A" if l1 else kd == "Z"
            fn_index.append(k if free_fn else None)
            k += free_fn
            w_slice.append(slice(k, k + n) if (st and kd != "N") else None)
            k += n if (st and kd != "N") else 0
        m = len(kind)
        fn_const = np.array([gr.f_max if (kd == "P") else 0.0 for kd in kind])
        free = np.array([i for i in range(m) if fn_index[i] is not None], dtype=int)
        free_cols = np.array([fn_index[i] for i in free], dtype=int)
        free_slide = np.array([not stick[i] for i in free], dtype=bool)
        slide = np.array([i for i in range(m) if kind[i] != "N" and not stick[i]], dtype=int)
        stick_idx = np.array([i for i in range(m) if kind[i] != "N" and stick[i]], dtype=int)
        w_cols, w_dst, z_rows = [], [], []
        JP_const = np.zeros((6, k))
        for q, i in enumerate(stick_idx):
            ws = w_slice[i]
            for j in range(ws.stop - ws.start):
                w_cols.append(ws.start + j)
                w_dst.append(3 * q + j)
                JP_const[:, ws.start + j] = G[i, 1 + j]
                z_rows.append((i, j))
        z_rows = np.array(z_rows, dtype=int).reshape(-1, 2)
        return _Structure(
            tuple(kind), tuple(stick), tuple(fn_index), tuple(w_slice), k,
            fn_const, free, free_cols, free_slide, slide, stick_idx,
            np.array(w_cols, dtype=int), np.array(w_dst, dtype=int), JP_const,
            z_rows, G[z_rows[:, 0], 1 + z_rows[:, 1]] if len(z_rows) else np.zeros((0, 6)),
            np.array([i for i in free if stick[i]], dtype=int),
        )


def _kkt(gr, st, mode, X, fixed):
    """Residuals (K, n) and Jacobians (K, n, n) of the exact conditions for structure ``st``.

    Unknowns X (K, n): ``mode`` "sphere": (u, lam, kappa[, t], params), net force
    ``kappa u``, ``|u| = 1``; "radial": (u, lam, rho[, t], params), net force ``rho a``,
    ``u . a = 1``, ``a = fixed``; "lam": (lam[, t], params), u = fixed, net moment 0 only;
    "chart": (u, lam[, t], params), ``|u| = 1`` and the net force's coordinates along
    ``fixed = (e1, e2, zeta)`` prescribed. ``t`` (l1) is the common g of the active fingers.
    Also returns the net wrench (K, 6) of the finger forces and their normal forces (K, m).
    """
    K, n = X.shape
    G, mu, f_max, l1 = gr.G, gr.mu, gr.f_max, gr.l1
    m = len(G)
    if mode == "lam":
        W = np.concatenate([fixed, X[:, :3]], axis=1)
        o = 3
    else:
        W = X[:, :6]
        o = 6
    s_idx = o
    o += mode in ("sphere", "radial")
    t_idx = o
    o += l1
    p0 = o
    P = X[:, p0:]
    C = (W @ gr.Gt).reshape(K, m, 4)
    z = C[..., 1:]
    nzr = np.maximum(np.sqrt((z * z).sum(2)), 1e-300)
    zh = z / nzr[..., None]
    fn = np.repeat(st.fn_const[None], K, axis=0)
    if len(st.free):
        fn[:, st.free] = P[:, st.free_cols] * (f_max if l1 else 1.0)
    y = np.zeros((K, m, 4))
    y[..., 0] = fn
    sl, sk = st.slide, st.stick_idx
    if len(sl):
        y[:, sl, 1:] = mu * fn[:, sl, None] * zh[:, sl]
    if len(sk):
        wv = np.zeros((K, 3 * len(sk)))
        wv[:, st.w_dst] = P[:, st.w_cols]
        y[:, sk, 1:] = wv.reshape(K, len(sk), 3)
    wr = np.einsum("kmi,mic->kc", y, G)
    JW = np.zeros((K, 6, 6))
    if len(sl):
        zs = zh[:, sl]
        proj = (_EYE3[None, None] - zs[..., :, None] * zs[..., None, :]) * (mu * fn[:, sl] / nzr[:, sl])[..., None, None]
        Gz = gr.Gz[sl]
        JW = np.einsum("mai,kmaj->kij", Gz, proj @ Gz[None])
    JP = np.repeat(st.JP_const[None], K, axis=0)
    rows_r, rows_j = [], []
    if len(st.free):
        dfn = f_max if l1 else 1.0
        f = st.free
        ydir = np.zeros((K, len(f), 4))
        ydir[..., 0] = 1.0
        fs = st.free_slide
        if np.any(fs):
            ydir[:, fs, 1:] = mu * zh[:, f[fs]]
        JP[:, :, st.free_cols] += dfn * np.swapaxes(np.einsum("kfi,fic->kfc", ydir, G[f]), 1, 2)
        if np.any(fs):
            fsl = f[fs]
            rows_r.append(C[:, fsl, 0] + mu * nzr[:, fsl])
            rows_j.append(G[fsl, 0][None] + mu * np.einsum("kfa,fac->kfc", zh[:, fsl], gr.Gz[fsl]))
    if len(st.z_rows):
        rows_r.append(z[:, st.z_rows[:, 0], st.z_rows[:, 1]])
        rows_j.append(np.repeat(st.z_dW[None], K, axis=0))
    if len(st.cn_fingers):
        rows_r.append(C[:, st.cn_fingers, 0])
        rows_j.append(np.repeat(G[st.cn_fingers, 0][None], K, axis=0))
    R = np.zeros((K, n))
    J = np.zeros((K, n, n))
    if mode == "lam":
        R[:, :3] = wr[:, 3:]
        J[:, :3, :3] = JW[:, 3:, 3:]
        J[:, :3, p0:] = JP[:, 3:]
        r = 3
    else:
        R[:, :6] = wr
        J[:, :6, :6] = JW
        J[:, :6, p0:] = JP
        u = W[:, :3]
        if mode == "sphere":
            R[:, :3] -= X[:, [s_idx]] * u
            J[:, :3, :3] -= X[:, s_idx, None, None] * _EYE3
            J[:, :3, s_idx] -= u
            R[:, 6] = (u * u).sum(1) - 1.0
            J[:, 6, :3] = 2.0 * u
            r = 7
        elif mode == "radial":
            R[:, :3] -= X[:, [s_idx]] * fixed
            J[:, :3, s_idx] -= fixed
            R[:, 6] = (u * fixed).sum(1) - 1.0
            J[:, 6, :3] = fixed
            r = 7
        else:  # chart: the 3 force rows become |u| = 1 and two prescribed coordinates
            e1, e2, zeta = fixed
            F, JF = R[:, :3].copy(), J[:, :3, :].copy()
            R[:, 0] = (u * u).sum(1) - 1.0
            J[:, 0, :] = 0.0
            J[:, 0, :3] = 2.0 * u
            R[:, 1] = F @ e1 - zeta[:, 0]
            J[:, 1, :] = np.einsum("c,kcn->kn", e1, JF)
            R[:, 2] = F @ e2 - zeta[:, 1]
            J[:, 2, :] = np.einsum("c,kcn->kn", e2, JF)
            r = 6
    if rows_r:
        Rx = np.concatenate(rows_r, axis=1)
        Jx = np.concatenate(rows_j, axis=1)
        nx = Rx.shape[1]
        R[:, r : r + nx] = Rx
        J[:, r : r + nx, :3] = Jx[..., 3:] if mode == "lam" else Jx[..., :3]
        if mode != "lam":
            J[:, r : r + nx, 3:6] = Jx[..., 3:]
        if l1:
            minus_t = np.zeros(nx, dtype=bool)
            nfs = int(np.sum(st.free_slide)) if len(st.free) else 0
            minus_t[:nfs] = True
            minus_t[nx - len(st.cn_fingers) :] = True
            rt = r + np.flatnonzero(minus_t)
            R[:, rt] -= X[:, [t_idx]]
            J[:, rt, t_idx] = -1.0
        r += nx
    if l1:
        R[:, r] = P[:, st.free_cols].sum(1) - 1.0
        J[:, r, p0 + st.free_cols] = 1.0
        r += 1
    if r != n:
        raise ValueError(f"structure gives {r} conditions for {n} unknowns")
    return R, J, wr, fn


def _solve_rows(J, R):
    """Newton steps J^-1 R for a stack (K, n, n); singular or ill-posed rows get the
    minimum-norm least-squares step (regularised normal equations, batched)."""
    with np.errstate(all="ignore"):
        try:
            d = np.linalg.solve(J, R[..., None])[..., 0]
            if np.all(np.isfinite(d)) and np.all(np.abs(d) < 1e8):
                return d
        except np.linalg.LinAlgError:
            pass
        Jt = np.swapaxes(J, 1, 2)
        N = Jt @ J
        reg = 1e-14 * np.maximum(np.trace(N, axis1=1, axis2=2), 1e-300)
        d = np.linalg.solve(N + reg[:, None, None] * np.eye(J.shape[1]), (Jt @ R[..., None]))[..., 0]
    return np.where(np.isfinite(d), d, 0.0)


def _newton_exact(gr, st, mode, X, fixed, max_iter=8):
    """Newton's method on the exact conditions.

    Returns X, the residual norms (K,) relative to f_max, the net wrenches (K, 6), the normal
    forces (K, m) and the last Jacobians (K, n, n).
    """
    X = X.copy()
    K = len(X)
    res = np.full(K, np.inf)
    wr = np.zeros((K, 6))
    fns = np.zeros((K, len(gr.G)))
    Js = np.zeros((K, X.shape[1], X.shape[1]))
    act = np.arange(K)
    for it in range(max_iter + 1):
        sub = fixed
        if mode == "lam" or mode == "radial":
            sub = fixed[act]
        elif mode == "chart":
            sub = (fixed[0], fixed[1], fixed[2][act])
        R, J, w, f = _kkt(gr, st, mode, X[act], sub)
        r = np.abs(R).max(axis=1) / gr.f_max
        res[act], wr[act], fns[act], Js[act] = np.where(np.isfinite(r), r, np.inf), w, f, J
        going = r >= 1e-14
        if it == max_iter or not np.any(going):
            break
        act, R, J = act[going], R[going], J[going]
        X[act] -= _solve_rows(J, R)
    return X, res, wr, fns, Js


def _classify(gr, W, eps):
    """Finger states read off a smoothed optimum W (6,): (kind, stick, f_n (m,), w (m, 3))."""
    C = gr.G @ W
    cn, z = C[:, 0], C[:, 1:]
    nzr = np.sqrt((z * z).sum(1))
    s = np.sqrt(nzr**2 + eps * eps)
    g = cn + gr.mu * s
    stick = [bool(v < BAND * eps) for v in nzr]
    if gr.l1:
        top = max(float(g.max()), 0.0)
        ex = np.exp((g - top) / eps)
        th = ex / (np.exp(-top / eps) + ex.sum())
        kind = ["A" if gi > g.max() - BAND * eps else "N" for gi in g]
    else:
        th = expit(g / eps)
        kind = ["Z" if abs(gi) < BAND * eps else ("P" if gi > 0 else "N") for gi in g]
    fn = gr.f_max * th
    return kind, stick, fn, gr.mu * fn[:, None] * z / s[:, None]


def _params(gr, st, fn, w):
    """Exact unknowns (n_par,) of structure st from finger normal forces and friction vectors."""
    P = np.zeros(st.n_par)
    for i in range(len(fn)):
        pi, ws = st.fn_index[i], st.w_slice[i]
        if pi is not None:
            P[pi] = fn[i] / gr.f_max if gr.l1 else fn[i]
        if ws is not None:
            P[ws] = w[i, : ws.stop - ws.start]
    return P


def _finger_state(gr, st, W, X, fns, p0):
    """Per finger at an exact solution: g (m,), |z| (m,), f_n (m,), w (m, 3) for one row."""
    C = gr.G @ W
    z = C[:, 1:]
    nzr = np.sqrt((z * z).sum(1))
    g = C[:, 0] + gr.mu * nzr
    w = np.zeros((len(g), 3))
    for i in range(len(g)):
        ws = st.w_slice[i]
        if ws is not None:
            w[i, : ws.stop - ws.start] = X[p0 + ws.start : p0 + ws.stop]
        elif nzr[i] > 0:
            w[i] = gr.mu * fns[i] * z[i] / nzr[i]
    return g, nzr, fns.copy(), w


def _violations(gr, st, g, nzr, fn, w, t, tol=1e-9, primal_only=False):
    """Structure changes that an exact solution asks for (empty list: it is optimal).

    Primal ones first (a force outside its finger's set), then, unless ``primal_only``, dual
    ones (a sign of g disagreeing with the finger's state).
    """
    f_max, primal, dual = gr.f_max, [], []
    for i, kd in enumerate(st.kind):
        if kd != "N" and st.stick[i] and np.linalg.norm(w[i]) > gr.mu * max(fn[i], 0.0) * (1 + tol) + tol * f_max:
            primal.append((i, kd, False))
        if gr.l1:
            if kd == "A" and fn[i] < -tol * f_max:
                primal.append((i, "N", st.stick[i]))
            elif kd == "N" and g[i] > t + tol:
                dual.append((i, "A", st.stick[i]))
        elif kd == "Z" and fn[i] < -tol * f_max:
            primal.append((i, "N", st.stick[i]))
        elif kd == "Z" and fn[i] > f_max * (1 + tol):
            primal.append((i, "P", st.stick[i]))
        elif kd == "P" and g[i] < -tol:
            dual.append((i, "Z", st.stick[i]))
        elif kd == "N" and g[i] > tol:
            dual.append((i, "Z", st.stick[i]))
    if gr.l1 and t < -tol:
        dual.append((None, None, None))
    return primal if primal_only else primal + dual


def _primal_feasible(gr, st, X, fns, p0, tol=1e-9):
    """Rows (K,) whose finger forces lie in the friction sets (sliding ones do by construction)."""
    ok = np.ones(len(X), dtype=bool)
    f_max = gr.f_max
    for i in range(len(gr.G)):
        if st.kind[i] == "N":
            continue
        fn = fns[:, i]
        ok &= (fn >= -tol * f_max) & (fn <= f_max * (1 + tol))
        ws = st.w_slice[i]
        if ws is not None:
            wn = np.sqrt((X[:, p0 + ws.start : p0 + ws.stop] ** 2).sum(1))
            ok &= wn <= gr.mu * np.maximum(fn, 0.0) * (1 + tol) + tol * f_max
    if gr.l1:
        ok &= fns.sum(1) <= f_max * (1 + tol)
    return ok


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


def _inradius(points):
    """Inradius about 0 of the convex hull of points (k, 3).

    Returns the inradius (0 when 0 is not strictly inside), and per facet the outward unit
    normals (f, 3), distances from 0 (f,) and centroids (f, 3); None without a hull.
    """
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

    ``X`` holds the unknowns of `_kkt` ("sphere": u, lam, kappa[, t], params; "lam": lam[, t],
    params), ``value`` the exact H at the dual point, ``point`` the net force of the finger
    forces (a point of W_int), ``isolated`` whether the conditions' Jacobian is regular.
    """

    X: np.ndarray
    W: np.ndarray
    st: _Structure
    value: float
    point: np.ndarray
    isolated: bool


def _polish(gr, W, eps, mode="sphere", a=None, max_changes=4):
    """Exact optimum near the smoothed one W (6,), or None.

    mode "sphere": a KKT point of min h on the sphere; "lam": the support point in the fixed
    direction ``W[:3]``; "radial": the boundary point along ``a`` (3,), the dual point having
    ``u . a = 1``. The finger states read off the smoothed solution fix a square system
    (`_kkt`); after Newton's method, a finger whose force leaves its bounds or whose dual sign
    disagrees is moved to the neighbouring state and the system solved again.
    """
    kind, stick, fn, w = _classify(gr, W, eps)
    _, grad, _ = _smooth(gr, W[None], eps, slice(0, 0))
    kappa = float(grad[0, :3] @ W[:3])
    C = gr.G @ W
    t = float((C[:, 0] + gr.mu * np.sqrt((C[:, 1:] ** 2).sum(1))).max())
    if mode == "radial":
        kappa = float(grad[0, :3] @ a)
    sphere = mode != "lam"
    p0 = (7 if sphere else 3) + gr.l1
    fixed = {"sphere": None, "radial": None if a is None else a[None], "lam": W[None, :3]}[mode]
    for _ in range(max_changes + 1):
        if all(k == "N" for k in kind):
            return None
        st = _Structure.build(gr, kind, stick)
        head = [W, [kappa]] if sphere else [W[3:]]
        X = np.concatenate(head + [[t] if gr.l1 else [], _params(gr, st, fn, w)])[None]
        X, res, wr, fns, Js = _newton_exact(gr, st, mode, X, fixed)
        if not res[0] < 1e-10:
            return None
        W = X[0, :6] if sphere else np.concatenate([W[:3], X[0, :3]])
        t = float(X[0, p0 - 1]) if gr.l1 else 0.0
        g, nzr, fn, w = _finger_state(gr, st, W, X[0], fns[0], p0)
        changes = _violations(gr, st, g, nzr, fn, w, t)
        if not changes:
            value = float(_exact_value(gr, W[None])[0])
            target = float(X[0, 6]) if sphere else float(wr[0, :3] @ W[:3])
            if not np.isfinite(value) or abs(value - target) > 1e-9 * gr.f_max:
                return None
            sv = np.linalg.svd(Js[0], compute_uv=False)
            return _Optimum(X=X[0], W=W, st=st, value=value, point=wr[0, :3], isolated=bool(sv[-1] > 1e-7 * sv[0]))
        i, new_kind, new_stick = changes[0]
        if i is None:
            return None
        kind, stick = list(st.kind), list(st.stick)
        kind[i], stick[i] = new_kind, new_stick
        fn[i] = min(max(fn[i], 0.0), gr.f_max)
    return None


def _chart_points(gr, opt, dz, switches=1):
    """Points of W_int on the boundary around an exact minimiser.

    dz (k, 2): offsets of the net force from the minimiser's along a basis (e1, e2) of the
    plane orthogonal to u*. Each point solves the exact conditions with those two coordinates
    prescribed (Newton's method from a first-order prediction), first with the minimiser's
    finger states; where the finger forces leave their sets, the offending finger moves to
    the neighbouring state (at most ``switches`` times). Points still outside are dropped.
    Returns the points (j, 3) and which offsets gave one (k,) bool.
    """
    l1 = gr.l1
    B = _tangent_basis(opt.W[None, :3])[0]
    e1, e2 = B[:, 0], B[:, 1]
    p0 = 6 + l1
    X = opt.X
    Xc = np.concatenate([X[:6], X[7 : 7 + l1], X[7 + l1 :]])[None]
    z0 = np.array([[opt.point @ e1, opt.point @ e2]])
    zeta = z0 + dz
    _, J, _, _ = _kkt(gr, opt.st, "chart", Xc, (e1, e2, z0))
    sens = np.linalg.lstsq(J[0], np.eye(J.shape[1])[:, 1:3], rcond=1e-12)[0]  # dX / dzeta
    groups = {opt.st.kind + opt.st.stick: (opt.st, np.arange(len(dz)), Xc + dz @ sens.T)}
    out, done = [], np.zeros(len(dz), dtype=bool)
    for rnd in range(switches + 1):
        nxt = {}
        for st, idx, X0 in groups.values():
            Xs, res, wr, fns, _ = _newton_exact(gr, st, "chart", X0, (e1, e2, zeta[idx]), max_iter=5)
            conv = res < 1e-10
            ok = conv & _primal_feasible(gr, st, Xs, fns, p0)
            out.append(wr[ok, :3])
            done[idx[ok]] = True
            if rnd == switches:
                continue
            for r in np.flatnonzero(conv & ~ok):
                W = Xs[r, :6]
                t = float(Xs[r, 6]) if l1 else 0.0
                g, nzr, fn, w = _finger_state(gr, st, W, Xs[r], fns[r], p0)
                change = next((c for c in _violations(gr, st, g, nzr, fn, w, t, primal_only=True)), None)
                if change is None or change[0] is None:
                    continue
                i, kd, sk = change
                kind, stick = list(st.kind), list(st.stick)
                kind[i], stick[i] = kd, sk
                fn[i] = min(max(fn[i], 0.0), gr.f_max)
                key = tuple(kind) + tuple(stick)
                st2 = nxt[key][0] if key in nxt else _Structure.build(gr, kind, stick)
                x = np.concatenate([W, [t] if l1 else [], _params(gr, st2, fn, w)])
                if key in nxt:
                    nxt[key] = (st2, np.r_[nxt[key][1], idx[r]], np.vstack([nxt[key][2], x]))
                else:
                    nxt[key] = (st2, np.array([idx[r]]), x[None])
        groups = nxt
        if not groups:
            break
    return np.concatenate(out), done


def _rings(radii, per_ring):
    """(len(radii) * per_ring, 2) points on concentric circles, alternate rings rotated."""
    out = []
    for k, r in enumerate(radii):
        ang = 2 * np.pi * (np.arange(per_ring) + 0.5 * (k % 2)) / per_ring
        out.append(r * np.stack([np.cos(ang), np.sin(ang)], axis=1))
    return np.concatenate(out)


def _support_points(gr, dirs, duals, eps=1e-4):
    """Points of W_int maximising u . x for unit directions dirs (k, 3), and upper bounds.

    Smoothed solves warm-started from the nearest known dual points (n, 6), through the
    smoothing levels ``SUPPORT_LEVELS`` down to ``eps`` (the points then lie within about
    ``eps * f_max`` per finger of the boundary). Returns
    points (j, 3), the exact support values (k,) (upper bounds of Q) and the dual points.
    """
    lam0 = duals[np.argmax(duals[:, :3] @ dirs.T, axis=0), 3:]
    W = np.concatenate([dirs, lam0], axis=1)
    for level in SUPPORT_LEVELS:
        W, _, grad = _newton_smooth(gr, W, level, "lam", max_iter=4 if level > eps else 20)
        if level <= eps:
            break
    return _valid_points(gr, grad), _exact_value(gr, W), W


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

        Smooths at EPS_COARSE (unless ``smoothed``) and polishes the best row (with
        ``all_minima``, also the rows in other directions within CHART_SPAN of it); where no
        structure verifies, smooths further (EPS_CLASSIFY) and tries again.
        """
        gr = self.gr
        found = []
        for level, eps in enumerate(((EPS_COARSE,) + EPS_CLASSIFY) if eps_levels is None else eps_levels):
            if level or not smoothed:
                W, _, grad = _newton_smooth(gr, W, eps, "sphere", free_tol=1e-4 if level == 0 else 1e-6, max_iter=30, prune=0.2)
                ex = self.offer(W, grad)
            else:
                ex = self.offer(W)
            if self.best_val <= ZERO_TOL * gr.f_max:
                return
            # the best row, then rows in other directions within CHART_SPAN (other minima
            # the lower bound needs) when all_minima, else only while nothing verified
            for k in np.argsort(ex, kind="stable"):
                if ex[k] > ex.min() * (1 + CHART_SPAN):
                    break
                u = W[k, :3] / np.linalg.norm(W[k, :3])
                if any(u @ o.W[:3] > np.cos(0.05) for o in found + self.optima):
                    continue
                if found and not self.all_minima:
                    break
                cand = _polish(gr, W[k], eps)
                if cand is not None:
                    found.append(cand)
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
    W0 = np.concatenate([_COARSE, np.zeros_like(_COARSE)], axis=1)
    W0, val0, _ = _newton_smooth(gr, W0, EPS_COARSE, "lam", max_iter=COARSE_STEPS)
    coarse = S.offer(W0)
    S.local(W0[_local_minima(val0, SEARCH_STARTS)])
    k = int(np.argmin(coarse))
    if S.best_val > ZERO_TOL * gr.f_max and (coarse[k] < S.best_val * (1 - 1e-9) or S.optimum() is None):
        S.local(W0[[k]])
    S.coarse = W0
    return S


def _lower_bound(gr, S, tol):
    """q_lower: the inradius of the hull of the points of W_int, refined where it falls short.

    Around each verified minimum within CHART_SPAN of the best, boundary points of its
    structure on rings (`_chart_points`). Then, up to MAX_BRACKET_ROUNDS times, for the
    facets closer than ``q_upper * (1 - tol)``: near a known minimum, the boundary point above
    the facet's centroid; elsewhere the support points in the facets' normal directions, and
    where those come within CHART_SPAN of the best value, a local search there (another
    minimum gets its own rings). The search state S is updated (a better
    minimum found here lowers its best value).
    """
    charted = []

    def chart_new():
        out = []
        for o in sorted(S.optima, key=lambda o: o.value):
            if len(charted) >= CHART_MAX:
                break
            if o.value <= S.best_val * (1 + CHART_SPAN) and not any(o is c for c in charted):
                charted.append(o)
                radii = o.value * np.array(CHART_RADII)
                radii[0] = 2.0 * np.sqrt(tol) * o.value
                out.append(_chart_points(gr, o, _rings(radii, CHART_PER_RING))[0])
        return out

    W0, _, grad = _newton_smooth(gr, S.coarse, EPS_COARSE, "lam", max_iter=25)
    S.offer(W0, grad)
    pts = np.concatenate(S.points + chart_new())
    q_lower, normals, dist, centroids = _inradius(pts)
    isolated = all(o.isolated for o in charted)
    for _ in range(MAX_BRACKET_ROUNDS if isolated else 0):
        target = S.best_val * (1 - tol)
        if normals is None or q_lower >= target:
            break
        bad = np.argsort(dist)[:16]
        bad = bad[dist[bad] < target]
        new, far = [], np.ones(len(bad), dtype=bool)
        for o in charted:
            near = far & ((normals[bad] @ o.W[:3]) > np.cos(NEAR_ANGLE))
            if np.any(near):
                B = _tangent_basis(o.W[None, :3])[0]
                cp, done = _chart_points(gr, o, (centroids[bad[near]] - o.point) @ B)
                new.append(cp)
                far[np.flatnonzero(near)[done]] = False
        if np.any(far):
            dirs = normals[bad[far]]
            sp, values, Ws = _support_points(gr, dirs, np.concatenate(S.duals))
            new.append(sp)
            S.duals.append(Ws)
            low = values < S.best_val * (1 + CHART_SPAN)
            if np.any(low):  # near another minimum: find it, then ring it too
                n_opt = len(S.optima)
                S.local(Ws[low])
                new += chart_new() + S.points[-1:]
                if len(S.optima) == n_opt and np.any(values[low] < S.best_val):
                    S.offer(Ws[low])
        pts = np.concatenate([pts] + new)
        q_lower, normals, dist, centroids = _inradius(pts)
        isolated = all(o.isolated for o in charted)
        if not isolated:
            break
    return min(q_lower, S.best_val), isolated


def _quality(gr, tol):
    S = _minimise(gr, all_minima=tol < 1.0)
    u_best = S.best_W[:3] / np.linalg.norm(S.best_W[:3])
    if S.best_val <= ZERO_TOL * gr.f_max:
        where = np.round(-u_best, 6).tolist()
        return Quality(0.0, 0.0, 0.0, -u_best, f"no zero-moment force resists gravity along {where}")
    if tol >= 1.0:  # no bracket asked for: the points met so far
        q_lower, isolated = min(_inradius(np.concatenate(S.points))[0], S.best_val), True
    else:
        q_lower, isolated = _lower_bound(gr, S, tol)
    q_upper = S.best_val
    u_best = S.best_W[:3] / np.linalg.norm(S.best_W[:3])
    reason = None
    if tol >= 1.0:
        reason = "bracket not refined (tol >= 1)" if q_lower < q_upper * (1 - 1e-6) else None
    elif q_lower < q_upper * (1 - tol):
        if not isolated:
            reason = "minimisers form a curve of directions (e.g. a circle): the lower bound converges slowly and was capped"
        elif S.optimum() is None:
            reason = "no exact optimum verified: q is the best support value found"
        else:
            reason = f"lower bound capped after {MAX_BRACKET_ROUNDS} refinement rounds"
    return Quality(float(q_upper), float(q_lower), float(q_upper), -u_best, reason)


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
        Relative width aimed at for the bracket ``[q_lower, q_upper]``. ``tol >= 1`` skips
        refining the lower bound: ``q`` alone (the same digits when the search finds the
        global minimum, as it does unless two minima lie close in a valley), in about a
        third of the time.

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
    gr = _make_grasp(points, normals, _default_t1(normals), e_n, center, mu, f_max, l1)
    return _radial(gr, -d)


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
            opt = _polish(gr, W[0], eps, mode="radial", a=a)
            if opt is not None:
                return float(min(opt.point @ a, opt.value))
    # no structure verified: the dual value at the finest smoothing (within ~1e-8 f_max)
    return float(best)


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
