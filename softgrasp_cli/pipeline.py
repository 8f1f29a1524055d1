"""The one module that knows the order of the stages, for one candidate and for a batch.

mesh -> placement and patch (``patch``) -> quality (``quality``) -> records (``records``).
A candidate that fails becomes a record with ``status: error``; the batch goes on.
"""

from __future__ import annotations

import itertools
import logging
import signal
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Iterable, Iterator

import numpy as np

from .contact import pads
from .contact.gripper import Gripper, pad_corners, placements
from .contact.mesh import MeshError, PreparedMesh, implausible, load_mesh
from .contact.patch import Patch, press_pad, with_e_n
from .contact.placement import touch_along_path
from .contact.settle import Press, Settled, settle
from .errors import OutOfRange, WorkerLost
from .frames import pad_frame
from .input import Candidate, ContactParams, InputError, Job, build_gripper, load_job, pad_shape
from .input.candidates import candidate_id, shared_ids
from .input.manifest import expand
from .input.fields import center_fault
from .output.records import FingerRecord, GraspRecord, Status
from .quality import ferrari_canny, grasp_quality, holding_forces, linearised_quality, max_weight
from .reasons import Reason

log = logging.getLogger(__name__)

#: Finger links are checked this far (m) short of where their pad touches: resting on the
#: surface is contact, not collision; well below any pad's soft layer.
COLLISION_CLEARANCE = 1e-6

#: Meridians of the polyhedral friction sets of the holding forces (docs/holding.md): a gap
#: of 3.7 % of mu to the exact ellipsoid (1.9 % for point contacts).
HOLDING_EDGES = 16


@dataclass(frozen=True, slots=True)
class Comparisons:
    """Classical measures to report beside Q (``--compare``).

    Attributes
    ----------
    linearised : bool
        ``q_linearised``: Q with polyhedral friction sets of ``edges`` edges.
    ferrari_canny : bool
        ``epsilon``: the Ferrari-Canny epsilon (L1, unit contact forces), torque scaled by
        ``torque_length`` (m; default the object's largest radius about its centre of mass,
        as GraspIt) and soft contacts sampled at ``soft_samples`` points.
    """

    linearised: bool = False
    ferrari_canny: bool = False
    edges: int = 8
    soft_samples: int = 20
    torque_length: float | None = None


@dataclass(frozen=True, slots=True, eq=False)
class Scene:
    """What every candidate of a job shares: the prepared mesh and the job's parameters.

    Attributes
    ----------
    mesh : PreparedMesh
    contact : ContactParams
    mass : float
        kg.
    gravity : float
        m/s^2.
    center_of_mass : (3,) float
        Object frame, m.
    pad : PadShape or None
        The gripper's default pad, for explicit contacts.
    gripper : Gripper or None
        The gripper with fingers, for pose candidates.
    compare : Comparisons
    torque_length : float
        m, for ``epsilon``.
    warnings : tuple of str
        Carried into every record (e.g. the centre of mass was estimated).
    object : str or None
        The object's name, carried into every record.
    source : str or None
        The candidate file as given, carried into every record.
    """

    mesh: PreparedMesh
    contact: ContactParams
    mass: float
    gravity: float
    center_of_mass: np.ndarray
    pad: pads.PadShape | None
    gripper: Gripper | None
    compare: Comparisons
    torque_length: float
    warnings: tuple
    object: str | None = None
    source: str | None = None


class MeshCache:
    """Prepared meshes of one run, keyed by resolved path, units, scale and file state."""

    def __init__(self):
        self._meshes: dict[tuple, PreparedMesh] = {}

    def get(self, path, units: str, scale: float = 1.0) -> PreparedMesh:
        path, key = self._key(path, units, scale)
        if key not in self._meshes:
            self._meshes[key] = load_mesh(path, units, scale)
        return self._meshes[key]

    def add(self, path, mesh: PreparedMesh, units: str = "m", scale: float = 1.0) -> None:
        """Give ``get(path, units, scale)`` a mesh prepared already (one given in memory)."""
        self._meshes[self._key(path, units, scale)[1]] = mesh

    @staticmethod
    def _key(path, units: str, scale: float) -> tuple:
        path = Path(path).resolve()
        stat = path.stat() if path.exists() else None
        return path, (str(path), units, float(scale), stat and (stat.st_mtime_ns, stat.st_size))


def scene_for(job: Job, cache: MeshCache | None = None, compare: Comparisons = Comparisons()) -> Scene:
    """Prepare the mesh, the gripper and the shared parameters of a job.

    Raises
    ------
    InputError
        The mesh or a gripper's link mesh cannot be loaded, or a link has no centred pad.
    """
    cache = cache or MeshCache()
    try:
        mesh = cache.get(job.object.mesh, job.object.units, job.object.scale)
    except MeshError as exc:
        raise InputError(job.source, None, "object.mesh", str(exc)) from exc
    warnings = ()
    com = job.object.center_of_mass
    if com is None:
        com = mesh.center_of_mass
        warnings = mesh.warnings
    elif (fault := center_fault(com, mesh.center, mesh.radius)) is not None:
        raise InputError(job.source, None, "object.center_of_mass", fault)
    warnings += implausible(mesh, job.object.mass)
    pad = pad_shape(job.gripper.pad) if job.gripper.pad is not None else None
    gripper = build_gripper(job.gripper, job.source, cache.get) if job.gripper.has_fingers else None
    com = np.asarray(com, float)
    length = compare.torque_length
    if length is None:
        length = float(np.max(np.linalg.norm(mesh.vertices - com, axis=1))) if compare.ferrari_canny else 0.0
    return Scene(mesh, job.contact, job.object.mass, job.gravity, com, pad, gripper, compare, length, warnings,
                 job.object.name, str(job.source))


def contact_patches(scene: Scene, candidate: Candidate) -> list[tuple[Patch, np.ndarray, np.ndarray]]:
    """Press every pad of an explicit-contact candidate; ``(patch, normal, t1)`` per finger."""
    c = scene.contact
    out = []
    for contact in candidate.contacts:
        # the job's checks (input.fit) saw that each contact has a pad, its own or the file's
        pad = pad_shape(contact.pad) if contact.pad is not None else scene.pad
        patch = press_pad(
            scene.mesh, contact.point, contact.normal, pad, c.h_max,
            pad_axis=contact.pad_axis, press=c.press, stiffness=c.stiffness, f_max=c.f_max, torsion=not c.settle,
        )
        frame = pad_frame(contact.normal, contact.pad_axis)
        out.append((patch, frame[0], frame[1]))
    return out


def pose_patches(scene: Scene, candidate: Candidate) -> tuple[list[tuple[Patch, np.ndarray, np.ndarray]], list[str]]:
    """Close every finger of a posed gripper; ``(patch, normal, t1)`` per finger and the parts in collision.

    A finger link is checked at its open position and where its pad first touches (or
    where it has closed fully); the pad's own press into the object is the soft layer's,
    not a collision. The palm, and any other link the joint moves, is checked at the pose.
    A finger closing along a path (docs/CONVENTIONS.md, "Path closing") presses from its
    first touch along its normal there.
    """
    gripper, c, mesh = scene.gripper, scene.contact, scene.mesh  # the gripper and width fit (input.fit)
    out, hits = [], []
    if gripper.palm is not None and mesh.bvh.collides_with(gripper.palm.bvh, candidate.pose):
        hits.append("palm")
    try:
        places = placements(gripper, candidate.pose, candidate.width)
    except ValueError as exc:  # a width the joint cannot open to
        raise InputError(scene.source, candidate.id, "width", str(exc)) from None
    if gripper.links:  # other links a URDF joint moves, where the fingers start
        q = gripper.actuation.joint_value(gripper.chains, candidate.width)
        for name, chain, link in gripper.links:
            if mesh.bvh.collides_with(link.bvh, candidate.pose @ chain.finger2grasp(q)):
                hits.append(f"link {name}")
    for finger, place in zip(gripper.fingers, places):
        if place.path is None:
            patch = press_pad(
                mesh, place.point, place.normal, finger.pad, c.h_max, pad_axis=place.pad_axis,
                press=c.press, stiffness=c.stiffness, f_max=c.f_max, start=0.0, travel=place.travel,
                torsion=not c.settle,
            )
            out.append((patch, place.normal, place.pad_axis))
            closed = patch.touch - place.normal @ place.point if patch.in_contact else place.travel
            # backed off by a hair: a link resting on the surface touches it, it is not inside
            rest = place.moved(closed - COLLISION_CLEARANCE)
        else:
            patch, frame = _press_along_path(mesh, finger, place, c)
            out.append((patch, frame[:3, 2].copy(), frame[:3, 0].copy()))
            rest = _backed(frame, COLLISION_CLEARANCE)
        if finger.link is None:
            continue
        if mesh.bvh.collides_with(finger.link.bvh, place.moved(-COLLISION_CLEARANCE)) or mesh.bvh.collides_with(
            finger.link.bvh, rest
        ):
            hits.append(f"finger {finger.name}")
    return out, hits


#: A pad that touched along its path is pressed from its pose there, sliding at most this
#: far (m) along its normal to meet the surface found within ``placement.PATH_TOUCH``.
PATH_SLIDE = 1e-6


def _press_along_path(mesh, finger, place, c) -> tuple[Patch, np.ndarray]:
    """A path finger's patch, and its finger frame (4, 4) at first touch (or closed fully)."""
    path = place.path
    q = touch_along_path(mesh, path, finger.sheet, pad_corners(finger.pad))
    frame = path.finger2obj(path.end if q is None else q)
    if q is None:
        return press_pad(mesh, frame[:3, 3], frame[:3, 2], finger.pad, c.h_max, pad_axis=frame[:3, 0],
                         start=0.0, travel=0.0), frame
    patch = press_pad(
        mesh, frame[:3, 3], frame[:3, 2], finger.pad, c.h_max, pad_axis=frame[:3, 0],
        press=c.press, stiffness=c.stiffness, f_max=c.f_max, start=0.0, travel=PATH_SLIDE, torsion=not c.settle,
    )
    return patch, frame


def _backed(finger2obj, distance: float) -> np.ndarray:
    """(4, 4) a finger frame moved ``distance`` (m) back against its pressing direction."""
    out = finger2obj.copy()
    out[:3, 3] -= out[:3, 2] * distance
    return out


def score_candidate(scene: Scene, candidate: Candidate, labels: dict | None = None) -> GraspRecord:
    """Score one candidate; exceptions become ``status: error`` records.

    An ``InputError`` (the candidate cannot be prepared) has ``reason_code``
    ``INVALID_INPUT``; any other exception is a fault of softgrasp, ``INTERNAL_ERROR``.
    The record carries the scene's ``object`` and ``source`` and the candidate's
    ``labels`` (a data set's).
    """
    record = _attempt(scene, candidate)
    return replace(record, object=scene.object, source=scene.source, labels=labels)


def _attempt(scene: Scene, candidate: Candidate) -> GraspRecord:
    try:
        return _score(scene, candidate)
    except InputError as exc:
        log.debug("candidate %s is invalid", candidate.id, exc_info=True)
        return GraspRecord(id=candidate.id, status=Status.ERROR, reason_code=Reason.INVALID_INPUT,
                           error=str(exc), warnings=scene.warnings)
    except OutOfRange as exc:  # the grasp found on the mesh is beyond what the solver honours
        log.debug("candidate %s is out of range", candidate.id, exc_info=True)
        return GraspRecord(id=candidate.id, status=Status.ERROR, reason_code=Reason.INVALID_INPUT,
                           error=f"candidate {candidate.id}: {exc}", warnings=scene.warnings)
    except Exception as exc:  # one bad candidate never takes down the batch
        log.debug("candidate %s failed", candidate.id, exc_info=True)
        return GraspRecord(id=candidate.id, status=Status.ERROR, reason_code=Reason.INTERNAL_ERROR,
                           error=f"{type(exc).__name__}: {exc}", warnings=scene.warnings)


def _score(scene: Scene, candidate: Candidate) -> GraspRecord:
    c = scene.contact
    mg = scene.mass * scene.gravity
    if candidate.contacts is not None:
        patches, hits = contact_patches(scene, candidate), []
    else:
        patches, hits = pose_patches(scene, candidate)
    missing = [str(k + 1) for k, (p, _, _) in enumerate(patches) if not p.in_contact]
    settled, gravity = None, candidate.gravity_direction
    if c.settle and not hits and not missing:
        patches, settled = settle_grasp(scene, candidate, patches)
        if settled.failure is not None:
            return _unsettled(scene, candidate, patches, settled)
        gravity = None if gravity is None else settled.rotation.T @ gravity  # the object turned
    fingers = tuple(_finger(p, c) for p, _, _ in patches)
    if hits or missing:
        status, code = (Status.COLLISION, Reason.COLLISION) if hits else (Status.NO_CONTACT, Reason.NO_CONTACT)
        # no commas in free text: a reader that splits CSV lines on them stays aligned
        reason = (f"in collision with the object: {' and '.join(hits)}" if hits
                  else "; ".join(f"finger {k} touches nothing" for k in missing))
        return GraspRecord(
            id=candidate.id, status=status, q=0.0, q_lower=0.0, q_upper=0.0, mg=mg, stable=False,
            margin=-mg, max_weight=0.0 if candidate.gravity_direction is not None else None,
            fingers=fingers, reason=reason, reason_code=code, warnings=scene.warnings + candidate.warnings,
        )
    grasp = dict(
        points=np.array([p.cop for p, _, _ in patches]),
        normals=np.array([n for _, n, _ in patches]),
        e_n=np.array([f.e_n for f in fingers]),
        mu=c.mu, center=scene.center_of_mass,
    )
    quality = grasp_quality(**grasp, f_max=c.f_max, gws=c.gws)
    t1 = np.array([t for _, _, t in patches])
    weight, holding, warnings = None, None, scene.warnings + candidate.warnings
    if gravity is not None:
        weight = max_weight(gravity, **grasp, f_max=c.f_max, gws=c.gws)
        if weight >= mg:
            holding, note = _holding(gravity, mg, grasp, t1, c)
            warnings += (note,) if note else ()
            if holding is not None:
                fingers = tuple(_with_holding(f, holding, k) for k, f in enumerate(fingers))
    compare = scene.compare
    q_lin = linearised_quality(**grasp, t1=t1, f_max=c.f_max, edges=compare.edges, gws=c.gws) if compare.linearised else None
    epsilon = None
    if compare.ferrari_canny:
        epsilon = ferrari_canny(**grasp, t1=t1, torque_length=scene.torque_length, edges=compare.edges,
                                soft_samples=compare.soft_samples, gws="l1")
    return GraspRecord(
        id=candidate.id, status=Status.OK, q=quality.q, q_lower=quality.q_lower, q_upper=quality.q_upper,
        mg=mg, stable=bool(quality.q > mg), margin=quality.q - mg,
        worst_gravity=tuple(float(v) for v in quality.worst_gravity),
        max_weight=weight, holding_gap=holding.gap if holding is not None else None,
        q_linearised=q_lin, epsilon=epsilon,
        fingers=fingers, reason=quality.reason, reason_code=quality.reason_code, warnings=warnings,
        **_motion(settled),
    )


def settle_grasp(scene: Scene, candidate: Candidate, patches) -> tuple[list, Settled]:
    """A grasp's ``(patch, normal, t1)`` per finger where the object comes to rest between
    the pads (``contact.settle``, docs/quality.md "Settled contact"), and the motion; the
    patches as given when it does not come to rest."""
    c = scene.contact
    if candidate.contacts is not None:
        presses = [Press(p.pad) for p, _, _ in patches]
    else:  # each pad within its finger's closing, as pose_patches pressed it
        places = placements(scene.gripper, candidate.pose, candidate.width)
        presses = [Press(p.pad, 0.0, place.travel) if place.path is None
                   else Press(p.pad, -c.h_max, 2.0 * c.h_max)  # about its touch along the path
                   for (p, _, _), place in zip(patches, places)]
    settled = settle(scene.mesh, [p for p, _, _ in patches], presses, scene.center_of_mass, h_max=c.h_max,
                     press=c.press, stiffness=c.stiffness, f_max=c.f_max)
    if settled.failure is not None:
        return patches, settled
    if not settled.moved:  # balanced as placed: the unsettled record's patches, e_n as press_pad gives it
        unsettled = replace(scene, contact=c.model_copy(update={"settle": False}))
        return (contact_patches(unsettled, candidate) if candidate.contacts is not None
                else pose_patches(unsettled, candidate)[0]), settled
    return list(zip(settled.patches, settled.normals, settled.t1)), settled


def _motion(settled) -> dict:
    """The record's settle fields."""
    if settled is None:
        return {}
    return dict(settle_angle=settled.angle, settle_axis=tuple(float(v) for v in settled.axis),
                settle_translation=tuple(float(v) for v in settled.translation))


def _unsettled(scene: Scene, candidate: Candidate, patches, settled) -> GraspRecord:
    """The record of a grasp that does not come to rest: q = 0 when the object would twist
    out, an error when no balance was found."""
    warnings = scene.warnings + candidate.warnings
    if not settled.twists_out:
        return GraspRecord(id=candidate.id, status=Status.ERROR, reason_code=Reason.SETTLE_NOT_CONVERGED,
                           error=f"{scene.source}: candidate {candidate.id}: contact.settle: {settled.failure}",
                           warnings=warnings)
    mg = scene.mass * scene.gravity
    return GraspRecord(
        id=candidate.id, status=Status.OK, q=0.0, q_lower=0.0, q_upper=0.0, mg=mg, stable=False, margin=-mg,
        max_weight=0.0 if candidate.gravity_direction is not None else None,
        fingers=tuple(_finger(p, scene.contact) for p, _, _ in patches),
        reason=f"would twist out: {settled.failure}", reason_code=Reason.WOULD_TWIST_OUT, warnings=warnings,
        **_motion(settled),
    )


def _holding(direction, mg, grasp, t1, c):
    """Holding forces for a weight the exact sets hold, or None with a warning saying why."""
    try:
        holding = holding_forces(direction, mg, **grasp, t1=t1, f_max=c.f_max, gws=c.gws,
                                 edges=HOLDING_EDGES)
    except ArithmeticError as exc:
        return None, f"no holding forces: {exc}"
    if holding is None:
        return None, (f"no holding forces: the weight needs more friction than the {HOLDING_EDGES}-edge "
                      "polyhedral friction sets give")
    return holding, None


def _with_holding(finger: FingerRecord, holding, k: int) -> FingerRecord:
    return replace(finger, hold_f_n=float(holding.f_n[k]),
                   hold_f_t=tuple(float(v) for v in holding.f_t[k]), hold_tau=float(holding.tau[k]))


def _finger(patch: Patch, c: ContactParams) -> FingerRecord:
    # with contact.settle the pads are pressed without e_n, judged only where the object rests
    e_n = c.e_n if c.e_n is not None else patch.e_n if not np.isnan(patch.e_n) else with_e_n(patch).e_n
    force = c.stiffness * patch.volume if c.stiffness is not None else None
    cop = tuple(float(v) for v in patch.cop) if patch.in_contact else None
    return FingerRecord(e_n=float(e_n), contact_area=patch.contact_area, force=force, cop=cop, depth=patch.depth)


def prepare_scenes(jobs, cache: MeshCache | None = None, compare: Comparisons = Comparisons()) -> dict:
    """Scenes of every job, keyed by position: every mesh and gripper loaded up front.

    Raises
    ------
    InputError
        The first whole-file problem.
    """
    cache = cache or MeshCache()
    return {j: scene_for(job, cache, compare) for j, job in enumerate(jobs)}


def prepare(paths: Iterable, overrides: Iterable[str] = (), compare: Comparisons = Comparisons(),
            *, meshes: bool = True, mesh_root=None) -> tuple[list, dict]:
    """Everything scoring does before it presses the first pad: read and check every file
    (each candidate of a list against its gripper too; an array file's rows as they are
    read), then load every mesh and gripper.

    ``softgrasp validate`` and ``softgrasp score`` both run it, so a file one accepts the
    other accepts, and a candidate one rejects the other rejects with the same message.

    Parameters
    ----------
    paths : iterable of str or Path
        Candidate files (``-`` for stdin), ACRONYM files, glob patterns and manifests
        (``input.manifest``).
    overrides : iterable of str
        ``key=value`` items applied to every file.
    compare : Comparisons
    meshes : bool
        Also load the meshes and grippers (the scenes); without, the scenes are empty.
    mesh_root : str or Path, optional
        The data set root of ACRONYM files' meshes (``--mesh-root``).

    Returns
    -------
    jobs : list of Job
        Files of one object that share ids are warned about (``input.candidates.shared_ids``).
    scenes : dict
        Scenes by job position (``prepare_scenes``).

    Raises
    ------
    InputError
        The first fault of a whole file.
    """
    overrides = tuple(overrides)
    jobs = [load_job(listed.path, overrides, mesh_root=mesh_root, document=listed.document)
            for listed in expand(paths)]
    for note in shared_ids(jobs):
        log.warning("%s", note)
    return jobs, prepare_scenes(jobs, compare=compare) if meshes else {}


def tasks(jobs, skip: int = 0) -> Iterator[tuple]:
    """``(job position, candidate index, candidate or InputError, labels)`` of every
    candidate after the first ``skip``, in input order, read as they are asked for."""
    for j, job in enumerate(jobs):
        n = len(job.candidates)
        if skip >= n:
            skip -= n
            continue
        for k, item in enumerate(itertools.islice(iter(job.candidates), skip, None), start=skip):
            yield j, k, item, job.labels(k)
        skip = 0


def score_jobs(jobs, workers: int = 1, skip: int = 0, scenes: dict | None = None,
               compare: Comparisons = Comparisons()) -> Iterator[GraspRecord]:
    """Records of every candidate of several jobs, in input order, with ``workers`` processes.

    Parameters
    ----------
    jobs : list of Job
    workers : int
    skip : int
        Leading records not to score (already written: ``--resume``).
    scenes : dict, optional
        Prepared scenes by job position (``prepare_scenes``); others are prepared when
        first needed, once per process.
    compare : Comparisons

    A candidate's record does not depend on which worker scored it, so the output is the
    same for any number of workers. Forked workers inherit the prepared scenes; this
    process reads the candidates (an array file's in blocks, never all at once) and hands
    them out a few chunks at a time, so memory stays bounded however many there are.

    Raises
    ------
    WorkerLost
        A worker process died; every record before the candidates it held was yielded.
    """
    jobs = list(jobs)
    scenes = dict(scenes or {})
    if workers <= 1:
        context = _Context(jobs, scenes, MeshCache(), compare)
        for task in tasks(jobs, skip):
            yield context.record(task)
        return
    total = max(sum(len(job.candidates) for job in jobs) - skip, 0)
    yield from _pool_records(jobs, scenes, compare, tasks(jobs, skip), total, workers)


#: Tasks a worker scores per request, and requests in flight per worker: small chunks keep
#: the order of work close to the order of output, a few in flight keep every worker busy.
CHUNK = 4
IN_FLIGHT = 4


def _pool_records(jobs, scenes, compare, todo, total: int, workers) -> Iterator[GraspRecord]:
    """Records of the tasks ``todo`` (``total`` of them) scored by a pool of ``workers``
    processes, in order.

    A pool of ``concurrent.futures`` notices a worker that dies (``multiprocessing.Pool``
    would wait for its results for ever); the run then stops with ``WorkerLost``.
    """
    import multiprocessing
    from collections import deque
    from concurrent.futures import ProcessPoolExecutor
    from concurrent.futures.process import BrokenProcessPool

    fork = "fork" in multiprocessing.get_all_start_methods()
    # a forked worker gets the prepared scenes as they are; a spawned one prepares its own
    executor = ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("fork" if fork else "spawn"),
                                   initializer=_worker_init, initargs=(jobs, scenes if fork else {}, compare))
    todo = iter(todo)
    handed = 0  # tasks handed out so far
    pending = deque()
    chunk = list(itertools.islice(todo, CHUNK))  # made as needed, never all at once
    finished = False
    try:
        while chunk or pending:
            try:
                while chunk and len(pending) < IN_FLIGHT * workers:
                    pending.append((chunk, executor.submit(_worker_chunk, chunk)))
                    handed += len(chunk)  # once handed out: a refused chunk still counts as remaining
                    chunk = list(itertools.islice(todo, CHUNK))
                records = pending[0][1].result()
            except BrokenProcessPool:
                lost = [candidate_id(item) for held, _ in pending for _, _, item, _ in held]
                raise WorkerLost(lost, len(lost) + total - handed) from None
            pending.popleft()
            yield from records
        finished = True
    finally:
        if not finished:  # stopped early (a dead worker, Ctrl-C, the reader gone): no waiting
            for process in list((getattr(executor, "_processes", None) or {}).values()):
                process.terminate()
        executor.shutdown(wait=True, cancel_futures=True)


def score(paths: Iterable, overrides: Iterable[str] = (), workers: int = 1,
          compare: Comparisons = Comparisons(), *, mesh_root=None, client=None) -> Iterator[GraspRecord]:
    """Score candidate files: the Python entry point behind ``softgrasp score``.

    Parameters
    ----------
    paths : iterable of str or Path
        Candidate files (``-`` for stdin).
    overrides : iterable of str
        ``key=value`` items applied to every file.
    workers : int
        Processes to score with.
    compare : Comparisons
        Classical measures to add to each record.
    mesh_root : str or Path, optional
        The data set root of ACRONYM files' meshes.
    client : distributed.Client, optional
        Score on the workers of a Dask cluster instead of ``workers`` processes here
        (``cluster``); the records are the same.
    """
    overrides = tuple(overrides)
    jobs, scenes = prepare(paths, overrides, compare, mesh_root=mesh_root)
    if client is not None:
        from .cluster import load
        yield from load().records(jobs, client, compare=compare, overrides=overrides, mesh_root=mesh_root)
        return
    yield from score_jobs(jobs, workers, scenes=scenes, compare=compare)


class _Context:
    """Jobs and their scenes, as one process scores them."""

    def __init__(self, jobs, scenes, cache, compare):
        self.jobs, self.scenes, self.cache, self.compare = jobs, scenes, cache, compare

    def record(self, task) -> GraspRecord:
        j, _, candidate, labels = task
        if isinstance(candidate, InputError):
            job = self.jobs[j]
            return GraspRecord(id=candidate_id(candidate), status=Status.ERROR,
                               object=job.object.name, source=str(job.source),
                               reason_code=Reason.INVALID_INPUT, error=str(candidate),
                               labels=labels)
        if j not in self.scenes:
            self.scenes[j] = scene_for(self.jobs[j], self.cache, self.compare)
        return score_candidate(self.scenes[j], candidate, labels)


# A worker process's context: set once by the pool initializer, never shared.
_WORKER: list = []


def _worker_init(jobs, scenes, compare) -> None:
    # the parent alone answers Ctrl-C and SIGTERM, and stops its workers itself
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    _WORKER[:] = [_Context(jobs, scenes, MeshCache(), compare)]


def _worker_chunk(tasks) -> list:
    return [_WORKER[0].record(task) for task in tasks]
