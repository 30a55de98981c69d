"""Webcam frames to the performer's 66 face landmarks.

Landmarks come from dlib's 68-point shape predictor (the ``face`` extra: its
model ships in face-recognition-models; the model's training data, iBUG
300-W, is for non-commercial use) or from OpenCV contrib's FacemarkLBF with
a model file the user gives. The face is detected once; after that each
frame's box is the previous landmarks' box, and detection runs again only
when the landmarks are lost (the box leaves the image, or the eyes' distance
jumps); the box is placed around the landmarks as dlib's detector frames a
face.
The 68 points become the thesis's 66 (inner-mouth corners 60 and 64
dropped); positions are taken relative to the eyes' midpoint, normalised by
the interocular distance (outer eye corners) and scaled to the performer's
face, image y up; confidence 1 where found, 0 where lost.
"""

from __future__ import annotations

import functools
import threading
from dataclasses import dataclass

import numpy as np

from formats import skeletons
from formats.atomic import quiet_native_output
from mocap_cli.errors import InputError
from mocap_cli.solve.track import Track

DROP_68 = (60, 64)
KEEP = np.array([i for i in range(68) if i not in DROP_68])
OUTER_EYES = (36, 45)  # outer eye corners in the 68-point set
# each of the 68 points' mirror image (iBUG 300-W's numbering): runs that the mirror reverses (the jaw, the
# brows, the nose's base, the lips' upper and lower halves, the eyes' corners and upper lids across the face),
# the eyes' lower lids; the nose's bridge is its own
_RUNS = ((0, 16), (17, 26), (31, 35), (48, 54), (55, 59), (60, 64), (65, 67))
MIRROR_68 = np.arange(68)
for _a, _b in _RUNS:
    MIRROR_68[_a:_b + 1] = np.arange(_b, _a - 1, -1)
MIRROR_68[36:40], MIRROR_68[42:46] = np.arange(45, 41, -1), np.arange(39, 35, -1)
MIRROR_68[[40, 41, 46, 47]] = [47, 46, 41, 40]
BOX = (np.array([-0.04, -0.09]), np.array([1.4, 1.4]))  # centre offset and size in eye distances
PARALLEL_MIN_FRAMES = 240  # shorter takes are solved in-process (starting workers costs about a second)
JUMP = 0.35  # a frame whose eye distance changes by more than this fraction counts as lost


@functools.cache
def dlib_predictor():
    """dlib's 68-point shape predictor, loaded once per process (about 0.6 s); worker
    processes forked after it is loaded share it."""
    try:
        import dlib
        import face_recognition_models
    except ImportError:
        raise ImportError("face landmarks need the face extra: pip install 'mocap-cli[face]' (dlib-bin and "
                          "face-recognition-models), or give an OpenCV LBF model with --face-model") from None
    return dlib.shape_predictor(face_recognition_models.pose_predictor_model_location())


def preload() -> threading.Thread:
    """Start loading the predictor in the background (while other streams are solved)."""
    def load():
        try:
            dlib_predictor()
        except ImportError:
            pass  # reported when the face is solved
    t = threading.Thread(target=load, name="load-face-model", daemon=True)
    t.start()
    return t


class DlibLandmarker:
    """dlib's 68-point shape predictor; faces found by OpenCV's Haar cascade (it loads in
    milliseconds), dlib's HOG detector only when that finds none."""

    def __init__(self):
        import cv2

        self.predictor = dlib_predictor()
        import dlib

        self._dlib = dlib
        self.cascade = cv2.CascadeClassifier(cv2.data.haarcascades + "haarcascade_frontalface_default.xml")
        self._hog = None

    def detect(self, gray):
        return search_small(gray, lambda g: cascade_box(self.cascade, g), SEARCH_WIDTHS) or \
            search_small(gray, self._hog_box, SEARCH_WIDTHS[:1])

    def _hog_box(self, gray):
        if self._hog is None:
            self._hog = self._dlib.get_frontal_face_detector()
        found = self._hog(gray, 1)
        if not len(found):
            return None
        r = max(found, key=lambda r: r.width() * r.height())
        return (r.left(), r.top(), r.right(), r.bottom())

    def fit(self, gray, box) -> np.ndarray:
        shape = self.predictor(gray, self._dlib.rectangle(*[int(v) for v in box]))
        return np.array([(p.x, p.y) for p in shape.parts()], dtype=np.float64)


class LBFLandmarker:
    """OpenCV contrib's FacemarkLBF with a user-supplied model, Haar cascade detection."""

    def __init__(self, model_path):
        import cv2

        self.cv2 = cv2
        self.facemark = cv2.face.createFacemarkLBF()
        try:
            with quiet_native_output((1, 2)):  # OpenCV prints "loading data from" on stdout
                self.facemark.loadModel(str(model_path))
                probe = self.fit(np.zeros((64, 64), dtype=np.uint8), (8, 8, 56, 56))  # a YAML of something else
            if probe is None or probe.shape != (68, 2):
                raise cv2.error("not a 68-point model")
        except cv2.error:
            raise InputError(f"{model_path}: expected an OpenCV FacemarkLBF 68-point model (lbfmodel.yaml); "
                             "OpenCV could not load it") from None
        self.cascade = cv2.CascadeClassifier(cv2.data.haarcascades + "haarcascade_frontalface_default.xml")

    def detect(self, gray):
        return search_small(gray, lambda g: cascade_box(self.cascade, g), SEARCH_WIDTHS)

    def fit(self, gray, box) -> np.ndarray:
        x0, y0, x1, y1 = box
        ok, shapes = self.facemark.fit(gray, np.array([[x0, y0, x1 - x0, y1 - y0]], dtype=np.int32))
        return shapes[0][0].astype(np.float64) if ok else None


SEARCH_WIDTHS = (640, 1280, None)  # a face is searched for in the frame shrunk to these widths (None: as it is)


def cascade_box(cascade, gray) -> tuple | None:
    """The largest face OpenCV's Haar ``cascade`` finds in ``gray``, as (x0, y0, x1, y1)."""
    found = cascade.detectMultiScale(gray, 1.1, 5)
    if not len(found):
        return None
    x, y, w, h = max(found, key=lambda r: r[2] * r[3])
    return (x, y, x + w, y + h)


def search_small(gray: np.ndarray, detect, widths) -> tuple | None:
    """``detect``'s box, searched in the frame shrunk to each of ``widths`` in turn (a near
    face in a 1080p frame costs what it does in a 640-wide one), scaled back to the frame."""
    import cv2

    h, w = gray.shape
    for width in widths:
        if width is None or w <= width:
            return detect(gray)
        scale = width / w
        box = detect(cv2.resize(gray, (width, max(1, round(h * scale))), interpolation=cv2.INTER_AREA))
        if box is not None:
            return tuple(float(v) / scale for v in box)
    return None


def box_around(pts: np.ndarray) -> tuple:
    """The box the predictor expects around a face with landmarks ``pts``: centred on them,
    ``BOX`` eye distances wide (dlib's detector frames faces about so)."""
    d = np.linalg.norm(pts[OUTER_EYES[0]] - pts[OUTER_EYES[1]])
    c = (pts.min(0) + pts.max(0)) / 2 + BOX[0] * d
    half = BOX[1] * d / 2
    return (*(c - half), *(c + half))


@dataclass
class Tracking:
    """Where the face was in the last frame: the predictor's box and the eye distance."""

    box: tuple | None = None
    iod: float | None = None


def track_frame(gray: np.ndarray, landmarker, state: Tracking) -> tuple[np.ndarray | None, int]:
    """The 68 image points (68, 2) of the face in one grey frame, or None, and how many
    detections that took: the face is searched for (once more when the last frame's box
    lost it) only when there is no box from the last frame. ``state`` is updated."""
    h, w = gray.shape
    detections = 0
    for _ in (0, 1):
        fresh = state.box is None
        if fresh:
            state.box = landmarker.detect(gray)
            detections += 1
            if state.box is None:
                return None, detections
        pts = landmarker.fit(gray, state.box)
        if fresh and pts is not None:  # fit again in the predictor's own framing of the face
            pts = landmarker.fit(gray, box_around(pts))
        d = np.linalg.norm(pts[OUTER_EYES[0]] - pts[OUTER_EYES[1]]) if pts is not None else 0.0
        inside = pts is not None and (pts.min(0) >= -0.1 * w).all() and (pts.max(0) <= 1.1 * np.array([w, h])).all()
        if inside and d > 5 and (state.iod is None or abs(d - state.iod) <= JUMP * state.iod):
            state.box, state.iod = box_around(pts), d  # the next frame's box
            return pts, detections
        state.box, state.iod = None, None  # lost: detect again (once) in this frame
    return None, detections


def landmarks(frames, landmarker) -> tuple[np.ndarray, np.ndarray, int]:
    """68 image points (F, 68, 2) per JPEG frame, found mask (F,), and detections run; each
    frame done is counted (``workers.advance``) for the progress of ``landmarks_parallel``."""
    from mocap_cli.solve.workers import advance

    import cv2

    n = len(frames)
    out = np.zeros((n, 68, 2))
    found = np.zeros(n, dtype=bool)
    state, detections = Tracking(), 0
    for f, jpeg in enumerate(frames):
        gray = cv2.imdecode(np.frombuffer(jpeg, np.uint8), cv2.IMREAD_GRAYSCALE)
        if gray is not None:
            pts, tried = track_frame(gray, landmarker, state)
            detections += tried
            if pts is not None:
                out[f], found[f] = pts, True
        advance()
    return out, found, detections


def _landmarks_of_chunk(frames, model_path):
    landmarker = LBFLandmarker(model_path) if model_path else DlibLandmarker()
    return landmarks(frames, landmarker)


def landmarks_parallel(frames, model_path=None, workers: int | None = None, progress=None):
    """``landmarks`` over contiguous chunks of the take in worker processes (each detects
    the face once at its start), for takes long enough to pay for starting them."""
    from mocap_cli.solve.workers import chunked

    if not model_path and len(frames) >= PARALLEL_MIN_FRAMES:
        dlib_predictor()  # load it before forking: the workers share it
    parts = chunked(_landmarks_of_chunk, frames, model_path, min_items=PARALLEL_MIN_FRAMES, workers=workers,
                    progress=progress)  # the frames each worker counts, as they are done
    return (np.concatenate([p[0] for p in parts]), np.concatenate([p[1] for p in parts]),
            sum(p[2] for p in parts))


def to_face_frame(points68: np.ndarray, skeleton) -> np.ndarray:
    """66 landmark positions (F, 66, 3) in the face root's frame (metres): relative to the eyes'
    midpoint, normalised by the interocular distance, at the performer's face's scale."""
    sk = skeleton
    face = sk.indices(skeletons.face_names())
    rest = sk.offsets[face]
    rest_eyes = rest[list(OUTER_EYES)]  # the same indices in the 66-point set (only 60 and 64 go)
    rest_mid = rest_eyes.mean(0)
    rest_iod = float(np.linalg.norm(rest_eyes[0] - rest_eyes[1]))
    p = points68[:, KEEP]
    eyes = points68[:, list(OUTER_EYES)]
    mid = eyes.mean(1, keepdims=True)
    iod = np.linalg.norm(eyes[:, 0] - eyes[:, 1], axis=-1)[:, None, None]
    norm = (p - mid) / np.where(iod > 0, iod, 1.0)
    out = np.zeros(p.shape[:2] + (3,))
    out[..., 0] = norm[..., 0]  # image right is the performer's left (+X), seen from the front
    out[..., 1] = -norm[..., 1]  # image y runs down
    return rest_mid + out * rest_iod


def solve(stream, times: np.ndarray, skeleton, model_path=None, progress=None, mirrored: bool = False) -> Track:
    """The face track of a webcam stream (``model_path``: an LBF model for OpenCV instead of dlib;
    ``mirrored``: the frames are the camera's mirror image, so each point is its mirror's, x flipped)."""
    pts, found, detections = landmarks_parallel(stream.payloads, model_path, progress=progress)
    face = skeleton.indices(skeletons.face_names())
    trans = to_face_frame(pts[:, MIRROR_68] * np.array([-1.0, 1.0]) if mirrored else pts, skeleton)
    trans[~found] = skeleton.offsets[face]
    rots = np.broadcast_to(skeleton.rest[face], (len(pts), len(face), 4)).copy()
    conf = np.repeat(found[:, None], len(face), axis=1).astype(np.float32)
    root = skeleton.index("FaceRoot")
    joints = np.concatenate([[root], face])
    rots = np.concatenate([np.broadcast_to(skeleton.rest[root], (len(pts), 1, 4)), rots], axis=1)
    trans = np.concatenate([np.broadcast_to(skeleton.offsets[root], (len(pts), 1, 3)), trans], axis=1)
    conf = np.concatenate([found[:, None].astype(np.float32), conf], axis=1)
    return Track(stream.name, times, joints, rots, conf, trans,
                 {"found_fraction": float(found.mean()) if len(found) else 0.0, "detections": detections,
                  "landmarker": "OpenCV FacemarkLBF" if model_path else "dlib 68-point", "pixels": pts,
                  "found": found})
