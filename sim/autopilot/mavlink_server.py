"""The autopilot's MAVLink behaviour: commands, parameters, setpoints in; telemetry out.

Exactly what the real MAVSDK client needs from a PX4 (see FACTS.md, shared with the team):

- HEARTBEAT 1 Hz and at once on an arm or mode change (QUADROTOR, PX4, CUSTOM_MODE_ENABLED
  + SAFETY_ARMED when armed, custom_mode = (main << 16) | (sub << 24)).
- ~50 Hz (wall): LOCAL_POSITION_NED, GLOBAL_POSITION_INT, ATTITUDE, ATTITUDE_QUATERNION;
  slower: EXTENDED_SYS_STATE (and at once on a change), SYS_STATUS, BATTERY_STATUS,
  GPS_RAW_INT, HOME_POSITION. Rates can be changed with SET_MESSAGE_INTERVAL.
- COMMAND_LONG / COMMAND_INT: ARM_DISARM 400, DO_SET_MODE 176, NAV_TAKEOFF 22, NAV_LAND 21,
  REQUEST_MESSAGE 512, SET_MESSAGE_INTERVAL 511 are handled; every other command is acked
  UNSUPPORTED.
- PARAM_REQUEST_READ / PARAM_REQUEST_LIST / PARAM_SET (integers bytewise, as PX4 does).
- SET_POSITION_TARGET_LOCAL_NED in MAV_FRAME_LOCAL_NED with any combination of type-mask bits.

All MAVLink time fields carry SIM time. NED/FRD conversion goes through protocol.frames only.
"""

from __future__ import annotations

import logging
import math
import struct
import time

from protocol import frames
from protocol.geometry import euler_zyx_of_quat, yaw_of_quat
from sim.autopilot.config import AutopilotConfig
from sim.autopilot.controller import TrajectorySetpoint
from sim.autopilot.core import AutopilotCore
from sim.autopilot.mavlink_link import MavlinkLink, mavlink
from sim.autopilot.modes import CommandResult, LandedState, NavMode
from sim.autopilot.params import PARAM_SPECS, ParamType

log = logging.getLogger(__name__)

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

# Type-mask bits of SET_POSITION_TARGET_LOCAL_NED ("ignore" when set).
_IGN_X, _IGN_Y, _IGN_Z = 0x1, 0x2, 0x4
_IGN_VX, _IGN_VY, _IGN_VZ = 0x8, 0x10, 0x20
_IGN_AX, _IGN_AY, _IGN_AZ = 0x40, 0x80, 0x100
_FORCE = 0x200
_IGN_YAW, _IGN_YAW_RATE = 0x400, 0x800

NAN = float("nan")

# Streams: message id -> (name, default interval [s wall]; None = telemetry_rate_hz).
_STREAM_DEFAULTS = {
    mavlink.MAVLINK_MSG_ID_HEARTBEAT: 1.0,
    mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED: None,
    mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: None,
    mavlink.MAVLINK_MSG_ID_ATTITUDE: None,
    mavlink.MAVLINK_MSG_ID_ATTITUDE_QUATERNION: None,
    mavlink.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: 0.2,
    mavlink.MAVLINK_MSG_ID_SYS_STATUS: 0.5,
    mavlink.MAVLINK_MSG_ID_BATTERY_STATUS: 1.0,
    mavlink.MAVLINK_MSG_ID_GPS_RAW_INT: 0.2,
    mavlink.MAVLINK_MSG_ID_HOME_POSITION: 2.0,
}


def _bytewise_from_int(value: int) -> float:
    return struct.unpack("<f", struct.pack("<i", int(value)))[0]


def _int_from_bytewise(value: float) -> int:
    return struct.unpack("<i", struct.pack("<f", float(value)))[0]


class MavlinkServer:
    """Speaks for one `AutopilotCore` over one `MavlinkLink`. Call `handle` and `send_due`."""

    def __init__(
        self,
        core: AutopilotCore,
        link: MavlinkLink,
        cfg: AutopilotConfig,
        logger: logging.LoggerAdapter | logging.Logger | None = None,
    ) -> None:
        self.core = core
        self.link = link
        self.cfg = cfg
        self.mav = link.mav
        self.log = logger or log
        fast = 1.0 / cfg.telemetry_rate_hz
        self._default_interval = {mid: (fast if iv is None else iv) for mid, iv in _STREAM_DEFAULTS.items()}
        self._interval = dict(self._default_interval)  # msg id -> [s] or None (disabled)
        now = time.monotonic()
        self._due = {mid: now for mid in self._interval}
        self._senders = {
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
        self._handlers = {
            "COMMAND_LONG": self._on_command_long,
            "COMMAND_INT": self._on_command_int,
            "SET_POSITION_TARGET_LOCAL_NED": self._on_position_target,
            "PARAM_REQUEST_READ": self._on_param_request_read,
            "PARAM_REQUEST_LIST": self._on_param_request_list,
            "PARAM_SET": self._on_param_set,
            "TIMESYNC": self._on_timesync,
            "PING": self._on_ping,
            "HEARTBEAT": None,  # only marks the peer alive (done by the link)
        }
        home = cfg.start_W
        self._home_geo = frames.enu_to_geodetic(home, cfg.origin_lat_deg, cfg.origin_lon_deg, cfg.origin_alt_m)
        self._home_ned = frames.enu_to_ned(home)

    # ---- time ----------------------------------------------------------------------------
    def _ms(self) -> int:
        return int(max(self.core.t_s, 0.0) * 1000.0) & 0xFFFFFFFF

    def _us(self) -> int:
        return int(max(self.core.t_s, 0.0) * 1e6)

    # ---- receiving -----------------------------------------------------------------------
    def handle(self, msgs) -> None:
        """Act on received messages at the core's current time; a bad one is logged once."""
        for msg in msgs:
            kind = msg.get_type()
            if kind not in self._handlers:
                self.link.log_once(f"ignored:{kind}", logging.INFO, f"ignoring unexpected {kind}")
                continue
            handler = self._handlers[kind]
            if handler is None:
                continue
            try:
                handler(msg)
            except Exception as exc:  # a malformed field must never stop the autopilot
                self.link.log_once(f"handler_error:{kind}", logging.WARNING, f"could not handle {kind}: {exc!r}")
        self.notify_changes()

    def _for_us(self, msg) -> bool:
        ts = getattr(msg, "target_system", 0)
        tc = getattr(msg, "target_component", 0)
        return ts in (0, self.link.sysid) and tc in (0, 1)

    def _ack(self, msg, command: int, result: CommandResult, reason: str = "") -> None:
        if result is not CommandResult.ACCEPTED or reason:
            self.log.info("command %d -> %s%s", command, result.name, f" ({reason})" if reason else "")
        self.mav.command_ack_send(command, result.value, 0, 0, msg.get_srcSystem(), msg.get_srcComponent())

    def _on_command_long(self, msg) -> None:
        if not self._for_us(msg):
            return
        p = (msg.param1, msg.param2, msg.param3, msg.param4, msg.param5, msg.param6, msg.param7)
        self._command(msg, msg.command, p)

    def _on_command_int(self, msg) -> None:
        if not self._for_us(msg):
            return
        p = (msg.param1, msg.param2, msg.param3, msg.param4, float(msg.x), float(msg.y), msg.z)
        self._command(msg, msg.command, p)

    def _command(self, msg, command: int, p) -> None:
        core = self.core
        if command == mavlink.MAV_CMD_COMPONENT_ARM_DISARM:
            if _as_int(p[0]) == 1:
                result, why = core.arm()
            elif _as_int(p[0]) == 0:
                result, why = core.disarm(force=_as_int(p[1]) == 21196)
            else:
                result, why = CommandResult.DENIED, f"param1 must be 0 or 1, got {p[0]}"
        elif command == mavlink.MAV_CMD_DO_SET_MODE:
            if not _as_int(p[0]) & mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
                result, why = CommandResult.DENIED, "only custom (PX4) modes are supported"
            else:
                result, why = core.set_mode(_as_int(p[1]), _as_int(p[2]))
        elif command == mavlink.MAV_CMD_NAV_TAKEOFF:
            alt_amsl = p[6]
            if math.isfinite(alt_amsl):
                ground = max(core.x[2], 0.0)
                result, why = core.takeoff(alt_amsl - self.cfg.origin_alt_m - ground)
            else:
                result, why = core.takeoff(None)
        elif command == mavlink.MAV_CMD_NAV_LAND:
            result, why = core.land()
        elif command == mavlink.MAV_CMD_REQUEST_MESSAGE:
            msg_id = _as_int(p[0], -1)
            sender = self._senders.get(msg_id)
            if sender is None:
                result, why = CommandResult.UNSUPPORTED, f"message {msg_id} not available"
            else:
                self._ack(msg, command, CommandResult.ACCEPTED)
                sender()
                return
        elif command == mavlink.MAV_CMD_SET_MESSAGE_INTERVAL:
            interval = p[1] if math.isfinite(p[1]) else 0.0
            result, why = self._set_interval(_as_int(p[0], -1), interval)
        else:
            result, why = CommandResult.UNSUPPORTED, "command not supported"
            self.link.log_once(f"unsupported_cmd:{command}", logging.INFO, f"command {command} unsupported")
            self.mav.command_ack_send(command, result.value, 0, 0, msg.get_srcSystem(), msg.get_srcComponent())
            return
        self._ack(msg, command, result, why)

    def _set_interval(self, msg_id: int, interval_us: float) -> tuple[CommandResult, str]:
        if msg_id not in self._interval or msg_id == mavlink.MAVLINK_MSG_ID_HEARTBEAT:
            return CommandResult.DENIED, f"message {msg_id} is not a stream"
        if interval_us < 0:
            self._interval[msg_id] = None
        elif interval_us == 0:
            self._interval[msg_id] = self._default_interval[msg_id]
        else:
            self._interval[msg_id] = min(max(interval_us * 1e-6, 0.005), 60.0)
        self._due[msg_id] = time.monotonic()
        return CommandResult.ACCEPTED, ""

    def _on_position_target(self, msg) -> None:
        if not self._for_us(msg):
            return
        if msg.coordinate_frame != mavlink.MAV_FRAME_LOCAL_NED:
            self.link.log_once(
                f"bad_frame:{msg.coordinate_frame}",
                logging.WARNING,
                f"setpoint frame {msg.coordinate_frame} unsupported (use LOCAL_NED)",
            )
            return
        m = msg.type_mask

        def pick(value: float, bit: int) -> float:
            return NAN if m & bit else float(value)

        p_ned = (pick(msg.x, _IGN_X), pick(msg.y, _IGN_Y), pick(msg.z, _IGN_Z))
        v_ned = (pick(msg.vx, _IGN_VX), pick(msg.vy, _IGN_VY), pick(msg.vz, _IGN_VZ))
        if m & _FORCE:
            a_ned = (NAN, NAN, NAN)
            self.link.log_once("force_setpoint", logging.WARNING, "force setpoints unsupported")
        else:
            a_ned = (pick(msg.afx, _IGN_AX), pick(msg.afy, _IGN_AY), pick(msg.afz, _IGN_AZ))
        yaw_ned = pick(msg.yaw, _IGN_YAW)
        rate_ned = pick(msg.yaw_rate, _IGN_YAW_RATE)
        sp = TrajectorySetpoint(
            t_s=self.core.t_s,
            p_W=tuple(frames.ned_to_enu(p_ned).tolist()),
            v_W=tuple(frames.ned_to_enu(v_ned).tolist()),
            a_W=tuple(frames.ned_to_enu(a_ned).tolist()),
            yaw_rad=NAN if math.isnan(yaw_ned) else frames.yaw_ned_to_enu(yaw_ned),
            yaw_rate_rad_s=frames.yaw_rate_ned_to_enu(rate_ned),
        )
        for values in (sp.p_W, sp.v_W, sp.a_W, (sp.yaw_rad, sp.yaw_rate_rad_s)):
            if any(math.isinf(v) for v in values):
                self.link.log_once("inf_setpoint", logging.WARNING, "setpoint with inf rejected")
                return
        self.core.offboard_setpoint(sp)

    # ---- parameters ----------------------------------------------------------------------
    def _send_param(self, name: str) -> None:
        store = self.core.params
        spec = store.spec(name)
        assert spec is not None, f"{name} is a known parameter"  # callers pass names they looked up
        value = store.get(name)
        wire = _bytewise_from_int(int(value)) if spec.type is ParamType.INT32 else value
        self.mav.param_value_send(name.encode("ascii"), wire, spec.type.value, len(store), store.index(name))

    def _on_param_request_read(self, msg) -> None:
        if not self._for_us(msg):
            return
        store = self.core.params
        name = msg.param_id
        if msg.param_index >= 0:
            spec = store.by_index(msg.param_index)
            name = spec.name if spec else None
        if not name or store.spec(name) is None:
            self.link.log_once(
                f"unknown_param:{msg.param_id}",
                logging.DEBUG,
                f"unknown parameter {msg.param_id!r} / index {msg.param_index}",
            )
            return
        self._send_param(name)

    def _on_param_request_list(self, msg) -> None:
        if not self._for_us(msg):
            return
        for spec in PARAM_SPECS:
            self._send_param(spec.name)

    def _on_param_set(self, msg) -> None:
        if not self._for_us(msg):
            return
        store = self.core.params
        spec = store.spec(msg.param_id)
        if spec is None:
            self.link.log_once(
                f"unknown_param:{msg.param_id}", logging.INFO, f"PARAM_SET of unknown parameter {msg.param_id!r}"
            )
            return
        value = float(_int_from_bytewise(msg.param_value)) if spec.type is ParamType.INT32 else float(msg.param_value)
        if store.set(spec.name, value):
            self.log.info("param %s = %g", spec.name, value)
        else:
            self.log.warning("param %s: %g refused (range [%g, %g])", spec.name, value, spec.min, spec.max)
        self._send_param(spec.name)  # the current value either way

    def _on_ping(self, msg) -> None:
        if msg.target_system == 0:  # a request (replies name their target)
            self.mav.ping_send(msg.time_usec, msg.seq, msg.get_srcSystem(), msg.get_srcComponent())

    def _on_timesync(self, msg) -> None:
        if msg.tc1 == 0:
            self.mav.timesync_send(int(max(self.core.t_s, 0.0) * 1e9), msg.ts1)

    # ---- sending -------------------------------------------------------------------------
    def next_due(self) -> float:
        """Wall time (time.monotonic) of the next scheduled message."""
        return min(
            (d for mid, d in self._due.items() if self._interval[mid] is not None), default=time.monotonic() + 1.0
        )

    def send_due(self, now_wall: float) -> None:
        for mid, due in self._due.items():
            interval = self._interval[mid]
            if interval is None or now_wall < due:
                continue
            try:
                self._senders[mid]()
            except Exception as exc:  # a bad value must not stop the telemetry or the vehicle
                self.link.log_once(f"send_error:{mid}", logging.ERROR, f"could not send message {mid}: {exc!r}")
            nxt = due + interval
            self._due[mid] = nxt if nxt > now_wall else now_wall + interval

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


def _as_int(value: float, default: int = 0) -> int:
    """A command parameter as an integer; NaN/inf (MAVLink's "unused") -> default."""
    return int(round(value)) if math.isfinite(value) else default


def _i16(value: float) -> int:
    return max(-32768, min(32767, int(round(value))))
