"""Exact integrals over batches of polygons in the pad plane, (N, C, 2) padded form.

The batches are those of ``polygon``: counter-clockwise rows in the pad axes ``(t1, t2)``,
metres (docs/CONVENTIONS.md, "A pad").

Everything is closed form: polynomial moments by Green's theorem, and the radial moments
``integral(r dA)``, ``integral(r x dA)``, ``integral(r y dA)`` (``r`` the distance from an
origin) by summing signed triangles ``(origin, P_k, P_k+1)`` integrated in polar
coordinates. With the pressure linear on each piece, this gives area, normal force,
centre of pressure and ``e_n`` without quadrature error.
"""

from __future__ import annotations

import numpy as np

from .polygon import edges


def moments(polygons, counts) -> np.ndarray:
    """Area moments up to second order.

    Parameters
    ----------
    polygons : (N, C, 2) float
        Counter-clockwise rows.
    counts : (N,) int

    Returns
    -------
    moments : (N, 6) float
        ``[A, Sx, Sy, Sxx, Sxy, Syy]`` = integrals of ``1, x, y, x^2, xy, y^2``.
    """
    x0, y0, x1, y1, live = edges(polygons, counts)
    cr = np.where(live, x0 * y1 - x1 * y0, 0.0)
    return np.stack(
        [
            cr.sum(axis=1) / 2.0,
            ((x0 + x1) * cr).sum(axis=1) / 6.0,
            ((y0 + y1) * cr).sum(axis=1) / 6.0,
            ((x0 * x0 + x0 * x1 + x1 * x1) * cr).sum(axis=1) / 12.0,
            ((x0 * y1 + 2.0 * x0 * y0 + 2.0 * x1 * y1 + x1 * y0) * cr).sum(axis=1) / 24.0,
            ((y0 * y0 + y0 * y1 + y1 * y1) * cr).sum(axis=1) / 12.0,
        ],
        axis=1,
    )


def radial_moments(polygons, counts, origin) -> np.ndarray:
    """Integrals of ``r``, ``r x`` and ``r y``, with ``(x, y)`` and ``r`` about ``origin``.

    Parameters
    ----------
    polygons : (N, C, 2) float
        Counter-clockwise rows.
    counts : (N,) int
    origin : (2,) float

    Returns
    -------
    radial : (N, 3) float
    """
    x0, y0, x1, y1, live = edges(polygons - np.asarray(origin, dtype=np.float64), counts)
    ex, ey = x1 - x0, y1 - y0
    length = np.hypot(ex, ey)
    live = live & (length > 0.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        ex, ey = np.where(live, ex / length, 0.0), np.where(live, ey / length, 0.0)
        l0, l1 = x0 * ex + y0 * ey, x1 * ex + y1 * ey  # coordinates along the edge
        ds = x0 * ey - y0 * ex  # signed distance of the edge's line; > 0 for a CCW triangle
        d2 = ds * ds
        r0, r1 = np.hypot(x0, y0), np.hypot(x1, y1)
        d = np.abs(ds)
        big = live & (d > 0.0)

        def primitive(l, r):
            # r l + d^2 asinh(l / d): the integral of sec^3 in disguise
            return r * l + np.where(big, d2 * np.arcsinh(np.where(big, l / d, 0.0)), 0.0)

        delta = np.where(big, primitive(l1, r1) - primitive(l0, r0), 0.0)
        foot_x, foot_y = x0 - l0 * ex, y0 - l0 * ey  # foot of the perpendicular, length d
        cubes = np.where(big, r1**3 - r0**3, 0.0)
    i_r = (ds * delta).sum(axis=1) / 6.0
    i_rx = (ds * (delta * foot_x / 8.0 + cubes * ex / 12.0)).sum(axis=1)
    i_ry = (ds * (delta * foot_y / 8.0 + cubes * ey / 12.0)).sum(axis=1)
    return np.stack([i_r, i_rx, i_ry], axis=1)
