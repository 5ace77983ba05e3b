"""The photographer's core: waits at its slot near the GCS, flies each assigned cluster,
photographs, comes back (pure; agents/photographer.py drives it).

    TAKING_OFF (to the waiting slot) -> IDLE <-> per assignment:
        PLANNING (SCP plans asked for, hovering) -> TO_CLUSTER -> IN_CLUSTER (the first shot)
        -> RETURNING (the last shot) -> IDLE (at the slot: "completed")
    IDLE + a `land` order -> LANDING -> LANDED

An assignment is flown on SCP plans (ScpFlight) where the planner is SCP, the POIs it did not shoot
stop-and-go (StopAndGo; the whole assignment with `--planner astar`); if every POI is shot but the
flight home was cut short, home on an A* path. An assignment that cannot be flown (no path) is
reported "failed" and the drone goes home. Orders are read only between assignments (IDLE): one
that arrives during an assignment waits for its end. The phase is set in one place, `_enter`,
which also sends the phase's report (once per change of the reported phase).
"""

from __future__ import annotations

import logging
import time
from collections import deque
from enum import Enum

import numpy as np

from agents.core.actions import Action, Controls, Land, Pose, Report
from agents.core.flight_context import CommGeometry, FlightContext
from agents.core.fly_path import FlyPath
from agents.core.give_way import GiveWay
from agents.core.photos import PhotoBook
from agents.core.scp_flight import ScpFlight
from agents.core.steps import Step, settle_at
from agents.core.stop_and_go import ACCEL_M_S2, CRUISE_M_S, EPS_POS_M, HOME_SETTLE_M_S, HOME_SETTLE_TIMEOUT_S, StopAndGo
from agents.node import CoreStatus
from agents.planners.astar import PathPlanner
from agents.planners.scp import PoiRequest
from agents.planners.viewpoints import viewpoint_for
from protocol.geometry import OrientedBox
from protocol.messages import Assignment, Command, PhotoRecord, PlanVerdict, TrafficEntry

log = logging.getLogger(__name__)


class Phase(Enum):
    TAKING_OFF = "taking_off"
    IDLE = "idle"
    PLANNING = "planning"
    TO_CLUSTER = "to_cluster"
    IN_CLUSTER = "in_cluster"
    RETURNING = "returning"
    LANDING = "landing"
    LANDED = "landed"


_REPORTED = (Phase.TO_CLUSTER, Phase.IN_CLUSTER, Phase.RETURNING)  # phases the GCS hears of


class Stage(Enum):
    """Where in an assignment the core is (besides its phase)."""

    NONE = "none"
    SCP = "scp"
    STOP_AND_GO = "stop_and_go"
    HOME = "home"  # every POI shot but the SCP way home cut short: home on an A* path
    HOME_SETTLE = "home_settle"


class PhotographerCore:
    def __init__(
        self,
        drone_id: str,
        team: tuple[str, ...],
        home_W: np.ndarray,
        boxes: list[OrientedBox],
        planner: PathPlanner,
        comm: CommGeometry,
        scp: bool,
    ) -> None:
        self.drone_id, self.home_W, self.boxes, self.scp = drone_id, np.asarray(home_W, float), boxes, scp
        self.controls = Controls()
        self.fc = FlightContext(drone_id, tuple(team), self.controls, planner, comm)
        self.give_way = GiveWay(self.fc)
        self.photos = PhotoBook()
        self.phase = Phase.TAKING_OFF
        self.assignment: Assignment | None = None
        self.captured: list[str] = []
        self.compute_s = 0.0  # [s] CPU spent planning the assignment: SCP plans, viewpoints, A* routes
        self.planning_s = 0.0  # [s] sim time it hovered while its SCP plans were computed
        self._planning_since_s = 0.0
        self.yaw = 0.0
        self.stage = Stage.NONE
        self._orders: deque[Assignment | Command] = deque()
        self._step: Step | None = None  # the flight step under way (None: hovering)
        self._then: Phase = Phase.IDLE  # where the step under way leads (outside assignments)
        self._flight: ScpFlight | None = None
        self._sng: StopAndGo | None = None
        self._last_report = ""
        self._land_ordered = False
        self._now = 0.0  # the last tick's time (a plan's answer is taken at it)

    # ---- events ------------------------------------------------------------------------------
    def start(self, now_s: float, pose: Pose, took_off_at_s: float) -> None:
        self.yaw = pose.yaw_rad
        self.controls.hover(pose.p_W, pose.yaw_rad, now_s)
        self._report(f"{self.drone_id}-flight", "takeoff", took_off_at_s)
        self._go_home(now_s, pose, Phase.IDLE)

    def on_order(self, order: Assignment | Command, now_s: float) -> None:
        self._orders.append(order)

    def on_traffic(self, others: tuple[TrafficEntry, ...]) -> None:
        self.fc.traffic = others

    def on_photo(self, photo: PhotoRecord) -> None:
        self.photos.on_photo(photo)

    def on_plan(self, request_id: int, plan, now_s: float | None = None) -> None:
        if self._flight is not None:
            self._flight.on_plan(request_id, plan, self._now if now_s is None else now_s)

    def on_verdict(self, verdict: PlanVerdict, now_s: float) -> None:
        """The GCS's answer to a flight we proposed (ignored unless a flight waits for it)."""
        if self._flight is not None:
            self._flight.on_verdict(verdict, now_s)
        elif self._sng is not None:
            self._sng.on_verdict(verdict)

    def on_late(self, delay_s: float) -> None:
        """The actions of the last tick were carried out `delay_s` after its `now`."""
        self.controls.started_late(delay_s)

    def on_landed(self, now_s: float) -> None:
        self._enter(Phase.LANDED, now_s)

    def status(self) -> CoreStatus:
        a = self.assignment
        return CoreStatus(
            activity=self.phase.value,
            assignment_id=a.assignment_id if a is not None else "",
            plan=self.controls.plan,
            giving_way_to=self.fc.giving_way_to,
            on_contract=self.fc.on_contract,
        )

    # ---- the tick ----------------------------------------------------------------------------
    def tick(self, now_s: float, pose: Pose) -> list[Action]:
        self._now = now_s
        if self.phase is Phase.IDLE:
            self._take_order(now_s, pose)
        if self.assignment is not None:  # (one just accepted sets off at once)
            self._fly_assignment(now_s, pose)
        elif self._step is not None and self._step.tick(now_s, pose):
            self._step = None
            self._enter(self._then, now_s)
        return self.controls.take()

    def _take_order(self, now_s: float, pose: Pose) -> None:
        while self._orders and self.phase is Phase.IDLE:
            order = self._orders.popleft()
            if isinstance(order, Assignment):
                self._accept(order, now_s, pose)
            elif isinstance(order, Command) and order.command == "land":
                self._enter(Phase.LANDING, now_s)
                self.controls.actions.append(Land())
            else:
                log.warning("ignoring %s: not an order a photographer carries out", type(order).__name__)

    # ---- one assignment ----------------------------------------------------------------------
    def _accept(self, a: Assignment, now_s: float, pose: Pose) -> None:
        self.assignment, self.captured, self.compute_s, self._last_report = a, [], 0.0, ""
        self.planning_s = 0.0
        self._report(a.assignment_id, "accepted", now_s)
        t0 = time.thread_time()
        views: list[PoiRequest] = []
        for p in a.pois:
            view = viewpoint_for(np.asarray(p.p_W), np.asarray(p.n_W), self.boxes)
            if view is None:
                log.warning("%s: no viewpoint for %s; skipping it", a.assignment_id, p.poi_id)
            else:
                views.append(PoiRequest(p.poi_id, np.asarray(p.p_W), view))
        self.compute_s += time.thread_time() - t0
        if self.scp:
            self._flight = ScpFlight(
                self.fc, self.give_way, self.photos, views, self.home_W, self.yaw, a.assignment_id, a.approve_plans
            )
            self._flight.begin(now_s, pose)
            self.stage = Stage.SCP
            self._enter(Phase.PLANNING, now_s)
        else:
            self._stop_and_go(views, now_s, pose)

    def _fly_assignment(self, now_s: float, pose: Pose) -> None:
        if self.stage is Stage.SCP:
            self._fly_scp(now_s, pose)
        elif self.stage is Stage.STOP_AND_GO:
            sng = self._sng
            assert sng is not None
            done = sng.tick(now_s, pose)
            self._enter(self._flight_phase(sng.reached_cluster, sng.returning), now_s, sng.captured)
            if done:
                self.yaw = sng.yaw
                self.captured = sorted(set(self.captured) | set(sng.captured))
                if sng.no_way_home:
                    self._home_on_a_star(now_s, pose)
                else:
                    self._complete(now_s)
        elif self.stage in (Stage.HOME, Stage.HOME_SETTLE):
            assert self._step is not None
            if self._step.tick(now_s, pose):
                if self.stage is Stage.HOME:
                    self._step = settle_at(
                        self.controls, self.home_W, self.yaw, now_s, EPS_POS_M, HOME_SETTLE_M_S, HOME_SETTLE_TIMEOUT_S
                    )
                    self.stage = Stage.HOME_SETTLE
                else:
                    self._complete(now_s)

    def _fly_scp(self, now_s: float, pose: Pose) -> None:
        flight = self._flight
        assert flight is not None
        done = flight.tick(now_s, pose)
        leg = flight.leg
        if flight.planning:
            self._enter(Phase.PLANNING, now_s)
        elif leg is None:
            self._enter(self._flight_phase(False, False), now_s)  # setting off
        else:
            returning = leg.past_captures and self.photos.answered(now_s)
            self._enter(self._flight_phase(leg.shooting, returning), now_s, flight.shot_so_far() if returning else None)
        if not done:
            return
        self.yaw, self.compute_s = flight.yaw, self.compute_s + flight.compute_s
        self.captured = sorted(set(self.captured) | set(flight.captured))
        self._flight = None
        if flight.completed:
            self._complete(now_s)
        elif flight.remaining:
            self._stop_and_go(flight.remaining, now_s, pose)
        else:  # every POI shot, but the flight home was cut short
            self._enter(Phase.RETURNING, now_s)
            self._home_on_a_star(now_s, pose)

    def _flight_phase(self, in_cluster: bool, returning: bool) -> Phase:
        if returning or self._last_report == "returning":
            return Phase.RETURNING
        return Phase.IN_CLUSTER if in_cluster or self._last_report == "in_cluster" else Phase.TO_CLUSTER

    def _stop_and_go(self, views: list[PoiRequest], now_s: float, pose: Pose) -> None:
        a = self.assignment
        assert a is not None
        self._sng = StopAndGo(
            self.fc,
            self.give_way,
            self.photos,
            views,
            self.home_W,
            self.yaw,
            pose.p_W,
            now_s,
            a.assignment_id,
            a.approve_plans,
        )
        self.compute_s += self._sng.compute_s
        self.stage = Stage.STOP_AND_GO
        self._enter(self._flight_phase(False, False), now_s)

    def _home_on_a_star(self, now_s: float, pose: Pose) -> None:
        path = self.fc.planner.plan(pose.p_W, self.home_W)
        if path is None:
            self._fail(
                f"no collision-free path from {np.round(pose.p_W, 1)} to {np.round(self.home_W, 1)}", now_s, pose
            )
            return
        self.fc.leave_contract("going home unapproved")
        self._step = FlyPath(self.fc, self.give_way, path, self.yaw, self.yaw, CRUISE_M_S, ACCEL_M_S2, now_s)
        self.stage = Stage.HOME

    def _complete(self, now_s: float) -> None:
        a = self.assignment
        assert a is not None
        self._report(a.assignment_id, "completed", now_s)
        self._end_assignment(now_s)
        self.fc.on_contract = True  # the GCS enters us resting here, against every contract

    def _fail(self, why: str, now_s: float, pose: Pose) -> None:
        """The assignment cannot be flown: tell the GCS why and go home (or hover, if no way)."""
        a = self.assignment
        assert a is not None
        log.error("%s failed: %s", a.assignment_id, why)
        self._report(a.assignment_id, "failed", now_s, detail=why[:200])
        self._end_assignment(now_s)
        self._go_home(now_s, pose, Phase.IDLE)

    def _end_assignment(self, now_s: float) -> None:
        self.assignment, self.stage, self._sng, self._flight = None, Stage.NONE, None, None
        self.controls.clear_plan()
        self._enter(Phase.IDLE, now_s)

    # ---- outside assignments -----------------------------------------------------------------
    def _go_home(self, now_s: float, pose: Pose, then: Phase) -> None:
        self.fc.leave_contract("going home unapproved")
        path = self.fc.planner.plan(pose.p_W, self.home_W)
        if path is None:
            log.error("cannot get home from %s: no collision-free path; holding", np.round(pose.p_W, 1))
            self.controls.hover(pose.p_W, self.yaw, now_s)
            self._enter(then, now_s)
            return
        self._step = _Then(
            FlyPath(self.fc, self.give_way, path, self.yaw, self.yaw, CRUISE_M_S, ACCEL_M_S2, now_s),
            lambda t: settle_at(
                self.controls, self.home_W, self.yaw, t, EPS_POS_M, HOME_SETTLE_M_S, HOME_SETTLE_TIMEOUT_S
            ),
        )
        self._then = then
        if self.phase is not Phase.TAKING_OFF:
            self._enter(Phase.RETURNING, now_s)

    # ---- phases and reports ------------------------------------------------------------------
    def _enter(self, phase: Phase, now_s: float, captured: list[str] | None = None) -> None:
        """The one place the phase changes; a reported phase the GCS has not heard yet is reported."""
        if captured is not None:
            self.captured = sorted(set(self.captured) | set(captured))
        if self.phase is Phase.PLANNING and phase is not Phase.PLANNING:
            self.planning_s += now_s - self._planning_since_s
        elif phase is Phase.PLANNING and self.phase is not Phase.PLANNING:
            self._planning_since_s = now_s
        self.phase = phase
        a = self.assignment
        if a is not None and phase in _REPORTED and phase.value != self._last_report:
            self._report(a.assignment_id, phase.value, now_s)

    def _report(self, assignment_id: str, phase: str, t_s: float, detail: str = "") -> None:
        if assignment_id == (self.assignment.assignment_id if self.assignment else None):
            self._last_report = phase
        self.controls.actions.append(
            Report(assignment_id, phase, t_s, tuple(self.captured), self.compute_s, detail, self.planning_s)
        )


class _Then:
    """Two steps one after the other (the second built when the first ends)."""

    def __init__(self, first: Step, second) -> None:
        self._step, self._second = first, second
        self._on_second = False

    def tick(self, now_s: float, pose: Pose) -> bool:
        if not self._step.tick(now_s, pose):
            return False
        if self._on_second:
            return True
        self._step, self._on_second = self._second(now_s), True
        return False
