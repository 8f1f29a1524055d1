"""The paper's Tables II and III and Figs. 9 and 10, recomputed with softgrasp (``make figures``).

Writes the PNGs of the sweeps into this folder, and softgrasp's numbers beside the paper's
into the marked block of its README.md. Every number comes from ``softgrasp_cli.sweep``, the library
behind ``softgrasp sweep``; docs/figures/README.md says what matches and why the rest differs.
"""

from __future__ import annotations

import argparse
import json
import tempfile
from pathlib import Path

import trimesh

from softgrasp_cli.render.plots import plot_sweep
from softgrasp_cli.pipeline import score
from softgrasp_cli.sweep import Vary, sweep

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[1]
BOTTLE = ROOT / "configs" / "examples" / "bottle.yaml"
BAR = ROOT / "configs" / "examples" / "bar_fig10.yaml"

#: The block of docs/figures/README.md this script writes.
BEGIN, END = "<!-- numbers: make figures -->", "<!-- /numbers -->"

#: The paper's contact settings of Tables II and VII (mu, f_max in N, h_max in m).
PAPER_CONTACT = {"mu": 0.8, "f_max": 15.0, "h_max": 0.001}

#: The paper gives no size or mass of its cell phone: a phone of its time (m, kg).
PHONE_SIZE = (0.115, 0.0586, 0.0093)
PHONE_MASS = 0.14

#: Table II of the paper: e_n (L, R) in m and contact area (L, R) in m^2.
PAPER_TABLE2 = {
    "PET bottle: 1": (6.941e-3, 8.166e-3, 1.267e-4, 1.534e-4),
    "PET bottle: 2": (1.092e-2, 1.733e-2, 3.741e-4, 4.714e-4),
    "Cell phone": (8.130e-3, 7.661e-3, 2.748e-4, 1.550e-4),
}

#: Table III of the paper: h_max (m), f_max (N), Q (N), e_n (L, R) (m), area (L, R) (m^2).
PAPER_TABLE3 = (
    (0.005, 15, 8.66, 6.34e-3, 6.27e-3, 2.59e-4, 2.84e-4),
    (0.003, 9, 4.31, 5.34e-3, 5.57e-3, 1.95e-4, 2.34e-4),
    (0.001, 3, 0.0, 3.43e-3, 4.00e-3, 9.20e-5, 1.07e-4),
)

#: Fig. 9's sweep, finer than Table III: h_max (m) with f_max = 3000 N/m * h_max, as the paper.
FIG9_H = tuple(round(0.001 + 0.0005 * i, 4) for i in range(9))

#: Fig. 10: the distances of the grasp from the bar's centre of mass, m.
FIG10_D = tuple(round(0.01 * i, 2) for i in range(15))


def phone_file(folder: Path) -> Path:
    """A candidate file of the box the size of a phone, grasped across its width (the
    pads' 30 mm side across the 9.3 mm thickness, so that they overhang its faces)."""
    mesh = trimesh.creation.box(extents=PHONE_SIZE)
    mesh.export(folder / "phone.stl")
    half = PHONE_SIZE[1] / 2
    doc = {
        "version": 1,
        "object": {"name": "phone box", "mesh": "phone.stl", "units": "m", "mass": PHONE_MASS},
        "gripper": {"pad": {"rectangle": [0.02, 0.03]}},
        "contact": dict(PAPER_CONTACT, stiffness=2.0e7, press="depth", gws="linf"),
        "gravity": 9.81,
        "candidates": [{"id": "across", "contacts": [
            {"point": [0.01, -half, 0.0], "normal": [0, 1, 0], "pad_axis": [1, 0, 0]},
            {"point": [0.01, half, 0.0], "normal": [0, -1, 0], "pad_axis": [1, 0, 0]}]}],
    }
    path = folder / "phone.json"
    path.write_text(json.dumps(doc))
    return path


#: Table II's second bottle grasp: the first candidate's pads turned upright (their 30 mm
#: side along the bottle), a larger contact on the same flank.
UPRIGHT = tuple(f"candidates[0].contacts[{k}].pad_axis=[0, 0, 1]" for k in (0, 1))


def one(path, cid, overrides=()):
    """The record of one candidate, its contact set as the paper's (``PAPER_CONTACT``)."""
    settings = [f"contact.{k}={v}" for k, v in PAPER_CONTACT.items()]
    return next(r for r in score([path], [*settings, *overrides]) if r.id == cid)


def deformation_sweep(path, cid, h_values):
    """Table III's sweep: h_max with f_max in proportion (3000 N/m), the rest as the paper."""
    varies = [Vary("contact.h_max", tuple(repr(h) for h in h_values)),
              Vary("contact.f_max", tuple(repr(round(3000.0 * h, 6)) for h in h_values))]
    return [s.record for s in sweep(path, cid, varies, [f"contact.mu={PAPER_CONTACT['mu']}"])]


def bar_sweep(distances):
    """Fig. 10: both contacts of the bar's grasp moved along x together."""
    first = [f"[{d}, 0.05, 0.0]" for d in distances]
    second = [f"[{d}, -0.05, 0.0]" for d in distances]
    varies = [Vary("candidates[0].contacts[0].point", tuple(first)),
              Vary("candidates[0].contacts[1].point", tuple(second))]
    return [s.record for s in sweep(BAR, "d000mm", varies)]


def _fingers(record):
    f1, f2 = record.fingers
    return f1.e_n, f2.e_n, f1.contact_area, f2.contact_area


def _g(v) -> str:
    return f"{v:.3e}"


def table2(phone) -> str:
    rows = {"PET bottle: 1": one(BOTTLE, "high-y"), "PET bottle: 2": one(BOTTLE, "mid-y", UPRIGHT),
            "Cell phone": one(phone, "across")}
    lines = ["| grasp | | e_n L (m) | e_n R (m) | area L (m^2) | area R (m^2) |",
             "|---|---|---|---|---|---|"]
    for name, record in rows.items():
        ours = _fingers(record)
        lines.append(f"| {name} | paper | " + " | ".join(_g(v) for v in PAPER_TABLE2[name]) + " |")
        lines.append(f"| {name} | softgrasp | " + " | ".join(_g(v) for v in ours) + " |")
    return "\n".join(lines)


def table3(path, cid) -> str:
    records = deformation_sweep(path, cid, [row[0] for row in PAPER_TABLE3])
    lines = ["| h_max (m) | f_max (N) | | Q (N) | e_n L (m) | e_n R (m) | area L (m^2) | area R (m^2) |",
             "|---|---|---|---|---|---|---|---|"]
    for row, record in zip(PAPER_TABLE3, records):
        h, f, q, *rest = row
        lines.append(f"| {h} | {f} | paper | {q:.2f} | " + " | ".join(_g(v) for v in rest) + " |")
        lines.append(f"| {h} | {f} | softgrasp | {record.q:.2f} | "
                     + " | ".join(_g(v) for v in _fingers(record)) + " |")
    return "\n".join(lines)


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=HERE, help="folder to write into")
    out = parser.parse_args(argv).out
    out.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as tmp:
        phone = phone_file(Path(tmp))
        t2, t3_bottle, t3_phone = table2(phone), table3(BOTTLE, "mid-y"), table3(phone, "across")
        paper_q = ([r[0] for r in PAPER_TABLE3], [r[2] for r in PAPER_TABLE3])
        for name, what, path, cid in (("fig9_bottle", "bottle", BOTTLE, "mid-y"),
                                      ("fig9_phone", "phone box", phone, "across")):
            plot_sweep(out / f"{name}.png", list(FIG9_H), "contact.h_max (m), f_max = 3000 N/m h_max",
                       deformation_sweep(path, cid, FIG9_H), title=f"Fig. 9 / Table III on the {what}",
                       reference=(*paper_q, "paper, Table III"), dpi=80)
    bar = bar_sweep(FIG10_D)
    plot_sweep(out / "fig10_bar.png", list(FIG10_D), "distance of the grasp from the centre of mass (m)",
               bar, title="Fig. 10: the bar, e_n = 0.1 m", dpi=80)
    q10 = " | ".join(f"{r.q:.2f}" for r in bar)
    tables = (
        f"### Table II (mu = 0.8, f_max = 15 N, h_max = 0.001 m)\n\n{t2}\n\n"
        f"### Table III on the bottle (`mid-y`)\n\n{t3_bottle}\n\n"
        f"### Table III on the phone box (`across`)\n\n{t3_phone}\n\n"
        f"### Fig. 10 (m g = 4.9 N)\n\n| d (m) | " + " | ".join(str(d) for d in FIG10_D) + " |\n"
        "|---|" + "---|" * len(FIG10_D) + f"\n| Q (N) | {q10} |\n")
    readme = out / "README.md"
    if readme.exists():  # the numbers between the markers are this script's, the rest is prose
        text = readme.read_text()
        head, _, rest = text.partition(BEGIN)
        _, _, tail = rest.partition(END)
        readme.write_text(f"{head}{BEGIN}\n{tables}{END}{tail}")
    else:
        print(tables)
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
