"""Each photo quality term against hand-computed values (camera 1280 x 720, HFOV 80 deg)."""

import math

import numpy as np
import pytest

from protocol.camera import PHOTOGRAPHER_CAMERA, in_fov, to_camera
from protocol.geometry import quat_from_yaw
from sim.world.scoring import ScoringConfig, photo_quality, q_area, q_blur, q_res

CAM = PHOTOGRAPHER_CAMERA
CFG = ScoringConfig()
LEVEL = np.array([1.0, 0.0, 0.0, 0.0])  # yaw 0: camera looks along world +x
ORIGIN = np.zeros(3)
F_PX = 640.0 / math.tan(math.radians(40.0))  # 762.73


def test_camera_constants():
    assert CAM.focal_px == pytest.approx(F_PX)
    assert CAM.focal_px == pytest.approx(762.7, abs=0.05)
    assert CAM.tan_half_y == pytest.approx(360.0 / F_PX)


def test_camera_frame_axes():
    # Optical axis = body +x; image x = body y (left); image y = body z (up).
    assert np.allclose(to_camera(np.array([7.0, 0.0, 0.0]), ORIGIN, LEVEL), [0, 0, 7])
    assert np.allclose(to_camera(np.array([7.0, 1.0, 2.0]), ORIGIN, LEVEL), [1, 2, 7])
    turned = np.array(quat_from_yaw(math.pi / 2))  # now looking along world +y
    assert np.allclose(to_camera(np.array([0.0, 7.0, 0.0]), ORIGIN, turned), [0, 0, 7])


def test_centred_close_and_still_is_perfect():
    t = photo_quality(CAM, CFG, np.array([7.0, 0, 0]), ORIGIN, np.zeros(3), LEVEL, True)
    assert (t.q, t.q_seen, t.q_blur, t.q_res, t.q_area) == (1.0, 1.0, 1.0, 1.0, 1.0)
    assert t.depth_m == pytest.approx(7.0)


def test_resolution_falls_off_beyond_ten_metres():
    assert q_res(CFG, 7.0) == 1.0
    assert q_res(CFG, 20.0) == pytest.approx(0.5)
    t = photo_quality(CAM, CFG, np.array([20.0, 0, 0]), ORIGIN, np.zeros(3), LEVEL, True)
    assert t.q == pytest.approx(0.5)


def test_blur_from_sideways_speed():
    # GSD at 7 m = 7 / 762.73 m/px; 1 m/s for 1 ms smears 0.001 / GSD = 0.10896 px.
    expected = 1.0 - 0.001 / (7.0 / F_PX)
    assert q_blur(CAM, CFG, 7.0, np.array([0.0, 1.0, 0.0]), np.array([7.0, 0, 0])) == pytest.approx(expected)
    assert expected == pytest.approx(0.89104, abs=1e-5)
    # Motion along the line of sight does not blur.
    assert q_blur(CAM, CFG, 7.0, np.array([3.0, 0.0, 0.0]), np.array([7.0, 0, 0])) == 1.0
    t = photo_quality(CAM, CFG, np.array([7.0, 0, 0]), ORIGIN, np.array([0.0, 1.0, 0.0]), LEVEL, True)
    assert t.q == pytest.approx(expected)


def test_area_at_the_frame_edge():
    edge_x = 7.0 * math.tan(math.radians(40.0))  # 5.874 m: the POI centre on the left edge
    r_S = np.array([edge_x, 0.0, 7.0])
    assert q_area(CAM, CFG, r_S) == pytest.approx(0.5)
    t = photo_quality(CAM, CFG, np.array([7.0, edge_x, 0.0]), ORIGIN, np.zeros(3), LEVEL, True)
    assert t.q_seen == 1.0 and t.q == pytest.approx(0.5)
    # A quarter of the face inside: centre 0.125 m inside the left edge -> 0.375 / 0.5 inside in x.
    assert q_area(CAM, CFG, np.array([edge_x - 0.125, 0.0, 7.0])) == pytest.approx(0.75)
    # Corner: half in x and half in y.
    edge_y = 7.0 * 360.0 / F_PX
    assert q_area(CAM, CFG, np.array([edge_x, edge_y, 7.0])) == pytest.approx(0.25)
    # Just outside: not seen at all.
    out = photo_quality(CAM, CFG, np.array([7.0, edge_x + 0.1, 0.0]), ORIGIN, np.zeros(3), LEVEL, True)
    assert out.q_seen == 0.0 and out.q == 0.0
    assert not in_fov(CAM, np.array([edge_x + 0.1, 0.0, 7.0]))


def test_below_threshold_counts_zero():
    t = photo_quality(CAM, CFG, np.array([60.0, 0, 0]), ORIGIN, np.zeros(3), LEVEL, True)
    assert t.q_res == pytest.approx(10.0 / 60.0)
    assert t.q == 0.0  # 0.167 < 0.2


def test_behind_far_and_occluded():
    assert photo_quality(CAM, CFG, np.array([-7.0, 0, 0]), ORIGIN, np.zeros(3), LEVEL, True).q == 0.0
    assert photo_quality(CAM, CFG, np.array([80.0, 0, 0]), ORIGIN, np.zeros(3), LEVEL, True).q == 0.0
    t = photo_quality(CAM, CFG, np.array([7.0, 0, 0]), ORIGIN, np.zeros(3), LEVEL, False)
    assert t.q == 0.0 and t.q_seen == 0.0


def test_a_box_between_camera_and_poi_hides_it():
    import copy
    import json
    from pathlib import Path

    from protocol.scenario import scenario_from_dict
    from sim.world.scene import Scene

    raw = json.loads((Path(__file__).parents[2] / "deploy" / "scenarios" / "small.json").read_text())
    scene = Scene(scenario_from_dict(raw))
    poi = scene.pois[0]  # (0, -4.5, 5) on the block's -y face
    cam_p, facing = np.array([0.0, -12.0, 5.0]), np.array(quat_from_yaw(math.pi / 2))
    seen = photo_quality(CAM, CFG, poi.p_W, cam_p, np.zeros(3), facing, scene.poi_visible(poi, cam_p))
    assert seen.q == pytest.approx(1.0)
    walled = copy.deepcopy(raw)
    walled["obstacles"].append({"name": "screen", "center_W": [0.0, -9.0, 5.0], "size_m": [3.0, 0.5, 3.0]})
    scene2 = Scene(scenario_from_dict(walled))
    hidden = photo_quality(CAM, CFG, poi.p_W, cam_p, np.zeros(3), facing, scene2.poi_visible(scene2.pois[0], cam_p))
    assert hidden.q == 0.0 and hidden.q_seen == 0.0
