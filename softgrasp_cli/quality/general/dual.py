"""The smoothed dual ``H_eps`` and its damped, saddle-free Newton minimisation
(docs/quality.md, "Search").

``max(0, g)`` becomes a softplus (linf) or a log-sum-exp (l1) and ``|z|`` becomes
``sqrt(|z|^2 + eps^2)``; the gradient is then a net wrench of finger forces strictly inside
the friction sets, so where its moment part vanishes its force part is a point of ``W_int``.
"""

from __future__ import annotations

import numpy as np
from scipy.special import expit

from ...compiled import kernel
from .grasp import TINY

#: Net-moment residual, relative to f_max, below which a smoothed maximiser counts as a point
#: of W_int (rounding level; the residual of a converged Newton solve is ~1e-15).
MOMENT_TOL = 1e-11
#: Newton decrement (relative to f_max) below which a row that moves u stops, and net moment
#: (relative to f_max) below which a row with u fixed stops: rounding, by default.
DECREMENT_TOL = 1e-15
MOMENT_STOP = 1e-13
#: Newton steps at most, by default.
NEWTON_STEPS = 40
#: Ridge (relative to the trace) on the lam block of the Hessian: it is singular where a
#: finger's set is flat (point contacts, fingers on a line).
HESS_RIDGE = 1e-13
#: With ``prune``, free rows are first compared after this many steps (earlier, their values
#: say little about the minimum they are heading for).
PRUNE_AFTER = 8
#: Armijo's sufficient decrease: a step is accepted when it gains this share of its
#: predicted decrement, or, where the decrement is below FLAT_DECREMENT of the value (at
#: rounding), when the value rises by no more than FLAT_RISE of itself.
ARMIJO = 0.1
FLAT_DECREMENT = 1e-9
FLAT_RISE = 1e-12
#: Trust length of a row's step: at first, growth on success (of the length and of the step
#: taken), cap, shrink of the step on failure, and the length below which a row stops.
TRUST_START = 1.0
TRUST_GROW = 4.0
TRUST_MAX = 1e3
TRUST_SHRINK = 0.25
TRUST_END = 1e-9
#: Eigenvalues of the reduced curvature in u are floored at this share of its scale (a
#: saddle-free step must not be infinite along a flat direction).
EIGEN_FLOOR = 1e-12


def smooth(gr, W, eps):
    """H_eps (K,) and its gradient (K, 6) at dual points W (K, 6) (its Hessian too, row by
    row, in the compiled `_smooth_row`).

    The gradient is a net wrench of finger forces strictly inside the friction sets (forces
    ``f_max * theta`` along ``(1, mu z / s)``), so where its moment part vanishes its force
    part is a point of ``W_int``.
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
    y = np.empty((K, m, 4))
    y[..., 0] = th
    y[..., 1:] = (th * mu / s)[..., None] * z
    return val, gr.f_max * (y.reshape(K, 4 * m) @ gr.Gf)


def smoothed_forces(gr, W, eps):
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


def valid_points(gr, grad):
    """Force parts of smoothed gradients whose net moment vanishes: points of W_int."""
    ok = np.all(np.isfinite(grad), axis=1) & (np.abs(grad[:, 3:]).max(axis=1) <= MOMENT_TOL * gr.f_max)
    return grad[ok, :3]


def newton(gr, W, eps, mode, fixed=None, tol=DECREMENT_TOL, gtol=MOMENT_STOP, max_iter=NEWTON_STEPS, prune=None,
           free_tol=None):
    """Minimise H_eps by damped Newton steps, batched over rows of W (K, 6).

    mode ``"lam"``: over lam, u fixed; ``"radial"``: over (u, lam) with ``u . a = 1``,
    ``a = fixed`` (K, 3); ``"sphere"``: over (u, lam) with ``|u| = 1``. On the sphere the
    curvature in u, reduced over lam (a 2 x 2 Schur complement), has its eigenvalues replaced
    by their absolute values (saddle-free Newton). With u fixed a row stops when its
    lam-gradient (the net moment) is below ``gtol * f_max``; with u moving, when its Newton
    decrement is below ``tol * f_max`` (``free_tol`` if given); a row without an acceptable
    step stops too. With ``prune`` (u moving), after PRUNE_AFTER steps a row stops when its
    value less its decrement exceeds the best row's value by that fraction (it is heading
    for a worse minimum). Steps are capped by a per-row trust length; a step is accepted when
    it passes Armijo's test, and a rejected step only shrinks the trust length. The loop is
    compiled (`_newton_rows`): at these sizes numpy's per-call cost, not arithmetic, would
    be the cost.

    Returns
    -------
    W : (K, 6) float
        Final dual points.
    val : (K,) float
        H_eps there.
    grad : (K, 6) float
        Its gradient: net force and moment of finger forces inside the friction sets.
    """
    W = np.array(W, dtype=float, order="C")
    a = np.zeros((len(W), 3)) if fixed is None else np.ascontiguousarray(fixed, dtype=float)
    row_tol = (tol if free_tol is None else free_tol) * gr.f_max
    val, grad = _newton_rows(gr.G, gr.GtG, gr.mu, gr.f_max, gr.l1, W, float(eps), _MODES[mode], a, row_tol,
                             gtol * gr.f_max, int(max_iter), -1.0 if prune is None else float(prune))
    return W, val, grad


#: The modes of `newton`, as the compiled loop takes them.
_MODES = {"lam": 0, "radial": 1, "sphere": 2}


@kernel
def _smooth_row(G, GtG, mu, f_max, l1, w, eps, grad, H, first):
    """H_eps at one dual point w (6,): returns the value and fills its gradient (6,) and
    Hessian (6, 6) (the value and gradient of `smooth`, one row).

    Per finger the Hessian is ``G^T M G`` with ``M`` (4, 4) ``a j j^T + b (P - zh zh^T)``,
    ``j = (1, mu zh)``, ``zh = z / s``, ``P`` the projection on the friction components; for
    l1 less the outer product of the gradient over ``f_max eps`` (the log-sum-exp's
    coupling of the fingers). It is summed as ``a jg jg^T + b (GtG - gz gz^T)``
    (``jg = G^T j``, ``gz`` the friction rows' ``G^T zh``, ``GtG`` theirs ``G^T G``), upper
    triangle only; for l1 the first term and the coupling together as the weighted
    covariance of the ``jg`` (``sum th_i (jg_i - gbar)(jg_i - gbar)^T + th_0 gbar gbar^T``
    over ``eps``, ``th_0`` the share of the zero force): both sums of positive terms, where
    their difference would cancel to rounding at small eps. Only the block ``H[first:,
    first:]`` is filled (``first`` 3: the lam block, all that a step over lam alone needs).
    """
    m = G.shape[0]
    C = np.empty((m, 4))
    s = np.empty(m)
    th = np.empty(m)
    for i in range(m):
        for r in range(4):
            acc = 0.0
            for j in range(6):
                acc += G[i, r, j] * w[j]
            C[i, r] = acc
        s[i] = np.sqrt(C[i, 1] ** 2 + C[i, 2] ** 2 + C[i, 3] ** 2 + eps * eps)
    g = np.empty(m)
    for i in range(m):
        g[i] = C[i, 0] + mu * s[i]
    value, th0 = smoothed_shares(g, eps, l1, th)
    val = f_max * value
    for j in range(6):
        grad[j] = 0.0
        for k in range(j, 6):
            H[j, k] = 0.0 if j >= first else np.nan
    gz = np.empty(6)
    jg = np.empty((m, 6))
    for i in range(m):
        for j in range(6):
            gz[j] = (G[i, 1, j] * C[i, 1] + G[i, 2, j] * C[i, 2] + G[i, 3, j] * C[i, 3]) / s[i]
            jg[i, j] = G[i, 0, j] + mu * gz[j]
            grad[j] += th[i] * jg[i, j]
        a = 0.0 if l1 else th[i] * (1.0 - th[i]) / eps
        b = th[i] * mu / s[i]
        for j in range(first, 6):
            for k in range(j, 6):
                H[j, k] += f_max * (a * jg[i, j] * jg[i, k] + b * (GtG[i, j, k] - gz[j] * gz[k]))
    if l1:
        c = f_max / eps
        for i in range(m):
            for j in range(first, 6):
                dj = jg[i, j] - grad[j]
                for k in range(j, 6):
                    H[j, k] += c * th[i] * dj * (jg[i, k] - grad[k])
        for j in range(first, 6):
            for k in range(j, 6):
                H[j, k] += c * th0 * grad[j] * grad[k]
    for j in range(6):
        grad[j] *= f_max
        for k in range(j):
            H[j, k] = H[k, j]
    return val


@kernel
def smoothed_shares(g, eps, l1, th):
    """The fingers' smoothed shares of f_max at their g (m,): fills th (m,) (the softplus's
    slope, linf; the log-sum-exp's weights, l1) and returns H_eps / f_max there and, for l1,
    the share of the zero force (0 for linf)."""
    m = g.shape[0]
    if l1:
        top = 0.0
        for i in range(m):
            top = max(top, g[i])
        den = np.exp(-top / eps)
        for i in range(m):
            th[i] = np.exp((g[i] - top) / eps)
            den += th[i]
        for i in range(m):
            th[i] /= den
        return top + eps * np.log(den), np.exp(-top / eps) / den
    acc = 0.0
    for i in range(m):
        x = g[i] / eps
        e = np.exp(-abs(x))  # one exponential for the softplus and its slope
        acc += max(x, 0.0) + np.log1p(e)
        th[i] = 1.0 / (1.0 + e) if x >= 0.0 else e / (1.0 + e)
    return eps * acc, 0.0


@kernel
def solve_lu(A, b, x):
    """x = A^-1 b for a square A (Gaussian elimination, partial pivoting); A and b are
    overwritten. Returns False (x nan) where a pivot vanishes: the caller decides."""
    n = A.shape[0]
    for c in range(n):
        p = c
        for r in range(c + 1, n):
            if abs(A[r, c]) > abs(A[p, c]):
                p = r
        if A[p, c] == 0.0:
            x[:] = np.nan
            return False
        if p != c:
            for k in range(n):
                A[c, k], A[p, k] = A[p, k], A[c, k]
            b[c], b[p] = b[p], b[c]
        for r in range(c + 1, n):
            f = A[r, c] / A[c, c]
            if f != 0.0:
                for k in range(c, n):
                    A[r, k] -= f * A[c, k]
                b[r] -= f * b[c]
    for r in range(n - 1, -1, -1):
        acc = b[r]
        for k in range(r + 1, n):
            acc -= A[r, k] * x[k]
        x[r] = acc / A[r, r]
    return True


@kernel
def tangent_row(u, B):
    """The tangent basis of `frames.tangent_basis` for one unit u (3,), into B (3, 2)."""
    sgn = 1.0 if u[2] >= 0.0 else -1.0
    a = -1.0 / (sgn + u[2])
    b = u[0] * u[1] * a
    B[0, 0] = 1.0 + sgn * u[0] * u[0] * a
    B[1, 0] = sgn * b
    B[2, 0] = -sgn * u[0]
    B[0, 1] = b
    B[1, 1] = sgn + u[1] * u[1] * a
    B[2, 1] = -u[1]


@kernel
def _direction(H, grad, w, B, mode, d):
    """The Newton step d (5,) of one row (lam only: d[2:]) and its decrement, as `newton`
    describes (saddle-free in u on the sphere)."""
    Hll = np.empty((3, 3))
    ridge = HESS_RIDGE * (H[3, 3] + H[4, 4] + H[5, 5]) + TINY
    for r in range(3):
        for c in range(3):
            Hll[r, c] = H[3 + r, 3 + c] + (ridge if r == c else 0.0)
    gl = grad[3:]
    if mode == 0:
        rhs = -gl.copy()
        x = np.empty(3)
        solve_lu(Hll, rhs, x)
        d[0] = d[1] = 0.0
        d[2:] = x
        return -(gl[0] * x[0] + gl[1] * x[1] + gl[2] * x[2])
    gx = np.empty(2)
    Hxx = np.empty((2, 2))
    Hxl = np.empty((2, 3))
    for p in range(2):
        gx[p] = B[0, p] * grad[0] + B[1, p] * grad[1] + B[2, p] * grad[2]
        for q in range(2):
            acc = 0.0
            for r in range(3):
                for c in range(3):
                    acc += B[r, p] * H[r, c] * B[c, q]
            Hxx[p, q] = acc
        for c in range(3):
            Hxl[p, c] = B[0, p] * H[0, 3 + c] + B[1, p] * H[1, 3 + c] + B[2, p] * H[2, 3 + c]
    if mode == 2:
        hu = grad[0] * w[0] + grad[1] * w[1] + grad[2] * w[2]
        Hxx[0, 0] -= hu
        Hxx[1, 1] -= hu
    Y = np.empty((3, 3))
    col = np.empty(3)
    A = np.empty((3, 3))
    for k in range(3):
        for r in range(3):
            col[r] = gl[r] if k == 0 else Hxl[k - 1, r]
        A[:, :] = Hll
        x = Y[:, k]
        solve_lu(A, col, x)
        Y[:, k] = x
    S = np.empty((2, 2))
    rr = np.empty(2)
    for p in range(2):
        rr[p] = gx[p] - (Hxl[p, 0] * Y[0, 0] + Hxl[p, 1] * Y[1, 0] + Hxl[p, 2] * Y[2, 0])
        for q in range(2):
            S[p, q] = Hxx[p, q] - (Hxl[p, 0] * Y[0, 1 + q] + Hxl[p, 1] * Y[1, 1 + q] + Hxl[p, 2] * Y[2, 1 + q])
    a, b, c = S[0, 0], S[0, 1], S[1, 1]
    mid = 0.5 * (a + c)
    rad = np.hypot(0.5 * (a - c), b)
    phi = 0.5 * np.arctan2(2.0 * b, a - c)
    cs, sn = np.cos(phi), np.sin(phi)
    floor = EIGEN_FLOOR * (abs(mid) + rad) + TINY
    e1 = max(abs(mid + rad), floor)
    e2 = max(abs(mid - rad), floor)
    p1 = (cs * rr[0] + sn * rr[1]) / e1
    p2 = (-sn * rr[0] + cs * rr[1]) / e2
    d[0] = -(cs * p1 - sn * p2)
    d[1] = -(sn * p1 + cs * p2)
    for r in range(3):
        d[2 + r] = -(Y[r, 0] + Y[r, 1] * d[0] + Y[r, 2] * d[1])
    return -(gx[0] * d[0] + gx[1] * d[1]) - (gl[0] * d[2] + gl[1] * d[3] + gl[2] * d[4])


@kernel
def _newton_rows(G, GtG, mu, f_max, l1, W, eps, mode, a, row_tol, moment_tol, max_iter, prune):
    """The loop of `newton` over rows of W (K, 6), updated in place; returns H_eps (K,)
    and its gradients (K, 6). ``mode`` 0 lam, 1 radial (u . a = 1), 2 sphere; ``prune``
    < 0 for none."""
    K = W.shape[0]
    val = np.empty(K)
    grad = np.empty((K, 6))
    H = np.empty((K, 6, 6))
    Bs = np.zeros((K, 3, 2))
    delta = np.full(K, TRUST_START)
    active = np.ones(K, dtype=np.bool_)
    going = np.zeros(K, dtype=np.bool_)
    D = np.zeros((K, 5))
    dec = np.zeros(K)
    nd = np.zeros(K)
    scale = np.zeros(K)
    trial = np.empty(6)
    gt = np.empty(6)
    Ht = np.empty((6, 6))
    first = 3 if mode == 0 else 0  # over lam alone, only the lam block of the Hessian is used
    for k in range(K):
        if mode == 1:
            tangent_row(a[k], Bs[k])
        val[k] = _smooth_row(G, GtG, mu, f_max, l1, W[k], eps, grad[k], H[k], first)
    for it in range(max_iter):
        vmin = np.inf
        for k in range(K):
            if mode == 2:
                tangent_row(W[k, :3], Bs[k])
            dec[k] = _direction(H[k], grad[k], W[k], Bs[k], mode, D[k])
            n2 = 0.0
            for j in range(5):
                n2 += D[k, j] * D[k, j]
            nd[k] = np.sqrt(n2)
            scale[k] = min(1.0, delta[k] / max(nd[k], TINY))
            for j in range(5):
                D[k, j] *= scale[k]
            dec[k] *= scale[k]
            if mode == 0:
                gm = max(abs(grad[k, 3]), abs(grad[k, 4]), abs(grad[k, 5]))
                going[k] = active[k] and gm > moment_tol
            else:
                going[k] = active[k] and dec[k] > row_tol
            if active[k]:
                vmin = min(vmin, val[k])
        if prune >= 0.0 and mode != 0 and it >= PRUNE_AFTER and vmin < np.inf:
            # a row whose Newton model cannot come near the best row's value is converging
            # to a worse local minimum
            for k in range(K):
                going[k] = going[k] and val[k] - dec[k] <= vmin * (1.0 + prune)
        if it == max_iter - 1 or not going.any():
            break
        for k in range(K):
            if not going[k]:
                continue
            if mode == 0:
                trial[:3] = W[k, :3]
                for j in range(3):
                    trial[3 + j] = W[k, 3 + j] + D[k, 2 + j]
            else:
                for j in range(3):
                    trial[j] = W[k, j] + Bs[k, j, 0] * D[k, 0] + Bs[k, j, 1] * D[k, 1]
                    trial[3 + j] = W[k, 3 + j] + D[k, 2 + j]
                if mode == 2:
                    nu = np.sqrt(trial[0] ** 2 + trial[1] ** 2 + trial[2] ** 2)
                    for j in range(3):
                        trial[j] /= nu
            vt = _smooth_row(G, GtG, mu, f_max, l1, trial, eps, gt, Ht, first)
            ok = vt <= val[k] - ARMIJO * dec[k] or (dec[k] <= FLAT_DECREMENT * abs(val[k])
                                                    and vt <= val[k] * (1 + FLAT_RISE))
            sd = nd[k] * scale[k]
            if ok:
                W[k] = trial
                val[k] = vt
                grad[k] = gt
                H[k] = Ht
                delta[k] = min(max(TRUST_GROW * delta[k], TRUST_GROW * sd), TRUST_MAX)
            else:
                delta[k] = TRUST_SHRINK * sd
            active[k] = ok or delta[k] > TRUST_END
        for k in range(K):
            active[k] = active[k] and going[k]
    return val, grad
