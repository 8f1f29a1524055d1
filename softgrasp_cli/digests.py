"""SHA-256 digests of files: what a resumed run, a cluster worker's cache and a partition
index compare to know that a file is the one they saw."""

from __future__ import annotations

import hashlib

from .input.documents import STDIN_NAME

__all__ = ["sha256_file", "input_sha256"]

#: Bytes read at a time: a digest of a large mesh or array file holds no more in memory.
BLOCK = 1 << 20


def sha256_file(path) -> str:
    """The hex SHA-256 of a file's bytes.

    Raises
    ------
    OSError
        The file cannot be read.
    """
    digest = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(BLOCK), b""):
            digest.update(block)
    return digest.hexdigest()


def input_sha256(path) -> str | None:
    """The digest of an input file, or None for standard input (no content to hash) and for a
    file that cannot be read (its reader says why)."""
    if str(path) == STDIN_NAME:
        return None
    try:
        return sha256_file(path)
    except OSError:
        return None
