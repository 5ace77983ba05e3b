"""The one driver loop of both drone roles: feed the core its events, carry out its actions.

    took_off_at = take_off(ctx, altitude)          # blocking MAVSDK calls, before the loop
    Driver(ctx, core, pilot, camera, planning).run(took_off_at)

Every pass (`LOOP_S` of wall time, or one lockstep tick): the GCS's orders and traffic, the
camera's photos and the planning process's finished plans go into the core; `core.tick(now, pose)`
returns the actions of that instant, which go to the setpoint stream, the camera, the link, the
planning process or the vehicle. The core's status snapshot is published for the link's heartbeat
thread as one immutable value. A plan request is a future: the loop never waits for it.

Under the lockstep (protocol/transport/lockstep.py) a pass is a tick: it starts once the autopilot's
position of that tick has arrived, steps the link and sends the tick's setpoint itself, and is
done only when the compute model (protocol/compute.py) allows: a plan being computed holds the
run's clock at its start + CPU so far x factor, and its result reaches the core at its start +
its CPU x factor, so the drone hovers for what the plan really cost, whatever the host's load.
"""

from __future__ import annotations

import logging
import time
from concurrent.futures import Future
from dataclasses import dataclass
from typing import Protocol, cast

import numpy as np

from agents.core.actions import (
    Action,
    FlyLeg,
    Land,
    PauseLeg,
    PlanRequest,
    Pose,
    ProposePlan,
    PublishPlan,
    Report,
    RequestPlan,
    Trigger,
)
from agents.node import AgentContext, CoreStatus
from agents.pilot import Pilot
from agents.vehicle import Setpoint
from protocol import topics
from protocol.compute import charged_s, process_cpu_s
from protocol.geometry import yaw_of_quat
from protocol.messages import AssignmentProgress, FlightPlan, PhotoRecord, PlanVerdict, TrafficEntry
from protocol.transport.lockstep import LockstepClock
from protocol.transport.runtime import Stopped

log = logging.getLogger(__name__)

LOOP_S = 0.02  # [wall s] between two passes of the loop
PLAN_TIMEOUT_S = 30.0  # [wall s] a plan taking longer than this (budget: ScpConfig.time_budget_s) has hung
TELEMETRY_WAIT_S = 5.0  # [wall s] under the lockstep: the tick's position should come within this
TELEMETRY_LOST_WAIT_S = 0.05  # [wall s] ... and once it did not, until positions come again


@dataclass
class PendingPlan:
    future: Future
    asked_wall_s: float  # [wall s] time.monotonic() when submitted
    asked_s: float  # [sim s]
    cpu0_s: float  # [CPU s] the planning process's CPU time when submitted
    cpu_s: float | None = None  # [CPU s] what it used, once done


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
    def on_verdict(self, verdict: PlanVerdict, now_s: float) -> None: ...


def pose_of(vehicle) -> Pose:
    return Pose(np.asarray(vehicle.position_W, float), np.asarray(vehicle.velocity_W, float), yaw_of_quat(vehicle.q_BW))


def take_off(ctx: AgentContext, altitude_m: float) -> float:
    """Arm, take off and start offboard streaming a hover there; the sim time of the take-off (the
    mission duration starts at the first)."""
    ctx.board.set_activity("taking_off")
    with ctx.blocking():
        ctx.vehicle.wait_healthy(timeout_s=30.0)  # health, position and home known before arming
        ctx.vehicle.arm()
        t_s = ctx.clock.now_s()
        ctx.vehicle.take_off(altitude_m)
    return t_s


class Driver:
    def __init__(self, ctx: AgentContext, core: Core, pilot: Pilot, camera=None, planning=None, on_pass=None) -> None:
        self.ctx, self.core, self.pilot = ctx, core, pilot
        self.camera, self.planning, self.on_pass = camera, planning, on_pass
        self._plans: dict[int, PendingPlan] = {}
        self._reports = 0
        self._lockstep = ctx.clock if isinstance(ctx.clock, LockstepClock) else None
        self._stamp_misses = 0

    def run(self, took_off_at_s: float) -> int:
        """Until the stop event (SIGTERM, SIGINT): after landing too, the link keeps delivering
        what is queued."""
        try:
            self.begin(took_off_at_s)
            while not self.ctx.stop.is_set():
                if self._lockstep is not None:
                    self._hold_for_compute(self._lockstep)
                    self._lockstep.advance(self.ctx.stop)
                    self._wait_telemetry()
                else:
                    self.ctx.stop.wait(LOOP_S)
                self.step()
        except Stopped:
            pass
        return 0

    def begin(self, took_off_at_s: float) -> None:
        """Offboard, streaming a hover where the take-off left the vehicle; the core starts."""
        ctx = self.ctx
        pose = pose_of(ctx.vehicle)
        with ctx.blocking():
            ctx.vehicle.offboard_start(Setpoint.position(pose.p_W, yaw_rad=pose.yaw_rad))
        if self._lockstep is not None:
            self._wait_telemetry()
            pose = pose_of(ctx.vehicle)
        self.pilot.start(pose.p_W, pose.yaw_rad)
        now = ctx.clock.now_s()
        self.core.start(now, pose, took_off_at_s)
        self._tick(now, pose)

    def step(self) -> None:
        """One pass: events in, tick, actions out."""
        ctx, core = self.ctx, self.core
        now = ctx.clock.now_s()
        if self._lockstep is not None:
            ctx.link.step(now)
        while (order := ctx.link.next_order()) is not None:
            core.on_order(order, now)
        while (verdict := ctx.link.next_verdict()) is not None:
            if self.camera is not None:  # only a photographer proposes flights
                cast(PhotoCore, core).on_verdict(verdict, now)
        core.on_traffic(ctx.link.latest_traffic())
        if self.camera is not None:
            for photo in self.camera.poll():
                cast(PhotoCore, core).on_photo(photo)  # a camera only comes with a photographer's core
        self._collect_plans()
        if self.on_pass is not None:
            self.on_pass()
        self._tick(now, pose_of(ctx.vehicle))
        if self._lockstep is not None:
            self.pilot.send(now)

    def _tick(self, now: float, pose: Pose) -> None:
        cpu0 = time.thread_time()
        actions = self.core.tick(now, pose)
        # A tick that computed for long (an A* search, a path round a drone) hands over its legs
        # late: each starts when the stream gets it, not at the tick's `now` (the setpoint would
        # jump that far along it, and the vehicle cut corners chasing it). Under the lockstep no
        # sim time passes while it computes: the compute model says how late (beyond one tick).
        if self._lockstep is not None:
            cost = charged_s(time.thread_time() - cpu0)
            late_s = cost if cost > self._lockstep.tick_s else 0.0
        else:
            late_s = max(0.0, self.ctx.clock.now_s() - now)
        self._carry_out(actions, late_s)
        if late_s > 0.0:
            self.core.on_late(late_s)

    def _collect_plans(self) -> None:
        if not self._plans:  # (the explorer never asks: it must not load the SCP stack)
            return
        from agents.planning_process import failed_plan, result_of  # the SCP stack only where it is used

        now = self.ctx.clock.now_s()
        for rid, pending in list(self._plans.items()):
            future = pending.future
            if future.done():
                if self._lockstep is not None:
                    if pending.cpu_s is None:
                        pending.cpu_s = self._planner_cpu_s() - pending.cpu0_s
                    if now < pending.asked_s + charged_s(pending.cpu_s) - 1e-9:
                        continue  # still "computing" onboard: the drone hovers for what it cost
                del self._plans[rid]
                cast(PhotoCore, self.core).on_plan(rid, result_of(future, 0.0))
            elif time.monotonic() - pending.asked_wall_s > PLAN_TIMEOUT_S:
                del self._plans[rid]
                future.cancel()
                hung = failed_plan(f"no plan within {PLAN_TIMEOUT_S:.0f} s: hung")
                cast(PhotoCore, self.core).on_plan(rid, hung)

    def _planner_cpu_s(self) -> float:
        pid = getattr(self.planning, "child_pid", None)
        return process_cpu_s(pid) if pid is not None else 0.0

    def _hold_for_compute(self, clock: LockstepClock) -> None:
        """Under the lockstep, before this tick is done: while a plan is still being computed, the
        next tick may come only once the planner has used enough CPU to pay for it."""
        next_s = clock.now_s() + clock.tick_s
        next_alive = time.monotonic() + 1.0
        for pending in self._plans.values():
            while not pending.future.done() and not self.ctx.stop.is_set():
                used = charged_s(self._planner_cpu_s() - pending.cpu0_s)
                if next_s <= pending.asked_s + used + 1e-9:
                    break
                if time.monotonic() - pending.asked_wall_s > PLAN_TIMEOUT_S:
                    break  # hung: _collect_plans gives up on it
                if time.monotonic() >= next_alive:
                    next_alive = time.monotonic() + 1.0
                    clock.keep_alive()
                time.sleep(0.002)

    def _wait_telemetry(self) -> None:
        """Under the lockstep: the autopilot's position of this tick (it sends it before it is
        done with the tick; MAVSDK hands it over on its own thread, a moment later)."""
        tick_ms = int(round(self.ctx.clock.now_s() * 1000.0)) - 1
        # After a miss (the autopilot died or froze) wait only briefly until positions come
        # again: the whole run waits for this process, and a lost vehicle must not slow it.
        wait_s = TELEMETRY_WAIT_S if self._stamp_misses == 0 else TELEMETRY_LOST_WAIT_S
        if self.ctx.vehicle.telemetry.wait_position_stamp(tick_ms, wait_s):
            self._stamp_misses = 0
            return
        self._stamp_misses += 1
        if self._stamp_misses == 1:
            log.warning("no position of tick t=%.2f s from the autopilot within %.1f s", tick_ms / 1e3, wait_s)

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
            elif isinstance(a, ProposePlan):
                msg = FlightPlan(
                    self.ctx.clock.now_s(), self.ctx.drone_id, a.plan_id, a.assignment_id, a.plan, a.late_s_per_s
                )
                self.ctx.link.queue(topics.FLIGHT_PLAN, a.plan_id, msg)
        self.ctx.board.set(self.core.status())

    def _request(self, req: PlanRequest) -> None:
        cpu0 = self._planner_cpu_s()
        future = self.planning.submit(req)
        self._plans[req.request_id] = PendingPlan(future, time.monotonic(), self.ctx.clock.now_s(), cpu0)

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
        with self.ctx.blocking():
            self.ctx.vehicle.offboard_stop()
            self.ctx.vehicle.land()
            self.ctx.vehicle.wait_landed(timeout_s=120.0)
        self.core.on_landed(self.ctx.clock.now_s())
