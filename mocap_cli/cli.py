"""The ``mocap`` command line."""

from __future__ import annotations

import json
import os
import signal
import sys
import traceback
from pathlib import Path

import click
import numpy as np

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
    """Low-budget performance capture: inspect, convert, filter, limit and
    retarget skeletal animation in the thesis .anim format, BVH and USD.

    \b
    Examples:
      mocap info take.bvh
      mocap convert take.bvh take.usda
      mocap filter take.anim -o smooth.anim --method one-euro --report
      mocap limits smooth.anim -o final.anim --report
      mocap retarget cmu.bvh --to performer -o take.anim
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


def _check_output(source: Path, target: Path, force: bool, known_format: bool = True) -> None:
    """Refuse to write over the input, over an existing file without --force, into a
    missing folder, or (``known_format``) to an extension no format writes."""
    if _same_file(source, target) or source.resolve() == target.resolve():
        raise UserError(f"{target}: is the input; refusing to write over it")
    if target.exists() and not force:
        raise UserError(f"{target}: exists; pass --force to replace it")
    if not target.parent.is_dir():
        raise UserError(f"{target}: the folder {target.parent} does not exist")
    if known_format:
        formats.lookup(target)  # an unknown output extension fails before any work


def _read(source: Path, **options):
    motion = formats.read(source, **options)
    _warn(motion)
    return motion


def _write(target: Path, motion, **options) -> None:
    with progress(f"writing {target.name}", motion.frames) as update:
        formats.write(target, motion, progress=update, **options)
    click.echo(f"wrote {target}: {len(motion.skeleton)} joints, {motion.frames} frames", err=True)


def _to_performer_for_anim(target: Path, motion):
    """``.anim`` holds the thesis performer only: retarget anything else onto it."""
    from formats import skeletons
    from mocap_cli.retarget import retarget

    if formats.lookup(target).name != "anim" or skeletons.is_performer(motion.skeleton):
        return motion
    out = retarget(motion, skeletons.performer())
    info = out.meta["retarget"]
    click.echo(f"retargeted onto the thesis performer for .anim: {info['mapped']} of "
               f"{info['source_joints']} joints mapped", err=True)
    return out


output_option = click.option("-o", "--output", "target", required=True,
                             type=click.Path(dir_okay=False, path_type=Path), help="Output file.")
force_option = click.option("--force", is_flag=True, help="Replace the output if it exists.")
source_argument = click.argument("source", type=click.Path(exists=True, dir_okay=False, path_type=Path))


@cli.command(short_help="Convert between .anim, BVH and USD.")
@source_argument
@click.argument("target", type=click.Path(dir_okay=False, path_type=Path))
@click.option("--fps", type=click.FloatRange(min=0, min_open=True), help="Resample to this frame rate.")
@click.option("--scale", type=click.FloatRange(min=0, min_open=True),
              help="Metres per unit of a BVH input (default: detected from the skeleton's size).")
@click.option("--rest-frame", type=click.IntRange(min=0),
              help="Frame of an .anim input that shows the T-pose (files of the original prototype).")
@click.option("--rotation-order", type=click.Choice(["XYZ", "XZY", "YXZ", "YZX", "ZXY", "ZYX"], case_sensitive=False),
              help="Euler order of a BVH output (default: the source's per-joint orders, else ZXY).")
@force_option
def convert(source, target, fps, scale, rest_frame, rotation_order, force):
    """Convert SOURCE to TARGET; formats from the extensions (.anim, .bvh, .usda, .usdc, .usd).

    A skeleton other than the thesis performer is retargeted onto it when
    TARGET is .anim. The output is written atomically: an interrupted
    conversion leaves any previous TARGET as it was. SOURCE is never written.

    \b
    Examples:
      mocap convert walk.bvh walk.usdc
      mocap convert take.anim take.bvh --fps 60
      mocap convert cmu_01_01.bvh take.anim
      mocap convert old_take.anim take.usda --rest-frame 0
    """
    _check_output(source, target, force)
    motion = _read(source, scale=scale, rest_frame=rest_frame)
    if fps:
        motion = motion.resample(fps)
    motion = _to_performer_for_anim(target, motion)
    _write(target, motion, **({"rotation_order": rotation_order.upper()} if rotation_order else {}))


def _groups(value):
    return [g.strip() for g in value.split(",") if g.strip()] if value else None


@cli.command("filter", short_help="Smooth jitter out of a take.")
@source_argument
@output_option
@click.option("--method", type=click.Choice(["one-euro", "holt", "butterworth", "savgol"]), default="one-euro",
              show_default=True, help="Causal (one-euro, holt) or zero-phase (butterworth, savgol).")
@click.option("--min-cutoff", type=float, help="one-euro: cutoff at rest, Hz [1.0].")
@click.option("--beta", type=float, help="one-euro: cutoff per unit of speed (1/m for positions, 1/rad for rotations) [0].")
@click.option("--d-cutoff", type=float, help="one-euro: cutoff of the speed estimate, Hz [1.0].")
@click.option("--preset", type=click.Choice(["default", "somewhat-latent", "very-smooth", "kinect-v2"]),
              help="holt: the Kinect SDK's parameter sets [kinect-v2].")
@click.option("--smoothing", type=float, help="holt: smoothing [0.25].")
@click.option("--correction", type=float, help="holt: trend correction [0.25].")
@click.option("--prediction", type=float, help="holt: frames of prediction [0.25].")
@click.option("--jitter-radius", type=float, help="holt: metres (radians for rotations) [0.03].")
@click.option("--max-deviation-radius", type=float, help="holt: metres (radians for rotations) [0.05].")
@click.option("--cutoff", help="butterworth: cutoff in Hz, or 'auto' (Winter's residual analysis) [6].")
@click.option("--order", type=int, help="butterworth: filter order [4]; savgol: polynomial order [2].")
@click.option("--window", type=int, help="savgol: window in frames, odd [11].")
@click.option("--groups", help="Comma-separated groups to filter (body,hand_left,hand_right,face); default all.")
@click.option("--report", is_flag=True, help="Print jitter before/after and the largest change, per group.")
@force_option
def filter_command(source, target, method, groups, report, force, **params):
    """Filter jitter from SOURCE's rotations and translations into the output.

    Missing samples (confidence 0) are bridged, not smeared into their
    neighbours. The causal filters add little lag and suit live use; the
    zero-phase ones add none but need the whole take.

    \b
    Examples:
      mocap filter take.bvh -o smooth.bvh --method one-euro --min-cutoff 1 --beta 0.5 --report
      mocap filter take.usdc -o smooth.usdc --method butterworth --cutoff 6
      mocap filter take.anim -o smooth.anim --method holt --preset kinect-v2 --groups body
    """
    from mocap_cli.filters import filter_motion
    from mocap_cli.report import change_report, render_change

    _check_output(source, target, force)
    allowed = {"one-euro": ("min_cutoff", "beta", "d_cutoff"),
               "holt": ("preset", "smoothing", "correction", "prediction", "jitter_radius", "max_deviation_radius"),
               "butterworth": ("cutoff", "order"), "savgol": ("window", "order")}[method]
    given = {k: v for k, v in params.items() if v is not None}
    stray = sorted(set(given) - set(allowed))
    if stray:
        raise UserError(f"--{stray[0].replace('_', '-')} does not apply to --method {method}")
    if "cutoff" in given and given["cutoff"] != "auto":
        try:
            given["cutoff"] = float(given["cutoff"])
        except ValueError:
            raise UserError(f"--cutoff: expected a number of Hz or 'auto', found {given['cutoff']!r}") from None
    if method == "holt" and not any(k in given for k in allowed[1:]):
        given.setdefault("preset", "kinect-v2")
    motion = _read(source)
    out = filter_motion(motion, method, _groups(groups), **given)
    if report:
        click.echo(render_change(change_report(motion, out)))
    _write(target, out)


@cli.command(short_help="Enforce anatomical joint limits.")
@source_argument
@output_option
@click.option("--table", type=click.Path(exists=True, dir_okay=False, path_type=Path),
              help="JSON limits replacing the shipped ones joint by joint (same form as limits.json).")
@click.option("--groups", help="Comma-separated groups to limit; default all.")
@click.option("--report", is_flag=True, help="List each violation: joint, frames, by how many degrees.")
@force_option
def limits(source, target, table, groups, report, force):
    """Bring every joint of SOURCE within its anatomical limits (thesis performer
    skeleton). Each rotation outside its limit becomes the nearest allowed one;
    rotations already inside are left exactly as they were.

    \b
    Examples:
      mocap limits take.anim -o limited.anim --report
      mocap limits take.usdc -o limited.usdc --table my_limits.json
    """
    from mocap_cli import limits as lim

    _check_output(source, target, force)
    motion = _read(source)
    out, violations = lim.enforce(motion, lim.load_table(table), _groups(groups))
    if report:
        click.echo(lim.render_violations(violations))
    _write(target, out)


@cli.command(short_help="Transfer a take onto another skeleton.")
@source_argument
@click.option("--to", "to", required=True,
              help="Target skeleton: performer, kinect_v2, or a .bvh, .usd(a/c), .gltf or .glb file.")
@output_option
@click.option("--map", "map_file", type=click.Path(exists=True, dir_okay=False, path_type=Path),
              help='JSON object of source joint -> target joint names, adding to the automatic matching.')
@force_option
def retarget(source, to, target, map_file, force):
    """Retarget SOURCE onto the skeleton given by --to, through a shared T-pose
    (a rest that is not a T-pose is corrected); the root path is scaled by the
    ratio of hip heights, unmapped target joints stay at rest.

    \b
    Examples:
      mocap retarget cmu_01_01.bvh --to performer -o take.anim
      mocap retarget take.anim --to character.glb -o character_take.usdc
      mocap retarget take.bvh --to rig.bvh -o rig_take.bvh --map names.json
    """
    from mocap_cli import retarget as rt
    from mocap_cli.targets import load_target

    _check_output(source, target, force)
    user_map = None
    if map_file:
        try:
            user_map = json.loads(map_file.read_text())
        except json.JSONDecodeError as e:
            raise UserError(f"{map_file}:{e.lineno}: expected a JSON object of joint names ({e.msg})") from None
        if not isinstance(user_map, dict) or not all(isinstance(v, str) for v in user_map.values()):
            raise UserError(f"{map_file}: expected a JSON object of source joint -> target joint names")
    skeleton, meta = load_target(to)
    motion = _read(source)
    out = rt.retarget(motion, skeleton, user_map, meta)
    info = out.meta["retarget"]
    rest = "a T-pose" if info["source_tpose"] else f"corrected to a T-pose ({info['source_rest_deviation_deg']:.0f}° off)"
    click.echo(f"mapped {info['mapped']} of {info['target_joints']} target joints; source rest {rest}; "
               f"root scaled by {info['hip_ratio']:.3f}", err=True)
    _write(target, out)


@cli.command(short_help="List the capture devices connected.")
@click.option("--simulate", is_flag=True, help="List the simulated rig instead.")
def devices(simulate):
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


def _glove_specs(values):
    specs = []
    for v in values:
        hand, sep, port = v.partition("=")
        if not sep:
            hand, port = v, "usb"
        specs.append((hand.strip().lower(), port.strip() or "usb"))
    return specs


class LiveStatus:
    """One line per device, redrawn in place on a terminal; silent otherwise."""

    def __init__(self, stream=None):
        self.stream = stream or sys.stderr
        self.tty = self.stream.isatty()
        self.lines = 0

    def __call__(self, statuses):
        if not self.tty:
            return
        if self.lines:
            self.stream.write(f"\x1b[{self.lines}F")
        for name, s in statuses.items():
            self.stream.write(f"\x1b[2K{name:14s} {s.state:12s} {s.rate:7.2f} Hz {s.samples:8d} samples "
                              f"{s.drops:5d} drops {s.errors:5d} errors\n")
        self.lines = len(statuses)
        self.stream.flush()


@cli.command(short_help="Record the devices' raw streams to a take directory.")
@click.option("-o", "--output", "take_dir", required=True, type=click.Path(file_okay=False, path_type=Path),
              help="New take directory (never overwritten).")
@click.option("--glove", "gloves", multiple=True, metavar="HAND=PORT",
              help="A glove: right=usb, left=usb1, right=usb:1:5 or left=serial:/dev/ttyUSB0:ultra.")
@click.option("--kinect", is_flag=True, help="Record Kinect v2 body frames.")
@click.option("--webcam", metavar="SOURCE", help="Camera index, device path, video file or URL.")
@click.option("--size", default="640x480", show_default=True, help="Webcam resolution to ask for.")
@click.option("--duration", type=click.FloatRange(min=0, min_open=True), help="Seconds to record (default: until Ctrl-C).")
@click.option("--simulate", is_flag=True,
              help="Simulated twins: without device options, two gloves, a Kinect and a webcam.")
def record(take_dir, gloves, kinect, webcam, size, duration, simulate):
    """Record every device at its own full rate, each on its own thread, stamped with one
    monotonic clock, into TAKE_DIR: a take.json manifest and one stream per device.

    A device that fails mid-take is logged and the others go on; Ctrl-C or
    --duration ends the take cleanly.

    \b
    Examples:
      mocap record -o take01 --glove right=usb --glove left=usb --kinect --webcam 0
      mocap record -o sim01 --simulate --duration 60
      mocap info take01
    """
    from formats import rawtake
    from mocap_cli import rig
    from mocap_cli.record import record as run

    try:
        w, h = (int(x) for x in size.lower().split("x"))
    except ValueError:
        raise UserError(f"--size: expected WIDTHxHEIGHT like 640x480, found {size!r}") from None
    specs = _glove_specs(gloves)
    if simulate and not (specs or kinect or webcam):
        specs, kinect, webcam = [("right", "usb"), ("left", "usb")], True, "0"
    if take_dir.exists():
        raise UserError(f"{take_dir}: exists; a take is never overwritten, choose a new name")
    import tempfile

    from devices.errors import DeviceError

    with tempfile.TemporaryDirectory(prefix="mocap-rig-") as work:
        try:
            rig_devices = rig.build(specs, kinect, webcam, simulate, (w, h), work)
            click.echo(f"recording {', '.join(d.name for d in rig_devices)} into {take_dir}"
                       + (f" for {duration:g} s" if duration else "; Ctrl-C ends the take"), err=True)
            manifest = run(take_dir, rig_devices, duration, on_status=LiveStatus())
        except DeviceError as e:
            raise UserError(str(e)) from None
    for event in manifest["events"]:
        click.echo(f"warning: {event['device']} {event['event']}: {event['message']}", err=True)
    facts = rawtake.describe_take(rawtake.read_take(take_dir))
    click.echo(rawtake.render_take(facts))
    if manifest["status"] not in ("complete", "interrupted"):
        click.echo(f"warning: the take stopped early: {manifest['status']}; what was written is kept", err=True)


def _offsets(values):
    out = {}
    for v in values:
        name, sep, secs = v.partition("=")
        try:
            out[name.strip()] = float(secs)
        except ValueError:
            raise UserError(f"--offset {v}: expected NAME=SECONDS, like glove=-0.012") from None
        if not sep:
            raise UserError(f"--offset {v}: expected NAME=SECONDS, like glove=-0.012")
    return out


def solve_and_process(take_dir: Path, fps=None, offsets=None, calibration=None, hand_model=None,
                      filter_method=None, limits=False, face_model=None):
    """Solve a take, then filter and limit it as asked; returns the Motion."""
    from mocap_cli.solve.glove import Calibration, HandModel
    from mocap_cli.solve.take import solve_take

    cal = Calibration.load(calibration) if calibration else None
    hm = None
    if hand_model:
        try:
            hm = HandModel(**json.loads(Path(hand_model).read_text()))
        except (ValueError, TypeError) as e:
            raise UserError(f"{hand_model}: expected a JSON hand model (bend, spread, thumb_spread): {e}") from None
    with progress("solving face", 10**9) as update:  # a bar only on long takes, on a terminal
        motion = solve_take(take_dir, fps, offsets, cal, hm, face=True, face_model=face_model, progress=update)
    _warn(motion)
    if filter_method:
        from mocap_cli.filters import filter_motion

        params = {"butterworth": {"cutoff": 6.0}, "one-euro": {"min_cutoff": 1.0, "beta": 6.0},
                  "holt": {"preset": "kinect-v2"}, "savgol": {"window": 11, "order": 2}}[filter_method]
        motion = filter_motion(motion, filter_method, None, **params)
    if limits:
        from mocap_cli import limits as lim

        motion, _ = lim.enforce(lim.align_anatomy(motion))
    return motion


@cli.command(short_help="Solve a raw take into animation of the thesis performer.")
@click.argument("take_dir", type=click.Path(exists=True, file_okay=False, path_type=Path))
@output_option
@click.option("--fps", type=click.FloatRange(min=0, min_open=True), help="Output rate (default: the body stream's).")
@click.option("--filter", "filter_method", type=click.Choice(["one-euro", "holt", "butterworth", "savgol"]),
              help="Filter the solved take (default parameters; use 'mocap filter' for others).")
@click.option("--limits", is_flag=True, help="Enforce the anatomical joint limits.")
@click.option("--calibration", type=click.Path(exists=True, dir_okay=False, path_type=Path),
              help="Glove calibration JSON (default: each glove's own range in the take).")
@click.option("--save-calibration", type=click.Path(dir_okay=False, path_type=Path),
              help="Write the gloves' calibration from this take (a take of fists and flat hands).")
@click.option("--hand-model", type=click.Path(exists=True, dir_okay=False, path_type=Path),
              help='JSON {"bend": {"MCP": 90, ...}, "spread": 45, "thumb_spread": 60} in degrees.')
@click.option("--offset", "offsets", multiple=True, metavar="NAME=SECONDS",
              help="Latency offset of a stream or kind, e.g. glove=-0.012 or webcam=0.03.")
@click.option("--face-model", type=click.Path(exists=True, dir_okay=False, path_type=Path),
              help="An OpenCV FacemarkLBF model (lbfmodel.yaml) to use instead of dlib's predictor.")
@force_option
def solve(take_dir, target, fps, filter_method, limits, calibration, save_calibration, hand_model, offsets,
          face_model, force):
    """Turn TAKE_DIR's raw streams into joints of the thesis performer on one timeline:
    Kinect body frames to the body, glove reports to the fingers, webcam frames to the
    66 face landmarks (the 'face' extra). Device clocks are aligned to the host clock by
    a linear fit, so USB scheduling jitter does not become motion jitter.

    \b
    Examples:
      mocap solve take01 -o take01.anim
      mocap solve take01 -o take01.usdc --filter butterworth --limits
      mocap solve calib01 -o calib.bvh --save-calibration gloves.json
      mocap solve take01 -o take01.bvh --calibration gloves.json --offset glove=-0.012
    """
    _check_output(take_dir, target, force)
    if save_calibration:
        from formats import rawtake
        from mocap_cli.solve.glove import Calibration
        from devices import glove5dt

        take = rawtake.read_take(take_dir)
        gloves = [s for s in take.streams.values() if s.kind == "glove5dt" and s.payloads]
        if not gloves:
            raise UserError(f"{take_dir}: no glove stream to calibrate from")
        model = gloves[0].layout.get("model", "14U")
        raw = np.concatenate([glove5dt.decode(b"".join(s.payloads), model) for s in gloves]).astype(float)
        Calibration.from_values(raw, model).save(save_calibration)
        click.echo(f"wrote the glove calibration {save_calibration}", err=True)
    motion = solve_and_process(take_dir, fps, _offsets(offsets), calibration, hand_model, filter_method, limits,
                               face_model)
    _write(target, motion)


@cli.command(short_help="Draw a stick-figure preview (PNG contact sheet or MP4).")
@source_argument
@output_option
@click.option("--frames", default=12, show_default=True, help="Frames on a PNG contact sheet.")
@click.option("--fps", type=click.FloatRange(min=0, min_open=True), help="Frame rate of an MP4 (default: the take's).")
@force_option
def preview(source, target, frames, fps, force):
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
    _check_output(source, target, force, known_format=False)
    motion = _read(source)
    (pv.contact_sheet(motion, target, frames) if ext == ".png" else pv.video(motion, target, fps))
    click.echo(f"wrote {target}", err=True)


@cli.command(short_help="The embedded default: simulate, record, solve, filter, limit, write.")
@click.option("-o", "--output", "out_dir", default="demo-out", show_default=True,
              type=click.Path(file_okay=False, path_type=Path), help="Folder for the take and the results.")
@click.option("--seconds", default=10.0, show_default=True, type=click.FloatRange(min=1), help="Length of the take.")
@click.option("--force", is_flag=True, help="Replace an earlier demo in the folder.")
def demo(out_dir, seconds, force):
    """Record a take of simulated gloves, Kinect and webcam (a shipped CMU clip and a moving
    face), solve it, filter and limit it, and write .anim, BVH, USD and a preview PNG.

    \b
    Examples:
      mocap demo
      mocap demo -o /tmp/demo --seconds 20 --force
    """
    import shutil
    import tempfile

    from formats import rawtake
    from mocap_cli import preview as pv
    from mocap_cli import rig
    from mocap_cli.describe import describe, render
    from mocap_cli.record import record as run

    take = out_dir / "take"
    if take.exists():
        if not force:
            raise UserError(f"{take}: exists; pass --force to replace the earlier demo")
        shutil.rmtree(take)
    out_dir.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="mocap-demo-") as work:
        devices = rig.build([("right", "usb"), ("left", "usb")], True, "0", True, (640, 480), work)
        click.echo(f"recording {seconds:g} s of simulated gloves, Kinect and webcam into {take} ...", err=True)
        run(take, devices, seconds, on_status=LiveStatus())
    click.echo(rawtake.render_take(rawtake.describe_take(rawtake.read_take(take))))
    click.echo("solving (body, hands, face), filtering (Butterworth 6 Hz), enforcing joint limits ...", err=True)
    motion = solve_and_process(take, filter_method="butterworth", limits=True)
    written = []
    for name in ("take.anim", "take.bvh", "take.usda"):
        formats.write(out_dir / name, motion)
        written.append(out_dir / name)
    written.append(pv.contact_sheet(motion, out_dir / "preview.png"))
    for p in written:
        click.echo(f"wrote {p}")
    click.echo(render(describe(formats.read(out_dir / "take.usda"))))


@cli.command(short_help="Describe an animation file.")
@click.argument("path", type=click.Path(exists=True, path_type=Path))
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object instead of text.")
@click.option("--scale", type=click.FloatRange(min=0, min_open=True), help="Metres per unit of a BVH file.")
def info(path, as_json, scale):
    """Describe an animation file: format, joints, frames, duration, frame rate,
    units, groups with their tracked fraction, and any warnings; or a raw take
    directory: each stream's samples, measured rate, gaps, drops and errors.

    \b
    Examples:
      mocap info take.bvh
      mocap info take.usda --json
      mocap info take01/
    """
    from mocap_cli.describe import describe, render

    if path.is_dir():
        from formats import rawtake

        from mocap_cli.solve.glove import stream_gestures

        take = rawtake.read_take(path)
        facts = rawtake.describe_take(take)
        lines = []
        for name, stream in take.streams.items():
            if stream.kind == "glove5dt" and stream.payloads and stream.layout.get("report") == 64:
                g = stream_gestures(stream)
                facts["streams"][name]["gestures"] = g
                lines.append(f"{name} gestures (SDK numbers, -1 none): "
                             + ", ".join(f"{k}: {v}" for k, v in sorted(g.items())))
        click.echo(json.dumps(facts, indent=2) if as_json else "\n".join([rawtake.render_take(facts), *lines]))
        return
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
