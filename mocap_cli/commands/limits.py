"""``mocap limits``: enforce anatomical joint limits."""

from __future__ import annotations

from pathlib import Path

import click

from mocap_cli.commands.common import (check_output, force_option, groups_option, input_options, output_option, read,
                                       source_argument, split_groups, write)
from mocap_cli.terminal import printable


@click.command(short_help="Enforce anatomical joint limits.")
@source_argument
@output_option
@click.option("--table", type=click.Path(exists=True, dir_okay=False, path_type=Path),
              help="JSON limits replacing the shipped ones joint by joint (same form as limits.json).")
@groups_option
@click.option("--report", is_flag=True, help="List each violation: joint, frames, by how many degrees.")
@input_options
@force_option
def command(source, target, table, groups, report, force, reading):
    """Bring every joint of SOURCE within its anatomical limits (thesis performer
    skeleton). Twist is first moved where the anatomy has it (no world pose
    changes), as 'mocap solve --limits' does; then each rotation outside its
    limit becomes the nearest allowed one, and rotations inside are left as
    they were.

    \b
    Examples:
      mocap limits take.anim -o limited.anim --report
      mocap limits take.usdc -o limited.usdc --table my_limits.json
    """
    from mocap_cli.limits import render_violations
    from mocap_cli.steps import Limits

    step = Limits(table, split_groups(groups))
    check_output(source, target, force)
    out = step(read(source, **reading))
    if report:
        click.echo(printable(render_violations(out.meta["limits_report"])))
    write(target, out, force)
