"""``softgrasp simulate``: MuJoCo holds what softgrasp predicts. The bar of Fig. 10 holds at
0.9 and slips at 1.1 of the closed-form limit, from torsion-free to torsion-limited; so do a
three-finger grasp and a grasp under its worst direction; the runs are deterministic, the
files read back with their formats' own readers, bad options exit 2."""

from __future__ import annotations

import csv
import io
import json
import math
import sys
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest
import trimesh
import yaml
from click.testing import CliRunner

from softgrasp_cli import simulate as simulation
from softgrasp_cli.cli.main import cli

mujoco = pytest.importorskip("mujoco")

from softgrasp_cli.simulate import check, rig as rigs  # noqa: E402 (needs mujoco)

ROOT = Path(__file__).resolve().parents[1]
BAR_MESH = ROOT / "meshes" / "objects" / "bar_300x40x40mm.stl"
BOTTLE = ROOT / "configs" / "examples" / "bottle.yaml"

MU, F_MAX, E_N = 0.8, 15.0, 0.02

#: Offsets d (m) of the bar's grasp from its centre of mass: d / e_n = 0, 1, 5.
OFFSETS = (0.0, 0.02, 0.1)


def invoke(*args):
    return CliRunner().invoke(cli, [str(a) for a in args])


def write(path: Path, doc: dict) -> Path:
    path.write_text(yaml.safe_dump(doc))
    return path


@pytest.fixture(scope="module")
def bar(tmp_path_factory) -> Path:
    """The Fig. 10 bar gripped at each offset along it, gravity across the offset in the
    pad plane, e_n fixed."""
    contacts = lambda d: [{"point": [d, 0.05, 0.0], "normal": [0, -1, 0]},
                          {"point": [d, -0.05, 0.0], "normal": [0, 1, 0]}]
    doc = {"version": 1, "object": {"mesh": str(BAR_MESH), "mass": 0.5},
           "gripper": {"pad": {"rectangle": [0.02, 0.02]}},
           "contact": {"mu": MU, "f_max": F_MAX, "h_max": 0.001, "e_n": E_N}, "gravity": 9.8,
           "candidates": [{"id": f"d{k}", "contacts": contacts(d), "gravity_direction": [0, 0, -1]}
                          for k, d in enumerate(OFFSETS)]}
    return write(tmp_path_factory.mktemp("bar") / "bar.yaml", doc)


@pytest.fixture(scope="module")
def three(tmp_path_factory) -> Path:
    """Three round pads at 120 degrees around a cylinder's middle."""
    folder = tmp_path_factory.mktemp("three")
    trimesh.creation.cylinder(radius=0.03, height=0.1, sections=64).export(folder / "cylinder.stl")
    contacts = []
    for angle in np.radians([90.0, 210.0, 330.0]):
        radial = np.array([np.cos(angle), np.sin(angle), 0.0])
        contacts.append({"point": (0.03 * radial).tolist(), "normal": (-radial).tolist(), "pad_axis": [0, 0, 1]})
    doc = {"version": 1, "object": {"mesh": "cylinder.stl", "mass": 0.3},
           "gripper": {"pad": {"circle": 0.006}}, "contact": {"mu": 0.5, "f_max": 10.0, "h_max": 0.001},
           "candidates": [{"id": "axial", "contacts": contacts, "gravity_direction": [0, 0, -1]},
                          {"id": "worst", "contacts": contacts}]}
    return write(folder / "three.yaml", doc)


def by_factor(records) -> dict:
    return {(r.id, r.factor): r for r in records}


def test_bar_holds_below_and_slips_above_the_closed_form(bar):
    records = by_factor(check.simulate([bar]))
    for k, d in enumerate(OFFSETS):
        limit = 2 * MU * F_MAX / math.sqrt(1 + (d / E_N) ** 2)
        below, above = records[(f"d{k}", 0.9)], records[(f"d{k}", 1.1)]
        assert below.predicted == pytest.approx(limit, rel=1e-6)
        assert below.gravity == (0.0, 0.0, -1.0)
        assert below.weight == pytest.approx(0.9 * limit, rel=1e-12)
        assert below.held and below.agree and below.moved < 1e-5
        assert not above.held and above.agree and above.moved > 10 * below.moved


def test_three_fingers_hold_their_limit(three):
    records = by_factor(check.simulate([three]))
    # gravity along the axis: each pad's friction mu f_max carries a third
    assert records[("axial", 0.9)].predicted == pytest.approx(3 * 0.5 * 10.0, rel=1e-5)
    for cid in ("axial", "worst"):
        assert records[(cid, 0.9)].held and not records[(cid, 1.1)].held
        assert records[(cid, 0.9)].drive == "independent"


def test_worst_direction_is_the_records(bottle_worst):
    record, checks = bottle_worst
    assert [c.factor for c in checks] == [0.9, 1.1]
    for c in checks:
        assert c.gravity == pytest.approx(record.worst_gravity, abs=0)
        assert c.predicted == record.q
    assert checks[0].held and not checks[1].held


@pytest.fixture(scope="module")
def bottle_worst():
    from softgrasp_cli.pipeline import prepare, score_candidate

    jobs, scenes = prepare([BOTTLE])
    candidate = next(c for c in jobs[0].candidates if c.id == "mid-y")
    record = score_candidate(scenes[0], candidate)
    return record, list(check.simulate([BOTTLE], ids=["mid-y"], gravity=check.WORST))


def test_a_given_direction_is_predicted_by_max_weight(bar):
    # gravity along the bar, -x: the pads' friction again, torsion-free whatever d
    records = list(check.simulate([bar], ids=["d2"], gravity=(-2.0, 0.0, 0.0)))  # normalised
    assert records[0].predicted == pytest.approx(2 * MU * F_MAX, rel=1e-6)
    assert records[0].held and not records[1].held


def test_same_input_same_records(three):
    first = list(check.simulate([three], factors=(0.9, 1.1)))
    assert first == list(check.simulate([three], factors=(0.9, 1.1)))


def test_not_ok_candidates_are_reported_not_simulated():
    records = list(check.simulate([ROOT / "configs" / "examples" / "bottle_poses.yaml"], ids=["above-cap"]))
    assert [r.held for r in records] == [None, None]
    assert all(r.status.value == "no_contact" and "not simulated" in r.reason for r in records)


@pytest.mark.parametrize("suffix", [".csv", ".json", ".jsonl", ".parquet"])
def test_files_read_back(bar, tmp_path, suffix):
    out = tmp_path / f"checks{suffix}"
    result = invoke("simulate", bar, "--id", "d1", "--factors", "0.8,1.2", "-o", out)
    assert result.exit_code == 0, result.output
    if suffix == ".csv":
        rows = list(csv.DictReader(io.StringIO(out.read_text())))
    elif suffix == ".json":
        rows = json.loads(out.read_text())
    elif suffix == ".jsonl":
        rows = [json.loads(line) for line in out.read_text().splitlines()]
    else:
        rows = pq.read_table(out).to_pylist()
    assert [str(r["factor"]) for r in rows] == ["0.8", "1.2"]
    held = [r["held"] for r in rows]
    assert held == (["true", "false"] if suffix == ".csv" else [True, False])
    limit = 2 * MU * F_MAX / math.sqrt(2.0)
    assert float(rows[0]["predicted"]) == pytest.approx(limit, rel=1e-6)
    assert float(rows[1]["weight"]) == pytest.approx(1.2 * limit, rel=1e-6)


def test_summary_counts_agreement(bar):
    result = CliRunner().invoke(cli, ["simulate", str(bar), "--summary", "-o", "/dev/null"])
    assert result.exit_code == 0, result.output
    assert "held 3 of 3" in result.stderr and "slipped 3 of 3" in result.stderr


@pytest.mark.parametrize("args, says", [
    (["--id", "nope"], "--id: no candidate 'nope'"),
    (["--factors", "0.9,x"], "'--factors'"),
    (["--factors", "0.9,-1"], "'--factors'"),
    (["--gravity", "0,0,0"], "--gravity"),
    (["--gravity", "down"], "'--gravity'"),
])
def test_bad_options_exit_2(bar, args, says):
    result = CliRunner().invoke(cli, ["simulate", str(bar), *args])
    assert result.exit_code == 2
    assert says in result.output + result.stderr
    if args[0] == "--id":
        assert str(bar) in result.stderr


def test_without_mujoco_exit_2_naming_the_extra(bar, monkeypatch):
    monkeypatch.setitem(sys.modules, "mujoco", None)
    monkeypatch.delitem(sys.modules, "softgrasp_cli.simulate.engine")
    monkeypatch.delattr(simulation, "engine")
    result = CliRunner().invoke(cli, ["simulate", str(bar)])
    assert result.exit_code == 2
    assert "pip install 'softgrasp-cli[sim]'" in result.stderr


def test_inertia_of_a_box_is_the_closed_form():
    box = trimesh.creation.box((0.3, 0.04, 0.02))
    expected = 0.5 / 12 * np.diag([0.04**2 + 0.02**2, 0.3**2 + 0.02**2, 0.3**2 + 0.04**2])
    for watertight in (True, False):  # the solid mesh, and the bounding box it equals
        got = rigs.inertia(box.vertices, box.faces, watertight, 0.5, [0, 0, 0])
        np.testing.assert_allclose(got, expected, rtol=1e-12, atol=1e-15)
    # about a point off the centroid: the parallel-axis rule
    shifted = rigs.inertia(box.vertices, box.faces, True, 0.5, [0.1, 0, 0])
    np.testing.assert_allclose(shifted, expected + 0.5 * np.diag([0, 0.01, 0.01]), rtol=1e-12, atol=1e-15)


def test_the_model_holds_the_contact_parameters():
    fingers = (rigs.Finger((0, 0.02, 0), (0, -1, 0), (1, 0, 0), 0.01),
               rigs.Finger((0, -0.02, 0), (0, 1, 0), (1, 0, 0), 0.0))
    for coupled in (False, True):
        rig = rigs.Rig(0.5, (0, 0, 0), tuple(map(tuple, np.eye(3) * 1e-3)), fingers, 0.7, 12.0, coupled)
        model = mujoco.MjModel.from_xml_string(rigs.mjcf(rig))
        np.testing.assert_allclose(model.pair_friction[0, :3], [0.7, 0.7, 0.7 * 0.01])
        assert list(model.pair_dim) == [4, 3]  # a point contact has no torsion
        assert model.nu == (1 if coupled else 2)
        np.testing.assert_allclose(model.actuator_forcerange, [[-12.0, 12.0]] * model.nu)
        assert model.body("object").mass[0] == 0.5


def test_l1_is_one_mechanism_holding_half(bar):
    # sum f_n <= f_max: each pad presses f_max / 2, so the limit is half of linf's
    records = by_factor(check.simulate([bar], overrides=["contact.gws=l1"]))
    for k, d in enumerate(OFFSETS):
        below, above = records[(f"d{k}", 0.9)], records[(f"d{k}", 1.1)]
        assert below.predicted == pytest.approx(MU * F_MAX / math.sqrt(1 + (d / E_N) ** 2), rel=1e-6)
        assert below.drive == "coupled"
        assert below.held and not above.held


def test_a_coupled_pair_cannot_shift_its_forces(bar):
    # gravity along the closing axis: a servo per pad holds up to f_max (one pad's force
    # falls), one mechanism presses both equally and holds nothing there
    for drive, held in (("independent", True), ("coupled", False)):
        records = list(check.simulate([bar], ids=["d0"], factors=(0.5,), gravity=(0.0, 1.0, 0.0), drive=drive))
        assert records[0].predicted == pytest.approx(F_MAX, rel=1e-6)
        assert records[0].held is held and records[0].agree is held


def test_a_bad_file_exits_2_naming_it(tmp_path):
    bad = write(tmp_path / "bad.yaml", {"version": 1, "object": {"mesh": "missing.stl", "mass": 0.5},
                                         "candidates": []})
    result = CliRunner().invoke(cli, ["simulate", str(bad), "-o", str(tmp_path / "out.csv")])
    assert result.exit_code == 2
    assert str(bad) in result.stderr and "object.mesh" in result.stderr
    assert not (tmp_path / "out.csv").exists()  # nothing written before the files are checked
