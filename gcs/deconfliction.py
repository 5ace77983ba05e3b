"""Strategic deconfliction: a flight plan is checked in space and time against every approved one
before it is flown (pure).

    board = PlanBoard(DeconflictionConfig())
    board.approve("photographer-2", plan_b)                     # already flying
    verdict = board.check("photographer-1", plan_a, now_s=12.0)
    verdict.kind   # "approved" | "delay" (start verdict.delay_s later) | "replan" (around verdict.conflicts)

A plan is a `PlannedPath`: the drone is at `points_W[k]` at `t0_s + k dt_s`, moves linearly in
between, holds at the first point before the start and rests at the last point after the end.
Two plans conflict when a drone's position at some instant t comes nearer than `R_sep` plus a
tracking allowance to where the other's plan puts it at any instant within a timing window round
t: the drones keep to their plans' paths, but either may run a little early or late, and more so
the farther ahead t lies (`timing_s + drift_s_per_s * (t - now)`, at most `max_window_s`). A drone
resting (at its slot, before its start, at a long capture) is thus not given a wider berth than
one passing it on time: a timing slip only moves the mover along its own path. The check is on
the union of both plans' node times, where both move linearly, and judges each interval on its
closest approach (protocol.geometry), so no crossing between the nodes is missed; the timing
window is scanned on a grid fine enough for the other's speed, its gaps added to the allowance.

A conflicting plan is answered with the smallest start delay that clears it against every
approved plan, waiting at its first point meanwhile (searched on a grid of `delay_step_s` up to
`max_delay_s`, then narrowed by bisection to `delay_resolution_s`). A plan no delay clears within
`max_delay_s` is to be re-planned with the conflicting plans as time-varying keep-outs, or given
back. Approved plans are the drones' contract: each drone keeps at most one entry, replaced by
its next approved plan (what else is entered, and when: gcs/plan_approval.py).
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
    allowance_m: float = 0.5  # [m] tracking error (the vehicle a little behind its setpoints)
    timing_s: float = 0.3  # [s] either drone this much early or late at once (start, round trip)
    drift_s_per_s: float = 0.02  # [s/s] growth of the timing window with look-ahead
    max_window_s: float = 1.5  # [s] cap: a drone later than this on its plan re-proposes its rest
    window_step_m: float = 0.4  # [m] the window's grid moves the other drone at most this far
    delay_step_s: float = 0.5  # [s] grid of the delay search
    delay_resolution_s: float = 0.05  # [s] the delay found is this close to the smallest
    max_delay_s: float = 30.0  # [s] longer than this: re-plan or give back instead
    max_late_s: float = 30.0  # [s] cap of a plan's own lateness allowance (`late_s_per_s`)


@dataclass(frozen=True, slots=True)
class Conflict:
    other: str  # [-] the drone whose approved plan it meets
    t_s: float  # [s] sim time of the closest approach
    distance_m: float  # [m] centre to centre then
    required_m: float  # [m] separation plus allowance then
    p_W: tuple[float, float, float] = (0.0, 0.0, 0.0)  # [m] where the checked plan is then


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
    late_s_per_s: dict[str, float] = field(default_factory=dict)  # [s/s] each entry's own lateness

    def approve(self, drone_id: str, plan: PlannedPath, late_s_per_s: float = 0.0) -> None:
        """`plan` (as it will be flown, delay included) becomes `drone_id`'s contract; the drone
        may fall behind it by `late_s_per_s` per second flown (a stop-and-go route's stops)."""
        if plan.points_W:
            self.approved[drone_id] = plan
            self.late_s_per_s[drone_id] = max(float(late_s_per_s), 0.0)
        else:
            self.withdraw(drone_id)

    def withdraw(self, drone_id: str) -> None:
        """`drone_id` is done with its plan (home, landed) or lost."""
        self.approved.pop(drone_id, None)
        self.late_s_per_s.pop(drone_id, None)

    def keeps_to(self, drone_id: str, p_W, t_s: float) -> bool:
        """Whether a drone at `p_W` at sim time `t_s` keeps to its entry as the check allows it
        to: within `allowance_m` + `window_step_m` of where the entry puts it at some instant of
        the widest timing window round `t_s` (its own lateness included)."""
        plan = self.approved.get(drone_id)
        if plan is None or not plan.points_W:
            return False
        cfg = self.cfg
        late = float(_lateness(plan, self.late_s_per_s.get(drone_id, 0.0), cfg.max_late_s)(t_s))
        lo, hi = t_s - cfg.max_window_s - late, t_s + cfg.max_window_s
        nodes = _node_times(plan)
        times = np.concatenate([[lo, hi], nodes[(nodes > lo) & (nodes < hi)]])
        pts = position_at(plan, np.sort(times))
        p = np.broadcast_to(np.asarray(p_W, float), pts[:-1].shape)
        _tau, dist = closest_approach(p, p, pts[:-1], pts[1:])
        return bool(np.min(dist) <= cfg.allowance_m + cfg.window_step_m)

    def conflicts(self, drone_id: str, plan: PlannedPath, now_s: float, late_s_per_s: float = 0.0) -> list[Conflict]:
        """Each approved plan of another drone that `plan` comes too near, at its worst instant."""
        found = []
        for other in self.approved:
            c = self._worst_with(drone_id, plan, other, now_s, late_s_per_s)
            if c is not None:
                p = position_at(plan, np.array([c[0]]))[0]
                found.append(Conflict(other, c[0], c[1], c[2], (float(p[0]), float(p[1]), float(p[2]))))
        return found

    def check(self, drone_id: str, plan: PlannedPath, now_s: float, late_s_per_s: float = 0.0) -> Verdict:
        """Approved as it is, or the smallest clearing delay, or re-plan (see the module)."""
        first = self.conflicts(drone_id, plan, now_s, late_s_per_s)
        if not first or not plan.points_W:
            return Verdict("approved")
        cfg = self.cfg
        # Whether a delay clears needs only the first entry it meets: the one met last is tried first.
        order = [c.other for c in first] + [o for o in self.approved if o not in {c.other for c in first}]

        def blocked_at(delay_s: float) -> bool:
            moved = delayed(plan, delay_s)
            for i, other in enumerate(order):
                if self._worst_with(drone_id, moved, other, now_s, late_s_per_s) is not None:
                    order.insert(0, order.pop(i))
                    return True
            return False

        blocked, clear = 0.0, None
        for k in range(1, int(math.floor(cfg.max_delay_s / cfg.delay_step_s)) + 1):
            d = k * cfg.delay_step_s
            if blocked_at(d):
                blocked = d
            else:
                clear = d
                break
        if clear is None:
            return Verdict("replan", conflicts=tuple(first))
        while clear - blocked > cfg.delay_resolution_s:
            mid = 0.5 * (blocked + clear)
            if blocked_at(mid):
                blocked = mid
            else:
                clear = mid
        return Verdict("delay", delay_s=clear, conflicts=tuple(first))

    def _worst_with(
        self, drone_id: str, plan: PlannedPath, other: str, now_s: float, late_s_per_s: float
    ) -> tuple[float, float, float] | None:
        """`_worst` of `drone_id`'s `plan` against `other`'s entry (None: clear, or no entry to meet)."""
        theirs = self.approved.get(other)
        if other == drone_id or theirs is None or not theirs.points_W:
            return None
        return self._worst(plan, theirs, now_s, late_s_per_s, self.late_s_per_s.get(other, 0.0))

    def _worst(
        self, mine: PlannedPath, theirs: PlannedPath, now_s: float, my_late: float, their_late: float
    ) -> tuple[float, float, float] | None:
        """(instant, distance, required) of the worst shortfall between two plans, or None. Both
        hold still outside their nodes, so the times that matter are from now to the later end
        (and a window past it). `my_late`, `their_late`: the plans' own lateness rates [s/s]."""
        cfg = self.cfg
        late_a = _lateness(mine, my_late, cfg.max_late_s)
        late_b = _lateness(theirs, their_late, cfg.max_late_s)
        lo = now_s
        hi = max(_end_s(mine), _end_s(theirs)) + cfg.max_window_s
        hi += float(max(late_a(hi), late_b(hi)))  # a late drone is still on its way after its end
        v_max = _top_speed(theirs)
        # The other runs `s` ahead of us: s in [-(window + its lateness), window + ours].
        back, ahead = cfg.max_window_s + float(late_b(hi)), cfg.max_window_s + float(late_a(hi))
        step = max(back, ahead) if v_max <= 1e-9 else min(cfg.window_step_m / v_max, max(back, ahead))
        shifts: np.ndarray = np.zeros(1)
        if step > 0.0:
            shifts = step * np.arange(-math.ceil(back / step - 1e-9), math.ceil(ahead / step - 1e-9) + 1)
        # Unshifted first: only where that comes within the window's reach of too near
        # (|b(t + s) - b(t)| <= v_max |s|) need the shifts be tried.
        t0, t1, dist, _t, _v = _pair(mine, theirs, np.zeros(1), lo, hi)
        reach = cfg.r_sep_m + cfg.allowance_m + v_max * (max(back, ahead) + step)
        near = dist[0] < reach
        if not near.any():
            return None
        lo = max(lo, float(t0[0][near].min()) - back)
        hi = min(hi, float(t1[0][near].max()) + ahead)
        t0, t1, dist, t_c, v_b = _pair(mine, theirs, shifts, lo, hi)
        window = np.minimum(cfg.timing_s + cfg.drift_s_per_s * (t1 - now_s), cfg.max_window_s)
        # Between two shifts of the grid the other is at most v step / 2 from one of them (v its
        # speed there: a drone at rest needs no more than on time).
        spread = (window > 1e-9) | (late_a(t1) + late_b(t1) > 1e-9)
        required = cfg.r_sep_m + cfg.allowance_m + np.where(spread, v_b * step / 2.0, 0.0)
        s_col = shifts[:, None]
        inside = (s_col >= -(window + late_b(t1)) - 1e-9) & (s_col <= window + late_a(t1) + 1e-9)
        short = np.where(inside, required - dist, -np.inf)
        s, k = np.unravel_index(int(np.argmax(short)), short.shape)
        if short[s, k] <= 0.0:
            return None
        return float(t_c[s, k]), float(dist[s, k]), float(required[s, k])


def _lateness(plan: PlannedPath, rate: float, cap_s: float):
    """How late [s] the drone may be at sim times t on `plan` at `rate` s per s flown (at most cap_s)."""

    def late(t):
        return np.minimum(rate * np.maximum(np.asarray(t, float) - plan.t0_s, 0.0), cap_s)

    return late


def _pair(mine: PlannedPath, theirs: PlannedPath, shifts: np.ndarray, lo: float, hi: float):
    """Closest approach of `mine` to `theirs` run `shifts[j]` ahead, interval by interval over
    [lo, hi]: on the union of both plans' node times (theirs shifted), where both move linearly.
    Every row has as many intervals (times clipped to [lo, hi], so some are empty):
    (t0, t1, distance, instant of it, their speed), each (S, N)."""
    mine_t, theirs_t = _node_times(mine), _node_times(theirs)
    rows = np.concatenate(
        [
            np.broadcast_to(np.concatenate([[lo, hi], mine_t]), (len(shifts), len(mine_t) + 2)),
            theirs_t - shifts[:, None],
        ],
        axis=1,
    )
    times = np.sort(np.clip(rows, lo, hi), axis=1)
    t0, t1 = times[:, :-1], times[:, 1:]
    a0, a1 = position_at(mine, t0.ravel()), position_at(mine, t1.ravel())
    b0 = position_at(theirs, (t0 + shifts[:, None]).ravel())
    b1 = position_at(theirs, (t1 + shifts[:, None]).ravel())
    tau, dist = closest_approach(a0, a1, b0, b1)
    shape, span = t0.shape, (t1 - t0).ravel()
    speed = np.linalg.norm(b1 - b0, axis=1) / np.maximum(span, 1e-9)
    return t0, t1, dist.reshape(shape), (t0.ravel() + tau * span).reshape(shape), speed.reshape(shape)


def _top_speed(plan: PlannedPath) -> float:
    """The plan's top speed [m/s] (between two nodes)."""
    pts = np.asarray(plan.points_W, float).reshape(-1, 3)
    if len(pts) < 2 or plan.dt_s <= 0.0:
        return 0.0
    return float(np.max(np.linalg.norm(np.diff(pts, axis=0), axis=1)) / plan.dt_s)
