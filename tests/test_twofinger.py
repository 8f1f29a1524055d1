"""Tests of the two-finger method (softgrasp_cli.quality.twofinger): radial.py (the
closed-form radial function), tiling.py (the certified bound) and search.py, and of the
dispatch's fall-backs from it to the general solver.

Expected values come from elsewhere: the closed-form profile of two opposed pads (derived in
test_quality.py), a second-order cone solver (Clarabel) on the radial problem written here,
numpy's polynomial roots, brute-force sampling of triangles, and the general solver of
softgrasp_cli.quality.general (a separate method: smoothed dual search and exact KKT polish,
with its own certified bracket).
"""

from types import SimpleNamespace

import clarabel
import numpy as np
import pytest
from scipy import sparse

from softgrasp_cli import checks
from softgrasp_cli.quality import general, grasp_quality, max_weight
from softgrasp_cli.quality.twofinger import radial, tiling
from softgrasp_cli.quality.twofinger import search as twofinger
from softgrasp_cli.reasons import Reason
from test_quality import FMAX, MU, fibonacci, opposed, random_grasp


def radial_at(p, n, e, c, U, l1=False):
    pair = radial.make_pair(p, n, e, c, MU, FMAX, l1)
    rho, x, valid = radial.radial_values(pair, np.atleast_2d(U))
    assert valid.all()
    return rho, x, pair


def general_quality(p, n, e, c, l1=False, tol=1e-6):
    """The general solver, bypassing the two-finger dispatch of grasp_quality (the normals
    normalised as grasp_quality's checks do, to the last bit)."""
    n = n / np.linalg.norm(n, axis=-1)[..., None]
    q, q_lower, q_upper, u, reason = general.solve(p, n, e, c, MU, FMAX, l1, tol)
    return SimpleNamespace(q=q, q_lower=q_lower, q_upper=q_upper, u=u, reason=reason)


# ------------------------------------------------------------------------- radial function


@pytest.mark.parametrize("theta_deg", [10.0, 25.0, 40.0, 60.0, 80.0, 90.0])
def test_radial_of_opposed_pads_matches_the_profile(theta_deg):
    # pads at x = -+a pressing +-x, centre of mass at 0: W_int is the body of revolution
    # bounded by F_x <= f_max, F_x + k |T| <= f_max (k = 1 / (2 mu)) and |T| <= 2 mu f_max
    # (each finger carries at most mu f_max across); along (cos th, sin th) the radial value
    # is the nearest of the three
    p, n, e = opposed(e=(0.01, 0.01))
    th = np.radians(theta_deg)
    u = np.array([np.cos(th), np.sin(th) * np.cos(0.3), np.sin(th) * np.sin(0.3)])
    rho, _, _ = radial_at(p, n, e, np.zeros(3), u)
    k = 1.0 / (2.0 * MU)
    expected = min(FMAX / np.cos(th) if np.cos(th) > 1e-12 else np.inf,
                   FMAX / (np.cos(th) + k * np.sin(th)), 2.0 * MU * FMAX / np.sin(th))
    assert rho[0] == pytest.approx(expected, rel=1e-12)


def socp_radial(p, n, e, c, u, l1):
    """max{t : t u in W_int} by Clarabel, from the definitions (docs/quality.md).

    Unknowns ``(t, (f_n, a, b, w) per finger)``: finger i applies ``f_n n + a t1 + b t2`` and
    the torsion ``e_n w`` about n, inside the cone ``|(a, b, w)| <= mu f_n`` (the soft-finger
    ellipsoid), with ``f_n <= f_max`` each (linf) or in total (l1); the net force is ``t u``
    and the net moment about c is zero.
    """
    m = len(p)
    size = np.abs(p - c).max()
    nv = 1 + 4 * m
    eq = np.zeros((6, nv))
    eq[:3, 0] = -u
    soc, ub = [], []
    for i in range(m):
        t1 = np.cross(n[i], [0.3, 0.5, 0.7])
        t1 /= np.linalg.norm(t1)
        cols = np.stack([n[i], t1, np.cross(n[i], t1)], axis=1)  # f = cols @ (f_n, a, b)
        k = 1 + 4 * i
        eq[:3, k:k + 3] = cols
        eq[3:, k:k + 3] = np.cross(p[i] - c, cols.T).T / size
        eq[3:, k + 3] = e[i] * n[i] / size
        cone = np.zeros((4, nv))
        cone[0, k] = -MU
        cone[1:, k + 1:k + 4] = -np.eye(3)
        soc.append(cone)
        row = np.zeros(nv)
        row[k] = 1.0
        ub.append(row)
    ub = [sum(ub)] if l1 else ub
    A = sparse.csc_matrix(np.concatenate([eq, np.array(ub)] + soc))
    b = np.concatenate([np.zeros(6), np.full(len(ub), FMAX), np.zeros(4 * m)])
    cones = [clarabel.ZeroConeT(6), clarabel.NonnegativeConeT(len(ub))] + [clarabel.SecondOrderConeT(4)] * m
    q = np.zeros(nv)
    q[0] = -1.0
    settings = clarabel.DefaultSettings()
    settings.verbose = False
    settings.tol_gap_abs = settings.tol_gap_rel = settings.tol_feas = 1e-10
    sol = clarabel.DefaultSolver(sparse.csc_matrix((nv, nv)), q, A, b, cones, settings).solve()
    assert str(sol.status) == "Solved"
    return sol.x[0]


@pytest.mark.parametrize("gws", ["linf", "l1"])
@pytest.mark.parametrize("seed", [21, 22, 23])
def test_radial_against_a_cone_solver(gws, seed):
    # the radial problem is a second-order cone program: Clarabel solves it from the
    # definitions, to 1e-7 of the closed form
    rng = np.random.default_rng(seed)
    p, n, e, c = random_grasp(rng, 2)
    dirs = fibonacci(8)
    rho, _, _ = radial_at(p, n, e, c, dirs, gws == "l1")
    for d, r in zip(dirs, rho):
        assert r == pytest.approx(socp_radial(p, n, e, c, d, gws == "l1"), rel=1e-7)


@pytest.mark.parametrize("gws", ["linf", "l1"])
def test_radial_matches_the_general_solvers_max_weight(gws):
    # the general solver's radial function (smoothed dual, then exact KKT polish)
    rng = np.random.default_rng(31)
    p, n, e, c = random_grasp(rng, 2)
    dirs = fibonacci(12)
    rho, _, _ = radial_at(p, n, e, c, dirs, gws == "l1")
    for d, r in zip(dirs, rho):
        assert r == pytest.approx(general.radial_value(p, n, e, c, MU, FMAX, gws == "l1", d), rel=1e-8)


def test_radial_optimum_satisfies_kkt_and_a_scaled_point_does_not():
    rng = np.random.default_rng(32)
    p, n, e, c = random_grasp(rng, 2)
    u = fibonacci(5)[2]
    rho, x, pair = radial_at(p, n, e, c, u)
    assert radial.verify(pair, u, x[0])
    assert not radial.verify(pair, u, 0.5 * x[0])  # feasible but not optimal


def test_quartic_candidates_contain_every_real_root():
    rng = np.random.default_rng(33)
    coef = rng.normal(size=(300, 5))
    coef[::7, 1] = 0.0  # some with structure
    coef[::11, 3] = 0.0
    got = radial._quartic_real_parts(coef)
    for row, cand in zip(coef, got):
        for z in np.roots(row):
            if abs(z.imag) < 1e-9 * (1 + abs(z)):
                assert np.min(np.abs(cand - z.real)) < 1e-6 * (1 + abs(z.real))


# --------------------------------------------------------------------------- triangulation


def spherical_area(V, F):
    A, B, C = V[F[:, 0]], V[F[:, 1]], V[F[:, 2]]
    num = np.abs((A * np.cross(B, C)).sum(1))
    den = 1 + (A * B).sum(1) + (B * C).sum(1) + (C * A).sum(1)
    return 2 * np.arctan2(num, den)


def test_refined_triangulation_still_tiles_the_sphere():
    mesh = tiling.SphereTiling(tiling.START_V, tiling.START_F)
    rng = np.random.default_rng(34)
    for _ in range(4):  # split random subsets, leaving T-junctions
        sel = rng.random(len(mesh.F)) < 0.3
        child, mids, ends = mesh.split(mesh.F[sel])
        mesh.F = np.concatenate([mesh.F[~sel], child])
    assert np.allclose(np.linalg.norm(mesh.V, axis=1), 1.0)
    assert spherical_area(mesh.V, mesh.F).sum() == pytest.approx(4 * np.pi, rel=1e-12)
    # an edge shared by two split triangles got one midpoint
    assert len(np.unique(np.round(mesh.V, 12), axis=0)) == len(mesh.V)


def test_triangle_distances_against_sampling():
    rng = np.random.default_rng(35)
    P = rng.normal(size=(60, 3)) + np.array([0.0, 0.0, 0.5])
    F = rng.integers(0, 60, size=(40, 3))
    F = F[(F[:, 0] != F[:, 1]) & (F[:, 1] != F[:, 2]) & (F[:, 0] != F[:, 2])]
    got = tiling.triangle_distances(P, F)
    w = rng.dirichlet(np.ones(3), size=20000)
    for f, d in zip(F, got):
        pts = w @ P[f]
        sampled = np.linalg.norm(pts, axis=1).min()
        assert d <= sampled + 1e-12
        assert d >= sampled - 0.02 * np.linalg.norm(P[f] - P[f].mean(0), axis=1).max()


# -------------------------------------------------------------------------------- quality


@pytest.mark.parametrize("gws", ["linf", "l1"])
@pytest.mark.parametrize("seed", [41, 42, 43, 44, 45])
def test_bracket_agrees_with_the_general_solver(gws, seed):
    rng = np.random.default_rng(seed)
    p, n, e, c = random_grasp(rng, 2)
    found = twofinger.solve(p, n, e, c, MU, FMAX, gws == "l1", 1e-6)
    assert found is not None
    q, q_lower, q_upper, u, reason = found
    ref = general_quality(p, n, e, c, gws == "l1")
    # both brackets hold the same Q
    assert q_lower <= ref.q_upper * (1 + 1e-12)
    assert ref.q_lower <= q_upper * (1 + 1e-12)
    assert reason is None and q_upper - q_lower <= 1e-6 * q
    assert q == pytest.approx(ref.q, rel=1e-6)
    assert np.linalg.norm(u) == pytest.approx(1.0, abs=1e-12)


def test_body_of_revolution_goes_to_the_meridian():
    p, n, e = opposed(e=(0.004, 0.009))
    asym, axis = twofinger.asymmetry(p, n, np.array([0.005, 0.0, 0.0]))
    assert asym <= twofinger.SYMMETRY_TOL
    assert abs(axis[0]) == pytest.approx(1.0)
    # off the axis it is not
    assert twofinger.asymmetry(p, n, np.array([0.0, 0.01, 0.0]))[0] > 0.1


@pytest.mark.parametrize("off", [1e-6, 1e-5, 1e-4])
def test_near_symmetric_valley_search_finds_the_lowest_point(off):
    # a slightly asymmetric pair: q from the valley search is an exact radial value (an
    # upper bound of Q), no higher than the general solver's (a support value, also an upper
    # bound), and no radial value on a dense grid of directions is lower (brute force)
    rng = np.random.default_rng(46)
    a = rng.normal(size=3)
    a /= np.linalg.norm(a)
    p = np.array([0.04 * a, -0.04 * a]) + off * 0.04 * rng.normal(size=(2, 3))
    n = np.array([-a, a])
    e = np.array([0.006, 0.008])
    c = 0.002 * a
    q, q_lower, q_upper, u, reason = twofinger.solve(p, n, e, c, MU, FMAX, False, 1e-6)
    ref = general_quality(p, n, e, c)
    assert q_lower <= q <= q_upper
    assert q <= ref.q * (1 + 1e-9)
    assert q_lower <= ref.q
    # dense grid: the valley at the angle of u from the axis, all the way round, +-0.02 rad
    b1 = np.cross(a, [0.3, 0.5, 0.7])
    b1 /= np.linalg.norm(b1)
    b2 = np.cross(a, b1)
    th0 = np.arccos(np.clip(u @ a, -1, 1))
    th = th0 + np.linspace(-0.02, 0.02, 41)
    ph = np.linspace(0, 2 * np.pi, 1440, endpoint=False)
    U = (np.cos(th)[:, None, None] * a + np.sin(th)[:, None, None] * (np.cos(ph)[None, :, None] * b1 + np.sin(ph)[None, :, None] * b2)).reshape(-1, 3)
    rho, _, _ = radial_at(p, n, e, c, U)
    assert rho.min() >= q * (1 - 1e-6)


def test_same_input_same_digits():
    rng = np.random.default_rng(47)
    p, n, e, c = random_grasp(rng, 2)
    a = twofinger.solve(p, n, e, c, MU, FMAX, False, 1e-6)
    b = twofinger.solve(p.copy(), n.copy(), e.copy(), c.copy(), MU, FMAX, False, 1e-6)
    assert a[:3] == b[:3] and a[4] == b[4]
    assert np.array_equal(a[3], b[3])


def test_thin_cones_and_tilted_pads_against_the_general_solver():
    # nearly point contacts (e_n down to a few um) make a finger's cone thin, and tilted pads
    # break the grasp's symmetry: the fast path must agree with the general solver (brackets
    # overlapping to the feasibility tolerance, q within 1e-6), or leave the grasp to it
    rng = np.random.default_rng(99)
    for _ in range(20):
        w = rng.uniform(0.01, 0.1)
        a = rng.normal(size=3)
        a /= np.linalg.norm(a)
        mid = rng.normal(scale=0.05, size=3)
        p = np.stack([mid - w * a, mid + w * a]) + rng.normal(scale=0.005, size=(2, 3))
        n = np.stack([a, -a]) + rng.normal(scale=0.1, size=(2, 3))
        n /= np.linalg.norm(n, axis=1, keepdims=True)
        e = 10 ** rng.uniform(-5.7, -1.7, size=2)
        c = mid + rng.normal(scale=0.02, size=3)
        found = twofinger.solve(p, n, e, c, MU, FMAX, False, 1e-6)
        ref = general_quality(p, n, e, c)
        if found is None:
            continue
        q, q_lower, q_upper, u, reason = found
        assert q_lower <= ref.q_upper * (1 + 1e-8)
        assert ref.q_lower <= q_upper * (1 + 1e-8)
        if reason is None and ref.reason is None:
            assert q == pytest.approx(ref.q, rel=1e-6)


# ----------------------------------------------------------------- fall-backs to the general solver


def same_result(got, ref):
    """grasp_quality's record against the general solver's (q, q_lower, q_upper, u, reason)."""
    assert (got.q, got.q_lower, got.q_upper) == (ref.q, ref.q_lower, ref.q_upper)
    assert np.array_equal(got.worst_gravity, -ref.u)
    assert got.reason_code == ref.reason
    assert (got.reason is None) == (ref.reason is None)


@pytest.mark.parametrize("gws", ["linf", "l1"])
@pytest.mark.parametrize("e_point, code", [(0.0, None), (1e-9, Reason.UNVERIFIED_OPTIMUM)])
def test_point_contact_goes_to_the_general_solver(gws, e_point, code):
    # a point contact (e_n = 0, or below MIN_E of the grasp's size: a cone too thin for the
    # closed form) is left by the two-finger method; grasp_quality then gives exactly the
    # general solver's answer and reason. With e_n = 0 its bracket closes; with e_n = 1e-9
    # its conditions are too ill-conditioned to verify, and the code says so
    rng = np.random.default_rng(51)
    p, n, e, c = random_grasp(rng, 2)
    e = np.array([e[0], e_point])
    assert radial.make_pair(p, n, e, c, MU, FMAX, gws == "l1") is None
    assert twofinger.solve(p, n, e, c, MU, FMAX, gws == "l1", 1e-6) is None
    got = grasp_quality(p, n, e, mu=MU, f_max=FMAX, center=c, gws=gws)
    ref = general_quality(p, n, e, c, gws == "l1")
    same_result(got, ref)
    assert got.reason_code == code
    closed = got.q_upper - got.q_lower <= 1e-6 * got.q
    assert closed == (code is None)
    point = grasp_quality(p, n, np.array([e[0], 0.0]), mu=MU, f_max=FMAX, center=c, gws=gws)
    assert got.q_upper >= point.q * (1 - 1e-9)  # torsion only adds (the bracket holds Q)
    d = fibonacci(3)[1]
    unit_n = n / np.linalg.norm(n, axis=-1)[..., None]
    assert max_weight(d, p, n, e, mu=MU, f_max=FMAX, center=c, gws=gws) == general.radial_value(
        p, unit_n, e, c, MU, FMAX, gws == "l1", -checks.unit(d, "direction"))


@pytest.mark.parametrize("gws", ["linf", "l1"])
def test_unverified_two_finger_optimum_goes_to_the_general_solver(gws, monkeypatch):
    # the two-finger method certifies its optimum by the KKT conditions of the radial
    # problem; where they do not verify, the grasp is the general solver's
    rng = np.random.default_rng(52)
    p, n, e, c = random_grasp(rng, 2)
    fast = grasp_quality(p, n, e, mu=MU, f_max=FMAX, center=c, gws=gws)
    monkeypatch.setattr(twofinger, "verify", lambda *args, **kwargs: False)
    monkeypatch.setattr(radial, "verify", lambda *args, **kwargs: False)
    assert twofinger.solve(p, n, e, c, MU, FMAX, gws == "l1", 1e-6) is None
    got = grasp_quality(p, n, e, mu=MU, f_max=FMAX, center=c, gws=gws)
    ref = general_quality(p, n, e, c, gws == "l1")
    same_result(got, ref)
    assert got.reason_code is None
    assert got.q == pytest.approx(fast.q, rel=1e-6)  # the same Q by the other method
    d = fibonacci(3)[1]  # and max_weight falls back too
    unit_n = n / np.linalg.norm(n, axis=-1)[..., None]
    assert max_weight(d, p, n, e, mu=MU, f_max=FMAX, center=c, gws=gws) == general.radial_value(
        p, unit_n, e, c, MU, FMAX, gws == "l1", -checks.unit(d, "direction"))


# ------------------------------------------------------------ compiled kernels (issue 14)


def test_split_keeps_each_edges_midpoint_as_a_dictionary_does():
    # the compiled split against a plain dictionary of edges: an edge split once keeps its
    # midpoint, new midpoints are numbered in the order of their edges' keys (lo * 2^31 + hi),
    # the children are the corner triangles then the middle one
    rng = np.random.default_rng(61)
    mesh = tiling.SphereTiling(tiling.START_V, tiling.START_F)
    V, F, mid = [v for v in tiling.START_V], tiling.START_F.copy(), {}
    for _ in range(5):
        sel = rng.random(len(F)) < 0.4
        child, mids, ends = mesh.split(F[sel])
        S = F[sel]
        edges = [(f[j], f[(j + 1) % 3]) for j in range(3) for f in S]
        expect = [(min(a, b), max(a, b)) for a, b in edges]
        for a, b in sorted(set(expect) - set(mid)):
            mid[(a, b)] = len(V)
            m = V[a] + V[b]
            V.append(m / np.linalg.norm(m))
        ref_mids = np.array([mid[e] for e in expect])
        k = len(S)
        m01, m12, m20 = ref_mids[:k], ref_mids[k:2 * k], ref_mids[2 * k:]
        ref_child = np.concatenate([np.stack([S[:, 0], m01, m20], 1), np.stack([m01, S[:, 1], m12], 1),
                                    np.stack([m20, m12, S[:, 2]], 1), np.stack([m01, m12, m20], 1)])
        assert np.array_equal(mids, ref_mids)
        assert np.array_equal(child, ref_child)
        assert np.array_equal(ends, np.array(edges))
        F = np.concatenate([F[~sel], child])
        mesh.F = F
    assert np.allclose(mesh.V, np.array(V), rtol=0, atol=1e-15)
    assert spherical_area(mesh.V, F).sum() == pytest.approx(4 * np.pi, rel=1e-12)


def thin_pad_grasp(rng):
    """Two pads as a parallel gripper's fingers make them on a small object: 3-8 cm apart,
    e_n 0.4-3 mm (thin cones), tilted by a few degrees, centre of mass off the grasp line."""
    w = rng.uniform(0.015, 0.04)
    a = rng.normal(size=3)
    a /= np.linalg.norm(a)
    mid = rng.normal(scale=0.03, size=3)
    p = np.stack([mid - w * a, mid + w * a]) + rng.normal(scale=0.003, size=(2, 3))
    n = np.stack([a, -a]) + rng.normal(scale=0.05, size=(2, 3))
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    e = rng.uniform(0.0004, 0.003, size=2)
    c = mid + rng.normal(scale=0.015, size=3)
    return p, n, e, c


@pytest.mark.parametrize("gws", ["linf", "l1"])
def test_compiled_radial_function_on_thin_pads_against_the_general_solver(gws):
    # the compiled closed form against the general solver's radial function (smoothed dual
    # and exact KKT polish), on pads like the Franka hand's: 8 grasps x 16 directions
    rng = np.random.default_rng(62)
    dirs = fibonacci(16)
    for _ in range(8):
        p, n, e, c = thin_pad_grasp(rng)
        rho, _, _ = radial_at(p, n, e, c, dirs, gws == "l1")
        for d, r in zip(dirs, rho):
            assert r == pytest.approx(general.radial_value(p, n, e, c, MU, FMAX, gws == "l1", d), rel=1e-8)


@pytest.mark.parametrize("gws", ["linf", "l1"])
def test_two_finger_bracket_against_dense_sampling(gws):
    # brute force: the radial function on 20,000 directions (a Fibonacci sphere) never falls
    # below the proven q_lower, and q (an exact radial value) lies within the bracket's
    # width of the least sampled value; the general solver's bracket overlaps
    rng = np.random.default_rng(63)
    dense = fibonacci(20000)
    for k in range(6):
        p, n, e, c = thin_pad_grasp(rng) if k % 2 else random_grasp(rng, 2)
        found = twofinger.solve(p, n, e, c, MU, FMAX, gws == "l1", 1e-6)
        if found is None:  # left to the general solver (tested above)
            continue
        q, q_lower, q_upper, u, reason = found
        rho, _, _ = radial_at(p, n, e, c, dense, gws == "l1")
        assert rho.min() >= q_lower * (1 - 1e-12)
        assert q <= rho.min() * (1 + 1e-6)
        ref = general_quality(p, n, e, c, gws == "l1")
        assert q_lower <= ref.q_upper * (1 + 1e-9) and ref.q_lower <= q_upper * (1 + 1e-9)
