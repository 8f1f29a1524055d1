"""Stable reason codes: why ``q`` is 0, why a bracket was left open, why a candidate failed.

Records carry a code beside the free-text ``reason`` / ``error`` so that pipelines can
count them; the text may be reworded between releases, a code may not. ``DESCRIPTIONS``
is the documented meaning of each (docs/output.md is checked against it).
"""

from __future__ import annotations

import enum


class Reason(str, enum.Enum):
    """A reason code, written as its value."""

    # q = 0
    NO_CONTACT = "no_contact"
    COLLISION = "collision"
    TOO_FEW_FINGERS = "too_few_fingers"
    COLLINEAR_POINT_CONTACTS = "collinear_point_contacts"
    NO_ZERO_MOMENT_RESISTANCE = "no_zero_moment_resistance"
    # q > 0 with an open bracket
    BRACKET_NOT_REFINED = "bracket_not_refined"
    CURVE_OF_MINIMISERS = "curve_of_minimisers"
    NEAR_SYMMETRIC = "near_symmetric"
    UNVERIFIED_OPTIMUM = "unverified_optimum"
    BRACKET_CAPPED = "bracket_capped"
    # contact.settle: q = 0, or no result
    WOULD_TWIST_OUT = "would_twist_out"
    SETTLE_NOT_CONVERGED = "settle_not_converged"
    # status error
    INVALID_INPUT = "invalid_input"
    INTERNAL_ERROR = "internal_error"


DESCRIPTIONS = {
    Reason.NO_CONTACT: "q = 0: a finger touches nothing (status no_contact)",
    Reason.COLLISION: "q = 0: the palm or a finger link is inside the object (status collision)",
    Reason.TOO_FEW_FINGERS: "q = 0: fewer than two fingers touch",
    Reason.COLLINEAR_POINT_CONTACTS: "q = 0: point contacts (all e_n = 0) on one line; nothing resists a spin about it",
    Reason.NO_ZERO_MOMENT_RESISTANCE: "q = 0: in some direction no force of zero net moment resists gravity",
    Reason.BRACKET_NOT_REFINED: "the bracket was not refined (tol >= 1)",
    Reason.CURVE_OF_MINIMISERS: "the minimising directions form a curve (e.g. a circle); the lower bound converges slowly and was capped",
    Reason.NEAR_SYMMETRIC: "near-symmetric grasp: the minimisers nearly form a curve; q was searched along it and the lower bound not refined",
    Reason.UNVERIFIED_OPTIMUM: "no exact optimum was verified; q is the best support value found",
    Reason.BRACKET_CAPPED: "the lower bound was capped after its refinement rounds",
    Reason.WOULD_TWIST_OUT: ("q = 0: with contact.settle, the object would turn more than 30 degrees, lose a "
                             "pad's contact or push a pad beyond its travel before the pressures balance"),
    Reason.SETTLE_NOT_CONVERGED: ("status error: with contact.settle, no pose where the pressures balance was "
                                  "found (the message gives the residual)"),
    Reason.INVALID_INPUT: "status error: the candidate is invalid (the message names the file and the field)",
    Reason.INTERNAL_ERROR: "status error: an unexpected failure inside softgrasp (a bug; please report it)",
}
