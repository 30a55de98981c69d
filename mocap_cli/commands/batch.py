"""``mocap batch``: convert and clean many files on every core or a Dask cluster."""

from __future__ import annotations

import os
import time
from pathlib import Path

import click

from mocap_cli.commands.common import UserError
from mocap_cli.commands.filter import parameter_options
from mocap_cli.filters import METHODS
from mocap_cli.terminal import printable


def _readable(path: Path) -> bool:
    """A file batch takes: one whose content or extension names a format it reads, or a
    Kinect body recording (solved as 'mocap solve' does)."""
    import formats
    from formats import bodies

    try:
        formats.identify(path)
    except formats.FormatError:
        return bodies.sniff(path) is not None
    return True


@click.command(short_help="Convert and clean many files, on every core or a Dask cluster.")
@click.argument("sources", nargs=-1, required=True)
@click.option("-o", "--output", "outdir", required=True, type=click.Path(file_okay=False, path_type=Path),
              help="Folder the outputs go to, mirroring the sources' folders; batch.jsonl records each file.")
@click.option("--format", "ext", metavar="EXT", help="Output format: anim, bvh, fbx, glb, gltf, usda, usdc or usd.")
@click.option("--to", "retarget_to", metavar="TARGET",
              help="Retarget every file onto the skeleton TARGET (performer, kinect_v2, mixamo, unity, vrm, ue5, "
                   "smpl or a skeleton file), as 'mocap retarget --to' does.")
@click.option("--retarget", "retarget_alias", metavar="TARGET", hidden=True)
@click.option("--filter", "method", type=click.Choice(METHODS), help="Filter every file with this method.")
@parameter_options
@click.option("--limits", is_flag=True, help="Enforce the performer's joint limits (after --retarget performer).")
@click.option("--feet/--no-feet", default=None,
              help="Put each take on its floor and lock its standing feet, as 'mocap feet' does [default: on for "
                   "Kinect recordings, which are solved as 'mocap solve' solves them; off for animation files].")
@click.option("--fps", type=click.FloatRange(min=0, min_open=True), help="Resample every file to this rate.")
@click.option("--units", metavar="UNIT", help="The inputs' unit (default: detected per file).")
@click.option("--up", type=click.Choice(["y", "z"], case_sensitive=False), help="The inputs' up axis.")
@click.option("--jobs", type=click.IntRange(min=1), default=None,
              help="Local worker processes, each one file at a time (default: the number of cores).")
@click.option("--scheduler", metavar="ADDRESS",
              help="Run on the Dask cluster at ADDRESS (tls://HOST:PORT, or tcp:// on a network you trust).")
@click.option("--tls-ca-file", type=click.Path(exists=True, dir_okay=False), metavar="FILE",
              help="The CA certificate a tls:// scheduler's certificate is checked against.")
@click.option("--tls-cert", type=click.Path(exists=True, dir_okay=False), metavar="FILE",
              help="This client's certificate for a tls:// scheduler.")
@click.option("--tls-key", type=click.Path(exists=True, dir_okay=False), metavar="FILE",
              help="This client's private key (default: in --tls-cert).")
@click.option("--allow-outside", is_flag=True,
              help="Let the sources read files outside their own folders (glTF buffers, USD layers): only "
                   "for files you trust.")
@click.option("--resume", is_flag=True, help="Skip files whose output exists and was made ok with the same options.")
@click.option("--force", is_flag=True, help="Redo every file, replacing existing outputs.")
def command(sources, outdir, ext, retarget_to, retarget_alias, method, limits, feet, fps, units, up, jobs, scheduler,
            tls_ca_file, tls_cert, tls_key, allow_outside, resume, force, **params):
    """Run every readable file of SOURCES (files, folders searched recursively, or glob
    patterns) through the same steps as convert, retarget, filter, limits and feet, writing
    OUTDIR/<path relative to its source folder> with the new extension. Kinect body
    recordings (NTU RGB+D .skeleton, KinectReader CSV, Kinectron JSON) are solved as
    'mocap solve' solves them, then go through the same steps.

    Each file's record (source, target, status ok/failed/skipped, error, seconds,
    worker) is appended to OUTDIR/batch.jsonl as it finishes, after a 'started'
    record written when it was handed out; a failing file never stops the others.
    Ctrl-C lets the files being worked on finish and records them; the same command
    with --resume then finishes the batch (an output of a 'started' file is redone,
    an 'ok' one kept). Exit 0 when every file is ok or skipped, 2 when any failed,
    130 when interrupted.
    With --scheduler, the workers need the same mocap installed and the sources
    and OUTDIR on a filesystem they share.

    \b
    Examples:
      mocap batch mocap-dataset/ -o out/ --format usdc
      mocap batch 'cmu/**/*.bvh' -o cleaned/ --format bvh --filter butterworth --cutoff 6 --jobs 2
      mocap batch takes/ -o perf/ --format anim --to performer --limits --resume
      mocap batch dataset/ -o out/ --format usdc --scheduler tcp://10.0.0.5:8786
      mocap batch nturgbd_skeletons/ -o ntu/ --format bvh
    """
    import formats
    from mocap_cli import batch
    from mocap_cli.progress import progress

    if resume and force:
        raise UserError("--resume and --force contradict each other: give one")
    tls = (tls_ca_file, tls_cert, tls_key or tls_cert) if tls_ca_file or tls_cert or tls_key else None
    if tls and not (tls_ca_file and tls_cert):
        raise UserError("--tls-ca-file and --tls-cert go together (with --tls-key when the key is apart)")
    if tls and not (scheduler or "").startswith("tls://"):
        raise UserError("--tls-* options are for a tls:// --scheduler")
    known = [e for f in formats.FORMATS.values() for e in f.extensions]
    retarget_to = retarget_to or retarget_alias
    if ext is None and retarget_to and "." + retarget_to.lower().lstrip(".") in known and \
            not Path(retarget_to).exists():  # the older spelling of the output format: still taken as that
        click.echo(f"warning: --to {retarget_to}: --to names a skeleton to retarget onto, as in 'mocap retarget'; "
                   f"taken as --format {retarget_to.lstrip('.')}, the output format", err=True)
        ext, retarget_to = retarget_to, None
    if ext is None:
        raise UserError("give the output format: --format bvh, usdc, fbx, glb, ...")
    ext = "." + ext.lower().lstrip(".")
    if ext not in known:
        raise UserError(f"--format {ext[1:]}: expected one of {', '.join(e[1:] for e in known if e != '.usdz')}")
    if ext == ".usdz":
        raise UserError("--format usdz: USDZ packages are read, not written; use usdc")
    chosen = {k: v for k, v in params.items() if v is not None}
    if chosen and not method:
        raise UserError(f"--{next(iter(chosen)).replace('_', '-')} is a filter option: give --filter METHOD too")
    if method:
        from mocap_cli.steps import Filter

        Filter(method, None, chosen)  # check the parameters before any work
    if retarget_to:
        batch.target_skeleton(retarget_to)  # a bad target is one error now, not one per file
    options = batch.Options(ext, retarget_to, method, tuple(sorted(chosen.items())), limits, fps, units,
                            up.lower() if up else None, allow_outside, feet)
    outside: list = []
    found = batch.find_sources(sources, _readable, outside, allow_outside)
    if outside:
        click.echo(printable(f"warning: {len(outside)} symlink(s) pointing outside their folder not followed "
                             f"(first: {outside[0]}); --allow-outside follows them"), err=True)
    shown, outdir = outdir / batch.LOG_NAME, outdir.resolve()
    found = [(s, r) for s, r in found if not s.is_relative_to(outdir)]  # never our own outputs
    if not found:
        raise UserError(f"no readable files in {', '.join(sources)} (formats: {', '.join(known)})")
    try:
        jobs_list = batch.plan(found, outdir, options)
    except ValueError as e:
        raise UserError(str(e)) from None
    log = batch.BatchLog(outdir)
    counts = {"ok": 0, "failed": 0, "skipped": 0}
    workers = jobs or os.cpu_count() or 1
    where = f"the Dask cluster at {scheduler}" if scheduler else f"{workers} process{'es' if workers > 1 else ''}"

    def note(record: dict) -> None:
        log.write(record)
        counts[record["status"]] += 1
        if record["status"] == "failed":
            click.echo(printable(f"error: {record['error']}"), err=True)

    with log:  # opened first: a record file that cannot be written stops the batch before any work
        todo, settled = batch.triage(jobs_list, log, resume, force)
        click.echo(f"batch: {len(jobs_list)} files, {len(todo)} to do, on {where}", err=True)
        start = time.perf_counter()
        runner = batch.run_dask(todo, scheduler, tls, _started(log)) if scheduler \
            else batch.run_local(todo, workers, _started(log))
        try:
            with progress("files", len(todo), min_items=2, unit="files") as update:
                for record in settled:
                    note(record)
                for done, record in enumerate(runner, 1):
                    note(record)
                    update(done)
        except KeyboardInterrupt:
            click.echo(f"batch: interrupted with {sum(counts.values())} of {len(jobs_list)} files recorded; "
                       f"'mocap batch' with the same arguments and --resume finishes it", err=True)
            raise
        finally:
            batch.remove_partials(todo)  # a lost worker's cut-off writes, now that no job runs
    secs = time.perf_counter() - start
    rate = f", {len(todo) / secs:.1f} files/s" if todo and secs > 0 else ""
    click.echo(f"batch: {counts['ok']} ok, {counts['failed']} failed, {counts['skipped']} skipped in {secs:.1f} s"
               f"{rate}; records in {shown}", err=True)
    if counts["failed"]:
        raise click.exceptions.Exit(2)


def _started(log):
    """Records a job as started before it is handed out (``batch.started``)."""
    from mocap_cli import batch

    return lambda job: log.write(batch.started(job))
