"""``softgrasp validate`` and ``softgrasp schema``: check input without scoring."""

from __future__ import annotations

import json

import click

from ..input.config import InputError, candidate_schema, load_job
from ..pipeline import MeshCache, scene_for
from . import options


@click.command()
@options.files
@options.overrides
@click.option("--no-mesh", is_flag=True, help="Do not load the meshes and grippers, only the files.")
@click.pass_context
def validate(ctx, files, overrides, no_mesh) -> None:
    """Check candidate files without scoring them.

    Prints one line per file and one per bad candidate. Exit status: 0 all valid, 1 some
    candidates are invalid, 2 a whole file is (unreadable, bad YAML, bad mesh or gripper).

    \b
    Examples:
      softgrasp validate configs/examples/bottle.yaml
      softgrasp validate --no-mesh planner_out/*.yaml
    """
    cache = MeshCache()
    bad_candidates = False
    for f in files:
        try:
            job = load_job(f, overrides)
            if not no_mesh:
                scene_for(job, cache)
        except InputError as exc:
            raise click.UsageError(str(exc)) from exc
        errors = job.errors
        click.echo(f"{job.source}: {len(job.candidates)} candidates, {len(errors)} invalid")
        for error in errors:
            click.echo(f"  {error}")
        bad_candidates |= bool(errors)
    if bad_candidates:
        ctx.exit(1)


@click.command()
def schema() -> None:
    """Print the JSON Schema of candidate files.

    \b
    Example:
      softgrasp schema > candidates.schema.json
    """
    click.echo(json.dumps(candidate_schema(), indent=2))
