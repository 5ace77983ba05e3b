"""Camera models and the body -> camera transform (pure).

Cameras are fixed along body +x. `R_BS` takes body-frame vectors into camera coordinates
(x_S = y_B, y_S = z_B, z_S = x_B, the optical axis); FACTS.md and the paper print this matrix as
R_S->B. The field of view is rectangular: a point is inside when |x_S| <= tan(a_x) z_S and
|y_S| <= tan(a_y) z_S.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from protocol.errors import ConfigError
from protocol.geometry import quat_to_rot

R_BS = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]])


@dataclass(frozen=True, slots=True)
class CameraModel:
    width_px: int = 1280  # [px]
    height_px: int = 720  # [px]
    hfov_deg: float = 80.0  # [deg] full horizontal field of view
    far_m: float = 75.0  # [m] nothing farther is seen

    def __post_init__(self) -> None:
        if not (0.0 < self.hfov_deg < 179.0):
            raise ConfigError(f"camera.hfov_deg: must be in (0, 179), got {self.hfov_deg}")
        if self.width_px <= 0 or self.height_px <= 0:
            raise ConfigError("camera.width_px/height_px: must be > 0")
        if not self.far_m > 0.0:
            raise ConfigError(f"camera.far_m: must be > 0, got {self.far_m}")

    @property
    def tan_half_x(self) -> float:
        return math.tan(math.radians(self.hfov_deg) / 2.0)

    @property
    def focal_px(self) -> float:
        """Focal length in pixels: 640 / tan 40 deg = 762.7 for the photographer camera."""
        return (self.width_px / 2.0) / self.tan_half_x

    @property
    def tan_half_y(self) -> float:
        return (self.height_px / 2.0) / self.focal_px


# The photographers' camera (FACTS.md): 1280 x 720, HFOV 80 deg, 75 m range. The world scores
# photos with it; the viewpoint and SCP planners aim with it.
PHOTOGRAPHER_CAMERA = CameraModel(width_px=1280, height_px=720, hfov_deg=80.0, far_m=75.0)
# The explorers' POI detection camera per the benchmark (FACTS.md): HFOV ~102 deg, 75 m range, 16:9.
# The world's sensor model and the explorers' survey planning share it.
EXPLORER_CAMERA = CameraModel(width_px=1280, height_px=720, hfov_deg=102.0, far_m=75.0)
# A point of the structure is seen from at most this far off its surface's outward normal [deg]
# (the world's detection and scoring rule; the survey planner assumes the same).
MAX_VIEW_ANGLE_DEG = 75.0


def to_camera(points_W: np.ndarray, p_W: np.ndarray, q_BW: np.ndarray) -> np.ndarray:
    """World points (..., 3) in the camera frame of a vehicle at p_W with attitude q_BW."""
    R_BW = quat_to_rot(q_BW)
    return (np.asarray(points_W, float) - np.asarray(p_W, float)) @ R_BW @ R_BS.T


def in_fov(cam: CameraModel, r_S: np.ndarray) -> bool:
    """Whether a camera-frame point lies inside the rectangular field of view and range."""
    return bool(in_fov_many(cam, r_S))


def in_fov_many(cam: CameraModel, r_S: np.ndarray) -> np.ndarray:
    """`in_fov` for many camera-frame points (..., 3) at once (a bool array)."""
    r = np.asarray(r_S, float)
    x, y, z = r[..., 0], r[..., 1], r[..., 2]
    return (z > 0.0) & (z <= cam.far_m) & (np.abs(x) <= cam.tan_half_x * z) & (np.abs(y) <= cam.tan_half_y * z)
