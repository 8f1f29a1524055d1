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

from ...compiled import kernel
from ...frames import tangent_basis
from .dual import smoothed_shares, solve_lu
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
    _conditions_rows(gr.G, gr.GtG, gr.pin_w, gr.mu, gr.f_max, gr.l1, kd, sk, _MODES[mode], X, fx, R, J, wr, fn)
    return R, J, wr, fn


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
def _conditions_rows(G, GtG, pin_w, mu, f_max, l1, kind, stick, mode, X, fx, R, J, wr, fn):
    """`conditions` over rows (R, J, wr, fn filled)."""
    for k in range(X.shape[0]):
        conditions_row(G, GtG, pin_w, mu, f_max, l1, kind[k], stick[k], mode, X[k], fx[k], R[k], J[k], wr[k], fn[k])


@kernel
def _newton_exact_row(G, GtG, pin_w, mu, f_max, l1, kind, stick, mode, X, fx, max_iter, R, J, wr, fn, res):
    """Newton's method on the exact conditions of one row: it stops when converged to
    rounding (KKT_CONVERGED), or when after KKT_PATIENCE steps it is still above KKT_FAR; a
    singular or ill-posed step is replaced by the least-squares one. X is updated in place;
    R, J (the last Jacobian), wr (the net wrench), fn (the normal forces) and res (1,) (the
    residual norm relative to f_max) are filled."""
    n = X.shape[0]
    d = np.empty(n)
    A = np.empty((n, n))
    b = np.empty(n)
    x = np.empty(n)
    free = np.empty(n, dtype=np.int64)
    _hold_row(pin_w, f_max, l1, kind, stick, X)
    for it in range(max_iter + 1):
        conditions_row(G, GtG, pin_w, mu, f_max, l1, kind, stick, mode, X, fx, R, J, wr, fn)
        r = 0.0
        fin = True
        for j in range(n):
            r = max(r, abs(R[j]))
            fin = fin and np.isfinite(R[j])
        r /= f_max
        res[0] = r if fin else np.inf
        if not fin or r < KKT_CONVERGED or (it >= KKT_PATIENCE and r >= KKT_FAR) or it == max_iter:
            break
        _newton_step(J, R, d, A, b, x, free)
        for j in range(n):
            X[j] -= d[j]
        _hold_row(pin_w, f_max, l1, kind, stick, X)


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
def _newton_step(J, R, d, A, b, x, free):
    """d = J^-1 R; where J is singular or a component of the step is above STEP_CAP, the
    minimum-norm least-squares step (regularised normal equations), non-finite parts 0.
    A, b, x (n, n), (n,), (n,) and free (n,) int are `solve_held`'s scratch."""
    n = J.shape[0]
    if solve_held(J, R, d, A, b, x, free):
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
def solve_held(J, R, d, A, b, x, free):
    """d = J^-1 R (J, R unchanged), the rows that hold an unknown (identity rows: half of
    them or more where fingers slide) solved first, so that only the others' block goes
    through the elimination, whose cost is cubic in its size. A, b, x (n, n), (n,), (n,)
    and free (n,) int are scratch. Returns False where a pivot vanishes."""
    n = J.shape[0]
    nf = 0
    for r in range(n):
        held = J[r, r] == 1.0
        if held:
            for q in range(n):
                if q != r and J[r, q] != 0.0:
                    held = False
                    break
        if held:
            d[r] = R[r]
        else:
            d[r] = 0.0  # so that the sums below take the held unknowns' steps alone
            free[nf] = r
            nf += 1
    for i in range(nf):
        p = free[i]
        acc = R[p]
        for q in range(n):
            acc -= J[p, q] * d[q]
        b[i] = acc
        for j in range(nf):
            A[i, j] = J[p, free[j]]
    ok = solve_lu(A[:nf, :nf], b[:nf], x[:nf])
    for i in range(nf):
        d[free[i]] = x[i]
    return ok


@kernel
def conditions_row(G, GtG, pin_w, mu, f_max, l1, kind, stick, mode, X, fx, R, J, wr, fn):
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
    gz = np.empty(6)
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
                gz[p] = zh[0] * G[i, 1, p] + zh[1] * G[i, 2, p] + zh[2] * G[i, 3, p]
            for p in range(6):
                for q in range(6):
                    J[p, q] += coef * (GtG[i, p, q] - gz[p] * gz[q])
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


@kernel
def _start_rows(G, pin_w, mu, f_max, l1, W, eps, dirs):
    """The exact conditions' first unknowns read off smoothed optima W (K, 6): the finger
    states (a finger whose |g| (or |z|) is below BAND eps is "in between" (or "sticking");
    ``kind``, ``stick`` (K, m)), the smoothed finger forces, ``kappa`` the smoothed net
    force along ``dirs`` (K, 3) and ``t`` the largest exact g; returns kind, stick and X
    (K, n), held unknowns set."""
    K, m = W.shape[0], G.shape[0]
    n = 8 + 4 * m
    kind = np.zeros((K, m), dtype=np.int64)
    stick = np.zeros((K, m), dtype=np.bool_)
    X = np.zeros((K, n))
    C = np.empty((m, 4))
    s = np.empty(m)
    g = np.empty(m)
    th = np.empty(m)
    for k in range(K):
        t = -np.inf
        for i in range(m):
            for r in range(4):
                acc = 0.0
                for j in range(6):
                    acc += G[i, r, j] * W[k, j]
                C[i, r] = acc
            nzr = np.sqrt(C[i, 1] ** 2 + C[i, 2] ** 2 + C[i, 3] ** 2)
            s[i] = np.sqrt(nzr * nzr + eps * eps)
            g[i] = C[i, 0] + mu * s[i]
            stick[k, i] = nzr < BAND * eps
            t = max(t, C[i, 0] + mu * nzr)
        smoothed_shares(g, eps, l1, th)
        gmax = g.max()
        for i in range(m):
            if l1:
                kind[k, i] = FREE if g[i] > gmax - BAND * eps else IDLE
            else:
                kind[k, i] = FREE if abs(g[i]) < BAND * eps else (AT_BOUND if g[i] > 0 else IDLE)
        kappa = 0.0
        for i in range(m):
            fn = f_max * th[i]
            X[k, 8 + i] = fn / f_max if l1 else fn
            for c in range(3):
                X[k, 8 + m + 3 * i + c] = mu * fn / s[i] * C[i, 1 + c]
            for j in range(3):  # the smoothed net force, along dirs
                f = fn * G[i, 0, j]
                for c in range(3):
                    f += mu * fn / s[i] * C[i, 1 + c] * G[i, 1 + c, j]
                kappa += f * dirs[k, j]
        for j in range(6):
            X[k, j] = W[k, j]
        X[k, 6] = kappa
        X[k, 7] = t if l1 else 0.0
        _hold_row(pin_w, f_max, l1, kind[k], stick[k], X[k])
    return kind, stick, X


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
    regular (K,) bool: certified by `_surely_regular` where it can, else by an SVD (rows
    that keep as many unknowns share one batched SVD)."""
    stk, pin_phi, pin_w = masks(gr, kind, stick)
    K = len(J)
    keep = np.concatenate([np.ones((K, 7), dtype=bool), np.full((K, 1), gr.l1), ~pin_phi, ~pin_w.reshape(K, -1)], axis=1)
    out = _surely_regular(np.ascontiguousarray(J, dtype=float), keep, ISOLATED_SV)
    left = np.flatnonzero(~out)
    if not len(left):
        return out
    keep = keep[left]
    sizes = keep.sum(axis=1)
    order = np.argsort(~keep, axis=1, kind="stable")  # each row's kept unknowns first, in order
    for size in np.unique(sizes):
        rows = np.flatnonzero(sizes == size)
        idx = order[rows, :size]
        sub = J[left[rows][:, None, None], idx[:, :, None], idx[:, None, :]]
        sv = np.linalg.svd(sub, compute_uv=False)
        out[left[rows]] = sv[:, -1] > ISOLATED_SV * sv[:, 0]
    return out


@kernel
def _surely_regular(J, keep, ratio):
    """Rows whose kept block ``A`` of J (K, n, n) (rows and columns where keep (K, n)) surely
    has ``sigma_min > ratio sigma_max``: ``||A||_F ||A^-1||_F`` bounds ``sigma_max /
    sigma_min`` from above, and is required below half of ``1 / ratio`` (room for the
    rounding of the inverse). False means undecided, not singular (K,) bool."""
    K, n = keep.shape
    out = np.zeros(K, dtype=np.bool_)
    A = np.empty((n, 2 * n))
    idx = np.empty(n, dtype=np.int64)
    for k in range(K):
        s = 0
        for j in range(n):
            if keep[k, j]:
                idx[s] = j
                s += 1
        norm2 = 0.0
        for i in range(s):
            for j in range(s):
                a = J[k, idx[i], idx[j]]
                A[i, j] = a
                A[i, s + j] = 1.0 if i == j else 0.0
                norm2 += a * a
        regular = True
        for c in range(s):  # Gauss-Jordan, partial pivoting: A^-1 in the right half
            p = c
            for r in range(c + 1, s):
                if abs(A[r, c]) > abs(A[p, c]):
                    p = r
            if not A[p, c] != 0.0:
                regular = False
                break
            if p != c:
                for q in range(2 * s):
                    A[c, q], A[p, q] = A[p, q], A[c, q]
            inv = 1.0 / A[c, c]
            for q in range(2 * s):
                A[c, q] *= inv
            for r in range(s):
                f = A[r, c]
                if r != c and f != 0.0:
                    for q in range(c, 2 * s):
                        A[r, q] -= f * A[c, q]
        if not regular:
            continue
        inv2 = 0.0
        for i in range(s):
            for j in range(s):
                inv2 += A[i, s + j] * A[i, s + j]
        out[k] = np.sqrt(norm2 * inv2) * ratio < 0.5
    return out


def polish(gr, W, eps, mode="sphere", a=None, max_changes=MAX_CHANGES):
    """Exact optima near the smoothed ones W (K, 6): a list of `Optimum` or None per row.

    mode "sphere": KKT points of min h on the sphere; "radial": the boundary points along
    ``a`` (K, 3), the dual points having ``u . a = 1``. The finger states read off the
    smoothed solutions fix square systems (`conditions`); after Newton's method, a finger
    whose force leaves its bounds or whose dual sign disagrees is moved to the neighbouring
    state and the row solved again (the compiled `_polish_rows`, row by row).
    """
    K = len(W)
    out = [None] * K
    W = np.ascontiguousarray(W, dtype=float)
    dirs = np.ascontiguousarray(W[:, :3] if mode == "sphere" else a, dtype=float)
    kd, sk, X = _start_rows(gr.G, gr.pin_w, gr.mu, gr.f_max, gr.l1, W, float(eps), dirs)
    _, _, fx = _rows(kd, sk, mode, a, K)
    n = X.shape[1]
    J, wr, fns = np.zeros((K, n, n)), np.zeros((K, 6)), np.zeros((K, gr.m))
    done = _polish_rows(gr.G, gr.GtG, gr.pin_w, gr.mu, gr.f_max, gr.l1, kd, sk, _MODES[mode], X, fx,
                        int(max_changes), J, wr, fns)
    rows = np.flatnonzero(done)
    if not len(rows):
        return out
    values = exact_value(gr, X[rows, :6])
    match = np.isfinite(values) & (np.abs(values - X[rows, 6]) <= VALUE_MATCH * gr.f_max)
    rows, values = rows[match], values[match]
    isolated = _isolated(gr, kd[rows], sk[rows], J[rows]) if len(rows) else []
    for j, v, iso in zip(rows, values, isolated):
        out[j] = Optimum(X=X[j], W=X[j, :6].copy(), kind=kd[j], stick=sk[j], value=float(v), point=wr[j, :3].copy(),
                         isolated=bool(iso))
    return out


@kernel
def _polish_rows(G, GtG, pin_w, mu, f_max, l1, kind, stick, mode, X, fx, max_changes, J, wr, fns):
    """The loop of `polish`, row by row: Newton's method on the exact conditions, then the
    first structure change the solution asks for (`_change_row`), applied
    (`_apply_change_row`), at most ``max_changes`` times. X, kind and stick are updated in place and J, wr and fns
    filled; returns which rows ended at an optimum (no change asked for) (K,) bool."""
    K, n = X.shape
    m = G.shape[0]
    done = np.zeros(K, dtype=np.bool_)
    R = np.empty(n)
    res = np.empty(1)
    w = np.empty((m, 3))
    for k in range(K):
        for _ in range(max_changes + 1):
            live = False
            for i in range(m):
                live = live or kind[k, i] != IDLE
            if not live:
                break
            _newton_exact_row(G, GtG, pin_w, mu, f_max, l1, kind[k], stick[k], mode, X[k], fx[k], KKT_STEPS,
                              R, J[k], wr[k], fns[k], res)
            if not res[0] < SOLVED:
                break
            finger, new_kind, new_stick = _change_row(G, mu, f_max, l1, kind[k], stick[k], X[k], fns[k], w, False)
            if finger == -1:
                done[k] = True
                break
            if finger < 0:
                break
            _apply_change_row(pin_w, f_max, l1, kind[k], stick[k], X[k], fns[k], w, finger, new_kind, new_stick)
    return done


@kernel
def _apply_change_row(pin_w, f_max, l1, kind, stick, X, fns, w, finger, new_kind, new_stick):
    """A structure change of one row, in place: the new state of ``finger``, and the solution's
    forces (w (m, 3) from `_change_row`; the changed finger's normal force clipped to its
    bounds) as the start of the next solve, held unknowns set."""
    m = kind.shape[0]
    kind[finger] = new_kind
    stick[finger] = new_stick
    for i in range(m):
        f = fns[i]
        if i == finger:
            f = min(max(f, 0.0), f_max)
        X[8 + i] = f / f_max if l1 else f
        for c in range(3):
            X[8 + m + 3 * i + c] = w[i, c]
    _hold_row(pin_w, f_max, l1, kind, stick, X)


@kernel
def _change_row(G, mu, f_max, l1, kind, stick, X, fns, w, primal_only):
    """The first structure change an exact solution of one row asks for: primal ones first
    (a force outside its finger's set, slack CHECK_TOL), then, unless ``primal_only``, dual
    ones (a sign of g disagreeing with the finger's state), fingers in order. Returns
    ``(finger, new_kind, new_stick)``, ``finger`` -1 where the solution is optimal and -2
    where no change can help (l1 with t < 0); fills w (m, 3) with the fingers' friction
    vectors (a sliding one's along z, ``mu f_n`` long)."""
    m = G.shape[0]
    tol = CHECK_TOL
    g = np.empty(m)
    for i in range(m):
        cn = 0.0
        z0 = z1 = z2 = 0.0
        for j in range(6):
            cn += G[i, 0, j] * X[j]
            z0 += G[i, 1, j] * X[j]
            z1 += G[i, 2, j] * X[j]
            z2 += G[i, 3, j] * X[j]
        nz = np.sqrt(z0 * z0 + z1 * z1 + z2 * z2)
        g[i] = cn + mu * nz
        stk = stick[i] and kind[i] != IDLE
        if stk:
            for c in range(3):
                w[i, c] = X[8 + m + 3 * i + c]
        elif nz > 0:
            sc = mu * fns[i] / max(nz, TINY)
            w[i, 0], w[i, 1], w[i, 2] = sc * z0, sc * z1, sc * z2
        else:
            w[i, 0] = w[i, 1] = w[i, 2] = 0.0
    for i in range(m):  # primal: a force outside its finger's set
        stk = stick[i] and kind[i] != IDLE
        nw = np.sqrt(w[i, 0] ** 2 + w[i, 1] ** 2 + w[i, 2] ** 2)
        if stk and nw > mu * max(fns[i], 0.0) * (1 + tol) + tol * f_max:
            return i, kind[i], False
        free = kind[i] == FREE
        low = free and fns[i] < -tol * f_max
        high = free and fns[i] > f_max * (1 + tol) and not l1
        if low or high:
            return i, IDLE if low else AT_BOUND, stick[i]
    if primal_only:
        return -1, 0, False
    for i in range(m):  # dual: a sign of g disagreeing with the finger's state
        if l1:
            wrong = kind[i] == IDLE and g[i] > X[7] + tol
        else:
            wrong = (kind[i] == AT_BOUND and g[i] < -tol) or (kind[i] == IDLE and g[i] > tol)
        if wrong:
            return i, FREE, stick[i]
    if l1 and X[7] < -tol:
        return -2, 0, False
    return -1, 0, False


@kernel
def _feasible_row(mu, f_max, l1, kind, stick, X, fns):
    """Whether the finger forces of one row's solution lie in the friction sets (slack
    CHECK_TOL; sliding ones do by construction)."""
    m = kind.shape[0]
    tol = CHECK_TOL
    total = 0.0
    for i in range(m):
        if kind[i] == IDLE:
            continue
        total += fns[i]
        if not (fns[i] >= -tol * f_max and fns[i] <= f_max * (1 + tol)):
            return False
        if stick[i]:
            nw = 0.0
            for c in range(3):
                nw += X[8 + m + 3 * i + c] ** 2
            if not np.sqrt(nw) <= mu * max(fns[i], 0.0) * (1 + tol) + tol * f_max:
                return False
    return not l1 or total <= f_max * (1 + tol)


def points_above(gr, W, eps, targets, max_iter, switches):
    """Exact boundary points of W_int above ``targets`` (k, 3) along the unit u of the
    smoothed dual points W (k, 6) (smoothing eps): the net force's coordinates across u
    prescribed at the targets' (mode "chart" in the basis `frames.tangent_basis` of u),
    from the finger states read off W (`_start_rows`), by `chart_rows`. Returns the points
    (k, 3) and which rows gave one (k,) bool."""
    W = np.ascontiguousarray(W, dtype=float)
    kind, stick, X = _start_rows(gr.G, gr.pin_w, gr.mu, gr.f_max, gr.l1, W, float(eps), np.ascontiguousarray(W[:, :3]))
    B = tangent_basis(W[:, :3])
    fx = np.concatenate([B[:, :, 0], B[:, :, 1], np.einsum("kc,kcj->kj", targets, B)], axis=1)
    return chart_rows(gr.G, gr.GtG, gr.pin_w, gr.mu, gr.f_max, gr.l1, kind, stick, X, fx, int(max_iter), int(switches))


@kernel
def chart_rows(G, GtG, pin_w, mu, f_max, l1, kind, stick, X, fx, max_iter, switches):
    """Exact boundary points of prescribed chart coordinates (mode "chart", see
    `conditions`), row by row: Newton's method (``max_iter`` steps at most); a converged
    solution whose forces leave their sets (`_feasible_row`) has the first offending
    finger moved to the neighbouring state (`_change_row`, primal only) and is solved again,
    at most ``switches`` times. kind, stick and X change in place; returns the net forces
    (K, 3) and which rows gave a point (K,) bool."""
    K, n = X.shape
    m = G.shape[0]
    F = np.zeros((K, 3))
    ok = np.zeros(K, dtype=np.bool_)
    R = np.empty(n)
    J = np.empty((n, n))
    wr = np.empty(6)
    fns = np.empty(m)
    res = np.empty(1)
    w = np.empty((m, 3))
    for k in range(K):
        # the expansion's prediction already shows the change a solve would ask for (a
        # finger pushed past f_max, nearly always): made first, it saves a solve
        _hold_row(pin_w, f_max, l1, kind[k], stick[k], X[k])
        conditions_row(G, GtG, pin_w, mu, f_max, l1, kind[k], stick[k], 2, X[k], fx[k], R, J, wr, fns)
        finger, new_kind, new_stick = _change_row(G, mu, f_max, l1, kind[k], stick[k], X[k], fns, w, True)
        if finger >= 0:
            _apply_change_row(pin_w, f_max, l1, kind[k], stick[k], X[k], fns, w, finger, new_kind, new_stick)
        for rnd in range(switches + 1):
            _newton_exact_row(G, GtG, pin_w, mu, f_max, l1, kind[k], stick[k], 2, X[k], fx[k], max_iter, R, J, wr,
                              fns, res)
            if not res[0] < SOLVED:
                break
            if _feasible_row(mu, f_max, l1, kind[k], stick[k], X[k], fns):
                ok[k] = True
                F[k, 0], F[k, 1], F[k, 2] = wr[0], wr[1], wr[2]
                break
            if rnd == switches:
                break
            finger, new_kind, new_stick = _change_row(G, mu, f_max, l1, kind[k], stick[k], X[k], fns, w, True)
            if finger < 0:
                break
            _apply_change_row(pin_w, f_max, l1, kind[k], stick[k], X[k], fns, w, finger, new_kind, new_stick)
    return F, ok
