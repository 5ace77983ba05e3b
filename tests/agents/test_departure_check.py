"""Before a flight that leaves comm, a drone waits while its stretches out of comm would meet
another drone's plan, that plan heard before the other left comm (agents.core.steps.SetOff),
the step driven alone (fakes.StepCore) by the shared CoreHarness in hand-moved sim time, the
traffic made by hand."""

import numpy as np

from agents.core.actions import Controls
from agents.core.flight_context import CommGeometry, FlightContext
from agents.core.give_way import GiveWay
from agents.core.steps import DEPARTURE_LATE_S, SetOff
from agents.planners.astar import PathPlanner
from agents.trajectory import Run, planned_path
from protocol.messages import TrafficEntry
from tests.agents.core_harness import CoreHarness
from tests.agents.fakes import StepCore

SPEED_M_S = 10.0
RADIUS_M = 4.0
# The antenna at the origin with a 50 m range (45 m counted on); we fly +x from it to x = 100 m
# at 10 m/s (rest to rest, 10 m/s^2): out of comm past x = 45.
OUT = Run(np.array([[0.0, 0.0, 10.0], [100.0, 0.0, 10.0]]), np.zeros(2), SPEED_M_S, 10.0)


def crossing(x_m: float, at_x_s: float, heard_s: float) -> TrafficEntry:
    """Another drone flying +y at 10 m/s across x = x_m, through y = 0 at `at_x_s`, on time when
    heard (at `heard_s`)."""
    leg = Run(np.array([[x_m, -60.0, 10.0], [x_m, 60.0, 10.0]]), np.zeros(2), SPEED_M_S, 1e3)
    t0 = at_x_s - 6.0  # (nearly) constant speed: 60 m in 6 s
    plan = planned_path([leg], t0)
    here = leg.sample(heard_s - t0).p_W
    return TrafficEntry("photographer-1", tuple(here), (0.0, SPEED_M_S, 0.0), heard_s, plan)


def departure(entries: list[TrafficEntry], approved: bool = False) -> tuple[float, list]:
    """When it set off (sim time from 0), and the drones still in the way then."""
    planner = PathPlanner([], np.array([-10.0, -70.0, 0.0]), np.array([110.0, 70.0, 20.0]), 1.0, 2.0)
    comm = CommGeometry(np.array([0.0, 0.0, 5.0]), 50.0, ())
    fc = FlightContext("photographer-2", ("photographer-1", "photographer-2"), Controls(), planner, comm)
    core = StepCore(fc, lambda now: SetOff(fc, GiveWay(fc), [OUT], RADIUS_M, now, approved))
    h = CoreHarness(core, OUT.sample(0.0).p_W)
    h.traffic = lambda t, pose: tuple(entries)
    fc.traffic = tuple(entries)
    h.start()
    assert h.run_until(lambda h: core.done, 60.0), "never set off"
    # It told the others the flight once, timed from the moment it set off.
    ((t_told, told),) = h.published
    assert t_told == told.t0_s == h.t and fc.controls.plan is told
    assert told.points_W == planned_path([OUT], h.t).points_W
    assert isinstance(core.step, SetOff)
    return h.t, core.step.left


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
    # Even one heard on its plan just now, through x = 30 as we pass it (5 m accelerating in 1 s,
    # then 25 m at 10 m/s: at 3.5 s), which a check of the whole flight would wait for.
    waited, left = departure([crossing(30.0, at_x_s=3.5, heard_s=-1.0)])
    assert waited == 0.0 and left == []


def test_a_plan_long_flown_is_no_reason_to_wait():
    # crossed x = 80 at t = -30 (its plan ended at t = -24), heard then: at most 10 s late, gone
    waited, left = departure([crossing(80.0, at_x_s=-30.0, heard_s=-30.0)])
    assert waited == 0.0 and left == []


def test_an_approved_flight_sets_off_at_once_whatever_it_heard():
    # The crossing it waits 5 s for above: the GCS approved this flight against every approved
    # one, so its timing is the contract (waiting here would break it).
    waited, left = departure([crossing(80.0, at_x_s=-1.0, heard_s=-5.0)], approved=True)
    assert waited == 0.0 and left == []
