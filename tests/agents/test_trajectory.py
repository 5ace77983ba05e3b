"""Legs the agents stream: trapezoid timing by hand, continuity, yaw interpolation."""

import math

import numpy as np
import pytest

from agents.trajectory import Hold, Run, trapezoid


def test_trapezoid_by_hand():
    # 20 m at v 4, a 2: 2 s accelerating (4 m), 3 s cruising (12 m), 2 s braking (4 m).
    assert trapezoid(20.0, 4.0, 2.0) == pytest.approx((7.0, 2.0, 4.0))
    # 2 m is too short to reach 4 m/s: a triangle with v_peak = sqrt(2 * 2) = 2, T = 2 s.
    assert trapezoid(2.0, 4.0, 2.0) == pytest.approx((2.0, 1.0, 2.0))
    assert trapezoid(0.0, 4.0, 2.0) == (0.0, 0.0, 0.0)


def test_run_samples_start_middle_end():
    run = Run(np.array([[0, 0, 5], [20, 0, 5]], float), np.array([0.0, 0.0]), 4.0, 2.0)
    assert run.duration_s == pytest.approx(7.0)
    s0, s_mid, s_end = run.sample(0.0), run.sample(3.5), run.sample(7.0)
    assert np.allclose(s0.p_W, [0, 0, 5]) and np.allclose(s0.v_W, 0)
    assert np.allclose(s_mid.p_W, [10, 0, 5]) and np.allclose(s_mid.v_W, [4, 0, 0]) and np.allclose(s_mid.a_W, 0)
    assert np.allclose(s_end.p_W, [20, 0, 5]) and np.allclose(s_end.v_W, 0)
    assert np.allclose(run.sample(1.0).a_W, [2, 0, 0]) and np.allclose(run.sample(6.0).a_W, [-2, 0, 0])
    assert np.allclose(run.sample(99.0).p_W, [20, 0, 5])  # clamps past the end


def test_run_is_continuous_through_polyline_vertices():
    pts = np.array([[0, 0, 0], [10, 0, 0], [20, 1, 0]], float)
    run = Run(pts, np.zeros(3), 3.0, 1.0)
    ts = np.linspace(0, run.duration_s, 400)
    ps = np.array([run.sample(t).p_W for t in ts])
    assert np.max(np.linalg.norm(np.diff(ps, axis=0), axis=1)) < 3.0 * (ts[1] - ts[0]) * 1.01


def test_yaw_takes_the_short_way_round():
    run = Run(np.array([[0, 0, 0], [10, 0, 0]], float), np.array([math.radians(170), math.radians(-170)]), 2.0, 1.0)
    mid = run.sample(run.duration_s / 2).yaw_rad
    assert abs(abs(mid) - math.pi) < 1e-6  # through 180, not through 0


def test_turn_on_the_spot_and_hold():
    turn = Run(np.array([[1, 1, 1], [1, 1, 1]], float), np.array([0.0, 1.6]), 2.0, 1.0)
    assert turn.duration_s == pytest.approx(2.0)
    assert turn.sample(1.0).yaw_rad == pytest.approx(0.8)
    hold = Hold(np.array([1.0, 2.0, 3.0]), 0.5, 4.0)
    assert np.allclose(hold.sample(2.0).p_W, [1, 2, 3]) and hold.sample(2.0).yaw_rad == 0.5


def test_a_finished_run_is_at_rest_with_no_acceleration_feed_forward():
    # An acceleration feed-forward left at the end of a move would push the vehicle on its own.
    for length in (20.0, 2.0):
        run = Run(np.array([[0, 0, 0], [length, 0, 0]], float), np.zeros(2), 4.0, 2.0)
        end = run.sample(run.duration_s)
        assert np.allclose(end.p_W, [length, 0, 0]) and np.allclose(end.v_W, 0) and np.allclose(end.a_W, 0)
        assert np.allclose(run.sample(run.duration_s - 1e-3).a_W, [-2, 0, 0])


def test_sampled_trajectory_interpolates_and_ends_at_rest():
    from agents.trajectory import Sampled

    t = np.array([0.0, 1.0, 2.0])
    p = np.array([[0, 0, 5], [1, 0, 5], [2, 0, 5]], float)
    v = np.array([[0, 0, 0], [1, 0, 0], [0, 0, 0]], float)
    yaw = np.array([3.0, -3.0, -3.0])  # across +-pi: the short way round
    leg = Sampled(t, p, v, np.zeros((3, 3)), yaw, np.zeros(3))
    assert leg.duration_s == 2.0
    mid = leg.sample(0.5)
    assert np.allclose(mid.p_W, [0.5, 0, 5]) and np.allclose(mid.v_W, [0.5, 0, 0])
    assert abs(abs(mid.yaw_rad) - math.pi) < 0.2  # between 3.0 and -3.0 through pi, not through 0
    end = leg.sample(5.0)
    assert np.allclose(end.p_W, [2, 0, 5]) and np.allclose(end.v_W, 0)
    assert leg.points_ahead(0.0, 10.0).shape == (3, 3)


def test_sampled_holds_splice_a_pause_in():
    from agents.trajectory import Sampled

    t = np.array([0.0, 1.0, 2.0])
    p = np.array([[0, 0, 5], [1, 0, 5], [2, 0, 5]], float)
    v = np.array([[0, 0, 0], [0.1, 0, 0], [0, 0, 0]], float)
    leg = Sampled(t, p, v, np.zeros((3, 3)), np.zeros(3), np.zeros(3), holds=[(1.0, 0.5)])
    assert leg.duration_s == 2.5 and leg.shifted(1.5) == 2.0 and leg.shifted(0.5) == 0.5
    assert np.allclose(leg.sample(0.5).p_W, [0.5, 0, 5])
    held = leg.sample(1.25)
    assert np.allclose(held.p_W, [1, 0, 5]) and np.allclose(held.v_W, 0)
    assert np.allclose(leg.sample(2.0).p_W, [1.5, 0, 5])  # the plan resumes where it paused
    assert np.allclose(leg.sample(2.5).p_W, [2, 0, 5])


def test_brake_along_stays_on_the_planned_path():
    from agents.trajectory import BrakeAlong, Sampled

    # A quarter circle at 4 m/s: braking must follow the curve, not leave it along the tangent.
    ts = np.linspace(0.0, 10.0, 501)
    ang = ts * (math.pi / 2) / 10.0
    r = 12.0  # [m]: 18.8 m of arc in 10 s
    p = np.column_stack([r * np.sin(ang), r * (1 - np.cos(ang)), np.full_like(ts, 5.0)])
    v = np.gradient(p, ts, axis=0)
    plan = Sampled(ts, p, v, np.zeros_like(p), np.zeros_like(ts), np.zeros_like(ts))
    brake = BrakeAlong(plan, 3.0, 2.0)
    speed0 = float(np.linalg.norm(plan.sample(3.0).v_W))
    assert brake.duration_s == pytest.approx(speed0 / 2.0)
    for t in np.linspace(0.0, brake.duration_s, 20):
        q = brake.sample(t).p_W
        assert abs(np.hypot(q[0], q[1] - r) - r) < 0.05  # on the circle
    end = brake.sample(brake.duration_s + 1.0)
    assert np.allclose(end.v_W, 0) and np.allclose(end.p_W, brake.end_W)
    # It stops after half the distance a constant speed would cover in the ramp time.
    assert np.linalg.norm(brake.end_W - plan.sample(3.0).p_W) == pytest.approx(speed0 * brake.duration_s / 2, rel=0.05)
