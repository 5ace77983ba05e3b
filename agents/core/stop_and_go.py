"""Flying an assignment stop-and-go (a step; see steps.py): A* paths between the viewpoints, a
stop at each to photograph, then home. The paper's baseline, and the fallback of SCP flights.

    [with `approve`: PROPOSED (the whole route to the GCS as a FlightPlan that may run up to
     STOPS_LATE_S_PER_S behind, hovering for the verdict) -> WAIT_START (until the approved start:
     as proposed, or delayed); "replan" (no delay clears it): REPROPOSE (hover REPROPOSE_WAIT_S)
     and propose again, at most MAX_REPROPOSALS times; then, or with no verdict, flown unapproved]
    SETTING_OFF (the whole route told to the others; out of comm they cannot hear us)
      -> per POI: TO_VIEW (FlyPath) -> SETTLING (within eps_pos, slower than eps_vel; at most
         SETTLE_TIMEOUT_S) -> SHOOTING (CAPTURES_PER_POI shots, CAPTURE_SPACING_S apart)
         -> ANSWERS (every photo back: is the POI shown?)
         [with `approve`, off the contract (an in-flight layer stopped us, or the route went
          unapproved): the rest of the route from this viewpoint is proposed as above, PROPOSED
          -> ... -> SETTING_OFF, and flown on from there; not again after a GCS that did not
          answer or after the re-proposals ran out]
      -> HOME (FlyPath) -> AT_HOME (settled at the slot) -> DONE

The core reads `reached_cluster` (the first viewpoint reached), `returning` (the last photo
taken) and `captured` after each tick; `no_way_home` says the route had no way home (the core
then treats the assignment as failed once the photos are taken).
"""

from __future__ import annotations

import logging
import time
from enum import Enum

import numpy as np

from agents.core.actions import Pose
from agents.core.approval import Approval
from agents.core.flight_context import FlightContext
from agents.core.fly_path import FlyPath
from agents.core.give_way import GiveWay
from agents.core.photos import AwaitAnswers, PhotoBook
from agents.core.scp_leg import shoot
from agents.core.steps import HoldUntil, SetOff, Step, settle_at
from agents.pilot import legs_along
from agents.planners.scp import PoiRequest
from agents.planners.viewpoints import Viewpoint
from agents.trajectory import Hold
from protocol.messages import PlanVerdict

log = logging.getLogger(__name__)

CRUISE_M_S = 4.0  # [m/s]
ACCEL_M_S2 = 2.0  # [m/s^2]
EPS_POS_M = 0.5  # [m] capture only this close to the viewpoint (paper: eps_pos)
EPS_VEL_M_S = 0.1  # [m/s] and this slow (paper: eps_vel)
SETTLE_TIMEOUT_S = 8.0  # [s] capture anyway after hovering this long
CAPTURES_PER_POI = 3  # [-] shots per viewpoint, the best one counts
CAPTURE_SPACING_S = 0.3  # [s]
HOME_SETTLE_M_S = 0.3  # [m/s] at the home slot, this slow counts as arrived...
HOME_SETTLE_TIMEOUT_S = 10.0  # [s] ...or after this long
# [s/s] how far behind its told route a stop-and-go drone may fall per second of it (beyond the
# GCS check's own timing window): each stop is told as its shots, and settling and the photos'
# answers take longer. Measured on Powerline-50 A* (36 routes, drones on contract not stopping
# for each other): 0.1-0.7 s late at home. A larger rate costs the check time and the drones
# delays; a drone later than this is off its contract, and the others give way to it
STOPS_LATE_S_PER_S = 0.02
REPROPOSE_WAIT_S = 5.0  # [s] hovered after a "replan" (A* cannot plan round moving drones) before asking again
MAX_REPROPOSALS = 3  # [-] then the route is flown unapproved (the in-flight layers still watch it)


class State(Enum):
    PROPOSED = "proposed"
    WAIT_START = "wait_start"
    REPROPOSE = "repropose"
    SETTING_OFF = "setting_off"
    TO_VIEW = "to_view"
    SETTLING = "settling"
    SHOOTING = "shooting"
    ANSWERS = "answers"
    HOME = "home"
    AT_HOME = "at_home"
    DONE = "done"


class StopAndGo:
    def __init__(
        self,
        fc: FlightContext,
        give_way: GiveWay,
        photos: PhotoBook,
        views: list[PoiRequest],
        home_W: np.ndarray,
        yaw_rad: float,
        here_W: np.ndarray,
        now_s: float,
        label: str = "",
        approve: bool = False,
    ) -> None:
        self.fc, self.give_way, self.photos, self.home_W = fc, give_way, photos, np.asarray(home_W, float)
        self.yaw = yaw_rad
        self.captured: list[str] = []
        self.reached_cluster = self.returning = False
        t0 = time.thread_time()
        # The whole route is planned first, to tell the others (out of comm they cannot hear us).
        self.route: list[tuple[str, Viewpoint, list[np.ndarray]]] = []
        here = np.asarray(here_W, float)
        for poi_id, _poi, view in views:
            path = fc.planner.plan(here, view.p_W)
            if path is None:
                log.warning("%s: no path to the viewpoint of %s; skipping it", label, poi_id)
                continue
            self.route.append((poi_id, view, path))
            here = view.p_W
        self.way_home = fc.planner.plan(here, self.home_W) or []
        self.no_way_home = not self.way_home
        self.compute_s = time.thread_time() - t0
        self._k = 0  # the route's stop being flown to
        self._shots_left = 0
        self.label, self._here_W = label, np.asarray(here_W, float)
        self._asking: Approval | None = None
        self._step: Step
        self._proposals = 0
        self._ask_again = approve  # off the contract at a viewpoint: propose the rest of the route
        self._due_end_s: float | None = None  # [s] when the approved route is to end, on time
        if approve and self._route_legs():
            self._propose(now_s)
        else:
            self._set_off(now_s, approved=False)

    def _set_off(self, now_s: float, approved: bool) -> None:
        legs = self._route_legs()
        self._step = SetOff(self.fc, self.give_way, legs, self.give_way.cfg.radius_m, now_s, approved)
        self._due_end_s = now_s + sum(leg.duration_s for leg in legs) if approved else None
        self.state = State.SETTING_OFF

    def _propose(self, now_s: float) -> None:
        self._proposals += 1
        self._asking = Approval(
            self.fc, self.label, self._here_W, self.yaw, self._route_legs(), now_s, STOPS_LATE_S_PER_S
        )
        self._step, self.state = self._asking, State.PROPOSED

    def on_verdict(self, verdict: PlanVerdict) -> None:
        if self._asking is not None:  # (only while it waits for one)
            self._asking.on_verdict(verdict)

    def _after_verdict(self, now_s: float) -> None:
        asking, self._asking = self._asking, None
        v = asking.verdict if asking is not None else None
        if v is None or (v.verdict == "replan" and self._proposals > MAX_REPROPOSALS):
            unanswered = asking.why_unanswered if asking is not None else "no proposal"
            why = f"{', '.join(v.conflicting)} still in the way" if v is not None else unanswered
            log.warning("%s: %s; flying the route unapproved", self.label, why)
            # (out of comm nothing was asked: at a viewpoint back in comm, ask then)
            self._ask_again = self._ask_again and v is None and asking is not None and not asking.asked
            self._set_off(now_s, approved=False)
        elif v.verdict == "replan":
            self._step = HoldUntil(self.fc.controls, self._here_W, self.yaw, now_s, REPROPOSE_WAIT_S)
            self.state = State.REPROPOSE
        else:
            assert asking is not None
            self._step, self.state = asking.wait_for_start(self.fc, now_s), State.WAIT_START

    def _route_legs(self) -> list:
        """The rest of the route, from the stop being flown to, as legs to tell the others: each
        path at cruise speed, a short stop at each viewpoint (the photos; settling may take
        longer: the others allow for that)."""
        legs: list = []
        yaw = self.yaw
        for _poi_id, view, path in self.route[self._k :]:
            legs += legs_along(path, yaw, view.yaw_rad, CRUISE_M_S, ACCEL_M_S2)
            legs.append(Hold(view.p_W, view.yaw_rad, CAPTURES_PER_POI * CAPTURE_SPACING_S))
            yaw = view.yaw_rad
        return legs + legs_along(self.way_home, yaw, yaw, CRUISE_M_S, ACCEL_M_S2)

    def _fly(self, path: list[np.ndarray], yaw_end: float, now_s: float) -> FlyPath:
        step = FlyPath(self.fc, self.give_way, path, self.yaw, yaw_end, CRUISE_M_S, ACCEL_M_S2, now_s, publish=False)
        self.yaw = yaw_end
        return step

    def tick(self, now_s: float, pose: Pose) -> bool:
        for _ in range(4):  # a finished step starts the next at once
            if self.state is State.DONE or not self._step.tick(now_s, pose):
                break
            self._next(now_s)
        return self.state is State.DONE

    def _next(self, now_s: float) -> None:
        s, controls = self.state, self.fc.controls
        if s is State.PROPOSED:
            self._after_verdict(now_s)
        elif s is State.REPROPOSE:
            self._propose(now_s)
        elif s is State.WAIT_START:
            self._set_off(now_s, approved=True)
        elif s in (State.SETTING_OFF, State.ANSWERS):
            if s is State.ANSWERS and self.photos.shows(self.route[self._k][0]):
                self.captured.append(self.route[self._k][0])
            self._k += 1 if s is State.ANSWERS else 0
            if s is State.ANSWERS and self._ask_again and not self.fc.on_contract and self._route_legs():
                log.info("%s: off the approved route; proposing the rest from here", self.label)
                self._here_W, self._proposals = self.route[self._k - 1][1].p_W, 0
                self._propose(now_s)
                return
            if self._k < len(self.route):
                _pid, view, path = self.route[self._k]
                self._step, self.state = self._fly(path, view.yaw_rad, now_s), State.TO_VIEW
                return
            self.returning = True
            if self.way_home:
                self._step, self.state = self._fly(self.way_home, self.yaw, now_s), State.HOME
            else:
                controls.clear_plan()
                self.state = State.DONE
        elif s is State.TO_VIEW:
            self.reached_cluster = True
            view = self.route[self._k][1]
            self._step = settle_at(controls, view.p_W, view.yaw_rad, now_s, EPS_POS_M, EPS_VEL_M_S, SETTLE_TIMEOUT_S)
            self.state, self._shots_left = State.SETTLING, CAPTURES_PER_POI
        elif s in (State.SETTLING, State.SHOOTING):
            if self._shots_left > 0:
                view = self.route[self._k][1]
                shoot(self.fc, self.photos, now_s)
                self._shots_left -= 1
                self._step, self.state = (
                    HoldUntil(controls, view.p_W, view.yaw_rad, now_s, CAPTURE_SPACING_S),
                    State.SHOOTING,
                )
            else:
                self._step, self.state = AwaitAnswers(self.photos), State.ANSWERS
        elif s is State.HOME:
            controls.clear_plan()
            self._step = settle_at(
                controls, self.home_W, self.yaw, now_s, EPS_POS_M, HOME_SETTLE_M_S, HOME_SETTLE_TIMEOUT_S
            )
            self.state = State.AT_HOME
        elif s is State.AT_HOME:
            if self._due_end_s is not None:
                log.info("%s: home %+.1f s against the approved route", self.label, now_s - self._due_end_s)
            self.state = State.DONE
