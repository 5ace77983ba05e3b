"""The shared camera definitions, by hand (FACTS.md: photographer 1280 x 720, HFOV 80 deg)."""

import math

import pytest

from protocol.camera import PHOTOGRAPHER_CAMERA


def test_photographer_camera_by_hand():
    # f = 640 / tan 40 deg = 762.7 px; half vertical FOV = atan(360 / 762.7) = 25.27 deg.
    assert PHOTOGRAPHER_CAMERA.focal_px == pytest.approx(640 / math.tan(math.radians(40)))
    assert PHOTOGRAPHER_CAMERA.focal_px == pytest.approx(762.7, abs=0.05)
    assert math.degrees(math.atan(PHOTOGRAPHER_CAMERA.tan_half_y)) == pytest.approx(25.27, abs=0.01)
    assert PHOTOGRAPHER_CAMERA.far_m == 75.0
