"""The radio model: whether a drone's link to the GCS is open (pure, no I/O).

A link is open while the drone is within `d_max_m` of the GCS antenna and the straight segment
between them crosses no obstacle box (slab test), judged on ground-truth poses. A drone whose pose
is unknown or stale is treated as out of comm: the relay cannot place it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from protocol.errors import ConfigError
from protocol.geometry import OrientedBox, link_open


@dataclass(frozen=True, slots=True)
class RelayConfig:
    d_max_m: float = 50.0  # [m] radio range
    loss_prob: float = 0.0  # [-] chance a forwarded message is dropped anyway (tests)
    latency_s: float = 0.0  # [s] wall delay added to every forwarded message (tests)
    pose_timeout_s: float = 1.5  # [s] wall: a pose older than this closes the link

    def __post_init__(self) -> None:
        if not self.d_max_m > 0:
            raise ConfigError(f"relay.d_max_m: must be > 0, got {self.d_max_m}")
        if not 0.0 <= self.loss_prob <= 1.0:
            raise ConfigError(f"relay.loss_prob: must be in [0, 1], got {self.loss_prob}")
        if not 0.0 <= self.latency_s <= 10.0:
            raise ConfigError(f"relay.latency_s: must be in [0, 10], got {self.latency_s}")
        if not self.pose_timeout_s > 0:
            raise ConfigError(f"relay.pose_timeout_s: must be > 0, got {self.pose_timeout_s}")


class LinkGate:
    """Per-drone gate state from the latest ground-truth pose, re-judged when a pose arrives."""

    def __init__(self, antenna_W: np.ndarray, boxes: list[OrientedBox], cfg: RelayConfig) -> None:
        self._antenna_W = np.asarray(antenna_W, float)
        self._boxes = boxes
        self._cfg = cfg
        self._open: dict[str, tuple[bool, float]] = {}  # drone id -> (open, wall time of pose)

    def update_pose(self, drone_id: str, p_W: np.ndarray, wall_s: float) -> None:
        self._open[drone_id] = (link_open(p_W, self._antenna_W, self._boxes, self._cfg.d_max_m), wall_s)

    def is_open(self, drone_id: str, wall_s: float) -> bool:
        state = self._open.get(drone_id)
        if state is None:
            return False
        is_open, seen_s = state
        return is_open and wall_s - seen_s <= self._cfg.pose_timeout_s

    def known_drones(self) -> list[str]:
        return sorted(self._open)
