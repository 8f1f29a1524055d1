"""Documents: YAML or JSON text -> plain Python data, safely and within bounds.

YAML is read as YAML 1.2 readers read it (the core schema: ``true``/``false`` only, ``yes``
and ``on`` are strings, ``1e-3`` is a float, ``017`` is seventeen, no sexagesimal numbers),
so that the JSON Schema an editor checks a file against agrees with what softgrasp reads.
Only safe loaders are used (the C one when present); the text's size, and the nodes and
scalar text its aliases expand to, are bounded (a "billion laughs" file fails at once, and so
does a long string aliased many times); duplicate keys are refused. ``.json`` files are read
as JSON. Every problem is an ``InputError`` naming the file and, for parse errors, the line
and column.
"""

from __future__ import annotations

import gc
import json
import os
import re
import stat
import sys
from pathlib import Path
from typing import Any

import yaml

from ..errors import InputError, clip

__all__ = ["read_document", "safe_load", "MAX_BYTES", "MAX_ALIAS_NODES", "MAX_ALIAS_CHARS",
           "STDIN_NAME"]

#: Largest candidate (or gripper) file read, bytes. Parsed YAML takes about 50 times its
#: size in memory (the node tree of every scalar), JSON about 12 times. Measured with
#: ``load_job`` on block-style YAML (two contacts a candidate, 3,560 a MiB) and indented
#: JSON, peak resident memory including ~100 MiB of imports (numba, imported with the
#: contact stages, adds about 115 MiB to each figure), 2 cores:
#:
#: ===========  ==================  ==================
#: file         YAML: time, memory  JSON: time, memory
#: ===========  ==================  ==================
#: 1 MiB        0.4 s,   154 MiB    0.2 s,   115 MiB
#: 5 MiB        2.2 s,   359 MiB    0.8 s,   172 MiB
#: 10 MiB       4.6 s,   617 MiB    1.5 s,   244 MiB
#: 20 MiB       9.4 s,  1133 MiB    3.2 s,   386 MiB
#: ===========  ==================  ==================
#:
#: (JSON files of 1.2, 6.1, 12.3 and 24.6 MiB). 10 MiB, some 35,000 candidates, keeps a
#: YAML file well under 1 GB; more candidates go in several files.
MAX_BYTES = 10 * 2**20

#: Most nodes that aliases may expand to, summed over every alias of a document. A normal
#: file reuses a pad or a pose a few thousand times; "billion laughs" needs 10^9.
MAX_ALIAS_NODES = 1_000_000

#: Most scalar text aliases may add, characters, summed over every alias: as much as a file
#: may hold, so that no output grows beyond what a file of that size could make.
MAX_ALIAS_CHARS = MAX_BYTES

#: The name standard input goes by in messages and records.
STDIN_NAME = "<stdin>"

_BaseLoader = getattr(yaml, "CSafeLoader", yaml.SafeLoader)

# The YAML 1.2 core schema's plain scalars (as ruamel.yaml reads them, underscores in
# numbers included). Timestamps and merge keys keep the safe loader's own resolvers.
_CORE = (
    ("tag:yaml.org,2002:bool", r"^(?:true|True|TRUE|false|False|FALSE)$", "tTfF"),
    ("tag:yaml.org,2002:int",
     r"^[-+]?(?:0b[01_]+|0o[0-7_]+|0x[0-9a-fA-F_]+|[0-9][0-9_]*)$", "-+0123456789"),
    ("tag:yaml.org,2002:float",
     r"""^(?:[-+]?[0-9][0-9_]*\.[0-9_]*(?:[eE][-+]?[0-9]+)?
          |[-+]?[0-9][0-9_]*[eE][-+]?[0-9]+
          |[-+]?\.[0-9_]+(?:[eE][-+]?[0-9]+)?
          |[-+]?\.(?:inf|Inf|INF)
          |\.(?:nan|NaN|NAN))$""", "-+0123456789."),
    ("tag:yaml.org,2002:null", r"^(?:~|null|Null|NULL|)$", ["~", "n", "N", ""]),
)
_KEPT = ("tag:yaml.org,2002:timestamp", "tag:yaml.org,2002:merge")


class _Loader(_BaseLoader):
    """The safe loader with the YAML 1.2 core schema, refusing duplicate mapping keys."""

    source = "<string>"

    def construct_mapping(self, node, deep=False):
        if isinstance(node, yaml.MappingNode):
            _check_duplicate_keys(node, self.source)
        return super().construct_mapping(node, deep=deep)

    def construct_yaml_int(self, node):
        text = self.construct_scalar(node).replace("_", "")
        sign = -1 if text[:1] == "-" else 1
        digits = text.lstrip("+-")
        base = {"0b": 2, "0o": 8, "0x": 16}.get(digits[:2], 10)
        return sign * int(digits[2:] if base != 10 else digits, base)


_Loader.yaml_implicit_resolvers = {
    first: [(tag, regex) for tag, regex in resolvers if tag in _KEPT]
    for first, resolvers in _BaseLoader.yaml_implicit_resolvers.items()
}
for _tag, _pattern, _first in _CORE:
    _Loader.add_implicit_resolver(_tag, re.compile(_pattern, re.X), list(_first))
_Loader.add_constructor("tag:yaml.org,2002:int", _Loader.construct_yaml_int)


def _yaml_error(source: str, error: yaml.YAMLError) -> InputError:
    mark = getattr(error, "problem_mark", None) or getattr(error, "context_mark", None)
    line, column = (None, None) if mark is None else (mark.line + 1, mark.column + 1)
    if isinstance(error, yaml.MarkedYAMLError):
        what = error.problem or "invalid YAML"
        if error.context:
            what = f"{error.context}: {what}"
    else:
        what = str(error)
    return InputError(source, None, None, f"invalid YAML: {clip(what)}", line, column)


def _kids(node) -> list:
    if node.__class__ is yaml.MappingNode:
        return [n for pair in node.value for n in pair]
    return node.value


def _check_nodes(root, source: str, max_alias_nodes: int, max_alias_chars: int) -> None:
    """Reject recursive aliases and alias expansion beyond ``max_alias_nodes`` nodes or
    ``max_alias_chars`` characters of scalars.

    One pass over the distinct nodes (aliases share them), no recursion. A node reached
    again after it was finished is an alias: it adds its expanded size (the nodes and the
    scalar text a naive copy would make). A scalar's aliases count too: one cannot
    multiply nodes, but a long one multiplies text (a 1 MB id aliased 1,500 times).
    """
    if root.__class__ is yaml.ScalarNode:
        return
    scalar = yaml.ScalarNode
    size: dict[int, tuple[int, int]] = {}  # id -> (nodes, characters) of a finished node
    active: set[int] = set()
    expanded = [0, 0]
    aliases = 0

    def alias(node, nodes: int, chars: int) -> None:
        nonlocal aliases
        aliases += 1
        expanded[0] += nodes
        expanded[1] += chars
        if expanded[0] > max_alias_nodes or expanded[1] > max_alias_chars:
            what = (f"{max_alias_nodes} nodes" if expanded[0] > max_alias_nodes
                    else f"{max_alias_chars} characters")
            raise InputError(source, None, None,
                             f"aliases expand to more than {what} (after {aliases} aliases); "
                             f"refusing a file that would blow up in memory or output",
                             node.start_mark.line + 1, node.start_mark.column + 1)

    stack: list = [root]
    while stack:
        item = stack.pop()
        if item.__class__ is tuple:  # all children done: the node's expanded size
            node, kids = item
            nodes, chars = 1, 0
            for c in kids:
                n, k = size[id(c)]
                nodes += n
                chars += k
            size[id(node)] = (nodes, chars)
            active.discard(id(node))
            continue
        key = id(item)
        if key in size:
            alias(item, *size[key])
            continue
        if key in active:
            raise InputError(source, None, None, "recursive alias (an anchor used inside "
                             "itself)", item.start_mark.line + 1, item.start_mark.column + 1)
        active.add(key)
        kids = _kids(item)
        stack.append((item, kids))
        for c in reversed(kids):
            if c.__class__ is not scalar:
                stack.append(c)
            elif id(c) in size:
                alias(c, *size[id(c)])
            else:
                size[id(c)] = (1, len(c.value))


def _check_duplicate_keys(node, source: str) -> None:
    keys = [(k.tag, k.value) for k, _ in node.value
            if k.__class__ is yaml.ScalarNode and k.tag != "tag:yaml.org,2002:merge"]
    if len(set(keys)) == len(keys):
        return
    first: dict = {}
    for k, _ in node.value:
        if k.__class__ is not yaml.ScalarNode or k.tag == "tag:yaml.org,2002:merge":
            continue
        if (k.tag, k.value) in first:
            raise InputError(source, None, None, f"duplicate key {clip(repr(k.value))} "
                                                 f"(first at line {first[(k.tag, k.value)]})",
                             k.start_mark.line + 1, k.start_mark.column + 1)
        first[(k.tag, k.value)] = k.start_mark.line + 1


def safe_load(text: str, source: str = "<string>", *,
              max_alias_nodes: int = MAX_ALIAS_NODES,
              max_alias_chars: int = MAX_ALIAS_CHARS) -> Any:
    """Parse one YAML document safely.

    Parameters
    ----------
    text : str
    source : str
        Name for messages.
    max_alias_nodes, max_alias_chars : int
        Most nodes, and characters of scalars, that aliases may expand to, in total.

    Returns
    -------
    data : object
        Plain Python data (dict, list, str, int, float, bool, None); None for an empty
        document.

    Raises
    ------
    InputError
        Bad YAML (with line and column), several documents, duplicate keys, recursive or
        exploding aliases, nesting too deep.

    Notes
    -----
    The garbage collector is paused while the document is parsed (and restored after):
    the millions of small objects of a large file otherwise trigger collections that
    make parsing several times slower.
    """
    loader = _Loader(text)
    loader.source = source
    collecting = gc.isenabled()
    gc.disable()
    try:
        node = loader.get_single_node()
        if node is None:
            return None
        if "*" in text:  # no alias without a '*'
            _check_nodes(node, source, max_alias_nodes, max_alias_chars)
        return loader.construct_document(node)
    except yaml.reader.ReaderError as e:
        pos = e.position if isinstance(e.position, int) else None
        line = column = None
        if pos is not None and pos <= len(text):
            line = text.count("\n", 0, pos) + 1
            column = pos - (text.rfind("\n", 0, pos) + 1) + 1
        char = e.character if isinstance(e.character, int) else ord(str(e.character)[:1] or "?")
        raise InputError(source, None, None, f"invalid YAML: unacceptable character "
                                             f"#x{char:04x}: {e.reason}", line, column) from None
    except yaml.YAMLError as e:
        raise _yaml_error(source, e) from None
    except RecursionError:
        raise InputError(source, None, None, "invalid YAML: nested too deeply") from None
    finally:
        loader.dispose()
        if collecting:
            gc.enable()


def _json_load(text: str, source: str) -> Any:
    def pairs(items):
        out = {}
        for k, v in items:
            if k in out:
                raise InputError(source, None, None, f"duplicate key {clip(repr(k))}")
            out[k] = v
        return out

    try:
        return json.loads(text, object_pairs_hook=pairs)
    except json.JSONDecodeError as e:
        raise InputError(source, None, None, f"invalid JSON: {e.msg}", e.lineno,
                         e.colno) from None
    except RecursionError:
        raise InputError(source, None, None, "invalid JSON: nested too deeply") from None


def _too_large(source: str, max_bytes: int) -> InputError:
    return InputError(source, None, None, f"larger than the limit of {max_bytes} bytes "
                      f"({max_bytes / 2**20:.4g} MiB); split the candidates over several "
                      f"files (JSON takes a quarter of the memory YAML does)")


def _read_bytes(stream, source: str, max_bytes: int) -> bytes:
    # a regular file too large is refused unread; a pipe is read up to max_bytes + 1 bytes,
    # in pieces: one read(max_bytes + 1) holds that much memory for any file, however small
    try:
        info = os.fstat(stream.fileno())
    except (AttributeError, OSError, ValueError):  # io.BytesIO, CliRunner's stdin
        info = None
    if info is not None and stat.S_ISREG(info.st_mode) and info.st_size > max_bytes:
        raise _too_large(source, max_bytes)
    chunks = []
    total = 0
    while total <= max_bytes:
        chunk = stream.read(min(2**20, max_bytes + 1 - total))
        if not chunk:
            break
        chunks.append(chunk.encode("utf-8") if isinstance(chunk, str) else chunk)
        total += len(chunks[-1])
    if total > max_bytes:
        raise _too_large(source, max_bytes)
    return b"".join(chunks)


def _decode(data: bytes, source: str) -> str:
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as e:
        raise InputError(source, None, None, f"not UTF-8 text: byte 0x{data[e.start]:02x} "
                         f"at offset {e.start}") from None


def read_document(path_or_dash, *, stdin=None, max_bytes: int = MAX_BYTES,
                  max_alias_nodes: int = MAX_ALIAS_NODES) -> Any:
    """Read and parse a YAML or JSON file.

    A ``.json`` file is read as JSON; anything else (and stdin, ``-``) as YAML, trying JSON
    first when the text starts with ``{`` or ``[`` (JSON is valid YAML, and faster to read).

    Parameters
    ----------
    path_or_dash : str or Path
    stdin : file-like, optional
        Read for ``-`` (text or bytes); default ``sys.stdin``.
    max_bytes, max_alias_nodes : int
        Size bounds (see ``MAX_BYTES``, ``MAX_ALIAS_NODES``).

    Returns
    -------
    data : object
        Plain Python data; None for an empty file.

    Raises
    ------
    InputError
    """
    if str(path_or_dash) == "-":
        source = STDIN_NAME
        if stdin is None:
            stdin = getattr(sys.stdin, "buffer", sys.stdin)
        text = _decode(_read_bytes(stdin, source, max_bytes), source)
        is_json = False
    else:
        path = Path(path_or_dash)
        source = str(path_or_dash)
        try:
            with open(path, "rb") as f:
                text = _decode(_read_bytes(f, source, max_bytes), source)
        except FileNotFoundError:
            raise InputError(source, None, None, "file not found") from None
        except IsADirectoryError:
            raise InputError(source, None, None, "is a folder, not a file") from None
        except OSError as e:
            raise InputError(source, None, None, f"cannot read: {e.strerror}") from None
        is_json = path.suffix.lower() == ".json"
    if is_json:
        return _json_load(text, source)
    if text.lstrip()[:1] in ("{", "["):  # JSON is YAML too, and json reads it 5x faster
        try:
            return _json_load(text, source)
        except InputError as e:
            if not e.message.startswith("invalid JSON"):
                raise
    return safe_load(text, source, max_alias_nodes=max_alias_nodes)
