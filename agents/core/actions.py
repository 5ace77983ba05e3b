"""What a core asks its driver to do, and `Controls`, which collects those requests in one tick.

The driver carries the actions out in order: `FlyLeg` and `Hover` go to the setpoint stream
(agents/pilot.py), `Trigger` to the camera, `Report` and `PublishPlan` to the GCS link,
`RequestPlan` to the planning process (its answer comes back as the core's `on_plan`), `Land` to
the vehicle (the core hears `on_landed` once it is down).

`Controls` also remembers the leg it last commanded and when that leg started, so a core knows
where its setpoint stands at any instant (`setpoint(now)`) without asking the stream.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import NamedTuple, Protocol

import numpy as np

from agents.trajectory import Hold
from agents.vehicle.setpoint import Setpoint
from protocol.messages import NO_PLAN, PlannedPath


class Leg(Protocol):
    """A time-parameterised piece of flight (agents.trajectory: Run, Hold, Sampled, BrakeAlong)."""

    duration_s: float

    def sample(self, t: float) -> Setpoint: ...


def position_yaw(leg: Leg, t: float) -> tuple[np.ndarray, float]:
    """Where a leg puts the drone t seconds in, and its heading (a leg's samples give both)."""
    sp = leg.sample(t)
    assert sp.p_W is not None and sp.yaw_rad is not None
    return np.asarray(sp.p_W, float), float(sp.yaw_rad)


class Pose(NamedTuple):
    """Where the vehicle is, from its telemetry: what a core's `tick` is told."""

    p_W: np.ndarray  # [m] [frame ENU]
    v_W: np.ndarray  # [m/s] [frame ENU]
    yaw_rad: float  # [rad] ENU heading

    def settled_at(self, p_W: np.ndarray, pos_tol_m: float, speed_tol_m_s: float) -> bool:
        """Within `pos_tol_m` of p_W and slower than `speed_tol_m_s`."""
        return (
            float(np.linalg.norm(self.p_W - np.asarray(p_W, float))) <= pos_tol_m
            and float(np.linalg.norm(self.v_W)) <= speed_tol_m_s
        )


# ---- the actions ---------------------------------------------------------------------------------
@dataclass(frozen=True)
class FlyLeg:
    leg: Leg  # stream this leg's setpoints...
    t0_s: float  # [s] sim time ...from this instant on (the leg's t = 0); after its end, its last one


@dataclass(frozen=True)
class PauseLeg:
    dt_s: float  # [s] hold the active leg's playback back this much (in one of its planned pauses)


@dataclass(frozen=True)
class Trigger:
    photo_id: str  # shoot one photo, so named (its record comes back as `on_photo`)


@dataclass(frozen=True)
class Report:
    """A phase change for the GCS (kept in the outbox until acknowledged)."""

    assignment_id: str
    phase: str  # protocol.vocabulary.PHASES
    t_s: float  # [s] when the phase began
    captured: tuple[str, ...] = ()
    compute_s: float = 0.0  # [s] CPU time spent planning the assignment so far
    detail: str = ""
    planning_s: float = 0.0  # [s] sim time hovered so far while its plans were computed


@dataclass(frozen=True)
class PublishPlan:
    plan: PlannedPath  # the flight we are on from now, told to the others (NO_PLAN: none)


class PlanRequest(NamedTuple):
    """An SCP plan to compute (agents.planning_process): `kind` "cluster" (phase 1 to the first
    POI of `pois`) or "onward" (the POIs after it and home, from rest at `start_W`)."""

    request_id: int
    kind: str
    start_W: np.ndarray
    start_yaw_rad: float
    pois: tuple  # of agents.planners.scp.PoiRequest
    home_W: np.ndarray | None
    keepouts: tuple[PlannedPath, ...] = ()  # other drones' approved flights to keep clear of
    start_t_s: float = 0.0  # [s] sim time the plan is expected to start (the keep-outs' clock)


@dataclass(frozen=True)
class RequestPlan:
    request: PlanRequest


@dataclass(frozen=True)
class Land:
    """Stop streaming, leave offboard and land where it stands."""


@dataclass(frozen=True)
class ProposePlan:
    """Ask the GCS to approve a flight (protocol.messages.FlightPlan); the answer comes back to the
    core's `on_verdict` with this `plan_id`."""

    plan_id: str
    assignment_id: str
    plan: PlannedPath
    late_s_per_s: float = 0.0  # [s/s] it may fall behind the plan by this much per second (stops)


Action = FlyLeg | PauseLeg | Trigger | Report | PublishPlan | RequestPlan | Land | ProposePlan


@dataclass
class Controls:
    """The actions of one tick, and the leg commanded last (the setpoint stream follows it)."""

    actions: list[Action] = field(default_factory=list)
    leg: Leg | None = None
    leg_t0_s: float = 0.0
    plan: PlannedPath = NO_PLAN  # what we told the others last
    _photos: int = 0
    _requests: int = 0
    _proposals: int = 0
    _started: bool = False  # a leg was commanded in the tick under way...
    _started_last_tick: bool = False  # ...or in the last one taken

    def fly(self, leg: Leg, now_s: float) -> None:
        self.leg, self.leg_t0_s = leg, now_s
        self._started = True
        self.actions.append(FlyLeg(leg, now_s))

    def started_late(self, delay_s: float) -> None:
        """The driver began streaming the legs of the last tick `delay_s` after that tick's `now`
        (the tick itself took that long, e.g. an A* search): the leg commanded last runs from
        then, so the setpoint does not jump `delay_s` ahead along it."""
        if self._started_last_tick:
            self.leg_t0_s += delay_s

    def hover(self, p_W: np.ndarray, yaw_rad: float, now_s: float) -> None:
        self.fly(Hold(np.asarray(p_W, float).copy(), float(yaw_rad), 0.0), now_s)

    def pause_leg(self, dt_s: float) -> None:
        self.leg_t0_s += dt_s
        self.actions.append(PauseLeg(dt_s))

    def leg_time(self, now_s: float) -> float:
        """[s] how far into the active leg the stream is."""
        return now_s - self.leg_t0_s

    def leg_done(self, now_s: float) -> bool:
        return self.leg is None or now_s >= self.leg_t0_s + self.leg.duration_s

    def setpoint(self, now_s: float) -> Setpoint | None:
        """The setpoint the stream sends at `now_s` (None before the first leg)."""
        return None if self.leg is None else self.leg.sample(now_s - self.leg_t0_s)

    def trigger(self, drone_id: str) -> str:
        self._photos += 1
        photo_id = f"{drone_id}/p{self._photos:04d}"
        self.actions.append(Trigger(photo_id))
        return photo_id

    def request_plan(
        self, kind: str, start_W, start_yaw_rad: float, pois: tuple, home_W, keepouts=(), start_t_s: float = 0.0
    ) -> int:
        """Ask for an SCP plan; its answer comes back to the core's `on_plan` with this id."""
        self._requests += 1
        start = np.asarray(start_W, float)
        req = PlanRequest(
            self._requests, kind, start, float(start_yaw_rad), tuple(pois), home_W, tuple(keepouts), start_t_s
        )
        self.actions.append(RequestPlan(req))
        return self._requests

    def propose(self, drone_id: str, assignment_id: str, plan: PlannedPath, late_s_per_s: float = 0.0) -> str:
        """Ask the GCS to approve `plan`; returns the proposal's id (its verdict names it)."""
        self._proposals += 1
        plan_id = f"{drone_id}/plan-{self._proposals:03d}"
        self.actions.append(ProposePlan(plan_id, assignment_id, plan, late_s_per_s))
        return plan_id

    def publish(self, plan: PlannedPath) -> None:
        self.plan = plan
        self.actions.append(PublishPlan(plan))

    def clear_plan(self) -> None:
        if self.plan is not NO_PLAN:
            self.publish(NO_PLAN)

    def take(self) -> list[Action]:
        out, self.actions = self.actions, []
        self._started_last_tick, self._started = self._started, False
        return out
