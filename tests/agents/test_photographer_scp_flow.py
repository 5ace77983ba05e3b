"""How a photographer flies an assignment on SCP plans (agents.core.photographer.PhotographerCore
with agents.core.scp_flight): phase 1 and phases 2-3 planned apart, a failed plan onward planned
afresh, a way home cut short for another drone flown home on a phase-3 plan, and the end of
phase 1 held for a sharp photo. The core is driven by tests/agents/core_harness.py: sim time is
the harness's, plans are straight lines, the traffic is what each test puts in the way."""

import math

import numpy as np

from agents.core import scp_leg
from agents.core.flight_context import CommGeometry
from agents.core.photographer import PhotographerCore
from agents.planners.astar import PathPlanner
from agents.planners.scp import ScpPlan, ScpStatus
from agents.planners.scp.plan import CaptureInstant, PhaseReport
from agents.planners.viewpoints import viewpoint_for
from protocol.messages import AssignedPoi, Assignment, PhotoPoi, TrafficEntry
from tests.agents.core_harness import CoreHarness

SPEED_M_S = 5.0
HOME = np.array([0.0, -20.0, 5.0])
ME, OTHER = "photographer-1", "photographer-2"
# three POIs on a wall at y = 0 facing -y (no boxes: the viewpoints stand 5 m out)
POIS = [("poi-000", (0.0, 0.0, 8.0)), ("poi-001", (10.0, 0.0, 8.0)), ("poi-002", (20.0, 0.0, 8.0))]
VIEWS = {pid: viewpoint_for(np.array(p), np.array([0.0, -1.0, 0.0]), []).p_W for pid, p in POIS}
IN_COMM = CommGeometry(np.array([0.0, -25.0, 2.0]), 1000.0, ())  # everything in comm: no departure wait


def straight_plan(
    points: list[np.ndarray], captures: list[tuple[int, str]], status=ScpStatus.CONVERGED, reason=""
) -> ScpPlan:
    """Rest to rest through `points` at SPEED_M_S, captures at the given points."""
    if status != ScpStatus.CONVERGED:
        return ScpPlan(status, reason)
    ts, ps, t = [], [], 0.0
    cap_t = {}
    for i, (a, b) in enumerate(zip(points[:-1], points[1:])):
        n = max(2, int(math.ceil(np.linalg.norm(b - a) / SPEED_M_S / 0.1)) + 1)
        for k, s in enumerate(np.linspace(0.0, 1.0, n)):
            if i > 0 and k == 0:
                continue
            ts.append(t + s * np.linalg.norm(b - a) / SPEED_M_S)
            ps.append(a + s * (b - a))
        t += np.linalg.norm(b - a) / SPEED_M_S
        cap_t[i + 1] = t
    p = np.array(ps)
    plan = ScpPlan(
        status,
        reason,
        t_s=np.array(ts),
        p_W=p,
        v_W=np.zeros_like(p),
        a_W=np.zeros_like(p),
        yaw_rad=np.full(len(ts), math.pi / 2),
        yaw_rate_rad_s=np.zeros(len(ts)),
    )
    plan.captures = [CaptureInstant(cap_t[i], pid, points[i].copy(), math.pi / 2) for i, pid in captures]
    plan.phases = [PhaseReport("x", ScpStatus.CONVERGED, "", 10, 5, t, 0.1, 0.0, 0, 0, 0.0, 0.0, True, 2.0, 10)]
    plan.compute_s = 0.1
    return plan


class Planning:
    """The planning process: straight plans; `fail_onward` plans onward fail first."""

    def __init__(self, fail_onward: int = 0) -> None:
        self.fail_onward = fail_onward
        self.calls: list[tuple[str, list[str]]] = []

    def __call__(self, req) -> ScpPlan:
        views = list(req.pois)
        if req.kind == "cluster":
            self.calls.append(("head", [v[0] for v in views]))
            assert req.home_W is None and len(views) == 1
            return straight_plan([np.asarray(req.start_W, float), views[0][2].p_W], [(1, views[0][0])])
        self.calls.append(("onward", [v[0] for v in views]))
        if self.fail_onward > 0:
            self.fail_onward -= 1
            return straight_plan([], [], ScpStatus.INFEASIBLE, "in_cluster: diverged")
        pts = [np.asarray(req.start_W, float)] + [v[2].p_W for v in views] + [np.asarray(req.home_W, float)]
        return straight_plan(pts, [(i + 1, v[0]) for i, v in enumerate(views)])


def sharp_camera(blurred: dict[str, int] | None = None):
    """Every shot within 0.5 m of a viewpoint shows its POI sharply, except `blurred` shots of a
    POI after its first one (q 0.8, below SHARP_Q)."""
    left = dict(blurred or {})

    def shows(pose) -> tuple[PhotoPoi, ...]:
        out = []
        for pid, view in VIEWS.items():
            if np.linalg.norm(pose.p_W - view) < 0.5:
                q = 0.8 if left.get(pid, 0) > 0 else 0.99
                left[pid] = left.get(pid, 0) - 1
                out.append(PhotoPoi(pid, q, 1.0, 1.0, 1.0, 5.0))
        return tuple(out)

    return shows


def photographer(planning: Planning, blurred=None, scp: bool = True) -> CoreHarness:
    planner = PathPlanner(
        [], np.array([-40.0, -40.0, 0.0]), np.array([40.0, 20.0, 20.0]), margin_m=2.0, resolution_m=2.0
    )
    core = PhotographerCore(ME, (ME, OTHER), HOME, [], planner, IN_COMM, scp=scp)
    h = CoreHarness(core, HOME, yaw_rad=math.pi / 2)
    h.plan_for, h.photo_shows = planning, sharp_camera(blurred)
    h.start()
    assert h.run_until(lambda h: h.activity == "idle", 5.0)
    return h


def assignment() -> Assignment:
    return Assignment(
        t_s=0.0,
        assignment_id="a0001-photographer-1",
        drone_id=ME,
        pois=tuple(AssignedPoi(pid, p, (0.0, -1.0, 0.0)) for pid, p in POIS),
        home_W=tuple(HOME),
        return_radius_m=15.0,
        antenna_W=(0.0, -25.0, 2.0),
    )


def execute(h: CoreHarness, timeout_s: float = 200.0) -> list[str]:
    h.order(assignment())
    h.step()
    assert h.activity != "idle"
    assert h.run_until(lambda h: h.activity == "idle", timeout_s), f"still {h.activity} after {timeout_s} s"
    return h.phases("a0001-photographer-1")


def best_q(h: CoreHarness, pid: str) -> float:
    return h.core.photos.best_q.get(pid, 0.0)


def test_phase_one_then_the_rest_and_home_all_on_scp():
    planning = Planning()
    h = photographer(planning)
    t_accept = h.t
    assert execute(h) == ["accepted", "to_cluster", "in_cluster", "returning", "completed"]
    assert planning.calls == [("head", ["poi-000"]), ("onward", ["poi-001", "poi-002"])]
    assert all(best_q(h, pid) > 0.95 for pid, _ in POIS)
    assert np.linalg.norm(h.pose.p_W - HOME) < 1e-6
    # Before setting off, the whole flight (to the first POI, on through the rest, home) was
    # checked against the others' plans, and told to them: from the start to home, as long as
    # the two plans with their capture pauses (one per POI).
    told = [(t, plan) for t, plan in h.published if t >= t_accept]
    out_m, back_m = np.hypot(15.0, 3.0), np.linalg.norm([20.0, 15.0, 3.0])  # to (0, -5, 8), from (20, -5, 8)
    flight_s = (out_m + 2 * 10.0 + back_m) / SPEED_M_S
    plan = told[0][1]
    assert np.allclose(plan.points_W[0], HOME) and np.allclose(plan.points_W[-1], HOME)
    assert abs(plan.dt_s * (len(plan.points_W) - 1) - (flight_s + 3 * scp_leg.SCP_CAPTURE_HOLD_S)) < 0.05
    # then the plan onward alone when phase 1 was flown, and nothing once home
    assert told[-1][1].points_W == ()
    onward = [plan for _t, plan in told if plan.points_W][1]
    assert np.linalg.norm(np.array(onward.points_W[0]) - VIEWS["poi-000"]) < 1e-6


def test_a_failed_plan_onward_is_planned_afresh_from_the_first_poi():
    planning = Planning(fail_onward=1)
    h = photographer(planning)
    phases = execute(h)
    assert planning.calls == [
        ("head", ["poi-000"]),
        ("onward", ["poi-001", "poi-002"]),
        ("head", ["poi-001"]),
        ("onward", ["poi-002"]),
    ]
    assert phases[-2:] == ["returning", "completed"] and all(h.core.photos.shows(pid) for pid, _ in POIS)


def in_the_way_on_the_way_home(h: CoreHarness, stays: str = "") -> dict:
    """Another drone appears, hovering, ahead of the photographer once it heads home (away from the
    wall, past y = -8): once, where it would meet it. Afterwards it is gone, or (`stays`) "in_way":
    it hovers on the straight way home; "beside": 2 m beside the stopped photographer."""
    seen: dict = {"at": None, "last": None}

    def traffic(t, pose):
        last, seen["last"] = seen["last"], pose.p_W.copy()  # (the straight plans give no velocity)
        heading_home = last is not None and pose.p_W[1] < -8.0 and pose.p_W[1] < last[1] - 1e-3
        if seen["at"] is None and heading_home:
            seen["at"], seen["t"] = pose.p_W + 2.0 * (pose.p_W - last) / h.dt_s, t  # where we would be 2 s on
        if seen["at"] is None:
            return ()
        if t < seen["t"] + 3.0 or stays == "in_way":
            where = seen["at"]
        elif stays == "beside":
            where = seen.setdefault("beside", pose.p_W + np.array([2.0, 0.0, 0.0]))
        else:
            return ()  # it went away
        return (TrafficEntry(drone_id=OTHER, p_W=tuple(where), v_W=(0.0, 0.0, 0.0), t_s=t),)

    h.traffic = traffic
    return seen


def test_a_way_home_cut_short_is_flown_home_on_a_phase_three_plan():
    planning = Planning()
    h = photographer(planning)
    seen = in_the_way_on_the_way_home(h)
    phases = execute(h)
    assert seen["at"] is not None
    assert planning.calls == [("head", ["poi-000"]), ("onward", ["poi-001", "poi-002"]), ("onward", [])]
    assert phases == ["accepted", "to_cluster", "in_cluster", "returning", "completed"]
    assert np.linalg.norm(h.pose.p_W - HOME) < 1e-6


def stopped_on_the_way_home_then(stays: str) -> None:
    """Stopped on the way home for a drone that then stays: the photographer goes home on one A*
    path (which flies round it), not on SCP plans stopped again and again."""
    planning = Planning()
    h = photographer(planning)
    in_the_way_on_the_way_home(h, stays)
    phases = execute(h, timeout_s=300.0)
    assert planning.calls == [("head", ["poi-000"]), ("onward", ["poi-001", "poi-002"])]  # no third SCP plan
    assert h.core.stage.value == "none" and phases[-1] == "completed"
    assert np.linalg.norm(h.pose.p_W - HOME) < 0.5


def test_a_drone_still_in_the_way_after_the_patience_is_left_to_stop_and_go():
    stopped_on_the_way_home_then("in_way")  # in our way after one wait


def test_a_drone_left_beside_us_within_the_conflict_radius_is_left_to_stop_and_go():
    # 2 m beside us, out of our way (the way is clear) but within the SCP check's 4 m: a new SCP
    # plan would stop at once.
    stopped_on_the_way_home_then("beside")


def test_the_end_of_phase_one_is_held_until_the_photo_is_sharp():
    shots_at_first = []
    for blurred in (0, 10):  # all the pause's shots sharp, or the first ten blurred (q 0.8 < SHARP_Q)
        h = photographer(Planning(), blurred={"poi-000": blurred})
        execute(h)
        shots_at_first.append(sum(np.linalg.norm(p - VIEWS["poi-000"]) < 0.5 for _t, _id, p in h.shots))
        assert best_q(h, "poi-000") > scp_leg.SHARP_Q
    # the pause's own shots, then one more every SCP_STAY_STEP_S until a sharp one
    assert shots_at_first[0] in (len(scp_leg.SCP_SHOT_OFFSETS_S) - 1, len(scp_leg.SCP_SHOT_OFFSETS_S))
    assert shots_at_first[1] == 11
