"""Contact patches (``softgrasp_cli.contact.patch.press_pad``) against independent references.

Two kinds of reference, both in ``tests/reference.py`` and sharing no code with the package:

* the exact surfaces (sphere cap, cylinder strip, flat face, tilted pad, two caps, force-mode
  depths): closed forms or ``scipy.integrate`` quadrature of the integrals of the patch
  (docs/CONVENTIONS.md, "A pad");
* the brute-force patch of a given mesh: every triangle clipped and integrated exactly
  (area, volume, cop) plus ``int rho u dA`` by polar quadrature -- what the fast path must
  reproduce on that mesh: area, volume (force), cop to 1e-9 relative, e_n to 1e-5.

Numbers measured with the reference while writing these tests (sphere R = 50 mm pressed 1 mm,
pad 30 x 30 mm; relative error against the exact sphere):

    icosphere subdiv   faces   pole at a face centre      pole at a vertex
                               area       e_n             area       e_n
         2               320   +26.3 %   +19.3 %         -60.6 %   -40.8 %
         3              1280   +7.35 %   +3.25 %         -14.0 %   -6.93 %
         4              5120   +1.74 %   +0.887 %        -3.60 %   -1.74 %
         5             20480   +0.489 %  +0.216 %        -0.836 %  -0.431 %
         6             81920   +0.115 %  +0.054 %        -0.210 %  -0.107 %

so the error ratio per subdivision from 1280 faces up is 3.55 .. 4.33; the tests allow 2.5 .. 6.
"""

from __future__ import annotations

import functools
import math
from pathlib import Path

import numpy as np
import pytest
import trimesh

import reference as ref
from softgrasp_cli.frames import pad_frame
from softgrasp_cli.contact.mesh import load_mesh, prepare_mesh
from softgrasp_cli.contact.pads import circle, rectangle
from softgrasp_cli.contact.patch import press_pad

H = 1e-3                         # h_max of the issue, m
R_SPHERE = 0.05
MESHES = Path(__file__).resolve().parents[1] / "meshes" / "objects"

# tolerances of issue 2 against the brute-force reference on the same mesh
REL_EXACT = 1e-9                 # area, volume, cop
REL_EN = 1e-5                    # e_n
TOUCH_ABS = 1e-9 * H             # first-touch plane: 1e-9 of the press depth (an error
#                                  of ds moves the area by ~ (A/h) ds, i.e. 1e-9 relative)


# --------------------------------------------------------------------------
# meshes (built once per session)
# --------------------------------------------------------------------------

@functools.lru_cache(maxsize=None)
def icosphere(subdivisions, radius=R_SPHERE):
    tm = trimesh.creation.icosphere(subdivisions=subdivisions, radius=radius)
    return tm, prepare_mesh(tm, name=f"icosphere{subdivisions}")


@functools.lru_cache(maxsize=None)
def box(ex, ey, ez):
    tm = trimesh.creation.box(extents=[ex, ey, ez])
    return tm, prepare_mesh(tm, name=f"box{ex}x{ey}x{ez}")


@functools.lru_cache(maxsize=None)
def cylinder(radius, height, sections):
    tm = trimesh.creation.cylinder(radius=radius, height=height, sections=sections)
    return tm, prepare_mesh(tm, name=f"cylinder{sections}")


@functools.lru_cache(maxsize=None)
def two_spheres(subdivisions):
    """Two spheres r = 10 mm, 25 mm apart along x, the second 0.4 mm lower along z."""
    a = trimesh.creation.icosphere(subdivisions=subdivisions, radius=0.01)
    b = a.copy()
    a.apply_translation([-0.0125, 0, 0])
    b.apply_translation([0.0125, 0, -0.0004])
    tm = trimesh.util.concatenate([a, b])
    return tm, prepare_mesh(tm, name=f"two_spheres{subdivisions}")


@functools.lru_cache(maxsize=None)
def duck():
    path = MESHES / "collada_duck.ply"
    return trimesh.load(path, force="mesh"), load_mesh(path)


def _ico_direction(kind):
    """Unit direction of an original icosahedron face centre or vertex: at every
    subdivision the first is a face centre, the second a (valence-5) vertex."""
    ico = trimesh.creation.icosphere(subdivisions=0, radius=1.0)
    d = ico.triangles_center[0] if kind == "face" else ico.vertices[0]
    d = np.array(d, float)
    return d / np.linalg.norm(d)


# --------------------------------------------------------------------------
# helpers
# --------------------------------------------------------------------------

def press(prepared, point, normal, pad, h=H, **kw):
    return press_pad(prepared, np.asarray(point, float), np.asarray(normal, float), pad, h,
                     **kw)


def reference(tm, point, normal, pad, depth=H, pad_axis=None, touch=None):
    _, t1, _ = ref.pad_axes(normal, pad_axis)
    return ref.reference_patch(tm.vertices, tm.faces, point, normal, t1, pad, depth,
                               touch=touch)


def rel(a, b):
    return abs(a - b) / abs(b)


def assert_matches_reference(p, r, *, depth=H, what=""):
    """The fast path against the brute force on the same mesh (issue 2 tolerances)."""
    ref.assert_patch_matches(p, r, depth=depth, what=what, rel_exact=REL_EXACT, rel_en=REL_EN,
                             touch_abs=TOUCH_ABS)


def random_unit(rng):
    v = rng.normal(size=3)
    return v / np.linalg.norm(v)


# --------------------------------------------------------------------------
# the reference itself (no package code): its own checks against closed forms
# --------------------------------------------------------------------------

class TestReferenceSelfCheck:
    def test_flat_square_and_disc(self):
        tm = trimesh.creation.box(extents=[0.1, 0.1, 0.05])
        n = np.array([0, 0, -1.0])
        for side, axis in ((0.02, None), (0.04, [1, 2, 0])):
            r = reference(tm, [0.003, -0.002, 0.2], n, ref.rectangle_polygon(side, side),
                          pad_axis=axis)
            assert r["contact_area"] == pytest.approx(side * side, rel=1e-13)
            assert r["volume"] == pytest.approx(H * side * side, rel=1e-13)
            assert r["e_n"] == pytest.approx(ref.flat_square_e_n(side), rel=1e-12)
            assert r["touch"] == pytest.approx(-0.025, abs=1e-15)
        disc = ref.regular_polygon(0.01, 256, area=math.pi * 1e-4)
        r = reference(tm, [0, 0, 0.2], n, disc)
        assert r["contact_area"] == pytest.approx(math.pi * 1e-4, rel=1e-13)
        assert r["e_n"] == pytest.approx(ref.polygon_uniform_e_n(disc), rel=1e-12)
        assert r["e_n"] == pytest.approx(ref.flat_disc_e_n(0.01), rel=1e-8)

    def test_wedge_against_1d_quadrature(self):
        tm = trimesh.creation.box(extents=[0.1, 0.1, 0.05])
        alpha = math.radians(2.0)
        n = np.array([math.sin(alpha), 0, -math.cos(alpha)])
        for l1 in (0.04, 0.02):                     # wedge, trapezoid
            r = reference(tm, [0, 0, 0.2], n, ref.rectangle_polygon(l1, 0.02), pad_axis=[1, 0, 0])
            ex = ref.tilted_flat(alpha, H, l1, 0.02)
            assert r["contact_area"] == pytest.approx(ex["contact_area"], rel=1e-12)
            assert r["volume"] == pytest.approx(ex["volume"], rel=1e-12)
            assert r["e_n"] == pytest.approx(ex["e_n"], rel=1e-11)

    def test_cap_volume_against_convex_hull(self):
        """On a convex mesh the patch volume is the volume of the cut-off cap."""
        tm = trimesh.creation.icosphere(subdivisions=3, radius=R_SPHERE)
        rng = np.random.default_rng(7)
        for _ in range(2):
            d = random_unit(rng)
            r = reference(tm, 0.1 * d, -d, ref.rectangle_polygon(0.03, 0.03),
                          pad_axis=random_unit(rng))
            level = r["touch"] + H
            z = tm.vertices @ (-d)
            e = tm.edges_unique
            za, zb = z[e[:, 0]], z[e[:, 1]]
            cut = (za - level) * (zb - level) < 0
            t = ((level - za) / (zb - za))[cut]
            pts = tm.vertices[e[cut, 0]] + t[:, None] * (tm.vertices[e[cut, 1]] - tm.vertices[e[cut, 0]])
            cap = trimesh.convex.convex_hull(np.vstack([tm.vertices[z < level], pts]))
            assert r["volume"] == pytest.approx(cap.volume, rel=1e-12)
            assert r["touch"] == pytest.approx(z.min(), abs=1e-16)

    def test_sphere_converges_to_exact(self):
        ex = ref.sphere_cap(R_SPHERE, H)
        assert ex["e_n"] == pytest.approx(8 * ex["a"] / 15, rel=2e-3)   # paraboloid limit
        tm = trimesh.creation.icosphere(subdivisions=5, radius=R_SPHERE)
        d = _ico_direction("face")
        r = reference(tm, 0.1 * d, -d, ref.rectangle_polygon(0.03, 0.03))
        assert rel(r["contact_area"], ex["contact_area"]) < 0.006
        assert rel(r["e_n"], ex["e_n"]) < 0.003

    def test_shapely_cross_check_of_the_clipping(self):
        tm, _ = duck()
        pts, fi = trimesh.sample.sample_surface(tm, 3, seed=11)
        pad = ref.rectangle_polygon(0.02, 0.03)
        for p, f in zip(pts, fi):
            n = -tm.face_normals[f]
            _, t1, _ = ref.pad_axes(n)
            r = ref.reference_patch(tm.vertices, tm.faces, p, n, t1, pad, H)
            a, v = ref.shapely_area_volume(tm.vertices, tm.faces, p, n, t1, pad, H, r["touch"])
            assert a == pytest.approx(r["contact_area"], rel=1e-10)
            assert v == pytest.approx(r["volume"], rel=1e-10)


def test_pad_frame_follows_conventions():
    """The tests build t1 themselves (docs/CONVENTIONS.md); the package must agree."""
    rng = np.random.default_rng(3)
    cases = [([0, 0, -1.0], None), ([1.0, 0, 0], None), ([0, 1.0, 0], None)]
    cases += [(random_unit(rng), None) for _ in range(3)]
    cases += [(random_unit(rng), random_unit(rng)) for _ in range(3)]
    for n, axis in cases:
        F = pad_frame(np.asarray(n, float), None if axis is None else np.asarray(axis))
        nn, t1, t2 = ref.pad_axes(n, axis)
        np.testing.assert_allclose(F, np.stack([nn, t1, t2]), atol=1e-14)


# --------------------------------------------------------------------------
# sphere: accuracy, convergence, and the uniform-pressure pitfall
# --------------------------------------------------------------------------

SPHERE_PAD = rectangle(0.03, 0.03)


def _sphere_errors(subdivisions, kind):
    tm, pm = icosphere(subdivisions)
    d = _ico_direction(kind)
    p = press(pm, 0.1 * d, -d, SPHERE_PAD)
    ex = ref.sphere_cap(R_SPHERE, H)
    return (p.contact_area / ex["contact_area"] - 1, p.e_n / ex["e_n"] - 1, p)


@pytest.mark.parametrize("kind", ["face", "vertex", "random"])
def test_sphere_80k_within_half_percent(kind):
    tm, pm = icosphere(6)
    assert len(pm.faces) == 81920
    if kind == "random":
        d = random_unit(np.random.default_rng(2024))
    else:
        d = _ico_direction(kind)
    p = press(pm, 0.1 * d, -d, SPHERE_PAD, pad_axis=[0.3, -0.2, 0.9] if kind == "random" else None)
    ex = ref.sphere_cap(R_SPHERE, H)
    assert rel(p.contact_area, ex["contact_area"]) < 0.005, (p.contact_area, ex["contact_area"])
    assert rel(p.e_n, ex["e_n"]) < 0.005, (p.e_n, ex["e_n"])
    assert rel(p.volume, ex["volume"]) < 0.01, (p.volume, ex["volume"])
    # the cop lies on the axis, below the first-touch plane by about the exact cap's depth
    cop = np.asarray(p.cop, float)
    assert np.linalg.norm(np.cross(cop, d)) < 1e-5
    assert p.n_regions == 1
    assert p.depth == H
    assert p.touch == pytest.approx(float((pm.vertices @ -d).min()), abs=TOUCH_ABS)


@pytest.mark.parametrize("kind", ["face", "vertex"])
def test_sphere_error_shrinks_about_4x_per_subdivision(kind):
    errs = {s: _sphere_errors(s, kind)[:2] for s in range(2, 7)}
    for s in range(2, 7):
        print(kind, s, "area %+.4f%%  e_n %+.4f%%" % (100 * errs[s][0], 100 * errs[s][1]))
    for s in range(3, 6):                       # from 1280 faces up
        for q in (0, 1):
            ratio = errs[s][q] / errs[s + 1][q]
            assert 2.5 < ratio < 6.0, (kind, s, q, errs[s][q], errs[s + 1][q])
    assert abs(errs[6][0]) < 0.005 and abs(errs[6][1]) < 0.005


def test_pitfall_uniform_pressure_sphere_e_n_not_high():
    """Authors' pitfall 1: full depth on every triangle inside the band (uniform pressure)
    gave e_n 15-22 % high on a sphere, worse with refinement.  Winkler pressure
    u = s + h - n.x gives e_n close to 8a/15 (uniform pressure on the disc would be 2a/3,
    25 % more)."""
    ex = ref.sphere_cap(R_SPHERE, H)
    uniform = 2 * ex["a"] / 3
    assert uniform / ex["e_n"] - 1 > 0.2
    for s in (4, 5, 6):
        e_area, e_en, p = _sphere_errors(s, "face")
        assert abs(e_en) < 0.01 * 4 ** (4 - s) + 0.001, (s, p.e_n, ex["e_n"])
        assert p.e_n < 1.02 * ex["e_n"]


@pytest.mark.parametrize("subdivisions", [2, 3])
def test_sphere_matches_reference_on_its_mesh(subdivisions):
    tm, pm = icosphere(subdivisions)
    rng = np.random.default_rng(100 + subdivisions)
    for k in range(4):
        d = random_unit(rng)
        axis = random_unit(rng)
        pad = rectangle(0.03, 0.02) if k % 2 else SPHERE_PAD
        p = press(pm, 0.1 * d, -d, pad, pad_axis=axis)
        r = reference(tm, 0.1 * d, -d, pad, pad_axis=axis)
        assert_matches_reference(p, r, what=f"icosphere{subdivisions} #{k}")


# --------------------------------------------------------------------------
# flat faces and the axis-aligned pitfall
# --------------------------------------------------------------------------

@pytest.mark.parametrize("side,axis", [(0.02, None), (0.04, None), (0.03, [1.0, 1.0, 0.0]),
                                       (0.025, [0.3, 0.8, 0.1])])
def test_flat_square_pad_inside_face(side, axis):
    tm, pm = box(0.1, 0.1, 0.05)
    pad = rectangle(side, side)
    p = press(pm, [0.004, -0.003, 0.3], [0, 0, -1.0], pad, pad_axis=axis)
    assert p.contact_area == pytest.approx(side * side, rel=1e-9)
    assert p.contact_area == pytest.approx(pad.area, rel=1e-9)
    assert p.volume == pytest.approx(H * side * side, rel=1e-9)
    assert p.e_n == pytest.approx(side / 6 * (math.sqrt(2) + math.log(1 + math.sqrt(2))), rel=1e-9)
    np.testing.assert_allclose(p.cop, [0.004, -0.003, 0.025], atol=1e-12)
    assert p.touch == pytest.approx(-0.025, abs=1e-15)
    assert p.n_regions == 1


@pytest.mark.parametrize("radius", [0.005, 0.012])
def test_flat_disc_pad_inside_face(radius):
    tm, pm = box(0.1, 0.1, 0.05)
    pad = circle(radius)
    # the pad is a polygon with the disc's area exactly; its e_n differs from the disc's
    # 2a/3 only by the polygon's own deviation (1.2e-8 for the default 128 segments)
    assert pad.area == pytest.approx(math.pi * radius ** 2, rel=1e-12)
    poly_en = ref.polygon_uniform_e_n(ref.as_pieces(pad)[0]) if len(pad.pieces) == 1 else None
    p = press(pm, [0.0, 0.01, 0.3], [0, 0, -1.0], pad)
    assert p.contact_area == pytest.approx(math.pi * radius ** 2, rel=1e-9)
    assert p.volume == pytest.approx(H * math.pi * radius ** 2, rel=1e-9)
    assert p.e_n == pytest.approx(2 * radius / 3, rel=1e-6)
    if poly_en is not None:
        assert p.e_n == pytest.approx(poly_en, rel=1e-9)
    np.testing.assert_allclose(p.cop, [0.0, 0.01, 0.025], atol=1e-12)


def assert_cases_match_reference(pm, tm, cases, rng, pad, what):
    """Each (point, normal, pad axis) case, and three more from random directions outside
    the object, against the brute-force reference."""
    cases = list(cases)
    for _ in range(3):
        n = random_unit(rng)
        cases.append((-0.3 * n, n, random_unit(rng)))
    for k, (pt, n, axis) in enumerate(cases):
        p = press(pm, pt, n, pad, pad_axis=axis)
        r = reference(tm, pt, n, pad, pad_axis=axis)
        assert_matches_reference(p, r, what=f"{what} case {k}")


def test_pitfall_axis_aligned_box_faces():
    """Authors' pitfall 3: edges parallel to the pad plane and faces perpendicular to it
    fell into degenerate clipping (9,900 mm^2 reported for a 40 x 40 mm pad)."""
    pad = rectangle(0.04, 0.04)
    down = [0, 0, -1.0]
    # face bigger than the pad: exactly the pad
    _, pm = box(0.1, 0.1, 0.05)
    assert press(pm, [0, 0, 0.2], down, pad).contact_area * 1e6 == pytest.approx(1600, rel=1e-9)
    # face smaller than the pad: exactly the face (30 x 30 mm)
    _, pm = box(0.03, 0.03, 0.03)
    p = press(pm, [0, 0, 0.2], down, pad)
    assert p.contact_area * 1e6 == pytest.approx(900, rel=1e-9)
    assert p.volume == pytest.approx(900e-6 * H, rel=1e-9)
    assert p.e_n == pytest.approx(ref.flat_square_e_n(0.03), rel=1e-9)
    # face exactly the pad: pad edges on the face edges
    _, pm = box(0.04, 0.04, 0.02)
    assert press(pm, [0, 0, 0.2], down, pad).contact_area * 1e6 == pytest.approx(1600, rel=1e-9)
    # pad centred on an edge of the face / on a corner: half / a quarter of it
    _, pm = box(0.1, 0.1, 0.05)
    assert press(pm, [0.05, 0, 0.2], down, pad).contact_area * 1e6 == pytest.approx(800, rel=1e-9)
    assert press(pm, [0.05, 0.05, 0.2], down, pad).contact_area * 1e6 == pytest.approx(400, rel=1e-9)
    # every axis direction
    for axis in range(3):
        for sign in (-1.0, 1.0):
            n = np.zeros(3)
            n[axis] = sign
            p = press(pm, -0.3 * n, n, pad)
            ext = [0.1, 0.1, 0.05]
            other = [ext[k] for k in range(3) if k != axis]
            expect = min(other[0], 0.04) * min(other[1], 0.04)
            assert p.contact_area == pytest.approx(expect, rel=1e-9), (axis, sign)
            assert p.volume == pytest.approx(expect * H, rel=1e-9), (axis, sign)


def test_box_against_reference_edges_corners_and_tilts():
    tm, pm = box(0.1, 0.08, 0.05)
    rng = np.random.default_rng(5)
    cases = [
        ([0.05, 0.0, 0.2], [0, 0, -1.0], None),               # on an edge of the top face
        ([0.3, 0.3, 0.3], -np.ones(3) / math.sqrt(3), None),   # a corner, obliquely
        ([0.3, 0.0, 0.3], np.array([-1, 0, -1.0]) / math.sqrt(2), [0, 1.0, 0]),   # an edge
    ]
    assert_cases_match_reference(pm, tm, cases, rng, rectangle(0.03, 0.02), "box")


# --------------------------------------------------------------------------
# tilted pad on a flat face: the wedge
# --------------------------------------------------------------------------

@pytest.mark.parametrize("l1", [0.04, 0.02])          # wedge (28.6 mm of 40), trapezoid
def test_tilted_pad_on_flat_face(l1):
    _, pm = box(0.1, 0.1, 0.05)
    alpha = math.radians(2.0)
    n = np.array([math.sin(alpha), 0, -math.cos(alpha)])
    p = press(pm, [0, 0, 0.2], n, rectangle(l1, 0.02), pad_axis=[1.0, 0, 0])
    ex = ref.tilted_flat(alpha, H, l1, 0.02)
    assert p.contact_area == pytest.approx(ex["contact_area"], rel=1e-9)
    assert p.volume == pytest.approx(ex["volume"], rel=1e-9)
    assert p.e_n == pytest.approx(ex["e_n"], rel=1e-7)
    # cop: on the top face z = 0.025, at pad coordinate a_c (t1 = (cos, 0, sin)); the pad
    # centre line from (0, 0, 0.2) along n meets the face at x = 0.175 tan(alpha)
    x_c = ex["a_c"] / math.cos(alpha) + 0.175 * math.tan(alpha)
    np.testing.assert_allclose(p.cop, [x_c, 0, 0.025], atol=1e-12)
    # first touch at the pad's low edge a = -l1/2, on the face: X = a / cos + 0.175 tan
    x_low = -l1 / 2 / math.cos(alpha) + 0.175 * math.tan(alpha)
    assert p.touch == pytest.approx(n @ [x_low, 0, 0.025], abs=1e-15)


def test_tilted_pad_random_against_reference():
    tm, pm = box(0.1, 0.1, 0.05)
    rng = np.random.default_rng(17)
    for k in range(3):
        tilt = math.radians(rng.uniform(0.5, 3.0))
        az = rng.uniform(0, 2 * math.pi)
        n = np.array([math.sin(tilt) * math.cos(az), math.sin(tilt) * math.sin(az), -math.cos(tilt)])
        axis = random_unit(rng)
        pt = [rng.uniform(-0.01, 0.01), rng.uniform(-0.01, 0.01), 0.2]
        pad = rectangle(0.04, 0.025)
        p = press(pm, pt, n, pad, pad_axis=axis)
        r = reference(tm, pt, n, pad, pad_axis=axis)
        assert_matches_reference(p, r, what=f"tilt {k}")


# --------------------------------------------------------------------------
# cylinder side: clipped by the pad's ends; the centroid-torsion pitfall
# --------------------------------------------------------------------------

RC = 0.04


@pytest.mark.parametrize("across,along,angle", [
    (0.03, 0.02, 0.0),                  # strip 17.8 mm wide inside the pad, pad ends clip it
    (0.03, 0.02, math.pi / 256),        # first touch on a facet centre instead of an edge
    (0.012, 0.02, 0.0),                 # pad narrower than the strip: clipped on all sides
    (0.03, 0.035, 0.3),
])
def test_pitfall_cylinder_256_torsion_not_from_whole_triangles(across, along, angle):
    """Authors' pitfall 2: the torsion distance from whole-triangle centroids made e_n 3x
    too big on a 256-section cylinder; its side triangles are 100 mm long and the pad cuts
    them.  Exact cylinder values within 0.5 % (measured: <= 0.07 % area, <= 0.04 % e_n)."""
    tm, pm = cylinder(RC, 0.1, 256)
    d = np.array([math.cos(angle), math.sin(angle), 0.0])
    pt = 0.1 * d + np.array([0, 0, 0.01])
    p = press(pm, pt, -d, rectangle(along, across), pad_axis=[0, 0, 1.0])
    ex = ref.cylinder_strip(RC, H, across, along)
    assert rel(p.contact_area, ex["contact_area"]) < 0.005, (p.contact_area, ex["contact_area"])
    assert rel(p.e_n, ex["e_n"]) < 0.005, (p.e_n, ex["e_n"])
    assert rel(p.volume, ex["volume"]) < 0.01, (p.volume, ex["volume"])
    cop = np.asarray(p.cop, float)
    assert abs(cop[2] - 0.01) < 1e-9                 # centred on the pad along the axis
    assert abs(math.atan2(cop[1], cop[0]) - angle) < 2 * math.pi / 256


def test_cylinder_matches_reference_on_its_mesh():
    tm, pm = cylinder(RC, 0.1, 48)
    rng = np.random.default_rng(9)
    cases = [(np.array([0.1, 0, 0.01]), np.array([-1.0, 0, 0]), [0, 0, 1.0]),
             (np.array([0.1, 0, 0.045]), np.array([-1.0, 0, 0]), [0, 0, 1.0]),   # over the rim
             (np.array([0.0, 0.02, 0.3]), np.array([0, 0, -1.0]), None)]          # the cap
    assert_cases_match_reference(pm, tm, cases, rng, rectangle(0.02, 0.03), "cylinder")


# --------------------------------------------------------------------------
# two bumps, thin plate, a miss
# --------------------------------------------------------------------------

def test_two_bumps_under_one_pad_both_count():
    """Two spheres r = 10 mm under one pad, pressed 1.0 and 0.6 mm: both caps count
    (the paper's single-seed walk finds one).  Measured on 2 x 20480 faces: area -0.24 %,
    e_n -0.11 % from the exact caps."""
    tm, pm = two_spheres(5)
    pad = rectangle(0.05, 0.03)
    p = press(pm, [0, 0, 0.1], [0, 0, -1.0], pad, pad_axis=[1.0, 0, 0])
    ex = ref.two_caps(0.01, H, 0.01, H - 0.0004, 0.025)
    assert p.n_regions == 2
    assert rel(p.contact_area, ex["contact_area"]) < 0.005, (p.contact_area, ex["contact_area"])
    assert rel(p.e_n, ex["e_n"]) < 0.005, (p.e_n, ex["e_n"])
    # cop between the two, nearer the deeper-pressed one
    assert p.cop[0] == pytest.approx(-0.0125 + ex["x1"], abs=5e-5)
    one = ref.sphere_cap(0.01, H)
    assert p.contact_area > 1.5 * one["contact_area"]


def test_two_bumps_match_reference():
    tm, pm = two_spheres(3)
    for pt, axis in (([0, 0, 0.1], [1.0, 0, 0]), ([0.001, 0.002, 0.1], [1.0, 0.2, 0])):
        pad = rectangle(0.05, 0.03)
        p = press(pm, pt, [0, 0, -1.0], pad, pad_axis=axis)
        r = reference(tm, pt, [0, 0, -1.0], pad, pad_axis=axis)
        assert_matches_reference(p, r, what="two bumps")
        assert p.n_regions == r["n_regions"] == 2


def test_plate_thinner_than_h_max_has_no_back_faces():
    _, pm = box(0.05, 0.05, 0.0005)                  # 0.5 mm thick, pressed 1 mm
    pad = rectangle(0.02, 0.02)
    p = press(pm, [0.001, 0, 0.1], [0, 0, -1.0], pad)
    assert p.contact_area == pytest.approx(4e-4, rel=1e-9)          # not 8e-4
    assert p.volume == pytest.approx(4e-4 * H, rel=1e-9)
    assert p.e_n == pytest.approx(ref.flat_square_e_n(0.02), rel=1e-9)
    assert p.cop[2] == pytest.approx(0.00025, abs=1e-12)
    assert p.n_regions == 1
    # and from below, the other face
    q = press(pm, [0.001, 0, -0.1], [0, 0, 1.0], pad)
    assert q.contact_area == pytest.approx(4e-4, rel=1e-9)
    assert q.cop[2] == pytest.approx(-0.00025, abs=1e-12)


@pytest.mark.parametrize("point,normal", [
    ([0.2, 0.0, 0.1], [0, 0, -1.0]),          # beside the sphere
    ([0.0, 0.0, 0.2], [1.0, 0, 0]),           # line passing above it
    ([0.0, 0.075, 0.0], [0, 0, 1.0]),         # pad edge 10 mm clear of the sphere
])
def test_pad_that_misses(point, normal):
    _, pm = icosphere(3)
    p = press(pm, point, normal, rectangle(0.03, 0.03))
    assert p.contact_area == 0.0
    assert p.volume == 0.0
    assert p.n_regions == 0
    assert not p.in_contact
    assert not (p.e_n > 0)


# --------------------------------------------------------------------------
# press = "force"
# --------------------------------------------------------------------------

K = 2e7


def test_force_flat_depth_closed_form():
    _, pm = box(0.1, 0.1, 0.05)
    pad = rectangle(0.02, 0.02)
    for f in (1.0, 5.0):
        p = press(pm, [0, 0, 0.2], [0, 0, -1.0], pad, press="force", stiffness=K, f_max=f)
        assert p.depth == pytest.approx(f / (K * 4e-4), rel=1e-9)
        assert K * p.volume == pytest.approx(f, rel=1e-9)
        assert p.contact_area == pytest.approx(4e-4, rel=1e-9)
        assert p.e_n == pytest.approx(ref.flat_square_e_n(0.02), rel=1e-9)


def test_force_tilted_depth_closed_form():
    _, pm = box(0.1, 0.1, 0.05)
    alpha = math.radians(2.0)
    n = np.array([math.sin(alpha), 0, -math.cos(alpha)])
    for f in (0.5, 2.0, 5.0):
        p = press(pm, [0, 0, 0.2], n, rectangle(0.04, 0.02), pad_axis=[1.0, 0, 0],
                  press="force", stiffness=K, f_max=f)
        d = ref.tilted_flat_force_depth(alpha, 0.04, 0.02, K, f, H)
        assert p.depth == pytest.approx(d, rel=1e-9)
        if d < H:
            assert K * p.volume == pytest.approx(f, rel=1e-9)
            ex = ref.tilted_flat(alpha, d, 0.04, 0.02)
            assert p.contact_area == pytest.approx(ex["contact_area"], rel=1e-9)
            assert p.e_n == pytest.approx(ex["e_n"], rel=1e-7)


def test_force_sphere_depth_closed_form():
    _, pm = icosphere(6)
    d = _ico_direction("face")
    for f in (0.5, 2.0):
        p = press(pm, 0.1 * d, -d, SPHERE_PAD, press="force", stiffness=K, f_max=f)
        dd = ref.sphere_force_depth(R_SPHERE, K, f, H)
        assert dd < H
        assert rel(p.depth, dd) < 0.005, (p.depth, dd)
        assert K * p.volume == pytest.approx(f, rel=1e-9)
        assert p.depth <= H


def test_force_depth_matches_reference_on_mesh():
    tm, pm = icosphere(3)
    rng = np.random.default_rng(31)
    for _ in range(2):
        d = random_unit(rng)
        axis = random_unit(rng)
        p = press(pm, 0.1 * d, -d, SPHERE_PAD, pad_axis=axis, press="force", stiffness=K, f_max=1.0)
        _, t1, _ = ref.pad_axes(-d, axis)
        dd = ref.reference_force_depth(tm.vertices, tm.faces, 0.1 * d, -d, t1, SPHERE_PAD, K, 1.0, H)
        assert p.depth == pytest.approx(dd, rel=1e-9)
        r = reference(tm, 0.1 * d, -d, SPHERE_PAD, depth=p.depth, pad_axis=axis)
        assert_matches_reference(p, r, depth=p.depth, what="force sphere")


def test_force_never_deeper_than_h_max():
    tm, pm = icosphere(4)
    d = _ico_direction("face")
    full = press(pm, 0.1 * d, -d, SPHERE_PAD)
    assert K * full.volume < 1e3
    p = press(pm, 0.1 * d, -d, SPHERE_PAD, press="force", stiffness=K, f_max=1e3)
    assert p.depth == H
    assert p.volume == pytest.approx(full.volume, rel=1e-12)
    assert p.contact_area == pytest.approx(full.contact_area, rel=1e-12)
    _, pb = box(0.1, 0.1, 0.05)
    q = press(pb, [0, 0, 0.2], [0, 0, -1.0], rectangle(0.02, 0.02), press="force",
              stiffness=K, f_max=100.0)                 # 100 N > k A h = 8 N
    assert q.depth == H
    assert q.volume == pytest.approx(4e-4 * H, rel=1e-9)


# --------------------------------------------------------------------------
# the duck: a modelled mesh, several points, random pad axes
# --------------------------------------------------------------------------

def test_duck_matches_reference():
    tm, pm = duck()
    pts, fi = trimesh.sample.sample_surface(tm, 5, seed=123)
    rng = np.random.default_rng(123)
    for k, (pt, f) in enumerate(zip(pts, fi)):
        n = -tm.face_normals[f] + 0.15 * random_unit(rng)      # not exactly a face normal
        n /= np.linalg.norm(n)
        axis = random_unit(rng)
        pad = rectangle(0.02, 0.03) if k % 2 else circle(0.01)
        p = press(pm, pt, n, pad, pad_axis=axis)
        r = reference(tm, pt, n, pad, pad_axis=axis)
        assert_matches_reference(p, r, what=f"duck point {k}")
        if k < 2:
            pf = press(pm, pt, n, pad, pad_axis=axis, press="force", stiffness=K, f_max=0.5)
            rf = reference(tm, pt, n, pad, depth=pf.depth, pad_axis=axis)
            assert_matches_reference(pf, rf, depth=pf.depth, what=f"duck force {k}")
            if pf.depth < H:
                assert K * pf.volume == pytest.approx(0.5, rel=1e-9)


# --------------------------------------------------------------------------
# invariance
# --------------------------------------------------------------------------

def _random_rotation(rng):
    q = rng.normal(size=4)
    q /= np.linalg.norm(q)
    return trimesh.transformations.quaternion_matrix(q)[:3, :3]


@pytest.mark.parametrize("which", ["duck", "icosphere", "box"])
def test_rigid_motion_invariance(which):
    rng = np.random.default_rng({"duck": 1, "icosphere": 2, "box": 3}[which])
    if which == "duck":
        tm, pm = duck()
        pts, fi = trimesh.sample.sample_surface(tm, 3, seed=5)
        cases = [(p, -tm.face_normals[f]) for p, f in zip(pts, fi)]
    elif which == "icosphere":
        tm, pm = icosphere(4)
        cases = [(0.1 * d, -d) for d in (random_unit(rng) for _ in range(3))]
    else:
        tm, pm = box(0.1, 0.08, 0.05)
        cases = [([0.0, 0.0, 0.2], np.array([0, 0, -1.0])), ([0.05, 0.02, 0.2], np.array([0, 0, -1.0]))]
    Rm = _random_rotation(rng)
    t = rng.normal(size=3) * 0.1
    moved = tm.copy()
    moved.vertices = tm.vertices @ Rm.T + t
    pm2 = prepare_mesh(moved, name="moved")
    pad = rectangle(0.02, 0.03)
    for pt, n in cases:
        axis = random_unit(rng)
        a = press(pm, pt, n, pad, pad_axis=axis)
        b = press(pm2, Rm @ np.asarray(pt) + t, Rm @ n, pad, pad_axis=Rm @ axis)
        assert b.contact_area == pytest.approx(a.contact_area, rel=1e-8)
        assert b.volume == pytest.approx(a.volume, rel=1e-8)
        assert b.e_n == pytest.approx(a.e_n, rel=1e-8)
        np.testing.assert_allclose(b.cop, Rm @ np.asarray(a.cop) + t, atol=1e-11)
        assert b.touch == pytest.approx(a.touch + float((Rm @ n) @ t), abs=1e-11)
        assert b.n_regions == a.n_regions


def test_point_anywhere_on_the_centre_line():
    """The pad slides in from outside the object: only the line through ``point`` along
    ``normal`` matters, not where on it the point is (outside, inside, beyond)."""
    tm, pm = duck()
    pts, fi = trimesh.sample.sample_surface(tm, 3, seed=8)
    pad = rectangle(0.02, 0.03)
    for pt, f in zip(pts, fi):
        n = -tm.face_normals[f]
        a = press(pm, pt, n, pad)
        for lam in (-0.2, -0.01, 0.005, 0.3):
            b = press(pm, pt + lam * n, n, pad)
            assert b.contact_area == pytest.approx(a.contact_area, rel=1e-9), lam
            assert b.e_n == pytest.approx(a.e_n, rel=1e-9), lam
            np.testing.assert_allclose(b.cop, a.cop, atol=1e-12)
            assert b.touch == pytest.approx(a.touch, abs=1e-12)
