"""Plots of sweeps (matplotlib, Agg: no display needed; the only matplotlib import of sweeps).

A sweep's picture has three panels sharing the x axis: ``q`` (N) with the ``m g`` line,
``e_n`` (m) per finger and the contact area (m^2) per finger.
"""

from __future__ import annotations

from typing import Sequence

from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from ..output.records import GraspRecord

#: The colour of the ``q`` curve.
Q_COLOUR = "#1f5fbf"

#: The colour of the ``m g`` line: q above it is stable.
MG_COLOUR = "#d62020"

#: The colour of reference values of q (``reference``).
REFERENCE_COLOUR = "#000000"

#: Colours of fingers 1, 2, ... in the ``e_n`` and area panels (none is Q's or m g's).
FINGER_COLOURS = ("#2a9d3a", "#e08a00", "#8a3ab9", "#5a5a5a")


def plot_sweep(path, x: Sequence[float], x_label: str, records: Sequence[GraspRecord], *,
               ticks: Sequence[str] | None = None, title: str | None = None,
               reference: tuple | None = None, size=(5.0, 6.0), dpi: int = 100) -> None:
    """Draw a sweep's records against ``x`` into a PNG.

    Parameters
    ----------
    path : str or Path
    x : sequence of float
        One position per record.
    x_label : str
        With its unit.
    records : sequence of GraspRecord
        A record without ``q`` (an error) leaves a gap.
    ticks : sequence of str, optional
        Tick labels at ``x`` (values that are not numbers).
    title : str, optional
    reference : (x, q, label), optional
        Values of q (N) from elsewhere (a paper's table), drawn as crosses.
    size : (2,) float
        Inches.
    dpi : int
    """
    fig = Figure(figsize=size, dpi=dpi)
    FigureCanvasAgg(fig)
    q_ax, e_ax, a_ax = fig.subplots(3, 1, sharex=True)
    q_ax.plot(x, [_num(r.q) for r in records], "o-", color=Q_COLOUR, lw=2)
    mgs = [r.mg for r in records if r.mg is not None]
    if mgs:  # labelled on the line itself: no legend box over the curve
        q_ax.axhline(mgs[0], color=MG_COLOUR, ls="--", lw=1.5)
        q_ax.text(0.99, mgs[0], f"m g = {mgs[0]:.3g} N", color=MG_COLOUR, fontsize="small", ha="right",
                  va="bottom", transform=q_ax.get_yaxis_transform())
    if reference is not None:
        marks, = q_ax.plot(reference[0], reference[1], "x", color=REFERENCE_COLOUR, ms=8, mew=2)
        q_ax.legend([marks], [reference[2]], loc="upper left", fontsize="small")
    q_ax.set_ylabel("q (N)")
    q_ax.set_ylim(bottom=0.0)
    n = max((len(r.fingers) for r in records), default=0)
    for k in range(n):
        colour = FINGER_COLOURS[k % len(FINGER_COLOURS)]
        # later fingers thinner and dashed: equal values stay visible
        style = dict(color=colour, marker="o", ms=6 - 2 * min(k, 2), lw=2 - 0.7 * min(k, 1),
                     ls="-" if k == 0 else "--", label=f"finger {k + 1}")
        e_ax.plot(x, [_finger(r, k, "e_n") for r in records], **style)
        a_ax.plot(x, [_finger(r, k, "contact_area") for r in records], **style)
    e_ax.set_ylabel("e_n (m)")
    a_ax.set_ylabel("contact area (m$^2$)")
    if n:
        e_ax.legend(loc="best", fontsize="small")
    for ax in (q_ax, e_ax, a_ax):
        ax.grid(True, alpha=0.3)
        ax.ticklabel_format(axis="y", style="sci", scilimits=(-2, 3))
    a_ax.set_xlabel(x_label, fontsize="small")
    if ticks is not None:
        a_ax.set_xticks(list(x), list(ticks))
    else:
        a_ax.locator_params(axis="x", nbins=6)
    if title:
        q_ax.set_title(title, fontsize="medium")
    fig.tight_layout()
    fig.savefig(path, format="png")


def _num(value) -> float:
    return float("nan") if value is None else float(value)


def _finger(record: GraspRecord, k: int, name: str) -> float:
    return _num(getattr(record.fingers[k], name)) if k < len(record.fingers) else float("nan")
