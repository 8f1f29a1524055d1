"""Q of a two-finger grasp: the exact radial function of W_int and a certified triangulation.

Why a method of its own: with two fingers the zero-moment condition leaves, for a net force
``t u`` along a fixed direction ``u``, only two unknowns (a squeeze ``s`` along the line of
the contacts and a split ``sig`` of the torsion), so the radial function
``rho(u) = max{t : t u in W_int}`` is a 3-variable second-order cone program that can be
solved in closed form, for hundreds of directions in one batch of numpy operations.

Radial problem (f_max = 1, lengths scaled to the grasp). With ``x = (t, s, sig)`` every
finger quantity is linear in ``x``: finger ``i``'s local vector
``y_i = (f_n, f_t . t1, f_t . t2, tau / e_n) = Y_i x``, ``Y_i`` (4, 3), whose first column
depends linearly on ``u``. Its friction set is the cone ``C_i: |Z_i x| <= mu a_i . x``
(``a_i``, ``Z_i`` the rows of ``Y_i``) and the force bound ``a_i . x <= 1`` (linf) or
``(a_1 + a_2) . x <= 1`` (l1). The cones are homogeneous, so ``rho`` is the largest ratio
``t / N(x)`` over rays of ``C_1 & C_2``, ``N = max(a_1 . x, a_2 . x)`` (linf) or
``a_1 . x + a_2 . x`` (l1). The optimal ray is one of finitely many candidates:

- a critical ray of the ratio on the boundary of one cone (``N`` one linear piece): the
  boundary rays of ``C_i`` are ``Y_i^+ (1, mu w(phi))`` with ``w`` on a circle, so the
  ratio is a quotient of first-degree trigonometric polynomials in ``phi``: closed form;
- a kink ray of ``N`` (``a_1 . x = a_2 . x``, both fingers at f_max) on a cone's boundary:
  closed form;
- a ray on both cones' boundaries: the roots of a second-degree trigonometric polynomial,
  bracketed on a fixed grid of ``phi`` and polished by Newton's method.

The largest ratio over the feasible candidates (checked against every constraint) is
``rho(u)``, and ``rho(u) u`` is a point of W_int.

Bound. ``Q = min rho`` over the sphere. Tile the sphere by spherical triangles with the
directions ``u_j`` at their vertices (refined where needed: the children of a triangle
tile it, T-junctions allowed). The tetrahedron ``(0, rho_a u_a, rho_b u_b, rho_c u_c)`` is
inside W_int (convex, contains 0), so along every direction of the triangle the radial
function is at least the distance from 0 to the triangle of its three points. The least of
those distances is ``q_lower``; the least ``rho_j`` is ``q_upper``. Triangles whose bound
is short of ``q_upper (1 - tol)`` are subdivided, deeper the further short they are, until
none is. The optimum at the best direction is verified by its KKT conditions, so
``q_upper`` is exact to rounding; ``q`` is ``q_upper``, within ``tol`` of Q when the bracket
closes.
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import nnls

#: Newton steps polishing the two-cone roots after the closed form.
NEWTON_STEPS = 1
#: Predicted shrink of a triangle's shortfall per split (a quarter for a smooth surface; a
#: little more, so that a round seldom leaves a few triangles for the next).
SAG_DECAY = 0.35
#: Constraint violation (relative to the finger's force scale) a candidate may have and
#: still count as feasible: rounding.
FEAS_TOL = 1e-10
#: Subdivision: at most this many rounds, this many levels at once per triangle and this
#: many directions in all (the grasp then goes back to the general solver).
MAX_ROUNDS = 8
MAX_DEPTH = 4
MAX_DIRECTIONS = 3000
#: The subdivision aims this many times tol below the current q_upper (which still falls
#: as directions are added), so that a round seldom leaves a few triangles for the next.
SPLIT_AIM = 2.0
#: The local search's hexagon: first radius (rad), shrink per round, and the radius below
#: which it stops (the minimiser is then known far better than the bracket needs).
STENCIL_START = 0.03
STENCIL_SHRINK = 0.1
STENCIL_END = 1e-6
#: Local minima of the first grid within this fraction of the lowest get a local search (at most BASINS).
BASIN_SPAN = 0.02
BASINS = 4
#: Later rounds start searches at new local minima this close to the lowest value (a
#: minimum hidden between the first grid's vertices), at least BASIN_APART (rad) away from
#: the searches under way.
LATE_BASIN_SPAN = 1e-3
BASIN_APART = 0.1
#: A hexagon's quadratic model predicts rho within this many hexagon radii of its centre.
MODEL_TRUST = 3.0
#: Radial points on the first grid of a meridian (grasps with an axis).
MERIDIAN_START = 48
#: A grasp within this asymmetry (`asymmetry`) of a body of revolution is solved as one.
SYMMETRY_TOL = 1e-9
#: Grasps within this asymmetry of a body of revolution are searched along their valleys
#: (`valley_quality`): VALLEY_PHI directions around each, at VALLEY_STEP (rad) apart
#: across it, then up to VALLEY_ROUNDS rounds of the local search; the symmetric grasp's
#: meridian is refined to VALLEY_SPAN.
NEAR_SYMMETRY = 1e-3
#: Grasps within this asymmetry whose triangulation runs out of VALLEY_BUDGET directions
#: are searched along their valleys too.
VALLEY_SYMMETRY = 1e-2
VALLEY_BUDGET = 1200
VALLEY_PHI = 24
VALLEY_STEP = 0.01
VALLEY_ROUNDS = 2
VALLEY_SPAN = 1e-4
MID_DIP = 0.25
#: The bracket is closed to this share of tol, so that q (its upper end) is within tol of
#: Q relative to Q itself, not only to q.
BRACKET_SHARE = 0.9
#: Starting triangulation: the icosahedron subdivided this many times (162 vertices).
START_LEVEL = 2


def _icosphere(level):
    """Unit vertices (n, 3) and triangles (k, 3) of a subdivided icosahedron."""
    g = (1.0 + 5.0**0.5) / 2.0
    v = np.array([[-1, g, 0], [1, g, 0], [-1, -g, 0], [1, -g, 0], [0, -1, g], [0, 1, g],
                  [0, -1, -g], [0, 1, -g], [g, 0, -1], [g, 0, 1], [-g, 0, -1], [-g, 0, 1]], dtype=float)
    f = np.array([[0, 11, 5], [0, 5, 1], [0, 1, 7], [0, 7, 10], [0, 10, 11], [1, 5, 9], [5, 11, 4],
                  [11, 10, 2], [10, 7, 6], [7, 1, 8], [3, 9, 4], [3, 4, 2], [3, 2, 6], [3, 6, 8],
                  [3, 8, 9], [4, 9, 5], [2, 4, 11], [6, 2, 10], [8, 6, 7], [9, 8, 1]])
    v /= np.linalg.norm(v, axis=1, keepdims=True)
    for _ in range(level):
        v, f, _ = _split(v, f)
    return v, f


def _split(v, f):
    """Split every triangle of f into four; new vertices on the edges' great-circle midpoints.

    Returns vertices (old first), children (4k, 3) and the count of old vertices.
    """
    n = len(v)
    e = np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]])
    key = np.sort(e, axis=1)
    uniq, inv = np.unique(key[:, 0] * (n + 4 * len(f)) + key[:, 1], return_inverse=True)
    a, b = uniq // (n + 4 * len(f)), uniq % (n + 4 * len(f))
    mid = v[a] + v[b]
    mid /= np.linalg.norm(mid, axis=1, keepdims=True)
    k = len(f)
    m = n + inv.reshape(3, k)
    m01, m12, m20 = m
    child = np.concatenate([
        np.stack([f[:, 0], m01, m20], axis=1), np.stack([m01, f[:, 1], m12], axis=1),
        np.stack([m20, m12, f[:, 2]], axis=1), np.stack([m01, m12, m20], axis=1)])
    return np.concatenate([v, mid]), child, n


def _generic_rotation():
    """A fixed rotation (quaternion w, x, y, z below) turning the grid off the coordinate axes,
    along which hand-made grasps put their symmetry axes: there the cones degenerate."""
    w, x, y, z = np.array([0.9, 0.31, -0.27, 0.17]) / np.linalg.norm([0.9, 0.31, -0.27, 0.17])
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


_ICO_V, _ICO_F = _icosphere(START_LEVEL)
_ICO_V = _ICO_V @ _generic_rotation().T
#: The coarser tiling whose bound `valley_quality` reports (its bracket stays open anyway).
_COARSE_V, _COARSE_F = _icosphere(1)
_COARSE_V = _COARSE_V @ _generic_rotation().T
for _a in (_ICO_V, _ICO_F, _COARSE_V, _COARSE_F):
    _a.setflags(write=False)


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
        self.Ps = np.linalg.pinv(Ys)
        self.Pi = np.eye(4)[None] - Ys @ self.Ps
        self.E = np.stack([np.linalg.svd(Ys[i], full_matrices=True)[0][:, 2:] for i in range(2)])
        self.PsT, self.Et = np.swapaxes(self.Ps, 1, 2).copy(), np.swapaxes(self.E, 1, 2).copy()


def make_pair(points, normals, e_n, center, mu, f_max, l1):
    """`Pair` for two contacts, or None where the reduction does not apply."""
    r = points - center
    length = max(float(np.max(np.linalg.norm(r, axis=1))), float(np.max(e_n)), 1e-300)
    r, e = r / length, e_n / length
    d = r[1] - r[0]
    dd = float(d @ d)
    if dd < 1e-12 or e.min() < 1e-9:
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
    g = np.cross(d, mvec) / dd
    # particular solution per unit t along u: torsions k c_i (least norm), f2 = Mf u
    kappa = np.cross(r[0], dh) / ng2
    Wm = -_skew(r[0]) - np.outer(c[0] * normals[0] + c[1] * normals[1], kappa)
    Mf = -_skew(d) @ Wm / dd
    f_t = [np.eye(3) - Mf, Mf]  # finger forces per unit t (as matrices acting on u)
    f_s = [-dh, dh]
    f_g = [-g, g]
    Yt = np.zeros((2, 4, 3))
    Ys = np.zeros((2, 4, 2))
    for i in range(2):
        n = normals[i]
        t1 = _perp(n)
        basis = np.stack([n, t1, np.cross(n, t1)])
        Yt[i, :3] = basis @ f_t[i]
        Yt[i, 3] = c[i] * kappa / e[i]
        Ys[i, :3, 0] = basis @ f_s[i]
        Ys[i, :3, 1] = basis @ f_g[i]
        Ys[i, 3, 1] = gam[i] / e[i]
    return Pair(Yt, Ys, float(mu), bool(l1), length, float(f_max))


def _perp(n):
    a = np.eye(3)[int(np.argmin(np.abs(n)))]
    t = a - (a @ n) * n
    return t / np.linalg.norm(t)


def _cross(a, b):
    """Row-wise cross products of (..., 3) arrays (np.cross costs more at these sizes)."""
    out = np.empty(np.broadcast_shapes(a.shape, b.shape))
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    out[..., 0] = a1 * b2 - a2 * b1
    out[..., 1] = a2 * b0 - a0 * b2
    out[..., 2] = a0 * b1 - a1 * b0
    return out


def _trig1_roots(P, Q, S):
    """Both phi (..., 2) with P cos + Q sin + S = 0 (NaN where none)."""
    w = np.arccos(-S / np.hypot(P, Q))
    base = np.arctan2(Q, P)
    return np.stack([base + w, base - w], axis=-1)


def radial(pr, U):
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
        return _radial(pr, U)


def _radial(pr, U):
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
    b1 = _perp_rows(nh.reshape(-1, 3)).reshape(N, 2, 3)
    b2 = _cross(nh, b1)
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
    Pn = np.where(D > 0.0, -1.0, np.minimum(P, -1e-300))  # D <= 0 needs P < 0
    arg = np.clip(1.5 * Q / Pn * np.sqrt(-3.0 / Pn), -1.0, 1.0)
    three = 2.0 * np.sqrt(-Pn / 3.0) * np.cos(np.arccos(arg) / 3.0)
    return np.where(D > 0.0, one, three) - a / 3.0


def _perp_rows(n):
    """Unit rows orthogonal to the unit rows of n (k, 3), branch-free (Duff et al. 2017)."""
    x, y, z = n[:, 0], n[:, 1], n[:, 2]
    sgn = np.where(z >= 0.0, 1.0, -1.0)
    a = -1.0 / (sgn + z)
    out = np.empty(n.shape)
    out[:, 0] = 1.0 + sgn * x * x * a
    out[:, 1] = sgn * x * y * a
    out[:, 2] = -sgn * x
    return out


_EYE = np.eye(3)
_FRICTION_ROWS = np.zeros((8, 2))
_FRICTION_ROWS[1:4, 0] = _FRICTION_ROWS[5:8, 1] = 1.0


def _inv3(G):
    """Inverses of symmetric (..., 3, 3) matrices by the adjugate (NaN where singular)."""
    a, b, c = G[..., 0, :], G[..., 1, :], G[..., 2, :]
    adj = np.empty(G.shape)
    adj[..., :, 0] = _cross(b, c)
    adj[..., :, 1] = _cross(c, a)
    adj[..., :, 2] = _cross(a, b)
    det = (a * adj[..., :, 0]).sum(-1)
    scale = (G * G).sum((-1, -2)) ** 1.5
    det = np.where(np.abs(det) > 1e-13 * scale, det, np.nan)
    return adj / det[..., None, None]


def _triangle_distances(P, F):
    """Distance from 0 to each triangle F (k, 3) of points P (n, 3) (the closest point of
    the triangle: its plane's foot when inside, else the nearest edge)."""
    A, B, C = P[F[:, 0]], P[F[:, 1]], P[F[:, 2]]
    ab, ac = B - A, C - A
    nrm = _cross(ab, ac)
    ln2 = (nrm * nrm).sum(1)
    with np.errstate(invalid="ignore", divide="ignore"):
        # barycentric coordinates of the foot of 0 on the plane
        bb = (_cross(ac, A) * nrm).sum(1) / ln2
        cc = (_cross(A, ab) * nrm).sum(1) / ln2
        out = np.abs((nrm * A).sum(1)) / np.sqrt(ln2)
    outside = ~((bb >= 0.0) & (cc >= 0.0) & (bb + cc <= 1.0) & (ln2 > 0.0))
    if outside.any():
        k = int(outside.sum())
        S = np.concatenate([A[outside], B[outside], C[outside]])
        E = np.concatenate([B[outside], C[outside], A[outside]])
        out[outside] = _segment_distances(S, E).reshape(3, k).min(axis=0)
    return out


def _segment_distances(A, B):
    d = B - A
    dd = (d * d).sum(1)
    with np.errstate(invalid="ignore", divide="ignore"):
        t = np.clip(np.where(dd > 0.0, -(A * d).sum(1) / dd, 0.0), 0.0, 1.0)
    x = A + t[:, None] * d
    return np.sqrt((x * x).sum(1))


class _Mesh:
    """A tiling of the sphere by spherical triangles, refined by edge midpoints.

    ``V`` (n, 3) unit directions, ``F`` (k, 3) triangles; an edge split once keeps its
    midpoint, so a neighbour split later reuses it (T-junctions are allowed: the children
    of a triangle tile it whatever its neighbours do).
    """

    def __init__(self, V, F):
        self.V, self.F = V, F
        self._mid = {}  # edge key lo * 2^31 + hi -> midpoint vertex

    def split(self, F):
        """Children (4k, 3) of the triangles F (k, 3), the new midpoints' vertex indices
        (3k,) (edges 01, 12, 20 in turn) and their edges' ends (3k, 2); new midpoints are
        appended to V."""
        a = F.T.ravel()
        b = F[:, [1, 2, 0]].T.ravel()
        key = (np.minimum(a, b) << 31) | np.maximum(a, b)
        mid_of = self._mid
        known = [mid_of.get(x, -1) for x in key.tolist()]
        n = len(self.V)
        fresh = {}
        for i, x in enumerate(key.tolist()):
            if known[i] < 0:
                j = fresh.get(x)
                if j is None:
                    j = fresh[x] = n + len(fresh)
                known[i] = j
        mids = np.array(known, dtype=np.int64)
        if fresh:
            mid_of.update(fresh)
            fk = np.fromiter(fresh.keys(), dtype=np.int64, count=len(fresh))
            m = self.V[fk >> 31] + self.V[fk & ((1 << 31) - 1)]
            self.V = np.concatenate([self.V, m / np.sqrt((m * m).sum(1, keepdims=True))])
        k = len(F)
        m01, m12, m20 = mids[:k], mids[k:2 * k], mids[2 * k:]
        child = np.empty((4 * k, 3), dtype=np.int64)
        child[:k, 0], child[:k, 1], child[:k, 2] = F[:, 0], m01, m20
        child[k:2 * k, 0], child[k:2 * k, 1], child[k:2 * k, 2] = m01, F[:, 1], m12
        child[2 * k:3 * k, 0], child[2 * k:3 * k, 1], child[2 * k:3 * k, 2] = m20, m12, F[:, 2]
        child[3 * k:, 0], child[3 * k:, 1], child[3 * k:, 2] = m01, m12, m20
        return child, mids, np.stack([a, b], axis=1)


def _hexagon(u, r):
    """Directions (7, 3): u and six at angle r (rad) around it."""
    b1 = _perp_rows(u[None])[0]
    b2 = _cross(u, b1)
    U = u[None] + _HEX[:, :1] * (np.tan(r) * b1[None]) + _HEX[:, 1:] * (np.tan(r) * b2[None])
    return U / np.sqrt((U * U).sum(1, keepdims=True))


_HEX = np.concatenate([np.zeros((1, 2)), np.stack([np.cos(np.arange(6) * np.pi / 3), np.sin(np.arange(6) * np.pi / 3)], axis=1)])
_HEX_FIT = np.linalg.pinv(np.stack([np.ones(7), _HEX[:, 0], _HEX[:, 1], 0.5 * _HEX[:, 0] ** 2,
                                    _HEX[:, 0] * _HEX[:, 1], 0.5 * _HEX[:, 1] ** 2], axis=1))


class _Basin:
    """A local minimum under search: hexagon centre and radius, and the quadratic model of
    rho fitted to the last hexagon (in gnomonic coordinates about its centre)."""

    __slots__ = ("centre", "radius", "model", "low")

    def __init__(self, centre):
        self.centre, self.radius, self.model, self.low = centre, STENCIL_START, None, np.inf

    def fit_hexagon(self, vals):
        """Refit to the values (7,) on the hexagon of `_hexagon(centre, radius)`."""
        tr = np.tan(self.radius)
        c = _HEX_FIT @ vals
        c[1:3] /= tr
        c[3:] /= tr * tr
        self._step(c, vals, _HEX * tr, self.radius, MODEL_TRUST)

    def fit_points(self, D, vals):
        """Fit to values (k,) at directions D (k, 3) around the centre (k >= 6)."""
        u = self.centre
        b1 = _perp_rows(u[None])[0]
        b2 = _cross(u, b1)
        w = D @ u
        xy = np.stack([(D @ b1) / w, (D @ b2) / w], axis=1)
        x, y = xy[:, 0], xy[:, 1]
        A = np.stack([np.ones_like(x), x, y, 0.5 * x * x, x * y, 0.5 * y * y], axis=1)
        c = np.linalg.lstsq(A, vals, rcond=None)[0]
        self._step(c, vals, xy, float(np.arctan(np.sqrt((xy * xy).sum(1)).max())), 1.0)

    def _step(self, c, vals, xy, r, trust):
        """Keep the model (a bowl: trusted within ``trust`` r) and move the centre to its
        minimum."""
        u = self.centre
        b1 = _perp_rows(u[None])[0]
        b2 = _cross(u, b1)
        self.low = float(vals.min())
        tr = np.tan(r)
        H = np.array([[c[3], c[4]], [c[4], c[5]]])
        bowl = H[0, 0] > 0.0 and H[0, 0] * H[1, 1] - H[0, 1] ** 2 > 0.0
        self.model = (u, b1, b2, c, trust * r) if bowl else None
        step = None
        if bowl:
            step = -np.linalg.solve(H, c[1:3])
            if np.hypot(*step) > tr:
                step = None  # the minimum lies beyond the points fitted: not trusted
            else:
                self.low = min(self.low, float(c[0] + 0.5 * (c[1:3] @ step)))
        if step is None:  # move to the best point, same radius
            step = xy[int(np.argmin(vals))]
            radius = min(r, self.radius)
        else:
            radius = min(max(STENCIL_SHRINK * r, 2.0 * float(np.arctan(np.hypot(*step)))), r, self.radius)
        v = u + step[0] * b1 + step[1] * b2
        self.centre = v / np.linalg.norm(v)
        self.radius = radius

    def predict(self, D):
        """Model values at the unit rows of D (k, 3), NaN outside its trust angle."""
        if self.model is None:
            return np.full(len(D), np.nan)
        u, b1, b2, c, trust = self.model
        w = D @ u
        x, y = (D @ b1) / w, (D @ b2) / w
        val = c[0] + c[1] * x + c[2] * y + 0.5 * c[3] * x * x + c[4] * x * y + 0.5 * c[5] * y * y
        return np.where(w > np.cos(trust), val, np.nan)


def _add_basins(basins, mesh, rho, span):
    """Start a local search at each mesh vertex that is a local minimum within ``span`` of
    the lowest value and away from the searches under way (at most BASINS in all)."""
    if len(basins) >= BASINS:
        return
    cand = np.flatnonzero(rho <= rho.min() * (1.0 + span))
    if basins:
        C = np.array([b.centre for b in basins])
        reach = np.cos(np.maximum(BASIN_APART, 3.0 * np.array([b.radius for b in basins])))
        cand = cand[((mesh.V[cand] @ C.T) <= reach).all(axis=1)]
    for j in cand[np.argsort(rho[cand], kind="stable")]:
        if len(basins) >= BASINS:
            return
        v = mesh.V[j]
        if any(v @ b.centre > np.cos(max(BASIN_APART, 3.0 * b.radius)) for b in basins):
            continue
        ring = np.unique(mesh.F[(mesh.F == j).any(axis=1)])
        if rho[ring].min() < rho[j]:
            continue  # not a local minimum of the mesh
        b = _Basin(v)
        b.fit_points(mesh.V[ring], rho[ring])
        basins.append(b)


def pair_quality(pr, tol, budget=None):
    """(q, q_lower, q_upper, u_best) of a `Pair` (N, N, N, unit (3,)), or None to defer to
    the general solver.

    None when the triangulation would need more than ``budget`` (default MAX_DIRECTIONS)
    directions (minimisers along a curve: symmetric or near-symmetric grasps) or the optimum
    at the best direction does not verify.
    """
    budget = MAX_DIRECTIONS if budget is None else budget
    tol = BRACKET_SHARE * tol
    mesh = _Mesh(_ICO_V, _ICO_F)
    rho, X, valid = radial(pr, mesh.V)
    if not valid.all():
        return None
    dist = _triangle_distances(rho[:, None] * mesh.V, mesh.F)
    k = int(np.argmin(rho))
    best_u, best_rho, best_x = mesh.V[k], float(rho[k]), X[k]
    # local searches for the lowest minima ride along with the subdivision's batches: a
    # hexagon of directions around each estimate, refitted and shrunk each round (its
    # points are not mesh vertices: they lower q_upper and give the quadratic models that
    # predict rho where the subdivision decides how deep to split)
    basins = []
    _add_basins(basins, mesh, rho, BASIN_SPAN)
    for _ in range(MAX_ROUNDS):
        if best_rho <= 0.0:
            return 0.0, 0.0, 0.0, best_u
        bad = dist < best_rho * (1.0 - tol)
        if not bad.any():
            break
        # split the short triangles, and their children while predicted short (aiming a
        # little lower, as q_up still falls): a child's triangle falls short of its lowest
        # vertex by a quarter of its parent's shortfall; a new vertex is predicted by a
        # basin's model where one reaches (never below the model's minimum), else by the
        # mean of its edge's ends less a share of the parent's dip
        q_pred = min([best_rho] + [b.low for b in basins])
        target = q_pred * (1.0 - SPLIT_AIM * tol)
        F = mesh.F
        keep = [F[~bad]]
        keep_d = [dist[~bad]]
        sel = F[bad]
        sag = np.maximum(rho[sel].min(axis=1) - dist[bad], 0.0)
        n_old = len(mesh.V)
        pred = rho
        new_tris = []
        for _level in range(MAX_DEPTH):
            if len(mesh.V) + 3 * len(sel) > budget:
                return None
            child, mids, ends = mesh.split(sel)
            guess = pred[ends].mean(axis=1) - MID_DIP * np.tile(sag, 3)
            for b in basins:
                m = b.predict(mesh.V[mids])
                guess = np.where(np.isnan(m), guess, np.maximum(m, q_pred))
            grown = np.empty(len(mesh.V))
            grown[: len(pred)] = pred
            grown[mids] = guess
            pred = grown
            sag = np.tile(SAG_DECAY * sag, 4)
            short = pred[child].min(axis=1) - sag < target
            new_tris.append(child[~short])
            sel, sag = child[short], sag[short]
            if not len(sel):
                break
        new_tris.append(sel)
        if len(mesh.V) > budget:
            return None
        n_new = len(mesh.V) - n_old
        live = [b for b in basins if b.radius > STENCIL_END]
        U = np.concatenate([mesh.V[n_old:]] + [_hexagon(b.centre, b.radius) for b in live])
        r_all, X_all, valid = radial(pr, U)
        if not valid.all():
            return None
        rho, X = np.concatenate([rho, r_all[:n_new]]), np.concatenate([X, X_all[:n_new]])
        k = int(np.argmin(r_all))
        if r_all[k] < best_rho:
            best_u, best_rho, best_x = U[k], float(r_all[k]), X_all[k]
        for j, b in enumerate(live):
            b.fit_hexagon(r_all[n_new + 7 * j: n_new + 7 * j + 7])
        new_tris = np.concatenate(new_tris)
        mesh.F = np.concatenate(keep + [new_tris])
        dist = np.concatenate(keep_d + [_triangle_distances(rho[:, None] * mesh.V, new_tris)])
        _add_basins(basins, mesh, rho, LATE_BASIN_SPAN)
    else:
        return None
    q_low = float(dist.min())
    if not verify(pr, best_u, best_x):
        return None
    return best_rho, min(q_low, best_rho), best_rho, best_u


def weight_along(pr, a):
    """The radial function along the unit vector a (3,), N, or None where it does not verify."""
    rho, x, valid = radial(pr, a[None])
    if not valid[0]:
        return None
    if rho[0] <= 0.0:
        return 0.0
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


def asymmetry(points, normals, center):
    """How far (relative) two contacts are from a body of revolution about a line through
    the centre of mass: the larger of the normals' deviation from opposite (rad) and the
    contacts' distances from the line through ``center`` along the mean normal, over the
    grasp's size. Returns (asymmetry, unit axis)."""
    axis = normals[0] - normals[1]
    length = float(np.linalg.norm(axis))
    if length < 1.0:  # normals more than 60 degrees from opposite: far from any axis
        return np.inf, normals[0]
    axis = axis / length
    r = points - center
    size = max(float(np.linalg.norm(r, axis=1).max()), 1e-300)
    off = float(np.linalg.norm(np.cross(r, axis), axis=1).max()) / size
    bend = float(np.arccos(np.clip(-(normals[0] @ normals[1]), -1.0, 1.0)))
    return max(off, bend), axis


def meridian_quality(pr, axis, tol):
    """Q of a grasp that is a body of revolution about ``axis`` (through the centre of mass):
    (q, q_lower, q_upper, u_best), or None to defer.

    W_int is then a body of revolution too: a ball about 0 lies in it exactly when its disc
    lies in the meridian section, so the bound of `pair_quality` runs in one dimension: the
    radial points ``rho(th) (cos th, sin th)`` of the half-section (th from the axis, the
    section mirrored across it) and the distances from 0 to the segments between them.
    """
    found = _meridian(pr, axis, BRACKET_SHARE * tol)
    if found is None:
        return None
    th, rho, X, dist, b = found
    k = int(np.argmin(rho))
    u = np.cos(th[k]) * axis + np.sin(th[k]) * b
    if rho[k] <= 0.0:
        return 0.0, 0.0, 0.0, u
    if not verify(pr, u, X[k]):
        return None
    q_up = float(rho[k])
    return q_up, min(float(dist.min()), q_up), q_up, u


def _meridian(pr, axis, tol):
    """The refined half-section: (th, rho, X, segment distances, b) or None."""
    b = _perp_rows(axis[None])[0]
    edge = np.pi / MERIDIAN_START
    th = np.linspace(0.5 * edge, np.pi - 0.5 * edge, MERIDIAN_START)
    rho, X, valid = radial(pr, np.cos(th)[:, None] * axis + np.sin(th)[:, None] * b)
    if not valid.all():
        return None
    for _ in range(MAX_ROUNDS):
        dist = _meridian_distances(th, rho)
        if rho.min() <= 0.0:
            return th, rho, X, dist, b
        q_up = float(rho.min())
        bad = dist < q_up * (1.0 - tol)
        if not bad.any():
            break
        # segment j joins points j - 1 and j (0 and the last: to the mirror images)
        inner = bad[1:-1]
        if bad[0] or bad[-1]:
            return None  # the section is short at the axis itself: not expected
        lo, hi = th[:-1][inner], th[1:][inner]
        vmin = np.minimum(rho[:-1], rho[1:])[inner]
        sag = np.maximum(vmin - dist[1:-1][inner], 0.0)
        margin = np.maximum(vmin - q_up * (1.0 - SPLIT_AIM * tol), 0.25 * tol * q_up)
        depth = np.clip(np.ceil(np.log(np.maximum(sag / margin, 1.0)) / np.log(4.0)), 1, MAX_DEPTH).astype(int)
        new = np.concatenate([lo[j] + (hi[j] - lo[j]) * np.arange(1, 2 ** depth[j]) / 2 ** depth[j] for j in range(len(lo))])
        r_new, X_new, valid = radial(pr, np.cos(new)[:, None] * axis + np.sin(new)[:, None] * b)
        if not valid.all():
            return None
        order = np.argsort(np.concatenate([th, new]), kind="stable")
        th = np.concatenate([th, new])[order]
        rho, X = np.concatenate([rho, r_new])[order], np.concatenate([X, X_new])[order]
    else:
        return None
    return th, rho, X, dist, b


def valley_quality(pr, pr_sym, axis, tol):
    """Q of a grasp within NEAR_SYMMETRY of a body of revolution (``pr_sym``, about ``axis``):
    (q, q_lower, q_upper, u_best), or None to defer.

    The minimisers then nearly form circles of directions (valleys of rho), along which the
    triangulation would need thousands of directions: the valleys are read off the
    symmetric grasp's meridian, rho is sampled along each on a band of directions, and the
    lowest point of the band is polished by the local search of `pair_quality`. q is that
    exact radial value; q_lower, from the first grid's triangulation, is left unrefined.
    """
    found = _meridian(pr_sym, axis, VALLEY_SPAN)
    if found is None:
        return None
    th, rho_sym, _, _, b1 = found
    b2 = _cross(axis, b1)
    inner = (rho_sym[1:-1] <= rho_sym[:-2]) & (rho_sym[1:-1] <= rho_sym[2:])
    mins = np.flatnonzero(inner) + 1
    mins = mins[rho_sym[mins] <= rho_sym.min() * (1.0 + BASIN_SPAN)][:2]
    phi = 2.0 * np.pi * np.arange(VALLEY_PHI) / VALLEY_PHI
    ring = np.cos(phi)[:, None] * b1 + np.sin(phi)[:, None] * b2  # (P, 3)
    offs = VALLEY_STEP * np.arange(-2, 3)
    U = np.concatenate([np.cos(th[m] + offs)[None, :, None] * axis + np.sin(th[m] + offs)[None, :, None] * ring[:, None, :]
                        for m in mins]).reshape(-1, 3)
    # the lower bound's tiling rides along
    n_band = len(U)
    r_all, X_all, valid = radial(pr, np.concatenate([U, _COARSE_V]))
    if not valid.all():
        return None
    r_band, X_band, rho0 = r_all[:n_band], X_all[:n_band], r_all[n_band:]
    k = int(np.argmin(r_band))
    best_u, best_rho, best_x = U[k], float(r_band[k]), X_band[k]
    # the valley floor at each phi (a parabola in th through the band's five points), then
    # zoom: a parabola through the floors about the lowest phi, a finer band there
    t_floor, f_floor = _floors(r_band.reshape(-1, 5), VALLEY_STEP)
    j = int(np.argmin(f_floor))
    m, jp = divmod(j, VALLEY_PHI)
    t_c = th[mins[m]] + t_floor[j]
    f3 = f_floor.reshape(-1, VALLEY_PHI)[m][[(jp - 1) % VALLEY_PHI, jp, (jp + 1) % VALLEY_PHI]]
    step_p, step_t = 2.0 * np.pi / VALLEY_PHI, VALLEY_STEP
    p_c = phi[jp] + step_p * _vertex3(f3)
    for _ in range(VALLEY_ROUNDS):
        step_p, step_t = step_p / 6.0, step_t / 4.0
        ph = p_c + step_p * np.arange(-3, 4)
        ring = np.cos(ph)[:, None] * b1 + np.sin(ph)[:, None] * b2
        ts = t_c + step_t * np.arange(-2, 3)
        U = (np.cos(ts)[None, :, None] * axis + np.sin(ts)[None, :, None] * ring[:, None, :]).reshape(-1, 3)
        r_z, X_z, valid = radial(pr, U)
        if not valid.all():
            return None
        k = int(np.argmin(r_z))
        if r_z[k] < best_rho:
            best_u, best_rho, best_x = U[k], float(r_z[k]), X_z[k]
        t_floor, f_floor = _floors(r_z.reshape(-1, 5), step_t)
        jp = int(np.clip(np.argmin(f_floor), 1, 5))
        p_c = ph[jp] + step_p * _vertex3(f_floor[jp - 1: jp + 2])
        t_c = t_c + t_floor[jp]
    if best_rho <= 0.0:
        return 0.0, 0.0, 0.0, best_u
    if not verify(pr, best_u, best_x):
        return None
    q_low = float(_triangle_distances(rho0[:, None] * _COARSE_V, _COARSE_F).min())
    return best_rho, min(q_low, best_rho), best_rho, best_u


_PARABOLA = np.linalg.pinv(np.stack([np.ones(5), np.arange(-2, 3), 0.5 * np.arange(-2, 3) ** 2], axis=1))


def _floors(rows, step):
    """Offsets (k,) and values (k,) of the minima of parabolas through rows (k, 5) of values
    at offsets -2..2 times ``step`` (the middle value where a row is not convex)."""
    c = rows @ _PARABOLA.T  # value, slope and curvature at the middle point
    ok = c[:, 2] > 0.0
    curv = np.where(ok, c[:, 2], 1.0)
    dt = np.where(ok, np.clip(-c[:, 1] / curv, -2.0, 2.0), 0.0)
    return step * dt, np.where(ok, c[:, 0] + c[:, 1] * dt + 0.5 * c[:, 2] * dt * dt, rows[:, 2])


def _vertex3(f):
    """Offset (in steps, within -1..1) of the vertex of the parabola through f (3,) at -1, 0, 1."""
    curv = f[0] - 2.0 * f[1] + f[2]
    return float(np.clip(0.5 * (f[0] - f[2]) / curv, -1.0, 1.0)) if curv > 0.0 else 0.0


def _meridian_distances(th, rho):
    """Distances from 0 to the segments of the half-section's radial points: segment 0 joins
    point 0 to its mirror image across the axis, the last the last point to its image."""
    P = np.stack([rho * np.cos(th), rho * np.sin(th)], axis=1)
    A = np.concatenate([P[:1] * [1.0, -1.0], P])
    B = np.concatenate([P, P[-1:] * [1.0, -1.0]])
    d = B - A
    dd = (d * d).sum(1)
    t = np.clip(np.where(dd > 0.0, -(A * d).sum(1) / np.where(dd > 0.0, dd, 1.0), 0.0), 0.0, 1.0)
    x = A + t[:, None] * d
    return np.sqrt((x * x).sum(1))


NEAR_SYMMETRIC = ("minimisers nearly form a curve of directions (near-symmetric grasp): "
                  "the lower bound was not refined")


def solve(points, normals, e_n, center, mu, f_max, l1, tol):
    """Q of two contacts: (q, q_lower, q_upper, u_best, reason), or None where this module
    does not apply or does not verify (the general solver then takes the grasp).

    Grasps that are bodies of revolution about a line through the centre of mass go to
    `meridian_quality`, grasps nearly so (NEAR_SYMMETRY) to `valley_quality`, the others to
    `pair_quality`, and to `valley_quality` when that runs out of directions within
    VALLEY_SYMMETRY.
    """
    pr = make_pair(points, normals, e_n, center, mu, f_max, l1)
    if pr is None:
        return None
    asym, axis = asymmetry(points, normals, center)
    if asym <= SYMMETRY_TOL:
        found = meridian_quality(pr, axis, tol)
        return None if found is None else (*found, None)
    found = None if asym <= NEAR_SYMMETRY else pair_quality(pr, tol, VALLEY_BUDGET if asym <= VALLEY_SYMMETRY else None)
    if found is not None:
        return (*found, None)
    if asym > VALLEY_SYMMETRY:
        return None
    on_axis = center + ((points - center) @ axis)[:, None] * axis
    pr_sym = make_pair(on_axis, np.stack([axis, -axis]), e_n, center, mu, f_max, l1)
    found = None if pr_sym is None else valley_quality(pr, pr_sym, axis, tol)
    if found is None:
        return None
    q, q_low, q_up, u = found
    return q, q_low, q_up, u, (None if q_low >= q_up * (1.0 - tol) else NEAR_SYMMETRIC)
