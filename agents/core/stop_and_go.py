"""Flying an assignment stop-and-go (a step; see steps.py): A* paths between the viewpoints, a
stop at each to photograph, then home. The paper's baseline, and the fallback of SCP flights.

    SETTING_OFF (the whole route told to the others; out of comm they cannot hear us)
      -> per POI: TO_VIEW (FlyPath) -> SETTLING (within eps_pos, slower than eps_vel; at most
         SETTLE_TIMEOUT_S) -> SHOOTING (CAPTURES_PER_POI shots, CAPTURE_SPACING_S apart)
         -> ANSWERS (every photo back: is the POI shown?)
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


class State(Enum):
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
        self._step: Step = SetOff(fc, give_way, self._route_legs(), give_way.cfg.radius_m, now_s)
        self.state = State.SETTING_OFF

    def _route_legs(self) -> list:
        """The route as legs to tell the others: each path at cruise speed, a short stop at each
        viewpoint (the photos; settling may take longer: the others allow for that)."""
        legs: list = []
        yaw = self.yaw
        for _poi_id, view, path in self.route:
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
        if s in (State.SETTING_OFF, State.ANSWERS):
            if s is State.ANSWERS and self.photos.shows(self.route[self._k][0]):
                self.captured.append(self.route[self._k][0])
            self._k += 1 if s is State.ANSWERS else 0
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
            self.state = State.DONE
