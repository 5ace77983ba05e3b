"""Flying a waypoint path stop-and-go while giving way to other drones (a step; see steps.py).

Leg by leg:

    BEFORE_LEG -> WAITING (GiveWay: hover while a drone we owe the way is near the leg)
        clear -----------------------------------------------> FLYING (watching the leg)
        still blocked, may detour: a path round them --------> BEFORE_LEG of that path
            none (we stand too near them): STEPPING_ASIDE (up or down), then round them from there
            none either, and we had gone first: WAITING_AGAIN (no going first), then FLYING
        still blocked, no detour -----------------------------> FLYING (not watching: going on)
    FLYING: every `check_period_s`, the way from the setpoint to the leg's end; someone in it ->
        stop short (stop_ahead), SETTLING (at rest, at most 5 s), then the rest of the leg as a new
        leg from there -> BEFORE_LEG. The leg's end -> the next leg's BEFORE_LEG; after the last, done.

With `publish`, the path is told to the others as our plan when it starts (a detour's path
likewise), and cleared when it ends; else the caller has told them a longer one.
"""

from __future__ import annotations

import logging
from enum import Enum

import numpy as np

from agents.core.actions import Pose, position_yaw
from agents.core.flight_context import FlightContext
from agents.core.give_way import GiveWay, Outcome
from agents.core.steps import Chained, HoldUntil, settle_at, stop_ahead
from agents.pilot import legs_along
from agents.planners.astar import PathPlanner
from agents.trajectory import Run, planned_path
from protocol.geometry import OrientedBox, segment_blocked
from protocol.messages import TrafficEntry

log = logging.getLogger(__name__)

ASIDE_M_S = 1.5  # [m/s] climbing or descending away from a drone too near to plan round
ASIDE_MIN_ALT_M = 2.0  # [m] never lower than this when stepping aside
SETTLE_AFTER_STOP_S = 5.0  # [s] at most, at rest after stopping short, before the way is judged again


class State(Enum):
    BEFORE_LEG = "before_leg"
    WAITING = "waiting"
    STEPPING_ASIDE = "stepping_aside"
    WAITING_AGAIN = "waiting_again"
    FLYING = "flying"
    SETTLING = "settling"
    DONE = "done"


class FlyPath(Chained):
    resting = (State.WAITING, State.FLYING)
    final = State.DONE

    def __init__(
        self,
        fc: FlightContext,
        give_way: GiveWay,
        path_W: list[np.ndarray],
        yaw_start: float,
        yaw_end: float,
        cruise_m_s: float,
        accel_m_s2: float,
        now_s: float,
        detour: bool = True,
        publish: bool = True,
        check_period_s: float = 0.25,
    ) -> None:
        self.fc, self.give_way = fc, give_way
        self.cruise_m_s, self.accel_m_s2 = cruise_m_s, accel_m_s2
        self.yaw_end = yaw_end
        self.detour, self.publish = detour, publish
        self.check_period_s = check_period_s
        self.state = State.BEFORE_LEG
        self._i = 0
        self._blocked: list[TrafficEntry] = []
        self._aside_W: np.ndarray | None = None
        self._watch = True
        self._next_check_s = 0.0
        self._settle: HoldUntil | None = None
        self._start(path_W, yaw_start, now_s)

    def _start(self, path_W: list[np.ndarray], yaw_start: float, now_s: float) -> None:
        self.path = [np.asarray(p, float) for p in path_W]
        self.legs = legs_along(self.path, yaw_start, self.yaw_end, self.cruise_m_s, self.accel_m_s2)
        self._i = 0
        if self.publish:
            self.fc.controls.publish(planned_path(self.legs, now_s))

    def _step(self, now_s: float, pose: Pose) -> None:
        s = self.state
        if s is State.BEFORE_LEG:
            self._before_leg(now_s)
        elif s is State.WAITING:
            if self.give_way.tick(now_s) is not Outcome.WAITING:
                self._after_wait(now_s)
        elif s is State.STEPPING_ASIDE:
            if self.fc.controls.leg_done(now_s):
                assert self._aside_W is not None
                self._decide(now_s, self._path_around(self._aside_W, self.path[-1], self._blocked), self._aside_W)
        elif s is State.WAITING_AGAIN:
            if self.give_way.tick(now_s) is not Outcome.WAITING:
                self._blocked = self._still_blocked()
                self._fly_leg(now_s)
        elif s is State.FLYING:
            self._flying(now_s, pose)
        elif s is State.SETTLING:
            assert self._settle is not None
            if self._settle.tick(now_s, pose):
                leg = self.legs[self._i]
                here, yaw_here = self._settle.p_W, self._settle.yaw_rad
                self.legs[self._i] = Run(
                    np.array([here, leg.end_W]),
                    np.array([yaw_here, position_yaw(leg, leg.duration_s)[1]]),
                    self.cruise_m_s,
                    self.accel_m_s2,
                )
                self.state = State.BEFORE_LEG

    # ---- before a leg ------------------------------------------------------------------------
    def _before_leg(self, now_s: float) -> None:
        if self._i >= len(self.legs):
            if self.publish:
                self.fc.controls.clear_plan()
            self.state = State.DONE
            return
        leg = self.legs[self._i]
        a, yaw_a = position_yaw(leg, 0.0)
        b, cfg = leg.end_W, self.give_way.cfg
        self.give_way.begin(now_s, a, yaw_a, lambda t: self.fc.in_way(a, b, t, cfg), may_go_first=self.detour)
        self.state = State.WAITING
        if self.give_way.outcome is not Outcome.WAITING:
            self._after_wait(now_s)

    def _still_blocked(self) -> list[TrafficEntry]:
        return list(self.give_way.entries) if self.give_way.outcome is not Outcome.CLEAR else []

    def _after_wait(self, now_s: float) -> None:
        self._blocked = self._still_blocked()
        if not (self._blocked and self.detour):
            self._fly_leg(now_s)
            return
        start, yaw = position_yaw(self.legs[self._i], 0.0)
        around = self._path_around(start, self.path[-1], self._blocked)
        if around is None:
            # Too near them to plan round (we stand in the room kept round them): out of it first,
            # straight up or down, then round them from there.
            aside = self._aside_point(start, self._blocked)
            if aside is not None:
                log.info("stepping aside from %s: %+.0f m", _names(self._blocked), aside[2] - start[2])
                self._aside_W = aside
                run = Run(np.array([start, aside]), np.array([yaw, yaw]), ASIDE_M_S, self.accel_m_s2)
                self.fc.controls.fly(run, now_s)
                self.state = State.STEPPING_ASIDE
                return
        self._decide(now_s, around, None)

    def _decide(self, now_s: float, around: list[np.ndarray] | None, aside: np.ndarray | None) -> None:
        start, yaw = position_yaw(self.legs[self._i], 0.0)
        if around is not None:
            self.fc.detours += 1
            self.fc.leave_contract(f"flying round {_names(self._blocked)}")
            log.info("flying round %s", _names(self._blocked))
            # (off a longer published plan, the others predict us from our velocity)
            self.detour = False
            self._start(around, yaw, now_s)
            self.state = State.BEFORE_LEG
            return
        if aside is None and self.give_way.went_first:
            # We stopped waiting to go first, but there is no way round: wait after all.
            b, cfg = self.legs[self._i].end_W, self.give_way.cfg
            self.give_way.begin(now_s, start, yaw, lambda t: self.fc.in_way(start, b, t, cfg))
            self.state = State.WAITING_AGAIN
            if self.give_way.outcome is not Outcome.WAITING:
                self._blocked = self._still_blocked()
                self._fly_leg(now_s)
            return
        self._fly_leg(now_s)

    # ---- on a leg ----------------------------------------------------------------------------
    def _fly_leg(self, now_s: float) -> None:
        if self._blocked:
            log.warning(
                "%s still in the way after %.0f s; going on", self._blocked[0].drone_id, self.give_way.patience_s
            )
        self._watch = not self._blocked
        self.fc.controls.fly(self.legs[self._i], now_s)
        self._next_check_s = now_s + self.check_period_s
        self.state = State.FLYING

    def _flying(self, now_s: float, pose: Pose) -> None:
        controls = self.fc.controls
        if controls.leg_done(now_s):
            self._i += 1
            self.state = State.BEFORE_LEG
            return
        if not self._watch or now_s < self._next_check_s:
            return
        self._next_check_s = now_s + self.check_period_s
        sp = controls.setpoint(now_s)
        here = pose.p_W if sp is None or sp.p_W is None else sp.p_W
        entries = self.fc.in_way(here, self.legs[self._i].end_W, now_s, self.give_way.cfg)
        if entries:
            log.info("stopping for %s", _names(entries))
            self.fc.leave_contract(f"stopping for {_names(entries)}")
            stop, yaw = stop_ahead(controls, now_s, pose)
            self._settle = settle_at(controls, stop, yaw, now_s, 0.5, 0.2, SETTLE_AFTER_STOP_S)
            self.state = State.SETTLING

    # ---- round them --------------------------------------------------------------------------
    def _aside_point(self, at: np.ndarray, entries: list[TrafficEntry]) -> np.ndarray | None:
        """Twice the keep-away radius up (below a drone: down), where that move is clear of the
        structure and ends clear of the drones in the way; None if neither is."""
        r = self.give_way.cfg.radius_m
        planner = self.fc.planner
        others = [np.asarray(e.p_W, float) for e in entries]
        above_all = all(o[2] <= at[2] + 0.5 for o in others)
        for dz in (2 * r, -2 * r) if above_all else (-2 * r, 2 * r):
            to = np.asarray(at, float) + np.array([0.0, 0.0, dz])
            if to[2] < ASIDE_MIN_ALT_M or any(np.linalg.norm(to - o) < 2 * r for o in others):
                continue
            if segment_blocked(at, to, planner.boxes, planner.margin_m):
                continue
            return to
        return None

    def _path_around(self, a: np.ndarray, b: np.ndarray, entries: list[TrafficEntry]) -> list[np.ndarray] | None:
        return path_around(self.fc.planner, a, b, entries, self.give_way.cfg.radius_m)


def path_around(
    planner: PathPlanner, a: np.ndarray, b: np.ndarray, entries: list[TrafficEntry], radius_m: float
) -> list[np.ndarray] | None:
    """A path a -> b keeping off the structure and off a box round each drone in `entries`; None if
    there is none, or they sit on our start or goal (only waiting helps then)."""
    size = 2.0 * radius_m
    extra = [OrientedBox.from_size(e.p_W, (size, size, size), 0.0, e.drone_id) for e in entries]
    if any(box.contains(np.asarray(a)) or box.contains(np.asarray(b)) for box in extra):
        return None
    around = PathPlanner(
        planner.boxes + extra,
        planner.grid_lo,
        planner.grid_hi,
        margin_m=planner.margin_m,
        resolution_m=planner.grid.resolution_m,
    )
    return around.plan(a, b)


def _names(entries: list[TrafficEntry]) -> str:
    return ", ".join(e.drone_id for e in entries)
