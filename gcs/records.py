"""What the GCS keeps: its configuration, the site, and one record per POI, assignment and drone.

Plain data, filled in by `gcs.core.GcsCore` and read by `gcs.ledger` for the results folder.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

from protocol.errors import ConfigError
from protocol.messages import BATCH_CLUSTER_POIS, DroneStatus, Vec3


@dataclass(frozen=True, slots=True)
class GcsConfig:
    cluster_size: int = 3  # [-] N_C: POIs per cluster (and the pending count that triggers one)
    max_cluster_size: int = (
        BATCH_CLUSTER_POIS  # [-] a batch shared among the photographers may fill clusters up to this
    )
    comm_timeout_s: float = 3.0  # [s] a drone unheard for this long is out of comm
    ack_timeout_s: float = 60.0  # [s] an assignment not acknowledged by then is failed
    assignment_timeout_s: float = 600.0  # [s] no progress report for this long fails it
    photo_wait_s: float = 120.0  # [s] after completion, wait this long for captured photos
    max_attempts: int = 3  # [-] assignments per POI before it is given up
    mission_timeout_s: float = 3600.0  # [s] sim time after which the mission is wound up
    land_grace_s: float = 180.0  # [s] after the land orders, end anyway after this
    exclusion_radius_m: float = 7.0  # [m] no two photographers work on POIs closer than this
    max_wait_s: float = 20.0  # [s] a POI pending this long goes out even in a partial cluster
    batch_settle_s: float = 1.5  # [s] after a new POI, wait this long for the rest of a burst of reports...
    batch_settle_max_s: float = 4.0  # [s] ...but never hold a POI back longer than this for it
    approve_plans: bool = True  # photographers propose each flight for approval (gcs/plan_approval.py)

    def __post_init__(self) -> None:
        if not 1 <= self.cluster_size <= 64:
            raise ConfigError(f"gcs.cluster_size: must be in [1, 64], got {self.cluster_size}")
        if not self.cluster_size <= self.max_cluster_size <= 64:
            raise ConfigError(f"gcs.max_cluster_size: must be in [cluster_size, 64], got {self.max_cluster_size}")
        if not 0 <= self.batch_settle_s <= self.batch_settle_max_s:
            raise ConfigError("gcs.batch_settle_s: must be in [0, batch_settle_max_s]")
        for name in (
            "comm_timeout_s",
            "ack_timeout_s",
            "assignment_timeout_s",
            "photo_wait_s",
            "mission_timeout_s",
            "land_grace_s",
            "exclusion_radius_m",
            "max_wait_s",
        ):
            if not getattr(self, name) > 0:
                raise ConfigError(f"gcs.{name}: must be > 0, got {getattr(self, name)}")
        if self.max_attempts < 1:
            raise ConfigError(f"gcs.max_attempts: must be >= 1, got {self.max_attempts}")


@dataclass(frozen=True, slots=True)
class Site:
    """What the GCS knows of the site and team before the mission."""

    antenna_W: Vec3  # [m] [frame ENU]
    d_comm_m: float  # [m] return-sphere radius
    homes_W: dict[str, Vec3]  # [m] per drone id: where it waits near the GCS
    team: tuple[str, ...]  # [-] every drone id expected in the mission


@dataclass(frozen=True, slots=True)
class Outgoing:
    """A message for one drone's downlink; `queue` = (kind, id) when it must be acknowledged."""

    drone_id: str
    topic: str
    msg: Any
    queue: tuple[str, str] | None = None


@dataclass
class PoiRecord:
    poi_id: str
    p_W: Vec3
    n_W: Vec3
    detected_s: float
    reported_by: str
    registered_s: float = 0.0  # [s] when the GCS heard of it
    reported: bool = True  # an explorer's report has given its side (False: known from a photo only)
    state: str = "pending"  # pending | assigned | credited | given_up | photographed (not yet reported)
    attempts: int = 0
    best_q: float = 0.0
    credited_s: float | None = None
    photos: list[str] = field(default_factory=list)
    history: list[tuple[float, float]] = field(default_factory=list)  # (sim time, best q) at each gain


@dataclass
class AssignmentRecord:
    assignment_id: str
    drone_id: str
    poi_ids: list[str]
    created_s: float
    state: str = "sent"  # sent | active | completed | failed
    acked_s: float | None = None
    last_progress_s: float = 0.0
    phases: dict[str, float] = field(default_factory=dict)  # phase -> sim time it began
    captured: list[str] = field(default_factory=list)
    compute_s: float = 0.0  # [s] CPU its photographer spent planning it
    planning_s: float = 0.0  # [s] sim time its photographer hovered while planning it
    ended_s: float | None = None
    detail: str = ""


@dataclass
class DroneRecord:
    drone_id: str
    status: DroneStatus | None = None
    heard_s: float = -math.inf  # [s] sim time the last status arrived
    first_in_air_s: float | None = None  # [s] time of the first status heard in the air
    takeoff_s: float | None = None  # [s] the drone's own report of its take-off
    returned_s: float | None = None  # [s] explorer: back home after its coverage
    landed_ack: bool = False
    phases: list[tuple[float, str, str]] = field(default_factory=list)  # (t_s, phase, assignment id)
