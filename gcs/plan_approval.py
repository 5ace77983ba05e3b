"""The GCS's side of strategic deconfliction: every FlightPlan gets a PlanVerdict, and the approved
plans are kept as the drones' contracts (pure; the check itself is gcs/deconfliction.py).

    approvals = PlanApprovals(DeconflictionConfig())
    verdict, fresh = approvals.on_flight_plan(msg, now_s)   # (PlanVerdict or None for a withdrawal, new?)
    approvals.note_plan("explorer-1", status.plan)      # flights nobody asks for (explorers')
    approvals.note_update(status)                       # a photographer's own latest word
    approvals.rest("photographer-2", p_W, now_s)        # done with its plan: hovering there
    approvals.withdraw("photographer-2")                # lost
    approvals.on_contract("photographer-1", p_W, t_s)   # keeps to what we approved for it?

A re-sent proposal (our acknowledgement was lost) gets the same verdict again and changes nothing.
An approved plan, or a delayed one as it will be flown, becomes its drone's contract and replaces
the one before. A drone told to re-plan hovers where its proposal starts: it is entered as hovering
there until its next proposal, so nobody is approved through it meanwhile. Those entries (a
verdict's, a rest) are contracts, checked against each other; a plan entered as told (an
explorer's, a photographer's own newer word) is not.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from gcs.deconfliction import Conflict, DeconflictionConfig, PlanBoard, Verdict, delayed
from protocol.messages import DroneStatus, FlightPlan, PlannedPath, PlanVerdict

HOVER_HOLD_S = 600.0  # [s] how long a drone told to re-plan is taken to hover (until it proposes again)


@dataclass
class PlanApprovals:
    cfg: DeconflictionConfig = field(default_factory=DeconflictionConfig)
    board: PlanBoard = field(init=False)
    counts: dict[str, int] = field(default_factory=lambda: {"approved": 0, "delay": 0, "replan": 0})
    _answered: dict[tuple[str, str], PlanVerdict] = field(default_factory=dict)
    last_conflicts: tuple[Conflict, ...] = ()  # of the last fresh verdict (for the event log)
    contracts: set[str] = field(default_factory=set)  # drones whose entry was checked against the others
    last_check_cpu_s: float = 0.0  # [s] CPU time of the last fresh check (for the event log)
    _entered_s: dict[str, float] = field(default_factory=dict)  # [s] when each contract was entered

    def __post_init__(self) -> None:
        self.board = PlanBoard(self.cfg)

    def on_flight_plan(self, msg: FlightPlan, now_s: float) -> tuple[PlanVerdict | None, bool]:
        """The verdict on `msg` (None for a withdrawal), and whether it is new (False: the same
        one again, for a re-sent proposal)."""
        key = (msg.drone_id, msg.plan_id)
        if key in self._answered:
            return self._answered[key], False
        if not msg.plan.points_W:
            self.withdraw(msg.drone_id)
            return None, True
        cpu0 = time.thread_time()
        v = self.board.check(msg.drone_id, msg.plan, now_s, msg.late_s_per_s)
        self.last_check_cpu_s = time.thread_time() - cpu0
        self.last_conflicts = v.conflicts
        self._enter(msg.drone_id, msg.plan, v, now_s, msg.late_s_per_s)
        theirs = tuple(self.board.approved[d] for d in v.conflicting if d in self.board.approved)
        verdict = PlanVerdict(
            t_s=now_s,
            drone_id=msg.drone_id,
            plan_id=msg.plan_id,
            verdict=v.kind,
            delay_s=v.delay_s,
            conflicting=v.conflicting,
            plans=theirs,
        )
        self._answered[key] = verdict
        self.counts[v.kind] += 1
        return verdict, True

    def last_conflicts_logged(self) -> list[dict]:
        """The last fresh verdict's conflicts, for the event log."""
        return [
            {
                "other": c.other,
                "t_s": round(c.t_s, 2),
                "distance_m": round(c.distance_m, 2),
                "required_m": round(c.required_m, 2),
                "p_W": [round(x, 1) for x in c.p_W],
            }
            for c in self.last_conflicts
        ]

    def note_plan(self, drone_id: str, plan: PlannedPath) -> None:
        """A flight flown without asking (an explorer's), entered as it is (an empty one: none)."""
        self.board.approve(drone_id, plan)
        self.contracts.discard(drone_id)

    def note_update(self, status: DroneStatus) -> None:
        """A drone's own latest word on its flight (its status): re-timed from where it is, or a
        flight it flies without approval. It replaces the approved plan if it is newer, or if the
        drone says it is off its contract (e.g. it set off unapproved before our verdict came, and
        flies a plan timed before the delayed start we entered); an empty one (hovering, giving
        way) leaves the approved plan in place, the safer of the two."""
        drone_id, plan = status.drone_id, status.plan
        mine = self.board.approved.get(drone_id)
        off = not status.on_contract and status.t_s > self._entered_s.get(drone_id, -math.inf) and plan != mine
        if plan.points_W and (mine is None or plan.t0_s > mine.t0_s + 1e-6 or off):
            # Still a contract if it keeps to the one it replaces (the same flight told again,
            # a little later): else it was not checked against the others.
            times = plan.t0_s + plan.dt_s * np.arange(len(plan.points_W))
            kept = (
                status.on_contract
                and drone_id in self.contracts
                and all(self.board.keeps_to(drone_id, p, t) for p, t in zip(plan.points_W, times))
            )
            self.board.approve(drone_id, plan, self.board.late_s_per_s.get(drone_id, 0.0))
            if not kept:
                self.contracts.discard(drone_id)

    def rest(self, drone_id: str, p_W, now_s: float) -> None:
        """`drone_id` hovers at `p_W` until it proposes again (its flight is over)."""
        p = (float(p_W[0]), float(p_W[1]), float(p_W[2]))
        self.board.approve(drone_id, PlannedPath(t0_s=now_s, dt_s=HOVER_HOLD_S, points_W=(p, p)))
        self._contract(drone_id, now_s)

    def withdraw(self, drone_id: str) -> None:
        self.board.withdraw(drone_id)
        self.contracts.discard(drone_id)

    def on_contract(self, drone_id: str, p_W, t_s: float) -> bool:
        """Whether `drone_id`, at `p_W` at `t_s`, keeps to a contract (a verdict's entry, a rest)."""
        return drone_id in self.contracts and self.board.keeps_to(drone_id, p_W, t_s)

    def _enter(self, drone_id: str, plan: PlannedPath, v: Verdict, now_s: float, late_s_per_s: float) -> None:
        if v.kind == "approved":
            self.board.approve(drone_id, plan, late_s_per_s)
            self._contract(drone_id, now_s)
        elif v.kind == "delay":
            self.board.approve(drone_id, delayed(plan, v.delay_s), late_s_per_s)
            self._contract(drone_id, now_s)
        else:
            self.rest(drone_id, plan.points_W[0], now_s)

    def _contract(self, drone_id: str, now_s: float) -> None:
        self.contracts.add(drone_id)
        self._entered_s[drone_id] = now_s
