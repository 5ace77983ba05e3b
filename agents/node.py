"""What both drone agents share: arguments, the bus, the clock, the vehicle, the GCS link, status.

An agent's `run` gets an `AgentContext` with all of these open, and closes nothing itself:
`agent_main` closes the link, the vehicle and the bus on every path out.
"""

from __future__ import annotations

import argparse
import logging
import re
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from agents.link import GcsLink
from protocol import keys, topics
from protocol.clock import SimClock
from protocol.errors import ConfigError
from protocol.geometry import yaw_of_quat
from protocol.keys import RunNamespace
from protocol.messages import (
    DRONE_ID_PATTERN,
    NO_PLAN,
    AgentReady,
    AssignmentProgress,
    DroneStatus,
    PlannedPath,
    vec3,
)
from protocol.scenario import Scenario, load_scenario, role_of
from protocol.transport.bus import Bus, BusConfig, open_bus
from protocol.transport.runtime import (
    OneLineArgumentParser,
    add_common_args,
    mark_run,
    run_main,
    setup_logging,
    stop_on_signals,
    wait_for_clock,
)

log = logging.getLogger(__name__)

# Photographer planners: minimum-time SCP trajectories (falling back to A* per cluster), or A*
# paths flown stop-and-go (the paper's baseline).
PLANNERS = ("scp", "astar")

if TYPE_CHECKING:  # MAVSDK loads only once the arguments are known good (see main)
    from agents.vehicle import Vehicle


@dataclass(frozen=True)
class AgentConfig:
    run: str
    router: str
    drone_id: str
    mavlink_port: int
    scenario_path: str
    team: tuple[str, ...] = ()  # every drone id of the mission (explorers split coverage by it)
    planner: str = "scp"  # photographers: how trajectories are planned
    connect_timeout_s: float = 60.0
    # The autopilot listens on mavlink_port (it bound the port and reported it) and the vehicle
    # sends to it (--autopilot-port); else the vehicle listens there itself (--mavlink-port).
    autopilot_listens: bool = False

    def __post_init__(self) -> None:
        if not re.fullmatch(DRONE_ID_PATTERN, self.drone_id):
            raise ConfigError(f"--id: must look like explorer-1 or photographer-2, got {self.drone_id!r}")
        if not 1024 <= self.mavlink_port <= 65535:
            flag = "--autopilot-port" if self.autopilot_listens else "--mavlink-port"
            raise ConfigError(f"{flag}: must be in [1024, 65535], got {self.mavlink_port}")


@dataclass
class AgentContext:
    cfg: AgentConfig
    scenario: Scenario
    bus: Bus
    clock: SimClock
    vehicle: Vehicle
    link: GcsLink
    stop: threading.Event
    activity: str = "boot"
    assignment_id: str = ""
    coverage_done: bool = False
    reports: int = 0
    prepared: object = None  # what the agent's `prepare` hook built before the clock started
    plan: PlannedPath = NO_PLAN  # the flight it is on, told to the GCS (and through it the others)
    giving_way_to: tuple[str, ...] = ()  # the drones it hovers for now (told likewise)

    @property
    def drone_id(self) -> str:
        return self.cfg.drone_id

    def report(
        self,
        assignment_id: str,
        phase: str,
        captured: tuple[str, ...] = (),
        compute_s: float = 0.0,
        t_s: float | None = None,
        detail: str = "",
    ) -> None:
        """Queue a phase change (that began at `t_s`, default now) for the GCS, kept until acknowledged."""
        self.reports += 1
        rid = f"{assignment_id}/{self.reports:03d}-{phase}"
        self.link.queue(
            topics.PROGRESS,
            rid,
            AssignmentProgress(
                t_s=self.clock.now_s() if t_s is None else t_s,
                drone_id=self.drone_id,
                report_id=rid,
                assignment_id=assignment_id,
                phase=phase,
                pois_captured=captured,
                compute_s=compute_s,
                detail=detail,
            ),
        )

    def take_off(self, altitude_m: float) -> None:
        """Arm and take off; tells the GCS when (the mission duration starts at the first take-off)."""
        self.activity = "taking_off"
        self.vehicle.wait_healthy(timeout_s=30.0)  # health, position and home known before arming
        self.vehicle.arm()
        t_s = self.clock.now_s()
        self.vehicle.take_off(altitude_m)
        self.report(f"{self.drone_id}-flight", "takeoff", t_s=t_s)

    def status(self) -> DroneStatus | None:
        """The heartbeat for the GCS; None until the vehicle's telemetry has a position."""
        v = self.vehicle
        p, vel, q = np.asarray(v.position_W), np.asarray(v.velocity_W), np.asarray(v.q_BW)
        if not (np.all(np.isfinite(p)) and np.all(np.isfinite(vel)) and np.all(np.isfinite(q))):
            return None
        return DroneStatus(
            t_s=self.clock.now_s(),
            drone_id=self.drone_id,
            role=role_of(self.drone_id),
            p_W=vec3(p),
            v_W=vec3(vel),
            yaw_rad=yaw_of_quat(q),
            activity=self.activity,
            assignment_id=self.assignment_id,
            coverage_done=self.coverage_done,
            outbox_pending=self.link.pending(),
            in_air=bool(v.in_air),
            plan=self.plan,
            giving_way_to=self.giving_way_to,
        )


def build_parser(role: str, doc: str) -> argparse.ArgumentParser:
    parser = OneLineArgumentParser(prog=f"flocksight {role}", description=doc.split("\n")[0])
    add_common_args(parser)
    parser.add_argument("--id", required=True, help=f"drone id, e.g. {role}-1")
    port = parser.add_mutually_exclusive_group(required=True)
    port.add_argument("--mavlink-port", type=int, help="UDP port to listen on, where its autopilot sends to")
    port.add_argument(
        "--autopilot-port", type=int, help="UDP port its autopilot listens on (autopilot --mavlink-listen): send to it"
    )
    parser.add_argument("--scenario", required=True, help="site description (structure boxes, GCS, comm)")
    parser.add_argument(
        "--team", default=None, help="comma-separated drone ids of the mission (default: the scenario's)"
    )
    if role == "photographer":
        parser.add_argument("--planner", choices=PLANNERS, default="scp", help="trajectory planner")
    return parser


def agent_main(
    role: str,
    doc: str,
    argv: Sequence[str] | None,
    body: Callable[[AgentContext], int],
    prepare: Callable[[AgentConfig, Scenario], object] | None = None,
) -> int:
    """Run an agent: `prepare` (slow set-up, e.g. compiling a planner) runs before the mission
    clock starts and announces the agent ready; `body` then flies the mission."""
    args = build_parser(role, doc).parse_args(argv)
    mark_run(args.run)

    def run() -> int:
        setup_logging(args.log_level, args.id)
        scenario = load_scenario(args.scenario)
        team = (
            tuple(d.drone_id for d in scenario.drones)
            if args.team is None
            else tuple(t for t in args.team.split(",") if t)
        )
        listens = args.autopilot_port is not None
        cfg = AgentConfig(
            run=args.run,
            router=args.router,
            drone_id=args.id,
            mavlink_port=args.autopilot_port if listens else args.mavlink_port,
            autopilot_listens=listens,
            scenario_path=args.scenario,
            team=team,
            planner=getattr(args, "planner", "scp"),
        )
        if role_of(cfg.drone_id) != role:
            raise ConfigError(f"--id: {cfg.drone_id} is not a {role}")
        if cfg.drone_id not in team:
            raise ConfigError(f"--id: {cfg.drone_id} is not in the team {','.join(team)}")
        stop = stop_on_signals()
        from agents.vehicle import Vehicle  # MAVSDK loads only once the arguments are known good

        with open_bus(BusConfig(router_endpoint=cfg.router), RunNamespace(cfg.run)) as bus:
            t0 = time.perf_counter()
            prepared = prepare(cfg, scenario) if prepare is not None else None
            try:
                ready = AgentReady(t_s=0.0, drone_id=cfg.drone_id, prepare_s=time.perf_counter() - t0)
                clock = wait_for_clock(
                    bus, stop, while_waiting=lambda: bus.publish(keys.ready(bus.ns, cfg.drone_id), ready)
                )
                if cfg.autopilot_listens:
                    vehicle = Vehicle.connect(autopilot_port=cfg.mavlink_port, timeout_s=cfg.connect_timeout_s)
                else:
                    vehicle = Vehicle.connect(port=cfg.mavlink_port, timeout_s=cfg.connect_timeout_s)
                ctx: AgentContext | None = None
                try:
                    ctx = AgentContext(
                        cfg,
                        scenario,
                        bus,
                        clock,
                        vehicle,
                        link=None,  # type: ignore[arg-type]  # set just below: the link reads ctx.status
                        stop=stop,
                        prepared=prepared,
                    )
                    ctx.link = GcsLink(bus, cfg.drone_id, clock, ctx.status).start()
                    return body(ctx)
                finally:
                    if ctx is not None and ctx.link is not None:
                        ctx.link.close()
                    vehicle.close()
            finally:
                close = getattr(prepared, "close", None)
                if close is not None:  # e.g. the photographer's planning process
                    close()

    return run_main(run, role)
