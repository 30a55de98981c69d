"""``mocap preview``: a stick figure as a PNG contact sheet or an MP4."""

from __future__ import annotations

import click

from mocap_cli.commands.common import (UserError, check_output, force_option, input_options, output_option, read,
                                       source_argument)


@click.command(short_help="Draw a stick-figure preview (PNG contact sheet or MP4).")
@source_argument
@output_option
@click.option("--frames", default=12, show_default=True, type=click.IntRange(min=1, max=400),
              help="Frames on a PNG contact sheet.")
@click.option("--fps", type=click.FloatRange(min=0, min_open=True), help="Frame rate of an MP4 (default: the take's).")
@input_options
@force_option
def command(source, target, frames, fps, force, reading):
    """Draw SOURCE as a stick figure seen from the front: a contact sheet of frames for
    .png, a video for .mp4.

    \b
    Examples:
      mocap preview take.anim -o take.png
      mocap preview take.usdc -o take.mp4 --fps 30
    """
    from mocap_cli import preview as pv

    ext = target.suffix.lower()
    if ext not in (".png", ".mp4"):
        raise UserError(f"{target}: expected a .png (contact sheet) or .mp4 (video) output")
    check_output(source, target, force, known_format=False)
    motion = read(source, **reading)
    if motion.frames == 0:
        raise UserError(f"{source}: the take has no frames to draw")
    if ext == ".png":
        pv.contact_sheet(motion, target, frames, replace=force)
        click.echo(f"wrote {target}", err=True)
        return
    _, codec = pv.video(motion, target, fps, replace=force)
    fallback = "" if codec == pv.CODECS[0][1] else f" (this OpenCV build has no {pv.CODECS[0][1]} encoder)"
    click.echo(f"wrote {target}: {codec}{fallback}", err=True)
