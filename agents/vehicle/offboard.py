"""Offboard setpoints in the world frame ENU, sent through MAVSDK's Offboard plugin.

Three setpoint kinds, each with a heading given either as an angle (`yaw_rad`, ENU: 0 = east,
counter-clockwise) or as a rate (`yaw_rate_rad_s`, about world up), or neither (keep heading);
a p + v + a setpoint (a trajectory sample) may give both: the heading and its rate as
feed-forward, as PX4's trajectory setpoints do:

- position:      type mask 0x09F8 (yaw), 0x05F8 (yaw rate) on the wire
- velocity:      0x09C7, 0x05C7
- p + v + a:     0x0800, 0x0400, 0x0000 (yaw and yaw rate)

MAVSDK's plugin repeats the latest setpoint at 20 Hz (wall) by itself, so a setpoint holds until
the next one; the autopilot propagates it with its own velocity and acceleration in between.
The plugin has no yaw-rate field for these kinds (`set_position_velocity_acceleration_ned` sends
mask 0x0800, yaw rate ignored), so with a yaw rate the plugin stream carries yaw = NaN ("keep
heading command": its repeats neither override the rate nor drop it) and the same p/v/a plus the
heading and rate go out once per call as a raw SET_POSITION_TARGET_LOCAL_NED through MAVSDK's
MavlinkDirect.
"""

from __future__ import annotations

import json
import math

from mavsdk.plugins.mavlink_direct.mavlink_direct import MavlinkDirect, MavlinkMessage
from mavsdk.plugins.offboard.offboard import AccelerationNed, Offboard, PositionNedYaw, VelocityNedYaw

from agents.vehicle import _mavsdk
from agents.vehicle.errors import FlightError, FlightResult
from agents.vehicle.setpoint import Setpoint, SetpointKind
from protocol import frames

# Type masks of the raw yaw-rate variant (yaw rate used): what the kind ignores of p, v, a, and
# the yaw too when only its rate is given.
_KIND_MASK = {SetpointKind.POSITION: 0x01F8, SetpointKind.VELOCITY: 0x01C7, SetpointKind.PVA: 0x0000}
_IGNORE_YAW = 0x0400
TICK_MARK = "tick"  # NAMED_VALUE_INT name of the lockstep's setpoint mark (sim/autopilot reads it)


def rate_type_mask(sp: Setpoint) -> int:
    """SET_POSITION_TARGET_LOCAL_NED type mask of `sp`'s raw yaw-rate message."""
    return _KIND_MASK[sp.kind] | (_IGNORE_YAW if sp.yaw_rad is None else 0)


class OffboardControl:
    """Start/stop offboard and stream ENU setpoints for one system."""

    def __init__(self, system, sysid: int) -> None:
        self._offboard = Offboard(system)
        self._system = system
        self._sysid = int(sysid)
        self._direct: MavlinkDirect | None = None
        self._has_setpoint = False

    @property
    def is_active(self) -> bool:
        """True while MAVSDK streams setpoints (after start, until stop)."""
        return bool(self._offboard.is_active())

    def set(self, sp: Setpoint) -> None:
        """Send `sp` now; MAVSDK repeats it until the next call. Raises FlightError."""
        yaw_deg = math.nan  # with a yaw rate the heading goes in the raw message only (see above)
        if sp.yaw_rad is not None and sp.yaw_rate_rad_s is None:
            yaw_deg = math.degrees(frames.yaw_enu_to_ned(sp.yaw_rad))
        ob = self._offboard
        if sp.kind is SetpointKind.POSITION:
            assert sp.p_W is not None  # a kind's fields are set (Setpoint checks)
            n, e, d = frames.enu_to_ned(sp.p_W).tolist()
            _mavsdk.call("set_position()", ob.set_position_ned, PositionNedYaw(n, e, d, yaw_deg))
        elif sp.kind is SetpointKind.VELOCITY:
            assert sp.v_W is not None
            n, e, d = frames.enu_to_ned(sp.v_W).tolist()
            _mavsdk.call("set_velocity()", ob.set_velocity_ned, VelocityNedYaw(n, e, d, yaw_deg))
        else:
            assert sp.p_W is not None and sp.v_W is not None and sp.a_W is not None
            n, e, d = frames.enu_to_ned(sp.p_W).tolist()
            vn, ve, vd = frames.enu_to_ned(sp.v_W).tolist()
            an, ae, ad = frames.enu_to_ned(sp.a_W).tolist()
            _mavsdk.call(
                "set_pva()",
                ob.set_position_velocity_acceleration_ned,
                PositionNedYaw(n, e, d, yaw_deg),
                VelocityNedYaw(vn, ve, vd, yaw_deg),
                AccelerationNed(an, ae, ad),
            )
        self._has_setpoint = True
        if sp.yaw_rate_rad_s is not None:
            self._send_yaw_rate(sp)

    def _send_yaw_rate(self, sp: Setpoint) -> None:
        assert sp.yaw_rate_rad_s is not None  # sent only with a yaw rate
        z3 = (0.0, 0.0, 0.0)
        p = frames.enu_to_ned(sp.p_W if sp.p_W is not None else z3).tolist()
        v = frames.enu_to_ned(sp.v_W if sp.v_W is not None else z3).tolist()
        a = frames.enu_to_ned(sp.a_W if sp.a_W is not None else z3).tolist()
        fields = {
            "time_boot_ms": 0,
            "target_system": self._sysid,
            "target_component": 1,
            "coordinate_frame": 1,
            "type_mask": rate_type_mask(sp),
            "x": p[0],
            "y": p[1],
            "z": p[2],
            "vx": v[0],
            "vy": v[1],
            "vz": v[2],
            "afx": a[0],
            "afy": a[1],
            "afz": a[2],
            "yaw": 0.0 if sp.yaw_rad is None else frames.yaw_enu_to_ned(sp.yaw_rad),
            "yaw_rate": frames.yaw_rate_enu_to_ned(sp.yaw_rate_rad_s),
        }
        self._send_raw("SET_POSITION_TARGET_LOCAL_NED", fields, "set_yaw_rate()")

    def mark_tick(self, tick_ms: int) -> None:
        """Under the lockstep: NAMED_VALUE_INT "tick" = `tick_ms` after the tick's setpoint (-1:
        the stream ends). MAVSDK sends a connection's messages in the order given (measured), so
        the autopilot knows, once the mark is in, that the tick's setpoint is too."""
        fields = {"time_boot_ms": max(tick_ms, 0), "name": TICK_MARK, "value": int(tick_ms)}
        self._send_raw("NAMED_VALUE_INT", fields, "mark_tick()")

    def _send_raw(self, name: str, fields: dict, what: str) -> None:
        """One MAVLink message to the autopilot through MavlinkDirect; FlightError(NO_LINK)."""
        if self._direct is None:
            self._direct = MavlinkDirect(self._system)
        msg = MavlinkMessage(
            message_name=name, target_system_id=self._sysid, target_component_id=1, fields_json=json.dumps(fields)
        )
        try:
            self._direct.send_message(msg)
        except Exception as exc:  # MavlinkDirectError
            raise FlightError(FlightResult.NO_LINK, what, str(exc)) from None

    def start(self, initial: Setpoint | None = None) -> None:
        """Enter offboard. With `initial`, send it first; without it, a setpoint must have been
        set already, else FlightError(DENIED) (MAVSDK refuses, as PX4 would)."""
        if initial is not None:
            self.set(initial)
        _mavsdk.call("offboard_start()", self._offboard.start)

    def stop(self) -> None:
        """Leave offboard: the vehicle switches to hold. Raises FlightError."""
        _mavsdk.call("offboard_stop()", self._offboard.stop)
        self._has_setpoint = False
