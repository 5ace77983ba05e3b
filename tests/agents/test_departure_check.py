"""Before a flight that leaves comm, a drone waits while its stretches out of comm would meet
another drone's plan, that plan heard before the other left comm (agents.traffic_flight
TrafficAwareFlight.wait_for_plan), with the pilot, clock and GCS traffic faked (sim time only)."""

import threading
from types import SimpleNamespace

import numpy as np

from agents.planners.astar import PathPlanner
from agents.traffic_flight import DEPARTURE_LATE_S, TrafficAwareFlight
from agents.trajectory import Run, planned_path
from protocol.messages import TrafficEntry
from tests.agents.fakes import FakeClock, FakePilot

SPEED_M_S = 10.0
RADIUS_M = 4.0
# The antenna at the origin with a 50 m range (45 m counted on); we fly +x from it to x = 100 m
# at 10 m/s (rest to rest, 10 m/s^2): out of comm past x = 45.
OUT = Run(np.array([[0.0, 0.0, 10.0], [100.0, 0.0, 10.0]]), np.zeros(2), SPEED_M_S, 10.0)


class Link:
    def __init__(self, entries: list[TrafficEntry]) -> None:
        self.entries = entries

    def traffic(self, now_s: float, max_age_s: float) -> list[TrafficEntry]:
        return self.entries


def crossing(x_m: float, at_x_s: float, heard_s: float) -> TrafficEntry:
    """Another drone flying +y at 10 m/s across x = x_m, through y = 0 at `at_x_s`, on time when
    heard (at `heard_s`)."""
    leg = Run(np.array([[x_m, -60.0, 10.0], [x_m, 60.0, 10.0]]), np.zeros(2), SPEED_M_S, 1e3)
    t0 = at_x_s - 6.0  # (nearly) constant speed: 60 m in 6 s
    plan = planned_path([leg], t0)
    here = leg.sample(heard_s - t0).p_W
    return TrafficEntry("photographer-1", tuple(here), (0.0, SPEED_M_S, 0.0), heard_s, plan)


def departure(entries: list[TrafficEntry]) -> tuple[float, list]:
    clock = FakeClock()
    ctx = SimpleNamespace(
        drone_id="photographer-2",
        link=Link(entries),
        clock=clock,
        stop=threading.Event(),
        cfg=SimpleNamespace(team=("photographer-1", "photographer-2")),
        scenario=SimpleNamespace(boxes=lambda: [], antenna_W=(0.0, 0.0, 5.0), comm=SimpleNamespace(d_max_m=50.0)),
    )
    pilot = FakePilot(clock)
    pilot.last = OUT.sample(0.0)
    planner = PathPlanner([], np.array([-10.0, -70.0, 0.0]), np.array([110.0, 70.0, 20.0]), 1.0, 2.0)
    flight = TrafficAwareFlight(ctx, pilot, planner, SPEED_M_S, 10.0)
    left = flight.wait_for_plan(planned_path([OUT], clock.t), RADIUS_M)
    return clock.t, left


def test_it_waits_for_a_plan_crossing_its_way_out_of_comm_to_be_past():
    # We would reach x = 80 at 8.5 s. The other, heard 5 s ago (t = -5) on time, crosses x = 80
    # at t = -1, but by now may be up to 5 s later than then, 4 s more (DEPARTURE_LATE_S) while we
    # are out of comm, and later still the longer we wait (up to 10 s in all): through y = 0
    # between t = -1 and t = -1 + min(5 + w, 10) + 4 for a wait w. We would meet it unless
    # w + 8.5 > -1 + 14 + 4 m / 10 m/s, i.e. w > 4.9 s (in 0.5 s steps: 5 s).
    assert DEPARTURE_LATE_S == 4.0
    waited, left = departure([crossing(80.0, at_x_s=-1.0, heard_s=-5.0)])
    assert left == [] and abs(waited - 5.0) < 0.51


def test_a_plan_crossing_only_where_we_are_in_comm_is_left_to_the_checks_in_flight():
    waited, left = departure([crossing(30.0, at_x_s=3.0, heard_s=-5.0)])  # x = 30: in comm
    assert waited == 0.0 and left == []


def test_a_plan_long_flown_is_no_reason_to_wait():
    # crossed x = 80 at t = -30 (its plan ended at t = -24), heard then: at most 10 s late, gone
    waited, left = departure([crossing(80.0, at_x_s=-30.0, heard_s=-30.0)])
    assert waited == 0.0 and left == []
