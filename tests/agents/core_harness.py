"""Driving a drone core the way agents/driver.py does, with a hand-moved clock (shared by the
cores' tests): every step moves sim time on by `dt_s`, puts the vehicle exactly on the setpoint
the core commanded, feeds it the traffic, the photos and the plans that are due, ticks it and
carries out its actions — recording all of them."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from agents.core.actions import FlyLeg, Land, PlanRequest, Pose, ProposePlan, PublishPlan, Report, RequestPlan, Trigger
from protocol.messages import PhotoPoi, PhotoRecord, TrafficEntry

DT_S = 0.05  # [s] sim time per step


class CoreHarness:
    def __init__(self, core: Any, start_W, yaw_rad: float = 0.0, dt_s: float = DT_S) -> None:
        self.core, self.dt_s, self.t = core, dt_s, 0.0
        self.pose = Pose(np.asarray(start_W, float), np.zeros(3), float(yaw_rad))
        self.reports: list[Report] = []
        self.published: list[tuple[float, Any]] = []  # (when, PlannedPath told to the others)
        self.shots: list[tuple[float, str, np.ndarray]] = []  # (when, photo id, where)
        self.requests: list[PlanRequest] = []
        self.activities: list[str] = []  # the status activity after each step, changes only
        self.track: list[tuple[float, np.ndarray]] = []
        self.speeds: list[tuple[float, float]] = []  # (when, speed of the setpoint)
        self.legs = 0  # [-] FlyLeg actions
        # what the world answers (set by a test)
        self.traffic: Callable[[float, Pose], tuple[TrafficEntry, ...]] = lambda t, pose: ()
        self.photo_shows: Callable[[Pose], tuple[PhotoPoi, ...]] = lambda pose: ()
        self.plan_for: Callable[[PlanRequest], Any] | None = None
        self.plan_delay_s = 0.5  # [s] of sim time a plan takes
        self.proposals: list[tuple[float, ProposePlan]] = []  # (when, flight proposed to the GCS)
        self.verdict_for: Callable[[ProposePlan, float], Any] | None = None  # the GCS (None: silent)
        self.verdict_delay_s = 0.2  # [s] the round trip to the GCS
        self._verdicts: list[tuple[float, Any]] = []
        self.landing_s = 2.0  # [s] from Land to on_landed
        self._photos: list[PhotoRecord] = []
        self._plans: list[tuple[float, int, Any]] = []
        self._landed_at: float | None = None

    # ---- driving -----------------------------------------------------------------------------
    def start(self, took_off_at_s: float = 0.0) -> CoreHarness:
        self.core.start(self.t, self.pose, took_off_at_s)
        self._carry_out(self.core.tick(self.t, self.pose))
        return self

    def order(self, order) -> None:
        self.core.on_order(order, self.t)

    def step(self) -> None:
        self.t = round(self.t + self.dt_s, 9)
        sp = self.core.controls.setpoint(self.t)
        if self._landed_at is None and sp is not None:
            v = np.zeros(3) if sp.v_W is None else np.asarray(sp.v_W, float)
            self.pose = Pose(np.asarray(sp.p_W, float).copy(), v, float(sp.yaw_rad))
        self.track.append((self.t, self.pose.p_W.copy()))
        self.speeds.append((self.t, float(np.linalg.norm(self.pose.v_W))))
        self.core.on_traffic(tuple(self.traffic(self.t, self.pose)))
        photos, self._photos = self._photos, []
        for photo in photos:
            self.core.on_photo(photo)
        due = [p for p in self._plans if p[0] <= self.t]
        self._plans = [p for p in self._plans if p[0] > self.t]
        for _t, rid, plan in due:
            self.core.on_plan(rid, plan)
        answers = [v for v in self._verdicts if v[0] <= self.t]
        self._verdicts = [v for v in self._verdicts if v[0] > self.t]
        for _t, verdict in answers:
            self.core.on_verdict(verdict, self.t)
        if self._landed_at is not None and self.t >= self._landed_at:
            self._landed_at = np.inf
            self.core.on_landed(self.t)
        self._carry_out(self.core.tick(self.t, self.pose))

    def run_until(self, done: Callable[[CoreHarness], bool], timeout_s: float) -> bool:
        end = self.t + timeout_s
        while not done(self) and self.t < end:
            self.step()
        return done(self)

    def run_for(self, seconds: float) -> None:
        self.run_until(lambda h: False, seconds)

    # ---- what it did -------------------------------------------------------------------------
    @property
    def activity(self) -> str:
        return self.core.status().activity

    def phases(self, assignment_id: str | None = None) -> list[str]:
        return [r.phase for r in self.reports if assignment_id is None or r.assignment_id == assignment_id]

    def _carry_out(self, actions: list) -> None:
        for a in actions:
            if isinstance(a, FlyLeg):
                self.legs += 1
            elif isinstance(a, Trigger):
                self.shots.append((self.t, a.photo_id, self.pose.p_W.copy()))
                self._photos.append(self._photo(a.photo_id))
            elif isinstance(a, Report):
                self.reports.append(a)
            elif isinstance(a, PublishPlan):
                self.published.append((self.t, a.plan))
            elif isinstance(a, RequestPlan):
                self.requests.append(a.request)
                assert self.plan_for is not None, "the core asked for a plan, and this test has no planner"
                self._plans.append((self.t + self.plan_delay_s, a.request.request_id, self.plan_for(a.request)))
            elif isinstance(a, ProposePlan):
                self.proposals.append((self.t, a))
                verdict = None if self.verdict_for is None else self.verdict_for(a, self.t)
                if verdict is not None:
                    self._verdicts.append((self.t + self.verdict_delay_s, verdict))
            elif isinstance(a, Land):
                self._landed_at = self.t + self.landing_s
                self.pose = Pose(np.array([*self.pose.p_W[:2], 0.0]), np.zeros(3), self.pose.yaw_rad)
        activity = self.activity
        if not self.activities or self.activities[-1] != activity:
            self.activities.append(activity)

    def _photo(self, photo_id: str) -> PhotoRecord:
        p = self.pose
        return PhotoRecord(
            t_s=self.t,
            drone_id=getattr(self.core, "drone_id", "drone"),
            photo_id=photo_id,
            p_W=tuple(float(x) for x in p.p_W),
            v_W=tuple(float(x) for x in p.v_W),
            q_BW=(1.0, 0.0, 0.0, 0.0),
            pois=tuple(self.photo_shows(p)),
        )
