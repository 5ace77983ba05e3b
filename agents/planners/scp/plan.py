"""The photographer's SCP planner for one assignment: three phases, verified and concatenated.

    planner = ScpPlanner(boxes, ScpConfig())            # once per site: A* grid, fcl tree, QP cache
    plan = planner.plan_cluster(start_W, start_yaw, pois, home_W, antenna_W, d_comm_m)
    if plan.ok: stream plan.t_s, plan.p_W, plan.v_W, plan.a_W, plan.yaw_rad, plan.yaw_rate_rad_s
    else: fall back to A* (plan.status, plan.reason say why)

Phase 1 flies from hover at the start to rest at the first viewpoint and photographs its POI there;
phase 2 visits the other POIs in the given order, photographing each at a capture node (within
eps_pos of the viewpoint, slower than eps_vel, the POI inside the camera's field of view) and
ends at rest at the last one; phase 3 returns to rest within d_COMM of the GCS antenna. This module
checks the request, guides each phase along an A* path and runs them in turn; how a phase is posed
is `layout`, how it is solved and verified `phase`, how the phases become one timed plan
`assemble`. A phase that cuts a box is re-solved with more nodes, and one that still does is
reported as COLLISION, never returned as OK. Nothing here raises on a hard problem.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence

import numpy as np

from agents.planners.astar import PathPlanner
from agents.planners.scp import layout
from agents.planners.scp.api import CaptureInstant, PhaseReport, PoiRequest, ScpPlan, not_requests
from agents.planners.scp.assemble import assemble
from agents.planners.scp.compiled_store import CompiledStore
from agents.planners.scp.config import ScpConfig
from agents.planners.scp.loop import ScpStatus, SubproblemCache, dims_for
from agents.planners.scp.model import IP, IQ
from agents.planners.scp.phase import PhaseOutcome, PhaseSolver
from agents.planners.scp.problem import KeepOut, PhaseProblem, Region, prune_boxes, rest_state
from agents.planners.scp.verify import CollisionChecker
from protocol.geometry import OrientedBox, min_signed_distance, yaw_of_quat

# the types callers have always imported from here
__all__ = ["CaptureInstant", "PhaseOutcome", "PhaseReport", "PoiRequest", "ScpPlan", "ScpPlanner", "plan_cluster"]


def _bounds_of(boxes: Sequence[OrientedBox], points: Sequence[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    pts = [b.corners_W() for b in boxes] + [np.asarray(p, float).reshape(1, 3) for p in points]
    allp = np.concatenate(pts, 0)
    lo = allp.min(0) - 30.0
    hi = allp.max(0) + 30.0
    lo[2] = 0.0
    hi[2] = max(hi[2], 15.0)
    return lo, hi


class ScpPlanner:
    """SCP trajectories among one set of known boxes; keeps the compiled QPs between calls."""

    def __init__(
        self,
        boxes: Sequence[OrientedBox],
        cfg: ScpConfig = ScpConfig(),
        paths: PathPlanner | None = None,
        lo_W: np.ndarray | None = None,
        hi_W: np.ndarray | None = None,
        clock: Callable[[], float] = time.perf_counter,  # what the time budget and compute_s count
    ) -> None:
        self.cfg = cfg
        self.boxes = list(boxes)
        self.plan_boxes = tuple(prune_boxes(self.boxes))
        self.cache = SubproblemCache(cfg)
        self.checker = CollisionChecker(self.boxes, cfg.clearance_m)
        self.clock = clock
        if paths is None:
            if lo_W is None or hi_W is None:
                if not self.boxes:
                    raise ValueError("ScpPlanner: without boxes, give lo_W and hi_W (the A* grid's bounds)")
                lo, hi = _bounds_of(self.boxes, [])
                lo_W, hi_W = (lo if lo_W is None else lo_W), (hi if hi_W is None else hi_W)
            paths = PathPlanner(
                self.boxes,
                lo_W,
                hi_W,
                margin_m=cfg.margin_m + 0.5,
                resolution_m=2.0,
            )
        self.paths = paths
        self.phases = PhaseSolver(cfg, self.cache, self.checker, self.boxes, clock)
        self._keepouts: tuple[KeepOut, ...] = ()  # the current call's (set by `_guarded`)

    def warm_up(self, max_pois: int = 3, store: CompiledStore | None = None) -> float:
        """Compile the subproblems of clusters of up to `max_pois` POIs ahead of time (cvxpy's
        one-off canonicalisation, about a second each), or load them from `store`; returns the
        seconds it took."""
        t0 = self.clock()
        for prob in layout.warm_up_shapes(self.cfg, self.plan_boxes, max_pois):
            self.cache.warm(dims_for(prob, self.cfg), store)
        return self.clock() - t0

    # ---- the assignment -------------------------------------------------------------------------
    def plan_cluster(
        self,
        start_W: np.ndarray,
        start_yaw_rad: float,
        pois: Sequence[PoiRequest],
        home_W: np.ndarray | None,
        antenna_W: np.ndarray | None = None,
        d_comm_m: float | None = None,
        keepouts: Sequence[KeepOut] = (),
    ) -> ScpPlan:
        """Plan the three phases of one assignment. Never raises: failures come back as a status.

        Phase 3 ends at rest inside the d_COMM ball around `antenna_W` when both are given, else at
        `home_W`; with neither (home_W None) the plan stops after phase 2. With one POI and no
        home, only phase 1 is planned: a photographer can fly it while `plan_onward` plans the rest.
        `keepouts`: other drones' flights on the plan's clock (0 = its start; `keepouts_of`), which
        every phase keeps their radius from at every instant."""
        return self._guarded(
            keepouts,
            lambda t0: self._plan_cluster(
                np.asarray(start_W, float), float(start_yaw_rad), list(pois), home_W, antenna_W, d_comm_m, t0
            ),
        )

    def plan_onward(
        self,
        start_W: np.ndarray,
        start_yaw_rad: float,
        pois: Sequence[PoiRequest],
        home_W: np.ndarray | None,
        antenna_W: np.ndarray | None = None,
        d_comm_m: float | None = None,
        keepouts: Sequence[KeepOut] = (),
    ) -> ScpPlan:
        """Phases 2 and 3 from rest at `start_W` (where phase 1 ended, its POI photographed): the
        `pois` in order (none: phase 3 only), then home as in `plan_cluster`. Never raises."""
        return self._guarded(
            keepouts,
            lambda t0: self._plan_onward(
                np.asarray(start_W, float), float(start_yaw_rad), list(pois), home_W, antenna_W, d_comm_m, t0
            ),
        )

    def _guarded(self, keepouts: Sequence[KeepOut], plan_from: Callable[[float], ScpPlan]) -> ScpPlan:
        t0, wall0 = self.clock(), time.perf_counter()
        self._keepouts = tuple(keepouts)  # for this call's phases (`_phase_keepouts`)
        try:
            plan = plan_from(t0)
        except Exception as exc:  # a bug or a numerical failure must not take the photographer down
            plan = ScpPlan(ScpStatus.SOLVER_ERROR, f"{type(exc).__name__}: {exc}")
        finally:
            self._keepouts = ()
        plan.compute_s = self.clock() - t0
        plan.wall_s = time.perf_counter() - wall0
        return plan

    def _check_point(self, p: np.ndarray, what: str, need_m: float) -> str:
        d = min_signed_distance(p, self.boxes)
        if d < need_m:
            return f"{what} at {np.round(p, 2).tolist()} is {d:.2f} m from a box, needs {need_m} m"
        return ""

    def _check_points(self, start: np.ndarray, pois: list[PoiRequest]) -> str:
        cfg = self.cfg
        wrong = not_requests(pois)
        if wrong:
            return wrong
        problems = [self._check_point(start, "the start", cfg.clearance_m)]
        problems += [
            self._check_point(np.asarray(p.view.p_W, float), f"the viewpoint of {p.poi_id}", cfg.margin_m) for p in pois
        ]
        return "; ".join(p for p in problems if p)

    def _plan_cluster(
        self,
        start: np.ndarray,
        yaw0: float,
        pois: list[PoiRequest],
        home_W: np.ndarray | None,
        antenna_W: np.ndarray | None,
        d_comm_m: float | None,
        t0: float,
    ) -> ScpPlan:
        cfg = self.cfg
        deadline = t0 + cfg.time_budget_s
        if not pois:
            return ScpPlan(ScpStatus.INVALID, "no POIs to visit")
        problems = self._check_points(start, pois)
        if problems:
            return ScpPlan(ScpStatus.INVALID, problems)
        # phase 1: hover at the start -> rest at the first viewpoint, photograph it
        first = pois[0]
        leg = self._guide(start, np.asarray(first.view.p_W, float))
        if leg is None:
            return ScpPlan(
                ScpStatus.INFEASIBLE, f"to_cluster: no path from the start to the viewpoint of {first.poi_id}"
            )
        solved = [self._visit("to_cluster", rest_state(start, yaw0), first, leg, deadline, self._phase_keepouts([]))]
        if not solved[-1].report.collision_free:
            return assemble(solved, cfg)
        return self._onward(solved, _rest_from(solved[-1]), pois[1:], home_W, antenna_W, d_comm_m, deadline)

    def _plan_onward(
        self,
        start: np.ndarray,
        yaw0: float,
        pois: list[PoiRequest],
        home_W: np.ndarray | None,
        antenna_W: np.ndarray | None,
        d_comm_m: float | None,
        t0: float,
    ) -> ScpPlan:
        problems = self._check_points(start, pois)
        if problems:
            return ScpPlan(ScpStatus.INVALID, problems)
        if not pois and home_W is None and (antenna_W is None or d_comm_m is None):
            return ScpPlan(ScpStatus.INVALID, "nothing to plan: no POIs and no way home")
        return self._onward([], rest_state(start, yaw0), pois, home_W, antenna_W, d_comm_m, t0 + self.cfg.time_budget_s)

    # ---- phases 2 and 3 ---------------------------------------------------------------------------
    def _onward(
        self,
        solved: list[PhaseOutcome],
        x_end: np.ndarray,
        rest: list[PoiRequest],
        home_W: np.ndarray | None,
        antenna_W: np.ndarray | None,
        d_comm_m: float | None,
        deadline: float,
    ) -> ScpPlan:
        """Phases 2 and 3 from rest at `x_end`, appended to `solved`."""
        if rest:
            failed, x_end = self._in_cluster(solved, x_end, rest, deadline)
            if failed is not None:
                return failed
        end = layout.return_end(x_end[IP], home_W, antenna_W, d_comm_m, self.cfg, self.boxes)
        if end is None:
            return assemble(solved, self.cfg)
        return self._return(solved, x_end, *end, deadline)

    def _in_cluster(
        self, solved: list[PhaseOutcome], x_end: np.ndarray, rest: list[PoiRequest], deadline: float
    ) -> tuple[ScpPlan | None, np.ndarray]:
        """Phase 2: the remaining POIs in order, a capture node at each, appended to `solved`.
        (the plan to give up with, or None to go on; the state phase 3 starts from)."""
        cfg = self.cfg
        legs, here = [], x_end[IP]
        for p in rest:
            leg = self._guide(here, np.asarray(p.view.p_W, float))
            if leg is None:
                msg = f"in_cluster: no path to the viewpoint of {p.poi_id}"
                return assemble(solved, cfg, ScpStatus.INFEASIBLE, msg), x_end
            legs.append(leg)
            here = np.asarray(p.view.p_W, float)
        if layout.visits_apart(legs, cfg):
            # one phase per POI, each ending at rest on its capture, where phase 2 slows to eps_vel anyway
            for p, leg in zip(rest, legs):
                solved.append(self._visit("in_cluster", x_end, p, leg, deadline, self._phase_keepouts(solved)))
                if not solved[-1].report.collision_free:
                    return assemble(solved, cfg), x_end
                x_end = _rest_from(solved[-1])
            return None, x_end
        x2, boxes = x_end, self.plan_boxes
        solved.append(
            self.phases.solve(
                layout.in_cluster_problem(x2, rest, layout.nodes_per_visit(legs, cfg), cfg, boxes),
                legs,
                [p.view.yaw_rad for p in rest],
                yaw_of_quat(x_end[IQ]),
                deadline,
                lambda n_total: layout.in_cluster_on(x2, rest, n_total, cfg, boxes),
                self._phase_keepouts(solved),
            )
        )
        if not solved[-1].report.collision_free:
            return assemble(solved, cfg), x_end
        return None, _rest_from(solved[-1])

    def _return(
        self, solved: list[PhaseOutcome], x_end: np.ndarray, end: Region, target: np.ndarray, deadline: float
    ) -> ScpPlan:
        """Phase 3: back to rest in `end` along a path to `target`, appended to `solved`."""
        leg = self._guide(x_end[IP], target)
        if leg is None:
            return assemble(solved, self.cfg, ScpStatus.INFEASIBLE, "return: no path back to the GCS")
        yaw_here = yaw_of_quat(x_end[IQ])
        boxes = self.plan_boxes
        solved.append(
            self.phases.solve(
                layout.return_problem(x_end, end, layout.transfer_nodes(leg, self.cfg), boxes),
                [leg],
                [yaw_here],
                yaw_here,
                deadline,
                lambda n: layout.return_problem(x_end, end, n, boxes),
                self._phase_keepouts(solved),
            )
        )
        return assemble(solved, self.cfg)

    def _visit(
        self,
        name: str,
        x0: np.ndarray,
        poi: PoiRequest,
        leg: np.ndarray,
        deadline: float,
        keepouts: tuple[KeepOut, ...],
    ) -> PhaseOutcome:
        """One phase from rest at x0 along the guiding `leg` to rest at the viewpoint of `poi`, its
        capture on the last node (phase 1, or one POI of phase 2): more nodes for a long leg.
        `keepouts` on this phase's clock."""
        cfg, boxes = self.cfg, self.plan_boxes

        def visit(n: int) -> PhaseProblem:
            return layout.visit_problem(name, x0, poi, n, cfg, boxes)

        n = layout.transfer_nodes(leg, cfg)
        return self.phases.solve(visit(n), [leg], [poi.view.yaw_rad], yaw_of_quat(x0[IQ]), deadline, visit, keepouts)

    def _phase_keepouts(self, solved: list[PhaseOutcome]) -> tuple[KeepOut, ...]:
        """This call's keep-outs on the clock of the phase after `solved` (phases run back to back)."""
        if not self._keepouts:
            return ()
        elapsed = sum(s.sol.t_f_s for s in solved)
        return tuple(k.shifted(elapsed) for k in self._keepouts)

    def _guide(self, a: np.ndarray, b: np.ndarray) -> np.ndarray | None:
        """The A* path from a to b the guess follows (None: there is none)."""
        path = self.paths.plan(a, b)
        return None if path is None else np.asarray(path, float)


def _rest_from(s: PhaseOutcome) -> np.ndarray:
    """The state the phase after `s` starts from."""
    return layout.rest_after(s.sol.X[-1])


def plan_cluster(
    start_W: np.ndarray,
    start_yaw_rad: float,
    pois: Sequence[PoiRequest],
    home_W: np.ndarray | None,
    antenna_W: np.ndarray | None,
    d_comm_m: float | None,
    boxes: Sequence[OrientedBox],
    cfg: ScpConfig = ScpConfig(),
) -> ScpPlan:
    """One-shot convenience: builds a planner (A* grid, QP cache) for these boxes and plans.
    Keep an `ScpPlanner` instead when planning repeatedly: it reuses the compiled subproblems."""
    if not_requests(pois):
        return ScpPlan(ScpStatus.INVALID, not_requests(pois))
    pts = [start_W] + ([] if home_W is None else [home_W]) + [p.view.p_W for p in pois]
    lo, hi = _bounds_of(boxes, pts)
    planner = ScpPlanner(boxes, cfg, lo_W=lo, hi_W=hi)
    return planner.plan_cluster(start_W, start_yaw_rad, pois, home_W, antenna_W, d_comm_m)
