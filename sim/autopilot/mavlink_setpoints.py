"""Offboard setpoints in: SET_POSITION_TARGET_LOCAL_NED to a world-frame `TrajectorySetpoint`.

Only MAV_FRAME_LOCAL_NED, with any combination of type-mask bits: an ignored field becomes NaN
(the flight modes then hold or propagate what they have). Force setpoints are not supported (the
acceleration is ignored), and a setpoint with an infinite field is rejected. NED to ENU goes
through protocol.frames only.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable

from protocol import frames
from sim.autopilot.controller import TrajectorySetpoint
from sim.autopilot.mavlink_link import mavlink

# Type-mask bits of SET_POSITION_TARGET_LOCAL_NED ("ignore" when set).
_IGN_X, _IGN_Y, _IGN_Z = 0x1, 0x2, 0x4
_IGN_VX, _IGN_VY, _IGN_VZ = 0x8, 0x10, 0x20
_IGN_AX, _IGN_AY, _IGN_AZ = 0x40, 0x80, 0x100
_FORCE = 0x200
_IGN_YAW, _IGN_YAW_RATE = 0x400, 0x800

NAN = float("nan")

# Told of a problem once per kind: (key, level, text), as `MavlinkLink.log_once` takes them.
Warn = Callable[[str, int, str], None]


def decode_position_target(msg, t_s: float, warn: Warn) -> TrajectorySetpoint | None:
    """The setpoint `msg` asks for, stamped `t_s` (sim), or None if it cannot be flown (`warn`
    says why)."""
    if msg.coordinate_frame != mavlink.MAV_FRAME_LOCAL_NED:
        warn(
            f"bad_frame:{msg.coordinate_frame}",
            logging.WARNING,
            f"setpoint frame {msg.coordinate_frame} unsupported (use LOCAL_NED)",
        )
        return None
    m = msg.type_mask

    def pick(value: float, bit: int) -> float:
        return NAN if m & bit else float(value)

    p_ned = (pick(msg.x, _IGN_X), pick(msg.y, _IGN_Y), pick(msg.z, _IGN_Z))
    v_ned = (pick(msg.vx, _IGN_VX), pick(msg.vy, _IGN_VY), pick(msg.vz, _IGN_VZ))
    if m & _FORCE:
        a_ned = (NAN, NAN, NAN)
        warn("force_setpoint", logging.WARNING, "force setpoints unsupported")
    else:
        a_ned = (pick(msg.afx, _IGN_AX), pick(msg.afy, _IGN_AY), pick(msg.afz, _IGN_AZ))
    yaw_ned = pick(msg.yaw, _IGN_YAW)
    rate_ned = pick(msg.yaw_rate, _IGN_YAW_RATE)
    sp = TrajectorySetpoint(
        t_s=t_s,
        p_W=tuple(frames.ned_to_enu(p_ned).tolist()),
        v_W=tuple(frames.ned_to_enu(v_ned).tolist()),
        a_W=tuple(frames.ned_to_enu(a_ned).tolist()),
        yaw_rad=NAN if math.isnan(yaw_ned) else frames.yaw_ned_to_enu(yaw_ned),
        yaw_rate_rad_s=frames.yaw_rate_ned_to_enu(rate_ned),
    )
    for values in (sp.p_W, sp.v_W, sp.a_W, (sp.yaw_rad, sp.yaw_rate_rad_s)):
        if any(math.isinf(v) for v in values):
            warn("inf_setpoint", logging.WARNING, "setpoint with inf rejected")
            return None
    return sp
