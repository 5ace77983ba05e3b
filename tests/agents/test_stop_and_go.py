"""The paper's baseline and the fallback of a failed SCP plan (agents.photographer):
`fly_stop_and_go` flies A* paths between the viewpoints, stopping at each to shoot, then home;
`execute` falls back to it when the SCP plan fails or the planning process hangs; `execute_safely`
turns a flight that cannot be flown into a "failed" report, keeping what was reported before.

The photographer is the real one on the small scenario (its planner, flight, camera and GCS link),
over the shared fakes: the pilot puts the vehicle on each setpoint in sim time, the world's camera
answers each shot on the fake bus, and the link is stepped by hand to see what it sends."""

from __future__ import annotations

from concurrent.futures import Future
from pathlib import Path

import numpy as np
import pytest

from agents import photographer as ph
from agents.planners.scp import ScpPlan, ScpStatus
from agents.planners.viewpoints import viewpoint_for
from agents.planning_process import result_of
from agents.site import known_boxes
from agents.traffic_flight import TrafficAwareFlight
from protocol import keys
from protocol.home_slots import home_slots
from protocol.messages import AssignedPoi, Assignment, AssignmentProgress, PhotoRecord
from protocol.scenario import load_scenario
from protocol.transport.runtime import Stopped
from tests.agents.fakes import agent_context, answer_photos

SCENARIOS = Path(__file__).parents[2] / "deploy" / "scenarios"
SMALL = SCENARIOS / "small.json"
SCENARIO = load_scenario(SMALL)
TEAM = tuple(d.drone_id for d in SCENARIO.drones)
ME = "photographer-1"
# Three POIs of the small scenario's 12 m block (faces at +-6 m), on its -y, +x and +y faces.
POIS = [
    ("poi-000", (0.0, -4.5, 5.0), (0.0, -1.0, 0.0)),
    ("poi-001", (4.5, 0.0, 8.0), (1.0, 0.0, 0.0)),
    ("poi-002", (0.0, 4.5, 4.0), (0.0, 1.0, 0.0)),
]
# Straight out along each normal, 5 m from the POI (the viewpoints' minimum depth), which is
# 3.5 m clear of the face (3 m needed): by hand.
VIEWS = {
    "poi-000": np.array([0.0, -9.5, 5.0]),
    "poi-001": np.array([9.5, 0.0, 8.0]),
    "poi-002": np.array([0.0, 9.5, 4.0]),
}


def photographer(scp=None):
    """The photographer at rest at its waiting slot, its pilot and flight on the fakes."""
    ctx = agent_context(ME, str(SMALL), start_W=home_slots(SCENARIO, TEAM)[ME])
    p = ph.Photographer(ctx)
    p.pilot = ctx.vehicle.pilot
    p.flight = TrafficAwareFlight(ctx, p.pilot, p.planner, ph.CRUISE_M_S, ph.ACCEL_M_S2)
    p.scp = scp
    answer_photos(ctx.bus, ctx.vehicle, VIEWS)
    return p


def assignment(pois=POIS) -> Assignment:
    s = SCENARIO
    return Assignment(
        t_s=0.0,
        assignment_id=f"a0001-{ME}",
        drone_id=ME,
        pois=tuple(AssignedPoi(pid, p, n) for pid, p, n in pois),
        home_W=home_slots(s, TEAM)[ME],
        return_radius_m=s.comm.d_comm_m,
        antenna_W=s.antenna_W,
    )


def sent(p) -> dict[str, list]:
    """Step the (fake-bused) link once: everything queued goes out; by topic."""
    ctx = p.ctx
    ctx.link._poll(ctx.clock.now_s())
    out: dict[str, list] = {}
    for key, msg in ctx.bus.published:
        if key.startswith(keys.up(ctx.bus.ns, ME, "")):
            out.setdefault(keys.last_segment(key), []).append(msg)
    return out


def progress(p) -> list[AssignmentProgress]:
    return [m for m in sent(p).get(keys.PROGRESS, []) if m.assignment_id.startswith("a0001")]


def shots(p) -> list[tuple[float, np.ndarray, float]]:
    """(t, where, setpoint speed) of every shot taken (every CaptureRequest)."""
    pilot, out = p.pilot, []
    for _key, req in ((k, m) for k, m in p.ctx.bus.published if k == keys.camera_capture(p.ctx.bus.ns, ME)):
        i = max(i for i, (t, _p) in enumerate(pilot.track) if t <= req.t_s + 1e-9)
        out.append((req.t_s, pilot.track[i][1], pilot.speeds[i][1]))
    return out


def shots_at(p, poi_id: str) -> list[tuple[float, np.ndarray, float]]:
    return [s for s in shots(p) if np.linalg.norm(s[1] - VIEWS[poi_id]) < 0.5]


def flown_clear(p) -> np.ndarray:
    """The track, checked stop-and-go: never faster than cruise, and never nearer the block than
    the planner's margin (2 m; 1.5 m on the legs joining a viewpoint to its grid)."""
    track = np.array([w for _t, w in p.pilot.track])
    assert max(v for _t, v in p.pilot.speeds) <= ph.CRUISE_M_S + 1e-9
    nearest_m = float(p.boxes[0].signed_distance(track).min())  # boxes[0]: the block
    assert nearest_m >= 1.5 - 1e-6, f"flew {nearest_m:.2f} m from the block"
    return track


def test_the_viewpoints_are_where_worked_out_by_hand():
    boxes = known_boxes(SCENARIO)
    for pid, poi, n in POIS:
        assert np.allclose(viewpoint_for(np.array(poi), np.array(n), boxes).p_W, VIEWS[pid], atol=1e-9), pid


def test_stop_and_go_visits_each_viewpoint_in_order_shoots_at_rest_and_comes_home():
    p = photographer()  # `--planner astar`: no SCP planner
    home = p.home.copy()
    p.execute(assignment())
    # Three shots at each viewpoint, in the assignment's order, every one at rest there.
    for pid, _poi, _n in POIS:
        at = shots_at(p, pid)
        assert len(at) == ph.CAPTURES_PER_POI, (pid, len(at))
        assert all(speed == 0.0 for _t, _w, speed in at), pid
    first = [shots_at(p, pid)[0][0] for pid, _poi, _n in POIS]
    assert first == sorted(first) and len(shots(p)) == 3 * ph.CAPTURES_PER_POI
    # The first leg is clear and straight: one trapezoid at 4 m/s, 2 m/s^2 over the 18.71 m from
    # the slot (-4, -27.74, 6) to (0, -9.5, 5): 2 * 2 s ramping + (18.71 - 8) / 4 = 6.68 s.
    assert np.linalg.norm(VIEWS["poi-000"] - home) == pytest.approx(18.71, abs=0.01)
    assert first[0] == pytest.approx(6.68, abs=2 * 0.05)
    # Stop-and-go, round the block.
    track = flown_clear(p)
    assert np.allclose(track[-1], home, atol=1e-9)
    # At rest at the end of every leg: at each viewpoint, at one corner of the block on each of the
    # three transfers (view to view and the last view home: each straight line passes within the
    # 2 m margin of the block, the view-to-view ones 1.8 m off an edge), and home: 7 stops.
    speeds = [v for _t, v in p.pilot.speeds]
    rests = [track[i] for i in range(1, len(speeds)) if speeds[i] == 0.0 < speeds[i - 1]]
    assert len(rests) == 7, np.round(rests, 1)
    corners = [r for r in rests if min(np.linalg.norm(r - v) for v in [*VIEWS.values(), home]) > 0.5]
    assert len(corners) == 3 and all(p.boxes[0].signed_distance(c) >= 2.0 for c in corners)
    # Every phase reported, with the POIs captured by then; every photo queued for the GCS.
    reports = progress(p)
    assert [r.phase for r in reports] == ["accepted", "to_cluster", "in_cluster", "returning", "completed"]
    assert reports[-1].pois_captured == ("poi-000", "poi-001", "poi-002")
    assert reports[-2].pois_captured == ("poi-000", "poi-001", "poi-002")
    photos = sent(p).get(keys.PHOTO, [])
    assert len(photos) == 3 * ph.CAPTURES_PER_POI and all(isinstance(m, PhotoRecord) and m.pois for m in photos)
    assert p.ctx.assignment_id == "" and p.ctx.plan.points_W == ()


def test_the_route_told_to_the_others_is_the_one_flown():
    p = photographer()
    told = []
    set_off = p.flight.set_off
    p.flight.set_off = lambda legs, radius_m, on_tick=None: (told.append(legs), set_off(legs, radius_m, on_tick))[1]
    p.execute(assignment())
    (legs,) = told
    # the legs' durations, with a stop of 3 shots x 0.3 s at each viewpoint, add up to the flight
    planned_s = sum(leg.duration_s for leg in legs)
    flown_s = p.pilot.track[-1][0] - p.pilot.track[0][0]
    assert planned_s == pytest.approx(flown_s, abs=0.5), (planned_s, flown_s)
    assert np.allclose(legs[-1].sample(legs[-1].duration_s).p_W, p.home)


class FailingPlans:
    """The planning process: every plan comes back as `plan()`; records the calls."""

    def __init__(self, plan) -> None:
        self.plan, self.calls = plan, []
        self.cfg = ph.SCP_CONFIG

    def plan_cluster(self, start, yaw, views, home):
        self.calls.append(("head", [v[0] for v in views]))
        return self.plan()

    def plan_onward(self, start, yaw, views, home):
        self.calls.append(("onward", [v[0] for v in views]))
        return self.plan()


def hung() -> ScpPlan:
    return result_of(Future(), timeout_s=0.01)  # a planning process that never answers


@pytest.mark.parametrize(
    "plan",
    [
        lambda: ScpPlan(ScpStatus.INFEASIBLE, "to_cluster: diverged"),
        lambda: ScpPlan(ScpStatus.TIMEOUT, "budget spent"),
        hung,
    ],
    ids=["infeasible", "timeout", "hung"],
)
def test_a_failed_scp_plan_flies_the_whole_cluster_stop_and_go(plan):
    p = photographer(scp=FailingPlans(plan))
    p.execute(assignment())
    assert p.scp.calls == [("head", ["poi-000"])]  # asked once, then never again for this cluster
    for pid, _poi, _n in POIS:
        assert len(shots_at(p, pid)) == ph.CAPTURES_PER_POI, pid
    assert np.allclose(flown_clear(p)[-1], p.home)  # no SCP flight at all
    assert [r.phase for r in progress(p)][-1] == "completed"


def test_a_viewpoint_without_a_path_is_skipped_and_not_reported_captured():
    p = photographer()
    real = p.planner.plan
    p.planner.plan = lambda a, b: None if np.allclose(b, VIEWS["poi-001"]) else real(a, b)
    p.execute(assignment())
    assert shots_at(p, "poi-001") == []
    assert len(shots_at(p, "poi-000")) == len(shots_at(p, "poi-002")) == ph.CAPTURES_PER_POI
    assert progress(p)[-1].phase == "completed" and progress(p)[-1].pois_captured == ("poi-000", "poi-002")


def refusing_home(p, times: int) -> list[int]:
    """The planner finds no way home the first `times` times it is asked; counts the refusals."""
    real, refused = p.planner.plan, [0]

    def plan(a, b):
        if np.allclose(b, p.home) and refused[0] < times:
            refused[0] += 1
            return None
        return real(a, b)

    p.planner.plan = plan
    return refused


def test_no_way_home_is_reported_failed_after_the_photos_and_then_flown_home_if_it_clears():
    p = photographer()
    refused = refusing_home(p, times=2)  # planned with the route, then go_to's own try
    p.execute_safely(assignment())
    assert refused[0] == 2
    reports = progress(p)
    assert [r.phase for r in reports] == ["accepted", "to_cluster", "in_cluster", "returning", "failed"]
    assert "no collision-free path" in reports[-1].detail
    # What was photographed before the failure went to the GCS with the phase before (the GCS keeps
    # the union), and every photo stays queued for it.
    assert reports[-2].pois_captured == ("poi-000", "poi-001", "poi-002")
    assert len(sent(p).get(keys.PHOTO, [])) == 3 * ph.CAPTURES_PER_POI
    assert p.ctx.assignment_id == ""
    # then home after all, on the third ask
    assert np.allclose(p.pilot.track[-1][1], p.home)


def test_no_way_home_at_all_is_reported_failed_and_the_drone_holds_where_it_is():
    p = photographer()
    refusing_home(p, times=10**6)
    p.execute_safely(assignment())  # does not raise: the photographer goes on taking orders
    assert [r.phase for r in progress(p)][-1] == "failed"
    held = p.pilot.last
    assert np.allclose(held.p_W, VIEWS["poi-002"]) and np.allclose(held.v_W, 0.0)


def test_a_stop_request_mid_flight_ends_the_agent_and_is_not_reported_as_a_failure():
    p = photographer()
    fly = p.pilot.fly

    def fly_then_stop(leg, on_tick=None):
        fly(leg, on_tick)
        if shots_at(p, "poi-000"):
            raise Stopped()  # SIGTERM while flying on (the real pilot raises it from its tick)

    p.pilot.fly = fly_then_stop
    with pytest.raises(Stopped):
        p.execute_safely(assignment())
    assert "failed" not in [r.phase for r in progress(p)]
    assert not shots_at(p, "poi-002")
