"""Files shipped inside the package (``softgrasp_cli/data``), found with ``importlib.resources``
so that they are there however softgrasp is installed: the defaults, the bundled grippers and
the finger meshes they name (docs/input.md, "Bundled grippers").
"""

from __future__ import annotations

import atexit
from contextlib import ExitStack
from importlib import resources
from pathlib import Path

__all__ = ["data_path", "defaults_file", "gripper_file", "gripper_names"]

_files = ExitStack()
atexit.register(_files.close)


def data_path(*parts: str) -> Path:
    """A file or folder of ``softgrasp_cli/data`` on the file system.

    An installed package is a folder and this is its own path; a zipped one is extracted
    for the life of the process.
    """
    return Path(_files.enter_context(resources.as_file(
        resources.files("softgrasp_cli").joinpath("data", *parts))))


def defaults_file() -> Path:
    """The defaults of ``contact`` and ``gravity`` (``data/defaults.yaml``)."""
    return data_path("defaults.yaml")


def gripper_names() -> list[str]:
    """The names of the bundled grippers, sorted."""
    folder = resources.files("softgrasp_cli").joinpath("data", "grippers")
    if not folder.is_dir():
        return []
    return sorted(p.name[:-5] for p in folder.iterdir() if p.name.endswith(".yaml"))


def gripper_file(name: str) -> Path | None:
    """The file of the bundled gripper ``name``, or None when there is none of that name."""
    if name not in gripper_names():
        return None
    return data_path("grippers", f"{name}.yaml")
