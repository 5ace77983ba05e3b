"""Flying one SCP plan, shooting at its planned captures (a step; see steps.py).

    FLYING --(a drone will be within SCP_CONFLICT_RADIUS_M of us at the same moment, over the
              next SCP_LOOKAHEAD_S of the plan)--> BRAKING (on the planned path itself: it is clear
              of the structure, straight ahead may not be) --> SETTLING --> over: "interrupted"
    FLYING --(the plan's end)--> ENDING_STAY (phase 1 ends in its capture pause: stay, shooting,
              until the photo is sharp) --> over: "done"

Shots go off at each capture instant and through its pause (SCP_SHOT_OFFSETS_S). At the end of a
pause with no good photo yet (the vehicle, a little behind its setpoints, may still be settling or
turning) the plan's playback is held back SCP_STAY_STEP_S at a time, shooting, up to SCP_STAY_MAX_S.
The core reads `shooting` (the first shot went off: in the cluster) and `past_captures` (the last
plan's captures are over: returning) after each tick.
"""

from __future__ import annotations

import logging
from enum import Enum

import numpy as np

from agents.core.actions import Pose, position_yaw
from agents.core.flight_context import FlightContext
from agents.core.photos import PhotoBook
from agents.core.steps import HoldUntil, settle_at
from agents.planners.scp import ScpPlan
from agents.trajectory import BrakeAlong, Sampled
from protocol.messages import GOOD_PHOTO_Q

log = logging.getLogger(__name__)

SCP_CAPTURE_HOLD_S = 1.2  # [s] pause at each planned capture
SCP_SHOT_OFFSETS_S = (0.0, 0.4, 0.6, 0.8, 1.0, 1.2)  # [s] shots from the start of each pause
SCP_STAY_STEP_S = 0.2  # [s] a pause without a good photo yet is stretched by this much, with a shot...
SCP_STAY_MAX_S = 3.0  # [s] ...up to this much per capture
SHARP_Q = 0.95  # [-] at the end of phase 1 (nothing to stretch there) stay for this good a photo
BRAKE_M_S2 = 4.0  # [m/s^2] when an SCP flight stops short for another drone
SCP_LOOKAHEAD_S = 5.0  # [s] of the plan checked for other drones in the way
SCP_CHECK_STEP_S = 0.1  # [s] between the plan's positions compared with the others' predicted ones
SCP_CHECK_PERIOD_S = 0.5  # [s] between two such checks
SCP_CONFLICT_RADIUS_M = 4.0  # [m] closer than this at the same moment (their speed may change) is a conflict


class State(Enum):
    FLYING = "flying"
    BRAKING = "braking"
    SETTLING = "settling"
    ENDING_STAY = "ending_stay"
    DONE = "done"


def scp_leg(plan: ScpPlan) -> Sampled:
    """The plan as a leg. It slows to eps_vel at each capture; a short pause there lets the real
    vehicle, a little behind its setpoints, come to rest before the shots (sharp photos)."""
    return Sampled(
        plan.t_s,
        plan.p_W,
        plan.v_W,
        plan.a_W,
        plan.yaw_rad,
        plan.yaw_rate_rad_s,
        holds=[(c.t_s, SCP_CAPTURE_HOLD_S) for c in plan.captures],
    )


def shoot(fc: FlightContext, photos: PhotoBook, now_s: float) -> None:
    photos.shot(fc.controls.trigger(fc.drone_id), now_s)


class ScpLeg:
    def __init__(
        self, fc: FlightContext, photos: PhotoBook, plan: ScpPlan, leg: Sampled, last: bool, now_s: float
    ) -> None:
        self.fc, self.photos, self.leg, self.last = fc, photos, leg, last
        self.state = State.FLYING
        self.interrupted = False
        self.shooting = False
        self.past_captures = False
        self.yaw_end = position_yaw(leg, leg.duration_s)[1]
        self._shots = sorted((leg.shifted(c.t_s) + dt, c.poi_id) for c in plan.captures for dt in SCP_SHOT_OFFSETS_S)
        self._next = 0
        self._last_capture = max((t for t, _pid in self._shots), default=-1.0)
        self._pause_ends = [(leg.shifted(c.t_s) + SCP_CAPTURE_HOLD_S, c.poi_id) for c in plan.captures]
        self._stayed = {pid: 0.0 for _t, pid in self._pause_ends}
        self._checked = 0.0
        self._hold: HoldUntil | None = None
        self._ending: str | None = None
        self._end_p_W = leg.end_W
        fc.controls.fly(leg, now_s)

    def tick(self, now_s: float, pose: Pose) -> bool:
        controls = self.fc.controls
        if self.state is State.FLYING:
            if controls.leg_done(now_s):
                self._end_of_plan(now_s)
            else:
                self._fly(now_s, controls.leg_time(now_s))
        elif self.state is State.BRAKING:
            if controls.leg_done(now_s):
                assert controls.leg is not None
                p_end, self.yaw_end = position_yaw(controls.leg, controls.leg.duration_s)
                self._hold = settle_at(controls, p_end, self.yaw_end, now_s, 0.5, 0.2, 5.0)
                self.state = State.SETTLING
        elif self.state is State.SETTLING:
            assert self._hold is not None
            if self._hold.tick(now_s, pose):
                self.state = State.DONE
        elif self.state is State.ENDING_STAY:
            self._ending_stay(now_s, pose)
        return self.state is State.DONE

    def _fly(self, now_s: float, t: float) -> None:
        while self._next < len(self._shots) and self._shots[self._next][0] <= t:
            self.shooting = True
            shoot(self.fc, self.photos, now_s)
            self._next += 1
        for end, pid in self._pause_ends:
            if (
                end <= t < end + SCP_STAY_STEP_S
                and self._stayed[pid] < SCP_STAY_MAX_S
                and self.photos.best_q.get(pid, 0.0) < GOOD_PHOTO_Q
            ):
                self.fc.controls.pause_leg(SCP_STAY_STEP_S)
                self._stayed[pid] += SCP_STAY_STEP_S
                shoot(self.fc, self.photos, now_s)
                break
        if self.last and t > self._last_capture:
            self.past_captures = True
        if t >= self._checked:
            self._checked = t + SCP_CHECK_PERIOD_S
            ahead = self.leg.points_ahead(t, SCP_LOOKAHEAD_S, SCP_CHECK_STEP_S)
            # At SCP speeds nobody may be counted on to give way in time: stop for anyone who will
            # be near us at the same moment (a drone ahead going our way is no conflict).
            in_way = self.fc.conflicts_on_plan(ahead, SCP_CHECK_STEP_S, SCP_CONFLICT_RADIUS_M, now_s)
            if in_way:
                log.info(
                    "stopping the SCP flight for %s",
                    ", ".join(
                        f"{e.drone_id} (heard {now_s - e.t_s:.1f} s ago at {np.round(e.p_W, 1)}, "
                        f"{np.linalg.norm(e.v_W):.1f} m/s{', on a plan' if e.plan.points_W else ''})"
                        for e in in_way
                    ),
                )
                self.interrupted = True
                self.fc.controls.fly(BrakeAlong(self.leg, t, BRAKE_M_S2), now_s)
                self.state = State.BRAKING

    def _end_of_plan(self, now_s: float) -> None:
        self._end_p_W, self.yaw_end = position_yaw(self.leg, self.leg.duration_s)
        if self.last:
            self.past_captures = True
        self._ending = next((pid for t, pid in self._pause_ends if t >= self.leg.duration_s - 1e-6), None)
        self.state = State.ENDING_STAY
        self._hold = None
        self._ending_stay(now_s, None)

    def _ending_stay(self, now_s: float, pose: Pose | None) -> None:
        # Phase 1 ends in its capture pause, with no leg left to stretch: stay on while the photo
        # is not sharp yet (the vehicle, a little behind its setpoints, may still be settling
        # after its hardest braking of the assignment).
        pid = self._ending
        if self._hold is not None and (pose is None or not self._hold.tick(now_s, pose)):
            return
        if pid is None or self._stayed[pid] >= SCP_STAY_MAX_S or self.photos.best_q.get(pid, 0.0) >= SHARP_Q:
            self.state = State.DONE
            return
        shoot(self.fc, self.photos, now_s)
        self._hold = HoldUntil(self.fc.controls, self._end_p_W, self.yaw_end, now_s, SCP_STAY_STEP_S)
        self._stayed[pid] += SCP_STAY_STEP_S
