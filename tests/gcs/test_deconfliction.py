"""The GCS's check of a flight plan against the approved ones, by hand.

Plans here fly straight at 5 m/s with a node a second; the allowance is 0.5 m (no drift unless a
test says so), so two drones must stay 4.5 m apart."""

import math

import numpy as np
import pytest

from gcs.deconfliction import DeconflictionConfig, PlanBoard, delayed, position_at
from protocol.messages import PlannedPath

NO_DRIFT = DeconflictionConfig(r_sep_m=4.0, allowance_m=0.5, drift_m_per_s=0.0)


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


def test_the_allowance_grows_with_look_ahead():
    # Side by side 5 m apart: with 0.05 m/s of drift the 4.5 m needed now reach 5 m at t = 10 s.
    cfg = DeconflictionConfig(r_sep_m=4.0, allowance_m=0.5, drift_m_per_s=0.05)
    board = PlanBoard(cfg)
    board.approve("photographer-2", straight((-20.0, 5.0, 10.0), (20.0, 5.0, 10.0), n=9))
    assert board.conflicts("photographer-1", EAST, now_s=0.0) == []  # side by side until t = 8
    later = straight((-20.0, 0.0, 10.0), (20.0, 0.0, 10.0), t0_s=12.0)  # photographer-2 rests at (20, 5)
    board.approve("photographer-2", straight((-20.0, 5.0, 10.0), (20.0, 5.0, 10.0), t0_s=12.0))
    (c,) = board.conflicts("photographer-1", later, now_s=0.0)
    assert c.distance_m == pytest.approx(5.0) and c.required_m > 5.0
