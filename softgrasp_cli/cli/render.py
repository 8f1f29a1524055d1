"""``softgrasp render``: pictures (PNG) or scenes (glTF binary, PLY) of candidates' contacts."""

from __future__ import annotations

import logging
import re
from pathlib import Path

import click

from ..errors import OutputError, SoftgraspError
from ..input import InputError
from ..output import writers
from ..pipeline import prepare
from . import options

log = logging.getLogger(__name__)

#: What ``-o`` may end in, and the format each suffix means.
KINDS = {".png": "png", ".glb": "glb", ".ply": "ply"}

#: How to get what PNG pictures need.
PICTURES_EXTRA = "pip install 'softgrasp-cli[pictures]'"


class MissingMatplotlib(SoftgraspError):
    """PNG pictures asked for without matplotlib installed."""


@click.command()
@options.files
@click.option("--id", "ids", multiple=True, metavar="ID", help="The candidate to draw (repeatable).")
@click.option("--all", "everything", is_flag=True, help="Draw every candidate.")
@click.option("-o", "--output", required=True, type=click.Path(),
              help="grasp.png (a picture), grasp.glb or grasp.ply (a scene); DIR/ for one file per candidate.")
@click.option("--format", "fmt", type=click.Choice(sorted(set(KINDS.values()))),
              help="What to write into DIR/ [default: png], or instead of the suffix of -o.")
@options.overrides
@options.mesh_root
def render(files, ids, everything, output, fmt, overrides, mesh_root) -> None:
    """Draw the contact of candidates of FILES: the object with its cluster (yellow) and
    contact area (red), each pad, the centres of pressure, the worst gravity direction;
    the view from each finger; each pad's pressure map (docs/output.md, "Pictures").

    \b
    Examples:
      softgrasp render configs/examples/bottle.yaml --id mid-y -o grasp.png
      softgrasp render configs/examples/bottle.yaml --id mid-y -o grasp.glb
      softgrasp render configs/examples/bottle.yaml --all -o pictures/
    """
    if everything == bool(ids):
        raise click.UsageError("name the candidates with --id, or give --all")
    folder = output.endswith(("/", "\\")) or Path(output).is_dir()
    if folder:
        kind = fmt or "png"
    else:
        kind = fmt or KINDS.get(Path(output).suffix.lower())
        if kind is None:
            raise click.BadParameter(f"{output}: the name ends in none of {', '.join(KINDS)} (or give DIR/)",
                                     param_hint="-o")
        if everything or len(ids) > 1:
            raise click.BadParameter("several candidates need a folder: -o DIR/", param_hint="-o")
    draw = _drawer(kind)  # no matplotlib: exit 2 before any work
    from ..render.contact import find, grasp_contact

    jobs, scenes = prepare(files, overrides, mesh_root=mesh_root)
    found = find(jobs, scenes, None if everything else ids)
    missing = [i for i in ids if i not in found]
    if missing:
        raise click.BadParameter(f"no candidate with id {', '.join(map(repr, missing))} in {', '.join(files)}",
                                 param_hint="--id")
    if folder:
        Path(output).mkdir(exist_ok=True)
    names = _file_names(found, kind)
    for cid, (scene, candidate) in found.items():
        if isinstance(candidate, InputError):
            raise candidate
        path = Path(output) / names[cid] if folder else Path(output)
        contact = grasp_contact(scene, candidate)
        _write(path, lambda f: draw(contact, f), binary=True)
        log.info("%s: %s (%s)", cid, path, contact.record.status.value)


def _drawer(kind: str):
    """The function that writes one candidate as ``kind`` into a binary file."""
    if kind == "png":
        try:
            from ..render import picture
        except ImportError as exc:
            raise MissingMatplotlib(f"PNG pictures need matplotlib ({exc}): {PICTURES_EXTRA}") from None
        return lambda contact, f: picture.draw(contact, f)
    from ..render import scene

    return lambda contact, f: f.write(scene.export(contact, None, kind))


def _file_names(found: dict, kind: str) -> dict:
    """A file name per candidate id: the id with what no file name holds replaced by ``_``,
    distinct."""
    names, used = {}, set()
    for cid in found:
        stem = re.sub(r"[^A-Za-z0-9._-]", "_", cid).lstrip(".") or "candidate"
        name, n = f"{stem}.{kind}", 1
        while name in used:
            n += 1
            name = f"{stem}-{n}.{kind}"
        used.add(name)
        names[cid] = name
    return names


def _write(path: Path, fill, binary: bool) -> None:
    """Write a whole file under a temporary name, renamed into place when complete."""
    target = writers.output_target(path)
    if target.kind != "file":
        raise OutputError(f"{path}: render writes regular files")
    atomic = writers.AtomicFile(target.real, target.name, binary=binary)
    try:
        fill(atomic.file)
    except BaseException:
        atomic.discard()
        raise
    atomic.commit()
