"""A whole raw take to one Motion of the thesis performer."""

from __future__ import annotations

import contextlib

import numpy as np

from formats import rawtake, skeletons
from formats import rotations as rot
from formats.motion import forward_kinematics
from mocap_cli.solve import glove as glove_solver
from mocap_cli.solve import kinect as kinect_solver
from mocap_cli.errors import InputError
from mocap_cli.solve.lens import field_of_view
from mocap_cli.solve.timeline import merge, stream_times, uniform

PER_SAMPLE = ("skeleton", "gestures", "pixels", "found", "camera_positions", "states", "image_positions",
              "image_states")  # too big for metadata


NOMINAL_TOLERANCE = 0.01  # a measured rate this close to a whole number of Hz is that rate (30.003 -> 30)


def nominal_rate(measured: float) -> float:
    """The device's nominal rate behind a measured one: the nearest whole number of Hz when
    within ``NOMINAL_TOLERANCE``, else the measured rate to the millihertz."""
    whole = round(measured)
    return float(whole) if whole and abs(measured - whole) <= NOMINAL_TOLERANCE * whole else round(measured, 3)


def to_origin(motion):
    """The performer moved (a turn about Y and a shift) so that in the first frame its
    SpineBase is above the origin, it faces +Z (from its hip line) and its lowest body
    joint is on the floor (y = 0). Every frame gets the same move."""
    sk = motion.skeleton
    if not motion.frames or not {"SpineBase", "HipLeft", "HipRight"} <= set(sk.names):
        return motion
    _, wp = forward_kinematics(sk.parents, motion.rotations[:1], motion.translations[:1])  # the first frame
    hips = wp[0, sk.index("HipLeft")] - wp[0, sk.index("HipRight")]
    facing = np.cross(hips, [0.0, 1.0, 0.0])  # the performer's left is +X when it faces +Z
    turn = rot.between(np.array([facing[0], 0.0, facing[2]]), np.array([0.0, 0.0, 1.0]))
    base = rot.apply(turn, wp[0, sk.index("SpineBase")])
    floor = rot.apply(turn, wp[0, motion.groups["body"]])[:, 1].min()
    shift = np.array([-base[0], -floor, -base[2]])
    rots, trans = motion.rotations.copy(), motion.translations.copy()
    for r in np.flatnonzero(sk.parents < 0):
        rots[:, r] = rot.mul(turn, rots[:, r])
        trans[:, r] = rot.apply(turn, trans[:, r]) + shift
    return motion.replace(rotations=rots, translations=trans, meta={**motion.meta, "origin": "first frame"})


@contextlib.contextmanager
def _silent(_label, _total):
    yield lambda done: None


def body_track(stream, times, how: str, device: dict, height: float | None, progress=None, fov: float | None = None,
               mirrored: bool | None = None, model: str = "full", rate: float | None = None):
    """The body track of ``stream`` solved as ``how`` says (``body_source``); ``progress``
    hears of the video frames done; ``fov``: a webcam's horizontal field of view (degrees;
    default the one the take keeps for it); ``mirrored``: its frames are mirrored (default:
    what the take says, ``is_mirrored``); ``model``: MediaPipe's landmark model for video
    (``pose.MODELS``); ``rate``: how many times a second at most it looks for the landmarks
    (None: at every frame; ``body_video.stride``)."""
    if how == "sdk":
        return kinect_solver.solve(stream, times)
    if how == "vmc":
        from formats import skeletons
        from mocap_cli.solve import vmc_body

        return vmc_body.solve(stream, times, skeletons.performer())
    from mocap_cli.solve import body_video

    if how == "rgbd":
        if "camera" not in device:
            raise InputError(f"{stream.name}: the take holds no camera parameters for its colour + depth frames "
                             "(recorded by an older version?): its body cannot be solved")
        return body_video.rgbd_track(stream, times, device["camera"], progress=progress, model=model,
                                      rate=rate)
    if fov is None:
        fov, source = kept_lens(device, stream.name)
    else:
        source = "given"
    return body_video.webcam_track(stream, times, height=height, progress=progress, fov=fov, fov_source=source,
                                   mirrored=is_mirrored(device, mirrored), model=model, rate=rate)


def kept_lens(device: dict, name: str) -> tuple[float | None, str]:
    """The webcam's horizontal field of view (degrees) the take keeps (``record --fov``, or the
    file's own metadata) and where it came from; (None, "given") when it keeps none. A value that
    is not one (a take.json someone else wrote) is an ``InputError``."""
    value = device.get("fov_deg")
    if value is None:
        return None, "given"
    try:
        if isinstance(value, bool):
            raise ValueError(f"{value!r}: expected degrees of horizontal field of view (1 to 179)")
        fov = field_of_view(value)
    except ValueError as e:
        raise InputError(f"{name}: the take's fov_deg {e}; --fov DEG|CAMERA sets it") from None
    source = device.get("fov_source")
    return fov, source if isinstance(source, str) else "given"


def is_mirrored(device: dict, given: bool | None) -> bool:
    """Whether a webcam's frames are its mirror image: ``given`` (``solve --mirrored``), else what
    the take keeps for the device (``record --mirrored``), else not."""
    return device.get("mirrored") is True if given is None else bool(given)


def body_source(take, body: str = "auto") -> tuple[str | None, str | None]:
    """(stream name, how) of the take's body: ``sdk`` Kinect body frames, ``rgbd`` Kinect
    colour + depth, ``vmc`` a VMC performer's bones, ``webcam`` video; ``body`` is auto,
    kinect, webcam, vmc or none."""
    if body == "none":
        return None, None
    have = {kind: [n for n, s in take.streams.items() if s.kind == kind and len(s.payloads)]
            for kind in ("kinect2", "kinect2-raw", "webcam", "vmc")}
    choices = {"kinect": [("kinect2", "sdk"), ("kinect2-raw", "rgbd")], "webcam": [("webcam", "webcam")],
               "vmc": [("vmc", "vmc")],
               "auto": [("kinect2", "sdk"), ("kinect2-raw", "rgbd"), ("vmc", "vmc"), ("webcam", "webcam")]}[body]
    for kind, how in choices:
        if have[kind]:
            return have[kind][0], how
    if body != "auto":
        raise InputError(f"--body {body}: the take has no {({'kinect': 'Kinect', 'vmc': 'VMC'}).get(body, body)} stream")
    return None, None


def solve_take(path, fps: float | None = None, offsets: dict | None = None, calibration=None,
               hand_model=None, face: bool = True, face_model=None, progress=None, body: str = "auto",
               height: float | None = None, allow_outside: bool = False, fov: float | None = None,
               mirrored: bool | None = None, pose_model: str = "full", pose_rate: float | None = None):
    """Solve every stream of the take at ``path`` and merge them on one timeline.

    ``fps``: output rate (default: the body stream's measured rate, else 30).
    ``offsets``: seconds added to a stream's times, by stream name or kind
    (``{"glove": -0.012}`` shifts every glove). ``calibration``: ``glove.Calibration``s by
    hand, as ``Calibration.load`` gives (default: each glove from its own range).
    ``face``: solve webcam streams into face landmarks (dlib, or OpenCV's
    FacemarkLBF with the model file ``face_model``). ``body``: where the body comes
    from (``body_source``); ``height``: the performer's, for a webcam body (metres).
    ``progress(label, total)``: a context yielding ``update(done)`` for each long video
    step (``mocap_cli.progress.progress``); None: silent. ``allow_outside``: stream files
    may lie outside the take directory. ``fov``: the webcam's horizontal field of view
    (degrees; default the one ``record --fov`` kept, else estimated from the person, else
    ``lens.FOV_DEG``). ``mirrored``: the webcam's frames are its mirror image (a Kinect SDK's
    colour frames; default what the take says). ``pose_model``: MediaPipe's landmark model for
    a body from video (``pose.MODELS``); ``pose_rate``: how many times a second at most it looks
    for landmarks (default every frame; those between are interpolated).
    """
    take = rawtake.read_take(path, allow_outside)
    offsets = offsets or {}
    bars = progress or _silent
    devices = take.manifest.get("devices", {})
    tracks, info = [], {}
    warnings = [f"{path}: stream {name} skipped, {problem}" for name, problem in take.problems.items()]
    skeleton = skeletons.performer()
    body_span = None

    def offset(name, kind):
        return float(offsets.get(name, offsets.get(kind.split("5dt")[0].rstrip("-"), offsets.get(kind, 0.0))))

    body_name, how = body_source(take, body)
    if body_name is not None:
        stream = take.streams[body_name]
        times, clock = stream_times(stream, offset(body_name, stream.kind))
        try:
            with bars("solving the body", len(stream.payloads)) as update:
                track = body_track(stream, times, how, devices.get(body_name, {}),
                                   height or take.manifest.get("performer", {}).get("height_m"), update, fov,
                                   mirrored, pose_model, pose_rate)
        except ImportError as e:  # the pose extra is missing: the rest still solves
            if body != "auto":
                raise InputError(f"{body_name}: {e}") from None
            warnings.append(f"{body_name}: no body: {e}")
        else:
            skeleton = track.meta["skeleton"]
            if "image_positions" in track.meta:  # what the camera saw, kept beside the body solved from it
                from mocap_cli.solve import body_video

                skeleton = skeletons.with_image(skeleton)
                tracks.append(body_video.image_track(track, skeleton))
            # the depth hangs on the lens: say whose, unless the user gave it
            if how == "webcam" and not track.meta["fov_source"].startswith("given"):
                warnings.append(f"{body_name}: the lens taken as {track.meta['fov_deg']:.0f} degrees horizontal, "
                                f"{track.meta['fov_source']}; --fov DEG|CAMERA sets it")
            body_span = (track.times[0], track.times[-1], len(track.times))
            tracks.append(track)
            info[body_name + ("-body" if how == "webcam" else "")] = {
                "clock": clock, "body": how, **{k: v for k, v in track.meta.items() if k not in PER_SAMPLE}}
    loader = None  # started after the body, whose pose workers may be forked (no thread may run then)
    if face and not face_model and any(s.kind == "webcam" and s.payloads for s in take.streams.values()):
        from mocap_cli.solve.face import preload

        loader = preload()  # the face model loads while the gloves are solved
    for name, stream in take.streams.items():
        if not len(stream.payloads) or stream.kind in ("kinect2", "kinect2-raw", "vmc"):
            continue
        if stream.kind not in (*glove_solver.GLOVE_KINDS, "webcam"):
            warnings.append(f"{path}: stream {name} skipped: its kind {stream.kind!r} is none this version solves "
                            "(5DT gloves, Kinect, webcam)")
            continue
        times, clock = stream_times(stream, offset(name, stream.kind))
        if stream.kind in glove_solver.GLOVE_KINDS:
            drives = devices.get(name, {}).get("drives_hand")
            track = glove_solver.solve(stream, times, drives, calibration, hand_model, skeleton)
        elif stream.kind == "webcam" and face:
            from mocap_cli.solve import face as face_solver

            if loader is not None:
                loader.join()  # no thread may be running when the face workers are forked
            try:
                with bars("solving the face", len(stream.payloads)) as update:
                    track = face_solver.solve(stream, times, skeleton, face_model, progress=update,
                                              mirrored=is_mirrored(devices.get(name, {}), mirrored))
            except ImportError as e:  # the face extra is not installed: the rest still solves
                warnings.append(f"{name}: face landmarks skipped: {e}")
                continue
        else:
            continue
        tracks.append(track)
        info[name] = {"clock": clock, **{k: v for k, v in track.meta.items() if k not in PER_SAMPLE}}
    if not tracks:
        raise InputError(f"{path}: no stream this version can solve (Kinect body frames or colour + depth, "
                         "5DT gloves, webcam)" + (f"; {warnings[-1]}" if warnings else ""))
    if body_span is not None:
        start, end, n = body_span
        rate = fps or nominal_rate((n - 1) / (end - start) if end > start else 30.0)
    else:
        start = min(t.times[0] for t in tracks)
        end = max(t.times[-1] for t in tracks)
        rate = fps or 30.0
    rate = float(rate)
    times = uniform(start, end, rate)
    motion = merge(tracks, times, skeleton)
    left_out = {"face"} if not face else set()  # asked for (--face none): nothing to warn of
    left_out |= {"body", "image"} if body == "none" else set()
    for group, idx in motion.groups.items():
        if motion.frames and group not in left_out and not (motion.confidence[:, idx] > 0).any():
            warnings.append(f"{path}: the {group} is untracked in every frame (no stream drives it)")
    motion.meta.update({"format": "take", "source": str(path), "fps": rate, "units": "m", "warnings": warnings,
                        "solve": info})
    motion.times = motion.times - start  # seconds from the start of the body stream
    motion.meta["start_host_s"] = float(start)
    return motion
