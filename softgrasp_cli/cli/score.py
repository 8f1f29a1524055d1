"""``softgrasp score``: candidate files in, one record per candidate out."""

from __future__ import annotations

import contextlib
import dataclasses
import logging
import os
import sys
import time
import warnings

import click

from .. import __version__
from .. import cluster as cluster_package
from ..errors import OutputError, WorkerLost
from ..digests import input_sha256
from ..output import partition, patches, writers
from ..output.records import Status
from ..pipeline import Comparisons, prepare, score_jobs
from . import interrupts, options
from .options import ConditionMet

log = logging.getLogger(__name__)


@click.command()
@options.files
@click.option("-o", "--output", default="-", show_default=True, type=click.Path(allow_dash=True),
              help=f"Output file; the format follows its suffix ({', '.join(writers.SUFFIXES)}). '-' is stdout. "
                   f"DIR/ writes a file per object and an index.")
@click.option("--format", "fmt", type=click.Choice(list(writers.FORMATS)),
              help="Output format (default: from the suffix of -o, else csv; parquet to a pipe or '-' needs it).")
@options.overrides
@options.mesh_root
@click.option("-w", "--workers", default=1, show_default=True, type=click.IntRange(min=1),
              help="Worker processes; the output is the same for any number.")
@click.option("--cluster", metavar="ADDRESS",
              help="Score on a Dask cluster: a scheduler's address (tcp://host:8786) or local[:N] "
                   "(N worker processes here, default the cores); the output is the same. Not with --workers.")
@click.option("--resume", is_flag=True,
              help="Continue an interrupted JSON Lines run (-o FILE.jsonl) with the same settings: score only ids not yet in it. "
                   "With -o DIR/: skip the finished objects.")
@click.option("--patches", "patches_path", type=click.Path(dir_okay=False), metavar="FILE.jsonl",
              help="Also write each finger's contact faces (ids, areas, pressures), a JSON line per candidate.")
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
@click.option("--edges", default=8, show_default=True, type=click.IntRange(min=3, max=64),
              help="Friction-cone edges for --compare.")
@click.option("--soft-samples", default=20, show_default=True, type=click.IntRange(min=4, max=200),
              help="Samples of each soft contact's ellipsoid for --compare ferrari-canny.")
@click.option("--torque-length", type=options.PositiveLength(),
              help="Torque scale (m) of --compare ferrari-canny [default: the object's largest radius about its centre of mass].")
@click.pass_context
def score(ctx, files, output, fmt, overrides, mesh_root, workers, cluster, resume, patches_path, overwrite, fail_on,
          progress, quiet, compare, edges, soft_samples, torque_length) -> None:
    """Score every candidate of FILES (YAML or JSON candidate files, ACRONYM .h5 files,
    quoted glob patterns, manifests; '-' reads stdin).

    Records come in input order, one per candidate. Exit status: 0 done, 1 a --fail-on
    condition was met, 2 bad usage or a whole input or output that cannot be used,
    3 an internal error, 4 a worker process died, 130 Ctrl-C, 143 SIGTERM. -o into a
    named pipe or a device (/dev/null, /dev/stdout) streams into it.

    \b
    Examples:
      softgrasp score configs/examples/bottle.yaml
      softgrasp score a.yaml b.yaml -o scores.jsonl --workers 2
      softgrasp score 'acronym/grasps/*.h5' --mesh-root acronym -o scores.csv
      softgrasp score objects.yaml -o scores.jsonl     # a manifest: {manifest: [...]}
      cat candidates.yaml | softgrasp score - --format json | jq '.[].q'
      softgrasp score bottle.yaml --set contact.press=force --set contact.stiffness=2e7
      softgrasp score batch.yaml -o run.jsonl --resume
      softgrasp score batch.yaml --fail-on unstable > /dev/null || echo "some grasp slips"
      softgrasp score batch.yaml --format jsonl | jq -r '.reason_code // empty' | sort | uniq -c
    """
    directory = partition.is_directory(output)  # -o DIR/: a file per object
    fmt = (fmt or partition.DEFAULT_FORMAT) if directory else _format(output, fmt)
    if cluster is not None and ctx.get_parameter_source("workers") is not click.core.ParameterSource.DEFAULT:
        raise click.UsageError("--cluster and --workers exclude each other: a cluster's workers are its own")
    engine = cluster_package.load() if cluster is not None else None  # no Dask: exit 2 before any work
    target = _target(output, directory)  # an unusable -o fails before any work
    if resume and not directory and (target.kind != "file" or fmt != "jsonl"):
        raise click.BadParameter("--resume continues a JSON Lines file or a folder: give -o FILE.jsonl or -o DIR/",
                                 param_hint="--resume")
    if patches_path is not None and resume:
        raise click.BadParameter("--patches is written whole: not with --resume", param_hint="--patches")
    # one run per output file, from before its first byte is read until the run ends
    ctx.with_resource(writers.lock_output(target))
    target = _target(output, directory)  # as it is now that no other run writes it
    if target.exists and not (resume or overwrite):  # pipes and devices replace nothing
        raise click.UsageError(f"{target.name} already exists. Use --overwrite to replace it, or --resume to continue it.")
    comparisons = Comparisons(linearised="linearised" in compare, ferrari_canny="ferrari-canny" in compare,
                              edges=edges, soft_samples=soft_samples, torque_length=torque_length)
    # every file, mesh and gripper is checked before any output: a bad one costs no half-file
    jobs, scenes = prepare(files, overrides, comparisons, mesh_root=mesh_root)
    if quiet:
        logging.getLogger("softgrasp_cli").setLevel(logging.ERROR)
        warnings.simplefilter("ignore", RuntimeWarning)  # the command group restores the filters
    for j, job in enumerate(jobs):
        if job.lazy:  # an array file's rows are checked as they are scored, not twice
            log.info("%s: %d candidates", job.source, len(job.candidates))
        else:
            log.info("%s: %d candidates, %d invalid", job.source, len(job.candidates), len(job.errors))
        for warning in scenes[j].warnings:  # also in every record of the file
            log.warning("%s: %s", job.source, warning)
    total = sum(len(job.candidates) for job in jobs)
    settings = _settings(jobs, overrides, comparisons)
    done, failed = _already_written(target, jobs, settings) if resume and target.exists and not directory else (0, set())
    if target.kind == "file" and fmt == "jsonl" and not directory:  # what a later --resume must match
        writers.write_settings(target, settings)
    n_fingers = max((_finger_count(job) for job in jobs), default=0)
    labels = tuple(dict.fromkeys(name for job in jobs for name in job.label_names))
    if directory:  # finished objects are skipped whole: only the others' jobs are scored
        part = partition.Partition(target, jobs, fmt, lambda group: _object_settings(settings, group),
                                   n_fingers=n_fingers, labels=labels)
        if overwrite:
            part.clear()
        elif resume:
            failed = part.resume(_differences, fail_on=bool(fail_on))
        else:
            part.refuse_existing()
        jobs, scenes = part.todo(scenes)
        total = sum(len(job.candidates) for job in jobs)
        log.info("%s: %d objects finished already, %d to score", part.name(), len(part.finished),
                 len(part.files) - len(part.finished))
    silent = bool(quiet or ctx.find_root().params.get("quiet"))
    show = not silent and (progress if progress is not None else sys.stderr.isatty())

    if engine is not None:  # connected before the output is opened: a bad address costs no file
        client = ctx.with_resource(engine.connect(cluster))
        stream = engine.records(jobs, client, skip=done, compare=comparisons, overrides=overrides,
                                mesh_root=mesh_root, digests={i["path"]: i["sha256"] for i in settings["inputs"]})
    else:
        stream = score_jobs(jobs, workers=workers, skip=done, scenes=scenes, compare=comparisons)
    # a cluster job's log file shows its progress; a terminal has the bar
    ticker = _Ticker(total - done) if engine is not None and not show and not silent else None
    try:
        with (part.writer() if directory else
              writers.open_writer(output, fmt, n_fingers=n_fingers, append=resume, labels=labels)) as writer:
            # closed on the way out of the block, so that no worker outlives an interrupt
            with contextlib.closing(stream) as records, patches.open_patches(
                    patches_path, patches.contacts(jobs, scenes, done) if patches_path else None) as patch_out, \
                 click.progressbar(length=total - done, label="scoring", file=sys.stderr,
                                   hidden=not show) as bar:
                for record in records:
                    interrupts.check()
                    writer.write(record)
                    patch_out.write(record)
                    bar.update(1)
                    if ticker is not None:
                        ticker.update(1)
                    if record.status is Status.ERROR:
                        failed.add("error")
                    if not record.stable:
                        failed.add("unstable")
                interrupts.check()  # a signal dropped while the last records were scored
    except WorkerLost as exc:
        raise WorkerLost(exc.lost, exc.remaining, _after_lost_worker(target, fmt, directory)) from None
    log.info("wrote %d records to %s (%d already there)", total - done, writer.name, done)
    if failed & set(fail_on):
        raise ConditionMet()


#: Seconds between the progress lines of a cluster run whose stderr is not a terminal.
PROGRESS_INTERVAL = 10.0


class _Ticker:
    """``scored N of M candidates (X/s)`` on the log every ``PROGRESS_INTERVAL`` seconds."""

    def __init__(self, total: int, clock=time.monotonic):
        self.total, self.clock, self.done = total, clock, 0
        self.start = self.last = clock()

    def update(self, n: int) -> None:
        self.done += n
        now = self.clock()
        if now - self.last >= PROGRESS_INTERVAL or self.done == self.total:
            self.last = now
            rate = self.done / max(now - self.start, 1e-9)
            click.echo(f"softgrasp: scored {self.done} of {self.total} candidates ({rate:.1f}/s)", err=True)


def _after_lost_worker(target, fmt, directory=False) -> str:
    """What a run stopped by a dead worker leaves, and how to go on."""
    if directory:
        return (f"every object finished before them is in {target.path.parent} ({partition.INDEX}): "
                f"--resume scores the rest")
    if target.kind != "file":
        return "every record before them was written"
    if fmt == "jsonl":
        return f"every record before them is in {target.name}: --resume scores the rest"
    return f"{target.name} is left as it was (-o FILE.jsonl can be resumed)"


def _already_written(target, jobs, settings: dict) -> tuple[int, set]:
    """How many leading records a JSON Lines file already holds for these jobs, and the
    ``--fail-on`` conditions they meet; the file's settings must be ``settings``."""
    _check_settings(target, settings)
    # record by record beside the candidates' ids: neither side is held in memory
    expected = ((job.object.name, cid) for job in jobs for cid in job.ids())
    done, failed = 0, set()
    try:
        for obj in writers.read_jsonl_records(target.path):
            name, cid = next(expected, (None, None))
            # a record of a softgrasp before records named their object has only its id
            if cid != str(obj["id"]) or obj.get("object", name) != name:
                raise OutputError(f"cannot --resume: {target.name} does not hold the first records of these "
                                  f"files, in order")
            done += 1
            if obj.get("status") == Status.ERROR.value:
                failed.add("error")
            if obj.get("stable") is not True:  # as ``not record.stable`` of a new record
                failed.add("unstable")
    except ValueError as exc:
        raise OutputError(f"cannot --resume: {exc}") from exc
    return done, failed


def _settings(jobs, overrides, comparisons) -> dict:
    """What the records of a run depend on besides the candidates' ids: softgrasp's version,
    the ``--set`` overrides, the ``--compare`` options and the content of every input file
    (candidate files, meshes, gripper files; standard input has no content to hash)."""
    inputs, seen = {}, set()
    for job in jobs:
        for path in _inputs(job):
            # an ACRONYM file is its own array file: each file's content is hashed once
            if path is not None and os.path.abspath(str(path)) not in seen:
                seen.add(os.path.abspath(str(path)))
                inputs[str(path)] = input_sha256(path)
    return {"softgrasp": __version__, "overrides": list(overrides),
            "compare": dataclasses.asdict(comparisons),
            "inputs": [{"path": p, "sha256": h} for p, h in inputs.items()]}


def _inputs(job) -> tuple:
    """The files a job's records depend on (None where there is none)."""
    return (job.source, *job.files, job.object.mesh, job.gripper.path)



def _check_settings(target, settings: dict) -> None:
    """Refuse to continue a file written with other settings, naming what differs."""
    before = writers.read_settings(target)
    if before is None:  # written by hand, or by a softgrasp that kept no settings
        log.warning("%s: no settings file (%s): only the ids are checked", target.name,
                    writers.settings_path(target).name)
        return
    differences = _differences(before, settings)
    if differences:
        raise OutputError(f"cannot --resume: {target.name} was written with other settings: "
                          f"{'; '.join(differences)}. Resume with the same ones, or start again with --overwrite")


def _differences(before: dict, settings: dict) -> list:
    """What differs between the settings a file was written with and ``settings``."""
    differences = []
    for key, what in (("softgrasp", "softgrasp version"), ("overrides", "--set"), ("compare", "--compare options")):
        if before.get(key) != settings[key]:
            differences.append(f"{what} (was {before.get(key)!r}, now {settings[key]!r})")
    old = [(i.get("path"), i.get("sha256")) for i in before.get("inputs", ()) if isinstance(i, dict)]
    new = [(i["path"], i["sha256"]) for i in settings["inputs"]]
    if len(old) != len(new):
        differences.append(f"input files (was {len(old)}, now {len(new)})")
    else:
        differences.extend(f"content of {path}" for (_, was), (path, now) in zip(old, new) if was != now)
    return differences


def _object_settings(settings: dict, jobs) -> dict:
    """``settings`` (``_settings`` of the run) with the inputs of ``jobs`` only: one object's,
    for its entry in a partitioned output's index."""
    mine = {os.path.abspath(str(path)) for job in jobs
            for path in _inputs(job) if path is not None}
    # by path: an object's entry does not depend on the files of the others before it
    inputs = sorted((i for i in settings["inputs"] if os.path.abspath(i["path"]) in mine), key=lambda i: i["path"])
    return {**settings, "inputs": inputs}


def _target(output, directory: bool):
    """The output's target: a partitioned output's index, or the file (or stream) itself."""
    return partition.index_target(output) if directory else writers.output_target(output)


def _format(output, fmt):
    try:
        return writers.format_from_path(output, fmt)
    except ValueError as exc:
        raise click.BadParameter(str(exc), param_hint="-o/--format") from exc


def _finger_count(job) -> int:
    # an array file's rows are poses: its gripper says how many fingers
    counts = [] if job.lazy else [len(c.contacts) for c in job.valid if c.contacts is not None]
    if job.gripper.mapping is not None:
        counts.append(len(job.gripper.mapping.get("fingers", ())))
    return max(counts, default=0)
