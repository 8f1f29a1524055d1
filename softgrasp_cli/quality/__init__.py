"""Grasp quality ``Q`` against gravity of unknown direction (paper eq. 8)."""

from .general import Quality, ferrari_canny, grasp_quality, linearised_quality, max_weight

__all__ = ["Quality", "grasp_quality", "max_weight", "linearised_quality", "ferrari_canny"]
