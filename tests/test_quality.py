"""Tests of softgrasp_cli.quality against closed forms, a brute-force LP and invariances.

Every expected value comes from somewhere else than the code under test: closed forms
derived in the comments below, or linear programs (``scipy.optimize.linprog``) over sampled
ellipsoid points and over the primitive wrenches of Ferrari and Canny, written here from the
definitions of docs/quality.md.
"""

import numpy as np
import pytest
from scipy.optimize import linprog

from softgrasp_cli.quality import Quality, ferrari_canny, grasp_quality, linearised_quality, max_weight
from softgrasp_cli.quality.general import search
from softgrasp_cli.reasons import Reason

MU, FMAX = 0.8, 15.0
REL = 1e-6  # the accuracy asked of q
ORIGIN = np.zeros(3)


def opposed(a=0.03, b=0.0, e=(0.01, 0.01)):
    """Two pads on the line y = b, z = 0 at x = -a (pressing +x) and x = +a (pressing -x)."""
    points = np.array([[-a, b, 0.0], [a, b, 0.0]])
    normals = np.array([[1.0, 0.0, 0.0], [-1.0, 0.0, 0.0]])
    return points, normals, np.array(e, dtype=float)


def rel_err(x, y):
    return abs(x - y) / abs(y)


# ----------------------------------------------------------------------------- closed forms
#
# Two opposed pads at x = -a (n1 = +x) and x = +a (n2 = -x), forces f_i = (+-f_ni, t_i) with
# t_i in the yz-plane, torsions tau_i about n_i. About a centre c = (delta, 0, 0) on the axis
# the moments are r_i x f_i = r_i x t_i with r_1 = -(a + delta) x, r_2 = (a - delta) x, and
# the torsions add (tau_1 - tau_2) x. Zero moment: (a - delta) t_2 = (a + delta) t_1 and
# tau_1 = tau_2 (torsion only uses up friction, so tau = 0 is best). With the net force
# (F_x, T), T = t_1 + t_2: t_1 = T (a - delta) / 2a, t_2 = T (a + delta) / 2a. For F_x >= 0
# the best is f_1n = f_max, and f_2n = f_max - F_x must carry |t_2| <= mu f_2n; finger 1
# (|t_1| <= mu f_max) never binds first. So W_int is a body of revolution about x whose
# profile edge nearest 0 is the line F_x + k |T| = f_max, k = (a + |delta|) / (2 a mu):
#     linf: Q = f_max / sqrt(1 + k^2)                  (delta = 0: mu f_max / sqrt(mu^2 + 1/4))
# L1 (f_1n + f_2n <= f_max): F_x <= f_max - 2 k |T| on the same side, so
#     l1:   Q = f_max / sqrt(1 + 4 k^2) = mu a f_max / sqrt(mu^2 a^2 + (a + |delta|)^2)
#                                                      (delta = 0: mu f_max / sqrt(1 + mu^2))
# e_n plays no part. The minimisers form circles about the axis.


@pytest.mark.parametrize("e", [(0.01, 0.01), (1e-4, 0.02)])
def test_symmetric_pads_linf(e):
    p, n, e = opposed(e=e)
    q = grasp_quality(p, n, e, mu=MU, f_max=FMAX, center=ORIGIN)
    expected = MU * FMAX / np.sqrt(MU**2 + 0.25)
    assert expected == pytest.approx(12.72, abs=5e-3)
    assert rel_err(q.q, expected) < REL
    assert q.q_lower <= q.q <= q.q_upper


def test_symmetric_pads_l1():
    p, n, e = opposed()
    q = grasp_quality(p, n, e, mu=MU, f_max=FMAX, center=ORIGIN, gws="l1")
    assert rel_err(q.q, MU * FMAX / np.sqrt(1 + MU**2)) < REL


@pytest.mark.parametrize("delta", [0.005, -0.012, 0.02])
def test_pads_offset_along_the_axis(delta):
    a = 0.03
    p, n, e = opposed(a=a, e=(0.004, 0.009))
    c = np.array([delta, 0.0, 0.0])
    k = (a + abs(delta)) / (2 * a * MU)
    q = grasp_quality(p, n, e, mu=MU, f_max=FMAX, center=c)
    assert rel_err(q.q, FMAX / np.sqrt(1 + k**2)) < REL
    q1 = grasp_quality(p, n, e, mu=MU, f_max=FMAX, center=c, gws="l1")
    assert rel_err(q1.q, MU * a * FMAX / np.sqrt(MU**2 * a**2 + (a + abs(delta)) ** 2)) < REL


# Pads at (-a, b, 0) and (a, b, 0), centre of mass at 0: the grasp line is offset by b
# perpendicular to it. Moments (x, y, z components):
#     x: b (t_1z + t_2z) + tau_1 - tau_2 = 0,   y: t_1z = t_2z,   z: a (t_2y - t_1y) = b F_x.
# So t_iz = F_z / 2, tau_1 - tau_2 = -b F_z, and t_1y = F_y/2 - beta F_x, t_2y = F_y/2 +
# beta F_x with beta = b / 2a.
# (1) Gravity along z (F_x = F_y = 0): both fingers at f_max, |tau_i| >= b F_z / 2 with
#     equality at tau_1 = -tau_2, so F_z^2 / 4 + b^2 F_z^2 / (4 e^2) <= mu^2 f_max^2:
#     max weight (linf) = 2 mu f_max e / sqrt(e^2 + b^2); L1 (each finger f_max / 2): half.
# (2) In the plane F_z = 0 (the set is symmetric in z, so the support there is that of the
#     section): with F_x >= 0, f_1n = f_max, f_2n = f_max - F_x, finger 2 needs
#     F_y / 2 + (beta + mu) F_x <= mu f_max: a line at distance r = mu f_max /
#     sqrt(1/4 + (mu + beta)^2) from 0, which bounds Q from above (the section of a ball is
#     a disc). With tau_1 = -tau_2 = -b F_z / 2 the force set of finger 2 is the cone
#     mu (f_max - F_x) >= |(F_y/2 + beta F_x, k F_z)|, k^2 = (1 + b^2/e^2) / 4; its nearest
#     supporting plane, max over c = cos(phi) in [-1, 1] of
#     (mu + beta c)^2 + c^2 / 4 + k^2 (1 - c^2), is the in-plane one (c = 1) exactly when
#     mu beta + beta^2 >= b^2 / (4 e^2), i.e. e >= e* = a sqrt(b / (b + 2 mu a)); finger 1's
#     cylinder is then farther too. So for e >= e*, Q = r: torsion does not matter yet.


@pytest.mark.parametrize("b", [0.005, 0.02, 0.06])
def test_pads_offset_across_the_axis(b):
    a = 0.03
    e_star = a * np.sqrt(b / (b + 2 * MU * a))
    r = MU * FMAX / np.sqrt(0.25 + (MU + b / (2 * a)) ** 2)
    for factor in (1.0, 2.0):
        p, n, e = opposed(a=a, b=b, e=(factor * e_star, factor * e_star))
        q = grasp_quality(p, n, e, mu=MU, f_max=FMAX, center=ORIGIN)
        assert rel_err(q.q, r) < REL
    # below e* torsion starts to matter: Q drops below r (and below the weight along z)
    p, n, e = opposed(a=a, b=b, e=(0.3 * e_star, 0.3 * e_star))
    q = grasp_quality(p, n, e, mu=MU, f_max=FMAX, center=ORIGIN)
    along_z = 2 * MU * FMAX * e[0] / np.hypot(e[0], b)
    assert q.q < r * (1 - 1e-3)
    assert q.q <= along_z * (1 + REL)


@pytest.mark.parametrize("b, e0", [(0.02, 0.004), (0.05, 0.02), (0.01, 0.05)])
def test_max_weight_needs_torsion(b, e0):
    p, n, e = opposed(a=0.025, b=b, e=(e0, e0))
    for d in ([0.0, 0.0, -1.0], [0.0, 0.0, 1.0]):
        w = max_weight(np.array(d), p, n, e, mu=MU, f_max=FMAX, center=ORIGIN)
        assert rel_err(w, 2 * MU * FMAX * e0 / np.hypot(e0, b)) < REL
        w1 = max_weight(np.array(d), p, n, e, mu=MU, f_max=FMAX, center=ORIGIN, gws="l1")
        assert rel_err(w1, MU * FMAX * e0 / np.hypot(e0, b)) < REL


def test_fig10_bar_grasped_away_from_its_centre():
    # The paper's Fig. 10: a uniform bar (centre of mass at its middle), e_n fixed at 0.1 m,
    # two opposed pads across its thickness 2a at distance d along it from the centre: the
    # offset-across-the-axis case above with b = d (and e = 0.1 >= e* for every d).
    a, mg = 0.02, 4.9
    ds = np.linspace(0.0, 0.25, 11)
    qs = []
    for d in ds:
        p, n, e = opposed(a=a, b=d, e=(0.1, 0.1))
        qs.append(grasp_quality(p, n, e, mu=MU, f_max=FMAX, center=ORIGIN).q)
        assert rel_err(qs[-1], MU * FMAX / np.sqrt(0.25 + (MU + d / (2 * a)) ** 2)) < REL
    qs = np.array(qs)
    assert np.all(np.diff(qs) < 0)
    assert qs[0] > mg > qs[-1]


# ------------------------------------------------------------------------------ brute force
#
# The polyhedral inner approximation: each finger's set replaced by the hull of 0 and f_max
# times generators on its ellipsoid (Fibonacci points of the sphere |(f_t, tau/e)| = mu, or
# of the circle for e = 0); its support in a direction u is a linear program. Being inner,
# it is never above the exact support; with N points per finger it is within the sampling
# error (the hull of a Fibonacci set of N >= 200 points contains the ball of radius
# cos(0.17) > 0.985 of the sphere's, so every finger's generators scaled by 1/0.985 in their
# friction part cover the exact set).


def fibonacci(n):
    i = np.arange(n) + 0.5
    z = 1 - 2 * i / n
    phi = i * np.pi * (3 - np.sqrt(5))
    r = np.sqrt(1 - z * z)
    return np.stack([r * np.cos(phi), r * np.sin(phi), z], axis=1)


def brute_generators(points, normals, e_n, center, n_samples):
    forces, moments, owner = [], [], []
    for i, (p, nrm, e) in enumerate(zip(points, normals, e_n)):
        a = np.eye(3)[np.argmin(np.abs(nrm))]
        t1 = a - (a @ nrm) * nrm
        t1 /= np.linalg.norm(t1)
        t2 = np.cross(nrm, t1)
        if e > 0:
            s = fibonacci(n_samples)
        else:
            th = 2 * np.pi * np.arange(n_samples) / n_samples
            s = np.stack([np.cos(th), np.sin(th), 0 * th], axis=1)
        f = FMAX * (nrm + MU * (s[:, :1] * t1 + s[:, 1:2] * t2))
        tau = FMAX * MU * e * s[:, 2]
        forces.append(f)
        moments.append(np.cross(p - center, f) + tau[:, None] * nrm)
        owner += [i] * len(f)
    return np.concatenate(forces), np.concatenate(moments), np.array(owner)


def brute_support(gen, m, u, l1):
    forces, moments, owner = gen
    k = len(forces)
    if l1:
        a_ub, b_ub = np.ones((1, k)), [1.0]
    else:
        a_ub = np.zeros((m, k))
        a_ub[owner, np.arange(k)] = 1.0
        b_ub = np.ones(m)
    r = linprog(-(forces @ u), A_ub=a_ub, b_ub=b_ub, A_eq=moments.T, b_eq=np.zeros(3), bounds=(0, None), method="highs")
    assert r.status == 0
    return -r.fun


def random_grasp(rng, m):
    """m pads around an object of a few cm, pressing roughly towards its middle."""
    while True:
        if m == 2:
            d = rng.normal(size=3)
            d /= np.linalg.norm(d)
            p = np.stack([d, -d]) * rng.uniform(0.02, 0.05, size=(2, 1)) + rng.normal(scale=0.01, size=(2, 3))
        else:
            p = rng.normal(size=(m, 3))
            p *= rng.uniform(0.02, 0.05, size=(m, 1)) / np.linalg.norm(p, axis=1, keepdims=True)
        n = -p / np.linalg.norm(p, axis=1, keepdims=True) + 0.15 * rng.normal(size=(m, 3))
        n /= np.linalg.norm(n, axis=1, keepdims=True)
        e = rng.uniform(0.002, 0.015, size=m)
        c = rng.normal(scale=0.005, size=3)
        if grasp_quality(p, n, e, mu=MU, f_max=FMAX, center=c, tol=1.0).q > 0.5:
            return p, n, e, c


@pytest.mark.parametrize("m, seed", [(2, 1), (2, 2), (3, 3), (4, 4)])
@pytest.mark.parametrize("gws", ["linf", "l1"])
def test_brute_force_lp(m, seed, gws):
    rng = np.random.default_rng(seed)
    p, n, e, c = random_grasp(rng, m)
    q = grasp_quality(p, n, e, mu=MU, f_max=FMAX, center=c, gws=gws)
    assert q.q_lower <= q.q <= q.q_upper
    gen = brute_generators(p, n, e, c, 240)
    slack = 0.03
    # along the worst direction the inner LP's radial value is below the proven upper bound
    # (at most the support value there, and the radial value for two fingers), and close
    # (the radial value of the sampled set converges more slowly: more samples)
    u_star = -q.worst_gravity
    r_star = brute_radial(brute_generators(p, n, e, c, 960), m, u_star, gws == "l1")
    assert r_star <= q.q_upper * (1 + 1e-9)
    assert r_star >= q.q * (1 - slack)
    # no sampled direction has a support clearly below q (q is the global minimum)
    dirs = fibonacci(150)
    h = np.array([brute_support(gen, m, d, gws == "l1") for d in dirs])
    assert h.min() >= q.q * (1 - slack)


def brute_radial(gen, m, a, l1):
    """max t with t a in the polyhedral inner W_int (a linear program)."""
    forces, moments, owner = gen
    k = len(forces)
    a_eq = np.zeros((6, k + 1))
    a_eq[:3, :k], a_eq[:3, k], a_eq[3:, :k] = forces.T, -a, moments.T
    a_ub = np.zeros((1 if l1 else m, k + 1))
    if l1:
        a_ub[0, :k] = 1.0
    else:
        a_ub[owner, np.arange(k)] = 1.0
    c = np.zeros(k + 1)
    c[k] = -1.0
    r = linprog(c, A_ub=a_ub, b_ub=np.ones(len(a_ub)), A_eq=a_eq, b_eq=np.zeros(6), bounds=(0, None), method="highs")
    assert r.status == 0
    return r.x[k]


@pytest.mark.parametrize("gws", ["linf", "l1"])
def test_max_weight_against_lp_as_samples_grow(gws):
    rng = np.random.default_rng(7)
    p, n, e, c = random_grasp(rng, 3)
    for d in fibonacci(5):
        w = max_weight(d, p, n, e, mu=MU, f_max=FMAX, center=c, gws=gws)
        lp = [brute_radial(brute_generators(p, n, e, c, k), 3, -d, gws == "l1") for k in (30, 120, 480)]
        assert all(v <= w * (1 + 1e-9) for v in lp)  # inner approximations
        assert lp[2] >= lp[0] - 1e-9 * w and lp[2] >= w * (1 - 0.01)


# ------------------------------------------------------------------------------- invariance


def random_rotation(rng):
    qv = rng.normal(size=4)
    w, x, y, z = qv / np.linalg.norm(qv)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


@pytest.mark.parametrize("gws", ["linf", "l1"])
def test_rigid_motion_and_permutation(gws):
    rng = np.random.default_rng(11)
    p, n, e, c = random_grasp(rng, 3)
    base = grasp_quality(p, n, e, mu=MU, f_max=FMAX, center=c, gws=gws)
    R, t = random_rotation(rng), rng.normal(scale=0.1, size=3)
    moved = grasp_quality(p @ R.T + t, n @ R.T, e, mu=MU, f_max=FMAX, center=R @ c + t, gws=gws)
    assert rel_err(moved.q, base.q) < REL
    perm = [2, 0, 1]
    permuted = grasp_quality(p[perm], n[perm], e[perm], mu=MU, f_max=FMAX, center=c, gws=gws)
    assert rel_err(permuted.q, base.q) < REL
    if base.reason is None:  # an isolated minimiser: the worst direction moves along
        assert np.linalg.norm(moved.worst_gravity - R @ base.worst_gravity) < 1e-4


def test_scaling_and_monotonicity():
    rng = np.random.default_rng(12)
    p, n, e, c = random_grasp(rng, 2)
    q = grasp_quality(p, n, e, mu=MU, f_max=FMAX, center=c).q
    assert rel_err(grasp_quality(p, n, e, mu=MU, f_max=3.5 * FMAX, center=c).q, 3.5 * q) < REL
    assert grasp_quality(p, n, 2 * e, mu=MU, f_max=FMAX, center=c).q >= q * (1 - REL)
    assert grasp_quality(p, n, e * [1.0, 3.0], mu=MU, f_max=FMAX, center=c).q >= q * (1 - REL)
    assert grasp_quality(p, n, e, mu=1.2 * MU, f_max=FMAX, center=c).q >= q * (1 - REL)


def test_deterministic():
    rng = np.random.default_rng(13)
    p, n, e, c = random_grasp(rng, 3)
    a = grasp_quality(p, n, e, mu=MU, f_max=FMAX, center=c)
    b = grasp_quality(p, n, e, mu=MU, f_max=FMAX, center=c)
    assert (a.q, a.q_lower, a.q_upper, a.reason) == (b.q, b.q_lower, b.q_upper, b.reason)
    assert np.array_equal(a.worst_gravity, b.worst_gravity)


def test_result_record():
    p, n, e = opposed(b=0.01)
    q = grasp_quality(p, n, e, mu=MU, f_max=FMAX, center=ORIGIN)
    assert isinstance(q, Quality)
    assert q.worst_gravity.shape == (3,)
    assert np.linalg.norm(q.worst_gravity) == pytest.approx(1.0, abs=1e-12)
    assert q.reason is None
    assert q.q_upper - q.q_lower <= 1e-6 * q.q
    with pytest.raises(AttributeError):
        q.q = 1.0


@pytest.mark.parametrize("gws", ["linf", "l1"])
def test_circle_of_minimisers_closes_its_bracket(gws):
    # a body of revolution about the grasp axis: the minimisers form a circle of directions
    # at the angle of the profile edge's normal (1, k) from the axis (closed forms above:
    # k = 1 / (2 mu) for linf, 1 / mu for l1); solved on the meridian, the bracket closes
    p, n, e = opposed()
    q = grasp_quality(p, n, e, mu=MU, f_max=FMAX, center=ORIGIN, gws=gws)
    k = 1 / (2 * MU) if gws == "linf" else 1 / MU
    assert q.reason is None
    assert q.q_upper - q.q_lower <= REL * q.q
    assert rel_err(q.q, FMAX / np.sqrt(1 + k * k)) < REL
    assert abs(q.worst_gravity[0]) == pytest.approx(1 / np.sqrt(1 + k * k), abs=1e-3)


# ------------------------------------------------------------------------------- degenerate


def test_degenerate_grasps_give_zero_with_a_reason():
    p, n, e = opposed()
    cases = {
        "one finger": (p[:1], n[:1], e[:1], Reason.TOO_FEW_FINGERS),
        # two point contacts: free to spin about their axis
        "line": (p, n, np.zeros(2), Reason.COLLINEAR_POINT_CONTACTS),
        "no fingers": (np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0), Reason.TOO_FEW_FINGERS),
    }
    three = np.array([[-0.03, 0, 0], [0.0, 0, 0], [0.03, 0, 0]])
    cases["line 3"] = (three, np.array([[1.0, 0, 0], [0, 1.0, 0], [-1.0, 0, 0]]), np.zeros(3),
                       Reason.COLLINEAR_POINT_CONTACTS)
    # both pads press the same way: nothing holds the object against +x
    cases["closure"] = (p, np.array([[1.0, 0, 0], [1.0, 0, 0]]), e, Reason.NO_ZERO_MOMENT_RESISTANCE)
    for key, (pp, nn, ee, code) in cases.items():
        for gws in ("linf", "l1"):
            q = grasp_quality(pp, nn, ee, mu=MU, f_max=FMAX, center=ORIGIN, gws=gws)
            assert q.q == 0.0 and q.q_lower == 0.0 and q.q_upper == 0.0, key
            assert q.reason and "," not in q.reason, key
            assert q.reason_code == code, key
            assert np.all(np.isfinite(q.worst_gravity)), key
            assert np.linalg.norm(q.worst_gravity) == pytest.approx(1.0), key
    assert "one finger" in grasp_quality(p[:1], n[:1], e[:1], mu=MU, f_max=FMAX, center=ORIGIN).reason
    assert "line" in grasp_quality(p, n, np.zeros(2), mu=MU, f_max=FMAX, center=ORIGIN).reason
    closure = grasp_quality(p, cases["closure"][1], e, mu=MU, f_max=FMAX, center=ORIGIN)
    assert closure.worst_gravity @ [1.0, 0, 0] > 0.5  # gravity along +x cannot be held
    assert max_weight(np.array([0, 0, -1.0]), p[:1], n[:1], e[:1], mu=MU, f_max=FMAX, center=ORIGIN) == 0.0


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(points=np.zeros((2, 2))), "points"),
        (dict(normals=np.array([[1.0, 0, 0]])), "normals"),
        (dict(normals=np.array([[1.1, 0, 0], [-1.0, 0, 0]])), "unit normals"),
        (dict(e_n=np.array([0.01, np.nan])), "finite e_n"),
        (dict(e_n=np.array([0.01, -0.01])), "e_n >= 0"),
        (dict(mu=0.0), "mu > 0"),
        (dict(f_max=-1.0), "f_max > 0"),
        (dict(center=np.zeros(2)), "center"),
        (dict(gws="l2"), "gws"),
    ],
)
def test_invalid_input_is_rejected(kwargs, match):
    p, n, e = opposed()
    args = dict(points=p, normals=n, e_n=e, mu=MU, f_max=FMAX, center=ORIGIN, gws="linf")
    args.update(kwargs)
    with pytest.raises(ValueError, match=match):
        grasp_quality(args.pop("points"), args.pop("normals"), args.pop("e_n"), **args)


# ------------------------------------------------------------------------ the other measures


def test_max_weight_is_consistent_with_q():
    rng = np.random.default_rng(21)
    p, n, e, c = random_grasp(rng, 2)
    q = grasp_quality(p, n, e, mu=MU, f_max=FMAX, center=c)
    at_worst = max_weight(q.worst_gravity, p, n, e, mu=MU, f_max=FMAX, center=c)
    assert rel_err(at_worst, q.q) < REL
    weights = [max_weight(d, p, n, e, mu=MU, f_max=FMAX, center=c) for d in fibonacci(60)]
    assert min(weights) >= q.q * (1 - REL)


def fc_primitives(points, normals, t1, e_n, center, rho, edges, soft_samples):
    """Per finger, the primitive wrenches of Ferrari and Canny (unit normal force): cone
    edges for point contacts, Fibonacci points of the ellipsoid for soft ones."""
    out = []
    for p, nrm, t, e in zip(points, normals, t1, e_n):
        t = t - (t @ nrm) * nrm
        t /= np.linalg.norm(t)
        if e > 0:
            s = fibonacci(soft_samples)
        else:
            th = 2 * np.pi * np.arange(edges) / edges
            s = np.stack([np.cos(th), np.sin(th), 0 * th], axis=1)
        f = nrm + MU * (s[:, :1] * t + s[:, 1:2] * np.cross(nrm, t))
        torque = np.cross(p - center, f) + (MU * e * s[:, 2])[:, None] * nrm
        out.append(np.concatenate([f, torque / rho], axis=1))
    return out


def fc_radial(sets, u, l1):
    """max{t : t u in P} by a linear program, P the hull of all primitives (l1) or the sum
    of the per-finger hulls of 0 and the primitives (linf); and the normal of the supporting
    hyperplane there (the equality rows' duals), scaled to y . (t u) = 1."""
    k = sum(len(s) for s in sets)
    W = np.concatenate(sets)
    a_eq = np.zeros((6, k + 1))
    a_eq[:, :k], a_eq[:, k] = W.T, -u
    owner = np.repeat(np.arange(len(sets)), [len(s) for s in sets])
    a_cap = np.zeros((1 if l1 else len(sets), k + 1))
    a_cap[0 if l1 else owner, np.arange(k)] = 1.0
    cost = np.zeros(k + 1)
    cost[k] = -1.0
    if l1:  # the hull of the primitives: weights summing to 1
        r = linprog(cost, A_eq=np.concatenate([a_eq, a_cap]), b_eq=np.r_[np.zeros(6), 1.0], bounds=(0, None), method="highs")
    else:
        r = linprog(cost, A_ub=a_cap, b_ub=np.ones(len(a_cap)), A_eq=a_eq, b_eq=np.zeros(6), bounds=(0, None), method="highs")
    assert r.status == 0
    t, y = r.x[k], r.eqlin.marginals[:6]
    return t, y / (y @ (t * u))


def fc_epsilon(sets, l1, rng):
    """The distance from 0 to the boundary of P: the least radial value. From each start,
    the ray is turned to the normal of the hyperplane supporting P where it leaves it, until
    it stays (a facet met at the foot of its normal: a local minimum of the distance); the
    least over many starts."""
    starts = np.concatenate([np.eye(6), -np.eye(6), rng.normal(size=(24, 6))])
    best = np.inf
    for u in starts / np.linalg.norm(starts, axis=1, keepdims=True):
        for _ in range(30):
            t, y = fc_radial(sets, u, l1)
            best = min(best, t)
            turned = y / np.linalg.norm(y)
            if np.linalg.norm(turned - u) < 1e-12:
                break
            u = turned
    return best


@pytest.mark.parametrize("m, seed, gws", [(2, 61, "l1"), (3, 62, "l1"), (4, 63, "l1"), (2, 64, "linf")])
def test_ferrari_canny_against_lp(m, seed, gws):
    rng = np.random.default_rng(seed)
    p, n, e, c = random_grasp(rng, m)
    t1 = np.tile([0.3, 0.5, 0.7], (m, 1))
    rho = 0.04
    eps = ferrari_canny(p, n, t1, e, mu=MU, center=c, torque_length=rho, edges=8, soft_samples=12, gws=gws)
    sets = fc_primitives(p, n, t1, e, c, rho, 8, 12)
    assert eps > 0.0
    assert eps == pytest.approx(fc_epsilon(sets, gws == "l1", rng), rel=1e-9)
    # no direction leaves P closer than epsilon
    for u in rng.normal(size=(20, 6)):
        assert fc_radial(sets, u / np.linalg.norm(u), gws == "l1")[0] >= eps * (1 - 1e-9)


def test_ferrari_canny():
    p, n, e = opposed()
    t1 = np.array([[0.0, 1.0, 0.0], [0.0, 1.0, 0.0]])
    kw = dict(mu=MU, center=ORIGIN, torque_length=0.03)
    assert ferrari_canny(p, n, t1, np.zeros(2), **kw) == 0.0  # two point contacts
    soft = ferrari_canny(p, n, t1, e, **kw)
    assert soft > 0.0
    assert ferrari_canny(p, n, t1, e, gws="linf", **kw) >= soft  # the sum holds the union
    three = np.array([[-0.03, 0, 0], [0.03, 0.02, 0], [0.03, -0.02, 0]])
    n3 = np.array([[1.0, 0, 0], [-1.0, 0, 0], [-1.0, 0, 0]])
    with pytest.raises(ValueError, match="5000"):
        ferrari_canny(three, n3, np.tile([0.0, 1.0, 0.0], (3, 1)), np.full(3, 0.01), gws="linf", **kw)


def test_linearised_quality_from_below():
    rng = np.random.default_rng(31)
    p, n, e, c = random_grasp(rng, 2)
    t1 = np.tile([0.0, 0.0, 1.0], (2, 1)) + 0.1 * rng.normal(size=(2, 3))
    q = grasp_quality(p, n, e, mu=MU, f_max=FMAX, center=c).q
    lin = [linearised_quality(p, n, t1, e, mu=MU, f_max=FMAX, center=c, edges=k) for k in (4, 8, 16, 32)]
    assert all(v <= q * (1 + 1e-9) for v in lin)
    assert lin[-1] >= lin[0]
    assert lin[-1] > 0.98 * q
    p2, n2, e2 = opposed()
    lin_sym = linearised_quality(p2, n2, np.tile([0.0, 1.0, 0.0], (2, 1)), e2, mu=MU, f_max=FMAX, center=ORIGIN, edges=64)
    assert lin_sym <= 12.72 and lin_sym > 0.995 * MU * FMAX / np.sqrt(MU**2 + 0.25)


def test_near_symmetric_valley_is_reported_without_refining():
    # two opposed pads 20 um off symmetric about the centre of mass: the minimisers nearly
    # form two circles of directions; q is still the lowest minimum along them (the value the
    # capped refinement rounds reached), the lower bound is left unrefined and says why
    rng = np.random.default_rng(1)
    a = rng.normal(size=3)
    a /= np.linalg.norm(a)
    p = np.array([0.05 * a, -0.05 * a]) + rng.normal(scale=2e-5, size=(2, 3))
    n = np.array([-a, a])
    e = np.array([0.0053, 0.0053]) * (1 + rng.normal(scale=1e-3, size=2))
    q = grasp_quality(p, n, e, mu=0.8, f_max=15.0, center=ORIGIN)
    assert rel_err(q.q, 12.714973936364522) < 1e-10
    assert 0.0 < q.q_lower < q.q_upper == q.q
    assert "near-symmetric" in q.reason
    assert q.reason_code == Reason.NEAR_SYMMETRIC
    assert np.linalg.norm(q.worst_gravity) == pytest.approx(1.0, abs=1e-12)


@pytest.mark.parametrize("gws", ["linf", "l1"])
def test_unverified_optimum_is_reported(gws, monkeypatch):
    # with no exact optimum verified (the polish made to find none), q is the best support
    # value found: still an upper bound of Q, the bracket still holds it, and the code says why
    rng = np.random.default_rng(71)
    p, n, e, c = random_grasp(rng, 3)
    exact = grasp_quality(p, n, e, mu=MU, f_max=FMAX, center=c, gws=gws)
    monkeypatch.setattr(search, "polish", lambda gr, W, eps, *args, **kwargs: [None] * len(W))
    q = grasp_quality(p, n, e, mu=MU, f_max=FMAX, center=c, gws=gws)
    assert q.reason_code == Reason.UNVERIFIED_OPTIMUM and q.reason and "," not in q.reason
    assert q.q_lower <= exact.q * (1 + REL) and q.q_upper >= exact.q * (1 - REL)
    assert q.q_lower < q.q_upper * (1 - 1e-6)


def test_tol_one_leaves_the_bracket_unrefined():
    rng = np.random.default_rng(72)
    p, n, e, c = random_grasp(rng, 3)
    exact = grasp_quality(p, n, e, mu=MU, f_max=FMAX, center=c)
    q = grasp_quality(p, n, e, mu=MU, f_max=FMAX, center=c, tol=1.0)
    assert q.q_lower <= exact.q * (1 + REL) and q.q_upper >= exact.q * (1 - REL)
    assert (q.reason_code == Reason.BRACKET_NOT_REFINED) == (q.q_lower < q.q_upper * (1 - 1e-6))
