"""A candidate's contact as the pictures show it: each finger's patch, pressing direction
and object cluster, beside the candidate's record."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Iterator

import numpy as np

from .. import pipeline
from ..contact.patch import Patch, cluster_faces
from ..input import InputError
from ..input.candidates import candidate_id
from ..output.records import GraspRecord


@dataclass(frozen=True, slots=True, eq=False)
class FingerContact:
    """One finger's contact.

    Attributes
    ----------
    patch : Patch
    normal : (3,) float
        Pressing direction, from the finger into the object.
    t1 : (3,) float
        The pad's first axis.
    cluster : (k,) int
        The object cluster's faces (``contact.patch.cluster_faces``).
    """

    patch: Patch
    normal: np.ndarray
    t1: np.ndarray
    cluster: np.ndarray


@dataclass(frozen=True, slots=True, eq=False)
class GraspContact:
    """A candidate's record, scene and fingers' contacts (empty when it could not be pressed)."""

    record: GraspRecord
    scene: pipeline.Scene
    fingers: tuple[FingerContact, ...]
    stiffness: float | None


def finger_contacts(scene: pipeline.Scene, candidate) -> tuple[FingerContact, ...]:
    """Press every pad of a candidate as scoring does (``pipeline.contact_patches`` or
    ``pipeline.pose_patches``)."""
    if candidate.contacts is not None:
        pressed = pipeline.contact_patches(scene, candidate)
    else:
        pressed = pipeline.pose_patches(scene, candidate)[0]
    if scene.contact.settle and all(p.in_contact for p, _, _ in pressed):  # the pose scoring judges
        pressed = pipeline.settle_grasp(scene, candidate, pressed)[0]
    return tuple(FingerContact(p, np.asarray(n, float), np.asarray(t, float), cluster_faces(scene.mesh, p))
                 for p, n, t in pressed)


def grasp_contact(scene: pipeline.Scene, candidate, record: GraspRecord | None = None) -> GraspContact:
    """A candidate's contact and record (scored here unless given); a candidate that
    cannot be pressed has no fingers."""
    if record is None:
        record = pipeline.score_candidate(scene, candidate)
    try:
        fingers = finger_contacts(scene, candidate)
    except Exception:  # the record says what went wrong
        fingers = ()
    return GraspContact(record, scene, fingers, scene.contact.stiffness)


def contacts_in_order(jobs, scenes: dict, skip: int = 0) -> Iterator[tuple]:
    """``(candidate id, scene or None, candidate or InputError)`` of every candidate after
    the first ``skip``, in input order (the order of ``pipeline.score_jobs``'s records)."""
    cache = pipeline.MeshCache()
    for j, _, item, _ in pipeline.tasks(jobs, skip):
        if isinstance(item, InputError):
            yield candidate_id(item), None, item
            continue
        if j not in scenes:
            scenes[j] = pipeline.scene_for(jobs[j], cache)
        yield item.id, scenes[j], item


def find(jobs, scenes: dict, ids) -> dict:
    """The candidates named ``ids`` (``None``: all), by id, in input order: ``{id: (scene,
    candidate or InputError)}``; the first of several with one id."""
    wanted = None if ids is None else set(ids)
    found = {}
    for cid, scene, item in contacts_in_order(jobs, scenes):
        if (wanted is None or cid in wanted) and cid not in found:
            found[cid] = (scene, item)
    return found
