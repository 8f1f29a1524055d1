"""softgrasp: soft-finger grasp scoring under gravity of unknown direction.

The stages, one module each: ``mesh`` (load and prepare once), ``patch`` (place a pad,
find and integrate its contact patch), ``quality`` (Q against gravity of unknown
direction), ``records`` (output records), tied together by ``pipeline``.
"""

__version__ = "0.1.0"

__all__ = ["score", "score_candidate", "score_grasps", "__version__"]


def __getattr__(name):
    # lazy, so that importing one stage does not import them all
    if name in ("score", "score_candidate"):
        from . import pipeline

        return getattr(pipeline, name)
    if name == "score_grasps":
        from .api import score_grasps

        return score_grasps
    raise AttributeError(f"module 'softgrasp_cli' has no attribute {name!r}")
