"""Contact patches on the real meshes of ``meshes/objects/`` (scans and models).

Pads of 20 x 30 mm pressed 1 mm at surface points sampled with a seeded rng (the pad
parallel to the sampled face: ``normal = -face normal``, ``point`` = the sample):

* every patch is finite and consistent: 0 < area <= pad area, 0 < volume <= h_max * area
  (``u <= h_max`` under the pad), e_n > 0 and no larger than the farthest pad corner from the
  cop, the cop inside the pad's prism and between the touch plane and h_max below it;
* on the coarse meshes (fuze bottle 1000 faces, robosuite can 956, duck 4212) the patch equals
  the brute-force reference (``tests/reference.py``) to issue 2's tolerances;
* along lines of positions 0.2 mm apart the patch changes continuously (see
  ``test_patch_changes_smoothly_along_a_line`` for the bounds and why they are what they are).

Scan defects met while writing these tests, measured with the reference:

* ``ycb_002_master_chef_can`` (genus 94): its lid is a crumpled sheet with folds, so under a
  pad pressing down on it facing surface lies under nearer facing surface (or under a fold
  facing away) within the 1 mm press.  Only surface reached first counts
  (docs/CONVENTIONS.md, "A pad"): at the lid point of
  ``test_scan_defect_folded_lid_reached_first`` the reference hides 2.5e-5 m^2 (4 % of the
  pad) that a count of every facing face would include; a z-buffer (ray per 20 um cell)
  agrees with the reference to 1e-6.
* ``ycb_006_mustard_bottle`` and the can: where a pad overhangs a rounded edge, the first
  touch sits on a steep flank at the pad's boundary and the patch is tiny; one 0.2 mm step
  later the touch plane has moved 0.3 mm and a second, large region enters: the cop moved
  9.5 mm and the area grew 270x in one step, continuously (the bisection below confirms it).
  So a fixed Lipschitz bound on the cop or e_n per step does not hold on these objects, even
  for an exact computation; the bounds used are conditional on the touch plane's motion.
"""

from __future__ import annotations

import functools
import math
from pathlib import Path

import numpy as np
import pytest
import trimesh

import reference as ref
from softgrasp_cli.contact.mesh import load_mesh
from softgrasp_cli.contact.pads import rectangle
from softgrasp_cli.contact.patch import press_pad

MESHES = Path(__file__).resolve().parents[1] / "meshes" / "objects"
NAMES = ("ycb_021_bleach_cleanser", "ycb_006_mustard_bottle", "ycb_002_master_chef_can",
         "collada_duck", "trimesh_fuze_bottle", "robosuite_can")
COARSE = ("trimesh_fuze_bottle", "robosuite_can", "collada_duck")

L1, L2 = 0.02, 0.03              # pad sizes along t1, t2
PAD = rectangle(L1, L2)
H = 1e-3
DELTA = 2e-4                     # step along a line
DIAG = math.hypot(L1, L2)
CORNERS = ref.rectangle_polygon(L1, L2)


@functools.lru_cache(maxsize=None)
def meshes(name):
    path = MESHES / f"{name}.ply"
    return trimesh.load(path, force="mesh"), load_mesh(path)


def samples(name, count, seed):
    tm, _ = meshes(name)
    pts, fi = trimesh.sample.sample_surface(tm, count, seed=seed)
    return np.asarray(pts, float), -np.asarray(tm.face_normals[fi], float)


def check_sane(p, point, n, axis, what):
    _, t1, t2 = ref.pad_axes(n, axis)
    vals = [p.contact_area, p.volume, p.e_n, p.touch, *np.asarray(p.cop, float)]
    assert np.all(np.isfinite(vals)), f"{what}: {p}"
    assert 0 < p.contact_area <= PAD.area * (1 + 1e-12), \
        f"{what}: area {p.contact_area!r} (pad {PAD.area!r})"
    assert 0 < p.volume <= H * p.contact_area * (1 + 1e-9), f"{what}: volume {p.volume!r}"
    assert p.depth == H
    assert p.n_regions >= 1 and p.n_faces >= 1
    # the sample point lies on the surface inside the pad: the pad touches it or before
    assert p.touch <= n @ point + 1e-12, f"{what}: touch {p.touch} beyond the sample point"
    c = np.asarray(p.cop, float) - point
    ca, cb, cz = c @ t1, c @ t2, float(np.asarray(p.cop) @ n)
    assert abs(ca) <= L1 / 2 + 1e-12 and abs(cb) <= L2 / 2 + 1e-12, f"{what}: cop off the pad"
    assert p.touch - 1e-12 <= cz <= p.touch + H + 1e-12, f"{what}: cop depth {cz - p.touch}"
    far = float(np.max(np.hypot(CORNERS[:, 0] - ca, CORNERS[:, 1] - cb)))
    assert 0 < p.e_n <= far + 1e-12, f"{what}: e_n {p.e_n!r} (farthest corner {far!r})"


@pytest.mark.parametrize("name", NAMES)
def test_sampled_points_give_sane_patches(name):
    _, pm = meshes(name)
    pts, normals = samples(name, 40, seed=2)
    rng = np.random.default_rng(2)
    for k, (pt, n) in enumerate(zip(pts, normals)):
        axis = None if k % 2 == 0 else ref.pad_axes(n, rng.normal(size=3))[1]
        p = press_pad(pm, pt, n, PAD, H, pad_axis=axis)
        check_sane(p, pt, n, axis, f"{name} sample {k}")


@pytest.mark.parametrize("name", COARSE)
def test_coarse_real_meshes_match_reference(name):
    tm, pm = meshes(name)
    pts, normals = samples(name, 4, seed=4)
    rng = np.random.default_rng(4)
    for k, (pt, n) in enumerate(zip(pts, normals)):
        axis = None if k % 2 == 0 else rng.normal(size=3)
        _, t1, _ = ref.pad_axes(n, axis)
        p = press_pad(pm, pt, n, PAD, H, pad_axis=axis)
        r = ref.reference_patch(tm.vertices, tm.faces, pt, n, t1, PAD, H)
        ref.assert_patch_matches(p, r, depth=H, what=f"{name} sample {k}")


def test_scan_defect_folded_lid_reached_first():
    """Pressing down on the master chef can's folded lid scan: only the surface reached
    first counts, and the area can never exceed the pad's."""
    tm, pm = meshes("ycb_002_master_chef_can")
    point = np.array([0.00427772615484449, 0.00039698913846138, 0.1376193967595877])
    n = np.array([-0.00852903343945507, -0.00103131854661623, -0.9999630953043438])
    _, t1, _ = ref.pad_axes(n)
    r = ref.reference_patch(tm.vertices, tm.faces, point, n, t1, PAD, H)
    z = ref.zbuffer_area(tm.vertices, tm.faces, point, n, None, L1, L2, H, r["touch"], 4e-5)
    assert r["occluded"] > 1e-5                       # the case does exercise the rule
    assert z == pytest.approx(r["contact_area"], rel=1e-4)     # reference vs ray casting
    p = press_pad(pm, point, n, PAD, H)
    assert p.contact_area <= PAD.area, \
        f"area {p.contact_area!r} > pad area {PAD.area!r} (reference {r['contact_area']!r})"
    ref.assert_patch_matches(p, r, depth=H, what="folded lid")


# --------------------------------------------------------------------------
# smoothness along a line
# --------------------------------------------------------------------------

TAN85 = math.tan(math.radians(85.0))
BISECTIONS = 8


def _refine(at, x0, x1, get, metric):
    """Bisect [x0, x1] BISECTIONS times, keeping the half with the larger change of
    ``get(patch)``; return the change over the last sub-interval and the patches at its
    ends.  Continuous: the change shrinks (to ~1/256 for a smooth change, ~1/16 for a
    square-root onset); a jump keeps it at least the jump's size."""
    a, b = x0, x1
    pa, pb = at(a), at(b)
    d = metric(get(pa), get(pb))
    for _ in range(BISECTIONS):
        m = 0.5 * (a + b)
        pm_ = at(m)
        dl, dr = metric(get(pa), get(pm_)), metric(get(pm_), get(pb))
        if dl >= dr:
            b, pb, d = m, pm_, dl
        else:
            a, pa, d = m, pm_, dr
    return d, pa, pb, a, b


@pytest.mark.parametrize("name", NAMES)
def test_patch_changes_smoothly_along_a_line(name):
    """Four lines per mesh (seeded samples), see ``check_line``."""
    _, pm = meshes(name)
    pts, normals = samples(name, 4, seed=6)
    for li, (p0, n) in enumerate(zip(pts, normals)):
        check_line(pm, p0, n, f"{name} line {li}")


# lines where the pad overhangs a rounded edge and a second region enters fast (see the
# module docstring): the cop moves up to 9.5 mm in one 0.2 mm step, continuously
STEEP_LINES = {
    "ycb_006_mustard_bottle": ([-0.032227551993894536, -0.012097854303246695, 0.1648850996421432],
                               [0.8772040666679176, -0.47998482552544147, 0.011295693275717032]),
    "ycb_002_master_chef_can": ([-0.04131059558497052, -0.026526200096726023, 0.003796842618587686],
                                [0.034694606847549346, 0.0033698543211853854, 0.9993922795066749]),
}


@pytest.mark.parametrize("name", sorted(STEEP_LINES))
def test_patch_changes_smoothly_where_a_second_region_enters(name):
    _, pm = meshes(name)
    p0, n = (np.array(v, float) for v in STEEP_LINES[name])
    check_line(pm, p0, n / np.linalg.norm(n), f"{name} steep line")


def check_line(pm, p0, n, what):
    """A pad moved along its t1 in 0.2 mm steps (25 steps), the orientation fixed.

    Per step, bounds that hold for ANY surface given the touch plane's change ds (the
    object is fixed; what moves is the window W of the pad, by delta, and the level
    s + h_max, by ds; u = max(0, s + h - f) with f the height of the surface reached first):

    * |ds| <= tan(85 deg) * delta: the surface at the first touch is never steeper than
      85 deg to the pad plane on these lines (measured: 60 deg at most);
    * the window sweeps |W xor W'| = 2 * L2 * delta, where |u| <= h; inside both windows
      |u' - u| <= |ds| on the points in contact at depth h + |ds|:
      eps := int |u' - u| <= |ds| * A(h + |ds|) + h * 2 L2 delta;
    * |dV| <= eps;
    * |dA| <= 2 L2 delta + A(h + |ds|) - A(h - |ds|) (the level band at the old position);
    * cop' - cop = int (x - cop)(u' - u) / V', |x - cop| <= R = hypot(diag + delta, h + |ds|):
      |dcop| <= R eps / V';
    * e_n = int rho u / V: |de_n| <= ((diag + delta) eps + |dcop_inplane| V + e_n eps) / V'.

    These are loose where the patch is small, so each line's three largest steps of every
    quantity are also bisected 8 times down to 0.8 um: the change must shrink below a
    quarter of the step's (a jump -- a region lost or gained at once, a touch plane that
    leaps -- would not).  One true discontinuity is allowed, in the area alone: a facet
    parallel to the pad crossing the u = 0 level enters whole at zero depth (met on the
    fuze bottle: +3.4e-5 m^2 at once, the volume continuous; the brute force agrees).
    Sensitivity, checked by injecting jumps: 1 % in area, 0.3 % in volume or e_n, 0.1 mm
    in the cop are caught on a duck line.
    """
    _, t1, t2 = ref.pad_axes(n)

    def at(x, depth=H):
        return press_pad(pm, p0 + x * t1, n, PAD, depth)

    xs = (np.arange(26) - 12) * DELTA
    line = [at(x) for x in xs]
    sweep = 2 * L2 * DELTA
    for k in range(1, len(xs)):
        a, b = line[k - 1], line[k]
        ds = abs(b.touch - a.touch)
        assert ds <= TAN85 * DELTA, f"{what} step {k}: touch moved {ds:.3e} m"
        a_hi = at(xs[k - 1], H + ds).contact_area if ds > 0 else a.contact_area
        a_lo = (at(xs[k - 1], H - ds).contact_area if ds < H else 0.0) if ds > 0 \
            else a.contact_area
        eps = ds * a_hi + H * sweep
        slack = 1e-9
        dA = abs(b.contact_area - a.contact_area)
        assert dA <= (sweep + a_hi - a_lo) * (1 + slack) + 1e-15, \
            f"{what} step {k}: area {a.contact_area:.6e} -> {b.contact_area:.6e}"
        dV = abs(b.volume - a.volume)
        assert dV <= eps * (1 + slack), \
            f"{what} step {k}: volume {a.volume:.6e} -> {b.volume:.6e} (bound {eps:.3e})"
        R = math.hypot(DIAG + DELTA, H + ds)
        dc = np.asarray(b.cop, float) - np.asarray(a.cop, float)
        assert np.linalg.norm(dc) <= R * eps / b.volume * (1 + slack), \
            f"{what} step {k}: cop moved {np.linalg.norm(dc):.3e} m"
        dc_in = math.hypot(dc @ t1, dc @ t2)
        de_bound = ((DIAG + DELTA) * eps + dc_in * a.volume + a.e_n * eps) / b.volume
        assert abs(b.e_n - a.e_n) <= de_bound * (1 + slack), \
            f"{what} step {k}: e_n {a.e_n:.6e} -> {b.e_n:.6e}"

    quantities = {
        "area": (lambda P: P.contact_area, 1e-9 * PAD.area),
        "volume": (lambda P: P.volume, 1e-9 * PAD.area * H),
        "e_n": (lambda P: P.e_n, 1e-9 * DIAG),
        "touch": (lambda P: P.touch, 1e-9 * DIAG),
        "cop": (lambda P: np.asarray(P.cop, float), 1e-9 * DIAG),
    }
    for qname, (get, floor) in quantities.items():
        def metric(u, v):
            return float(np.linalg.norm(np.subtract(u, v)))

        steps = [metric(get(line[k]), get(line[k - 1])) for k in range(1, len(xs))]
        for k in np.argsort(steps)[::-1][:3] + 1:          # the three largest steps
            if steps[k - 1] <= 1e3 * floor:
                break
            fine, pa, pb, xa, xb = _refine(at, xs[k - 1], xs[k], get, metric)
            if fine <= 0.25 * steps[k - 1]:
                continue
            # The area alone may jump, by a facet parallel to the pad (the sampled
            # face is one) that the u = 0 level crosses: it enters whole, at zero
            # depth.  The jump must then lie in the level band of the sub-interval
            # (the per-step area bound above, the band widened by 1e-12 m).
            band = abs(pb.touch - pa.touch) + 1e-12
            explained = qname == "area" and (
                abs(pb.contact_area - pa.contact_area)
                <= 2 * L2 * (xb - xa) + at(xa, H + band).contact_area
                - at(xa, H - band).contact_area + 1e-15)
            assert explained, \
                f"{what}: {qname} jumps between x = {xs[k - 1]:.4f} and {xs[k]:.4f} m " \
                f"(change {steps[k - 1]:.3e} over 0.2 mm, still {fine:.3e} over " \
                f"{(xb - xa) * 1e6:.2f} um)"
