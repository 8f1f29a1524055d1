"""The agreement table of docs/simulate.md: every bundled example held in MuJoCo at 0.9 and
1.1 of its predicted limit, under each candidate's default gravity direction, with the
default drive (``--drive auto``), then the gripper poses again with a servo per pad.

Run from the checkout: ``python docs/simulate_table.py`` prints the Markdown table and the
totals (needs ``pip install 'softgrasp-cli[sim]'``).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from softgrasp_cli.pipeline import contact_patches, pose_patches, prepare
from softgrasp_cli.simulate import load

#: (file, --drive) of each run.
RUNS = (("bar_fig10.yaml", "auto"), ("bottle.yaml", "auto"), ("can_fingers.yaml", "auto"),
        ("bottle_poses.yaml", "auto"), ("bottle_poses.yaml", "independent"))
FOLDER = Path(__file__).resolve().parents[1] / "configs" / "examples"


def closing_share(path, cid, gravity) -> float:
    """|g . n| of the first pad: how much of gravity pulls along the closing axis."""
    jobs, scenes = prepare([path])
    candidate = next(c for c in jobs[0].candidates if c.id == cid)
    scene = scenes[0]
    patches = contact_patches(scene, candidate) if candidate.contacts is not None else pose_patches(scene, candidate)[0]
    return abs(float(np.dot(gravity, patches[0][1])))


def main() -> None:
    check = load()
    rows, records, again = [], [], []
    for name, drive in RUNS:
        path = FOLDER / name
        by_id = {}
        for r in check.simulate([path], drive=drive):
            (records if drive == "auto" else again).append(r)
            by_id.setdefault(r.id, []).append(r)
        for cid, pair in by_id.items():
            below, above = pair
            if below.held is None:
                if drive == "auto":
                    rows.append(f"| {name} | {cid} | {below.status.value}: not simulated | | | | | |")
                continue
            share = closing_share(path, cid, np.array(below.gravity))
            verdict = "agrees" if below.agree and above.agree else "**differs**"
            rows.append(f"| {name} | {cid} | {below.drive} | {below.predicted:.3f} | {share:.2f} | "
                        f"{'held' if below.held else 'slipped'} ({below.moved * 1e3:.3g} mm) | "
                        f"{'held' if above.held else 'slipped'} ({above.moved * 1e3:.3g} mm) | {verdict} |")
    print("| file | candidate | drive | predicted (N) | \\|g . n\\| | at 0.9 | at 1.1 | |")
    print("|---|---|---|---|---|---|---|---|")
    print("\n".join(rows))
    print()
    print("--drive auto:")
    print(check.agreement(records).text())
    print("bottle_poses.yaml with --drive independent:")
    print(check.agreement(again).text())


if __name__ == "__main__":
    main()
