"""The one driver loop of both drone roles: feed the core its events, carry out its actions.

    took_off_at = take_off(ctx, altitude)          # blocking MAVSDK calls, before the loop
    Driver(ctx, core, pilot, camera, planning).run(took_off_at)

Every pass (`LOOP_S` of wall time): the GCS's orders and traffic, the camera's photos and the
planning process's finished plans go into the core; `core.tick(now, pose)` returns the actions of
that instant, which go to the setpoint stream, the camera, the link, the planning process or the
vehicle. The core's status snapshot is published for the link's heartbeat thread as one immutable
value. A plan request is a future: the loop never waits for it.
"""

from __future__ import annotations

import logging
import time
from concurrent.futures import Future
from typing import Protocol, cast

import numpy as np

from agents.core.actions import (
    Action,
    FlyLeg,
    Land,
    PauseLeg,
    PlanRequest,
    Pose,
    PublishPlan,
    Report,
    RequestPlan,
    Trigger,
)
from agents.node import AgentContext, CoreStatus
from agents.pilot import Pilot
from agents.vehicle import Setpoint
from protocol import topics
from protocol.geometry import yaw_of_quat
from protocol.messages import AssignmentProgress, PhotoRecord, TrafficEntry
from protocol.transport.runtime import Stopped

log = logging.getLogger(__name__)

LOOP_S = 0.02  # [wall s] between two passes of the loop
PLAN_TIMEOUT_S = 30.0  # [wall s] a plan taking longer than this (budget: ScpConfig.time_budget_s) has hung


class Core(Protocol):
    def start(self, now_s: float, pose: Pose, took_off_at_s: float) -> None: ...
    def on_order(self, order, now_s: float) -> None: ...
    def on_traffic(self, others: tuple[TrafficEntry, ...]) -> None: ...
    def on_landed(self, now_s: float) -> None: ...
    def on_late(self, delay_s: float) -> None: ...
    def tick(self, now_s: float, pose: Pose) -> list[Action]: ...
    def status(self) -> CoreStatus: ...


class PhotoCore(Core, Protocol):
    def on_photo(self, photo: PhotoRecord) -> None: ...
    def on_plan(self, request_id: int, plan) -> None: ...


def pose_of(vehicle) -> Pose:
    return Pose(np.asarray(vehicle.position_W, float), np.asarray(vehicle.velocity_W, float), yaw_of_quat(vehicle.q_BW))


def take_off(ctx: AgentContext, altitude_m: float) -> float:
    """Arm, take off and start offboard streaming a hover there; the sim time of the take-off (the
    mission duration starts at the first)."""
    ctx.board.set_activity("taking_off")
    ctx.vehicle.wait_healthy(timeout_s=30.0)  # health, position and home known before arming
    ctx.vehicle.arm()
    t_s = ctx.clock.now_s()
    ctx.vehicle.take_off(altitude_m)
    return t_s


class Driver:
    def __init__(self, ctx: AgentContext, core: Core, pilot: Pilot, camera=None, planning=None, on_pass=None) -> None:
        self.ctx, self.core, self.pilot = ctx, core, pilot
        self.camera, self.planning, self.on_pass = camera, planning, on_pass
        self._plans: dict[int, tuple[Future, float]] = {}  # request id -> (future, wall time asked)
        self._reports = 0

    def run(self, took_off_at_s: float) -> int:
        """Until the stop event (SIGTERM, SIGINT): after landing too, the link keeps delivering
        what is queued."""
        try:
            self.begin(took_off_at_s)
            while not self.ctx.stop.is_set():
                self.step()
                self.ctx.stop.wait(LOOP_S)
        except Stopped:
            pass
        return 0

    def begin(self, took_off_at_s: float) -> None:
        """Offboard, streaming a hover where the take-off left the vehicle; the core starts."""
        ctx = self.ctx
        pose = pose_of(ctx.vehicle)
        ctx.vehicle.offboard_start(Setpoint.position(pose.p_W, yaw_rad=pose.yaw_rad))
        self.pilot.start(pose.p_W, pose.yaw_rad)
        now = ctx.clock.now_s()
        self.core.start(now, pose, took_off_at_s)
        self._tick(now, pose)

    def step(self) -> None:
        """One pass: events in, tick, actions out."""
        ctx, core = self.ctx, self.core
        now = ctx.clock.now_s()
        while (order := ctx.link.next_order()) is not None:
            core.on_order(order, now)
        core.on_traffic(ctx.link.latest_traffic())
        if self.camera is not None:
            for photo in self.camera.poll():
                cast(PhotoCore, core).on_photo(photo)  # a camera only comes with a photographer's core
        self._collect_plans()
        if self.on_pass is not None:
            self.on_pass()
        self._tick(now, pose_of(ctx.vehicle))

    def _tick(self, now: float, pose: Pose) -> None:
        actions = self.core.tick(now, pose)
        # A tick that computed for long (an A* search, a path round a drone) hands over its legs
        # late: each starts when the stream gets it, not at the tick's `now` (the setpoint would
        # jump that far along it, and the vehicle cut corners chasing it).
        late_s = max(0.0, self.ctx.clock.now_s() - now)
        self._carry_out(actions, late_s)
        if late_s > 0.0:
            self.core.on_late(late_s)

    def _collect_plans(self) -> None:
        if not self._plans:  # (the explorer never asks: it must not load the SCP stack)
            return
        from agents.planning_process import failed_plan, result_of  # the SCP stack only where it is used

        for rid, (future, asked) in list(self._plans.items()):
            if future.done():
                del self._plans[rid]
                cast(PhotoCore, self.core).on_plan(rid, result_of(future, 0.0))
            elif time.monotonic() - asked > PLAN_TIMEOUT_S:
                del self._plans[rid]
                future.cancel()
                hung = failed_plan(f"no plan within {PLAN_TIMEOUT_S:.0f} s: hung")
                cast(PhotoCore, self.core).on_plan(rid, hung)

    def _carry_out(self, actions: list[Action], late_s: float = 0.0) -> None:
        for a in actions:
            if isinstance(a, FlyLeg):
                self.pilot.set_leg(a.leg, a.t0_s + late_s)
            elif isinstance(a, PauseLeg):
                self.pilot.pause_leg(a.dt_s)
            elif isinstance(a, Trigger):
                self.camera.trigger(a.photo_id)
            elif isinstance(a, Report):
                self._report(a)
            elif isinstance(a, PublishPlan):
                pass  # it goes out in the status, from the core's snapshot set below
            elif isinstance(a, RequestPlan):
                self._request(a.request)
            elif isinstance(a, Land):
                self._land()
        self.ctx.board.set(self.core.status())

    def _request(self, req: PlanRequest) -> None:
        self._plans[req.request_id] = (self.planning.submit(req), time.monotonic())

    def _report(self, r: Report) -> None:
        self._reports += 1
        rid = f"{r.assignment_id}/{self._reports:03d}-{r.phase}"
        progress = AssignmentProgress(
            t_s=r.t_s,
            drone_id=self.ctx.drone_id,
            report_id=rid,
            assignment_id=r.assignment_id,
            phase=r.phase,
            pois_captured=r.captured,
            compute_s=r.compute_s,
            detail=r.detail,
            planning_s=r.planning_s,
        )
        self.ctx.link.queue(topics.PROGRESS, rid, progress)

    def _land(self) -> None:
        self.ctx.board.set(self.core.status())
        self.pilot.halt()
        self.ctx.vehicle.offboard_stop()
        self.ctx.vehicle.land()
        self.ctx.vehicle.wait_landed(timeout_s=120.0)
        self.core.on_landed(self.ctx.clock.now_s())
