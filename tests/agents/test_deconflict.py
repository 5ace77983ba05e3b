"""Who gives way to whom, and which drones stand in a leg's way."""

import dataclasses

import numpy as np

from agents.planners.deconflict import (
    DeconflictConfig,
    blockers,
    conflicts_in_time,
    current,
    goes_first,
    owes_way,
    patience_for,
    plan_at,
    plan_lateness,
    plan_times,
    point_segment_distance,
    predicted,
)
from protocol.messages import PlannedPath, TrafficEntry

A, B = np.array([0.0, 0.0, 5.0]), np.array([20.0, 0.0, 5.0])


def entry(drone, p, v=(0.0, 0.0, 0.0), t=10.0):
    return TrafficEntry(drone, p, v, t)


def test_point_segment_distance_by_hand():
    assert point_segment_distance(np.array([10.0, 3.0, 5.0]), A, B) == 3.0
    assert point_segment_distance(np.array([-4.0, 3.0, 5.0]), A, B) == 5.0  # beyond the end: to A


def test_a_hovering_drone_on_the_leg_blocks_everybody():
    hover = entry("photographer-3", (10.0, 2.0, 5.0))
    assert blockers("photographer-1", A, B, [hover], 10.5) == [hover]
    assert blockers("photographer-1", A, B, [entry("photographer-3", (10.0, 6.0, 5.0))], 10.5) == []


def test_moving_drones_give_way_by_id():
    crossing = entry("photographer-3", (10.0, -8.0, 5.0), v=(0.0, 3.0, 0.0))  # reaches the leg in ~2.7 s
    assert blockers("photographer-1", A, B, [crossing], 10.0) == []  # a larger id yields to us
    assert blockers("photographer-5", A, B, [crossing], 10.0) == [crossing]  # we yield to a smaller one
    away = entry("photographer-3", (10.0, -8.0, 5.0), v=(0.0, -3.0, 0.0))
    assert blockers("photographer-5", A, B, [away], 10.0) == []


def test_stale_reports_are_ignored():
    hover = entry("photographer-3", (10.0, 0.0, 5.0), t=1.0)
    assert blockers("photographer-1", A, B, [hover], 10.0) == []
    assert owes_way("photographer-2", entry("photographer-1", (0, 0, 0), v=(5.0, 0, 0)), DeconflictConfig())


def test_a_fast_flight_stops_for_everyone():
    crossing = entry("photographer-3", (10.0, -8.0, 5.0), v=(0.0, 3.0, 0.0))
    assert blockers("photographer-1", A, B, [crossing], 10.0) == []
    assert blockers("photographer-1", A, B, [crossing], 10.0, yield_to_all=True) == [crossing]


def test_conflicts_in_time_compare_positions_at_the_same_moment():
    # We fly +x at 5 m/s from the origin for 4 s: own[k] = (0.5 k, 0, 5), k * 0.1 s from now.
    own = np.array([[0.5 * k, 0.0, 5.0] for k in range(41)])
    ahead = entry("photographer-1", (6.0, 0.0, 5.0), v=(5.0, 0.0, 0.0), t=10.0)  # 6 m ahead, same speed
    assert conflicts_in_time("photographer-3", own, 0.1, [ahead], 10.0, 4.0) == []
    assert blockers("photographer-3", own[0], own[-1], [ahead], 10.0, yield_to_all=True) == [
        ahead
    ]  # the path check would stop
    head_on = entry("photographer-1", (20.0, 0.0, 5.0), v=(-5.0, 0.0, 0.0), t=10.0)  # meet at x = 10 after 2 s
    assert conflicts_in_time("photographer-3", own, 0.1, [head_on], 10.0, 4.0) == [head_on]
    hover = entry("photographer-1", (12.0, 3.0, 5.0), t=10.0)  # 3 m off our path
    assert conflicts_in_time("photographer-3", own, 0.1, [hover], 10.0, 4.0) == [hover]
    assert conflicts_in_time("photographer-3", own, 0.1, [hover], 10.0, 2.5) == []
    # Crossing our path at x = 15 (reached by us at 3 s), but 2 s earlier: gone by then (5 m/s, 5 m away).
    crossing = entry("photographer-1", (15.0, -5.0, 5.0), v=(0.0, 5.0, 0.0), t=10.0)
    assert conflicts_in_time("photographer-3", own, 0.1, [crossing], 10.0, 4.0) == []
    # Our own entry and stale ones are ignored.
    assert conflicts_in_time("photographer-1", own, 0.1, [head_on], 10.0, 4.0) == []
    assert conflicts_in_time("photographer-3", own, 0.1, [head_on], 20.0, 4.0) == []


def test_patience_grows_along_the_team_order():
    team = ("photographer-2", "explorer-1", "photographer-1")
    cfg = DeconflictConfig(patience_s=20.0, patience_step_s=3.0)
    assert [patience_for(d, team, cfg) for d in ("explorer-1", "photographer-1", "photographer-2")] == [
        20.0,
        23.0,
        26.0,
    ]
    assert patience_for("photographer-9", team, cfg) == 20.0  # not in the team: the base
    # the one that runs out of patience first is the one the other gives way to once it moves
    assert owes_way("photographer-2", entry("photographer-1", (0.0, 0.0, 5.0), v=(2.0, 0.0, 0.0)), cfg)


# ---- predicting a drone from the plan it told the GCS ----------------------------------------
# A plan flying +x at 2 m/s from (0, 10, 5), starting at t = 10 s: a point every 0.5 s, 11 points
# (the last, (10, 10, 5), at t = 15 s).
PLAN = PlannedPath(t0_s=10.0, dt_s=0.5, points_W=tuple((1.0 * k, 10.0, 5.0) for k in range(11)))


def on_plan(p, t, v=(2.0, 0.0, 0.0)):
    return TrafficEntry("photographer-2", p, v, t, PLAN)


def test_a_plan_is_interpolated_and_held_at_its_ends():
    at = plan_at(PLAN, np.array([9.0, 10.0, 11.25, 14.9, 20.0]))
    assert np.allclose(at, [[0, 10, 5], [0, 10, 5], [2.5, 10, 5], [9.8, 10, 5], [10, 10, 5]])
    assert np.allclose(plan_times(PLAN)[[0, -1]], [10.0, 15.0])


def test_lateness_is_the_smallest_that_puts_the_drone_where_it_was_heard():
    assert plan_lateness(on_plan((4.0, 10.0, 5.0), 12.0)) == 0.0  # on time: x = 4 at t = 12
    assert plan_lateness(on_plan((2.0, 10.0, 5.0), 13.0)) == 2.0  # where the plan was at t = 11
    assert plan_lateness(on_plan((2.0, 14.0, 5.0), 13.0)) is None  # 4 m off the plan: not on it
    # never early: at x = 8.5 (plan time 14.25) heard at t = 12 matches no plan point up to
    # t = 12.5 (x <= 5) within 3 m
    assert plan_lateness(on_plan((8.5, 10.0, 5.0), 12.0)) is None
    assert plan_lateness(TrafficEntry("photographer-2", (0.0, 0.0, 5.0), (0, 0, 0), 12.0)) is None  # no plan


def test_a_drone_on_a_plan_is_predicted_by_it_as_late_as_it_may_have_become():
    e = on_plan((2.0, 10.0, 5.0), 12.0)  # 1 s late when heard at t = 12
    # heard just now: one hypothesis, 1 s late: at t = 14 it is where the plan was at t = 13 (x = 6)
    assert np.allclose(predicted(e, np.array([14.0]), 12.0), [[[6.0, 10.0, 5.0]]])
    # heard 2 s ago (t = 14 now): since then it may have stopped: 1, 2 or 3 s late (1 s steps)
    late = predicted(e, np.array([14.0]), 14.0)
    assert np.allclose(late[:, 0, 0], [6.0, 4.0, 2.0])
    # asked for extra lateness on top (before setting off out of comm)
    assert predicted(e, np.array([14.0]), 14.0, extra_late_s=2.0).shape == (5, 1, 3)
    # off its plan, or with none: its last velocity, and nothing beyond the horizon
    off = TrafficEntry("photographer-2", (2.0, 0.0, 5.0), (1.0, 0.0, 0.0), 12.0)
    far = predicted(off, np.array([13.0, 12.0 + 10.0]), 12.0)
    assert np.allclose(far[0, 0], [3.0, 0.0, 5.0]) and np.all(np.isnan(far[0, 1]))


def test_conflicts_follow_the_plan_not_the_velocity():
    # We wait at (6, 10, 5) from now (t = 12) for 4 s: own[k], k * 0.1 s from now.
    own = np.tile([6.0, 10.0, 5.0], (41, 1))
    # The other, heard now at x = 4 on time, will pass through us at t = 13 on its plan...
    on_time = on_plan((4.0, 10.0, 5.0), 12.0)
    assert conflicts_in_time("photographer-3", own, 0.1, [on_time], 12.0, 2.0) == [on_time]
    # ...while one heading at us at 2 m/s but about to turn off (+y) on its plan is no conflict,
    # though its velocity alone would say it is.
    turning_plan = PlannedPath(12.0, 0.5, ((4.0, 10.0, 5.0), (4.0, 11.0, 5.0), (4.0, 12.0, 5.0), (4.0, 13.0, 5.0)))
    turning = TrafficEntry("photographer-2", (4.0, 10.0, 5.0), (2.0, 0.0, 0.0), 12.0, turning_plan)
    assert conflicts_in_time("photographer-3", own, 0.1, [turning], 12.0, 2.0) == []
    no_plan = TrafficEntry("photographer-2", (4.0, 10.0, 5.0), (2.0, 0.0, 0.0), 12.0)
    assert conflicts_in_time("photographer-3", own, 0.1, [no_plan], 12.0, 2.0) == [no_plan]
    # Own points given as NaN are not checked.
    assert conflicts_in_time("photographer-3", np.full((41, 3), np.nan), 0.1, [on_time], 12.0, 2.0) == []


def test_a_plan_heard_before_its_drone_left_comm_counts_only_before_setting_off():
    # Heard at t = 10, on time, at the plan's start; now t = 14: too old for checks in flight,
    # but its plan (0..10 s late by now) still tells where it may be, for a check before setting off.
    e = on_plan((0.0, 10.0, 5.0), 10.0)
    own = np.tile([6.0, 10.0, 5.0], (21, 1))  # at x = 6 for the next 2 s
    assert conflicts_in_time("photographer-3", own, 0.1, [e], 14.0, 2.0) == []
    assert conflicts_in_time("photographer-3", own, 0.1, [e], 14.0, 2.0, stale=True) == [e]
    assert current(e, 14.0) and not current(e, 15.0 + DeconflictConfig().max_late_s + 0.1)


def test_a_hovering_drone_is_taken_to_stay_put_however_its_plan_goes_on():
    # photographer-2 waits at (0, 10, 5), its plan flying on +x through (6, 10, 5) 3 s late by now;
    # it may be waiting for us. We fly along y = 10 from x = 4 to 8: past where it would be, not
    # past where it is.
    waiting = TrafficEntry("photographer-2", (0.0, 10.0, 5.0), (0.0, 0.0, 0.0), 13.0, PLAN)
    assert plan_lateness(waiting) == 3.0
    a, b = np.array([4.0, 10.0, 5.0]), np.array([8.0, 10.0, 5.0])
    assert blockers("photographer-3", a, b, [waiting], 13.0) == []
    own = np.array([[4.0 + 0.1 * k, 10.0, 5.0] for k in range(41)])
    assert conflicts_in_time("photographer-3", own, 0.1, [waiting], 13.0, 2.0) == []
    # the same drone moving on its plan is in the way
    moving = TrafficEntry("photographer-2", (0.0, 10.0, 5.0), (2.0, 0.0, 0.0), 13.0, PLAN)
    assert blockers("photographer-3", a, b, [moving], 13.0) == [moving]
    # and before setting off out of comm, its plan counts even while it hovers
    assert conflicts_in_time("photographer-3", own, 0.1, [waiting], 13.0, 2.0, stale=True) == [waiting]


def test_of_two_drones_waiting_for_each_other_the_smaller_id_goes_first():
    waits_for_1 = TrafficEntry(
        "photographer-3", (10.0, 2.0, 5.0), (0.0, 0.0, 0.0), 10.0, giving_way_to=("photographer-1",)
    )
    assert goes_first("photographer-1", [waits_for_1])
    assert not goes_first("photographer-1", [])
    # It waits for someone else, or moves, or has the smaller id: we go on waiting.
    for other in (
        dataclasses.replace(waits_for_1, giving_way_to=("photographer-2",)),
        dataclasses.replace(waits_for_1, v_W=(1.0, 0.0, 0.0)),
        dataclasses.replace(waits_for_1, drone_id="explorer-1"),
    ):
        assert not goes_first("photographer-1", [other])
    # Every drone we wait for must be waiting for us.
    assert not goes_first("photographer-1", [waits_for_1, entry("photographer-2", (12.0, 0.0, 5.0))])
