"""Photo quality terms, as in the public ROS2 CARIC benchmark (FACTS.md "Scoring"), plus occlusion.

q = q_seen * q_blur * q_res * q_area, set to 0 below `q_min`; each POI keeps its best delivered q.
Pure functions of the camera pose and velocity; `visible` (occlusion) is decided by the caller
with protocol.geometry, so this module stays free of the scene.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from protocol.camera import CameraModel, in_fov, to_camera


@dataclass(frozen=True, slots=True)
class ScoringConfig:
    exposure_s: float = 1e-3  # [s] shutter time
    full_res_depth_m: float = 10.0  # [m] q_res = 1 at or below this depth
    face_m: float = 0.5  # [m] edge of the POI's square face
    q_min: float = 0.2  # [-] photos below this quality count as 0


@dataclass(frozen=True, slots=True)
class QualityTerms:
    q: float
    q_seen: float
    q_blur: float
    q_res: float
    q_area: float
    depth_m: float  # [m] along the optical axis (<= 0 when behind the camera)


def q_blur(cam: CameraModel, cfg: ScoringConfig, depth_m: float, v_W: np.ndarray, los_W: np.ndarray) -> float:
    """1 - smear in pixels: |v_perp| t_exp / GSD, GSD = depth / f (metres per pixel)."""
    los = los_W / np.linalg.norm(los_W)
    v = np.asarray(v_W, float)
    v_perp = v - np.dot(v, los) * los
    gsd_m = depth_m / cam.focal_px
    return max(0.0, 1.0 - float(np.linalg.norm(v_perp)) * cfg.exposure_s / gsd_m)


def q_res(cfg: ScoringConfig, depth_m: float) -> float:
    return min(cfg.full_res_depth_m / depth_m, 1.0)


def q_area(cam: CameraModel, cfg: ScoringConfig, r_S: np.ndarray) -> float:
    """Fraction of the POI's face (centred on its image position, at its depth) inside the view."""
    x, y, z = (float(c) for c in r_S)
    half_w, half_h = z * cam.tan_half_x, z * cam.tan_half_y
    h = cfg.face_m / 2.0
    overlap_x = max(0.0, min(x + h, half_w) - max(x - h, -half_w))
    overlap_y = max(0.0, min(y + h, half_h) - max(y - h, -half_h))
    return min(1.0, overlap_x * overlap_y / (cfg.face_m * cfg.face_m))  # rounding can pass 1 by 1 ulp


def photo_quality(
    cam: CameraModel,
    cfg: ScoringConfig,
    poi_W: np.ndarray,
    p_W: np.ndarray,
    v_W: np.ndarray,
    q_BW: np.ndarray,
    visible: bool,
) -> QualityTerms:
    """Every quality term of one POI in one photo taken at pose (p_W, q_BW) moving at v_W."""
    r_S = to_camera(poi_W, p_W, q_BW)
    depth = float(r_S[2])
    if not (visible and in_fov(cam, r_S)):
        return QualityTerms(0.0, 0.0, 0.0, 0.0, 0.0, depth)
    blur = q_blur(cam, cfg, depth, np.asarray(v_W, float), np.asarray(poi_W, float) - np.asarray(p_W, float))
    res = q_res(cfg, depth)
    area = q_area(cam, cfg, r_S)
    q = blur * res * area
    if q < cfg.q_min:
        q = 0.0
    return QualityTerms(q, 1.0, blur, res, area, depth)
