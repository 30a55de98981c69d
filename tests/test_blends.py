"""Blend shapes from face landmarks, on faces drawn here with known eyes and mouths."""

import numpy as np
import pytest

from mocap_cli.solve.blends import weights


def face(right_open: float = 0.3, left_open: float = 0.3, mouth_open: float = 0.0, mouth_width: float = 0.55):
    """68 dlib-numbered points of a face: eye aspect ratios as given, the mouth's width in
    outer eye corners' distances and its inner opening as a share of its width."""
    p = np.zeros((68, 2))

    def eye(first, x0, ratio):  # corners 0 and 3, lids 1, 2 above and 5, 4 below
        w = 0.3
        p[first + 0], p[first + 3] = (x0, 0.0), (x0 + w, 0.0)
        for top, bottom, x in ((1, 5, x0 + w / 3), (2, 4, x0 + 2 * w / 3)):
            p[first + top], p[first + bottom] = (x, ratio * w / 2), (x, -ratio * w / 2)

    eye(36, -0.5, right_open)  # the person's right eye, on the image's left
    eye(42, 0.2, left_open)
    corners = p[45, 0] - p[36, 0]
    half = mouth_width * corners / 2
    p[48], p[54] = (-half, -1.0), (half, -1.0)
    p[62], p[66] = (0.0, -1.0 + mouth_open * 2 * half / 2), (0.0, -1.0 - mouth_open * 2 * half / 2)
    return p


def test_open_eyes_do_not_blink_and_closed_ones_do():
    assert weights(face())["Blink"] == 0.0
    closed = weights(face(0.05, 0.05))
    assert closed["Blink"] == 1.0 and closed["Blink_L"] == closed["Blink_R"] == 0.0
    wink = weights(face(right_open=0.05))  # the person's right eye shut
    assert wink["Blink_R"] == 1.0 and wink["Blink_L"] == 0.0
    arkit = weights(face(left_open=0.05), "arkit")
    assert arkit["eyeBlinkLeft"] == 1.0 and arkit["eyeBlinkRight"] == 0.0


def test_the_mouth_makes_its_vowels():
    rest = weights(face())
    assert max(rest[v] for v in "AIUEO") == 0.0
    assert weights(face(mouth_open=0.6))["A"] == pytest.approx(1.0)
    assert weights(face(mouth_width=0.7))["I"] == pytest.approx(1.0)  # wide and closed
    assert weights(face(mouth_width=0.4))["U"] == pytest.approx(1.0)  # narrow and closed
    o = weights(face(mouth_open=0.6, mouth_width=0.4))
    assert o["O"] == pytest.approx(1.0) and o["A"] == 0.0
    assert weights(face(mouth_open=0.6), "arkit")["jawOpen"] == pytest.approx(1.0)


def test_a_half_shut_eye_is_half_a_blink_and_an_open_round_mouth_no_u():
    assert weights(face(0.2, 0.2))["Blink"] == pytest.approx((0.28 - 0.2) / (0.28 - 0.12))
    assert weights(face(mouth_open=0.6, mouth_width=0.4))["U"] == 0.0
