"""``softgrasp``: the command group, logging to stderr, the subcommands and the exit codes.

Errors are raised as ``errors.SoftgraspError`` (and its kinds) anywhere below; this module
alone turns them into an exit status and one line on stderr (docs/output.md, "Exit codes").
"""

from __future__ import annotations

import logging
import sys

import click

from .. import __version__
from ..errors import SoftgraspError
from .options import ConditionMet
from .score import score
from .validate import schema, validate

#: The exit status of each way a run can stop early, found along the exception's class
#: hierarchy (the first class of its MRO listed here wins), so a new kind (Ctrl-C, an
#: unexpected exception) is one more entry. A run that ends normally exits 0; click's own
#: usage errors (a bad option or value) exit 2, as a whole input or output that cannot be used.
EXIT_CODES = {
    ConditionMet: 1,  # --fail-on met, or validate found an invalid candidate; output all written
    SoftgraspError: 2,  # a whole input or output that cannot be used
}

#: Log lines of softgrasp go to the stderr of the current run.
_LOG_HANDLER = logging.StreamHandler()
_LOG_HANDLER.setFormatter(logging.Formatter("softgrasp: %(levelname)s: %(message)s"))


def exit_code(exc: BaseException) -> int | None:
    """The exit status of an exception (``EXIT_CODES``), or None when it has none."""
    for kind in type(exc).__mro__:
        if kind in EXIT_CODES:
            return EXIT_CODES[kind]
    return None


class _Group(click.Group):
    """A click group that maps exceptions to exit codes (``EXIT_CODES``), one line on stderr."""

    def invoke(self, ctx):
        try:
            return super().invoke(ctx)
        except (click.ClickException, click.exceptions.Exit, click.exceptions.Abort):
            raise  # click's own: it prints them and exits (2 for bad usage)
        except tuple(EXIT_CODES) as exc:
            if str(exc):
                click.echo(f"softgrasp: error: {exc}", err=True)
            ctx.exit(exit_code(exc))


def configure_logging(verbosity: int) -> None:
    """Log softgrasp's records to stderr from WARNING down (``-v``) or up (``-q``)."""
    logger = logging.getLogger("softgrasp_cli")
    logger.setLevel(max(logging.DEBUG, logging.WARNING - 10 * verbosity))
    _LOG_HANDLER.setStream(sys.stderr)
    if _LOG_HANDLER not in logger.handlers:
        logger.addHandler(_LOG_HANDLER)
    logger.propagate = False  # the CLI owns stderr: no second copy from a root handler


@click.group(cls=_Group)
@click.version_option(__version__, prog_name="softgrasp")
@click.option("-v", "--verbose", count=True, help="More log output on stderr (repeatable).")
@click.option("-q", "--quiet", count=True, help="Less log output on stderr (repeatable).")
def cli(verbose: int, quiet: int) -> None:
    """Score soft-finger grasps under gravity of unknown direction.

    Exit status: 0 done, 1 a --fail-on condition was met, 2 bad usage or a whole input or
    output that cannot be used (one line on stderr names it).

    \b
    Examples:
      softgrasp score candidates.yaml > scores.csv
      softgrasp score a.yaml b.yaml -o scores.jsonl
      cat candidates.yaml | softgrasp score - --set contact.mu=0.5
    """
    configure_logging(verbose - quiet)


cli.add_command(score)
cli.add_command(validate)
cli.add_command(schema)
