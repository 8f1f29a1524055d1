"""``softgrasp simulate``: score candidates, then hold each ``ok`` one in MuJoCo."""

from __future__ import annotations

import itertools
import math

import click

from .. import simulate as simulation
from ..output import writers
from . import options


def _factors(ctx, param, value) -> tuple:
    try:
        factors = tuple(float(v) for v in value.split(","))
    except ValueError:
        raise click.BadParameter(f"expected numbers separated by commas, got {value!r}") from None
    if not factors or not all(math.isfinite(f) and f > 0 for f in factors):
        raise click.BadParameter(f"every factor must be a finite number > 0, got {value!r}")
    return factors


def _gravity(ctx, param, value):
    """``worst``, or three numbers (``simulate`` normalises them and refuses a zero)."""
    if value is None or value == "worst":
        return value
    try:
        vector = tuple(float(v) for v in value.split(","))
    except ValueError:
        vector = ()
    if len(vector) != 3:
        raise click.BadParameter(f"expected 'worst' or a direction X,Y,Z, got {value!r}")
    return vector


@click.command()
@options.files
@click.option("--id", "ids", multiple=True, metavar="ID", help="Only this candidate (repeatable).")
@click.option("--factors", default="0.9,1.1", show_default=True, callback=_factors, metavar="F1,F2,...",
              help="Multiples of the predicted limit to hang on the object, one run each.")
@click.option("--gravity", callback=_gravity, metavar="worst|X,Y,Z",
              help="The direction gravity pulls (object frame; normalised) or 'worst' [default: the "
                   "candidate's gravity_direction, else the record's worst direction].")
@click.option("--drive", type=click.Choice(["auto", "independent", "coupled"]), default="auto", show_default=True,
              help="Pads on a servo each (independent) or one mechanism (coupled); auto: coupled for a "
                   "gripper pose or gws l1, else independent.")
@options.overrides
@options.mesh_root
@click.option("-o", "--output", default="-", show_default=True, type=click.Path(allow_dash=True),
              help=f"Output file; the format follows its suffix ({', '.join(writers.SUFFIXES)}). '-' is stdout.")
@click.option("--format", "fmt", type=click.Choice(list(writers.FORMATS)),
              help="Output format (default: from the suffix of -o, else csv).")
@click.option("--overwrite", is_flag=True, help="Replace an existing output file.")
@click.option("--summary", "show_summary", is_flag=True,
              help="Also print on stderr how often the simulation agreed with the prediction.")
@click.pass_context
def simulate(ctx, files, ids, factors, gravity, drive, overrides, mesh_root, output, fmt, overwrite,
             show_summary) -> None:
    """Score every candidate of FILES, then hold each ok one in the MuJoCo physics engine
    with gravity at each factor of its predicted limit: a record per candidate and factor
    says whether it held (docs/simulate.md).

    Needs MuJoCo (pip install 'softgrasp-cli[sim]'). Exit status: 0 done, 2 bad usage, no
    MuJoCo, an --id in no file or a whole input or output that cannot be used.

    \b
    Examples:
      softgrasp simulate configs/examples/bar_fig10.yaml --id d000mm
      softgrasp simulate bottle.yaml --factors 0.5,0.9,1.1 --gravity 0,0,-1 -o checks.jsonl
      softgrasp simulate batch.yaml --summary -o /dev/null
    """
    check = simulation.load()  # no MuJoCo: exit 2 before any work
    try:
        fmt = writers.format_from_path(output, fmt)
    except ValueError as exc:
        raise click.BadParameter(str(exc), param_hint="-o/--format") from exc
    target = writers.output_target(output)
    ctx.with_resource(writers.lock_output(target))
    if target.exists and not overwrite:
        raise click.UsageError(f"{target.name} already exists. Use --overwrite to replace it.")
    records = check.simulate(files, ids, factors, gravity, overrides, drive=drive, mesh_root=mesh_root)
    first = next(records, None)  # every file read and checked before the output is opened
    done = []
    with writers.open_writer(output, fmt, n_fingers=0, layout=check.LAYOUT) as writer:
        for record in itertools.chain([first] if first is not None else [], records):
            writer.write(record)
            done.append(record)
    if show_summary:
        click.echo(check.agreement(done).text(), err=True)
