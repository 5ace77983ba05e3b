"""The explorer: flies its share of the coverage pattern and reports the POIs it sees.

The pattern (agents.planners.coverage) is a wide ring round the structure from which the camera
sees each side whole; flown at speed, it finds the POIs in one lap, and the explorer is back in
comm (and its reports through) soon after.

    python -m agents.explorer --run RUN --router EP --id explorer-1 --mavlink-port P --scenario FILE

Detections from its camera (`sim/sensors/<id>/detections`) are batched into reports that stay in
the GCS link's outbox until acknowledged. When its pattern is flown it returns to its waiting slot
near the GCS and lands there, in comm, so every report gets through. A `land` order from the GCS
(the mission is winding up, e.g. at its timeout) ends the pattern where it is: it stops, flies home
and lands the same way.
"""

from __future__ import annotations

import logging
import sys
from collections.abc import Callable, Sequence

import numpy as np

from agents.node import AgentContext, agent_main
from agents.pilot import Pilot
from agents.planners.astar import PathPlanner, PlanningError
from agents.planners.coverage import CoverageConfig, coverage_layers
from agents.planners.deconflict import DeconflictConfig
from agents.site import known_boxes, parking_boxes
from agents.traffic_flight import TrafficAwareFlight
from agents.vehicle import Setpoint
from protocol import keys, topics
from protocol.camera import EXPLORER_CAMERA
from protocol.geometry import yaw_of_quat
from protocol.home_slots import home_slots
from protocol.messages import Command, DetectedPoi, PoiDetections
from protocol.scenario import role_of
from protocol.transport.runtime import Stopped

log = logging.getLogger(__name__)

CRUISE_M_S = 12.0  # [m/s] along the coverage ring (far out: the view changes slowly)
TRANSIT_M_S = 10.0  # [m/s] to and from the ring
CLIMB_M_S = 3.0  # [m/s] from one ring up to the next (structures too tall for one)
ACCEL_M_S2 = 4.0  # [m/s^2]
RING_PATIENCE_S = 4.0  # [s] waiting for a drone in the way on a ring before flying round it
TAKEOFF_ALT_M = 3.0  # [m]
REPORT_PERIOD_S = 1.0  # [s] sim time between detection reports


class LandOrdered(Exception):
    """The GCS told this explorer to land: its coverage ends where it is."""


def land_order_watch(ctx: AgentContext, on_tick: Callable[[], None]) -> Callable[[], None]:
    """`on_tick`, then a look at the GCS's orders: raises LandOrdered on a `land` (the link has
    acknowledged it already); anything else is not for an explorer and is logged and dropped."""

    def tick() -> None:
        on_tick()
        order = ctx.link.next_order()
        if isinstance(order, Command) and order.command == "land":
            raise LandOrdered(order.command_id)
        if order is not None:
            log.warning("ignoring %s: not an order an explorer carries out", type(order).__name__)

    return tick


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

    @property
    def seen(self) -> int:
        return len(self._known)


def fly_coverage(ctx: AgentContext) -> int:
    scenario = ctx.scenario
    explorers = sorted(d for d in ctx.cfg.team if role_of(d) == "explorer")
    index = explorers.index(ctx.drone_id)
    boxes = known_boxes(scenario)
    starts = [np.asarray(scenario.drone(d).start_W) for d in explorers]
    structure, antenna = scenario.structure_boxes(), np.asarray(scenario.antenna_W)
    layers = coverage_layers(
        structure,
        antenna,
        starts,
        index,
        EXPLORER_CAMERA,
        scenario.comm.d_max_m,
        CoverageConfig(survey_m_s=CRUISE_M_S, transit_m_s=TRANSIT_M_S),
    )
    home = np.asarray(home_slots(scenario, ctx.cfg.team)[ctx.drone_id])
    lo = np.minimum(np.asarray(scenario.workspace_min_W), np.min([L.points_W.min(axis=0) for L in layers], axis=0)) - 10
    hi = np.maximum(np.asarray(scenario.workspace_max_W), np.max([L.points_W.max(axis=0) for L in layers], axis=0)) + 10
    planner = PathPlanner(
        boxes + parking_boxes(scenario, ctx.cfg.team, ctx.drone_id), lo, hi, margin_m=2.0, resolution_m=2.0
    )
    reporter = DetectionReporter(ctx)
    pilot = Pilot(ctx.vehicle, ctx.clock, ctx.stop)
    flight = TrafficAwareFlight(ctx, pilot, planner, TRANSIT_M_S, ACCEL_M_S2)
    # On the rings it gives way like any drone, but a photographer hovering on the ring (waiting at
    # home, or done) will not move off it: fly round soon rather than wait long.
    rings = TrafficAwareFlight(
        ctx, pilot, planner, TRANSIT_M_S, ACCEL_M_S2, DeconflictConfig(patience_s=RING_PATIENCE_S, patience_step_s=1.0)
    )
    try:
        ctx.take_off(TAKEOFF_ALT_M)
        here = np.asarray(ctx.vehicle.position_W)
        yaw = yaw_of_quat(ctx.vehicle.q_BW)
        ctx.vehicle.offboard_start(Setpoint.position(here, yaw_rad=yaw))
        pilot.start(here, yaw)
        ctx.activity = "exploring"
        coverage = f"{ctx.drone_id}-coverage"
        ctx.report(coverage, "exploring")
        exploring = land_order_watch(ctx, reporter.poll)
        last = layers[-1]
        where, heading = last.points_W[-1], float(last.yaws_rad[-1])
        try:
            transit(flight, here, layers[0].points_W[0], yaw, float(layers[0].yaws_rad[0]), exploring)
            for k, layer in enumerate(layers):
                rings.fly_run(layer.points_W, layer.yaws_rad, CRUISE_M_S, exploring)
                if k + 1 < len(layers):
                    nxt = layers[k + 1]
                    rings.fly_run(
                        np.array([layer.points_W[-1], nxt.points_W[0]]),
                        np.array([layer.yaws_rad[-1], nxt.yaws_rad[0]]),
                        CLIMB_M_S,
                        exploring,
                    )
            ctx.coverage_done = True
            log.info("coverage flown: %d POIs seen; returning", reporter.seen)
        except LandOrdered:
            where, heading = rings.stop_ahead()
            log.warning("told to land while exploring (%d POIs seen); stopping and going home", reporter.seen)
            pilot.hold_until(where, heading, lambda: pilot.settled_at(where, 0.5, 0.3), 10.0, reporter.poll)
        ctx.activity = "returning"
        ctx.report(coverage, "returning")
        transit(flight, where, home, heading, heading, reporter.poll)
        pilot.hold_until(home, heading, lambda: pilot.settled_at(home, 0.5, 0.3), 10.0, reporter.poll)
        ctx.activity = "landing"
        pilot.halt()
        ctx.vehicle.offboard_stop()
        ctx.vehicle.land()
        ctx.vehicle.wait_landed(timeout_s=120.0)
        ctx.activity = "landed"
        ctx.report(coverage, "completed")
        # Stay up (on the ground, in comm) until every report is acknowledged and we are told to stop.
        while not ctx.stop.wait(0.1):
            reporter.poll()
    except Stopped:
        pass
    return 0


def transit(flight: TrafficAwareFlight, a: np.ndarray, b: np.ndarray, yaw_a: float, yaw_b: float, on_tick) -> None:
    path = flight.planner.plan(np.asarray(a), np.asarray(b))
    if path is None:
        raise PlanningError(f"no collision-free path from {np.round(a, 1)} to {np.round(b, 1)}")
    flight.fly_path(path, yaw_a, yaw_b, on_tick)


def main(argv: Sequence[str] | None = None) -> int:
    return agent_main("explorer", __doc__, argv, fly_coverage)


if __name__ == "__main__":
    sys.exit(main())
