"""The per-grasp arrays of the general solver and the exact dual function ``H``
(docs/quality.md, "The dual function")."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ...tolerances import TINY

#: Ridge (relative to the trace) on the normal equations of the first lam: the moment rows
#: may be rank-deficient (point contacts, contacts on a line).
LAM0_RIDGE = 1e-12

#: Finger states at an exact optimum: idle (f_n = 0), at its bound (linf f_n = f_max) and
#: free (linf 0 < f_n < f_max with g = 0; l1 attaining the common maximum g = t).
IDLE, AT_BOUND, FREE = 0, 1, 2


@dataclass(frozen=True, slots=True)
class Grasp:
    """Per-grasp constant arrays of the dual function.

    ``G[i]`` (4, 6) maps a dual direction ``(u, lam / length)`` to finger ``i``'s
    ``(c_n, c_t1, c_t2, e_n c_tau)``; its transpose maps ``(f_n, f_t1, f_t2, tau / e_n)`` to
    the wrench ``(f, ((p - c) x f + tau n) / length)``.
    """

    G: np.ndarray  # (m, 4, 6)
    Gt: np.ndarray  # (6, 4m)
    Gf: np.ndarray  # (4m, 6)
    GtG: np.ndarray  # (m, 6, 6): per finger, the friction rows' G^T G (its Hessians' constant part)
    pin_w: np.ndarray  # (m, 3) bool: friction components that do not exist (e_n = 0 torsion)
    lam0: np.ndarray  # (3, 3): a first lam for u, lam0 @ u, least squares over the rows of G
    m: int
    mu: float
    f_max: float
    l1: bool
    length: float


def make_grasp(points, normals, t1, e_n, center, mu, f_max, l1) -> Grasp:
    """`Grasp` of checked arrays (see `softgrasp_cli.quality.grasp_quality`), ``t1`` (m, 3)
    unit pad axes orthogonal to the normals."""
    r = points - center
    length = max(float(np.max(np.linalg.norm(r, axis=1))), float(np.max(e_n)), TINY)
    rt = r / length
    et = e_n / length
    t2 = _cross(normals, t1)
    m = len(points)
    G = np.zeros((m, 4, 6))
    for row, t in enumerate((normals, t1, t2)):
        G[:, row, :3] = t
        G[:, row, 3:] = _cross(rt, t)
    G[:, 3, 3:] = et[:, None] * normals
    pin_w = np.zeros((m, 3), dtype=bool)
    pin_w[:, 2] = e_n == 0
    Gr = G.reshape(-1, 6)
    A = Gr[:, 3:].T @ Gr[:, 3:]
    lam0 = -np.linalg.solve(A + (LAM0_RIDGE * np.trace(A) + TINY) * np.eye(3), Gr[:, 3:].T @ Gr[:, :3])
    return Grasp(
        G=G,
        Gt=np.ascontiguousarray(G.reshape(-1, 6).T),
        Gf=np.ascontiguousarray(G.reshape(-1, 6)),
        GtG=np.ascontiguousarray(np.einsum("mrj,mrk->mjk", G[:, 1:], G[:, 1:])),
        pin_w=pin_w,
        lam0=lam0,
        m=m,
        mu=mu,
        f_max=f_max,
        l1=l1,
        length=length,
    )


def _cross(a, b):
    """Row-wise cross products of (m, 3) arrays (numpy's `cross` costs several times more on
    a few rows)."""
    out = np.empty_like(a)
    out[:, 0] = a[:, 1] * b[:, 2] - a[:, 2] * b[:, 1]
    out[:, 1] = a[:, 2] * b[:, 0] - a[:, 0] * b[:, 2]
    out[:, 2] = a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]
    return out


def exact_value(gr, W):
    """H(W) exactly, W (K, 6) dual directions -> (K,) newtons."""
    C = (W @ gr.Gt).reshape(len(W), gr.m, 4)
    z = C[..., 1:]
    g = C[..., 0] + gr.mu * np.sqrt((z * z).sum(2))
    if gr.l1:
        return gr.f_max * np.maximum(0.0, g.max(axis=1))
    return gr.f_max * np.maximum(0.0, g).sum(axis=1)
