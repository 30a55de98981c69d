"""A whole raw take to one Motion of the thesis performer."""

from __future__ import annotations

from formats import rawtake
from formats import skeletons
from mocap_cli.solve import glove as glove_solver
from mocap_cli.solve import kinect as kinect_solver
from mocap_cli.errors import InputError
from mocap_cli.solve.timeline import merge, stream_times, uniform

PER_SAMPLE = ("skeleton", "gestures", "pixels", "found")  # solver results too big for the file's metadata


def solve_take(path, fps: float | None = None, offsets: dict | None = None, calibration=None,
               hand_model=None, face: bool = True, face_model=None, progress=None):
    """Solve every stream of the take at ``path`` and merge them on one timeline.

    ``fps``: output rate (default: the body stream's measured rate, else 30).
    ``offsets``: seconds added to a stream's times, by stream name or kind
    (``{"glove": -0.012}`` shifts every glove). ``calibration``: ``glove.Calibration``s by
    hand, as ``Calibration.load`` gives (default: each glove from its own range).
    ``face``: solve webcam streams into face landmarks (dlib, or OpenCV's
    FacemarkLBF with the model file ``face_model``).
    """
    take = rawtake.read_take(path)
    offsets = offsets or {}
    devices = take.manifest.get("devices", {})
    tracks, info = [], {}
    warnings = [f"{path}: stream {name} skipped, {problem}" for name, problem in take.problems.items()]
    skeleton = skeletons.performer()
    body_span = None

    def offset(name, kind):
        return float(offsets.get(name, offsets.get(kind.split("5dt")[0].rstrip("-"), offsets.get(kind, 0.0))))

    loader = None
    if face and not face_model and any(s.kind == "webcam" and s.payloads for s in take.streams.values()):
        from mocap_cli.solve.face import preload

        loader = preload()  # the face model loads while the body and the gloves are solved
    ordered = sorted(take.streams.items(), key=lambda kv: kv[1].kind != "kinect2")  # the body first
    for name, stream in ordered:
        if not len(stream.payloads):
            continue
        times, clock = stream_times(stream, offset(name, stream.kind))
        if stream.kind == "kinect2":
            track = kinect_solver.solve(stream, times)
            skeleton = track.meta["skeleton"]
            body_span = (track.times[0], track.times[-1], len(track.times))
        elif stream.kind == "glove5dt":
            drives = devices.get(name, {}).get("drives_hand")
            track = glove_solver.solve(stream, times, drives, calibration, hand_model, skeleton)
        elif stream.kind == "webcam" and face:
            from mocap_cli.solve import face as face_solver

            if loader is not None:
                loader.join()  # no thread may be running when the face workers are forked
            try:
                track = face_solver.solve(stream, times, skeleton, face_model, progress=progress)
            except ImportError as e:  # the face extra is not installed: the rest still solves
                warnings.append(f"{name}: face landmarks skipped: {e}")
                continue
        else:
            continue
        tracks.append(track)
        info[name] = {"clock": clock, **{k: v for k, v in track.meta.items() if k not in PER_SAMPLE}}
    if not tracks:
        raise InputError(f"{path}: no stream this version can solve (kinect2 body frames, 5DT gloves, webcam)")
    if body_span is not None:
        start, end, n = body_span
        rate = fps or ((n - 1) / (end - start) if end > start else 30.0)
    else:
        start = min(t.times[0] for t in tracks)
        end = max(t.times[-1] for t in tracks)
        rate = fps or 30.0
    rate = float(round(rate, 3))
    times = uniform(start, end, rate)
    motion = merge(tracks, times, skeleton)
    for group, idx in motion.groups.items():
        if motion.frames and not (motion.confidence[:, idx] > 0).any():
            warnings.append(f"{path}: the {group} is untracked in every frame (no stream drives it)")
    motion.meta.update({"format": "take", "source": str(path), "fps": rate, "units": "m", "warnings": warnings,
                        "solve": info})
    motion.times = motion.times - start  # seconds from the start of the body stream
    motion.meta["start_host_s"] = float(start)
    return motion
