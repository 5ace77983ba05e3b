"""How a photographer flies an assignment on SCP plans (agents.photographer.Photographer.execute):
phase 1 and phases 2-3 planned apart, a failed plan onward planned afresh, a way home cut short
for another drone flown home on a phase-3 plan, and the end of phase 1 held for a sharp photo.
The planning process, pilot, camera and traffic are faked; sim time is the fake clock's."""

import math
import threading

import numpy as np

from agents import photographer as ph
from agents.planners.scp import ScpPlan, ScpStatus
from agents.planners.scp.plan import CaptureInstant, PhaseReport
from agents.planners.viewpoints import viewpoint_for
from agents.trajectory import planned_path
from agents.vehicle import Setpoint
from protocol.messages import AssignedPoi, Assignment, TrafficEntry
from tests.agents.fakes import FakeClock

DT_S = 0.05
SPEED_M_S = 5.0
HOME = np.array([0.0, -20.0, 5.0])
# three POIs on a wall at y = 0 facing -y (no boxes: the viewpoints stand 5 m out)
POIS = [("poi-000", (0.0, 0.0, 8.0)), ("poi-001", (10.0, 0.0, 8.0)), ("poi-002", (20.0, 0.0, 8.0))]
VIEWS = {pid: viewpoint_for(np.array(p), np.array([0.0, -1.0, 0.0]), []).p_W for pid, p in POIS}


class Pilot:
    """Puts the vehicle on each setpoint as sim time advances."""

    def __init__(self, clock: FakeClock) -> None:
        self.clock = clock
        self.last = Setpoint(HOME.copy(), np.zeros(3), np.zeros(3), 0.0, 0.0)
        self._t0 = 0.0

    def _step(self, sp: Setpoint, on_tick) -> None:
        self.clock.t += DT_S
        self.last = sp
        if on_tick is not None:
            on_tick()

    def fly(self, leg, on_tick=None) -> None:
        self._t0 = self.clock.t
        while self.clock.t < self._t0 + leg.duration_s - 1e-9:
            self._step(leg.sample(self.clock.t + DT_S - self._t0), on_tick)

    def pause_leg(self, dt_s: float) -> None:
        self._t0 += dt_s

    def hover(self, p_W, yaw_rad) -> None:
        self.last = Setpoint(np.asarray(p_W, float).copy(), np.zeros(3), np.zeros(3), yaw_rad, 0.0)

    def hold_until(self, p_W, yaw_rad, done, timeout_s, on_tick=None) -> bool:
        self.hover(p_W, yaw_rad)
        t_end = self.clock.t + timeout_s
        while self.clock.t < t_end - 1e-9 and not done():
            self._step(self.last, on_tick)
        return done()

    def settled_at(self, p_W, pos_tol_m, speed_tol_m_s) -> bool:
        return True


class Camera:
    """Every shot is sharp, except `blurred` shots of a POI after its first one."""

    def __init__(self, pilot: Pilot, blurred: dict[str, int] | None = None) -> None:
        self.pilot, self.blurred = pilot, dict(blurred or {})
        self.best_q: dict[str, float] = {}
        self.shots: list[tuple[float, np.ndarray]] = []

    def trigger(self) -> None:
        p = self.pilot.last.p_W
        self.shots.append((self.pilot.clock.t, p.copy()))
        for pid, view in VIEWS.items():
            if np.linalg.norm(p - view) < 0.5:
                left = self.blurred.get(pid, 0)
                q = 0.8 if left > 0 else 0.99
                self.blurred[pid] = left - 1
                self.best_q[pid] = max(self.best_q.get(pid, 0.0), q)

    def poll(self) -> None:
        pass

    def settle(self) -> None:
        pass

    def shows(self, poi_id: str, min_q: float = 0.7) -> bool:
        return self.best_q.get(poi_id, 0.0) >= min_q


class Flight:
    """Traffic: `blocker` (a drone id) is in the way once, as soon as `block_when(t, plan_points)`."""

    def __init__(self, clock: FakeClock, block_when=None) -> None:
        self.clock, self.block_when, self.blocked = clock, block_when, 0
        self.published: list[tuple[float, object]] = []  # (when, PlannedPath or None for cleared)
        self.departures: list[object] = []  # the plans checked before setting off

    def publish(self, legs):
        plan = planned_path(legs, self.clock.t)
        self.published.append((self.clock.t, plan))
        return plan

    def clear_plan(self):
        self.published.append((self.clock.t, None))

    def set_off(self, legs, radius_m, on_tick=None):
        self.departures.append(self.publish(legs))
        return []

    stays_near = False  # after the stop, the drone stays beside us, within the radius (set by a test)

    def conflicts_on_plan(self, ahead, step_s, radius_m, extra_late_s=0.0):
        if self.stays_near and self.blocked and len(ahead) == 1:  # asked about here and now
            return [
                TrafficEntry(
                    drone_id="photographer-2", p_W=tuple(ahead[0] + [0.0, 2.0, 0.0]), v_W=(0, 0, 0), t_s=self.clock.t
                )
            ]
        if self.block_when is not None and self.blocked == 0 and self.block_when(self.clock.t, ahead):
            self.blocked += 1
            return [TrafficEntry(drone_id="photographer-2", p_W=tuple(ahead[-1]), v_W=(0, 0, 0), t_s=self.clock.t)]
        return []

    still_in_the_way = False  # after waiting the patience (set by a test)
    stop_and_go: list | None = None  # paths flown stop-and-go, where a test allows it

    def wait_for_way(self, a, b, yaw_rad, on_tick=None, may_go_first=False):
        if self.still_in_the_way and self.blocked:
            return [TrafficEntry(drone_id="photographer-2", p_W=tuple(b), v_W=(0, 0, 0), t_s=self.clock.t)]
        return []

    def fly_path(self, path, yaw_start, yaw_end, on_tick=None, detour=True, publish=True):
        if self.stop_and_go is None:
            raise AssertionError("flew stop-and-go: every plan here should be flown on SCP")
        self.stop_and_go.append([np.asarray(p, float) for p in path])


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
        self.cfg = ph.SCP_CONFIG

    def plan_cluster(self, start, yaw, views, home):
        self.calls.append(("head", [v[0] for v in views]))
        assert home is None and len(views) == 1
        return straight_plan([np.asarray(start, float), views[0][2].p_W], [(1, views[0][0])])

    def plan_onward(self, start, yaw, views, home):
        self.calls.append(("onward", [v[0] for v in views]))
        if self.fail_onward > 0:
            self.fail_onward -= 1
            return straight_plan([], [], ScpStatus.INFEASIBLE, "in_cluster: diverged")
        pts = [np.asarray(start, float)] + [v[2].p_W for v in views] + [np.asarray(home, float)]
        return straight_plan(pts, [(i + 1, v[0]) for i, v in enumerate(views)])


class Vehicle:
    def __init__(self, pilot: Pilot) -> None:
        self.pilot = pilot

    @property
    def position_W(self):
        return self.pilot.last.p_W


class Ctx:
    def __init__(self, clock: FakeClock, pilot: Pilot) -> None:
        self.clock, self.vehicle, self.stop = clock, Vehicle(pilot), threading.Event()
        self.activity, self.assignment_id = "idle", ""
        self.reports: list[tuple[float, str]] = []

    def report(self, assignment_id, phase, captured=(), compute_s=0.0, detail=""):
        self.reports.append((self.clock.t, phase))


def photographer(planning: Planning, block_when=None, blurred=None):
    clock = FakeClock()
    pilot = Pilot(clock)
    p = object.__new__(ph.Photographer)
    p.ctx = Ctx(clock, pilot)
    p.home, p.boxes, p.yaw = HOME.copy(), [], 0.0
    p.pilot, p.camera, p.flight, p.scp = pilot, Camera(pilot, blurred), Flight(clock, block_when), planning
    p.planner = None  # A* is not to be used
    return p


def assignment() -> Assignment:
    return Assignment(
        t_s=0.0,
        assignment_id="a0001-photographer-1",
        drone_id="photographer-1",
        pois=tuple(AssignedPoi(pid, p, (0.0, -1.0, 0.0)) for pid, p in POIS),
        home_W=tuple(HOME),
        return_radius_m=15.0,
        antenna_W=(0.0, -25.0, 2.0),
    )


def phases(p) -> list[str]:
    return [phase for _t, phase in p.ctx.reports]


def test_phase_one_then_the_rest_and_home_all_on_scp():
    p = photographer(Planning())
    p.execute(assignment())
    assert p.scp.calls == [("head", ["poi-000"]), ("onward", ["poi-001", "poi-002"])]
    assert phases(p) == ["accepted", "to_cluster", "in_cluster", "returning", "completed"]
    assert all(p.camera.best_q[pid] > 0.95 for pid, _ in POIS)
    assert np.linalg.norm(p.pilot.last.p_W - HOME) < 1e-6
    # Before setting off, the whole flight (to the first POI, on through the rest, home) was
    # checked against the others' plans, and told to them: from the start to home, as long as
    # the two plans with their capture pauses (one per POI).
    (checked,) = p.flight.departures
    out_m, back_m = np.hypot(15.0, 3.0), np.linalg.norm([20.0, 15.0, 3.0])  # to (0, -5, 8), from (20, -5, 8)
    flight_s = (out_m + 2 * 10.0 + back_m) / SPEED_M_S
    told = p.flight.published[0][1]
    for plan in (checked, told):
        assert np.allclose(plan.points_W[0], HOME) and np.allclose(plan.points_W[-1], HOME)
        assert abs(plan.dt_s * (len(plan.points_W) - 1) - (flight_s + 3 * ph.SCP_CAPTURE_HOLD_S)) < 0.05
    # then the plan onward alone when phase 1 was flown, and nothing once home
    assert [t for t, plan in p.flight.published if plan is None][-1] == p.flight.published[-1][0]
    onward = [plan for _t, plan in p.flight.published if plan is not None][1]
    assert np.linalg.norm(np.array(onward.points_W[0]) - VIEWS["poi-000"]) < 1e-6


def test_a_failed_plan_onward_is_planned_afresh_from_the_first_poi():
    p = photographer(Planning(fail_onward=1))
    p.execute(assignment())
    assert p.scp.calls == [
        ("head", ["poi-000"]),
        ("onward", ["poi-001", "poi-002"]),
        ("head", ["poi-001"]),
        ("onward", ["poi-002"]),
    ]
    assert phases(p)[-2:] == ["returning", "completed"] and all(p.camera.shows(pid) for pid, _ in POIS)


def test_a_way_home_cut_short_is_flown_home_on_a_phase_three_plan():
    # another drone in the way once the photographer is on its way home (away from the wall, past y = -8)
    p = photographer(Planning(), block_when=lambda t, ahead: ahead[0][1] < -8.0 and ahead[-1][1] < ahead[0][1])
    p.execute(assignment())
    assert p.flight.blocked == 1
    assert p.scp.calls == [("head", ["poi-000"]), ("onward", ["poi-001", "poi-002"]), ("onward", [])]
    assert phases(p) == ["accepted", "to_cluster", "in_cluster", "returning", "completed"]
    assert np.linalg.norm(p.pilot.last.p_W - HOME) < 1e-6


def stopped_on_the_way_home_then(**traffic):
    """Stopped on the way home for a drone that then stays (as `traffic` sets the fake): the
    photographer goes home on one A* path (which flies round it), not on SCP plans stopped
    again and again."""
    p = photographer(Planning(), block_when=lambda t, ahead: ahead[0][1] < -8.0 and ahead[-1][1] < ahead[0][1])
    p.flight.stop_and_go = []
    for name, value in traffic.items():
        setattr(p.flight, name, value)
    p.planner = type("Straight", (), {"plan": staticmethod(lambda a, b: [np.asarray(a), np.asarray(b)])})()
    p.execute(assignment())
    assert p.scp.calls == [("head", ["poi-000"]), ("onward", ["poi-001", "poi-002"])]  # no third SCP plan
    assert len(p.flight.stop_and_go) == 1 and np.allclose(p.flight.stop_and_go[0][-1], HOME)
    assert phases(p)[-1] == "completed"


def test_a_drone_still_in_the_way_after_the_patience_is_left_to_stop_and_go():
    stopped_on_the_way_home_then(still_in_the_way=True)  # in our way after one wait


def test_a_drone_left_beside_us_within_the_conflict_radius_is_left_to_stop_and_go():
    # 2 m beside us, out of our way (the way is clear) but within the SCP check's 4 m: a new SCP
    # plan would stop at once.
    stopped_on_the_way_home_then(stays_near=True)


def test_the_end_of_phase_one_is_held_until_the_photo_is_sharp():
    shots_at_first = []
    for blurred in (0, 10):  # all the pause's shots sharp, or the first ten blurred (q 0.8 < SHARP_Q)
        p = photographer(Planning(), blurred={"poi-000": blurred})
        p.execute(assignment())
        shots_at_first.append(sum(np.linalg.norm(s - VIEWS["poi-000"]) < 0.5 for _t, s in p.camera.shots))
        assert p.camera.best_q["poi-000"] > ph.SHARP_Q
    # the pause's own shots, then one more every SCP_STAY_STEP_S until a sharp one
    assert shots_at_first[0] == len(ph.SCP_SHOT_OFFSETS_S) - 1 or shots_at_first[0] == len(ph.SCP_SHOT_OFFSETS_S)
    assert shots_at_first[1] == 11
