"""The general solver's certified lower bound ``q_lower``: points of ``W_int`` and the
inradius of their hull, refined where it falls short (docs/quality.md, "The lower bound").

Every point used is a set of finger forces inside the friction sets with zero net moment
(to rounding), so its net force lies in ``W_int`` and the hull's inradius about 0 bounds Q
from below. Around each verified local minimum: rings of points on the boundary piece of its
structure, from a second-order expansion of the exact conditions (`Charts`), moved to zero
net moment along their cones (`project`). The far field: the coarse map's smoothed
maximisers, projected the same way. Facets too close get points above them.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from ...compiled import kernel
from ...frames import tangent_basis
from ..hull import GrowingHull
from .dual import MOMENT_TOL, newton, smoothed_forces, solve_lu, tangent_row
from .grasp import AT_BOUND, IDLE, TINY, exact_value
from .kkt import chart_rows, conditions_row, layout, points_above, solve_held
from .search import EPS_COARSE, FAR_GTOL, LOW_SPAN, MINIMA_SPAN, valley

#: Radii (relative to Q; the first is replaced by FIRST_RING sqrt(tol)) of the rings of
#: CHART_PER_RING boundary points put around each minimum; rings farther out than the first
#: are kept when beyond RING_GAP times it.
CHART_RADII = (0.002, 0.006, 0.03, 0.1, 0.25, 0.5, 0.8)
CHART_PER_RING = 8
FIRST_RING = 2.0
RING_GAP = 1.5
#: At most this many verified minima (within MINIMA_SPAN of the best) get rings.
CHART_MAX = 24
#: Facets whose normal is within this angle (rad) of a minimiser's get a boundary point of
#: its structure above their centroid; the others a support point.
NEAR_ANGLE = 0.45
#: Cap on the refinement rounds of the lower bound, and facets refined per round: enough for
#: the 30-60 short facets of a near-symmetric four-finger grasp's first hull (in the saddles
#: between its paired minima), as an exact solve more costs far less than a round more.
MAX_BRACKET_ROUNDS = 4
BAD_FACETS = 64
#: Smoothing levels and Newton steps (each) of the support solves of the refinement.
SUPPORT_LEVELS = (1e-2, 1e-3, 1e-4)
SUPPORT_STEPS = 12
#: Points nearer 0 than this share of q_upper are left out of the hull (`GrowingHull`):
#: with the boundary points about the minima in, they are inside it.
HULL_KEEP = 0.5
#: The boundary expansion: central-difference step (relative to Q) of its second
#: derivatives, the relative cut-off of the pseudo-inverse of the Jacobian, and the size of
#: a solve's result above which the Jacobian counts as singular (the pseudo-inverse then).
DIFF_STEP = 1e-3
PINV_RCOND = 1e-12
SOLVE_CAP = 1e8
#: Exact boundary points above facets: Newton steps, and finger-state changes, at most.
CHART_STEPS = 5
CHART_SWITCHES = 1
#: `project`: least-norm steps at most, the net moment (relative to f_max) below which it
#: stops, and the ridge (relative to the trace) of its normal equations.
PROJECT_STEPS = 6
PROJECT_DONE = 1e-13
PROJECT_RIDGE = 1e-14


def chart_points(gr, charts, own, dz, switches=CHART_SWITCHES):
    """Points of W_int on the boundary around exact minimisers, all solved together.

    dz (j, 2): offsets of the net force from minimiser ``charts.opts[own[j]]``'s along the
    basis (e1, e2) of the plane orthogonal to its u* (`Charts`). Each point solves the exact
    conditions with those two coordinates prescribed (Newton's method from the expansion's
    prediction), first with the minimiser's finger states; where the finger forces leave
    their sets, the offending finger moves to the neighbouring state (at most ``switches``
    times; the compiled `kkt.chart_rows`). Points still outside are dropped. Returns the
    points (k, 3) and which offsets gave one (j,) bool.
    """
    if not len(own):
        return np.zeros((0, 3)), np.zeros(0, dtype=bool)
    quad = np.stack([dz[:, 0] ** 2, 2.0 * dz[:, 0] * dz[:, 1], dz[:, 1] ** 2], axis=1)
    X0 = charts.Xc[own] + (charts.V[own] @ dz[..., None])[..., 0] + 0.5 * (charts.X2[own] @ quad[..., None])[..., 0]
    X0[:, 6] = charts.Xc[own, 6]
    kind, stick = charts.kinds[own], charts.sticks[own]
    fx = np.concatenate([charts.E1[own], charts.E2[own], charts.Z0[own] + dz], axis=1)
    F, ok = chart_rows(gr.G, gr.GtG, gr.pin_w, gr.mu, gr.f_max, gr.l1, kind, stick, np.ascontiguousarray(X0), fx,
                       CHART_STEPS, int(switches))
    return F[ok], ok


def project(gr, fn, fr, slide, fix_fn, iters=PROJECT_STEPS):
    """Finger forces moved to zero net moment (to rounding) inside their sets: points of W_int.

    fn (K, m) normal forces, fr (K, m, 3) friction vectors (the coordinates of G's rows
    1-3); ``slide`` (K, m): on the cone (``|fr| = mu fn``; moved along it, so it stays on it),
    else inside (moved freely, and put on the cone where it would leave it); ``fix_fn``
    (K, m): normal force held. Least-norm steps on the three moment equations, normal forces
    clipped to their bounds (l1: all scaled down to the budget at the end). Returns the net
    forces (K, 3) and which rows reached zero moment (K,) bool.
    """
    K, m = fn.shape
    F, ok = _project_rows(gr.G, gr.pin_w, gr.mu, gr.f_max, gr.l1, np.array(fn, dtype=float),
                          np.array(fr, dtype=float).reshape(K, m, 3), np.array(slide, dtype=np.bool_),
                          np.array(fix_fn, dtype=np.bool_), int(iters))
    return F, ok


@kernel
def _project_rows(G, pin_w, mu, f_max, l1, fn, fr, slide, fix_fn, iters):
    """The loop of `project` (arrays as it takes them, changed in place): returns F, ok."""
    K, m = fn.shape
    mask = np.empty((m, 3))
    for i in range(m):
        for c in range(3):
            mask[i, c] = 0.0 if pin_w[i, c] else 1.0
    for k in range(K):
        for i in range(m):
            f = max(fn[k, i], 0.0)
            if not l1:
                f = min(f, f_max)
            fn[k, i] = f
            nfr = 0.0
            for c in range(3):
                fr[k, i, c] *= mask[i, c]
                nfr += fr[k, i, c] * fr[k, i, c]
            nfr = np.sqrt(nfr)
            out = nfr > mu * f
            if out:
                for c in range(3):
                    fr[k, i, c] *= mu * f / max(nfr, TINY)
            slide[k, i] = (slide[k, i] or out) and f > 0
            fix_fn[k, i] = fix_fn[k, i] or f <= 0
    M = np.empty((K, 3))
    res = np.empty(K)
    om = np.empty((m, 3))
    Tb = np.empty((m, 3, 2))
    Dt = np.empty((4 * m, 3))
    N = np.empty((3, 3))
    rhs = np.empty(3)
    x = np.empty(3)
    step = np.empty(4 * m)
    axis = np.array([0.0, 0.0, 1.0])
    for k in range(K):
        for it in range(iters + 1):
            for c in range(3):
                acc = 0.0
                for i in range(m):
                    acc += fn[k, i] * G[i, 0, 3 + c]
                    for r in range(3):
                        acc += fr[k, i, r] * G[i, 1 + r, 3 + c]
                M[k, c] = acc
            res[k] = max(abs(M[k, 0]), abs(M[k, 1]), abs(M[k, 2])) / f_max
            if it == iters or not res[k] > PROJECT_DONE:
                break
            for i in range(m):
                live = fn[k, i] > 0
                sl = slide[k, i] and live
                for c in range(3):
                    om[i, c] = fr[k, i, c] / max(mu * fn[k, i], TINY)
                tangent_row(om[i] if slide[k, i] else axis, Tb[i])
                for c in range(3):
                    Tb[i, c, 0] *= mask[i, c]
                    Tb[i, c, 1] *= mask[i, c]
                # knob rows and their moments: normal force (along the cone when sliding),
                # then two tangents (sliding) or the three friction components (sticking)
                wn = 1.0 if live and not fix_fn[k, i] else 0.0
                ws = 1.0 if live and not slide[k, i] else 0.0
                for c in range(3):
                    c0 = G[i, 0, 3 + c]
                    if slide[k, i]:
                        acc = 0.0
                        for r in range(3):
                            acc += om[i, r] * G[i, 1 + r, 3 + c]
                        c0 = c0 + mu * acc
                    Dt[4 * i, c] = c0 * wn
                    for r in range(3):
                        Dt[4 * i + 1 + r, c] = G[i, 1 + r, 3 + c] * mask[i, r] * ws
                    if sl:
                        for p in range(2):
                            acc = 0.0
                            for r in range(3):
                                acc += Tb[i, r, p] * G[i, 1 + r, 3 + c]
                            Dt[4 * i + 1 + p, c] += acc
            for a in range(3):
                for b in range(3):
                    acc = 0.0
                    for r in range(4 * m):
                        acc += Dt[r, a] * Dt[r, b]
                    N[a, b] = acc
            ridge = PROJECT_RIDGE * (N[0, 0] + N[1, 1] + N[2, 2]) + TINY
            for a in range(3):
                N[a, a] += ridge
                rhs[a] = M[k, a]
            solve_lu(N, rhs, x)
            for r in range(4 * m):
                step[r] = -(Dt[r, 0] * x[0] + Dt[r, 1] * x[1] + Dt[r, 2] * x[2])
            for i in range(m):
                f0 = fn[k, i]
                f = f0 + step[4 * i]
                if not l1:
                    fix_fn[k, i] = fix_fn[k, i] or f >= f_max
                    f = min(f, f_max)
                fix_fn[k, i] = fix_fn[k, i] or f <= 0
                f = max(f, 0.0)
                if slide[k, i]:
                    # a step along the cone's tangent plane, back onto the unit circle/sphere
                    n2 = 0.0
                    for c in range(3):
                        om[i, c] = om[i, c] * (mu * f0) + Tb[i, c, 0] * step[4 * i + 1] + Tb[i, c, 1] * step[4 * i + 2]
                        n2 += om[i, c] * om[i, c]
                    n2 = max(np.sqrt(n2), TINY)
                    for c in range(3):
                        fr[k, i, c] = mu * f * om[i, c] / n2
                else:
                    n2 = 0.0
                    for c in range(3):
                        fr[k, i, c] += step[4 * i + 1 + c] * mask[i, c]
                        n2 += fr[k, i, c] * fr[k, i, c]
                    n2 = np.sqrt(n2)
                    if n2 > mu * f:
                        for c in range(3):
                            fr[k, i, c] *= mu * f / max(n2, TINY)
                        slide[k, i] = True
                slide[k, i] = slide[k, i] and f > 0
                fn[k, i] = f
                if not f > 0:
                    for c in range(3):
                        fr[k, i, c] = 0.0
    F = np.empty((K, 3))
    ok = np.empty(K, dtype=np.bool_)
    for k in range(K):
        total = 0.0
        for i in range(m):
            total += fn[k, i]
        scale = min(1.0, f_max / max(total, TINY)) if l1 else 1.0
        fin = True
        for c in range(3):
            acc = 0.0
            for i in range(m):
                acc += fn[k, i] * G[i, 0, c]
                for r in range(3):
                    acc += fr[k, i, r] * G[i, 1 + r, c]
            F[k, c] = acc * scale
            fin = fin and np.isfinite(F[k, c])
        ok[k] = np.isfinite(res[k]) and res[k] * scale <= MOMENT_TOL and fin
    return F, ok


class Charts:
    """Second-order models of the boundary pieces around exact minimisers.

    For minimiser ``opts[k]`` the exact conditions with the net force's coordinates along a
    basis (e1, e2) of the plane orthogonal to its u* prescribed (mode "chart") define the
    boundary piece of its structure; its unknowns X are expanded to second order in the
    offsets ``dz`` of those coordinates (first derivatives from the Jacobian, second ones
    from central differences of the residual). `points` reads the finger forces off the
    expansion (on the cone for sliding fingers) and moves them to zero net moment
    (`project`): points of W_int on or just inside the boundary, without a solve per point.
    """

    def __init__(self, gr):
        self.gr, self.opts = gr, []
        n = layout(gr.m)
        self.Xc, self.V, self.X2 = np.zeros((0, n)), np.zeros((0, n, 2)), np.zeros((0, n, 3))
        self.E1, self.E2, self.Z0 = np.zeros((0, 3)), np.zeros((0, 3)), np.zeros((0, 2))
        self.U, self.F0 = np.zeros((0, 3)), np.zeros((0, 3))
        self.kinds, self.sticks = np.zeros((0, gr.m), dtype=np.int64), np.zeros((0, gr.m), dtype=np.bool_)

    def add(self, opts):
        """Expand the boundary pieces at the minimisers opts (list of `Optimum`); returns
        their indices."""
        gr, n = self.gr, layout(self.gr.m)
        k = len(opts)
        Xc = np.array([o.X for o in opts])
        kind = np.array([o.kind for o in opts], dtype=np.int64)
        stick = np.array([o.stick for o in opts], dtype=np.bool_)
        B = tangent_basis(Xc[:, :3])
        e1, e2 = B[:, :, 0], B[:, :, 1]
        F0 = np.array([o.point for o in opts])
        fx = np.zeros((k, 8))
        fx[:, :3], fx[:, 3:6] = e1, e2
        fx[:, 6], fx[:, 7] = (F0 * e1).sum(1), (F0 * e2).sum(1)
        h = DIFF_STEP * np.array([o.value for o in opts])
        V, X2 = np.zeros((k, n, 2)), np.zeros((k, n, 3))
        J, D2 = np.zeros((k, n, n)), np.zeros((k, n, 3))
        args = (gr.G, gr.GtG, gr.pin_w, gr.mu, gr.f_max, gr.l1, kind, stick, Xc, fx, h, V, X2, J, D2)
        ok_v, ok_2 = _expansion_rows(*args, np.ones(k, dtype=np.bool_))
        if not ok_v.all():  # a singular chart: the pseudo-inverse, and the differences along it
            bad = ~ok_v
            V[bad] = np.linalg.pinv(J[bad], rcond=PINV_RCOND)[:, :, 1:3]
            ok_2[bad] = _expansion_rows(*args, ok_v)[1][bad]
        if not ok_2.all():
            bad = ~ok_2
            X2[bad] = -np.linalg.pinv(J[bad], rcond=PINV_RCOND) @ D2[bad]
        z0 = fx[:, 6:]
        self.opts += list(opts)
        self.Xc = np.concatenate([self.Xc, Xc])
        self.V = np.concatenate([self.V, V])
        self.X2 = np.concatenate([self.X2, X2])  # second derivatives: (00, 01, 11)
        self.E1, self.E2 = np.concatenate([self.E1, e1]), np.concatenate([self.E2, e2])
        self.Z0 = np.concatenate([self.Z0, z0])
        self.U, self.F0 = np.concatenate([self.U, Xc[:, :3]]), np.concatenate([self.F0, F0])
        self.kinds, self.sticks = np.concatenate([self.kinds, kind]), np.concatenate([self.sticks, stick])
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
        minimisers ``idx[i]``, before `project`: (fn, fr, slide, fix_fn, ok_in, sizes)."""
        gr = self.gr
        sizes = [len(dz) for dz in dzs]
        own = np.repeat(np.asarray(idx, dtype=np.int64), sizes)
        dz = np.concatenate(dzs) if dzs else np.zeros((0, 2))
        fn, fr, slide, fix_fn, ok_in = _expanded_forces(self.Xc, self.V, self.X2, own, np.ascontiguousarray(dz),
                                                        self.kinds, self.sticks, gr.G, gr.mu, gr.f_max, gr.l1)
        return fn, fr, slide, fix_fn, ok_in, sizes

    def points(self, idx, dzs):
        """Points (j, 3) for offsets dzs[i] (j_i, 2) around minimisers ``idx[i]``, and which
        offsets gave one (bool arrays)."""
        sizes = [len(dz) for dz in dzs]
        if not sum(sizes):
            return np.zeros((0, 3)), [np.zeros(0, dtype=bool) for _ in dzs]
        fn, fr, slide, fix_fn, ok_in, sizes = self.forces(idx, dzs)
        F, ok = project(self.gr, fn, fr, slide, fix_fn)
        ok &= ok_in
        return F[ok], np.split(ok, np.cumsum(sizes)[:-1])


@kernel
def _expansion_rows(G, GtG, pin_w, mu, f_max, l1, kind, stick, Xc, fx, h, V, X2, J, D2, solve_v):
    """`Charts.add`'s expansions row by row: at the minimiser Xc[k] the Jacobian J[k] of the
    chart conditions, where ``solve_v[k]`` the first derivatives ``V[k] = dX / dzeta`` (a
    solve for the chart's two coordinates; else V[k] as given), the second differences of
    the residual D2[k] (00, 01, 11: central, step h[k] along V's columns and their sum)
    and ``X2[k] = -J^-1 D2``. Returns whether each row's V and X2 solves held (pivots,
    finite, below SOLVE_CAP); where not the caller takes the pseudo-inverse."""
    K, n = Xc.shape
    m = G.shape[0]
    ok_v = np.ones(K, dtype=np.bool_)
    ok_2 = np.ones(K, dtype=np.bool_)
    R0 = np.empty(n)
    R = np.empty(n)
    Jt = np.empty((n, n))
    wr = np.empty(6)
    fn = np.empty(m)
    X = np.empty(n)
    D = np.empty((3, n))
    col = np.empty(n)
    d = np.empty(n)
    A = np.empty((n, n))
    b = np.empty(n)
    x = np.empty(n)
    free = np.empty(n, dtype=np.int64)
    for k in range(K):
        conditions_row(G, GtG, pin_w, mu, f_max, l1, kind[k], stick[k], 2, Xc[k], fx[k], R0, J[k], wr, fn)
        if solve_v[k]:
            for c in range(2):
                for j in range(n):
                    col[j] = 1.0 if j == 1 + c else 0.0
                good = solve_held(J[k], col, d, A, b, x, free)
                for j in range(n):
                    V[k, j, c] = d[j]
                    good = good and np.isfinite(d[j]) and abs(d[j]) < SOLVE_CAP
                ok_v[k] = ok_v[k] and good
            if not ok_v[k]:
                continue
        hk = h[k]
        for c in range(3):
            for sgn in (1.0, -1.0):
                for j in range(n):
                    dj = V[k, j, c] if c < 2 else V[k, j, 0] + V[k, j, 1]
                    X[j] = Xc[k, j] + sgn * (hk * dj)
                conditions_row(G, GtG, pin_w, mu, f_max, l1, kind[k], stick[k], 2, X, fx[k], R, Jt, wr, fn)
                for j in range(n):
                    D[c, j] = R[j] if sgn > 0 else D[c, j] + R[j] - 2.0 * R0[j]
        for j in range(n):
            D2[k, j, 0] = D[0, j] / (hk * hk)
            D2[k, j, 2] = D[1, j] / (hk * hk)
            D2[k, j, 1] = 0.5 * (D[2, j] / (hk * hk) - D2[k, j, 0] - D2[k, j, 2])
        for c in range(3):
            for j in range(n):
                col[j] = D2[k, j, c]
            good = solve_held(J[k], col, d, A, b, x, free)
            for j in range(n):
                X2[k, j, c] = -d[j]
                good = good and np.isfinite(d[j]) and abs(d[j]) < SOLVE_CAP
            ok_2[k] = ok_2[k] and good
    return ok_v, ok_2


@kernel
def _expanded_forces(Xc, V, X2, own, dz, kinds, sticks, G, mu, f_max, l1):
    """`Charts.forces` row by row: the unknowns ``Xc + V dz + X2 quad(dz) / 2`` of the
    expansion ``own[j]`` at offset ``dz[j]``, read as finger forces (sliding ones on the
    cone along ``z``)."""
    K, n, m = len(own), Xc.shape[1], G.shape[0]
    fn = np.zeros((K, m))
    fr = np.zeros((K, m, 3))
    slide = np.zeros((K, m), dtype=np.bool_)
    fix_fn = np.zeros((K, m), dtype=np.bool_)
    ok_in = np.ones(K, dtype=np.bool_)
    X = np.empty(n)
    z = np.empty(3)
    for k in range(K):
        o = own[k]
        a, b = dz[k, 0], dz[k, 1]
        q0, q1, q2 = a * a, 2.0 * a * b, b * b
        for j in range(n):
            X[j] = Xc[o, j] + (V[o, j, 0] * a + V[o, j, 1] * b) + 0.5 * (X2[o, j, 0] * q0 + X2[o, j, 1] * q1
                                                                       + X2[o, j, 2] * q2)
            ok_in[k] = ok_in[k] and np.isfinite(X[j])
        for i in range(m):
            kd = kinds[o, i]
            live = kd != IDLE
            stk = sticks[o, i] and live
            for c in range(3):
                acc = 0.0
                for j in range(6):
                    acc += G[i, 1 + c, j] * X[j]
                z[c] = acc
            nz = max(np.sqrt(z[0] * z[0] + z[1] * z[1] + z[2] * z[2]), TINY)
            f = X[8 + i] * (f_max if l1 else 1.0) if live else 0.0
            fn[k, i] = f
            ok_in[k] = ok_in[k] and f >= 0.0
            slide[k, i] = live and not stk
            fix_fn[k, i] = kd == AT_BOUND
            for c in range(3):
                fr[k, i, c] = mu * f / nz * z[c] if slide[k, i] else X[8 + m + 3 * i + c]
    return fn, fr, slide, fix_fn, ok_in


class ProjectBatch:
    """Sets of finger forces collected for one `project` call: `add` returns a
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
        F, ok = project(self.gr, *cat[:4])
        ok &= cat[4]
        cuts = np.cumsum([len(t[0]) for t in self.sets])[:-1]
        parts = [f[o] for f, o in zip(np.split(F, cuts), np.split(ok, cuts))]
        return [parts[x.k] if isinstance(x, _Slot) else x for x in items]


@dataclass(frozen=True, slots=True)
class _Slot:
    """The place of the k-th set of a `ProjectBatch` in a list of points."""

    k: int


@lru_cache(maxsize=None)
def _ring_pattern(per_ring):
    """(2, per_ring, 2) unit circle points of the even and the odd (rotated) rings (read-only)."""
    ang = 2 * np.pi * (np.arange(per_ring)[None, :] + 0.5 * np.arange(2)[:, None]) / per_ring
    pattern = np.stack([np.cos(ang), np.sin(ang)], axis=2)
    pattern.setflags(write=False)
    return pattern


def support_forces(gr, dirs, duals):
    """Finger forces near the support points of unit directions dirs (k, 3), and upper bounds.

    Smoothed solves through SUPPORT_LEVELS warm-started from the nearest known dual points
    ``duals`` (n, 6); their finger forces, moved to zero net moment by `project`, lie within
    about ``SUPPORT_LEVELS[-1] * f_max`` per finger of the boundary. Returns the forces
    (fn (k, m), fr (k, m, 3)), the exact support values (k,) (upper bounds of Q) and the dual
    points (k, 6).
    """
    lam0 = duals[np.argmax(duals[:, :3] @ dirs.T, axis=0), 3:]
    W = np.concatenate([dirs, lam0], axis=1)
    for eps in SUPPORT_LEVELS:
        W, _, _ = newton(gr, W, eps, "lam", max_iter=SUPPORT_STEPS, gtol=FAR_GTOL)
    return smoothed_forces(gr, W, SUPPORT_LEVELS[-1]), exact_value(gr, W), W


def _ring_offsets(opts, best, tol):
    """Offsets (j_i, 2) of the rings around each minimiser of opts: the first at
    ``FIRST_RING sqrt(s + tol) q``, ``s`` its excess over the best value (a higher minimum
    needs no fine rings), then the CHART_RADII rings farther out; CHART_PER_RING points on
    each, alternate rings turned by half a step."""
    values = np.array([o.value for o in opts])
    r0 = FIRST_RING * np.sqrt(np.maximum(values / best - 1.0, 0.0) + tol)
    radii = np.concatenate([r0[:, None], np.broadcast_to(CHART_RADII[1:], (len(opts), len(CHART_RADII) - 1))], axis=1)
    kept = np.concatenate([np.ones((len(opts), 1), dtype=bool), radii[:, 1:] > RING_GAP * r0[:, None]], axis=1)
    turn = (np.cumsum(kept, axis=1) - 1) % 2  # a ring's place among those kept, odd ones turned
    pts = values[:, None, None, None] * radii[:, :, None, None] * _ring_pattern(CHART_PER_RING)[turn]
    return [p[k].reshape(-1, 2) for p, k in zip(pts, kept)]


def lower_bound(gr, S, tol):
    """q_lower: the inradius of the hull of the points of W_int, refined where it falls short.

    The points: those met in the search, the coarse map converged (far field), and rings of
    boundary points around every verified local minimum within MINIMA_SPAN of the best
    (`Charts`). Then, up to MAX_BRACKET_ROUNDS times, for the facets closer than
    ``q_upper * (1 - tol)``: near a ringed minimum, the boundary point above the facet's
    centroid (solved exactly, `chart_points`); elsewhere points near the support points in
    the facets' normal directions, and where those come within MINIMA_SPAN of the best value
    away from the known minima (LOW_SPAN near them), a local search there (a minimum found
    gets its own rings; a better one lowers q). Returns q_lower, whether every ringed
    minimum is isolated, and whether a valley was searched (`search.valley`).
    """
    hull = GrowingHull()  # the points only grow: Qhull adds each round's to the hull it has
    try:
        return _refine(gr, S, tol, hull)
    finally:
        hull.close()


def _refine(gr, S, tol, hull):
    """The work of `lower_bound`, the hull of its points kept in ``hull`` (`GrowingHull`)."""
    charts = Charts(gr)
    ringed = []

    def ring_new(batch=None):
        new = [o for o in sorted(S.optima, key=lambda o: o.value)
               if o.value <= S.best_val * (1 + MINIMA_SPAN) and not any(o is c for c in ringed)][: CHART_MAX - len(ringed)]
        if not new:
            return []
        idx = charts.add(new)
        ringed.extend(new)
        dzs = _ring_offsets(new, S.best_val, tol)
        if batch is None:
            return [charts.points(idx, dzs)[0]]
        if not sum(len(dz) for dz in dzs):
            return []
        fn, fr, slide, fix_fn, ok_in, _ = charts.forces(idx, dzs)
        return [batch.add(fn, fr, slide, fix_fn, ok_in)]

    # the far field and the first rings: their finger forces projected together (one batch)
    fn, fr = smoothed_forces(gr, S.coarse, EPS_COARSE)
    slide, fix_fn = np.zeros(fn.shape, dtype=bool), np.zeros(fn.shape, dtype=bool)
    ok_in = np.ones(len(fn), dtype=bool)
    first = [o for o in sorted(S.optima, key=lambda o: o.value) if o.value <= S.best_val * (1 + MINIMA_SPAN)][:CHART_MAX]
    if first:
        idx = charts.add(first)
        ringed.extend(first)
        dzs = _ring_offsets(first, S.best_val, tol)
        if sum(len(dz) for dz in dzs):
            cf = charts.forces(idx, dzs)
            fn, fr = np.concatenate([fn, cf[0]]), np.concatenate([fr, cf[1]])
            slide, fix_fn = np.concatenate([slide, cf[2]]), np.concatenate([fix_fn, cf[3]])
            ok_in = np.concatenate([ok_in, cf[4]])
    F, ok = project(gr, fn, fr, slide, fix_fn)
    pts = np.concatenate(S.points + [F[ok & ok_in]])
    q_lower, normals, dist, centroids = hull.update(pts, HULL_KEEP * S.best_val)
    isolated = all(o.isolated for o in ringed)
    in_valley = False
    for _ in range(MAX_BRACKET_ROUNDS if isolated else 0):
        target = S.best_val * (1 - tol)
        if normals is None or q_lower >= target:
            break
        n_pts = len(S.points)
        if valley(gr, S, charts):  # its minima found and ringed; the hull would need hundreds of points
            in_valley = True
            pts = np.concatenate([pts] + S.points[n_pts:] + ring_new())
            q_lower = hull.update(pts, HULL_KEEP * S.best_val)[0]
            isolated = all(o.isolated for o in ringed)
            break
        bad = np.argsort(dist)[:BAD_FACETS]
        bad = bad[dist[bad] < target]
        new, far = [], np.ones(len(bad), dtype=bool)
        if ringed:  # each facet to the first ringed minimum whose direction is near its normal
            close = normals[bad] @ charts.U.T > np.cos(NEAR_ANGLE)
            first = np.where(close.any(axis=1), np.argmax(close, axis=1), -1)
            near = np.flatnonzero(first >= 0)
            near = near[np.argsort(first[near], kind="stable")]  # grouped by minimum
            if len(near):  # exact boundary points (the expansion is what left these facets short)
                own = first[near]
                d = centroids[bad[near]] - charts.F0[own]
                dz = np.stack([(d * charts.E1[own]).sum(axis=1), (d * charts.E2[own]).sum(axis=1)], axis=1)
                cp, done = chart_points(gr, charts, own, dz)
                new.append(cp)
                far[first >= 0] = False
                far[near[~done]] = True
        batch = ProjectBatch(gr)  # the finger forces of this round, projected together
        if np.any(far):
            dirs = normals[bad[far]]
            (fn, fr), values, Ws = support_forces(gr, dirs, np.concatenate(S.duals))
            new.append(batch.add(fn, fr))
            # and exact ones above the facets (the support points lie within about
            # SUPPORT_LEVELS[-1] f_max of the boundary: too far to close a fine bracket)
            ex, done = points_above(gr, Ws, SUPPORT_LEVELS[-1], centroids[bad[far]], CHART_STEPS, CHART_SWITCHES)
            new.append(ex[done])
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
        q_lower, normals, dist, centroids = hull.update(pts, HULL_KEEP * S.best_val)
        isolated = all(o.isolated for o in ringed)
        if not isolated:
            break
    return min(q_lower, S.best_val), isolated, in_valley

