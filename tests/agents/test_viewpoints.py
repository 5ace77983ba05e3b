"""Viewpoints: in front of the POI's face, clear of the structure, inside the camera's view."""

import math

import numpy as np
import pytest

from agents.planners.scp.config import ScpConfig
from agents.planners.viewpoints import viewpoint_for
from protocol.camera import PHOTOGRAPHER_CAMERA, in_fov, to_camera
from protocol.geometry import OrientedBox, quat_from_yaw, visible_from

BLOCK = OrientedBox.from_size((0, 0, 6), (12, 12, 12))


def test_straight_out_of_the_face_at_the_nearest_clear_depth():
    vp = viewpoint_for(np.array([0.0, -4.5, 5.0]), np.array([0.0, -1.0, 0.0]), [BLOCK])
    # 5 m out (the minimum) is 3.5 m from the face: clear of the 2.5 m margin.
    assert np.allclose(vp.p_W, [0.0, -9.5, 5.0])
    assert vp.yaw_rad == pytest.approx(math.pi / 2) and vp.depth_m == pytest.approx(5.0)


def test_deeper_poi_needs_a_longer_standoff():
    vp = viewpoint_for(np.array([0.0, -1.0, 5.0]), np.array([0.0, -1.0, 0.0]), [BLOCK])
    assert vp.p_W[1] == pytest.approx(-9.0)  # face at y = -6, plus the 3.0 m clearance


def test_an_overhang_tilts_the_view_down_and_the_poi_stays_in_frame():
    deck = OrientedBox.from_size((0, -4, 13.5), (30, 20, 3))  # bottom at z = 12, overhangs the face
    poi, n = np.array([0.0, -4.5, 11.0]), np.array([0.0, -1.0, 0.0])
    vp = viewpoint_for(poi, n, [BLOCK, deck])
    assert vp is not None
    assert vp.p_W[2] < poi[2]  # below the POI, out of the deck's margin
    assert min(b.signed_distance(vp.p_W) for b in (BLOCK, deck)) >= 2.5
    r_S = to_camera(poi, vp.p_W, np.array(quat_from_yaw(vp.yaw_rad)))
    assert in_fov(PHOTOGRAPHER_CAMERA, r_S)
    assert visible_from(poi, n, vp.p_W, [BLOCK, deck], 75.0)


def test_a_bottom_facing_poi_is_seen_from_below():
    slab = OrientedBox.from_size((0, 0, 20), (40, 12, 4))  # a wire level: bottom at z = 18
    poi, n = np.array([0.0, 0.0, 19.0]), np.array([0.0, 0.0, -1.0])
    vp = viewpoint_for(poi, n, [slab])
    assert vp is not None and vp.p_W[2] < 18.0
    assert visible_from(poi, n, vp.p_W, [slab], 75.0)
    assert in_fov(PHOTOGRAPHER_CAMERA, to_camera(poi, vp.p_W, np.array(quat_from_yaw(vp.yaw_rad))))


def test_no_viewpoint_when_boxed_in():
    shell = [OrientedBox.from_size((0, 0, 6), (12, 12, 12)), OrientedBox.from_size((0, 0, 10), (60, 60, 40))]
    assert viewpoint_for(np.array([0.0, -4.5, 5.0]), np.array([0.0, -1.0, 0.0]), shell) is None


def test_planners_aim_with_the_photographer_camera():
    # The SCP's field-of-view bounds and the viewpoint planner's default are that one camera.
    cfg = ScpConfig()
    assert cfg.half_fov_x_rad == pytest.approx(math.radians(40))
    assert cfg.half_fov_y_rad == pytest.approx(math.atan(PHOTOGRAPHER_CAMERA.tan_half_y))
    assert viewpoint_for.__defaults__[-1] is PHOTOGRAPHER_CAMERA
