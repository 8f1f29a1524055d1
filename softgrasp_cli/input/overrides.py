"""``--set key=value``: changes to a candidate file's content before it is checked.

The keys it may walk are the fields of the declaration (``schema.CandidateFile``), found by
walking its models (``key_tree``); the value is read as YAML, then checked with the rest.
"""

from __future__ import annotations

import functools
import re
import types
import typing
from typing import Iterable

from pydantic import BaseModel

from ..errors import InputError, clip
from .documents import safe_load
from .fields import describe, join, suggestion
from .schema import CandidateFile

__all__ = ["apply_overrides", "key_tree"]


def _tree(annotation):
    """The key tree of a type: a dict for a mapping, a one-item list for a list of items,
    None for a value (a list of numbers may still be indexed)."""
    origin = typing.get_origin(annotation)
    if origin is typing.Annotated:
        return _tree(typing.get_args(annotation)[0])
    if origin in (typing.Union, types.UnionType):
        merged: dict = {}
        for arm in typing.get_args(annotation):
            sub = _tree(arm)
            if isinstance(sub, dict):
                merged.update(sub)
            elif isinstance(sub, list):
                return sub
        return merged or None
    if origin in (list, tuple):
        return [_tree(typing.get_args(annotation)[0])]
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return {name: _tree(f.annotation) for name, f in annotation.model_fields.items()}
    return None


@functools.cache
def key_tree() -> dict:
    """The keys ``--set`` may walk, from the declaration of the candidate file."""
    return _tree(CandidateFile)


_PATH_PART = re.compile(r"^([A-Za-z_][\w-]*)?((?:\[-?\d+\])*)$")


def _split_key(key: str) -> list:
    parts: list = []
    for piece in key.split("."):
        if re.fullmatch(r"-?\d+", piece):
            parts.append(int(piece))
            continue
        m = _PATH_PART.match(piece)
        if not m or (m.group(1) is None and not m.group(2)):
            raise ValueError(piece)
        if m.group(1):
            parts.append(m.group(1))
        parts.extend(int(i) for i in re.findall(r"-?\d+", m.group(2)))
    return parts


def _unknown_key(key, allowed, where: str) -> str:
    allowed = list(allowed)
    return (f"unknown key {clip(repr(key))} in {where}{suggestion(key, allowed)} (valid keys: "
            f"{', '.join(allowed)})")


def _override_one(root: dict, item: str, file) -> None:
    key, sep, raw = item.partition("=")
    key = key.strip()
    if not sep or not key:
        raise InputError(file, None, "--set", f"expected key=value, got {clip(repr(item))}")
    try:
        parts = _split_key(key)
    except ValueError as e:
        raise InputError(file, None, key, f"bad key in --set {clip(repr(item))}: cannot read "
                                          f"{clip(repr(e.args[0]))} (write e.g. contact.mu or "
                                          f"candidates[0].width)") from None
    try:
        value = safe_load(raw, "--set") if raw.strip() else None
    except InputError as e:
        raise InputError(file, None, key, f"cannot read the value {clip(repr(raw))} of --set "
                                          f"{clip(repr(item))} as YAML: {e.message}") from None
    container, schema, where = root, key_tree(), ""
    for depth, part in enumerate(parts):
        last = depth == len(parts) - 1
        if isinstance(part, str):
            if not isinstance(schema, dict):
                kind = "a list" if isinstance(schema, list) else "a value"
                raise InputError(file, None, key, f"{where} is {kind}; it has no key "
                                                  f"{clip(repr(part))} (in --set "
                                                  f"{clip(repr(item))})")
            if part not in schema:
                raise InputError(file, None, key, _unknown_key(part, schema,
                                                               f"--set {clip(repr(item))}"))
            if not isinstance(container, dict):
                raise InputError(file, None, key, f"{where} is {describe(container)}, not a "
                                                  f"mapping; set {where}=... to replace it")
            sub = schema[part]
        else:
            if not isinstance(container, list):
                raise InputError(file, None, key, f"{where or 'the top level'} is not a "
                                                  f"list; cannot index it with [{part}]")
            if not -len(container) <= part < len(container):
                raise InputError(file, None, key, f"index {part} out of range: {where} has "
                                                  f"{len(container)} entries")
            sub = schema[0] if isinstance(schema, list) else None
        where = join(where, part)
        if last:
            container[part] = value
            break
        child = container.get(part) if isinstance(part, str) else container[part]
        if child is None and isinstance(sub, dict):
            child = {}
        elif isinstance(child, dict):
            child = dict(child)  # copy on write: the caller's data and aliases stay intact
        elif isinstance(child, list):
            child = list(child)
        container[part] = child
        container, schema = child, sub


def apply_overrides(mapping, overrides: Iterable[str] = (), *, file=None) -> dict:
    """Apply ``key=value`` overrides (``--set``) to a candidate file's content.

    Parameters
    ----------
    mapping : dict
        The file as read; not changed (containers along each path are copied).
    overrides : iterable of str
        ``"contact.mu=0.5"``, ``"gravity=9.8"``, ``"candidates[0].width=0.08"``,
        ``"candidates[1].contacts[0].normal=[0, 1, 0]"``. The value is read as a YAML
        scalar or flow collection; an empty value is null.
    file : str, optional
        Name for messages.

    Returns
    -------
    mapping : dict
        A new mapping, to be checked as usual.

    Raises
    ------
    InputError
        Malformed ``key=value``, unknown keys (with a suggestion and the valid keys), an
        index out of range, a value that is not YAML.
    """
    if not isinstance(mapping, dict):
        raise InputError(file, None, None, f"expected a mapping at the top level, got "
                                           f"{describe(mapping)}")
    root = dict(mapping)
    for item in overrides:
        _override_one(root, item, file)
    return root
