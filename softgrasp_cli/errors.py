"""The one error hierarchy of softgrasp; the CLI maps each kind to an exit code (``cli.main``).

A candidate that fails is a record with ``status: error``, not an exception; these are
raised for whole inputs and outputs (a file, a mesh, a gripper, an output path), for a
batch that loses a worker, and by the library's public functions.
"""

from __future__ import annotations

#: Most characters of a value a message shows (an id, a key, a path, a repr): a message
#: names what is wrong, it does not copy the file (a 1 MB id, a path of 4,000 characters).
MAX_ECHO = 200


def clip(text) -> str:
    """``str(text)`` cut to ``MAX_ECHO`` characters, an ellipsis ending a cut one."""
    text = str(text)
    return text if len(text) <= MAX_ECHO else text[:MAX_ECHO - 3] + "..."


class SoftgraspError(Exception):
    """Base of every error softgrasp raises on purpose."""


class InputError(SoftgraspError):
    """A problem with an input file, naming where it is.

    Parameters
    ----------
    file : str or None
        The file as the user named it (``<stdin>`` for standard input).
    candidate : str, int or None
        The candidate's id, or ``#<index>`` (0-based, ``input.fields.index_id``) when it has
        no usable id; None for a problem with the whole file.
    field : str or None
        Dotted path of the field, e.g. ``candidates[3].contacts[1].normal``.
    message : str
        What is wrong, with the expected and the actual value.
    line, column : int or None
        1-based position in the file, for parse errors.
    """

    def __init__(self, file, candidate, field, message, line=None, column=None):
        super().__init__(file, candidate, field, message, line, column)
        self.file = None if file is None else str(file)
        self.candidate = candidate
        self.field = field
        self.message = message
        self.line = line
        self.column = column

    def __str__(self) -> str:
        parts = []
        if self.file is not None:
            parts.append(self.file)
        if self.line is not None:
            parts.append(f"line {self.line}" + ("" if self.column is None
                                                else f", column {self.column}"))
        if isinstance(self.candidate, int):
            parts.append(f"candidate #{self.candidate}")
        elif self.candidate is not None:
            parts.append(f"candidate {clip(self.candidate)}")
        if self.field:
            parts.append(self.field)
        parts.append(self.message)
        return ": ".join(parts)


class MeshError(SoftgraspError, ValueError):
    """A mesh that cannot be used, with the file it came from."""

    def __init__(self, source, why: str):
        self.source = str(source)
        self.why = why
        super().__init__(f"{source}: {why}")


class GripperError(SoftgraspError, ValueError):
    """A gripper definition that cannot be used, naming the field."""

    def __init__(self, field: str, message: str):
        self.field = field
        self.message = message
        super().__init__(f"{field}: {message}")


class OutOfRange(SoftgraspError, ValueError):
    """A value the numerics cannot honour (e.g. ``e_n`` or the centre of mass too far out for
    the contacts' spread): refused with the range, never scored into a wrong number."""


class OutputError(SoftgraspError):
    """An output that cannot be written (a missing or read-only folder, a locked file)."""


class WorkerLost(SoftgraspError, RuntimeError):
    """A worker process died (killed, or out of memory), or the cluster went away, with
    candidates in its hands.

    Every record before the first lost candidate was yielded, in order; none after it.

    Attributes
    ----------
    lost : list of str
        Ids of the candidates in flight when it died, in input order (the message names
        the first 8).
    remaining : int
        Candidates without a record: the lost ones and those not yet handed out.
    """

    def __init__(self, lost, remaining, note: str = "", what: str = "a worker process died"):
        shown = ", ".join(repr(i) for i in lost[:8]) + (f" and {len(lost) - 8} more" if len(lost) > 8 else "")
        super().__init__(f"{what} while scoring candidates {shown}: "
                         f"{remaining} candidates have no record" + (f"; {note}" if note else ""))
        self.lost = list(lost)
        self.remaining = remaining


class ResultsError(SoftgraspError, ValueError):
    """A results file (what ``softgrasp score`` wrote) that cannot be read back, naming the
    file and where in it: ``where`` is ``line N`` (JSON Lines, CSV), ``record N`` (JSON) or
    ``row N`` (Parquet), or None for the whole file."""

    def __init__(self, file, where, message: str):
        self.file = str(file)
        self.where = where
        self.message = message
        super().__init__(": ".join(p for p in (clip(file), where, message) if p))
