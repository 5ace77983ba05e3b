"""The planner end to end: a single POI, a full cluster, failure statuses, the QP's structure."""

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from agents.planners.scp import PoiRequest, ScpConfig, ScpPlanner, ScpStatus
from agents.planners.scp.model import IQ, IT
from agents.planners.scp.problem import fov_violation_rad
from agents.planners.viewpoints import Viewpoint
from agents.site import known_boxes, planning_bounds
from protocol.geometry import OrientedBox, quat_from_yaw
from protocol.scenario import load_scenario

CASES = json.loads((Path(__file__).parent / "data" / "phase1_cases.json").read_text())
ROOT = Path(__file__).resolve().parents[3]


def _case(i: int = 0):
    c = CASES[i]
    boxes = [OrientedBox.from_size(b["center"], b["size"], b["yaw"], b["name"]) for b in c["boxes"]]
    p0, pv, poi = (np.asarray(c[k], float) for k in ("p0", "pv", "poi"))
    yaw = math.atan2(poi[1] - pv[1], poi[0] - pv[0])
    return boxes, p0, PoiRequest(c["name"], poi, Viewpoint(pv, yaw, float(np.linalg.norm(poi - pv))))


@pytest.fixture(scope="module")
def mbs_planner():
    boxes, _, _ = _case()
    planner = ScpPlanner(boxes, ScpConfig(), lo_W=np.array([-40.0, -60.0, 0.0]), hi_W=np.array([120.0, 60.0, 70.0]))
    planner.warm_up(2)
    return planner


def test_single_poi_converges_and_photographs_it(mbs_planner):
    boxes, p0, req = _case(0)
    cfg = mbs_planner.cfg
    plan = mbs_planner.plan_cluster(p0, 0.0, [req], None)
    assert plan.status == ScpStatus.CONVERGED, plan.reason
    assert plan.ok and plan.collision_free
    assert 3.0 < plan.flight_time_s < 12.0
    assert plan.max_defect_m < 0.05
    # the capture: at the end, near the viewpoint, at rest, the POI in the real camera's view
    (cap,) = plan.captures
    assert cap.poi_id == req.poi_id and cap.t_s == pytest.approx(plan.flight_time_s)
    assert np.linalg.norm(cap.p_W - req.view.p_W) <= cfg.eps_pos_m
    q = np.array(quat_from_yaw(cap.yaw_rad))
    assert fov_violation_rad(cap.p_W, q, req.poi_W, cfg.half_fov_x_rad, cfg.half_fov_y_rad) == 0.0
    assert plan.capture_violation_m == 0.0 and plan.capture_violation_m_s == 0.0
    assert plan.capture_violation_fov_rad == 0.0
    # the samples: 50 Hz from the start, continuous, ending at rest on the capture
    dt = np.diff(plan.t_s)
    assert dt.max() <= 1.0 / cfg.sample_rate_hz + 1e-9 and plan.t_s[0] == 0.0
    assert plan.t_s[-1] == pytest.approx(plan.flight_time_s)
    np.testing.assert_allclose(plan.p_W[0], p0, atol=1e-9)
    np.testing.assert_allclose(plan.p_W[-1], cap.p_W, atol=0.05)
    assert np.linalg.norm(plan.v_W[-1]) < 0.05 and np.linalg.norm(plan.v_W[0]) < 1e-9
    steps = np.linalg.norm(np.diff(plan.p_W, axis=0), axis=1)
    assert steps.max() <= cfg.v_max_m_s * math.sqrt(3) * dt.max() * 1.05
    # the acceleration is the derivative of the velocity
    a_fd = np.diff(plan.v_W, axis=0) / dt[:, None]
    assert np.median(np.abs(a_fd - 0.5 * (plan.a_W[1:] + plan.a_W[:-1]))) < 0.2
    assert np.all(np.abs(plan.v_W) <= cfg.v_max_m_s + 0.1)
    # every sample clear of the boxes by the verified clearance
    for b in boxes:
        assert np.min(b.signed_distance(plan.p_W)) > cfg.clearance_m


def test_the_subproblem_is_dpp_and_built_once(mbs_planner):
    assert len(mbs_planner.cache) >= 3
    for sub in mbs_planner.cache._by_dims.values():
        assert sub.problem.is_dpp()
        assert sub.build_s > 0
    boxes, p0, req = _case(1)
    n_before = len(mbs_planner.cache)
    plan = mbs_planner.plan_cluster(p0, 0.0, [req], None)
    assert plan.ok
    assert len(mbs_planner.cache) == n_before  # the same structure: re-solved, not rebuilt
    assert all(r.build_s == 0.0 for r in plan.phases)


def test_two_pois_and_the_return_to_the_ball(mbs_planner):
    boxes, p0, req0 = _case(1)  # tower A
    _, _, req1 = _case(0)  # tower B
    antenna = np.array([0.0, -25.0, 5.0])
    home = np.array([-5.0, -25.0, 5.0])
    plan = mbs_planner.plan_cluster(home, 0.0, [req0, req1], home, antenna, 15.0)
    assert plan.ok, plan.reason
    assert [p.name for p in plan.phases] == ["to_cluster", "in_cluster", "return"]
    assert [c.poi_id for c in plan.captures] == [req0.poi_id, req1.poi_id]
    assert plan.captures[0].t_s == pytest.approx(plan.phase_durations_s[0])
    assert plan.captures[1].t_s == pytest.approx(sum(plan.phase_durations_s[:2]))
    assert plan.t_s[-1] == pytest.approx(plan.flight_time_s)
    assert np.linalg.norm(plan.p_W[-1] - antenna) <= 15.0
    assert np.linalg.norm(plan.v_W[-1]) < 0.05
    # phases join at rest: no jump in the concatenated samples
    steps = np.linalg.norm(np.diff(plan.p_W, axis=0), axis=1)
    assert steps.max() < 0.4


def test_phase_one_then_the_rest_planned_onward_from_its_end(mbs_planner):
    """A photographer flies phase 1 while it plans phases 2 and 3 from where phase 1 will stop."""
    boxes, p0, req0 = _case(1)
    _, _, req1 = _case(0)
    antenna = np.array([0.0, -25.0, 5.0])
    home = np.array([-5.0, -25.0, 5.0])
    head = mbs_planner.plan_cluster(home, 0.0, [req0], None)
    assert head.ok, head.reason
    assert [p.name for p in head.phases] == ["to_cluster"] and [c.poi_id for c in head.captures] == [req0.poi_id]
    tail = mbs_planner.plan_onward(head.p_W[-1], head.yaw_rad[-1], [req1], home, antenna, 15.0)
    assert tail.ok, tail.reason
    assert [p.name for p in tail.phases] == ["in_cluster", "return"]
    assert [c.poi_id for c in tail.captures] == [req1.poi_id]
    assert np.linalg.norm(tail.p_W[0] - head.p_W[-1]) < 1e-6 and np.linalg.norm(tail.v_W[0]) < 1e-6
    assert tail.yaw_rad[0] == pytest.approx(head.yaw_rad[-1], abs=1e-6)
    assert np.linalg.norm(tail.p_W[-1] - antenna) <= 15.0
    # the same problem as planning the whole assignment at once, so about the same flight
    whole = mbs_planner.plan_cluster(home, 0.0, [req0, req1], home, antenna, 15.0)
    assert head.flight_time_s + tail.flight_time_s == pytest.approx(whole.flight_time_s, rel=0.05)
    # no POIs left: phase 3 alone; nothing to do at all is refused
    back = mbs_planner.plan_onward(head.p_W[-1], head.yaw_rad[-1], [], home, antenna, 15.0)
    assert back.ok and [p.name for p in back.phases] == ["return"] and not back.captures
    assert mbs_planner.plan_onward(head.p_W[-1], 0.0, [], None).status == ScpStatus.INVALID


@pytest.mark.parametrize("yaw0", [-3.0, -2.82, 2.9])
def test_a_start_heading_west_converges_as_fast_as_any(mbs_planner, yaw0):
    """Headings near +-pi, where the start's quaternion and the guess's differ in sign (the same
    attitude): until 2026-12-17 every start in (-pi, -pi/2) diverged or stalled."""
    _, p0, req = _case(1)
    plan = mbs_planner.plan_cluster(p0, yaw0, [req], None)
    assert plan.status == ScpStatus.CONVERGED, plan.reason
    assert plan.phases[0].retries == 0 and plan.iterations <= 12
    east = mbs_planner.plan_cluster(p0, 0.0, [req], None)
    assert plan.flight_time_s == pytest.approx(east.flight_time_s, rel=0.03)


@pytest.fixture(scope="module")
def mbs_site():
    scenario = load_scenario(ROOT / "deploy" / "scenarios" / "mbs.json")
    lo, hi = planning_bounds(scenario)
    planner = ScpPlanner(known_boxes(scenario), ScpConfig(), lo_W=lo, hi_W=hi)
    planner.warm_up(2)
    return scenario, planner


def test_a_winding_leg_in_the_cluster_gets_a_phase_of_its_own(mbs_site):
    """MBS-50's second benchmark cluster: from a viewpoint on the west tower over the deck to one
    on the east tower, a leg that winds like a long transfer; as one 12-node phase 2 it diverged."""
    scenario, planner = mbs_site
    pois = [
        PoiRequest("poi-001", np.array([9.4, 11.84, 35.818]), Viewpoint(np.array([6.968, 2.657, 35.818]), 1.3119, 9.5)),
        PoiRequest(
            "poi-049", np.array([62.091, -10.292, 49.4]), Viewpoint(np.array([58.179, -2.268, 46.151]), -1.1171, 9.5)
        ),
    ]
    home = np.array([-8.927, -30.528, 6.0])
    plan = planner.plan_cluster(home, 0.0, pois, home, np.asarray(scenario.antenna_W), scenario.comm.d_comm_m)
    assert plan.ok, plan.reason
    assert [p.name for p in plan.phases] == ["to_cluster", "in_cluster", "return"]
    assert plan.phases[1].n_nodes >= ScpConfig().nodes_transfer_long  # a transfer's count, not 12
    assert [c.poi_id for c in plan.captures] == ["poi-001", "poi-049"]
    assert plan.capture_violation_m == 0.0 and plan.capture_violation_fov_rad == 0.0


def test_a_very_long_way_to_the_first_viewpoint_gets_more_nodes(mbs_site):
    """MBS-50's ninth benchmark cluster: 105 m from home round the east of the towers to the far
    side; on the 20 nodes of a long transfer, 5 m apart round the corners, phase 1 diverged."""
    scenario, planner = mbs_site
    poi = PoiRequest(
        "poi-023", np.array([37.762, 3.969, 19.879]), Viewpoint(np.array([30.222, 10.538, 19.879]), -0.7167, 10.0)
    )
    plan = planner.plan_cluster(np.array([-2.442, -35.212, 6.0]), 0.0, [poi], None)
    assert plan.ok, plan.reason
    assert plan.phases[0].n_nodes == ScpConfig().nodes_transfer_very_long
    assert plan.capture_violation_m == 0.0 and plan.capture_violation_fov_rad == 0.0


def test_a_viewpoint_inside_a_box_is_refused_with_a_status(mbs_planner):
    boxes, p0, req = _case(0)
    inside = PoiRequest(req.poi_id, req.poi_W, Viewpoint(req.poi_W.copy(), 0.0, 0.0))
    plan = mbs_planner.plan_cluster(p0, 0.0, [inside], None)
    assert plan.status == ScpStatus.INVALID and not plan.ok
    assert req.poi_id in plan.reason


def test_an_unreachable_flight_time_is_infeasible():
    boxes, p0, req = _case(0)
    cfg = ScpConfig(max_phase_time_s=1.5, max_iter=15)  # ~48 m in 1.5 s: beyond the limits
    planner = ScpPlanner(boxes, cfg, lo_W=np.array([-40.0, -60.0, 0.0]), hi_W=np.array([120.0, 60.0, 70.0]))
    plan = planner.plan_cluster(p0, 0.0, [req], None)
    assert plan.status == ScpStatus.INFEASIBLE and not plan.ok, plan.reason
    assert plan.phases[0].retries == 1 and "retry" in plan.reason  # the cautious retry failed too


def test_the_compute_budget_gives_a_timeout():
    boxes, p0, req = _case(0)
    planner = ScpPlanner(
        boxes, ScpConfig(time_budget_s=1e-3), lo_W=np.array([-40.0, -60.0, 0.0]), hi_W=np.array([120.0, 60.0, 70.0])
    )
    plan = planner.plan_cluster(p0, 0.0, [req], None)
    assert plan.status == ScpStatus.TIMEOUT and not plan.ok


def test_a_trajectory_that_keeps_colliding_is_never_ok(monkeypatch):
    boxes, p0, req = _case(2)
    # refinements compile new (larger) subproblems: give them the time
    planner = ScpPlanner(
        boxes, ScpConfig(time_budget_s=60.0), lo_W=np.array([-40.0, -60.0, 0.0]), hi_W=np.array([120.0, 60.0, 70.0])
    )
    monkeypatch.setattr(planner.checker, "first_hit", lambda pts: len(pts) // 2)
    plan = planner.plan_cluster(p0, 0.0, [req], None)
    assert plan.status == ScpStatus.COLLISION and not plan.ok and not plan.collision_free
    assert plan.phases[0].refinements == planner.cfg.max_refinements
    assert plan.phases[0].n_nodes > planner.cfg.nodes_transfer


def test_the_collision_check_sees_a_box_on_the_path():
    from agents.planners.scp.verify import CollisionChecker

    box = OrientedBox.from_size([5.0, 0.0, 5.0], [2.0, 2.0, 2.0], 0.3)
    chk = CollisionChecker([box], 1.0)
    pts = np.linspace([0.0, 0.0, 5.0], [10.0, 0.0, 5.0], 201)
    hit = chk.first_hit(pts)
    assert hit >= 0 and box.signed_distance(pts[hit]) <= 1.0 + 1e-6
    assert box.signed_distance(pts[hit - 1]) > 1.0 - 0.06
    assert chk.first_hit(pts + np.array([0.0, 3.0, 0.0])) == -1


@pytest.mark.parametrize("precise,tol", [(False, 0.05), (True, 0.02)])
def test_rest_to_rest_double_integrator_reaches_the_analytic_minimum_time(precise, tol):
    """Point-mass variant: free body force (lateral_force), rotation frozen by the rate bounds,
    no obstacles or captures: only |a_x| <= a_max binds, so t* = 2 sqrt(d / a_max)."""
    from agents.planners.scp.guess import build_guess
    from agents.planners.scp.loop import SubproblemCache, solve_phase
    from agents.planners.scp.problem import PhaseProblem, cube_region, rest_state

    cfg = ScpConfig(
        lateral_force=True,
        omega_max_rad_s=(1e-4, 1e-4, 1e-4),
        torque_max_n_m=(1e-4, 1e-4, 1e-4),
        v_max_m_s=100.0,
        nodes_transfer=16,
    )
    cfg = cfg.precise() if precise else cfg
    a_max = cfg.thrust_max_n / cfg.vehicle.mass_kg
    d = 20.0
    p0, p1 = np.array([0.0, 0.0, 10.0]), np.array([d, 0.0, 10.0])
    prob = PhaseProblem("dbl", 16, rest_state(p0, 0.0), cube_region(p1, 1e-4), (), ())
    X0, U0 = build_guess([np.stack([p0, p1])], [0.0], 0.0, 16, cfg)
    sol = solve_phase(prob, X0, U0, cfg, SubproblemCache(cfg), math.inf)
    assert sol.status == ScpStatus.CONVERGED, sol.reason
    t_star = 2.0 * math.sqrt(d / a_max)
    assert sol.t_f_s >= t_star * (1 - 1e-3)  # never (suspiciously) better than the optimum
    assert sol.t_f_s <= t_star * (1 + tol)
    assert X0[-1, IT] > t_star * (1 + 2 * tol)  # the guess was not already there
    assert np.abs(sol.X[:, IQ] - [1.0, 0.0, 0.0, 0.0]).max() < 1e-3  # it stayed a point mass


def test_the_planner_package_does_not_import_sim():
    code = (
        "import sys; import agents.planners.scp.plan, agents.planners.scp.verify; "
        "bad = [m for m in sys.modules if m == 'sim' or m.startswith('sim.')]; print(bad); sys.exit(bool(bad))"
    )
    r = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stdout + r.stderr


def test_the_module_function_plans_and_a_bare_tuple_is_refused_with_a_reason():
    from agents.planners.scp import plan_cluster

    boxes, p0, req = _case(4)
    plan = plan_cluster(p0, 0.0, [req], None, None, None, boxes)
    assert plan.ok, plan.reason
    assert plan.captures[0].poi_id == req.poi_id
    bare = plan_cluster(p0, 0.0, [tuple(req)], None, None, None, boxes)
    assert bare.status == ScpStatus.INVALID and bare.reason == "pois: PoiRequest expected, got tuple"
