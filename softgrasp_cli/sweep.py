"""Sweeps: one candidate scored again for each value of one or more ``--set`` keys.

Step ``i`` is the candidate file with ``KEY=VALUE_i`` for every varied key, read, checked
and scored as ``softgrasp score FILE --set KEY=VALUE_i`` scores it (``input.overrides``), so
a step's record is that run's record of the candidate. Every step is checked before the
first is scored; the mesh is prepared once.
"""

from __future__ import annotations

import json
import math
import re
import typing
from dataclasses import dataclass
from typing import Iterator, Sequence

from pydantic import BaseModel

from .errors import InputError, clip
from .input.candidates import candidate_id, load_job
from .input.documents import safe_load
from .input.manifest import expand
from .input.schema import CandidateFile
from .output import writers
from .output.records import GraspRecord
from .pipeline import Comparisons, MeshCache, scene_for, score_candidate

__all__ = ["Vary", "Step", "sweep", "key_unit", "axis", "header", "csv_row", "jsonl_line", "write"]


@dataclass(frozen=True, slots=True)
class Vary:
    """One ``--vary KEY=V1,V2,...``: a ``--set`` key and its values, as YAML texts.

    Attributes
    ----------
    key : str
        ``contact.h_max``, ``candidates[0].pose.position``...
    texts : tuple of str
        One YAML scalar or flow collection per step (``0.001``, ``[0.02, 0.05, 0]``).
    """

    key: str
    texts: tuple[str, ...]

    @classmethod
    def parse(cls, item: str) -> "Vary":
        """Read ``KEY=V1,V2,...``; commas inside brackets, braces or quotes belong to a value.

        Raises
        ------
        InputError
            No ``=``, no key or an empty value (field ``--vary``).
        """
        key, sep, raw = item.partition("=")
        key = key.strip()
        texts = tuple(t.strip() for t in split_values(raw))
        if not sep or not key or not raw.strip() or not all(texts):
            raise InputError(None, None, "--vary", f"expected KEY=V1,V2,... with no empty value, "
                                                   f"got {clip(repr(item))}")
        return cls(key, texts)

    @property
    def values(self) -> tuple:
        """The values as YAML reads them (what the step's file holds)."""
        out = []
        for text in self.texts:
            try:
                out.append(safe_load(text, "--vary"))
            except InputError as e:
                raise InputError(None, None, self.key, f"cannot read the value {clip(repr(text))} of "
                                                       f"--vary {self.key} as YAML: {e.message}") from None
        return tuple(out)

    def setting(self, step: int) -> str:
        """The ``--set`` item of a step."""
        return f"{self.key}={self.texts[step]}"


def split_values(raw: str) -> list[str]:
    """``raw`` split at the commas outside brackets, braces and quotes."""
    parts, depth, quote, start = [], 0, None, 0
    for i, ch in enumerate(raw):
        if quote:
            quote = None if ch == quote else quote
        elif ch in "'\"":
            quote = ch
        elif ch in "[{":
            depth += 1
        elif ch in "]}":
            depth -= 1
        elif ch == "," and depth == 0:
            parts.append(raw[start:i])
            start = i + 1
    parts.append(raw[start:])
    return parts


@dataclass(frozen=True, slots=True)
class Step:
    """One step of a sweep: the varied values (by key, in ``--vary`` order) and the record."""

    values: dict
    record: GraspRecord


def sweep(path, candidate: str, varies: Sequence[Vary], overrides: Sequence[str] = (),
          compare: Comparisons = Comparisons(), *, stdin=None) -> Iterator[Step]:
    """Score one candidate of a file for each step of ``varies``.

    Parameters
    ----------
    path : str or Path
        A YAML or JSON candidate file, or ``-``.
    candidate : str
        The candidate's id.
    varies : sequence of Vary
        All of one length: step ``i`` sets every key to its ``i``-th value.
    overrides : sequence of str
        ``--set`` items applied to every step, before the varied ones.
    compare : Comparisons
    stdin : file-like, optional
        Read for ``-`` (once).

    Yields
    ------
    Step
        In order; the record is the one ``softgrasp score path --set ...`` writes for it.

    Raises
    ------
    InputError
        No ``varies``, lengths that differ (field ``--vary``), a key or value the file
        refuses (as ``--set`` does), no candidate ``candidate`` (field ``--id``), a step
        whose candidate fails its checks.
    """
    if not varies:
        raise InputError(path, None, "--vary", "give at least one --vary KEY=V1,V2,...")
    twice = sorted({v.key for v in varies if sum(w.key == v.key for w in varies) > 1})
    if twice:
        raise InputError(path, None, "--vary", f"{', '.join(twice)} varied twice: give each key once")
    lengths = {v.key: len(v.texts) for v in varies}
    if len(set(lengths.values())) > 1:
        told = ", ".join(f"{k} has {n}" for k, n in lengths.items())
        raise InputError(path, None, "--vary", f"every --vary needs as many values as the first "
                                               f"(they vary together): {told}")
    listed = [*expand([path], stdin=stdin)]
    if len(listed) != 1 or listed[0].document is None:
        raise InputError(path, None, None, "a sweep reads one YAML or JSON candidate file")
    file = listed[0]
    values = [v.values for v in varies]
    steps = []  # every step checked before the first is scored
    for i in range(len(varies[0].texts)):
        job = load_job(file.path, (*overrides, *(v.setting(i) for v in varies)), document=file.document)
        steps.append((job, _find(job, candidate, file.path)))
    cache = MeshCache()
    for i, (job, found) in enumerate(steps):
        record = score_candidate(scene_for(job, cache, compare), found)
        yield Step({v.key: values[k][i] for k, v in enumerate(varies)}, record)


def _find(job, candidate: str, path):
    ids = []
    for item in job.candidates:
        cid = candidate_id(item)
        if str(cid) == str(candidate):
            if isinstance(item, InputError):
                raise item
            return item
        ids.append(str(cid))
    shown = ", ".join(ids[:10]) + (", ..." if len(ids) > 10 else "")
    raise InputError(path, candidate, "--id", f"no candidate {clip(repr(candidate))} in the file "
                                              f"(ids: {shown})")


# --------------------------------------------------------------------------------------
# Keys: their units, and the x axis of a plot


_UNIT = re.compile(r"(?:^|, |; )(m|N|kg|m/s\^2|N/m\^3)(?:$|[;,) ])")


def _model(annotation):
    """The pydantic model inside a field's type (through Annotated, unions and lists)."""
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return annotation
    for arg in typing.get_args(annotation):
        if isinstance(arg, type) and issubclass(arg, BaseModel) or typing.get_args(arg):
            found = _model(arg)
            if found is not None:
                return found
    return None


def key_unit(key: str) -> str | None:
    """The SI unit of a ``--set`` key's value, from its field's description in the
    declaration (``input.schema``): ``"m"`` for ``contact.h_max``, None for ``contact.mu``."""
    model, field = CandidateFile, None
    for name in re.findall(r"[A-Za-z_][\w-]*", key):
        if model is None or name not in model.model_fields:
            return None
        field = model.model_fields[name]
        model = _model(field.annotation)
    match = _UNIT.search(field.description or "") if field is not None else None
    return match.group(1) if match else None


def axis(vary: Vary) -> tuple[list, str, list | None]:
    """The x positions, the axis label (with the unit) and the tick labels of a key.

    Numbers are their own positions; equal-length lists of numbers (points, positions) are
    placed at their distance from the first value; anything else at the step's index, the
    values written as tick labels.
    """
    values, unit = vary.values, key_unit(vary.key)
    suffix = f" ({unit})" if unit else ""
    if all(_number(v) for v in values):
        return [float(v) for v in values], vary.key + suffix, None
    if all(isinstance(v, list) and v and all(_number(x) for x in v) and len(v) == len(values[0])
           for v in values):
        first = values[0]
        return ([math.dist([float(x) for x in v], [float(x) for x in first]) for v in values],
                f"{vary.key}: distance from the first value{suffix}", None)
    return list(range(len(values))), vary.key, list(vary.texts)


def _number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


# --------------------------------------------------------------------------------------
# Records: the varied values as leading columns


def header(keys: Sequence[str], n_fingers: int) -> list:
    """CSV columns: the varied keys, then ``writers.csv_header``."""
    return [*keys, *writers.csv_header(n_fingers)]


def _cell(value) -> str:
    if isinstance(value, (list, dict)):
        return json.dumps(value)
    return writers.csv_cell(value)


def csv_row(step: Step, n_fingers: int) -> list:
    """A step's CSV cells in the columns of ``header``; a list value written as JSON."""
    return [*(_cell(v) for v in step.values.values()), *writers.csv_row(step.record, n_fingers)]


def jsonl_line(step: Step) -> str:
    """A step as one JSON line: the varied keys, then the record's fields."""
    data = {k: writers.to_jsonable(v) for k, v in step.values.items()}
    data.update(writers.record_to_dict(step.record))
    return json.dumps(data, allow_nan=False)


def write(stream, steps: Sequence[Step], keys: Sequence[str], fmt: str) -> None:
    """Write steps as CSV (a header, then ``csv_row``) or JSON Lines (``jsonl_line``)."""
    if fmt == "jsonl":
        for step in steps:
            stream.write(jsonl_line(step) + "\n")
        return
    n_fingers = max((len(s.record.fingers) for s in steps), default=0)
    rows = writers.CsvRows(stream)  # the records' own CSV rows: a lone \r stays in its cell
    rows.writerow(header(keys, n_fingers))
    for step in steps:
        rows.writerow(csv_row(step, n_fingers))
