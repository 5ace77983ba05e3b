"""The photographer: waits near the GCS, flies each assigned cluster, photographs, comes back.

    python -m agents.photographer --run RUN --router EP --id photographer-1 --mavlink-port P --scenario FILE

The behaviour is `agents.core.photographer.PhotographerCore` (its docstring tells the phases);
this module wires it: the SCP planning process (agents/planning_process, started and compiled
before the mission clock runs), the camera, the setpoint stream, and the one driver loop
(agents/driver.py). With `--planner scp` (the default) clusters are flown on minimum-time SCP
trajectories, falling back to stop-and-go where a plan fails or another drone stands in the way;
`--planner astar` always flies stop-and-go. Photos showing any POI stay in the GCS link's outbox
until acknowledged, so photos taken out of comm are delivered once back in range. Every phase
change is reported (queued the same way).
"""

from __future__ import annotations

import logging
import sys
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from agents.camera import Camera
from agents.core.flight_context import CommGeometry
from agents.core.photographer import PhotographerCore
from agents.driver import Driver, take_off
from agents.node import AgentConfig, AgentContext, agent_main
from agents.pilot import Pilot
from agents.planners.astar import PathPlanner
from agents.planners.scp import TRACKABLE
from agents.planning_process import PlanningProcess
from agents.site import known_boxes, parking_boxes, planning_bounds
from protocol.home_slots import home_slots
from protocol.messages import BATCH_CLUSTER_POIS
from protocol.scenario import Scenario

log = logging.getLogger(__name__)

TAKEOFF_ALT_M = 3.0  # [m]
SCP_CONFIG = TRACKABLE  # plans the autopilot can follow closely (see agents/planners/scp/config.py)


def photographer_core(s: Scenario, cfg: AgentConfig, scp: bool) -> PhotographerCore:
    """The core for this drone and site: its home slot (the GCS's slots too), the structure its
    viewpoints keep clear of, and a path planner that also keeps off the other drones' slots."""
    boxes = known_boxes(s)
    lo, hi = planning_bounds(s)
    planner = PathPlanner(boxes + parking_boxes(s, cfg.team, cfg.drone_id), lo, hi, margin_m=2.0, resolution_m=2.0)
    comm = CommGeometry(np.asarray(s.antenna_W, float), s.comm.d_max_m, tuple(s.boxes()))
    home = np.asarray(home_slots(s, cfg.team)[cfg.drone_id])
    return PhotographerCore(cfg.drone_id, cfg.team, home, boxes, planner, comm, scp)


@dataclass(frozen=True)
class Prepared:
    """What the photographer sets up before the mission clock runs."""

    core: PhotographerCore
    planning: PlanningProcess | None  # the SCP planner's process (None with --planner astar)

    def close(self) -> None:
        if self.planning is not None:
            self.planning.close()


def prepare(cfg: AgentConfig, scenario: Scenario) -> Prepared:
    """Before the mission clock runs: build the core (its path planner's grid) and start the SCP
    planning process and compile its QPs — seconds of CPU that would otherwise be mission time,
    hovering or not yet taken off."""
    planning = None
    if cfg.planner == "scp":
        planning = PlanningProcess(cfg.scenario_path, cfg.team, cfg.drone_id, SCP_CONFIG, BATCH_CLUSTER_POIS)
        log.info("SCP warm-up: %.1f s", planning.warm_up_s)
    try:
        return Prepared(photographer_core(scenario, cfg, scp=planning is not None), planning)
    except BaseException:
        if planning is not None:
            planning.close()
        raise


def fly(ctx: AgentContext) -> int:
    prepared: Prepared = ctx.prepared
    pilot = Pilot(ctx.vehicle, ctx.clock, ctx.stop)
    took_off_at = take_off(ctx, TAKEOFF_ALT_M)
    return Driver(ctx, prepared.core, pilot, camera=Camera(ctx), planning=prepared.planning).run(took_off_at)


def main(argv: Sequence[str] | None = None) -> int:
    return agent_main("photographer", __doc__, argv, fly, prepare)


if __name__ == "__main__":
    sys.exit(main())
