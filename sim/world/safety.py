"""Collision and separation monitoring on ground-truth states (pure).

A drone is a sphere of `vehicle_radius_m`. A collision is an entry into contact (with a structure
box or another drone); staying in contact is one collision. Separation statistics cover drones in
the air: the closest pair overall and between photographers.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field

import numpy as np

from protocol.geometry import OrientedBox
from protocol.messages import vec3
from protocol.scenario import role_of


@dataclass(frozen=True, slots=True)
class CollisionEvent:
    t_s: float
    drone_id: str
    other: str  # a box name or another drone's id
    p_W: tuple[float, float, float]


@dataclass
class SeparationSample:
    t_s: float
    min_m: float  # closest pair of airborne drones (inf with fewer than two)
    mean_m: float
    min_photographers_m: float


@dataclass
class SafetyMonitor:
    boxes: list[OrientedBox]
    vehicle_radius_m: float = 0.3
    collisions: list[CollisionEvent] = field(default_factory=list)
    min_separation_m: float = math.inf
    min_photographer_separation_m: float = math.inf
    samples: list[SeparationSample] = field(default_factory=list)
    _in_contact: set[tuple[str, str]] = field(default_factory=set)

    def update(self, t_s: float, positions: dict[str, np.ndarray], in_air: dict[str, bool]) -> list[CollisionEvent]:
        """Check one snapshot of every drone; returns the collisions that began now."""
        contact_now: set[tuple[str, str]] = set()
        for drone_id, p in positions.items():
            if not in_air.get(drone_id, False):
                continue
            for box in self.boxes:
                if float(box.signed_distance(p)) < self.vehicle_radius_m:
                    contact_now.add((drone_id, box.name))
        airborne = sorted(d for d in positions if in_air.get(d, False))
        dists, photo_dists = [], []
        for a, b in itertools.combinations(airborne, 2):
            d = float(np.linalg.norm(positions[a] - positions[b]))
            dists.append(d)
            if role_of(a) == role_of(b) == "photographer":
                photo_dists.append(d)
            if d < 2.0 * self.vehicle_radius_m:
                contact_now.add((a, b))
        new = [CollisionEvent(t_s, a, b, vec3(positions[a])) for a, b in sorted(contact_now - self._in_contact)]
        self._in_contact = contact_now
        self.collisions.extend(new)
        if dists:
            self.min_separation_m = min(self.min_separation_m, min(dists))
        if photo_dists:
            self.min_photographer_separation_m = min(self.min_photographer_separation_m, min(photo_dists))
        self.samples.append(
            SeparationSample(
                t_s,
                min(dists, default=math.inf),
                sum(dists) / len(dists) if dists else math.inf,
                min(photo_dists, default=math.inf),
            )
        )
        return new
