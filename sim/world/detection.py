"""The explorers' POI detection camera (pure): range- and field-of-view-limited, occluded by boxes."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from protocol.camera import CameraModel, in_fov, to_camera
from sim.world.scene import PoiTruth, Scene


@dataclass(frozen=True, slots=True)
class DetectionConfig:
    # [s] sim time between detection passes per explorer: at 15 m/s round a small structure a
    # face may be in view for only ~0.3-0.6 s of a ring
    period_s: float = 0.2


def detect_pois(scene: Scene, cam: CameraModel, p_W: np.ndarray, q_BW: np.ndarray) -> list[PoiTruth]:
    """POIs the camera at (p_W, q_BW) sees now: in range and view, and not hidden by a box."""
    if not scene.pois:
        return []
    points = np.array([poi.p_W for poi in scene.pois])
    r_S = to_camera(points, p_W, q_BW)
    return [poi for poi, r in zip(scene.pois, r_S) if in_fov(cam, r) and scene.poi_visible(poi, p_W)]
