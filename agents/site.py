"""The site as the agents' planners see it: the structure's boxes, the other drones' parking
columns, and the box the planners' grids cover. Pure functions of the scenario and the team."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from protocol.geometry import OrientedBox
from protocol.home_slots import home_slots
from protocol.scenario import Scenario

# A column kept clear round a waiting slot: with the planners' margins (SCP 1.5 m, A* 2 m) paths
# keep >= 4 m from a drone parked there, the distance at which a photographer on an SCP flight
# would stop for it (agents/photographer.py SCP_CONFLICT_RADIUS_M).
# [m] square footprint: with the SCP margin (1.5 m) paths pass 4.5 m from a slot, R_sep plus the
# GCS check's tracking allowance (gcs/deconfliction.py), so nobody is held up for a parked drone
PARKING_WIDTH_M = 6.0
PARKING_HEADROOM_M = 2.5  # [m] above the slot's altitude


def known_boxes(scenario: Scenario) -> list[OrientedBox]:
    """The structure model the agents plan against: every box the site description gives."""
    return scenario.boxes() + [b.box() for b in scenario.planner_obstacles]


def planning_bounds(scenario: Scenario) -> tuple[np.ndarray, np.ndarray]:
    """The box the planners' grids cover: the workspace and 25 m round it, from the ground up."""
    lo = np.asarray(scenario.workspace_min_W) - 25.0
    hi = np.asarray(scenario.workspace_max_W) + 25.0
    lo[2], hi[2] = 0.0, max(hi[2], 10.0)
    return lo, hi


def parking_boxes(scenario: Scenario, team: Sequence[str], me: str) -> list[OrientedBox]:
    """Columns (ground to just above the slot) round every other drone's waiting slot: drones wait
    or land there, so paths home keep off them instead of stopping for whoever is parked."""
    boxes = []
    for drone, (x, y, z) in sorted(home_slots(scenario, team).items()):
        if drone == me:
            continue
        height = z + PARKING_HEADROOM_M
        boxes.append(
            OrientedBox.from_size(
                (x, y, height / 2.0), (PARKING_WIDTH_M, PARKING_WIDTH_M, height), 0.0, f"parking-{drone}"
            )
        )
    return boxes
