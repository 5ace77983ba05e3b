"""Other drones' flights as keep-outs: the SCP plan keeps their radius from them at every instant.

A clear sky, one POI: from hover at (0, 0, 10) to the viewpoint (30, 0, 10), about 3.8 s straight
along x. The keep-outs sit on that line, so the plan without them comes within a metre (the
positive control) and the plan with them must not come within 4 m (less the 0.2 m tolerance of
the verified trajectory)."""

import numpy as np
import pytest

from agents.planners.scp import KeepOut, PoiRequest, ScpConfig, ScpPlanner, ScpStatus, keepouts_of
from agents.planners.viewpoints import Viewpoint
from protocol.messages import PlannedPath

R_M = 4.0
START = np.array([0.0, 0.0, 10.0])
POI = PoiRequest("p1", np.array([38.0, 0.0, 10.0]), Viewpoint(np.array([30.0, 0.0, 10.0]), 0.0, 8.0))


@pytest.fixture(scope="module")
def planner():
    return ScpPlanner([], ScpConfig(), lo_W=np.array([-40.0, -60.0, 0.0]), hi_W=np.array([120.0, 60.0, 70.0]))


@pytest.fixture(scope="module")
def free_plan(planner):
    plan = planner.plan_cluster(START, 0.0, [POI], None)
    assert plan.status == ScpStatus.CONVERGED, plan.reason
    return plan


def _separation(plan, ko: KeepOut) -> float:
    o_W, _ = ko.at(plan.t_s)
    return float(np.min(np.linalg.norm(plan.p_W - o_W, axis=1)))


def test_a_keepout_holds_before_its_start_and_after_its_end_and_moves_linearly_between():
    ko = KeepOut(np.array([1.0, 3.0]), np.array([[0.0, 0.0, 5.0], [4.0, 0.0, 5.0]]), R_M)
    p, v = ko.at(np.array([0.0, 1.0, 2.0, 3.0, 9.0]))
    np.testing.assert_allclose(p[:, 0], [0.0, 0.0, 2.0, 4.0, 4.0])
    np.testing.assert_allclose(v[:, 0], [0.0, 2.0, 2.0, 0.0, 0.0])  # at rest outside, 2 m/s within


def test_planned_paths_on_sim_time_become_keepouts_on_the_plan_clock():
    path = PlannedPath(t0_s=12.0, dt_s=0.5, points_W=((0.0, 0.0, 5.0), (1.0, 0.0, 5.0), (2.0, 0.0, 5.0)))
    (ko,) = keepouts_of([path, PlannedPath()], start_t_s=10.0, radius_m=R_M)
    np.testing.assert_allclose(ko.t_s, [2.0, 2.5, 3.0])
    assert ko.radius_m == R_M and ko.shifted(2.0).t_s[0] == pytest.approx(0.0)


def test_a_drone_hovering_on_the_way_is_flown_round(planner, free_plan):
    hover = KeepOut(np.array([0.0, 100.0]), np.array([[15.0, 0.5, 10.0], [15.0, 0.5, 10.0]]), R_M)
    assert _separation(free_plan, hover) < 1.0  # the control: straight through it
    plan = planner.plan_cluster(START, 0.0, [POI], None, keepouts=[hover])
    assert plan.ok, plan.reason
    assert _separation(plan, hover) >= R_M - planner.cfg.keepout_tolerance_m
    assert plan.flight_time_s < 1.2 * free_plan.flight_time_s


def test_a_drone_crossing_at_the_same_moment_is_kept_apart_at_every_instant(planner, free_plan):
    # It crosses the line x = 15 along y at the instant the free plan passes there.
    t_cross = float(np.interp(15.0, free_plan.p_W[:, 0], free_plan.t_s))
    crossing = KeepOut(
        np.array([t_cross - 4.0, t_cross + 4.0]), np.array([[15.0, -20.0, 10.0], [15.0, 20.0, 10.0]]), R_M
    )
    assert _separation(free_plan, crossing) < 1.0
    plan = planner.plan_cluster(START, 0.0, [POI], None, keepouts=[crossing])
    assert plan.ok, plan.reason
    assert _separation(plan, crossing) >= R_M - planner.cfg.keepout_tolerance_m
    assert max(p.keepout_shortfall_m for p in plan.phases) <= planner.cfg.keepout_tolerance_m


def test_a_viewpoint_taken_by_another_drone_is_never_an_ok_plan(planner):
    parked = KeepOut(np.array([0.0, 100.0]), np.array([[31.0, 0.0, 10.0], [31.0, 0.0, 10.0]]), R_M)
    plan = planner.plan_cluster(START, 0.0, [POI], None, keepouts=[parked])
    assert not plan.ok and plan.status != ScpStatus.CONVERGED
