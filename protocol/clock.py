"""Simulation time shared by every process: sim seconds since mission start, at a speed factor.

The world announces the epoch (wall time of sim t = 0) and the speed factor; every process turns its
own wall clock into sim time with them, so no process steps another's clock. With speed 1 and
epoch 0 the clock is plain Unix time, which is what a real deployment uses.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

from protocol.errors import ConfigError


@dataclass(frozen=True, slots=True)
class SimClock:
    epoch_wall_s: float  # [s] wall time (time.time()) at sim t = 0
    speed: float = 1.0  # [-] sim seconds per wall second

    def __post_init__(self) -> None:
        if not (self.speed > 0.0 and self.speed <= 100.0):
            raise ConfigError(f"clock.speed: must be in (0, 100], got {self.speed}")

    def now_s(self) -> float:
        """Current sim time [s]."""
        return (time.time() - self.epoch_wall_s) * self.speed

    def wall_duration_s(self, sim_duration_s: float) -> float:
        """Wall seconds that `sim_duration_s` of sim time takes."""
        return sim_duration_s / self.speed

    def sleep_sim(self, sim_duration_s: float) -> None:
        """Block for `sim_duration_s` of sim time."""
        if sim_duration_s > 0.0:
            time.sleep(sim_duration_s / self.speed)

    def sleep_until(self, t_s: float) -> None:
        """Block until sim time reaches `t_s` (returns at once if it already has)."""
        self.sleep_sim(t_s - self.now_s())

    @staticmethod
    def starting_now(speed: float = 1.0, delay_wall_s: float = 0.0) -> SimClock:
        """A clock whose sim t = 0 is `delay_wall_s` wall seconds from now."""
        return SimClock(epoch_wall_s=time.time() + delay_wall_s, speed=speed)
