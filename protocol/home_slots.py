"""Where each drone waits near the GCS: one slot per drone, computed from the scenario and the team.

The GCS sends each photographer home to its slot at the end of an assignment (`Assignment.home_W`),
and every agent computes the same slots itself: to fly to its own after take-off and coverage, and
to keep off the others' (agents/site.py `parking_boxes`). Both sides must agree without talking,
and the GCS and the agents share only protocol/, so the rule lives here, in its own module: it is
part of the contract between them, not of the scenario file's schema (protocol/scenario.py).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from protocol.messages import Vec3
from protocol.scenario import Scenario, role_of

HOME_ALT_M = 6.0  # [m] height of the waiting slots near the GCS
HOME_SPACING_M = 8.0  # [m] between neighbouring slots (a drone flying between two keeps 4 m)


def home_slots(
    scenario: Scenario, team: Sequence[str], hover_alt_m: float = HOME_ALT_M, spacing_m: float = HOME_SPACING_M
) -> dict[str, Vec3]:
    """Where each drone waits near the GCS: one slot each, on arcs round the antenna.

    The arcs face away from the structure, so drones waiting at home stay clear of the explorers'
    ring round it. Photographers (and any other role) wait on the inner arc, radius 0.7 d_COMM,
    inside the return sphere; explorers on an arc `spacing_m` farther out, so an explorer coming
    home from its ring never crosses the photographers' way to and from the structure. Slots are
    `spacing_m` apart along an arc (fewer metres only if the whole circle is too small). Drones take
    slots in the order of their starts across the arc, so nobody crosses anybody on the way. The
    GCS and every agent compute the same slots from the scenario and the team.
    """
    a = np.asarray(scenario.antenna_W, float)
    centre = np.mean([b.center_W[:2] for b in scenario.structure_boxes()] or [a[:2]], axis=0)
    away = a[:2] - centre
    theta0 = math.atan2(away[1], away[0]) if np.linalg.norm(away) > 1e-6 else -math.pi / 2
    across = np.array([-math.sin(theta0), math.cos(theta0)])
    inner = 0.7 * scenario.comm.d_comm_m
    slots: dict[str, Vec3] = {}
    for members, radius in (
        ([d for d in team if role_of(d) != "explorer"], inner),
        ([d for d in team if role_of(d) == "explorer"], inner + spacing_m),
    ):
        n = len(members)
        step = min(2 * math.asin(min(1.0, spacing_m / (2 * radius))), 2 * math.pi / max(n, 1))  # chord = spacing
        angles = [theta0 + (k - (n - 1) / 2) * step for k in range(n)]
        # Order drones by where they start across the arc's axis: slot k lies that way too, so the
        # flights from the starts to the slots do not cross.
        ordered = sorted(
            members, key=lambda d: (float(np.dot(np.asarray(scenario.drone(d).start_W)[:2] - a[:2], across)), d)
        )
        slots.update(
            {
                d: (float(a[0] + radius * math.cos(t)), float(a[1] + radius * math.sin(t)), float(hover_alt_m))
                for d, t in zip(ordered, angles)
            }
        )
    return slots
