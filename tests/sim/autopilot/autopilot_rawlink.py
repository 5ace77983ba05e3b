"""A bare pymavlink ground station for protocol-level tests (no MAVSDK in between)."""
import os
import time

os.environ["MAVLINK20"] = "1"
from pymavlink import mavutil  # noqa: E402
from pymavlink.dialects.v20 import common as mavlink  # noqa: E402

PX4_OFFBOARD = (6, 0)
PX4_LOITER = (4, 3)


def custom_mode(main, sub):
    return (main << 16) | (sub << 24)


class RawLink:
    def __init__(self, port: int, sysid: int = 1):
        self.sysid = sysid
        self.conn = mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}", source_system=245,
                                               source_component=190, dialect="common")

    def close(self):
        self.conn.close()

    def recv(self, kind, timeout_s=3.0, cond=None):
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            msg = self.conn.recv_match(type=kind, blocking=True, timeout=0.05)
            if msg is not None and (cond is None or cond(msg)):
                return msg
        return None

    def drain(self):
        """Drop everything already received, so the next recv is fresh."""
        while self.conn.recv_match(blocking=False) is not None:
            pass

    def heartbeat(self, timeout_s=3.0):
        return self.recv("HEARTBEAT", timeout_s)

    def send_heartbeat(self):
        self.conn.mav.heartbeat_send(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)

    def command(self, cmd, *params, timeout_s=2.0):
        p = list(params) + [0.0] * (7 - len(params))
        self.conn.mav.command_long_send(self.sysid, 1, cmd, 0, *p)
        return self.recv("COMMAND_ACK", timeout_s, lambda m: m.command == cmd)

    def set_mode(self, main, sub):
        return self.command(mavlink.MAV_CMD_DO_SET_MODE, mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
                            main, sub)

    def setpoint_position_ned(self, n, e, d, yaw=0.0, mask=0x09F8):
        self.conn.mav.set_position_target_local_ned_send(0, self.sysid, 1, mavlink.MAV_FRAME_LOCAL_NED,
                                                         mask, n, e, d, 0, 0, 0, 0, 0, 0, yaw, 0)

    def raw(self, data: bytes):
        """Write raw bytes to the autopilot's address (as learned from its packets)."""
        self.conn.write(data)
