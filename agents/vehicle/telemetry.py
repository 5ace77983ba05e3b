"""Latest vehicle telemetry, in the world frame ENU, kept current by MAVSDK subscriptions.

MAVSDK calls the subscription callbacks on its own thread; each callback only converts and stores
(under one lock) and wakes waiters. Readers get copies: vectors as fresh ``np.ndarray``, the rest
as immutable values. Before the first sample a vector reads as NaN.

Sources: position/velocity from LOCAL_POSITION_NED (the autopilot's local frame is the world
frame), read raw through MavlinkDirect with its time stamp (under the lockstep the agent waits for
the position of the current tick), attitude from ATTITUDE_QUATERNION, rates from ATTITUDE, armed and flight mode from
HEARTBEAT, in-air from EXTENDED_SYS_STATE, battery from BATTERY_STATUS/SYS_STATUS, health from
SYS_STATUS and HOME_POSITION.
"""

from __future__ import annotations

import json
import math
import threading
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from enum import Enum

import numpy as np
from mavsdk.plugins.mavlink_direct.mavlink_direct import MavlinkDirect
from mavsdk.plugins.telemetry.telemetry import FlightMode as _MavFlightMode
from mavsdk.plugins.telemetry.telemetry import Telemetry

from protocol import frames
from protocol.geometry import yaw_of_quat

_NAN3 = (math.nan, math.nan, math.nan)


class FlightMode(Enum):
    """Flight mode as the autopilot reports it."""

    UNKNOWN = "unknown"
    READY = "ready"
    TAKEOFF = "takeoff"
    HOLD = "hold"
    MISSION = "mission"
    RETURN_TO_LAUNCH = "return_to_launch"
    LAND = "land"
    OFFBOARD = "offboard"
    FOLLOW_ME = "follow_me"
    MANUAL = "manual"
    ALTCTL = "altctl"
    POSCTL = "posctl"
    ACRO = "acro"
    STABILIZED = "stabilized"
    RATTITUDE = "rattitude"


_MODE_FROM_MAVSDK = {m: FlightMode[m.name] for m in _MavFlightMode if m.name in FlightMode.__members__}


@dataclass(frozen=True, slots=True)
class Health:
    """Pre-flight health as reported by the autopilot."""

    gyro_ok: bool = False
    accel_ok: bool = False
    mag_ok: bool = False
    local_position_ok: bool = False
    global_position_ok: bool = False
    home_position_ok: bool = False
    armable: bool = False

    @property
    def all_ok(self) -> bool:
        return (
            self.gyro_ok
            and self.accel_ok
            and self.mag_ok
            and self.local_position_ok
            and self.global_position_ok
            and self.home_position_ok
            and self.armable
        )


@dataclass(frozen=True, slots=True)
class Battery:
    voltage_v: float = math.nan  # [V]
    current_a: float = math.nan  # [A]
    remaining: float = math.nan  # [-] charge fraction in [0, 1]
    consumed_ah: float = math.nan  # [Ah]


class VehicleTelemetry:
    """Cache of the latest telemetry of one system (see module docstring)."""

    def __init__(self, system) -> None:
        self._tel = Telemetry(system)
        self._cond = threading.Condition()
        self._p_W = _NAN3
        self._v_W = _NAN3
        self._q_BW = (math.nan,) * 4
        self._w_B = _NAN3
        self._armed = False
        self._in_air = False
        self._mode = FlightMode.UNKNOWN
        self._battery = Battery()
        self._health = Health()
        self._home_W = _NAN3
        self._position_wall_s = math.nan
        self._position_ms = -1  # [ms] sim time stamp (time_boot_ms) of the latest position
        self._recording: deque | None = None
        self._subs = []
        t = self._tel
        self._direct = MavlinkDirect(system)
        self._direct_sub = self._direct.subscribe_message("LOCAL_POSITION_NED", self._on_local_position)
        for subscribe, cb in (
            (t.subscribe_attitude_quaternion, self._on_quaternion),
            (t.subscribe_attitude_angular_velocity_body, self._on_rates),
            (t.subscribe_armed, self._on_armed),
            (t.subscribe_in_air, self._on_in_air),
            (t.subscribe_flight_mode, self._on_mode),
            (t.subscribe_battery, self._on_battery),
            (t.subscribe_health, self._on_health),
            (t.subscribe_home, self._on_home),
        ):
            self._subs.append(subscribe(cb))
        # Values that arrived before the subscriptions (MAVSDK caches them).
        self._on_armed(t.armed(), None)
        self._on_in_air(t.in_air(), None)
        self._on_mode(t.flight_mode(), None)
        self._on_health(t.health(), None)

    # ---- callbacks (MAVSDK thread) -------------------------------------------------------
    def _store(self, **values) -> None:
        with self._cond:
            for name, value in values.items():
                setattr(self, name, value)
            self._cond.notify_all()

    def _on_local_position(self, msg, _ud) -> None:
        f = json.loads(msg.fields_json)
        now = time.monotonic()
        p_W = tuple(frames.ned_to_enu((f["x"], f["y"], f["z"])).tolist())
        v_W = tuple(frames.ned_to_enu((f["vx"], f["vy"], f["vz"])).tolist())
        rec = self._recording
        if rec is not None:
            rec.append((now, p_W, v_W))
        self._store(_p_W=p_W, _v_W=v_W, _position_wall_s=now, _position_ms=int(f["time_boot_ms"]))

    def _on_quaternion(self, q, _ud) -> None:
        if not all(math.isfinite(c) for c in (q.w, q.x, q.y, q.z)):
            return
        self._store(_q_BW=tuple(frames.quat_ned_frd_to_enu_flu((q.w, q.x, q.y, q.z)).tolist()))

    def _on_rates(self, w, _ud) -> None:
        self._store(_w_B=tuple(frames.frd_to_flu((w.roll_rad_s, w.pitch_rad_s, w.yaw_rad_s)).tolist()))

    def _on_armed(self, armed, _ud) -> None:
        self._store(_armed=bool(armed))

    def _on_in_air(self, in_air, _ud) -> None:
        self._store(_in_air=bool(in_air))

    def _on_mode(self, mode, _ud) -> None:
        self._store(_mode=_MODE_FROM_MAVSDK.get(mode, FlightMode.UNKNOWN))

    def _on_battery(self, b, _ud) -> None:
        rem = b.remaining_percent / 100.0 if math.isfinite(b.remaining_percent) else math.nan
        self._store(
            _battery=Battery(
                voltage_v=b.voltage_v, current_a=b.current_battery_a, remaining=rem, consumed_ah=b.capacity_consumed_ah
            )
        )

    def _on_health(self, h, _ud) -> None:
        self._store(
            _health=Health(
                gyro_ok=bool(h.is_gyrometer_calibration_ok),
                accel_ok=bool(h.is_accelerometer_calibration_ok),
                mag_ok=bool(h.is_magnetometer_calibration_ok),
                local_position_ok=bool(h.is_local_position_ok),
                global_position_ok=bool(h.is_global_position_ok),
                home_position_ok=bool(h.is_home_position_ok),
                armable=bool(h.is_armable),
            )
        )

    def _on_home(self, home, _ud) -> None:
        self._store(
            _home_W=tuple(frames.ned_to_enu((home.local_north_m, home.local_east_m, home.local_down_m)).tolist())
        )

    # ---- readers -------------------------------------------------------------------------
    @property
    def position_W(self) -> np.ndarray:
        """[m] world ENU position (NaN before the first sample)."""
        return np.array(self._p_W)

    @property
    def velocity_W(self) -> np.ndarray:
        """[m/s] world ENU velocity."""
        return np.array(self._v_W)

    @property
    def q_BW(self) -> np.ndarray:
        """[-] attitude body (FLU) -> world (ENU), [w, x, y, z]."""
        return np.array(self._q_BW)

    @property
    def w_B(self) -> np.ndarray:
        """[rad/s] body rates, body FLU."""
        return np.array(self._w_B)

    @property
    def yaw_rad(self) -> float:
        """[rad] ENU heading (0 = east, counter-clockwise); NaN before the first attitude."""
        if math.isnan(self._q_BW[0]):
            return math.nan
        return yaw_of_quat(self._q_BW)

    @property
    def armed(self) -> bool:
        return self._armed

    @property
    def in_air(self) -> bool:
        return self._in_air

    @property
    def flight_mode(self) -> FlightMode:
        return self._mode

    @property
    def battery(self) -> Battery:
        return self._battery

    @property
    def health(self) -> Health:
        return self._health

    @property
    def home_W(self) -> np.ndarray:
        """[m] world ENU home (start) position."""
        return np.array(self._home_W)

    @property
    def position_age_s(self) -> float:
        """[s] wall seconds since the last position sample (inf before the first)."""
        t = self._position_wall_s
        return math.inf if math.isnan(t) else time.monotonic() - t

    def record_positions(self, max_samples: int = 0) -> None:
        """Start (max_samples > 0, oldest dropped beyond it) or stop (0) keeping every position
        sample as (wall time.monotonic() at arrival, p_W, v_W)."""
        self._recording = deque(maxlen=max_samples) if max_samples > 0 else None

    def recorded_positions(self) -> list[tuple[float, tuple, tuple]]:
        """The samples kept since `record_positions` (a copy)."""
        rec = self._recording
        return list(rec) if rec is not None else []

    def wait_position_stamp(self, min_ms: int, timeout_s: float) -> bool:
        """Block until a position stamped `min_ms` (sim ms) or later has come (True) or
        `timeout_s` wall seconds pass (False)."""
        return self.wait_for(lambda tel: tel._position_ms >= min_ms, timeout_s)

    def wait_for(self, predicate: Callable[[VehicleTelemetry], bool], timeout_s: float) -> bool:
        """Block until `predicate(self)` holds (re-checked on every sample) or `timeout_s` wall
        seconds pass; returns whether it held."""
        deadline = time.monotonic() + timeout_s
        with self._cond:
            while not predicate(self):
                remaining = deadline - time.monotonic()
                if remaining <= 0.0:
                    return False
                self._cond.wait(min(remaining, 0.1))
        return True

    def close(self) -> None:
        """Stop the subscriptions (the plugin itself goes with its MAVSDK instance)."""
        t = self._tel
        if self._direct_sub is not None:
            self._direct.unsubscribe_message(self._direct_sub)
            self._direct_sub = None
        for handle, unsub in zip(
            self._subs,
            (
                t.unsubscribe_attitude_quaternion,
                t.unsubscribe_attitude_angular_velocity_body,
                t.unsubscribe_armed,
                t.unsubscribe_in_air,
                t.unsubscribe_flight_mode,
                t.unsubscribe_battery,
                t.unsubscribe_health,
                t.unsubscribe_home,
            ),
        ):
            unsub(handle)
        self._subs.clear()
