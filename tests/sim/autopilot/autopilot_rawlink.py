"""A bare pymavlink ground station for protocol-level tests (no MAVSDK in between).

RawLink.listening()      listens on a port of its own (bound now, kept): start the autopilot
                         with --mavlink-port link.port (the PX4 convention)
RawLink.to(ap.port)      talks to an autopilot that listens (--mavlink-listen 0)
"""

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
    def __init__(self, url: str, sysid: int = 1):
        self.sysid = sysid
        self.conn = mavutil.mavlink_connection(url, source_system=245, source_component=190, dialect="common")

    @classmethod
    def listening(cls, sysid: int = 1) -> "RawLink":
        """Listen on a free port it binds itself (0: the OS picks it), read back from `port`."""
        return cls("udpin:127.0.0.1:0", sysid)

    @classmethod
    def to(cls, autopilot_port: int, sysid: int = 1) -> "RawLink":
        """Send to an autopilot listening on `autopilot_port`; the first heartbeat tells it our address."""
        link = cls(f"udpout:127.0.0.1:{autopilot_port}", sysid)
        link.send_heartbeat()
        return link

    @property
    def port(self) -> int:
        return self.conn.port.getsockname()[1]

    def close(self):
        self.conn.close()

    def recv(self, kind, timeout_s=3.0, cond=None):
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            msg = self.conn.recv_match(type=kind, blocking=True, timeout=0.05)
            if msg is not None and (cond is None or cond(msg)):
                return msg
        return None

    def recv_counting(self, kind, count_kind, timeout_s=3.0, cond=None):
        """(the first `kind` message meeting `cond`, how many `count_kind` messages came before it)."""
        deadline = time.monotonic() + timeout_s
        seen = 0
        while time.monotonic() < deadline:
            msg = self.conn.recv_match(type=[kind, count_kind], blocking=True, timeout=0.05)
            if msg is None:
                continue
            if msg.get_type() == kind and (cond is None or cond(msg)):
                return msg, seen
            if msg.get_type() == count_kind:
                seen += 1
        return None, seen

    def drain(self):
        """Drop everything already received, so the next recv is fresh."""
        while self.conn.recv_match(blocking=False) is not None:
            pass

    def heartbeat(self, timeout_s=3.0):
        return self.recv("HEARTBEAT", timeout_s)

    def send_heartbeat(self):
        self.conn.mav.heartbeat_send(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)

    def sim_time_s(self, timeout_s=3.0) -> float:
        """The autopilot's sim time when it handled a TIMESYNC sent now: later than everything we
        sent before (one socket, handled in order), earlier than everything we send after."""
        ts1 = time.monotonic_ns()
        self.conn.mav.timesync_send(0, ts1)
        reply = self.recv("TIMESYNC", timeout_s, lambda m: m.ts1 == ts1 and m.tc1 != 0)
        assert reply is not None, "no TIMESYNC reply"
        return reply.tc1 / 1e9

    def command(self, cmd, *params, timeout_s=2.0):
        p = list(params) + [0.0] * (7 - len(params))
        self.conn.mav.command_long_send(self.sysid, 1, cmd, 0, *p)
        return self.recv("COMMAND_ACK", timeout_s, lambda m: m.command == cmd)

    def set_mode(self, main, sub):
        return self.command(mavlink.MAV_CMD_DO_SET_MODE, mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, main, sub)

    def setpoint_position_ned(self, n, e, d, yaw=0.0, mask=0x09F8):
        self.conn.mav.set_position_target_local_ned_send(
            0, self.sysid, 1, mavlink.MAV_FRAME_LOCAL_NED, mask, n, e, d, 0, 0, 0, 0, 0, 0, yaw, 0
        )

    def raw(self, data: bytes):
        """Write raw bytes to the autopilot's address (as learned from its packets)."""
        self.conn.write(data)
