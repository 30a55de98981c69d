"""Stick-figure previews of a Motion with OpenCV: a contact sheet (PNG) or a video (MP4).

The view is from the front (the performer facing the viewer, its left on
the viewer's right), orthographic, framed on every drawn joint of the whole
take. Bones are lines (left side blue, right side red, trunk white: the side
from the joint's name, for any rig), joints dots scaled by confidence, face
landmarks small green dots with an enlarged inset of the face in the corner, a video
body's 2-D landmarks (group ``image``) yellow dots where the camera saw them.
"""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np

from formats import skeletons
from formats.atomic import atomic_open, atomic_path, quiet_native_output
from formats.errors import FormatError
from formats.motion import Motion
from mocap_cli import figure

BACKGROUND = (32, 32, 32)
COLOURS = {"left": (230, 150, 60), "right": (70, 80, 230), "centre": (235, 235, 235), "face": (90, 220, 120),
           "image": (60, 205, 255)}
TILE = (360, 480)  # width, height of one figure


CAPTION = 22  # pixels at the bottom of a tile kept for the time, below the figure
MARGIN = 10  # pixels around the figure


class Painter:
    """Draws frames of ``motion`` into images of ``size`` (w, h), framed on every drawn
    joint of the whole take (nothing clipped; carrier roots left out, ``figure``)."""

    def __init__(self, motion: Motion, size=TILE):
        self.motion, self.size = motion, size
        _, self.world = motion.world()
        sk = motion.skeleton
        face = set(motion.groups.get("face", []))
        self.face = np.array(sorted(j for j in face if sk.names[j].startswith("Face")), dtype=int)
        image = set(motion.groups.get("image", []))
        self.image = np.array(sorted(j for j in image if sk.names[j] != skeletons.IMAGE_ROOT), dtype=int)
        carried = figure.carriers(motion)
        self.bones = [(j, int(sk.parents[j]), figure.side(sk.names[j])) for j in range(len(sk))
                      if sk.parents[j] >= 0 and j not in face | image and int(sk.parents[j]) not in carried]
        drawn = sorted({j for b in self.bones for j in b[:2]} or set(range(len(sk))) - carried or {0})
        self.joints = [j for j in drawn if j not in face]
        lo, hi = figure.bounds(self.world, drawn)
        w, h = size
        room = (w - 2 * MARGIN, h - CAPTION - 2 * MARGIN)
        self.scale = min(room[0] / max(hi[0] - lo[0], 1e-6), room[1] / max(hi[1] - lo[1], 1e-6))
        self.centre = (lo[:2] + hi[:2]) / 2

    def _xy(self, p: np.ndarray) -> np.ndarray:
        w, h = self.size
        x = w / 2 + (p[..., 0] - self.centre[0]) * self.scale
        y = (h - CAPTION) / 2 - (p[..., 1] - self.centre[1]) * self.scale
        return np.stack([x, y], -1).round().astype(np.int32)

    def frame(self, f: int) -> np.ndarray:
        import cv2

        w, h = self.size
        img = np.full((h, w, 3), BACKGROUND, dtype=np.uint8)
        xy = self._xy(self.world[f])
        conf = self.motion.confidence[f]
        for j, p, side in self.bones:
            colour = COLOURS[side] if min(conf[j], conf[p]) > 0 else (90, 90, 90)
            cv2.line(img, tuple(map(int, xy[p])), tuple(map(int, xy[j])), colour, 2, cv2.LINE_AA)
        for j in self.joints:
            cv2.circle(img, tuple(map(int, xy[j])), 2 + int(2 * conf[j]),
                       COLOURS[figure.side(self.motion.skeleton.names[j])], -1, cv2.LINE_AA)
        for j in self.image[conf[self.image] > 0]:
            cv2.circle(img, tuple(map(int, xy[j])), 2, COLOURS["image"], -1, cv2.LINE_AA)
        if len(self.face) and conf[self.face].max() > 0:
            for j in self.face:
                cv2.circle(img, tuple(map(int, xy[j])), 1, COLOURS["face"], -1, cv2.LINE_AA)
            self._face_inset(img, f)
        t = self.motion.times[f] - self.motion.times[0]
        cv2.putText(img, f"{t:6.2f} s", (8, h - 7), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (200, 200, 200), 1, cv2.LINE_AA)
        return img

    def _face_inset(self, img, f):
        import cv2

        pts = self.world[f, self.face, :2]
        size = 110
        lo, hi = pts.min(0), pts.max(0)
        s = 0.8 * size / max(float(np.max(hi - lo)), 1e-6)
        c = (lo + hi) / 2
        x0, y0 = img.shape[1] - size - 6, 6
        cv2.rectangle(img, (x0, y0), (x0 + size, y0 + size), (60, 60, 60), -1)
        for p, ok in zip(pts, self.motion.confidence[f, self.face] > 0, strict=True):
            q = (int(x0 + size / 2 + (p[0] - c[0]) * s), int(y0 + size / 2 - (p[1] - c[1]) * s))
            cv2.circle(img, q, 2, COLOURS["face"] if ok else (90, 90, 90), -1, cv2.LINE_AA)


def contact_sheet(motion: Motion, path, count: int = 12, columns: int = 4, replace: bool = True) -> Path:
    """A PNG grid of ``count`` frames spread over the take."""
    import cv2

    painter = Painter(motion)
    frames = np.unique(np.linspace(0, motion.frames - 1, min(count, motion.frames)).round().astype(int))
    tiles = [painter.frame(f) for f in frames]
    rows = -(-len(tiles) // columns)
    blank = np.full_like(tiles[0], BACKGROUND)
    tiles += [blank] * (rows * columns - len(tiles))
    sheet = np.vstack([np.hstack(tiles[r * columns:(r + 1) * columns]) for r in range(rows)])
    ok, png = cv2.imencode(".png", sheet)
    if not ok:
        raise FormatError(path, "OpenCV could not encode the image")
    with atomic_open(path, "wb", replace=replace) as fh:
        fh.write(png.tobytes())
    return Path(path)


CODECS = (("avc1", "H.264"), ("mp4v", "MPEG-4 Part 2"))  # the first this OpenCV build can write wins


def video(motion: Motion, path, fps: float | None = None, replace: bool = True) -> tuple[Path, str]:
    """An MP4 of every frame (resampled to ``fps`` when given), written atomically: H.264
    where this OpenCV build encodes it, else MPEG-4 Part 2; returns the path and the
    codec's name. OpenCV's and FFmpeg's own messages stay off the terminal, and a failed
    write is one error."""
    import cv2

    if fps:
        motion = motion.resample(fps)
    painter = Painter(motion)
    with atomic_path(path, replace=replace) as tmp, quiet_native_output():
        for fourcc, codec in CODECS:
            writer = cv2.VideoWriter(str(tmp), cv2.VideoWriter_fourcc(*fourcc), motion.fps or 30.0, painter.size)
            if writer.isOpened():
                break
            writer.release()
        else:
            raise _video_failure(path, tmp, "OpenCV cannot write an MP4 video here")
        try:
            for f in range(motion.frames):
                writer.write(painter.frame(f))
        finally:
            writer.release()
        if not _playable(tmp, motion.frames):
            raise _video_failure(path, tmp, "OpenCV wrote an incomplete video; nothing was written")
    return Path(path), codec


def _video_failure(path, tmp, otherwise: str) -> FormatError:
    full = shutil.disk_usage(Path(tmp).parent).free < 1 << 20
    return FormatError(path, "the disk is full; nothing was written" if full else otherwise)


def _playable(path, frames: int) -> bool:
    """The video at ``path`` opens and holds ``frames`` frames."""
    import cv2

    cap = cv2.VideoCapture(str(path))
    try:
        return cap.isOpened() and int(cap.get(cv2.CAP_PROP_FRAME_COUNT)) == frames
    finally:
        cap.release()
