"""``mocap record``: the devices' raw streams into a new take directory."""

from __future__ import annotations

import tempfile
from pathlib import Path

import click

from mocap_cli.commands.common import LENS_NAMES, UserError
from mocap_cli.commands.solve import fov_option

HANDS = ("right", "left")


def glove_specs(values) -> list[tuple[str, str]]:
    """``right=usb``, ``left=serial:/dev/ttyUSB0:ultra`` or ``right`` -> (hand, port)."""
    specs = []
    for v in values:
        hand, sep, port = v.partition("=")
        hand = hand.strip().lower()
        if hand not in HANDS:
            raise click.BadParameter(f"{v!r}: the hand must be right or left (like right=usb)", param_hint="--glove")
        specs.append((hand, port.strip() or "usb" if sep else "usb"))
    hands = [h for h, _ in specs]
    if len(set(hands)) < len(hands):
        raise click.BadParameter("each hand can have one glove", param_hint="--glove")
    return specs


def vmc_listen(value: str) -> tuple[str, int]:
    from mocap_cli.vmc import parse_address

    try:
        return parse_address(value, default_host="0.0.0.0")
    except ValueError as e:
        raise click.BadParameter(str(e), param_hint="--vmc-in") from None


def webcam_size(size: str) -> tuple[int, int]:
    try:
        w, h = (int(x) for x in size.lower().split("x"))
    except ValueError:
        raise click.BadParameter(f"expected WIDTHxHEIGHT like 640x480, found {size!r}", param_hint="--size") from None
    if w <= 0 or h <= 0:
        raise click.BadParameter(f"expected a positive size, found {size!r}", param_hint="--size")
    return w, h


@click.command(short_help="Record the devices' raw streams to a take directory.")
@click.option("-o", "--output", "take_dir", required=True, type=click.Path(file_okay=False, path_type=Path),
              help="New take directory (never overwritten).")
@click.option("--glove", "gloves", multiple=True, metavar="HAND=PORT",
              help="A glove: right=usb, left=usb1, right=usb:1:5 or left=serial:/dev/ttyUSB0:ultra.")
@click.option("--kinect", is_flag=True, help="Record the Kinect v2 (body frames or colour + depth: --kinect-mode).")
@click.option("--kinect-mode", type=click.Choice(["body", "rgbd"]), default=None,
              help="body: the SDK's body frames (Windows); rgbd: colour and depth frames and the camera "
                   "parameters through libfreenect2, solved into a body by MediaPipe Pose later "
                   "(default: body on Windows and with --simulate, rgbd elsewhere).")
@click.option("--webcam", metavar="SOURCE", help="Camera index, device path, video file or URL.")
@click.option("--size", default="640x480", show_default=True, help="Webcam resolution to ask for.")
@click.option("--duration", type=click.FloatRange(min=0, min_open=True), help="Seconds to record (default: until Ctrl-C).")
@click.option("--fov", callback=fov_option, metavar="DEG|CAMERA",
              help="The webcam's horizontal field of view, kept in the take: degrees or a known camera "
                   f"({LENS_NAMES}); default: the file's own (a photo's Exif, a movie's QuickTime lens key).")
@click.option("--mirrored", is_flag=True,
              help="The webcam's frames are its mirror image (a Kinect SDK's colour video, a selfie view), kept in "
                   "the take so that solve undoes it.")
@click.option("--height", type=click.FloatRange(min=0.5, max=2.5), metavar="METRES",
              help="The performer's height, kept in the take (it scales a body solved from webcam video).")
@click.option("--vmc-in", "vmc_in", metavar="[HOST:]PORT",
              help="Record a VMC performer (another app, a phone) sending to this UDP port (default host: every "
                   "interface); solvable like the other streams.")
@click.option("--simulate", is_flag=True,
              help="Simulated twins: without device options, two gloves, a Kinect and a webcam.")
@click.option("--keep-going", is_flag=True,
              help="Record the devices that start when others cannot (default: stop before making the take).")
def command(take_dir, gloves, kinect, kinect_mode, webcam, size, duration, fov, mirrored, height, vmc_in, simulate,
            keep_going):
    """Record every device at its own full rate, each on its own thread, stamped with one
    monotonic clock, into TAKE_DIR: a take.json manifest and one stream per device.

    Every device is opened before the take is made: one that cannot start is
    an error (exit 2, no take directory) unless --keep-going. A device that
    fails mid-take is logged and the others go on; Ctrl-C or --duration ends
    the take cleanly; a full disk ends it with what was written kept (exit 2).

    \b
    Examples:
      mocap record -o take01 --glove right=usb --glove left=usb --kinect --webcam 0
      mocap record -o sim01 --simulate --duration 60
      mocap record -o rgbd01 --kinect --kinect-mode rgbd --webcam 0
      mocap record -o simrgbd --simulate --kinect-mode rgbd --duration 10
      mocap record -o phone01 --vmc-in :39539 --duration 60
      mocap info take01
    """
    from formats import rawtake
    from mocap_cli import rig
    from mocap_cli.live import LiveStatus
    from mocap_cli.record import record
    from mocap_cli.solve import lens

    size_wh = webcam_size(size)
    specs = glove_specs(gloves)
    kinect = kinect or kinect_mode is not None
    listen = vmc_listen(vmc_in) if vmc_in else None
    if simulate and not (specs or kinect or webcam or listen):
        specs, kinect, webcam = [("right", "usb"), ("left", "usb")], True, "0"
    if take_dir.exists():
        raise UserError(f"{take_dir}: exists; a take is never overwritten, choose a new name")
    with tempfile.TemporaryDirectory(prefix="mocap-rig-") as work:
        streams = rig.build(specs, kinect, webcam, simulate, size_wh, work, kinect_mode=kinect_mode,
                            note=lambda text: click.echo(text, err=True)) if (specs or kinect or webcam) else []
        if listen:
            streams.append(rig.vmc_stream(*listen))
        for s in streams:
            if s.kind == "webcam" and mirrored:
                s.info["mirrored"] = True
            if s.kind == "webcam" and fov is not None:
                s.info.update(fov_deg=fov, fov_source="given (record --fov)")
            elif s.kind == "webcam" and s.driver.is_file and not simulate:
                found = lens.from_metadata(s.driver.source)
                if found:
                    s.info.update(fov_deg=found[0], fov_source=found[1])
        def started(names):
            click.echo(f"recording {', '.join(names)} into {take_dir}"
                       + (f" for {duration:g} s" if duration else "; Ctrl-C ends the take"), err=True)

        manifest = record(take_dir, streams, duration, on_status=LiveStatus(), keep_going=keep_going,
                          on_started=started, performer={"height_m": height} if height else None)
    for event in manifest["events"]:
        click.echo(f"warning: {event['device']} {event['event']}: {event['message']}", err=True)
    click.echo(rawtake.render_take(rawtake.describe_take(rawtake.read_take(take_dir))))
    if manifest["status"] not in ("complete", "interrupted"):
        why = f" ({manifest['message']})" if manifest.get("message") else ""
        raise UserError(f"{take_dir}: the take stopped early: {manifest['status']}{why}; what was written is kept")
