"""What every flight step of one drone shares: its id and team, its controls, the latest traffic,
its path planner, the comm geometry, and whom it gives way to now (told in its status).

Owned by one core and touched only from its driver's loop: no locks. The traffic queries wrap the
pure checks of agents.planners.deconflict with this drone's id and the traffic last heard.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field

import numpy as np

from agents.core.actions import Controls
from agents.planners.astar import PathPlanner
from agents.planners.deconflict import DeconflictConfig, blockers, conflicts_in_time, heard
from protocol.geometry import OrientedBox, link_open
from protocol.messages import TrafficEntry

log = logging.getLogger(__name__)

COMM_RANGE_USE = 0.9  # [-] of the comm range counted on when judging where a flight is in comm


@dataclass(frozen=True)
class CommGeometry:
    """Where the GCS link reaches: within range of the antenna, and in its line of sight."""

    antenna_W: np.ndarray
    d_max_m: float
    boxes: tuple[OrientedBox, ...]

    def out_of_comm(self, points_W: np.ndarray) -> np.ndarray:
        """Which of these points the GCS link will not reach (bool per point)."""
        reach = COMM_RANGE_USE * self.d_max_m
        pts = np.asarray(points_W, float).reshape(-1, 3)
        return np.array([not link_open(p, self.antenna_W, self.boxes, reach) for p in pts], bool)


@dataclass
class FlightContext:
    drone_id: str
    team: tuple[str, ...]
    controls: Controls
    planner: PathPlanner
    comm: CommGeometry
    traffic: tuple[TrafficEntry, ...] = ()  # the other drones as the GCS last reported them
    giving_way_to: tuple[str, ...] = ()  # the drones we hover for now
    waits: int = 0  # [-] times we gave way
    detours: int = 0  # [-] times we flew round a drone
    heard_max_age_s: float = field(default=DeconflictConfig().max_age_s)
    # Keeping to what the GCS approved for us (a flight, its delayed start, the rest after it):
    # set by a verdict, cleared by any stop, wait or detour off it and by a flight flown unapproved.
    on_contract: bool = False

    def others(self, now_s: float) -> list[TrafficEntry]:
        """The other drones usable now: heard recently, or (from an older report) on a plan; on
        our contract, not those on theirs (the GCS checked the contracts against each other:
        stopping for one of them would take us off ours, into its way)."""
        found = heard(self.traffic, now_s, self.heard_max_age_s)
        return [e for e in found if not e.on_contract] if self.on_contract else found

    def leave_contract(self, why: str) -> None:
        """An in-flight layer takes us off our approved plan (the others then give way to us)."""
        if self.on_contract:
            log.info("off the approved plan: %s", why)
        self.on_contract = False

    def in_way(
        self, a_W: np.ndarray, b_W: np.ndarray, now_s: float, cfg: DeconflictConfig, yield_to_all: bool = False
    ) -> list[TrafficEntry]:
        """The drones we owe the way near the leg a -> b."""
        return blockers(self.drone_id, a_W, b_W, self.others(now_s), now_s, cfg, yield_to_all)

    def in_way_along(self, stretch_W: list[np.ndarray], now_s: float, cfg: DeconflictConfig) -> list[TrafficEntry]:
        """The drones we owe the way near any segment of a polyline."""
        found: dict[str, TrafficEntry] = {}
        for a, b in zip(stretch_W[:-1], stretch_W[1:]):
            for e in self.in_way(a, b, now_s, cfg):
                found[e.drone_id] = e
        return list(found.values())

    def conflicts_on_plan(
        self,
        plan_W: np.ndarray,
        dt_s: float,
        radius_m: float,
        now_s: float,
        cfg: DeconflictConfig = DeconflictConfig(),
        extra_late_s: float = 0.0,
        stale: bool = False,
    ) -> list[TrafficEntry]:
        """The drones within `radius_m` of us at the same moment along a timed plan (`plan_W[k]` is
        where we will be k * dt_s from now): every one of them, whoever owes the way."""
        return conflicts_in_time(
            self.drone_id, plan_W, dt_s, self.others(now_s), now_s, radius_m, cfg, extra_late_s, stale
        )
