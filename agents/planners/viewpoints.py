"""Where to photograph a POI from: a standoff along its surface normal, clear of the structure (pure).

The POI sits inside the structure's bounding hull, so the viewpoint is found by walking out along
the (horizontal) surface normal until `clearance_m` outside every known box, no closer than
`min_depth_m`. If that spot is blocked (another box in the way, too low), the direction is swung
about the vertical in growing steps. The camera looks along body +x, so the yaw faces the POI.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from protocol.geometry import OrientedBox, min_signed_distance, rot_z, segment_blocked


@dataclass(frozen=True, slots=True)
class ViewpointConfig:
    clearance_m: float = 2.5  # [m] from every known box
    min_depth_m: float = 5.0  # [m] never closer to the POI than this
    max_depth_m: float = 14.0  # [m] give up on a direction that needs more
    min_altitude_m: float = 2.5  # [m]
    step_m: float = 0.25  # [m] walk resolution


@dataclass(frozen=True)
class Viewpoint:
    p_W: np.ndarray  # [m] [frame ENU]
    yaw_rad: float  # [rad] heading that points the camera at the POI
    depth_m: float  # [m] distance to the POI


def _walk_out(poi: np.ndarray, direction: np.ndarray, boxes: list[OrientedBox], cfg: ViewpointConfig
              ) -> np.ndarray | None:
    d = cfg.min_depth_m
    while d <= cfg.max_depth_m:
        p = poi + direction * d
        if min_signed_distance(p, boxes) >= cfg.clearance_m:
            return p
        d += cfg.step_m
    return None


def viewpoint_for(poi_W: np.ndarray, n_W: np.ndarray, boxes: list[OrientedBox],
                  cfg: ViewpointConfig = ViewpointConfig()) -> Viewpoint | None:
    poi = np.asarray(poi_W, float)
    n = np.asarray(n_W, float).copy()
    n[2] = 0.0
    if np.linalg.norm(n) < 0.3:  # a top/bottom face: look at it from the side nearest free space
        n = np.array([1.0, 0.0, 0.0])
    n /= np.linalg.norm(n)
    for swing_deg in (0, 15, -15, 30, -30, 45, -45, 60, -60, 90, -90):
        direction = rot_z(math.radians(swing_deg)) @ n
        p = _walk_out(poi, direction, boxes, cfg)
        if p is None or p[2] < cfg.min_altitude_m:
            continue
        # Nothing but the POI's own hull may stand between the camera and the POI.
        own = [b for b in boxes if b.contains(poi)]
        others = [b for b in boxes if not any(b is o for o in own)]
        if segment_blocked(p, poi, others):
            continue
        yaw = math.atan2(poi[1] - p[1], poi[0] - p[0])
        return Viewpoint(p, yaw, float(np.linalg.norm(poi - p)))
    return None
