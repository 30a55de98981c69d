"""The Kinect v2's two cameras as libfreenect2 describes them, and depth pixels in 3-D.

libfreenect2 reports, per device, the IR (depth) camera's intrinsics with Brown
distortion (``fx fy cx cy k1 k2 k3 p1 p2``) and the colour camera's intrinsics with
the registration's parameters: a baseline term (``shift_m`` mm over ``shift_d``)
and two cubic polynomials in the depth camera's normalised coordinates
(``mx_*``/``my_*``, scaled by ``DEPTH_Q`` and ``COLOR_Q``). Its registration maps a
depth pixel of depth ``z`` mm to the colour image as::

    mx, my = (x - ir.cx) * DEPTH_Q, (y - ir.cy) * DEPTH_Q      (undistorted pixel x, y)
    rx = poly_x(mx, my) / (color.fx * COLOR_Q) - shift_m / shift_d
    ry = poly_y(mx, my) / COLOR_Q + color.cy
    u  = (rx + shift_m / z) * color.fx + color.cx,   v = ry

Camera space is the SDK's: metres, X to the sensor's left (as it looks out), Y up,
Z out of the sensor, so a depth pixel right of the centre has a negative X.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, fields

import numpy as np

DEPTH_Q, COLOR_Q = 0.01, 0.002199
DEPTH_SHAPE = (424, 512)
COLOR_SHAPE = (1080, 1920)
POLY = ("x0y0", "x1y0", "x0y1", "x2y0", "x0y2", "x1y1", "x3y0", "x0y3", "x2y1", "x1y2")


@dataclass(frozen=True)
class IrParams:
    fx: float
    fy: float
    cx: float
    cy: float
    k1: float = 0.0
    k2: float = 0.0
    k3: float = 0.0
    p1: float = 0.0
    p2: float = 0.0


@dataclass(frozen=True)
class ColorParams:
    fx: float
    fy: float
    cx: float
    cy: float
    shift_d: float
    shift_m: float
    mx: tuple  # coefficients in POLY order
    my: tuple


def ir_from(obj) -> IrParams:
    """IrParams from pylibfreenect2's ``IrCameraParams`` or a dict of the same fields."""
    get = obj.get if isinstance(obj, dict) else lambda k: getattr(obj, k)
    return IrParams(*(float(get(f.name)) for f in fields(IrParams)))


def color_from(obj) -> ColorParams:
    """ColorParams from pylibfreenect2's ``ColorCameraParams`` (fields ``mx_x3y0``...) or a
    dict as ``to_dict`` writes it."""
    if isinstance(obj, dict) and "mx" in obj:
        return ColorParams(*(float(obj[k]) for k in ("fx", "fy", "cx", "cy", "shift_d", "shift_m")),
                           tuple(map(float, obj["mx"])), tuple(map(float, obj["my"])))
    get = obj.get if isinstance(obj, dict) else lambda k: getattr(obj, k)
    return ColorParams(*(float(get(k)) for k in ("fx", "fy", "cx", "cy", "shift_d", "shift_m")),
                       tuple(float(get(f"mx_{p}")) for p in POLY), tuple(float(get(f"my_{p}")) for p in POLY))


def to_dict(params) -> dict:
    out = asdict(params)
    return {k: list(v) if isinstance(v, tuple) else v for k, v in out.items()}


def pinhole_color(ir: IrParams, fx: float, fy: float, cx: float, cy: float, baseline_mm: float = 52.0,
                  shift_d: float = 863.0) -> ColorParams:
    """Registration parameters of an ideal pair: the colour camera ``baseline_mm`` along X
    from the depth camera, parallel to it, with intrinsics (fx, fy, cx, cy)."""
    mx = [0.0] * len(POLY)
    my = [0.0] * len(POLY)
    mx[POLY.index("x0y0")] = baseline_mm / shift_d * fx * COLOR_Q
    mx[POLY.index("x1y0")] = fx * COLOR_Q / (ir.fx * DEPTH_Q)
    my[POLY.index("x0y1")] = fy * COLOR_Q / (ir.fy * DEPTH_Q)
    return ColorParams(fx, fy, cx, cy, shift_d, baseline_mm, tuple(mx), tuple(my))


def _poly(c, x, y):
    terms = {"x0y0": 1.0, "x1y0": x, "x0y1": y, "x2y0": x * x, "x0y2": y * y, "x1y1": x * y, "x3y0": x ** 3,
             "x0y3": y ** 3, "x2y1": x * x * y, "x1y2": x * y * y}
    return sum(ci * terms[p] for ci, p in zip(c, POLY))


def distort(ir: IrParams, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Where undistorted pixels (x, y) of the depth camera lie in its raw image."""
    dx, dy = (x - ir.cx) / ir.fx, (y - ir.cy) / ir.fy
    r2 = dx * dx + dy * dy
    radial = 1 + ir.k1 * r2 + ir.k2 * r2 * r2 + ir.k3 * r2 ** 3
    xd = dx * radial + 2 * ir.p1 * dx * dy + ir.p2 * (r2 + 2 * dx * dx)
    yd = dy * radial + ir.p1 * (r2 + 2 * dy * dy) + 2 * ir.p2 * dx * dy
    return xd * ir.fx + ir.cx, yd * ir.fy + ir.cy


class Registration:
    """Depth frames of one device as 3-D points and colour-image positions."""

    def __init__(self, ir: IrParams, color: ColorParams):
        self.ir, self.color = ir, color
        h, w = DEPTH_SHAPE
        y, x = np.mgrid[0:h, 0:w].astype(np.float64)
        sx, sy = distort(ir, x, y)  # raw pixel read for each undistorted one
        sx, sy = np.round(sx).astype(int), np.round(sy).astype(int)
        self.inside = (sx >= 0) & (sx < w) & (sy >= 0) & (sy < h)
        self.source = np.where(self.inside, sy * w + sx, 0).ravel()
        mx, my = (x - ir.cx) * DEPTH_Q, (y - ir.cy) * DEPTH_Q
        self.rx = (_poly(color.mx, mx, my) / (color.fx * COLOR_Q) - color.shift_m / color.shift_d).ravel()
        self.ry = (_poly(color.my, mx, my) / COLOR_Q + color.cy).ravel()
        self.nx, self.ny = ((x - ir.cx) / ir.fx).ravel(), ((y - ir.cy) / ir.fy).ravel()

    def undistorted(self, depth_mm: np.ndarray) -> np.ndarray:
        """The depth image (mm, float) on the undistorted grid, flattened; 0 where none."""
        d = np.asarray(depth_mm, dtype=np.float64).ravel()[self.source]
        return np.where(self.inside.ravel(), d, 0.0)

    def color_positions(self, z_mm: np.ndarray, index: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Colour-image (u, v) of the undistorted depth pixels ``index`` (flat) at depths ``z_mm`` (> 0)."""
        u = (self.rx[index] + self.color.shift_m / z_mm) * self.color.fx + self.color.cx
        return u, self.ry[index]

    def points(self, z_mm: np.ndarray, index: np.ndarray) -> np.ndarray:
        """Camera-space points (N, 3), metres, of the undistorted depth pixels ``index``
        (flat) at depths ``z_mm``."""
        z = np.asarray(z_mm, dtype=np.float64) / 1000.0
        return np.stack([-self.nx[index] * z, -self.ny[index] * z, z], axis=-1)
