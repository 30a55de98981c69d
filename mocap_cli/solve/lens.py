"""The webcam's lens: its horizontal field of view, given, known by a camera's name, read
from a photo's Exif or a movie's QuickTime metadata, or estimated from the person it filmed.

Degrees of horizontal field of view throughout; image coordinates in pixels from the
frame's centre, x to the right and y down (MediaPipe's axes, as its metric landmarks').
"""

from __future__ import annotations

import numpy as np

from mocap_cli.solve.pose import TRACKED, Poses

FOV_DEG = 65.0  # a webcam's horizontal field of view, when neither the take nor the user gives one


def _horizontal(diagonal_deg: float, width: float = 16.0, height: float = 9.0) -> float:
    """The horizontal field of view (degrees) of a ``width`` x ``height`` frame from its
    diagonal one (webcam vendors quote the diagonal, at 16:9)."""
    return float(np.degrees(2 * np.arctan(np.tan(np.radians(diagonal_deg) / 2) * width / np.hypot(width, height))))


# known cameras' horizontal fields of view, degrees: the Kinect v2's colour camera, and webcams
# from their makers' diagonal figures at 16:9 (a Brio at its widest setting)
LENSES = {"kinect-v2": 84.1, **{name: round(_horizontal(diagonal), 1) for name, diagonal in (
    ("logitech-c920", 78.0), ("logitech-c922", 78.0), ("logitech-c270", 55.0), ("logitech-brio", 90.0),
    ("lifecam-hd-3000", 68.5), ("razer-kiyo", 81.6))}}


FILM_DIAGONAL_MM = float(np.hypot(36.0, 24.0))  # 35 mm film's frame
HEAD_BYTES = 1 << 20  # of a photo read for its Exif and frame header (APP segments come first)
MOVIE_LENS_KEY = "com.apple.quicktime.camera.focal_length.35mm_equivalent"


def from_35mm(focal_35mm: float, width: int, height: int) -> float:
    """The horizontal field of view (degrees) of a ``width`` x ``height`` frame whose lens is
    ``focal_35mm`` in 35 mm film terms: the focal length that gives 36 x 24 mm film the same
    diagonal angle."""
    return _horizontal(np.degrees(2 * np.arctan(FILM_DIAGONAL_MM / 2.0 / focal_35mm)), width, height)


def from_metadata(path) -> tuple[float, str] | None:
    """The lens a file's own metadata gives, as (horizontal degrees, where it came from), or
    None: a JPEG photo's Exif FocalLengthIn35mmFilm, across the frame as it is shown (turned
    by its Exif orientation, as OpenCV decodes it); a movie's ``MOVIE_LENS_KEY`` (QuickTime
    ``mdta`` metadata, text such as "26" or "26.00mm"), across the frames OpenCV delivers."""
    from formats import exif

    try:
        with open(path, "rb") as f:
            head = f.read(HEAD_BYTES)
    except OSError:
        return None
    if head[:2] != b"\xff\xd8":
        return _movie_lens(path)
    tags = exif.lens_tags(head)
    if not tags.get("focal_35mm") or not tags.get("width") or not tags.get("height"):
        return None
    w, h = (tags["height"], tags["width"]) if tags.get("orientation", 1) >= 5 else (tags["width"], tags["height"])
    return (round(from_35mm(tags["focal_35mm"], w, h), 1),
            f"the file's Exif (FocalLengthIn35mmFilm {tags['focal_35mm']:g} mm)")


def _movie_lens(path) -> tuple[float, str] | None:
    import re

    import cv2

    from formats import qtmeta

    text = qtmeta.keys(path).get(MOVIE_LENS_KEY, "")
    number = re.match(r"\s*(\d+(?:\.\d*)?)", text)
    if not number or float(number[1]) <= 0:
        return None
    cap = cv2.VideoCapture(str(path))
    w, h = cap.get(cv2.CAP_PROP_FRAME_WIDTH), cap.get(cv2.CAP_PROP_FRAME_HEIGHT)
    cap.release()
    if w <= 0 or h <= 0:
        return None
    return (round(from_35mm(float(number[1]), w, h), 1),
            f"the file's QuickTime metadata (35 mm equivalent {text.strip()})")


def field_of_view(value) -> float:
    """Degrees of horizontal field of view from a number or a known camera's name (``LENSES``);
    ValueError saying what was expected."""
    if isinstance(value, str) and value.strip().lower() in LENSES:
        return LENSES[value.strip().lower()]
    try:
        deg = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{value!r}: expected degrees of horizontal field of view (1 to 179) or a known camera "
                         f"({', '.join(LENSES)})") from None
    if not 1.0 <= deg <= 179.0:
        raise ValueError(f"{value!r}: a horizontal field of view is 1 to 179 degrees")
    return deg


FOV_SEARCH = np.arange(20.0, 141.0, 1.0)  # degrees of horizontal field of view the person is tried under
FOV_SPREAD = 20.0  # degrees: the widest 90 % range of an estimate that is used
LENS_FRAMES = 300  # frames an estimate looks at, spread over the take
STANDING = [11, 12, 23, 24, 25, 26]  # the shoulders', hips' and knees' landmarks
BLOCK_S = 0.5  # seconds of frames resampled together (neighbouring frames' errors are alike)


def _fit_errors(f: float, u: np.ndarray, world: np.ndarray, use: np.ndarray) -> np.ndarray:
    """(K,) summed squared pixel errors of each frame's landmarks ``world`` (K, 33, 3), moved by
    the translation that best fits (linear least squares on the projection equations), through
    a lens of focal length ``f`` pixels onto ``u`` (K, 33, 2, from the image centre; weights ``use``)."""
    ux, uy = u[..., 0], u[..., 1]
    bx, by = ux * world[..., 2] - f * world[..., 0], uy * world[..., 2] - f * world[..., 1]
    n, sx, sy = use.sum(1), (use * ux).sum(1), (use * uy).sum(1)
    a = np.zeros((len(u), 3, 3))
    a[:, 0, 0] = a[:, 1, 1] = f * f * n
    a[:, 0, 2] = a[:, 2, 0] = -f * sx
    a[:, 1, 2] = a[:, 2, 1] = -f * sy
    a[:, 2, 2] = (use * (ux ** 2 + uy ** 2)).sum(1)
    b = np.stack([f * (use * bx).sum(1), f * (use * by).sum(1), -(use * (ux * bx + uy * by)).sum(1)], -1)
    p = world + np.linalg.solve(a, b[..., None])[..., 0][:, None]
    return (np.sum((f * p[..., :2] / np.maximum(p[..., 2:], 1e-3) - u) ** 2, -1) * use).sum(1)


def lens_from_person(poses: Poses, size, rate: float = 30.0) -> tuple[float, float, float] | None:
    """(degrees, low, high): the horizontal field of view of the camera that filmed ``poses``
    (frames ``size`` = (width, height) pixels), from the person. Each frame's metric world
    landmarks, placed where they fit best, are projected onto its image landmarks through
    each lens of ``FOV_SEARCH``; the perspective within the body (a near shoulder looks
    larger than a far hip by their depths' ratio) fixes the focal length, which the body's
    size cannot (so the performer's height plays no part). low-high: the 90 % range over
    resampled ``BLOCK_S`` blocks of frames. None when the take cannot tell: fewer than ten
    frames that show the body to the knees (shoulders, hips and knees) and twelve landmarks (a
    portrait's depths are MediaPipe's prior of a head, not a perspective), the best lens at the search's edge (a flat picture
    of a person fits any telephoto) or a range wider than ``FOV_SPREAD``."""
    w, h = size
    inside = np.all((poses.image >= 0.0) & (poses.image <= 1.0), axis=-1)
    use = ((poses.visibility >= TRACKED) & inside & poses.measured[:, None]).astype(np.float64)
    frames = np.flatnonzero((use.sum(1) >= 12) & np.all(use[:, STANDING] > 0, axis=1))
    if len(frames) < 10:
        return None
    frames = frames[np.unique(np.linspace(0, len(frames) - 1, min(LENS_FRAMES, len(frames))).round().astype(int))]
    u = poses.image[frames] * np.array([w, h]) - np.array([w / 2.0, h / 2.0])
    focal = (w / 2.0) / np.tan(np.radians(FOV_SEARCH) / 2.0)
    errors = np.array([_fit_errors(f, u, poses.world[frames], use[frames]) for f in focal])  # (lenses, K)
    best = int(np.argmin(errors.sum(1)))
    if best in (0, len(FOV_SEARCH) - 1):
        return None
    block = frames // max(int(round(BLOCK_S * rate)), 1)
    blocks = [np.flatnonzero(block == b) for b in np.unique(block)]
    rng = np.random.default_rng(0)
    picks = [np.concatenate([blocks[i] for i in rng.integers(0, len(blocks), len(blocks))]) for _ in range(200)]
    spread = FOV_SEARCH[[int(np.argmin(errors[:, p].sum(1))) for p in picks]]
    low, high = np.percentile(spread, [5, 95])
    if high - low > FOV_SPREAD:
        return None
    return float(FOV_SEARCH[best]), float(low), float(high)
