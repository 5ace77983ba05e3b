"""A coverage ring flown at speed gives way to a drone hovering on it (agents.traffic_flight.fly_run),
with the pilot, clock and GCS traffic faked so the flight runs in sim time without a vehicle."""

import threading
from types import SimpleNamespace

import numpy as np
import pytest

from agents.planners.astar import PathPlanner
from agents.planners.deconflict import DeconflictConfig
from agents.traffic_flight import TrafficAwareFlight
from protocol.messages import TrafficEntry
from tests.agents.fakes import FakeClock, FakePilot


class FakeLink:
    def __init__(
        self,
        clock: FakeClock,
        blocker_W: np.ndarray,
        gone_at_s: float,
        blocker_id: str = "photographer-1",
        giving_way_to: tuple[str, ...] = (),
    ) -> None:
        self.clock, self.blocker_W, self.gone_at_s, self.blocker_id = clock, blocker_W, gone_at_s, blocker_id
        self.giving_way_to = giving_way_to

    def traffic(self, now_s: float, max_age_s: float) -> list[TrafficEntry]:
        if now_s >= self.gone_at_s:
            return []
        return [
            TrafficEntry(
                drone_id=self.blocker_id,
                p_W=tuple(self.blocker_W),
                v_W=(0.0, 0.0, 0.0),
                t_s=now_s,
                giving_way_to=self.giving_way_to,
            )
        ]


class FakeCtx:
    def __init__(self, link: FakeLink, clock: FakeClock, drone_id: str = "explorer-1", team: tuple = ()) -> None:
        self.drone_id, self.link, self.clock, self.stop = drone_id, link, clock, threading.Event()
        self.cfg = SimpleNamespace(team=team)


RING = np.array([[x, 0.0, 10.0] for x in np.arange(0.0, 62.0, 2.0)])


def fly_past(blocker_W: np.ndarray, gone_at_s: float) -> tuple[TrafficAwareFlight, FakePilot, FakeClock]:
    clock = FakeClock()
    pilot = FakePilot(clock)
    planner = PathPlanner(
        [], np.array([-10.0, -30.0, 0.0]), np.array([75.0, 30.0, 30.0]), margin_m=1.0, resolution_m=1.0
    )
    flight = TrafficAwareFlight(
        FakeCtx(FakeLink(clock, blocker_W, gone_at_s), clock),
        pilot,
        planner,
        5.0,
        2.0,
        DeconflictConfig(patience_s=4.0),
    )
    flight.fly_run(RING, np.zeros(len(RING)), 8.0)
    return flight, pilot, clock


def closest_while_there(pilot: FakePilot, blocker_W: np.ndarray, gone_at_s: float) -> float:
    return min(float(np.linalg.norm(p - blocker_W)) for t, p in pilot.track if t < gone_at_s)


def test_the_ring_waits_for_a_drone_hovering_on_it_and_goes_on_once_it_leaves():
    # 8 m along the ring: flown without a stop the drone would pass it at 2.8 s; it leaves at 3.9 s,
    # within the 4 s patience.
    blocker = np.array([8.0, 0.0, 10.0])
    flight, pilot, clock = fly_past(blocker, gone_at_s=3.9)
    assert flight.detours == 0
    assert closest_while_there(pilot, blocker, 3.9) > 2 * 3.0  # stopped short of it
    assert np.allclose(pilot.track[-1][1], RING[-1], atol=1e-6)  # then flew the rest of the ring
    xs = [p[0] for _, p in pilot.track]
    assert all(b >= a - 1e-9 for a, b in zip(xs, xs[1:]))  # never backwards


def test_the_ring_flies_round_a_drone_that_stays_in_the_way():
    blocker = np.array([30.0, 0.0, 10.0])
    flight, pilot, clock = fly_past(blocker, gone_at_s=1e9)
    assert flight.detours == 1
    assert closest_while_there(pilot, blocker, 1e9) >= 3.0  # round it, at least its radius away
    assert np.allclose(pilot.track[-1][1], RING[-1], atol=1e-6)
    assert clock.t < 60.0  # waited the 4 s patience, not forever


def test_of_two_drones_in_each_others_way_the_first_in_the_team_stops_waiting_first():
    # A drone hovering on our leg for good; we wait our patience (4 s + 2 s per drone before us).
    gave_up = {}
    for me in ("photographer-1", "photographer-2"):
        clock = FakeClock()
        ctx = FakeCtx(
            FakeLink(clock, np.array([10.0, 0.0, 10.0]), 1e9, blocker_id="photographer-3"),
            clock,
            drone_id=me,
            team=("explorer-1", "photographer-1", "photographer-2"),
        )
        flight = TrafficAwareFlight(
            ctx, FakePilot(clock), None, 5.0, 2.0, DeconflictConfig(patience_s=4.0, patience_step_s=2.0)
        )
        still = flight.wait_for_way(np.array([0.0, 0.0, 10.0]), np.array([20.0, 0.0, 10.0]), 0.0)
        assert [e.drone_id for e in still] == ["photographer-3"]  # hovering there still
        gave_up[me] = clock.t
    assert gave_up["photographer-1"] == pytest.approx(4.0 + 2.0, abs=0.6)
    assert gave_up["photographer-2"] == pytest.approx(4.0 + 4.0, abs=0.6)
    # asked again at once, at the same spot (e.g. by the next way of flying on), it does not wait again
    t_again = clock.t
    assert [e.drone_id for e in flight.wait_for_way(np.array([0.0, 0.0, 10.0]), np.array([20.0, 0.0, 10.0]), 0.0)] == [
        "photographer-3"
    ]
    assert clock.t == t_again


def test_a_drone_too_near_to_plan_round_is_left_straight_up_first():
    # It hovers 1 m ahead of us on our way for good: inside the room kept round it, so no path
    # round it can start here. We climb 6 m, then fly round it, never within 2 m of it.
    clock = FakeClock()
    blocker = np.array([1.0, 0.0, 10.0])
    pilot = FakePilot(clock)
    planner = PathPlanner(
        [], np.array([-10.0, -30.0, 0.0]), np.array([40.0, 30.0, 30.0]), margin_m=1.0, resolution_m=1.0
    )
    flight = TrafficAwareFlight(
        FakeCtx(FakeLink(clock, blocker, 1e9), clock), pilot, planner, 5.0, 2.0, DeconflictConfig(patience_s=4.0)
    )
    flight.fly_path([np.array([0.0, 0.0, 10.0]), np.array([20.0, 0.0, 10.0])], 0.0, 0.0, publish=False)
    assert flight.detours == 1
    assert np.allclose(pilot.track[-1][1], [20.0, 0.0, 10.0], atol=1e-6)
    assert max(p[2] for _, p in pilot.track) == pytest.approx(16.0, abs=0.01)
    assert (
        min(float(np.linalg.norm(p - blocker)) for _, p in pilot.track) >= 1.0 - 1e-6
    )  # never nearer than at the start
    assert min(float(np.linalg.norm(p - blocker)) for _, p in pilot.track if p[2] > 12.0) >= 2.0


def test_of_two_drones_waiting_for_each_other_the_first_in_the_team_goes_at_once():
    # As above, 1 m apart, but the other drone's status says it waits for us. photographer-1 (the
    # smaller id) stops waiting at once, climbs and flies round; photographer-3 (the larger)
    # waits its patience (the other one will go first). Each tells, while waiting, whom it waits for.
    seen_waiting = {}
    done_at = {}
    for me, other in (("photographer-1", "photographer-3"), ("photographer-3", "photographer-1")):
        clock = FakeClock()
        pilot = FakePilot(clock)
        planner = PathPlanner(
            [], np.array([-10.0, -30.0, 0.0]), np.array([40.0, 30.0, 30.0]), margin_m=1.0, resolution_m=1.0
        )
        ctx = FakeCtx(
            FakeLink(clock, np.array([1.0, 0.0, 10.0]), 1e9, blocker_id=other, giving_way_to=(me,)), clock, drone_id=me
        )
        flight = TrafficAwareFlight(ctx, pilot, planner, 5.0, 2.0, DeconflictConfig(patience_s=4.0))
        hold = pilot.hold_until
        pilot.hold_until = lambda *a, **k: (seen_waiting.setdefault(me, ctx.giving_way_to), hold(*a, **k))[1]
        flight.fly_path([np.array([0.0, 0.0, 10.0]), np.array([20.0, 0.0, 10.0])], 0.0, 0.0, publish=False)
        assert flight.detours == 1 and ctx.giving_way_to == ()
        climbed = [t for t, p in pilot.track if p[2] > 10.01]
        done_at[me] = climbed[0]
    assert done_at["photographer-1"] < 0.3  # no wait at all
    assert done_at["photographer-3"] == pytest.approx(4.0, abs=0.6)  # its whole patience
    assert seen_waiting == {"photographer-3": ("photographer-1",)}
