"""The exception types every FlockSight package raises; each message names what was wrong."""


class FlockSightError(Exception):
    """Base of every error FlockSight raises on purpose."""


class ConfigError(FlockSightError):
    """A config, scenario or argument is invalid; the message names the field."""


class DecodeError(FlockSightError):
    """A received message was rejected; `reason` is a short machine-friendly tag."""

    def __init__(self, reason: str, detail: str = "") -> None:
        super().__init__(f"{reason}: {detail}" if detail else reason)
        self.reason = reason
        self.detail = detail
