"""``softgrasp``: the command group, logging to stderr, the subcommands and the exit codes.

Errors are raised as ``errors.SoftgraspError`` (and its kinds) anywhere below; this module
alone turns them into an exit status and one line on stderr (docs/output.md, "Exit codes").
"""

from __future__ import annotations

import contextlib
import logging
import os
import signal
import sys
import traceback
import warnings

import click

from .. import __version__
from ..errors import SoftgraspError, WorkerLost
from ..output import writers
from .interrupts import Terminated, raised_as_interrupts
from .options import ConditionMet
from .render import render
from .score import score
from .summary import summary
from .simulate import simulate
from .sweep import sweep
from .validate import schema, validate


#: The exit status of each way a run can stop early, found along the exception's class
#: hierarchy (the first class of its MRO listed here wins). A run that ends normally exits 0;
#: click's own usage errors (a bad option or value) exit 2, as a whole input or output that
#: cannot be used. A signal exits 128 + its number, as shells report it.
EXIT_CODES = {
    ConditionMet: 1,  # --fail-on met, or validate found an invalid candidate; output all written
    SoftgraspError: 2,  # a whole input or output that cannot be used
    WorkerLost: 4,  # a worker process died; the records before its candidates are written
    Terminated: 128 + signal.SIGTERM,  # 143
    KeyboardInterrupt: 128 + signal.SIGINT,  # 130, Ctrl-C
    BrokenPipeError: 128 + signal.SIGPIPE,  # 141, the reader of stdout left (| head)
    Exception: 3,  # a fault of softgrasp: one line, the traceback with -v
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
        verbosity = ctx.params.get("verbose", 0) - ctx.params.get("quiet", 0)
        try:
            with raised_as_interrupts(), _numpy_warnings(verbosity):
                try:
                    return super().invoke(ctx)
                finally:
                    writers.discard_temporaries()
        except (click.ClickException, click.exceptions.Exit, click.exceptions.Abort):
            raise  # click's own: it prints them and exits (2 for bad usage)
        except BaseException as exc:
            code = exit_code(exc)
            if code is None:  # SystemExit, GeneratorExit: not ours to map
                raise
            if isinstance(exc, BrokenPipeError):
                _stdout_to_devnull()
            elif isinstance(exc, KeyboardInterrupt):
                pass  # the user, or the system, stopped it: the exit status says so
            elif code == EXIT_CODES[Exception]:
                if verbosity > 0:
                    click.echo("".join(traceback.format_exception(exc)).rstrip(), err=True)
                what = " ".join(f"{type(exc).__name__}: {exc}".split())
                hint = "" if verbosity > 0 else " (run with -v for the traceback)"
                click.echo(f"softgrasp: internal error: {what}{hint}", err=True)
            elif str(exc):
                click.echo(f"softgrasp: error: {exc}", err=True)
            ctx.exit(code)


def _stdout_to_devnull() -> None:
    """Point stdout at /dev/null, so that Python's last flush of it raises no second EPIPE."""
    try:
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
    except (OSError, ValueError):  # no descriptor (a test's captured stdout): nothing to flush
        pass


@contextlib.contextmanager
def _numpy_warnings(verbosity: int):
    """With ``-q``, silence the RuntimeWarnings of numerical code (overflow, 0/0) as well:
    a record says what went wrong with its candidate."""
    with warnings.catch_warnings():
        if verbosity < 0:
            warnings.simplefilter("ignore", RuntimeWarning)
        yield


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
    output that cannot be used (one line on stderr names it), 3 an internal error (-v for
    the traceback), 4 a worker process died (--resume continues a JSON Lines file), 130
    Ctrl-C, 143 SIGTERM.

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
cli.add_command(summary)
cli.add_command(render)
cli.add_command(sweep)
cli.add_command(simulate)
