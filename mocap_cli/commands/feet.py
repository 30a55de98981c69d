"""``mocap feet``: the floor, foot contacts and foot lock."""

from __future__ import annotations

import click

from mocap_cli.commands.common import (UserError, check_output, force_option, input_options, output_option, read,
                                       source_argument, write)
from mocap_cli.terminal import printable


def parse_floor(value: str) -> float | None:
    """``--floor``: ``auto`` (None) or a height in metres."""
    if value.lower() == "auto":
        return None
    try:
        return float(value)
    except ValueError:
        raise UserError(f"--floor {value}: expected auto or the floor's height in metres (like 0.02)") from None


@click.command(short_help="Put a take on its floor and lock its standing feet.")
@source_argument
@output_option
@click.option("--floor", "floor", default="auto", show_default=True, metavar="auto|HEIGHT",
              help="The floor: found from the standing toes (a plane, levelled if tilted up to 5 deg), or its "
                   "height in metres in the take's space (moved to y = 0).")
@click.option("--report", is_flag=True,
              help="Print the floor, the contacts of each heel and toe, and how far standing feet slid before "
                   "and after.")
@input_options
@force_option
def command(source, target, floor, report, force, reading):
    """Put SOURCE on its floor (y = 0) and keep each foot where it landed while it
    stands, for any humanoid rig in any format mocap reads (hips, knees, ankles and
    toes found by their names, as retarget finds them).

    Heel and toe contacts are found from height above the floor and speed (with
    hysteresis and a shortest contact of 0.08 s); while one lasts the joint stays
    where it landed and is eased back to the take's own path over 0.2 s after it.
    The legs reach the locked feet by two-joint IK in the knee's own plane, softened
    near a straight leg; the hips are lowered only where a leg cannot reach. Nothing
    above the hips changes relative to them. 'mocap solve' does this by default.

    \b
    Examples:
      mocap feet walk.bvh -o planted.bvh --report
      mocap feet retargeted.fbx -o planted.fbx --floor 0.0
      mocap batch cmu/ -o planted/ --format bvh --feet
    """
    from mocap_cli.feet import render
    from mocap_cli.steps import Feet

    step = Feet(parse_floor(floor))
    check_output(source, target, force)
    out = step(read(source, **reading))
    if report and "feet" in out.meta:
        click.echo(printable(render(out.meta["feet"])))
    write(target, out, force)
