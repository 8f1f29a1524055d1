"""Exact integrals over batches of polygons in the pad plane, (N, C, 2) padded form.

The batches are those of ``polygon``: counter-clockwise rows in the pad axes ``(t1, t2)``,
metres (docs/CONVENTIONS.md, "A pad").

Everything is closed form: polynomial moments by Green's theorem, and the radial moments
``integral(r dA)``, ``integral(r x dA)``, ``integral(r y dA)`` (``r`` the distance from an
origin) by summing signed triangles ``(origin, P_k, P_k+1)`` integrated in polar
coordinates. With the pressure linear on each piece, this gives area, normal force,
centre of pressure and ``e_n`` without quadrature error.

Both run compiled (``softgrasp_cli.compiled``) and add as numpy adds (``numpy_sum``), so
they are numpy's to the bit; the radial moments call numpy's ``arcsinh`` and power between
two compiled passes (numpy's vectorised loops differ from libm's in the last bit).
"""

from __future__ import annotations

import math

import numpy as np

from ..compiled import kernel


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
    polygons = np.asarray(polygons, dtype=np.float64)
    return _moments(polygons, np.asarray(counts, dtype=np.int64))


@kernel
def _moments(polygons, counts):
    rows, cap, _ = polygons.shape
    out = np.zeros((rows, 6))
    terms = np.zeros((6, cap))
    for r in range(rows):
        n = counts[r]
        for q in range(6):
            for i in range(n, cap):
                terms[q, i] = 0.0
        for i in range(n):
            j = i + 1 if i + 1 < n else 0
            x0, y0 = polygons[r, i, 0], polygons[r, i, 1]
            x1, y1 = polygons[r, j, 0], polygons[r, j, 1]
            cr = x0 * y1 - x1 * y0
            terms[0, i] = cr
            terms[1, i] = (x0 + x1) * cr
            terms[2, i] = (y0 + y1) * cr
            terms[3, i] = (x0 * x0 + x0 * x1 + x1 * x1) * cr
            terms[4, i] = (x0 * y1 + 2.0 * x0 * y0 + 2.0 * x1 * y1 + x1 * y0) * cr
            terms[5, i] = (y0 * y0 + y0 * y1 + y1 * y1) * cr
        out[r, 0] = numpy_sum(terms[0], 0, cap) / 2.0
        out[r, 1] = numpy_sum(terms[1], 0, cap) / 6.0
        out[r, 2] = numpy_sum(terms[2], 0, cap) / 6.0
        out[r, 3] = numpy_sum(terms[3], 0, cap) / 12.0
        out[r, 4] = numpy_sum(terms[4], 0, cap) / 24.0
        out[r, 5] = numpy_sum(terms[5], 0, cap) / 12.0
    return out


@kernel
def numpy_sum(values, start, n):
    """``values[start:start + n].sum()`` as numpy adds a contiguous row, so that a kernel's
    sums are numpy's to the bit: blocks of up to 128 by eight accumulators, longer rows
    halved (at a multiple of 8) and the halves' sums added."""
    if n <= 128:
        return _block_sum(values, start, n)
    # the halving as an explicit post-order walk: numba's cache does not take recursion
    starts = np.empty(64, dtype=np.int64)
    sizes = np.empty(64, dtype=np.int64)
    joins = np.empty(64, dtype=np.bool_)
    sums = np.empty(64)
    starts[0], sizes[0], joins[0] = start, n, False
    tasks, done = 1, 0
    while tasks > 0:
        tasks -= 1
        s, m = starts[tasks], sizes[tasks]
        if joins[tasks]:
            done -= 1
            sums[done - 1] = sums[done - 1] + sums[done]
        elif m > 128:
            half = m // 2
            half -= half % 8
            starts[tasks], sizes[tasks], joins[tasks] = s, m, True
            starts[tasks + 1], sizes[tasks + 1], joins[tasks + 1] = s + half, m - half, False
            starts[tasks + 2], sizes[tasks + 2], joins[tasks + 2] = s, half, False
            tasks += 3
        else:
            sums[done] = _block_sum(values, s, m)
            done += 1
    return sums[0]


@kernel
def _block_sum(values, start, n):
    if n < 8:
        total = 0.0
        for i in range(n):
            total += values[start + i]
        return total
    a0, a1, a2, a3 = values[start], values[start + 1], values[start + 2], values[start + 3]
    a4, a5, a6, a7 = values[start + 4], values[start + 5], values[start + 6], values[start + 7]
    i = 8
    while i < n - n % 8:
        a0 += values[start + i]
        a1 += values[start + i + 1]
        a2 += values[start + i + 2]
        a3 += values[start + i + 3]
        a4 += values[start + i + 4]
        a5 += values[start + i + 5]
        a6 += values[start + i + 6]
        a7 += values[start + i + 7]
        i += 8
    total = ((a0 + a1) + (a2 + a3)) + ((a4 + a5) + (a6 + a7))
    while i < n:
        total += values[start + i]
        i += 1
    return total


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
    origin = np.asarray(origin, dtype=np.float64)
    polygons = np.asarray(polygons, dtype=np.float64)
    counts = np.asarray(counts, dtype=np.int64)
    ox, oy = float(origin[0]), float(origin[1])
    # numpy's arcsinh and power (its own vectorised loops, not libm's) on every edge at once,
    # between two compiled passes, keep the moments numpy's to the bit
    args = _radial_arguments(polygons, counts, ox, oy)
    return _radial_moments(polygons, counts, ox, oy, np.arcsinh(args[:2]), args[2:] ** 3)


@kernel
def _radial_edge(polygons, r, i, n, ox, oy):
    """One edge about the origin: its ends, unit direction, signed distance of its line
    and whether it spans a triangle of non-zero area (a zero-length edge does not)."""
    j = i + 1 if i + 1 < n else 0
    x0, y0 = polygons[r, i, 0] - ox, polygons[r, i, 1] - oy
    x1, y1 = polygons[r, j, 0] - ox, polygons[r, j, 1] - oy
    length = math.hypot(x1 - x0, y1 - y0)
    if not length > 0.0:
        return x0, y0, x1, y1, 0.0, 0.0, 0.0, False
    ex, ey = (x1 - x0) / length, (y1 - y0) / length
    ds = x0 * ey - y0 * ex  # > 0 for a CCW triangle
    return x0, y0, x1, y1, ex, ey, ds, abs(ds) > 0.0


@kernel
def _radial_arguments(polygons, counts, ox, oy):
    """``[l0 / d, l1 / d, r0, r1]`` of every edge (zeros where it spans nothing)."""
    rows, cap, _ = polygons.shape
    out = np.zeros((4, rows, cap))
    for r in range(rows):
        for i in range(counts[r]):
            x0, y0, x1, y1, ex, ey, ds, big = _radial_edge(polygons, r, i, counts[r], ox, oy)
            if big:
                d = abs(ds)
                out[0, r, i] = (x0 * ex + y0 * ey) / d
                out[1, r, i] = (x1 * ex + y1 * ey) / d
                out[2, r, i] = math.hypot(x0, y0)
                out[3, r, i] = math.hypot(x1, y1)
    return out


@kernel
def _radial_moments(polygons, counts, ox, oy, asinh, cubes):
    rows, cap, _ = polygons.shape
    out = np.zeros((rows, 3))
    terms = np.zeros((3, cap))
    for r in range(rows):
        for q in range(3):
            for i in range(cap):
                terms[q, i] = 0.0
        for i in range(counts[r]):
            x0, y0, x1, y1, ex, ey, ds, big = _radial_edge(polygons, r, i, counts[r], ox, oy)
            if not big:
                continue
            l0, l1 = x0 * ex + y0 * ey, x1 * ex + y1 * ey  # coordinates along the edge
            r0, r1 = math.hypot(x0, y0), math.hypot(x1, y1)
            # r l + d^2 asinh(l / d): the integral of sec^3 in disguise
            d2 = ds * ds
            delta = (r1 * l1 + d2 * asinh[1, r, i]) - (r0 * l0 + d2 * asinh[0, r, i])
            foot_x, foot_y = x0 - l0 * ex, y0 - l0 * ey  # foot of the perpendicular, length d
            cube = cubes[1, r, i] - cubes[0, r, i]
            terms[0, i] = ds * delta
            terms[1, i] = ds * (delta * foot_x / 8.0 + cube * ex / 12.0)
            terms[2, i] = ds * (delta * foot_y / 8.0 + cube * ey / 12.0)
        out[r, 0] = numpy_sum(terms[0], 0, cap) / 6.0
        out[r, 1] = numpy_sum(terms[1], 0, cap)
        out[r, 2] = numpy_sum(terms[2], 0, cap)
    return out
