"""The agents' one setpoint type, world ENU: what a trajectory gives for an instant, what the
pilot streams and what the vehicle's offboard control sends (agents/vehicle/offboard.py).

A trajectory sample gives everything (`Setpoint(p_W, v_W, a_W, yaw_rad, yaw_rate_rad_s)`, numpy
vectors, built in the planner's inner loop without checks); a command from outside is built with
`position`, `velocity` or `pva`, which check their input and raise FlightError(INVALID_ARGUMENT).
The kind follows from what is given. The autopilot has its own setpoint on the far side of
MAVLink (sim/autopilot/controller.py: NaN for "not given", a time stamp and a jerk estimate),
which agents never import.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import Enum

import numpy as np

from agents.vehicle.errors import FlightError, FlightResult


class SetpointKind(Enum):
    POSITION = "position"
    VELOCITY = "velocity"
    PVA = "position_velocity_acceleration"


def _vec3(name: str, value) -> np.ndarray:
    try:
        arr = np.asarray(value, dtype=float).reshape(3)
    except (TypeError, ValueError):
        raise FlightError(FlightResult.INVALID_ARGUMENT, "setpoint", f"{name} must be 3 numbers") from None
    if not np.all(np.isfinite(arr)):
        raise FlightError(FlightResult.INVALID_ARGUMENT, "setpoint", f"{name} must be finite: {value}")
    return arr


@dataclass(frozen=True)
class Setpoint:
    p_W: np.ndarray | None = None  # [m] [frame ENU] position (None: not given)
    v_W: np.ndarray | None = None  # [m/s] [frame ENU] velocity
    a_W: np.ndarray | None = None  # [m/s^2] [frame ENU] acceleration (feed-forward)
    yaw_rad: float | None = None  # [rad] ENU heading (0 = east, counter-clockwise)
    yaw_rate_rad_s: float | None = None  # [rad/s] about world up (with a heading: its feed-forward)

    @property
    def kind(self) -> SetpointKind:
        if self.v_W is None:
            return SetpointKind.POSITION
        if self.p_W is None:
            return SetpointKind.VELOCITY
        return SetpointKind.PVA

    @staticmethod
    def _yaw(yaw_rad, yaw_rate_rad_s, both: bool = False):
        if yaw_rad is not None and yaw_rate_rad_s is not None and not both:
            raise FlightError(
                FlightResult.INVALID_ARGUMENT, "setpoint", "give yaw_rad or yaw_rate_rad_s, not both (both: pva only)"
            )
        for name, v in (("yaw_rad", yaw_rad), ("yaw_rate_rad_s", yaw_rate_rad_s)):
            if v is not None and not math.isfinite(v):
                raise FlightError(FlightResult.INVALID_ARGUMENT, "setpoint", f"{name} must be finite")
        return (None if yaw_rad is None else float(yaw_rad), None if yaw_rate_rad_s is None else float(yaw_rate_rad_s))

    @classmethod
    def position(cls, p_W, yaw_rad: float | None = None, yaw_rate_rad_s: float | None = None) -> Setpoint:
        y, r = cls._yaw(yaw_rad, yaw_rate_rad_s)
        return cls(p_W=_vec3("p_W", p_W), yaw_rad=y, yaw_rate_rad_s=r)

    @classmethod
    def velocity(cls, v_W, yaw_rad: float | None = None, yaw_rate_rad_s: float | None = None) -> Setpoint:
        y, r = cls._yaw(yaw_rad, yaw_rate_rad_s)
        return cls(v_W=_vec3("v_W", v_W), yaw_rad=y, yaw_rate_rad_s=r)

    @classmethod
    def pva(cls, p_W, v_W, a_W, yaw_rad: float | None = None, yaw_rate_rad_s: float | None = None) -> Setpoint:
        """A trajectory sample: with both a heading and a yaw rate, the rate is its feed-forward."""
        y, r = cls._yaw(yaw_rad, yaw_rate_rad_s, both=True)
        return cls(_vec3("p_W", p_W), _vec3("v_W", v_W), _vec3("a_W", a_W), y, r)
