"""Where to photograph a POI from: a standoff on the POI's side of the structure (pure).

The POI sits inside the structure's bounding hull and faces `n_W` (from the explorer's report).
Candidate directions swing about the vertical and tilt up or down from the normal's horizontal
part; along each, the nearest standoff that is `clearance_m` outside every known box, sees the POI
from its own side (protocol.geometry.visible_from, a little stricter than the world) and keeps it
inside the level camera's vertical field of view wins, the straightest, nearest one first. The
camera looks along body +x, so the yaw faces the POI.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from protocol.camera import PHOTOGRAPHER_CAMERA, CameraModel
from protocol.geometry import OrientedBox, rot_z, visible_from


@dataclass(frozen=True, slots=True)
class ViewpointConfig:
    clearance_m: float = 3.0  # [m] from every known box (a fast approach overshoots a little)
    min_depth_m: float = 5.0  # [m] never closer to the POI than this
    max_depth_m: float = 14.0  # [m] give up on a direction that needs more
    min_altitude_m: float = 2.5  # [m]
    step_m: float = 0.25  # [m] walk resolution
    max_view_angle_deg: float = 72.0  # [deg] off the POI's normal (the world allows 75)
    fov_use: float = 0.85  # [-] keep the POI within this fraction of the vertical half-FOV
    swings_deg: tuple[float, ...] = (0, 15, -15, 30, -30, 45, -45, 60, -60)
    tilts_deg: tuple[float, ...] = (0, -5, 5, -10, 10, -15, 15, -20, 20)


@dataclass(frozen=True)
class Viewpoint:
    p_W: np.ndarray  # [m] [frame ENU]
    yaw_rad: float  # [rad] heading that points the camera at the POI
    depth_m: float  # [m] distance to the POI


def viewpoint_for(
    poi_W: np.ndarray,
    n_W: np.ndarray,
    boxes: list[OrientedBox],
    cfg: ViewpointConfig = ViewpointConfig(),
    camera: CameraModel = PHOTOGRAPHER_CAMERA,
) -> Viewpoint | None:
    """The best viewpoint for a POI facing `n_W`, or None if no candidate works."""
    poi = np.asarray(poi_W, float)
    n = np.asarray(n_W, float)
    n = n / np.linalg.norm(n)
    base = np.array([n[0], n[1], 0.0])
    if np.linalg.norm(base) < 1e-6:  # a top or bottom face: start from any horizontal direction
        base = np.array([1.0, 0.0, 0.0])
    base /= np.linalg.norm(base)
    max_tilt = math.degrees(math.atan(camera.tan_half_y)) * cfg.fov_use
    best: tuple[float, np.ndarray] | None = None
    for swing in cfg.swings_deg:
        horizontal = rot_z(math.radians(swing)) @ base
        for tilt in cfg.tilts_deg:
            if abs(tilt) > max_tilt:
                continue
            t = math.radians(tilt)
            direction = math.cos(t) * horizontal + np.array([0.0, 0.0, math.sin(t)])
            depth = _nearest_standoff(poi, n, direction, boxes, cfg)
            if depth is None:
                continue
            score = depth + 0.02 * abs(swing) + 0.05 * abs(tilt)
            if best is None or score < best[0]:
                best = (score, poi + direction * depth)
    if best is None:
        return None
    p = best[1]
    return Viewpoint(p, math.atan2(poi[1] - p[1], poi[0] - p[0]), float(np.linalg.norm(poi - p)))


def _nearest_standoff(
    poi: np.ndarray, n: np.ndarray, direction: np.ndarray, boxes: list[OrientedBox], cfg: ViewpointConfig
) -> float | None:
    """The smallest depth along `direction` that is clear of the boxes, if it sees the POI."""
    depths = np.arange(cfg.min_depth_m, cfg.max_depth_m + 1e-9, cfg.step_m)
    points = poi + depths[:, None] * direction
    clear = points[:, 2] >= cfg.min_altitude_m
    for box in boxes:
        clear &= box.signed_distance(points) >= cfg.clearance_m
    hits = np.flatnonzero(clear)
    if hits.size == 0:
        return None
    # Farther along the same ray the view can only get more blocked, so the first clear spot decides.
    d = float(depths[hits[0]])
    return d if visible_from(poi, n, poi + direction * d, boxes, cfg.max_view_angle_deg) else None
