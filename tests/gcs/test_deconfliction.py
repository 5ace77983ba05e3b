"""The GCS's check of a flight plan against the approved ones, by hand.

Plans here fly straight at 5 m/s with a node a second; the allowance is 0.5 m (no drift unless a
test says so), so two drones must stay 4.5 m apart."""

import math

import numpy as np
import pytest

from gcs.deconfliction import DeconflictionConfig, PlanBoard, delayed, position_at
from protocol.messages import PlannedPath

NO_DRIFT = DeconflictionConfig(r_sep_m=4.0, allowance_m=0.5, timing_s=0.0, drift_s_per_s=0.0, max_window_s=0.0)


def straight(start, end, t0_s=0.0, n=9) -> PlannedPath:
    pts = np.linspace(np.asarray(start, float), np.asarray(end, float), n)
    return PlannedPath(t0_s=t0_s, dt_s=1.0, points_W=tuple(tuple(map(float, p)) for p in pts))


def hover(p, t0_s, duration_s) -> PlannedPath:
    return PlannedPath(t0_s=t0_s, dt_s=duration_s, points_W=(tuple(p), tuple(p)))


EAST = straight((-20.0, 0.0, 10.0), (20.0, 0.0, 10.0))  # through the origin at t = 4
NORTH = straight((0.0, -20.0, 10.0), (0.0, 20.0, 10.0))  # the same, crossing it at right angles


def test_a_plan_holds_before_its_start_and_rests_after_its_end():
    p = position_at(EAST, np.array([-3.0, 0.0, 2.5, 8.0, 20.0]))
    np.testing.assert_allclose(p[:, 0], [-20.0, -20.0, -7.5, 20.0, 20.0])


def test_two_crossing_plans_the_second_is_delayed_by_the_smallest_clearing_delta():
    # NORTH started D later: A at x = u, B at y = u - 5 D (u = 5 t - 20); the distance
    # sqrt(u^2 + (u - 5 D)^2) is smallest at u = 2.5 D: 2.5 sqrt(2) D. Clear of 4.5 m from
    # D = 4.5 / (2.5 sqrt 2) = 1.2728 s.
    board = PlanBoard(NO_DRIFT)
    board.approve("photographer-2", EAST)
    verdict = board.check("photographer-1", NORTH, now_s=0.0)
    assert verdict.kind == "delay" and verdict.conflicting == ("photographer-2",)
    (c,) = verdict.conflicts
    assert c.t_s == pytest.approx(4.0) and c.distance_m == pytest.approx(0.0, abs=1e-9)
    smallest = 4.5 / (2.5 * math.sqrt(2.0))
    assert smallest <= verdict.delay_s <= smallest + NO_DRIFT.delay_resolution_s
    assert board.conflicts("photographer-1", delayed(NORTH, verdict.delay_s), 0.0) == []
    assert board.conflicts("photographer-1", delayed(NORTH, smallest - 0.01), 0.0) != []


def test_a_crossing_between_the_nodes_is_seen():
    # Nodes 8 s apart: both drones are 20 m from the origin at every node, and cross it at t = 4.
    board = PlanBoard(NO_DRIFT)
    board.approve("photographer-2", straight((-20.0, 0.0, 10.0), (20.0, 0.0, 10.0), n=2))
    b = straight((0.0, -20.0, 10.0), (0.0, 20.0, 10.0), n=2)
    assert [c.other for c in board.conflicts("photographer-1", b, 0.0)] == ["photographer-2"]


def test_a_plan_no_delay_clears_is_to_be_replanned_round_the_blocker():
    # photographer-2 photographs at the crossing for a minute: waiting 30 s does not clear it.
    board = PlanBoard(NO_DRIFT)
    board.approve("photographer-2", hover((0.0, 0.0, 10.0), 0.0, 60.0))
    verdict = board.check("photographer-1", NORTH, now_s=0.0)
    assert verdict.kind == "replan" and verdict.conflicting == ("photographer-2",) and verdict.delay_s == 0.0


def test_plans_apart_are_approved_and_a_drone_never_conflicts_with_itself():
    board = PlanBoard(NO_DRIFT)
    board.approve("photographer-2", straight((-20.0, 5.0, 10.0), (20.0, 5.0, 10.0)))  # 5 m beside EAST
    assert board.check("photographer-1", EAST, 0.0).kind == "approved"
    assert board.check("photographer-2", straight((-20.0, 0.0, 10.0), (20.0, 0.0, 10.0)), 0.0).kind == "approved"
    board.withdraw("photographer-2")
    assert board.approved == {}


def test_either_drone_may_run_early_or_late_by_the_timing_window():
    # With a window w the other may be w ahead of its plan: the clearing delay grows by w (the
    # 1.2728 s above), within the window grid's step (0.08 s at 5 m/s) and its 0.2 m allowance.
    w = 1.0
    cfg = DeconflictionConfig(r_sep_m=4.0, allowance_m=0.5, timing_s=w, drift_s_per_s=0.0, max_window_s=1.5)
    board = PlanBoard(cfg)
    board.approve("photographer-2", EAST)
    verdict = board.check("photographer-1", NORTH, now_s=0.0)
    assert verdict.kind == "delay"
    step = cfg.window_step_m / 5.0
    assert 4.5 / (2.5 * math.sqrt(2.0)) + w - step <= verdict.delay_s
    assert verdict.delay_s <= 4.7 / (2.5 * math.sqrt(2.0)) + w + cfg.delay_resolution_s


def test_a_drone_at_rest_is_passed_as_close_as_on_time_whatever_the_window():
    # A timing slip moves the passer along its own path: 5 m beside a hovering drone stays 5 m.
    cfg = DeconflictionConfig(r_sep_m=4.0, allowance_m=0.5, timing_s=1.5, drift_s_per_s=0.0, max_window_s=1.5)
    board = PlanBoard(cfg)
    board.approve("photographer-3", hover((0.0, 5.0, 10.0), 0.0, 600.0))
    assert board.check("photographer-1", EAST, now_s=0.0).kind == "approved"
    board.approve("photographer-3", hover((0.0, 4.4, 10.0), 0.0, 600.0))
    (c,) = board.conflicts("photographer-1", EAST, now_s=0.0)
    assert c.t_s == pytest.approx(4.0) and c.distance_m == pytest.approx(4.4) and c.required_m == pytest.approx(4.5)


def test_the_timing_window_grows_with_look_ahead():
    # NORTH 2 s after EAST clears 1.27 s + the window: 0.25 s at the crossing at t = 4-6 (0.05 s
    # per s of look-ahead) does, 1.25 s at the same crossing 20 s later does not.
    cfg = DeconflictionConfig(r_sep_m=4.0, allowance_m=0.5, timing_s=0.0, drift_s_per_s=0.05, max_window_s=1.5)
    board = PlanBoard(cfg)
    board.approve("photographer-2", EAST)
    assert board.conflicts("photographer-1", delayed(NORTH, 2.0), now_s=0.0) == []
    board.approve("photographer-2", delayed(EAST, 20.0))
    (c,) = board.conflicts("photographer-1", delayed(NORTH, 22.0), now_s=0.0)
    assert c.other == "photographer-2" and c.distance_m < c.required_m


def test_a_stop_and_go_route_may_run_late_by_its_rate_and_is_cleared_for_that():
    # EAST may fall 0.5 s behind per second flown (its stops may last longer than planned): at
    # time t it is anywhere between x = 5 t - 20 and x = 2.5 t - 20. NORTH started D later is at
    # y = 5 (t - D) - 20: EAST can be at the origin until t = 8, so D > 4; after t = 8 (lateness
    # maxed at the crossing) with a = D - 4 the distance^2 6.25 e^2 + 25 (e - a)^2 (t = 8 + e) is
    # smallest at e = 0.8 a: sqrt(5) a. Clear of 4.5 m from a = 2.012 s: D = 6.012 s (the
    # window grid's 0.2 m and the lateness taken at each interval's end add a little).
    board = PlanBoard(NO_DRIFT)
    board.approve("photographer-2", EAST, late_s_per_s=0.5)
    assert board.conflicts("photographer-1", delayed(NORTH, 2.0), 0.0) != []  # clear were it on time
    verdict = board.check("photographer-1", NORTH, now_s=0.0)
    assert verdict.kind == "delay"
    assert 4.0 + 4.5 / math.sqrt(5.0) <= verdict.delay_s <= 4.0 + 4.7 / math.sqrt(5.0) + 0.3
    # and the same when the late one is the plan checked
    board = PlanBoard(NO_DRIFT)
    board.approve("photographer-2", delayed(NORTH, 2.0))
    assert board.conflicts("photographer-1", EAST, 0.0) == []
    assert board.conflicts("photographer-1", EAST, 0.0, late_s_per_s=0.5) != []


def test_a_drone_keeps_to_its_entry_within_the_allowance_of_the_widest_window():
    # EAST is at x = 5 (t - 4); the window at most 1.5 s: x in [-7.5, 7.5] at t = 4, and the
    # allowance 0.5 m + the grid's 0.4 m.
    cfg = DeconflictionConfig(r_sep_m=4.0, allowance_m=0.5, window_step_m=0.4, max_window_s=1.5)
    board = PlanBoard(cfg)
    assert not board.keeps_to("photographer-1", (0.0, 0.0, 10.0), 4.0)  # no entry at all
    board.approve("photographer-1", EAST)
    assert board.keeps_to("photographer-1", (0.0, 0.0, 10.0), 4.0)  # on time
    assert board.keeps_to("photographer-1", (8.0, 0.0, 10.0), 4.0)  # 1.5 s early and 0.5 m on
    assert not board.keeps_to("photographer-1", (8.5, 0.0, 10.0), 4.0)  # 1.0 m past the window's reach
    assert board.keeps_to("photographer-1", (0.0, 0.8, 10.0), 4.0)
    assert not board.keeps_to("photographer-1", (0.0, 1.0, 10.0), 4.0)  # 1.0 m off the path
    assert not board.keeps_to("photographer-1", (-13.0, 0.0, 10.0), 4.0)  # 2.6 s late
    # Allowed 0.25 s/s of lateness, at t = 4 it may be 1 s later still: x from -12.5.
    board.approve("photographer-1", EAST, late_s_per_s=0.25)
    assert board.keeps_to("photographer-1", (-13.0, 0.0, 10.0), 4.0)
    assert not board.keeps_to("photographer-1", (-13.5, 0.0, 10.0), 4.0)
    # At rest after its end, where it ended.
    assert board.keeps_to("photographer-1", (20.0, 0.0, 10.0), 60.0)
