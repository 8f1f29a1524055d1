"""Accepted extremes (issue 10 item 11): every physical scalar of a candidate file is
bounded to a range the numerics honour, and the quality facade rejects length ratios its
solvers do not resolve, instead of returning a confident wrong q.

Expected values: the closed form for two opposed pads symmetric about the centre of mass,
``Q = mu f_max / sqrt(mu^2 + 1/4)`` whatever e_n (derived in tests/test_quality.py).
"""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from softgrasp_cli.input import InputError, load_job
from softgrasp_cli.input.fields import CENTER_REACH, RANGES
from softgrasp_cli.pipeline import scene_for
from softgrasp_cli.quality import grasp_quality, max_weight
from softgrasp_cli.quality.measure import E_N_SPREAD, REACH_SPREAD

MU, FMAX, A = 0.8, 15.0, 0.03
POINTS = np.array([[-A, 0.0, 0.0], [A, 0.0, 0.0]])
NORMALS = np.array([[1.0, 0.0, 0.0], [-1.0, 0.0, 0.0]])
SYMMETRIC = MU * FMAX / np.sqrt(MU**2 + 0.25)  # 12.72 N


def quality(e, center=(0.0, 0.0, 0.0)):
    return grasp_quality(POINTS, NORMALS, [e, e], mu=MU, f_max=FMAX, center=np.array(center))


# --------------------------------------------------------------------------------------
# The facade


@pytest.mark.parametrize("e", [1e-4, 0.01, 1.0, E_N_SPREAD * 2 * A])
def test_e_n_up_to_the_bound_gives_the_closed_form(e):
    q = quality(e)
    assert abs(q.q - SYMMETRIC) / SYMMETRIC < 1e-6
    assert q.q_lower <= SYMMETRIC * (1 + 1e-9) and q.q_upper >= SYMMETRIC * (1 - 1e-9)


@pytest.mark.parametrize("e", [1e5, 1e10])  # gave q = f_max = 15 N with a closed bracket
def test_e_n_beyond_the_bound_is_rejected(e):
    with pytest.raises(ValueError, match="e_n at most 1000 times the contacts' spread"):
        quality(e)
    with pytest.raises(ValueError, match="e_n at most"):
        max_weight(np.array([0.0, 0.0, -1.0]), POINTS, NORMALS, [e, e], mu=MU, f_max=FMAX,
                   center=np.zeros(3))


@pytest.mark.parametrize("y", [1e3, 1e155])  # 1e155 gave q = 15 N, stable
def test_far_centre_of_mass_is_rejected(y):
    assert y > REACH_SPREAD * 2 * A
    with pytest.raises(ValueError, match="centre of mass within 10000 times"):
        quality(0.01, (0.0, y, 0.0))
    with pytest.raises(ValueError, match="centre of mass within"):
        max_weight(np.array([0.0, 0.0, -1.0]), POINTS, NORMALS, [0.01, 0.01], mu=MU,
                   f_max=FMAX, center=np.array([0.0, y, 0.0]))


def test_degenerate_grasp_is_not_rejected():
    # point contacts on one line hold nothing, however far the centre: q = 0, no error
    q = grasp_quality(POINTS, NORMALS, [0.0, 0.0], mu=MU, f_max=FMAX,
                      center=np.array([0.0, 1e155, 0.0]))
    assert q.q == 0.0
    assert np.all(np.isfinite(q.worst_gravity))


# --------------------------------------------------------------------------------------
# The candidate file


@pytest.fixture
def folder(tmp_path):
    box = trimesh.creation.box([0.06, 0.04, 0.10])
    (tmp_path / "box.stl").write_bytes(box.export(file_type="stl"))
    return tmp_path


def candidate_file(folder, obj="", contact="", top="", mass="0.3"):
    text = f"""version: 1
object:
  mesh: box.stl
  mass: {mass}
{obj}gripper:
  pad: {{circle: 0.01}}
{contact}{top}candidates:
  - id: a
    contacts:
      - {{point: [-0.03, 0, 0], normal: [1, 0, 0]}}
      - {{point: [0.03, 0, 0], normal: [-1, 0, 0]}}
"""
    path = folder / "in.yaml"
    path.write_text(text)
    return path


@pytest.mark.parametrize("key, value, field", [
    ("mass", "1e308", "object.mass"), ("mass", "1e-9", "object.mass"),
    ("gravity", "1e308", "gravity"), ("mu", "1e6", "contact.mu"),
    ("f_max", "1e300", "contact.f_max"), ("h_max", "1e3", "contact.h_max"),
    ("stiffness", "1e300", "contact.stiffness"), ("e_n", "1e10", "contact.e_n"),
])
def test_scalars_beyond_their_range_are_rejected(folder, key, value, field):
    low, high, unit = RANGES[key]
    part = {"mass": dict(mass=value), "gravity": dict(top=f"gravity: {value}\n")}.get(
        key, dict(contact=f"contact:\n  {key}: {value}\n"))
    path = candidate_file(folder, **part)
    with pytest.raises(InputError) as err:
        load_job(path)
    assert err.value.field == field
    assert f"must be from {low:g} to {high:g}" in str(err.value)


def test_mass_times_gravity_stays_finite(folder):
    # the largest mass and gravity accepted: m g is a number, not inf
    high = RANGES["mass"][1] * RANGES["gravity"][1]
    assert np.isfinite(high)
    path = candidate_file(folder, top=f"gravity: {RANGES['gravity'][1]:g}\n",
                          mass=f"{RANGES['mass'][1]:g}")
    job = load_job(path)
    assert job.object.mass * job.gravity == high


@pytest.mark.parametrize("com", ["[0, 1e155, 0]", "[0, 1.0, 0]"])
def test_centre_of_mass_far_from_the_mesh_is_rejected(folder, com):
    # the box's half diagonal is 0.0608 m: 1 m is 16 of them, 1e155 m overflows a square
    path = candidate_file(folder, obj=f"  center_of_mass: {com}\n")
    job = load_job(path)
    with pytest.raises(InputError) as err:
        scene_for(job)
    assert err.value.field == "object.center_of_mass"
    assert f"within {CENTER_REACH:g} times the mesh's half diagonal" in str(err.value)


def test_centre_of_mass_near_the_mesh_is_kept(folder):
    path = candidate_file(folder, obj="  center_of_mass: [0.0, 0.01, 0.0]\n")
    scene = scene_for(load_job(path))
    assert scene.center_of_mass.tolist() == [0.0, 0.01, 0.0]


def test_a_grasp_beyond_the_solvers_range_is_an_invalid_candidate_not_an_internal_error(tmp_path):
    # a 0.5 mm cube pinched by two pads with e_n fixed at 1 m: e_n is 2,000 times the
    # contacts' spread, beyond what the solver honours (E_N_SPREAD)
    import json

    import trimesh

    from softgrasp_cli import score
    from softgrasp_cli.errors import OutOfRange
    from softgrasp_cli.reasons import Reason

    trimesh.creation.box(extents=[5e-4] * 3).export(tmp_path / "cube.stl")
    doc = {"version": 1, "object": {"mesh": "cube.stl", "mass": 1e-4},
           "contact": {"e_n": 1.0, "h_max": 1e-5}, "gripper": {"pad": {"rectangle": [2e-4, 2e-4]}},
           "candidates": [{"id": "pinch", "contacts": [
               {"point": [-1e-3, 0, 0], "normal": [1, 0, 0]}, {"point": [1e-3, 0, 0], "normal": [-1, 0, 0]}]}]}
    (tmp_path / "c.json").write_text(json.dumps(doc))
    record, = score([tmp_path / "c.json"])
    assert record.reason_code is Reason.INVALID_INPUT, record
    assert "candidate pinch" in record.error and "e_n" in record.error
    assert issubclass(OutOfRange, ValueError)
