"""Battery: a simple 4S LiPo drained by the thrust the rotors make. Pure.

Current is idle draw plus a term that grows with thrust^1.5 (rotor power ~ T^1.5), scaled so the
x500 class hovers at about `hover_current_a`. Voltage falls linearly with the charge used.
Good enough for plausible telemetry and a "remaining" that moves; not a cell model.
"""

from __future__ import annotations

from dataclasses import dataclass

from protocol.errors import ConfigError


@dataclass(frozen=True, slots=True)
class BatteryParams:
    capacity_mah: float = 5000.0  # [mAh]
    cells: int = 4  # [-]
    cell_full_v: float = 4.15  # [V]
    cell_empty_v: float = 3.5  # [V]
    idle_current_a: float = 0.8  # [A] avionics, armed or not
    hover_current_a: float = 16.0  # [A] at hover thrust

    def __post_init__(self) -> None:
        if not self.capacity_mah > 0.0:
            raise ConfigError(f"battery.capacity_mah: must be > 0, got {self.capacity_mah}")
        if not 1 <= self.cells <= 14:
            raise ConfigError(f"battery.cells: must be in [1, 14], got {self.cells}")
        if not 0.0 < self.cell_empty_v < self.cell_full_v:
            raise ConfigError("battery.cell_empty_v: must be > 0 and below cell_full_v")
        if not (self.idle_current_a >= 0.0 and self.hover_current_a >= 0.0):
            raise ConfigError("battery.hover_current_a: currents must be >= 0")


@dataclass(frozen=True, slots=True)
class BatteryState:
    consumed_mah: float = 0.0  # [mAh]
    current_a: float = 0.0  # [A] latest draw

    def remaining(self, params: BatteryParams) -> float:
        """Remaining charge fraction in [0, 1]."""
        return min(max(1.0 - self.consumed_mah / params.capacity_mah, 0.0), 1.0)

    def voltage_v(self, params: BatteryParams) -> float:
        r = self.remaining(params)
        return params.cells * (params.cell_empty_v + r * (params.cell_full_v - params.cell_empty_v))


def drain(
    state: BatteryState, thrust_n: float, hover_thrust_n: float, dt_s: float, params: BatteryParams
) -> BatteryState:
    """Battery state after `dt_s` seconds at `thrust_n` of collective thrust."""
    ratio = max(thrust_n, 0.0) / hover_thrust_n
    current = params.idle_current_a + params.hover_current_a * ratio**1.5
    return BatteryState(consumed_mah=state.consumed_mah + current * dt_s / 3.6, current_a=current)
