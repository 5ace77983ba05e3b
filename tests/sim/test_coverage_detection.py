"""Sensor-only coverage check: the explorers' pattern, sampled along its path (no flight), makes the
world's detection camera see every POI of every bundled scenario variant."""

from pathlib import Path

import numpy as np
import pytest

from agents.planners.coverage import coverage_layers
from protocol.camera import EXPLORER_CAMERA
from protocol.geometry import quat_from_yaw
from protocol.scenario import load_scenario
from sim.world.detection import detect_pois
from sim.world.scene import Scene

SCENARIOS = Path(__file__).parents[2] / "deploy" / "scenarios"


@pytest.mark.parametrize(
    "name, poi_set", [("mbs", "10"), ("mbs", "50"), ("powerline", "10"), ("powerline", "50"), ("small", "4")]
)
def test_coverage_pattern_detects_every_poi(name, poi_set):
    scenario = load_scenario(SCENARIOS / f"{name}.json")
    scene = Scene(scenario, poi_set)
    starts = [np.asarray(d.start_W) for d in scenario.drones_of("explorer")]
    seen: set[str] = set()
    for index in range(len(starts)):
        for layer in coverage_layers(
            scenario.structure_boxes(),
            np.asarray(scenario.antenna_W),
            starts,
            index,
            EXPLORER_CAMERA,
            scenario.comm.d_max_m,
        ):
            # Sample every 1 m along the layer, with the heading interpolated like the flight does.
            pts, yaws = layer.points_W, np.unwrap(layer.yaws_rad)
            seg = np.linalg.norm(np.diff(pts, axis=0), axis=1)
            s = np.concatenate([[0.0], np.cumsum(seg)])
            for d in np.arange(0.0, s[-1], 1.0):
                p = np.array([np.interp(d, s, pts[:, k]) for k in range(3)])
                yaw = float(np.interp(d, s, yaws))
                seen.update(poi.poi_id for poi in detect_pois(scene, EXPLORER_CAMERA, p, np.array(quat_from_yaw(yaw))))
    missing = sorted({p.poi_id for p in scene.pois} - seen)
    assert missing == [], f"{name}-{poi_set}: never detected {missing}"


def test_detection_respects_range_and_occlusion():
    scenario = load_scenario(SCENARIOS / "small.json")
    scene = Scene(scenario)
    facing = np.array(quat_from_yaw(np.pi / 2))  # looking +y at the block's -y face
    ids = {p.poi_id for p in detect_pois(scene, EXPLORER_CAMERA, np.array([0.0, -20.0, 5.0]), facing)}
    assert ids == {"poi-000"}  # only the POI on the face it looks at
    assert detect_pois(scene, EXPLORER_CAMERA, np.array([0.0, -90.0, 5.0]), facing) == []  # beyond 75 m
    away = np.array(quat_from_yaw(-np.pi / 2))
    assert detect_pois(scene, EXPLORER_CAMERA, np.array([0.0, -20.0, 5.0]), away) == []  # looking away
