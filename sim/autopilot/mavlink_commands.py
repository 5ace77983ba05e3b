"""Commands in: COMMAND_LONG / COMMAND_INT, each answered with COMMAND_ACK.

ARM_DISARM 400, DO_SET_MODE 176, NAV_TAKEOFF 22, NAV_LAND 21 go to the core's flight modes;
REQUEST_MESSAGE 512 and SET_MESSAGE_INTERVAL 511 to the telemetry; every other command is acked
UNSUPPORTED. A parameter MAVLink leaves unused (NaN) reads as its default.
"""

from __future__ import annotations

import logging
import math

from sim.autopilot.config import AutopilotConfig
from sim.autopilot.core import AutopilotCore
from sim.autopilot.mavlink_link import MavlinkLink, mavlink
from sim.autopilot.mavlink_telemetry import Telemetry
from sim.autopilot.modes import CommandResult

_FORCE_DISARM_MAGIC = 21196  # ARM_DISARM param2: disarm even in the air (MAVLink's value)


class CommandService:
    """Carries out the commands addressed to one vehicle (the server checks the target)."""

    def __init__(
        self,
        core: AutopilotCore,
        link: MavlinkLink,
        cfg: AutopilotConfig,
        telemetry: Telemetry,
        logger: logging.LoggerAdapter | logging.Logger,
    ) -> None:
        self.core = core
        self.link = link
        self.cfg = cfg
        self.telemetry = telemetry
        self.mav = link.mav
        self.log = logger

    def on_command_long(self, msg) -> None:
        p = (msg.param1, msg.param2, msg.param3, msg.param4, msg.param5, msg.param6, msg.param7)
        self._command(msg, msg.command, p)

    def on_command_int(self, msg) -> None:
        p = (msg.param1, msg.param2, msg.param3, msg.param4, float(msg.x), float(msg.y), msg.z)
        self._command(msg, msg.command, p)

    def _ack(self, msg, command: int, result: CommandResult, reason: str = "") -> None:
        if result is not CommandResult.ACCEPTED or reason:
            self.log.info("command %d -> %s%s", command, result.name, f" ({reason})" if reason else "")
        self.mav.command_ack_send(command, result.value, 0, 0, msg.get_srcSystem(), msg.get_srcComponent())

    def _command(self, msg, command: int, p) -> None:
        if command == mavlink.MAV_CMD_REQUEST_MESSAGE:
            msg_id = _as_int(p[0], -1)
            sender = self.telemetry.sender_for(msg_id)
            if sender is None:
                self._ack(msg, command, CommandResult.UNSUPPORTED, f"message {msg_id} not available")
            else:
                self._ack(msg, command, CommandResult.ACCEPTED)  # the ack first, then the message
                sender()
            return
        if command == mavlink.MAV_CMD_SET_MESSAGE_INTERVAL:
            interval = p[1] if math.isfinite(p[1]) else 0.0
            result, why = self.telemetry.set_interval(_as_int(p[0], -1), interval)
        else:
            outcome = self._flight_command(command, p)
            if outcome is None:
                self.link.log_once(f"unsupported_cmd:{command}", logging.INFO, f"command {command} unsupported")
                result = CommandResult.UNSUPPORTED
                self.mav.command_ack_send(command, result.value, 0, 0, msg.get_srcSystem(), msg.get_srcComponent())
                return
            result, why = outcome
        self._ack(msg, command, result, why)

    def _flight_command(self, command: int, p) -> tuple[CommandResult, str] | None:
        """The core's answer to a flight command, or None if `command` is none we know."""
        core = self.core
        if command == mavlink.MAV_CMD_COMPONENT_ARM_DISARM:
            if _as_int(p[0]) == 1:
                return core.arm()
            if _as_int(p[0]) == 0:
                return core.disarm(force=_as_int(p[1]) == _FORCE_DISARM_MAGIC)
            return CommandResult.DENIED, f"param1 must be 0 or 1, got {p[0]}"
        if command == mavlink.MAV_CMD_DO_SET_MODE:
            if not _as_int(p[0]) & mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
                return CommandResult.DENIED, "only custom (PX4) modes are supported"
            return core.set_mode(_as_int(p[1]), _as_int(p[2]))
        if command == mavlink.MAV_CMD_NAV_TAKEOFF:
            alt_amsl = p[6]
            if math.isfinite(alt_amsl):
                ground = max(core.x[2], 0.0)
                return core.takeoff(alt_amsl - self.cfg.origin_alt_m - ground)
            return core.takeoff(None)
        if command == mavlink.MAV_CMD_NAV_LAND:
            return core.land()
        return None


def _as_int(value: float, default: int = 0) -> int:
    """A command parameter as an integer; NaN/inf (MAVLink's "unused") -> default."""
    return int(round(value)) if math.isfinite(value) else default
