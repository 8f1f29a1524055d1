"""Median time of ``grasp_quality`` on a few two- and three-finger grasps.

``python -m benchmarks.bench_quality [--repeats N]`` prints a table (``make bench`` includes it); ``run()``
returns the figures. Each figure is the median over ``repeats`` calls
(``time.perf_counter``), in milliseconds, of ``grasp_quality`` with the default
``tol=1e-6`` (q and the proven bracket) and, for two fingers, of the general solver
(``softgrasp_cli.quality.general.solve``) on the same grasp (which ``grasp_quality`` uses for three or more
fingers), interleaved in the same run, so that their ratio is fair on a noisy machine.
Besides the hand-made grasps ("2 ..." and "3 ..."), realistic
two-finger grasps ("real ..."): two opposed pads, centres of pressure 2-8 cm apart (a few
mm off the common line for some), pads tilted by a few degrees for some, ``e_n`` 3-10 mm,
the centre of mass up to 5 cm off the grasp line (on it for some), from a fixed seed.
"""

from __future__ import annotations

import statistics
import time

import numpy as np

from softgrasp_cli.quality import general, grasp_quality

MU, F_MAX = 0.8, 15.0


def _grasps():
    """Named grasps: (points (m, 3), normals (m, 3), e_n (m,), center (3,))."""
    x = np.array([1.0, 0.0, 0.0])

    def pair(offset, normal_tilt=(0.0, 0.0, 0.0), e=(0.008, 0.008), center=(0.0, 0.0, 0.0)):
        p = np.array([-0.03 * x + offset, 0.03 * x + offset])
        n = np.array([x + normal_tilt, -x + normal_tilt])
        return p, n / np.linalg.norm(n, axis=1, keepdims=True), np.array(e), np.array(center)

    tri = np.array([[0.03, 0.0, 0.0], [-0.015, 0.026, 0.0], [-0.015, -0.026, 0.0]])
    real = {f"real {k}": g for k, g in enumerate(_realistic(REALISTIC))}
    tri_n = -tri / np.linalg.norm(tri, axis=1, keepdims=True)
    return {
        "2 symmetric (circle)": pair(np.zeros(3)),
        "2 offset across": pair(np.array([0.0, 0.02, 0.0])),
        "2 offset, tilted": pair(np.array([0.004, 0.012, -0.006]), (0.0, 0.1, -0.05), (0.005, 0.011), (0.002, 0.0, 0.001)),
        "2 small pads": pair(np.array([0.0, 0.01, 0.005]), e=(0.002, 0.003)),
        "2 near-symmetric": pair(np.array([0.0, 2e-5, -1e-5]), e=(0.0053, 0.0054)),
        "3 ring": (tri, tri_n, np.full(3, 0.006), np.array([0.0, 0.0, 0.01])),
        "3 ring, offset": (tri + [0.0, 0.0, 0.01], (tri_n + [0.0, 0.0, 0.2]) / np.linalg.norm(tri_n + [0.0, 0.0, 0.2], axis=1, keepdims=True), np.array([0.004, 0.008, 0.012]), np.zeros(3)),
        **real,
    }


#: Number of realistic two-finger grasps in the benchmark.
REALISTIC = 12


def _realistic(count, seed=20240611):
    """Two opposed pads as a parallel-jaw gripper makes them (see the module docstring)."""
    rng = np.random.default_rng(seed)
    out = []
    for k in range(count):
        width = rng.uniform(0.02, 0.08)
        axis = rng.normal(size=3)
        axis /= np.linalg.norm(axis)
        mid = rng.normal(scale=0.05, size=3)
        p = np.stack([mid - 0.5 * width * axis, mid + 0.5 * width * axis])
        if k % 3 == 1:  # centres of pressure off the common normal line
            p += rng.normal(scale=0.002, size=(2, 3))
        n = np.stack([axis, -axis])
        if k % 2 == 1:  # pads tilted by a few degrees
            n = n + rng.normal(scale=0.05, size=(2, 3))
            n /= np.linalg.norm(n, axis=1, keepdims=True)
        e = rng.uniform(0.003, 0.010, size=2)
        perp = rng.normal(size=3)
        perp -= (perp @ axis) * axis
        perp /= np.linalg.norm(perp)
        off = 0.0 if k % 5 == 4 else rng.uniform(0.01, 0.05)  # some on the grasp line
        c = mid + off * perp + rng.uniform(-0.3, 0.3) * width * axis
        out.append((p, n, e, c))
    return out


def _median_ms(fn, repeats):
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return 1e3 * statistics.median(times)


def _general(p, n, e, c, gws):
    """The general solver alone (the two-finger dispatch of grasp_quality bypassed)."""
    return general.solve(p, n, e, c, MU, F_MAX, gws == "l1", 1e-6)


def run(repeats: int = 50) -> dict:
    """Time grasp_quality on each grasp and wire-set.

    Returns
    -------
    figures : dict
        ``{"cases": {name: {gws: {"q": N, "gap": ..., "full_ms": ..., "general_ms": ...,
        "reason": ...}}}, "two_finger_median_ms": {gws: {"full": ..., "general": ...}},
        "realistic_median_ms": ..., "repeats": repeats}``: the two-finger medians over all
        two-finger grasps, the realistic ones over the "real" grasps alone.
    """
    cases = {}
    for name, (p, n, e, c) in _grasps().items():
        cases[name] = {}
        for gws in ("linf", "l1"):
            res = grasp_quality(p, n, e, mu=MU, f_max=F_MAX, center=c, gws=gws)
            calls = [lambda: grasp_quality(p, n, e, mu=MU, f_max=F_MAX, center=c, gws=gws)]
            if len(p) == 2:
                calls.append(lambda: _general(p, n, e, c, gws))
            times = _interleaved_ms(calls, repeats)
            cases[name][gws] = {
                "q": res.q,
                "gap": (res.q_upper - res.q_lower) / res.q if res.q > 0 else 0.0,
                "full_ms": times[0],
                "general_ms": times[1] if len(times) > 1 else None,
                "reason": res.reason,
            }

    def medians(prefixes):
        return {
            gws: {
                key: statistics.median(v[gws][f"{key}_ms"] for k, v in cases.items() if k.startswith(prefixes))
                for key in ("full", "general")
            }
            for gws in ("linf", "l1")
        }

    return {"cases": cases, "two_finger_median_ms": medians(("2 ", "real ")), "realistic_median_ms": medians(("real ",)), "repeats": repeats}


def _interleaved_ms(calls, repeats):
    """Median milliseconds of each call, the calls taking turns."""
    times = [[] for _ in calls]
    for _ in range(repeats):
        for t, fn in zip(times, calls):
            start = time.perf_counter()
            fn()
            t.append(time.perf_counter() - start)
    return [1e3 * statistics.median(t) for t in times]


def print_table(out):
    print(f"{'grasp':24s} {'gws':5s} {'q (N)':>10s} {'gap':>8s} {'ms':>7s} {'general':>8s}  reason")
    for name, per in out["cases"].items():
        for gws, r in per.items():
            general = f"{r['general_ms']:8.2f}" if r["general_ms"] is not None else f"{'':8s}"
            print(f"{name:24s} {gws:5s} {r['q']:10.5f} {r['gap']:8.1e} {r['full_ms']:7.2f} {general}  {r['reason'] or ''}")
    for label, key in (("two-finger", "two_finger_median_ms"), ("realistic two-finger", "realistic_median_ms")):
        for gws, r in out[key].items():
            print(f"{label} median, {gws}: {r['full']:.2f} ms (general solver {r['general']:.2f} ms, x{r['general'] / r['full']:.2f})")


if __name__ == "__main__":
    import argparse

    parser = argparse.ArgumentParser(description="Median time of grasp_quality on a few grasps.")
    parser.add_argument("--repeats", type=int, default=50, help="calls per figure (default 50)")
    print_table(run(parser.parse_args().repeats))
