"""One phase, end to end: the guess, SCP, a cautious retry, the continuous-time check, refinement.

SCP (`loop.solve_phase`) runs from a guess along the A* legs; an INFEASIBLE or MAX_ITER outcome is
re-solved once from the same guess with a stiffer trust region. A converged phase is re-integrated
(`verify`) and its dense trajectory tested with fcl; one that cuts a box is re-solved with 1.5x the
nodes from its own resampled solution (up to `max_refinements`), and one that still does is
COLLISION, never CONVERGED. Nothing here raises on a hard problem.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np

from agents.planners.scp.api import PhaseReport
from agents.planners.scp.config import ScpConfig
from agents.planners.scp.guess import build_guess
from agents.planners.scp.loop import PhaseSolution, ScpStatus, SubproblemCache, keepout_shortfall_m, solve_phase
from agents.planners.scp.model import IP, IQ, IV
from agents.planners.scp.problem import KeepOut, PhaseProblem
from agents.planners.scp.verify import CollisionChecker, Dense, hermite_positions, min_clearance_m, reintegrate
from protocol.geometry import OrientedBox


@dataclass
class PhaseOutcome:
    """One solved (or failed) phase: the problem, the SCP solution, its re-integration, the report."""

    prob: PhaseProblem
    sol: PhaseSolution
    dense: Dense | None
    report: PhaseReport


@dataclass(frozen=True)
class _Check:
    """The continuous-time check of a converged solution (empty for any other)."""

    dense: Dense | None = None
    pts: np.ndarray | None = None  # (M, 3) [m] the dense positions tested
    hit: int = -1  # [-] index into pts of the first sample touching a box, -1 for none
    clearance_m: float = math.nan
    max_defect_m: float = math.nan
    max_defect_v_m_s: float = math.nan
    keepout_shortfall_m: float = 0.0  # [m] deepest entry into another drone's keep-out

    @property
    def n_checked(self) -> int:
        return 0 if self.pts is None else len(self.pts)


def _resample(X: np.ndarray, U: np.ndarray, n_new: int) -> tuple[np.ndarray, np.ndarray]:
    """A solution on n_new evenly spaced nodes of the same tau grid (linear interpolation)."""
    tau_old = np.linspace(0.0, 1.0, len(X))
    tau_new = np.linspace(0.0, 1.0, n_new)
    Xn = np.stack([np.interp(tau_new, tau_old, X[:, i]) for i in range(X.shape[1])], 1)
    Un = np.stack([np.interp(tau_new, tau_old, U[:, i]) for i in range(U.shape[1])], 1)
    Xn[:, IQ] /= np.linalg.norm(Xn[:, IQ], axis=1, keepdims=True)
    return Xn, Un


@dataclass(frozen=True)
class PhaseSolver:
    """Solves and verifies phases among one set of boxes, with the planner's compiled QPs."""

    cfg: ScpConfig
    cache: SubproblemCache
    checker: CollisionChecker
    boxes: list[OrientedBox]  # all of them (the QP sees a pruned set, the check every box)
    clock: Callable[[], float]

    def solve(
        self,
        prob: PhaseProblem,
        legs: list[np.ndarray],
        yaws: list[float],
        yaw0: float,
        deadline_s: float,
        nodes_of: Callable[[int], PhaseProblem] | None = None,
        keepouts: tuple[KeepOut, ...] = (),
    ) -> PhaseOutcome:
        """SCP from a guess along `legs`, then the continuous-time check; refine on a collision
        (`nodes_of(n)` poses the same phase on n nodes; None: no refinement). `keepouts`: other
        drones' flights on this phase's clock, kept apart from at every instant."""
        cfg = self.cfg
        t0 = self.clock()
        pose = (lambda p: replace(p, keepouts=keepouts)) if keepouts else (lambda p: p)
        prob = pose(prob)
        X0, U0 = build_guess(legs, yaws, yaw0, prob.n_nodes, cfg)
        build = 0.0
        iters = 0
        refinements = 0
        retries = 0
        while True:
            sol, build_s, n_iter, n_retry = self._solve_with_retry(prob, X0, U0, deadline_s)
            build += build_s
            iters += n_iter
            retries += n_retry
            check = self._check(sol, prob)
            status, reason = sol.status, sol.reason
            too_near = check.keepout_shortfall_m > cfg.keepout_tolerance_m
            if status == ScpStatus.CONVERGED and (check.hit >= 0 or too_near):
                if refinements < cfg.max_refinements and nodes_of is not None and self.clock() < deadline_s:
                    refinements += 1
                    n_new = int(round(1.5 * (prob.n_nodes - 1))) + 1
                    prob = pose(nodes_of(n_new))
                    X0, U0 = _resample(sol.X, sol.U, prob.n_nodes)
                    continue
                assert check.pts is not None  # a hit means the samples were tested
                status = ScpStatus.COLLISION
                if check.hit >= 0:
                    reason = (
                        f"{prob.name}: the continuous trajectory comes within {cfg.clearance_m} m of a box "
                        f"near {np.round(check.pts[check.hit], 1).tolist()} after {refinements} refinements"
                    )
                else:
                    reason = (
                        f"{prob.name}: the continuous trajectory comes {check.keepout_shortfall_m:.2f} m inside "
                        f"another drone's keep-out after {refinements} refinements"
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
                check.max_defect_m,
                check.max_defect_v_m_s,
                status == ScpStatus.CONVERGED and check.hit < 0 and not too_near,
                check.clearance_m,
                check.n_checked,
                check.keepout_shortfall_m,
            )
            return PhaseOutcome(prob, sol, check.dense, report)

    def _solve_with_retry(
        self, prob: PhaseProblem, X0: np.ndarray, U0: np.ndarray, deadline_s: float
    ) -> tuple[PhaseSolution, float, int, int]:
        """SCP, and once more, cautiously, after an INFEASIBLE or MAX_ITER outcome: a stiffer trust
        region from the same guess (the same QP). (solution, build seconds of the first attempt,
        iterations of both, retries)."""
        cfg = self.cfg
        sol = solve_phase(prob, X0, U0, cfg, self.cache, deadline_s, self.clock)
        if sol.status not in (ScpStatus.INFEASIBLE, ScpStatus.MAX_ITER) or self.clock() >= deadline_s:
            return sol, sol.build_s, sol.iterations, 0
        careful = replace(cfg, w_time=cfg.w_time / 4.0, tr_growth=max(cfg.tr_growth, 1.4))
        retry = solve_phase(prob, X0, U0, careful, self.cache, deadline_s, self.clock)
        iters = sol.iterations + retry.iterations
        if retry.status == ScpStatus.CONVERGED:
            return retry, sol.build_s, iters, 1
        sol.reason += f"; a cautious retry ended {retry.status.value} too"
        return sol, sol.build_s, iters, 1

    def _check(self, sol: PhaseSolution, prob: PhaseProblem) -> _Check:
        """Re-integrate a converged solution and test its dense samples against the boxes and
        the other drones' flights."""
        if sol.status != ScpStatus.CONVERGED:
            return _Check()
        dense = reintegrate(sol.X, sol.U, self.cfg.vehicle)
        pts = hermite_positions(dense, self.cfg.verify_step_m)
        return _Check(
            dense,
            pts,
            self.checker.first_hit(pts),
            min_clearance_m(pts, self.boxes),
            float(np.max(np.abs(dense.defect[:, IP]))),
            float(np.max(np.abs(dense.defect[:, IV]))),
            keepout_shortfall_m(prob, dense.t_s, dense.x[:, IP]) if prob.keepouts else 0.0,
        )
