"""The one driver loop (agents/driver.py) between a core and the world: events in (orders,
traffic, photos, finished plans), actions out (setpoint stream, camera, GCS link, planning
process, landing), the status snapshot for the heartbeat, and a plan request as a future: a
slow plan never holds the loop, a hung one comes back failed. The core is scripted; the vehicle,
pilot, bus and link are the shared fakes (tests/agents/fakes.py)."""

from __future__ import annotations

from concurrent.futures import Future
from pathlib import Path

import numpy as np

from agents import driver as drv
from agents.camera import Camera
from agents.core.actions import FlyLeg, Land, PauseLeg, PlanRequest, Pose, PublishPlan, Report, RequestPlan, Trigger
from agents.node import CoreStatus
from agents.planners.scp import ScpPlan, ScpStatus
from agents.trajectory import Hold
from protocol import keys
from protocol.messages import AssignedPoi, Assignment, AssignmentProgress, PhotoPoi, PhotoRecord, PlannedPath
from tests.agents.fakes import agent_context

SMALL = Path(__file__).parents[2] / "deploy" / "scenarios" / "small.json"
ME = "photographer-1"


class ScriptedCore:
    """A core that returns the actions a test gives it for its next tick, and records its events."""

    def __init__(self) -> None:
        self.next: list = []
        self.events: list[tuple] = []
        self.activity = "boot"

    def start(self, now_s, pose, took_off_at_s):
        self.events.append(("start", took_off_at_s))

    def on_order(self, order, now_s):
        self.events.append(("order", order))

    def on_traffic(self, others):
        pass

    def on_photo(self, photo):
        self.events.append(("photo", photo.photo_id))

    def on_plan(self, request_id, plan):
        self.events.append(("plan", request_id, plan.status))

    def on_late(self, delay_s):
        self.events.append(("late", delay_s))

    def on_landed(self, now_s):
        self.events.append(("landed", now_s))
        self.activity = "landed"

    compute_s = 0.0  # [s] of the fake clock each tick takes (an A* search, say)

    def tick(self, now_s, pose: Pose):
        self.clock.t += self.compute_s
        out, self.next = self.next, []
        return out

    def status(self) -> CoreStatus:
        return CoreStatus(activity=self.activity, plan=PlannedPath(t0_s=1.0, dt_s=0.5, points_W=((0.0, 0.0, 5.0),)))


class Planning:
    def __init__(self) -> None:
        self.futures: list[Future] = []

    def submit(self, req: PlanRequest) -> Future:
        self.futures.append(Future())
        return self.futures[-1]


def driver():
    ctx = agent_context(ME, str(SMALL))
    core, planning = ScriptedCore(), Planning()
    core.clock = ctx.clock
    d = drv.Driver(ctx, core, ctx.vehicle.pilot, camera=Camera(ctx), planning=planning)
    d.begin(took_off_at_s=0.5)
    return ctx, core, planning, d


def test_it_starts_the_core_streaming_a_hover_and_carries_out_each_action():
    ctx, core, _planning, d = driver()
    assert ctx.vehicle.calls == ["offboard_start"] and ctx.vehicle.pilot.streaming
    assert core.events == [("start", 0.5)]
    leg = Hold(np.array([1.0, 2.0, 3.0]), 0.0, 2.0)
    core.next = [
        FlyLeg(leg, 7.0),
        PauseLeg(0.4),
        Trigger(f"{ME}/p0001"),
        Report("a0001-photographer-1", "accepted", 7.0, ("poi-000",), 0.25, ""),
        PublishPlan(PlannedPath()),
    ]
    core.activity = "to_cluster"
    d.step()
    pilot = ctx.vehicle.pilot
    assert pilot.leg is leg and pilot.leg_t0_s == 7.4  # from its own t0, held back by the pause
    (capture,) = [m for k, m in ctx.bus.published if k == keys.camera_capture(ctx.bus.ns, ME)]
    assert capture.photo_id == f"{ME}/p0001"
    assert ctx.link.pending("progress") == 1
    ctx.link._poll(ctx.clock.now_s())
    (progress,) = [m for k, m in ctx.bus.published if k == keys.up(ctx.bus.ns, ME, keys.PROGRESS)]
    assert isinstance(progress, AssignmentProgress)
    assert (progress.phase, progress.t_s, progress.pois_captured, progress.compute_s) == (
        "accepted",
        7.0,
        ("poi-000",),
        0.25,
    )
    status = ctx.status()  # the heartbeat: telemetry plus the core's snapshot
    assert status.activity == "to_cluster" and status.plan.points_W == ((0.0, 0.0, 5.0),)


def test_orders_and_photos_reach_the_core_and_photos_of_pois_are_queued_for_the_gcs():
    ctx, core, _planning, d = driver()
    a = Assignment(
        t_s=0.0,
        assignment_id="a0001-photographer-1",
        drone_id=ME,
        pois=(AssignedPoi("poi-000", (0.0, 0.0, 5.0), (0.0, -1.0, 0.0)),),
        home_W=(0.0, -20.0, 5.0),
        return_radius_m=15.0,
        antenna_W=(0.0, -25.0, 2.0),
    )
    ctx.bus.deliver(keys.down(ctx.bus.ns, ME, keys.ASSIGNMENT), a)
    ctx.link._poll(0.0)
    core.next = [Trigger(f"{ME}/p0001"), Trigger(f"{ME}/p0002")]
    d.step()
    assert ("order", a) in core.events
    for pid, pois in ((f"{ME}/p0001", (PhotoPoi("poi-000", 0.9, 1.0, 1.0, 1.0, 5.0),)), (f"{ME}/p0002", ())):
        photo = PhotoRecord(
            t_s=0.0, drone_id=ME, photo_id=pid, p_W=(0.0, 0.0, 5.0), v_W=(0.0, 0.0, 0.0), q_BW=(1, 0, 0, 0), pois=pois
        )
        ctx.bus.deliver(keys.camera_photo(ctx.bus.ns, ME), photo)
    d.step()
    assert [e for e in core.events if e[0] == "photo"] == [("photo", f"{ME}/p0001"), ("photo", f"{ME}/p0002")]
    assert ctx.link.pending("photo") == 1  # only the photo that shows a POI goes to the GCS


def test_a_plan_is_a_future_the_loop_goes_on_meanwhile_and_hands_the_answer_over():
    ctx, core, planning, d = driver()
    req = PlanRequest(3, "cluster", np.zeros(3), 0.0, (), None)
    core.next = [RequestPlan(req)]
    d.step()
    (future,) = planning.futures
    for _ in range(5):
        d.step()  # no answer yet: the loop does not wait
    assert not [e for e in core.events if e[0] == "plan"]
    future.set_result(ScpPlan(ScpStatus.CONVERGED, ""))
    d.step()
    assert [e for e in core.events if e[0] == "plan"] == [("plan", 3, ScpStatus.CONVERGED)]


def test_a_hung_plan_comes_back_failed_and_a_dead_planner_too(monkeypatch):
    ctx, core, planning, d = driver()
    monkeypatch.setattr(drv, "PLAN_TIMEOUT_S", 0.0)
    core.next = [RequestPlan(PlanRequest(1, "cluster", np.zeros(3), 0.0, (), None))]
    d.step()
    d.step()
    dead = Future()
    dead.set_exception(RuntimeError("child died"))
    planning.submit = lambda req: dead
    monkeypatch.setattr(drv, "PLAN_TIMEOUT_S", 30.0)
    core.next = [RequestPlan(PlanRequest(2, "onward", np.zeros(3), 0.0, (), None))]
    d.step()
    d.step()
    assert [e for e in core.events if e[0] == "plan"] == [
        ("plan", 1, ScpStatus.SOLVER_ERROR),
        ("plan", 2, ScpStatus.SOLVER_ERROR),
    ]


def test_land_stops_the_stream_lands_and_tells_the_core():
    ctx, core, _planning, d = driver()
    core.next = [Land()]
    d.step()
    assert ctx.vehicle.calls[-3:] == ["offboard_stop", "land", "wait_landed"] and not ctx.vehicle.pilot.streaming
    assert core.events[-1][0] == "landed" and ctx.status().activity == "landed"


def test_a_stop_request_ends_the_loop_and_nothing_is_reported_failed():
    ctx, core, _planning, d = driver()
    ctx.stop.set()
    assert d.run(took_off_at_s=0.0) == 0
    ctx.link._poll(ctx.clock.now_s())
    phases = [m.phase for k, m in ctx.bus.published if k == keys.up(ctx.bus.ns, ME, keys.PROGRESS)]
    assert "failed" not in phases


def test_legs_from_a_tick_that_computed_long_start_when_streamed_and_the_core_is_told():
    # A tick that took 1.5 s (an A* search at speed 4, say) hands its leg over late: streamed from
    # its own t0 the setpoint would jump 1.5 s along it, and the vehicle cut corners chasing it.
    ctx, core, _planning, d = driver()
    core.compute_s = 1.5
    t0 = ctx.clock.now_s()
    leg = Hold(np.array([1.0, 2.0, 3.0]), 0.0, 2.0)
    core.next = [FlyLeg(leg, t0)]
    d.step()
    assert ctx.vehicle.pilot.leg is leg and ctx.vehicle.pilot.leg_t0_s == t0 + 1.5
    assert core.events[-1] == ("late", 1.5)


def test_controls_shift_only_a_leg_started_in_the_late_tick():
    from agents.core.actions import Controls

    c = Controls()
    c.fly(Hold(np.zeros(3), 0.0, 5.0), 10.0)
    c.take()
    c.started_late(1.5)
    assert c.leg_t0_s == 11.5  # the leg runs from when it was streamed
    c.take()  # a tick that commanded nothing
    c.started_late(2.0)
    assert c.leg_t0_s == 11.5  # the leg flying since is not moved


def test_under_the_lockstep_a_lost_autopilot_is_waited_for_briefly_until_positions_come_again():
    """Each tick waits for its position; once one did not come (the autopilot died or froze) the
    next ticks wait only briefly, since the whole run waits for this process, until one comes."""
    from types import SimpleNamespace

    from agents.driver import TELEMETRY_LOST_WAIT_S, TELEMETRY_WAIT_S, Driver

    answers = iter([True, False, False, False, True, True])
    waits: list[float] = []

    def wait_position_stamp(min_ms: int, timeout_s: float) -> bool:
        waits.append(timeout_s)
        return next(answers)

    telemetry = SimpleNamespace(wait_position_stamp=wait_position_stamp)
    ctx = SimpleNamespace(clock=SimpleNamespace(now_s=lambda: 1.0), vehicle=SimpleNamespace(telemetry=telemetry))
    driver = Driver(ctx, core=None, pilot=None)  # type: ignore[arg-type]
    for _ in range(6):
        driver._wait_telemetry()
    full, lost = TELEMETRY_WAIT_S, TELEMETRY_LOST_WAIT_S
    assert waits == [full, full, lost, lost, lost, full]
