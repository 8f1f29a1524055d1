"""Result records: frozen dataclasses that flow out of the pipeline.

Every length is in metres, every force in newtons, areas in m^2; vectors are
in the object frame. See ``docs/CONVENTIONS.md``.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass, field



class Status(str, enum.Enum):
    """Outcome of scoring one candidate."""

    OK = "ok"
    NO_CONTACT = "no_contact"
    COLLISION = "collision"
    ERROR = "error"


@dataclass(frozen=True, slots=True)
class FingerRecord:
    """Per-finger output fields (DESIGN.md output table)."""

    e_n: float
    contact_area: float
    force: float | None
    cop: tuple[float, float, float] | None
    depth: float


@dataclass(frozen=True, slots=True)
class GraspRecord:
    """One output record per candidate (DESIGN.md output table; units in README.md).

    ``max_weight`` (N) is the largest weight held along the candidate's
    ``gravity_direction``; ``q_linearised`` (N) and ``epsilon`` (Ferrari-Canny, per newton
    of contact force) are the comparison measures, when asked for.
    """

    id: str
    status: Status
    q: float | None = None
    q_lower: float | None = None
    q_upper: float | None = None
    mg: float | None = None
    stable: bool | None = None
    margin: float | None = None
    worst_gravity: tuple[float, float, float] | None = None
    max_weight: float | None = None
    q_linearised: float | None = None
    epsilon: float | None = None
    fingers: tuple[FingerRecord, ...] = ()
    reason: str | None = None
    error: str | None = None
    warnings: tuple[str, ...] = field(default_factory=tuple)
