"""``softgrasp validate`` and ``softgrasp schema``: check input without scoring."""

from __future__ import annotations

import json
import tempfile

import click

from ..errors import InputError
from ..input import candidate_schema, gripper_schema
from ..pipeline import prepare
from . import options
from .options import ConditionMet


@click.command()
@options.files
@options.overrides
@options.mesh_root
@click.option("--no-mesh", is_flag=True,
              help="Do not load the meshes and grippers' link meshes, only read the files.")
def validate(files, overrides, mesh_root, no_mesh) -> None:
    """Check candidate files without scoring them.

    Runs everything score runs before it presses the first pad, so a candidate it passes
    is one score scores. Prints one line per file and one per bad candidate. Exit status:
    0 all valid, 1 some candidates are invalid, 2 a whole file is (unreadable, bad YAML,
    bad mesh or gripper).

    \b
    Examples:
      softgrasp validate configs/examples/bottle.yaml
      softgrasp validate --no-mesh planner_out/*.yaml
      softgrasp validate 'acronym/grasps/*.h5' --mesh-root acronym
    """
    jobs, _ = prepare(files, overrides, meshes=not no_mesh, mesh_root=mesh_root)
    bad_candidates = False
    for job in jobs:
        # one pass over the candidates, none kept (an array file's million rows stream by);
        # the lines of bad ones wait on disk beyond a MiB, to follow the file's count
        with tempfile.SpooledTemporaryFile(max_size=2**20, mode="w+", encoding="utf-8") as lines:
            invalid = 0
            for candidate in job.candidates:
                if isinstance(candidate, InputError):
                    invalid += 1
                    lines.write(f"  {candidate}\n")
            click.echo(f"{job.source}: {len(job.candidates)} candidates, {invalid} invalid")
            lines.seek(0)
            for line in lines:
                click.echo(line, nl=False)
        bad_candidates |= bool(invalid)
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
