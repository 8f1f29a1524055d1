"""Pad frames: unit pressing direction ``n`` and in-plane axes ``t1``, ``t2``.

A frame is a (3, 3) float array whose rows are ``n, t1, t2`` (object frame), with
``t2 = n x t1`` so that ``(t1, t2, n)`` is right-handed. See docs/CONVENTIONS.md.
"""

from __future__ import annotations

import numpy as np

from . import checks, tolerances


def pad_frame(normal, pad_axis=None) -> np.ndarray:
    """Pad frame from a pressing direction and an optional ``t1`` hint.

    Parameters
    ----------
    normal : (3,) float
        Unit pressing direction, from the finger into the object.
    pad_axis : (3,) float, optional
        Direction of ``t1``; made orthogonal to ``normal``. Without it, the world axis
        least aligned with ``normal`` is used (x before y before z on ties).

    Returns
    -------
    frame : (3, 3) float
        Rows ``n, t1, t2``.
    """
    n = checks.unit(normal, "normal")
    if pad_axis is None:
        t1 = default_t1(n[None])[0]
        return np.stack([n, t1, cross_rows(n, t1)])
    axis = np.asarray(pad_axis, dtype=np.float64)
    if axis.shape != (3,) or not np.all(np.isfinite(axis)):
        raise ValueError(f"expected finite pad_axis with shape (3,), got {axis!r}")
    t1 = axis - np.dot(axis, n) * n
    length = float(np.linalg.norm(t1))
    if length < tolerances.PARALLEL * max(float(np.linalg.norm(axis)), tolerances.TINY):
        raise ValueError("pad_axis must not be parallel to the normal")
    t1 /= length
    return np.stack([n, t1, cross_rows(n, t1)])


def matrix_from_quaternion(q) -> np.ndarray:
    """(3, 3) rotation of a unit quaternion.

    Parameters
    ----------
    q : (4,) float
        ``(w, x, y, z)``, scalar first, active (docs/CONVENTIONS.md); assumed unit.
    """
    w, x, y, z = np.asarray(q, dtype=np.float64)
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ])


def cross_rows(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise cross products of (..., 3) arrays (cheaper than np.cross on small batches)."""
    out = np.empty(np.broadcast_shapes(a.shape, b.shape))
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    out[..., 0] = a1 * b2 - a2 * b1
    out[..., 1] = a2 * b0 - a0 * b2
    out[..., 2] = a0 * b1 - a1 * b0
    return out


def tangent_basis(u: np.ndarray) -> np.ndarray:
    """(K, 3, 2) orthonormal bases (b1, b2) of the planes orthogonal to the unit rows of u
    (K, 3), branch-free (Duff et al. 2017) and right-handed: b1 x b2 = u."""
    x, y, z = u[:, 0], u[:, 1], u[:, 2]
    sgn = np.where(z >= 0.0, 1.0, -1.0)
    a = -1.0 / (sgn + z)
    b = x * y * a
    B = np.empty((len(u), 3, 2))
    B[:, 0, 0] = 1.0 + sgn * x * x * a
    B[:, 1, 0] = sgn * b
    B[:, 2, 0] = -sgn * x
    B[:, 0, 1] = b
    B[:, 1, 1] = sgn + y * y * a
    B[:, 2, 1] = -y
    return B


def default_t1(normals) -> np.ndarray:
    """The default ``t1`` rule (docs/CONVENTIONS.md), row-wise: the world axis least aligned
    with each unit normal (lowest index on ties: x before y before z), made orthogonal to it.

    Parameters
    ----------
    normals : (m, 3) float
        Unit rows.

    Returns
    -------
    t1 : (m, 3) float
        Unit rows orthogonal to ``normals``.
    """
    normals = np.asarray(normals, dtype=np.float64)
    axis = np.eye(3)[np.argmin(np.abs(normals), axis=1)]
    t1 = axis - (axis * normals).sum(1, keepdims=True) * normals
    return t1 / np.linalg.norm(t1, axis=1, keepdims=True)


def nearest_rotation(r) -> np.ndarray:
    """The rotation nearest each (3, 3) matrix in Frobenius norm: its polar factor ``U V^T``
    (from the SVD ``R = U S V^T``); right for a matrix with positive determinant.

    Parameters
    ----------
    r : (..., 3, 3) float

    Returns
    -------
    rotation : (..., 3, 3) float
    """
    u, _, vt = np.linalg.svd(r)
    return u @ vt
