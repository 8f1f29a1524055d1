"""Grasp quality ``Q`` against gravity of unknown direction (paper eq. 8; docs/quality.md).

The facade: `grasp_quality` and `max_weight` (``measure``: the dispatch to the two-finger
method, ``twofinger``, or the general solver, ``general``), and the classical measures for
comparison (``classical``); for a known gravity direction, the holding forces of least
squared normal force (``holding``, a QP).
"""

from .classical import ferrari_canny, linearised_quality
from .holding import Holding, holding_forces
from .measure import Quality, grasp_quality, max_weight

__all__ = ["Quality", "grasp_quality", "max_weight", "linearised_quality", "ferrari_canny",
           "Holding", "holding_forces"]
