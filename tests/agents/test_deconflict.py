"""Who gives way to whom, and which drones stand in a leg's way."""
import numpy as np

from agents.planners.deconflict import (DeconflictConfig, blockers, conflicts_in_time, owes_way,
                                       patience_for, point_segment_distance)
from protocol.messages import TrafficEntry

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
    assert blockers("photographer-3", own[0], own[-1], [ahead], 10.0, yield_to_all=True) == [ahead]  # the path check would stop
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
    assert [patience_for(d, team, cfg) for d in ("explorer-1", "photographer-1", "photographer-2")] == [20.0, 23.0, 26.0]
    assert patience_for("photographer-9", team, cfg) == 20.0  # not in the team: the base
    # the one that runs out of patience first is the one the other gives way to once it moves
    assert owes_way("photographer-2", entry("photographer-1", (0.0, 0.0, 5.0), v=(2.0, 0.0, 0.0)), cfg)
