"""The smoothed dual ``H_eps`` and its damped, saddle-free Newton minimisation
(docs/quality.md, "Search").

``max(0, g)`` becomes a softplus (linf) or a log-sum-exp (l1) and ``|z|`` becomes
``sqrt(|z|^2 + eps^2)``; the gradient is then a net wrench of finger forces strictly inside
the friction sets, so where its moment part vanishes its force part is a point of ``W_int``.
"""

from __future__ import annotations

import numpy as np
from scipy.special import expit

from ...frames import tangent_basis
from .grasp import EYE3, TINY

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


def smooth(gr, W, eps, hess=None):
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
    M[..., 1:, 1:] += b[..., None, None] * (EYE3 - zh[..., :, None] * zh[..., None, :])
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
    for a worse minimum). Steps are capped by a per-row trust length; the step is evaluated
    with its derivatives (they serve the next step when it is accepted, Armijo) and a
    rejected step only shrinks the trust length (the retry needs no evaluation of its own).
    All rows are evaluated at every step (numpy calls, not arithmetic, are the cost at these
    sizes); stopped rows keep their point.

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
    row_tol = (tol if free_tol is None else free_tol) * gr.f_max
    delta = np.full(K, TRUST_START)
    active = np.ones(K, dtype=bool)
    B = None
    if moves and not sphere:
        B = tangent_basis(fixed)
    val, grad, H = smooth(gr, W, eps, hess)
    for it in range(max_iter):
        gl = grad[:, 3:]
        Hll = H[:, 3:, 3:] if moves else H
        Hll = Hll + (HESS_RIDGE * (Hll[:, 0, 0] + Hll[:, 1, 1] + Hll[:, 2, 2]) + TINY)[:, None, None] * EYE3
        if moves:
            if sphere:
                B = tangent_basis(W[:, :3])
            Bt = np.swapaxes(B, 1, 2)
            gx = (Bt @ grad[:, :3, None])[..., 0]
            Hxx = Bt @ H[:, :3, :3] @ B
            if sphere:
                hu = (grad[:, :3] * W[:, :3]).sum(1)
                Hxx[:, 0, 0] -= hu
                Hxx[:, 1, 1] -= hu
            Hxl = Bt @ H[:, :3, 3:]
            rhs = np.empty((K, 3, 3))
            rhs[:, :, 0] = gl
            rhs[:, :, 1:] = np.swapaxes(Hxl, 1, 2)
            Y = np.linalg.solve(Hll, rhs)
            dx = -_abs_inverse_2x2(Hxx - Hxl @ Y[:, :, 1:], gx - (Hxl @ Y[:, :, :1])[..., 0])
            dl = -(Y[:, :, 0] + (Y[:, :, 1:] @ dx[..., None])[..., 0])
            dec = -(gx * dx).sum(1) - (gl * dl).sum(1)
            d = np.concatenate([dx, dl], axis=1)
        else:
            d = -np.linalg.solve(Hll, gl[..., None])[..., 0]
            dec = -(gl * d).sum(1)
        nd = np.sqrt((d * d).sum(1))
        scale = np.minimum(1.0, delta / np.maximum(nd, TINY))
        d *= scale[:, None]
        dec *= scale
        if moves:
            going = active & (dec > row_tol)
        else:
            going = active & (np.abs(gl).max(axis=1) > gtol * gr.f_max)
        if prune is not None and moves and it >= PRUNE_AFTER and active.any():
            # a row whose Newton model cannot come near the best row's value is converging
            # to a worse local minimum
            going &= ~active | (val - dec <= val[active].min() * (1.0 + prune))
        if it == max_iter - 1 or not going.any():
            break
        trial = _step(W, d, B, mode)
        vt, gt, Ht = smooth(gr, trial, eps, hess)
        ok = going & ((vt <= val - ARMIJO * dec) | ((dec <= FLAT_DECREMENT * np.abs(val)) & (vt <= val * (1 + FLAT_RISE))))
        # trust region: a rejected step shrinks the row's trust length (its point and
        # derivatives are kept, so the retry costs no evaluation of its own)
        m2 = ok[:, None]
        W = np.where(m2, trial, W)
        val = np.where(ok, vt, val)
        grad = np.where(m2, gt, grad)
        H = np.where(m2[:, :, None], Ht, H)
        sd = nd * scale
        delta = np.where(ok, np.minimum(np.maximum(TRUST_GROW * delta, TRUST_GROW * sd), TRUST_MAX),
                         np.where(going, TRUST_SHRINK * sd, delta))
        active = going & (ok | (delta > TRUST_END))
    return W, val, grad


def _abs_inverse_2x2(S, r):
    """|S|^-1 r for symmetric (K, 2, 2) S: eigenvalues replaced by max(|l|, floor)."""
    a, b, c = S[:, 0, 0], S[:, 0, 1], S[:, 1, 1]
    m = 0.5 * (a + c)
    rad = np.hypot(0.5 * (a - c), b)
    phi = 0.5 * np.arctan2(2.0 * b, a - c)
    cs, sn = np.cos(phi), np.sin(phi)
    floor = EIGEN_FLOOR * (np.abs(m) + rad) + TINY
    l1 = np.maximum(np.abs(m + rad), floor)
    l2 = np.maximum(np.abs(m - rad), floor)
    p1 = (cs * r[:, 0] + sn * r[:, 1]) / l1
    p2 = (-sn * r[:, 0] + cs * r[:, 1]) / l2
    return np.stack([cs * p1 - sn * p2, sn * p1 + cs * p2], axis=1)


def _step(W, d, B, mode):
    """Trial points (K, 6) a full step d from W: lam moved, and u moved in its tangent basis
    B (back onto the sphere for mode "sphere")."""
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
