"""The physics-engine check (``softgrasp simulate``): does MuJoCo hold what softgrasp says holds?

A scored ``ok`` candidate becomes a MuJoCo scene (``rig``: the object a free rigid body, one
soft contact per finger at its centre of pressure, each pad on a slide joint driven at its
force limit), the object is squeezed, then gravity is turned on at a multiple of the
predicted limit (``check``). ``engine`` is the only module that imports ``mujoco``; without
it ``load`` says what to install (docs/simulate.md).
"""

from __future__ import annotations

from ..errors import SoftgraspError

__all__ = ["MISSING", "load"]

#: What to do when ``mujoco`` is not installed.
MISSING = "simulate needs MuJoCo: pip install 'softgrasp-cli[sim]'"


def load():
    """The simulation module (``check``), or a ``SoftgraspError`` saying what to install."""
    try:
        from . import engine  # noqa: F401 (mujoco itself, or nothing)
    except ImportError as exc:
        raise SoftgraspError(f"{MISSING} ({exc})") from None
    from . import check
    return check
