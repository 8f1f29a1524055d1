"""``softgrasp sweep``: each step is the record of a ``score --set`` run, keys vary in
lockstep, the plot shows q and the m g line, bad sweeps exit 2 naming the option."""

from __future__ import annotations

import csv
import io
import json
import sys
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner
from PIL import Image

from softgrasp_cli.cli.main import cli
from softgrasp_cli.render import plots
from softgrasp_cli.sweep import Vary, axis, key_unit, split_values

ROOT = Path(__file__).resolve().parents[1]
BAR = ROOT / "configs" / "examples" / "bar_fig10.yaml"

#: Distances (m) of the bar's grasp from its centre of mass.
DISTANCES = (0.0, 0.03, 0.06, 0.09, 0.12)


def invoke(*args):
    return CliRunner().invoke(cli, [str(a) for a in args])


def points(k: int, y: float) -> str:
    """``--vary`` of contact ``k`` of the bar's first candidate, moved along x."""
    return f"candidates[0].contacts[{k}].point=" + ",".join(f"[{d}, {y}, 0]" for d in DISTANCES)


def jsonl(text: str) -> list:
    return [json.loads(line) for line in text.splitlines() if line.strip()]


@pytest.fixture(scope="module")
def bar_steps():
    result = invoke("sweep", BAR, "--id", "d000mm", "--format", "jsonl",
                    "--vary", points(0, 0.05), "--vary", points(1, -0.05))
    assert result.exit_code == 0, result.output
    return jsonl(result.stdout)


def test_bar_q_falls_away_from_the_centre_of_mass(bar_steps):
    q = [s["q"] for s in bar_steps]
    assert all(a > b for a, b in zip(q, q[1:])), q  # Fig. 10's trend
    assert q[0] > bar_steps[0]["mg"] > q[-1]  # stable at the centre, not at 12 cm


def test_each_step_is_the_record_of_a_score_set_run(bar_steps):
    for d, step in zip(DISTANCES, bar_steps):
        result = invoke("score", BAR, "--format", "jsonl",
                        "--set", f"candidates[0].contacts[0].point=[{d}, 0.05, 0]",
                        "--set", f"candidates[0].contacts[1].point=[{d}, -0.05, 0]")
        assert result.exit_code == 0, result.output
        alone = jsonl(result.stdout)[0]
        record = {k: v for k, v in step.items() if not k.startswith("candidates[")}
        assert record == alone  # bit for bit: floats read back from the same text


def test_a_step_equals_the_file_own_candidate_at_that_distance(bar_steps):
    result = invoke("score", BAR, "--format", "jsonl")
    own = {r["id"]: r for r in jsonl(result.stdout)}
    assert bar_steps[2]["q"] == own["d060mm"]["q"]
    assert bar_steps[2]["fingers"] == own["d060mm"]["fingers"]


def test_two_keys_vary_in_lockstep_as_leading_columns():
    result = invoke("sweep", BAR, "--id", "d000mm", "--vary", points(0, 0.05), "--vary", points(1, -0.05))
    assert result.exit_code == 0, result.output
    rows = list(csv.reader(io.StringIO(result.stdout)))
    head = rows[0]
    assert head[:3] == ["candidates[0].contacts[0].point", "candidates[0].contacts[1].point", "id"]
    for d, row in zip(DISTANCES, rows[1:]):
        cells = dict(zip(head, row))
        assert json.loads(row[0]) == [d, 0.05, 0] and json.loads(row[1]) == [d, -0.05, 0]
        # the pads pressed where that step put them, both at once
        assert float(cells["cop_x_1"]) == pytest.approx(d, abs=1e-9)
        assert float(cells["cop_x_2"]) == pytest.approx(d, abs=1e-9)
    assert len(rows) == 1 + len(DISTANCES)


def test_h_max_with_f_max_as_table_iii():
    # fixed e_n: the grasp wrench set scales with f_max, so q does; each pad presses h_max
    result = invoke("sweep", BAR, "--id", "d040mm", "--format", "jsonl",
                    "--vary", "contact.h_max=0.001,0.002,0.003", "--vary", "contact.f_max=5,10,15")
    assert result.exit_code == 0, result.output
    steps = jsonl(result.stdout)
    assert [(s["contact.h_max"], s["contact.f_max"]) for s in steps] == [(0.001, 5), (0.002, 10), (0.003, 15)]
    assert [s["fingers"][0]["depth"] for s in steps] == pytest.approx([0.001, 0.002, 0.003], rel=1e-9)
    q = np.array([s["q"] for s in steps])
    assert q / q[0] == pytest.approx([1.0, 2.0, 3.0], rel=1e-6)


def test_q_rises_with_mu():
    result = invoke("sweep", BAR, "--id", "d040mm", "--format", "jsonl", "--vary", "contact.mu=0.2,0.4,0.8,1.2")
    assert result.exit_code == 0, result.output
    q = [s["q"] for s in jsonl(result.stdout)]
    assert all(a < b for a, b in zip(q, q[1:])), q


def test_output_file_and_refusal_to_replace_it(tmp_path):
    out = tmp_path / "steps.jsonl"
    assert invoke("sweep", BAR, "--id", "d000mm", "--vary", "contact.mu=0.5,0.6", "-o", out).exit_code == 0
    steps = jsonl(out.read_text())  # the suffix chose JSON Lines
    assert [s["contact.mu"] for s in steps] == [0.5, 0.6]
    again = invoke("sweep", BAR, "--id", "d000mm", "--vary", "contact.mu=0.5", "-o", out)
    assert again.exit_code == 2 and "--overwrite" in again.output


def _colour_mask(image: np.ndarray, hex_colour: str, tol: int = 40) -> np.ndarray:
    rgb = np.array([int(hex_colour[i:i + 2], 16) for i in (1, 3, 5)])
    return np.abs(image[..., :3].astype(int) - rgb).sum(axis=-1) < tol


def test_plot_shows_q_above_the_mg_line_then_below(tmp_path):
    png = tmp_path / "bar.png"
    result = invoke("sweep", BAR, "--id", "d000mm", "--vary", points(0, 0.05), "--vary", points(1, -0.05),
                    "--plot", png, "-o", tmp_path / "steps.csv")
    assert result.exit_code == 0, result.output
    image = np.asarray(Image.open(png).convert("RGB"))
    q_mask, mg_mask = _colour_mask(image, plots.Q_COLOUR), _colour_mask(image, plots.MG_COLOUR)
    assert q_mask.sum() > 200 and mg_mask.sum() > 100
    # the m g line: dashed and level, so one row holds most of its pixels, spread wide
    row = int(np.argmax(mg_mask.sum(axis=1)))
    cols = np.flatnonzero(mg_mask[row])
    assert cols.max() - cols.min() > 0.5 * image.shape[1]
    # image rows grow downwards: q starts above the line (stable) and ends below it
    q_rows, q_cols = np.nonzero(q_mask)
    span = cols.max() - cols.min()
    left = q_cols < cols.min() + 0.12 * span
    right = q_cols > cols.max() - 0.12 * span
    assert left.sum() > 20 and right.sum() > 20
    assert q_rows[left].max() < row < q_rows[right].min()
    assert not q_mask[-5:].any() and not mg_mask[-5:].any()  # the bottom margin is free of both


def test_plot_without_matplotlib_exits_2(monkeypatch, tmp_path):
    for name in [m for m in sys.modules if m == "matplotlib" or m.startswith("matplotlib.")] or ["matplotlib"]:
        monkeypatch.setitem(sys.modules, name, None)  # an import of it fails
    monkeypatch.delitem(sys.modules, "softgrasp_cli.render.plots")
    monkeypatch.delattr("softgrasp_cli.render.plots")
    result = invoke("sweep", BAR, "--id", "d000mm", "--vary", "contact.mu=0.5", "--plot", tmp_path / "p.png")
    assert result.exit_code == 2, result.output
    assert "pip install 'softgrasp-cli[pictures]'" in result.output
    assert not (tmp_path / "p.png").exists() and result.stdout == ""  # refused before any work


def test_lengths_that_differ_exit_2_naming_the_option():
    result = invoke("sweep", BAR, "--id", "d000mm", "--vary", "contact.h_max=0.001,0.002",
                    "--vary", "contact.f_max=5,10,15")
    assert result.exit_code == 2
    assert "--vary" in result.output and "contact.h_max has 2" in result.output
    assert "contact.f_max has 3" in result.output and result.stdout == ""


def test_unknown_key_exits_2_naming_it():
    result = invoke("sweep", BAR, "--id", "d000mm", "--vary", "contact.muu=0.5,0.6")
    assert result.exit_code == 2
    assert "unknown key 'muu'" in result.output and "contact.mu" in result.output  # the suggestion
    assert str(BAR.name) in result.output


def test_missing_id_exits_2_naming_it():
    result = invoke("sweep", BAR, "--id", "nope", "--vary", "contact.mu=0.5")
    assert result.exit_code == 2
    assert "nope" in result.output and "--id" in result.output and "d000mm" in result.output


def test_a_value_the_file_refuses_is_named():
    result = invoke("sweep", BAR, "--id", "d000mm", "--vary", "contact.mu=0.5,-1")
    assert result.exit_code == 2
    assert "contact.mu" in result.output and result.stdout == ""  # checked before any step


def test_values_split_outside_brackets_and_quotes():
    assert split_values("[0, 0.05, 0],[0.1, 0.05, 0]") == ["[0, 0.05, 0]", "[0.1, 0.05, 0]"]
    assert split_values("'a,b',c,{x: 1, y: 2}") == ["'a,b'", "c", "{x: 1, y: 2}"]
    assert Vary.parse("contact.mu = 0.2, 0.4").texts == ("0.2", "0.4")


def test_units_of_keys_come_from_the_declaration():
    assert key_unit("contact.h_max") == "m" and key_unit("contact.f_max") == "N"
    assert key_unit("contact.mu") is None and key_unit("gravity") == "m/s^2"
    assert key_unit("candidates[0].pose.position") == "m"


def test_axis_of_points_is_the_distance_from_the_first():
    x, label, ticks = axis(Vary("candidates[0].contacts[0].point", ("[0, 0, 0]", "[0.03, 0.04, 0]")))
    assert x == pytest.approx([0.0, 0.05]) and label.endswith("(m)") and ticks is None
    x, label, ticks = axis(Vary("contact.press", ("depth", "force")))
    assert x == [0, 1] and ticks == ["depth", "force"]


def _figures():
    sys.path.insert(0, str(ROOT / "docs" / "figures"))
    try:
        import make_figures
    finally:
        sys.path.pop(0)
    return make_figures


def test_figures_are_small_pngs_and_the_phone_area_is_the_closed_form(tmp_path, capsys):
    figures = _figures()
    figures.main(["--out", str(tmp_path)])
    for name in ("fig9_bottle.png", "fig9_phone.png", "fig10_bar.png"):
        path = tmp_path / name
        assert path.stat().st_size < 150_000
        assert Image.open(path).format == "PNG"
    assert "| Cell phone | softgrasp |" in capsys.readouterr().out  # no README there: printed
    # each pad overhangs the box's 9.3 mm thickness: it covers 20 mm x 9.3 mm of the face
    record = figures.one(figures.phone_file(tmp_path), "across")
    width = figures.PHONE_SIZE[2]
    assert [f.contact_area for f in record.fingers] == pytest.approx([0.02 * width] * 2, rel=1e-8)


def test_a_key_varied_twice_and_an_output_of_another_format_are_refused(tmp_path):
    twice = invoke("sweep", BAR, "--id", "d000mm", "--vary", "contact.mu=0.1", "--vary", "contact.mu=0.2")
    assert twice.exit_code == 2 and "contact.mu varied twice" in twice.output
    parquet = invoke("sweep", BAR, "--id", "d000mm", "--vary", "contact.mu=0.1", "-o", tmp_path / "s.parquet")
    assert parquet.exit_code == 2 and "csv or jsonl" in parquet.output
    assert not (tmp_path / "s.parquet").exists()
    bad = invoke("sweep", BAR, "--id", "d000mm", "--vary", "contact.mu=[1,")
    assert bad.exit_code == 2 and "--vary contact.mu as YAML" in bad.output
