"""The explorer's behaviour as a pure core: its share of the coverage pattern, then home and land.

    TAKING_OFF --(first tick)--> EXPLORING --(pattern flown, or a `land` order)--> RETURNING
        --(settled over its waiting slot)--> LANDING --(on the ground)--> LANDED

EXPLORING flies the transit to the first ring (FlyPath), then each ring and the climb to the next
(FlyRun); a `land` order from the GCS (the mission is winding up, e.g. at its timeout) ends it
where it is: stop short, settle, then RETURNING as after a finished pattern. RETURNING flies home
(FlyPath) and settles there. The reports (`AssignmentProgress` phases) are "takeoff" on start,
"exploring", "returning" and, once down, "completed"; the status tells the phase as its activity.
The detections its camera makes are reported by its driver (agents/explorer.py), not here.
"""

from __future__ import annotations

import logging
from enum import Enum
from typing import NamedTuple

import numpy as np

from agents.core.actions import Action, Controls, Land, Pose, Report
from agents.core.flight_context import CommGeometry, FlightContext
from agents.core.fly_path import FlyPath
from agents.core.fly_run import FlyRun
from agents.core.give_way import GiveWay
from agents.core.steps import HoldUntil, Step, settle_at, stop_ahead
from agents.node import CoreStatus
from agents.planners.astar import PathPlanner
from agents.planners.coverage import CoverageConfig, CoverageLayer, coverage_layers
from agents.planners.deconflict import DeconflictConfig
from agents.site import known_boxes, parking_boxes
from protocol.camera import EXPLORER_CAMERA
from protocol.home_slots import home_slots
from protocol.messages import Command, TrafficEntry
from protocol.scenario import Scenario, role_of

log = logging.getLogger(__name__)

CRUISE_M_S = 12.0  # [m/s] along the coverage ring (far out: the view changes slowly)
TRANSIT_M_S = 10.0  # [m/s] to and from the ring
CLIMB_M_S = 3.0  # [m/s] from one ring up to the next (structures too tall for one)
ACCEL_M_S2 = 4.0  # [m/s^2]
RING_PATIENCE_S = 4.0  # [s] waiting for a drone in the way on a ring before flying round it
# On the rings it gives way like any drone, but a photographer hovering on the ring (waiting at
# home, or done) will not move off it: fly round soon rather than wait long.
RING_GIVE_WAY = DeconflictConfig(patience_s=RING_PATIENCE_S, patience_step_s=1.0)


class Phase(Enum):
    TAKING_OFF = "taking_off"
    EXPLORING = "exploring"
    RETURNING = "returning"
    LANDING = "landing"
    LANDED = "landed"


class Stage(Enum):
    """What the current step is, within a phase."""

    NONE = "none"  # taking off, landing, landed: no step of ours
    TO_RING = "to_ring"  # exploring: the transit to the first ring
    ON_RUN = "on_run"  # exploring: a ring, or the climb to the next
    STOPPING = "stopping"  # exploring, told to land: at rest where it stopped
    STUCK = "stuck"  # exploring: no path to the ring, hovering where it is
    GOING_HOME = "going_home"  # returning: the path home
    SETTLING_HOME = "settling_home"  # returning: at rest over its waiting slot


class CoverageRun(NamedTuple):
    points_W: np.ndarray
    yaws_rad: np.ndarray
    v_max_m_s: float


def coverage_runs(layers: list[CoverageLayer]) -> list[CoverageRun]:
    """The runs flown in order: each ring at CRUISE_M_S, and between two the climb at CLIMB_M_S."""
    runs = []
    for layer, nxt in zip(layers, [*layers[1:], None]):
        runs.append(CoverageRun(layer.points_W, layer.yaws_rad, CRUISE_M_S))
        if nxt is not None:
            runs.append(
                CoverageRun(
                    np.array([layer.points_W[-1], nxt.points_W[0]]),
                    np.array([layer.yaws_rad[-1], nxt.yaws_rad[0]]),
                    CLIMB_M_S,
                )
            )
    return runs


class ExplorerCore:
    def __init__(self, fc: FlightContext, layers: list[CoverageLayer], home_W: np.ndarray) -> None:
        self.fc, self.controls = fc, fc.controls
        self.layers, self.home_W = layers, np.asarray(home_W, float)
        self.runs = coverage_runs(layers)
        # Two give-way machines, as two drones' worth of patience: the transits' (default) and the
        # rings' (short); each remembers where its own patience ran out.
        self.transit_give_way = GiveWay(fc)
        self.ring_give_way = GiveWay(fc, RING_GIVE_WAY)
        self.phase, self.stage = Phase.TAKING_OFF, Stage.NONE
        self.coverage_done = False
        self.land_ordered = False
        self._step: Step | None = None
        self._run = 0  # index of the run flown now (ON_RUN)

    @property
    def flight_id(self) -> str:
        return f"{self.fc.drone_id}-flight"

    @property
    def coverage_id(self) -> str:
        return f"{self.fc.drone_id}-coverage"

    # ---- events ------------------------------------------------------------------------------
    def start(self, now_s: float, pose: Pose, took_off_at_s: float) -> None:
        """Airborne and streaming a hover where it is (the driver took off)."""
        self.controls.hover(pose.p_W, pose.yaw_rad, now_s)
        self._report(self.flight_id, "takeoff", took_off_at_s)

    def on_order(self, order, now_s: float) -> None:
        if not (isinstance(order, Command) and order.command == "land"):
            log.warning("ignoring %s: not an order an explorer carries out", type(order).__name__)
        elif self.phase in (Phase.TAKING_OFF, Phase.EXPLORING):
            self.land_ordered = True  # acted on at the next tick (it has the pose)
        else:
            log.info("told to land while %s: on its way down already", self.phase.value)

    def on_traffic(self, others: tuple[TrafficEntry, ...]) -> None:
        self.fc.traffic = others

    def on_late(self, delay_s: float) -> None:
        """The actions of the last tick were carried out `delay_s` after its `now`."""
        self.controls.started_late(delay_s)

    def on_landed(self, now_s: float) -> None:
        self._enter(Phase.LANDED, Stage.NONE)
        self._report(self.coverage_id, "completed", now_s)

    def status(self) -> CoreStatus:
        return CoreStatus(
            activity=self.phase.value,
            coverage_done=self.coverage_done,
            plan=self.controls.plan,
            giving_way_to=self.fc.giving_way_to,
        )

    # ---- the machine -------------------------------------------------------------------------
    def tick(self, now_s: float, pose: Pose) -> list[Action]:
        if self.phase is Phase.TAKING_OFF:
            self._explore(now_s, pose)
        if self.phase is Phase.EXPLORING and self.land_ordered and self.stage is not Stage.STOPPING:
            self._stop(now_s, pose)
        # A step over leads straight into the next within the tick (as the flight went on at once).
        for _ in range(4):
            if self._step is None or not self._step.tick(now_s, pose):
                break
            self._step_done(now_s)
        return self.controls.take()

    def _step_done(self, now_s: float) -> None:
        stage, step = self.stage, self._step
        if stage is Stage.TO_RING or stage is Stage.ON_RUN:
            self._run = 0 if stage is Stage.TO_RING else self._run + 1
            if self._run < len(self.runs):
                self._fly_run(now_s)
                return
            self.coverage_done = True
            log.info("coverage flown; returning")
            last = self.layers[-1]
            self._return(now_s, last.points_W[-1], float(last.yaws_rad[-1]))
        elif stage is Stage.STOPPING:
            assert isinstance(step, HoldUntil)
            self._return(now_s, step.p_W, step.yaw_rad)
        elif stage is Stage.GOING_HOME:
            assert isinstance(step, FlyPath)
            settle = settle_at(self.controls, self.home_W, step.yaw_end, now_s, 0.5, 0.3, 10.0)
            self._enter(Phase.RETURNING, Stage.SETTLING_HOME, settle)
        elif stage is Stage.SETTLING_HOME:
            self._land(now_s)

    def _explore(self, now_s: float, pose: Pose) -> None:
        self._report(self.coverage_id, "exploring", now_s)
        first = self.layers[0]
        path = self._plan(pose.p_W, first.points_W[0])
        if path is None:
            # A raise would end the agent and leave its drone in the air without a setpoint stream
            # (the autopilot falls back to hold, nobody lands it) and the GCS without its status.
            # Hovering here keeps it where it is known to be clear, and under the GCS's orders: its
            # land order (the mission timeout at the latest) brings it home or down.
            self.controls.hover(pose.p_W, pose.yaw_rad, now_s)
            self._enter(Phase.EXPLORING, Stage.STUCK)
            return
        transit = FlyPath(
            self.fc,
            self.transit_give_way,
            path,
            pose.yaw_rad,
            float(first.yaws_rad[0]),
            TRANSIT_M_S,
            ACCEL_M_S2,
            now_s,
        )
        self._enter(Phase.EXPLORING, Stage.TO_RING, transit)

    def _fly_run(self, now_s: float) -> None:
        run = self.runs[self._run]
        step = FlyRun(
            self.fc, self.ring_give_way, run.points_W, run.yaws_rad, run.v_max_m_s, TRANSIT_M_S, ACCEL_M_S2, now_s
        )
        self._enter(Phase.EXPLORING, Stage.ON_RUN, step)

    def _stop(self, now_s: float, pose: Pose) -> None:
        """Told to land: the coverage ends here; the step it was on is dropped (its plan and its
        waiting with it)."""
        log.warning("told to land while exploring; stopping and going home")
        self.controls.clear_plan()
        self.fc.giving_way_to = ()
        where, heading = stop_ahead(self.controls, now_s, pose)
        self._enter(Phase.EXPLORING, Stage.STOPPING, settle_at(self.controls, where, heading, now_s, 0.5, 0.3, 10.0))

    def _return(self, now_s: float, where_W: np.ndarray, heading_rad: float) -> None:
        self._enter(Phase.RETURNING, Stage.NONE)
        self._report(self.coverage_id, "returning", now_s)
        path = self._plan(where_W, self.home_W)
        if path is None:
            # No way home (see _explore for why not raise): land where it is, rather than hover
            # until the battery decides.
            self._land(now_s)
            return
        home = FlyPath(self.fc, self.transit_give_way, path, heading_rad, heading_rad, TRANSIT_M_S, ACCEL_M_S2, now_s)
        self._enter(Phase.RETURNING, Stage.GOING_HOME, home)

    def _land(self, now_s: float) -> None:
        self.controls.clear_plan()
        self._enter(Phase.LANDING, Stage.NONE)
        self.controls.actions.append(Land())

    # ---- helpers -----------------------------------------------------------------------------
    def _enter(self, phase: Phase, stage: Stage, step: Step | None = None) -> None:
        if phase is not self.phase:
            log.info("%s -> %s", self.phase.value, phase.value)
        self.phase, self.stage, self._step = phase, stage, step

    def _plan(self, a_W: np.ndarray, b_W: np.ndarray) -> list[np.ndarray] | None:
        path = self.fc.planner.plan(np.asarray(a_W, float), np.asarray(b_W, float))
        if path is None:
            log.error("no collision-free path from %s to %s", np.round(a_W, 1), np.round(b_W, 1))
        return path

    def _report(self, assignment_id: str, phase: str, t_s: float) -> None:
        self.controls.actions.append(Report(assignment_id, phase, t_s))


def explorer_core(drone_id: str, team: tuple[str, ...], scenario: Scenario) -> ExplorerCore:
    """The core of explorer `drone_id`: its share of the coverage pattern (the explorers of `team`
    split it, each computing the same split), its waiting slot, its path planner."""
    explorers = sorted(d for d in team if role_of(d) == "explorer")
    starts = [np.asarray(scenario.drone(d).start_W) for d in explorers]
    antenna = np.asarray(scenario.antenna_W, float)
    layers = coverage_layers(
        scenario.structure_boxes(),
        antenna,
        starts,
        explorers.index(drone_id),
        EXPLORER_CAMERA,
        scenario.comm.d_max_m,
        CoverageConfig(survey_m_s=CRUISE_M_S, transit_m_s=TRANSIT_M_S),
    )
    home = np.asarray(home_slots(scenario, team)[drone_id])
    # The grid spans the pattern, the start and the slot: a GCS well away from the structure
    # puts both outside the workspace.
    pts = np.vstack([L.points_W for L in layers] + [home, np.asarray(scenario.drone(drone_id).start_W, float)])
    lo = np.minimum(np.asarray(scenario.workspace_min_W), pts.min(axis=0)) - 10
    hi = np.maximum(np.asarray(scenario.workspace_max_W), pts.max(axis=0)) + 10
    boxes = known_boxes(scenario) + parking_boxes(scenario, team, drone_id)
    planner = PathPlanner(boxes, lo, hi, margin_m=2.0, resolution_m=2.0)
    comm = CommGeometry(antenna, scenario.comm.d_max_m, tuple(scenario.boxes()))
    return ExplorerCore(FlightContext(drone_id, tuple(team), Controls(), planner, comm), layers, home)
