"""Successive-convexification (SCP) minimum-time trajectories for the photographer (see docs/scp.md).

Public API: `ScpPlanner`, `plan_cluster`, `PoiRequest`, `ScpPlan`, `ScpStatus`, `ScpConfig`.
"""

from agents.planners.scp.config import TRACKABLE, ScpConfig
from agents.planners.scp.loop import ScpStatus
from agents.planners.scp.plan import (
    CaptureInstant,
    PhaseOutcome,
    PhaseReport,
    PoiRequest,
    ScpPlan,
    ScpPlanner,
    plan_cluster,
)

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
]
