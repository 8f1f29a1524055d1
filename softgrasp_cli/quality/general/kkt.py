"""The exact optimality conditions of the general solver and their polish
(docs/quality.md, "Polish").

The finger states read off a smoothed optimum fix a square system; Newton's method solves
it to rounding, for candidates of any structures at once, and the solution is checked
(force bounds, dual signs), a finger in the wrong state being moved and the system solved
again.

The unknowns, one row per candidate, in a fixed layout so that rows of different structures
are solved together: ``X = (u (3), lam (3), kappa, t, phi (m), w (m, 3))``, ``kappa`` the
length of the net force along u (mode "sphere") or along a ("radial"), ``t`` the common g of
the free fingers (l1; 0 for linf), ``phi_i`` the normal force (linf) or its share
``theta_i = f_n / f_max`` (l1), ``w_i`` the friction vector of a sticking finger. A structure
is ``kind`` (K, m) in {IDLE, AT_BOUND, FREE} and ``stick`` (K, m) bool (the finger's force is
strictly inside its friction set, rather than on the cone). Unknowns that a structure fixes
(phi of an idle or bound finger, w of a sliding one) are held at their values by identity
rows, so the system stays square: per finger one condition for phi (g = t for a sliding free
finger, c_n = t for a sticking one) and one per component of w (z = 0), plus the net wrench
(6), the normalisation of u and, for l1, sum theta = 1 (else t = 0).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.special import expit

from ...compiled import kernel
from .dual import smooth, solve_lu
from .grasp import AT_BOUND, FREE, IDLE, TINY, exact_value

#: Smoothing levels at which the exact structure is read off, tried in turn.
EPS_CLASSIFY = (1e-3, 1e-4, 1e-5, 1e-6)
#: A finger whose |g| (or |z|) is below this many eps is read as "in between" (or "sticking")
#: (f_n / f_max between 1e-3 and 1 - 1e-3); wrong guesses are corrected by `polish`.
BAND = 7.0
#: Newton's method on the exact conditions: steps at most; residual (relative to f_max) at
#: which a row has converged (rounding); after KKT_PATIENCE steps, rows still above KKT_FAR
#: stop (quadratic convergence shows by then: they will not verify).
KKT_STEPS = 8
KKT_CONVERGED = 1e-14
KKT_PATIENCE = 4
KKT_FAR = 1e-4
#: A solution counts when its residual (relative to f_max) is below this: converged to
#: rounding, with a margin for the conditioning of the system.
SOLVED = 1e-10
#: A direct Newton step with a component above this is taken as ill-posed (a singular
#: Jacobian) and replaced by the least-squares one, whose normal equations get this ridge
#: (relative to their trace).
STEP_CAP = 1e8
LSQ_RIDGE = 1e-14
#: Slack (relative to f_max, and to the friction bound) of the checks of finger forces and
#: dual signs: rounding of the solved conditions.
CHECK_TOL = 1e-9
#: Structure changes tried per row after the first solve.
MAX_CHANGES = 4
#: A solution's exact value must match its kappa within this (relative to f_max).
VALUE_MATCH = 1e-9
#: The Jacobian (held unknowns left out) counts as regular, the minimum isolated, when its
#: smallest singular value is above this share of its largest.
ISOLATED_SV = 1e-7


def layout(m):
    """Length of a row of unknowns X for m fingers (see the module docstring)."""
    return 8 + 4 * m


def masks(gr, kind, stick):
    """(sticking (K, m), phi held (K, m), w held (K, m, 3))."""
    stk = stick & (kind != IDLE)
    return stk, kind != FREE, ~stk[..., None] | gr.pin_w[None]


def hold(gr, kind, stick, X):
    """Set the held unknowns of X (K, n) to their values, in place."""
    m = gr.m
    stk, pin_phi, pin_w = masks(gr, kind, stick)
    phi_c = np.where(kind == AT_BOUND, gr.f_max, 0.0)
    X[:, 8 : 8 + m] = np.where(pin_phi, phi_c, X[:, 8 : 8 + m])
    X[:, 8 + m :] = np.where(pin_w.reshape(len(X), 3 * m), 0.0, X[:, 8 + m :])
    if not gr.l1:
        X[:, 7] = 0.0
    return X


def conditions(gr, kind, stick, mode, X, fixed):
    """Residuals (K, n) and Jacobians (K, n, n) of the exact conditions, per-row structures.

    ``mode`` "sphere": net force ``kappa u``, ``|u| = 1``; "radial": net force ``kappa a``,
    ``u . a = 1``, ``a = fixed`` (K, 3); "chart": ``|u| = 1`` and the net force's
    coordinates along ``fixed = (e1, e2, zeta)`` ((K, 3), (K, 3), (K, 2)) prescribed
    (kappa held). Net moment 0 in every mode. Also returns the net wrench (K, 6) of the
    finger forces and their normal forces (K, m).
    """
    X = np.ascontiguousarray(X, dtype=float)
    K, n = X.shape
    R, J = np.zeros((K, n)), np.zeros((K, n, n))
    wr, fn = np.zeros((K, 6)), np.zeros((K, gr.m))
    kd, sk, fx = _rows(kind, stick, mode, fixed, K)
    _conditions_rows(gr.G, gr.pin_w, gr.mu, gr.f_max, gr.l1, kd, sk, _MODES[mode], X, fx, R, J, wr, fn)
    return R, J, wr, fn


def newton_exact(gr, kind, stick, mode, X, fixed, max_iter=KKT_STEPS):
    """Newton's method on the exact conditions, batched over rows of any structures: a row
    stops when converged to rounding, or when after KKT_PATIENCE steps it is still above
    KKT_FAR; a singular or ill-posed step is replaced by the least-squares one.

    Returns X, the residual norms (K,) relative to f_max, the net wrenches (K, 6), the normal
    forces (K, m) and the last Jacobians (K, n, n).
    """
    X = np.array(X, dtype=float, order="C")
    K, n = X.shape
    R, J = np.zeros((K, n)), np.zeros((K, n, n))
    wr, fn, res = np.zeros((K, 6)), np.zeros((K, gr.m)), np.zeros(K)
    kd, sk, fx = _rows(kind, stick, mode, fixed, K)
    _newton_exact_rows(gr.G, gr.pin_w, gr.mu, gr.f_max, gr.l1, kd, sk, _MODES[mode], X, fx, int(max_iter),
                       R, J, wr, fn, res)
    return X, res, wr, fn, J


#: The modes of `conditions`, as the compiled rows take them.
_MODES = {"sphere": 0, "radial": 1, "chart": 2}


def _rows(kind, stick, mode, fixed, K):
    """Structures as contiguous arrays, and a mode's fixed data packed per row (K, 8):
    ``a`` (radial) or ``(e1, e2, zeta)`` (chart)."""
    fx = np.zeros((K, 8))
    if mode == "radial":
        fx[:, :3] = fixed
    elif mode == "chart":
        fx[:, :3], fx[:, 3:6], fx[:, 6:] = fixed
    return np.ascontiguousarray(kind, dtype=np.int64), np.ascontiguousarray(stick, dtype=np.bool_), fx


# The compiled rows: at these sizes (n = 8 + 4m unknowns) numpy's per-call cost, not
# arithmetic, would be the cost of the polish.


@kernel
def _conditions_rows(G, pin_w, mu, f_max, l1, kind, stick, mode, X, fx, R, J, wr, fn):
    """`conditions` over rows (R, J, wr, fn filled)."""
    for k in range(X.shape[0]):
        _conditions_row(G, pin_w, mu, f_max, l1, kind[k], stick[k], mode, X[k], fx[k], R[k], J[k], wr[k], fn[k])


@kernel
def _newton_exact_rows(G, pin_w, mu, f_max, l1, kind, stick, mode, X, fx, max_iter, R, J, wr, fn, res):
    """The loop of `newton_exact`, row by row (X updated in place; R, J, wr, fn, res filled)."""
    K, n = X.shape
    d = np.empty(n)
    for k in range(K):
        _hold_row(pin_w, f_max, l1, kind[k], stick[k], X[k])
        for it in range(max_iter + 1):
            _conditions_row(G, pin_w, mu, f_max, l1, kind[k], stick[k], mode, X[k], fx[k], R[k], J[k], wr[k], fn[k])
            r = 0.0
            fin = True
            for j in range(n):
                r = max(r, abs(R[k, j]))
                fin = fin and np.isfinite(R[k, j])
            r /= f_max
            res[k] = r if fin else np.inf
            if not fin or r < KKT_CONVERGED or (it >= KKT_PATIENCE and r >= KKT_FAR) or it == max_iter:
                break
            _newton_step(J[k], R[k], d)
            for j in range(n):
                X[k, j] -= d[j]
            _hold_row(pin_w, f_max, l1, kind[k], stick[k], X[k])


@kernel
def _hold_row(pin_w, f_max, l1, kind, stick, X):
    """`hold` of one row, in place."""
    m = kind.shape[0]
    for i in range(m):
        stk = stick[i] and kind[i] != IDLE
        if kind[i] != FREE:
            X[8 + i] = f_max if kind[i] == AT_BOUND else 0.0
        for c in range(3):
            if (not stk) or pin_w[i, c]:
                X[8 + m + 3 * i + c] = 0.0
    if not l1:
        X[7] = 0.0


@kernel
def _newton_step(J, R, d):
    """d = J^-1 R; where J is singular or a component of the step is above STEP_CAP, the
    minimum-norm least-squares step (regularised normal equations), non-finite parts 0."""
    n = J.shape[0]
    if solve_lu(J.copy(), R.copy(), d):
        fine = True
        for j in range(n):
            fine = fine and np.isfinite(d[j]) and abs(d[j]) < STEP_CAP
        if fine:
            return
    N = J.T @ J
    tr = 0.0
    for j in range(n):
        tr += N[j, j]
    reg = LSQ_RIDGE * max(tr, TINY)
    for j in range(n):
        N[j, j] += reg
    solve_lu(N, J.T @ R, d)
    for j in range(n):
        if not np.isfinite(d[j]):
            d[j] = 0.0


@kernel
def _conditions_row(G, pin_w, mu, f_max, l1, kind, stick, mode, X, fx, R, J, wr, fn):
    """`conditions` of one row: fills R (n,), J (n, n), wr (6,) and fn (m,)."""
    m = G.shape[0]
    n = 8 + 4 * m
    sig = f_max if l1 else 1.0
    R[:] = 0.0
    J[:, :] = 0.0
    wr[:] = 0.0
    z = np.empty(3)
    zh = np.empty(3)
    jg = np.empty(6)
    for i in range(m):
        stk = stick[i] and kind[i] != IDLE
        cn = 0.0
        for j in range(6):
            cn += G[i, 0, j] * X[j]
        for c in range(3):
            acc = 0.0
            for j in range(6):
                acc += G[i, 1 + c, j] * X[j]
            z[c] = acc
        nz = np.sqrt(z[0] * z[0] + z[1] * z[1] + z[2] * z[2])
        nzs = max(nz, TINY)
        for c in range(3):
            zh[c] = z[c] / nzs
        phi = X[8 + i]
        f = sig * phi
        fn[i] = f
        musl = 0.0 if stk else mu
        coef = 0.0 if stk else mu * f / nzs
        for j in range(6):
            acc = f * G[i, 0, j]
            g = G[i, 0, j]
            for c in range(3):
                acc += (X[8 + m + 3 * i + c] if stk else mu * f * zh[c]) * G[i, 1 + c, j]
                g += musl * zh[c] * G[i, 1 + c, j]
            wr[j] += acc
            jg[j] = g
        # a sliding finger's force turns with z: coef (I - zh zh^T) through its rows of G
        if not stk:
            for p in range(6):
                pz = zh[0] * G[i, 1, p] + zh[1] * G[i, 2, p] + zh[2] * G[i, 3, p]
                for q in range(6):
                    qz = zh[0] * G[i, 1, q] + zh[1] * G[i, 2, q] + zh[2] * G[i, 3, q]
                    gg = G[i, 1, p] * G[i, 1, q] + G[i, 2, p] * G[i, 2, q] + G[i, 3, p] * G[i, 3, q]
                    J[p, q] += coef * (gg - pz * qz)
        for p in range(6):
            J[p, 8 + i] = sig * jg[p]
            if stk:
                for c in range(3):
                    J[p, 8 + m + 3 * i + c] = G[i, 1 + c, p]
        # per finger: the phi condition, then the z = 0 conditions
        if kind[i] != FREE:
            R[8 + i] = phi - (f_max if kind[i] == AT_BOUND else 0.0)
            J[8 + i, 8 + i] = 1.0
        else:
            R[8 + i] = cn + musl * nz - X[7]
            for j in range(6):
                J[8 + i, j] = jg[j]
            J[8 + i, 7] = -1.0
        for c in range(3):
            r = 8 + m + 3 * i + c
            if (not stk) or pin_w[i, c]:
                R[r] = X[r]
                J[r, r] = 1.0
            else:
                R[r] = z[c]
                for j in range(6):
                    J[r, j] = G[i, 1 + c, j]
    for j in range(6):
        R[j] = wr[j]
    if l1:
        acc = 0.0
        for i in range(m):
            if kind[i] == FREE:
                acc += X[8 + i]
                J[7, 8 + i] = 1.0
        R[7] = acc - 1.0
    else:
        R[7] = X[7]
        J[7, 7] = 1.0
    if mode == 0:
        for c in range(3):
            R[c] -= X[6] * X[c]
            J[c, c] -= X[6]
            J[c, 6] = -X[c]
            J[6, c] = 2.0 * X[c]
        R[6] = X[0] * X[0] + X[1] * X[1] + X[2] * X[2] - 1.0
    elif mode == 1:
        for c in range(3):
            R[c] -= X[6] * fx[c]
            J[c, 6] = -fx[c]
            J[6, c] = fx[c]
        R[6] = X[0] * fx[0] + X[1] * fx[1] + X[2] * fx[2] - 1.0
    else:  # chart: the 3 force rows become |u| = 1 and two prescribed coordinates
        JF = J[:3, :].copy()
        R[0] = X[0] * X[0] + X[1] * X[1] + X[2] * X[2] - 1.0
        R[1] = wr[0] * fx[0] + wr[1] * fx[1] + wr[2] * fx[2] - fx[6]
        R[2] = wr[0] * fx[3] + wr[1] * fx[4] + wr[2] * fx[5] - fx[7]
        for q in range(n):
            J[0, q] = 2.0 * X[q] if q < 3 else 0.0
            J[1, q] = fx[0] * JF[0, q] + fx[1] * JF[1, q] + fx[2] * JF[2, q]
            J[2, q] = fx[3] * JF[0, q] + fx[4] * JF[1, q] + fx[5] * JF[2, q]
        J[6, 6] = 1.0


def classify(gr, W, eps):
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
        kind = np.where(g > gmax - BAND * eps, FREE, IDLE)
    else:
        th = expit(g / eps)
        kind = np.where(np.abs(g) < BAND * eps, FREE, np.where(g > 0, AT_BOUND, IDLE))
    fn = gr.f_max * th
    return kind, stick, fn, (gr.mu * fn / s)[..., None] * z


def unknowns(gr, kind, stick, head, t, fn, w):
    """X (K, n) from the dual part ``head`` (K, 7) = (u, lam, kappa), t (K,), normal forces
    and friction vectors of the fingers."""
    K, m = len(head), gr.m
    X = np.zeros((K, layout(m)))
    X[:, :7] = head
    X[:, 7] = t if gr.l1 else 0.0
    X[:, 8 : 8 + m] = fn / gr.f_max if gr.l1 else fn
    X[:, 8 + m :] = w.reshape(K, 3 * m)
    return hold(gr, kind, stick, X)


def finger_forces(gr, kind, stick, X, fns):
    """Per finger at exact solutions: g (K, m) and the friction vectors w (K, m, 3)."""
    K, m = len(X), gr.m
    C = (X[:, :6] @ gr.Gt).reshape(K, m, 4)
    z = C[..., 1:]
    nz = np.sqrt((z * z).sum(2))
    g = C[..., 0] + gr.mu * nz
    stk = stick & (kind != IDLE)
    slide_w = (gr.mu * fns / np.maximum(nz, TINY))[..., None] * z
    w = np.where(stk[..., None], X[:, 8 + m :].reshape(K, m, 3), np.where((nz > 0)[..., None], slide_w, 0.0))
    return g, w


def changes(gr, kind, stick, X, fns, tol=CHECK_TOL, primal_only=False):
    """The first structure change each exact solution asks for.

    Primal ones first (a force outside its finger's set), then, unless ``primal_only``, dual
    ones (a sign of g disagreeing with the finger's state), fingers in order. Returns
    ``(finger, new_kind, new_stick)`` (K,) arrays; ``finger`` is -1 where the solution is
    optimal (no change) and -2 where none can help (l1 with t < 0).
    """
    K, m, f_max = len(X), gr.m, gr.f_max
    g, w = finger_forces(gr, kind, stick, X, fns)
    stk = stick & (kind != IDLE)
    fric = stk & (np.sqrt((w * w).sum(2)) > gr.mu * np.maximum(fns, 0.0) * (1 + tol) + tol * f_max)
    low = (kind == FREE) & (fns < -tol * f_max)
    high = (kind == FREE) & (fns > f_max * (1 + tol)) & (not gr.l1)
    pr = np.stack([fric, low | high], axis=2).reshape(K, 2 * m)
    has_pr = pr.any(axis=1)
    kp = np.argmax(pr, axis=1)
    ip = kp // 2
    rows = np.arange(K)
    pk = np.where(kp % 2 == 0, kind[rows, ip], np.where(low[rows, ip], IDLE, AT_BOUND))
    ps = np.where(kp % 2 == 0, False, stick[rows, ip])
    finger = np.where(has_pr, ip, -1)
    new_kind, new_stick = pk, ps
    if not primal_only:
        if gr.l1:
            t = X[:, 7]
            dual = (kind == IDLE) & (g > t[:, None] + tol)
        else:
            dual = ((kind == AT_BOUND) & (g < -tol)) | ((kind == IDLE) & (g > tol))
        has_d = dual.any(axis=1) & ~has_pr
        idl = np.argmax(dual, axis=1)
        finger = np.where(has_d, idl, finger)
        new_kind = np.where(has_d, FREE, new_kind)
        new_stick = np.where(has_d, stick[rows, idl], new_stick)
        if gr.l1:
            finger = np.where((finger == -1) & (X[:, 7] < -tol), -2, finger)
    return finger, new_kind, new_stick


def primal_feasible(gr, kind, stick, X, fns, tol=CHECK_TOL):
    """Rows (K,) whose finger forces lie in the friction sets (sliding ones do by construction)."""
    m, f_max = gr.m, gr.f_max
    live = kind != IDLE
    ok = ~live | ((fns >= -tol * f_max) & (fns <= f_max * (1 + tol)))
    stk = stick & live
    w = X[:, 8 + m :].reshape(len(X), m, 3)
    ok &= ~stk | (np.sqrt((w * w).sum(2)) <= gr.mu * np.maximum(fns, 0.0) * (1 + tol) + tol * f_max)
    ok = ok.all(axis=1)
    if gr.l1:
        ok &= np.where(live, fns, 0.0).sum(1) <= f_max * (1 + tol)
    return ok


def apply_changes(gr, kind, stick, X, fns, finger, new_kind, new_stick):
    """Rows (r,) with a change: their new structures, and unknowns rebuilt from the solution."""
    r = np.flatnonzero(finger >= 0)
    kind2, stick2 = kind[r].copy(), stick[r].copy()
    f = finger[r]
    kind2[np.arange(len(r)), f] = new_kind[r]
    stick2[np.arange(len(r)), f] = new_stick[r]
    _, w = finger_forces(gr, kind[r], stick[r], X[r], fns[r])
    fn = fns[r].copy()
    fn[np.arange(len(r)), f] = np.clip(fn[np.arange(len(r)), f], 0.0, gr.f_max)
    X2 = unknowns(gr, kind2, stick2, X[r, :7], X[r, 7], fn, w)
    return r, kind2, stick2, X2


@dataclass(frozen=True, slots=True)
class Optimum:
    """An exact solution: a dual point with its active structure and primal point.

    ``X`` holds the unknowns of `conditions` (mode "sphere" or "radial"), ``value`` the exact H at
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
    """Whether the Jacobians J (K, n, n) of the conditions, held unknowns left out, are
    regular (K,) bool; rows that hold the same unknowns share one batched SVD."""
    stk, pin_phi, pin_w = masks(gr, kind, stick)
    K = len(J)
    keep = np.concatenate([np.ones((K, 7), dtype=bool), np.full((K, 1), gr.l1), ~pin_phi, ~pin_w.reshape(K, -1)], axis=1)
    groups = {}
    for k in range(K):
        groups.setdefault(keep[k].tobytes(), []).append(k)
    out = np.zeros(K, dtype=bool)
    for rows in groups.values():
        idx = np.flatnonzero(keep[rows[0]])
        sv = np.linalg.svd(J[rows][:, idx][:, :, idx], compute_uv=False)
        out[rows] = sv[:, -1] > ISOLATED_SV * sv[:, 0]
    return out


def polish(gr, W, eps, mode="sphere", a=None, max_changes=MAX_CHANGES):
    """Exact optima near the smoothed ones W (K, 6): a list of `Optimum` or None per row.

    mode "sphere": KKT points of min h on the sphere; "radial": the boundary points along
    ``a`` (K, 3), the dual points having ``u . a = 1``. The finger states read off the
    smoothed solutions fix square systems (`conditions`), solved together whatever their
    structures; after Newton's method, a finger whose force leaves its bounds or whose dual
    sign disagrees is moved to the neighbouring state and the row solved again.
    """
    K = len(W)
    out = [None] * K
    kind, stick, fn, w = classify(gr, W, eps)
    _, grad = smooth(gr, W, eps)
    kappa = (grad[:, :3] * (W[:, :3] if mode == "sphere" else a)).sum(1)
    C = (W @ gr.Gt).reshape(K, gr.m, 4)
    t = (C[..., 0] + gr.mu * np.sqrt((C[..., 1:] ** 2).sum(2))).max(axis=1)
    X = unknowns(gr, kind, stick, np.concatenate([W, kappa[:, None]], axis=1), t, fn, w)
    rows = np.arange(K)
    for _ in range(max_changes + 1):
        live = (kind != IDLE).any(axis=1)
        rows, kind, stick, X = rows[live], kind[live], stick[live], X[live]
        if not len(rows):
            break
        fixed = None if a is None else a[rows]
        X, res, wr, fns, Js = newton_exact(gr, kind, stick, mode, X, fixed)
        conv = res < SOLVED
        rows, kind, stick, X, wr, fns, Js = rows[conv], kind[conv], stick[conv], X[conv], wr[conv], fns[conv], Js[conv]
        if not len(rows):
            break
        finger, nk, ns = changes(gr, kind, stick, X, fns)
        done = np.flatnonzero(finger == -1)
        if len(done):
            values = exact_value(gr, X[done, :6])
            match = np.isfinite(values) & (np.abs(values - X[done, 6]) <= VALUE_MATCH * gr.f_max)
            done, values = done[match], values[match]
            isolated = _isolated(gr, kind[done], stick[done], Js[done]) if len(done) else []
            for j, v, iso in zip(done, values, isolated):
                out[rows[j]] = Optimum(
                    X=X[j], W=X[j, :6].copy(), kind=kind[j], stick=stick[j], value=float(v),
                    point=wr[j, :3].copy(), isolated=bool(iso),
                )
        r, kind, stick, X = apply_changes(gr, kind, stick, X, fns, finger, nk, ns)
        rows = rows[r]
        if not len(rows):
            break
    return out

