"""Q of a two-finger grasp: the exact radial function (`radial`) over a certified tiling of
the sphere of directions (`tiling`) (docs/quality.md, "Which method").

``Q = min rho`` over the sphere. `pair_quality` tiles the sphere by spherical triangles with
radial points on their vertices: the least distance from 0 to a triangle is ``q_lower``, the
least ``rho`` is ``q_upper``, and triangles short of ``q_upper (1 - tol)`` are subdivided,
deeper the further short they are (a local search with quadratic models about the lowest
minima rides along, predicting rho where the subdivision decides how deep to go), until
none is. The optimum at the best direction is verified by its KKT conditions, so
``q_upper`` is exact to rounding; ``q`` is ``q_upper``, within ``tol`` of Q when the
bracket closes.

A grasp that is a body of revolution about a line through the centre of mass has W_int a
body of revolution: `meridian_quality` solves it on one meridian (a one-dimensional bound).
A grasp nearly so has its minimisers nearly on circles of directions, where a tiling needs
thousands of directions: `valley_quality` searches along those circles and leaves the
bracket open. `solve` chooses.
"""

from __future__ import annotations

import numpy as np

from . import tiling
from ...compiled import kernel
from ...frames import cross_rows, tangent_basis
from ...reasons import Reason
from ...tolerances import TINY
from .radial import make_pair, radial_values, verify
from .tiling import split_into

#: Predicted shrink of a triangle's shortfall per split (a quarter for a smooth surface; a
#: little more, so that a round seldom leaves a few triangles for the next).
SAG_DECAY = 0.35
#: Subdivision: at most this many rounds, this many levels at once per triangle and this
#: many directions in all (the grasp then goes back to the general solver).
MAX_ROUNDS = 8
MAX_DEPTH = 4
MAX_DIRECTIONS = 3000
#: The subdivision aims this many times tol below the current q_upper (which still falls
#: as directions are added), so that a round seldom leaves a few triangles for the next.
SPLIT_AIM = 2.0
#: The local search's hexagon: largest first radius (rad), shrink per round, and the radius
#: below which it stops (the minimiser is then known far better than the bracket needs).
STENCIL_START = 0.03
STENCIL_SHRINK = 0.1
STENCIL_END = 1e-6
#: Local minima of the first grid within this fraction of the lowest get a local search
#: (at most BASINS in all).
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
#: Where no model reaches, a new vertex is predicted by the mean of its edge's ends less
#: this share of the parent triangle's shortfall.
MID_DIP = 0.25
#: The bracket is closed to this share of tol, so that q (its upper end) is within tol of
#: Q relative to Q itself, not only to q.
BRACKET_SHARE = 0.9


def _hexagon(u, r, basis=None):
    """Directions (7, 3): u and six at angle r (rad) around it (``basis`` (b1, b2) about u)."""
    b1, b2 = _basis(u) if basis is None else basis
    U = u[None] + _HEX[:, :1] * (np.tan(r) * b1[None]) + _HEX[:, 1:] * (np.tan(r) * b2[None])
    return U / np.sqrt((U * U).sum(1, keepdims=True))


def _basis(u):
    """The tangent basis (b1, b2) about the unit vector u (3,) that hexagons and models use:
    `frames.tangent_basis`, on Python floats (the same operations, a tenth of the time)."""
    x, y, z = float(u[0]), float(u[1]), float(u[2])
    sgn = 1.0 if z >= 0.0 else -1.0
    a = -1.0 / (sgn + z)
    b = x * y * a
    return np.array([1.0 + sgn * x * x * a, sgn * b, -sgn * x]), np.array([b, sgn + y * y * a, -y])


_HEX = np.concatenate([np.zeros((1, 2)), np.stack([np.cos(np.arange(6) * np.pi / 3), np.sin(np.arange(6) * np.pi / 3)], axis=1)])
_HEX_FIT = np.linalg.pinv(np.stack([np.ones(7), _HEX[:, 0], _HEX[:, 1], 0.5 * _HEX[:, 0] ** 2,
                                    _HEX[:, 0] * _HEX[:, 1], 0.5 * _HEX[:, 1] ** 2], axis=1))


class _Basin:
    """A local minimum under search: hexagon centre and radius, and the quadratic model of
    rho fitted to the last hexagon (in gnomonic coordinates about its centre; `_split_levels`
    evaluates it)."""

    __slots__ = ("centre", "radius", "model", "low", "basis")

    def __init__(self, centre):
        self.centre, self.radius, self.model, self.low = centre, STENCIL_START, None, np.inf
        self.basis = _basis(centre)

    def hexagon(self):
        """The directions (7, 3) to evaluate next."""
        return _hexagon(self.centre, self.radius, self.basis)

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
        b1, b2 = self.basis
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
        b1, b2 = self.basis
        self.low = float(vals.min())
        tr = np.tan(r)
        h00, h01, h11 = float(c[3]), float(c[4]), float(c[5])  # the Hessian
        det = h00 * h11 - h01 * h01
        bowl = h00 > 0.0 and det > 0.0
        self.model = (u, b1, b2, c, trust * r) if bowl else None
        step = None
        if bowl:
            step = np.array([-((h11 * c[1] - h01 * c[2]) / det), -((h00 * c[2] - h01 * c[1]) / det)])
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
        self.centre = v / np.sqrt(v @ v)
        self.radius = radius
        self.basis = _basis(self.centre)


def _add_basins(basins, tiles, rho, span):
    """Start a local search at each vertex of the tiling that is a local minimum within ``span`` of
    the lowest value and away from the searches under way (at most BASINS in all)."""
    if len(basins) >= BASINS:
        return
    cand = np.flatnonzero(rho <= rho.min() * (1.0 + span))
    if basins:
        C = np.array([b.centre for b in basins])
        reach = np.cos(np.maximum(BASIN_APART, 3.0 * np.array([b.radius for b in basins])))
        cand = cand[((tiles.V[cand] @ C.T) <= reach).all(axis=1)]
    if not len(cand):
        return
    cand = cand[tiling.local_minima(rho, tiles.F)[cand]]
    for j in cand[np.argsort(rho[cand], kind="stable")]:
        if len(basins) >= BASINS:
            return
        v = tiles.V[j]
        if any(v @ b.centre > np.cos(max(BASIN_APART, 3.0 * b.radius)) for b in basins):
            continue
        ring = np.unique(tiles.F[(tiles.F == j).any(axis=1)])
        b = _Basin(v)
        b.fit_points(tiles.V[ring], rho[ring])
        basins.append(b)


def _split_short(tiles, rho, sel, dist, basins, q_pred, aim, budget):
    """Children (k, 3) replacing the short triangles ``sel`` (distances ``dist``), new
    midpoints appended to ``tiles.V``; None past ``budget`` directions.

    Each is split, and its children again while predicted short of ``q_pred (1 - aim)``
    (a little below the current q_upper, which still falls): a child falls short of its
    lowest vertex by SAG_DECAY of its parent's shortfall; a new vertex is predicted by a
    basin's model where one reaches (never below the model's minimum), else by the mean of
    its edge's ends less MID_DIP of the parent's shortfall.
    """
    sel = np.ascontiguousarray(sel, dtype=np.int64)
    sag = np.maximum(rho[sel].min(axis=1) - dist, 0.0)
    tiles.reserve(max(budget - tiles.n, 0))
    pred = np.empty(len(tiles.buffer))
    pred[:tiles.n] = rho
    models = [b.model for b in basins if b.model is not None]
    M = np.array([np.concatenate([u, b1, b2, c, [np.cos(trust)]]) for u, b1, b2, c, trust in models]).reshape(-1, 16)
    out = np.empty((4 * MAX_DEPTH * (budget // 3 + 1), 3), dtype=np.int64)
    tiles.n, tiles.n_keys, n_out = _split_levels(tiles.buffer, tiles.n, tiles.edge_keys, tiles.edge_mids, tiles.n_keys,
                                                 sel, sag, pred, M, q_pred, q_pred * (1.0 - aim), budget, out)
    return None if n_out < 0 else out[:n_out]


@kernel
def _split_levels(V, n, keys, kmids, nk, sel, sag, pred, M, q_pred, target, budget, out):
    """`_split_short` on the tiling's arrays (`tiling.split_into`), predictions in pred
    (rows of M: a basin model's centre, b1, b2, coefficients and cosine of its reach).
    Returns the new (n, nk) and the count of triangles written to out (-1: past budget)."""
    n_out = 0
    for _level in range(MAX_DEPTH):
        k = sel.shape[0]
        if n + 3 * k > budget:
            return n, nk, -1
        child, mids = np.empty((4 * k, 3), dtype=np.int64), np.empty(3 * k, dtype=np.int64)
        n, nk = split_into(V, n, keys, kmids, nk, sel, child, mids)
        guess = np.empty(3 * k)
        for j in range(3):
            for t in range(k):
                e = j * k + t
                g = 0.5 * (pred[sel[t, j]] + pred[sel[t, (j + 1) % 3]]) - MID_DIP * sag[t]
                d0, d1, d2 = V[mids[e], 0], V[mids[e], 1], V[mids[e], 2]
                for b in range(M.shape[0]):  # in gnomonic coordinates about the centre
                    w = d0 * M[b, 0] + d1 * M[b, 1] + d2 * M[b, 2]
                    if w > M[b, 15]:
                        x = (d0 * M[b, 3] + d1 * M[b, 4] + d2 * M[b, 5]) / w
                        y = (d0 * M[b, 6] + d1 * M[b, 7] + d2 * M[b, 8]) / w
                        val = (M[b, 9] + M[b, 10] * x + M[b, 11] * y + 0.5 * M[b, 12] * x * x + M[b, 13] * x * y
                               + 0.5 * M[b, 14] * y * y)
                        if val == val:
                            g = val if val > q_pred else q_pred
                guess[e] = g
        for e in range(3 * k):  # a midpoint met twice takes its last guess
            pred[mids[e]] = guess[e]
        short = np.empty(4 * k, dtype=np.int64)
        n_short = 0
        for c in range(4 * k):
            low = min(min(pred[child[c, 0]], pred[child[c, 1]]), pred[child[c, 2]])
            if low - SAG_DECAY * sag[c % k] < target:
                short[n_short] = c
                n_short += 1
            else:
                out[n_out, 0], out[n_out, 1], out[n_out, 2] = child[c, 0], child[c, 1], child[c, 2]
                n_out += 1
        sel, sag_next = np.empty((n_short, 3), dtype=np.int64), np.empty(n_short)
        for i in range(n_short):
            sel[i, 0], sel[i, 1], sel[i, 2] = child[short[i], 0], child[short[i], 1], child[short[i], 2]
            sag_next[i] = SAG_DECAY * sag[short[i] % k]
        sag = sag_next
        if n_short == 0:
            break
    for t in range(sel.shape[0]):
        out[n_out, 0], out[n_out, 1], out[n_out, 2] = sel[t, 0], sel[t, 1], sel[t, 2]
        n_out += 1
    return n, nk, (-1 if n > budget else n_out)


def pair_quality(pr, tol, budget=None):
    """(q, q_lower, q_upper, u_best) of a `Pair` (N, N, N, unit (3,)), or None to defer to
    the general solver.

    None when the triangulation would need more than ``budget`` (default MAX_DIRECTIONS)
    directions (minimisers along a curve: symmetric or near-symmetric grasps) or the optimum
    at the best direction does not verify.
    """
    budget = MAX_DIRECTIONS if budget is None else budget
    tol = BRACKET_SHARE * tol
    tiles = tiling.SphereTiling(tiling.START_V, tiling.START_F)
    rho, X, valid = radial_values(pr, tiles.V)
    if not valid.all():
        return None
    dist = tiling.triangle_distances(rho[:, None] * tiles.V, tiles.F)
    k = int(np.argmin(rho))
    best_u, best_rho, best_x = tiles.V[k], float(rho[k]), X[k]
    # local searches for the lowest minima ride along with the subdivision's batches: a
    # hexagon of directions around each estimate, refitted and shrunk each round (its
    # points are not vertices of the tiling: they lower q_upper and give the quadratic models that
    # predict rho where the subdivision decides how deep to split)
    basins = []
    _add_basins(basins, tiles, rho, BASIN_SPAN)
    for _ in range(MAX_ROUNDS):
        if best_rho <= 0.0:  # zero is left to the general solver to confirm
            return None
        bad = dist < best_rho * (1.0 - tol)
        if not bad.any():
            break
        F = tiles.F
        keep, keep_d = F[~bad], dist[~bad]
        n_old = len(tiles.V)
        new_tris = _split_short(tiles, rho, F[bad], dist[bad], basins, min([best_rho] + [b.low for b in basins]),
                                SPLIT_AIM * tol, budget)
        if new_tris is None:
            return None
        n_new = len(tiles.V) - n_old
        live = [b for b in basins if b.radius > STENCIL_END]
        U = np.concatenate([tiles.V[n_old:]] + [b.hexagon() for b in live])
        r_all, X_all, valid = radial_values(pr, U)
        if not valid.all():
            return None
        rho, X = np.concatenate([rho, r_all[:n_new]]), np.concatenate([X, X_all[:n_new]])
        k = int(np.argmin(r_all))
        if r_all[k] < best_rho:
            best_u, best_rho, best_x = U[k], float(r_all[k]), X_all[k]
        for j, b in enumerate(live):
            b.fit_hexagon(r_all[n_new + 7 * j: n_new + 7 * j + 7])
        tiles.F = np.concatenate([keep, new_tris])
        dist = np.concatenate([keep_d, tiling.triangle_distances(rho[:, None] * tiles.V, new_tris)])
        _add_basins(basins, tiles, rho, LATE_BASIN_SPAN)
    else:
        return None
    q_low = float(dist.min())
    if not verify(pr, best_u, best_x):
        return None
    return best_rho, min(q_low, best_rho), best_rho, best_u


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
    size = max(float(np.linalg.norm(r, axis=1).max()), TINY)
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
    if rho[k] <= 0.0:  # zero is left to the general solver to confirm
        return None
    if not verify(pr, u, X[k]):
        return None
    q_up = float(rho[k])
    return q_up, min(float(dist.min()), q_up), q_up, u


def _meridian(pr, axis, tol):
    """The refined half-section: (th, rho, X, segment distances, b) or None."""
    b = tangent_basis(axis[None])[0, :, 0]
    edge = np.pi / MERIDIAN_START
    th = np.linspace(0.5 * edge, np.pi - 0.5 * edge, MERIDIAN_START)
    rho, X, valid = radial_values(pr, np.cos(th)[:, None] * axis + np.sin(th)[:, None] * b)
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
        r_new, X_new, valid = radial_values(pr, np.cos(new)[:, None] * axis + np.sin(new)[:, None] * b)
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
    b2 = cross_rows(axis, b1)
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
    r_all, X_all, valid = radial_values(pr, np.concatenate([U, tiling.COARSE_V]))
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
        r_z, X_z, valid = radial_values(pr, U)
        if not valid.all():
            return None
        k = int(np.argmin(r_z))
        if r_z[k] < best_rho:
            best_u, best_rho, best_x = U[k], float(r_z[k]), X_z[k]
        t_floor, f_floor = _floors(r_z.reshape(-1, 5), step_t)
        jp = int(np.clip(np.argmin(f_floor), 1, 5))
        p_c = ph[jp] + step_p * _vertex3(f_floor[jp - 1: jp + 2])
        t_c = t_c + t_floor[jp]
    if best_rho <= 0.0:  # zero is left to the general solver to confirm
        return None
    if not verify(pr, best_u, best_x):
        return None
    q_low = float(tiling.triangle_distances(rho0[:, None] * tiling.COARSE_V, tiling.COARSE_F).min())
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


def solve(points, normals, e_n, center, mu, f_max, l1, tol):
    """Q of two contacts: (q, q_lower, q_upper, u_best, reason code), or None where this module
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
    return q, q_low, q_up, u, (None if q_low >= q_up * (1.0 - tol) else Reason.NEAR_SYMMETRIC)
