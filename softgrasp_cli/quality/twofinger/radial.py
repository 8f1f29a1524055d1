"""The radial function of two-finger W_int, in closed form for many directions at once
(docs/quality.md, "Which method").

With two fingers the zero-moment condition leaves, for a net force ``t u`` along a fixed
direction ``u``, two unknowns (a squeeze ``s`` along the line of the contacts and a split
``sig`` of the torsion), so ``rho(u) = max{t : t u in W_int}`` is a 3-variable second-order
cone program, solved here exactly, direction by direction in one compiled kernel.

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

from ...compiled import kernel
from ...frames import cross_rows, tangent_basis
from ...tolerances import TINY

#: Newton steps polishing the two-cone roots after the closed form; a root still off by
#: more than ROOT_TOL (relative to the polynomial's coefficients) gets up to POLISH_STEPS
#: more, in a copy kept where they bring it within ROOT_TOL.
NEWTON_STEPS = 1
POLISH_STEPS = 6
ROOT_TOL = 1e-13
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

    __slots__ = ("Yt", "Yt_flat", "Ys", "Ps", "Pi", "E", "mu", "l1", "length", "f_max")

    def __init__(self, Yt, Ys, mu, l1, length, f_max):
        self.Yt, self.Ys, self.mu, self.l1, self.length, self.f_max = Yt, Ys, mu, l1, length, f_max
        self.Yt_flat = np.ascontiguousarray(Yt.reshape(8, 3).T)  # u (3,) -> t-columns (8,)
        # per finger: Ps (2, 4) the least-squares inverse of the constant columns Ys (4, 2),
        # Pi (4, 4) the projector onto their orthogonal complement, E (4, 2) a basis of it
        YsT = np.swapaxes(Ys, 1, 2)
        self.Ps = np.linalg.solve(YsT @ Ys, YsT)
        self.Pi = np.eye(4)[None] - Ys @ self.Ps
        self.E = np.ascontiguousarray(np.linalg.svd(Ys, full_matrices=True)[0][:, :, 2:])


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
    U = np.ascontiguousarray(U, dtype=np.float64)
    rho, x, valid = np.empty(len(U)), np.empty((len(U), 3)), np.empty(len(U), dtype=np.bool_)
    _radial_kernel(U, pr.Yt_flat, pr.Ys, pr.Pi, pr.E, pr.Ps, pr.mu, pr.l1, pr.f_max, rho, x, valid)
    return rho, x, valid


# The closed form runs direction by direction in compiled code (`softgrasp_cli.compiled`):
# a few hundred directions a round, each a few hundred flops, where numpy's per-call cost
# would dominate. Divisions that may meet a zero go through true_divide: IEEE inf and NaN,
# which the feasibility checks reject, where Python's division would raise.
_div = np.true_divide


@kernel
def _radial_kernel(U, Yt_flat, Ys, Pi, E, Ps, mu, l1, f_max, rho, xbest, valid):
    """`radial_values` into rho (N,), xbest (N, 3) and valid (N,)."""
    Y = np.empty((2, 4, 3))  # finger i's local vector y_i = Y[i] x
    X = np.empty((2, 3, 3))  # cone i's boundary rays: terms (1, cos, sin) x (t, s, sig)
    wt, nu, Yj = np.empty(4), np.empty(4), np.empty((3, 4))
    den = np.empty((3, 2))
    phi, cone = np.empty((18, 2)), np.empty(18, dtype=np.int64)  # (cos, sin) of each angle
    V, p, polished = np.empty((3, 4)), np.empty((3, 3)), np.empty(4)  # for _two_cone_roots
    for n in range(U.shape[0]):
        ok = True
        for i in range(2):
            for r in range(4):
                k = 4 * i + r
                Y[i, r, 0] = U[n, 0] * Yt_flat[0, k] + U[n, 1] * Yt_flat[1, k] + U[n, 2] * Yt_flat[2, k]
                Y[i, r, 1], Y[i, r, 2] = Ys[i, r, 0], Ys[i, r, 1]
            # boundary rays y = (1, mu w), w on the circle nu0 + mu nu'.w = 0, |w| = 1, nu the
            # normal of the image of Y in R^4; then x = M y. With the constant columns Ys: wt
            # = Pi yt (yt's part off their span), nu = wt turned by 90 degrees in that span's
            # complement (basis E), t = wt.y / |wt|^2 and (s, sig) = Ps (y - yt t)
            w2, yt2, we0, we1 = 0.0, 0.0, 0.0, 0.0
            for r in range(4):
                s = 0.0
                for c in range(4):
                    s += Pi[i, r, c] * Y[i, c, 0]
                wt[r] = s
                w2 += s * s
                yt2 += Y[i, r, 0] * Y[i, r, 0]
            for r in range(4):
                we0 += E[i, r, 0] * wt[r]
                we1 += E[i, r, 1] * wt[r]
            for r in range(4):
                nu[r] = E[i, r, 0] * -we1 + E[i, r, 1] * we0
            if not w2 > 1e-24 * yt2:
                ok = False
            nn = np.sqrt(nu[1] * nu[1] + nu[2] * nu[2] + nu[3] * nu[3])
            hx, hy, hz = _div(nu[1], nn), _div(nu[2], nn), _div(nu[3], nn)
            h = _div(-nu[0], mu * nn)
            rad = np.sqrt(1.0 - h * h)  # NaN where the cone is only its apex (|h| > 1)
            # the tangent basis (b1, b2) of nh (frames.tangent_basis)
            sgn = 1.0 if hz >= 0.0 else -1.0
            a = _div(-1.0, sgn + hz)
            b = hx * hy * a
            mh, mr = mu * h, mu * rad
            Yj[0, 0], Yj[0, 1], Yj[0, 2], Yj[0, 3] = 1.0, mh * hx, mh * hy, mh * hz
            Yj[1, 0], Yj[1, 1] = 0.0, mr * (1.0 + sgn * hx * hx * a)
            Yj[1, 2], Yj[1, 3] = mr * (sgn * b), mr * (-sgn * hx)
            Yj[2, 0], Yj[2, 1], Yj[2, 2], Yj[2, 3] = 0.0, mr * b, mr * (sgn + hy * hy * a), mr * -hy
            for j in range(3):
                s = 0.0
                for r in range(4):
                    s += Yj[j, r] * wt[r]
                xt = _div(s, w2)
                X[i, j, 0] = xt
                for k in range(2):
                    s = 0.0
                    for r in range(4):
                        s += (Yj[j, r] - xt * Y[i, r, 0]) * Ps[i, k, r]
                    X[i, j, 1 + k] = s
        valid[n] = ok
        # the candidate angles on each cone (module docstring)
        m = 0
        for i in range(2):
            for j in range(3):
                for f in range(2):
                    den[j, f] = X[i, j, 0] * Y[f, 0, 0] + X[i, j, 1] * Y[f, 0, 1] + X[i, j, 2] * Y[f, 0, 2]
            A, B, C = X[i, 0, 0], X[i, 1, 0], X[i, 2, 0]
            if l1:
                d0, d1, d2 = den[0, 0] + den[0, 1], den[1, 0] + den[1, 1], den[2, 0] + den[2, 1]
                c0, s0, c1, s1 = _trig1_roots(C * d0 - A * d2, A * d1 - B * d0, C * d1 - B * d2)
                phi[m, 0], phi[m, 1], phi[m + 1, 0], phi[m + 1, 1] = c0, s0, c1, s1
                cone[m], cone[m + 1] = i, i
                m += 2
                continue
            for f in range(2):
                c0, s0, c1, s1 = _trig1_roots(C * den[0, f] - A * den[2, f], A * den[1, f] - B * den[0, f],
                                              C * den[1, f] - B * den[2, f])
                phi[m, 0], phi[m, 1], cone[m] = c0, s0, i
                m += 1
                # on its own cone a finger's normal force is f_max throughout, so of that
                # piece's two critical rays the first is the maximum of t, the second its
                # minimum: never optimal
                if f != i:
                    phi[m, 0], phi[m, 1], cone[m] = c1, s1, i
                    m += 1
            c0, s0, c1, s1 = _trig1_roots(den[1, 0] - den[1, 1], den[2, 0] - den[2, 1], den[0, 0] - den[0, 1])
            phi[m, 0], phi[m, 1], phi[m + 1, 0], phi[m + 1, 1] = c0, s0, c1, s1
            cone[m], cone[m + 1] = i, i
            m += 2
        m = _two_cone_roots(mu, X, Y, phi, cone, m, V, p, polished)
        # the best feasible ratio t / N(x) over the candidate rays: every constraint is
        # checked where the ratio would be the best so far
        best = -np.inf
        for k in range(m):
            cph, sph = phi[k, 0], phi[k, 1]
            if cph != cph:  # no such angle (NaN)
                continue
            i = cone[k]
            t = X[i, 0, 0] + cph * X[i, 1, 0] + sph * X[i, 2, 0]
            s = X[i, 0, 1] + cph * X[i, 1, 1] + sph * X[i, 2, 1]
            g = X[i, 0, 2] + cph * X[i, 1, 2] + sph * X[i, 2, 2]
            fn0 = t * Y[0, 0, 0] + s * Y[0, 0, 1] + g * Y[0, 0, 2]
            fn1 = t * Y[1, 0, 0] + s * Y[1, 0, 1] + g * Y[1, 0, 2]
            norm = fn0 + fn1 if l1 else (fn0 if fn0 >= fn1 else fn1)
            ratio = _div(t, norm)
            if not (norm > 0.0 and np.isfinite(ratio) and ratio > best):
                continue
            feas = True
            for f in range(2):
                v0 = fn0 if f == 0 else fn1
                v1 = t * Y[f, 1, 0] + s * Y[f, 1, 1] + g * Y[f, 1, 2]
                v2 = t * Y[f, 2, 0] + s * Y[f, 2, 1] + g * Y[f, 2, 2]
                v3 = t * Y[f, 3, 0] + s * Y[f, 3, 1] + g * Y[f, 3, 2]
                zz = np.sqrt(v1 * v1 + v2 * v2 + v3 * v3)
                tolr = FEAS_TOL * (np.abs(v0) + zz)
                if not (v0 >= -tolr and zz <= mu * v0 + tolr):
                    feas = False
            if feas:
                best = ratio
                xbest[n, 0], xbest[n, 1], xbest[n, 2] = t / norm, s / norm, g / norm
        if best > 0.0:
            rho[n] = f_max * best
        else:
            rho[n] = 0.0
            xbest[n, 0], xbest[n, 1], xbest[n, 2] = 0.0, 0.0, 0.0


@kernel
def _trig1_roots(P, Q, S):
    """(cos, sin) of both phi with P cos + Q sin + S = 0 (NaN where none): phi = beta +- w
    with (cos, sin) beta = (P, Q) / hypot(P, Q) and cos w = -S / hypot(P, Q)."""
    R = np.hypot(P, Q)
    cb, sb, cw = _div(P, R), _div(Q, R), _div(-S, R)
    sw = np.sqrt((1.0 - cw) * (1.0 + cw))
    return cb * cw - sb * sw, sb * cw + cb * sw, cb * cw + sb * sw, sb * cw - cb * sw


@kernel
def _two_cone_roots(mu, X, Y, phi, cone, m, V, p, polished):
    """Append to phi, from index m, the angles on cone 1's boundary rays X[0] (3 terms, 3)
    where cone 2 (rows Y[1] (4, 3)) is met (their entries of cone: 0); returns the new count.
    V (3, 4), p (3, 3) and polished (4,) are scratch space.

    They are the roots of a second-degree trigonometric polynomial in phi, a quartic in
    tan((phi - PHI0) / 2) solved in closed form and polished by Newton's method. A complex
    root gives its real part (a candidate that the feasibility check then judges), so none
    is lost; the fixed turn PHI0 keeps the quartic's degree unless a root lies at PHI0 + pi.
    """
    for j in range(3):  # V: cone 2's local vector along cone 1's rays
        for r in range(4):
            V[j, r] = X[0, j, 0] * Y[1, r, 0] + X[0, j, 1] * Y[1, r, 1] + X[0, j, 2] * Y[1, r, 2]
    for j in range(3):  # p: |V'|^2 - mu^2 V0^2
        for k in range(3):
            p[j, k] = V[j, 0] * (-mu * mu) * V[k, 0] + V[j, 1] * V[k, 1] + V[j, 2] * V[k, 2] + V[j, 3] * V[k, 3]
    c0 = p[0, 0] + 0.5 * (p[1, 1] + p[2, 2])
    a1, b1 = 2.0 * p[0, 1], 2.0 * p[0, 2]
    a2, b2 = 0.5 * (p[1, 1] - p[2, 2]), p[1, 2]
    # in psi = phi - PHI0: c0 + c1 cos psi + s1 sin psi + c2 cos 2psi + s2 sin 2psi
    c1, s1 = a1 * _C1 + b1 * _S1, b1 * _C1 - a1 * _S1
    c2, s2 = a2 * _C2 + b2 * _S2, b2 * _C2 - a2 * _S2
    roots = _quartic_roots(c0 - c1 + c2, 2.0 * s1 - 4.0 * s2, 2.0 * c0 - 6.0 * c2, 2.0 * s1 + 4.0 * s2, c0 + c1 + c2)
    # a root near PHI0 + pi comes out of the quartic with few digits, and one Newton step
    # may leave it outside cone 2 by more than FEAS_TOL (the optimum is then missed): such a
    # root is polished on, and the copy added where Newton converges to a root of the
    # polynomial (from a complex pair's real part it does not, and nothing is added)
    scale = np.abs(c0) + np.abs(c1) + np.abs(s1) + np.abs(c2) + np.abs(s2)
    extra = 0
    for j in range(4):
        x = 2.0 * np.arctan(roots[j])
        for _ in range(NEWTON_STEPS):
            x = _newton_step(x, c0, c1, s1, c2, s2)
        phi[m + j, 0], phi[m + j, 1], cone[m + j] = np.cos(x + PHI0), np.sin(x + PHI0), 0
        if np.abs(_trig2(x, c0, c1, s1, c2, s2)) > ROOT_TOL * scale:
            y = x
            for _ in range(POLISH_STEPS):
                y = _newton_step(y, c0, c1, s1, c2, s2)
            if np.abs(_trig2(y, c0, c1, s1, c2, s2)) <= ROOT_TOL * scale:
                polished[extra] = y + PHI0
                extra += 1
    for j in range(extra):
        phi[m + 4 + j, 0], phi[m + 4 + j, 1], cone[m + 4 + j] = np.cos(polished[j]), np.sin(polished[j]), 0
    return m + 4 + extra


@kernel
def _trig2(x, c0, c1, s1, c2, s2):
    """c0 + c1 cos x + s1 sin x + c2 cos 2x + s2 sin 2x."""
    cx, sx = np.cos(x), np.sin(x)
    return c0 + c1 * cx + s1 * sx + c2 * (cx * cx - sx * sx) + s2 * (2.0 * sx * cx)


@kernel
def _newton_step(x, c0, c1, s1, c2, s2):
    """x less the Newton step on `_trig2` (clipped to 0.2 rad)."""
    cx, sx = np.cos(x), np.sin(x)
    c2x, s2x = cx * cx - sx * sx, 2.0 * sx * cx
    f = c0 + c1 * cx + s1 * sx + c2 * c2x + s2 * s2x
    df = s1 * cx - c1 * sx + 2.0 * (s2 * c2x - c2 * s2x)
    step = f / df if df != 0.0 else 0.0
    return x - (-0.2 if step < -0.2 else (0.2 if step > 0.2 else step))


PHI0 = 1.0
_C1, _S1, _C2, _S2 = np.cos(PHI0), np.sin(PHI0), np.cos(2 * PHI0), np.sin(2 * PHI0)


def _quartic_real_parts(coef):
    """Real parts (N, 4) of the roots of the quartics of the rows of coef (N, 5), a4 first
    (`_quartic_roots`)."""
    coef = np.ascontiguousarray(coef, dtype=np.float64)
    out = np.empty((len(coef), 4))
    _quartic_rows(coef, out)
    return out


@kernel
def _quartic_rows(coef, out):
    for n in range(coef.shape[0]):
        out[n, 0], out[n, 1], out[n, 2], out[n, 3] = _quartic_roots(coef[n, 0], coef[n, 1], coef[n, 2], coef[n, 3],
                                                                    coef[n, 4])


@kernel
def _quartic_roots(a4, a3, a2, a1, a0):
    """Real parts (4 floats) of the roots of a4 x^4 + a3 x^3 + a2 x^2 + a1 x + a0, by Ferrari's
    method in real arithmetic (NaN where a4 = 0).

    The depressed quartic ``y^4 + p y^2 + q y + r`` factors as ``(y^2 + s y + al)
    (y^2 - s y + be)`` with ``s = sqrt(2 m)``, ``m`` the largest root of the resolvent cubic
    (positive unless q = 0); each quadratic gives its two real roots, or the real part of
    its complex pair twice.
    """
    b, c, d, e = _div(a3, a4), _div(a2, a4), _div(a1, a4), _div(a0, a4)
    p = c - 0.375 * b * b
    q = d - 0.5 * b * c + 0.125 * b ** 3
    r = e - 0.25 * b * d + b * b * c / 16.0 - 3.0 * b ** 4 / 256.0
    m = _cubic_largest_root(p, 0.25 * p * p - r, -0.125 * q * q)
    if m < 0.0:  # (NaN stays NaN)
        m = 0.0
    sq = np.sqrt(2.0 * m)
    if q == 0.0 or sq <= 1e-12 * (1.0 + np.abs(p) + np.sqrt(np.abs(r))):
        # q = 0: y^4 + p y^2 + r, z = y^2 (a complex z gives its real part, 0); exactly 0,
        # the resolvent's largest root may be 0 up to rounding, whose square root is not small
        disc = np.sqrt(_at_least_0(p * p - 4.0 * r))
        z1, z2 = np.sqrt(_at_least_0(0.5 * (-p + disc))), np.sqrt(_at_least_0(0.5 * (-p - disc)))
        y0, y1, y2, y3 = z1, -z1, z2, -z2
    else:
        qs = _div(q, sq)
        B, C = sq, 0.5 * p + m - 0.5 * qs
        root = np.sqrt(_at_least_0(B * B - 4.0 * C))
        y0, y1 = 0.5 * (-B + root), 0.5 * (-B - root)
        B, C = -sq, 0.5 * p + m - -0.5 * qs
        root = np.sqrt(_at_least_0(B * B - 4.0 * C))
        y2, y3 = 0.5 * (-B + root), 0.5 * (-B - root)
    shift = 0.25 * b
    return y0 - shift, y1 - shift, y2 - shift, y3 - shift


@kernel
def _at_least_0(v):
    """max(v, 0), NaN staying NaN (as numpy's maximum)."""
    return 0.0 if v < 0.0 else v


@kernel
def _cubic_largest_root(a, b, c):
    """The largest real root of m^3 + a m^2 + b m + c."""
    P = b - a * a / 3.0
    Q = 2.0 * a ** 3 / 27.0 - a * b / 3.0 + c
    D = 0.25 * Q * Q + P ** 3 / 27.0
    if D > 0.0:
        sD = np.sqrt(D)
        return np.cbrt(-0.5 * Q + sD) + np.cbrt(-0.5 * Q - sD) - a / 3.0
    Pn = P if P < -TINY or P != P else -TINY  # D <= 0 needs P < 0
    arg = 1.5 * Q / Pn * np.sqrt(-3.0 / Pn)
    arg = -1.0 if arg < -1.0 else (1.0 if arg > 1.0 else arg)
    return 2.0 * np.sqrt(-Pn / 3.0) * np.cos(np.arccos(arg) / 3.0) - a / 3.0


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
