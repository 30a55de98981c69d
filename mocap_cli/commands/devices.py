"""``mocap devices``: what is connected."""

from __future__ import annotations

import click


@click.command(short_help="List the capture devices connected.")
@click.option("--simulate", is_flag=True, help="List the simulated rig instead.")
def command(simulate):
    """List connected capture devices: kind, model, hand, ids and the option to pass to
    'mocap record'.

    \b
    Examples:
      mocap devices
      mocap devices --simulate
    """
    from mocap_cli.rig import list_devices

    for row in list_devices(simulate):
        facts = "  ".join(f"{k}: {v}" for k, v in row.items() if k not in ("kind", "problem"))
        click.echo(f"{row['kind']:20s} {facts}")
        if "problem" in row:
            click.echo(f"{'':20s} note: {row['problem']}")
