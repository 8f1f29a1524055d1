"""The files of a run: command-line arguments -> candidate files (docs/input.md, "Many
objects").

An argument is a candidate file, ``-`` (standard input), an ACRONYM grasp file, a glob
pattern (``'grasps/*.h5'``, expanded here, sorted, so that a shell's limit on arguments and
its own order do not matter), or a manifest: a YAML or JSON file ``manifest: [files or
globs]`` whose entries, relative to its folder, it stands for. A manifest may list
manifests; a cycle is refused.

Each file comes with the name its records carry as ``source``: the path as the user typed
it, or as a manifest's entry joined to the manifest's folder as typed (``runs/all.yaml``
listing ``a/x.yaml`` stands for ``runs/a/x.yaml``), or a match of a pattern.
"""

from __future__ import annotations

import glob
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterable, Iterator

from ..errors import InputError, clip
from .candidates import ARRAY_SUFFIXES, UNREAD, is_acronym
from .documents import STDIN_NAME, read_document
from .fields import describe

__all__ = ["Listed", "UNREAD", "expand", "is_pattern"]

#: The key of a manifest, its only one.
KEY = "manifest"
#: Characters that make an argument a glob pattern (when no file has its name).
PATTERN_CHARS = frozenset("*?[")


@dataclass(frozen=True, slots=True)
class Listed:
    """One candidate file of a run.

    Attributes
    ----------
    path : str
        The file to read, as its records name it (``source``); ``-`` for standard input.
    document : object
        Its content as read (``documents.read_document``), or ``UNREAD``.
    """

    path: str
    document: Any = UNREAD


def is_pattern(argument: str) -> bool:
    """Whether an argument is a glob pattern rather than a file's name."""
    return argument != "-" and bool(PATTERN_CHARS & set(argument)) and not os.path.lexists(argument)


def _matches(pattern: str, named_by: str | None) -> list[str]:
    """The files a pattern matches, sorted; none is an error naming the pattern."""
    found = sorted(p for p in glob.glob(os.path.expanduser(pattern), recursive=True)
                   if not os.path.isdir(p))
    if not found:
        where = f" (in {named_by})" if named_by else ""
        raise InputError(pattern, None, None, f"no file matches the pattern{where}")
    return found


def expand(arguments: Iterable[str], *, stdin=None) -> Iterator[Listed]:
    """The candidate files the arguments stand for, in order, manifests and patterns
    expanded; each non-ACRONYM file read once (its ``document``).

    Parameters
    ----------
    arguments : iterable of str
        Files, ``-``, glob patterns, manifests.
    stdin : file-like, optional
        Read for ``-``.

    Raises
    ------
    InputError
        A pattern that matches nothing, a malformed manifest (naming its ``manifest[i]``),
        a manifest that lists itself (directly or through others), an unreadable file.
    """
    for argument in arguments:
        argument = str(argument)
        paths = _matches(argument, None) if is_pattern(argument) else [argument]
        for path in paths:
            yield from _listed(path, (), stdin)


def _listed(path: str, within: tuple, stdin) -> Iterator[Listed]:
    """The candidate files one path stands for; ``within`` the manifests (resolved) that
    led to it, outermost first."""
    if is_acronym(path) or (path != "-" and Path(path).suffix.lower() in ARRAY_SUFFIXES):
        yield Listed(path)  # read by its own reader, or refused by load_job as no text
        return
    document = read_document(path, stdin=stdin)
    if not (isinstance(document, dict) and KEY in document):
        yield Listed(path, document)
        return
    name = STDIN_NAME if path == "-" else path
    here = Path.cwd().resolve() if path == "-" else Path(os.path.abspath(path)).resolve()
    if here in within:
        chain = " -> ".join(str(p) for p in (*within[within.index(here):], here))
        raise InputError(name, None, KEY, f"manifests list each other in a cycle: {clip(chain)}")
    others = [k for k in document if k != KEY]
    if others:
        raise InputError(name, None, None, f"a manifest holds the one key {KEY!r}; got also "
                                           f"{', '.join(clip(repr(k)) for k in others)}")
    entries = document[KEY]
    if not isinstance(entries, list) or not entries:
        raise InputError(name, None, KEY, f"expected a non-empty list of files or glob "
                                          f"patterns, got {describe(entries)}")
    folder = "" if path == "-" else os.path.dirname(path)
    for i, entry in enumerate(entries):
        if not isinstance(entry, str) or not entry.strip() or "\0" in entry:
            raise InputError(name, None, f"{KEY}[{i}]", f"must be a file path or a glob "
                                                        f"pattern, got {describe(entry)}")
        if entry == "-":
            raise InputError(name, None, f"{KEY}[{i}]", "standard input cannot be listed in a "
                                                        "manifest; give '-' on the command line")
        joined = os.path.normpath(os.path.join(folder, os.path.expanduser(entry)))
        paths = _matches(joined, f"{name}, {KEY}[{i}]") if is_pattern(joined) else [joined]
        for listed in paths:
            try:
                yield from _listed(listed, (*within, here), stdin)
            except InputError as e:
                if e.file != listed or e.field is not None or e.line is not None:
                    raise
                # a listed file that cannot be read: say which manifest names it
                raise InputError(listed, None, None, f"{e.message} (listed by {name}, "
                                                     f"{KEY}[{i}])") from None
