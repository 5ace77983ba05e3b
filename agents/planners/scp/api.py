"""What the SCP planner takes and gives: `PoiRequest`s in, an `ScpPlan` (its `PhaseReport`s and
`CaptureInstant`s) out. Plain data; the planner that fills them is `plan.ScpPlanner`."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from agents.planners.scp.loop import ScpStatus
from agents.planners.viewpoints import Viewpoint


class PoiRequest(NamedTuple):
    """One POI of the cluster, in visiting order: the one type the planners take a POI as (a
    named tuple, so `poi_id, poi_W, view = req` reads it too)."""

    poi_id: str
    poi_W: np.ndarray  # [m] [frame ENU]
    view: Viewpoint  # where to photograph it from (agents.planners.viewpoints.viewpoint_for)


def not_requests(pois: Sequence[PoiRequest]) -> str:
    """Why `pois` is not a sequence of PoiRequest ("" when it is)."""
    wrong = [type(p).__name__ for p in pois if not isinstance(p, PoiRequest)]
    return f"pois: PoiRequest expected, got {', '.join(wrong)}" if wrong else ""


@dataclass(frozen=True)
class CaptureInstant:
    t_s: float  # [s] since the start of the plan
    poi_id: str
    p_W: np.ndarray  # [m] planned position at the capture
    yaw_rad: float  # [rad]


@dataclass
class PhaseReport:
    name: str  # "to_cluster", "in_cluster", "return"
    status: ScpStatus
    reason: str
    n_nodes: int
    iterations: int
    duration_s: float  # [s] flight time of the phase
    compute_s: float  # [s] SCP + verification on the planner's clock (ScpPlan.compute_s), refinements included
    build_s: float  # [s] wall time spent compiling new subproblems (within compute_s)
    refinements: int  # [-] re-solves with more nodes after a collision
    retries: int  # [-] cautious re-solves after an infeasible / unconverged attempt
    max_defect_m: float  # [m] position defect of the re-integrated nonlinear model
    max_defect_v_m_s: float  # [m/s] velocity defect
    collision_free: bool
    min_clearance_m: float  # [m] smallest distance of the dense trajectory to any box
    n_checked: int  # [-] dense samples tested with fcl
    keepout_shortfall_m: float = 0.0  # [m] how far the dense trajectory comes inside a keep-out (0: clear)


@dataclass
class ScpPlan:
    """The outcome of one assignment; only `ok` plans are meant to be flown."""

    status: ScpStatus
    reason: str
    t_s: np.ndarray = field(default_factory=lambda: np.zeros(0))  # (M,) [s] sample times from 0
    p_W: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))  # (M, 3) [m]
    v_W: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))  # (M, 3) [m/s]
    a_W: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))  # (M, 3) [m/s^2]
    yaw_rad: np.ndarray = field(default_factory=lambda: np.zeros(0))  # (M,) [rad] in (-pi, pi]
    yaw_rate_rad_s: np.ndarray = field(default_factory=lambda: np.zeros(0))  # (M,) [rad/s]
    captures: list[CaptureInstant] = field(default_factory=list)
    phases: list[PhaseReport] = field(default_factory=list)
    compute_s: float = 0.0  # [s] the whole request on the planner's clock (its time budget's: wall by
    #                             default, the planning process's CPU time in agents/planning_process.py)
    wall_s: float = 0.0  # [s] the whole request in wall time
    capture_violation_m: float = 0.0  # [m] max(|p - viewpoint| - eps_pos, 0) over capture nodes
    capture_violation_m_s: float = 0.0  # [m/s] max(|v| - eps_vel, 0)
    capture_violation_fov_rad: float = 0.0  # [rad] how far a POI lies outside the real FOV
    min_clearance_m: float = math.inf  # [m]

    @property
    def ok(self) -> bool:
        return self.status == ScpStatus.CONVERGED and self.collision_free

    @property
    def collision_free(self) -> bool:
        return bool(self.phases) and all(p.collision_free for p in self.phases)

    @property
    def flight_time_s(self) -> float:
        return float(sum(p.duration_s for p in self.phases))

    @property
    def phase_durations_s(self) -> tuple[float, ...]:
        return tuple(p.duration_s for p in self.phases)

    @property
    def iterations(self) -> int:
        return int(sum(p.iterations for p in self.phases))

    @property
    def max_defect_m(self) -> float:
        return max((p.max_defect_m for p in self.phases), default=0.0)

    @property
    def max_defect_v_m_s(self) -> float:
        return max((p.max_defect_v_m_s for p in self.phases), default=0.0)
