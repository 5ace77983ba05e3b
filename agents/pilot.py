"""Flies planned legs: streams their setpoints to the autopilot through the vehicle facade.

A streamer thread samples the active leg by sim time and sends it at `rate_hz` of wall time, and
after the leg's end keeps sending its final setpoint (a hover); under the lockstep there is no
thread: the driver's loop calls `send(now)` once per tick (a tick is the stream's period). So the setpoint stream never
pauses while the agent plans, waits for a photo or talks to the GCS: an autopilot left without
setpoints carries the last one forward and then falls back to hold, which is not what we want in
the middle of a manoeuvre. The only module of the agents that commands the vehicle in flight.
"""

from __future__ import annotations

import logging
import threading
import time
from typing import Protocol

import numpy as np

from agents.trajectory import Hold, Run
from agents.vehicle import FlightMode, Setpoint
from protocol.geometry import wrap_angle
from protocol.transport.lockstep import LockstepClock

log = logging.getLogger(__name__)

_MODE_CHECK_S = 0.5  # [wall s] how often the stream checks the autopilot is still in offboard
_STALL_S = 0.15  # [wall s] a gap between two setpoints this long is logged (the autopilot carries
#                  the last one forward meanwhile: in a hard manoeuvre the vehicle leaves its plan)


class Leg(Protocol):
    duration_s: float

    def sample(self, t: float) -> Setpoint: ...


class Pilot:
    def __init__(self, vehicle, clock, stop: threading.Event, rate_hz: float = 50.0) -> None:
        self.vehicle = vehicle
        self.clock = clock
        self.stop = stop
        self.period_s = 1.0 / rate_hz
        self._lock = threading.Lock()
        self._leg: Leg | None = None
        self._leg_t0_s = 0.0
        self.last: Setpoint | None = None
        self.send_errors = 0
        self.reengaged = 0  # [-] times offboard was re-entered after a fall-back to hold
        self.stalls = 0  # [-] gaps in the stream longer than _STALL_S
        self.max_gap_s = 0.0  # [wall s] the longest gap between two setpoints sent
        self._thread: threading.Thread | None = None
        self._last_sent: float | None = None  # [wall s] when the last setpoint went out
        self._next_mode_check = 0.0  # [sim s] under the lockstep
        self._lockstep = isinstance(clock, LockstepClock)  # no thread: the driver sends once per tick

    # ---- the stream -----------------------------------------------------------------------
    def start(self, p_W: np.ndarray, yaw_rad: float) -> None:
        """Begin streaming a hover at p_W (call once offboard is active)."""
        self.set_leg(Hold(p_W, yaw_rad, 0.0))
        if self._lockstep:
            return  # the driver sends, once per tick
        self._thread = threading.Thread(target=self._stream, name="setpoints", daemon=True)
        self._thread.start()

    def halt(self) -> None:
        """Stop streaming (before leaving offboard)."""
        thread, self._thread = self._thread, None
        was_streaming, self._leg = self._leg is not None, None
        if thread is not None:
            thread.join(timeout=2.0)
        if was_streaming and self._lockstep:
            self._mark(-1)  # the autopilot stops waiting for a tick's setpoint

    def set_leg(self, leg: Leg, t0_s: float | None = None) -> None:
        """Stream `leg` from sim time `t0_s` (its t = 0; default now), then hold its last setpoint."""
        with self._lock:
            self._leg, self._leg_t0_s = leg, self.clock.now_s() if t0_s is None else t0_s

    def send(self, now_s: float) -> None:
        """One setpoint of the active leg at sim time `now_s` (and, every `_MODE_CHECK_S` of sim
        time, the check that the autopilot is still in offboard). Under the lockstep, per tick."""
        if self._leg is None:
            return
        self._send_one(now_s)
        self._mark(int(round(now_s * 1000.0)))
        if now_s >= self._next_mode_check:
            self._next_mode_check = now_s + _MODE_CHECK_S
            self._keep_offboard()

    def _mark(self, tick_ms: int) -> None:
        try:
            self.vehicle.mark_tick(tick_ms)
        except Exception as exc:  # the autopilot then waits its timeout for the setpoint, no more
            self.send_errors += 1
            log.warning("tick mark not sent: %s", exc)

    def _stream(self) -> None:
        next_mode_check = time.monotonic() + _MODE_CHECK_S
        while self._thread is not None and not self.stop.is_set():
            if self._leg is None or not self._send_one(self.clock.now_s()):
                return
            if time.monotonic() >= next_mode_check:
                next_mode_check = time.monotonic() + _MODE_CHECK_S
                self._keep_offboard()
            self.stop.wait(self.period_s)

    def _send_one(self, now_s: float) -> bool:
        """Sample the leg at `now_s` and send it; False if there is no leg."""
        with self._lock:
            leg, t0 = self._leg, self._leg_t0_s
        if leg is None:
            return False
        sp = leg.sample(now_s - t0)
        try:
            if isinstance(leg, Hold):  # hovering: a plain position setpoint, no feed-forward
                self.vehicle.set_position(sp.p_W, sp.yaw_rad)
            else:
                # the heading and its rate: the autopilot feeds the rate forward (a turn
                # tracked without the lag of a pure heading loop)
                self.vehicle.set_pva(sp.p_W, sp.v_W, sp.a_W, sp.yaw_rad, sp.yaw_rate_rad_s)
            self.last = sp
            self._note_gap(sp)
        except Exception as exc:  # a transient MAVSDK failure must not end the stream
            self.send_errors += 1
            if self.send_errors == 1 or self.send_errors % 100 == 0:
                log.warning("setpoint not sent (%d so far): %s", self.send_errors, exc)
        return True

    def _note_gap(self, sp: Setpoint) -> None:
        now = time.monotonic()
        last, self._last_sent = self._last_sent, now
        if last is None or self._lockstep:  # (a tick is a tick, however long it took)
            return
        gap = now - last
        self.max_gap_s = max(self.max_gap_s, gap)
        if gap > _STALL_S:
            self.stalls += 1
            log.warning(
                "setpoint stream stalled %.0f ms of wall time (%.2f s of sim time) at %.1f m/s",
                1e3 * gap,
                gap * self.clock.speed,
                0.0 if sp.v_W is None else float(np.linalg.norm(sp.v_W)),
            )

    def _keep_offboard(self) -> None:
        """Re-enter offboard if the autopilot fell back to hold while we stream (its setpoint-loss
        failsafe, after a stall anywhere on the link): otherwise the vehicle would hover in place
        while the agent believes it flies its plan."""
        try:
            if not (self.vehicle.in_air and self.vehicle.flight_mode is FlightMode.HOLD):
                return
            self.reengaged += 1
            log.warning("autopilot left offboard (hold); re-entering it (%d so far)", self.reengaged)
            self.vehicle.offboard_start()
        except Exception as exc:  # next check tries again
            log.warning("could not re-enter offboard: %s", exc)

    def pause_leg(self, dt_s: float) -> None:
        """Hold the active leg's playback back by `dt_s` (call where its setpoint stands still, in
        a planned pause: the vehicle then stays there that much longer)."""
        with self._lock:
            self._leg_t0_s += dt_s


def legs_along(
    path_W: list[np.ndarray], yaw_start: float, yaw_end: float, v_max_m_s: float, a_max_m_s2: float
) -> list[Run]:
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
