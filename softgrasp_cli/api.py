"""Score arrays of grasps from Python: ``score_grasps``, the numbers of ``softgrasp score``
without writing a candidate file.

Every argument is checked by the declaration the candidate file is checked by
(``input.schema``), and the grasps go through the same pipeline (``pipeline.score_jobs``), so
a grasp scored here and the same grasp scored from a file give the same record, bit for bit
(but for ``source``, which here is ``'score_grasps'``).
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Annotated

import numpy as np
import trimesh
from pydantic import TypeAdapter, ValidationError

from .contact.mesh import prepare_mesh
from .errors import InputError, MeshError
from .input.arrays import ArrayCandidates, ArrayFault, Held, numeric, read_ids
from .input.candidates import Checked, Job, fits_arrays
from .input.fields import Invalid, positive
from .input.gripper import resolve_gripper
from .input.schema import CandidateFile, ContactParams, ObjectSpec, first_error
from .output.records import GraspRecord
from .pipeline import MeshCache, scene_for, score_jobs

__all__ = ["score_grasps", "SOURCE"]

#: What the records' ``source`` and the messages name: the caller, not a file.
SOURCE = "score_grasps"

#: A mesh given in memory has no path; its prepared mesh is keyed on this name.
MEMORY = Path("<memory>")

#: Where each argument's fault is named, in the candidate file's terms.
_ROWS = {"transforms": "transforms[{k}]", "widths": "widths[{k}]", "ids": "ids[{k}]"}


def score_grasps(mesh, transforms, widths=None, *, gripper, mass, center_of_mass=None,
                 contact=None, gravity=9.81, ids=None, workers=1) -> list[GraspRecord]:
    """Score an array of gripper poses on one object.

    Parameters
    ----------
    mesh : str, Path, trimesh.Trimesh or (vertices, faces)
        The object, in metres; a path is read as ``softgrasp score`` reads ``object.mesh``.
    transforms : (N, 4, 4) float
        ``grasp2obj`` poses of the gripper frame in the object frame (docs/CONVENTIONS.md).
    widths : float or (N,) float, optional
        Openings the fingers close from, m; default the gripper's ``default_width``.
    gripper : str or dict
        A bundled gripper's name (``'franka-panda'``), a path to a gripper file, or a gripper
        written as a mapping (a gripper file's content, or ``{urdf: ..., joint: ...,
        fingers: [...]}``), as the candidate file's ``gripper``.
    mass : float
        kg.
    center_of_mass : (3,) float, optional
        Object frame, m; default the mesh's, with a warning when it is not watertight.
    contact : dict, optional
        The candidate file's ``contact`` (``mu``, ``f_max``, ``h_max``, ...); defaults as there.
    gravity : float
        m/s^2.
    ids : (N,) int or str, optional
        The records' ids; default the row index (``'0'``, ``'1'``, ...).
    workers : int
        Processes to score with; the records do not depend on it.

    Returns
    -------
    list of GraspRecord
        One per row, in order; a row that cannot be scored is a record with status
        ``error``, the others go on.

    Raises
    ------
    InputError
        An argument that cannot be used, naming it (``transforms``, ``gripper.fingers[0]``,
        ``contact.mu``, ...).
    """
    base = Path(os.getcwd())
    cache = MeshCache()
    obj = _object(mesh, mass, center_of_mass, base, cache)
    spec = resolve_gripper(_field("gripper", gripper, base), gripper, SOURCE, base)
    params = _checked(ContactParams, contact or {}, "contact")
    rows = _candidates(transforms, widths, ids)
    fits_arrays(spec, {"widths": widths}, SOURCE)
    job = Job(SOURCE, obj, spec, params, _field("gravity", gravity, base),
              Checked(rows, spec, SOURCE))
    return list(score_jobs([job], workers=workers, scenes={0: scene_for(job, cache)}))


def _object(mesh, mass, center_of_mass, base: Path, cache: MeshCache) -> ObjectSpec:
    """The object's declaration; a mesh given in memory is prepared into ``cache``."""
    given = {"mass": mass, "center_of_mass": center_of_mass}
    if isinstance(mesh, (str, os.PathLike)):
        return _checked(ObjectSpec, {"mesh": os.fspath(mesh), **given}, "", base)
    tm = _trimesh(mesh)
    name = Path(str(tm.metadata.get("file_name") or "mesh")).stem
    try:
        # as a mesh file is read (contact.mesh.load_mesh): its vertices and faces as they are
        prepared = prepare_mesh(trimesh.Trimesh(np.asarray(tm.vertices, np.float64) * 1.0,
                                                tm.faces, process=False), name=name)
    except MeshError as exc:
        raise InputError(SOURCE, None, "mesh", exc.why) from None
    cache.add(MEMORY, prepared)
    checked = {k: _field(k, v, base, ObjectSpec) for k, v in given.items()}
    return ObjectSpec.model_construct(name=name, mesh=MEMORY, units="m", scale=1.0, **checked)


def _trimesh(mesh) -> trimesh.Trimesh:
    if isinstance(mesh, trimesh.Trimesh):
        return mesh
    try:
        vertices, faces = mesh
        vertices = np.asarray(vertices, np.float64)
        faces = np.asarray(faces)
    except (TypeError, ValueError):
        raise InputError(SOURCE, None, "mesh", f"expected a path, a trimesh.Trimesh or "
                         f"(vertices, faces); got {type(mesh).__name__}") from None
    if vertices.ndim != 2 or vertices.shape[1:] != (3,) or faces.ndim != 2 or \
            faces.shape[1:] != (3,) or faces.dtype.kind not in "iu":
        raise InputError(SOURCE, None, "mesh", f"expected vertices (V, 3) float and faces "
                         f"(F, 3) int; got {vertices.shape} and {faces.shape} {faces.dtype}")
    return trimesh.Trimesh(vertices, faces, process=False)


def _candidates(transforms, widths, ids) -> ArrayCandidates:
    try:
        t = numeric(Held(transforms, "transforms"), "grasp2obj poses", (None, 4, 4), "transforms")
        n = len(t)
        if widths is not None and np.ndim(widths) > 0:
            widths = numeric(Held(widths, "widths"), "openings, m", (n,), "widths")
        elif widths is not None:
            try:
                widths = positive(widths)
            except Invalid as e:
                raise ArrayFault("widths", f"{e.message} (one opening for every row, m, or (N,))") from None
        ids = None if ids is None else read_ids(Held(ids, "ids"), n)
    except ArrayFault as fault:
        raise InputError(SOURCE, None, fault.key or "transforms", fault.message) from None
    return ArrayCandidates(SOURCE, t, widths=widths, ids=ids, fields=_ROWS)


def _checked(model, value, field: str, base: Path | None = None):
    try:
        return model.model_validate(value, context={"base_dir": base or Path(os.getcwd())})
    except ValidationError as e:
        raise InputError(SOURCE, None, *first_error(e, field)) from None


def _field(name: str, value, base: Path, model=CandidateFile):
    """``value`` checked as the field ``name`` of ``model`` is checked in a file."""
    info = model.model_fields[name]
    # the field's own checks ride on its metadata (pydantic's Annotated validators)
    adapter = TypeAdapter(Annotated[(info.annotation, *info.metadata)] if info.metadata else info.annotation)
    try:
        return adapter.validate_python(value, context={"base_dir": base})
    except ValidationError as e:
        raise InputError(SOURCE, None, *first_error(e, name)) from None
