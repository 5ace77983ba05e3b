"""Flying a coverage run (a ring, or the climb between two rings) at speed, rest to rest, giving way
to other drones (a step; see steps.py).

    FLYING: the run is our published plan. Every `check_period_s`, the stretch of the run ahead of
        the setpoint (`v_max * horizon_s + radius_m` long); someone we owe the way in it ->
        stop short (stop_ahead) -> SETTLING (at rest, at most 5 s) -> WAITING (GiveWay over that
        stretch; no going first: a run cannot be left for a better way)
            the way clear -------------------------------> FLYING the rest of the run from here
            still blocked after the patience, a path round them to the first run point past the
            last one near them -----------------------------> DETOUR (FlyPath, no detours of its
            own) -> FLYING the run from that point
            no such path ---------------------------------> FLYING the rest of the run from here
        the run's end -> DONE (the plan cleared).
"""

from __future__ import annotations

import logging
from enum import Enum

import numpy as np

from agents.core.actions import Pose
from agents.core.flight_context import FlightContext
from agents.core.fly_path import SETTLE_AFTER_STOP_S, FlyPath, path_around
from agents.core.give_way import GiveWay, Outcome
from agents.core.steps import Chained, HoldUntil, settle_at, stop_ahead
from agents.trajectory import Run, planned_path
from protocol.messages import TrafficEntry

log = logging.getLogger(__name__)


class State(Enum):
    FLYING = "flying"
    SETTLING = "settling"
    WAITING = "waiting"
    DETOUR = "detour"
    DONE = "done"


def next_index(pts: np.ndarray, here: np.ndarray) -> int:
    """Index of the first run point ahead of `here` (past the nearest one if that is behind)."""
    i = int(np.argmin(np.linalg.norm(pts - here, axis=1)))
    if i + 1 < len(pts) and float(np.dot(pts[i + 1] - pts[i], here - pts[i])) > 0.0:
        i += 1
    return i


def stretch_ahead(pts: np.ndarray, here: np.ndarray, length_m: float) -> list[np.ndarray]:
    """The polyline from `here` along the run's points ahead of it, until at least `length_m` long
    (or the run's end)."""
    out, left = [np.asarray(here, float)], length_m
    for p in pts[next_index(pts, here) :]:
        left -= float(np.linalg.norm(p - out[-1]))
        out.append(p)
        if left <= 0.0:
            break
    return out


class FlyRun(Chained):
    resting = (State.WAITING, State.FLYING)
    final = State.DONE

    def __init__(
        self,
        fc: FlightContext,
        give_way: GiveWay,
        points_W: np.ndarray,
        yaws_rad: np.ndarray,
        v_max_m_s: float,
        cruise_m_s: float,
        accel_m_s2: float,
        now_s: float,
        check_period_s: float = 0.25,
    ) -> None:
        """`v_max_m_s` along the run; `cruise_m_s` on a path round a drone in the way."""
        self.fc, self.give_way = fc, give_way
        self.v_max_m_s, self.cruise_m_s, self.accel_m_s2 = v_max_m_s, cruise_m_s, accel_m_s2
        self.check_period_s = check_period_s
        self.lookahead_m = v_max_m_s * give_way.cfg.horizon_s + give_way.cfg.radius_m
        self.pts = np.asarray(points_W, float)  # what is left of the run
        self.yaws = np.asarray(yaws_rad, float)
        self.state = State.FLYING
        self._next_check_s = 0.0
        self._settle: HoldUntil | None = None
        self._stretch: list[np.ndarray] = []  # the stretch ahead waited on
        self._detour: FlyPath | None = None
        self._start_run(now_s)

    def _step(self, now_s: float, pose: Pose) -> None:
        s = self.state
        if s is State.FLYING:
            self._flying(now_s, pose)
        elif s is State.SETTLING:
            assert self._settle is not None
            if self._settle.tick(now_s, pose):
                self._wait(now_s)
        elif s is State.WAITING:
            if self.give_way.tick(now_s) is not Outcome.WAITING:
                self._after_wait(now_s)
        elif s is State.DETOUR:
            assert self._detour is not None
            if self._detour.tick(now_s, pose):
                self._start_run(now_s)

    def _start_run(self, now_s: float) -> None:
        controls = self.fc.controls
        if len(self.pts) < 2:
            controls.clear_plan()
            self.state = State.DONE
            return
        run = Run(self.pts, self.yaws, self.v_max_m_s, self.accel_m_s2)
        controls.publish(planned_path([run], now_s))
        controls.fly(run, now_s)
        self._next_check_s = now_s + self.check_period_s
        self.state = State.FLYING

    def _flying(self, now_s: float, pose: Pose) -> None:
        controls = self.fc.controls
        if controls.leg_done(now_s):
            controls.clear_plan()
            self.state = State.DONE
            return
        if now_s < self._next_check_s:
            return
        self._next_check_s = now_s + self.check_period_s
        sp = controls.setpoint(now_s)
        here = pose.p_W if sp is None or sp.p_W is None else sp.p_W
        entries = self.fc.in_way_along(stretch_ahead(self.pts, here, self.lookahead_m), now_s, self.give_way.cfg)
        if entries:
            log.info("stopping for %s", _names(entries))
            stop, yaw = stop_ahead(controls, now_s, pose)
            self._settle = settle_at(controls, stop, yaw, now_s, 0.5, 0.2, SETTLE_AFTER_STOP_S)
            self.state = State.SETTLING

    def _wait(self, now_s: float) -> None:
        assert self._settle is not None
        here, yaw = self._settle.p_W, self._settle.yaw_rad
        self._stretch = stretch_ahead(self.pts, here, self.lookahead_m)
        self.state = State.WAITING
        if self.give_way.begin(now_s, here, yaw, self._blocking) is not Outcome.WAITING:
            self._after_wait(now_s)

    def _blocking(self, now_s: float) -> list[TrafficEntry]:
        return self.fc.in_way_along(self._stretch, now_s, self.give_way.cfg)

    def _after_wait(self, now_s: float) -> None:
        assert self._settle is not None
        here, yaw_here = self._settle.p_W, self._settle.yaw_rad
        pts, yaws = self.pts, self.yaws
        k = next_index(pts, here)
        entries = list(self.give_way.entries) if self.give_way.outcome is not Outcome.CLEAR else []
        if entries:
            # Rejoin the run at its first point past the last one near a blocker.
            reach_m = 2.0 * self.give_way.cfg.radius_m
            blockers_W = [np.asarray(e.p_W, float) for e in entries]
            near = [i for i in range(k, len(pts)) if any(np.linalg.norm(pts[i] - b) <= reach_m for b in blockers_W)]
            rejoin = near[-1] + 1 if near else k
            around = (
                path_around(self.fc.planner, here, pts[rejoin], entries, self.give_way.cfg.radius_m)
                if rejoin < len(pts)
                else None
            )
            if around is not None:
                self.fc.detours += 1
                log.info("flying round %s", _names(entries))
                self._detour = FlyPath(
                    self.fc,
                    self.give_way,
                    around,
                    yaw_here,
                    float(yaws[rejoin]),
                    self.cruise_m_s,
                    self.accel_m_s2,
                    now_s,
                    detour=False,
                )
                self.pts, self.yaws = pts[rejoin:], yaws[rejoin:]
                self.state = State.DETOUR
                return
            log.warning("%s still in the way after %.0f s; going on", entries[0].drone_id, self.give_way.patience_s)
        self.pts, self.yaws = np.vstack([here, pts[k:]]), np.concatenate([[yaw_here], yaws[k:]])
        self._start_run(now_s)


def _names(entries: list[TrafficEntry]) -> str:
    return ", ".join(e.drone_id for e in entries)
