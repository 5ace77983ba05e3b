"""The world's ground truth: structure boxes and POIs, and who can see what (pure)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from protocol.camera import MAX_VIEW_ANGLE_DEG
from protocol.geometry import BoxFace, OrientedBox, preferred_view_face, visible_from
from protocol.scenario import Scenario, poi_id

# A POI shows on a side face rather than a top or bottom face that is at most this much nearer:
# the hulls are conservative (POIs 1-8 m inside) and the cameras look horizontally [m].
FACE_SLACK_M = 4.0


@dataclass(frozen=True)
class PoiTruth:
    poi_id: str
    p_W: np.ndarray  # [m] [frame ENU]
    face: BoxFace | None  # the face it is best photographed through (None: free-standing)

    @property
    def n_W(self) -> np.ndarray:
        """Outward normal of the surface the POI shows on (+z for a free-standing POI)."""
        return self.face.normal_W if self.face is not None else np.array([0.0, 0.0, 1.0])


class Scene:
    def __init__(self, scenario: Scenario, poi_set: str | None = None) -> None:
        self.scenario = scenario
        # Both hull sets of the structure hide what is behind them and tell which side a POI is on.
        self.boxes: list[OrientedBox] = scenario.boxes() + [b.box() for b in scenario.planner_obstacles]
        self.pois: list[PoiTruth] = [
            PoiTruth(poi_id(i), np.asarray(p, float), preferred_view_face(p, self.boxes, FACE_SLACK_M))
            for i, p in enumerate(scenario.pois(poi_set))
        ]

    def poi_visible(self, poi: PoiTruth, viewer_W: np.ndarray) -> bool:
        normal = poi.face.normal_W if poi.face is not None else None
        return visible_from(poi.p_W, normal, viewer_W, self.boxes, MAX_VIEW_ANGLE_DEG)
