"""Typed configuration of one autopilot process, loadable from a JSON or TOML file."""

from __future__ import annotations

import dataclasses
import json
import math
import tomllib
import typing
import zlib
from dataclasses import dataclass, field
from enum import Enum
from pathlib import Path

from protocol.errors import ConfigError
from sim.autopilot.battery import BatteryParams
from sim.autopilot.controller import ControllerGains
from sim.autopilot.dynamics import GustParams, VehicleModel, VehicleParams
from sim.autopilot.modes import ModeTimings
from sim.autopilot.params import ParamStore


def gust_seed_for(run_seed: int, drone_id: str) -> int:
    """The gust generator's seed of one drone in a run seeded `run_seed`: stable across runs and
    hosts (crc32, not Python's salted hash), different per drone, so no two drones share gusts."""
    return zlib.crc32(f"{run_seed}/{drone_id}".encode())


@dataclass(frozen=True, slots=True)
class AutopilotConfig:
    """Everything one autopilot needs. Frames: world ENU; the MAVLink side converts to NED.

    The MAVLink local frame (LOCAL_POSITION_NED) is the world frame itself (origin = world
    origin), so every drone's telemetry is directly comparable; GLOBAL_POSITION_INT places the
    world origin at (origin_lat_deg, origin_lon_deg, origin_alt_m). HOME_POSITION is the start
    point.
    """

    mavlink_port: int = 14540  # [-] UDP port the client listens on (udpin://127.0.0.1:P)
    # [-] if set: bind this UDP port instead (0: any free one) and answer whoever talks to it
    # (the client sends to it: udpout://127.0.0.1:P); mavlink_port is then unused
    mavlink_listen_port: int | None = None
    drone_id: str = "drone-1"  # [-] stable id, used in log lines
    sysid: int = 1  # [-] MAVLink system id (component id is always 1)
    host: str = "127.0.0.1"  # [-] where the client listens
    model: VehicleModel = VehicleModel.RIGID_BODY_6DOF
    start_W: tuple[float, float, float] = (0.0, 0.0, 0.0)  # [m] world ENU start (and home)
    yaw_rad: float = 0.0  # [rad] ENU start heading (0 = east)
    origin_lat_deg: float = 47.397742  # [deg] geodetic latitude of the world origin
    origin_lon_deg: float = 8.545594  # [deg] geodetic longitude of the world origin
    origin_alt_m: float = 488.0  # [m] AMSL altitude of the world origin
    physics_rate_hz: float = 200.0  # [Hz] sim-time physics + attitude-control rate (>= 200)
    outer_loop_divisor: int = 2  # [-] modes + position loop run every N-th physics step
    telemetry_rate_hz: float = 50.0  # [Hz] wall rate of position/attitude telemetry
    state_rate_hz: float = 50.0  # [Hz] wall rate of the on_state callback
    vehicle: VehicleParams = field(default_factory=VehicleParams)
    gains: ControllerGains = field(default_factory=ControllerGains)
    timings: ModeTimings = field(default_factory=ModeTimings)
    battery: BatteryParams = field(default_factory=BatteryParams)
    gusts: GustParams = field(default_factory=GustParams)
    gust_seed: int = 0  # [-] seed of the gust generator
    params: tuple[tuple[str, float], ...] = ()  # [-] MAVLink parameter overrides (name, value)

    def __post_init__(self) -> None:
        if not 1 <= self.mavlink_port <= 65535:
            raise ConfigError(f"autopilot.mavlink_port: must be in [1, 65535], got {self.mavlink_port}")
        if self.mavlink_listen_port is not None and (
            isinstance(self.mavlink_listen_port, bool)
            or not isinstance(self.mavlink_listen_port, int)
            or not 0 <= self.mavlink_listen_port <= 65535
        ):
            raise ConfigError(
                f"autopilot.mavlink_listen_port: must be an integer in [0, 65535], got {self.mavlink_listen_port!r}"
            )
        if not 1 <= self.sysid <= 254:
            raise ConfigError(f"autopilot.sysid: must be in [1, 254], got {self.sysid}")
        if not self.drone_id or len(self.drone_id) > 64:
            raise ConfigError(f"autopilot.drone_id: must be 1-64 characters, got {self.drone_id!r}")
        if not isinstance(self.model, VehicleModel):
            raise ConfigError(f"autopilot.model: must be a VehicleModel, got {self.model!r}")
        if len(self.start_W) != 3 or not all(math.isfinite(c) for c in self.start_W):
            raise ConfigError(f"autopilot.start_W: three finite values, got {self.start_W}")
        if self.start_W[2] < 0.0:
            raise ConfigError(f"autopilot.start_W: z must be >= 0 (the floor), got {self.start_W[2]}")
        if not math.isfinite(self.yaw_rad):
            raise ConfigError(f"autopilot.yaw_rad: must be finite, got {self.yaw_rad}")
        if not -90.0 < self.origin_lat_deg < 90.0:
            raise ConfigError(f"autopilot.origin_lat_deg: must be in (-90, 90), got {self.origin_lat_deg}")
        if not -180.0 <= self.origin_lon_deg <= 180.0:
            raise ConfigError(f"autopilot.origin_lon_deg: must be in [-180, 180], got {self.origin_lon_deg}")
        if not math.isfinite(self.origin_alt_m):
            raise ConfigError(f"autopilot.origin_alt_m: must be finite, got {self.origin_alt_m}")
        if not 200.0 <= self.physics_rate_hz <= 2000.0:
            raise ConfigError(f"autopilot.physics_rate_hz: must be in [200, 2000], got {self.physics_rate_hz}")
        if not (isinstance(self.outer_loop_divisor, int) and 1 <= self.outer_loop_divisor <= 10):
            raise ConfigError(
                f"autopilot.outer_loop_divisor: must be an integer in [1, 10], got {self.outer_loop_divisor}"
            )
        if not 1.0 <= self.telemetry_rate_hz <= 200.0:
            raise ConfigError(f"autopilot.telemetry_rate_hz: must be in [1, 200], got {self.telemetry_rate_hz}")
        if not 1.0 <= self.state_rate_hz <= 500.0:
            raise ConfigError(f"autopilot.state_rate_hz: must be in [1, 500], got {self.state_rate_hz}")
        try:
            ParamStore(dict(self.params))
        except ValueError as exc:
            raise ConfigError(f"autopilot.params: {exc}") from None

    @classmethod
    def from_dict(cls, data: typing.Mapping[str, typing.Any]) -> AutopilotConfig:
        """Build from plain data (nested tables for vehicle/gains/timings/battery/gusts; `params`
        as a table {NAME: value}). Unknown keys and wrong types raise ConfigError naming them."""
        return _build(cls, data, "autopilot")

    @classmethod
    def from_file(cls, path: str | Path) -> AutopilotConfig:
        """Load a .json or .toml file (see `from_dict`)."""
        path = Path(path)
        try:
            text = path.read_text(encoding="utf-8")
            data = tomllib.loads(text) if path.suffix == ".toml" else json.loads(text)
        except (OSError, ValueError) as exc:
            raise ConfigError(f"autopilot config {path}: {exc}") from None
        if not isinstance(data, dict):
            raise ConfigError(f"autopilot config {path}: top level must be a table")
        return cls.from_dict(data)


def _build(cls, data, prefix: str):
    if not isinstance(data, typing.Mapping):
        raise ConfigError(f"{prefix}: must be a table, got {type(data).__name__}")
    hints = typing.get_type_hints(cls)
    names = {f.name for f in dataclasses.fields(cls)}
    kwargs = {}
    for key, value in data.items():
        if key not in names:
            raise ConfigError(f"{prefix}.{key}: unknown key")
        kwargs[key] = _convert(hints[key], value, f"{prefix}.{key}")
    try:
        return cls(**kwargs)
    except TypeError as exc:
        raise ConfigError(f"{prefix}: {exc}") from None


def _convert(tp, value, name: str):
    origin = typing.get_origin(tp)
    if dataclasses.is_dataclass(tp):
        return _build(tp, value, name)
    if isinstance(tp, type) and issubclass(tp, Enum):
        try:
            return tp(value)
        except ValueError:
            raise ConfigError(f"{name}: must be one of {[m.value for m in tp]}, got {value!r}") from None
    if origin is tuple:
        args = typing.get_args(tp)
        if isinstance(value, typing.Mapping):  # params = {NAME = value}
            value = list(value.items())
        if not isinstance(value, (list, tuple)):
            raise ConfigError(f"{name}: must be a list, got {value!r}")
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(_convert(args[0], v, f"{name}[{i}]") for i, v in enumerate(value))
        if len(args) != len(value):
            raise ConfigError(f"{name}: must have {len(args)} values, got {len(value)}")
        return tuple(_convert(a, v, f"{name}[{i}]") for i, (a, v) in enumerate(zip(args, value)))
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(f"{name}: must be a number, got {value!r}")
        return float(value)
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(f"{name}: must be an integer, got {value!r}")
        return value
    if tp is str:
        if not isinstance(value, str):
            raise ConfigError(f"{name}: must be a string, got {value!r}")
        return value
    return value
