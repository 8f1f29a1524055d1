"""Median time of ``grasp_quality`` on a few two- and three-finger grasps.

``python -m benchmarks.bench_quality`` prints a table; ``run()`` returns the figures. Each
figure is the median over ``repeats`` calls (``time.perf_counter``), in milliseconds, for
the default ``tol=1e-6`` (q and the proven bracket) and for ``tol=1`` (q alone, to the same
accuracy, without refining the lower bound).
"""

from __future__ import annotations

import statistics
import time

import numpy as np

from softgrasp_cli.quality import grasp_quality

MU, F_MAX = 0.8, 15.0


def _grasps():
    """Named grasps: (points (m, 3), normals (m, 3), e_n (m,), center (3,))."""
    x = np.array([1.0, 0.0, 0.0])

    def pair(offset, normal_tilt=(0.0, 0.0, 0.0), e=(0.008, 0.008), center=(0.0, 0.0, 0.0)):
        p = np.array([-0.03 * x + offset, 0.03 * x + offset])
        n = np.array([x + normal_tilt, -x + normal_tilt])
        return p, n / np.linalg.norm(n, axis=1, keepdims=True), np.array(e), np.array(center)

    tri = np.array([[0.03, 0.0, 0.0], [-0.015, 0.026, 0.0], [-0.015, -0.026, 0.0]])
    tri_n = -tri / np.linalg.norm(tri, axis=1, keepdims=True)
    return {
        "2 symmetric (circle)": pair(np.zeros(3)),
        "2 offset across": pair(np.array([0.0, 0.02, 0.0])),
        "2 offset, tilted": pair(np.array([0.004, 0.012, -0.006]), (0.0, 0.1, -0.05), (0.005, 0.011), (0.002, 0.0, 0.001)),
        "2 small pads": pair(np.array([0.0, 0.01, 0.005]), e=(0.002, 0.003)),
        "3 ring": (tri, tri_n, np.full(3, 0.006), np.array([0.0, 0.0, 0.01])),
        "3 ring, offset": (tri + [0.0, 0.0, 0.01], (tri_n + [0.0, 0.0, 0.2]) / np.linalg.norm(tri_n + [0.0, 0.0, 0.2], axis=1, keepdims=True), np.array([0.004, 0.008, 0.012]), np.zeros(3)),
    }


def _median_ms(fn, repeats):
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return 1e3 * statistics.median(times)


def run(repeats: int = 50) -> dict:
    """Time grasp_quality on each grasp and wire-set.

    Returns
    -------
    figures : dict
        ``{"cases": {name: {gws: {"q": N, "full_ms": ..., "q_only_ms": ..., "reason": ...}}},
        "two_finger_median_ms": {gws: {"full": ..., "q_only": ...}}, "repeats": repeats}``.
    """
    cases = {}
    for name, (p, n, e, c) in _grasps().items():
        cases[name] = {}
        for gws in ("linf", "l1"):
            res = grasp_quality(p, n, e, mu=MU, f_max=F_MAX, center=c, gws=gws)
            full = _median_ms(lambda: grasp_quality(p, n, e, mu=MU, f_max=F_MAX, center=c, gws=gws), repeats)
            fast = _median_ms(lambda: grasp_quality(p, n, e, mu=MU, f_max=F_MAX, center=c, gws=gws, tol=1.0), repeats)
            cases[name][gws] = {
                "q": res.q,
                "gap": (res.q_upper - res.q_lower) / res.q if res.q > 0 else 0.0,
                "full_ms": full,
                "q_only_ms": fast,
                "reason": res.reason,
            }
    two = {
        gws: {
            key: statistics.median(v[gws][f"{key}_ms"] for k, v in cases.items() if k.startswith("2 "))
            for key in ("full", "q_only")
        }
        for gws in ("linf", "l1")
    }
    return {"cases": cases, "two_finger_median_ms": two, "repeats": repeats}


if __name__ == "__main__":
    out = run()
    print(f"{'grasp':24s} {'gws':5s} {'q (N)':>10s} {'gap':>8s} {'full ms':>8s} {'q-only ms':>9s}  reason")
    for name, per in out["cases"].items():
        for gws, r in per.items():
            print(f"{name:24s} {gws:5s} {r['q']:10.5f} {r['gap']:8.1e} {r['full_ms']:8.2f} {r['q_only_ms']:9.2f}  {r['reason'] or ''}")
    for gws, r in out["two_finger_median_ms"].items():
        print(f"two-finger median, {gws}: full {r['full']:.2f} ms, q only {r['q_only']:.2f} ms")
