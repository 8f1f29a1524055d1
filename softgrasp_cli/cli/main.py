"""``softgrasp``: the command group, logging to stderr, and the subcommands."""

from __future__ import annotations

import logging

import click

from .. import __version__
from .score import score
from .validate import schema, validate


@click.group()
@click.version_option(__version__, prog_name="softgrasp")
@click.option("-v", "--verbose", count=True, help="More log output on stderr (repeatable).")
@click.option("-q", "--quiet", count=True, help="Less log output on stderr (repeatable).")
def cli(verbose: int, quiet: int) -> None:
    """Score soft-finger grasps under gravity of unknown direction.

    \b
    Examples:
      softgrasp score candidates.yaml > scores.csv
      softgrasp score a.yaml b.yaml -o scores.jsonl
      cat candidates.yaml | softgrasp score - --set contact.mu=0.5
    """
    logging.basicConfig(level=max(logging.DEBUG, logging.WARNING - 10 * (verbose - quiet)),
                        format="softgrasp: %(levelname)s: %(message)s")


cli.add_command(score)
cli.add_command(validate)
cli.add_command(schema)
