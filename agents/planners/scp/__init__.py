"""Successive-convexification (SCP) minimum-time trajectories for the photographer (see docs/scp.md).

Public API: `ScpPlanner`, `plan_cluster`, `PoiRequest`, `ScpPlan`, `ScpStatus`, `ScpConfig`;
`KeepOut` / `keepouts_of` for other drones' flights a plan keeps apart from.
"""

from agents.planners.scp.api import CaptureInstant, PhaseReport, PoiRequest, ScpPlan
from agents.planners.scp.config import TRACKABLE, ScpConfig
from agents.planners.scp.loop import ScpStatus
from agents.planners.scp.phase import PhaseOutcome
from agents.planners.scp.plan import ScpPlanner, plan_cluster
from agents.planners.scp.problem import KeepOut, keepouts_of

__all__ = [
    "ScpConfig",
    "TRACKABLE",
    "ScpStatus",
    "ScpPlanner",
    "plan_cluster",
    "PoiRequest",
    "ScpPlan",
    "CaptureInstant",
    "PhaseReport",
    "PhaseOutcome",
    "KeepOut",
    "keepouts_of",
]
