"""The site as the agents' planners see it: the other drones' parking columns."""

from pathlib import Path

import numpy as np
import pytest

from agents.site import parking_boxes
from protocol.home_slots import home_slots
from protocol.scenario import load_scenario

BUNDLED = Path(__file__).parents[2] / "deploy" / "scenarios"


def test_parking_boxes_cover_every_other_slot_from_the_ground_up():
    s = load_scenario(BUNDLED / "mbs.json")
    team = [d.drone_id for d in s.drones]
    slots = home_slots(s, team)
    boxes = parking_boxes(s, team, "photographer-2")
    assert len(boxes) == len(team) - 1
    for drone, slot in slots.items():
        held = [b for b in boxes if b.contains(np.asarray(slot))]
        assert (held == []) == (drone == "photographer-2")  # everyone's slot but our own
        assert any(b.contains(np.array([slot[0], slot[1], 0.1])) for b in boxes) == (drone != "photographer-2")


def test_parking_box_by_hand():
    s = load_scenario(BUNDLED / "small.json")  # antenna (0, -22, 3), d_comm 10 m, block at the origin
    (box,) = parking_boxes(s, ["explorer-1", "photographer-1"], "photographer-1")
    # The explorer waits 0.7 * 10 + 8 = 15 m straight away from the block, at 6 m: its column is
    # 6 m square and reaches from the ground to 6 + 2.5 = 8.5 m.
    assert box.name == "parking-explorer-1"
    assert box.center_W == pytest.approx((0.0, -37.0, 4.25))
    assert box.half_m == pytest.approx((3.0, 3.0, 4.25))
    assert box.yaw_rad == 0.0
