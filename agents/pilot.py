"""Flies planned legs: streams their setpoints to the autopilot through the vehicle facade.

Setpoints are indexed by sim time and sent at `rate_hz` of wall time (the autopilot carries each
one forward with its velocity and acceleration until the next, so the stream rate need not scale
with the speed factor). The only module of the agents that commands the vehicle in flight.
"""
from __future__ import annotations

import logging
import threading
import time
from typing import Callable, Protocol

import numpy as np

from agents.trajectory import Hold, Run, Setpoint
from protocol.clock import SimClock
from protocol.geometry import wrap_angle

log = logging.getLogger(__name__)


class Leg(Protocol):
    duration_s: float

    def sample(self, t: float) -> Setpoint: ...


class Stopped(Exception):
    """The process was asked to stop while flying."""


class Pilot:
    def __init__(self, vehicle, clock: SimClock, stop: threading.Event, rate_hz: float = 20.0) -> None:
        self.vehicle = vehicle
        self.clock = clock
        self.stop = stop
        self.period_s = 1.0 / rate_hz
        self.last: Setpoint | None = None

    def send(self, sp: Setpoint) -> None:
        self.vehicle.set_pva(sp.p_W, sp.v_W, sp.a_W, sp.yaw_rad)
        self.last = sp

    def hover(self, p_W: np.ndarray, yaw_rad: float) -> None:
        """One setpoint holding a point (call it every period to keep the stream alive)."""
        self.send(Hold(p_W, yaw_rad, 0.0).sample(0.0))

    def fly(self, leg: Leg, on_tick: Callable[[], None] | None = None) -> None:
        """Stream one leg from its start to its end (raises Stopped on a stop request)."""
        t0 = self.clock.now_s()
        while True:
            if self.stop.is_set():
                raise Stopped()
            t = self.clock.now_s() - t0
            self.send(leg.sample(t))
            if on_tick is not None:
                on_tick()
            if t >= leg.duration_s:
                return
            time.sleep(self.period_s)

    def hold_until(self, p_W: np.ndarray, yaw_rad: float, done: Callable[[], bool], timeout_s: float,
                   on_tick: Callable[[], None] | None = None) -> bool:
        """Hover at a point until `done()` or `timeout_s` of sim time; returns whether done."""
        hold = Hold(p_W, yaw_rad, timeout_s)
        t_end = self.clock.now_s() + timeout_s
        while self.clock.now_s() < t_end:
            if self.stop.is_set():
                raise Stopped()
            self.send(hold.sample(0.0))
            if on_tick is not None:
                on_tick()
            if done():
                return True
            time.sleep(self.period_s)
        return False

    def settled_at(self, p_W: np.ndarray, pos_tol_m: float, speed_tol_m_s: float) -> bool:
        p = np.asarray(self.vehicle.position_W)
        v = np.asarray(self.vehicle.velocity_W)
        return float(np.linalg.norm(p - p_W)) <= pos_tol_m and float(np.linalg.norm(v)) <= speed_tol_m_s


def legs_along(path_W: list[np.ndarray], yaw_start: float, yaw_end: float, v_max_m_s: float,
               a_max_m_s2: float) -> list[Run]:
    """Stop-and-go legs along a waypoint path, turning from yaw_start to yaw_end over the way."""
    if len(path_W) < 2:
        return []
    lengths = [float(np.linalg.norm(b - a)) for a, b in zip(path_W[:-1], path_W[1:])]
    total = sum(lengths) or 1.0
    turn = wrap_angle(yaw_end - yaw_start)
    legs, done = [], 0.0
    for a, b, length in zip(path_W[:-1], path_W[1:], lengths):
        y0 = yaw_start + turn * (done / total)
        done += length
        y1 = yaw_start + turn * (done / total)
        legs.append(Run(np.array([a, b]), np.array([y0, y1]), v_max_m_s, a_max_m_s2))
    return legs
