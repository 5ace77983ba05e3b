"""Constraint geometry: the camera FOV rows, box nearest points and halfspaces, terminal regions."""

import math

import numpy as np
import pytest

from agents.planners.scp.problem import BoxSet, ball_region, cube_region, fov_rows, fov_violation_rad, prune_boxes
from protocol.camera import PHOTOGRAPHER_CAMERA, in_fov, to_camera
from protocol.geometry import OrientedBox, quat_from_yaw

CAM = PHOTOGRAPHER_CAMERA
AX, AY = math.atan(CAM.tan_half_x), math.atan(CAM.tan_half_y)


def _poi_at(p, yaw, depth, ax, ay):
    """World point seen at horizontal angle ax and vertical angle ay from a level camera at p."""
    d_B = np.array([1.0, math.tan(ax), math.tan(ay)])  # camera x_S = body y, y_S = body z
    c, s = math.cos(yaw), math.sin(yaw)
    R = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
    return p + depth * (R @ d_B)


@pytest.mark.parametrize(
    "ax,ay,inside",
    [
        (0.0, 0.0, True),
        (math.radians(39.0), 0.0, True),
        (0.0, math.radians(25.0), True),
        (math.radians(41.0), 0.0, False),
        (0.0, math.radians(26.0), False),
        (math.radians(-45.0), math.radians(10.0), False),
        (math.radians(-39.5), math.radians(-25.0), True),
    ],
)
def test_fov_rows_agree_with_the_camera_model(ax, ay, inside):
    p = np.array([1.0, 2.0, 10.0])
    yaw = 0.6
    q = np.array(quat_from_yaw(yaw))
    poi = _poi_at(p, yaw, 8.0, ax, ay)
    g, _, _ = fov_rows(p, q, poi, CAM.tan_half_x, CAM.tan_half_y)
    r_S = to_camera(poi, p, q)
    assert in_fov(CAM, r_S) == inside
    assert (np.max(g) <= 0.0) == inside
    assert (fov_violation_rad(p, q, poi, AX, AY) == 0.0) == inside


def test_fov_edge_is_where_the_row_vanishes():
    p = np.zeros(3)
    q = np.array(quat_from_yaw(-1.2))
    for ax, ay, row in ((AX, 0.0, 1), (-AX, 0.0, 0), (0.0, AY, 2), (0.0, -AY, 3)):
        # the camera's y_S points along body z (up) and x_S along body y (left): mind the signs
        poi = _poi_at(p, -1.2, 5.0, ax, ay)
        g, _, _ = fov_rows(p, q, poi, CAM.tan_half_x, CAM.tan_half_y)
        assert abs(np.max(g)) < 1e-9
        assert fov_violation_rad(p, q, poi, AX, AY) < 1e-9
    behind = _poi_at(p, -1.2 + math.pi, 5.0, 0.0, 0.0)
    assert fov_violation_rad(p, q, behind, AX, AY) == pytest.approx(math.pi)


def test_fov_jacobians_match_finite_differences():
    rng = np.random.default_rng(2)
    p = rng.normal(size=3)
    q = rng.normal(size=4)
    q /= np.linalg.norm(q)
    poi = p + rng.normal(size=3) * 5
    g, gp, gq = fov_rows(p, q, poi, 0.8, 0.4)
    e = 1e-6
    gp_fd = np.stack(
        [
            (fov_rows(p + e * np.eye(3)[i], q, poi, 0.8, 0.4)[0] - fov_rows(p - e * np.eye(3)[i], q, poi, 0.8, 0.4)[0])
            / (2 * e)
            for i in range(3)
        ],
        -1,
    )
    gq_fd = np.stack(
        [
            (fov_rows(p, q + e * np.eye(4)[i], poi, 0.8, 0.4)[0] - fov_rows(p, q - e * np.eye(4)[i], poi, 0.8, 0.4)[0])
            / (2 * e)
            for i in range(4)
        ],
        -1,
    )
    np.testing.assert_allclose(gp, gp_fd, atol=1e-7)
    np.testing.assert_allclose(gq, gq_fd, atol=1e-7)


def test_nearest_points_and_supporting_halfspaces():
    rng = np.random.default_rng(4)
    boxes = [OrientedBox.from_size([0, 0, 5], [4, 6, 10], 0.4), OrientedBox.from_size([20, 3, 2], [2, 2, 4], -1.1)]
    bs = BoxSet.of(boxes)
    P = rng.normal(size=(200, 3)) * 8 + np.array([5, 0, 4])
    dist, c, n = bs.nearest(P)
    for j, b in enumerate(boxes):
        np.testing.assert_allclose(dist[:, j], b.signed_distance(P), atol=1e-9)
        np.testing.assert_allclose(np.abs(b.signed_distance(c[:, j])), 0.0, atol=1e-9)  # on the surface
        np.testing.assert_allclose(np.linalg.norm(n[:, j], axis=1), 1.0, atol=1e-9)
        # the plane through c with normal n supports the box: every corner on its inner side
        corners = b.corners_W()
        side = np.einsum("pi,pki->pk", n[:, j], corners[None, :, :] - c[:, j][:, None, :])
        assert np.all(side <= 1e-9)
        # and a point outside the box lies on the outer side at its distance
        out = dist[:, j] > 0
        np.testing.assert_allclose(np.einsum("pi,pi->p", n[out, j], P[out] - c[out, j]), dist[out, j], atol=1e-9)


def test_prune_drops_nested_and_duplicate_boxes():
    a = OrientedBox.from_size([0, 0, 0], [10, 10, 10])
    inner = OrientedBox.from_size([1, 1, 1], [2, 2, 2], 0.3)
    dup = OrientedBox.from_size([0, 0, 0], [10, 10, 10])
    other = OrientedBox.from_size([30, 0, 0], [2, 2, 2])
    kept = prune_boxes([a, inner, dup, other])
    assert len(kept) == 2 and kept[0] is a and kept[1] is other


def test_terminal_regions_lie_inside_their_balls():
    c = np.array([0.0, -25.0, 5.0])
    for region in (cube_region(c, 0.5), ball_region(c, 15.0, np.array([40.0, 10.0, 30.0]), 1.0)):
        radius = 0.5 if region.hi[0] < 1 else 15.0
        # the box's corners are inside the ball, so the whole box is
        signs = np.array([[sx, sy, sz] for sx in (0, 1) for sy in (0, 1) for sz in (0, 1)])
        for sgn in signs:
            corner = np.where(sgn, region.hi, region.lo)
            assert np.linalg.norm(region.R.T @ corner) <= radius + 1e-9
        assert region.contains(region.target_W)
    far = ball_region(c, 15.0, np.array([40.0, -25.0, 5.0]), 1.0)
    assert far.contains(c + np.array([13.4, 0.0, 0.0])) and not far.contains(c + np.array([-13.4, 0.0, 0.0]))
