"""MAVSDK plumbing shared by the vehicle modules: quiet logging and result translation.

The only module that maps MAVSDK result codes onto `FlightResult` (translate once, here).
"""

from __future__ import annotations

import logging
import threading

from mavsdk import log_subscribe
from mavsdk.plugins.action.action import ActionError, ActionResult
from mavsdk.plugins.offboard.offboard import OffboardError, OffboardResult

from agents.vehicle.errors import FlightError, FlightResult

log = logging.getLogger("agents.vehicle.mavsdk")

_log_lock = threading.Lock()
_log_installed = False


def silence_mavsdk_log() -> None:
    """Route MAVSDK's own log into Python logging at DEBUG (warnings and errors at DEBUG too,
    since MAVSDK is chatty about normal events); called once per process."""
    global _log_installed
    with _log_lock:
        if _log_installed:
            return

        def _on_log(level, message, file, line) -> bool:
            if log.isEnabledFor(logging.DEBUG):
                log.debug("mavsdk %s: %s", level.name, message)
            return True  # suppress MAVSDK's own printing

        log_subscribe(_on_log)
        _log_installed = True


_ACTION = {
    ActionResult.SUCCESS: FlightResult.SUCCESS,
    ActionResult.NO_SYSTEM: FlightResult.NO_LINK,
    ActionResult.CONNECTION_ERROR: FlightResult.NO_LINK,
    ActionResult.BUSY: FlightResult.BUSY,
    ActionResult.COMMAND_DENIED: FlightResult.DENIED,
    ActionResult.COMMAND_DENIED_LANDED_STATE_UNKNOWN: FlightResult.DENIED,
    ActionResult.COMMAND_DENIED_NOT_LANDED: FlightResult.DENIED,
    ActionResult.TIMEOUT: FlightResult.TIMEOUT,
    ActionResult.UNSUPPORTED: FlightResult.UNSUPPORTED,
    ActionResult.PARAMETER_ERROR: FlightResult.INVALID_ARGUMENT,
    ActionResult.INVALID_ARGUMENT: FlightResult.INVALID_ARGUMENT,
}

_OFFBOARD = {
    OffboardResult.SUCCESS: FlightResult.SUCCESS,
    OffboardResult.NO_SYSTEM: FlightResult.NO_LINK,
    OffboardResult.CONNECTION_ERROR: FlightResult.NO_LINK,
    OffboardResult.BUSY: FlightResult.BUSY,
    OffboardResult.COMMAND_DENIED: FlightResult.DENIED,
    OffboardResult.TIMEOUT: FlightResult.TIMEOUT,
    OffboardResult.NO_SETPOINT_SET: FlightResult.DENIED,
}


def flight_result(result) -> FlightResult:
    """FlightResult for an ActionResult or OffboardResult."""
    if isinstance(result, ActionResult):
        return _ACTION.get(result, FlightResult.FAILED)
    if isinstance(result, OffboardResult):
        return _OFFBOARD.get(result, FlightResult.FAILED)
    return FlightResult.FAILED


def call(origin: str, fn, *args):
    """Run a blocking MAVSDK call; raise FlightError(result, origin) if it fails."""
    try:
        return fn(*args)
    except (ActionError, OffboardError) as exc:
        raise FlightError(flight_result(exc.result), origin, exc.result.name) from None
