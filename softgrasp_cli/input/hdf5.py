"""HDF5 files, read-only, as datasets named by their paths (the only module that imports h5py).

An ``H5File`` opens its file lazily, once per process: an HDF5 handle must not be shared
across ``fork`` (the workers fork), so a child opens its own on first use and a pickled one
carries its path alone; ``close`` lets a run of many files hold few open. Datasets come back as numpy arrays; variable-length strings as
``str``.
"""

from __future__ import annotations

import os
from pathlib import Path

import h5py
import numpy as np

__all__ = ["H5File", "is_hdf5"]


def is_hdf5(path) -> bool:
    """Whether ``path`` is a readable HDF5 file (by its signature; False for anything else)."""
    try:
        return bool(h5py.is_hdf5(os.fspath(path)))
    except (OSError, ValueError, TypeError):
        return False


class H5File:
    """An HDF5 file, read-only, opened on first use in each process.

    Parameters
    ----------
    path : Path or str

    Raises
    ------
    OSError
        On first use, when the file cannot be opened as HDF5 (``h5py``'s message).
    """

    def __init__(self, path):
        self.path = Path(path)
        self._pid = None
        self._file = None

    def __getstate__(self):
        return {"path": self.path}

    def __setstate__(self, state):
        self.__init__(state["path"])

    @property
    def _handle(self) -> h5py.File:
        if self._pid != os.getpid():
            self._file = h5py.File(self.path, "r")
            self._pid = os.getpid()
        return self._file

    def close(self) -> None:
        """Close the file (this process's handle); it opens again on next use."""
        if self._file is not None and self._pid == os.getpid():
            self._file.close()
        self._file = self._pid = None

    def kind(self, key: str) -> str | None:
        """``'dataset'``, ``'group'`` or None (no such path)."""
        try:
            node = self._handle.get(key)
        except (KeyError, ValueError):
            return None
        if isinstance(node, h5py.Dataset):
            return "dataset"
        return "group" if isinstance(node, h5py.Group) else None

    def datasets(self, group: str = "/") -> list[str]:
        """Paths of every dataset below ``group`` (recursive), relative to it, sorted."""
        node = self._handle[group]
        found: list[str] = []
        node.visititems(lambda name, obj: found.append(name)
                        if isinstance(obj, h5py.Dataset) else None)
        return sorted(found)

    def shape(self, key: str) -> tuple:
        return tuple(self._handle[key].shape)

    def dtype(self, key: str) -> np.dtype:
        """The dataset's numpy dtype (``object`` for variable-length strings)."""
        return self._handle[key].dtype

    def is_text(self, key: str) -> bool:
        """Whether the dataset holds strings (fixed or variable length)."""
        return h5py.check_string_dtype(self._handle[key].dtype) is not None

    def read(self, key: str, start: int | None = None, stop: int | None = None) -> np.ndarray:
        """The dataset, or its rows ``start:stop``; strings decoded to ``str``."""
        data = self._handle[key]
        if h5py.check_string_dtype(data.dtype) is not None:
            data = data.asstr()
        if start is None:
            return np.asarray(data[()])
        return np.asarray(data[start:stop])
