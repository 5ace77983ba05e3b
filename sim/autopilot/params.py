"""Flight parameters exposed over the MAVLink parameter protocol (PX4 names). Pure.

Each parameter has a type, default, unit and bounds, like PX4's parameter YAML. `ParamStore.set`
refuses out-of-range values (the MAVLink reply then carries the unchanged value, which is how the
protocol reports a failed set). Indices are stable: the declaration order below.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import Enum


class ParamType(Enum):
    """MAVLink MAV_PARAM_TYPE values used here."""

    INT32 = 6
    REAL32 = 9


@dataclass(frozen=True, slots=True)
class ParamSpec:
    name: str  # [-] at most 16 characters (MAVLink param_id)
    type: ParamType
    default: float
    min: float
    max: float
    unit: str
    description: str


PARAM_SPECS: tuple[ParamSpec, ...] = (
    ParamSpec("MIS_TAKEOFF_ALT", ParamType.REAL32, 2.5, 0.5, 100.0, "m", "Take-off altitude above the take-off point"),
    ParamSpec("MPC_TKO_SPEED", ParamType.REAL32, 1.5, 0.3, 5.0, "m/s", "Take-off climb rate"),
    ParamSpec("MPC_LAND_SPEED", ParamType.REAL32, 0.7, 0.2, 3.0, "m/s", "Landing descent rate below MPC_LAND_ALT1"),
    ParamSpec(
        "MPC_LAND_ALT1",
        ParamType.REAL32,
        5.0,
        0.0,
        100.0,
        "m",
        "Below this height the landing descends at MPC_LAND_SPEED",
    ),
    ParamSpec("MPC_Z_V_AUTO_DN", ParamType.REAL32, 1.5, 0.3, 5.0, "m/s", "Landing descent rate above MPC_LAND_ALT1"),
    ParamSpec(
        "MPC_XY_VEL_MAX", ParamType.REAL32, 8.0, 0.5, 15.0, "m/s", "Horizontal speed the position feedback may command"
    ),
    ParamSpec(
        "MPC_Z_VEL_MAX_UP", ParamType.REAL32, 3.0, 0.5, 8.0, "m/s", "Climb rate the position feedback may command"
    ),
    ParamSpec(
        "MPC_Z_VEL_MAX_DN", ParamType.REAL32, 1.5, 0.5, 4.0, "m/s", "Descent rate the position feedback may command"
    ),
    ParamSpec("MPC_TILTMAX_AIR", ParamType.REAL32, 45.0, 10.0, 60.0, "deg", "Maximum tilt in flight"),
    ParamSpec(
        "COM_DISARM_LAND", ParamType.REAL32, 2.0, -1.0, 20.0, "s", "Auto-disarm this long after landing; < 0 disables"
    ),
    ParamSpec(
        "COM_OF_LOSS_T",
        ParamType.REAL32,
        1.0,
        0.1,
        10.0,
        "s",
        "Offboard setpoint loss time before falling back to hold",
    ),
    ParamSpec("RTL_RETURN_ALT", ParamType.REAL32, 15.0, 0.0, 200.0, "m", "Return-to-launch altitude above home"),
    ParamSpec("SYS_HITL", ParamType.INT32, 0, 0, 0, "-", "Hardware in the loop (always 0 here)"),
)

_BY_NAME = {spec.name: (i, spec) for i, spec in enumerate(PARAM_SPECS)}


class ParamStore:
    """Current parameter values, by name; starts at the defaults."""

    __slots__ = ("_values", "version")

    def __init__(self, overrides: dict[str, float] | None = None) -> None:
        self._values = {spec.name: float(spec.default) for spec in PARAM_SPECS}
        self.version = 0  # bumped on every successful set, so users can cache derived values
        for name, value in (overrides or {}).items():
            if not self.set(name, value):
                raise ValueError(f"param {name}: unknown or out of range: {value}")

    def __len__(self) -> int:
        return len(PARAM_SPECS)

    def get(self, name: str) -> float:
        return self._values[name]

    def spec(self, name: str) -> ParamSpec | None:
        entry = _BY_NAME.get(name)
        return entry[1] if entry else None

    def index(self, name: str) -> int:
        return _BY_NAME[name][0]

    def by_index(self, index: int) -> ParamSpec | None:
        return PARAM_SPECS[index] if 0 <= index < len(PARAM_SPECS) else None

    def set(self, name: str, value: float) -> bool:
        """Set `name` to `value`; False (and unchanged) if unknown, not finite or out of range."""
        entry = _BY_NAME.get(name)
        if entry is None:
            return False
        spec = entry[1]
        value = float(value)
        if not (value == value) or not spec.min <= value <= spec.max:
            return False
        if spec.type is ParamType.INT32:
            if value != int(value):
                return False
        self._values[name] = value
        self.version += 1
        return True
