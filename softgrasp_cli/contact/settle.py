"""Settled contact: the small rigid motion of the object under which the pads' pressures balance.

docs/quality.md, "Settled contact". The pads stay where the grasp put them; the object moves
by ``X -> c + R (X - c) + t`` about its centre of mass ``c``, in the object frame as placed
(the *world* here). Moving the object is moving each pad by the inverse, so every state is
pressed afresh and its integrals stay exact; depth mode keeps each pad's pressed plane fixed
in the world (``plane_press``: ``press_pad``'s patch without its search for the touch), force
mode each pad's force at its target (``patch.press_pad``).

The unknowns are the motions along the wrenches the pads' normal pressures can exert (for two
opposed pads: the translation along the closing axis and the rotations about the two axes of
the pad plane) that those pressures resist; sliding in a pad plane, turning about a pad normal
(and turning a sphere about its centre) are held by friction and stay zero. In depth mode
the search first goes down the Winkler layer's energy ``E = sum (1/2) integral(u^2 dA)`` (per
unit stiffness) to its local minimum, Newton with a line search on ``E`` (``_descend``), then
balances the normal pressures exactly (a balance that creeps hands back to the energy, once,
down to its minimum); force mode, where the pads move to keep their forces and ``E`` is no
potential of the wrench, goes straight to the balance. The balance: damped
Newton steps (Levenberg-Marquardt in a trust region on how far the pads' corners move) on a
Jacobian in closed form from the patch moments: a small motion changes the displacement ``u``
by an affine function on every contact piece, and the contact region's edge moves only where
``u = 0``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .. import tolerances
from . import integrate, pads
from ..compiled import kernel
from ..frames import cross_rows
from .mesh import PreparedMesh
from .patch import Patch, press_pad, with_e_n
from .plane_press import PadMemo, press_to_plane

#: Newton steps before the search gives up (``settle_not_converged``); a grasp that settles
#: takes 2 to 6.
ITERATIONS = 30

#: Damped steps tried from one state before the search gives up; the damping (of
#: Levenberg-Marquardt, in units of 1 / h_max^2 against the Jacobian per unit corner motion)
#: starts at ``DAMPING_START`` and grows by ``DAMPING_UP`` per failed step, while the trust
#: radius (h_max at most) halves.
ATTEMPTS = 6
DAMPING_START = 1e-6
DAMPING_UP = 10.0

#: A pressure wrench direction is an unknown when its singular value is at least this
#: fraction of the largest: normals opposed to rounding leave values near 1e-16.
SPAN = 1e-6

#: The pressures resist a motion when moving the pads' corners by h_max that way changes
#: their net wrench by at least this fraction of the squeeze; the wrench along motions they do
#: not resist (a sphere turning about its centre) is friction's to hold.
RANGE = 1e-3

#: Newton steps over which the residual must at least halve: a search that creeps on (each
#: step a little lower, the object turning on) has no balanced pose nearby to converge to.
STALL = 8

#: A search that creeps while the squeeze (the sum of the pads' forces) has fallen below this
#: fraction of the squeeze as placed is the object turning out of the grip (would_twist_out).
LETTING_GO = 0.1

#: Halvings of a Newton step on the contact energy before the search gives up, and the
#: Armijo fraction of the predicted fall the energy must at least fall by.
LINE_SEARCH = 30
ARMIJO = 1e-4

#: Near the rest the predicted fall of ``E`` drops below its rounding (a fraction of ``E``
#: about the residual squared); there a step is taken when it lowers the residual.
ROUNDING = 1e-10

#: A step of the energy search may keep no less than this fraction of the squeeze.
HOLD = 0.25

#: A step of the energy search that a pad letting go (or the rotation bound) cuts below this
#: fraction of h_max of pad-corner travel ends it as a twist out: the object sits where the
#: pad leaves it, the energy still falling that way.
KINK = 0.05


@dataclass(frozen=True, slots=True)
class Press:
    """How a pad is pressed again at a moved pose (``patch.press_pad``'s limits).

    Attributes
    ----------
    pad : PadShape
    start : float or None
        Depth (m, along the normal from the pad's point) where the pad starts.
    travel : float or None
        Farthest (m) the pad may slide from ``start`` before touching.
    """

    pad: pads.PadShape
    start: float | None = None
    travel: float | None = None


@dataclass(frozen=True, slots=True)
class Settled:
    """A grasp at rest, or why it does not come to rest.

    Attributes
    ----------
    patches : tuple of Patch
        Object frame, at the settled pose; where the search stopped when it does not settle
        (there ``e_n`` may be NaN: the search presses without it).
    normals, t1 : (m, 3) float
        Each pad's pressing direction and first axis, object frame.
    rotation : (3, 3) float
        ``R`` of the object's motion ``X -> c + R (X - c) + t``.
    translation : (3,) float
        ``t``, m.
    residual : float
        Largest component of the net pressure wrench over the squeeze (moments over the
        grasp's size), along the unknowns.
    iterations : int
        Newton steps taken.
    failure : str or None
        Why the object does not settle: ``twist`` text (it would twist out) or ``converge``
        text (no convergence); None when it settles.
    twists_out : bool
        The failure is a twist out (a rotation over ``tolerances.SETTLE_ROTATION``, a pad
        losing contact or beyond its travel).
    """

    patches: tuple
    normals: np.ndarray
    t1: np.ndarray
    rotation: np.ndarray
    translation: np.ndarray
    residual: float
    iterations: int
    failure: str | None = None
    twists_out: bool = False

    @property
    def moved(self) -> bool:
        """Whether the object moved at all (a grasp balanced as placed does not)."""
        return bool(self.translation.any() or (self.rotation != np.eye(3)).any())

    @property
    def angle(self) -> float:
        """Rotation angle of ``R``, rad."""
        return rotation_angle(self.rotation)

    @property
    def axis(self) -> np.ndarray:
        """Unit rotation axis of ``R``, object frame; zeros for no rotation."""
        v = _vee(self.rotation - self.rotation.T)
        length = float(np.linalg.norm(v))
        return v / length if length > 0.0 else np.zeros(3)


def rotation_angle(r: np.ndarray) -> float:
    """The angle (rad) of a rotation matrix, accurate for small angles too."""
    return _rotation_angle(np.asarray(r, dtype=np.float64))


def rotation(omega) -> np.ndarray:
    """(3, 3) the rotation by the vector ``omega`` (its length in rad), Rodrigues' formula."""
    return _rotation(np.asarray(omega, dtype=np.float64))


@kernel
def _rotation_angle(r):
    """``rotation_angle``: from the skew part's length (the sine) and the trace (the cosine)."""
    sine = np.sqrt((r[2, 1] - r[1, 2]) ** 2 + (r[0, 2] - r[2, 0]) ** 2 + (r[1, 0] - r[0, 1]) ** 2) / 2.0
    return np.arctan2(sine, (r[0, 0] + r[1, 1] + r[2, 2] - 1.0) / 2.0)


@kernel
def _rotation(omega):
    """``rotation``: ``I + a K + b K^2`` with ``K`` the cross-product matrix of ``omega``."""
    angle = np.sqrt(omega[0] ** 2 + omega[1] ** 2 + omega[2] ** 2)
    k = np.array([[0.0, -omega[2], omega[1]], [omega[2], 0.0, -omega[0]], [-omega[1], omega[0], 0.0]])
    if angle < 1e-8:  # the series to the last digit
        a, b = 1.0, 0.5
    else:
        a, b = np.sin(angle) / angle, (1.0 - np.cos(angle)) / angle**2
    out = np.eye(3) + a * k
    for i in range(3):
        for j in range(3):
            out[i, j] += b * (k[i, 0] * k[0, j] + k[i, 1] * k[1, j] + k[i, 2] * k[2, j])
    return out


def settle(mesh: PreparedMesh, patches, presses, center, *, h_max: float, press: str = "depth",
           stiffness: float | None = None, f_max: float | None = None) -> Settled:
    """The pose where the pads' normal pressures on the object balance.

    Parameters
    ----------
    mesh : PreparedMesh
    patches : sequence of Patch
        Every pad pressed at the grasp (all in contact), object frame.
    presses : sequence of Press
        How each pad is pressed again.
    center : (3,) float
        Centre of mass, m.
    h_max, press, stiffness, f_max
        As ``patch.press_pad``: the grasp's pressing.

    Returns
    -------
    settled : Settled
    """
    c = np.asarray(center, dtype=np.float64)
    world = _World(mesh, tuple(patches), tuple(presses), c, h_max, press, stiffness, f_max)
    state = _State(np.eye(3), np.zeros(3), world.patches)
    w = world.wrench(state)[0]
    if np.max(np.abs(w)) <= tolerances.SETTLE_RESIDUAL:  # balanced as placed: nothing moves
        return world.result(state, float(np.max(np.abs(w))), 0)
    squeeze0, start = sum(p.volume for p in world.patches), 0
    if press == "depth":  # near the rest by the energy, then balance the normal pressures
        state, start = _descend(world, state)
        if isinstance(state, Settled):
            return state
        w = world.wrench(state)[0]
    damping, balance, reach, history, stuck, resumed = 0.0, None, h_max, [], None, press != "depth"
    for iteration in range(start, start + ITERATIONS + 1):
        model = world.model(state, balance)
        balance = model.range  # what the pressures resist as placed, they must balance
        res = float(np.max(np.abs(model.range.T @ w)))
        if res > tolerances.SETTLE_RESIDUAL and stuck:
            # the wrench left may lie along a motion the pressures resisted where the balance
            # began but no longer resist here (its stiffness fell below RANGE): friction's, as
            # for the motions never resisted
            res = float(np.max(np.abs(world.model(state).range.T @ w)))
            if res > tolerances.SETTLE_RESIDUAL and resumed:
                return world.result(state, *stuck)
            if res > tolerances.SETTLE_RESIDUAL:
                # the balance creeps along a motion the pressures barely resist: the energy
                # decides where the object goes from here, on down to its minimum (then
                # balanced once more) or out of the grip
                state, resumed = _descend(world, state, to_minimum=True)[0], True
                if isinstance(state, Settled):
                    return state
                w = world.wrench(state)[0]
                damping, balance, reach, history, stuck = 0.0, None, h_max, [], None
                continue
        if res <= tolerances.SETTLE_RESIDUAL:
            # a grasp balanced as placed keeps its record (docs/quality.md); one that moved
            # must rest stably
            curvature = _curvature(world, state) if press == "depth" and iteration > 0 else np.inf
            if curvature < -RANGE:  # a saddle of E: the slightest turn and it goes on turning
                return world.result(state, res, iteration, (
                    f"the balanced pose ({np.degrees(rotation_angle(state.rotation)):.3g} degrees) is "
                    f"unstable: the contact energy falls along a motion the pressures resist "
                    f"(curvature {curvature:.3g} of the squeeze per h_max)"), twists_out=True)
            return world.result(state, res, iteration)
        if iteration == start + ITERATIONS:
            break
        squeeze = sum(p.volume for p in state.patches)
        for _ in range(ATTEMPTS):
            trial, failure = world.moved(state, model.step(w, damping, reach))
            if trial is not None:
                trial_w = world.wrench(trial)[0]
                # a step that lets go of the object is no way to balance it
                if (np.linalg.norm(model.range.T @ trial_w) < (1.0 - 1e-4) * np.linalg.norm(model.range.T @ w)
                        and sum(p.volume for p in trial.patches) > 0.5 * squeeze):
                    break
                failure = None
            damping = max(DAMPING_UP * damping, DAMPING_START)
            reach /= 2.0
        else:
            if failure is not None:
                return world.result(state, res, iteration, failure, twists_out=True)
            stuck = (res, iteration, (
                f"no step lowers the residual {res:.3g} of the squeeze after {iteration} steps (turned "
                f"{np.degrees(rotation_angle(state.rotation)):.3g} degrees)"))
            continue
        state, w = trial, trial_w
        history.append(float(np.linalg.norm(balance.T @ w)))
        if len(history) > STALL and history[-1] > 0.5 * history[-1 - STALL]:
            res = float(np.max(np.abs(balance.T @ w)))
            held = sum(p.volume for p in state.patches) / squeeze0
            if rotation_angle(state.rotation) > 0.95 * tolerances.SETTLE_ROTATION:
                return world.result(state, res, iteration + 1, (
                    f"the object turns on to {np.degrees(rotation_angle(state.rotation)):.3g} degrees (the bound "
                    f"is {np.degrees(tolerances.SETTLE_ROTATION):.3g}) with the pressures still unbalanced by "
                    f"{res:.3g} of the squeeze"), twists_out=True)
            if held < LETTING_GO:
                return world.result(state, res, iteration + 1, (
                    f"the object turns out of the pads' grip: {np.degrees(rotation_angle(state.rotation)):.3g} "
                    f"degrees after {iteration + 1} steps with the squeeze down to {100 * held:.2g} % and the "
                    f"pressures still unbalanced by {res:.3g} of it"), twists_out=True)
            stuck = (res, iteration + 1, (
                f"the search creeps (no balanced pose nearby?): turned "
                f"{np.degrees(rotation_angle(state.rotation)):.3g} degrees after {iteration + 1} steps with the "
                f"residual still {res:.3g} of the squeeze"))
            continue
        damping = damping / DAMPING_UP if damping > DAMPING_START else 0.0
        reach = min(2.0 * reach, h_max)
    return world.result(state, res, ITERATIONS, f"not converged in {ITERATIONS} steps "
                                                f"(residual {res:.3g} of the squeeze)")


def energy(patches) -> float:
    """The Winkler layer's stored energy over its stiffness, ``sum (1/2) integral(u^2 dA)``
    (m^4), closed form on each piece from its second area moments (``u`` is affine there)."""
    return sum(_energy(p.pieces.u, _moments(p)) for p in patches)


@kernel
def _energy(u, moments):
    """``(1/2) integral(u^2 dA)`` over pieces with ``u = a + b x + c y`` and moments (6, N)."""
    total = 0.0
    for j in range(len(u)):
        a, b, c = u[j, 0], u[j, 1], u[j, 2]
        total += (a * a * moments[0, j] + 2.0 * a * (b * moments[1, j] + c * moments[2, j])
                  + b * b * moments[3, j] + 2.0 * b * c * moments[4, j] + c * c * moments[5, j])
    return 0.5 * total


def _moments(patch: Patch) -> np.ndarray:
    """(6, N) area moments ``[A, Sx, Sy, Sxx, Sxy, Syy]`` of a patch's pieces."""
    p = patch.pieces
    return (p.moments if p.moments is not None else integrate.moments(p.polygons, p.counts)).T


def _descend(world: "_World", state: "_State", to_minimum: bool = False) -> tuple["_State | Settled", int]:
    """Depth mode, the search's first stage: down the layer's energy ``E`` to its local
    minimum along the unknowns the normal pressures resist where it starts.

    The pads' planes stay, so ``-grad E`` is the pressure wrench on the object, its normal
    part and, where the surface slopes under a pad, a tangential part of the order of the
    slope (friction's, which the balance of ``settle`` leaves out); a stable rest is a local
    minimum. Newton steps (the Hessian taken as minus the symmetric part of the normal
    wrench's Jacobian, made positive definite) of at most ``h_max`` of pad-corner travel, cut
    to where the pads' forces to first order keep ``HOLD`` of the squeeze and every pad, then
    halved until ``E`` falls by Armijo's rule with ``HOLD`` of the squeeze held: ``E`` falls
    at every step, so the search cannot cycle or creep back. It hands over to the balance
    once a whole Newton step (within the travel) lowers ``E``, the rest then being near, or
    with ``to_minimum`` once ``E``'s gradient along the unknowns is down to the residual
    tolerance. Returns the state reached (and the steps taken), or the record of a twist out:
    ``E`` falling on towards zero with the contact letting go (the squeeze below
    ``LETTING_GO``, or a pad's force vanishing within ``KINK`` of travel), the rotation bound
    or a pad's travel in the way.
    """
    to_twist = world.to_twist
    squeeze0 = sum(p.volume for p in world.patches)  # as placed
    e = world.energy(state.patches)
    keep, floor, res = None, 0.0, np.inf
    for iteration in range(ITERATIONS + 1):
        squeeze = sum(p.volume for p in state.patches)
        grad = to_twist.T @ energy_gradient(world, state)  # dE / dz, z in corner travel (m)
        jac, rates = world.jacobian(state)
        hess = -to_twist.T @ (0.5 * (jac + jac.T)) @ to_twist
        if keep is None:  # the motions the normal pressures resist as placed (as _World.model)
            w = world.wrench(state)[0]
            left, sigma, vt = np.linalg.svd(world.unit(state), full_matrices=False)
            resisted = sigma * world.h_max >= RANGE
            if np.max(np.abs(left[:, resisted].T @ w), initial=0.0) <= tolerances.SETTLE_RESIDUAL:
                return state, 0  # balanced along them as placed; the rest is friction's
            keep, floor = vt[resisted].T, RANGE * squeeze / world.h_max
        g = keep.T @ grad
        res = float(np.max(np.abs(g))) / squeeze if len(g) else 0.0
        if res <= tolerances.SETTLE_RESIDUAL or iteration == ITERATIONS:
            return state, iteration
        vals, vecs = np.linalg.eigh(keep.T @ hess @ keep)
        step = -(vecs @ ((vecs.T @ g) / np.maximum(np.abs(vals), floor)))
        twist = to_twist @ (keep @ step)
        reach = float(np.max(np.abs(world.corner_arms @ twist)))
        scale = min(1.0, world.h_max / reach) if reach > 0.0 else 1.0  # the pads' travel per step
        # the step is cut to where the pads' forces, to first order (their closed-form rates),
        # still hold HOLD of the squeeze and every pad: trials then seldom fail, and a pad
        # whose force would vanish within KINK of travel is letting go
        forces, rate = np.array([p.volume for p in state.patches]), rates @ twist
        lets_go = forces / np.maximum(-rate, tolerances.TINY * squeeze)
        keeping = (1.0 - HOLD) * squeeze / max(-float(rate.sum()), tolerances.TINY * squeeze)
        scale = min(scale, float(lets_go.min()), keeping)
        if scale * reach < KINK * world.h_max and scale == lets_go.min():
            k = int(np.argmin(lets_go))
            return world.result(state, res, iteration, (
                f"finger {k + 1} lets go: its force would vanish within {scale * reach:.3g} m of pad travel "
                f"while the contact energy falls on ({np.degrees(rotation_angle(state.rotation)):.3g} degrees after "
                f"{iteration} steps)"), twists_out=True), iteration
        slope, failure = float(g @ step), None
        for attempt in range(LINE_SEARCH):
            # a trial whose outcome is a halving whatever its pads (neither near a kink nor
            # E's rounding, nor the last) is given up as soon as one pad's energy alone
            # breaks Armijo's rule: E only adds up
            decisive = (scale * reach < KINK * world.h_max or -scale * slope <= ROUNDING * e
                        or attempt == LINE_SEARCH - 1)
            trial, failure = world.moved(state, scale * twist,
                                         bound=np.inf if decisive else e + ARMIJO * scale * slope)
            if trial is None and failure is None:
                scale /= 2.0
                continue
            if trial is None and scale * reach < KINK * world.h_max:
                # a pad lets go (or the object reaches the rotation bound) right here, the
                # energy falling on: no rest on this side
                return world.result(state, res, iteration, failure, twists_out=True), iteration
            if trial is not None:
                trial_e = world.energy(trial.patches)
                # a step that lets go of the object is no way to rest it: shorter steps
                # follow the valley of E it lies in
                if (trial_e <= e + ARMIJO * scale * slope
                        and sum(p.volume for p in trial.patches) > HOLD * squeeze):
                    break
                if -scale * slope <= ROUNDING * e:
                    return state, iteration  # the fall is below E's rounding: at its minimum
                world.deepest = int(np.argmax([world.energy([p]) for p in trial.patches]))
            scale /= 2.0
        else:
            if failure is not None:
                return world.result(state, res, iteration, failure, twists_out=True), iteration
            return state, iteration
        state, e = trial, trial_e
        if scale == 1.0 and not to_minimum:  # a whole Newton step: the rest is near, the balance's to finish
            return state, iteration + 1
        held = sum(p.volume for p in state.patches) / squeeze0
        if held < LETTING_GO:  # E falls towards zero as the contact vanishes: no rest nearby
            return world.result(state, res, iteration + 1, (
                f"no stable rest: the contact energy falls on as the object turns out of the pads' grip "
                f"({np.degrees(rotation_angle(state.rotation)):.3g} degrees after {iteration + 1} steps, the "
                f"squeeze down to {100 * held:.2g} %)"), twists_out=True), iteration + 1
    return state, ITERATIONS


def _curvature(world: "_World", state: "_State") -> float:
    """Least curvature of ``E`` (minus the symmetric part of the normal wrench's Jacobian)
    over the motions the pressures resist, in squeeze per ``h_max`` of corner travel."""
    to_twist = world.to_twist
    squeeze = world.wrench(state)[1]
    jac = world.jacobian(state)[0]
    _, sigma, vt = np.linalg.svd(world.unit(state), full_matrices=False)
    keep = vt[sigma * world.h_max >= RANGE].T
    if keep.shape[1] == 0:
        return np.inf
    hess = -keep.T @ to_twist.T @ (0.5 * (jac + jac.T)) @ to_twist @ keep
    return float(np.linalg.eigvalsh(hess)[0]) * world.h_max / squeeze


def energy_gradient(world: "_World", state: "_State") -> np.ndarray:
    """(6,) ``dE / d twist`` (world twist ``(dt, d omega)`` about the moved centre of mass),
    ``-sum integral(u m dA)`` with ``m`` the pieces' normals scaled to ``m . n = 1``: the
    normal pressures' wrench and, where the surface slopes under a pad, the tangential part
    the pad's friction holds."""
    c = world.center + state.translation
    return -sum(world.local(k, patch, c)[0][5] for k, patch in enumerate(state.patches))


@dataclass(frozen=True, slots=True)
class _Model:
    """The linear model of the scaled wrench at a state, in motions that move the pads'
    corners by unit length: ``range`` (6, k), the wrench directions to balance; a step to
    cancel the wrench along them."""

    range: np.ndarray
    left: np.ndarray  # (k, j) and sigma (j,), motions (6, j) twists: the SVD of the model
    sigma: np.ndarray
    motions: np.ndarray
    h_max: float
    arms: np.ndarray

    def step(self, w: np.ndarray, damping: float, radius: float) -> np.ndarray:
        """(6,) world twist of a damped Newton step (Levenberg-Marquardt, ``damping`` in
        units of ``1 / h_max^2``), shortened so that no pad corner moves more than
        ``radius`` (m) along its normal."""
        lam = damping / self.h_max**2
        twist = self.motions @ (-(self.sigma / (self.sigma**2 + lam)) * (self.left.T @ (self.range.T @ w)))
        reach = float(np.max(np.abs(self.arms @ twist)))
        return twist * min(1.0, radius / reach) if reach > 0.0 else twist


@dataclass(frozen=True, slots=True)
class _State:
    rotation: np.ndarray
    translation: np.ndarray
    patches: tuple


class _World:
    """The pads as placed (world frame) and how to press them against the moved object."""

    def __init__(self, mesh, patches, presses, center, h_max, press, stiffness, f_max):
        self.mesh, self.patches, self.presses, self.center = mesh, patches, presses, center
        self.h_max, self.press, self.stiffness, self.f_max = h_max, press, stiffness, f_max
        self.frames = np.array([p.frame for p in patches])  # rows n, t1, t2 per pad
        self.origins = np.array([p.origin for p in patches])
        # pad coordinates are the world's: the depth of each pressed plane stays
        self.planes = np.array([_plane(p) for p in patches])
        # force mode: a pad short of its force at h_max stopped there, and stays as in depth mode
        self.follows = [press == "force" and p.depth < h_max for p in patches]
        # the corners of the pads' bounds, how a twist (dt, d omega) moves them along their
        # pad's normal, and the grasp's size (moments are compared with forces over it)
        self.corner_arms, size = _corner_arms(self.frames, self.origins, np.array([p.pad.bounds for p in patches]),
                                              center)
        self.size = max(size, tolerances.TINY)
        self.scale = np.concatenate([np.ones(3), np.full(3, 1.0 / self.size)])
        twists = self.scale[:, None] * self._unknowns()  # the unknowns as twists (dt, d omega)
        # the unknowns rescaled to unit corner motion: R of the QR of the corners' motions
        whiten = np.linalg.qr(self.corner_arms @ twists, mode="r")
        self.to_twist = twists @ np.linalg.inv(whiten)  # unit corner motion -> world twist
        # each patch's moments and first-order terms, once: several stages ask at a state
        self._memo, self._jacobian, self._wrench = {}, (None, None), (None, None)
        self.memos = [PadMemo() for _ in patches]  # per pad: what its last pressing found
        self.deepest = 0  # the pad that last stored the most energy at a failed trial

    def moments(self, patch: Patch) -> np.ndarray:
        """(6, N) ``_moments`` of a patch, once per patch."""
        hit = self._memo.get(id(patch))
        if hit is None or hit[0] is not patch:
            hit = self._memo[id(patch)] = [patch, _moments(patch), None, None]
        return hit[1]

    def local(self, k: int, patch: Patch, c) -> tuple:
        """``_first_order`` of pad ``k``'s patch about ``c``, and the patch's moments."""
        moments = self.moments(patch)
        hit = self._memo[id(patch)]
        if hit[2] is None or not np.array_equal(hit[2], c):
            n, t1, t2 = self.frames[k]
            # a force-mode pad pressed h_max beyond its first touch follows that touch
            deep = _deepest(patch)[0] if self.follows[k] and patch.depth >= self.h_max else -1
            hit[2:] = [np.array(c), _first_order(patch, n, t1, t2, self.origins[k], _plane(patch), c, moments, deep)]
        return hit[3], moments

    def energy(self, patches) -> float:
        """``energy`` of a state's patches."""
        return sum(_energy(p.pieces.u, self.moments(p)) for p in patches)

    def _unknowns(self) -> np.ndarray:
        """(6, r) orthonormal basis of the scaled pressure wrenches (force, moment / size)."""
        n, t1, t2 = self.frames[:, 0], self.frames[:, 1], self.frames[:, 2]
        zero = np.zeros_like(n)
        arm = cross_rows(self.origins - self.center, n) / self.size
        rows = np.concatenate([np.hstack([n, arm]), np.hstack([zero, t1]), np.hstack([zero, t2])])
        _, s, vt = np.linalg.svd(rows)
        return vt[s > SPAN * s[0]].T

    def wrench(self, state: _State) -> tuple[np.ndarray, float]:
        """Scaled net pressure wrench (world) about the moved centre of mass, and the squeeze."""
        if self._wrench[0] is not state:  # the stages ask again at the state they end on
            volumes = np.array([p.volume for p in state.patches])
            cops = np.array([p.cop for p in state.patches])
            w, squeeze = _scaled_wrench(cops, volumes, self.frames, state.rotation, state.translation, self.center,
                                        self.scale)
            self._wrench = (state, (w, squeeze))
        return self._wrench[1]

    def model(self, state: _State, balance: np.ndarray | None = None) -> _Model:
        """The Jacobian at ``state`` in unit corner motions along the unknowns, for the wrench
        along ``balance`` (6, k); by default along the range of the Jacobian, the directions
        where the pressures resist a motion."""
        unit = self.unit(state)
        if balance is None:
            u, sigma, _ = np.linalg.svd(unit, full_matrices=False)
            balance = u[:, sigma * self.h_max >= RANGE]
        left, sigma, vt = np.linalg.svd(balance.T @ unit, full_matrices=False)
        keep = sigma > 1e-12 * sigma[0] if len(sigma) else np.zeros(0, bool)
        return _Model(balance, left[:, keep], sigma[keep], self.to_twist @ vt[keep].T, self.h_max, self.corner_arms)

    def unit(self, state: _State) -> np.ndarray:
        """(6, r) derivative of the scaled wrench by unit corner motions along the unknowns."""
        w, squeeze = self.wrench(state)
        jac, rates = self.jacobian(state)
        # the residual is the wrench over the squeeze, which moves too
        return ((jac * self.scale[:, None] - np.outer(w, rates.sum(axis=0))) / squeeze) @ self.to_twist

    def jacobian(self, state: _State) -> tuple[np.ndarray, np.ndarray]:
        """(6, 6) derivative of the world wrench (per unit stiffness) by a world twist
        ``(dt, d omega)`` about the moved centre of mass, and (m, 6) those of the pads'
        forces (their sum: the squeeze's)."""
        if self._jacobian[0] is state:  # the stages ask again at the state they end on
            return self._jacobian[1]
        c = self.center + state.translation
        m = len(state.patches)
        i0s, ixs, iys = np.empty((m, 6)), np.empty((m, 6)), np.empty((m, 6))
        for k, patch in enumerate(state.patches):
            (g_deep, i0, ix, iy, mom, _), _ = self.local(k, patch, c)
            if self.follows[k]:
                if patch.depth < self.h_max:
                    shift = -i0 / mom[0]  # the pad follows to keep its force
                else:  # pressed h_max beyond its first touch, which moves
                    _, x, y = _deepest(patch)
                    shift = g_deep[0] + g_deep[1] * x + g_deep[2] * y
                i0, ix, iy = i0 + mom[0] * shift, ix + mom[1] * shift, iy + mom[2] * shift
            i0s[k], ixs[k], iys[k] = i0, ix, iy
        volumes = np.array([p.volume for p in state.patches])
        jac, rates = _wrench_jacobian(self.frames, self.origins, c, volumes, i0s, ixs, iys), i0s
        self._jacobian = (state, (jac, rates))
        return jac, rates

    def moved(self, state: _State, step, bound: float = np.inf) -> tuple[_State | None, str | None]:
        """The state after a world twist ``step``, or None and why it is out of reach; None
        and None once a pad alone stores more energy than ``bound`` (then the pad that last
        did, ``deepest``, is pressed first; else the pads in their order, the first to lose
        contact being the one named)."""
        r = rotation(step[3:]) @ state.rotation
        t = state.translation + step[:3]
        angle = rotation_angle(r)
        if angle > tolerances.SETTLE_ROTATION:
            return None, (f"the object would turn by {np.degrees(angle):.3g} degrees (more than "
                          f"{np.degrees(tolerances.SETTLE_ROTATION):.3g})")
        out = [None] * len(state.patches)
        order = range(len(out))
        if bound < np.inf:
            order = [self.deepest] + [k for k in order if k != self.deepest]
        for k in order:
            pressed = self._press(k, r, t)
            if pressed is None:
                return None, f"finger {k + 1} would lose contact or close beyond its travel"
            if bound < np.inf and self.energy([pressed]) > bound:
                self.deepest = k
                return None, None
            out[k] = pressed
        return _State(r, t, tuple(out)), None

    def _press(self, k, r, t) -> Patch | None:
        """Pad ``k`` pressed against the object moved by ``(r, t)``, object frame."""
        o = self.center + r.T @ (self.origins[k] - self.center - t)
        frame = self.frames[k] @ r  # rows R^T n, R^T t1, R^T t2
        limits = self.presses[k]
        if self.follows[k]:
            patch = press_pad(self.mesh, o, frame[0], limits.pad, self.h_max, press="force", stiffness=self.stiffness,
                              f_max=self.f_max, pad_axis=frame[1], start=limits.start, travel=limits.travel)
            return patch if patch.in_contact else None
        # the pressed plane is known: press_pad's patch without its search for the touch
        return press_to_plane(self.mesh, o, frame, limits.pad, self.planes[k], start=limits.start,
                              travel=limits.travel, torsion=False, memo=self.memos[k])

    def result(self, state: _State, res: float, iterations: int, failure: str | None = None,
               twists_out: bool = False) -> Settled:
        normals = self.frames[:, 0] @ state.rotation  # rows R^T n
        t1 = self.frames[:, 1] @ state.rotation
        # e_n is only judged where the object rests: the search pressed without it
        patches = state.patches if failure else tuple(with_e_n(p) if np.isnan(p.e_n) else p for p in state.patches)
        return Settled(patches, normals, t1, state.rotation, state.translation, res, iterations,
                       failure, twists_out)


def _first_order(patch: Patch, n, t1, t2, o, plane, c, moments, deep: int = -1):
    """Derivatives (6-vectors, by a world twist ``(dt, d omega)`` about ``c``) of
    ``integral(u)``, ``integral(x u)`` and ``integral(y u)`` over a patch, ``(G0, Gx, Gy)``
    of its piece ``deep`` (``du = -(G0 + Gx x + Gy y) . twist``; zeros for -1), the patch's
    area moments ``[A, Sx, Sy]`` and ``integral(u m dA)`` (as a twist's dual: ``-dE / d twist``).

    A surface point at pad coordinates ``(x, y)`` is ``X = o + x t1 + y t2 + z n`` with
    ``z = plane - u``; moving it by ``dX`` changes ``u`` by ``-m . dX``, ``m = n + b t1 + c t2``
    the face's normal scaled to ``m . n = 1``.
    """
    return _first_order_terms(patch.pieces.u, float(plane), np.array([n, t1, t2]),
                              np.asarray(o - c, dtype=np.float64), moments, deep)


@kernel
def _cross(a, b):
    """``a x b`` of two (3,) vectors."""
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


@kernel
def _first_order_terms(u, plane, frame, r, moments, deep):
    """``_first_order``: piece ``deep``'s rows ``G0, Gx, Gy`` (3, 6), the integrals'
    derivatives, the moments' sums ``[A, Sx, Sy]`` and the pull
    ``integral(u (G0 + Gx x + Gy y) dA)``, for ``u`` (N, 3), the pad's frame rows
    ``n, t1, t2``, ``r = o - c`` and the pieces' moments (6, N)."""
    # expanded over fixed 6-vectors (no cross product per piece):
    # G0 = (n, r x n) + b (t1, r x t1) + c (t2, r x t2) + (plane - a)(b (0, n x t1) + c (0, n x t2)),
    # Gx = (0, (t1 - b n) x m), Gy = (0, (t2 - c n) x m), m = n + b t1 + c t2
    basis = np.zeros((6, 6))
    for i in range(3):
        basis[i, :3] = frame[i]
        basis[i, 3:] = _cross(r, frame[i])
    basis[3, 3:] = _cross(frame[0], frame[1])
    basis[4, 3:] = _cross(frame[0], frame[2])
    basis[5, 3:] = _cross(frame[1], frame[2])
    # every integral is sum_j (w0 G0 + wx Gx + wy Gy) over the pieces for weights (w0, wx, wy)
    # of piece j: its coefficients on the basis rows are summed first, the basis applied once
    coef = np.zeros((4, 6))  # rows: -i0, -ix, -iy, pull; columns: basis rows
    weights = np.empty((4, 3))
    sums = np.zeros(3)
    for j in range(len(u)):
        a, b, c = u[j, 0], u[j, 1], u[j, 2]
        depth = plane - a
        area, sx, sy, sxx, sxy, syy = (moments[0, j], moments[1, j], moments[2, j], moments[3, j],
                                       moments[4, j], moments[5, j])
        sums[0] += area
        sums[1] += sx
        sums[2] += sy
        weights[0, 0], weights[0, 1], weights[0, 2] = area, sx, sy
        weights[1, 0], weights[1, 1], weights[1, 2] = sx, sxx, sxy
        weights[2, 0], weights[2, 1], weights[2, 2] = sy, sxy, syy
        weights[3, 0] = a * area + b * sx + c * sy
        weights[3, 1] = a * sx + b * sxx + c * sxy
        weights[3, 2] = a * sy + b * sxy + c * syy
        for row in range(4):
            w0, wx, wy = weights[row, 0], weights[row, 1], weights[row, 2]
            coef[row, 0] += w0
            coef[row, 1] += w0 * b
            coef[row, 2] += w0 * c
            coef[row, 3] += w0 * depth * b - wx * (1.0 + b * b) - wy * b * c
            coef[row, 4] += w0 * depth * c - wx * b * c - wy * (1.0 + c * c)
            coef[row, 5] += wx * c - wy * b
    i0, ix, iy, pull = np.zeros(6), np.zeros(6), np.zeros(6), np.zeros(6)
    for q in range(6):
        for k in range(6):
            i0[q] -= coef[0, k] * basis[k, q]
            ix[q] -= coef[1, k] * basis[k, q]
            iy[q] -= coef[2, k] * basis[k, q]
            pull[q] += coef[3, k] * basis[k, q]
    g_deep = np.zeros((3, 6))
    if deep >= 0:
        b, c = u[deep, 1], u[deep, 2]
        depth = plane - u[deep, 0]
        for q in range(6):
            g_deep[0, q] = (basis[0, q] + b * basis[1, q] + c * basis[2, q] + depth * b * basis[3, q]
                            + depth * c * basis[4, q])
            g_deep[1, q] = -(1.0 + b * b) * basis[3, q] - b * c * basis[4, q] + c * basis[5, q]
            g_deep[2, q] = -b * c * basis[3, q] - (1.0 + c * c) * basis[4, q] - b * basis[5, q]
    return g_deep, i0, ix, iy, sums, pull


@kernel
def _wrench_jacobian(frames, origins, c, volumes, i0, ix, iy):
    """(6, 6) ``jacobian`` from each pad's frame (m, 3, 3), point (m, 3), force over the
    stiffness (m,) and its integrals' derivatives (m, 6 each)."""
    jac = np.zeros((6, 6))
    net = np.zeros(3)
    for k in range(len(volumes)):
        n, t1, t2 = frames[k, 0], frames[k, 1], frames[k, 2]
        arm, a1, a2 = _cross(origins[k] - c, n), _cross(t1, n), _cross(t2, n)
        for i in range(3):
            for q in range(6):
                jac[i, q] += n[i] * i0[k, q]
                jac[3 + i, q] += arm[i] * i0[k, q] + a1[i] * ix[k, q] + a2[i] * iy[k, q]
            net[i] += volumes[k] * n[i]
    # the moment's centre moves with the object: + hat(net)
    jac[3, 1] -= net[2]
    jac[3, 2] += net[1]
    jac[4, 0] += net[2]
    jac[4, 2] -= net[0]
    jac[5, 0] -= net[1]
    jac[5, 1] += net[0]
    return jac


@kernel
def _corner_arms(frames, origins, bounds, center):
    """(4 m, 6) rows ``(n, (X - c) x n)`` at the corners ``X`` of each pad's bounds (m, 2, 2),
    and the largest distance from ``center`` to a corner."""
    m = len(frames)
    arms = np.empty((4 * m, 6))
    size = 0.0
    for k in range(m):
        n = frames[k, 0]
        xs = (bounds[k, 0, 0], bounds[k, 1, 0], bounds[k, 1, 0], bounds[k, 0, 0])
        ys = (bounds[k, 0, 1], bounds[k, 0, 1], bounds[k, 1, 1], bounds[k, 1, 1])
        for corner in range(4):
            arm = origins[k] + xs[corner] * frames[k, 1] + ys[corner] * frames[k, 2] - center
            size = max(size, np.sqrt(arm[0] * arm[0] + arm[1] * arm[1] + arm[2] * arm[2]))
            arms[4 * k + corner, :3] = n
            arms[4 * k + corner, 3:] = _cross(arm, n)
    return arms, size


@kernel
def _scaled_wrench(cops, volumes, frames, rotation, translation, center, scale):
    """``_World.wrench``: the net wrench of the pads' normal forces ``volumes`` at their
    centres of pressure ``cops`` (object frame), moved by ``(rotation, translation)``, about
    the moved centre, scaled and over the squeeze; and the squeeze."""
    w = np.zeros(6)
    squeeze = 0.0
    for k in range(len(volumes)):
        squeeze += volumes[k]
        n = frames[k, 0]
        arm = np.empty(3)
        for i in range(3):
            # the moved point less the moved centre: R (X - c)
            arm[i] = (rotation[i, 0] * (cops[k, 0] - center[0]) + rotation[i, 1] * (cops[k, 1] - center[1])
                      + rotation[i, 2] * (cops[k, 2] - center[2]))
        f = volumes[k] * n
        m = _cross(arm, f)
        for i in range(3):
            w[i] += f[i]
            w[3 + i] += m[i]
    return w * scale / squeeze, squeeze


def _plane(patch: Patch) -> float:
    """Pad-coordinate depth of a patch's pressed plane."""
    return patch.touch - patch.frame[0] @ patch.origin + patch.depth


def _deepest(patch: Patch) -> tuple[int, float, float]:
    """The piece and the corner ``(x, y)`` of a patch where ``u`` is largest (its first touch)."""
    p = patch.pieces
    live = np.arange(p.polygons.shape[1])[None, :] < p.counts[:, None]
    u = p.u[:, 0:1] + p.u[:, 1:2] * p.polygons[..., 0] + p.u[:, 2:3] * p.polygons[..., 1]
    j, v = np.unravel_index(np.argmax(np.where(live, u, -np.inf)), u.shape)
    return int(j), float(p.polygons[j, v, 0]), float(p.polygons[j, v, 1])


def _vee(m) -> np.ndarray:
    return np.array([m[2, 1], m[0, 2], m[1, 0]])
