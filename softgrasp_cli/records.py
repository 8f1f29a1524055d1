"""Result records: frozen dataclasses that flow out of the pipeline.

Every length is in metres, every force in newtons, areas in m^2; vectors are
in the object frame. See ``docs/CONVENTIONS.md``.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass, field

import numpy as np


class Status(str, enum.Enum):
    """Outcome of scoring one candidate."""

    OK = "ok"
    NO_CONTACT = "no_contact"
    COLLISION = "collision"
    ERROR = "error"


@dataclass(frozen=True, slots=True)
class Patch:
    """The contact patch of one soft pad pressed into the object.

    Attributes
    ----------
    contact_area : float
        Area in the pad plane where ``u > 0`` inside the pad, m^2.
    volume : float
        ``integral(u dA)`` over the patch, m^3; the normal force is ``k * volume``.
    cop : (3,) float
        Centre of pressure on the object surface, object frame, m.
    e_n : float
        Torsional-friction parameter of eq. 6, m.
    depth : float
        Press depth used beyond first touch, m.
    touch : float
        First-touch plane offset ``s`` (the pad plane is ``n . x = s``), m.
    n_faces : int
        Object faces that contributed to the patch.
    n_regions : int
        Separate connected regions pressed by the pad.
    """

    contact_area: float
    volume: float
    cop: np.ndarray
    e_n: float
    depth: float
    touch: float
    n_faces: int
    n_regions: int

    @property
    def in_contact(self) -> bool:
        return self.contact_area > 0.0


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
