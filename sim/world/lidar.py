"""The explorers' spinning 3-D LiDAR (pure): rays cast against the structure's boxes and the ground.

    cfg = LidarConfig()                                  # 360 deg x +-20 deg, 32 rings, 10 Hz, 0.1-100 m
    scan = lidar_scan(cfg, boxes, p_W, q_BW, rng)        # the returns of one revolution
    scan.points_S                                        # (N, 3) [m] in the sensor frame

The sensor sits at the body origin, aligned with the body axes (FLU: x forward, z up), so a
return's sensor-frame coordinates are its body-frame ones. One revolution is taken at one pose (at
10 Hz a drone at 15 m/s moves 1.5 m in a revolution; motion distortion is not modelled). Each ray
is a segment from the sensor out to the maximum range; its first contact with a box or the ground
plane (z = 0) is the return, if it lies beyond the minimum range. Range noise, Gaussian along
the ray, comes from the caller's generator (seeded per run), so a seed gives the same scans.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from protocol.geometry import OrientedBox, quat_to_rot


@dataclass(frozen=True, slots=True)
class LidarConfig:
    rings: int = 32  # [-] beams stacked in elevation
    elevation_min_deg: float = -20.0  # [deg] lowest beam
    elevation_max_deg: float = 20.0  # [deg] highest beam
    azimuth_step_deg: float = 1.0  # [deg] between two firings of a beam over the 360 deg turn
    rate_hz: float = 10.0  # [Hz] revolutions per second
    range_min_m: float = 0.1  # [m] nearer returns are dropped (the sensor's own housing)
    range_max_m: float = 100.0  # [m]
    range_noise_m: float = 0.0  # [m] standard deviation of each return's range

    def validate(self) -> None:
        """Raises ValueError, in one line, for a configuration no sensor could have."""
        if self.rings < 1:
            raise ValueError(f"lidar rings: must be >= 1, got {self.rings}")
        if not -90.0 <= self.elevation_min_deg <= self.elevation_max_deg <= 90.0:
            lo, hi = self.elevation_min_deg, self.elevation_max_deg
            raise ValueError(f"lidar elevations: need -90 <= min <= max <= 90 deg, got {lo}..{hi}")
        if not 0.0 < self.azimuth_step_deg <= 360.0:
            raise ValueError(f"lidar azimuth step: must be in (0, 360] deg, got {self.azimuth_step_deg}")
        if not 0.0 < self.rate_hz:
            raise ValueError(f"lidar rate: must be > 0 Hz, got {self.rate_hz}")
        if not 0.0 <= self.range_min_m < self.range_max_m:
            raise ValueError(f"lidar ranges: need 0 <= min < max, got {self.range_min_m}..{self.range_max_m} m")
        if not self.range_noise_m >= 0.0:
            raise ValueError(f"lidar range noise: must be >= 0 m, got {self.range_noise_m}")


@dataclass(frozen=True, slots=True)
class LidarScan:
    points_S: np.ndarray  # [m] (N, 3) returns in the sensor frame
    p_W: np.ndarray  # [m] [frame ENU] the sensor's position
    q_BW: np.ndarray  # [-] its attitude, scalar-first, body -> world
    rays: int  # [-] rays cast (returns and misses)


def ray_directions(cfg: LidarConfig) -> np.ndarray:
    """Unit vectors (rings * columns, 3) of one revolution in the sensor frame, ring by ring."""
    return _directions(cfg.rings, cfg.elevation_min_deg, cfg.elevation_max_deg, cfg.azimuth_step_deg).copy()


@lru_cache(maxsize=8)
def _directions(rings: int, el_min_deg: float, el_max_deg: float, az_step_deg: float) -> np.ndarray:
    el = np.radians(np.linspace(el_min_deg, el_max_deg, rings) if rings > 1 else np.array([el_min_deg]))
    az = np.radians(np.arange(0.0, 360.0 - 1e-9, az_step_deg))
    el_g, az_g = np.meshgrid(el, az, indexing="ij")
    cos_el = np.cos(el_g)
    dirs = np.stack([cos_el * np.cos(az_g), cos_el * np.sin(az_g), np.sin(el_g)], axis=-1).reshape(-1, 3)
    dirs.setflags(write=False)  # (cached: shared by every scan)
    return dirs


def lidar_scan(
    cfg: LidarConfig,
    boxes: Sequence[OrientedBox],
    p_W: np.ndarray,
    q_BW: np.ndarray,
    rng: np.random.Generator | None = None,
) -> LidarScan:
    """One revolution's returns from (p_W, q_BW): the nearest box or ground contact of each ray."""
    p = np.asarray(p_W, float).reshape(3)
    R_BW = quat_to_rot(q_BW)  # body -> world
    dirs_S = _directions(cfg.rings, cfg.elevation_min_deg, cfg.elevation_max_deg, cfg.azimuth_step_deg)
    dirs_W = dirs_S @ R_BW.T
    ends_W = p + cfg.range_max_m * dirs_W
    first = np.full(len(dirs_S), np.inf)  # fraction of the maximum range
    for box in boxes:
        near = _rays_towards(box, p, dirs_W, cfg.range_max_m)
        if near.any():
            first[near] = np.minimum(first[near], box.segments_entry(p, ends_W[near]))
    down = dirs_W[:, 2] < -1e-12
    ground = np.full(len(dirs_S), np.inf)
    ground[down] = -p[2] / (cfg.range_max_m * dirs_W[down, 2])  # z = 0
    first = np.minimum(first, np.where(ground >= 0.0, ground, np.inf))
    ranges = first * cfg.range_max_m
    hit = np.isfinite(ranges) & (ranges >= cfg.range_min_m) & (ranges <= cfg.range_max_m)
    r = ranges[hit]
    if cfg.range_noise_m > 0.0 and rng is not None:
        r = np.maximum(r + rng.normal(0.0, cfg.range_noise_m, r.shape), 0.0)
    return LidarScan(dirs_S[hit] * r[:, None], p.copy(), np.asarray(q_BW, float).copy(), len(dirs_S))


def _rays_towards(box: OrientedBox, p_W: np.ndarray, dirs_W: np.ndarray, range_m: float) -> np.ndarray:
    """Which rays can meet the box: those inside the cone round it from p_W that holds its
    bounding sphere (the slab test, exact, is then run on those only)."""
    to_c = box.center_W - p_W
    d = float(np.linalg.norm(to_c))
    rho = float(np.linalg.norm(box.half_m))
    if d <= rho:  # inside the sphere: any ray may
        return np.ones(len(dirs_W), bool)
    if d - rho > range_m:
        return np.zeros(len(dirs_W), bool)
    return dirs_W @ (to_c / d) >= np.sqrt(1.0 - (rho / d) ** 2) - 1e-9


def scan_in_world(scan: LidarScan) -> np.ndarray:
    """The scan's returns (N, 3) in the world frame."""
    return scan.points_S @ quat_to_rot(scan.q_BW).T + scan.p_W
