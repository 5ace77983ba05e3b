"""Flying waypoint paths stop-and-go, and coverage runs at speed, while giving way to other drones
(from the GCS's traffic).

Before each leg, and every `check_period_s` during it, the drone checks whether a drone it owes
the way (agents.planners.deconflict) stands near the rest of the leg. During a leg it then stops
where it is; before a leg it hovers; either way it waits up to the patience, then plans a path
round the drones still in the way (each as a box) or, if there is none, goes on (the patience
grows along the team's order, so that two drones waiting for each other never go on together).
Every flight it starts is published as its plan (in its status, relayed by the GCS to the others),
so the others predict it from the plan, even once it is out of comm. Out of comm it hears no
traffic and flies as planned: before setting off on a flight that leaves comm, it waits while
that flight's stretches out of comm would meet another drone's plan (`wait_for_plan`).
"""

from __future__ import annotations

import dataclasses
import logging
from collections.abc import Callable

import numpy as np

from agents.node import AgentContext
from agents.pilot import Pilot, legs_along
from agents.planners.astar import PathPlanner
from agents.planners.deconflict import DeconflictConfig, blockers, conflicts_in_time, goes_first, patience_for
from agents.trajectory import Run, planned_path
from protocol.geometry import OrientedBox, link_open, segment_blocked
from protocol.messages import NO_PLAN, PlannedPath, TrafficEntry

log = logging.getLogger(__name__)

BRAKE_M_S2 = 4.0  # [m/s^2] deceleration assumed when stopping short for another drone
ASIDE_M_S = 1.5  # [m/s] climbing or descending away from a drone too near to plan round
ASIDE_MIN_ALT_M = 2.0  # [m] never lower than this when stepping aside
REWAIT_S = 5.0  # [s] after the patience ran out, the same drones at the same spot are not waited for again
COMM_RANGE_USE = 0.9  # [-] of the comm range counted on when judging where a flight is in comm
DEPARTURE_LATE_S = 4.0  # [s] others may fall this much further behind their plans while we are out of comm


class _InTheWay(Exception):
    def __init__(self, entries: list[TrafficEntry]) -> None:
        super().__init__(", ".join(e.drone_id for e in entries))
        self.entries = entries


class TrafficAwareFlight:
    def __init__(
        self,
        ctx: AgentContext,
        pilot: Pilot,
        planner: PathPlanner,
        cruise_m_s: float,
        accel_m_s2: float,
        cfg: DeconflictConfig = DeconflictConfig(),
        check_period_s: float = 0.25,
    ) -> None:
        self.ctx = ctx
        self.patience_s = patience_for(ctx.drone_id, ctx.cfg.team, cfg)
        self.pilot = pilot
        self.planner = planner
        self.cruise_m_s = cruise_m_s
        self.accel_m_s2 = accel_m_s2
        self.cfg = cfg
        self.check_period_s = check_period_s
        self.waits = 0
        self.detours = 0
        self._gave_up: tuple[np.ndarray, float] | None = None  # where and when the patience last ran out
        self._went_first = False  # the last wait ended early: the drones in the way were waiting for us

    def in_way(self, a: np.ndarray, b: np.ndarray, yield_to_all: bool = False) -> list[TrafficEntry]:
        now = self.ctx.clock.now_s()
        return blockers(
            self.ctx.drone_id, a, b, self.ctx.link.traffic(now, self.cfg.max_age_s), now, self.cfg, yield_to_all
        )

    def conflicts_on_plan(
        self, plan_W: np.ndarray, dt_s: float, radius_m: float, extra_late_s: float = 0.0, stale: bool = False
    ) -> list[TrafficEntry]:
        """The drones within `radius_m` of us at the same moment along a timed plan (`plan_W[k]` is
        where we will be k * dt_s from now): every one of them, whoever owes the way."""
        now = self.ctx.clock.now_s()
        return conflicts_in_time(
            self.ctx.drone_id,
            plan_W,
            dt_s,
            self.ctx.link.traffic(now, self.cfg.max_age_s),
            now,
            radius_m,
            self.cfg,
            extra_late_s,
            stale,
        )

    def set_off(self, legs: list, radius_m: float, on_tick: Callable[[], None] | None = None) -> list[TrafficEntry]:
        """Before flying `legs` from here: `wait_for_plan`, then tell the others the flight, timed
        from the moment we set off. Returns the drones still in the way."""
        plan = planned_path(legs, self.ctx.clock.now_s())
        left = self.wait_for_plan(plan, radius_m, on_tick)
        self.ctx.plan = dataclasses.replace(plan, t0_s=self.ctx.clock.now_s())
        return left

    def publish(self, legs: list) -> PlannedPath:
        """Tell the others (through our status) the flight we set off on now."""
        self.ctx.plan = planned_path(legs, self.ctx.clock.now_s())
        return self.ctx.plan

    def clear_plan(self) -> None:
        self.ctx.plan = NO_PLAN

    def out_of_comm(self, points_W: np.ndarray) -> np.ndarray:
        """Which of these points the GCS link will not reach (range and line of sight)."""
        s = self.ctx.scenario
        boxes, antenna, reach = s.boxes(), np.asarray(s.antenna_W), COMM_RANGE_USE * s.comm.d_max_m
        return np.array([not link_open(p, antenna, boxes, reach) for p in np.asarray(points_W, float)], bool)

    def wait_for_plan(
        self, plan: PlannedPath, radius_m: float, on_tick: Callable[[], None] | None = None
    ) -> list[TrafficEntry]:
        """Before a flight that leaves comm (out there we hear no traffic): hover where it starts
        while its stretches out of comm would come within `radius_m` of another drone's planned
        flight at the same moment, the others allowed to run up to DEPARTURE_LATE_S later on their
        plans than now known; at most the patience. Returns the drones still in the way."""
        pts = np.asarray(plan.points_W, float)
        if len(pts) == 0:
            return []
        outside = self.out_of_comm(pts)
        if not outside.any():
            return []
        own = np.where(outside[:, None], pts, np.nan)
        yaw = self.pilot.last.yaw_rad if self.pilot.last is not None else 0.0
        return self._wait_while(
            lambda: self.conflicts_on_plan(own, plan.dt_s, radius_m, DEPARTURE_LATE_S, stale=True), pts[0], yaw, on_tick
        )

    def fly_path(
        self,
        path: list[np.ndarray],
        yaw_start: float,
        yaw_end: float,
        on_tick: Callable[[], None] | None = None,
        detour: bool = True,
        publish: bool = True,
    ) -> None:
        """Fly `path` (a list of waypoints), turning from yaw_start to yaw_end over the way; with
        `publish`, tell the others it is our plan (else the caller has told them a longer one)."""
        legs = legs_along(path, yaw_start, yaw_end, self.cruise_m_s, self.accel_m_s2)
        if publish:
            self.publish(legs)
        try:
            self._fly_legs(path, legs, yaw_end, on_tick, detour, publish)
        finally:
            if publish:
                self.clear_plan()

    def _fly_legs(
        self,
        path: list[np.ndarray],
        legs: list[Run],
        yaw_end: float,
        on_tick: Callable[[], None] | None,
        detour: bool,
        publish: bool,
    ) -> None:
        i = 0
        while i < len(legs):
            leg = legs[i]
            start = leg.sample(0.0)
            blocked = self.wait_for_way(start.p_W, leg.end_W, start.yaw_rad, on_tick, may_go_first=detour)
            if blocked and detour:
                around, aside = self._path_around(start.p_W, path[-1], blocked), None
                if around is None:
                    # Too near them to plan round (we stand in the room kept round them): out of it
                    # first, straight up or down, then round them from there.
                    aside = self._step_aside(start.p_W, start.yaw_rad, blocked, on_tick)
                    around = self._path_around(aside, path[-1], blocked) if aside is not None else None
                if around is None and aside is None and self._went_first:
                    # We stopped waiting to go first, but there is no way round: wait after all.
                    blocked = self.wait_for_way(start.p_W, leg.end_W, start.yaw_rad, on_tick)
                if around is not None:
                    self.detours += 1
                    log.info("flying round %s", ", ".join(e.drone_id for e in blocked))
                    # (off a longer published plan, the others predict us from our velocity)
                    self.fly_path(around, start.yaw_rad, yaw_end, on_tick, detour=False, publish=publish)
                    return
            if blocked:
                log.warning("%s still in the way after %.0f s; going on", blocked[0].drone_id, self.patience_s)
            try:
                self._fly_watching(leg, on_tick, watch=not blocked)
                i += 1
            except _InTheWay:
                # Stopped short: once at rest, the rest of this leg becomes a new leg from there.
                here = self.pilot.last.p_W if self.pilot.last is not None else start.p_W
                yaw_here = self.pilot.last.yaw_rad if self.pilot.last is not None else start.yaw_rad
                self.pilot.hold_until(here, yaw_here, lambda: self.pilot.settled_at(here, 0.5, 0.2), 5.0, on_tick)
                legs[i] = Run(
                    np.array([here, leg.end_W]),
                    np.array([yaw_here, leg.sample(leg.duration_s).yaw_rad]),
                    self.cruise_m_s,
                    self.accel_m_s2,
                )

    def fly_run(
        self, points_W: np.ndarray, yaws_rad: np.ndarray, v_max_m_s: float, on_tick: Callable[[], None] | None = None
    ) -> None:
        """Fly a polyline (a coverage ring) rest to rest at `v_max_m_s`, stopping short for a drone
        we owe the way near the next stretch of it. Once the way is clear it goes on from where it
        stopped; a drone still there after the patience is flown round (a planned path to the first
        point of the run clear of it)."""
        try:
            self._fly_run(np.asarray(points_W, float), np.asarray(yaws_rad, float), v_max_m_s, on_tick)
        finally:
            self.clear_plan()

    def _fly_run(self, pts: np.ndarray, yaws: np.ndarray, v_max_m_s: float, on_tick: Callable[[], None] | None) -> None:
        lookahead_m = v_max_m_s * self.cfg.horizon_s + self.cfg.radius_m
        while len(pts) >= 2:
            run = Run(pts, yaws, v_max_m_s, self.accel_m_s2)
            self.publish([run])
            try:
                self._fly_watching(
                    run, on_tick, watch=True, ahead=lambda here: self._stretch_ahead(pts, here, lookahead_m)
                )
                return
            except _InTheWay:
                here, yaw_here = self.pilot.last.p_W, self.pilot.last.yaw_rad
                self.pilot.hold_until(here, yaw_here, lambda: self.pilot.settled_at(here, 0.5, 0.2), 5.0, on_tick)
                k = self._next_index(pts, here)
                entries = self._wait_while(
                    lambda: self._in_way_along(self._stretch_ahead(pts, here, lookahead_m)), here, yaw_here, on_tick
                )
                if entries:
                    # Rejoin the run at its first point past the last one near a blocker.
                    near = [
                        i
                        for i in range(k, len(pts))
                        if any(np.linalg.norm(pts[i] - np.asarray(e.p_W)) <= 2.0 * self.cfg.radius_m for e in entries)
                    ]
                    rejoin = near[-1] + 1 if near else k
                    around = self._path_around(here, pts[rejoin], entries) if rejoin < len(pts) else None
                    if around is not None:
                        self.detours += 1
                        log.info("flying round %s", ", ".join(e.drone_id for e in entries))
                        self.fly_path(around, yaw_here, float(yaws[rejoin]), on_tick, detour=False)
                        pts, yaws = pts[rejoin:], yaws[rejoin:]
                        continue
                    log.warning("%s still in the way after %.0f s; going on", entries[0].drone_id, self.patience_s)
                pts, yaws = np.vstack([here, pts[k:]]), np.concatenate([[yaw_here], yaws[k:]])

    @staticmethod
    def _next_index(pts: np.ndarray, here: np.ndarray) -> int:
        """Index of the first run point ahead of `here` (past the nearest one if that is behind)."""
        i = int(np.argmin(np.linalg.norm(pts - here, axis=1)))
        if i + 1 < len(pts) and float(np.dot(pts[i + 1] - pts[i], here - pts[i])) > 0.0:
            i += 1
        return i

    def _stretch_ahead(self, pts: np.ndarray, here: np.ndarray, length_m: float) -> list[np.ndarray]:
        out, left = [np.asarray(here, float)], length_m
        for p in pts[self._next_index(pts, here) :]:
            left -= float(np.linalg.norm(p - out[-1]))
            out.append(p)
            if left <= 0.0:
                break
        return out

    def _in_way_along(self, stretch: list[np.ndarray]) -> list[TrafficEntry]:
        found: dict[str, TrafficEntry] = {}
        for a, b in zip(stretch[:-1], stretch[1:]):
            for e in self.in_way(a, b):
                found[e.drone_id] = e
        return list(found.values())

    def _fly_watching(
        self,
        leg: Run,
        on_tick: Callable[[], None] | None,
        watch: bool,
        ahead: Callable[[np.ndarray], list[np.ndarray]] | None = None,
    ) -> None:
        """Fly a leg, checking every `check_period_s` the way from here to its end (or along the
        stretch `ahead(here)` gives); raises _InTheWay after ordering a stop short of a blocker."""
        next_check = [self.ctx.clock.now_s() + self.check_period_s]

        def tick() -> None:
            if on_tick is not None:
                on_tick()
            now = self.ctx.clock.now_s()
            if watch and now >= next_check[0]:
                next_check[0] = now + self.check_period_s
                last = self.pilot.last
                here = last.p_W if last is not None else leg.points[0]
                entries = self._in_way_along(ahead(here)) if ahead is not None else self.in_way(here, leg.end_W)
                if entries:
                    log.info("stopping for %s", ", ".join(e.drone_id for e in entries))
                    self.stop_ahead()
                    raise _InTheWay(entries)

        self.pilot.fly(leg, tick)

    def stop_ahead(self) -> tuple[np.ndarray, float]:
        """Brake to a stop just ahead of where the stream is (v^2 / 2a at BRAKE_M_S2) rather than
        jump back; returns that point and the heading (hover there until settled)."""
        last = self.pilot.last
        if last is None:
            here, yaw = np.asarray(self.ctx.vehicle.position_W, float), 0.0
            self.pilot.hover(here, yaw)
            return here, yaw
        v = np.asarray(last.v_W, float)
        stop = np.asarray(last.p_W, float) + v * float(np.linalg.norm(v)) / (2.0 * BRAKE_M_S2)
        self.pilot.hover(stop, last.yaw_rad)
        return stop, last.yaw_rad

    def wait_for_way(
        self,
        a: np.ndarray,
        b: np.ndarray,
        yaw_rad: float,
        on_tick: Callable[[], None] | None = None,
        may_go_first: bool = False,
    ) -> list[TrafficEntry]:
        """Hover at a while someone we owe the way is near a -> b; the drones still there after the
        patience (empty if the way cleared). With `may_go_first` (the caller can fly round them),
        the wait ends early once they turn out to be waiting for us and we go first (`goes_first`)."""
        return self._wait_while(lambda: self.in_way(a, b), a, yaw_rad, on_tick, may_go_first)

    def _wait_while(
        self,
        blocking: Callable[[], list[TrafficEntry]],
        at: np.ndarray,
        yaw_rad: float,
        on_tick: Callable[[], None] | None,
        may_go_first: bool = False,
    ) -> list[TrafficEntry]:
        """Hover at `at` while `blocking()` names drones, up to the patience; those still named.
        While it waits, the drone's status names the drones it waits for."""
        self._went_first = False
        t0 = self.ctx.clock.now_s()
        entries = blocking()
        if not entries:
            return []
        gave_up = self._gave_up
        if gave_up is not None and t0 - gave_up[1] <= REWAIT_S and np.linalg.norm(np.asarray(at) - gave_up[0]) < 0.5:
            return entries  # our patience with them ran out here just now: waiting again helps nobody
        self.waits += 1
        log.info("giving way to %s", ", ".join(e.drone_id for e in entries))
        try:
            while entries and self.ctx.clock.now_s() - t0 < self.patience_s:
                self.ctx.giving_way_to = tuple(sorted(e.drone_id for e in entries))
                if may_go_first and goes_first(self.ctx.drone_id, entries, self.cfg):
                    log.info("%s waiting for us in turn; going first", ", ".join(e.drone_id for e in entries))
                    self._went_first = True
                    return entries
                self.pilot.hold_until(at, yaw_rad, lambda: False, 0.5, on_tick)
                entries = blocking()
        finally:
            self.ctx.giving_way_to = ()
        if not entries:
            log.info("way clear after %.1f s", self.ctx.clock.now_s() - t0)
        else:
            self._gave_up = (np.asarray(at, float).copy(), self.ctx.clock.now_s())
        return entries

    def _step_aside(
        self, at: np.ndarray, yaw_rad: float, entries: list[TrafficEntry], on_tick: Callable[[], None] | None
    ) -> np.ndarray | None:
        """Climb (below a drone: descend) twice the keep-away radius, slowly, where that move is
        clear of the structure and ends clear of the drones in the way; where we end up, or None
        (no such move: we stay)."""
        r = self.cfg.radius_m
        others = [np.asarray(e.p_W, float) for e in entries]
        above_all = all(o[2] <= at[2] + 0.5 for o in others)
        for dz in (2 * r, -2 * r) if above_all else (-2 * r, 2 * r):
            to = np.asarray(at, float) + np.array([0.0, 0.0, dz])
            if to[2] < ASIDE_MIN_ALT_M or any(np.linalg.norm(to - o) < 2 * r for o in others):
                continue
            if segment_blocked(at, to, self.planner.boxes, self.planner.margin_m):
                continue
            log.info("stepping aside from %s: %+.0f m", ", ".join(e.drone_id for e in entries), dz)
            self.pilot.fly(Run(np.array([at, to]), np.array([yaw_rad, yaw_rad]), ASIDE_M_S, self.accel_m_s2), on_tick)
            return to
        return None

    def _path_around(self, a: np.ndarray, b: np.ndarray, entries: list[TrafficEntry]) -> list[np.ndarray] | None:
        size = 2.0 * self.cfg.radius_m
        extra = [OrientedBox.from_size(e.p_W, (size, size, size), 0.0, e.drone_id) for e in entries]
        if any(box.contains(np.asarray(a)) or box.contains(np.asarray(b)) for box in extra):
            return None  # they sit on our start or goal: only waiting helps
        planner = PathPlanner(
            self.planner.boxes + extra,
            self.planner.grid_lo,
            self.planner.grid_hi,
            margin_m=self.planner.margin_m,
            resolution_m=self.planner.grid.resolution_m,
        )
        return planner.plan(a, b)
