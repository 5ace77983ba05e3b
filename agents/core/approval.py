"""Asking the GCS to approve a flight before flying it (a step; see steps.py): propose it as a
FlightPlan timed to start APPROVAL_LEAD_S from now, hover where it starts until the PlanVerdict
comes (or VERDICT_TIMEOUT_S passes: a silent GCS, a link lost), then `verdict` says what to do.
Where it starts out of comm (range and line of sight, as the drone knows them) nothing is asked:
no answer could come, so `verdict` is None at once.

    ask = Approval(fc, label, here_W, yaw, legs, now_s)     # proposes at once
    ... ask.on_verdict(v) as verdicts come; ask.tick(now, pose) until True ...
    ask.verdict            # None (no answer: fly it unapproved, after the out-of-comm check)
    ask.start_s            # approved or delayed: set off then (the contract)
    step = ask.wait_for_start(fc, now_s)   # hover until then

Both the SCP flight (agents/core/scp_flight.py) and the stop-and-go route
(agents/core/stop_and_go.py) ask this way; what each does with a "replan" is its own.
"""

from __future__ import annotations

import numpy as np

from agents.core.actions import Pose
from agents.core.flight_context import FlightContext
from agents.core.steps import HoldUntil
from agents.trajectory import planned_path
from protocol.messages import PlannedPath, PlanVerdict

APPROVAL_LEAD_S = 0.5  # [s] a proposed flight starts this long after it is proposed (the round trip to the GCS)
# [s] no verdict by then: fly it unapproved. The GCS's check costs it sim time (its CPU, charged):
# up to 4 s measured on MBS-50 A* for a long delay search, and two proposals at once add up
VERDICT_TIMEOUT_S = 6.0


class Approval:
    def __init__(
        self,
        fc: FlightContext,
        label: str,
        here_W: np.ndarray,
        yaw_rad: float,
        legs: list,
        now_s: float,
        late_s_per_s: float = 0.0,
    ) -> None:
        self.t0_s = now_s + APPROVAL_LEAD_S  # [s] the start proposed
        self.plan: PlannedPath = planned_path(legs, self.t0_s)
        self.p_W, self.yaw_rad = np.asarray(here_W, float), float(yaw_rad)
        self.asked = not fc.comm.out_of_comm(self.p_W[None, :])[0]
        self.plan_id = fc.controls.propose(fc.drone_id, label, self.plan, late_s_per_s) if self.asked else ""
        self.verdict: PlanVerdict | None = None
        self._fc = fc
        self._hold = HoldUntil(
            fc.controls,
            self.p_W,
            self.yaw_rad,
            now_s,
            VERDICT_TIMEOUT_S if self.asked else 0.0,
            done=lambda _p: self.verdict is not None,
        )

    def on_verdict(self, verdict: PlanVerdict) -> None:
        if self.asked and verdict.plan_id == self.plan_id:
            self.verdict = verdict
            # The GCS has entered what we do next (the flight from its start, or hovering here
            # for a re-plan) against every other contract.
            self._fc.on_contract = True

    def tick(self, now_s: float, pose: Pose) -> bool:
        return self._hold.tick(now_s, pose)

    @property
    def why_unanswered(self) -> str:
        return f"no verdict within {VERDICT_TIMEOUT_S:.0f} s" if self.asked else "out of comm where it starts"

    @property
    def start_s(self) -> float:
        """When to set off: as proposed, or later by the delay."""
        v = self.verdict
        return self.t0_s + (v.delay_s if v is not None and v.verdict == "delay" else 0.0)

    def wait_for_start(self, fc: FlightContext, now_s: float) -> HoldUntil:
        """Approved or delayed: hover where the flight starts until `start_s` (the contract's start)."""
        return HoldUntil(fc.controls, self.p_W, self.yaw_rad, now_s, max(self.start_s - now_s, 0.0))
