"""The autopilot's telemetry: the MAVLink streams MAVSDK subscribes to, each on its own schedule.

- HEARTBEAT 1 Hz and at once on an arm or mode change (QUADROTOR, PX4, CUSTOM_MODE_ENABLED
  + SAFETY_ARMED when armed, custom_mode = (main << 16) | (sub << 24)).
- ~50 Hz (wall): LOCAL_POSITION_NED, GLOBAL_POSITION_INT, ATTITUDE, ATTITUDE_QUATERNION;
  slower: EXTENDED_SYS_STATE (and at once on a change), SYS_STATUS, BATTERY_STATUS,
  GPS_RAW_INT, HOME_POSITION. Rates can be changed with SET_MESSAGE_INTERVAL
  (`Telemetry.set_interval`); AUTOPILOT_VERSION and every stream can be asked for once
  (REQUEST_MESSAGE, `Telemetry.sender_for`).

Schedules run on wall time (time.monotonic), or under the lockstep on sim time, except the
HEARTBEAT, which stays on wall time: MAVSDK judges the link by it on its own clock, whatever the
sim's pace. Every MAVLink time field carries SIM time. NED/FRD conversion goes through
protocol.frames only.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable

from protocol import frames
from protocol.geometry import euler_zyx_of_quat, yaw_of_quat
from sim.autopilot.config import AutopilotConfig
from sim.autopilot.core import AutopilotCore
from sim.autopilot.mavlink_link import MavlinkLink, mavlink
from sim.autopilot.modes import CommandResult, LandedState, NavMode

_SENSORS = (
    mavlink.MAV_SYS_STATUS_SENSOR_3D_GYRO
    | mavlink.MAV_SYS_STATUS_SENSOR_3D_ACCEL
    | mavlink.MAV_SYS_STATUS_SENSOR_3D_MAG
    | mavlink.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE
    | mavlink.MAV_SYS_STATUS_SENSOR_GPS
    | mavlink.MAV_SYS_STATUS_SENSOR_ANGULAR_RATE_CONTROL
    | mavlink.MAV_SYS_STATUS_SENSOR_ATTITUDE_STABILIZATION
    | mavlink.MAV_SYS_STATUS_SENSOR_YAW_POSITION
    | mavlink.MAV_SYS_STATUS_SENSOR_Z_ALTITUDE_CONTROL
    | mavlink.MAV_SYS_STATUS_SENSOR_XY_POSITION_CONTROL
    | mavlink.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS
    | mavlink.MAV_SYS_STATUS_AHRS
    | mavlink.MAV_SYS_STATUS_SENSOR_BATTERY
    | mavlink.MAV_SYS_STATUS_PREARM_CHECK
)

_CAPABILITIES = (
    mavlink.MAV_PROTOCOL_CAPABILITY_MAVLINK2
    | mavlink.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED
    | mavlink.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
    | mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT
    | mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE
)

_FLIGHT_SW_VERSION = (1 << 24) | (15 << 16) | (0 << 8) | 255  # reports as PX4 v1.15.0 release

# Streams: message id -> default interval [s wall] (None = telemetry_rate_hz).
_STREAM_DEFAULTS = {
    mavlink.MAVLINK_MSG_ID_HEARTBEAT: 1.0,
    mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: None,
    mavlink.MAVLINK_MSG_ID_ATTITUDE: None,
    mavlink.MAVLINK_MSG_ID_ATTITUDE_QUATERNION: None,
    mavlink.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: 0.2,
    mavlink.MAVLINK_MSG_ID_SYS_STATUS: 0.5,
    mavlink.MAVLINK_MSG_ID_BATTERY_STATUS: 1.0,
    mavlink.MAVLINK_MSG_ID_GPS_RAW_INT: 0.2,
    mavlink.MAVLINK_MSG_ID_HOME_POSITION: 2.0,
    # last: under the lockstep an agent takes a position stamped with the tick as the sign that the
    # tick's telemetry has all arrived
    mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED: None,
}


class Telemetry:
    """The outgoing streams of one `AutopilotCore` on one `MavlinkLink`. Call `send_due` each loop."""

    def __init__(
        self,
        core: AutopilotCore,
        link: MavlinkLink,
        cfg: AutopilotConfig,
        schedule_clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.core = core
        self._clock = schedule_clock  # the streams' schedule (the heartbeat's is wall time)
        self.link = link
        self.cfg = cfg
        self.mav = link.mav
        fast = 1.0 / cfg.telemetry_rate_hz
        self._default_interval = {mid: (fast if iv is None else iv) for mid, iv in _STREAM_DEFAULTS.items()}
        self._interval = dict(self._default_interval)  # msg id -> [s] or None (disabled)
        now, sched = time.monotonic(), schedule_clock()
        self._due = {mid: now if mid == mavlink.MAVLINK_MSG_ID_HEARTBEAT else sched for mid in self._interval}
        self._senders: dict[int, Callable[[], None]] = {
            mavlink.MAVLINK_MSG_ID_HEARTBEAT: self.send_heartbeat,
            mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED: self._send_local_position,
            mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: self._send_global_position,
            mavlink.MAVLINK_MSG_ID_ATTITUDE: self._send_attitude,
            mavlink.MAVLINK_MSG_ID_ATTITUDE_QUATERNION: self._send_attitude_quaternion,
            mavlink.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: self._send_extended_sys_state,
            mavlink.MAVLINK_MSG_ID_SYS_STATUS: self._send_sys_status,
            mavlink.MAVLINK_MSG_ID_BATTERY_STATUS: self._send_battery_status,
            mavlink.MAVLINK_MSG_ID_GPS_RAW_INT: self._send_gps_raw,
            mavlink.MAVLINK_MSG_ID_HOME_POSITION: self._send_home_position,
            mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION: self._send_autopilot_version,
        }
        self._last_hb_key: tuple[bool, NavMode] | None = None
        self._q_ned_at = None
        self._q_ned_cache = None
        self._last_landed_state: LandedState | None = None
        home = cfg.start_W
        self._home_geo = frames.enu_to_geodetic(home, cfg.origin_lat_deg, cfg.origin_lon_deg, cfg.origin_alt_m)
        self._home_ned = frames.enu_to_ned(home)

    # ---- time ----------------------------------------------------------------------------
    def _ms(self) -> int:
        return int(max(self.core.t_s, 0.0) * 1000.0) & 0xFFFFFFFF

    def _us(self) -> int:
        return int(max(self.core.t_s, 0.0) * 1e6)

    # ---- schedule ------------------------------------------------------------------------
    def sender_for(self, msg_id: int) -> Callable[[], None] | None:
        """What sends message `msg_id` once (REQUEST_MESSAGE), or None if we have no such message."""
        return self._senders.get(msg_id)

    def set_interval(self, msg_id: int, interval_us: float) -> tuple[CommandResult, str]:
        """SET_MESSAGE_INTERVAL: < 0 disables a stream, 0 restores its default rate."""
        if msg_id not in self._interval or msg_id == mavlink.MAVLINK_MSG_ID_HEARTBEAT:
            return CommandResult.DENIED, f"message {msg_id} is not a stream"
        if interval_us < 0:
            self._interval[msg_id] = None
        elif interval_us == 0:
            self._interval[msg_id] = self._default_interval[msg_id]
        else:
            self._interval[msg_id] = min(max(interval_us * 1e-6, 0.005), 60.0)
        self._due[msg_id] = self._clock()
        return CommandResult.ACCEPTED, ""

    # ---- sending -------------------------------------------------------------------------
    def next_due(self) -> float:
        """Wall time (time.monotonic) of the next scheduled message."""
        return min(
            (d for mid, d in self._due.items() if self._interval[mid] is not None), default=time.monotonic() + 1.0
        )

    def send_due(self, now_wall: float) -> None:
        sched = self._clock()
        for mid, due in self._due.items():
            interval = self._interval[mid]
            now = now_wall if mid == mavlink.MAVLINK_MSG_ID_HEARTBEAT else sched
            if interval is None or now < due - 1e-9:  # (ticks are float multiples: no tick skipped)
                continue
            try:
                self._senders[mid]()
            except Exception as exc:  # a bad value must not stop the telemetry or the vehicle
                self.link.log_once(f"send_error:{mid}", logging.ERROR, f"could not send message {mid}: {exc!r}")
            nxt = due + interval
            self._due[mid] = nxt if nxt > now else now + interval

    def notify_changes(self) -> None:
        """HEARTBEAT at once on an arm/mode change; EXTENDED_SYS_STATE on a landed change."""
        m = self.core.modes
        key = (m.armed, m.mode)
        if key != self._last_hb_key:
            self.send_heartbeat()
        if m.landed_state is not self._last_landed_state:
            self._send_extended_sys_state()

    def send_heartbeat(self) -> None:
        m = self.core.modes
        base = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
        if m.armed:
            base |= mavlink.MAV_MODE_FLAG_SAFETY_ARMED
        status = mavlink.MAV_STATE_ACTIVE if m.armed else mavlink.MAV_STATE_STANDBY
        self.mav.heartbeat_send(mavlink.MAV_TYPE_QUADROTOR, mavlink.MAV_AUTOPILOT_PX4, base, m.mode.custom_mode, status)
        self._last_hb_key = (m.armed, m.mode)
        self._due[mavlink.MAVLINK_MSG_ID_HEARTBEAT] = time.monotonic() + 1.0

    def _geo(self):
        cfg = self.cfg
        return frames.enu_to_geodetic(self.core.x[0:3], cfg.origin_lat_deg, cfg.origin_lon_deg, cfg.origin_alt_m)

    def _send_local_position(self) -> None:
        x = self.core.x
        n, e, d = frames.enu_to_ned(x[0:3]).tolist()
        vn, ve, vd = frames.enu_to_ned(x[3:6]).tolist()
        self.mav.local_position_ned_send(self._ms(), n, e, d, vn, ve, vd)

    def _send_global_position(self) -> None:
        x = self.core.x
        lat, lon, alt = self._geo()
        yaw_ned = frames.yaw_enu_to_ned(yaw_of_quat(x[6:10]))
        hdg = int(round(math.degrees(yaw_ned) * 100.0)) % 36000
        rel = alt - self._home_geo[2]
        vn, ve, vd = frames.enu_to_ned(x[3:6]).tolist()
        self.mav.global_position_int_send(
            self._ms(),
            int(round(lat * 1e7)),
            int(round(lon * 1e7)),
            int(round(alt * 1000.0)),
            int(round(rel * 1000.0)),
            _i16(vn * 100.0),
            _i16(ve * 100.0),
            _i16(vd * 100.0),
            hdg,
        )

    def _q_ned(self):
        # ATTITUDE and ATTITUDE_QUATERNION go out together: convert once per physics step.
        k = self.core.t_s
        if self._q_ned_at != k:
            self._q_ned_cache = frames.quat_enu_flu_to_ned_frd(self.core.x[6:10])
            self._q_ned_at = k
        return self._q_ned_cache

    def _send_attitude(self) -> None:
        x = self.core.x
        roll, pitch, yaw = euler_zyx_of_quat(self._q_ned())
        p, q, r = frames.flu_to_frd(x[10:13]).tolist()
        self.mav.attitude_send(self._ms(), roll, pitch, yaw, p, q, r)

    def _send_attitude_quaternion(self) -> None:
        x = self.core.x
        q = self._q_ned().tolist()
        p, qr, r = frames.flu_to_frd(x[10:13]).tolist()
        self.mav.attitude_quaternion_send(self._ms(), q[0], q[1], q[2], q[3], p, qr, r)

    def _send_extended_sys_state(self) -> None:
        ls = self.core.modes.landed_state
        self.mav.extended_sys_state_send(mavlink.MAV_VTOL_STATE_UNDEFINED, ls.value)
        self._last_landed_state = ls

    def _send_sys_status(self) -> None:
        b = self.core.battery
        bp = self.cfg.battery
        self.mav.sys_status_send(
            _SENSORS,
            _SENSORS,
            _SENSORS,
            100,
            int(b.voltage_v(bp) * 1000.0),
            int(b.current_a * 100.0),
            int(round(b.remaining(bp) * 100.0)),
            0,
            0,
            0,
            0,
            0,
            0,
        )

    def _send_battery_status(self) -> None:
        b = self.core.battery
        bp = self.cfg.battery
        cell_mv = int(b.voltage_v(bp) / bp.cells * 1000.0)
        n = min(bp.cells, 10)
        voltages = [cell_mv] * n + [65535] * (10 - n)
        self.mav.battery_status_send(
            0,
            mavlink.MAV_BATTERY_FUNCTION_ALL,
            mavlink.MAV_BATTERY_TYPE_LIPO,
            32767,
            voltages,
            int(b.current_a * 100.0),
            int(b.consumed_mah),
            -1,
            int(round(b.remaining(bp) * 100.0)),
            0,
            mavlink.MAV_BATTERY_CHARGE_STATE_OK,
            [0, 0, 0, 0],
            0,
            0,
        )

    def _send_gps_raw(self) -> None:
        x = self.core.x
        lat, lon, alt = self._geo()
        vn, ve, _ = frames.enu_to_ned(x[3:6]).tolist()
        ground_speed = math.hypot(vn, ve)
        cog = 65535
        if ground_speed > 0.2:
            cog = int(round(math.degrees(math.atan2(ve, vn)) * 100.0)) % 36000
        self.mav.gps_raw_int_send(
            self._us(),
            mavlink.GPS_FIX_TYPE_3D_FIX,
            int(round(lat * 1e7)),
            int(round(lon * 1e7)),
            int(round(alt * 1000.0)),
            80,
            120,
            int(ground_speed * 100.0),
            cog,
            12,
            int(round(alt * 1000.0)),
            500,
            800,
            200,
            0,
            0,
        )

    def _send_home_position(self) -> None:
        lat, lon, alt = self._home_geo
        n, e, d = self._home_ned
        self.mav.home_position_send(
            int(round(lat * 1e7)),
            int(round(lon * 1e7)),
            int(round(alt * 1000.0)),
            n,
            e,
            d,
            [1.0, 0.0, 0.0, 0.0],
            0.0,
            0.0,
            0.0,
            self._us(),
        )

    def _send_autopilot_version(self) -> None:
        uid = 0x4653000000000000 | self.link.sysid  # "FS" + sysid: stable per vehicle
        self.mav.autopilot_version_send(
            _CAPABILITIES, _FLIGHT_SW_VERSION, 0, 0, 0, b"\0" * 8, b"\0" * 8, b"\0" * 8, 0, 0, uid, [0] * 18
        )


def _i16(value: float) -> int:
    return max(-32768, min(32767, int(round(value))))
