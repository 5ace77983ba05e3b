"""protocol.frames against hand-computed values."""

import math

import numpy as np
import pytest

from protocol import frames
from protocol.geometry import euler_zyx_of_quat

H = math.sqrt(0.5)


def test_vectors_enu_ned_by_hand():
    assert frames.enu_to_ned((1.0, 2.0, 3.0)).tolist() == [2.0, 1.0, -3.0]
    assert frames.ned_to_enu((2.0, 1.0, -3.0)).tolist() == [1.0, 2.0, 3.0]
    # east 5 m/s, climbing 1 m/s -> north 0, east 5, down -1
    assert frames.enu_to_ned((5.0, 0.0, 1.0)).tolist() == [0.0, 5.0, -1.0]


def test_body_flu_frd_by_hand():
    assert frames.flu_to_frd((1.0, 2.0, 3.0)).tolist() == [1.0, -2.0, -3.0]
    assert frames.frd_to_flu((1.0, -2.0, -3.0)).tolist() == [1.0, 2.0, 3.0]


@pytest.mark.parametrize(
    "q_enu, q_ned",
    [
        # Level, facing east (ENU yaw 0) -> NED yaw +90 deg about down.
        ((1.0, 0.0, 0.0, 0.0), (H, 0.0, 0.0, H)),
        # Level, facing north (ENU yaw +90 deg) -> NED yaw 0: identity.
        ((H, 0.0, 0.0, H), (1.0, 0.0, 0.0, 0.0)),
        # Level, facing west (ENU yaw 180 deg) -> NED yaw -90 deg.
        ((0.0, 0.0, 0.0, 1.0), (H, 0.0, 0.0, -H)),
    ],
)
def test_quaternion_level_headings_by_hand(q_enu, q_ned):
    np.testing.assert_allclose(frames.quat_enu_flu_to_ned_frd(q_enu), q_ned, atol=1e-12)
    assert_same_rotation(frames.quat_ned_frd_to_enu_flu(q_ned), q_enu)


def assert_same_rotation(q, r):
    """q and -q are the same rotation."""
    q, r = np.asarray(q, float), np.asarray(r, float)
    assert min(np.abs(q - r).max(), np.abs(q + r).max()) < 1e-12, (q, r)


def test_quaternion_pitch_nose_up_by_hand():
    # Facing north in ENU (yaw 90 deg), nose up 30 deg. In FLU, turning x (forward) toward
    # z (up) is a rotation about -y (y points left), i.e. -30 deg about +y. In NED/FRD facing
    # north, nose up is pitch +30 deg about +y (right): q = [cos 15, 0, sin 15, 0].
    c, s = math.cos(math.radians(15)), math.sin(math.radians(15))
    q_yaw = (H, 0.0, 0.0, H)
    q_pitch_flu = (c, 0.0, -s, 0.0)
    q_enu = frames.quat_multiply(q_yaw, q_pitch_flu)
    np.testing.assert_allclose(frames.quat_enu_flu_to_ned_frd(q_enu), (c, 0.0, s, 0.0), atol=1e-12)
    roll, pitch, yaw = euler_zyx_of_quat((c, 0.0, s, 0.0))
    assert roll == pytest.approx(0.0, abs=1e-12)
    assert pitch == pytest.approx(math.radians(30), abs=1e-12)
    assert yaw == pytest.approx(0.0, abs=1e-12)


def test_quaternion_maps_vectors_consistently():
    rng = np.random.default_rng(3)
    for _ in range(20):
        q = rng.normal(size=4)
        q /= np.linalg.norm(q)
        v_flu = rng.normal(size=3)

        def rot(qq, v):
            w, x, y, z = qq
            R = np.array(
                [
                    [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                    [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                    [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
                ]
            )
            return R @ v

        world_enu = rot(q, v_flu)
        q_ned = frames.quat_enu_flu_to_ned_frd(q)
        world_ned = rot(q_ned, frames.flu_to_frd(v_flu))
        np.testing.assert_allclose(world_ned, frames.enu_to_ned(world_enu), atol=1e-12)
        assert_same_rotation(frames.quat_ned_frd_to_enu_flu(q_ned), q)


@pytest.mark.parametrize(
    "yaw_enu_deg, yaw_ned_deg", [(0.0, 90.0), (90.0, 0.0), (180.0, -90.0), (-90.0, 180.0), (45.0, 45.0), (135.0, -45.0)]
)
def test_yaw_by_hand(yaw_enu_deg, yaw_ned_deg):
    got = math.degrees(frames.yaw_enu_to_ned(math.radians(yaw_enu_deg)))
    assert got == pytest.approx(yaw_ned_deg, abs=1e-9)
    back = math.degrees(frames.yaw_ned_to_enu(math.radians(yaw_ned_deg)))
    assert math.isclose(math.cos(math.radians(back)), math.cos(math.radians(yaw_enu_deg)), abs_tol=1e-12)
    assert math.isclose(math.sin(math.radians(back)), math.sin(math.radians(yaw_enu_deg)), abs_tol=1e-12)


def test_yaw_rate_sign_flip():
    assert frames.yaw_rate_enu_to_ned(0.5) == -0.5
    assert frames.yaw_rate_ned_to_enu(-0.5) == 0.5


def test_geodetic_by_hand():
    # 1 deg of latitude on the 6378137 m sphere is 111319.49 m.
    lat, lon, alt = frames.enu_to_geodetic((0.0, 111319.490793, 10.0), 0.0, 0.0, 100.0)
    assert lat == pytest.approx(1.0, abs=1e-9)
    assert lon == pytest.approx(0.0, abs=1e-12)
    assert alt == pytest.approx(110.0)
    # At 60 deg latitude a degree of longitude is half as long.
    lat, lon, _ = frames.enu_to_geodetic((111319.490793 / 2, 0.0, 0.0), 60.0, 8.0, 0.0)
    assert lon == pytest.approx(9.0, abs=1e-9)
    p = frames.geodetic_to_enu(47.4, 8.55, 500.0, 47.397742, 8.545594, 488.0)
    lat, lon, alt = frames.enu_to_geodetic(p, 47.397742, 8.545594, 488.0)
    assert (lat, lon, alt) == pytest.approx((47.4, 8.55, 500.0), abs=1e-12)
