"""Result records: frozen dataclasses that flow out of the pipeline.

Every length is in metres, every force in newtons, areas in m^2; vectors are in the object
frame (docs/CONVENTIONS.md). Each field, its unit and when it is empty: docs/output.md.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass, field

from ..reasons import Reason

#: Field metadata of an object-frame 3-vector: CSV writes it as ``<name>_x/_y/_z`` columns.
VECTOR = {"vector": True}


class Status(str, enum.Enum):
    """Outcome of scoring one candidate."""

    OK = "ok"
    NO_CONTACT = "no_contact"
    COLLISION = "collision"
    ERROR = "error"


@dataclass(frozen=True, slots=True)
class FingerRecord:
    """Per-finger output fields: ``e_n`` (m), ``contact_area`` (m^2), ``force`` (N, None
    without ``contact.stiffness``), ``cop`` (m, None without contact), ``depth`` (m); with a
    ``gravity_direction``, the holding forces (``quality.holding``): ``hold_f_n`` (N),
    ``hold_f_t`` (N, object frame) and ``hold_tau`` (N m)."""

    e_n: float
    contact_area: float
    force: float | None
    cop: tuple[float, float, float] | None = field(default=None, metadata=VECTOR)
    depth: float = 0.0
    hold_f_n: float | None = None
    hold_f_t: tuple[float, float, float] | None = field(default=None, metadata=VECTOR)
    hold_tau: float | None = None


@dataclass(frozen=True, slots=True)
class GraspRecord:
    """One output record per candidate (docs/output.md).

    ``max_weight`` (N) is the largest weight held along the candidate's
    ``gravity_direction``; ``q_linearised`` (N) and ``epsilon`` (Ferrari-Canny, per newton
    of contact force) are the comparison measures, when asked for. ``holding_gap`` is the
    relative gap of the holding forces' polyhedral friction sets to the exact ellipsoids
    (set where the fingers carry holding forces). ``reason_code`` is the stable code of
    ``reason`` or ``error`` (every ``q = 0`` and every error has one). ``object`` is the
    object's name and ``source`` the candidate file as given, so that records of several
    files stay told apart; ``labels`` maps a grasp data set's per-grasp labels (their path
    below ``grasps/qualities/`` of an ACRONYM file) to their values. With
    ``contact.settle``, ``settle_angle`` (rad), ``settle_axis`` (unit) and
    ``settle_translation`` (m) are the object's motion to rest, ``X -> c + R (X - c) + t``
    in the object frame as placed, and the fingers report the settled patches.
    """

    id: str
    status: Status
    object: str | None = None
    source: str | None = None
    q: float | None = None
    q_lower: float | None = None
    q_upper: float | None = None
    mg: float | None = None
    stable: bool | None = None
    margin: float | None = None
    worst_gravity: tuple[float, float, float] | None = field(default=None, metadata=VECTOR)
    max_weight: float | None = None
    holding_gap: float | None = None
    q_linearised: float | None = None
    epsilon: float | None = None
    fingers: tuple[FingerRecord, ...] = ()
    reason: str | None = None
    reason_code: Reason | None = None
    error: str | None = None
    settle_angle: float | None = None
    settle_axis: tuple[float, float, float] | None = field(default=None, metadata=VECTOR)
    settle_translation: tuple[float, float, float] | None = field(default=None, metadata=VECTOR)
    labels: dict | None = None
    warnings: tuple[str, ...] = field(default_factory=tuple)
