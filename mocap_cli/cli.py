"""The ``mocap`` command line."""

from __future__ import annotations

import json
import os
import signal
import sys
import traceback
from pathlib import Path

import click

import formats
from formats.errors import FormatError
from mocap_cli.progress import progress

EXIT_BAD_INPUT = 2


class UserError(click.ClickException):
    """A problem the user can fix; printed as one ``error:`` line, exit 2."""

    exit_code = EXIT_BAD_INPUT

    def show(self, file=None):
        click.echo(f"error: {self.format_message()}", err=True)


class Main(click.Group):
    """Turns expected failures into one ``error:`` line; ``--debug`` shows tracebacks."""

    def invoke(self, ctx):
        try:
            return super().invoke(ctx)
        except (click.ClickException, click.exceptions.Exit, click.Abort, KeyboardInterrupt):
            raise
        except (FormatError, OSError, ValueError) as e:
            if ctx.obj and ctx.obj.get("debug"):
                traceback.print_exc()
            raise UserError(_message(e)) from None


def _message(e: Exception) -> str:
    if isinstance(e, OSError) and e.filename:
        return f"{e.filename}: {e.strerror or e}"
    return str(e)


def _terminate(signum, frame):
    """SIGTERM unwinds like Ctrl-C, so atomic writers remove their temporary files."""
    raise KeyboardInterrupt


@click.group(cls=Main, context_settings={"help_option_names": ["-h", "--help"]})
@click.option("--debug", is_flag=True, help="Show full tracebacks on errors.")
@click.version_option(package_name="mocap-cli")
@click.pass_context
def cli(ctx, debug):
    """Low-budget performance capture: inspect and convert skeletal animation
    between the thesis .anim format, BVH and USD.

    \b
    Examples:
      mocap info take.bvh
      mocap convert take.bvh take.usda
      mocap convert take.anim take.bvh --fps 30 --rotation-order ZXY
    """
    ctx.obj = {"debug": debug}


def _warn(motion) -> None:
    for w in motion.meta.get("warnings", []):
        click.echo(f"warning: {w}", err=True)


def _same_file(a: Path, b: Path) -> bool:
    try:
        return b.exists() and os.path.samefile(a, b)
    except OSError:
        return a.resolve() == b.resolve()


@cli.command(short_help="Convert between .anim, BVH and USD.")
@click.argument("source", type=click.Path(exists=True, dir_okay=False, path_type=Path))
@click.argument("target", type=click.Path(dir_okay=False, path_type=Path))
@click.option("--fps", type=click.FloatRange(min=0, min_open=True), help="Resample to this frame rate.")
@click.option("--scale", type=click.FloatRange(min=0, min_open=True),
              help="Metres per unit of a BVH input (default: detected from the skeleton's size).")
@click.option("--rest-frame", type=click.IntRange(min=0),
              help="Frame of an .anim input that shows the T-pose (files of the original prototype).")
@click.option("--rotation-order", type=click.Choice(["XYZ", "XZY", "YXZ", "YZX", "ZXY", "ZYX"], case_sensitive=False),
              help="Euler order of a BVH output (default: the source's per-joint orders, else ZXY).")
@click.option("--force", is_flag=True, help="Replace TARGET if it exists.")
def convert(source, target, fps, scale, rest_frame, rotation_order, force):
    """Convert SOURCE to TARGET; formats from the extensions (.anim, .bvh, .usda, .usdc, .usd).

    The output is written atomically: an interrupted conversion leaves any
    previous TARGET as it was. SOURCE is never written.

    \b
    Examples:
      mocap convert walk.bvh walk.usdc
      mocap convert take.anim take.bvh --fps 60
      mocap convert old_take.anim take.usda --rest-frame 0
    """
    if _same_file(source, target) or source.resolve() == target.resolve():
        raise UserError(f"{target}: is the input; refusing to write over it")
    if target.exists() and not force:
        raise UserError(f"{target}: exists; pass --force to replace it")
    formats.lookup(target)  # an unknown output extension fails before any reading
    motion = formats.read(source, scale=scale, rest_frame=rest_frame)
    _warn(motion)
    if fps:
        motion = motion.resample(fps)
    options = {"rotation_order": rotation_order.upper()} if rotation_order else {}
    with progress(f"writing {target.name}", motion.frames) as update:
        formats.write(target, motion, progress=update, **options)
    click.echo(f"wrote {target}: {len(motion.skeleton)} joints, {motion.frames} frames", err=True)


@cli.command(short_help="Describe an animation file.")
@click.argument("path", type=click.Path(exists=True, path_type=Path))
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object instead of text.")
@click.option("--scale", type=click.FloatRange(min=0, min_open=True), help="Metres per unit of a BVH file.")
def info(path, as_json, scale):
    """Describe an animation file: format, joints, frames, duration, frame rate,
    units, groups with their tracked fraction, and any warnings.

    \b
    Examples:
      mocap info take.bvh
      mocap info take.usda --json
    """
    from mocap_cli.describe import describe, render

    motion = formats.read(path, scale=scale)
    facts = describe(motion)
    click.echo(json.dumps(facts, indent=2) if as_json else render(facts))


def main(argv=None):
    signal.signal(signal.SIGTERM, _terminate)
    try:
        cli.main(args=argv, prog_name="mocap", standalone_mode=True)
    except KeyboardInterrupt:  # pragma: no cover - standalone_mode handles most
        click.echo("error: interrupted", err=True)
        sys.exit(130)


if __name__ == "__main__":
    main()
