"""A rig's squeeze and hold in MuJoCo: the only module that imports ``mujoco``.

Data form: a ``rig.Rig`` and a gravity vector (m/s^2, object frame) in, an ``Outcome`` out.
MuJoCo steps deterministically on one thread: the same rig and gravity give the same
outcome, bit for bit.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from . import rig as rigs

__all__ = ["Outcome", "hold"]


@dataclass(frozen=True, slots=True)
class Outcome:
    """How far the object went once gravity was on: ``moved`` (m), the largest distance of
    its centre of mass from where it was; ``turned`` (rad), the largest angle it turned."""

    moved: float
    turned: float


def hold(rig: rigs.Rig, gravity) -> Outcome:
    """Squeeze the object for ``rig.SQUEEZE_TIME`` without gravity, then load it with
    ``gravity`` (3,) m/s^2, ramped on over ``rig.RAMP_TIME`` and held for ``rig.HOLD_TIME``.

    The servos first aim ``2 * SERVO_TRAVEL`` past each tip's face (the pads close and press
    at their limit); once the object rests between them each aims ``SERVO_TRAVEL`` past
    where it is, so a pad presses at its limit and its force falls as it advances (the
    object moving away from it), as the model's ``0 <= f_n <= f_max`` lets it.
    """
    model = mujoco.MjModel.from_xml_string(rigs.mjcf(rig))
    data = mujoco.MjData(model)
    press = (rigs.GAP + 2 * rigs.SERVO_TRAVEL) * (len(rig.fingers) if rig.coupled else 1)
    data.ctrl[:] = press
    for _ in range(rigs.steps(rigs.SQUEEZE_TIME)):
        mujoco.mj_step(model, data)
    data.ctrl[:] = data.actuator_length + rigs.SERVO_TRAVEL
    gravity = np.asarray(gravity, float)
    body = model.body("object").id
    start = data.xipos[body].copy()  # the centre of mass, world frame
    turned_from = data.xquat[body].copy()
    moved = turned = 0.0
    back, relative = np.zeros(4), np.zeros(4)
    mujoco.mju_negQuat(back, turned_from)
    ramp = rigs.steps(rigs.RAMP_TIME)
    for i in range(ramp + rigs.steps(rigs.HOLD_TIME)):
        model.opt.gravity[:] = gravity * _smoothstep(min(1.0, (i + 1) / ramp))
        mujoco.mj_step(model, data)
        moved = max(moved, float(np.linalg.norm(data.xipos[body] - start)))
        mujoco.mju_mulQuat(relative, data.xquat[body], back)
        turned = max(turned, 2.0 * float(np.arctan2(np.linalg.norm(relative[1:]), abs(relative[0]))))
    return Outcome(moved, turned)


def _smoothstep(x: float) -> float:
    """0 to 1 with zero slope at both ends: a load put on without a jolt."""
    return x * x * (3.0 - 2.0 * x)
