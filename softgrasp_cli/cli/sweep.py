"""``softgrasp sweep``: one candidate scored for each value of a ``--set`` key."""

from __future__ import annotations

import os

import click

from .. import sweep as sweeps
from ..errors import SoftgraspError
from ..output import writers
from ..pipeline import Comparisons
from . import options

#: What ``--plot`` says when matplotlib is not installed.
NO_MATPLOTLIB = "--plot needs matplotlib: pip install 'softgrasp-cli[pictures]'"


@click.command()
@click.argument("file", type=click.Path(allow_dash=True))
@click.option("--id", "candidate", required=True, metavar="ID", help="The candidate to sweep.")
@click.option("--vary", "varies", multiple=True, required=True, metavar="KEY=V1,V2,...",
              help="A --set key and its values, one step each (YAML; commas inside [...] belong to a "
                   "value). Several --vary of one length vary together (repeatable).")
@options.overrides
@click.option("-o", "--output", default="-", show_default=True, type=click.Path(allow_dash=True),
              help="Output file ('-' is stdout).")
@click.option("--format", "fmt", type=click.Choice(["csv", "jsonl"]),
              help="Output format (default: from the suffix of -o, else csv).")
@click.option("--overwrite", is_flag=True, help="Replace an existing output file.")
@click.option("--plot", type=click.Path(dir_okay=False), metavar="PNG",
              help="Also draw q with the m g line, e_n and the contact area per finger against the first key.")
def sweep(file, candidate, varies, overrides, output, fmt, overwrite, plot) -> None:
    """Score candidate ID of FILE once for each value of --vary: a record per step, the
    varied values as its leading columns (named by the key).

    Each step's record is the one `softgrasp score FILE --set KEY=VALUE` writes for ID.
    Exit status: 0 done, 2 bad usage, a key or value the file refuses, --vary lengths that
    differ, or no candidate ID (one line on stderr names it).

    \b
    Examples:
      softgrasp sweep configs/examples/bottle.yaml --id mid-y --vary contact.mu=0.2,0.4,0.8
      softgrasp sweep bottle.yaml --id mid-y --vary contact.h_max=0.001,0.003,0.005 \\
          --vary contact.f_max=3,9,15 --plot table3.png
      softgrasp sweep bar.yaml --id d000mm -o steps.jsonl \\
          --vary 'candidates[0].contacts[0].point=[0,0.05,0],[0.05,0.05,0]' \\
          --vary 'candidates[0].contacts[1].point=[0,-0.05,0],[0.05,-0.05,0]'
    """
    fmt = fmt or _format(output)
    if output != "-" and not overwrite and os.path.isfile(output):
        raise click.UsageError(f"{output} already exists. Use --overwrite to replace it.")
    plotter = _plotter() if plot else None  # no matplotlib: exit 2 before any work
    parsed = [sweeps.Vary.parse(item) for item in varies]
    steps = list(sweeps.sweep(file, candidate, parsed, overrides, Comparisons()))
    # a new or regular file is replaced whole; a pipe or a device is written into
    atomic = output != "-" and (os.path.isfile(output) or not os.path.exists(output))
    with click.open_file(output, "w", atomic=atomic) as stream:
        sweeps.write(stream, steps, [v.key for v in parsed], fmt)
    if plotter is not None:
        x, label, ticks = sweeps.axis(parsed[0])
        plotter.plot_sweep(plot, x, label, [s.record for s in steps], ticks=ticks,
                           title=f"{click.format_filename(file)}: {candidate}")


def _format(output) -> str:
    """csv or jsonl, from the suffix of ``-o``."""
    try:
        fmt = writers.format_from_path(output)
    except ValueError:
        fmt = None
    if fmt not in ("csv", "jsonl"):
        raise click.BadParameter(f"a sweep writes csv or jsonl: name the file .csv or .jsonl, or give "
                                 f"--format csv|jsonl (got {output!r})", param_hint="-o")
    return fmt


def _plotter():
    try:
        from ..render import plots
    except ImportError:
        raise SoftgraspError(NO_MATPLOTLIB) from None
    return plots
