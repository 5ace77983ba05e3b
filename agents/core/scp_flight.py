"""The SCP part of one assignment: up to SCP_ATTEMPTS plans, each flown until done or stopped
for another drone (a step; see steps.py).

One attempt, from where the drone hovers:

    PLAN_HEAD (phase 1 to the first POI: a plan request, answered by `on_plan`)
      -> PLAN_TAIL (phases 2 and 3 from rest where phase 1 ends, home to our own waiting slot)
      [with `approve`: -> PROPOSED (the whole flight to the GCS as a FlightPlan, hovering for its
       verdict) -> WAIT_START (until the approved start: as proposed, or delayed); a "replan"
       verdict plans both again round the named drones' approved flights (keep-outs), at most
       MAX_REPLANS times, then stop-and-go; no verdict within VERDICT_TIMEOUT_S (out of comm, a
       silent GCS): flown unapproved, as without `approve`]
      -> SETTING_OFF (the flight told to the others; unapproved and out of comm, first wait for
         a clear way; approved, at once: the GCS checked it against every approved flight)
      -> HEAD (ScpLeg) -> TAIL (ScpLeg) -> over: `completed`
    A stop for another drone, or no plan onward -> ANSWERS (every photo back: what is shot) and
    then, to plan afresh from here: AFTER_STOP (hover TRAFFIC_SETTLE_S: the drone we stopped for
    may be stopping for us too; let the traffic show it at rest) -> WAY (give way on the way to
    the next viewpoint, or home) -> the next attempt's PLAN_HEAD.
    No plan at all, still in the way after the patience, a drone still near, or out of
    attempts -> over, the POIs not shot in `remaining` (the core flies them stop-and-go).

Phase 1 and phases 2-3 are two plans, so that a failure of the second still lets the first fly.
Both are planned before the flight, hovering: planned while phase 1 flew (tried), the computation
competed for the two cores with the flight's setpoint stream and autopilot at the wrong moment,
and the vehicle overshot the first viewpoint by up to 4 m (1.1-1.4 m otherwise), once into the
structure.
"""

from __future__ import annotations

import logging
from enum import Enum

import numpy as np

from agents.core.actions import Pose
from agents.core.approval import Approval
from agents.core.flight_context import FlightContext
from agents.core.give_way import GiveWay, Outcome
from agents.core.photos import AwaitAnswers, PhotoBook
from agents.core.scp_leg import SCP_CHECK_STEP_S, SCP_CONFLICT_RADIUS_M, ScpLeg, scp_leg
from agents.core.steps import HoldUntil, SetOff, Step
from agents.planners.scp import PoiRequest, ScpPlan
from agents.trajectory import Sampled, planned_path
from protocol.messages import PlannedPath, PlanVerdict

log = logging.getLogger(__name__)

SCP_ATTEMPTS = 5  # [-] SCP plans per assignment (a flight stopped for another drone is re-planned)
MAX_REPLANS = 2  # [-] "replan" verdicts per attempt before the POIs go stop-and-go
REPLAN_START_S = 1.0  # [s] a re-plan is expected to start this long after it is asked for (keep-outs' clock)
TRAFFIC_SETTLE_S = 1.5  # [s] held after an SCP flight stops short, before the way is judged (status + traffic ~1 s)


class State(Enum):
    PLAN_HEAD = "plan_head"
    PLAN_TAIL = "plan_tail"
    PROPOSED = "proposed"
    WAIT_START = "wait_start"
    SETTING_OFF = "setting_off"
    HEAD = "head"
    TAIL = "tail"
    ANSWERS = "answers"
    AFTER_STOP = "after_stop"
    WAY = "way"
    DONE = "done"


class ScpFlight:
    def __init__(
        self,
        fc: FlightContext,
        give_way: GiveWay,
        photos: PhotoBook,
        views: list[PoiRequest],
        home_W: np.ndarray,
        yaw_rad: float,
        label: str,
        approve: bool = False,
    ) -> None:
        self.fc, self.give_way, self.photos = fc, give_way, photos
        self.approve = approve  # propose each flight to the GCS and fly it once approved
        self.replans = 0  # [-] "replan" verdicts of this attempt
        self._asking: Approval | None = None  # the proposal whose verdict we wait for
        self._here_W = np.zeros(3)  # where this attempt starts (we hover there until we set off)
        self._start_s = 0.0  # [s] when the plans asked for are expected to start (their keep-outs' clock)
        self._keepouts: tuple[PlannedPath, ...] = ()  # approved flights to plan round (from a verdict)
        self._due_end_s: float | None = None  # [s] when the approved flight is to end
        self.home_W, self.yaw, self.label = np.asarray(home_W, float), yaw_rad, label
        self.remaining = list(views)  # the POIs still to photograph
        self.captured: list[str] = []
        self.compute_s = 0.0
        self.completed = False
        self.attempts = 0
        self.state = State.DONE
        self.leg: ScpLeg | None = None  # the plan being flown (the core reads its flags)
        self._step: Step | None = None
        self._replan = False
        self._pending: int | None = None  # the plan request we wait for
        self._head: ScpPlan | None = None
        self._head_leg: Sampled | None = None
        self._tail_leg: Sampled | None = None

    @property
    def planning(self) -> bool:
        return self.state in (State.PLAN_HEAD, State.PLAN_TAIL, State.PROPOSED, State.WAIT_START)

    @property
    def done(self) -> bool:
        return self.state is State.DONE

    # ---- one attempt -------------------------------------------------------------------------
    def begin(self, now_s: float, pose: Pose) -> None:
        """Plan from where we hover (an attempt); every POI shot, but the way home cut short:
        phase 3 alone."""
        self.attempts += 1
        self.replans, self._keepouts = 0, ()
        self._plan_from(pose.p_W, now_s)

    def _plan_from(self, here_W: np.ndarray, now_s: float) -> None:
        self._head = self._head_leg = self._tail_leg = None
        self._here_W = np.asarray(here_W, float).copy()
        self.fc.controls.hover(here_W, self.yaw, now_s)
        self._start_s = now_s + REPLAN_START_S
        if self.remaining:
            self._ask("cluster", here_W, self.yaw, self.remaining[:1], None, State.PLAN_HEAD, self._start_s)
        else:
            self._ask("onward", here_W, self.yaw, [], self.home_W, State.PLAN_TAIL, self._start_s)

    def _ask(
        self, kind: str, start_W, yaw: float, pois: list[PoiRequest], home_W, state: State, start_t_s: float
    ) -> None:
        self._pending = self.fc.controls.request_plan(
            kind, start_W, yaw, tuple(pois), home_W, self._keepouts, start_t_s
        )
        self.state = state

    def on_plan(self, request_id: int, plan: ScpPlan, now_s: float) -> None:
        if request_id != self._pending:
            return  # an answer we no longer wait for
        self._pending = None
        self.compute_s += plan.compute_s
        if self.state is State.PLAN_HEAD:
            if not plan.ok:
                log.warning(
                    "%s: SCP plan %s (%s); flying stop-and-go instead", self.label, plan.status.name, plan.reason
                )
                self.state = State.DONE  # every POI still to shoot, no replan: stop-and-go
                return
            self._head, self._head_leg = plan, scp_leg(plan)
            # Phase 3 ends at rest at our own waiting slot (inside the return sphere): a free end
            # point in the sphere may be another photographer's way home, and both would wait.
            tail_start_s = self._start_s + plan.flight_time_s
            self._ask(
                "onward",
                plan.p_W[-1],
                float(plan.yaw_rad[-1]),
                self.remaining[1:],
                self.home_W,
                State.PLAN_TAIL,
                tail_start_s,
            )
        elif self.state is State.PLAN_TAIL:
            head = self._head
            log.info(
                "%s: SCP plan %.1f s of flight in %.2f + %.2f s of compute",
                self.label,
                (head.flight_time_s if head else 0.0) + plan.flight_time_s,
                head.compute_s if head else 0.0,
                plan.compute_s,
            )
            self._tail, self._tail_leg = plan, (scp_leg(plan) if plan.ok else None)
            if self.approve and self._legs():
                self._propose(now_s)
            else:
                self._set_off(now_s)

    def _legs(self) -> list[Sampled]:
        return [leg for leg in (self._head_leg, self._tail_leg) if leg is not None]

    def _set_off(self, now_s: float, approved: bool = False) -> None:
        self._step = SetOff(self.fc, self.give_way, self._legs(), SCP_CONFLICT_RADIUS_M, now_s, approved)
        self._due_end_s = now_s + sum(leg.duration_s for leg in self._legs()) if approved else None
        self.state = State.SETTING_OFF

    # ---- approval (strategic deconfliction) ---------------------------------------------------
    def _propose(self, now_s: float) -> None:
        """The whole flight to the GCS, starting shortly; hover for the verdict (agents/core/approval.py)."""
        self._asking = Approval(self.fc, self.label, self._here_W, self.yaw, self._legs(), now_s)
        self._step, self.state = self._asking, State.PROPOSED

    def on_verdict(self, verdict: PlanVerdict, now_s: float) -> None:
        if self._asking is not None:  # (only while it waits for one)
            self._asking.on_verdict(verdict)

    def _after_verdict(self, now_s: float) -> None:
        asking, self._asking = self._asking, None
        v = asking.verdict if asking is not None else None
        if v is None:
            why = asking.why_unanswered if asking is not None else "no proposal"
            log.warning("%s: %s; flying the flight unapproved", self.label, why)
            self._set_off(now_s)
        elif v.verdict == "replan":
            self.replans += 1
            if self.replans > MAX_REPLANS:
                log.warning(
                    "%s: %s still in the way after %d re-plans; going on stop-and-go",
                    self.label,
                    ", ".join(v.conflicting),
                    MAX_REPLANS,
                )
                self.state = State.DONE
                return
            self._keepouts = v.plans
            self._plan_from(self._here_W, now_s)
        else:
            assert asking is not None
            self._step, self.state = asking.wait_for_start(self.fc, now_s), State.WAIT_START

    def tick(self, now_s: float, pose: Pose) -> bool:
        for _ in range(5):  # a finished step starts the next at once
            if self.state in (State.DONE, State.PLAN_HEAD, State.PLAN_TAIL) or self._step is None:
                break
            if not self._step.tick(now_s, pose):
                break
            self._next(now_s, pose)
        return self.done

    def _next(self, now_s: float, pose: Pose) -> None:
        s = self.state
        if s is State.PROPOSED:
            self._after_verdict(now_s)
        elif s is State.WAIT_START:
            self._set_off(now_s, approved=True)
        elif s is State.SETTING_OFF:
            if self._head_leg is not None and self._head is not None:
                self._fly(self._head, self._head_leg, False, State.HEAD, now_s)
            else:
                self._after_head(now_s)
        elif s is State.HEAD:
            assert self.leg is not None
            self.yaw = self.leg.yaw_end
            if self.leg.interrupted:
                self._stopped(True)
            else:
                self._after_head(now_s)
        elif s is State.TAIL:
            assert self.leg is not None
            self.yaw = self.leg.yaw_end
            self.fc.controls.clear_plan()
            if self.leg.interrupted:
                self._stopped(True)
            else:
                self.completed = True  # back inside the return sphere, at rest: the paper's phase 3 end
                if self._due_end_s is not None:
                    log.info("%s: home %+.2f s against the approved plan", self.label, now_s - self._due_end_s)
                self._still_to_shoot()
                self.state = State.DONE
        elif s is State.ANSWERS:
            self._still_to_shoot()
            if not self._replan or self.completed:
                self.state = State.DONE
                return
            self._step = HoldUntil(self.fc.controls, pose.p_W, self.yaw, now_s, TRAFFIC_SETTLE_S)
            self.state = State.AFTER_STOP
        elif s is State.AFTER_STOP:
            self._judge_the_way(now_s, pose)
        elif s is State.WAY:
            self._after_the_way(now_s, pose)

    def _fly(self, plan: ScpPlan, leg: Sampled, last: bool, state: State, now_s: float) -> None:
        self.leg = ScpLeg(self.fc, self.photos, plan, leg, last, now_s)
        self._step, self.state = self.leg, state

    def _after_head(self, now_s: float) -> None:
        tail = self._tail
        if self._tail_leg is None:
            log.warning(
                "%s: SCP plan onward %s (%s); %s",
                self.label,
                tail.status.name,
                tail.reason,
                "planning again from the first POI" if self._head else "flying home stop-and-go",
            )
            self.fc.controls.clear_plan()
            self._stopped(self._head is not None)
            return
        if self._head_leg is not None:
            self.fc.controls.publish(planned_path([self._tail_leg], now_s))  # the rest, timed from now
        self._fly(tail, self._tail_leg, True, State.TAIL, now_s)

    def _stopped(self, replan: bool) -> None:
        self.fc.leave_contract("stopped short")
        self.fc.controls.clear_plan()
        self._replan = replan
        self._step, self.state = AwaitAnswers(self.photos), State.ANSWERS

    def shot_so_far(self) -> list[str]:
        """The POIs photographed well so far (of those this flight was given)."""
        return sorted(set(self.captured) | {pid for pid, _p, _v in self.remaining if self.photos.shows(pid)})

    def _still_to_shoot(self) -> None:
        self.captured = self.shot_so_far()
        self.remaining = [v for v in self.remaining if v[0] not in self.captured]

    # ---- between attempts --------------------------------------------------------------------
    def _judge_the_way(self, now_s: float, pose: Pose) -> None:
        """Wait for the way to the next viewpoint or home; still in the way after the patience, or
        waiting for us in turn while we go first (two drones holding each other up): stop-and-go,
        which flies round it (or steps aside first) instead of stopping for it again and again."""
        here = pose.p_W
        to = self.remaining[0].view.p_W if self.remaining else self.home_W
        cfg = self.give_way.cfg
        self.give_way.begin(now_s, here, self.yaw, lambda t: self.fc.in_way(here, to, t, cfg), may_go_first=True)
        self._step, self.state = _GiveWayStep(self.give_way), State.WAY
        if self.give_way.outcome is not Outcome.WAITING:
            self._after_the_way(now_s, pose)

    def _after_the_way(self, now_s: float, pose: Pose) -> None:
        if self.give_way.outcome is not Outcome.CLEAR:
            log.warning("%s: still in the way after the patience; going on stop-and-go", self.label)
            self.state = State.DONE
            return
        # A drone still this near (beside our way, so not in it) would stop a new SCP flight at its
        # first check: each try would cost a plan's compute, hovering, for nothing.
        near = self.fc.conflicts_on_plan(pose.p_W[None, :], SCP_CHECK_STEP_S, SCP_CONFLICT_RADIUS_M, now_s)
        if near:
            names = ", ".join(e.drone_id for e in near)
            log.warning("%s: %s within %.0f m; going on stop-and-go", self.label, names, SCP_CONFLICT_RADIUS_M)
            self.state = State.DONE
            return
        if self.attempts >= SCP_ATTEMPTS:
            log.warning("%s: %d SCP plans flown; going on stop-and-go", self.label, self.attempts)
            self.state = State.DONE
            return
        self.begin(now_s, pose)


class _GiveWayStep:
    def __init__(self, give_way: GiveWay) -> None:
        self.give_way = give_way

    def tick(self, now_s: float, pose: Pose) -> bool:
        return self.give_way.tick(now_s) is not Outcome.WAITING
