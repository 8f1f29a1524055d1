"""Options shared by several commands, defined once."""

from __future__ import annotations

import click

overrides = click.option(
    "--set", "overrides", multiple=True, metavar="KEY=VALUE",
    help="Override a field of every file, e.g. --set contact.mu=0.5 (repeatable).",
)

files = click.argument("files", nargs=-1, required=True, type=click.Path(allow_dash=True))
