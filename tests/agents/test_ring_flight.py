"""A coverage ring flown at speed gives way to a drone hovering on it (agents.core.fly_run.FlyRun),
and the give-way rules every flight step shares (agents.core.give_way, agents.core.fly_path), the
steps driven alone by the shared CoreHarness in hand-moved sim time, the GCS's traffic made by hand."""

import numpy as np
import pytest

from agents.core.actions import Controls
from agents.core.flight_context import CommGeometry, FlightContext
from agents.core.fly_path import FlyPath
from agents.core.fly_run import FlyRun, next_index, stretch_ahead
from agents.core.give_way import GiveWay, Outcome
from agents.planners.astar import PathPlanner
from agents.planners.deconflict import DeconflictConfig
from protocol.messages import NO_PLAN, TrafficEntry
from tests.agents.core_harness import DT_S, CoreHarness
from tests.agents.fakes import StepCore

RING = np.array([[x, 0.0, 10.0] for x in np.arange(0.0, 62.0, 2.0)])
NO_COMM = CommGeometry(np.zeros(3), 1e6, ())


def hovering(blocker_W, gone_at_s: float, blocker_id: str = "photographer-1", giving_way_to: tuple = ()):
    """The GCS's traffic: one drone hovering at blocker_W, heard at every instant until gone_at_s."""

    def traffic(now_s: float) -> tuple[TrafficEntry, ...]:
        if now_s >= gone_at_s:
            return ()
        return (TrafficEntry(blocker_id, tuple(blocker_W), (0.0, 0.0, 0.0), now_s, giving_way_to=giving_way_to),)

    return traffic


def drive(fc: FlightContext, core: StepCore, start_W, traffic) -> CoreHarness:
    """Fly the step to its end (at most 120 s of sim time), the traffic heard from the start."""
    h = CoreHarness(core, start_W)
    h.traffic = lambda t, pose: traffic(t)
    fc.traffic = traffic(0.0)
    h.start()
    assert h.run_until(lambda h: core.done, 120.0), f"the step not over after 120 s: {core.step}"
    return h


def context(drone_id: str = "explorer-1", team: tuple = (), hi=(75.0, 30.0, 30.0)) -> FlightContext:
    planner = PathPlanner([], np.array([-10.0, -30.0, 0.0]), np.array(hi), margin_m=1.0, resolution_m=1.0)
    return FlightContext(drone_id, team, Controls(), planner, NO_COMM)


def fly_past(blocker_W: np.ndarray, gone_at_s: float) -> tuple[FlightContext, CoreHarness]:
    fc = context()
    give_way = GiveWay(fc, DeconflictConfig(patience_s=4.0))
    core = StepCore(fc, lambda now: FlyRun(fc, give_way, RING, np.zeros(len(RING)), 8.0, 5.0, 2.0, now))
    return fc, drive(fc, core, RING[0], hovering(blocker_W, gone_at_s))


def closest_while_there(h: CoreHarness, blocker_W: np.ndarray, gone_at_s: float) -> float:
    return min(float(np.linalg.norm(p - blocker_W)) for t, p in h.track if t < gone_at_s)


def test_the_stretch_ahead_runs_from_here_along_the_run_points_ahead():
    pts = np.array([[0.0, 0, 0], [10.0, 0, 0], [20.0, 0, 0], [30.0, 0, 0]])
    # Nearest point 10 m, behind us (we are past it): the next one is ahead.
    assert next_index(pts, np.array([12.0, 1.0, 0.0])) == 2
    assert next_index(pts, np.array([8.0, 0.0, 0.0])) == 1  # nearest point 10 m, still ahead
    assert next_index(pts, np.array([31.0, 0.0, 0.0])) == 3  # past the last: the last
    # From x = 12: 8 m to x = 20 (7 m left of 15), 10 m more to x = 30 (gone): ends there.
    got = stretch_ahead(pts, np.array([12.0, 0.0, 0.0]), 15.0)
    assert np.allclose(got, [[12, 0, 0], [20, 0, 0], [30, 0, 0]])
    got = stretch_ahead(pts, np.array([12.0, 0.0, 0.0]), 5.0)  # the first point ahead is past 5 m
    assert np.allclose(got, [[12, 0, 0], [20, 0, 0]])


def test_the_ring_waits_for_a_drone_hovering_on_it_and_goes_on_once_it_leaves():
    # 8 m along the ring: flown without a stop the drone would pass it at 2.8 s; it leaves at 3.9 s,
    # within the 4 s patience.
    blocker = np.array([8.0, 0.0, 10.0])
    fc, h = fly_past(blocker, gone_at_s=3.9)
    assert fc.detours == 0 and fc.waits == 1
    assert closest_while_there(h, blocker, 3.9) > 2 * 3.0  # stopped short of it
    assert np.allclose(h.track[-1][1], RING[-1], atol=1e-6)  # then flew the rest of the ring
    xs = [p[0] for _, p in h.track]
    assert all(b >= a - 1e-9 for a, b in zip(xs, xs[1:]))  # never backwards
    # The run was its plan all along (told again as it went on from the stop), cleared at the end.
    plans = [plan for _t, plan in h.published]
    assert len(plans) == 3 and plans[-1] is NO_PLAN
    assert np.allclose(plans[1].points_W[-1], RING[-1]) and fc.controls.plan is NO_PLAN


def test_the_ring_flies_round_a_drone_that_stays_in_the_way():
    blocker = np.array([30.0, 0.0, 10.0])
    fc, h = fly_past(blocker, gone_at_s=1e9)
    assert fc.detours == 1
    assert closest_while_there(h, blocker, 1e9) >= 3.0  # round it, at least its radius away
    assert np.allclose(h.track[-1][1], RING[-1], atol=1e-6)
    assert h.t < 60.0  # waited the 4 s patience, not forever


def wait_at_spot(give_way: GiveWay, h_fc: FlightContext, traffic, t0_s: float) -> tuple[Outcome, float]:
    """Give way at x = 0 for the leg to x = 20, stepping sim time by hand; the outcome and when."""
    a, b = np.array([0.0, 0.0, 10.0]), np.array([20.0, 0.0, 10.0])
    t = t0_s
    h_fc.traffic = traffic(t)
    outcome = give_way.begin(t, a, 0.0, lambda now: h_fc.in_way(a, b, now, give_way.cfg))
    while outcome is Outcome.WAITING:
        assert t < t0_s + 60.0, "still waiting after 60 s"
        t += DT_S
        h_fc.traffic = traffic(t)
        outcome = give_way.tick(t)
    return outcome, t


def test_of_two_drones_in_each_others_way_the_first_in_the_team_stops_waiting_first():
    # A drone hovering on our leg for good; we wait our patience (4 s + 2 s per drone before us).
    gave_up = {}
    team = ("explorer-1", "photographer-1", "photographer-2")
    traffic = hovering(np.array([10.0, 0.0, 10.0]), 1e9, blocker_id="photographer-3")
    for me in ("photographer-1", "photographer-2"):
        fc = context(me, team)
        give_way = GiveWay(fc, DeconflictConfig(patience_s=4.0, patience_step_s=2.0))
        outcome, gave_up[me] = wait_at_spot(give_way, fc, traffic, 0.0)
        assert outcome is Outcome.GAVE_UP and [e.drone_id for e in give_way.entries] == ["photographer-3"]
    assert gave_up["photographer-1"] == pytest.approx(4.0 + 2.0, abs=0.6)
    assert gave_up["photographer-2"] == pytest.approx(4.0 + 4.0, abs=0.6)
    # asked again at once, at the same spot (e.g. by the next way of flying on), it does not wait again
    t_again = gave_up["photographer-2"]
    outcome, t = wait_at_spot(give_way, fc, traffic, t_again)
    assert outcome is Outcome.GAVE_UP and t == t_again
    assert [e.drone_id for e in give_way.entries] == ["photographer-3"]


def test_a_drone_too_near_to_plan_round_is_left_straight_up_first():
    # It hovers 1 m ahead of us on our way for good: inside the room kept round it, so no path
    # round it can start here. We climb 6 m, then fly round it, never within 2 m of it.
    blocker = np.array([1.0, 0.0, 10.0])
    fc = context(hi=(40.0, 30.0, 30.0))
    give_way = GiveWay(fc, DeconflictConfig(patience_s=4.0))
    path = [np.array([0.0, 0.0, 10.0]), np.array([20.0, 0.0, 10.0])]
    core = StepCore(fc, lambda now: FlyPath(fc, give_way, path, 0.0, 0.0, 5.0, 2.0, now, publish=False))
    h = drive(fc, core, path[0], hovering(blocker, 1e9))
    assert fc.detours == 1
    assert np.allclose(h.track[-1][1], [20.0, 0.0, 10.0], atol=1e-6)
    assert max(p[2] for _, p in h.track) == pytest.approx(16.0, abs=0.01)
    assert min(float(np.linalg.norm(p - blocker)) for _, p in h.track) >= 1.0 - 1e-6  # never nearer than at the start
    assert min(float(np.linalg.norm(p - blocker)) for _, p in h.track if p[2] > 12.0) >= 2.0


def test_of_two_drones_waiting_for_each_other_the_first_in_the_team_goes_at_once():
    # As above, 1 m apart, but the other drone's status says it waits for us. photographer-1 (the
    # smaller id) stops waiting at once, climbs and flies round; photographer-3 (the larger)
    # waits its patience (the other one will go first). Each tells, while waiting, whom it waits for.
    seen_waiting = {}
    done_at = {}
    for me, other in (("photographer-1", "photographer-3"), ("photographer-3", "photographer-1")):
        fc = context(me, hi=(40.0, 30.0, 30.0))
        give_way = GiveWay(fc, DeconflictConfig(patience_s=4.0))
        path = [np.array([0.0, 0.0, 10.0]), np.array([20.0, 0.0, 10.0])]
        core = StepCore(fc, lambda now: FlyPath(fc, give_way, path, 0.0, 0.0, 5.0, 2.0, now, publish=False))
        traffic = hovering(np.array([1.0, 0.0, 10.0]), 1e9, other, giving_way_to=(me,))
        h = CoreHarness(core, path[0])
        h.traffic = lambda t, pose: traffic(t)
        fc.traffic = traffic(0.0)
        h.start()
        while not core.done:
            assert h.t < 120.0, "never got past"
            if core.status().giving_way_to:
                seen_waiting.setdefault(me, core.status().giving_way_to)
            h.step()
        assert fc.detours == 1 and fc.giving_way_to == ()
        climbed = [t for t, p in h.track if p[2] > 10.01]
        done_at[me] = climbed[0]
    assert done_at["photographer-1"] < 0.3  # no wait at all
    assert done_at["photographer-3"] == pytest.approx(4.0, abs=0.6)  # its whole patience
    assert seen_waiting == {"photographer-3": ("photographer-1",)}
