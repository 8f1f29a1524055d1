"""Q of two-finger grasps: the radial function of ``W_int`` in closed form (``radial``)
over a certified tiling of the sphere of directions (``tiling``), searched by ``search``
(docs/quality.md, "Which method")."""

from .search import solve

__all__ = ["solve"]
