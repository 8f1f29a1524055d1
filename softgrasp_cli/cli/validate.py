"""``softgrasp validate`` and ``softgrasp schema``: check input without scoring."""

from __future__ import annotations

import json

import click

from ..input import candidate_schema, gripper_schema
from ..pipeline import prepare
from . import options
from .options import ConditionMet


@click.command()
@options.files
@options.overrides
@click.option("--no-mesh", is_flag=True,
              help="Do not load the meshes and grippers' link meshes, only read the files.")
def validate(files, overrides, no_mesh) -> None:
    """Check candidate files without scoring them.

    Runs everything score runs before it presses the first pad, so a candidate it passes
    is one score scores. Prints one line per file and one per bad candidate. Exit status:
    0 all valid, 1 some candidates are invalid, 2 a whole file is (unreadable, bad YAML,
    bad mesh or gripper).

    \b
    Examples:
      softgrasp validate configs/examples/bottle.yaml
      softgrasp validate --no-mesh planner_out/*.yaml
    """
    jobs, _ = prepare(files, overrides, meshes=not no_mesh)
    bad_candidates = False
    for job in jobs:
        errors = job.errors
        click.echo(f"{job.source}: {len(job.candidates)} candidates, {len(errors)} invalid")
        for error in errors:
            click.echo(f"  {error}")
        bad_candidates |= bool(errors)
    if bad_candidates:
        raise ConditionMet()


@click.command()
@click.option("--gripper", is_flag=True, help="The schema of gripper files instead.")
def schema(gripper) -> None:
    """Print the JSON Schema of candidate files (or of gripper files).

    \b
    Examples:
      softgrasp schema > candidates.schema.json
      softgrasp schema --gripper > gripper.schema.json
    """
    click.echo(json.dumps(gripper_schema() if gripper else candidate_schema(), indent=2))
