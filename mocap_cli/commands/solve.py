"""``mocap solve``: a raw take into animation of the thesis performer."""

from __future__ import annotations

import functools
import json
from pathlib import Path

import click

from mocap_cli.commands.common import (LENS_NAMES, POSE_MODELS, UserError, check_output, force_option, output_option,
                                       parsed_by, warn, write)
from mocap_cli.progress import progress

STREAM_KINDS = ("glove", "glove5dt", "kinect", "kinect2", "kinect2-raw", "webcam")
VIDEO_BAR_FRAMES = 300  # video frames from which solving them shows a bar (about 10 s of work)


def parse_offsets(values, take_dir: Path) -> dict[str, float]:
    """``glove=-0.012`` -> {"glove": -0.012}; a name must be a stream of the take or a kind."""
    from formats import rawtake

    names = set(rawtake.read_manifest(take_dir).get("streams", {})) if values else set()
    out = {}
    for v in values:
        name, sep, secs = v.partition("=")
        name = name.strip()
        try:
            out[name] = float(secs)
        except ValueError:
            sep = ""
        if not sep or out[name] != out[name] or abs(out[name]) > 10:
            raise click.BadParameter(f"{v!r}: expected NAME=SECONDS within 10 s, like glove=-0.012",
                                     param_hint="--offset")
        if name not in names and name not in STREAM_KINDS:
            known = ", ".join(sorted(names | set(STREAM_KINDS)))
            raise click.BadParameter(f"{v!r}: {name!r} is no stream of this take nor a kind ({known})",
                                     param_hint="--offset")
    return out


def load_hand_model(path: Path | None):
    from mocap_cli.solve.glove import HandModel

    if path is None:
        return None
    try:
        d = json.loads(path.read_text())
        model = HandModel(**d)
        if not isinstance(model.bend, dict) or not all(isinstance(v, (int, float)) for v in model.bend.values()):
            raise TypeError("bend must be an object of joint kind -> degrees")
        if not all(isinstance(v, (int, float)) for v in (model.spread, model.thumb_spread)):
            raise TypeError("spread and thumb_spread must be degrees")
    except (ValueError, TypeError) as e:
        raise UserError(f"{path}: expected a JSON hand model (bend, spread, thumb_spread): {e}") from None
    return model


def _field_of_view(value) -> float:
    """``--fov``: degrees of horizontal field of view, or a known camera's name."""
    from mocap_cli.solve.lens import field_of_view

    return field_of_view(value)


fov_option = parsed_by(_field_of_view)


def solve(take_dir: Path, fps=None, offsets=None, calibration=None, hand_model=None, face_model=None,
          origin: bool = True, body: str = "auto", height: float | None = None, allow_outside: bool = False,
          person: int = 0, face: bool = True, fov: float | None = None, mirrored: bool | None = None,
          pose_model: str = "full", pose_rate: float | None = None):
    """The solved take or Kinect body recording, or several of them fused (``take_dir`` a list;
    ``solve.fusion``), moved to the origin unless ``origin`` is False, engine-ready (``solve.engine.ready``), with a progress bar on long face work,
    its tracking per group and its warnings shown."""
    from mocap_cli.solve.engine import ready
    from mocap_cli.solve.take import to_origin

    if isinstance(take_dir, (list, tuple)):
        from mocap_cli.solve.fusion import solve_fused

        motion = solve_fused(take_dir, person, fps, allow_outside)
    elif take_dir.is_dir():
        from mocap_cli.solve.glove import Calibration
        from mocap_cli.solve.take import solve_take

        cal = Calibration.load(calibration) if calibration else None
        bars = functools.partial(progress, min_items=VIDEO_BAR_FRAMES)  # a bar per long video step, on a terminal
        motion = solve_take(take_dir, fps, offsets, cal, hand_model, face=face, face_model=face_model,
                            progress=bars, body=body, height=height, allow_outside=allow_outside, fov=fov,
                            mirrored=mirrored, pose_model=pose_model, pose_rate=pose_rate)
    else:
        from mocap_cli.solve.recording import solve_recording

        motion = solve_recording(take_dir, person, fps)
    motion = ready(to_origin(motion) if origin else motion)
    for group, share in motion.meta["tracking"].items():
        if (motion.confidence[:, motion.groups[group]] > 0).any():
            click.echo(f"{group}: {100 * share['tracked']:.1f} % tracked, {100 * share['inferred']:.1f} % inferred",
                       err=True)
    warn(motion)
    return motion


def several(sources, given: dict) -> None:
    """Refuse sources that cannot be fused, and the options of one take's other streams."""
    from mocap_cli.solve.recording import is_recording

    for source in sources:
        if not source.is_dir() and not is_recording(source):
            raise UserError(f"{source}: neither a take folder nor a Kinect body recording this version reads "
                            "(NTU RGB+D .skeleton, KinectReader CSV, Kinectron JSON); several sources fuse Kinect "
                            "bodies")
    single = {"--calibration": "calibration", "--save-calibration": "save_calibration", "--hand-model": "hand_model",
              "--offset": "offsets", "--face-model": "face_model", "--height": "height", "--fov": "fov",
              "--pose-rate": "pose_rate"}
    used = [flag for flag, name in single.items() if given[name]]
    used += [] if given["mirrored"] is None else ["--mirrored" if given["mirrored"] else "--not-mirrored"]
    used += [flag for flag, name, default in (("--body", "body", "auto"), ("--face", "face", "auto"),
                                              ("--pose-model", "pose_model", "full")) if given[name] != default]
    if used:
        raise UserError(f"{', '.join(used)}: for one take; several sources fuse their Kinect bodies only")


@click.command(short_help="Solve a raw take or Kinect body recordings into animation of the thesis performer.")
@click.argument("sources", metavar="SOURCE...", nargs=-1, required=True, type=click.Path(exists=True, path_type=Path))
@output_option
@click.option("--fps", type=click.FloatRange(min=0, min_open=True), help="Output rate (default: the body stream's).")
@click.option("--filter", "filter_method", type=click.Choice(["one-euro", "holt", "butterworth", "savgol"]),
              help="Filter the solved take (default parameters; use 'mocap filter' for others).")
@click.option("--limits", is_flag=True, help="Enforce the anatomical joint limits (as 'mocap limits' does).")
@click.option("--feet/--no-feet", default=None,
              help="Put the take on the floor its feet stand on and lock each standing foot where it landed "
                   "(as 'mocap feet' does), after --filter and --limits [default: on; off with "
                   "--keep-camera-space].")
@click.option("--calibration", type=click.Path(exists=True, dir_okay=False, path_type=Path),
              help="Glove calibration JSON (default: each glove's own range in the take).")
@click.option("--save-calibration", type=click.Path(dir_okay=False, path_type=Path),
              help="Write each glove's calibration from this take (a take of fists and flat hands).")
@click.option("--hand-model", type=click.Path(exists=True, dir_okay=False, path_type=Path),
              help='JSON {"bend": {"MCP": 90, ...}, "spread": 45, "thumb_spread": 60} in degrees.')
@click.option("--offset", "offsets", multiple=True, metavar="NAME=SECONDS",
              help="Latency offset of a stream or kind, e.g. glove=-0.012 or webcam=0.03.")
@click.option("--face-model", type=click.Path(exists=True, dir_okay=False, path_type=Path),
              help="An OpenCV FacemarkLBF model (lbfmodel.yaml) to use instead of dlib's predictor.")
@click.option("--body", type=click.Choice(["auto", "kinect", "webcam", "vmc", "none"]), default="auto",
              show_default=True,
              help="Where the body comes from: the Kinect (SDK body frames, or colour + depth through MediaPipe "
                   "Pose), the webcam (MediaPipe Pose, monocular: approximate depth), a VMC performer recorded "
                   "with --vmc-in, auto (the Kinect's body frames, else its colour + depth, else VMC, else "
                   "the webcam), or none (no body: the fingers and the face only).")
@click.option("--face", "face", type=click.Choice(["auto", "none"]), default="auto", show_default=True,
              help="The face from the webcam's frames (auto), or none (a take whose webcam is for the body only).")
@click.option("--height", type=click.FloatRange(min=0.5, max=2.5), metavar="METRES",
              help="The performer's height, which scales a webcam body (default: the take's, else 1.75).")
@click.option("--fov", callback=fov_option, metavar="DEG|CAMERA",
              help=f"The webcam's horizontal field of view: degrees or a known camera ({LENS_NAMES}); default "
                   "the take's (record --fov, or the file's metadata), else estimated from the person (a body seen to "
                   "the knees), else 65; solve says which.")
@click.option("--mirrored/--not-mirrored", default=None,
              help="The webcam's frames are its mirror image (a Kinect SDK's colour frames, as in NTU RGB+D; a "
                   "selfie view), or not [default: what the take says (record --mirrored), else not].")
@click.option("--pose-model", type=click.Choice(POSE_MODELS), default="full", show_default=True,
              help="MediaPipe Pose's landmark model for a body from video: full comes with it; lite costs about "
                   "0.75x its CPU, its pose nearly as good but the body placed far less well; heavy gives the best "
                   "pose (Human3.6M 68 mm against 88) at about 4x the CPU; either is downloaded once (41 MB, the "
                   "npm registry's @mediapipe/pose, else MediaPipe's own download).")
@click.option("--pose-rate", type=click.FloatRange(min=1), metavar="HZ",
              help="Look for the body's landmarks at most HZ times a second, the frames between interpolated: "
                   "about the CPU of one in every (fps / HZ) frames (default: every frame). At 10 Hz on a 30 fps "
                   "clip the heavy model's pose is as good as at every frame (NTU, Kinect truth) for about the "
                   "default's CPU; at 6 Hz it costs under 1 s of CPU per video second. A move between two looks "
                   "is lost.")
@click.option("--origin/--keep-camera-space", default=True, show_default=True,
              help="Put the performer's first-frame root above the origin, facing +Z, feet on the floor; or keep "
                   "what the sensor saw.")
@click.option("--allow-outside", is_flag=True,
              help="Let take.json name stream files outside the take directory: only for a take you trust.")
@click.option("--person", type=click.IntRange(min=0), default=0, show_default=True,
              help="Of a recording with several people, the one to solve: 0 is the one in most frames "
                   "('mocap info REC' lists them).")
@click.option("--report", is_flag=True,
              help="With several sources, print how they were fused: each one's time offset and drift, its "
                   "place and residual, left/right repairs and its share of each joint.")
@force_option
def command(sources, target, fps, filter_method, limits, feet, calibration, save_calibration, hand_model, offsets,
            face_model, body, face, height, fov, mirrored, pose_model, pose_rate, origin, allow_outside, person, report,
            force):
    """Turn SOURCE into joints of the thesis performer on one timeline. SOURCE is a
    take folder of 'mocap record' or a Kinect v2 body recording of another recorder
    (NTU RGB+D .skeleton, Microsoft KinectReader CSV, Kinectron JSON; known by content).

    Several SOURCEs are Kinects around one performance, each on its own machine and
    clock: they are aligned in time by the motion itself, placed in the first one's
    space from the performer (no board, no clapper), their left/right swaps repaired
    (a sensor the performer turns their back on swaps them) and fused joint by joint
    (tracked beats inferred, near beats far, a sensor in front beats one behind).

    A take's Kinect body frames (or Kinect colour + depth, or webcam video, through
    MediaPipe Pose: the 'pose' extra) drive the body, glove reports the fingers, webcam
    frames the 66 face landmarks (the 'face' extra). Device clocks are aligned to the
    host clock by a linear fit, so USB scheduling jitter does not become motion jitter.

    The output is engine-ready: the Root joint on the floor under the hips carrying
    the root motion, untracked joints held from their last tracked pose towards a
    neutral pose (the rest, arms hanging), continuous rotation curves, the feet on the
    floor and locked while they stand (--no-feet: as solved). The tracking of each
    group is printed, with a warning under 50 %.

    \b
    Examples:
      mocap solve take01 -o take01.anim
      mocap solve take01 -o take01.usdc --filter butterworth --limits
      mocap solve calib01 -o calib.bvh --save-calibration gloves.json
      mocap solve take01 -o take01.bvh --calibration gloves.json --offset glove=-0.012
      mocap solve rgbd01 -o rgbd01.fbx
      mocap solve webcam01 -o webcam01.bvh --body webcam --height 1.68
      mocap solve ntu01 -o ntu01.bvh --body webcam --fov kinect-v2 --mirrored --height 1.52
      mocap solve dance01 -o dance01.bvh --body webcam --pose-model heavy --pose-rate 10
      mocap solve S001C001P001R001A001.skeleton -o a001.fbx --person 1
      mocap solve front.csv left.csv right.csv -o fused.bvh --report
    """
    from formats import rawtake
    from formats.atomic import atomic_open
    from mocap_cli.solve.glove import calibration_json, take_calibrations
    from mocap_cli.steps import Feet, Filter, Limits, run

    feet = origin if feet is None else feet
    steps = ([Filter(filter_method)] if filter_method else []) + ([Limits()] if limits else []) + \
        ([Feet()] if feet else [])
    for source in sources:
        check_output(source, target, force)
    if len(sources) > 1:
        several(sources, locals())
        motion = run(steps, solve(list(sources), fps, origin=origin, allow_outside=allow_outside, person=person))
        if report:
            from mocap_cli.solve.fusion import render_report

            click.echo(render_report(motion.meta["solve"]["body"]["fusion"]))
        write(target, motion, force)
        return
    if report:
        raise UserError("--report: for several sources (it says how they were fused)")
    take_dir = sources[0]
    if not take_dir.is_dir():
        from mocap_cli.solve.recording import is_recording

        if not is_recording(take_dir):
            raise UserError(f"{take_dir}: neither a take folder nor a Kinect body recording this version reads "
                            "(NTU RGB+D .skeleton, KinectReader CSV, Kinectron JSON); 'mocap convert' reads "
                            "animation files")
        take_only = {"--calibration": calibration, "--save-calibration": save_calibration,
                     "--hand-model": hand_model, "--offset": offsets, "--face-model": face_model, "--height": height,
                     "--allow-outside": allow_outside, "--body": body != "auto", "--face": face != "auto",
                     "--fov": fov is not None, "--mirrored": mirrored is True,
                     "--not-mirrored": mirrored is False, "--pose-model": pose_model != "full",
                     "--pose-rate": pose_rate is not None}
        used = [flag for flag, value in take_only.items() if value]
        if used:
            raise UserError(f"{take_dir}: {', '.join(used)}: for take folders; a body recording holds one "
                            "Kinect body")
    elif person:
        raise UserError(f"{take_dir}: --person is for body recordings of several people; a take's body is "
                        "its own performer")
    if save_calibration and save_calibration.exists() and not force:
        raise UserError(f"{save_calibration}: exists; pass --force to replace it")
    offsets = parse_offsets(offsets, take_dir)
    model = load_hand_model(hand_model)
    if face_model:
        from mocap_cli.solve.face import LBFLandmarker

        LBFLandmarker(face_model)  # a file that is not a model fails here, before any work
    if pose_model != "full":
        from mocap_cli.solve import pose

        pose.ensure_model(pose_model, note=lambda text: click.echo(text, err=True))  # before any work
    motion = run(steps, solve(take_dir, fps, offsets, calibration, model, face_model, origin, body, height,
                              allow_outside, person, face != "none", fov, mirrored, pose_model, pose_rate))
    if save_calibration:
        text = calibration_json(take_calibrations(rawtake.read_take(take_dir, allow_outside)))
        with atomic_open(save_calibration, replace=force) as fh:
            fh.write(text)
        click.echo(f"wrote the glove calibration {save_calibration}", err=True)
    write(target, motion, force)
