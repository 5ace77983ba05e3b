"""The paper's baseline and the fallback of a failed SCP plan (agents.core.stop_and_go, in
agents.core.photographer.PhotographerCore): A* paths between the viewpoints, stopping at each to
shoot, then home; the core falls back to it when the SCP plan fails or the planning process
hangs, and turns a flight that cannot be flown into a "failed" report, keeping what was reported
before.

The core is the real one on the small scenario (its planner, viewpoints and give-way), built as
agents/photographer.py builds it, driven by tests/agents/core_harness.py: the vehicle is on each
setpoint in sim time, and the world's camera shows a POI to a shot within 0.5 m of its viewpoint."""

from __future__ import annotations

from concurrent.futures import Future
from pathlib import Path

import numpy as np
import pytest

from agents.core import stop_and_go as sg
from agents.node import AgentConfig
from agents.photographer import photographer_core
from agents.planners.scp import ScpPlan, ScpStatus
from agents.planners.viewpoints import viewpoint_for
from agents.planning_process import result_of
from agents.site import known_boxes
from protocol.home_slots import home_slots
from protocol.messages import AssignedPoi, Assignment, PhotoPoi
from protocol.scenario import load_scenario
from tests.agents.core_harness import CoreHarness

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
HOME = np.asarray(home_slots(SCENARIO, TEAM)[ME])


def camera(pose) -> tuple[PhotoPoi, ...]:
    return tuple(
        PhotoPoi(pid, 0.99, 1.0, 1.0, 1.0, 5.0) for pid, v in VIEWS.items() if np.linalg.norm(pose.p_W - v) <= 0.5
    )


def photographer(scp=None) -> CoreHarness:
    """The photographer at rest at its waiting slot (idle), its core on the harness."""
    cfg = AgentConfig("run", "tcp/127.0.0.1:7447", ME, 14540, str(SMALL), TEAM, "scp" if scp else "astar")
    h = CoreHarness(photographer_core(SCENARIO, cfg, scp=scp is not None), HOME)
    h.photo_shows, h.plan_for = camera, scp
    h.start()
    assert h.run_until(lambda h: h.activity == "idle", 5.0)
    return h


def execute(h: CoreHarness, timeout_s: float = 300.0) -> None:
    h.order(assignment())
    h.step()
    assert h.run_until(lambda h: h.activity == "idle", timeout_s), f"still {h.activity}"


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


def progress(h: CoreHarness):
    return [r for r in h.reports if r.assignment_id.startswith("a0001")]


def shots(h: CoreHarness) -> list[tuple[float, np.ndarray, float]]:
    """(t, where, setpoint speed) of every shot taken."""
    speed = dict(h.speeds)
    return [(t, p, speed.get(t, 0.0)) for t, _id, p in h.shots]


def shots_at(h: CoreHarness, poi_id: str) -> list[tuple[float, np.ndarray, float]]:
    return [s for s in shots(h) if np.linalg.norm(s[1] - VIEWS[poi_id]) < 0.5]


def flown_clear(h: CoreHarness) -> np.ndarray:
    """The track, checked stop-and-go: never faster than cruise, and never nearer the block than
    the planner's margin (2 m; 1.5 m on the legs joining a viewpoint to its grid)."""
    track = np.array([w for _t, w in h.track])
    assert max(v for _t, v in h.speeds) <= sg.CRUISE_M_S + 1e-9
    nearest_m = float(h.core.boxes[0].signed_distance(track).min())  # boxes[0]: the block
    assert nearest_m >= 1.5 - 1e-6, f"flew {nearest_m:.2f} m from the block"
    return track


def test_the_viewpoints_are_where_worked_out_by_hand():
    boxes = known_boxes(SCENARIO)
    for pid, poi, n in POIS:
        assert np.allclose(viewpoint_for(np.array(poi), np.array(n), boxes).p_W, VIEWS[pid], atol=1e-9), pid


def test_stop_and_go_visits_each_viewpoint_in_order_shoots_at_rest_and_comes_home():
    p = photographer()  # `--planner astar`: no SCP planner
    home = HOME.copy()
    t0 = p.t
    execute(p)
    # Three shots at each viewpoint, in the assignment's order, every one at rest there.
    for pid, _poi, _n in POIS:
        at = shots_at(p, pid)
        assert len(at) == sg.CAPTURES_PER_POI, (pid, len(at))
        assert all(speed == 0.0 for _t, _w, speed in at), pid
    first = [shots_at(p, pid)[0][0] for pid, _poi, _n in POIS]
    assert first == sorted(first) and len(shots(p)) == 3 * sg.CAPTURES_PER_POI
    # The first leg is clear and straight: one trapezoid at 4 m/s, 2 m/s^2 over the 18.71 m from
    # the slot (-4, -27.74, 6) to (0, -9.5, 5): 2 * 2 s ramping + (18.71 - 8) / 4 = 6.68 s.
    assert np.linalg.norm(VIEWS["poi-000"] - home) == pytest.approx(18.71, abs=0.01)
    assert first[0] - t0 == pytest.approx(6.68, abs=2 * 0.05)
    # Stop-and-go, round the block.
    track = flown_clear(p)
    assert np.allclose(track[-1], home, atol=1e-9)
    # At rest at the end of every leg: at each viewpoint, at one corner of the block on each of the
    # three transfers (view to view and the last view home: each straight line passes within the
    # 2 m margin of the block, the view-to-view ones 1.8 m off an edge), and home: 7 stops.
    speeds = [v for _t, v in p.speeds]
    rests = [track[i] for i in range(1, len(speeds)) if speeds[i] == 0.0 < speeds[i - 1]]
    assert len(rests) == 7, np.round(rests, 1)
    corners = [r for r in rests if min(np.linalg.norm(r - v) for v in [*VIEWS.values(), home]) > 0.5]
    assert len(corners) == 3 and all(p.core.boxes[0].signed_distance(c) >= 2.0 for c in corners)
    # Every phase reported, with the POIs captured by then (queuing the photos for the GCS is the
    # driver's: tests/agents/test_driver.py).
    reports = progress(p)
    assert [r.phase for r in reports] == ["accepted", "to_cluster", "in_cluster", "returning", "completed"]
    assert reports[-1].captured == ("poi-000", "poi-001", "poi-002")
    assert reports[-2].captured == ("poi-000", "poi-001", "poi-002")
    status = p.core.status()
    assert status.assignment_id == "" and status.plan.points_W == ()


def test_the_route_told_to_the_others_is_the_one_flown():
    p = photographer()
    t0 = p.t
    execute(p)
    told = [(t, plan) for t, plan in p.published if t > t0 and plan.points_W]
    assert len(told) == 1, "the route is told once, whole, as it sets off"
    t_told, plan = told[0]
    # the plan, with a stop of 3 shots x 0.3 s at each viewpoint, lasts as long as the flight
    planned_s = plan.dt_s * (len(plan.points_W) - 1)
    t_home = next(t for t, w in p.track if t > t_told and np.linalg.norm(w - HOME) < 1e-6)
    assert planned_s == pytest.approx(t_home - t_told, abs=0.5), (planned_s, t_home - t_told)
    assert np.allclose(plan.points_W[-1], HOME)


class FailingPlans:
    """The planning process: every plan comes back as `plan()`; records the calls."""

    def __init__(self, plan) -> None:
        self.plan, self.calls = plan, []

    def __call__(self, req):
        self.calls.append(("head" if req.kind == "cluster" else "onward", [v[0] for v in req.pois]))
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
    planning = FailingPlans(plan)
    p = photographer(scp=planning)
    execute(p)
    assert planning.calls == [("head", ["poi-000"])]  # asked once, then never again for this cluster
    for pid, _poi, _n in POIS:
        assert len(shots_at(p, pid)) == sg.CAPTURES_PER_POI, pid
    assert np.allclose(flown_clear(p)[-1], HOME)  # no SCP flight at all
    assert [r.phase for r in progress(p)][-1] == "completed"


def test_a_viewpoint_without_a_path_is_skipped_and_not_reported_captured():
    p = photographer()
    real = p.core.fc.planner.plan
    p.core.fc.planner.plan = lambda a, b: None if np.allclose(b, VIEWS["poi-001"]) else real(a, b)
    execute(p)
    assert shots_at(p, "poi-001") == []
    assert len(shots_at(p, "poi-000")) == len(shots_at(p, "poi-002")) == sg.CAPTURES_PER_POI
    assert progress(p)[-1].phase == "completed" and progress(p)[-1].captured == ("poi-000", "poi-002")


def refusing_home(p, times: int) -> list[int]:
    """The planner finds no way home the first `times` times it is asked; counts the refusals."""
    real, refused = p.core.fc.planner.plan, [0]

    def plan(a, b):
        if np.allclose(b, HOME) and refused[0] < times:
            refused[0] += 1
            return None
        return real(a, b)

    p.core.fc.planner.plan = plan
    return refused


def test_no_way_home_is_reported_failed_after_the_photos_and_then_flown_home_if_it_clears():
    p = photographer()
    refused = refusing_home(p, times=2)  # planned with the route, then the core's own try
    execute(p)
    assert refused[0] == 2
    reports = progress(p)
    assert [r.phase for r in reports] == ["accepted", "to_cluster", "in_cluster", "returning", "failed"]
    assert "no collision-free path" in reports[-1].detail
    # What was photographed before the failure went to the GCS with the phase before (the GCS keeps
    # the union).
    assert reports[-2].captured == ("poi-000", "poi-001", "poi-002")
    assert p.core.status().assignment_id == ""
    # then home after all, on the third ask
    assert np.allclose(p.track[-1][1], HOME)


def test_no_way_home_at_all_is_reported_failed_and_the_drone_holds_where_it_is():
    p = photographer()
    refusing_home(p, times=10**6)
    execute(p)  # the photographer goes on taking orders
    assert [r.phase for r in progress(p)][-1] == "failed"
    held = p.core.controls.setpoint(p.t)
    assert np.allclose(held.p_W, VIEWS["poi-002"]) and np.allclose(held.v_W, 0.0)
