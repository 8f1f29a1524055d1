"""The patches file (``score --patches FILE.jsonl``): each finger's contact faces, one JSON
line per candidate in input order (docs/output.md, "Patches file").

Written whole, as the other whole-file outputs: into a temporary file renamed into place
when the run ends, removed when it does not.
"""

from __future__ import annotations

import contextlib
import json
from typing import Iterator

from ..contact.patch import face_table
from .. import tolerances
from ..errors import OutputError
from . import writers

#: The unit of ``pressure``: the Winkler pressure ``k u`` when the stiffness is known, else
#: the mean displacement ``u``.
PRESSURE_UNITS = {True: "Pa", False: "m"}


def finger_line(finger, stiffness: float | None) -> dict:
    """One finger's entry: the contact faces with their areas and mean pressures, and the
    cluster's faces."""
    faces, area, volume = face_table(finger.patch)
    mean_u = volume / area.clip(min=tolerances.TINY)
    pressure = mean_u * stiffness if stiffness is not None else mean_u
    return {"faces": faces.tolist(), "area": area.tolist(), "pressure": pressure.tolist(),
            "cluster": finger.cluster.tolist()}


def patch_line(record, contact) -> dict:
    """The line of one candidate: its record's id, object, source and status, and its
    fingers' entries (none when it could not be pressed)."""
    stiffness = contact.stiffness if contact is not None else None
    fingers = [finger_line(f, stiffness) for f in contact.fingers] if contact is not None else []
    return {"id": record.id, "object": record.object, "source": record.source,
            "status": record.status.value, "pressure_unit": PRESSURE_UNITS[stiffness is not None],
            "fingers": fingers}


class PatchWriter:
    """Writes the line of each record as it comes, beside the records' own output.

    ``contacts`` yields, in the records' order, ``(id, scene or None, candidate or
    InputError)`` (``render.contact.contacts_in_order``); the pads are pressed again here.
    """

    def __init__(self, atomic, contacts: Iterator):
        self._atomic, self._contacts = atomic, contacts

    def write(self, record) -> None:
        from ..render.contact import grasp_contact

        cid, scene, candidate = next(self._contacts)
        if cid != record.id:  # the two streams are in one order: anything else is a fault
            raise RuntimeError(f"patches out of step: record {record.id!r}, candidate {cid!r}")
        contact = grasp_contact(scene, candidate, record) if scene is not None else None
        self._atomic.file.write(json.dumps(writers.to_jsonable(patch_line(record, contact)),
                                           allow_nan=False) + "\n")


def contacts(jobs, scenes: dict, skip: int = 0) -> Iterator:
    """The candidates of ``jobs`` after the first ``skip``, in the records' order, for a
    ``PatchWriter``."""
    from ..render.contact import contacts_in_order

    return contacts_in_order(jobs, scenes, skip)


class _Nothing:
    def write(self, record) -> None:
        pass


@contextlib.contextmanager
def open_patches(path, contacts: Iterator):
    """A ``PatchWriter`` into ``path`` (a new or existing regular file), or one that writes
    nothing when ``path`` is None.

    Raises
    ------
    OutputError
        ``path`` is not a file that can be written.
    """
    if path is None:
        yield _Nothing()
        return
    target = writers.output_target(path)
    if target.kind != "file":
        raise OutputError(f"{path}: --patches writes a regular file")
    atomic = writers.AtomicFile(target.real, target.name)
    try:
        yield PatchWriter(atomic, contacts)
    except BaseException:
        atomic.discard()
        raise
    atomic.commit()
