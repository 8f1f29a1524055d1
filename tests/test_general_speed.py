"""Tests of the general solver's compiled path (three and four fingers, issue 14) against
independent values: Q between the exact Q of polyhedral friction sets drawn inside and
outside the exact ones (linear programs), and the compiled derivatives and Jacobians
against finite differences of the values they differentiate.

No timing is asserted here; ``benchmarks/bench_multi.py`` measures the speed.
"""

from dataclasses import replace

import numpy as np
import pytest
from scipy.optimize import linprog
from scipy.spatial import ConvexHull

from softgrasp_cli.frames import default_t1
from softgrasp_cli.quality import grasp_quality, linearised_quality
from softgrasp_cli.quality.general import bound, dual, kkt
from softgrasp_cli.quality.general.grasp import AT_BOUND, FREE, IDLE, make_grasp
from softgrasp_cli.quality.hull import GrowingHull
from softgrasp_cli.reasons import Reason

MU, FMAX = 0.8, 15.0
RADIUS, E_N = 0.05, 0.0053  # the benchmark's 20 x 30 mm pads on a 5 cm sphere


def pads_on_sphere(fingers, seed):
    """Pads pressing towards the centre of a sphere: three at 120 deg in a turned plane, or
    four at a turned regular tetrahedron's corners; centres of pressure and e_n off the
    symmetric ones by a few um (as a tessellated sphere leaves them)."""
    rng = np.random.default_rng(seed)
    if fingers == 3:
        t = 2 * np.pi * np.arange(3) / 3
        base = np.column_stack([np.cos(t), np.sin(t), np.zeros(3)])
    else:
        base = np.array([[1, 1, 1], [1, -1, -1], [-1, 1, -1], [-1, -1, 1]]) / np.sqrt(3)
    turn, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    a = base @ turn.T
    points = RADIUS * a + rng.normal(scale=5e-6, size=a.shape)
    return points, -a, E_N * (1 + 1e-3 * rng.normal(size=fingers))


def latlong_sphere(edges):
    """The soft-contact samples of `linearised_quality` as docs/quality.md states them: the
    poles and ``edges`` meridians at latitudes spaced by 360 / edges degrees."""
    half = max(2, edges // 2)
    pts = [[0.0, 0.0, -1.0], [0.0, 0.0, 1.0]]
    for k in range(1, half):
        phi = -0.5 * np.pi + np.pi * k / half
        th = 2 * np.pi * np.arange(edges) / edges
        pts += np.column_stack([np.cos(phi) * np.cos(th), np.cos(phi) * np.sin(th), np.full(edges, np.sin(phi))]).tolist()
    return np.array(pts)


def sample_inradius(edges):
    """The radius of the largest ball about 0 inside the hull of `latlong_sphere` (Qhull)."""
    return float(np.min(-ConvexHull(latlong_sphere(edges)).equations[:, 3]))


def polyhedral_bracket(points, normals, e_n, gws, edges):
    """Q of polyhedral friction sets inside and outside the exact ones: the samples lie on
    the exact set; scaled by 1 / (inradius of their hull) (through mu), their hull contains
    the unit ball, so each finger's polyhedral set contains its exact set."""
    ball = sample_inradius(edges)
    t1 = default_t1(normals)
    kw = dict(f_max=FMAX, center=np.zeros(3), edges=edges, gws=gws)
    inner = linearised_quality(points, normals, t1, e_n, mu=MU, **kw)
    outer = linearised_quality(points, normals, t1, e_n, mu=MU / ball, **kw)
    return inner, outer


@pytest.mark.parametrize("fingers, seed", [(3, 1), (4, 2)])
@pytest.mark.parametrize("gws", ["linf", "l1"])
def test_pads_on_a_sphere_lie_between_inner_and_outer_polyhedra(fingers, seed, gws):
    p, n, e = pads_on_sphere(fingers, seed)
    q = grasp_quality(p, n, e, mu=MU, f_max=FMAX, center=np.zeros(3), gws=gws)
    coarse = polyhedral_bracket(p, n, e, gws, 8)
    fine = polyhedral_bracket(p, n, e, gws, 24)
    for inner, outer in (coarse, fine):
        assert inner <= q.q_lower * (1 + 1e-9) and q.q_upper <= outer * (1 + 1e-9)
    # the polyhedra close in on q from both sides
    assert fine[1] - fine[0] < 0.4 * (coarse[1] - coarse[0])
    assert fine[1] - fine[0] < 0.02 * q.q
    # three or four pads near-symmetric on a sphere: the bracket closes (or is capped close)
    assert q.q_lower >= q.q * (1 - 1e-5)
    assert q.reason_code in (None, Reason.BRACKET_CAPPED)


def random_grasp(rng, fingers, point_contact=False):
    p = rng.normal(size=(fingers, 3))
    p *= rng.uniform(0.02, 0.05, size=(fingers, 1)) / np.linalg.norm(p, axis=1, keepdims=True)
    n = -p / np.linalg.norm(p, axis=1, keepdims=True) + 0.15 * rng.normal(size=(fingers, 3))
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    e = rng.uniform(0.002, 0.015, size=fingers)
    if point_contact:
        e[0] = 0.0
    return make_grasp(p, n, default_t1(n), e, rng.normal(scale=0.005, size=3), MU, FMAX, False)


def _rebuilt(gr, l1):
    """The same grasp's arrays with the other grasp wrench set."""
    return replace(gr, l1=l1)


@pytest.mark.parametrize("fingers, point_contact", [(3, False), (4, True)])
@pytest.mark.parametrize("l1", [False, True])
def test_smoothed_dual_derivatives_by_finite_differences(fingers, point_contact, l1):
    rng = np.random.default_rng(11 + fingers)
    gr = _rebuilt(random_grasp(rng, fingers, point_contact), l1)
    eps, h = 1e-2, 1e-6
    for _ in range(5):
        w = np.concatenate([rng.normal(size=3), 0.3 * rng.normal(size=3)])
        grad, hess = np.empty(6), np.empty((6, 6))
        val = dual._smooth_row(gr.G, gr.GtG, gr.mu, gr.f_max, gr.l1, w, eps, grad, hess, 0)
        g_fd, h_fd = np.empty(6), np.empty((6, 6))
        for j in range(6):
            dw = np.zeros(6)
            dw[j] = h
            gp, gm, hp, hm = np.empty(6), np.empty(6), np.empty((6, 6)), np.empty((6, 6))
            vp = dual._smooth_row(gr.G, gr.GtG, gr.mu, gr.f_max, gr.l1, w + dw, eps, gp, hp, 0)
            vm = dual._smooth_row(gr.G, gr.GtG, gr.mu, gr.f_max, gr.l1, w - dw, eps, gm, hm, 0)
            g_fd[j] = (vp - vm) / (2 * h)
            h_fd[:, j] = (gp - gm) / (2 * h)
        scale = np.abs(grad).max() + 1.0
        assert np.abs(grad - g_fd).max() < 1e-6 * scale
        assert np.abs(hess - h_fd).max() < 1e-4 * (np.abs(hess).max() + 1.0)
        # the smoothed value is above the exact one, by at most the smoothing's share
        exact = _exact(gr, w)
        assert exact <= val <= exact + gr.f_max * eps * fingers * (np.log(2) + gr.mu)


def _exact(gr, w):
    """H(w) from its definition (docs/quality.md, "The dual function")."""
    C = np.einsum("iaj,j->ia", gr.G, w)
    g = C[:, 0] + gr.mu * np.linalg.norm(C[:, 1:], axis=1)
    return gr.f_max * (max(0.0, g.max()) if gr.l1 else np.maximum(g, 0.0).sum())


@pytest.mark.parametrize("mode", ["sphere", "radial", "chart"])
@pytest.mark.parametrize("l1", [False, True])
def test_exact_conditions_jacobian_by_finite_differences(mode, l1):
    rng = np.random.default_rng(23)
    gr = _rebuilt(random_grasp(rng, 4, point_contact=True), l1)
    K, n = 6, kkt.layout(gr.m)
    kinds = [FREE, IDLE] if l1 else [FREE, AT_BOUND, IDLE]
    kind = rng.choice(kinds, size=(K, gr.m))
    kind[:, 0] = FREE
    stick = rng.random((K, gr.m)) < 0.5
    X = rng.normal(size=(K, n))
    X[:, :3] /= np.linalg.norm(X[:, :3], axis=1, keepdims=True)
    X = kkt.hold(gr, kind, stick, X)
    a = unit_rows(rng, K)
    fixed = {"sphere": None, "radial": a,
             "chart": (a, np.cross(a, rng.normal(size=(K, 3))), rng.normal(size=(K, 2)))}[mode]
    R, J, wr, fn = kkt.conditions(gr, kind, stick, mode, X, fixed)
    h = 1e-7
    for j in range(n):
        dX = np.zeros_like(X)
        dX[:, j] = h
        Rp = kkt.conditions(gr, kind, stick, mode, X + dX, fixed)[0]
        Rm = kkt.conditions(gr, kind, stick, mode, X - dX, fixed)[0]
        fd = (Rp - Rm) / (2 * h)
        if mode == "chart" and j == 6:
            fd[:, 6] = 1.0  # kappa is held there by an identity row of a zero residual
        assert np.abs(J[:, :, j] - fd).max() < 1e-5 * (np.abs(J).max() + 1.0), j
    # the net wrench of the finger forces the unknowns stand for (docs/quality.md, "Polish")
    m = gr.m
    for k in range(K):
        total = np.zeros(6)
        for i in range(m):
            f = X[k, 8 + i] * (FMAX if l1 else 1.0)
            z = gr.G[i, 1:] @ X[k, :6]
            sticks = stick[k, i] and kind[k, i] != IDLE
            fric = X[k, 8 + m + 3 * i : 11 + m + 3 * i] if sticks else MU * f * z / np.linalg.norm(z)
            total += np.concatenate([[f], fric]) @ gr.G[i]
            assert fn[k, i] == pytest.approx(f, rel=1e-14, abs=1e-14)
        assert np.abs(wr[k] - total).max() < 1e-12 * FMAX


def outer_feasible(gr, F, edges=24):
    """Whether (F, 0) is a net wrench of finger forces in polyhedral sets containing the
    exact ones (a linear program): a necessary condition for F to lie in W_int."""
    ball = sample_inradius(edges)
    S = latlong_sphere(edges) / ball
    cols = []
    for i in range(gr.m):
        s = S if gr.pin_w[i, 2] == 0 else S[:, :2]
        y = np.zeros((len(s), 4))
        y[:, 0] = 1.0
        y[:, 1 : 1 + s.shape[1]] = gr.mu * s
        cols.append(gr.f_max * y @ gr.G[i])
    A = np.concatenate(cols).T
    owner = np.repeat(np.arange(gr.m), [len(c) for c in cols])
    a_ub = np.zeros((gr.m, A.shape[1]))
    a_ub[owner, np.arange(A.shape[1])] = 1.0
    r = linprog(np.zeros(A.shape[1]), A_ub=a_ub, b_ub=np.ones(gr.m), A_eq=A, b_eq=np.concatenate([F, np.zeros(3)]),
                bounds=(0, None), method="highs")
    return r.status == 0


def test_projected_forces_lie_in_w_int():
    rng = np.random.default_rng(5)
    gr = random_grasp(rng, 3)
    K = 12
    fn = rng.uniform(0.2, 1.0, size=(K, gr.m)) * FMAX
    fr = rng.normal(size=(K, gr.m, 3))
    fr *= (MU * fn * rng.uniform(0.2, 1.2, size=(K, gr.m)) / np.linalg.norm(fr, axis=2))[..., None]
    slide = rng.random((K, gr.m)) < 0.5
    F, ok = bound.project(gr, fn, fr, slide, np.zeros((K, gr.m), dtype=bool))
    assert ok.sum() >= K // 2
    for f in F[ok]:
        assert outer_feasible(gr, f)
    # a point far outside every friction set is not (the program can say no)
    assert not outer_feasible(gr, 10 * gr.m * FMAX * np.array([1.0, 0.0, 0.0]))


@pytest.mark.parametrize("l1", [False, True])
def test_support_solve_against_linear_programs(l1):
    # min over lam of H_eps(u, lam) at a small eps: within the smoothing of the support
    # value h(u), which lies between the support values of inner and outer polyhedra
    rng = np.random.default_rng(9)
    gr = _rebuilt(random_grasp(rng, 3), l1)
    U = unit_rows(rng, 4)
    W, val, grad = support_duals(gr, U, (1e-2, 1e-3, 1e-4, 1e-6))
    assert np.abs(grad[:, 3:]).max() < 1e-9 * FMAX
    for u, v in zip(U, val):
        inner, outer = support_bracket(gr, u)
        assert inner * (1 - 1e-9) <= v <= outer + FMAX * 1e-6 * gr.m * (np.log(2) + MU)


def unit_rows(rng, k):
    """(k, 3) random unit directions."""
    U = rng.normal(size=(k, 3))
    return U / np.linalg.norm(U, axis=1, keepdims=True)


def support_duals(gr, U, levels):
    """Smoothed support solves over lam for the directions U (k, 3), through the smoothing
    levels in turn from the least-squares lam: the dual points, values and gradients."""
    W = np.concatenate([U, U @ gr.lam0.T], axis=1)
    for eps in levels:
        W, val, grad = dual.newton(gr, W, eps, "lam", max_iter=40)
    return W, val, grad


def support_bracket(gr, u, edges=24):
    """Support values along u of W_int with polyhedral friction sets inside and outside the
    exact ones (`polyhedral_bracket`'s sets), by linear programs."""
    return support_lp(gr, u, latlong_sphere(edges)), support_lp(gr, u, latlong_sphere(edges) / sample_inradius(edges))


def support_lp(gr, u, S):
    cols = []
    for i in range(gr.m):
        y = np.zeros((len(S), 4))
        y[:, 0] = 1.0
        y[:, 1:] = gr.mu * S
        cols.append(gr.f_max * y @ gr.G[i])
    A = np.concatenate(cols).T
    owner = np.repeat(np.arange(gr.m), [len(c) for c in cols])
    if gr.l1:
        a_ub, b_ub = np.ones((1, A.shape[1])), [1.0]
    else:
        a_ub = np.zeros((gr.m, A.shape[1]))
        a_ub[owner, np.arange(A.shape[1])] = 1.0
        b_ub = np.ones(gr.m)
    r = linprog(-(u @ A[:3]), A_ub=a_ub, b_ub=b_ub, A_eq=A[3:], b_eq=np.zeros(3), bounds=(0, None), method="highs")
    assert r.status == 0
    return -r.fun


@pytest.mark.parametrize("l1", [False, True])
def test_exact_points_above_smoothed_support_points_lie_on_the_boundary(l1):
    # above each smoothed support point along u: a point of W_int with the same net force
    # across u, no farther along u than the outer polyhedra's support value and no nearer
    # than the inner's (it is on the boundary, next to the support point)
    rng = np.random.default_rng(13)
    gr = _rebuilt(random_grasp(rng, 3), l1)
    U = unit_rows(rng, 8)
    W, _, grad = support_duals(gr, U, bound.SUPPORT_LEVELS)
    targets = grad[:, :3] + 1e-3 * FMAX * rng.normal(size=(8, 3))
    F, ok = kkt.points_above(gr, W, bound.SUPPORT_LEVELS[-1], targets, bound.CHART_STEPS, bound.CHART_SWITCHES)
    assert ok.sum() >= 6
    for u, f, t in zip(U[ok], F[ok], targets[ok]):
        across = np.linalg.svd(u[None])[2][1:]  # any basis of the plane across u
        np.testing.assert_allclose(across @ f, across @ t, rtol=0, atol=1e-9 * FMAX)
        inner, outer = support_bracket(gr, u)
        assert inner * (1 - 1e-9) <= f @ u <= outer * (1 + 1e-9)


def test_growing_hull_inradius_of_cubes():
    # the hull of a cube's corners about its centre has inradius half its side; points
    # inside change nothing, a larger cube's corners replace it
    corners = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], dtype=float)
    inside = np.random.default_rng(2).uniform(-0.9, 0.9, size=(100, 3))
    hull = GrowingHull()
    try:
        r, normals, dist, centroids = hull.update(corners)
        assert r == pytest.approx(1.0, abs=1e-12) and np.allclose(dist, 1.0)
        pts = np.concatenate([corners, inside])
        assert hull.update(pts)[0] == pytest.approx(1.0, abs=1e-12)
        pts = np.concatenate([pts, 2.0 * corners])
        r, normals, dist, centroids = hull.update(pts, keep_above=0.5)
        assert r == pytest.approx(2.0, abs=1e-12)
        # every facet's normal is an axis and its centroid lies on the facet
        assert np.allclose(np.abs(normals).max(axis=1), 1.0)
        assert np.allclose((normals * centroids).sum(1), dist)
    finally:
        hull.close()
    # too few points for a hull: no bound
    assert GrowingHull().update(corners[:3])[0] == 0.0


def test_ring_offsets_lie_on_their_circles():
    # closed form: around a minimum of value v, s above the best, ring k of radius v r_k
    # holds v r_k (cos t, sin t) at t = 2 pi (j + k/2) / n (odd rings turned by half a
    # step), r_0 = FIRST_RING sqrt(s + tol), then the CHART_RADII beyond RING_GAP r_0
    from types import SimpleNamespace

    best, tol, n = 2.0, 1e-6, bound.CHART_PER_RING
    opts = [SimpleNamespace(value=best * (1 + s)) for s in (0.0, 1e-4, 0.02, 0.3)]
    for o, got in zip(opts, bound._ring_offsets(opts, best, tol)):
        r0 = bound.FIRST_RING * np.sqrt(o.value / best - 1 + tol)
        radii = [r0] + [r for r in bound.CHART_RADII[1:] if r > bound.RING_GAP * r0]
        assert got.shape == (n * len(radii), 2)
        for k, r in enumerate(radii):
            t = 2 * np.pi * (np.arange(n) + 0.5 * (k % 2)) / n
            want = o.value * r * np.column_stack([np.cos(t), np.sin(t)])
            assert np.allclose(got[k * n : (k + 1) * n], want, rtol=1e-15, atol=0)


def test_refining_fewer_facets_a_round_gives_the_same_q(monkeypatch):
    # q is the grasp's, not the refinement's: four pads 20 um off a tetrahedron's corners
    # (the hull's first pass short at more than 24 facets), refined 24 facets a round, take
    # one round more and reach the same q; both brackets hold it and close
    rng = np.random.default_rng(0)
    turn, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    a = np.array([[1, 1, 1], [1, -1, -1], [-1, 1, -1], [-1, -1, 1]]) / np.sqrt(3) @ turn.T
    p = RADIUS * a + rng.normal(scale=2e-5, size=a.shape)
    e = E_N * (1 + 1e-3 * rng.normal(size=4))
    hulls = []
    update = GrowingHull.update
    monkeypatch.setattr(GrowingHull, "update", lambda self, *args, **kw: hulls.append(1) or update(self, *args, **kw))
    runs = []
    for facets in (bound.BAD_FACETS, 24):
        monkeypatch.setattr(bound, "BAD_FACETS", facets)
        hulls.clear()
        runs.append((grasp_quality(p, -a, e, mu=MU, f_max=FMAX, center=np.zeros(3)), len(hulls)))
    (now, rounds_now), (few, rounds_few) = runs
    assert rounds_few > rounds_now
    assert now.q == pytest.approx(few.q, rel=1e-12)
    for r in (now, few):
        assert r.q * (1 - 1e-6) <= r.q_lower <= r.q_upper == r.q
        assert r.reason_code is None


def test_solve_with_held_rows_against_dense_solve():
    # the held (identity) rows are eliminated before the elimination: the same solution as
    # a dense solve, whatever rows hold and whatever their columns elsewhere
    rng = np.random.default_rng(21)
    K, n = 40, 24
    J = rng.normal(size=(K, n, n))
    for k in range(K):
        held = rng.random(n) < rng.uniform(0.0, 0.8)
        J[k, held] = 0.0
        J[k, held, held] = 1.0
    B = rng.normal(size=(K, n))
    scratch = np.empty((n, n)), np.empty(n), np.empty(n), np.empty(n, dtype=np.int64)
    X = np.empty((K, n))
    assert all(kkt.solve_held(J[k], B[k], X[k], *scratch) for k in range(K))
    np.testing.assert_allclose(X, np.linalg.solve(J, B[..., None])[..., 0], rtol=1e-9, atol=1e-9)
    J[0, 3] = 0.0  # a zero row: singular, said so
    assert not kkt.solve_held(J[0], B[0], X[0], *scratch)


def test_isolation_is_the_svds_whatever_decides_it():
    # Jacobians whose kept blocks (by random finger states) have known singular values
    # from well above to well below ISOLATED_SV: the certificate's answers and the SVD's
    # fallback together give what an SVD of every kept block gives
    rng = np.random.default_rng(17)
    gr = random_grasp(rng, 4)
    K, n = 40, kkt.layout(gr.m)
    kind = rng.choice([FREE, IDLE, AT_BOUND], size=(K, gr.m))
    stick = rng.random((K, gr.m)) < 0.5
    stk, pin_phi, pin_w = kkt.masks(gr, kind, stick)
    keep = np.concatenate([np.ones((K, 7), dtype=bool), np.zeros((K, 1), dtype=bool), ~pin_phi,
                           ~pin_w.reshape(K, -1)], axis=1)
    J = rng.normal(size=(K, n, n))
    spread = 10.0 ** rng.uniform(-9, -3, size=K)
    want = np.zeros(K, dtype=bool)
    for k in range(K):
        idx = np.flatnonzero(keep[k])
        U, _ = np.linalg.qr(rng.normal(size=(len(idx), len(idx))))
        V, _ = np.linalg.qr(rng.normal(size=(len(idx), len(idx))))
        J[k][np.ix_(idx, idx)] = (U * np.geomspace(1.0, spread[k], len(idx))) @ V.T
        sv = np.linalg.svd(J[k][np.ix_(idx, idx)], compute_uv=False)
        want[k] = sv[-1] > kkt.ISOLATED_SV * sv[0]
    assert want.any() and not want.all()
    assert np.array_equal(kkt._isolated(gr, kind, stick, J), want)


@pytest.mark.parametrize("l1", [False, True])
def test_boundary_expansion_is_of_the_second_order(l1):
    # the expansion about a minimiser against exact boundary points of the same structure:
    # its error falls as the cube of the offset (8 times per halving), and derivatives
    # given (the pseudo-inverse's path) give the same expansion as those solved
    from softgrasp_cli.quality.general import search

    rng = np.random.default_rng(8)
    gr = _rebuilt(random_grasp(rng, 3), l1)
    S = search.minimise(gr)
    opts = [o for o in S.optima if o.isolated][:2]
    assert opts
    charts = bound.Charts(gr)
    idx = charts.add(opts)
    errors = []
    for r in (0.02, 0.01, 0.005):
        dz = [r * o.value * np.array([[0.6, 0.8], [-0.8, 0.6]]) for o in opts]
        k = np.repeat(idx, 2)
        d = np.concatenate(dz)
        quad = np.stack([d[:, 0] ** 2, 2 * d[:, 0] * d[:, 1], d[:, 1] ** 2], axis=1)
        pred = charts.Xc[k] + (charts.V[k] @ d[..., None])[..., 0] + 0.5 * (charts.X2[k] @ quad[..., None])[..., 0]
        X = pred.copy()
        fx = np.concatenate([charts.E1[k], charts.E2[k], charts.Z0[k] + d], axis=1)
        _, ok = kkt.chart_rows(gr.G, gr.GtG, gr.pin_w, gr.mu, gr.f_max, gr.l1, charts.kinds[k].copy(),
                               charts.sticks[k].copy(), X, fx, 20, 0)
        assert ok.all()
        errors.append(np.abs(pred[:, 8:] - X[:, 8:]).max(axis=1))
    errors = np.array(errors)
    assert np.all(errors[:-1] / errors[1:] > 5.0)
    n = charts.Xc.shape[1]
    V, X2 = charts.V.copy(), np.zeros((len(idx), n, 3))
    J, D2 = np.zeros((len(idx), n, n)), np.zeros((len(idx), n, 3))
    fx = np.concatenate([charts.E1, charts.E2, charts.Z0], axis=1)
    h = bound.DIFF_STEP * np.array([o.value for o in opts])
    ok_v, ok_2 = bound._expansion_rows(gr.G, gr.GtG, gr.pin_w, gr.mu, gr.f_max, gr.l1, charts.kinds, charts.sticks,
                                       charts.Xc, fx, h, V, X2, J, D2, np.zeros(len(idx), dtype=np.bool_))
    assert ok_v.all() and ok_2.all()
    np.testing.assert_array_equal(X2, charts.X2)


def test_surely_regular_only_where_the_svd_says_regular():
    # kept blocks of known singular values (U diag(s) V^T): a row certified regular has
    # sigma_min / sigma_max above the ratio, and every one well above it is certified
    rng = np.random.default_rng(5)
    K, n, ratio = 60, 24, 1e-7
    keep = rng.random((K, n)) < 0.7
    keep[:, :7] = True
    J = rng.normal(size=(K, n, n))  # the left-out rows and columns are noise
    spread = np.zeros(K)
    for k in range(K):
        s = int(keep[k].sum())
        spread[k] = 10.0 ** rng.uniform(-10, -2)
        U, _ = np.linalg.qr(rng.normal(size=(s, s)))
        V, _ = np.linalg.qr(rng.normal(size=(s, s)))
        sv = np.geomspace(1.0, spread[k], s) * 10.0 ** rng.uniform(-3, 3)
        idx = np.flatnonzero(keep[k])
        J[k][np.ix_(idx, idx)] = (U * sv) @ V.T
    out = kkt._surely_regular(J, keep, ratio)
    assert np.all(spread[out] > ratio)
    assert np.all(out[spread > 2 * n * ratio])
    J[0][np.ix_(keep[0], keep[0])] = 0.0  # singular: undecided, left to the SVD
    assert not kkt._surely_regular(J[:1], keep[:1], ratio)[0]


@pytest.mark.parametrize("l1", [False, True])
def test_lam_block_alone_is_the_full_hessians(l1):
    # a step over lam alone fills only the lam block of the Hessian: the same numbers
    rng = np.random.default_rng(4)
    gr = _rebuilt(random_grasp(rng, 4), l1)
    for _ in range(5):
        w = np.concatenate([rng.normal(size=3), 0.3 * rng.normal(size=3)])
        full, lam = (np.empty(6), np.empty((6, 6))), (np.empty(6), np.empty((6, 6)))
        v0 = dual._smooth_row(gr.G, gr.GtG, gr.mu, gr.f_max, gr.l1, w, 1e-3, *full, 0)
        v3 = dual._smooth_row(gr.G, gr.GtG, gr.mu, gr.f_max, gr.l1, w, 1e-3, *lam, 3)
        assert v0 == v3 and np.array_equal(full[0], lam[0])
        assert np.array_equal(full[1][3:, 3:], lam[1][3:, 3:])
