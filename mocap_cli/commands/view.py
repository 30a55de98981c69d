"""``mocap view``: a self-contained HTML page that plays a take in 3-D."""

from __future__ import annotations

from pathlib import Path

import click

from mocap_cli.commands.common import (UserError, check_output, force_option, input_options, output_option, read,
                                       source_argument)


@click.command(short_help="Write a self-contained 3-D player page (HTML) of a take.")
@source_argument
@output_option
@input_options
@force_option
def command(source, target, force, reading):
    """Write one HTML file that plays SOURCE in 3-D in any browser, with no network:
    bones coloured by side, face points, faint where untracked; drag to orbit,
    wheel to zoom, play/pause and a scrubber with frame and time.

    \b
    Examples:
      mocap view take.bvh -o take.html
      mocap view solved.anim -o solved.html --force
      mocap view mixamo.fbx -o mixamo.html
    """
    from formats.atomic import atomic_open
    from mocap_cli.describe import counted
    from mocap_cli.view import page

    check_output(source, target, force, known_format=False)
    if target.suffix.lower() not in (".html", ".htm"):
        raise UserError(f"{target}: expected an .html output")
    motion = read(source, **reading)
    try:
        text = page(motion, Path(source).name)
    except ValueError as e:
        raise UserError(f"{source}: {e}") from None
    with atomic_open(target, "w", replace=force, encoding="utf-8") as fh:
        fh.write(text)
    click.echo(f"wrote {target}: {counted(motion)}", err=True)
