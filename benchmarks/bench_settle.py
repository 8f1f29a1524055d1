"""Settled contact on random grasps of real and synthetic objects (docs/quality.md "Settled
contact"): how many settle, twist out (and why) or fail to converge, how far the objects turn,
and the cost per candidate settled against unsettled (medians of several runs of the same
batch): per grasp that settles, per twist out, and over the batch (every candidate, and the
candidates that touch).

    python -m benchmarks.bench_settle [cup] [duck] [bottle] [--repeats N] [--limit N]
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from collections import Counter
from dataclasses import replace
from pathlib import Path

import numpy as np

from benchmarks import meshes, shapes
from benchmarks.bench_hard import FRANKA_MESHES, antipodal_grasps, contact_job, franka_job
from softgrasp_cli.input import InputError
from softgrasp_cli.pipeline import prepare, prepare_scenes, score_candidate

ROOT = Path(__file__).resolve().parents[1]

#: Why a grasp twists out, from its reason's words (docs/quality.md "Settled contact").
TRIGGERS = {"unstable": "saddle", "lets go": "lets_go", "lose contact": "contact_or_travel",
            "grip": "squeeze", "turn": "rotation"}


def trigger(reason: str) -> str:
    """The kind of a ``would twist out`` reason."""
    return next((kind for words, kind in TRIGGERS.items() if words in reason), "other")


def _run(scene, candidates):
    """Per candidate: seconds and record."""
    times, records = [], []
    for c in candidates:
        t0 = time.perf_counter()
        records.append(score_candidate(scene, c))
        times.append(time.perf_counter() - t0)
    return np.array(times), records


def case(name: str, job, repeats: int, limit: int | None) -> dict:
    """One batch scored unsettled and settled, ``repeats`` times each, interleaved."""
    scene = prepare_scenes([job])[0]
    on = replace(scene, contact=scene.contact.model_copy(update={"settle": True}))
    candidates = [c for c in job.candidates if not isinstance(c, InputError)][:limit]
    t_off, t_on = [], []
    for _ in range(repeats):
        dt, off = _run(scene, candidates)
        t_off.append(dt)
        dt, settled = _run(on, candidates)
        t_on.append(dt)
    t_off, t_on = np.median(t_off, axis=0), np.median(t_on, axis=0)  # per candidate over the runs
    touched = np.array([a.status.value == "ok" for a in off])  # scored unsettled: the pads touch
    code = [b.reason_code.value if b.reason_code else "-" for b in settled]
    ended = np.array([c in ("would_twist_out", "settle_not_converged") for c in code])
    rest = touched & ~ended
    codes = Counter(c for c, t in zip(code, touched) if t)
    triggers = Counter(trigger(b.reason) for b, c in zip(settled, code) if c == "would_twist_out")
    twist, failed = codes.get("would_twist_out", 0), codes.get("settle_not_converged", 0)
    angles = np.degrees([b.settle_angle for b, r in zip(settled, rest) if r and b.settle_angle is not None])
    touching = int(touched.sum())
    row = dict(candidates=len(candidates), touching=touching, settled=touching - twist - failed,
               twist_out=twist, not_converged=failed, triggers=dict(sorted(triggers.items())),
               angle_deg_median=float(np.median(angles)) if len(angles) else None,
               angle_deg_max=float(angles.max()) if len(angles) else None,
               ms_off=1e3 * float(t_off.mean()), ms_on=1e3 * float(t_on.mean()),
               ratio_batch=float(t_on.sum() / t_off.sum()),
               ratio_touching=float(t_on[touched].sum() / t_off[touched].sum()) if touched.any() else None,
               ratio_settled_median=float(np.median(t_on[rest] / t_off[rest])) if rest.any() else None,
               ratio_twist_out_median=float(np.median(t_on[ended] / t_off[ended])) if ended.any() else None)
    print(name, json.dumps(row), flush=True)
    return row


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("cases", nargs="*", default=["cup", "duck", "bottle"])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--limit", type=int, default=None)
    args = parser.parse_args(argv)
    work = Path(tempfile.gettempdir()) / "softgrasp-bench-settle"
    work.mkdir(exist_ok=True)
    if "cup" in args.cases:
        cup = shapes.cup(noise=1e-4, seed=1)
        path = meshes.write(cup, work, "cup-130k")
        case("cup", contact_job(path, antipodal_grasps(cup.center_mass, 100), float(cup.mass)),
             args.repeats, args.limit)
    if "duck" in args.cases:
        case("duck", franka_job(FRANKA_MESHES[0], 400, work), args.repeats, args.limit)
    if "bottle" in args.cases:
        jobs, _ = prepare([str(ROOT / "configs" / "examples" / "bottle.yaml")], meshes=False)
        case("bottle", jobs[0], args.repeats, args.limit)


if __name__ == "__main__":
    main()
