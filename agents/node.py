"""What both drone agents share: arguments, the bus, the clock, the vehicle, the GCS link, status.

An agent's `run` gets an `AgentContext` with all of these open, and closes nothing itself:
`agent_main` closes the link, the vehicle and the bus on every path out.
"""

from __future__ import annotations

import argparse
import contextlib
import logging
import re
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np

from agents.link import GcsLink
from protocol import keys
from protocol.errors import ConfigError
from protocol.geometry import yaw_of_quat
from protocol.keys import RunNamespace
from protocol.messages import (
    NO_PLAN,
    AgentReady,
    DroneStatus,
    PlannedPath,
    vec3,
)
from protocol.scenario import Scenario, load_scenario, role_of
from protocol.transport.bus import Bus, BusConfig, open_bus
from protocol.transport.lockstep import LockstepClock
from protocol.transport.runtime import (
    CLOCK,
    Clock,
    OneLineArgumentParser,
    add_common_args,
    mark_run,
    run_main,
    setup_logging,
    stop_on_signals,
    wait_for_clock,
)
from protocol.vocabulary import DRONE_ID_PATTERN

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


class CoreStatus(NamedTuple):
    """What a drone's core tells the GCS in its heartbeat (the rest of DroneStatus is telemetry)."""

    activity: str = "boot"
    assignment_id: str = ""
    coverage_done: bool = False
    plan: PlannedPath = NO_PLAN  # the flight it is on, told to the GCS (and through it the others)
    giving_way_to: tuple[str, ...] = ()  # the drones it hovers for now (told likewise)
    on_contract: bool = False  # keeping to what the GCS approved for it


class StatusBoard:
    """The core's last status, written by the driver's loop and read by the link's heartbeat
    thread: one immutable value swapped whole, so a reader never sees half an update."""

    def __init__(self) -> None:
        self._status = CoreStatus()

    def get(self) -> CoreStatus:
        return self._status

    def set(self, status: CoreStatus) -> None:
        self._status = status

    def set_activity(self, activity: str) -> None:
        self._status = self._status._replace(activity=activity)


@dataclass(frozen=True)
class AgentContext:
    """The wiring of one agent, open for its whole run (closed by `agent_main`)."""

    cfg: AgentConfig
    scenario: Scenario
    bus: Bus
    clock: Clock
    vehicle: Vehicle
    link: GcsLink
    stop: threading.Event
    board: StatusBoard
    prepared: Any = None  # what the agent's `prepare` hook built before the clock started

    @property
    def drone_id(self) -> str:
        return self.cfg.drone_id

    def status(self) -> DroneStatus | None:
        return drone_status(self.drone_id, self.clock, self.vehicle, self.board.get(), self.link.pending())

    def blocking(self) -> contextlib.AbstractContextManager[None]:
        """Around a call that blocks on the vehicle (arm, take-off, land): under the lockstep the
        ticks go on meanwhile (the link stepped on each), else nothing to do."""
        if isinstance(self.clock, LockstepClock):
            return self.clock.passive(self.stop, on_tick=self.link.step)
        return contextlib.nullcontext()


def drone_status(drone_id: str, clock: Clock, vehicle, core: CoreStatus, outbox_pending: int) -> DroneStatus | None:
    """The heartbeat for the GCS; None until the vehicle's telemetry has a position."""
    p, vel, q = np.asarray(vehicle.position_W), np.asarray(vehicle.velocity_W), np.asarray(vehicle.q_BW)
    if not (np.all(np.isfinite(p)) and np.all(np.isfinite(vel)) and np.all(np.isfinite(q))):
        return None
    return DroneStatus(
        t_s=clock.now_s(),
        drone_id=drone_id,
        role=role_of(drone_id),
        p_W=vec3(p),
        v_W=vec3(vel),
        yaw_rad=yaw_of_quat(q),
        activity=core.activity,
        assignment_id=core.assignment_id,
        coverage_done=core.coverage_done,
        outbox_pending=outbox_pending,
        in_air=bool(vehicle.in_air),
        plan=core.plan,
        giving_way_to=core.giving_way_to,
        on_contract=core.on_contract,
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
                    bus,
                    stop,
                    while_waiting=lambda: bus.publish(keys.ready(bus.ns, cfg.drone_id), ready),
                    member=cfg.drone_id,
                )
                passive = clock.passive(stop) if isinstance(clock, LockstepClock) else contextlib.nullcontext()
                with passive:  # (under the lockstep the run goes on while MAVSDK connects)
                    if cfg.autopilot_listens:
                        vehicle = Vehicle.connect(autopilot_port=cfg.mavlink_port, timeout_s=cfg.connect_timeout_s)
                    else:
                        vehicle = Vehicle.connect(port=cfg.mavlink_port, timeout_s=cfg.connect_timeout_s)
                board = StatusBoard()
                link: GcsLink | None = None
                try:
                    link = GcsLink(
                        bus,
                        cfg.drone_id,
                        clock,
                        lambda: drone_status(cfg.drone_id, clock, vehicle, board.get(), link.pending() if link else 0),
                    ).start()
                    return body(AgentContext(cfg, scenario, bus, clock, vehicle, link, stop, board, prepared))
                finally:
                    if link is not None:
                        link.close()
                    vehicle.close()
            finally:
                close = getattr(prepared, "close", None)
                if close is not None:  # e.g. the photographer's planning process
                    close()
                if isinstance(CLOCK.clock, LockstepClock):
                    CLOCK.clock.close()

    return run_main(run, role)
