"""``softgrasp summary``: a results file in, one line per object out."""

from __future__ import annotations

import click

from ..output.summary import FORMATS, read_results, render, summarise


@click.command()
@click.argument("results", type=click.Path(allow_dash=True))
@click.option("--format", "fmt", type=click.Choice(FORMATS), default=FORMATS[0], show_default=True,
              help="An aligned table, or csv / json for other programs.")
def summary(results, fmt) -> None:
    """Per object of RESULTS: counts by status, how many are stable, the best q.

    RESULTS is a file softgrasp score wrote: JSON Lines, JSON, CSV or Parquet, told by its
    content ('-' reads stdin). One line per object (a record's `object`; its `source`, or
    '-', when it has none): the candidates, their counts by status (ok, no_contact,
    collision, error), how many are stable, and the best q (N) with its id. Exit status: 0
    done, 2 a file that is not results, naming the file and the line (or record, or row).

    \b
    Examples:
      softgrasp summary scores.parquet
      softgrasp score a.yaml b.yaml --format jsonl | softgrasp summary -
      softgrasp summary run.jsonl --format json | jq '.[] | select(.error > 0) | .object'
    """
    click.echo(render(summarise(read_results(results)), fmt), nl=False)
