"""The one module that knows the order of the stages, for one candidate and for a batch.

mesh -> placement and patch (``patch``) -> quality (``quality``) -> records (``records``).
A candidate that fails becomes a record with ``status: error``; the batch goes on.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from pathlib import Path
from typing import Iterable, Iterator

import numpy as np

from . import pads
from .gripper import Gripper, GripperError, gripper_from_mapping, placements
from .config import Candidate, ContactParams, InputError, Job, PadSpec, load_job
from .mesh import MeshError, PreparedMesh, load_mesh
from .patch import press_pad
from .quality import grasp_quality
from .records import FingerRecord, GraspRecord, Patch, Status

log = logging.getLogger(__name__)

#: Finger links are checked this far (m) short of where their pad touches: resting on the
#: surface is contact, not collision; well below any pad's soft layer.
COLLISION_CLEARANCE = 1e-6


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
    warnings : tuple of str
        Carried into every record (e.g. the centre of mass was estimated).
    """

    mesh: PreparedMesh
    contact: ContactParams
    mass: float
    gravity: float
    center_of_mass: np.ndarray
    pad: pads.PadShape | None
    gripper: Gripper | None
    warnings: tuple


class MeshCache:
    """Prepared meshes of one run, keyed by resolved path, units and file state."""

    def __init__(self):
        self._meshes: dict[tuple, PreparedMesh] = {}

    def get(self, path, units: str) -> PreparedMesh:
        path = Path(path).resolve()
        stat = path.stat() if path.exists() else None
        key = (str(path), units, stat and (stat.st_mtime_ns, stat.st_size))
        if key not in self._meshes:
            self._meshes[key] = load_mesh(path, units)
        return self._meshes[key]


def pad_shape(spec: PadSpec) -> pads.PadShape:
    """The ``PadShape`` of a pad given in a candidate file."""
    if spec.shape == "circle":
        return pads.circle(spec.size[0])
    return pads.rectangle(*spec.size)


def scene_for(job: Job, cache: MeshCache | None = None) -> Scene:
    """Prepare the mesh and shared parameters of a job.

    Raises
    ------
    InputError
        The mesh cannot be loaded.
    """
    cache = cache or MeshCache()
    try:
        mesh = cache.get(job.object.mesh, job.object.units)
    except MeshError as exc:
        raise InputError(job.source, None, "object.mesh", exc.why) from exc
    warnings = ()
    com = job.object.center_of_mass
    if com is None:
        com = mesh.center_of_mass
        warnings = mesh.warnings
    pad = pad_shape(job.gripper.pad) if job.gripper.pad is not None else None
    gripper = None
    if job.gripper.mapping is not None:
        where = job.gripper.path or job.source
        base = Path(job.gripper.path).parent if job.gripper.path else _folder(job.source)
        try:
            gripper = gripper_from_mapping(job.gripper.mapping, base)
        except GripperError as exc:
            field = exc.field if job.gripper.path else f"gripper.{exc.field}"
            raise InputError(where, None, field, exc.message) from exc
    return Scene(mesh, job.contact, job.object.mass, job.gravity, np.asarray(com, float), pad, gripper, warnings)


def _folder(source) -> Path:
    return Path(source).parent if str(source) != "<stdin>" else Path.cwd()


def contact_patches(scene: Scene, candidate: Candidate) -> list[tuple[Patch, np.ndarray]]:
    """Press every pad of an explicit-contact candidate; ``(patch, normal)`` per finger."""
    c = scene.contact
    out = []
    for k, contact in enumerate(candidate.contacts):
        pad = pad_shape(contact.pad) if contact.pad is not None else scene.pad
        if pad is None:
            raise ValueError(f"contacts[{k}]: no pad shape: give gripper.pad or contacts[{k}].pad")
        patch = press_pad(
            scene.mesh, contact.point, contact.normal, pad, c.h_max,
            pad_axis=contact.pad_axis, press=c.press, stiffness=c.stiffness, f_max=c.f_max,
        )
        out.append((patch, np.asarray(contact.normal, float)))
    return out


def pose_patches(scene: Scene, candidate: Candidate) -> tuple[list[tuple[Patch, np.ndarray]], list[str]]:
    """Close every finger of a posed gripper; ``(patch, normal)`` per finger and the parts in collision.

    A finger link is checked at its open position and where its pad first touches (or
    where it has closed fully); the pad's own press into the object is the soft layer's,
    not a collision. The palm is checked at the pose.
    """
    gripper, c, mesh = scene.gripper, scene.contact, scene.mesh
    if gripper is None:
        raise ValueError("pose candidates need a gripper with fingers; none is configured")
    if gripper.max_width is not None and candidate.width > gripper.max_width * (1 + 1e-9):
        raise ValueError(f"width {candidate.width} m exceeds the gripper's max_width {gripper.max_width} m")
    out, hits = [], []
    if gripper.palm is not None and mesh.bvh.collides_with(gripper.palm.bvh, candidate.pose):
        hits.append("palm")
    for finger, place in zip(gripper.fingers, placements(gripper, candidate.pose, candidate.width)):
        patch = press_pad(
            mesh, place.point, place.normal, finger.pad, c.h_max, pad_axis=place.pad_axis,
            press=c.press, stiffness=c.stiffness, f_max=c.f_max, start=0.0, travel=place.travel,
        )
        out.append((patch, place.normal))
        if finger.link is None:
            continue
        closed = patch.touch - place.normal @ place.point if patch.in_contact else place.travel
        # backed off by a hair: a link resting on the surface touches it, it is not inside
        back = COLLISION_CLEARANCE
        if mesh.bvh.collides_with(finger.link.bvh, place.moved(-back)) or mesh.bvh.collides_with(
            finger.link.bvh, place.moved(closed - back)
        ):
            hits.append(f"finger {finger.name}")
    return out, hits


def score_candidate(scene: Scene, candidate: Candidate) -> GraspRecord:
    """Score one candidate; exceptions become ``status: error`` records."""
    try:
        return _score(scene, candidate)
    except Exception as exc:  # one bad candidate never takes down the batch
        log.debug("candidate %s failed", candidate.id, exc_info=True)
        return GraspRecord(id=candidate.id, status=Status.ERROR, error=f"{type(exc).__name__}: {exc}",
                           warnings=scene.warnings)


def _score(scene: Scene, candidate: Candidate) -> GraspRecord:
    c = scene.contact
    mg = scene.mass * scene.gravity
    if candidate.contacts is not None:
        patches, hits = contact_patches(scene, candidate), []
    else:
        patches, hits = pose_patches(scene, candidate)
    fingers = tuple(_finger(p, c) for p, _ in patches)
    if hits:
        return GraspRecord(
            id=candidate.id, status=Status.COLLISION, q=0.0, q_lower=0.0, q_upper=0.0, mg=mg,
            stable=False, margin=-mg, fingers=fingers,
            reason=f"in collision with the object: {', '.join(hits)}", warnings=scene.warnings,
        )
    if not all(p.in_contact for p, _ in patches):
        missing = [str(k + 1) for k, (p, _) in enumerate(patches) if not p.in_contact]
        return GraspRecord(
            id=candidate.id, status=Status.NO_CONTACT, q=0.0, q_lower=0.0, q_upper=0.0, mg=mg,
            stable=False, margin=-mg, fingers=fingers,
            reason=f"finger {', '.join(missing)} touches nothing", warnings=scene.warnings,
        )
    points = np.array([p.cop for p, _ in patches])
    normals = np.array([n for _, n in patches])
    e_n = np.array([f.e_n for f in fingers])
    quality = grasp_quality(points, normals, e_n, mu=c.mu, f_max=c.f_max, center=scene.center_of_mass, gws=c.gws)
    return GraspRecord(
        id=candidate.id, status=Status.OK, q=quality.q, q_lower=quality.q_lower, q_upper=quality.q_upper,
        mg=mg, stable=bool(quality.q > mg), margin=quality.q - mg,
        worst_gravity=tuple(float(v) for v in quality.worst_gravity),
        fingers=fingers, reason=quality.reason, warnings=scene.warnings,
    )


def _finger(patch: Patch, c: ContactParams) -> FingerRecord:
    e_n = c.e_n if c.e_n is not None else patch.e_n
    force = c.stiffness * patch.volume if c.stiffness is not None else None
    cop = tuple(float(v) for v in patch.cop) if patch.in_contact else None
    return FingerRecord(e_n=float(e_n), contact_area=patch.contact_area, force=force, cop=cop, depth=patch.depth)


def score_job(job: Job, cache: MeshCache | None = None, skip: frozenset = frozenset()) -> Iterator[GraspRecord]:
    """Records of every candidate of a job, in input order.

    Parameters
    ----------
    job : Job
    cache : MeshCache, optional
        Shared by the jobs of one run.
    skip : set of str
        Candidate ids not to score (already written, ``--resume``).

    Raises
    ------
    InputError
        Whole-file problems (the mesh or the gripper cannot be loaded).
    """
    todo = [c for c in job.candidates if _candidate_id(c) not in skip]
    if not todo:
        return
    scene = scene_for(job, cache)
    for candidate in todo:
        yield _record(scene, candidate)


def score_jobs(jobs, workers: int = 1, skip: frozenset = frozenset()) -> Iterator[GraspRecord]:
    """Records of every candidate of several jobs, in input order, with ``workers`` processes.

    Each worker prepares a job's mesh once, the first time it meets one of its candidates;
    a candidate's record does not depend on which worker scored it, so the output is the
    same for any number of workers.
    """
    jobs = list(jobs)
    if workers <= 1:
        cache = MeshCache()
        for job in jobs:
            yield from score_job(job, cache, skip)
        return
    import multiprocessing

    tasks = [(j, k) for j, job in enumerate(jobs) for k, c in enumerate(job.candidates)
             if _candidate_id(c) not in skip]
    context = multiprocessing.get_context("fork" if "fork" in multiprocessing.get_all_start_methods() else "spawn")
    with context.Pool(workers, initializer=_worker_init, initargs=(jobs,)) as pool:
        # small chunks keep the order of output close to the order of work
        yield from pool.imap(_worker_task, tasks, chunksize=4)


def score(paths: Iterable, overrides: Iterable[str] = (), workers: int = 1) -> Iterator[GraspRecord]:
    """Score candidate files: the Python entry point behind ``softgrasp score``.

    Parameters
    ----------
    paths : iterable of str or Path
        Candidate files (``-`` for stdin).
    overrides : iterable of str
        ``key=value`` items applied to every file.
    workers : int
        Processes to score with.
    """
    yield from score_jobs([load_job(p, overrides) for p in paths], workers)


def _record(scene: Scene, candidate) -> GraspRecord:
    if isinstance(candidate, InputError):
        return GraspRecord(id=_error_id(candidate), status=Status.ERROR, error=str(candidate))
    return score_candidate(scene, candidate)


def _candidate_id(candidate) -> str:
    return _error_id(candidate) if isinstance(candidate, InputError) else candidate.id


# A worker process's own jobs and scenes: set once by the pool initializer, never shared.
_WORKER: dict = {}


def _worker_init(jobs) -> None:
    _WORKER.clear()
    _WORKER.update(jobs=jobs, scenes={}, cache=MeshCache())


def _worker_task(task) -> GraspRecord:
    j, k = task
    scenes = _WORKER["scenes"]
    if j not in scenes:
        scenes[j] = scene_for(_WORKER["jobs"][j], _WORKER["cache"])
    return _record(scenes[j], _WORKER["jobs"][j].candidates[k])


def _error_id(error: InputError) -> str:
    return str(error.candidate) if error.candidate is not None else ""
