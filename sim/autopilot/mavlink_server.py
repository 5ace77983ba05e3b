"""The autopilot's MAVLink behaviour: commands, parameters, setpoints in; telemetry out.

Exactly what the real MAVSDK client needs from a PX4 (see FACTS.md, shared with the team). The
server routes each received message to its family and owns none of them:

- COMMAND_LONG / COMMAND_INT: `sim.autopilot.mavlink_commands`;
- SET_POSITION_TARGET_LOCAL_NED: `sim.autopilot.mavlink_setpoints`, then the core's offboard input;
- PARAM_REQUEST_READ / PARAM_REQUEST_LIST / PARAM_SET: `sim.autopilot.mavlink_params`;
- TIMESYNC and PING are answered here; a HEARTBEAT only marks the peer alive (the link does that);
- telemetry out (HEARTBEAT, position, attitude, status streams): `sim.autopilot.mavlink_telemetry`.

All MAVLink time fields carry SIM time. NED/FRD conversion goes through protocol.frames only.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable

from sim.autopilot.config import AutopilotConfig
from sim.autopilot.core import AutopilotCore
from sim.autopilot.mavlink_commands import CommandService
from sim.autopilot.mavlink_link import MavlinkLink
from sim.autopilot.mavlink_params import ParamService
from sim.autopilot.mavlink_setpoints import decode_position_target
from sim.autopilot.mavlink_telemetry import Telemetry

log = logging.getLogger(__name__)

TICK_MARK = "tick"  # NAMED_VALUE_INT name of the agents' lockstep mark (agents/vehicle/offboard.py)


class MavlinkServer:
    """Speaks for one `AutopilotCore` over one `MavlinkLink`. Call `handle` and `send_due`."""

    def __init__(
        self,
        core: AutopilotCore,
        link: MavlinkLink,
        cfg: AutopilotConfig,
        logger: logging.LoggerAdapter | logging.Logger | None = None,
        schedule_clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.core = core
        self.link = link
        self.cfg = cfg
        self.mav = link.mav
        self.log = logger or log
        self.telemetry = Telemetry(core, link, cfg, schedule_clock)
        commands = CommandService(core, link, cfg, self.telemetry, self.log)
        params = ParamService(core, link, self.log)
        # kind -> (handler, whether it is addressed: then it must name us or everyone)
        self._handlers: dict[str, tuple[Callable[[object], None], bool] | None] = {
            "COMMAND_LONG": (commands.on_command_long, True),
            "COMMAND_INT": (commands.on_command_int, True),
            "SET_POSITION_TARGET_LOCAL_NED": (self._on_position_target, True),
            "PARAM_REQUEST_READ": (params.on_request_read, True),
            "PARAM_REQUEST_LIST": (params.on_request_list, True),
            "PARAM_SET": (params.on_set, True),
            "TIMESYNC": (self._on_timesync, False),
            "PING": (self._on_ping, False),
            "HEARTBEAT": None,  # only marks the peer alive (done by the link)
            "NAMED_VALUE_INT": (self._on_named_int, False),
        }
        # Under the lockstep: the sim ms of the last tick whose setpoints the agent has marked
        # sent (NAMED_VALUE_INT "tick"), None while it does not stream (none yet, or it ended).
        self.marked_tick_ms: int | None = None

    # ---- receiving -----------------------------------------------------------------------
    def handle(self, msgs) -> None:
        """Act on received messages at the core's current time; a bad one is logged once."""
        for msg in msgs:
            kind = msg.get_type()
            if kind not in self._handlers:
                self.link.log_once(f"ignored:{kind}", logging.INFO, f"ignoring unexpected {kind}")
                continue
            entry = self._handlers[kind]
            if entry is None:
                continue
            handler, addressed = entry
            try:
                if not addressed or self._for_us(msg):
                    handler(msg)
            except Exception as exc:  # a malformed field must never stop the autopilot
                self.link.log_once(f"handler_error:{kind}", logging.WARNING, f"could not handle {kind}: {exc!r}")
        self.notify_changes()

    def _for_us(self, msg) -> bool:
        ts = getattr(msg, "target_system", 0)
        tc = getattr(msg, "target_component", 0)
        return ts in (0, self.link.sysid) and tc in (0, 1)

    def _on_position_target(self, msg) -> None:
        sp = decode_position_target(msg, self.core.t_s, self.link.log_once)
        if sp is not None:
            self.core.offboard_setpoint(sp)

    def _on_named_int(self, msg) -> None:
        name = msg.name.decode(errors="replace") if isinstance(msg.name, bytes) else str(msg.name)
        if name.rstrip("\x00") == TICK_MARK:
            self.marked_tick_ms = None if msg.value < 0 else int(msg.value)

    def _on_ping(self, msg) -> None:
        if msg.target_system == 0:  # a request (replies name their target)
            self.mav.ping_send(msg.time_usec, msg.seq, msg.get_srcSystem(), msg.get_srcComponent())

    def _on_timesync(self, msg) -> None:
        if msg.tc1 == 0:
            self.mav.timesync_send(int(max(self.core.t_s, 0.0) * 1e9), msg.ts1)

    # ---- sending -------------------------------------------------------------------------
    def next_due(self) -> float:
        """Wall time (time.monotonic) of the next scheduled message."""
        return self.telemetry.next_due()

    def send_due(self, now_wall: float) -> None:
        self.telemetry.send_due(now_wall)

    def notify_changes(self) -> None:
        """HEARTBEAT at once on an arm/mode change; EXTENDED_SYS_STATE on a landed change."""
        self.telemetry.notify_changes()

    def send_heartbeat(self) -> None:
        self.telemetry.send_heartbeat()
