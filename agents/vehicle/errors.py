"""Typed failures of the vehicle client: a result enum inside an exception naming its origin."""

from __future__ import annotations

from enum import Enum

from protocol.errors import FlockSightError


class FlightResult(Enum):
    """Why a vehicle request did not succeed (SUCCESS is never raised)."""

    SUCCESS = "success"
    DENIED = "denied"  # the autopilot refused (wrong state, no setpoint, in air, ...)
    TIMEOUT = "timeout"  # no answer, or the expected state was not reached in time
    NO_LINK = "no_link"  # no autopilot heard / the link is gone
    PORT_IN_USE = "port_in_use"  # another process is bound to the UDP port
    BUSY = "busy"  # the autopilot is busy with another request
    UNSUPPORTED = "unsupported"  # the autopilot does not support the request
    INVALID_ARGUMENT = "invalid_argument"  # a bad value was passed (NaN, wrong shape, ...)
    FAILED = "failed"  # anything else


class FlightError(FlockSightError):
    """A vehicle request failed. `result` says why, `origin` which call, `detail` the rest."""

    def __init__(self, result: FlightResult, origin: str, detail: str = "") -> None:
        super().__init__(f"{origin}: {result.value} {detail}".strip())
        self.result = result
        self.origin = origin
        self.detail = detail
