"""Settled contact (contact.settle, docs/quality.md "Settled contact"): the object's motion
to rest against closed forms, symmetry and the balance of the settled patches, recomputed
here from the records' own fields."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
import trimesh
from scipy.optimize import brentq, minimize
from scipy.spatial.transform import Rotation

from benchmarks import shapes
from softgrasp_cli import pipeline
from softgrasp_cli.contact import pads
from softgrasp_cli.contact.mesh import prepare_mesh
from softgrasp_cli.contact.patch import press_pad
from softgrasp_cli.contact import settle as settle_module
from softgrasp_cli.contact.settle import Press, settle
from softgrasp_cli.input import job_from_mapping
from softgrasp_cli.output.records import Status
from softgrasp_cli.quality import grasp_quality
from softgrasp_cli.reasons import Reason

MU, F_MAX, K = 0.8, 15.0, 2e7
ROOT = pipeline.Path(__file__).resolve().parents[1]
#: the symmetric closed form of docs/quality.md (linf): two opposed pads on one line through c
Q_SYMMETRIC = MU * F_MAX / math.sqrt(MU**2 + 0.25)


def write(tmp_path, name, mesh):
    path = tmp_path / f"{name}.stl"
    mesh.export(path)
    return path


def score(path, candidates, settle_on, pad=(0.02, 0.02), **contact):
    job = job_from_mapping({
        "version": 1,
        "object": {"mesh": str(path), "units": "m", "mass": 0.2, "center_of_mass": [0.0, 0.0, 0.0]},
        "gripper": {"pad": {"rectangle": list(pad)}},
        "contact": {"mu": MU, "f_max": F_MAX, "h_max": 0.001, "stiffness": K, "settle": settle_on, **contact},
        "candidates": candidates,
    }, source="test", base_dir=path.parent)
    return list(pipeline.score_jobs([job], scenes=pipeline.prepare_scenes([job])))


def pair(p1, n1, p2, n2, axis=None, **extra):
    contacts = [{"point": list(p1), "normal": list(n1)}, {"point": list(p2), "normal": list(n2)}]
    if axis is not None:
        for c in contacts:
            c["pad_axis"] = list(axis)
    return {"contacts": contacts, **extra}


def unbalance(record, normals, center=np.zeros(3)):
    """The settled pads' net pressure force and moment about ``center`` over the squeeze
    (the moment also over the largest lever), from the record's forces, centres of pressure
    and motion: the normals turn with the object, ``R^T n``."""
    r = Rotation.from_rotvec(record.settle_angle * np.array(record.settle_axis)).as_matrix()
    forces = np.array([f.force for f in record.fingers])
    cops = np.array([f.cop for f in record.fingers]) - center
    n = np.asarray(normals, float) @ r  # rows R^T n
    f = forces[:, None] * n
    lever = np.max(np.linalg.norm(cops, axis=1))
    return (np.linalg.norm(f.sum(axis=0)) / forces.sum(),
            np.linalg.norm(np.cross(cops, f).sum(axis=0)) / (forces.sum() * lever))


# --------------------------------------------------------------------------------------
# Symmetry: nothing moves


def test_symmetric_grasp_does_not_move(tmp_path):
    box = write(tmp_path, "box", trimesh.creation.box([0.06, 0.06, 0.06]))
    grasp = [{"id": "sym", **pair([0, 0.1, 0], [0, -1, 0], [0, -0.1, 0], [0, 1, 0])}]
    (off,), (on,) = score(box, grasp, False), score(box, grasp, True)
    assert on.status is Status.OK and on.q == off.q and (on.q_lower, on.q_upper) == (off.q_lower, off.q_upper)
    assert on.fingers == off.fingers
    assert on.settle_angle == 0.0 and on.settle_translation == (0.0, 0.0, 0.0)
    assert off.settle_angle is None and off.settle_axis is None and off.settle_translation is None
    assert on.q == pytest.approx(Q_SYMMETRIC, rel=1e-6)


def test_settle_off_is_the_default_record(tmp_path):
    box = write(tmp_path, "box", trimesh.creation.box([0.06, 0.04, 0.03]))
    grasps = [{"id": "a", **pair([0.004, 0.1, 0.003], [0, -1, 0], [-0.002, -0.1, 0], [0, 1, 0])}]
    job = job_from_mapping({
        "version": 1, "object": {"mesh": str(box), "units": "m", "mass": 0.2},
        "gripper": {"pad": {"rectangle": [0.02, 0.02]}}, "candidates": grasps,
    }, source="test", base_dir=box.parent)
    assert job.contact.settle is False
    (default,) = pipeline.score_jobs([job], scenes=pipeline.prepare_scenes([job]))
    (off,) = score(box, grasps, False, stiffness=None)
    assert default == pipeline.replace(off, object=default.object)


@pytest.mark.parametrize("make, p, n", [
    # two pads on a sphere, centres offset in the pad plane: the pressure's couple turns it
    # about its centre, which changes no pressure; friction holds it
    (lambda: trimesh.creation.icosphere(4, radius=0.05), (0.002, 0.001, 0.1), (0, 0, -1)),
    (lambda: trimesh.creation.icosphere(4, radius=0.05), (0.0, 0.0, 0.1), (0, 0, -1)),
    # across a cylinder, through its axis
    (lambda: trimesh.creation.cylinder(radius=0.03, height=0.1, sections=64), (0.1, 0.0, 0.0), (-1, 0, 0)),
])
def test_curved_surfaces_stay(tmp_path, make, p, n):
    path = write(tmp_path, "curved", make())
    p, n = np.array(p), np.array(n, float)
    grasp = [{"id": "c", **pair(p, n, -p, -n)}]
    (off,), (on,) = score(path, grasp, False, pad=(0.01, 0.01)), score(path, grasp, True, pad=(0.01, 0.01))
    assert on.settle_angle == 0.0 and on.q == off.q and on.fingers == off.fingers


# --------------------------------------------------------------------------------------
# Two Winkler foundations on a slab


W, A, D = 0.002, 0.010, 0.005  # slab thickness; pads' half side; offset of their centres (m)


def slab_grasp():
    # pad 1 presses down on the top face centred at x = +D/2, pad 2 up on the bottom at -D/2
    return [{"id": "slab", **pair([D / 2, 0, 0.05], [0, 0, -1], [-D / 2, 0, -0.05], [0, 0, 1], axis=[1, 0, 0])}]


def test_offset_slab_turns_as_two_winkler_foundations(tmp_path):
    # The slab (faces z = +-W/2) turns by th about y through its centre; the pads stay. In the
    # world the top face is z = (W/2) sec th - x tan th and pad 1's plane z = W/2 - h, so the
    # displacement over pad 1 is exactly linear, u1 = H - x tan th, H = h + (W/2)(sec th - 1),
    # and by the grasp's point symmetry u2 = H + x tan th over pad 2 (no translation). A
    # Winkler foundation presses k u; the two forces are equal and opposite along z, so they
    # balance when both centres of pressure lie on one vertical line, x = 0 by the symmetry:
    # integral(x u1) over x in D/2 +- A is 2A * 2A * (H D/2 - tan th (D^2/4 + A^2/3)) = 0, so
    #     tan th = H D / (D^2/2 + 2 A^2 / 3)        (u > 0 on the whole pad: D < 2A/3).
    # The settled centres of pressure then lie on the turned normal through c: Q is the
    # symmetric closed form.
    h = 0.001
    path = write(tmp_path, "slab", trimesh.creation.box([0.06, 0.06, W]))
    (off,), (on,) = score(path, slab_grasp(), False), score(path, slab_grasp(), True)
    th = brentq(lambda t: math.tan(t) - (h + W / 2 * (1 / math.cos(t) - 1)) * D / (D**2 / 2 + 2 * A**2 / 3),
                0.0, 0.5, xtol=1e-16)
    assert off.q == 0.0 and off.reason_code is Reason.NO_ZERO_MOMENT_RESISTANCE
    assert on.settle_angle == pytest.approx(th, rel=1e-7)
    assert abs(on.settle_axis[1]) == pytest.approx(1.0, abs=1e-12)
    assert np.linalg.norm(on.settle_translation) < 1e-15
    assert on.q == pytest.approx(Q_SYMMETRIC, rel=1e-5)
    force, moment = unbalance(on, [[0, 0, -1], [0, 0, 1]])
    assert force < 1e-12 and moment < 1e-8


def test_offset_slab_in_force_mode(tmp_path):
    # force mode: each pad keeps its force F, so u1 = ub - (x - D/2) tan th with the mean
    # ub = F / (k (2A)^2); the centre of pressure x = D/2 - tan th A^2 / (3 ub) is 0 at
    #     tan th = 3 ub D / (2 A^2)              (h_max deep enough: ub + A tan th < h_max)
    f = 5.0
    path = write(tmp_path, "slab", trimesh.creation.box([0.06, 0.06, W]))
    (on,) = score(path, slab_grasp(), True, press="force", f_max=f, h_max=0.002)
    ub = f / (K * (2 * A) ** 2)
    assert on.settle_angle == pytest.approx(math.atan(3 * ub * D / (2 * A**2)), rel=1e-7)
    assert [x.force for x in on.fingers] == pytest.approx([f, f], rel=1e-12)
    force, moment = unbalance(on, [[0, 0, -1], [0, 0, 1]])
    assert force < 1e-12 and moment < 1e-8


def test_pads_without_overlap_twist_out(tmp_path):
    # centres 30 mm apart, pads 20 mm: no vertical line meets both pads, nothing balances
    path = write(tmp_path, "slab", trimesh.creation.box([0.08, 0.06, W]))
    grasp = [{"id": "far", **pair([0.015, 0, 0.05], [0, 0, -1], [-0.015, 0, -0.05], [0, 0, 1], axis=[1, 0, 0])}]
    (on,) = score(path, grasp, True)
    assert on.status is Status.OK and on.q == 0.0 and on.reason_code is Reason.WOULD_TWIST_OUT
    assert on.reason.startswith("would twist out") and on.settle_angle is not None


# --------------------------------------------------------------------------------------
# A rim, a scan, three fingers


def check_settled(mesh, settled, center):
    """The settled patches balance (from their own force and centre of pressure) and lie in
    their pads."""
    patches = settled.patches
    force = np.array([p.volume for p in patches])
    f = force[:, None] * settled.normals
    lever = max(np.linalg.norm(p.cop - center) for p in patches)
    assert np.linalg.norm(f.sum(axis=0)) <= 1e-8 * force.sum()
    assert np.linalg.norm(np.cross(np.array([p.cop for p in patches]) - center, f).sum(axis=0)) <= \
        1e-8 * force.sum() * lever
    for p in patches:
        live = np.arange(p.pieces.polygons.shape[1])[None, :] < p.pieces.counts[:, None]
        corners = p.pieces.polygons[live]
        inside = np.zeros(len(corners), bool)
        for planes in p.pad.halfplanes:
            inside |= np.all(corners @ planes[:, :2].T - planes[:, 2] <= 1e-12, axis=1)
        assert inside.all()


def quality(patches, normals, center):
    return grasp_quality(points=np.array([p.cop for p in patches]), normals=np.asarray(normals),
                         e_n=np.array([p.e_n for p in patches]), mu=MU, center=center, f_max=F_MAX).q


def test_pinch_across_a_cup_rim(tmp_path):
    # pads 10 mm wide, 20 mm tall across the 2.5 mm wall, the inner one 6 mm lower: the
    # squeeze's couple has no zero-moment answer as placed; the cup tips a little and holds
    tm = shapes.cup(handle=False, edge=0.004)
    mesh = prepare_mesh(tm)
    center = np.asarray(tm.center_mass)
    radius, h = 0.04, 0.001
    pad = pads.rectangle(0.01, 0.02)
    up = np.array([0.0, 1.0, 0.0])  # t1 along y: the pads' long side (t2) is vertical
    outer = press_pad(mesh, [radius + 0.02, 0, 0.080], [-1, 0, 0], pad, h, pad_axis=up, start=0.0, travel=0.03)
    inner = press_pad(mesh, [0.02, 0, 0.074], [1, 0, 0], pad, h, pad_axis=up, start=0.0, travel=0.03)
    assert outer.in_contact and inner.in_contact
    assert quality([outer, inner], [[-1, 0, 0], [1, 0, 0]], center) == 0.0
    settled = settle(mesh, [outer, inner], [Press(pad, 0.0, 0.03)] * 2, center, h_max=h)
    assert settled.failure is None and settled.residual <= 1e-9
    assert 0.0 < settled.angle < 0.1
    check_settled(mesh, settled, center)
    assert quality(settled.patches, settled.normals, center) > 0.0


def test_random_grasps_of_a_scan_settle():
    # pads across the bottle's thin side, tilted at random, at random heights: every record
    # is settled and balanced, or says why not
    scan = ROOT / "meshes" / "objects" / "ycb_021_bleach_cleanser.ply"
    job = job_from_mapping({
        "version": 1, "object": {"mesh": str(scan), "units": "m", "mass": 0.5},
        "gripper": {"pad": {"rectangle": [0.02, 0.03]}},
        "contact": {"mu": MU, "f_max": F_MAX, "h_max": 0.001, "stiffness": K, "settle": True},
        "candidates": [{"id": "x", **pair([0, 0, 0], [1, 0, 0], [0, 0, 0], [-1, 0, 0])}],
    }, source="test", base_dir=scan.parent)
    scene = pipeline.scene_for(job)
    rng = np.random.default_rng(3)
    settled_count = 0
    for k in range(12):
        a = np.array([0.0, 1.0, 0.0]) + 0.15 * rng.normal(size=3)
        a /= np.linalg.norm(a)
        c = scene.center_of_mass + [0, 0, rng.uniform(-0.04, 0.04)]
        candidate = job.candidates[0].model_copy(update={"id": f"r{k}", "contacts": tuple(
            spec.model_copy(update={"point": c + s * 0.15 * a, "normal": -s * a})
            for spec, s in zip(job.candidates[0].contacts, (1.0, -1.0)))})
        record = pipeline.score_candidate(scene, candidate)
        if record.reason_code in (Reason.SETTLE_NOT_CONVERGED, Reason.WOULD_TWIST_OUT):
            assert "contact.settle" in (record.error or "") or record.reason.startswith("would twist out")
            continue
        assert record.status is Status.OK
        settled_count += 1
        force, moment = unbalance(record, [c.normal for c in candidate.contacts], scene.center_of_mass)
        assert force < 1e-8 and moment < 1e-8
        patches, motion = pipeline.settle_grasp(scene, candidate, pipeline.contact_patches(scene, candidate))
        assert motion.residual <= 1e-9 and motion.angle == record.settle_angle
        check_settled(scene.mesh, motion, scene.center_of_mass)
    assert settled_count >= 3


def test_three_fingers_settle(tmp_path):
    # a triangular prism pinched on its three faces, the pads at different heights: it tilts
    tm = trimesh.creation.cylinder(radius=0.03, height=0.06, sections=3)
    path = write(tmp_path, "prism", tm)
    normals = [np.array([math.cos(t), math.sin(t), 0.0]) for t in np.radians([60, 180, 300])]
    heights = [0.004, -0.002, -0.002]
    grasp = [{"id": "three", "contacts": [
        {"point": list(0.08 * m + [0, 0, z]), "normal": list(-m), "pad_axis": [0, 0, 1]}
        for m, z in zip(normals, heights)]}]
    (off,), (on,) = score(path, grasp, False, pad=(0.012, 0.012)), score(path, grasp, True, pad=(0.012, 0.012))
    assert on.status is Status.OK and on.reason_code is not Reason.WOULD_TWIST_OUT, on.reason
    assert len(on.fingers) == 3 and on.settle_angle > 0.0
    force, moment = unbalance(on, [-m for m in normals])
    assert force < 1e-8 and moment < 1e-8
    assert on.q > 0.0 and on.q != off.q


def test_workers_see_the_same_settled_records(tmp_path):
    path = write(tmp_path, "slab", trimesh.creation.box([0.06, 0.06, W]))
    job = job_from_mapping({
        "version": 1, "object": {"mesh": str(path), "units": "m", "mass": 0.2},
        "gripper": {"pad": {"rectangle": [0.02, 0.02]}},
        "contact": {"stiffness": K, "settle": True},
        "candidates": [dict(g, id=f"s{k}") for k, g in enumerate(slab_grasp() * 3)],
    }, source="test", base_dir=path.parent)
    one = list(pipeline.score_jobs([job], workers=1))
    two = list(pipeline.score_jobs([job], workers=2))
    assert one == two and all(r.settle_angle > 0.0 for r in one)


# --------------------------------------------------------------------------------------
# The contact energy that globalises depth mode's search


def rim_pads():
    """The cup-rim pinch of test_pinch_across_a_cup_rim, pressed as placed."""
    tm = shapes.cup(handle=False, edge=0.004)
    mesh = prepare_mesh(tm)
    pad, up = pads.rectangle(0.01, 0.02), np.array([0.0, 1.0, 0.0])
    outer = press_pad(mesh, [0.06, 0, 0.080], [-1, 0, 0], pad, 0.001, pad_axis=up, start=0.0, travel=0.03)
    inner = press_pad(mesh, [0.02, 0, 0.074], [1, 0, 0], pad, 0.001, pad_axis=up, start=0.0, travel=0.03)
    return mesh, np.asarray(tm.center_mass), [outer, inner], [Press(pad, 0.0, 0.03)] * 2


def quadrature_energy(patch):
    """``(1/2) integral(u^2 dA)``: each piece fanned into triangles, u^2 integrated by the
    edge-midpoint rule (exact for quadratics on a triangle): area/3 times the sum of u^2 at
    the three midpoints."""
    p, total = patch.pieces, 0.0
    for poly, count, (a, b, c) in zip(p.polygons, p.counts, p.u[:, :3]):
        v = poly[:count]
        for j in range(1, count - 1):
            tri = np.array([v[0], v[j], v[j + 1]])
            (x1, y1), (x2, y2) = tri[1] - tri[0], tri[2] - tri[0]
            area = 0.5 * abs(x1 * y2 - x2 * y1)
            mids = (tri + np.roll(tri, -1, axis=0)) / 2.0
            total += area / 3.0 * np.sum((a + b * mids[:, 0] + c * mids[:, 1]) ** 2)
    return 0.5 * total


def test_energy_matches_quadrature():
    _, _, patches, _ = rim_pads()
    for patch in patches:
        assert settle_module.energy([patch]) == pytest.approx(quadrature_energy(patch), rel=1e-12)


def test_energy_gradient_matches_differences():
    # dE / d twist against central differences of E, at the pose as placed and turned 0.3
    # degrees (the pads then meet the wall obliquely and the tangential part shows)
    mesh, center, patches, presses = rim_pads()
    world = settle_module._World(mesh, tuple(patches), tuple(presses), center, 0.001, "depth", None, None)
    state = settle_module._State(np.eye(3), np.zeros(3), world.patches)
    for pose in (state, world.moved(state, np.array([1e-5, 0, 0, 0, 0.005, 0]))[0]):
        grad = settle_module.energy_gradient(world, pose)
        for i, h in enumerate([1e-7] * 3 + [1e-5] * 3):
            d = np.zeros(6)
            d[i] = h
            fd = (settle_module.energy(world.moved(pose, d)[0].patches)
                  - settle_module.energy(world.moved(pose, -d)[0].patches)) / (2 * h)
            assert fd == pytest.approx(grad[i], rel=1e-4, abs=1e-6 * np.max(np.abs(grad)))


def test_settled_rim_rests_in_a_valley_of_the_energy():
    # the settled pose is stable: E curves up along every motion the pressures resist (the
    # closing translation, the turns about the pad plane's axes), by second differences of E
    # recomputed from fresh pressings
    mesh, center, patches, presses = rim_pads()
    settled = settle(mesh, patches, presses, center, h_max=0.001)
    assert settled.failure is None
    world = settle_module._World(mesh, tuple(patches), tuple(presses), center, 0.001, "depth", None, None)
    rest = settle_module._State(settled.rotation, settled.translation, settled.patches)
    e = settle_module.energy(rest.patches)
    # turns about axes through the pads' middle (a turn about c would also slide them)
    middle = np.mean([settled.rotation @ (p.cop - center) for p in settled.patches], axis=0)
    turns = [np.concatenate([-np.cross(w, middle), w]) for w in 1e-4 * np.eye(3)[1:]]
    for d in [np.array([2e-6, 0, 0, 0, 0, 0])] + turns:
        curve = (settle_module.energy(world.moved(rest, d)[0].patches)
                 + settle_module.energy(world.moved(rest, -d)[0].patches) - 2.0 * e)
        assert curve > 0.0


def test_pad_force_rates_match_differences():
    # each pad's force rate by a world twist (the closed form the energy search cuts its
    # steps by, to keep the squeeze and see a pad letting go) against central differences of
    # fresh pressings, as placed and turned 0.3 degrees
    mesh, center, patches, presses = rim_pads()
    world = settle_module._World(mesh, tuple(patches), tuple(presses), center, 0.001, "depth", None, None)
    state = settle_module._State(np.eye(3), np.zeros(3), world.patches)
    for pose in (state, world.moved(state, np.array([1e-5, 0, 0, 0, 0.005, 0]))[0]):
        rates = world.jacobian(pose)[1]
        for i, h in enumerate([1e-7] * 3 + [1e-5] * 3):
            d = np.zeros(6)
            d[i] = h
            forces = [np.array([p.volume for p in world.moved(pose, s * d)[0].patches]) for s in (1.0, -1.0)]
            fd = (forces[0] - forces[1]) / (2 * h)
            assert fd == pytest.approx(rates[:, i], rel=1e-4, abs=1e-6 * np.max(np.abs(rates)))


def rim_cup_grasps():
    """The rim cup and two pads 20 x 30 mm pressing towards its centre of mass from
    opposite sides along random directions (benchmarks' antipodal grasps)."""
    tm = shapes.cup(handle=False, edge=0.004)
    center, pad = np.asarray(tm.center_mass), pads.rectangle(0.02, 0.03)
    rng = np.random.default_rng(5)
    axes = rng.normal(size=(3, 3))
    axes /= np.linalg.norm(axes, axis=1, keepdims=True)
    return prepare_mesh(tm), center, pad, axes


def energy_pressed_here(mesh, patches, center, pad, r, t):
    """Contact energy (quadrature) with the object moved by ``X -> c + r (X - c) + t``, each
    pad pressed afresh to the plane it was pressed to (depth mode); a pad the surface no
    longer reaches holds none."""
    total = 0.0
    for placed in patches:
        n, t1 = placed.frame[0], placed.frame[1]
        plane = placed.touch + placed.depth  # n . X of the pressed plane, world
        o = center + r.T @ (placed.origin - center - t)
        touch = press_pad(mesh, o, r.T @ n, pad, 0.001, pad_axis=r.T @ t1)
        if not touch.in_contact:
            continue
        depth = plane - n @ placed.origin - (touch.touch - (r.T @ n) @ o)
        if depth > 0.0:
            total += quadrature_energy(press_pad(mesh, o, r.T @ n, pad, depth, pad_axis=r.T @ t1))
    return total


@pytest.mark.parametrize("k, words", [(0, "out of the pads' grip"), (2, "lets go")])
def test_twist_outs_agree_with_nelder_mead(k, words):
    # The search says the object twists out. Nelder-Mead on the contact energy of fresh
    # pressings (pressed and integrated here) over the motions two opposed pads' pressures
    # resist (the closing translation, the turns about the pad plane's axes through c),
    # from the pose as placed with the turn bounded by 30 degrees, finds the pads letting go
    # of the object: the energy falls to under 1e-3 of the placed, no rest holds it.
    mesh, center, pad, axes = rim_cup_grasps()
    a = axes[k]
    patches = [press_pad(mesh, center + 0.12 * s * a, -s * a, pad, 0.001) for s in (1.0, -1.0)]
    settled = settle(mesh, patches, [Press(pad)] * 2, center, h_max=0.001)
    assert settled.twists_out and words in settled.failure
    n, t1, t2 = patches[0].frame
    e0 = energy_pressed_here(mesh, patches, center, pad, np.eye(3), np.zeros(3))

    def energy(x):  # x: travel in h_max; turns of h_max over 50 mm
        turn = Rotation.from_rotvec(0.001 / 0.05 * (x[1] * t1 + x[2] * t2))
        if turn.magnitude() > math.radians(30):
            return 2.0
        return energy_pressed_here(mesh, patches, center, pad, turn.as_matrix(), 0.001 * x[0] * n) / e0

    best = minimize(energy, np.zeros(3), method="Nelder-Mead",
                    options=dict(maxfev=150, initial_simplex=np.vstack([np.zeros(3), 0.5 * np.eye(3)])))
    assert best.fun < 1e-3


def test_trials_cut_short_change_nothing(tmp_path, monkeypatch):
    # A trial step of the energy search whose first pad alone stores more energy than
    # Armijo's rule allows is given up before the other pads are pressed (the energy only
    # adds up). Brute force: every trial pressed in full gives the same searches, bit for
    # bit, on the duck's grasps whose searches cut trials (twist outs and rests alike).
    from benchmarks.bench_hard import FRANKA_MESHES, franka_job

    job = franka_job(FRANKA_MESHES[0], 400, tmp_path)
    scene = pipeline.scene_for(job)
    scene = replace(scene, contact=scene.contact.model_copy(update={"settle": True}))
    chosen = [c for c in job.candidates if str(c.id) in ("47", "214", "294", "310", "388")]
    moved, cut = settle_module._World.moved, []

    def counted(self, state, step, bound=np.inf):
        out = moved(self, state, step, bound=bound)
        cut.append(out == (None, None))
        return out

    def searches():
        return [pipeline.settle_grasp(scene, c, pipeline.pose_patches(scene, c)[0])[1] for c in chosen]

    monkeypatch.setattr(settle_module._World, "moved", counted)
    short = searches()
    assert sum(cut) >= 20 and any(s.failure is None for s in short) and any(s.twists_out for s in short)
    monkeypatch.setattr(settle_module._World, "moved", lambda self, state, step, bound=np.inf: moved(self, state, step))
    for a, b in zip(short, searches()):
        assert (a.failure, a.iterations, a.residual) == (b.failure, b.iterations, b.residual)
        np.testing.assert_array_equal(a.rotation, b.rotation)
        np.testing.assert_array_equal(a.translation, b.translation)
        assert [p.volume for p in a.patches] == [p.volume for p in b.patches]
