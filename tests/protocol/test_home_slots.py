"""Waiting slots near the GCS: apart, inside the return sphere, off the structure, by hand."""

from pathlib import Path

import numpy as np
import pytest

from protocol.home_slots import home_slots
from protocol.scenario import load_scenario

BUNDLED = Path(__file__).parents[2] / "deploy" / "scenarios"


@pytest.mark.parametrize("name", ["mbs", "powerline", "small"])
def test_home_slots_are_apart_inside_the_return_sphere_and_clear(name):
    s = load_scenario(BUNDLED / f"{name}.json")
    team = [d.drone_id for d in s.drones]
    slots = home_slots(s, team)
    assert sorted(slots) == sorted(team)
    pts = np.array(list(slots.values()))
    antenna = np.asarray(s.antenna_W)
    photographers = np.array([slots[d] for d in team if d.startswith("photographer")])
    explorers = np.array([slots[d] for d in team if d.startswith("explorer")])
    assert np.all(np.linalg.norm(photographers - antenna, axis=1) <= 0.8 * s.comm.d_comm_m)  # in the return sphere
    # Explorers wait farther out (off the photographers' way to the structure), well in comm.
    reach = lambda pts: np.linalg.norm(pts[:, :2] - antenna[:2], axis=1)  # noqa: E731 (horizontal)
    assert np.all(reach(explorers) >= np.max(reach(photographers)) + 7.9)
    assert np.all(np.linalg.norm(explorers - antenna, axis=1) <= 0.5 * s.comm.d_max_m)
    gaps = [np.linalg.norm(a - b) for i, a in enumerate(pts) for b in pts[i + 1 :]]
    assert min(gaps) >= 7.9
    boxes = s.boxes() + [b.box() for b in s.planner_obstacles]
    assert min(float(b.signed_distance(p)) for b in boxes for p in pts) > 3.0
    # Away from the structure: farther from its centre than the antenna is.
    centre = np.mean([b.center_W[:2] for b in s.structure_boxes()], axis=0)
    assert np.all(np.linalg.norm(pts[:, :2] - centre, axis=1) > np.linalg.norm(antenna[:2] - centre))


def test_home_slots_by_hand():
    s = load_scenario(BUNDLED / "small.json")  # antenna (0, -22, 3), block centred at the origin
    slots = home_slots(s, ["photographer-1"])
    assert slots["photographer-1"] == pytest.approx((0.0, -22.0 - 7.0, 6.0))  # 0.7 * 10 m, straight away
