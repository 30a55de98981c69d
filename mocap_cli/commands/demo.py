"""``mocap demo``: the embedded default, from simulated devices to files."""

from __future__ import annotations

import shutil
import tempfile
from pathlib import Path

import click

import formats
from mocap_cli.commands.common import UserError
from mocap_cli.terminal import printable

OUTPUTS = ("take", "take.anim", "take.bvh", "take.usda", "preview.png")
DEMO_FILTER = "butterworth"


@click.command(short_help="The embedded default: simulate, record, solve, filter, limit, write.")
@click.option("-o", "--output", "out_dir", default="demo-out", show_default=True,
              type=click.Path(file_okay=False, path_type=Path), help="Folder for the take and the results.")
@click.option("--seconds", default=10.0, show_default=True, type=click.FloatRange(min=1, max=3600),
              help="Length of the take.")
@click.option("--force", is_flag=True, help="Replace an earlier demo in the folder.")
def command(out_dir, seconds, force):
    """Record a take of simulated gloves, Kinect and webcam (a shipped CMU clip and a moving
    face), solve it, filter it (Butterworth 6 Hz) and limit it, and write .anim, BVH, USD
    and a preview PNG.

    \b
    Examples:
      mocap demo
      mocap demo -o demo2 --seconds 20 --force
    """
    from formats import rawtake
    from mocap_cli import preview as pv
    from mocap_cli import rig
    from mocap_cli.commands.solve import solve
    from mocap_cli.describe import describe, render
    from mocap_cli.live import LiveStatus
    from mocap_cli.record import record
    from mocap_cli.steps import Filter, Limits, run

    steps = [Filter(DEMO_FILTER), Limits()]
    existing = [out_dir / n for n in OUTPUTS if (out_dir / n).exists()]
    if existing and not force:
        raise UserError(f"{existing[0]}: exists; pass --force to replace the earlier demo")
    take = out_dir / "take"
    if take.exists():
        shutil.rmtree(take)
    out_dir.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="mocap-demo-") as work:
        streams = rig.build([("right", "usb"), ("left", "usb")], True, "0", True, (640, 480), work,
                            note=lambda text: click.echo(text, err=True))
        click.echo(f"recording {seconds:g} s of simulated gloves, Kinect and webcam into {take} ...", err=True)
        manifest = record(take, streams, seconds, on_status=LiveStatus())
    if manifest["status"] != "complete":
        why = f" ({manifest['message']})" if manifest.get("message") else ""
        raise UserError(f"{take}: the demo's take stopped early: {manifest['status']}{why}")
    click.echo(rawtake.render_take(rawtake.describe_take(rawtake.read_take(take))))
    click.echo("solving (body, hands, face), filtering (Butterworth 6 Hz), enforcing joint limits ...", err=True)
    motion = run(steps, solve(take))
    for name in ("take.anim", "take.bvh", "take.usda"):
        formats.write(out_dir / name, motion)
        click.echo(f"wrote {out_dir / name}")
    click.echo(f"wrote {pv.contact_sheet(motion, out_dir / 'preview.png')}")
    click.echo(printable(render(describe(formats.read(out_dir / "take.usda")))))
