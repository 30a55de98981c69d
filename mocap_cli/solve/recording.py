"""A Kinect v2 body recording of another recorder (NTU RGB+D, KinectReader, Kinectron) to
one Motion of the thesis performer, by the same body solver as a take's body frames."""

from __future__ import annotations

from formats import bodies as recordings
from formats import skeletons
from formats.errors import FormatError
from mocap_cli.solve import kinect as kinect_solver
from mocap_cli.solve.take import nominal_rate
from mocap_cli.solve.timeline import merge, uniform


def solve_recording(path, person: int = 0, fps: float | None = None):
    """Person ``person`` of the recording at ``path`` (0: the one in most frames; ``Bodies.people``
    order) as the performer at ``fps`` (default: the recording's rate), times from its first frame.
    Body recordings hold no face, so the performer comes without its face landmarks."""
    rec = recordings.read(path)
    times, camera, states, orientations, floor = rec.person(person)
    if len(times) < 2:
        raise FormatError(path, f"person {person} is in {len(times)} frame; a solve needs two or more")
    who = rec.people()[person]
    track = kinect_solver.solve_positions(camera, states, floor, times, skeletons.performer(face=False),
                                          meta={"recorder": rec.meta["recorder"], "person": person, "id": who["id"]},
                                          orientations=orientations)
    warnings = list(rec.meta.get("warnings", []))
    others = len(rec.ids) - 1
    if others:
        warnings.append(f"{path}: {others + 1} people in the recording; solved person {person} (id {who['id']}, "
                        f"{who['frames']} frames); --person N solves another")
    rate = float(fps or nominal_rate(recordings.frame_rate(rec.times)[0]))
    return as_motion(track, times, rate, path, warnings, f"{rec.meta['recorder']} person {person}",
                     {"clock": rec.meta.get("clock")})


def as_motion(track, times, rate: float, source, warnings: list, take: str, body: dict):
    """A body ``track`` of a recording (samples at ``times``) as the performer at ``rate`` Hz,
    times from its first sample; ``body``: what the solve's metadata says of it besides the track's."""
    out = uniform(times[0], times[-1], rate)
    motion = merge([track], out, track.meta["skeleton"])
    info = {k: v for k, v in track.meta.items() if k not in ("skeleton",)}
    motion.meta.update({"format": "kinect-bodies", "source": str(source), "fps": rate, "units": "m",
                        "warnings": warnings, "solve": {"body": {**body, **info}}, "take": take})
    motion.times = motion.times - times[0]
    return motion


def solved(path, person: int = 0, fps: float | None = None):
    """``solve_recording`` moved to the origin and made engine-ready, as ``mocap solve`` and
    ``mocap batch`` write it."""
    from mocap_cli.solve.engine import ready
    from mocap_cli.solve.take import to_origin

    return ready(to_origin(solve_recording(path, person, fps)))


def is_recording(path) -> bool:
    """Whether ``path`` is a Kinect body recording ``solve_recording`` reads (by content)."""
    return recordings.sniff(path) is not None

