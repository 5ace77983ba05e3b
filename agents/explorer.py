"""The explorer: flies its share of the coverage pattern and reports the POIs it sees.

The pattern (agents.planners.coverage) is a wide ring round the structure from which the camera
sees each side whole; flown at speed, it finds the POIs in one lap, and the explorer is back in
comm (and its reports through) soon after.

    python -m agents.explorer --run RUN --router EP --id explorer-1 --mavlink-port P --scenario FILE

When its pattern is flown it returns to its waiting slot near the GCS and lands there, in comm, so
every report gets through. A `land` order from the GCS (the mission is winding up, e.g. at its
timeout) ends the pattern where it is: it stops, flies home and lands the same way. That behaviour
is `ExplorerCore` (agents/core/explorer.py); this module is its driver: the take-off, the one loop
of agents/driver.py, and the detections from its camera (`sim/sensors/<id>/detections`), batched
into reports that stay in the GCS link's outbox until acknowledged.
"""

from __future__ import annotations

import logging
import sys
from collections.abc import Sequence

from agents.core.explorer import ExplorerCore, explorer_core
from agents.driver import Driver, take_off
from agents.node import AgentConfig, AgentContext, agent_main
from agents.pilot import Pilot
from protocol import keys, topics
from protocol.messages import DetectedPoi, PoiDetections
from protocol.scenario import Scenario
from protocol.transport.runtime import Stopped

log = logging.getLogger(__name__)

TAKEOFF_ALT_M = 3.0  # [m]
REPORT_PERIOD_S = 1.0  # [s] sim time between detection reports


class DetectionReporter:
    """Turns the camera's detections into numbered reports for the GCS, each POI reported once."""

    def __init__(self, ctx: AgentContext) -> None:
        self.ctx = ctx
        self._inbox = ctx.bus.subscribe(keys.sensor_detections(ctx.bus.ns, ctx.drone_id), PoiDetections, capacity=64)
        self._known: set[str] = set()
        self._batch: dict[str, DetectedPoi] = {}
        self._seq = 0
        self._next_report_s = 0.0

    def poll(self) -> None:
        for _key, msg in self._inbox.drain():
            for poi in msg.pois:
                if poi.poi_id not in self._known:
                    self._known.add(poi.poi_id)
                    self._batch[poi.poi_id] = poi
        now = self.ctx.clock.now_s()
        if self._batch and now >= self._next_report_s:
            self._next_report_s = now + REPORT_PERIOD_S
            self._seq += 1
            rid = f"{self.ctx.drone_id}/d{self._seq:04d}"
            report = PoiDetections(t_s=now, drone_id=self.ctx.drone_id, report_id=rid, pois=tuple(self._batch.values()))
            self.ctx.link.queue(topics.DETECTIONS, rid, report)
            log.info("report %s: %d new POIs (%d seen so far)", rid, len(self._batch), len(self._known))
            self._batch = {}


def prepare(cfg: AgentConfig, scenario: Scenario) -> ExplorerCore:
    """Before the mission clock runs: the coverage pattern and the path planner's grid (about half
    a second of CPU, seconds under load, that would otherwise delay the take-off)."""
    return explorer_core(cfg.drone_id, cfg.team, scenario)


def fly_coverage(ctx: AgentContext) -> int:
    core: ExplorerCore = ctx.prepared
    reporter = DetectionReporter(ctx)
    try:
        took_off_at_s = take_off(ctx, TAKEOFF_ALT_M)
    except Stopped:
        return 0
    # Landed, the loop goes on (on the ground, in comm) until every report is acknowledged and we
    # are told to stop.
    return Driver(ctx, core, Pilot(ctx.vehicle, ctx.clock, ctx.stop), on_pass=reporter.poll).run(took_off_at_s)


def main(argv: Sequence[str] | None = None) -> int:
    return agent_main("explorer", __doc__, argv, fly_coverage, prepare)


if __name__ == "__main__":
    sys.exit(main())
