"""Fakes shared by the agents' tests: a sim clock the tests move by hand, a pilot that puts the
vehicle exactly on each setpoint as that clock advances, a vehicle that is wherever that pilot put
it, an in-memory bus (encoding and decoding every message, as the real one does), a world camera
answering on that bus, and an AgentContext built of them; `SimStop`, which runs a driver's loop in
sim time; `StepCore`, one flight step as a core (for tests.agents.core_harness)."""

from __future__ import annotations

import threading
from collections.abc import Callable

import numpy as np

from agents.core.actions import Pose
from agents.core.flight_context import FlightContext
from agents.core.steps import Step
from agents.link import GcsLink
from agents.node import AgentConfig, AgentContext, CoreStatus, StatusBoard, drone_status
from agents.trajectory import Hold
from agents.vehicle import Setpoint
from protocol import keys
from protocol.geometry import quat_from_yaw
from protocol.messages import CaptureRequest, PhotoPoi, PhotoRecord
from protocol.scenario import load_scenario
from tests.fake_bus import FakeBus

DT_S = 0.05  # [s] sim time per setpoint


class FakeClock:
    def __init__(self) -> None:
        self.t = 0.0
        self.speed = 1.0

    def now_s(self) -> float:
        return self.t


class FakePilot:
    """The driver's setpoint stream (agents.pilot.Pilot's interface): `follow` puts the vehicle
    exactly on the streamed setpoint at the clock's time; records where it went (`track`) and
    how fast its setpoints asked it to go (`speeds`)."""

    def __init__(self, clock: FakeClock, start_W=(0.0, 0.0, 10.0)) -> None:
        self.clock = clock
        self.last = Setpoint(np.asarray(start_W, float), np.zeros(3), np.zeros(3), 0.0, 0.0)
        self.track: list[tuple[float, np.ndarray]] = []
        self.speeds: list[tuple[float, float]] = []
        self.streaming = False  # between start() and halt()
        self.leg = None
        self.leg_t0_s = 0.0

    def set_leg(self, leg, t0_s=None) -> None:
        """The driver's stream: from now on the vehicle follows `leg` from `t0_s` (see `follow`)."""
        self.leg, self.leg_t0_s = leg, self.clock.t if t0_s is None else t0_s

    def pause_leg(self, dt_s: float) -> None:
        self.leg_t0_s += dt_s

    def follow(self) -> None:
        """Put the vehicle on the streamed leg's setpoint at the clock's time (while streaming:
        once halted, it stays where the landing put it), and record it."""
        if self.streaming and self.leg is not None:
            self.last = self.leg.sample(self.clock.t - self.leg_t0_s)
            self.track.append((self.clock.t, np.asarray(self.last.p_W, float).copy()))
            self.speeds.append((self.clock.t, float(np.linalg.norm(self.last.v_W))))

    def start(self, p_W, yaw_rad) -> None:
        self.streaming = True
        self.set_leg(Hold(np.asarray(p_W, float), yaw_rad, 0.0))

    def halt(self) -> None:
        self.streaming = False


class FakeVehicle:
    """The vehicle facade: wherever the pilot's last setpoint put it; records the flight commands."""

    def __init__(self, pilot: FakePilot) -> None:
        self.pilot = pilot
        self.in_air = False
        self.calls: list[str] = []

    @property
    def position_W(self) -> np.ndarray:
        return self.pilot.last.p_W

    @property
    def velocity_W(self) -> np.ndarray:
        return self.pilot.last.v_W

    @property
    def q_BW(self) -> tuple[float, float, float, float]:
        return quat_from_yaw(self.pilot.last.yaw_rad)

    def _put(self, z_m: float) -> None:
        p = self.pilot.last.p_W.copy()
        p[2] = z_m
        self.pilot.last = Setpoint(p, np.zeros(3), np.zeros(3), self.pilot.last.yaw_rad, 0.0)

    def wait_healthy(self, timeout_s: float) -> None:
        self.calls.append("wait_healthy")

    def arm(self) -> None:
        self.calls.append("arm")

    def take_off(self, altitude_m: float) -> None:
        self.calls.append("take_off")
        self.in_air = True
        self._put(altitude_m)

    def offboard_start(self, setpoint=None) -> None:
        self.calls.append("offboard_start")

    def offboard_stop(self) -> None:
        self.calls.append("offboard_stop")

    def land(self) -> None:
        self.calls.append("land")
        self._put(0.0)

    def wait_landed(self, timeout_s: float) -> None:
        self.calls.append("wait_landed")
        self.in_air = False


def answer_photos(bus: FakeBus, vehicle: FakeVehicle, views: dict[str, np.ndarray], q: float = 0.99) -> None:
    """The world's camera for one photographer: each CaptureRequest is answered with a photo of
    the vehicle's pose showing (at quality q) every POI whose viewpoint (`views`) it is within 0.5 m of."""

    def photo(_key: str, req: CaptureRequest) -> list[tuple[str, PhotoRecord]]:
        p = np.asarray(vehicle.position_W, float)
        shown = tuple(
            PhotoPoi(pid, q, 1.0, 1.0, 1.0, float(np.linalg.norm(p - v)))
            for pid, v in views.items()
            if np.linalg.norm(p - np.asarray(v)) <= 0.5
        )
        return [
            (
                keys.camera_photo(bus.ns, req.drone_id),
                PhotoRecord(
                    t_s=req.t_s,
                    drone_id=req.drone_id,
                    photo_id=req.photo_id,
                    p_W=tuple(float(x) for x in p),
                    v_W=tuple(float(x) for x in vehicle.velocity_W),
                    q_BW=vehicle.q_BW,
                    pois=shown,
                ),
            )
        ]

    bus.answer(keys.camera_capture(bus.ns, "*"), photo)


class SimStop(threading.Event):
    """The stop event of a driver loop (agents/driver.py) run in sim time, on the test's thread:
    each `wait` (the loop's pause between two passes) moves the clock DT_S on instead of waiting,
    puts the vehicle on the streamed setpoint (FakePilot.follow) and runs `on_wait` (the test's
    world: the GCS, the link's thread)."""

    def __init__(self, clock: FakeClock, pilot: FakePilot) -> None:
        super().__init__()
        self.clock, self.pilot = clock, pilot
        self.on_wait: list[Callable[[], None]] = []

    def wait(self, timeout: float | None = None) -> bool:
        if not self.is_set():
            self.clock.t += DT_S
            self.pilot.follow()
            for f in self.on_wait:
                f()
        return self.is_set()


def agent_context(
    drone_id: str, scenario_path: str, start_W=None, planner: str = "scp", sim_stop: bool = False
) -> AgentContext:
    """A real AgentContext (and GcsLink, not started: a test steps it) over the fakes above: the
    drone starts at `start_W` (default: its scenario start), the clock at 0. With `sim_stop`, its
    stop event is a SimStop (the driver's loop then runs in sim time)."""
    scenario = load_scenario(scenario_path)
    clock = FakeClock()
    pilot = FakePilot(clock, scenario.drone(drone_id).start_W if start_W is None else start_W)
    bus = FakeBus(clock)
    cfg = AgentConfig(
        run=bus.ns.run,
        router="tcp/127.0.0.1:7447",
        drone_id=drone_id,
        mavlink_port=14540,
        scenario_path=str(scenario_path),
        team=tuple(d.drone_id for d in scenario.drones),
        planner=planner,
    )
    vehicle, board = FakeVehicle(pilot), StatusBoard()
    link = GcsLink(bus, drone_id, clock, lambda: drone_status(drone_id, clock, vehicle, board.get(), link.pending()))
    stop = SimStop(clock, pilot) if sim_stop else threading.Event()
    return AgentContext(cfg, scenario, bus, clock, vehicle, link, stop, board)  # type: ignore[arg-type]


class StepCore:
    """One flight step (agents/core: FlyPath, FlyRun, SetOff...) as a core, for
    tests.agents.core_harness.CoreHarness to drive alone: `make_step(now)` builds it at the start
    (hovering where the vehicle is first); the traffic it sees then is whatever the test put in `fc`."""

    def __init__(self, fc: FlightContext, make_step: Callable[[float], Step]) -> None:
        self.fc, self.controls, self.make_step = fc, fc.controls, make_step
        self.step: Step | None = None
        self.done = False

    def start(self, now_s: float, pose: Pose, took_off_at_s: float) -> None:
        self.fc.controls.hover(pose.p_W, pose.yaw_rad, now_s)
        self.step = self.make_step(now_s)

    def on_order(self, order, now_s: float) -> None:
        pass

    def on_traffic(self, others: tuple) -> None:
        self.fc.traffic = others

    def on_landed(self, now_s: float) -> None:
        pass

    def tick(self, now_s: float, pose: Pose) -> list:
        if self.step is not None and not self.done:
            self.done = self.step.tick(now_s, pose)
        return self.fc.controls.take()

    def status(self) -> CoreStatus:
        return CoreStatus(activity="step", plan=self.fc.controls.plan, giving_way_to=self.fc.giving_way_to)
