"""Score candidates, then hold each ``ok`` one in MuJoCo at multiples of its predicted limit.

The scoring is the pipeline's own (``pipeline.score_candidate``): the record gives each
finger's centre of pressure and ``e_n`` and the predicted limit; the pads are pressed again
(``pipeline.contact_patches``, ``pose_patches``) for their normals and ``t1``. One candidate
that fails, in scoring or in the engine, becomes records with a ``reason``; the batch goes on.
"""

from __future__ import annotations

import logging
from typing import Iterator, Sequence

import numpy as np

from .. import checks, tolerances
from ..errors import InputError, clip
from ..input.candidates import candidate_id
from ..output.records import GraspRecord, Status
from ..pipeline import Scene, contact_patches, pose_patches, prepare, score_candidate, tasks
from ..quality import max_weight
from . import engine, rig as rigs
from .records import LAYOUT, Check, agreement, expectation

__all__ = ["WORST", "DRIVES", "LAYOUT", "agreement", "simulate", "check_candidate", "rig_for", "aim"]

log = logging.getLogger(__name__)

#: ``--gravity`` value for the record's worst direction.
WORST = "worst"

#: ``--drive`` values: each rig's own (``rig_for``), or one for every rig.
DRIVES = ("auto", "independent", "coupled")


def simulate(paths, ids: Sequence[str] = (), factors: Sequence[float] = (0.9, 1.1), gravity=None,
             overrides: Sequence[str] = (), *, drive: str = "auto", mesh_root=None) -> Iterator[Check]:
    """``Check`` records of every candidate of ``paths`` (or of those ``ids``), in input
    order, a record per factor.

    Parameters
    ----------
    paths : iterable of str or Path
        As ``softgrasp score`` takes them.
    ids : sequence of str
        Only these candidates; every one must be in some file.
    factors : sequence of float
        Multiples of the predicted limit to hang on the object.
    gravity : None, ``WORST`` or (3,) float
        None: each candidate's ``gravity_direction`` where it has one, else its record's
        worst direction; ``WORST``: the worst direction always; a vector: that direction
        (normalised) for every candidate.
    drive : {'auto', 'independent', 'coupled'}
        How the pads are driven (``rig_for``).

    Raises
    ------
    InputError
        A file that cannot be used, an id in no file (field ``--id``), or a gravity
        direction that is not one (``--gravity``).
    """
    if isinstance(gravity, str) and gravity != WORST:
        raise InputError(None, None, "--gravity", f"expected {WORST!r} or a direction, got {clip(repr(gravity))}")
    if gravity is not None and not isinstance(gravity, str):
        gravity = _direction(gravity)
    jobs, scenes = prepare(paths, overrides, mesh_root=mesh_root)
    wanted = {str(i) for i in ids}
    if wanted:
        missing = wanted - {str(cid) for job in jobs for cid in job.ids()}
        if missing:
            source = jobs[0].source if len(jobs) == 1 else None
            shown = ", ".join(repr(clip(m)) for m in sorted(missing))
            raise InputError(source, None, "--id", f"no candidate {shown} in the files given")
    for j, _, item, labels in tasks(jobs):
        if wanted and str(candidate_id(item)) not in wanted:
            continue
        scene = scenes[j]
        if isinstance(item, InputError):
            record = GraspRecord(id=candidate_id(item), status=Status.ERROR, object=scene.object,
                                 source=scene.source, error=str(item))
            yield from _skipped(record, factors, f"not simulated: {item}")
            continue
        yield from check_candidate(scene, item, score_candidate(scene, item, labels), factors, gravity, drive)


def check_candidate(scene: Scene, candidate, record: GraspRecord, factors, gravity=None,
                    drive: str = "auto") -> Iterator[Check]:
    """The ``Check`` records of one scored candidate (see ``simulate``)."""
    if record.status is not Status.OK:
        why = f": {record.error}" if record.error else ""
        yield from _skipped(record, factors, f"not simulated: the candidate is {record.status.value}{why}")
        return
    try:
        rig = rig_for(scene, candidate, record, drive)
        direction, predicted = aim(scene, candidate, record, rig, gravity)
    except Exception as exc:  # one bad candidate never takes down the batch
        log.debug("candidate %s: no rig", record.id, exc_info=True)
        yield from _skipped(record, factors, f"not simulated: {type(exc).__name__}: {exc}")
        return
    if not predicted > tolerances.ZERO_FORCE * scene.contact.f_max:
        yield from _skipped(record, factors, "not simulated: the predicted limit is 0",
                            direction=direction, predicted=predicted)
        return
    driven = "coupled" if rig.coupled else "independent"
    for factor in factors:
        weight = factor * predicted
        base = dict(id=record.id, object=record.object, source=record.source, status=record.status,
                    factor=factor, gravity=tuple(float(v) for v in direction), predicted=predicted,
                    weight=weight, drive=driven)
        try:
            outcome = engine.hold(rig, direction * (weight / scene.mass))
        except Exception as exc:  # the engine refused this rig: the others go on
            log.debug("candidate %s: engine failed", record.id, exc_info=True)
            yield Check(**base, reason=f"not simulated: MuJoCo: {type(exc).__name__}: {exc}")
            continue
        held = outcome.moved < tolerances.SIM_HELD
        expected = expectation(factor)
        yield Check(**base, held=held, moved=outcome.moved, turned=outcome.turned, expected=expected,
                    agree=None if expected is None else held == expected)


def _direction(gravity) -> np.ndarray:
    """(3,) a given gravity direction, normalised."""
    try:
        given = checks.array(gravity, (3,), "--gravity")
    except (TypeError, ValueError) as exc:
        raise InputError(None, None, "--gravity", f"expected {WORST!r} or a direction X,Y,Z: {exc}") from None
    norm = float(np.linalg.norm(given))
    if not norm > 0.0:
        raise InputError(None, None, "--gravity", f"0,0,0 is no direction: give X,Y,Z not all zero, or {WORST!r}")
    return given / norm


def _skipped(record: GraspRecord, factors, reason: str, direction=None, predicted=None) -> Iterator[Check]:
    gravity = tuple(float(v) for v in direction) if direction is not None else None
    for factor in factors:
        yield Check(id=record.id, object=record.object, source=record.source, status=record.status,
                    factor=factor, gravity=gravity, predicted=predicted, reason=reason)


def rig_for(scene: Scene, candidate, record: GraspRecord, drive: str = "auto") -> rigs.Rig:
    """The scene of a scored ``ok`` candidate.

    With ``drive="auto"``, the pads of a gripper with fingers (a pose candidate: one joint
    moves them all) and those of an ``l1`` grasp (one force budget) are one mechanism
    (``coupled``): one servo drives them all through a tendon, each pad getting the same
    force, at most ``f_max`` (linf) or ``f_max / n`` (l1). The pads of explicit contacts
    under ``linf`` have a servo each (``independent``), limited to ``f_max``.
    """
    if drive not in DRIVES:
        raise ValueError(f"drive must be one of {', '.join(DRIVES)}, got {drive!r}")
    c = scene.contact
    patches = contact_patches(scene, candidate) if candidate.contacts is not None else pose_patches(scene, candidate)[0]
    fingers = tuple(rigs.Finger(tuple(f.cop), tuple(float(v) for v in n), tuple(float(v) for v in t1), float(f.e_n))
                    for f, (_, n, t1) in zip(record.fingers, patches))
    mesh = scene.mesh
    inertia = rigs.inertia(mesh.vertices, mesh.faces, mesh.watertight, scene.mass, scene.center_of_mass)
    coupled = drive == "coupled" or (drive == "auto" and (c.gws == "l1" or candidate.contacts is None))
    force = c.f_max / len(fingers) if c.gws == "l1" else c.f_max
    return rigs.Rig(scene.mass, tuple(float(v) for v in scene.center_of_mass), tuple(map(tuple, inertia)),
                    fingers, c.mu, force, coupled)


def aim(scene: Scene, candidate, record: GraspRecord, rig: rigs.Rig, gravity=None) -> tuple[np.ndarray, float]:
    """The gravity direction (3,) and the predicted limit along it (N)."""
    if gravity is None and candidate.gravity_direction is not None:
        return np.asarray(candidate.gravity_direction, float), float(record.max_weight)
    if gravity is None or isinstance(gravity, str):  # WORST, checked by ``simulate``
        return np.asarray(record.worst_gravity, float), float(record.q)
    direction = np.asarray(gravity, float)
    f = rig.fingers
    predicted = max_weight(direction, [x.cop for x in f], [x.normal for x in f], [x.e_n for x in f],
                           mu=scene.contact.mu, f_max=scene.contact.f_max, center=scene.center_of_mass,
                           gws=scene.contact.gws)
    return direction, float(predicted)
