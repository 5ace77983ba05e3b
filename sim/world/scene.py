"""The world's ground truth: structure boxes and POIs, and who can see what (pure)."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from protocol.geometry import BoxFace, OrientedBox, preferred_view_face, visible_through_surface
from protocol.scenario import Scenario, poi_id

# A POI is seen through a face at most this much deeper than its nearest open face: the hulls are
# conservative (POIs 1-8 m inside), and a side face a few metres deeper than a top or bottom face
# is still the structure's surface on the POI's side [m].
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
        self.boxes: list[OrientedBox] = scenario.boxes()
        self.pois: list[PoiTruth] = [
            PoiTruth(poi_id(i), np.asarray(p, float), preferred_view_face(p, self.boxes, FACE_SLACK_M))
            for i, p in enumerate(scenario.pois(poi_set))
        ]

    def poi_visible(self, poi: PoiTruth, viewer_W: np.ndarray) -> bool:
        return visible_through_surface(poi.p_W, viewer_W, self.boxes, FACE_SLACK_M)
