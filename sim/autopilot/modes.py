"""Flight-mode state machine (PX4 semantics, subset). Pure: no clock, no I/O.

States and what they command (``tick`` returns a `Demand` for the controller each step):

- disarmed: motors off (`DemandKind.OFF`).
- armed, landed, in HOLD / POSCTL / LAND: motors at idle (`IDLE`), the vehicle stays put.
- AUTO_TAKEOFF: climb straight up at MPC_TKO_SPEED to MIS_TAKEOFF_ALT above the take-off point,
  then AUTO_LOITER there.
- AUTO_LOITER (hold) / POSCTL: hold the stopping point reached when the mode began.
- OFFBOARD: track the latest external setpoint, propagated with its own velocity and
  acceleration for up to `stale_carry_s` (0.4 s), then brought to rest along its velocity at
  `stale_brake_m_s2` (8 m/s^2) if no newer one came (the setpoint stream: offboard_input.py). Entry is
  denied unless a setpoint arrived within `offboard_start_age_s` (0.5 s); after COM_OF_LOSS_T
  (1 s) without setpoints the vehicle falls back to AUTO_LOITER.
- AUTO_LAND: hold x/y, descend (MPC_Z_V_AUTO_DN above MPC_LAND_ALT1, MPC_LAND_SPEED below),
  detect touchdown, disarm COM_DISARM_LAND seconds later.
- AUTO_RTL: climb to RTL_RETURN_ALT, fly to home at the position-feedback speed, then land.

Touchdown detection: the vehicle rests on the floor (the physics' rest state) for
`land_detect_s`. After having flown, any mode auto-disarms COM_DISARM_LAND seconds after touchdown.
Times are sim seconds. `x` is the 13-element physics state (see dynamics.py), as a sequence.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import Enum

from protocol.errors import ConfigError
from protocol.geometry import yaw_of_quat
from sim.autopilot.controller import NAN, TrajectorySetpoint
from sim.autopilot.dynamics import GROUND_Z_M, at_rest_on_ground
from sim.autopilot.offboard_input import OffboardInput
from sim.autopilot.params import ParamStore


class NavMode(Enum):
    """Flight modes, valued by PX4 (main mode, sub mode)."""

    POSCTL = (3, 0)
    OFFBOARD = (6, 0)
    AUTO_TAKEOFF = (4, 2)
    AUTO_LOITER = (4, 3)
    AUTO_RTL = (4, 5)
    AUTO_LAND = (4, 6)

    @property
    def custom_mode(self) -> int:
        """HEARTBEAT custom_mode: (main << 16) | (sub << 24)."""
        main, sub = self.value
        return (main << 16) | (sub << 24)

    @classmethod
    def from_main_sub(cls, main: int, sub: int) -> NavMode | None:
        for mode in cls:
            if mode.value == (main, sub):
                return mode
        # PX4 accepts AUTO without sub mode as loiter only via explicit sub; nothing else maps.
        return None


class CommandResult(Enum):
    """Outcome of a command, mapped onto MAV_RESULT by the link."""

    ACCEPTED = 0
    TEMPORARILY_REJECTED = 1
    DENIED = 2
    UNSUPPORTED = 3
    FAILED = 4


class LandedState(Enum):
    """MAV_LANDED_STATE values reported in EXTENDED_SYS_STATE."""

    ON_GROUND = 1
    IN_AIR = 2
    TAKEOFF = 3
    LANDING = 4


class DemandKind(Enum):
    OFF = 0  # motors stopped
    IDLE = 1  # motors at idle on the ground
    TRACK = 2  # fly the setpoint


@dataclass(frozen=True, slots=True)
class Demand:
    kind: DemandKind
    setpoint: TrajectorySetpoint | None = None


@dataclass(frozen=True, slots=True)
class ModeTimings:
    """Fixed thresholds of the state machine (not exposed as MAVLink parameters)."""

    offboard_start_age_s: float = 0.5  # [s] newest setpoint must be at most this old to enter
    land_detect_s: float = 0.25  # [s] at rest on the floor this long = landed
    hold_brake_m_s2: float = 4.0  # [m/s^2] deceleration assumed for the hold stopping point
    takeoff_done_m: float = 0.1  # [m] take-off complete within this of the target height
    takeoff_acc_m_s2: float = 1.5  # [m/s^2] acceleration and braking of the take-off climb
    rtl_arrive_m: float = 1.0  # [m] horizontal distance at which RTL starts descending
    propagation_horizon_s: float = 1.0  # [s] longest a setpoint is carried forward
    stale_carry_s: float = 0.4  # [s] a setpoint is propagated this long (a sparse or late stream)...
    stale_brake_m_s2: float = 8.0  # [m/s^2] ...then brought to rest along its velocity at this
    jerk_window_s: float = 0.5  # [s] estimate jerk only from samples at most this far apart
    jerk_max_m_s3: float = 30.0  # [m/s^3] clip of the estimated jerk

    def __post_init__(self) -> None:
        for name in (
            "offboard_start_age_s",
            "land_detect_s",
            "hold_brake_m_s2",
            "takeoff_done_m",
            "takeoff_acc_m_s2",
            "rtl_arrive_m",
            "propagation_horizon_s",
            "stale_carry_s",
            "stale_brake_m_s2",
            "jerk_window_s",
            "jerk_max_m_s3",
        ):
            value = getattr(self, name)
            if not (value > 0.0 and math.isfinite(value)):
                raise ConfigError(f"modes.{name}: must be > 0, got {value}")


class FlightModeMachine:
    """Arming, modes, take-off, landing, offboard rules. Commands return (result, reason)."""

    def __init__(self, params: ParamStore, home_W, t0_s: float, x0, timings: ModeTimings = ModeTimings()) -> None:
        self.params = params
        self.timings = timings
        self.home_W = (float(home_W[0]), float(home_W[1]), float(home_W[2]))
        self.armed = False
        self.mode = NavMode.AUTO_LOITER
        self.landed = at_rest_on_ground(x0)
        self._rest_since = t0_s if self.landed else None
        self._landed_since = t0_s if self.landed else None
        self._has_flown = False
        self.events: list[tuple[float, str, bool]] = []  # (t_s, transition, failsafe?), drained by the caller
        self._hold = (float(x0[0]), float(x0[1]), max(float(x0[2]), GROUND_Z_M))
        self._hold_yaw = yaw_of_quat(x0[6:10])
        # (t_start, x, y, z_start, z_target, yaw)
        self._takeoff: tuple[float, float, float, float, float, float] | None = None
        self._land_xy = (float(x0[0]), float(x0[1]))
        self._land_yaw = self._hold_yaw
        self._rtl_phase = 0  # 0 climb, 1 return, 2 descend
        self._offboard = OffboardInput(timings)

    # ---- queries -------------------------------------------------------------------------
    @property
    def landed_state(self) -> LandedState:
        if self.landed:
            return LandedState.ON_GROUND
        if self.mode is NavMode.AUTO_TAKEOFF:
            return LandedState.TAKEOFF
        if self.mode is NavMode.AUTO_LAND or (self.mode is NavMode.AUTO_RTL and self._rtl_phase == 2):
            return LandedState.LANDING
        return LandedState.IN_AIR

    def setpoint_age_s(self, t_s: float) -> float:
        return self._offboard.age_s(t_s)

    # ---- commands ------------------------------------------------------------------------
    def arm(self, t_s: float, x) -> tuple[CommandResult, str]:
        if self.armed:
            return CommandResult.ACCEPTED, "already armed"
        if not self.landed:
            return CommandResult.DENIED, "not landed"
        self.armed = True
        self._has_flown = False
        self._landed_since = t_s
        self._event(t_s, "armed")
        return CommandResult.ACCEPTED, ""

    def disarm(self, t_s: float, x, force: bool = False) -> tuple[CommandResult, str]:
        if not self.armed:
            return CommandResult.ACCEPTED, "already disarmed"
        if not self.landed and not force:
            return CommandResult.DENIED, "in air (use force)"
        self._do_disarm(t_s, "disarmed" + (" (forced)" if force else ""))
        return CommandResult.ACCEPTED, ""

    def takeoff(self, t_s: float, x, alt_rel_m: float | None = None) -> tuple[CommandResult, str]:
        if not self.armed:
            return CommandResult.DENIED, "disarmed"
        if not self.landed:
            return CommandResult.DENIED, "already in air"
        alt = self.params.get("MIS_TAKEOFF_ALT") if alt_rel_m is None else float(alt_rel_m)
        if not (alt > 0.0 and math.isfinite(alt)):
            return CommandResult.DENIED, f"bad take-off altitude {alt}"
        z0 = max(float(x[2]), GROUND_Z_M)
        self._takeoff = (t_s, float(x[0]), float(x[1]), z0, z0 + alt, yaw_of_quat(x[6:10]))
        self._set_mode(t_s, NavMode.AUTO_TAKEOFF)
        return CommandResult.ACCEPTED, ""

    def land(self, t_s: float, x) -> tuple[CommandResult, str]:
        self._land_xy = (float(x[0]), float(x[1]))
        self._land_yaw = yaw_of_quat(x[6:10])
        self._set_mode(t_s, NavMode.AUTO_LAND)
        return CommandResult.ACCEPTED, ""

    def set_mode(self, t_s: float, x, main: int, sub: int) -> tuple[CommandResult, str]:
        mode = NavMode.from_main_sub(int(main), int(sub))
        if mode is None:
            return CommandResult.DENIED, f"unknown mode main={main} sub={sub}"
        if mode is NavMode.OFFBOARD:
            age = self.setpoint_age_s(t_s)
            if age > self.timings.offboard_start_age_s:
                if not self._offboard.received:
                    return CommandResult.DENIED, "no offboard setpoint"
                return CommandResult.DENIED, f"newest offboard setpoint is {age:.2f} s old"
            if self.mode is not NavMode.OFFBOARD:
                self._set_mode(t_s, NavMode.OFFBOARD)
            return CommandResult.ACCEPTED, ""
        if mode is NavMode.AUTO_TAKEOFF:
            return self.takeoff(t_s, x)
        if mode is NavMode.AUTO_LAND:
            return self.land(t_s, x)
        if mode is NavMode.AUTO_RTL:
            if self.landed:
                return CommandResult.DENIED, "landed"
            self._rtl_phase = 0
            self._begin_hold(x)
            self._set_mode(t_s, NavMode.AUTO_RTL)
            return CommandResult.ACCEPTED, ""
        # AUTO_LOITER or POSCTL: hold here.
        if mode is not self.mode:
            self._begin_hold(x)
            self._set_mode(t_s, mode)
        return CommandResult.ACCEPTED, ""

    def offboard_setpoint(self, t_s: float, sp: TrajectorySetpoint, x) -> None:
        """Record an external setpoint that arrived at `t_s` (in any mode, as PX4 does)."""
        self._offboard.receive(t_s, sp, x)

    # ---- the step ------------------------------------------------------------------------
    def tick(self, t_s: float, x) -> Demand:
        """Advance detectors and timeouts to `t_s` for state `x`; return what to fly."""
        self._update_landed(t_s, x)
        if self.armed and self.landed and self._has_flown:
            delay = self.params.get("COM_DISARM_LAND")
            if delay >= 0.0 and self._landed_since is not None and t_s - self._landed_since >= delay:
                self._do_disarm(t_s, "auto-disarmed after landing")
        if self.mode is NavMode.OFFBOARD and self.setpoint_age_s(t_s) > self.params.get("COM_OF_LOSS_T"):
            self._begin_hold(x)
            self._set_mode(t_s, NavMode.AUTO_LOITER, "offboard setpoints lost: hold", failsafe=True)
        if not self.armed:
            return Demand(DemandKind.OFF)
        mode = self.mode
        if mode is NavMode.OFFBOARD:
            return Demand(DemandKind.TRACK, self._offboard.setpoint(t_s, x))
        if mode is NavMode.AUTO_TAKEOFF:
            return self._takeoff_demand(t_s, x)
        if mode is NavMode.AUTO_RTL:
            return self._rtl_demand(t_s, x)
        if self.landed:
            return Demand(DemandKind.IDLE)
        if mode is NavMode.AUTO_LAND:
            return Demand(DemandKind.TRACK, self._descend_setpoint(t_s, float(x[2])))
        return Demand(
            DemandKind.TRACK, TrajectorySetpoint(t_s=t_s, p_W=self._hold, v_W=(0.0, 0.0, 0.0), yaw_rad=self._hold_yaw)
        )

    # ---- internals -----------------------------------------------------------------------
    def _event(self, t_s: float, text: str, failsafe: bool = False) -> None:
        self.events.append((t_s, text, failsafe))

    def _set_mode(self, t_s: float, mode: NavMode, why: str = "", failsafe: bool = False) -> None:
        if mode is not self.mode:
            self.mode = mode
            self._event(t_s, f"mode {mode.name}" + (f" ({why})" if why else ""), failsafe)

    def _do_disarm(self, t_s: float, why: str) -> None:
        self.armed = False
        self._event(t_s, why)

    def _update_landed(self, t_s: float, x) -> None:
        if at_rest_on_ground(x):
            if self._rest_since is None:
                self._rest_since = t_s
            if not self.landed and t_s - self._rest_since >= self.timings.land_detect_s:
                self.landed = True
                self._landed_since = t_s
                self._event(t_s, "landed")
        else:
            self._rest_since = None
            if self.landed:
                self.landed = False
                self._event(t_s, "in air")
            if self.armed:
                self._has_flown = True

    def _begin_hold(self, x) -> None:
        b = self.timings.hold_brake_m_s2
        p = [float(x[i]) for i in range(3)]
        for i in range(3):
            vi = float(x[3 + i])
            p[i] += vi * abs(vi) / (2.0 * b)
        p[2] = max(p[2], GROUND_Z_M)
        self._hold = (p[0], p[1], p[2])
        self._hold_yaw = yaw_of_quat(x[6:10])

    def _takeoff_demand(self, t_s: float, x) -> Demand:
        assert self._takeoff is not None, "AUTO_TAKEOFF is entered only through takeoff()"
        t0, tx, ty, z0, z1, yaw = self._takeoff
        z_ref, vz_ref, az_ref = _climb_profile(
            t_s - t0, z1 - z0, self.params.get("MPC_TKO_SPEED"), self.timings.takeoff_acc_m_s2
        )
        if z_ref < z1 - z0:
            return Demand(
                DemandKind.TRACK,
                TrajectorySetpoint(
                    t_s=t_s, p_W=(tx, ty, z0 + z_ref), v_W=(0.0, 0.0, vz_ref), a_W=(0.0, 0.0, az_ref), yaw_rad=yaw
                ),
            )
        if abs(float(x[2]) - z1) <= self.timings.takeoff_done_m and abs(float(x[5])) < 0.3:
            self._hold = (tx, ty, z1)
            self._hold_yaw = yaw
            self._set_mode(t_s, NavMode.AUTO_LOITER, "take-off complete")
        return Demand(DemandKind.TRACK, TrajectorySetpoint(t_s=t_s, p_W=(tx, ty, z1), v_W=(0.0, 0.0, 0.0), yaw_rad=yaw))

    def _descend_setpoint(self, t_s: float, z: float) -> TrajectorySetpoint:
        fast = z - GROUND_Z_M > self.params.get("MPC_LAND_ALT1")
        vz = -(self.params.get("MPC_Z_V_AUTO_DN") if fast else self.params.get("MPC_LAND_SPEED"))
        return TrajectorySetpoint(
            t_s=t_s, p_W=(self._land_xy[0], self._land_xy[1], NAN), v_W=(0.0, 0.0, vz), yaw_rad=self._land_yaw
        )

    def _rtl_demand(self, t_s: float, x) -> Demand:
        hx, hy, hz = self.home_W
        alt = hz + self.params.get("RTL_RETURN_ALT")
        px, py, pz = float(x[0]), float(x[1]), float(x[2])
        yaw = self._hold_yaw
        if self._rtl_phase == 0:
            if pz >= alt - 0.3:
                self._rtl_phase = 1
            else:
                return Demand(DemandKind.TRACK, TrajectorySetpoint(t_s=t_s, p_W=(px, py, alt), yaw_rad=yaw))
        if self._rtl_phase == 1:
            if math.hypot(px - hx, py - hy) <= self.timings.rtl_arrive_m:
                self._rtl_phase = 2
                self._land_xy = (hx, hy)
                self._land_yaw = yaw
            else:
                return Demand(DemandKind.TRACK, TrajectorySetpoint(t_s=t_s, p_W=(hx, hy, max(alt, pz)), yaw_rad=yaw))
        if self.landed:
            return Demand(DemandKind.IDLE)
        return Demand(DemandKind.TRACK, self._descend_setpoint(t_s, pz))


def _climb_profile(t_s: float, dist_m: float, speed_m_s: float, acc_m_s2: float):
    """(height, climb rate, vertical acceleration) at time t of a rest-to-rest trapezoidal climb
    over dist_m: accelerate at acc_m_s2 to speed_m_s, cruise, brake at acc_m_s2."""
    if t_s <= 0.0:
        return 0.0, 0.0, 0.0
    v = min(speed_m_s, math.sqrt(acc_m_s2 * dist_m))  # peak speed (triangle if short)
    t_a = v / acc_m_s2
    d_a = 0.5 * v * t_a
    t_c = (dist_m - 2.0 * d_a) / v
    if t_s < t_a:
        return 0.5 * acc_m_s2 * t_s * t_s, acc_m_s2 * t_s, acc_m_s2
    if t_s < t_a + t_c:
        return d_a + v * (t_s - t_a), v, 0.0
    tau = t_s - t_a - t_c
    if tau >= t_a:
        return dist_m, 0.0, 0.0
    return d_a + v * t_c + v * tau - 0.5 * acc_m_s2 * tau * tau, v - acc_m_s2 * tau, -acc_m_s2
