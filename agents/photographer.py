"""The photographer: waits near the GCS, flies each assigned cluster, photographs, comes back.

    python -m agents.photographer --run RUN --router EP --id photographer-1 --mavlink-port P --scenario FILE

For an assignment it plans a viewpoint per POI (a standoff along the POI's surface normal). With
`--planner scp` (the default) it flies the whole cluster on minimum-time SCP trajectories
(agents/planners/scp, run in agents/planning_process): phase 1, then phases 2 and 3 planned from
where it ends, and shoots at their capture instants; if the plan fails, or another drone
stands in the way, it goes on stop-and-go: A* paths between the viewpoints, waiting at each until
within eps_pos and slower than eps_vel before shooting (`--planner astar` always does that).
Photos showing any POI stay in the GCS link's outbox until acknowledged, so photos taken out of
comm are delivered once back in range. Every phase change is reported (queued the same way).
"""

from __future__ import annotations

import logging
import sys
import time
from collections.abc import Sequence

import numpy as np

from agents.camera import Camera
from agents.node import AgentConfig, AgentContext, agent_main
from agents.pilot import Pilot, legs_along
from agents.planners.astar import PathPlanner, PlanningError
from agents.planners.scp import TRACKABLE, PoiRequest, ScpPlan
from agents.planners.viewpoints import Viewpoint, viewpoint_for
from agents.planning_process import PlanningProcess
from agents.site import known_boxes, parking_boxes, planning_bounds
from agents.traffic_flight import TrafficAwareFlight
from agents.trajectory import BrakeAlong, Hold, Sampled
from agents.vehicle import Setpoint
from protocol.geometry import yaw_of_quat
from protocol.home_slots import home_slots
from protocol.messages import BATCH_CLUSTER_POIS, GOOD_PHOTO_Q, Assignment, Command
from protocol.scenario import Scenario
from protocol.transport.runtime import Stopped

log = logging.getLogger(__name__)

CRUISE_M_S = 4.0  # [m/s]
ACCEL_M_S2 = 2.0  # [m/s^2]
TAKEOFF_ALT_M = 3.0  # [m]
EPS_POS_M = 0.5  # [m] capture only this close to the viewpoint (paper: eps_pos)
EPS_VEL_M_S = 0.1  # [m/s] and this slow (paper: eps_vel)
SETTLE_TIMEOUT_S = 8.0  # [s] capture anyway after hovering this long
CAPTURES_PER_POI = 3  # [-] shots per viewpoint, the best one counts
CAPTURE_SPACING_S = 0.3  # [s]
SCP_CAPTURE_HOLD_S = 1.2  # [s] pause at each planned capture
SCP_ATTEMPTS = 5  # [-] SCP plans per assignment (a flight stopped for another drone is re-planned)
SCP_SHOT_OFFSETS_S = (0.0, 0.4, 0.6, 0.8, 1.0, 1.2)  # [s] shots from the start of each pause
SCP_STAY_STEP_S = 0.2  # [s] a pause without a good photo yet is stretched by this much, with a shot...
SCP_STAY_MAX_S = 3.0  # [s] ...up to this much per capture
SHARP_Q = 0.95  # [-] at the end of phase 1 (nothing to stretch there) stay for this good a photo
BRAKE_M_S2 = 4.0  # [m/s^2] when an SCP flight stops short for another drone
SCP_LOOKAHEAD_S = 5.0  # [s] of the plan checked for other drones in the way
SCP_CHECK_STEP_S = 0.1  # [s] between the plan's positions compared with the others' predicted ones
TRAFFIC_SETTLE_S = 1.5  # [s] held after an SCP flight stops short, before the way is judged (status + traffic ~1 s)
SCP_CONFLICT_RADIUS_M = 4.0  # [m] closer than this at the same moment (their speed may change) is a conflict
SCP_CONFIG = TRACKABLE  # plans the autopilot can follow closely (see agents/planners/scp/config.py)


class Photographer:
    def __init__(self, ctx: AgentContext) -> None:
        self.ctx = ctx
        s = ctx.scenario
        self.home = np.asarray(home_slots(s, ctx.cfg.team)[ctx.drone_id])  # the GCS's slots too
        self.boxes = known_boxes(s)  # the structure: viewpoints keep clear of it
        lo, hi = planning_bounds(s)
        # Paths also keep off the other drones' waiting slots.
        self.planner = PathPlanner(
            self.boxes + parking_boxes(s, ctx.cfg.team, ctx.drone_id), lo, hi, margin_m=2.0, resolution_m=2.0
        )
        self.pilot = Pilot(ctx.vehicle, ctx.clock, ctx.stop)
        self.flight = TrafficAwareFlight(ctx, self.pilot, self.planner, CRUISE_M_S, ACCEL_M_S2)
        self.camera = Camera(ctx)
        self.scp: PlanningProcess | None = ctx.prepared if isinstance(ctx.prepared, PlanningProcess) else None
        self.yaw = 0.0

    # ---- life cycle ---------------------------------------------------------------------------
    def run(self) -> int:
        ctx = self.ctx
        try:
            ctx.take_off(TAKEOFF_ALT_M)
            here = np.asarray(ctx.vehicle.position_W)
            self.yaw = yaw_of_quat(ctx.vehicle.q_BW)
            ctx.vehicle.offboard_start(Setpoint.position(here, yaw_rad=self.yaw))
            self.pilot.start(here, self.yaw)
            self.go_to(here, self.home)
            ctx.activity = "idle"
            while not ctx.stop.is_set():
                order = ctx.link.next_order()
                if isinstance(order, Assignment):
                    self.execute_safely(order)
                    ctx.activity = "idle"
                elif isinstance(order, Command) and order.command == "land":
                    self.land()
                    break
                self.camera.poll()
                ctx.stop.wait(0.05)
            while not ctx.stop.wait(0.1):
                self.camera.poll()  # landed in comm: the link keeps delivering what is queued
        except Stopped:
            pass
        return 0

    def land(self) -> None:
        self.ctx.activity = "landing"
        self.pilot.halt()
        self.ctx.vehicle.offboard_stop()
        self.ctx.vehicle.land()
        self.ctx.vehicle.wait_landed(timeout_s=120.0)
        self.ctx.activity = "landed"

    # ---- one assignment -----------------------------------------------------------------------
    def execute_safely(self, a: Assignment) -> None:
        """Fly an assignment; if it cannot be flown, tell the GCS why and go home."""
        try:
            self.execute(a)
        except PlanningError as exc:
            log.error("%s failed: %s", a.assignment_id, exc)
            self.ctx.report(a.assignment_id, "failed", detail=str(exc)[:200])
            self.ctx.assignment_id = ""
            here = np.asarray(self.ctx.vehicle.position_W)
            try:
                self.go_to(here, self.home)
            except PlanningError as again:
                log.error("cannot get home from %s: %s; holding", np.round(here, 1), again)
                self.pilot.hover(here, self.yaw)

    def execute(self, a: Assignment) -> None:
        ctx = self.ctx
        run = _AssignmentRun(ctx, a)
        ctx.assignment_id = a.assignment_id
        run.report("accepted")
        t0 = time.perf_counter()
        views: list[PoiRequest] = []
        for p in a.pois:
            view = viewpoint_for(np.asarray(p.p_W), np.asarray(p.n_W), self.boxes)
            if view is None:
                log.warning("%s: no viewpoint for %s; skipping it", a.assignment_id, p.poi_id)
            else:
                views.append(PoiRequest(p.poi_id, np.asarray(p.p_W), view))
        run.compute_s += time.perf_counter() - t0
        ctx.activity = "to_cluster"
        run.report("to_cluster")
        remaining = views
        for _attempt in range(SCP_ATTEMPTS if self.scp is not None else 0):
            remaining, replan = self.fly_scp(run, remaining)
            if not replan or run.completed:
                break
            # Stopped for another drone, or no plan onward: wait for the way to the next viewpoint
            # or home (clear at once in the second case), then plan afresh from here; if it is still
            # in the way after the patience, or waits for us in turn and we go first (two drones
            # holding each other up), go on stop-and-go, which flies round it (or steps aside
            # first) instead of stopping for it again and again.
            here = np.asarray(ctx.vehicle.position_W)
            # The drone we stopped for may be stopping for us too: let the traffic show it at rest
            # before judging the way, or we would set off on its plan while it no longer flies it.
            self.pilot.hold_until(here, self.yaw, lambda: False, TRAFFIC_SETTLE_S)
            if self.flight.wait_for_way(
                here, remaining[0][2].p_W if remaining else self.home, self.yaw, may_go_first=True
            ):
                log.warning("%s: still in the way after the patience; going on stop-and-go", a.assignment_id)
                break
            # A drone still this near (beside our way, so not in it) would stop a new SCP flight at
            # its first check: each try would cost a plan's compute, hovering, for nothing.
            near = self.flight.conflicts_on_plan(here[None, :], SCP_CHECK_STEP_S, SCP_CONFLICT_RADIUS_M)
            if near:
                log.warning(
                    "%s: %s within %.0f m; going on stop-and-go",
                    a.assignment_id,
                    ", ".join(e.drone_id for e in near),
                    SCP_CONFLICT_RADIUS_M,
                )
                break
        if remaining:
            self.fly_stop_and_go(run, remaining)
        elif not run.completed:  # every POI shot, but the flight home was cut short
            if ctx.activity != "returning":
                ctx.activity = "returning"
                run.report("returning")
            self.go_to(np.asarray(ctx.vehicle.position_W), self.home)
            run.report("completed")
        ctx.assignment_id = ""

    def fly_scp(self, run: _AssignmentRun, views: list[PoiRequest]) -> tuple[list[PoiRequest], bool]:
        """Fly the POIs on SCP trajectories and home. Returns the POIs still to photograph and
        whether to plan again from here (the flight stopped short for another drone, or phases 2-3
        failed: a new phase 1 to the next POI is an easier problem). With no plan at all, every
        POI comes back, False: fly them stop-and-go.

        Phase 1 and phases 2-3 (from rest where phase 1 ends) are two plans, so that a failure of
        the second still lets the first fly. Both are planned before the flight, hovering: planned
        while phase 1 flew (tried), the computation competed for the two cores with the flight's
        setpoint stream and autopilot at the wrong moment, and the vehicle overshot the first
        viewpoint by up to 4 m (1.1-1.4 m otherwise), once into the structure."""
        ctx, a = self.ctx, run.assignment
        start, yaw = np.asarray(ctx.vehicle.position_W), self.yaw
        head = None
        if views:  # else every POI is shot, but the way home was cut short: phase 3 alone
            head = self.scp.plan_cluster(start, yaw, views[:1], None)
            run.compute_s += head.compute_s
            if not head.ok:
                log.warning(
                    "%s: SCP plan %s (%s); flying stop-and-go instead", a.assignment_id, head.status.name, head.reason
                )
                return views, False
            start, yaw = head.p_W[-1], float(head.yaw_rad[-1])
        # Phase 3 ends at rest at our own waiting slot (inside the return sphere): a free end point
        # in the sphere may be another photographer's way home, and both would wait for the other.
        tail = self.scp.plan_onward(start, yaw, views[1:], self.home)
        run.compute_s += tail.compute_s
        log.info(
            "%s: SCP plan %.1f s of flight in %.2f + %.2f s of compute",
            a.assignment_id,
            (head.flight_time_s if head else 0.0) + tail.flight_time_s,
            head.compute_s if head else 0.0,
            tail.compute_s,
        )
        head_leg = self._leg(head) if head is not None else None
        tail_leg = self._leg(tail) if tail.ok else None
        # Out of comm we hear nobody: set off only once that part of the flight meets no other
        # plan, then tell the others the whole flight.
        self.flight.set_off(
            [leg for leg in (head_leg, tail_leg) if leg is not None], SCP_CONFLICT_RADIUS_M, self.camera.poll
        )
        try:
            if head_leg is not None and self._fly_plan(run, head, head_leg, views, last=False):
                return self._still_to_shoot(run, views), True
            if tail_leg is None:
                log.warning(
                    "%s: SCP plan onward %s (%s); %s",
                    a.assignment_id,
                    tail.status.name,
                    tail.reason,
                    "planning again from the first POI" if head else "flying home stop-and-go",
                )
                return self._still_to_shoot(run, views), head is not None
            if head_leg is not None:
                self.flight.publish([tail_leg])  # the rest, timed from now (phase 1 may have run late)
            if self._fly_plan(run, tail, tail_leg, views, last=True):
                return self._still_to_shoot(run, views), True
        finally:
            self.flight.clear_plan()
        run.report("completed")  # back inside the return sphere, at rest: the paper's phase 3 end
        run.completed = True
        return [], False

    def _still_to_shoot(self, run: _AssignmentRun, views: list[PoiRequest]) -> list[PoiRequest]:
        self.camera.settle()
        run.captured = sorted(set(run.captured) | {pid for pid, _p, _v in views if self.camera.shows(pid)})
        return [v for v in views if v[0] not in run.captured]

    @staticmethod
    def _leg(plan: ScpPlan) -> Sampled:
        # The plan slows to eps_vel at each capture; a short pause there lets the real vehicle,
        # a little behind its setpoints, come to rest before the shots (sharp photos).
        return Sampled(
            plan.t_s,
            plan.p_W,
            plan.v_W,
            plan.a_W,
            plan.yaw_rad,
            plan.yaw_rate_rad_s,
            holds=[(c.t_s, SCP_CAPTURE_HOLD_S) for c in plan.captures],
        )

    def _fly_plan(self, run: _AssignmentRun, plan: ScpPlan, leg: Sampled, views: list[PoiRequest], last: bool) -> bool:
        """Fly one SCP plan (as `leg`), shooting at its captures; the `last` one reports the way
        home. Returns whether it stopped short for another drone (at rest there, on its path)."""
        ctx, a = self.ctx, run.assignment
        shots = sorted((leg.shifted(c.t_s) + dt, c.poi_id) for c in plan.captures for dt in SCP_SHOT_OFFSETS_S)
        last_capture = max((t for t, _pid in shots), default=-1.0)
        pause_ends = [(leg.shifted(c.t_s) + SCP_CAPTURE_HOLD_S, c.poi_id) for c in plan.captures]
        stayed = {pid: 0.0 for _t, pid in pause_ends}
        state = {"next": 0, "returning": False, "checked": 0.0, "t0": ctx.clock.now_s()}

        def tick() -> None:
            t = ctx.clock.now_s() - state["t0"]
            while state["next"] < len(shots) and shots[state["next"]][0] <= t:
                if ctx.activity != "in_cluster":
                    ctx.activity = "in_cluster"
                    run.report("in_cluster")
                self.camera.trigger()
                state["next"] += 1
            # At the end of a capture pause with no good photo yet (the vehicle, behind its
            # setpoints, may still be settling or turning): stay a little longer, shooting.
            for end, pid in pause_ends:
                if (
                    end <= t < end + SCP_STAY_STEP_S
                    and stayed[pid] < SCP_STAY_MAX_S
                    and self.camera.best_q.get(pid, 0.0) < GOOD_PHOTO_Q
                ):
                    self.pilot.pause_leg(SCP_STAY_STEP_S)
                    state["t0"] += SCP_STAY_STEP_S
                    stayed[pid] += SCP_STAY_STEP_S
                    self.camera.trigger()
                    break
            if last and not state["returning"] and t > last_capture:
                state["returning"] = True
                self._still_to_shoot(run, views)
                if ctx.activity != "returning":
                    ctx.activity = "returning"
                    run.report("returning")
            self.camera.poll()
            if t >= state["checked"]:
                state["checked"] = t + 0.5
                ahead = leg.points_ahead(t, SCP_LOOKAHEAD_S, SCP_CHECK_STEP_S)
                # At SCP speeds nobody may be counted on to give way in time: stop for anyone who
                # will be near us at the same moment (a drone ahead going our way is no conflict).
                in_way = self.flight.conflicts_on_plan(ahead, SCP_CHECK_STEP_S, SCP_CONFLICT_RADIUS_M)
                if in_way:
                    raise _Interrupted(t, in_way)

        try:
            self.pilot.fly(leg, tick)
        except _Interrupted as stop:
            # Brake on the planned path itself (it is clear of the structure; straight ahead may not be).
            brake = BrakeAlong(leg, stop.t, BRAKE_M_S2)
            self.pilot.fly(brake, self.camera.poll)
            sp = brake.sample(brake.duration_s)
            self.yaw = sp.yaw_rad
            log.info(
                "%s: stopped the SCP flight for %s",
                a.assignment_id,
                ", ".join(
                    f"{e.drone_id} (heard {ctx.clock.now_s() - e.t_s:.1f} s ago at {np.round(e.p_W, 1)}, "
                    f"{np.linalg.norm(e.v_W):.1f} m/s{', on a plan' if e.plan.points_W else ''})"
                    for e in stop.entries
                ),
            )
            self._still_to_shoot(run, views)
            self.pilot.hold_until(sp.p_W, sp.yaw_rad, lambda: self.pilot.settled_at(sp.p_W, 0.5, 0.2), 5.0)
            return True
        end = leg.sample(leg.duration_s)
        self.yaw = float(end.yaw_rad)
        ending_pause = next((pid for t, pid in pause_ends if t >= leg.duration_s - 1e-6), None)
        if ending_pause is not None:
            # Phase 1 ends in its capture pause, with no leg left to stretch: stay on while the
            # photo is not sharp yet (the vehicle, a little behind its setpoints, may still be
            # settling after its hardest braking of the assignment).
            while stayed[ending_pause] < SCP_STAY_MAX_S and self.camera.best_q.get(ending_pause, 0.0) < SHARP_Q:
                self.camera.trigger()
                self.pilot.hold_until(end.p_W, end.yaw_rad, lambda: False, SCP_STAY_STEP_S, self.camera.poll)
                stayed[ending_pause] += SCP_STAY_STEP_S
        self._still_to_shoot(run, views)
        return False

    def fly_stop_and_go(self, run: _AssignmentRun, views: list[PoiRequest]) -> None:
        """A* paths between the viewpoints, a stop at each to photograph, then home."""
        ctx, a = self.ctx, run.assignment
        here = np.asarray(ctx.vehicle.position_W)
        t1 = time.perf_counter()
        # The whole route is planned first, to tell the others (out of comm they cannot hear us).
        route: list[tuple[str, Viewpoint, list[np.ndarray]]] = []
        for poi_id, _poi, view in views:
            path = self.planner.plan(here, view.p_W)
            if path is None:
                log.warning("%s: no path to the viewpoint of %s; skipping it", a.assignment_id, poi_id)
                continue
            route.append((poi_id, view, path))
            here = view.p_W
        way_home = self.planner.plan(here, self.home) or []  # none: go_to below says so, once the photos are taken
        run.compute_s += time.perf_counter() - t1
        self.flight.set_off(self._route_legs(route, way_home), self.flight.cfg.radius_m, self.camera.poll)
        try:
            for poi_id, view, path in route:
                self.fly_path(path, view.yaw_rad, publish=False)
                if ctx.activity != "in_cluster":
                    ctx.activity = "in_cluster"
                    run.report("in_cluster")
                if self.photograph(poi_id, view):
                    run.captured.append(poi_id)
            ctx.activity = "returning"
            run.report("returning")
            if way_home:
                self.fly_path(way_home, self.yaw, publish=False)
        finally:
            self.flight.clear_plan()
        if way_home:
            self.pilot.hold_until(self.home, self.yaw, lambda: self.pilot.settled_at(self.home, EPS_POS_M, 0.3), 10.0)
        else:
            self.go_to(here, self.home)  # raises: no way home
        run.report("completed")
        run.completed = True

    def _route_legs(self, route: list[tuple[str, Viewpoint, list[np.ndarray]]], way_home: list[np.ndarray]) -> list:
        """The stop-and-go route as legs to tell the others: each path at cruise speed, a short
        stop at each viewpoint (the photos; settling may take longer: the others allow for that)."""
        legs: list = []
        yaw = self.yaw
        for _poi_id, view, path in route:
            legs += legs_along(path, yaw, view.yaw_rad, CRUISE_M_S, ACCEL_M_S2)
            legs.append(Hold(view.p_W, view.yaw_rad, CAPTURES_PER_POI * CAPTURE_SPACING_S))
            yaw = view.yaw_rad
        return legs + legs_along(way_home, yaw, yaw, CRUISE_M_S, ACCEL_M_S2)

    def go_to(self, a: np.ndarray, b: np.ndarray) -> None:
        path = self.planner.plan(a, b)
        if path is None:
            raise PlanningError(f"no collision-free path from {np.round(a, 1)} to {np.round(b, 1)}")
        self.fly_path(path, self.yaw)
        self.pilot.hold_until(b, self.yaw, lambda: self.pilot.settled_at(b, EPS_POS_M, 0.3), 10.0)

    def fly_path(self, path: list[np.ndarray], yaw_end: float, publish: bool = True) -> None:
        self.flight.fly_path(path, self.yaw, yaw_end, publish=publish)
        self.yaw = yaw_end

    def photograph(self, poi_id: str, view: Viewpoint) -> bool:
        """Settle at the viewpoint, take a few shots; True if one shows `poi_id`."""
        self.pilot.hold_until(
            view.p_W, view.yaw_rad, lambda: self.pilot.settled_at(view.p_W, EPS_POS_M, EPS_VEL_M_S), SETTLE_TIMEOUT_S
        )
        for _ in range(CAPTURES_PER_POI):
            self.camera.trigger()
            self.pilot.hold_until(view.p_W, view.yaw_rad, lambda: False, CAPTURE_SPACING_S, self.camera.poll)
        self.camera.settle()
        return self.camera.shows(poi_id)


class _Interrupted(Exception):
    def __init__(self, t: float, entries: list) -> None:
        super().__init__("in the way")
        self.t = t
        self.entries = entries


class _AssignmentRun:
    """What the photographer tracks while flying one assignment, and its phase reports."""

    def __init__(self, ctx: AgentContext, assignment: Assignment) -> None:
        self.ctx = ctx
        self.assignment = assignment
        self.captured: list[str] = []
        self.compute_s = 0.0
        self.completed = False

    def report(self, phase: str) -> None:
        self.ctx.report(self.assignment.assignment_id, phase, tuple(self.captured), self.compute_s)


def prepare(cfg: AgentConfig, scenario: Scenario) -> PlanningProcess | None:
    """Before the mission clock runs: start the SCP planning process and compile its QPs (seconds
    of CPU that would otherwise be taken out of the first assignment)."""
    if cfg.planner != "scp":
        return None
    planner = PlanningProcess(cfg.scenario_path, cfg.team, cfg.drone_id, SCP_CONFIG, BATCH_CLUSTER_POIS)
    log.info("SCP warm-up: %.1f s", planner.warm_up_s)
    return planner


def main(argv: Sequence[str] | None = None) -> int:
    return agent_main("photographer", __doc__, argv, lambda ctx: Photographer(ctx).run(), prepare)


if __name__ == "__main__":
    sys.exit(main())
