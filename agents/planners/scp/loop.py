"""The SCP iterations of one phase: linearise, update the subproblem, solve the QP, test convergence.

A penalised trust-region method: every iteration re-linearises the nonlinear dynamics (FOH,
multiple shooting), the obstacle halfspaces and the FOV rows about the last solution and solves
one QP. The trust-region weight grows geometrically (folded into the time weight), so the steps
shrink and the iterates settle. Converged means: the last step is small, the multiple-shooting
defect of the nonlinear model is small, every slack has vanished and the true (nonlinear) FOV
holds at the capture nodes. Never raises on a hard problem: the outcome is a status and a reason.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from enum import Enum

import numpy as np

from agents.planners.scp.compiled_store import CompiledStore
from agents.planners.scp.config import ScpConfig
from agents.planners.scp.discretize import Linearization, linearize
from agents.planners.scp.model import IFZ, IM, IP, IQ, IS, IT, IV, IW, NU, NX, continuous_quaternions
from agents.planners.scp.problem import BoxSet, PhaseProblem, fov_rows, fov_violation_rad
from agents.planners.scp.subproblem import Dims, PenaltyWeights, QpStatus, Rows, ScpSubproblem, scaled_defect


class ScpStatus(Enum):
    CONVERGED = "converged"
    MAX_ITER = "max_iter"  # iterations ran out before the convergence test held
    INFEASIBLE = "infeasible"  # the constraints cannot be met (virtual control / slack stay)
    TIMEOUT = "timeout"  # the compute budget ran out
    COLLISION = "collision"  # the continuous trajectory still touches a box after refinement
    SOLVER_ERROR = "solver_error"  # PIQP failed on a subproblem
    INVALID = "invalid"  # the request itself is unusable (no viewpoint, start in a box, ...)


@dataclass
class IterLog:
    it: int
    t_f_s: float
    step: float
    defect_m: float
    vc_l1: float
    slack_l1: float
    qp_s: float
    lin_s: float


@dataclass
class PhaseSolution:
    status: ScpStatus
    reason: str
    X: np.ndarray  # (N, 14) physical, the last iterate
    U: np.ndarray  # (N, 7)
    iterations: int
    compute_s: float
    build_s: float = 0.0  # [s] part of compute_s spent building (compiling) a new subproblem
    log: list[IterLog] = field(default_factory=list)

    @property
    def t_f_s(self) -> float:
        return float(self.X[-1, IT])


class SubproblemCache:
    """Compiled subproblems by structure: built once, reused for every phase of that shape."""

    def __init__(self, cfg: ScpConfig) -> None:
        self.cfg = cfg
        self._by_dims: dict[Dims, ScpSubproblem] = {}

    def get(self, dims: Dims) -> tuple[ScpSubproblem, float]:
        sub = self._by_dims.get(dims)
        if sub is not None:
            return sub, 0.0
        sub = ScpSubproblem(dims, self.cfg)
        self._by_dims[dims] = sub
        return sub, sub.build_s

    def warm(self, dims: Dims, store: CompiledStore | None = None) -> str:
        """Have `dims` compiled ahead of time, from `store` when it holds it: "loaded", "built"
        or "had"."""
        if dims in self._by_dims:
            return "had"
        if store is None:
            self.get(dims)
            return "built"
        sub, how = store.load_or_build(dims, lambda: ScpSubproblem(dims, self.cfg))
        self._by_dims[dims] = sub
        return how

    def __len__(self) -> int:
        return len(self._by_dims)


def dims_for(prob: PhaseProblem, cfg: ScpConfig) -> Dims:
    free = tuple(range(NU)) if cfg.lateral_force else (IFZ, *range(IM.start, IM.stop), IS)
    kb = min(cfg.boxes_per_segment, len(prob.boxes))
    return Dims(
        prob.n_nodes,
        cfg.segments_per_interval * kb * 2,
        2 * len(_PATH_COMPONENTS),
        tuple(c.node for c in prob.captures),
        free,
        len(prob.keepouts),
    )


_DIVERGE_AFTER = 8  # [-] iterations before a growing defect counts as divergence
_DIVERGE_DEFECT = 0.5  # [-] scaled defect (5 m) that, grown past twice the first one, is divergence
_REJECT_DEFECT = 50.0  # [-] a scaled defect this large means the last step left the model's validity
_PATH_COMPONENTS = np.r_[IV, IW]  # v and w: box-limited states


def _path_rows(L: Linearization, X: np.ndarray, U: np.ndarray, cfg: ScpConfig, dims: Dims) -> Rows:
    """Limits on v and w between the nodes: for every interval and component, the largest and the
    smallest value along the propagated reference (interior RK4 points) stay within the bound,
    linearised through the sensitivities there. The nodes themselves carry Variable bounds."""
    comps = _PATH_COMPONENTS
    lim = np.concatenate([np.full(3, cfg.v_max_m_s), np.asarray(cfg.omega_max_rad_s)])
    K = L.x_sub.shape[0]
    vals = L.x_sub[:, 1:-1, comps]  # (K, n_sub-1, 6)
    j_hi = np.argmax(vals, axis=1) + 1  # (K, 6)
    j_lo = np.argmin(vals, axis=1) + 1
    kk = np.arange(K)[:, None]
    cc = comps[None, :]
    zeta = np.concatenate([X[:-1], U[:-1], U[1:]], 1)
    rows, rhs = [], []
    for j_idx, sign in ((j_hi, 1.0), (j_lo, -1.0)):
        S = L.S_sub[kk, j_idx, cc, :] * sign  # (K, 6, NZ)
        x = L.x_sub[kk, j_idx, cc] * sign  # (K, 6)
        rhs.append(lim[None, :] - x + np.einsum("kcz,kz->kc", S, zeta))
        rows.append(S)
    G = np.stack(rows, 1).reshape(K * dims.path_per_interval, -1)
    b = np.stack(rhs, 1).reshape(-1)
    return G, b


def _obstacle_rows(
    L: Linearization, X: np.ndarray, U: np.ndarray, boxes: BoxSet, kb: int, cfg: ScpConfig, dims: Dims
) -> Rows:
    """Halfspace rows for every sub-segment of every interval and its `kb` nearest boxes.

    For each sub-segment of the propagated reference, each box's halfspace is the supporting plane
    at the box point nearest the sub-segment's closest sample; both sub-segment ends must lie
    `margin_m` beyond it, so the chord between them does too. Ends are linearised through the
    state sensitivities at that point of the interval."""
    m = cfg.segments_per_interval
    n_sub = L.x_sub.shape[1] - 1
    d = n_sub // m
    K = L.x_sub.shape[0]
    P = L.x_sub[:, :, IP]  # (K, n_sub+1, 3)
    dist, cpt, nrm = boxes.nearest(P)  # (K, n_sub+1, B), (..., B, 3)
    B = dist.shape[-1]
    # per sub-segment: the closest sample to each box
    seg_idx = np.arange(m)[:, None] * d + np.arange(d + 1)[None, :]  # (m, d+1)
    dseg = dist[:, seg_idx]  # (K, m, d+1, B)
    arg = np.argmin(dseg, axis=2)  # (K, m, B)
    samp = seg_idx[np.arange(m)[None, :, None], arg]  # (K, m, B) sample index per sub-segment and box
    kk = np.arange(K)[:, None, None]
    bb = np.arange(B)[None, None, :]
    dmin = dist[kk, samp, bb]  # (K, m, B)
    c_sel = cpt[kk, samp, bb]  # (K, m, B, 3)
    n_sel = nrm[kk, samp, bb]
    order = np.argsort(dmin, axis=2)[:, :, :kb]  # (K, m, kb)
    c_sel = np.take_along_axis(c_sel, order[..., None], 2)
    n_sel = np.take_along_axis(n_sel, order[..., None], 2)
    ends = np.stack([np.arange(m) * d, np.arange(m) * d + d], -1)  # (m, 2)
    S_pos = L.S_sub[:, :, IP, :]  # (K, n_sub+1, 3, NZ)
    S_e = S_pos[:, ends]  # (K, m, 2, 3, NZ)
    P_e = P[:, ends]  # (K, m, 2, 3)
    zeta = np.concatenate([X[:-1], U[:-1], U[1:]], 1)  # (K, NZ)
    # rows (K, m, kb, 2, NZ): n^T S
    G = np.einsum("kmbi,kmeiz->kmbez", n_sel, S_e)
    lin0 = np.einsum("kmbez,kz->kmbe", G, zeta)
    nP = np.einsum("kmbi,kmei->kmbe", n_sel, P_e)
    nc = np.einsum("kmbi,kmbi->kmb", n_sel, c_sel)[..., None]
    b = nc + cfg.margin_m - nP + lin0
    return G.reshape(K * dims.obs_per_interval, -1), b.reshape(-1)


def _keepout_rows(L: Linearization, X: np.ndarray, U: np.ndarray, prob: PhaseProblem) -> Rows:
    """One row per interval and other drone's flight: at the interval's sample (of the propagated
    reference) nearest that drone at the same instant, the distance along the line between them
    stays at least its radius, linearised in position and time: n . (p - o(t)) >= R with
    o(t) = o(T) + v_o (t - T), both p and t through the state sensitivities there."""
    K = L.x_sub.shape[0]
    P, T = L.x_sub[:, :, IP], L.x_sub[:, :, IT]  # (K, n_sub+1, 3), (K, n_sub+1)
    zeta = np.concatenate([X[:-1], U[:-1], U[1:]], 1)  # (K, NZ)
    kk = np.arange(K)
    G_all, b_all = [], []
    for ko in prob.keepouts:
        o_W, v_W = ko.at(T)
        d = np.linalg.norm(P - o_W, axis=-1)  # (K, n_sub+1)
        s = np.argmin(d, axis=1)
        rel = P[kk, s] - o_W[kk, s]  # (K, 3)
        dist = np.linalg.norm(rel, axis=1, keepdims=True)
        n = np.where(dist > 1e-6, rel / np.maximum(dist, 1e-6), np.array([0.0, 0.0, 1.0]))
        S = L.S_sub[kk, s]  # (K, 14, NZ)
        G = np.einsum("ki,kiz->kz", n, S[:, IP, :]) - np.einsum("ki,ki->k", n, v_W[kk, s])[:, None] * S[:, IT, :]
        b = ko.radius_m - np.einsum("ki,ki->k", n, rel) + np.einsum("kz,kz->k", G, zeta)
        G_all.append(G)
        b_all.append(b)
    # rows ordered interval by interval, the flights within (the subproblem's row map)
    G_rows = np.stack(G_all, 1).reshape(K * len(prob.keepouts), -1)
    return G_rows, np.stack(b_all, 1).reshape(-1)


def keepout_shortfall_m(prob: PhaseProblem, t_s: np.ndarray, p_W: np.ndarray) -> float:
    """How far (m) the trajectory sampled at phase times `t_s` (N,) and positions `p_W` (N, 3)
    comes inside the nearest keep-out's radius at worst (0: clear of all)."""
    worst = 0.0
    for ko in prob.keepouts:
        o_W, _ = ko.at(t_s)
        worst = max(worst, float(np.max(ko.radius_m - np.linalg.norm(p_W - o_W, axis=1), initial=0.0)))
    return worst


def _fov_rows(prob: PhaseProblem, X: np.ndarray, cfg: ScpConfig) -> Rows:
    """The linearised FOV rows at the capture nodes, over x (physical)."""
    tx = math.tan(cfg.half_fov_x_rad - cfg.fov_margin_rad)
    ty = math.tan(cfg.half_fov_y_rad - cfg.fov_margin_rad)
    G = np.zeros((4 * len(prob.captures), NX))
    b = np.zeros(4 * len(prob.captures))
    for i, cap in enumerate(prob.captures):
        x = X[cap.node]
        g, gp, gq = fov_rows(x[IP], x[IQ], cap.poi_W, tx, ty)
        rows = np.zeros((4, NX))
        rows[:, IP], rows[:, IQ] = gp, gq
        G[4 * i : 4 * i + 4] = rows
        b[4 * i : 4 * i + 4] = rows @ x - g
    return G, b


def fov_violation(prob: PhaseProblem, X: np.ndarray, cfg: ScpConfig) -> float:
    """Largest true FOV violation [rad] over the capture nodes (0: every POI in view)."""
    return max(
        (
            fov_violation_rad(X[c.node, IP], X[c.node, IQ], c.poi_W, cfg.half_fov_x_rad, cfg.half_fov_y_rad)
            for c in prob.captures
        ),
        default=0.0,
    )


@dataclass
class _Progress:
    """What the convergence test reads about the last accepted step."""

    step: float = math.inf  # [-] largest scaled change of (X, U)
    dt_rel: float = math.inf  # [-] relative change of the final time
    slack_l1: float = math.inf  # [-] scaled L1 of the slack
    first_defect: float = math.inf  # [-] scaled defect of the guess, the divergence yardstick


def _start(prob: PhaseProblem, X0: np.ndarray, U0: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The guess, pinned to the start state."""
    X, U = np.array(X0, float), np.array(U0, float)
    X[0] = prob.x0
    # the guess's attitudes on the start's side: the guess knows the start yaw, not its sign
    X[:, IQ] = continuous_quaternions(X[:, IQ])
    return X, U


def _converged(
    prob: PhaseProblem, X: np.ndarray, cfg: ScpConfig, pr: _Progress, defect_m: float, defect_s: float
) -> bool:
    """A small step (or final time settled), a small defect, no slack, and the true FOV holds."""
    fov_bad = fov_violation(prob, X, cfg)
    return (
        (pr.step < cfg.tol_step or pr.dt_rel < cfg.tol_time_rel)
        and defect_m < cfg.tol_defect_m
        and defect_s < cfg.tol_defect
        and pr.slack_l1 < cfg.tol_slack
        and fov_bad < 1e-3
    )


def _weights(cfg: ScpConfig, it: int, stiffen: float) -> PenaltyWeights:
    """The trust region's weight grows geometrically (only the time is down-weighted, so the
    penalties stay exact); after a rejected step every linear weight is scaled down, which is the
    same minimiser as a stiffer trust region."""
    growth = min(cfg.tr_growth**it, cfg.tr_max_growth)
    return PenaltyWeights(cfg.w_time / growth / stiffen, cfg.w_virtual / stiffen, cfg.w_slack / stiffen)


def _update(
    sub: ScpSubproblem,
    prob: PhaseProblem,
    boxes: BoxSet,
    L: Linearization,
    X: np.ndarray,
    U: np.ndarray,
    w: PenaltyWeights,
    cfg: ScpConfig,
) -> None:
    """Write one iteration's linearisation, reference, rows and weights into the subproblem."""
    dims = sub.dims
    kb = min(cfg.boxes_per_segment, len(prob.boxes))
    sub.update(
        L,
        X,
        U,
        w,
        obstacles=_obstacle_rows(L, X, U, boxes, kb, cfg, dims) if dims.n_obs else None,
        path=_path_rows(L, X, U, cfg, dims) if dims.n_path else None,
        fov=_fov_rows(prob, X, cfg) if prob.captures else None,
        keepouts=_keepout_rows(L, X, U, prob) if dims.keepouts else None,
    )


def _out_of_iterations(cfg: ScpConfig, pr: _Progress, defect_s: float) -> tuple[ScpStatus, str]:
    if pr.slack_l1 > 10 * cfg.tol_slack or defect_s > 10 * cfg.tol_defect:
        return ScpStatus.INFEASIBLE, (
            f"after {cfg.max_iter} iterations slack {pr.slack_l1:.3g} and defect "
            f"{defect_s:.3g} remain: the constraints cannot be met"
        )
    return ScpStatus.MAX_ITER, f"not converged in {cfg.max_iter} iterations (step {pr.step:.3g})"


def solve_phase(
    prob: PhaseProblem,
    X0: np.ndarray,
    U0: np.ndarray,
    cfg: ScpConfig,
    cache: SubproblemCache,
    deadline_s: float,
    clock: Callable[[], float] = time.perf_counter,
) -> PhaseSolution:
    """Run SCP on one phase from the guess (X0, U0) until converged, out of iterations or time."""
    t_start = clock()
    sub, build_s = cache.get(dims_for(prob, cfg))
    boxes = BoxSet.of(prob.boxes)
    X, U = _start(prob, X0, U0)
    views = np.stack([c.view_W for c in prob.captures]) if prob.captures else None
    sub.set_phase(prob.x0, prob.end, views, cfg.eps_pos_m)
    log: list[IterLog] = []
    pr = _Progress()

    def done(status: ScpStatus, reason: str, it: int) -> PhaseSolution:
        return PhaseSolution(status, reason, X, U, it, clock() - t_start, build_s, log)

    prev: tuple[np.ndarray, np.ndarray, Linearization] | None = None
    stiffen = 1.0  # extra trust-region weight after a rejected step
    for it in range(cfg.max_iter + 1):
        t0 = clock()
        with np.errstate(all="ignore"):
            L = linearize(X, U, cfg.vehicle, cfg.rk4_steps)
        lin_s = clock() - t0
        defect_s = scaled_defect(L.defect)
        if not math.isfinite(defect_s) or defect_s > _REJECT_DEFECT:
            if prev is None:
                return done(ScpStatus.INVALID, "the initial guess cannot be integrated", it)
            # the step went where the linearisation is meaningless: go back, stiffen the trust region
            X, U, L = prev
            stiffen *= 8.0
            defect_s = scaled_defect(L.defect)
            pr.step = pr.dt_rel = math.inf
        defect_m = float(np.max(np.abs(L.defect[:, IP])))
        pr.first_defect = defect_s if it == 0 else pr.first_defect
        if it >= _DIVERGE_AFTER and defect_s > max(2.0 * pr.first_defect, _DIVERGE_DEFECT):
            return done(ScpStatus.INFEASIBLE, f"diverged: the defect grew to {defect_m:.3g} m by iteration {it}", it)
        if it > 0 and _converged(prob, X, cfg, pr, defect_m, defect_s):
            return done(ScpStatus.CONVERGED, "", it)
        if it == cfg.max_iter:
            break
        if clock() > deadline_s:
            return done(ScpStatus.TIMEOUT, f"compute budget ran out after {it} iterations", it)
        _update(sub, prob, boxes, L, X, U, _weights(cfg, it, stiffen), cfg)
        prev = (X, U, L)
        sol = sub.solve()
        if sol.status in (QpStatus.ERROR, QpStatus.INFEASIBLE) or sol.X is None or sol.U is None:
            status = ScpStatus.INFEASIBLE if sol.status == QpStatus.INFEASIBLE else ScpStatus.SOLVER_ERROR
            return done(status, f"subproblem {sol.status.value} at iteration {it}", it)
        pr.step = sub.step_size(X, U, sol.X, sol.U)
        pr.dt_rel = abs(float(sol.X[-1, IT] - X[-1, IT])) / max(float(X[-1, IT]), 1e-6)
        X, U = sol.X, sol.U
        X[0] = prob.x0  # an equality the QP meets to its tolerance (1e-4): the start is where we are
        stiffen = max(1.0, stiffen / 2.0)  # relax again after accepted steps
        pr.slack_l1 = sol.slack_l1
        log.append(IterLog(it, float(X[-1, IT]), pr.step, defect_m, sol.vc_l1, sol.slack_l1, sol.solve_s, lin_s))
    return done(*_out_of_iterations(cfg, pr, defect_s), cfg.max_iter)
