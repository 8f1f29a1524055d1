"""Options and outcomes shared by several commands, defined once."""

from __future__ import annotations

import math

import click

overrides = click.option(
    "--set", "overrides", multiple=True, metavar="KEY=VALUE",
    help="Override a field of every file, e.g. --set contact.mu=0.5 (repeatable).",
)

files = click.argument("files", nargs=-1, required=True, type=click.Path(allow_dash=True))

mesh_root = click.option(
    "--mesh-root", type=click.Path(file_okay=False), metavar="DIR",
    help="The data set root an ACRONYM file's object/file starts from (default: the folder "
         "above its grasps/), for files moved away from their meshes.",
)


class ConditionMet(Exception):
    """A command's failure condition was met (``score --fail-on``, ``validate`` finding an
    invalid candidate): not an error, the output is all written; the command group exits
    with its code (``main.EXIT_CODES``)."""


class PositiveLength(click.ParamType):
    """A length in metres, finite and > 0 (``nan`` and ``inf`` are usage errors: no record
    could use them)."""

    name = "length"

    def convert(self, value, param, ctx):
        try:
            length = float(value)
        except (TypeError, ValueError):
            self.fail(f"{value!r} is not a number", param, ctx)
        if not (math.isfinite(length) and length > 0.0):
            self.fail(f"{value!r} is not a finite length > 0 (m)", param, ctx)
        return length
