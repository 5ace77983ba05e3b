"""The small flight steps every core strings together, and the `Step` protocol they share.

A step is a little state machine fed `tick(now_s, pose)` by its core, every driver loop; it
commands the vehicle through the core's `Controls` and returns True once it is over. Steps never
block and never raise to end: a core that must drop one (a land order) simply stops ticking it.
"""

from __future__ import annotations

import dataclasses
import logging
from collections.abc import Callable
from enum import Enum
from typing import ClassVar, Protocol

import numpy as np

from agents.core.actions import Controls, Pose
from agents.core.flight_context import FlightContext
from agents.core.give_way import GiveWay, Outcome
from agents.trajectory import planned_path
from protocol.messages import TrafficEntry

log = logging.getLogger(__name__)

BRAKE_M_S2 = 4.0  # [m/s^2] deceleration assumed when stopping short for another drone
DEPARTURE_LATE_S = 4.0  # [s] others may fall this much further behind their plans while we are out of comm


class Step(Protocol):
    def tick(self, now_s: float, pose: Pose) -> bool: ...


class Chained:
    """A step as an explicit machine (`state`, one of an Enum) whose states may lead straight into
    the next within one tick (a clear way: set off at once): `_step` runs again, at most 8 times,
    until the state stays, or becomes one that waits for time to pass (`resting`) or `final`."""

    state: Enum
    resting: ClassVar[tuple[Enum, ...]] = ()
    final: ClassVar[Enum]

    @property
    def done(self) -> bool:
        return self.state is self.final

    def tick(self, now_s: float, pose: Pose) -> bool:
        for _ in range(8):
            before = self.state
            self._step(now_s, pose)
            if self.state is before or self.state in self.resting or self.state is self.final:
                break
        return self.done

    def _step(self, now_s: float, pose: Pose) -> None:
        raise NotImplementedError


class HoldUntil:
    """Hover at a point until `done(pose)` or `timeout_s` of sim time."""

    def __init__(
        self,
        controls: Controls,
        p_W: np.ndarray,
        yaw_rad: float,
        now_s: float,
        timeout_s: float,
        done: Callable[[Pose], bool] | None = None,
    ) -> None:
        controls.hover(p_W, yaw_rad, now_s)
        self.p_W, self.yaw_rad = np.asarray(p_W, float), float(yaw_rad)
        self._end_s, self._done = now_s + timeout_s, done
        self.met = False  # whether `done` held when it ended (not the timeout)

    def tick(self, now_s: float, pose: Pose) -> bool:
        if self._done is not None and self._done(pose):
            self.met = True
            return True
        return now_s >= self._end_s


def settle_at(
    controls: Controls, p_W: np.ndarray, yaw_rad: float, now_s: float, pos_m: float, speed_m_s: float, timeout_s: float
) -> HoldUntil:
    """Hover at p_W until within `pos_m` of it and slower than `speed_m_s` (or the timeout)."""
    return HoldUntil(controls, p_W, yaw_rad, now_s, timeout_s, lambda pose: pose.settled_at(p_W, pos_m, speed_m_s))


def stop_ahead(controls: Controls, now_s: float, pose: Pose) -> tuple[np.ndarray, float]:
    """Brake to a stop just ahead of where the setpoint is (v^2 / 2a at BRAKE_M_S2) rather than
    jump back; hovers there and returns that point and the heading."""
    sp = controls.setpoint(now_s)
    if sp is None:
        controls.hover(pose.p_W, pose.yaw_rad, now_s)
        return np.asarray(pose.p_W, float), float(pose.yaw_rad)
    assert sp.p_W is not None and sp.yaw_rad is not None
    v = np.zeros(3) if sp.v_W is None else np.asarray(sp.v_W, float)
    stop = np.asarray(sp.p_W, float) + v * float(np.linalg.norm(v)) / (2.0 * BRAKE_M_S2)
    controls.hover(stop, sp.yaw_rad, now_s)
    return stop, float(sp.yaw_rad)


class SetOff:
    """Before a flight that leaves comm (out there we hear no traffic): hover where it starts while
    its stretches out of comm would come within `radius_m` of another drone's planned flight at the
    same moment, the others allowed to run up to DEPARTURE_LATE_S later on their plans than now
    known; at most the patience. Then tell the others the flight, timed from the moment we set off."""

    def __init__(
        self, fc: FlightContext, give_way: GiveWay, legs: list, radius_m: float, now_s: float, approved: bool = False
    ) -> None:
        self.fc = fc
        self.give_way = give_way
        self.plan = planned_path(legs, now_s)
        if not approved:
            fc.leave_contract("flying unapproved")
        self.left: list[TrafficEntry] = []  # the drones still in the way when it set off
        pts = np.asarray(self.plan.points_W, float)
        self._waiting = self._waited = False
        if len(pts) == 0 or approved:  # approved: the GCS checked it against every approved flight
            self._set_off(now_s)
            return
        outside = fc.comm.out_of_comm(pts)
        if not outside.any():
            self._set_off(now_s)
            return
        own = np.where(outside[:, None], pts, np.nan)
        sp = fc.controls.setpoint(now_s)
        yaw = 0.0 if sp is None or sp.yaw_rad is None else sp.yaw_rad
        dt = self.plan.dt_s
        outcome = give_way.begin(
            now_s,
            pts[0],
            yaw,
            lambda t: fc.conflicts_on_plan(own, dt, radius_m, t, give_way.cfg, DEPARTURE_LATE_S, stale=True),
        )
        self._waited = True
        self._waiting = outcome is Outcome.WAITING
        if not self._waiting:
            self._set_off(now_s)

    def tick(self, now_s: float, pose: Pose) -> bool:
        if self._waiting and self.give_way.tick(now_s) is not Outcome.WAITING:
            self._waiting = False
            self._set_off(now_s)
        return not self._waiting

    def _set_off(self, now_s: float) -> None:
        if self._waited and self.give_way.outcome is not Outcome.CLEAR:
            self.left = list(self.give_way.entries)
        self.fc.controls.publish(dataclasses.replace(self.plan, t0_s=now_s))
