"""The explorers' LiDAR (sim/world/lidar.py) against returns worked out by hand.

The drone hovers at (0, 0, 5); a wall 2 m thick fills x in [9, 11], y in [-10, 10], z in [0, 20]."""

import math

import numpy as np
import pytest

from protocol.geometry import OrientedBox, quat_from_yaw, quat_to_rot
from sim.world.lidar import LidarConfig, lidar_scan, ray_directions, scan_in_world

WALL = OrientedBox.from_size((10.0, 0.0, 10.0), (2.0, 20.0, 20.0))
HERE = np.array([0.0, 0.0, 5.0])
LEVEL = quat_from_yaw(0.0)


def one_beam(elevation_deg: float, **kw) -> LidarConfig:
    return LidarConfig(rings=1, elevation_min_deg=elevation_deg, elevation_max_deg=elevation_deg, **kw)


def returns_by_azimuth(scan) -> dict[int, float]:
    """Range of each return keyed by its azimuth in whole degrees (sensor frame)."""
    az = np.degrees(np.arctan2(scan.points_S[:, 1], scan.points_S[:, 0]))
    return {int(round(a)) % 360: float(r) for a, r in zip(az, np.linalg.norm(scan.points_S, axis=1))}


def test_one_revolution_has_a_ray_per_ring_and_azimuth_step_all_unit_vectors():
    d = ray_directions(LidarConfig())  # 32 rings x 360 one-degree columns
    assert d.shape == (32 * 360, 3) and np.allclose(np.linalg.norm(d, axis=1), 1.0)
    el = np.degrees(np.arcsin(d[:, 2]))
    assert el.min() == pytest.approx(-20.0) and el.max() == pytest.approx(20.0)


def test_a_level_beam_meets_the_wall_face_at_the_range_worked_out_by_hand():
    scan = lidar_scan(one_beam(0.0), [WALL], HERE, LEVEL)
    r = returns_by_azimuth(scan)
    assert r[0] == pytest.approx(9.0)  # straight at the face x = 9
    assert r[30] == pytest.approx(9.0 / math.cos(math.radians(30.0)))  # 10.39 m, at y = 5.20
    # The face's edge y = 10 is seen at atan(10 / 9) = 48.0 deg: 48 hits, 49 misses (ground is
    # never met by a level beam, and nothing else stands there).
    assert 48 in r and 49 not in r and 180 not in r
    assert scan.rays == 360 and len(scan.points_S) == 2 * 48 + 1


def test_a_beam_pointing_down_meets_the_ground_and_one_beyond_range_returns_nothing():
    down = lidar_scan(one_beam(-20.0, range_max_m=100.0), [], HERE, LEVEL)
    assert np.allclose(np.linalg.norm(down.points_S, axis=1), 5.0 / math.sin(math.radians(20.0)))  # 14.62 m
    assert np.allclose(scan_in_world(down)[:, 2], 0.0, atol=1e-9)
    short = lidar_scan(one_beam(-20.0, range_max_m=14.0), [], HERE, LEVEL)
    assert len(short.points_S) == 0


def test_returns_are_in_the_sensor_frame_and_follow_the_drones_yaw():
    # Yawed +90 deg, the sensor's forward beam points along world +y: the wall is then at sensor
    # azimuth -90 deg (270), still 9 m away, and its returns land on the face x = 9 in the world.
    scan = lidar_scan(one_beam(0.0), [WALL], HERE, quat_from_yaw(math.pi / 2))
    r = returns_by_azimuth(scan)
    assert r[270] == pytest.approx(9.0) and 0 not in r
    assert np.allclose(scan_in_world(scan)[:, 0], 9.0)


def test_the_nearest_surface_wins_and_noise_comes_from_the_seed():
    post = OrientedBox.from_size((4.0, 0.0, 5.0), (1.0, 1.0, 10.0))  # in front of the wall: x from 3.5
    scan = lidar_scan(one_beam(0.0), [WALL, post], HERE, LEVEL)
    assert returns_by_azimuth(scan)[0] == pytest.approx(3.5)
    noisy = one_beam(0.0, range_noise_m=0.05)
    a = lidar_scan(noisy, [WALL], HERE, LEVEL, np.random.default_rng(7))
    b = lidar_scan(noisy, [WALL], HERE, LEVEL, np.random.default_rng(7))
    assert np.array_equal(a.points_S, b.points_S)
    err = np.linalg.norm(a.points_S, axis=1) - np.linalg.norm(
        lidar_scan(one_beam(0.0), [WALL], HERE, LEVEL).points_S, axis=1
    )
    assert 0.02 < float(np.std(err)) < 0.08


@pytest.mark.parametrize(
    "kw, says",
    [
        ({"rings": 0}, "rings"),
        ({"elevation_min_deg": 10.0, "elevation_max_deg": -10.0}, "elevations"),
        ({"azimuth_step_deg": 0.0}, "azimuth"),
        ({"range_min_m": 5.0, "range_max_m": 1.0}, "ranges"),
        ({"range_noise_m": -1.0}, "noise"),
    ],
)
def test_a_configuration_no_sensor_could_have_is_refused_in_one_line(kw, says):
    with pytest.raises(ValueError, match=says) as e:
        LidarConfig(**kw).validate()
    assert "\n" not in str(e.value)


def test_the_cone_each_box_is_checked_in_loses_no_return():
    # Boxes all round, near and far, some yawed: the scan against the exact test on every ray.
    rng = np.random.default_rng(3)
    boxes = [
        OrientedBox.from_size(rng.uniform(-60, 60, 3) + (0, 0, 60), rng.uniform(0.5, 15, 3), rng.uniform(-3, 3))
        for _ in range(25)
    ]
    cfg = LidarConfig(rings=8, azimuth_step_deg=2.0, range_max_m=80.0)
    q = (0.9, 0.1, -0.2, 0.37)
    q = tuple(np.asarray(q) / np.linalg.norm(q))
    scan = lidar_scan(cfg, boxes, HERE, q)
    dirs_W = ray_directions(cfg) @ quat_to_rot(q).T
    ends = HERE + cfg.range_max_m * dirs_W
    first = np.min([b.segments_entry(HERE, ends) for b in boxes], axis=0)
    ground = np.where(dirs_W[:, 2] < 0, -HERE[2] / (cfg.range_max_m * np.minimum(dirs_W[:, 2], -1e-12)), np.inf)
    ranges = np.minimum(first, ground) * cfg.range_max_m
    expected = np.sort(ranges[(ranges >= cfg.range_min_m) & (ranges <= cfg.range_max_m)])
    assert len(expected) > 100
    assert np.allclose(np.sort(np.linalg.norm(scan.points_S, axis=1)), expected)
