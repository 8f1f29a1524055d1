"""The pipeline's own outputs beside Q: max weight along a direction, comparison measures."""

from __future__ import annotations

import math

import pytest
import trimesh

from softgrasp_cli.input import job_from_mapping
from softgrasp_cli.pipeline import Comparisons, prepare_scenes, score_jobs

MU, F_MAX = 0.8, 15.0


@pytest.fixture(scope="module")
def box_path(tmp_path_factory):
    path = tmp_path_factory.mktemp("box") / "box.stl"
    trimesh.creation.box([0.06, 0.06, 0.06]).export(path)
    return path


def job(box_path, candidates):
    return job_from_mapping({
        "version": 1,
        "object": {"mesh": str(box_path), "units": "m", "mass": 0.5},
        "gripper": {"pad": {"rectangle": [0.02, 0.02]}},
        "contact": {"mu": MU, "f_max": F_MAX, "h_max": 0.001},
        "candidates": candidates,
    }, source="test", base_dir=box_path.parent)


def opposed(**extra):
    # two pads on the +-y faces, symmetric about the centre of mass (the origin)
    return {"contacts": [{"point": [0, 0.1, 0], "normal": [0, -1, 0]},
                         {"point": [0, -0.1, 0], "normal": [0, 1, 0]}], **extra}


def score(box_path, candidates, compare=Comparisons()):
    jobs = [job(box_path, candidates)]
    return list(score_jobs(jobs, scenes=prepare_scenes(jobs, compare=compare), compare=compare))


def test_max_weight_along_the_grasp_axis_is_f_max(box_path):
    # gravity along the axis: one pad pushes f_max, the other nothing; no friction, no moment
    (rec,) = score(box_path, [{"id": "axis", **opposed(gravity_direction=[0, 1, 0])}])
    assert rec.max_weight == pytest.approx(F_MAX, rel=1e-6)
    assert rec.q == pytest.approx(MU * F_MAX / math.sqrt(MU**2 + 0.25), rel=1e-6)


def test_max_weight_at_the_worst_direction_is_q(box_path):
    (first,) = score(box_path, [{"id": "a", **opposed()}])
    assert first.max_weight is None
    (rec,) = score(box_path, [{"id": "a", **opposed(gravity_direction=list(first.worst_gravity))}])
    assert rec.max_weight == pytest.approx(first.q, rel=1e-6)


def test_comparison_measures_sit_below_q(box_path):
    coarse = score(box_path, [{"id": "a", **opposed()}], Comparisons(linearised=True, ferrari_canny=True, edges=4))[0]
    fine = score(box_path, [{"id": "a", **opposed()}], Comparisons(linearised=True, edges=32))[0]
    assert fine.epsilon is None and coarse.epsilon is not None and coarse.epsilon >= 0.0
    # inner polyhedral approximations of the ellipsoids: below Q, approaching it
    assert coarse.q_linearised <= fine.q_linearised <= coarse.q * (1 + 1e-9)
    assert fine.q_linearised > 0.95 * fine.q


def test_no_contact_holds_no_weight(box_path):
    far = {"contacts": [{"point": [0.5, 0.1, 0], "normal": [0, -1, 0]},
                        {"point": [0, -0.1, 0], "normal": [0, 1, 0]}], "gravity_direction": [0, 0, -1]}
    (rec,) = score(box_path, [{"id": "miss", **far}])
    assert rec.status.value == "no_contact" and rec.max_weight == 0.0 and rec.q == 0.0
    assert rec.fingers[0].e_n == 0.0 and rec.fingers[0].contact_area == 0.0
