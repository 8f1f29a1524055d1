"""ACRONYM grasp files, read as they are (NVlabs' grasp data set; docs/input.md, "ACRONYM
files").

Data form: one HDF5 file per object: ``object/`` (``file``, the mesh relative to the data
set root; ``scale``; ``mass``; ``com``; ``friction``), ``gripper/`` (``type``,
``configuration``: the finger joint value, m) and ``grasps/`` (``transforms``, ``(N, 4, 4)``
gripper poses in the object frame; ``qualities/``, per-grasp labels such as
``flex/object_in_gripper``). ``read_acronym`` makes it what a candidate file says: the
object, the bundled gripper, the friction, and the grasps as ``arrays.ArrayCandidates``.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import InputError, clip
from .arrays import ArrayCandidates, Scaled, ArrayFault, numeric, h5_column
from .hdf5 import H5File, is_hdf5

__all__ = ["AcronymFile", "read_acronym", "is_acronym", "GRIPPERS"]

#: ``gripper/type`` values and the bundled gripper each stands for.
GRIPPERS = {"panda": "franka-panda"}

TRANSFORMS = "grasps/transforms"
LABELS = "grasps/qualities"
CONFIGURATION = "gripper/configuration"
#: The opening between the fingers is twice the finger joint value (each finger moves it).
OPENING_PER_JOINT = 2.0


@dataclass(frozen=True, eq=False)
class AcronymFile:
    """What an ACRONYM file says, as a candidate file would.

    Attributes
    ----------
    path : Path
        The file as named.
    object : dict
        For ``schema.ObjectSpec``: ``name`` (the file's stem), ``mesh`` (absolute path),
        ``scale``, ``mass`` (kg), ``center_of_mass`` (m, object frame, when given).
    mu : float or None
        ``object/friction``; None when the file has none.
    gripper : str
        A bundled gripper's name (``GRIPPERS``).
    candidates : ArrayCandidates
        The grasps: ids the row index, width ``2 * gripper/configuration`` (m), labels
        every dataset below ``grasps/qualities/``.
    """

    path: Path
    object: dict
    mu: float | None
    gripper: str
    candidates: ArrayCandidates

    @property
    def labels(self) -> tuple:
        """The label names, paths below ``grasps/qualities/`` (``flex/object_in_gripper``)."""
        return self.candidates.label_names


def is_acronym(path) -> bool:
    """Whether ``path`` is an ACRONYM grasp file: an ``.h5``/``.hdf5`` HDF5 file with
    ``grasps/transforms`` and ``object/file``."""
    path = Path(path)
    if path.suffix.lower() not in (".h5", ".hdf5") or not path.is_file() or not is_hdf5(path):
        return False
    h5 = H5File(path)
    try:
        return h5.kind(TRANSFORMS) == "dataset" and h5.kind("object/file") == "dataset"
    except OSError:
        return False
    finally:
        h5.close()


def read_acronym(path, mesh_root: Path | None = None) -> AcronymFile:
    """Read an ACRONYM grasp file; its grasps are read as they are asked for.

    Parameters
    ----------
    path : Path or str
    mesh_root : Path, optional
        The folder ``object/file`` is relative to; default the data set root, the folder
        above the file's own (``grasps/``).

    Returns
    -------
    AcronymFile

    Raises
    ------
    InputError
        ``(path, None, dataset path, message)``: a missing or malformed dataset, a gripper
        type softgrasp has no gripper for, a mesh that is not found (naming where it
        looked).
    """
    name = str(path)
    path = Path(path)
    if not is_hdf5(path):
        raise InputError(name, None, None, "not an HDF5 file (an ACRONYM grasp file is one)")
    h5 = H5File(path)
    try:
        return _read(h5, name, mesh_root)
    except ArrayFault as fault:
        raise InputError(name, None, fault.key or None, fault.message) from None
    except OSError as e:
        raise InputError(name, None, None, f"cannot read the HDF5 file: {e}") from None
    finally:
        h5.close()  # until its grasps are read: a run of many files holds few open


def _read(h5: H5File, name: str, mesh_root) -> AcronymFile:
    mesh_file = _text(h5, "object/file")
    scale = _number(h5, "object/scale", required=False)
    mass = _number(h5, "object/mass")
    com = _vector(h5, "object/com") if h5.kind("object/com") is not None else None
    mu = _number(h5, "object/friction", required=False)
    kind = _text(h5, "gripper/type")
    if kind not in GRIPPERS:
        raise ArrayFault("gripper/type", f"no gripper for type {clip(repr(kind))}; the types "
                                     f"softgrasp knows: {', '.join(GRIPPERS)}")
    transforms = numeric(_column(h5, TRANSFORMS), "grasp2obj poses", (None, 4, 4), TRANSFORMS)
    n = len(transforms)
    candidates = ArrayCandidates(
        name, transforms, widths=_widths(h5, n), labels=_labels(h5, n),
        fields={"transforms": TRANSFORMS + "[{k}]", "widths": CONFIGURATION + "[{k}]"})
    # the grasp file's stem, not the mesh's: it names the category, the mesh and the scale
    # (Mug_<mesh>_<scale>.h5), so one mesh at two scales gives two objects told apart
    obj = {"name": Path(name).stem, "mesh": str(_mesh(mesh_file, Path(name), mesh_root)),
           "scale": 1.0 if scale is None else scale, "mass": mass}
    if com is not None:
        obj["center_of_mass"] = com
    return AcronymFile(Path(name), obj, mu, GRIPPERS[kind], candidates)


def _column(h5: H5File, key: str):
    """The dataset ``key`` as a column, a fault of its own path."""
    try:
        return h5_column(h5, key)
    except ArrayFault as fault:
        raise ArrayFault(key, fault.message) from None


def _missing(h5: H5File, key: str) -> ArrayFault:
    there = h5.datasets()
    shown = ", ".join(there[:20]) + (f" and {len(there) - 20} more" if len(there) > 20 else "")
    return ArrayFault(key, f"missing dataset {key} (the file's datasets: {shown or 'none'})")


def _value(h5: H5File, key: str, required: bool = True):
    kind = h5.kind(key)
    if kind is None:
        if required:
            raise _missing(h5, key)
        return None
    if kind != "dataset":
        raise ArrayFault(key, "must be a dataset, got a group")
    return h5.read(key)


def _text(h5: H5File, key: str) -> str:
    value = np.asarray(_value(h5, key)).ravel()
    if value.size != 1 or not isinstance(value[0], (str, bytes, np.str_, np.bytes_)):
        raise ArrayFault(key, f"must be one string, got {value.size} values of dtype {value.dtype}")
    text = value[0].decode("utf-8", "replace") if isinstance(value[0], bytes) else str(value[0])
    if not text.strip():
        raise ArrayFault(key, "must be a non-empty string")
    return text


def _number(h5: H5File, key: str, required: bool = True) -> float | None:
    value = _value(h5, key, required)
    if value is None:
        return None
    value = np.asarray(value).ravel()
    if value.size != 1 or value.dtype.kind not in "fiu":
        raise ArrayFault(key, f"must be one number, got {value.size} values of dtype {value.dtype}")
    x = float(value[0])
    if not math.isfinite(x):
        raise ArrayFault(key, f"must be a finite number, got {x}")
    return x


def _vector(h5: H5File, key: str) -> list:
    value = np.asarray(_value(h5, key))
    if value.shape != (3,) or value.dtype.kind not in "fiu":
        raise ArrayFault(key, f"must be 3 numbers (m, object frame), got shape {value.shape} of "
                          f"dtype {value.dtype}")
    if not np.all(np.isfinite(value)):
        raise ArrayFault(key, f"must be finite numbers, got {value.tolist()}")
    return [float(v) for v in value]


def _widths(h5: H5File, n: int):
    """Openings, m: none (the gripper's default), one for all, or a column."""
    kind = h5.kind(CONFIGURATION)
    if kind is None:
        return None
    if kind != "dataset":
        raise ArrayFault(CONFIGURATION, "must be a dataset, got a group")
    shape = h5.shape(CONFIGURATION)
    if shape in ((), (1,)):
        joint = _number(h5, CONFIGURATION)
        if not joint > 0.0:
            raise ArrayFault(CONFIGURATION, f"must be > 0 (the finger joint value, m), got {joint}")
        return OPENING_PER_JOINT * joint
    column = numeric(_column(h5, CONFIGURATION), "finger joint values, m (or one for every "
                     "grasp)", (n,), CONFIGURATION)
    return Scaled(column, OPENING_PER_JOINT)


def _labels(h5: H5File, n: int) -> dict:
    """Every dataset below ``grasps/qualities/``, by its path below it: ``(n,)`` numbers or
    booleans."""
    kind = h5.kind(LABELS)
    if kind is None:
        return {}
    if kind != "group":
        raise ArrayFault(LABELS, "must be a group of per-grasp datasets, got a dataset")
    out = {}
    for label in h5.datasets(LABELS):
        key = f"{LABELS}/{label}"
        column = _column(h5, key)
        if column.dtype.kind not in "fiub" or column.shape != (n,):
            raise ArrayFault(key, f"must be ({n},) numbers or booleans (one a grasp), got shape "
                              f"{column.shape} of dtype {column.dtype}")
        out[label] = column
    return out


def _mesh(mesh_file: str, path: Path, mesh_root) -> Path:
    """The mesh's absolute path: ``object/file`` below ``mesh_root`` or the data set root."""
    if mesh_root is not None:
        root, which = Path(mesh_root).expanduser(), "the mesh root given (--mesh-root)"
    else:
        root = Path(os.path.abspath(path)).parent.parent
        which = "the data set root, the folder above the file's folder"
    mesh = (root / mesh_file).resolve()
    if mesh.is_file():
        return mesh
    hint = ("" if mesh_root is not None else
            "; if the file has moved, give --mesh-root DIR, the folder object/file starts from")
    raise ArrayFault("object/file", f"mesh not found: {clip(mesh)} (object/file "
                                f"{clip(repr(mesh_file))} below {which}, {clip(root)}){hint}")
