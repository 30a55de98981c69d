"""Tests built from truth outside the code under test: glove reports assembled byte by
byte from the 5DT manual's layout, clock arrivals with more jitter than the bound
asserted, directions (not only angles) for limits and fingers, and the 1-euro
rotation filter against a scalar oracle written here from the paper."""

import numpy as np
import pytest

from devices import glove5dt
from formats import rawtake, skeletons
from formats import rotations as rot
from mocap_cli import filters
from mocap_cli import limits as lim
from mocap_cli.solve import glove as glove_solver
from mocap_cli.solve.timeline import clock_fit

# -- 5DT Ultra USB reports -------------------------------------------------------------------


def manual_reports(values: np.ndarray, rng) -> bytes:
    """64-byte reports from the manual: bytes 0-31 are 16 big-endian 16-bit words whose
    low 12 bits are the sensor values; the top nibble and bytes 32-63 carry anything."""
    out = bytearray()
    for row in values:
        report = bytearray(rng.integers(0, 256, 64, dtype=np.uint8).tobytes())
        for i, v in enumerate(row):
            junk = int(rng.integers(1, 16))  # never zero: the 12-bit mask must clear it
            report[2 * i] = (junk << 4) | (int(v) >> 8)
            report[2 * i + 1] = int(v) & 0xFF
        out += report
    return bytes(out)


def test_ultra_reports_decode_to_the_manuals_words():
    rng = np.random.default_rng(5)
    values = rng.integers(0, 4096, (50, 16))
    data = manual_reports(values, rng)
    np.testing.assert_array_equal(glove5dt.decode(data, "14U"), values[:, :14])  # channel i = word i
    np.testing.assert_array_equal(glove5dt.decode(data, "5U"), values[:, [0, 3, 6, 9, 12]])  # the near slots


# -- the clock fit ---------------------------------------------------------------------------------


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_clock_fit_recovers_the_device_clock_under_heavy_arrival_jitter(seed):
    """Arrivals are the true event time plus a one-sided delay (USB and scheduling only
    ever delay): a few ms always, and in the last third of the take, under load, 30 ms
    more for half the samples. The raw stamps are off by up to ~40 ms; the fit must
    be within 1 ms of the truth everywhere (it follows the prompt samples)."""
    rng = np.random.default_rng(seed)
    n = 3000
    device = np.arange(n) * (1 / 75) * (1 + 80e-6) + 123.4  # its own clock: offset and drift
    truth = (device - 123.4) / (1 + 80e-6) + 50.0  # host time of each event
    delay = 0.0005 + rng.exponential(0.003, n)
    loaded = (np.arange(n) > 2 * n // 3) & (rng.random(n) < 0.5)
    delay[loaded] += 0.030 + rng.exponential(0.005, loaded.sum())
    arrival = truth + delay
    raw_error = np.abs(arrival - truth)
    assert np.percentile(raw_error, 90) > 0.005  # the bound below is far tighter than the raw stamps
    slope, intercept = clock_fit(arrival, device)
    fitted = slope * device + intercept
    assert np.max(np.abs(fitted - truth)) < 0.001
    assert np.all(fitted <= arrival + 1e-9)  # the lower envelope: no sample arrives before its event


# -- the 1-euro filter on rotations ---------------------------------------------------------------


def one_euro_angle_oracle(angle, t, min_cutoff, beta, d_cutoff):
    """The 1-euro filter on an angle about one axis, from Casiez et al.: the speed is
    taken against the previous *filtered* value; the low-pass of speed, then cutoff."""
    def alpha(cutoff, te):
        r = 2 * np.pi * cutoff * te
        return r / (r + 1)

    out = [angle[0]]
    speed_hat = 0.0
    for i in range(1, len(angle)):
        te = t[i] - t[i - 1]
        speed = abs(angle[i] - out[-1]) / te
        speed_hat += alpha(d_cutoff, te) * (speed - speed_hat)
        a = alpha(min_cutoff + beta * speed_hat, te)
        out.append(out[-1] + a * (angle[i] - out[-1]))
    return np.array(out)


def test_one_euro_on_rotations_is_the_scalar_filter_on_the_angle():
    rng = np.random.default_rng(3)
    t = np.cumsum(rng.uniform(0.01, 0.05, 300))
    angle = np.cumsum(rng.uniform(0, 0.03, 300)) + 0.004 * rng.standard_normal(300)  # noisy, about one axis
    axis = np.array([0.3, -0.8, 0.52]) / np.linalg.norm([0.3, -0.8, 0.52])
    q = rot.exp(axis * angle[:, None])
    got = filters.one_euro_rotations(q, t, min_cutoff=0.7, beta=2.0, d_cutoff=1.3)
    expect = rot.exp(axis * one_euro_angle_oracle(angle, t, 0.7, 2.0, 1.3)[:, None])
    assert np.max(rot.angle_between(got, expect)) < 1e-9


# -- limits: the nearest allowed rotation is on the same side -----------------------------------


def wrist_take(swings):
    """The performer at rest with the left wrist swung by the rotations ``swings``."""
    sk = skeletons.performer()
    motion = skeletons.rest_motion(sk, len(swings))
    motion.rotations[:, sk.index("WristLeft")] = swings
    return motion, sk.index("WristLeft")


def test_swing_clamp_keeps_the_side_of_the_cone():
    """The left wrist's bone is +X in the T-pose; flexion is toward -Y, 80° in the table,
    extension +Y 70°. A 100° flexion ends at 80° flexion, not past the other side."""
    flex_axis = np.cross([1.0, 0, 0], [0, -1.0, 0])  # turns +X toward -Y
    ext_axis = -flex_axis
    motion, j = wrist_take(rot.exp(np.array([flex_axis * np.radians(100), ext_axis * np.radians(95)])))
    out, violations = lim.enforce(motion)
    bone = rot.apply(out.rotations[:, j], np.array([1.0, 0, 0]))
    expect = np.array([[np.cos(np.radians(80)), -np.sin(np.radians(80)), 0],
                       [np.cos(np.radians(70)), np.sin(np.radians(70)), 0]])
    np.testing.assert_allclose(bone, expect, atol=1e-6)
    assert [v["joint"] for v in violations] == ["WristLeft"]
    again, second = lim.enforce(out)
    assert second == [] and np.array_equal(again.rotations, out.rotations)


def test_an_oblique_swing_keeps_its_direction_around_the_bone():
    d = np.array([0.2, -0.75, 0.63])  # far past the cone, between flexion (-Y) and abduction (Z)
    d /= np.linalg.norm(d)
    motion, j = wrist_take(rot.between(np.array([1.0, 0, 0]), d)[None])
    out, _ = lim.enforce(motion)
    bone = rot.apply(out.rotations[0, j], np.array([1.0, 0, 0]))
    around_before, around_after = d[1:] / np.linalg.norm(d[1:]), bone[1:] / np.linalg.norm(bone[1:])
    assert around_before @ around_after > 0.999
    assert np.degrees(np.arccos(bone[0])) < np.degrees(np.arccos(d[0])) - 5  # moved back toward the cone


# -- fingers curl toward the palm -------------------------------------------------------------------


@pytest.mark.parametrize("hand", ["left", "right"])
def test_flexed_fingers_curl_toward_the_palm(hand):
    """Half-flexed sensors: each finger's distal joint moves down (the palm faces -Y in the
    T-pose) and in toward the wrist, for either hand."""
    rng = np.random.default_rng(1)
    values = np.zeros((4, 16), dtype=int)
    values[:, :14] = 2048
    values[:, [2, 5, 8, 11]] = 0  # no spread
    stream = rawtake.Stream(f"glove-{hand}", "glove5dt", {"model": "14U"}, np.arange(4) * 13_000_000,
                            np.arange(4.0), np.arange(4, dtype=np.uint64),
                            [manual_reports(v[None], rng) for v in values])
    cal = glove_solver.Calibration(np.zeros(14), np.full(14, 4095.0), "14U")
    track = glove_solver.solve(stream, np.arange(4) / 75, calibration=cal)
    sk = skeletons.performer()
    rest = skeletons.rest_motion(sk, 4)
    rest.rotations[:, track.joints] = track.rotations
    _, bent = rest.world()
    _, straight = skeletons.rest_motion(sk, 1).world()
    side = hand.capitalize()
    outward = 1.0 if hand == "left" else -1.0  # the left arm points along +X
    for finger in ("Index", "Middle", "Ring", "Little"):
        mcp, tip = sk.index(f"{finger}MCP{side}"), sk.index(f"{finger}DIP{side}")
        drop = straight[0, tip, 1] - bent[0, tip, 1]
        reach_before = outward * (straight[0, tip, 0] - straight[0, mcp, 0])
        reach_after = outward * (bent[0, tip, 0] - bent[0, mcp, 0])
        assert drop > 0.01, f"{finger} of the {hand} hand does not curl toward the palm"
        assert reach_after < reach_before - 0.005
