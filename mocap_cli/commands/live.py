"""``mocap live``: solve while recording and stream the performer over VMC."""

from __future__ import annotations

import shutil
import tempfile
from pathlib import Path

import click

from mocap_cli.commands.common import POSE_MODELS, UserError
from mocap_cli.commands.record import glove_specs, webcam_size
from mocap_cli.commands.stream import vmc_address


@click.command(short_help="Solve while recording and stream the performer over VMC.")
@click.option("--vmc", "address", required=True, metavar="HOST:PORT", callback=vmc_address,
              help="Where the VMC receiver listens (EVMC4U, VMC4UE, VMC4B, VSeeFace, Warudo: port 39539 by default).")
@click.option("--glove", "gloves", multiple=True, metavar="HAND=PORT", help="A glove, as for 'mocap record'.")
@click.option("--kinect", is_flag=True, help="The Kinect v2: the SDK's body frames (Windows), else colour + depth.")
@click.option("--kinect-mode", type=click.Choice(["body", "rgbd"]), default=None,
              help="body: the SDK's body frames (Windows; the default there and with --simulate); rgbd: colour + "
                   "depth (libfreenect2), the body found by MediaPipe (the [pose] extra) at the rate it keeps up with.")
@click.option("--webcam", metavar="SOURCE", help="A webcam: its face as blend shapes (the [face] extra).")
@click.option("--blend", type=click.Choice(["vrm0", "arkit"]), default="vrm0", show_default=True,
              help="The face's blend shape names: VRM 0.x presets (A I U E O, Blink, Blink_L, Blink_R) or ARKit's.")
@click.option("--size", default="640x480", show_default=True, help="Webcam resolution to ask for.")
@click.option("--record", "take_dir", type=click.Path(file_okay=False, path_type=Path),
              help="Also write the raw take here, with every guarantee 'mocap record' gives.")
@click.option("--duration", type=click.FloatRange(min=0, min_open=True), help="Seconds to run (default: until Ctrl-C).")
@click.option("--simulate", is_flag=True,
              help="Simulated twins: without device options, two gloves, a Kinect and a webcam.")
@click.option("--pose-model", type=click.Choice(POSE_MODELS), default="full", show_default=True,
              help="MediaPipe Pose's landmark model for the colour + depth Kinect's body, as for 'mocap solve' "
                   "(lite: a few more body frames a second; downloaded once).")
def command(address, gloves, kinect, kinect_mode, webcam, blend, size, take_dir, duration, simulate, pose_model):
    """Open the devices as 'mocap record' does, solve each Kinect body frame and glove
    sample the moment it arrives (causally: the 1-euro filter, bone lengths from the first
    second, each glove's range so far) and send the performer to a VMC receiver on Unity's
    HumanBodyBones: a bundle per body frame (30 Hz), a finger bundle per glove sample
    (75 Hz), the webcam's face as blend shapes (blinks and A I U E O from its landmarks). With --record the raw take is written at the same time at full rate; solving
    and sending never hold the recording up. A live status line shows each device, the send
    rate, the latency and the drops.

    \b
    Examples:
      mocap live --simulate --vmc 127.0.0.1:39539 --duration 30
      mocap live --kinect --glove right=usb --glove left=usb --vmc 192.168.1.20:39539 --record take07
      mocap live --simulate --kinect-mode rgbd --vmc 127.0.0.1:39539 --duration 30
      mocap live --kinect --kinect-mode rgbd --pose-model lite --vmc 127.0.0.1:39539
    """
    from formats import rawtake
    from mocap_cli import rig
    from mocap_cli.live import LiveStatus
    from mocap_cli.record import record
    from mocap_cli.solve.glove import GLOVE_KINDS, hand_of
    from mocap_cli.vmc_live import Sender

    specs = glove_specs(gloves)
    kinect = kinect or kinect_mode is not None
    if simulate and not (specs or kinect or webcam):
        specs, kinect, webcam = [("right", "usb"), ("left", "usb")], True, "0"
    if not (specs or kinect or webcam):
        raise UserError("no device to stream: give --kinect, --glove or --simulate")
    if take_dir is not None and take_dir.exists():
        raise UserError(f"{take_dir}: exists; a take is never overwritten, choose a new name")
    host, port = address
    scratch = None
    if take_dir is None:  # the same recorder runs; its take is thrown away at the end
        scratch = Path(tempfile.mkdtemp(prefix="mocap-live-"))
        target = scratch / "take"
    else:
        target = take_dir
    try:
        with tempfile.TemporaryDirectory(prefix="mocap-rig-") as work:
            streams = rig.build(specs, kinect, webcam, simulate, webcam_size(size), work,
                                kinect_mode=kinect_mode, note=lambda text: click.echo(text, err=True))
            hands = {s.name: hand_of(s, s.info.get("drives_hand")) for s in streams if s.kind in GLOVE_KINDS}
            rgbd = next((s.driver for s in streams if s.kind == "kinect2-raw"), None)
            if pose_model != "full":
                if rgbd is None:
                    raise UserError("--pose-model: no colour + depth Kinect here, whose body is the only one "
                                    "MediaPipe finds live (give --kinect-mode rgbd)")
                from mocap_cli.solve import pose

                pose.ensure_model(pose_model, note=lambda text: click.echo(text, err=True))
            with Sender(host, port, {s.name: s.layout for s in streams}, hands, blend, kinect,
                        any(s.kind == "webcam" for s in streams),
                        rgbd_camera=None if rgbd is None else lambda: rgbd.facts()["camera"],
                        pose_model=pose_model) as sender:
                draw = LiveStatus()

                def status(statuses):
                    draw({**statuses, "vmc": sender.status})

                click.echo(f"streaming {', '.join(s.name for s in streams)} to {host}:{port}"
                           + (f", recording into {take_dir}" if take_dir else "")
                           + (f" for {duration:g} s" if duration else "; Ctrl-C ends"), err=True)
                manifest = record(target, streams, duration, on_status=status, tap=sender.tap)
            done = sender.summary()
    finally:
        if scratch is not None:
            shutil.rmtree(scratch, ignore_errors=True)
    latency = (f"latency {done['latency_median_ms']:.1f} ms median, {done['latency_p99_ms']:.1f} ms p99"
               if done["latency_median_ms"] is not None else "no body frame solved")
    faces = done["face_problem"] or f"{done['faces']} faces"
    if done["body_problem"]:
        faces += f"; {done['body_problem']}"
    elif done["body_model"]:
        faces += f"; the body by MediaPipe's {done['body_model']} landmark model"
    click.echo(f"sent {done['bundles']} body bundles ({done['rate']:.1f}/s) and {done['finger_bundles']} finger "
               f"bundles, {faces}; {latency}; {done['drops']} dropped, {done['errors']} unsolvable", err=True)
    if take_dir is not None:
        click.echo(rawtake.render_take(rawtake.describe_take(rawtake.read_take(take_dir))))
    if manifest["status"] not in ("complete", "interrupted"):
        raise UserError(f"the recording stopped early: {manifest['status']}")
