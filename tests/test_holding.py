"""Holding forces (quality.holding) against closed forms, a second formulation solved by
a second method (SLSQP over the polyhedra's vertices), LPs and max_weight."""

import json
from pathlib import Path

import numpy as np
import pytest
from scipy.optimize import linprog, minimize
from scipy.spatial import ConvexHull

from softgrasp_cli import frames
from softgrasp_cli.quality import max_weight
from softgrasp_cli.quality.holding import friction_facets, friction_generators, holding_forces

MU, F_MAX = 0.5, 10.0


def random_grasp(rng, m):
    """m fingers around a random circle, pressing roughly towards its centre."""
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    ang = 2 * np.pi * np.arange(m) / m + rng.uniform(-0.3, 0.3, m)
    d = np.stack([np.cos(ang), np.sin(ang), rng.uniform(-0.3, 0.3, m)], axis=1) @ q.T
    d /= np.linalg.norm(d, axis=1)[:, None]
    normals = -d + rng.normal(scale=0.1, size=(m, 3))
    normals /= np.linalg.norm(normals, axis=1)[:, None]
    e_n = rng.uniform(0.001, 0.01, m)
    if m > 2:  # some point contacts (two point contacts cannot resist a spin about their line)
        e_n[rng.random(m) < 0.3] = 0.0
    g = rng.normal(size=3)
    return dict(points=0.03 * d + rng.normal(scale=0.003, size=(m, 3)), normals=normals, e_n=e_n,
                center=rng.normal(scale=0.003, size=3)), g / np.linalg.norm(g)


def grasps(seed, count):
    rng = np.random.default_rng(seed)
    return [random_grasp(rng, int(rng.integers(2, 5))) for _ in range(count)]


def hold(g, W, grasp, t1=None, **kw):
    return holding_forces(g, W, grasp["points"], grasp["normals"], t1, grasp["e_n"], mu=kw.pop("mu", MU),
                          f_max=kw.pop("f_max", F_MAX), center=grasp["center"], **kw)


def exact_max_weight(g, grasp, mu=MU, gws="linf"):
    return max_weight(g, grasp["points"], grasp["normals"], grasp["e_n"], mu=mu, f_max=F_MAX,
                      center=grasp["center"], gws=gws)


def generator_wrenches(grasp, t1, edges, mu=MU):
    """(6, k) wrenches of each finger's unit-normal-force generators, and their (k,) fingers."""
    cols, owner = [], []
    for i, (p, n, a, e) in enumerate(zip(grasp["points"], grasp["normals"], t1, grasp["e_n"])):
        S = friction_generators(edges, e > 0)
        b = np.cross(n, a)
        f = n + mu * (S[:, :1] * a + S[:, 1:2] * b)
        tau = mu * e * S[:, 2] if e > 0 else np.zeros(len(S))
        cols.append(np.hstack([f, np.cross(p - grasp["center"], f) + tau[:, None] * n]))
        owner += [i] * len(S)
    return np.vstack(cols).T, np.array(owner)


def polytope_max_weight(g, grasp, t1, edges, gws="linf"):
    """Largest weight along g held inside the inner polyhedra: a linear program (HiGHS)."""
    E, owner = generator_wrenches(grasp, t1, edges)
    k, m = E.shape[1], len(grasp["points"])
    A_eq = np.hstack([E, np.concatenate([g, np.zeros(3)])[:, None]])
    A_ub = np.zeros((m, k + 1)) if gws == "linf" else np.zeros((1, k + 1))
    if gws == "linf":
        A_ub[owner, np.arange(k)] = 1.0
    else:
        A_ub[0, :k] = 1.0
    res = linprog(np.r_[np.zeros(k), -1.0], A_ub=A_ub, b_ub=np.full(len(A_ub), F_MAX), A_eq=A_eq,
                  b_eq=np.zeros(6), bounds=(0, None), method="highs")
    assert res.status == 0, res.message
    return res.x[-1]


def hull_facets(edges, soft):
    """Unique facet planes (unit normal, distance) of the generators' convex hull (qhull)."""
    eq = ConvexHull(friction_generators(edges, soft)).equations
    return np.unique(np.round(np.hstack([eq[:, :-1], -eq[:, -1:]]), 9), axis=0)


def slsqp_objective(g, W, grasp, t1, edges, gws="linf", mu=MU, f_max=F_MAX):
    """The same QP in another form, by another method: each finger's force a non-negative
    combination of its polyhedron's vertices (not its facets), solved by SLSQP from a
    feasible start (a HiGHS LP)."""
    E, owner = generator_wrenches(grasp, t1, edges, mu=mu)
    k, m = E.shape[1], len(grasp["points"])
    # SLSQP wants O(1) numbers: forces over W, moments over the grasp size as well
    E[3:] /= np.max(np.linalg.norm(grasp["points"] - grasp["center"], axis=1))
    S = np.zeros((m, k))
    S[owner, np.arange(k)] = 1.0
    budget, cap = (S if gws == "linf" else np.ones((1, k))), f_max / W
    rhs = -np.r_[g, np.zeros(3)]
    start = linprog(np.zeros(k), A_ub=budget, b_ub=np.full(len(budget), cap), A_eq=E, b_eq=rhs,
                    bounds=(0, None), method="highs")
    assert start.status == 0, start.message
    res = minimize(lambda a: np.sum((S @ a) ** 2), start.x, jac=lambda a: 2.0 * S.T @ (S @ a),
                   method="SLSQP", bounds=[(0, None)] * k,
                   constraints=[dict(type="eq", fun=lambda a: E @ a - rhs, jac=lambda a: E),
                                dict(type="ineq", fun=lambda a: cap - budget @ a, jac=lambda a: -budget)],
                   options=dict(ftol=1e-12, maxiter=3000))
    assert res.success, res.message
    assert np.max(np.abs(E @ res.x - rhs)) < 1e-8
    return float(np.sum((W * S @ res.x) ** 2))


# ------------------------------------------------------------------------ the polyhedra


@pytest.mark.parametrize("soft", [True, False])
@pytest.mark.parametrize("edges", [3, 4, 5, 6, 8, 9, 12, 16])
def test_facets_are_those_of_the_generators_hull(edges, soft):
    A, b = friction_facets(edges, soft)
    assert np.allclose(np.linalg.norm(friction_generators(edges, soft), axis=1), 1.0)
    mine = np.unique(np.round(np.hstack([A, b[:, None]]), 9), axis=0)
    assert np.array_equal(mine, hull_facets(edges, soft))


def test_gap_of_the_polygon_is_one_minus_cos_pi_over_edges():
    for edges in (3, 8, 32):
        assert 1.0 - friction_facets(edges, False)[1].min() == pytest.approx(1 - np.cos(np.pi / edges), abs=1e-15)


def test_gap_falls_as_edges_squared():
    gaps = [1.0 - friction_facets(e, True)[1].min() for e in (16, 32, 64)]
    assert gaps[0] / gaps[1] == pytest.approx(4.0, rel=0.05) and gaps[1] / gaps[2] == pytest.approx(4.0, rel=0.02)


# ------------------------------------------------------------------------ closed forms


def opposed_pads(e_n):
    """Two pads on the x axis pressing towards the centre of mass at 0, t1 = z."""
    grasp = dict(points=np.array([[0.02, 0.0, 0.0], [-0.02, 0.0, 0.0]]),
                 normals=np.array([[-1.0, 0.0, 0.0], [1.0, 0.0, 0.0]]), e_n=np.array([e_n, e_n]),
                 center=np.zeros(3))
    return grasp, np.array([[0.0, 0.0, 1.0], [0.0, 0.0, 1.0]])


@pytest.mark.parametrize("e_n", [0.005, 0.0])
@pytest.mark.parametrize("off_vertex", [False, True])
def test_opposed_pads_press_w_over_2_mu_r(e_n, off_vertex):
    # Each pad carries W/2 against gravity (the normals cancel, the moments cancel only for
    # equal shares). Along t1 the polyhedron reaches the exact circle (r = 1); half-way
    # between two of the 8 meridians its equator is the chord at r = cos(pi/8).
    grasp, t1 = opposed_pads(e_n)
    W, a = 2.0, np.pi / 8 if off_vertex else 0.0
    g = np.array([0.0, np.sin(a), -np.cos(a)])
    r = np.cos(np.pi / 8) if off_vertex else 1.0
    h = hold(g, W, grasp, t1)
    assert h.f_n == pytest.approx([W / (2 * MU * r)] * 2, rel=1e-7)
    assert h.f_t == pytest.approx(np.array([-W * g / 2] * 2), abs=1e-7 * W)
    assert h.tau == pytest.approx([0.0, 0.0], abs=1e-7 * W * 0.02)
    assert h.objective == pytest.approx(2 * (W / (2 * MU * r)) ** 2, rel=1e-7)
    assert h.gap == pytest.approx(1 - friction_facets(8, e_n > 0)[1].min(), abs=1e-15)


@pytest.mark.parametrize("gws, needed", [("linf", 1.0 / (2 * MU)), ("l1", 1.0 / MU)])
def test_opposed_pads_fail_just_below_the_force_they_need(gws, needed):
    # both pads press W/(2 mu): f_max is that per pad (linf) or twice it in total (l1)
    grasp, t1 = opposed_pads(0.005)
    W = 2.0
    g = np.array([0.0, 0.0, -1.0])
    assert hold(g, W, grasp, t1, f_max=1.01 * needed * W, gws=gws).f_n == pytest.approx([W / (2 * MU)] * 2, rel=1e-7)
    assert hold(g, W, grasp, t1, f_max=0.99 * needed * W, gws=gws) is None


# ------------------------------------------------------------------------ random grasps


@pytest.mark.parametrize("gws", ["linf", "l1"])
def test_forces_balance_the_weight_inside_the_exact_sets(gws):
    for grasp, g in grasps(7, 12):
        W = 0.4 * exact_max_weight(g, grasp, gws=gws)
        h = hold(g, W, grasp, gws=gws)
        assert h is not None
        p, n, e = grasp["points"], grasp["normals"], grasp["e_n"]
        f = h.f_n[:, None] * n + h.f_t
        r = p - grasp["center"]
        size = max(np.linalg.norm(r, axis=1).max(), e.max())
        assert np.linalg.norm(f.sum(0) + W * g) <= 1e-6 * W
        assert np.linalg.norm((np.cross(r, f) + h.tau[:, None] * n).sum(0)) <= 1e-6 * W * size
        assert np.allclose((h.f_t * n).sum(1), 0.0, atol=1e-12 * W)
        assert np.all(h.tau[e == 0] == 0.0)
        spent = np.sqrt((h.f_t ** 2).sum(1) + np.divide(h.tau, e, out=np.zeros_like(e), where=e > 0) ** 2)
        assert np.all(spent <= MU * h.f_n * (1 + 1e-9))
        assert np.all(h.f_n >= 0.0)
        if gws == "linf":
            assert np.all(h.f_n <= F_MAX * (1 + 1e-9))
        else:
            assert h.f_n.sum() <= F_MAX * (1 + 1e-9)
        assert h.residual <= 1e-6


@pytest.mark.parametrize("gws", ["linf", "l1"])
def test_objective_matches_slsqp_over_the_polyhedra_vertices(gws):
    for grasp, g in grasps(11, 10):
        t1 = frames.default_t1(grasp["normals"])
        W = 0.5 * polytope_max_weight(g, grasp, t1, 8, gws)
        h = hold(g, W, grasp, gws=gws)
        assert h.objective == pytest.approx(slsqp_objective(g, W, grasp, t1, 8, gws), rel=1e-5)


# A bleach-bottle grasp of two 20 x 30 mm pads (centres of pressure, e_n and centre of mass
# from the scan) holding its 0.5 kg against gravity along -z: the grasp on which the first
# solver tried here (OSQP) stopped at its iteration cap for 12 meridians or more.
BOTTLE = dict(points=np.array([[-0.0184277, -0.01721097, 0.09005305], [-0.02117557, 0.04038476, 0.08998075]]),
              normals=np.array([[0.0, 1.0, 0.0], [0.0, -1.0, 0.0]]), e_n=np.array([0.00567238, 0.00489625]),
              center=np.array([-0.01713895, 0.01157437, 0.09969796]))


@pytest.mark.parametrize("edges", [8, 16, 32])
def test_a_real_bottle_grasp_holds_its_weight(edges):
    t1 = np.array([[1.0, 0.0, 0.0], [1.0, 0.0, 0.0]])
    g, W = np.array([0.0, 0.0, -1.0]), 0.5 * 9.81
    h = holding_forces(g, W, BOTTLE["points"], BOTTLE["normals"], t1, BOTTLE["e_n"], mu=0.8, f_max=15.0,
                       center=BOTTLE["center"], edges=edges)
    assert h is not None and h.residual <= 1e-9
    assert h.objective == pytest.approx(slsqp_objective(g, W, BOTTLE, t1, edges, mu=0.8, f_max=15.0), rel=1e-5)
    # friction carries the weight: the tangential forces sum to W up the z axis
    assert np.sum(h.f_t, axis=0) == pytest.approx([0.0, 0.0, W], abs=1e-6 * W)


@pytest.mark.parametrize("edges", [16, 32])
def test_random_grasps_near_their_polyhedral_limit(edges):
    for grasp, g in grasps(21, 12):
        t1 = frames.default_t1(grasp["normals"])
        top = polytope_max_weight(g, grasp, t1, edges)
        if top <= 0.0:
            continue
        h = hold(g, 0.98 * top, grasp, t1, edges=edges)
        assert h is not None and h.residual <= 1e-6


@pytest.mark.parametrize("gws", ["linf", "l1"])
def test_weight_above_max_weight_is_not_held(gws):
    for grasp, g in grasps(3, 8):
        top = exact_max_weight(g, grasp, gws=gws)
        assert hold(g, 1.001 * top, grasp, gws=gws) is None
        assert hold(g, 0.3 * top, grasp, gws=gws) is not None


def test_largest_weight_held_is_the_polyhedral_one():
    for grasp, g in grasps(5, 6):
        t1 = frames.default_t1(grasp["normals"])
        top = polytope_max_weight(g, grasp, t1, 8)
        assert hold(g, 0.98 * top, grasp, t1) is not None
        assert hold(g, 1.02 * top, grasp, t1) is None


def test_largest_weight_tends_to_max_weight_from_below():
    # the polyhedron lies between the exact sets of (1 - gap) mu and mu, so its largest
    # weight lies between their max_weight; nested (edges doubling) it grows
    for grasp, g in grasps(9, 6):
        t1 = frames.default_t1(grasp["normals"])
        exact = exact_max_weight(g, grasp)
        tops = []
        for edges in (4, 8, 16, 32):
            gap = 1.0 - friction_facets(edges, True)[1].min()
            top = polytope_max_weight(g, grasp, t1, edges)
            assert exact_max_weight(g, grasp, mu=(1 - gap) * MU) * (1 - 1e-7) <= top <= exact * (1 + 1e-7)
            tops.append(top)
        assert np.all(np.diff(tops) >= -1e-9 * exact)
        assert tops[-1] >= (1 - 0.02) * exact


# ------------------------------------------------------------------------ input


def test_no_fingers_hold_nothing():
    assert holding_forces([0, 0, -1], 1.0, np.zeros((0, 3)), np.zeros((0, 3)), None, np.zeros(0),
                          mu=MU, f_max=F_MAX, center=np.zeros(3)) is None


@pytest.mark.parametrize("kw, match", [(dict(gws="l2"), "gws"), (dict(edges=2), "edges"),
                                       (dict(direction=[0, 0, -2]), "unit direction"),
                                       (dict(weight=0.0), "weight"),
                                       (dict(t1=[[-1.0, 0, 0], [0, 0, 1.0]]), "t1 not parallel")])
def test_bad_input_is_rejected(kw, match):
    grasp, t1 = opposed_pads(0.005)
    args = dict(direction=[0, 0, -1.0], weight=1.0, t1=t1)
    args.update(kw)
    with pytest.raises(ValueError, match=match):
        holding_forces(args.pop("direction"), args.pop("weight"), grasp["points"], grasp["normals"], args.pop("t1"),
                       grasp["e_n"], mu=MU, f_max=F_MAX, center=grasp["center"], **args)


# ------------------------------------------------------------------------ in the records


def test_records_carry_forces_that_hold_the_weight(tmp_path):
    from softgrasp_cli import score

    mesh = Path(__file__).resolve().parents[1] / "meshes" / "objects" / "ycb_021_bleach_cleanser.ply"
    contacts = [{"point": [-0.017, -0.1, 0.1], "normal": [0, 1, 0], "pad": {"rectangle": [0.02, 0.03]}},
                {"point": [-0.017, 0.1, 0.1], "normal": [0, -1, 0], "pad": {"rectangle": [0.02, 0.03]}}]
    com = [-0.017, 0.0116, 0.0997]
    doc = {"version": 1, "object": {"mesh": str(mesh), "mass": 0.5, "center_of_mass": com},
           "candidates": [{"id": "down", "contacts": contacts, "gravity_direction": [0, 0, -1]},
                          {"id": "none", "contacts": contacts}]}
    path = tmp_path / "c.yaml"
    path.write_text(json.dumps(doc))
    down, none = score([path])
    mg = 0.5 * 9.81
    f = [np.array(c["normal"], float) * k.hold_f_n + np.array(k.hold_f_t) for c, k in zip(contacts, down.fingers)]
    tau = [np.array(c["normal"], float) * k.hold_tau for c, k in zip(contacts, down.fingers)]
    assert np.sum(f, axis=0) == pytest.approx([0.0, 0.0, mg], abs=1e-6 * mg)
    moment = sum(np.cross(np.array(k.cop) - com, fi) + ti for k, fi, ti in zip(down.fingers, f, tau))
    assert np.abs(moment).max() <= 1e-6 * mg * 0.05
    for k, fi in zip(down.fingers, f):  # inside the exact ellipsoid and f_max
        ft = np.linalg.norm(np.array(k.hold_f_t))
        assert ft ** 2 + (k.hold_tau / k.e_n) ** 2 <= (0.8 * k.hold_f_n) ** 2 * (1 + 1e-9)
        assert 0.0 <= k.hold_f_n <= 15.0
    assert down.holding_gap == pytest.approx(1 - friction_facets(16, True)[1].min(), abs=1e-15)
    assert none.holding_gap is None and all(k.hold_f_n is None for k in none.fingers)
    # heavier than the grasp holds along -z: a weight, but no forces
    heavy, = [r for r in score([path], overrides=[f"object.mass={1.2 * down.max_weight / 9.81}"]) if r.id == "down"]
    assert heavy.max_weight == pytest.approx(down.max_weight, rel=1e-12) and heavy.max_weight < heavy.mg
    assert heavy.holding_gap is None and all(k.hold_f_n is None for k in heavy.fingers)
