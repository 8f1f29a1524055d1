"""Numerical failures are errors, not numbers (issue 10): Qhull failing in
`ferrari_canny`, and the bounds of ``--edges`` and ``--soft-samples``.

Expected values: the epsilon of a coarser sampling, where Qhull's exact hull succeeds, and
the support function of the wrenches (the hull's inradius is at most any support value).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml
from click.testing import CliRunner
from scipy.spatial import QhullError

from softgrasp_cli.cli.main import cli
from softgrasp_cli.cli.score import score as score_command
from softgrasp_cli.pipeline import Comparisons, score
from softgrasp_cli.quality import classical, ferrari_canny
from softgrasp_cli.output.records import Status

ROOT = Path(__file__).resolve().parents[1]
BOTTLE_EXAMPLE = ROOT / "configs" / "examples" / "bottle.yaml"


@pytest.fixture(scope="module")
def mid_y(tmp_path_factory) -> Path:
    """The bottle example's first candidate (two soft pads across the thin side)."""
    doc = yaml.safe_load(BOTTLE_EXAMPLE.read_text())
    doc["object"]["mesh"] = str((BOTTLE_EXAMPLE.parent / doc["object"]["mesh"]).resolve())
    doc["candidates"] = doc["candidates"][:1]
    path = tmp_path_factory.mktemp("fc") / "mid_y.yaml"
    path.write_text(yaml.safe_dump(doc))
    return path


def epsilon(path, samples) -> float:
    (record,) = score([path], compare=Comparisons(ferrari_canny=True, soft_samples=samples))
    assert record.status is Status.OK, record.error
    return record.epsilon


# --------------------------------------------------------------------------------------
# Item 12: a Qhull failure is never an epsilon of 0


def test_epsilon_where_the_exact_hull_fails_is_the_converged_value(mid_y):
    # 150 samples per pad: Qhull's exact hull fails (a topology error, "wide merge"),
    # which was reported as epsilon 0; 100 samples still build exactly
    coarse = epsilon(mid_y, 100)
    fine = epsilon(mid_y, 150)
    assert coarse > 0.02
    assert fine == pytest.approx(coarse, rel=0.03)


def _two_soft_fingers():
    points = np.array([[0.0, -0.03, 0.0], [0.0, 0.03, 0.0]])
    normals = np.array([[0.0, 1.0, 0.0], [0.0, -1.0, 0.0]])
    return dict(points=points, normals=normals, t1=np.tile([1.0, 0.0, 0.0], (2, 1)),
                e_n=np.array([0.005, 0.005]), mu=0.8, center=np.zeros(3), torque_length=0.05)


def test_a_joggled_hull_gives_the_exact_hulls_epsilon(monkeypatch):
    grasp = _two_soft_fingers()
    exact = ferrari_canny(**grasp)
    real = classical.ConvexHull

    def exact_fails(points, qhull_options=None):
        if qhull_options is None:
            raise QhullError("QH6271 qhull topology error (injected)")
        return real(points, qhull_options=qhull_options)

    monkeypatch.setattr(classical, "ConvexHull", exact_fails)
    assert exact > 0.0
    assert ferrari_canny(**grasp) == pytest.approx(exact, rel=1e-6)


def test_epsilon_is_at_most_the_support_in_any_direction():
    grasp = _two_soft_fingers()
    eps = ferrari_canny(**grasp)
    gens = classical._finger_generators(grasp["normals"], grasp["t1"], grasp["e_n"], grasp["mu"], 8, 20)
    wrenches = np.concatenate([
        np.concatenate([f, (np.cross(p, f) + tau[:, None] * n[None]) / grasp["torque_length"]], axis=1)
        for (f, tau), p, n in zip(gens, grasp["points"], grasp["normals"])])
    u = np.random.default_rng(0).normal(size=(2000, 6))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    assert eps <= (wrenches @ u.T).max(axis=0).min() + 1e-12


def test_a_hull_qhull_cannot_build_is_an_error_record(monkeypatch, mid_y):
    def always_fails(points, qhull_options=None):
        raise QhullError("QH6154 qhull precision error (injected)")

    monkeypatch.setattr(classical, "ConvexHull", always_fails)
    with pytest.raises(RuntimeError, match="Qhull cannot build the hull"):
        ferrari_canny(**_two_soft_fingers())
    (record,) = score([mid_y], compare=Comparisons(ferrari_canny=True))
    assert record.status is Status.ERROR
    assert record.epsilon is None and "Qhull cannot build the hull" in record.error


@pytest.mark.parametrize("name,most", [("edges", classical.MAX_EDGES),
                                       ("soft_samples", classical.MAX_SOFT_SAMPLES)])
def test_library_refuses_counts_beyond_the_bound(name, most):
    grasp = _two_soft_fingers()
    assert ferrari_canny(**grasp, **{name: most}) > 0.0
    with pytest.raises(ValueError, match=rf"{name} an integer in \[3, {most}\]"):
        ferrari_canny(**grasp, **{name: most + 1})
    if name == "edges":
        with pytest.raises(ValueError, match=rf"edges an integer in \[3, {most}\]"):
            classical.linearised_quality(**{k: v for k, v in grasp.items() if k != "torque_length"},
                                         f_max=15.0, edges=most + 1)


@pytest.mark.parametrize("option,value", [("--edges", "65"), ("--edges", "100000"),
                                          ("--soft-samples", "201"), ("--soft-samples", "600")])
def test_cli_refuses_counts_beyond_the_bound_as_usage(mid_y, option, value):
    result = CliRunner().invoke(cli, ["score", str(mid_y), "--compare", "ferrari-canny", option, value])
    assert result.exit_code == 2
    assert option in result.stderr and "is not in the range" in result.stderr


def test_cli_bounds_are_the_librarys():
    bounds = {p.name: p.type.max for p in score_command.params if p.name in ("edges", "soft_samples")}
    assert bounds == {"edges": classical.MAX_EDGES, "soft_samples": classical.MAX_SOFT_SAMPLES}
