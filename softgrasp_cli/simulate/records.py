"""The simulation's records: one per (candidate, factor), and their summary.

Every force is in newtons, every length in metres, angles in radians, the gravity direction a
unit vector of the object frame (docs/simulate.md, "Records").
"""

from __future__ import annotations

from dataclasses import dataclass, field

from ..output.records import VECTOR, Status
from ..output.writers import Layout

__all__ = ["Check", "LAYOUT", "Agreement", "agreement", "expectation"]


@dataclass(frozen=True, slots=True)
class Check:
    """One candidate held at one multiple of its predicted limit.

    ``predicted`` (N) is softgrasp's limit along ``gravity`` (``max_weight`` for a given
    direction, ``q`` for the worst); ``weight`` (N) is ``factor * predicted``, the weight
    the simulation hung on the object; ``held`` says whether it moved less than
    ``tolerances.SIM_HELD`` in ``rig.HOLD_TIME``; ``moved`` (m) and ``turned`` (rad) are how
    far its centre of mass went and how far it turned; ``expected`` is the prediction
    (hold below 1, slip above 1, none at 1) and ``agree`` whether the two match. ``drive``
    is ``independent`` (a servo per pad) or ``coupled`` (one mechanism). A candidate that
    was not simulated has ``reason`` and nothing after ``factor``.
    """

    id: str
    object: str | None
    source: str | None
    status: Status
    factor: float
    gravity: tuple[float, float, float] | None = field(default=None, metadata=VECTOR)
    predicted: float | None = None
    weight: float | None = None
    drive: str | None = None
    held: bool | None = None
    moved: float | None = None
    turned: float | None = None
    expected: bool | None = None
    agree: bool | None = None
    reason: str | None = None


#: How ``Check`` records are written: a column per field (``writers.Layout``).
LAYOUT = Layout.of(Check)


def expectation(factor: float) -> bool | None:
    """What softgrasp predicts at ``factor`` times its limit: hold (True) below 1, slip
    (False) above, nothing at exactly 1."""
    return None if factor == 1.0 else factor < 1.0


@dataclass(frozen=True, slots=True)
class Agreement:
    """How often the simulation agreed: below the limit (``held_below`` of ``below`` runs
    held), above it (``slipped_above`` of ``above`` slipped), and ``skipped`` records not
    simulated."""

    below: int = 0
    held_below: int = 0
    above: int = 0
    slipped_above: int = 0
    skipped: int = 0

    @property
    def agreed(self) -> int:
        return self.held_below + self.slipped_above

    @property
    def runs(self) -> int:
        return self.below + self.above

    def text(self) -> str:
        """One line per side and the total."""
        def share(k, n):
            return f"{k} of {n}" + (f" ({100.0 * k / n:.0f} %)" if n else "")
        return (f"below the limit: held {share(self.held_below, self.below)}\n"
                f"above the limit: slipped {share(self.slipped_above, self.above)}\n"
                f"agreed: {share(self.agreed, self.runs)}; not simulated: {self.skipped}")


def agreement(records) -> Agreement:
    """Count the agreement of ``Check`` records."""
    counts = dict(below=0, held_below=0, above=0, slipped_above=0, skipped=0)
    for r in records:
        if r.held is None:
            counts["skipped"] += 1
        elif r.expected is True:
            counts["below"] += 1
            counts["held_below"] += r.held
        elif r.expected is False:
            counts["above"] += 1
            counts["slipped_above"] += not r.held
    return Agreement(**counts)
