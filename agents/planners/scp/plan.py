"""The photographer's SCP planner for one assignment: three phases, verified and concatenated.

    planner = ScpPlanner(boxes, ScpConfig())            # once per site: A* grid, fcl tree, QP cache
    plan = planner.plan_cluster(start_W, start_yaw, pois, home_W, antenna_W, d_comm_m)
    if plan.ok: stream plan.t_s, plan.p_W, plan.v_W, plan.a_W, plan.yaw_rad, plan.yaw_rate_rad_s
    else: fall back to A* (plan.status, plan.reason say why)

Phase 1 flies from hover at the start to rest at the first viewpoint and photographs its POI there;
phase 2 visits the other POIs in the given order, photographing each at a capture node (within
eps_pos of the viewpoint, slower than eps_vel, the POI inside the camera's field of view) and
ends at rest at the last one; phase 3 returns to rest within d_COMM of the GCS antenna. Each phase
is solved by SCP from an initial guess along an A* path, then re-integrated and checked with fcl in
continuous time; a phase that cuts a box is re-solved with more nodes, and one that still does is
reported as COLLISION, never returned as OK. Nothing here raises on a hard problem.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from typing import NamedTuple

import numpy as np

from agents.planners.astar import PathPlanner
from agents.planners.scp.config import ScpConfig
from agents.planners.scp.guess import build_guess
from agents.planners.scp.loop import PhaseSolution, ScpStatus, SubproblemCache, fov_violation, solve_phase
from agents.planners.scp.model import IP, IQ, IQ_TILT, IT, IV, IW, yaw_rate
from agents.planners.scp.problem import Capture, PhaseProblem, ball_region, cube_region, prune_boxes, rest_state
from agents.planners.scp.verify import CollisionChecker, Dense, hermite_positions, min_clearance_m, reintegrate
from agents.planners.viewpoints import Viewpoint
from protocol.geometry import OrientedBox, min_signed_distance, yaw_of_quat


class PoiRequest(NamedTuple):
    """One POI of the cluster, in visiting order: the one type the planners take a POI as (a
    named tuple, so `poi_id, poi_W, view = req` reads it too)."""

    poi_id: str
    poi_W: np.ndarray  # [m] [frame ENU]
    view: Viewpoint  # where to photograph it from (agents.planners.viewpoints.viewpoint_for)


@dataclass(frozen=True)
class CaptureInstant:
    t_s: float  # [s] since the start of the plan
    poi_id: str
    p_W: np.ndarray  # [m] planned position at the capture
    yaw_rad: float  # [rad]


@dataclass
class PhaseReport:
    name: str  # "to_cluster", "in_cluster", "return"
    status: ScpStatus
    reason: str
    n_nodes: int
    iterations: int
    duration_s: float  # [s] flight time of the phase
    compute_s: float  # [s] SCP + verification wall time, refinements included
    build_s: float  # [s] part of compute_s spent compiling new subproblems
    refinements: int  # [-] re-solves with more nodes after a collision
    retries: int  # [-] cautious re-solves after an infeasible / unconverged attempt
    max_defect_m: float  # [m] position defect of the re-integrated nonlinear model
    max_defect_v_m_s: float  # [m/s] velocity defect
    collision_free: bool
    min_clearance_m: float  # [m] smallest distance of the dense trajectory to any box
    n_checked: int  # [-] dense samples tested with fcl


@dataclass
class ScpPlan:
    """The outcome of one assignment; only `ok` plans are meant to be flown."""

    status: ScpStatus
    reason: str
    t_s: np.ndarray = field(default_factory=lambda: np.zeros(0))  # (M,) [s] sample times from 0
    p_W: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))  # (M, 3) [m]
    v_W: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))  # (M, 3) [m/s]
    a_W: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))  # (M, 3) [m/s^2]
    yaw_rad: np.ndarray = field(default_factory=lambda: np.zeros(0))  # (M,) [rad] in (-pi, pi]
    yaw_rate_rad_s: np.ndarray = field(default_factory=lambda: np.zeros(0))  # (M,) [rad/s]
    captures: list[CaptureInstant] = field(default_factory=list)
    phases: list[PhaseReport] = field(default_factory=list)
    compute_s: float = 0.0  # [s] wall time of the whole assignment
    capture_violation_m: float = 0.0  # [m] max(|p - viewpoint| - eps_pos, 0) over capture nodes
    capture_violation_m_s: float = 0.0  # [m/s] max(|v| - eps_vel, 0)
    capture_violation_fov_rad: float = 0.0  # [rad] how far a POI lies outside the real FOV
    min_clearance_m: float = math.inf  # [m]

    @property
    def ok(self) -> bool:
        return self.status == ScpStatus.CONVERGED and self.collision_free

    @property
    def collision_free(self) -> bool:
        return bool(self.phases) and all(p.collision_free for p in self.phases)

    @property
    def flight_time_s(self) -> float:
        return float(sum(p.duration_s for p in self.phases))

    @property
    def phase_durations_s(self) -> tuple[float, ...]:
        return tuple(p.duration_s for p in self.phases)

    @property
    def iterations(self) -> int:
        return int(sum(p.iterations for p in self.phases))

    @property
    def max_defect_m(self) -> float:
        return max((p.max_defect_m for p in self.phases), default=0.0)

    @property
    def max_defect_v_m_s(self) -> float:
        return max((p.max_defect_v_m_s for p in self.phases), default=0.0)


@dataclass
class PhaseOutcome:
    """One solved (or failed) phase: the problem, the SCP solution, its re-integration, the report."""

    prob: PhaseProblem
    sol: PhaseSolution
    dense: Dense | None
    report: PhaseReport


def _bounds_of(boxes: Sequence[OrientedBox], points: Sequence[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    pts = [b.corners_W() for b in boxes] + [np.asarray(p, float).reshape(1, 3) for p in points]
    allp = np.concatenate(pts, 0)
    lo = allp.min(0) - 30.0
    hi = allp.max(0) + 30.0
    lo[2] = 0.0
    hi[2] = max(hi[2], 15.0)
    return lo, hi


def _resample(X: np.ndarray, U: np.ndarray, n_new: int) -> tuple[np.ndarray, np.ndarray]:
    """A solution on n_new evenly spaced nodes of the same tau grid (linear interpolation)."""
    tau_old = np.linspace(0.0, 1.0, len(X))
    tau_new = np.linspace(0.0, 1.0, n_new)
    Xn = np.stack([np.interp(tau_new, tau_old, X[:, i]) for i in range(X.shape[1])], 1)
    Un = np.stack([np.interp(tau_new, tau_old, U[:, i]) for i in range(U.shape[1])], 1)
    Xn[:, IQ] /= np.linalg.norm(Xn[:, IQ], axis=1, keepdims=True)
    return Xn, Un


class ScpPlanner:
    """SCP trajectories among one set of known boxes; keeps the compiled QPs between calls."""

    def __init__(
        self,
        boxes: Sequence[OrientedBox],
        cfg: ScpConfig = ScpConfig(),
        paths: PathPlanner | None = None,
        lo_W: np.ndarray | None = None,
        hi_W: np.ndarray | None = None,
        clock: Callable[[], float] = time.perf_counter,
    ) -> None:
        self.cfg = cfg
        self.boxes = list(boxes)
        self.plan_boxes = tuple(prune_boxes(self.boxes))
        self.cache = SubproblemCache(cfg)
        self.checker = CollisionChecker(self.boxes, cfg.clearance_m)
        self.clock = clock
        if paths is None:
            lo, hi = _bounds_of(self.boxes, [])
            paths = PathPlanner(
                self.boxes,
                lo if lo_W is None else lo_W,
                hi if hi_W is None else hi_W,
                margin_m=cfg.margin_m + 0.5,
                resolution_m=2.0,
            )
        self.paths = paths

    def warm_up(self, max_pois: int = 3) -> float:
        """Compile the subproblems of clusters of up to `max_pois` POIs ahead of time (cvxpy's
        one-off canonicalisation, about a second each); returns the seconds it took."""
        from agents.planners.scp.loop import dims_for

        cfg = self.cfg
        t0 = self.clock()
        x0 = rest_state(np.zeros(3), 0.0)
        region = cube_region(np.zeros(3), cfg.eps_pos_m)
        cap = Capture(0, "", np.zeros(3), np.zeros(3), 0.0)
        shapes = []
        for n in sorted({cfg.nodes_transfer, cfg.nodes_transfer_long, cfg.nodes_transfer_very_long}):
            shapes += [
                PhaseProblem("to_cluster", n, x0, region, (replace(cap, node=n - 1),), self.plan_boxes),
                PhaseProblem("return", n, x0, region, (), self.plan_boxes),
            ]
        for k in range(1, max_pois):
            for per in sorted({cfg.nodes_per_visit, cfg.nodes_per_long_visit}):
                caps = tuple(replace(cap, node=(i + 1) * per) for i in range(k))
                shapes.append(PhaseProblem("in_cluster", 1 + k * per, x0, region, caps, self.plan_boxes))
        for prob in shapes:
            self.cache.get(dims_for(prob, cfg))
        return self.clock() - t0

    # ---- one phase ----------------------------------------------------------------------------
    def _transfer_nodes(self, leg: np.ndarray) -> int:
        """Nodes for a transfer phase: more for a long or winding guiding path."""
        cfg = self.cfg
        d = np.diff(leg, axis=0)
        length = float(np.sum(np.linalg.norm(d, axis=1)))
        u = d / np.maximum(np.linalg.norm(d, axis=1, keepdims=True), 1e-9)
        turn = float(np.sum(np.arccos(np.clip(np.einsum("ij,ij->i", u[:-1], u[1:]), -1.0, 1.0)))) if len(u) > 1 else 0.0
        if length > cfg.very_long_transfer_m:
            return cfg.nodes_transfer_very_long
        long = length > cfg.long_transfer_m or turn > cfg.long_transfer_turn_rad
        return cfg.nodes_transfer_long if long else cfg.nodes_transfer

    def _guide(self, a: np.ndarray, b: np.ndarray) -> np.ndarray | None:
        path = self.paths.plan(a, b)
        return None if path is None else np.asarray(path, float)

    def solve_phase(
        self,
        prob: PhaseProblem,
        legs: list[np.ndarray],
        yaws: list[float],
        yaw0: float,
        deadline_s: float,
        nodes_of: Callable[[int], PhaseProblem] | None = None,
    ) -> PhaseOutcome:
        """SCP from a guess along `legs`, then the continuous-time check; refine on a collision."""
        cfg = self.cfg
        t0 = self.clock()
        X0, U0 = build_guess(legs, yaws, yaw0, prob.n_nodes, cfg)
        build = 0.0
        iters = 0
        refinements = 0
        retries = 0
        while True:
            sol = solve_phase(prob, X0, U0, cfg, self.cache, deadline_s, self.clock)
            build += sol.build_s
            iters += sol.iterations
            if sol.status in (ScpStatus.INFEASIBLE, ScpStatus.MAX_ITER) and self.clock() < deadline_s:
                # once more, cautiously: a stiffer trust region from the same guess (the same QP)
                careful = replace(cfg, w_time=cfg.w_time / 4.0, tr_growth=max(cfg.tr_growth, 1.4))
                retry = solve_phase(prob, X0, U0, careful, self.cache, deadline_s, self.clock)
                retries += 1
                iters += retry.iterations
                if retry.status == ScpStatus.CONVERGED:
                    sol = retry
                else:
                    sol.reason += f"; a cautious retry ended {retry.status.value} too"
            dense = None
            hit = -1
            clear = math.nan
            n_checked = 0
            dmax = vmax = math.nan
            if sol.status == ScpStatus.CONVERGED:
                dense = reintegrate(sol.X, sol.U, cfg.vehicle)
                pts = hermite_positions(dense, cfg.verify_step_m)
                hit = self.checker.first_hit(pts)
                n_checked = len(pts)
                clear = min_clearance_m(pts, self.boxes)
                dmax = float(np.max(np.abs(dense.defect[:, IP])))
                vmax = float(np.max(np.abs(dense.defect[:, IV])))
            status, reason = sol.status, sol.reason
            if status == ScpStatus.CONVERGED and hit >= 0:
                if refinements < cfg.max_refinements and nodes_of is not None and self.clock() < deadline_s:
                    refinements += 1
                    n_new = int(round(1.5 * (prob.n_nodes - 1))) + 1
                    prob = nodes_of(n_new)
                    X0, U0 = _resample(sol.X, sol.U, prob.n_nodes)
                    continue
                status = ScpStatus.COLLISION
                reason = (
                    f"{prob.name}: the continuous trajectory comes within {cfg.clearance_m} m of a box "
                    f"near {np.round(pts[hit], 1).tolist()} after {refinements} refinements"
                )
            elif status != ScpStatus.CONVERGED:
                reason = f"{prob.name}: {reason}"
            report = PhaseReport(
                prob.name,
                status,
                reason,
                prob.n_nodes,
                iters,
                sol.t_f_s,
                self.clock() - t0,
                build,
                refinements,
                retries,
                dmax,
                vmax,
                status == ScpStatus.CONVERGED and hit < 0,
                clear,
                n_checked,
            )
            return PhaseOutcome(prob, sol, dense, report)

    # ---- the assignment -------------------------------------------------------------------------
    def plan_cluster(
        self,
        start_W: np.ndarray,
        start_yaw_rad: float,
        pois: Sequence[PoiRequest],
        home_W: np.ndarray | None,
        antenna_W: np.ndarray | None = None,
        d_comm_m: float | None = None,
    ) -> ScpPlan:
        """Plan the three phases of one assignment. Never raises: failures come back as a status.

        Phase 3 ends at rest inside the d_COMM ball around `antenna_W` when both are given, else at
        `home_W`; with neither (home_W None) the plan stops after phase 2. With one POI and no
        home, only phase 1 is planned: a photographer can fly it while `plan_onward` plans the rest."""
        return self._guarded(
            lambda t0: self._plan_cluster(
                np.asarray(start_W, float), float(start_yaw_rad), list(pois), home_W, antenna_W, d_comm_m, t0
            )
        )

    def plan_onward(
        self,
        start_W: np.ndarray,
        start_yaw_rad: float,
        pois: Sequence[PoiRequest],
        home_W: np.ndarray | None,
        antenna_W: np.ndarray | None = None,
        d_comm_m: float | None = None,
    ) -> ScpPlan:
        """Phases 2 and 3 from rest at `start_W` (where phase 1 ended, its POI photographed): the
        `pois` in order (none: phase 3 only), then home as in `plan_cluster`. Never raises."""
        return self._guarded(
            lambda t0: self._plan_onward(
                np.asarray(start_W, float), float(start_yaw_rad), list(pois), home_W, antenna_W, d_comm_m, t0
            )
        )

    def _guarded(self, plan_from: Callable[[float], ScpPlan]) -> ScpPlan:
        t0 = self.clock()
        try:
            plan = plan_from(t0)
        except Exception as exc:  # a bug or a numerical failure must not take the photographer down
            plan = ScpPlan(ScpStatus.SOLVER_ERROR, f"{type(exc).__name__}: {exc}")
        plan.compute_s = self.clock() - t0
        return plan

    def _check_point(self, p: np.ndarray, what: str, need_m: float) -> str:
        d = min_signed_distance(p, self.boxes)
        if d < need_m:
            return f"{what} at {np.round(p, 2).tolist()} is {d:.2f} m from a box, needs {need_m} m"
        return ""

    def _check_points(self, start: np.ndarray, pois: list[PoiRequest]) -> str:
        cfg = self.cfg
        wrong = _not_requests(pois)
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
        solved = [self._visit("to_cluster", rest_state(start, yaw0), first, leg, deadline)]
        if not solved[-1].report.collision_free:
            return self._assemble(solved)
        return self._onward(solved, self._rest_from(solved[-1]), pois[1:], home_W, antenna_W, d_comm_m, deadline)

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
        cfg = self.cfg
        home = None if home_W is None else np.asarray(home_W, float)
        # phase 2: the remaining POIs in order, a capture node at each
        if rest:
            legs, here = [], x_end[IP]
            for p in rest:
                leg = self._guide(here, np.asarray(p.view.p_W, float))
                if leg is None:
                    return self._assemble(
                        solved, ScpStatus.INFEASIBLE, f"in_cluster: no path to the viewpoint of {p.poi_id}"
                    )
                legs.append(leg)
                here = np.asarray(p.view.p_W, float)
            x2 = x_end

            def phase2(n_per: int) -> PhaseProblem:
                n = 1 + len(rest) * n_per
                caps = tuple(
                    Capture(
                        (i + 1) * n_per,
                        p.poi_id,
                        np.asarray(p.poi_W, float),
                        np.asarray(p.view.p_W, float),
                        p.view.yaw_rad,
                    )
                    for i, p in enumerate(rest)
                )
                last = np.asarray(rest[-1].view.p_W, float)
                return PhaseProblem(
                    "in_cluster", n, x2, cube_region(last, cfg.eps_pos_m), caps, self.plan_boxes, rest[-1].view.yaw_rad
                )

            def phase2_nodes(n_total: int) -> PhaseProblem:
                return phase2(max(cfg.nodes_per_visit + 1, (n_total - 1) // len(rest)))

            if any(self._transfer_nodes(leg) > cfg.nodes_transfer for leg in legs):
                # A leg as long or winding as a long transfer needs its node count (with the 11 of
                # a long visit, such a leg over the MBS towers diverged): one phase per POI then,
                # each ending at rest on its capture, where phase 2 slows to eps_vel anyway.
                for p, leg in zip(rest, legs):
                    solved.append(self._visit("in_cluster", x_end, p, leg, deadline))
                    if not solved[-1].report.collision_free:
                        return self._assemble(solved)
                    x_end = self._rest_from(solved[-1])
            else:
                longest = max(float(np.sum(np.linalg.norm(np.diff(leg, axis=0), axis=1))) for leg in legs)
                n_per = cfg.nodes_per_long_visit if longest > cfg.long_visit_m else cfg.nodes_per_visit
                solved.append(
                    self.solve_phase(
                        phase2(n_per),
                        legs,
                        [p.view.yaw_rad for p in rest],
                        yaw_of_quat(x_end[IQ]),
                        deadline,
                        phase2_nodes,
                    )
                )
                if not solved[-1].report.collision_free:
                    return self._assemble(solved)
                x_end = self._rest_from(solved[-1])
        # phase 3: back to rest within d_COMM of the antenna (or at home)
        if home is None and (antenna_W is None or d_comm_m is None):
            return self._assemble(solved)
        if antenna_W is not None and d_comm_m is not None:
            region = ball_region(np.asarray(antenna_W, float), d_comm_m, x_end[IP], cfg.z_min_m)
            target = region.target_W
            if home is not None and min_signed_distance(target, self.boxes) < cfg.margin_m + 0.5:
                target = home
        else:
            assert home is not None
            region = cube_region(home, cfg.eps_pos_m)
            target = home
        x3 = x_end

        def phase3(n: int) -> PhaseProblem:
            return PhaseProblem("return", n, x3, region, (), self.plan_boxes, None)

        leg = self._guide(x_end[IP], target)
        if leg is None:
            return self._assemble(solved, ScpStatus.INFEASIBLE, "return: no path back to the GCS")
        yaw_here = yaw_of_quat(x_end[IQ])
        solved.append(
            self.solve_phase(phase3(self._transfer_nodes(leg)), [leg], [yaw_here], yaw_here, deadline, phase3)
        )
        return self._assemble(solved)

    def _visit(self, name: str, x0: np.ndarray, poi: PoiRequest, leg: np.ndarray, deadline: float) -> PhaseOutcome:
        """One phase from rest at x0 along the guiding `leg` to rest at the viewpoint of `poi`, its
        capture on the last node (phase 1, or one POI of phase 2): more nodes for a long leg."""
        view = np.asarray(poi.view.p_W, float)

        def visit(n: int) -> PhaseProblem:
            cap = Capture(n - 1, poi.poi_id, np.asarray(poi.poi_W, float), view, poi.view.yaw_rad)
            return PhaseProblem(
                name, n, x0, cube_region(view, self.cfg.eps_pos_m), (cap,), self.plan_boxes, poi.view.yaw_rad
            )

        return self.solve_phase(
            visit(self._transfer_nodes(leg)), [leg], [poi.view.yaw_rad], yaw_of_quat(x0[IQ]), deadline, visit
        )

    @staticmethod
    def _rest_from(s: PhaseOutcome) -> np.ndarray:
        """The state the next phase starts from: where this one ended, at rest, clock reset."""
        x = s.sol.X[-1].copy()
        x[IV] = 0.0
        x[IW] = 0.0
        x[IQ_TILT] = 0.0
        x[IQ] /= np.linalg.norm(x[IQ])
        x[IT] = 0.0
        return x

    # ---- concatenation ----------------------------------------------------------------------------
    def _assemble(self, solved: list[PhaseOutcome], status: ScpStatus | None = None, reason: str = "") -> ScpPlan:
        cfg = self.cfg
        reports = [s.report for s in solved]
        bad = next((r for r in reports if r.status != ScpStatus.CONVERGED), None)
        if status is None:
            status, reason = (bad.status, bad.reason) if bad else (ScpStatus.CONVERGED, "")
        plan = ScpPlan(status, reason, phases=reports)
        if bad is not None or status != ScpStatus.CONVERGED:
            return plan
        # captures and their violations, from the nodes
        offset = 0.0
        viol_p = viol_v = viol_f = 0.0
        for s in solved:
            X = s.sol.X
            for c in s.prob.captures:
                x = X[c.node]
                plan.captures.append(CaptureInstant(offset + float(x[IT]), c.poi_id, x[IP].copy(), yaw_of_quat(x[IQ])))
                viol_p = max(viol_p, float(np.linalg.norm(x[IP] - c.view_W)) - cfg.eps_pos_m)
                viol_v = max(viol_v, float(np.linalg.norm(x[IV])) - cfg.eps_vel_m_s)
            viol_f = max(viol_f, fov_violation(s.prob, X, cfg))
            offset += float(X[-1, IT])
        plan.capture_violation_m = max(viol_p, 0.0)
        plan.capture_violation_m_s = max(viol_v, 0.0)
        plan.capture_violation_fov_rad = viol_f
        plan.min_clearance_m = min(r.min_clearance_m for r in reports)
        self._sample(plan, [s.dense for s in solved if s.dense is not None])
        return plan

    def _sample(self, plan: ScpPlan, denses: list[Dense]) -> None:
        """Samples at sample_rate_hz of the concatenated phases (Hermite in p and v)."""
        ts, xs, xd = [], [], []
        offset = 0.0
        for i, d in enumerate(denses):
            keep = slice(0, None) if i == 0 else slice(1, None)
            ts.append(d.t_s[keep] + offset)
            xs.append(d.x[keep])
            xd.append(d.xdot_t[keep])
            offset += float(d.t_s[-1])
        t = np.concatenate(ts)
        x = np.concatenate(xs)
        xdot = np.concatenate(xd)
        n = int(math.floor(offset * self.cfg.sample_rate_hz + 1e-9)) + 1
        ts_out = np.arange(n) / self.cfg.sample_rate_hz
        if ts_out[-1] < offset - 1e-9:
            ts_out = np.append(ts_out, offset)
        k = np.clip(np.searchsorted(t, ts_out, side="right") - 1, 0, len(t) - 2)
        h = t[k + 1] - t[k]
        s = np.where(h > 0, (ts_out - t[k]) / np.where(h > 0, h, 1.0), 0.0)[:, None]
        p0, p1, v0, v1 = x[k, IP], x[k + 1, IP], x[k, IV], x[k + 1, IV]
        hh = h[:, None]
        plan.p_W = (
            (2 * s**3 - 3 * s**2 + 1) * p0
            + (s**3 - 2 * s**2 + s) * hh * v0
            + (-2 * s**3 + 3 * s**2) * p1
            + (s**3 - s**2) * hh * v1
        )
        plan.v_W = (1 - s) * v0 + s * v1
        plan.a_W = (1 - s) * xdot[k, IV] + s * xdot[k + 1, IV]
        q = (1 - s) * x[k, IQ] + s * x[k + 1, IQ]
        q /= np.linalg.norm(q, axis=1, keepdims=True)
        w = (1 - s) * x[k, IW] + s * x[k + 1, IW]
        plan.t_s = ts_out
        plan.yaw_rad = yaw_of_quat(q)
        plan.yaw_rate_rad_s = yaw_rate(q, w)


def _not_requests(pois: Sequence[PoiRequest]) -> str:
    """Why `pois` is not a sequence of PoiRequest ("" when it is)."""
    wrong = [type(p).__name__ for p in pois if not isinstance(p, PoiRequest)]
    return f"pois: PoiRequest expected, got {', '.join(wrong)}" if wrong else ""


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
    if _not_requests(pois):
        return ScpPlan(ScpStatus.INVALID, _not_requests(pois))
    pts = [start_W] + ([] if home_W is None else [home_W]) + [p.view.p_W for p in pois]
    lo, hi = _bounds_of(boxes, pts)
    planner = ScpPlanner(boxes, cfg, lo_W=lo, hi_W=hi)
    return planner.plan_cluster(start_W, start_yaw_rad, pois, home_W, antenna_W, d_comm_m)
