"""A scored grasp as a MuJoCo scene: the ``Rig`` record and its MJCF text (no mujoco import).

Data form: everything in the object frame, which is MuJoCo's world frame at the start; SI
units. The object is one free rigid body with the mesh's mass, centre of mass and inertia.
Its contact geometry is one thin box per finger whose outer face is the pad plane through
the finger's centre of pressure: the model's contact is a single soft-finger contact there
(friction ``mu``, torsion ``mu * e_n``, MuJoCo's elliptic cone with ``condim=4``, the set of
docs/quality.md), so the engine checks the quality measure's own contact model rather than
a patch model of its own (a convex decomposition of the mesh would give MuJoCo's). Each pad
is a sphere on a slide joint along its pressing direction: a sphere touches the face in one
point, one contact per finger. The pads press at their force limit through position servos
(docs/simulate.md, "What the simulation assumes").
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import trimesh

__all__ = ["Finger", "Rig", "TIMESTEP", "SQUEEZE_TIME", "HOLD_TIME", "TIP_RADIUS", "GAP",
           "SERVO_TRAVEL", "SERVO_PERIOD", "mjcf", "steps", "servo", "inertia"]

#: s. An eighth of the servos' period ``SERVO_PERIOD`` and a quarter of the contacts' time
#: constant ``SOLREF`` (MuJoCo asks for at least two steps in it).
TIMESTEP = 5e-4

#: s without gravity for the pads to close and the object to come to rest between them.
SQUEEZE_TIME = 0.2

#: s over which gravity grows from 0 to its full value (a smooth step, fifty of the servos'
#: periods): the load comes on quasi-statically, as the model has it; put on at once its
#: response would overshoot the static one.
RAMP_TIME = 0.2

#: s with gravity at its full value, after ``RAMP_TIME``: a weight 10 % over the limit moves
#: the object decimetres to metres in this time; one 10 % under it settles within a fraction
#: of a millimetre and stays (docs/simulate.md, "Tolerances").
HOLD_TIME = 0.5

#: m, the radius of each pad's spherical tip.
TIP_RADIUS = 0.005

#: m, the half size of each contact box's face: the tip may wander this far before the
#: contact is lost (the object has slid away by then).
FACE_HALF = 0.005

#: m, the half thickness of each contact box (inside the object).
FACE_DEPTH = 0.0005

#: m, how far each tip starts from its face.
GAP = 0.0005

#: m, how far a pad advances before its servo's force falls from the limit to zero: a stiff
#: gripper (f_max per 0.5 mm) whose forces can shift below the limit, as the model's
#: ``0 <= f_n <= f_max``; it also bounds how far a held object sags along a pad's normal.
SERVO_TRAVEL = 5e-4

#: s, the period of a pad on its servo: each pad's mass is set to give it (12 g at 15 N; its
#: weight is compensated: only the object falls), so the steps resolve it at any force.
SERVO_PERIOD = 0.004

#: Contact softness: a 2 ms time constant, critically damped, and impedance near 1 so that
#: the tips sink a fraction of a millimetre.
SOLREF = (0.002, 1.0)
SOLIMP = (0.99, 0.999, 0.001)

#: Iterations of MuJoCo's no-slip solver, and the ratio of the friction's impedance to the
#: normal's: MuJoCo's friction is soft, and a contact near its limit creeps (millimetres a
#: second at 0.9 of the limit with 10 iterations and a ratio of 1); with these the creep
#: of every bundled example is below 1e-5 m/s.
NOSLIP_ITERATIONS = 200
IMPRATIO = 10.0

#: N s/m of each slide joint: damps the pads' own motion, nothing at rest.
JOINT_DAMPING = 1.0


@dataclass(frozen=True, slots=True)
class Finger:
    """One finger's contact: ``cop`` (3,) m, ``normal`` (3,) unit (the pressing direction,
    finger to object), ``t1`` (3,) unit in the pad plane, ``e_n`` m."""

    cop: tuple
    normal: tuple
    t1: tuple
    e_n: float


@dataclass(frozen=True, slots=True)
class Rig:
    """What the scene is built from.

    Attributes
    ----------
    mass : float
        kg.
    center_of_mass : (3,) float
        m.
    inertia : (3, 3) float
        kg m^2, about the centre of mass.
    fingers : tuple of Finger
    mu : float
    force : float
        N, the force limit of each pad (independent) or of the mechanism, per pad (coupled).
    coupled : bool
        The pads are one mechanism (a tendon through one actuator): equal forces.
    """

    mass: float
    center_of_mass: tuple
    inertia: tuple
    fingers: tuple
    mu: float
    force: float
    coupled: bool


def _v(x) -> str:
    return " ".join(repr(float(v)) for v in np.ravel(x))


def steps(seconds: float) -> int:
    """Time steps in ``seconds``."""
    return int(round(seconds / TIMESTEP))


def servo(force: float) -> tuple[float, float, float]:
    """A servo's stiffness (N/m), critical damping (N s/m) and pad mass (kg) for a force
    limit (N): ``force`` per ``SERVO_TRAVEL``, oscillating at ``SERVO_PERIOD``."""
    kp = force / SERVO_TRAVEL
    omega = 2.0 * np.pi / SERVO_PERIOD
    return kp, 2.0 * kp / omega, kp / omega**2


def mjcf(rig: Rig) -> str:
    """The MJCF text of the scene: gravity off, the pads' servos yet to be set (``engine``)."""
    inertia = np.asarray(rig.inertia, float)
    full = (inertia[0, 0], inertia[1, 1], inertia[2, 2], inertia[0, 1], inertia[0, 2], inertia[1, 2])
    kp, kv, pad_mass = servo(rig.force)
    faces, pads, pairs, joints = [], [], [], []
    for k, f in enumerate(rig.fingers):
        n, t1 = np.asarray(f.normal, float), np.asarray(f.t1, float)
        t2 = np.cross(n, t1)
        cop = np.asarray(f.cop, float)
        faces.append(f'<geom name="face{k}" type="box" size="{_v((FACE_HALF, FACE_HALF, FACE_DEPTH))}" '
                     f'pos="{_v(cop + FACE_DEPTH * n)}" xyaxes="{_v(np.r_[t1, t2])}" contype="0" conaffinity="0"/>')
        pads.append(f'<body name="pad{k}" pos="{_v(cop - (TIP_RADIUS + GAP) * n)}" gravcomp="1">'
                    f'<joint name="slide{k}" type="slide" axis="{_v(n)}" damping="{JOINT_DAMPING!r}"/>'
                    f'<geom name="tip{k}" type="sphere" size="{TIP_RADIUS!r}" mass="{_v(pad_mass)}" '
                    f'contype="0" conaffinity="0"/></body>')
        # a point contact has no torsion at all: condim 3, the friction cone alone
        condim, spin = (4, rig.mu * f.e_n) if f.e_n > 0 else (3, 0.0)
        pairs.append(f'<pair geom1="face{k}" geom2="tip{k}" condim="{condim}" '
                     f'friction="{_v((rig.mu, rig.mu, spin, 0.0, 0.0))}" '
                     f'solref="{_v(SOLREF)}" solimp="{_v(SOLIMP)}"/>')
        joints.append(f'<joint joint="slide{k}" coef="1"/>')
    drive = f'kp="{_v(kp)}" kv="{_v(kv)}" forcelimited="true" forcerange="{_v((-rig.force, rig.force))}"'
    if rig.coupled:
        tendon = f'<tendon><fixed name="mechanism">{"".join(joints)}</fixed></tendon>'
        actuators = f'<position tendon="mechanism" {drive}/>'
    else:
        tendon = ""
        actuators = "".join(f'<position joint="slide{k}" {drive}/>' for k in range(len(rig.fingers)))
    return (
        f'<mujoco model="softgrasp">'
        f'<option timestep="{TIMESTEP!r}" gravity="0 0 0" cone="elliptic" integrator="implicitfast" '
        f'noslip_iterations="{NOSLIP_ITERATIONS}" impratio="{IMPRATIO!r}"/>'
        f'<worldbody><body name="object"><freejoint name="object"/>'
        f'<inertial pos="{_v(rig.center_of_mass)}" mass="{_v(rig.mass)}" fullinertia="{_v(full)}"/>'
        f'{"".join(faces)}</body>{"".join(pads)}</worldbody>'
        f'<contact>{"".join(pairs)}</contact>{tendon}<actuator>{actuators}</actuator></mujoco>'
    )


def inertia(vertices, faces, watertight: bool, mass: float, center_of_mass) -> np.ndarray:
    """(3, 3) kg m^2 about ``center_of_mass``: the solid mesh at uniform density (its
    bounding box where it is not watertight), moved to the given centre of mass by the
    parallel-axis rule."""
    vertices = np.asarray(vertices, float)
    if watertight:
        solid = trimesh.Trimesh(vertices, faces, process=False)
        own = solid.moment_inertia * (mass / solid.volume)
        centroid = solid.center_mass
    else:
        lo, hi = vertices.min(axis=0), vertices.max(axis=0)
        a, b, c = hi - lo
        own = mass / 12.0 * np.diag([b * b + c * c, a * a + c * c, a * a + b * b])
        centroid = (lo + hi) / 2
    r = np.asarray(center_of_mass, float) - centroid
    return own + mass * (r @ r * np.eye(3) - np.outer(r, r))
