"""MediaPipe Pose (BlazePose, the ``pose`` extra) on colour frames, and its landmarks
lifted to 3-D with the Kinect's registered depth.

Per frame: the 33 landmarks in the image (normalised x, y), their visibility, and
MediaPipe's metric world landmarks (metres, origin between the hips, x to the image's
right, y down, z away from the camera). JPEG frames are decoded at half size (the
model looks at 256 x 256 anyway). With depth, each landmark is lifted: the depth pixels
that registration puts within ``PATCH`` colour pixels of it are gathered, their
nearest cluster (within ``CLUSTER`` mm of the nearest fifth) is the surface the
landmark is on, and its mean 3-D point (camera space) is the landmark's; a landmark
whose own spot shows the background, or with fewer than ``MIN_PIXELS`` depth pixels
near it, has no depth. Chunks of a long take run in worker processes.
"""

from __future__ import annotations

import contextlib
import dataclasses
import io
import warnings
from pathlib import Path

import numpy as np

from formats.atomic import quiet_native_output
from formats.errors import FormatError
from mocap_cli.errors import InputError
from mocap_cli.solve import model_registry
from mocap_cli.solve.workers import advance

LANDMARKS = ("nose", "left_eye_inner", "left_eye", "left_eye_outer", "right_eye_inner", "right_eye",
             "right_eye_outer", "left_ear", "right_ear", "mouth_left", "mouth_right", "left_shoulder",
             "right_shoulder", "left_elbow", "right_elbow", "left_wrist", "right_wrist", "left_pinky",
             "right_pinky", "left_index", "right_index", "left_thumb", "right_thumb", "left_hip", "right_hip",
             "left_knee", "right_knee", "left_ankle", "right_ankle", "left_heel", "right_heel",
             "left_foot_index", "right_foot_index")
# each landmark's mirror image: left and right swapped
MIRROR = np.array([LANDMARKS.index(n.replace("left", "#").replace("right", "left").replace("#", "right"))
                   for n in LANDMARKS])
TRACKED, INFERRED = 0.65, 0.4  # MediaPipe visibility from which a landmark counts as tracked, as inferred
PATCH = 14  # colour pixels (1920 x 1080) around a landmark whose depth pixels count
CELL = 8  # colour pixels per cell of the depth pixels' index
CLUSTER = 80.0  # mm
MIN_PIXELS = 3
FLOOR_BAND = (25, 90)  # colour pixels below a heel or toe where the floor is looked for
FEET = (29, 30, 31, 32)  # heels and toes
FLOOR_VISIBILITY = 0.8
PARALLEL_MIN_FRAMES = 120
# MediaPipe Pose's landmark models (its model_complexity 0, 1, 2): its wheel holds the full one; lite costs
# about 0.6x its CPU and its metric scale wanders more between frames (``bench/webcam_real.py --pose-model``)
MODELS = ("lite", "full", "heavy")
_RAN_HERE = False  # has this process run a MediaPipe graph itself


@dataclasses.dataclass
class Poses:
    """Landmarks of F frames: ``image`` (F, 33, 2) normalised, ``visibility`` (F, 33),
    ``world`` (F, 33, 3) MediaPipe's metres, ``found`` (F,); with depth, ``points`` (F, 33, 3)
    camera space (m), ``has_depth`` (F, 33), and ``floor`` (N, 3) points seen under the feet;
    ``looked`` (F,): the frames MediaPipe looked at (None: every one; the others interpolated)."""

    image: np.ndarray
    visibility: np.ndarray
    world: np.ndarray
    found: np.ndarray
    points: np.ndarray | None = None
    has_depth: np.ndarray | None = None
    floor: np.ndarray | None = None
    looked: np.ndarray | None = None

    @property
    def measured(self) -> np.ndarray:
        """(F,) The frames whose landmarks MediaPipe found itself, not interpolated ones."""
        return self.found if self.looked is None else self.found & self.looked

    @staticmethod
    def join(parts: list) -> "Poses":
        def cat(name):
            values = [getattr(p, name) for p in parts]
            return None if values[0] is None else np.concatenate(values)

        return Poses(*(cat(f.name) for f in dataclasses.fields(Poses)))


def unmirrored(poses: Poses) -> Poses:
    """The landmarks of a mirrored video (a Kinect SDK's colour frames, a selfie view) as
    the camera saw the person: each landmark's image x flipped (1 - x) and its world x
    negated, and left and right swapped (MediaPipe took the mirror image for a person)."""
    return dataclasses.replace(poses, image=poses.image[:, MIRROR] * np.array([-1.0, 1.0]) + np.array([1.0, 0.0]),
                               visibility=poses.visibility[:, MIRROR],
                               world=poses.world[:, MIRROR] * np.array([-1.0, 1.0, 1.0]))


def mediapipe():
    """The mediapipe package, or an ImportError saying which extra to install."""
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            import mediapipe as mp
    except ImportError:
        raise ImportError("a body from colour video needs the pose extra: pip install 'mocap-cli[pose]' "
                          "(MediaPipe 0.10.14)") from None
    return mp


def _decode(jpeg: bytes):
    import cv2

    return cv2.imdecode(np.frombuffer(jpeg, np.uint8), cv2.IMREAD_REDUCED_COLOR_2)


def model_path(model: str) -> Path:
    """Where MediaPipe keeps the landmark model ``model`` (one of ``MODELS``): its own package folder."""
    return Path(mediapipe().__file__).parent / "modules" / "pose_landmark" / f"pose_landmark_{model}.tflite"


def ensure_model(model: str, note=None) -> None:
    """Make sure the landmark model ``model`` is where MediaPipe looks for it: the full one
    comes in its wheel; the others are downloaded once into its own folder (``note`` hears that
    they are), from the npm registry's pinned package (``model_registry``), else by MediaPipe's
    own download; one that cannot be had is an ``InputError`` saying where the file goes."""
    path = model_path(model)
    if path.exists():
        return
    from mediapipe.python.solutions import download_utils

    if note:
        note(f"downloading MediaPipe's {model} pose model into {path.parent} (once; the npm registry's "
             f"{model_registry.PACKAGE} {model_registry.VERSION}, {model_registry.SIZE_MB} MB)")
    reasons = []
    try:
        model_registry.fetch(path.name, path)
        return
    except (OSError, ValueError, FormatError) as e:
        reasons.append(f"{model_registry.tarball_url()}: {e}")
    try:
        with contextlib.redirect_stdout(io.StringIO()):  # its own "Downloading model to ..." line
            download_utils.download_oss_model(f"mediapipe/modules/pose_landmark/{path.name}")
        return
    except (OSError, ValueError) as e:
        path.unlink(missing_ok=True)  # nothing half-written stays for the next run to trust
        reasons.append(f"MediaPipe's own download: {e}")
    raise InputError(f"--pose-model {model}: MediaPipe's {path.name} is not installed and could not be "
                     f"downloaded ({'; '.join(reasons)}); put the file in {path.parent}, or use --pose-model "
                     "full (its wheel's)") from None


def tracker(model: str = "full"):
    """A MediaPipe Pose graph for a video with the landmark model ``model`` (``MODELS``; each
    frame's person searched where the last frame's was; close it after use); this process is
    marked as one that ran MediaPipe."""
    global _RAN_HERE
    _RAN_HERE = True  # (in a worker, only the worker is marked)
    return mediapipe().solutions.pose.Pose(static_image_mode=False, model_complexity=MODELS.index(model),
                                           smooth_landmarks=True, min_detection_confidence=0.5,
                                           min_tracking_confidence=0.5)


def landmarks_of(graph, jpeg: bytes):
    """One JPEG frame's landmarks from ``tracker()``'s graph: image (33, 2) normalised,
    visibility (33,) and world (33, 3) metres, or None when no person is found."""
    import cv2

    image = _decode(jpeg)
    if image is None:
        return None
    result = graph.process(cv2.cvtColor(image, cv2.COLOR_BGR2RGB))
    if result.pose_landmarks is None:
        return None
    seen = result.pose_landmarks.landmark
    return (np.array([(p.x, p.y) for p in seen]), np.array([p.visibility for p in seen]),
            np.array([(p.x, p.y, p.z) for p in result.pose_world_landmarks.landmark]))


def seen_feet(visibility: np.ndarray) -> list[int]:
    """The heels and toes (landmark indices) clearly seen in a frame (``visibility`` (33,)):
    where the floor is looked for under them."""
    return [i for i in FEET if visibility[i] >= FLOOR_VISIBILITY]


def looked_at(frames: int, every: int) -> np.ndarray:
    """The frames (indices) MediaPipe looks at when it looks at one in ``every``: the first of
    each ``every`` and the last (so that none at the end is left without a later one)."""
    return np.unique(np.r_[np.arange(0, frames, every), frames - 1]) if frames else np.zeros(0, dtype=int)


def fill_between(poses: Poses, a: int, b: int) -> None:
    """Between the looked-at frames ``a`` and ``b`` of ``poses``, when both found the person,
    each frame given the straight line (by time) between their image, visibility and world
    landmarks, and found, in place; next to a look that found nobody, nothing is made up."""
    if b - a < 2 or not (poses.found[a] and poses.found[b]):
        return
    t = (np.arange(a + 1, b) - a) / (b - a)
    for name in ("image", "visibility", "world"):
        v = getattr(poses, name)
        shape = (-1,) + (1,) * (v.ndim - 1)
        v[a + 1:b] = v[a] + t.reshape(shape) * (v[b] - v[a])
    poses.found[a + 1:b] = True


def _estimate(records, depth_of, camera, model: str = "full", every: int = 1) -> Poses:
    """Landmarks of ``records`` (JPEG bytes, or records ``depth_of`` splits into JPEG and
    depth) in this process, by the landmark model ``model``, MediaPipe looking at one frame
    in ``every`` (``looked_at``; the frames up to each look interpolated, ``fill_between``, as it
    comes, and each lifted by its own depth)."""
    F = len(records)
    out = Poses(np.zeros((F, 33, 2)), np.zeros((F, 33)), np.zeros((F, 33, 3)), np.zeros(F, dtype=bool))
    looked = looked_at(F, every)
    out.looked = np.isin(np.arange(F), looked)
    lift = Lifter(camera) if depth_of is not None else None
    if lift is not None:
        out.points, out.has_depth, floor = np.zeros((F, 33, 3)), np.zeros((F, 33), dtype=bool), []
    with quiet_native_output(), warnings.catch_warnings():
        warnings.simplefilter("ignore")
        graph = tracker(model)
        try:
            for k, f in enumerate(looked):
                found = landmarks_of(graph, depth_of(records[f])[0] if depth_of is not None else records[f])
                if found is not None:
                    out.found[f] = True
                    out.image[f], out.visibility[f], out.world[f] = found
                first = looked[k - 1] + 1 if k else 0  # the frames this look completes
                if k:
                    fill_between(out, looked[k - 1], f)
                for g in range(first, f + 1) if lift is not None else ():
                    if out.found[g]:  # the floor from every fifth frame, under the feet it shows
                        feet = seen_feet(out.visibility[g]) if g % 5 == 0 else []
                        out.points[g], out.has_depth[g], under = lift(out.image[g], depth_of(records[g])[1], feet)
                        floor.append(under)
                advance(int(f + 1 - first))
        finally:
            graph.close()
    if lift is not None:
        out.floor = np.concatenate(floor) if floor else np.zeros((0, 3))
    return out


class Lifter:
    """Landmarks of one frame to camera space through its registered depth.

    A depth pixel at depth z lands at colour (base_u + fx * shift_m / z, base_v): its
    base position does not depend on the depth, so the pixels are indexed once by
    base cell, and a landmark's candidates are the cells from which a depth in
    ``DEPTHS`` can bring a pixel within ``PATCH`` of it."""

    DEPTHS = (400.0, 9000.0)  # mm

    def __init__(self, camera):
        from devices import kinect_camera as cam

        self.reg = reg = cam.Registration(cam.ir_from(camera["ir"]), cam.color_from(camera["color"]))
        self.size = np.array([cam.COLOR_SHAPE[1], cam.COLOR_SHAPE[0]], dtype=np.float64)
        self.cols = int(np.ceil(self.size[0] / CELL)) + 64
        self.base_u = reg.rx * reg.color.fx + reg.color.cx
        self.base_v = reg.ry
        self.gain = reg.color.fx * reg.color.shift_m  # u = base_u + gain / z
        cell = self._cell(self.base_u, self.base_v)
        self.order = np.argsort(cell, kind="stable")
        self.cells = cell[self.order]

    def _cell(self, u, v):
        return np.floor(v / CELL).astype(np.int64) * self.cols + np.floor(u / CELL).astype(np.int64) + 32

    def near(self, z, x, y, radius):
        """Flat indices of the depth pixels (depth > 0) whose colour position is within
        ``radius`` of (x, y), and their distance from it (the larger of |du| and |dv|)."""
        u0 = x - self.gain / self.DEPTHS[0] - radius
        u1 = x - self.gain / self.DEPTHS[1] + radius
        rows = range(int((y - radius) // CELL), int((y + radius) // CELL) + 1)
        first, last = int(u0 // CELL) + 32, int(u1 // CELL) + 32  # as _cell does, for one row at a time
        parts = [self.order[np.searchsorted(self.cells, r * self.cols + first):
                            np.searchsorted(self.cells, r * self.cols + last, side="right")] for r in rows]
        idx = np.concatenate(parts) if parts else np.zeros(0, dtype=np.int64)
        zi = z[idx]
        idx, zi = idx[zi > 0], zi[zi > 0]
        off = np.maximum(np.abs(self.base_u[idx] + self.gain / zi - x), np.abs(self.base_v[idx] - y))
        keep = off <= radius
        return idx[keep], off[keep]

    def __call__(self, image_xy: np.ndarray, depth: np.ndarray, floor_from=()):
        z = self.reg.undistorted(depth)
        px = image_xy * self.size
        points, ok = np.zeros((len(px), 3)), np.zeros(len(px), dtype=bool)
        for i, (x, y) in enumerate(px):
            idx, off = self.near(z, x, y, PATCH)
            if len(idx) < MIN_PIXELS:
                continue
            zs = z[idx]
            front = np.partition(zs, len(zs) // 5)[len(zs) // 5]
            surface = idx[zs <= front + CLUSTER]
            own = zs[off <= CELL / 2]  # what the landmark's own spot shows
            if len(surface) < MIN_PIXELS or (len(own) and np.median(own) > front + 2 * CLUSTER):
                continue
            points[i] = self.reg.points(z[surface], surface).mean(axis=0)
            ok[i] = True
        below = [self.near(z, px[i][0], px[i][1] + dy, PATCH)[0] for i in floor_from
                 for dy in range(FLOOR_BAND[0], FLOOR_BAND[1], CELL * 2)]
        idx = np.unique(np.concatenate(below)) if below else np.zeros(0, dtype=np.int64)
        return points, ok, self.reg.points(z[idx], idx)


def _chunk(records, depth_of, camera, model, every):
    return _estimate(records, depth_of, camera, model, every)


def estimate(records, depth_of=None, camera=None, workers: int | None = None, progress=None,
             model: str = "full", every: int = 1) -> Poses:
    """Landmarks of every frame: ``records`` JPEG frames, or (with ``depth_of`` splitting a
    record into JPEG and depth, and the ``camera`` parameters) Kinect colour + depth;
    ``progress(frames done)``; ``model``: the landmark model (``MODELS``); ``every``: MediaPipe
    looks at one frame in that many, the frames between are interpolated (``fill_between``)."""
    from mocap_cli.solve.workers import chunked

    mediapipe()  # a missing extra is said here, once
    ensure_model(model)  # before any worker starts, so that none downloads it
    # MediaPipe aborts when it starts in a fork of a process that has run a MediaPipe graph:
    # such a process solves in itself
    parts = chunked(_chunk, records, depth_of, camera, model, every, min_items=PARALLEL_MIN_FRAMES,
                    workers=1 if _RAN_HERE else workers, progress=progress)
    return Poses.join(parts)
