"""Strategic deconfliction: a flight plan is checked in space and time against every approved one
before it is flown (pure).

    board = PlanBoard(DeconflictionConfig())
    board.approve("photographer-2", plan_b)                     # already flying
    verdict = board.check("photographer-1", plan_a, now_s=12.0)
    verdict.kind   # "approved" | "delay" (start verdict.delay_s later) | "replan" (around verdict.conflicts)

A plan is a `PlannedPath`: the drone is at `points_W[k]` at `t0_s + k dt_s`, moves linearly in
between, holds at the first point before the start and rests at the last point after the end.
Two plans conflict when, at one instant, their drones are nearer than `R_sep` plus an allowance
for tracking error and timing drift that grows with how far ahead the instant lies:
`allowance_m + drift_m_per_s * (t - now)`. The check is exact for piecewise-linear plans: on the
union of both plans' node times both move linearly, and each interval is judged on its closest
approach (protocol.geometry), so no crossing between the nodes is missed.

A conflicting plan is answered with the smallest start delay that clears it against every
approved plan, waiting at its first point meanwhile (searched on a grid of `delay_step_s` up to
`max_delay_s`, then narrowed by bisection to `delay_resolution_s`). A plan no delay clears within
`max_delay_s` is to be re-planned with the conflicting plans as time-varying keep-outs, or given
back. Approved plans are the drones' contract: each drone keeps at most one, replaced by its next
approved plan and withdrawn when it is done or lost.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from protocol.geometry import closest_approach
from protocol.messages import PlannedPath
from protocol.separation import R_SEP_M


@dataclass(frozen=True, slots=True)
class DeconflictionConfig:
    r_sep_m: float = R_SEP_M  # [m] centre to centre, at the instant of the check
    allowance_m: float = 0.5  # [m] tracking error at once
    drift_m_per_s: float = 0.05  # [m/s] growth of the allowance with look-ahead (timing drift)
    max_allowance_m: float = 4.0  # [m] cap: a plan far ahead is re-checked when it is replaced
    delay_step_s: float = 0.5  # [s] grid of the delay search
    delay_resolution_s: float = 0.05  # [s] the delay found is this close to the smallest
    max_delay_s: float = 30.0  # [s] longer than this: re-plan or give back instead


@dataclass(frozen=True, slots=True)
class Conflict:
    other: str  # [-] the drone whose approved plan it meets
    t_s: float  # [s] sim time of the closest approach
    distance_m: float  # [m] centre to centre then
    required_m: float  # [m] separation plus allowance then


@dataclass(frozen=True, slots=True)
class Verdict:
    kind: str  # "approved" | "delay" | "replan"
    delay_s: float = 0.0  # [s] start this much later (kind "delay")
    conflicts: tuple[Conflict, ...] = ()  # of the plan as proposed (empty when approved)

    @property
    def conflicting(self) -> tuple[str, ...]:
        return tuple(sorted({c.other for c in self.conflicts}))


def delayed(plan: PlannedPath, delay_s: float) -> PlannedPath:
    """The same plan started `delay_s` later (the drone waits at its first point meanwhile)."""
    return PlannedPath(t0_s=plan.t0_s + delay_s, dt_s=plan.dt_s, points_W=plan.points_W)


def position_at(plan: PlannedPath, t_s: np.ndarray) -> np.ndarray:
    """Where `plan` puts its drone at the times `t_s` (N,): (N, 3)."""
    pts = np.asarray(plan.points_W, float).reshape(-1, 3)
    if len(pts) == 1 or plan.dt_s <= 0.0:
        return np.repeat(pts[:1], len(t_s), axis=0)
    s = np.clip((np.asarray(t_s, float) - plan.t0_s) / plan.dt_s, 0.0, len(pts) - 1.0)
    k = np.minimum(np.floor(s).astype(int), len(pts) - 2)
    f = (s - k)[:, None]
    return pts[k] * (1.0 - f) + pts[k + 1] * f


def _node_times(plan: PlannedPath) -> np.ndarray:
    return plan.t0_s + plan.dt_s * np.arange(len(plan.points_W))


def _end_s(plan: PlannedPath) -> float:
    return plan.t0_s + plan.dt_s * max(len(plan.points_W) - 1, 0)


@dataclass
class PlanBoard:
    """The GCS's approved plans, one per drone, and the check of a new one against them."""

    cfg: DeconflictionConfig = field(default_factory=DeconflictionConfig)
    approved: dict[str, PlannedPath] = field(default_factory=dict)

    def approve(self, drone_id: str, plan: PlannedPath) -> None:
        """`plan` (as it will be flown, delay included) becomes `drone_id`'s contract."""
        if plan.points_W:
            self.approved[drone_id] = plan
        else:
            self.approved.pop(drone_id, None)

    def withdraw(self, drone_id: str) -> None:
        """`drone_id` is done with its plan (home, landed) or lost."""
        self.approved.pop(drone_id, None)

    def conflicts(self, drone_id: str, plan: PlannedPath, now_s: float) -> list[Conflict]:
        """Each approved plan of another drone that `plan` comes too near, at its worst instant."""
        found = []
        for other, theirs in self.approved.items():
            if other != drone_id and theirs.points_W:
                c = self._worst(plan, theirs, now_s)
                if c is not None:
                    found.append(Conflict(other, c[0], c[1], c[2]))
        return found

    def check(self, drone_id: str, plan: PlannedPath, now_s: float) -> Verdict:
        """Approved as it is, or the smallest clearing delay, or re-plan (see the module)."""
        first = self.conflicts(drone_id, plan, now_s)
        if not first or not plan.points_W:
            return Verdict("approved")
        cfg = self.cfg
        blocked, clear = 0.0, None
        for k in range(1, int(math.floor(cfg.max_delay_s / cfg.delay_step_s)) + 1):
            d = k * cfg.delay_step_s
            if self.conflicts(drone_id, delayed(plan, d), now_s):
                blocked = d
            else:
                clear = d
                break
        if clear is None:
            return Verdict("replan", conflicts=tuple(first))
        while clear - blocked > cfg.delay_resolution_s:
            mid = 0.5 * (blocked + clear)
            if self.conflicts(drone_id, delayed(plan, mid), now_s):
                blocked = mid
            else:
                clear = mid
        return Verdict("delay", delay_s=clear, conflicts=tuple(first))

    def _worst(self, mine: PlannedPath, theirs: PlannedPath, now_s: float) -> tuple[float, float, float] | None:
        """(instant, distance, required) of the worst shortfall between two plans, or None. Both
        hold still outside their nodes, so the times that matter are from now to the later end."""
        end_s = max(_end_s(mine), _end_s(theirs))
        inner = np.concatenate([_node_times(mine), _node_times(theirs)])
        times = np.unique(np.concatenate([[now_s, end_s], inner[(inner > now_s) & (inner < end_s)]]))
        if len(times) < 2:
            times = np.array([now_s, now_s + 1e-3])
        a, b = position_at(mine, times), position_at(theirs, times)
        tau, dist = closest_approach(a[:-1], a[1:], b[:-1], b[1:])
        t_c = times[:-1] + tau * np.diff(times)
        # the allowance at the end of each interval: the largest within it (it grows with time)
        cfg = self.cfg
        required = cfg.r_sep_m + np.minimum(
            cfg.allowance_m + cfg.drift_m_per_s * (times[1:] - now_s), cfg.max_allowance_m
        )
        short = required - dist
        k = int(np.argmax(short))
        if short[k] <= 0.0:
            return None
        return float(t_c[k]), float(dist[k]), float(required[k])
