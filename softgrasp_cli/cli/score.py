"""``softgrasp score``: candidate files in, one record per candidate out."""

from __future__ import annotations

import logging
import sys

import click

from ..errors import OutputError
from ..output import writers
from ..pipeline import Comparisons, candidate_id, prepare, score_jobs
from ..output.records import Status
from . import options
from .options import ConditionMet

log = logging.getLogger(__name__)


@click.command()
@options.files
@click.option("-o", "--output", default="-", show_default=True, type=click.Path(allow_dash=True),
              help="Output file; the format follows its suffix (.csv, .json, .jsonl). '-' is stdout.")
@click.option("--format", "fmt", type=click.Choice(["csv", "json", "jsonl"]),
              help="Output format (default: from the suffix of -o, else csv).")
@options.overrides
@click.option("-w", "--workers", default=1, show_default=True, type=click.IntRange(min=1),
              help="Worker processes; the output is the same for any number.")
@click.option("--resume", is_flag=True,
              help="Continue an interrupted JSON Lines run (-o FILE.jsonl): score only ids not yet in it.")
@click.option("--overwrite", is_flag=True,
              help="Replace an existing output file (a pipe or a device is written into without it).")
@click.option("--fail-on", "fail_on", multiple=True, type=click.Choice(["unstable", "error"]),
              help="Exit 1 when a candidate is unstable (not ok, or q <= mg) or has status error (repeatable).")
@click.option("--progress/--no-progress", default=None,
              help="Progress bar on stderr (default: when stderr is a terminal).")
@click.option("-q", "--quiet", is_flag=True, help="No progress bar and no warnings on stderr.")
@click.option("--compare", multiple=True, type=click.Choice(["linearised", "ferrari-canny"]),
              help="Also report a classical measure: q_linearised (Q with polyhedral cones) or "
                   "epsilon (Ferrari-Canny) (repeatable).")
@click.option("--edges", default=8, show_default=True, type=click.IntRange(min=3),
              help="Friction-cone edges for --compare.")
@click.option("--soft-samples", default=20, show_default=True, type=click.IntRange(min=4),
              help="Samples of each soft contact's ellipsoid for --compare ferrari-canny.")
@click.option("--torque-length", type=click.FloatRange(min=0.0, min_open=True),
              help="Torque scale (m) of --compare ferrari-canny [default: the object's largest radius about its centre of mass].")
@click.pass_context
def score(ctx, files, output, fmt, overrides, workers, resume, overwrite, fail_on, progress,
          quiet, compare, edges, soft_samples, torque_length) -> None:
    """Score every candidate of FILES (YAML or JSON; '-' reads stdin).

    Records come in input order, one per candidate. Exit status: 0 done, 1 a --fail-on
    condition was met, 2 bad usage or a whole input or output that cannot be used.
    -o into a named pipe or a device (/dev/null, /dev/stdout) streams into it.

    \b
    Examples:
      softgrasp score configs/examples/bottle.yaml
      softgrasp score a.yaml b.yaml -o scores.jsonl --workers 2
      cat candidates.yaml | softgrasp score - --format json | jq '.[].q'
      softgrasp score bottle.yaml --set contact.press=force --set contact.stiffness=2e7
      softgrasp score batch.yaml -o run.jsonl --resume
      softgrasp score batch.yaml --fail-on unstable > /dev/null || echo "some grasp slips"
      softgrasp score batch.yaml --format jsonl | jq -r '.reason_code // empty' | sort | uniq -c
    """
    fmt = _format(output, fmt)
    target = writers.output_target(output)  # an unusable -o fails before any work
    if resume and (target.kind != "file" or fmt != "jsonl"):
        raise click.BadParameter("--resume continues a JSON Lines file: give -o FILE.jsonl", param_hint="--resume")
    if target.exists and not (resume or overwrite):  # pipes and devices replace nothing
        raise click.UsageError(f"{target.name} already exists. Use --overwrite to replace it, or --resume to continue it.")
    comparisons = Comparisons(linearised="linearised" in compare, ferrari_canny="ferrari-canny" in compare,
                              edges=edges, soft_samples=soft_samples, torque_length=torque_length)
    # every file, mesh and gripper is checked before any output: a bad one costs no half-file
    jobs, scenes = prepare(files, overrides, comparisons)
    if quiet:
        logging.getLogger("softgrasp_cli").setLevel(logging.ERROR)
    for j, job in enumerate(jobs):
        log.info("%s: %d candidates, %d invalid", job.source, len(job.candidates), len(job.errors))
        for warning in scenes[j].warnings:  # also in every record of the file
            log.warning("%s: %s", job.source, warning)
    total = sum(len(job.candidates) for job in jobs)
    done = _already_written(target, jobs) if resume and target.exists else 0
    n_fingers = max((_finger_count(job) for job in jobs), default=0)
    show = progress if progress is not None else sys.stderr.isatty()
    if quiet or ctx.find_root().params.get("quiet"):
        show = False

    failed = set()
    with writers.open_writer(output, fmt, n_fingers=n_fingers, append=resume) as writer:
        records = score_jobs(jobs, workers=workers, skip=done, scenes=scenes, compare=comparisons)
        with click.progressbar(length=total - done, label="scoring", file=sys.stderr,
                               hidden=not show) as bar:
            for record in records:
                writer.write(record)
                bar.update(1)
                if record.status is Status.ERROR:
                    failed.add("error")
                if not record.stable:
                    failed.add("unstable")
    log.info("wrote %d records to %s (%d already there)", total - done, writer.name, done)
    if failed & set(fail_on):
        raise ConditionMet()


def _already_written(target, jobs) -> int:
    """How many leading records a JSON Lines file already holds for these jobs."""
    try:
        written = writers.read_jsonl_id_list(target.path)
    except ValueError as exc:
        raise OutputError(f"cannot --resume: {exc}") from exc
    expected = [candidate_id(c) for job in jobs for c in job.candidates]
    if written != expected[: len(written)]:
        raise OutputError(f"cannot --resume: {target.name} does not hold the first records of these files, in order")
    return len(written)


def _format(output, fmt):
    try:
        return writers.format_from_path(output, fmt)
    except ValueError as exc:
        raise click.BadParameter(str(exc), param_hint="-o/--format") from exc


def _finger_count(job) -> int:
    counts = [len(c.contacts) for c in job.valid if c.contacts is not None]
    if job.gripper.mapping is not None:
        counts.append(len(job.gripper.mapping.get("fingers", ())))
    return max(counts, default=0)
