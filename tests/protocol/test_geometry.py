"""Slab line-of-sight tests, signed distance and the see-through-the-hull rule, by hand."""

import math

import numpy as np
import pytest

from protocol.geometry import (
    OrientedBox,
    closest_approach,
    enclosing_faces,
    euler_zyx_of_quat,
    first_within,
    preferred_view_face,
    quat_from_yaw,
    quat_to_rot,
    segment_blocked,
    segment_crosses_polygon_2d,
    segments_blocked,
    visible_from,
    wrap_angle,
    yaw_of_quat,
)

UNIT = OrientedBox.from_size((0, 0, 0), (2, 2, 2))  # the cube [-1, 1]^3


SLAB_CASES = [
    ((-5, 0, 0), (5, 0, 0), True),  # straight through the middle
    ((-5, 2, 0), (5, 2, 0), False),  # passes 1 m beside it
    ((-5, 1, 0), (5, 1, 0), True),  # grazes the face y = 1 (boundary counts)
    ((-5, -5, 0), (5, 5, 0), True),  # diagonal through the centre
    ((-5, -2, 0), (2, 5, 0), False),  # diagonal y = x + 3: passes the corner (-1, 1) at 1.4 m
    ((-5, 0, 0), (-2, 0, 0), False),  # stops short of the box
    ((0.5, 0.5, 0.5), (5, 5, 5), True),  # starts inside
    ((0, 0, 3), (0, 0, 1.5), False),  # vertical, above the top
    ((0, 0, 3), (0, 0, 1.0), True),  # vertical, ends on the top face
    ((0.5, 0, 0), (0.5, 0, 0), True),  # a point inside
    ((0, 0, 2), (0, 0, 2), False),  # a point outside
]


@pytest.mark.parametrize("a, b, hit", SLAB_CASES)
def test_slab_segment_axis_aligned(a, b, hit):
    assert UNIT.segment_intersects(np.array(a, float), np.array(b, float)) is hit


def test_slab_for_many_segments_at_once():
    a, b, hit = (np.array(col, float) for col in zip(*SLAB_CASES))
    assert UNIT.segments_intersect(a, b).tolist() == hit.astype(bool).tolist()
    # One end shared by every segment; two boxes, grown by a margin.
    other = OrientedBox.from_size((0, 6, 0), (2, 2, 2))
    ends = np.array([[0, -5, 0], [0, 10, 0], [3, 6, 0], [3.4, 6, 0]], float)
    assert segments_blocked(ends, np.array([0.0, 3.0, 0.0]), [UNIT, other]).tolist() == [True, True, False, False]
    assert segments_blocked(ends, np.array([0.0, 3.0, 0.0]), [UNIT, other], margin_m=0.5).tolist() == [
        True,
        True,
        True,
        False,
    ]  # (3, 6) -> (0, 3) passes the corner (1, 5) at 0.71 m


def test_slab_respects_yaw():
    # A 4 x 1 x 1 bar turned 90 degrees lies along y: it blocks x = 0 between y = -2 and 2.
    bar = OrientedBox.from_size((0, 0, 0), (4, 1, 1), math.pi / 2)
    assert bar.segment_intersects(np.array([-3.0, 1.8, 0.0]), np.array([3.0, 1.8, 0.0]))
    assert not bar.segment_intersects(np.array([-3.0, 2.2, 0.0]), np.array([3.0, 2.2, 0.0]))
    # Unturned it would be the other way round.
    flat = OrientedBox.from_size((0, 0, 0), (4, 1, 1), 0.0)
    assert not flat.segment_intersects(np.array([-3.0, 1.8, 0.0]), np.array([3.0, 1.8, 0.0]))


def test_slab_margin_grows_the_box():
    a, b = np.array([-5.0, 1.4, 0.0]), np.array([5.0, 1.4, 0.0])
    assert not UNIT.segment_intersects(a, b)
    assert UNIT.segment_intersects(a, b, margin_m=0.5)
    assert segment_blocked(a, b, [UNIT], margin_m=0.5)
    assert not segment_blocked(a, b, [])


def test_signed_distance_by_hand():
    assert UNIT.signed_distance(np.array([3.0, 0.0, 0.0])) == pytest.approx(2.0)
    assert UNIT.signed_distance(np.array([2.0, 2.0, 0.0])) == pytest.approx(math.sqrt(2.0))  # to the edge
    assert UNIT.signed_distance(np.array([0.0, 0.0, 0.0])) == pytest.approx(-1.0)
    assert UNIT.signed_distance(np.array([0.5, 0.0, 0.0])) == pytest.approx(-0.5)
    turned = OrientedBox.from_size((10, 0, 0), (4, 2, 2), math.pi / 2)  # long side along y
    assert turned.signed_distance(np.array([10.0, 4.0, 0.0])) == pytest.approx(2.0)
    assert turned.signed_distance(np.array([13.0, 0.0, 0.0])) == pytest.approx(2.0)


def test_quaternion_helpers():
    q = quat_from_yaw(math.pi / 2)
    assert np.allclose(quat_to_rot(q) @ np.array([1.0, 0, 0]), [0, 1, 0])
    assert yaw_of_quat(q) == pytest.approx(math.pi / 2)
    assert wrap_angle(3 * math.pi / 2) == pytest.approx(-math.pi / 2)


H = math.sqrt(0.5)


def test_yaw_of_quat_by_hand():
    # A yaw psi about +z is q = [cos psi/2, 0, 0, sin psi/2].
    assert yaw_of_quat((1.0, 0.0, 0.0, 0.0)) == 0.0
    assert yaw_of_quat((H, 0.0, 0.0, H)) == pytest.approx(math.pi / 2, abs=1e-12)
    assert yaw_of_quat((H, 0.0, 0.0, -H)) == pytest.approx(-math.pi / 2, abs=1e-12)
    assert yaw_of_quat((0.0, 0.0, 0.0, 1.0)) == pytest.approx(math.pi, abs=1e-12)  # facing -x
    assert abs(yaw_of_quat((0.0, 0.0, 0.0, -1.0))) == pytest.approx(math.pi, abs=1e-12)  # same attitude
    # Not level: yaw 30 deg about z, then pitch 20 deg about the new y. Body x is
    # (cos 30 cos 20, sin 30 cos 20, -sin 20): its horizontal heading is still 30 deg.
    # q = [a0, 0, 0, a3] * [b0, 0, b2, 0] = [a0 b0, -a3 b2, a0 b2, a3 b0] (half angles 15, 10 deg).
    a0, a3 = math.cos(math.radians(15)), math.sin(math.radians(15))
    b0, b2 = math.cos(math.radians(10)), math.sin(math.radians(10))
    q = (a0 * b0, -a3 * b2, a0 * b2, a3 * b0)
    c20 = math.cos(math.radians(20))
    assert np.allclose(
        quat_to_rot(q) @ [1.0, 0.0, 0.0], [math.cos(math.radians(30)) * c20, 0.5 * c20, -math.sin(math.radians(20))]
    )
    assert yaw_of_quat(q) == pytest.approx(math.radians(30), abs=1e-12)
    roll, pitch, yaw = euler_zyx_of_quat(q)
    assert (roll, pitch, yaw) == pytest.approx((0.0, math.radians(20), math.radians(30)), abs=1e-12)
    # Many at once (the planner samples a whole trajectory): the same values as an (N, 4) array.
    qs = np.array([(1.0, 0.0, 0.0, 0.0), (H, 0.0, 0.0, H), (0.0, 0.0, 0.0, 1.0), q])
    np.testing.assert_allclose(yaw_of_quat(qs), [0.0, math.pi / 2, math.pi, math.radians(30)], atol=1e-12)
    rolls, pitches, yaws = euler_zyx_of_quat(qs)
    np.testing.assert_allclose(pitches, [0.0, 0.0, 0.0, math.radians(20)], atol=1e-12)
    np.testing.assert_allclose(rolls, 0.0, atol=1e-12)
    np.testing.assert_allclose(yaws, yaw_of_quat(qs), atol=0.0)


def test_wrap_angle_edges():
    assert wrap_angle(math.pi) == math.pi  # the interval is (-pi, pi]: pi stays
    assert wrap_angle(-math.pi) == math.pi  # and -pi is the same angle
    assert wrap_angle(0.0) == 0.0
    assert wrap_angle(math.pi + 0.25) == pytest.approx(-math.pi + 0.25, abs=1e-12)
    assert wrap_angle(-math.pi - 0.25) == pytest.approx(math.pi - 0.25, abs=1e-12)
    assert wrap_angle(-math.pi + 0.25) == pytest.approx(-math.pi + 0.25, abs=1e-12)
    assert wrap_angle(5 * math.pi / 2) == pytest.approx(math.pi / 2, abs=1e-12)
    assert wrap_angle(-7 * math.pi) == pytest.approx(math.pi, abs=1e-12)


def test_enclosing_faces_nearest_first_and_not_into_other_boxes():
    big = OrientedBox.from_size((0, 0, 5), (10, 10, 10), name="big")
    faces = enclosing_faces((4.0, 0.0, 5.0), [big])
    assert faces[0].depth_m == pytest.approx(1.0)
    assert np.allclose(faces[0].normal_W, [1, 0, 0])
    # A neighbour glued to the +x face closes that face: the nearest open one is then 5 m deep.
    glued = OrientedBox.from_size((10, 0, 5), (10, 10, 10), name="glued")
    faces = enclosing_faces((4.0, 0.0, 5.0), [big, glued])
    assert faces[0].depth_m == pytest.approx(5.0)
    assert all(not np.allclose(f.normal_W, [1, 0, 0]) for f in faces)
    # A second, looser hull around the same point closes nothing: its faces and the tight one's count.
    loose = OrientedBox.from_size((0, 0, 5), (14, 14, 14), name="loose")
    faces = enclosing_faces((4.0, 0.0, 5.0), [big, loose])
    assert faces[0].depth_m == pytest.approx(1.0) and faces[0].box_index == 0
    assert enclosing_faces((20.0, 20.0, 5.0), [big]) == []


def test_preferred_face_takes_a_side_within_slack():
    slab = OrientedBox.from_size((0, 0, 2), (20, 20, 4))  # thin: the top is nearest
    p = (0.0, 7.0, 3.0)  # 1 m below the top, 3 m inside the +y face
    assert np.allclose(preferred_view_face(p, [slab], slack_m=4.0).normal_W, [0, 1, 0])
    assert np.allclose(preferred_view_face(p, [slab], slack_m=1.0).normal_W, [0, 0, 1])


def test_visible_from_its_own_side_only():
    block = OrientedBox.from_size((0, 0, 5), (12, 12, 10))
    poi, n = (0.0, -4.5, 5.0), (0.0, -1.0, 0.0)  # 1.5 m inside the -y face
    assert visible_from(poi, n, (0.0, -12.0, 5.0), [block], 75.0)  # straight in front
    assert not visible_from(poi, n, (0.0, 12.0, 5.0), [block], 75.0)  # from behind the block
    # 60 degrees off the normal is fine, 80 is not (tan 60 = 1.732, tan 80 = 5.671).
    assert visible_from(poi, n, (1.732 * 7.5, -12.0, 5.0), [block], 75.0)
    assert not visible_from(poi, n, (5.671 * 7.5, -12.0, 5.0), [block], 75.0)
    wall = OrientedBox.from_size((0, -9, 5), (4, 1, 4))
    assert not visible_from(poi, n, (0.0, -12.0, 5.0), [block, wall], 75.0)  # a wall in between
    assert not visible_from(poi, n, (0.0, -5.0, 5.0), [block], 75.0)  # viewer inside the hull
    assert visible_from((0.0, -20.0, 5.0), None, (0.0, -30.0, 5.0), [block], 75.0)  # free-standing
    assert not visible_from((0.0, -20.0, 5.0), None, (0.0, 20.0, 5.0), [block], 75.0)


SQUARE_2D = np.array([[0, 0], [10, 0], [10, 10], [0, 10]], float)  # ccw


def test_crossing_a_convex_polygon():
    assert segment_crosses_polygon_2d(np.array([-5.0, 5.0]), np.array([15.0, 5.0]), SQUARE_2D)
    assert not segment_crosses_polygon_2d(np.array([-5.0, 12.0]), np.array([15.0, 12.0]), SQUARE_2D)  # passes above
    assert not segment_crosses_polygon_2d(np.array([-5.0, 5.0]), np.array([-1.0, 5.0]), SQUARE_2D)  # stops short
    assert not segment_crosses_polygon_2d(np.array([-5.0, 10.0]), np.array([15.0, 10.0]), SQUARE_2D)  # along an edge


# --- two points moving linearly over one interval ----------------------------------------------


def test_two_drones_crossing_at_right_angles_are_closest_halfway():
    # a along x from -1 to 1, b along y from -1 to 1 and 0.2 m higher: b - a = (1 - 2 tau,
    # 2 tau - 1, 0.2), |b - a|^2 = 2 (2 tau - 1)^2 + 0.04: closest at tau = 0.5, 0.2 m apart.
    args = ((-1.0, 0.0, 0.0), (1.0, 0.0, 0.0), (0.0, -1.0, 0.2), (0.0, 1.0, 0.2))
    tau, dist = closest_approach(*args)
    assert float(tau) == pytest.approx(0.5) and float(dist) == pytest.approx(0.2)
    # Within 0.6 m when 2 (2 tau - 1)^2 = 0.32: 2 tau - 1 = -0.4, tau = 0.3 (the first root).
    assert float(first_within(*args, 0.6)) == pytest.approx(0.3)
    assert math.isnan(float(first_within(*args, 0.2)))  # exactly 0.2 m is not within 0.2 m


def test_closest_approach_at_an_end_of_the_interval():
    # b 3 m ahead of a and pulling away at 1 m per interval: closest at the start, 3 m.
    tau, dist = closest_approach((0, 0, 0), (1, 0, 0), (3, 0, 0), (5, 0, 0))
    assert (float(tau), float(dist)) == pytest.approx((0.0, 3.0))
    # Closing 4 m to 1 m: closest at the end.
    tau, dist = closest_approach((0, 0, 0), (0, 0, 0), (4, 0, 0), (1, 0, 0))
    assert (float(tau), float(dist)) == pytest.approx((1.0, 1.0))
    # Closing from 4 m at 3 m per interval: within 2.5 m after (4 - 2.5) / 3 = 0.5.
    assert float(first_within((0, 0, 0), (0, 0, 0), (4, 0, 0), (1, 0, 0), 2.5)) == pytest.approx(0.5)


def test_parallel_motion_keeps_its_distance():
    # Side by side at 0.7 m, the same velocity: the distance never changes (tau 0).
    tau, dist = closest_approach((0, 0, 5), (10, 0, 5), (0, 0.7, 5), (10, 0.7, 5))
    assert (float(tau), float(dist)) == pytest.approx((0.0, 0.7))
    assert math.isnan(float(first_within((0, 0, 5), (10, 0, 5), (0, 0.7, 5), (10, 0.7, 5), 0.6)))
    # Starting within the distance: first within at tau 0.
    assert float(first_within((0, 0, 5), (10, 0, 5), (0, 0.5, 5), (10, 0.5, 5), 0.6)) == 0.0


def test_closest_approach_broadcasts_over_many_pairs():
    a0 = np.array([[-1.0, 0.0, 0.0], [0.0, 0.0, 0.0]])
    a1 = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 0.0]])
    b0 = np.array([[0.0, -1.0, 0.2], [4.0, 0.0, 0.0]])
    b1 = np.array([[0.0, 1.0, 0.2], [1.0, 0.0, 0.0]])
    tau, dist = closest_approach(a0, a1, b0, b1)
    assert tau == pytest.approx([0.5, 1.0]) and dist == pytest.approx([0.2, 1.0])
    assert first_within(a0, a1, b0, b1, 0.6)[0] == pytest.approx(0.3)
    assert math.isnan(first_within(a0, a1, b0, b1, 0.6)[1])  # never closer than 1 m
