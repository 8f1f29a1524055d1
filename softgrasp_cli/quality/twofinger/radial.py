"""The radial function of two-finger W_int, in closed form for many directions at once
(docs/quality.md, "Which method").

With two fingers the zero-moment condition leaves, for a net force ``t u`` along a fixed
direction ``u``, two unknowns (a squeeze ``s`` along the line of the contacts and a split
``sig`` of the torsion), so ``rho(u) = max{t : t u in W_int}`` is a 3-variable second-order
cone program, solved here exactly for hundreds of directions in one batch of numpy calls.

With ``x = (t, s, sig)`` (f_max = 1, lengths scaled to the grasp) every finger quantity is
linear in ``x``: finger ``i``'s local vector ``y_i = (f_n, f_t . t1, f_t . t2, tau / e_n) =
Y_i x``, ``Y_i`` (4, 3), whose first column depends linearly on ``u``. Its friction set is the
cone ``C_i: |Z_i x| <= mu a_i . x`` (``a_i``, ``Z_i`` the rows of ``Y_i``) and the force bound
``a_i . x <= 1`` (linf) or ``(a_1 + a_2) . x <= 1`` (l1). The cones are homogeneous, so
``rho`` is the largest ratio ``t / N(x)`` over rays of ``C_1 & C_2``, ``N = max(a_1 . x,
a_2 . x)`` (linf) or ``a_1 . x + a_2 . x`` (l1). The optimal ray is one of finitely many
candidates:

- a critical ray of the ratio on the boundary of one cone (``N`` one linear piece): the
  boundary rays of ``C_i`` are ``Y_i^+ (1, mu w(phi))`` with ``w`` on a circle, so the
  ratio is a quotient of first-degree trigonometric polynomials in ``phi``: closed form;
- a kink ray of ``N`` (``a_1 . x = a_2 . x``, both fingers at f_max) on a cone's boundary:
  closed form;
- a ray on both cones' boundaries: the roots of a second-degree trigonometric polynomial,
  a quartic solved in closed form and polished by Newton's method.

The largest ratio over the feasible candidates (each checked against every constraint) is
``rho(u)``, and ``rho(u) u`` is a point of W_int. `verify` checks an optimum's KKT
conditions (the problem is convex, so they certify it).
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import nnls

from ...frames import cross_rows, tangent_basis
from ...tolerances import TINY

#: Newton steps polishing the two-cone roots after the closed form.
NEWTON_STEPS = 1
#: Constraint violation (relative to the finger's force scale) a candidate may have and
#: still count as feasible: rounding, amplified where a finger's cone is thin (small e_n)
#: and two cones meet almost tangentially (a near-double root).
FEAS_TOL = 1e-8
#: Smallest e_n (relative to the grasp's size) handled here; nearly point contacts go to
#: the general solver (their cones are too thin for the closed form's rounding).
MIN_E = 1e-6


def _skew(a):
    return np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])


class Pair:
    """Per-grasp constants of the radial problem (see the module docstring).

    Built by `make_pair`, which returns None when the reduction does not apply (a point
    contact, contacts that coincide, or both normals orthogonal to the contacts' line).
    """

    __slots__ = ("Yt", "Yt_flat", "Ys", "Ps", "PsT", "Pi", "E", "Et", "mu", "l1", "length", "f_max")

    def __init__(self, Yt, Ys, mu, l1, length, f_max):
        self.Yt, self.Ys, self.mu, self.l1, self.length, self.f_max = Yt, Ys, mu, l1, length, f_max
        self.Yt_flat = np.ascontiguousarray(Yt.reshape(8, 3).T)  # u (3,) -> t-columns (8,)
        # per finger: Ps (2, 4) the least-squares inverse of the constant columns Ys (4, 2),
        # Pi (4, 4) the projector onto their orthogonal complement, E (4, 2) a basis of it
        YsT = np.swapaxes(Ys, 1, 2)
        self.Ps = np.linalg.solve(YsT @ Ys, YsT)
        self.Pi = np.eye(4)[None] - Ys @ self.Ps
        self.E = np.linalg.svd(Ys, full_matrices=True)[0][:, :, 2:]
        self.PsT, self.Et = np.swapaxes(self.Ps, 1, 2).copy(), np.swapaxes(self.E, 1, 2).copy()


def make_pair(points, normals, e_n, center, mu, f_max, l1):
    """`Pair` for two contacts, or None where the reduction does not apply."""
    r = points - center
    length = max(float(np.max(np.linalg.norm(r, axis=1))), float(np.max(e_n)), TINY)
    r, e = r / length, e_n / length
    d = r[1] - r[0]
    dd = float(d @ d)
    if dd < 1e-12 or e.min() < MIN_E:
        return None
    dh = d / np.sqrt(dd)
    c = normals @ dh
    ng2 = float(c @ c)
    if ng2 < 1e-12:
        return None
    ng = np.sqrt(ng2)
    # torsion-split mode: torsions (c_2, -c_1) / ng, forces +-g with d x g = -(torsion moment)
    gam = np.array([c[1], -c[0]]) / ng
    mvec = gam[0] * normals[0] + gam[1] * normals[1]
    g = cross_rows(d, mvec) / dd
    # particular solution per unit t along u: torsions k c_i (least norm), f2 = Mf u
    kappa = cross_rows(r[0], dh) / ng2
    Wm = -_skew(r[0]) - np.outer(c[0] * normals[0] + c[1] * normals[1], kappa)
    Mf = -_skew(d) @ Wm / dd
    f_t = [np.eye(3) - Mf, Mf]  # finger forces per unit t (as matrices acting on u)
    f_s = [-dh, dh]
    f_g = [-g, g]
    Yt = np.zeros((2, 4, 3))
    Ys = np.zeros((2, 4, 2))
    T = tangent_basis(normals)
    bases = np.stack([normals, T[:, :, 0], T[:, :, 1]], axis=1)  # rows n, t1, t2
    for i in range(2):
        basis = bases[i]
        Yt[i, :3] = basis @ f_t[i]
        Yt[i, 3] = c[i] * kappa / e[i]
        Ys[i, :3, 0] = basis @ f_s[i]
        Ys[i, :3, 1] = basis @ f_g[i]
        Ys[i, 3, 1] = gam[i] / e[i]
    return Pair(Yt, Ys, float(mu), bool(l1), length, float(f_max))


def _trig1_roots(P, Q, S):
    """Both phi (..., 2) with P cos + Q sin + S = 0 (NaN where none)."""
    w = np.arccos(-S / np.hypot(P, Q))
    base = np.arctan2(Q, P)
    return np.stack([base + w, base - w], axis=-1)


def radial_values(pr, U):
    """Radial function of W_int along the unit rows of U (N, 3).

    Returns
    -------
    rho : (N,) float
        ``max{t : t u in W_int}`` in newtons (0 where only t = 0 is feasible).
    x : (N, 3) float
        The optimal ``(t, s, sig)`` (scaled units, f_max = 1).
    valid : (N,) bool
        False where a cone degenerates along u (its rays cannot be parametrised there; a
        grasp's symmetry axis, for instance): rho is then only a lower bound.
    """
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        return _radial_values(pr, U)


def _radial_values(pr, U):
    N, mu = len(U), pr.mu
    Y = np.empty((N, 2, 4, 3))
    yt = (U @ pr.Yt_flat).reshape(N, 2, 4)  # the t-columns (u-dependent)
    Y[..., 0] = yt
    Y[..., 1:] = pr.Ys
    # boundary rays of each cone: y = (1, mu w), w on the circle nu0 + mu nu'.w = 0, |w| = 1,
    # nu the normal of the image of Y in R^4; then x = M y. With the constant columns Ys:
    # wt = Pi yt (yt's part off their span), nu = wt turned by 90 degrees in that span's
    # complement, t = wt.y / |wt|^2 and (s, sig) = Ps (y - yt t).
    wt = (pr.Pi @ yt[..., None])[..., 0]
    we = (pr.Et @ wt[..., None])[..., 0]  # (N, 2, 2): coordinates in the complement
    nu = (pr.E @ np.stack([-we[..., 1], we[..., 0]], axis=-1)[..., None])[..., 0]
    w2 = (wt * wt).sum(-1)
    nup = nu[..., 1:]
    nn = np.sqrt((nup * nup).sum(-1))
    nh = nup / nn[..., None]
    h = -nu[..., 0] / (mu * nn)
    rad = np.sqrt(1.0 - h * h)  # NaN where the cone is only its apex (|h| > 1)
    B = tangent_basis(nh.reshape(-1, 3)).reshape(N, 2, 3, 2)
    b1, b2 = B[..., 0], B[..., 1]
    valid = (w2 > 1e-24 * (yt * yt).sum(-1)).all(axis=1)
    # terms y_j (N, 2, 3 terms, 4): (1, mu h nh), (0, mu rad b1), (0, mu rad b2)
    Yj = np.zeros((N, 2, 3, 4))
    Yj[:, :, 0, 0] = 1.0
    Yj[:, :, 0, 1:] = (mu * h)[..., None] * nh
    Yj[:, :, 1, 1:] = (mu * rad)[..., None] * b1
    Yj[:, :, 2, 1:] = (mu * rad)[..., None] * b2
    xt = (Yj @ wt[..., None])[..., 0] / w2[..., None]  # (N, 2, 3)
    Xs = (Yj - xt[..., None] * yt[:, :, None, :]) @ pr.PsT  # (N, 2, 3, 2)
    X = np.empty((N, 2, 3, 3))  # terms (1, cos, sin) x components (t, s, sig)
    X[..., 0] = xt
    X[..., 1:] = Xs
    X = X.reshape(2 * N, 3, 3)
    a = Y[:, :, 0, :]  # (N, 2, 3): normal-force rows
    aT = np.repeat(np.swapaxes(a, 1, 2), 2, axis=0)  # (2N, 3, 2)
    den = X @ aT  # (2N, 3 terms, 2 fingers)
    num = X[:, :, 0]
    if pr.l1:
        d = den.sum(2)
        P = (num[:, 2] * d[:, 0] - num[:, 0] * d[:, 2])[:, None]
        Q = (num[:, 0] * d[:, 1] - num[:, 1] * d[:, 0])[:, None]
        S = (num[:, 2] * d[:, 1] - num[:, 1] * d[:, 2])[:, None]
    else:
        kink = den[:, :, 0] - den[:, :, 1]
        A, B, C = num[:, 0, None], num[:, 1, None], num[:, 2, None]
        D, E, F = den[:, 0], den[:, 1], den[:, 2]
        P = np.concatenate([C * D - A * F, kink[:, 1, None]], axis=1)
        Q = np.concatenate([A * E - B * D, kink[:, 2, None]], axis=1)
        S = np.concatenate([C * E - B * F, kink[:, 0, None]], axis=1)
    phi = _trig1_roots(P, Q, S).reshape(N, -1)  # cone 1's then cone 2's angles
    if not pr.l1:
        # on its own cone a finger's normal force is f_max throughout, so of that piece's two
        # critical rays the first is the maximum of t, the second its minimum: never optimal
        phi = phi[:, _LINF_KEEP]
    k1 = phi.shape[1] // 2
    phi = np.concatenate([phi, _two_cone_roots(mu, X[0::2], Y[:, 1])], axis=1)
    Xn = X.reshape(N, 2, 3, 3)
    cone = np.zeros(phi.shape[1], dtype=np.int64)  # the cone whose boundary each angle is on
    cone[k1:2 * k1] = 1
    Xk = Xn[:, cone]  # (N, K, 3 terms, 3)
    rays = Xk[:, :, 0] + np.cos(phi)[..., None] * Xk[:, :, 1] + np.sin(phi)[..., None] * Xk[:, :, 2]
    # every constraint at every candidate ray
    yy = rays @ Y.transpose(0, 3, 1, 2).reshape(N, 3, 8)  # (N, K, 8)
    fn = yy[:, :, 0::4]
    zz = np.sqrt((yy * yy) @ _FRICTION_ROWS)  # (N, K, 2): |friction part| per finger
    tolr = FEAS_TOL * (np.abs(fn) + zz)
    feas = ((fn >= -tolr) & (zz <= mu * fn + tolr)).all(2)
    norm = fn.sum(2) if pr.l1 else fn.max(2)
    ratio = rays[:, :, 0] / norm
    ratio = np.where(feas & (norm > 0.0) & np.isfinite(ratio), ratio, -np.inf)
    k = np.argmax(ratio, axis=1)
    idx = np.arange(N)
    best = ratio[idx, k]
    pos = best > 0.0
    rho = np.where(pos, best, 0.0)
    xbest = np.where(pos[:, None], rays[idx, k] / np.where(pos, norm[idx, k], 1.0)[:, None], 0.0)
    return pr.f_max * rho, xbest, valid


def _two_cone_roots(mu, X, Yo):
    """phi (N, 4) on cone 1's boundary rays X (N, 3 terms, 3) where cone 2 (rows Yo (N, 4, 3))
    is met: the roots of a second-degree trigonometric polynomial in phi, a quartic in
    tan((phi - PHI0) / 2) solved in closed form and polished by Newton's method. A complex
    root gives its real part (a candidate that the feasibility check then judges), so none
    is lost; the fixed turn PHI0 keeps the quartic's degree unless a root lies at PHI0 + pi."""
    V = X @ np.swapaxes(Yo, 1, 2)  # (N, 3 terms, 4): cone 2's local vector along the rays
    p = (V * np.array([-mu * mu, 1.0, 1.0, 1.0])) @ np.swapaxes(V, 1, 2)  # |V'|^2 - mu^2 V0^2
    c0 = p[:, 0, 0] + 0.5 * (p[:, 1, 1] + p[:, 2, 2])
    a1, b1 = 2.0 * p[:, 0, 1], 2.0 * p[:, 0, 2]
    a2, b2 = 0.5 * (p[:, 1, 1] - p[:, 2, 2]), p[:, 1, 2]
    # in psi = phi - PHI0: c0 + c1 cos psi + s1 sin psi + c2 cos 2psi + s2 sin 2psi
    co = np.empty((len(p), 5, 1))
    co[:, 0, 0] = c0
    co[:, 1, 0] = c1 = a1 * _C1 + b1 * _S1
    co[:, 2, 0] = s1 = b1 * _C1 - a1 * _S1
    co[:, 3, 0] = c2 = a2 * _C2 + b2 * _S2
    co[:, 4, 0] = s2 = b2 * _C2 - a2 * _S2
    coef = np.stack([c0 - c1 + c2, 2.0 * s1 - 4.0 * s2, 2.0 * c0 - 6.0 * c2, 2.0 * s1 + 4.0 * s2, c0 + c1 + c2], axis=1)
    x = 2.0 * np.arctan(_quartic_real_parts(coef))
    for _ in range(NEWTON_STEPS):
        cx, sx = np.cos(x), np.sin(x)
        c2x, s2x = cx * cx - sx * sx, 2.0 * sx * cx
        f = co[:, 0] + co[:, 1] * cx + co[:, 2] * sx + co[:, 3] * c2x + co[:, 4] * s2x
        df = co[:, 2] * cx - co[:, 1] * sx + 2.0 * (co[:, 4] * c2x - co[:, 3] * s2x)
        x = x - np.clip(np.where(df != 0.0, f / df, 0.0), -0.2, 0.2)
    return x + PHI0


PHI0 = 1.0
_C1, _S1, _C2, _S2 = np.cos(PHI0), np.sin(PHI0), np.cos(2 * PHI0), np.sin(2 * PHI0)


def _quartic_real_parts(coef):
    """Real parts (N, 4) of the roots of a4 x^4 + a3 x^3 + a2 x^2 + a1 x + a0 (rows of coef,
    a4 first), by Ferrari's method in real arithmetic (NaN where a4 = 0).

    The depressed quartic ``y^4 + p y^2 + q y + r`` factors as ``(y^2 + s y + al)
    (y^2 - s y + be)`` with ``s = sqrt(2 m)``, ``m`` the largest root of the resolvent cubic
    (positive unless q = 0); each quadratic gives its two real roots, or the real part of
    its complex pair twice.
    """
    a4 = coef[:, 0]
    b, c, d, e = (coef[:, k] / a4 for k in range(1, 5))
    p = c - 0.375 * b * b
    q = d - 0.5 * b * c + 0.125 * b**3
    r = e - 0.25 * b * d + b * b * c / 16.0 - 3.0 * b**4 / 256.0
    m = _cubic_largest_root(p, 0.25 * p * p - r, -0.125 * q * q)
    m = np.maximum(m, 0.0)
    sq = np.sqrt(2.0 * m)
    tiny = sq <= 1e-12 * (1.0 + np.abs(p) + np.sqrt(np.abs(r)))
    qs = np.where(tiny, 0.0, q / np.where(tiny, 1.0, sq))
    out = np.empty((len(coef), 4))
    for j, sign in ((0, 1.0), (2, -1.0)):
        B = sign * sq
        C = 0.5 * p + m - sign * 0.5 * qs
        root = np.sqrt(np.maximum(B * B - 4.0 * C, 0.0))
        out[:, j] = 0.5 * (-B + root)
        out[:, j + 1] = 0.5 * (-B - root)
    if tiny.any():  # q = 0: y^4 + p y^2 + r, z = y^2 (a complex z gives its real part, 0)
        pt, rt = p[tiny], r[tiny]
        disc = np.sqrt(np.maximum(pt * pt - 4.0 * rt, 0.0))
        z1 = np.sqrt(np.maximum(0.5 * (-pt + disc), 0.0))
        z2 = np.sqrt(np.maximum(0.5 * (-pt - disc), 0.0))
        out[tiny] = np.stack([z1, -z1, z2, -z2], axis=1)
    return out - 0.25 * b[:, None]


def _cubic_largest_root(a, b, c):
    """The largest real root of m^3 + a m^2 + b m + c (arrays)."""
    P = b - a * a / 3.0
    Q = 2.0 * a**3 / 27.0 - a * b / 3.0 + c
    D = 0.25 * Q * Q + P**3 / 27.0
    sD = np.sqrt(np.maximum(D, 0.0))
    one = np.cbrt(-0.5 * Q + sD) + np.cbrt(-0.5 * Q - sD)
    Pn = np.where(D > 0.0, -1.0, np.minimum(P, -TINY))  # D <= 0 needs P < 0
    arg = np.clip(1.5 * Q / Pn * np.sqrt(-3.0 / Pn), -1.0, 1.0)
    three = 2.0 * np.sqrt(-Pn / 3.0) * np.cos(np.arccos(arg) / 3.0)
    return np.where(D > 0.0, one, three) - a / 3.0


#: linf critical angles kept: per cone (piece 1, piece 2, kink) x (root 0, root 1), less the
#: own piece's second root (cone 1: piece 1, cone 2: piece 2).
_LINF_KEEP = np.array([0, 2, 3, 4, 5, 6, 7, 8, 10, 11])
_FRICTION_ROWS = np.zeros((8, 2))
_FRICTION_ROWS[1:4, 0] = _FRICTION_ROWS[5:8, 1] = 1.0


def weight_along(pr, a):
    """The radial function along the unit vector a (3,), N, or None where it is zero or does
    not verify."""
    rho, x, valid = radial_values(pr, a[None])
    if not valid[0] or rho[0] <= 0.0:  # a zero is left to the general solver to confirm
        return None
    return float(rho[0]) if verify(pr, a, x[0]) else None


def verify(pr, u, x, tol=1e-7):
    """True when x (3,) satisfies the KKT conditions of the radial problem along u (3,).

    The gradient of t must be a nonnegative combination of the gradients of the active
    constraints (convex problem: then x is the global maximum).
    """
    mu = pr.mu
    Y = np.empty((2, 4, 3))
    Y[..., 0] = pr.Yt @ u
    Y[..., 1:] = pr.Ys
    y = Y @ x
    grads = []
    scale = 1.0 + np.abs(y).max()
    for i in range(2):
        z = y[i, 1:]
        nz = float(np.linalg.norm(z))
        if nz - mu * y[i, 0] > -1e-8 * scale:  # cone active
            if nz <= 1e-12 * scale:
                return False  # at the apex: a subgradient set, not handled here
            grads.append(Y[i, 1:].T @ z / nz - mu * Y[i, 0])
    a = Y[:, 0]
    if pr.l1:
        grads.append(a[0] + a[1])
    else:
        for i in range(2):
            if y[i, 0] > 1.0 - 1e-8:
                grads.append(a[i])
    if not grads:
        return False
    Gm = np.array(grads).T
    lam, res = nnls(Gm, np.array([1.0, 0.0, 0.0]))
    return bool(res <= tol)


# ------------------------------------------------------------------ grasps with an axis
