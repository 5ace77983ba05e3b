"""The convex subproblem of one SCP iteration: a QP for PIQP through cvxpy, built once, re-solved.

Built once per structure (node count, obstacle rows, capture nodes) with every iteration-dependent
number a Parameter, and checked to be DPP, so cvxpy canonicalises it once and later solves only
map new Parameter values into PIQP's matrices. Variables are scaled (x = Sx * X, u = Su * U).
What keeps it fast (FACTS.md): a few large stacked Parameters, products with Parameters written as
elementwise products with fixed selections of the variables (so the Parameters enter linearly),
box limits as Variable bounds, L1 terms through split non-negative variables, the trust region as
||Z||^2 - 2 <Z_ref, Z> (constant quadratic part, the reference in a Parameter), and the growing
trust-region weight folded into the linear weights (the same minimiser, and PIQP's P never changes).

    min  w_t t_N + ||X - Xr||^2 + ||U - Ur||^2 + w_vc 1'(nu+ + nu-) + w_sl 1'(sigma)
    s.t. x_k+1 = A_k x_k + Bm_k u_k + Bp_k u_k+1 + c_k + nu+_k - nu-_k        (dynamics, FOH)
         g_obs . zeta_k + sigma_obs >= b_obs                                  (halfspaces)
         g_fov . x_cap <= b_fov + sigma_fov                                   (camera FOV)
         g_path . zeta_k <= b_path + sigma_path               (|v|, |w| limits between nodes)
         lo_cap <= p_cap <= hi_cap, |v_cap| <= eps_v                          (captures)
         x_0 = x0; v_N = w_N = 0, q_x = q_y = 0, u_N = hover                  (rest to rest)
         lo_end <= R_end p_N <= hi_end                                        (terminal region)
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from enum import Enum

import cvxpy as cp
import numpy as np
import scipy.sparse as sp

from agents.planners.scp.config import ScpConfig
from agents.planners.scp.discretize import Linearization
from agents.planners.scp.model import IF, IFZ, IM, IP, IQ, IQ_TILT, IS, IT, IV, IW, IZ, NU, NX
from agents.planners.scp.problem import Region

# State and input scales [unit per scaled unit]: p, v, q, w, t | f, M, s.
X_SCALE = np.empty(NX)
X_SCALE[IP], X_SCALE[IV], X_SCALE[IQ], X_SCALE[IW], X_SCALE[IT] = 10.0, 10.0, 1.0, 5.0, 10.0
U_SCALE_FULL = np.empty(NU)
U_SCALE_FULL[IF], U_SCALE_FULL[IM], U_SCALE_FULL[IS] = 40.0, 1.0, 10.0

# Linear rows (G, b) in physical units: G over zeta = [x_k, u_k, u_k+1] (all NX + 2 NU columns)
# for the obstacle and path rows, over x for the FOV rows. `update` scales them.
Rows = tuple[np.ndarray, np.ndarray]


@dataclass(frozen=True)
class PenaltyWeights:
    time: float  # [-] on the scaled final time (the trust region's growth folded in)
    virtual: float  # [-] on the L1 norm of the virtual control
    slack: float  # [-] on the L1 norm of the obstacle and FOV slack


@dataclass(frozen=True)
class Dims:
    n_nodes: int
    obs_per_interval: int  # [-] obstacle rows on each node interval
    path_per_interval: int  # [-] state-limit rows between the nodes of each interval
    cap_nodes: tuple[int, ...]
    free_inputs: tuple[int, ...]  # indices into u of the inputs the QP decides
    keepouts: int = 0  # [-] other drones' flights kept apart from: one row each on every interval

    @property
    def n_obs(self) -> int:
        return (self.n_nodes - 1) * self.obs_per_interval

    @property
    def n_path(self) -> int:
        return (self.n_nodes - 1) * self.path_per_interval

    @property
    def nuq(self) -> int:
        return len(self.free_inputs)

    @property
    def nzq(self) -> int:
        return NX + 2 * self.nuq

    @property
    def zeta_cols(self) -> np.ndarray:
        """Columns of zeta = [x, u_k, u_k+1] (full, NZ) the QP keeps."""
        f = np.asarray(self.free_inputs)
        return np.concatenate([np.arange(NX), NX + f, NX + NU + f])


class QpStatus(Enum):
    OPTIMAL = "optimal"
    INACCURATE = "optimal_inaccurate"
    INFEASIBLE = "infeasible"
    ERROR = "error"


@dataclass
class QpSolution:
    status: QpStatus
    X: np.ndarray | None  # (N, 14) physical
    U: np.ndarray | None  # (N, 7) physical
    vc_l1: float  # [-] scaled L1 norm of the virtual control
    slack_l1: float  # [-] scaled L1 of obstacle + FOV slack
    solve_s: float  # [s] wall time of problem.solve
    piqp_s: float  # [s] PIQP's own time


def _state_bounds(n_nodes: int, cfg: ScpConfig) -> tuple[np.ndarray, np.ndarray]:
    """Box limits (N, NX) on the states at the nodes, physical units."""
    xl = np.full((n_nodes, NX), -np.inf)
    xu = np.full((n_nodes, NX), np.inf)
    xl[:, IV], xu[:, IV] = -cfg.v_max_m_s, cfg.v_max_m_s
    xl[:, IQ], xu[:, IQ] = -1.05, 1.05
    q_tilt = math.sin(min(cfg.tilt_max_rad, math.pi) / 2.0)
    xl[:, IQ_TILT], xu[:, IQ_TILT] = -q_tilt, q_tilt
    xl[:, IW], xu[:, IW] = -np.asarray(cfg.omega_max_rad_s), np.asarray(cfg.omega_max_rad_s)
    xl[:, IZ] = cfg.z_min_m
    xl[:, IT], xu[:, IT] = 0.0, cfg.max_phase_time_s
    return xl, xu


def _input_bounds(cfg: ScpConfig) -> tuple[np.ndarray, np.ndarray]:
    """Box limits (NU,) on the full input, physical units: body force, moment, dilation."""
    lo, hi = np.empty(NU), np.empty(NU)
    lo[IF], hi[IF] = -cfg.thrust_max_n, cfg.thrust_max_n
    lo[IFZ] = cfg.thrust_min_n  # body z pushes up only
    lo[IM], hi[IM] = [-t for t in cfg.torque_max_n_m], cfg.torque_max_n_m
    lo[IS], hi[IS] = cfg.min_phase_time_s, cfg.max_phase_time_s
    return lo, hi


def scaled_defect(defect: np.ndarray) -> float:
    """Largest multiple-shooting defect in the QP's scaled units (one yardstick for all states)."""
    return float(np.max(np.abs(defect / X_SCALE)))


class ScpSubproblem:
    """Built once per `Dims`; `set_phase` and `update` only write Parameter values (physical units
    in, the scaling is this class's business); `solve` runs PIQP.

    The construction order (Variables, Parameters, constraints) fixes the compiled QP's layout:
    keep it when editing the builders below."""

    def __init__(self, dims: Dims, cfg: ScpConfig) -> None:
        self.dims = dims
        self.cfg = cfg
        self.free = np.asarray(dims.free_inputs)
        self.u_scale = U_SCALE_FULL[self.free]
        self.zeta_scale = np.concatenate([X_SCALE, self.u_scale, self.u_scale])
        t0 = time.perf_counter()
        self._variables()
        self._parameters()
        Z = cp.hstack([self.X[:-1], self.U[:-1], self.U[1:]])  # (K, nzq)
        cons = self._dynamics(Z) + self._boundary()
        cons += self._obstacles(Z) + self._captures() + self._path_limits(Z) + self._keepouts(Z)
        self.problem: cp.Problem = cp.Problem(cp.Minimize(self._objective()), cons)
        assert self.problem.is_dpp(), "the SCP subproblem must be DPP"
        self._compile()
        self.build_s = time.perf_counter() - t0

    # ---- construction ------------------------------------------------------------------------
    def _variables(self) -> None:
        """Scaled states and free inputs (box limits as bounds), split virtual control, slack."""
        dims, N, K = self.dims, self.dims.n_nodes, self.dims.n_nodes - 1
        xl, xu = _state_bounds(N, self.cfg)
        u_lo, u_hi = _input_bounds(self.cfg)
        ul = np.tile(u_lo[self.free] / self.u_scale, (N, 1))
        uu = np.tile(u_hi[self.free] / self.u_scale, (N, 1))
        self.X = cp.Variable((N, NX), bounds=[xl / X_SCALE, xu / X_SCALE], name="X")
        self.U = cp.Variable((N, dims.nuq), bounds=[ul, uu], name="U")
        self.vp_ = cp.Variable((K, NX), bounds=[np.zeros((K, NX)), np.full((K, NX), np.inf)], name="nu_pos")
        self.vn_ = cp.Variable((K, NX), bounds=[np.zeros((K, NX)), np.full((K, NX), np.inf)], name="nu_neg")
        n_cap = len(dims.cap_nodes)
        # one slack per interval for its obstacle rows, one for its path rows, one per FOV row
        # (and one per interval for its keep-out rows, last, so shapes without them keep their layout)
        n_sl = (K if dims.n_obs else 0) + 4 * n_cap + (K if dims.n_path else 0) + (K if dims.keepouts else 0)
        self._sl_obs = 0
        self._sl_fov = K if dims.n_obs else 0
        self._sl_path = self._sl_fov + 4 * n_cap
        self._sl_keepout = self._sl_path + (K if dims.n_path else 0)
        self.sl = cp.Variable(
            max(n_sl, 1), bounds=[np.zeros(max(n_sl, 1)), np.full(max(n_sl, 1), np.inf)], name="slack"
        )

    def _parameters(self) -> None:
        """The Parameters every shape has (the row blocks' own come with their constraints)."""
        N, K, nuq, nzq = self.dims.n_nodes, self.dims.n_nodes - 1, self.dims.nuq, self.dims.nzq
        self.p_dyn = cp.Parameter((K * NX, nzq), name="G_dyn")
        self.p_c = cp.Parameter((K, NX), name="c_dyn")
        self.p_x0 = cp.Parameter(NX, name="x0")
        self.p_Xr = cp.Parameter((N, NX), name="X_ref")
        self.p_Ur = cp.Parameter((N, nuq), name="U_ref")
        self.p_wt = cp.Parameter(nonneg=True, name="w_time")
        self.p_wvc = cp.Parameter(nonneg=True, name="w_vc")
        self.p_wsl = cp.Parameter(nonneg=True, name="w_slack")
        self.p_Rend = cp.Parameter((3, 3), name="R_end")
        self.p_end_lo = cp.Parameter(3, name="end_lo")
        self.p_end_hi = cp.Parameter(3, name="end_hi")

    def _dynamics(self, Z: cp.Expression) -> list[cp.Constraint]:
        """x_k+1 = G_k zeta_k + c_k + nu_k for every interval, G_k a row block of one Parameter."""
        K = self.dims.n_nodes - 1
        rep = sp.kron(sp.eye(K), np.ones((NX, 1)), format="csr")  # row (k, i) -> interval k
        lin = cp.sum(cp.multiply(self.p_dyn, rep @ Z), axis=1)
        nxt = cp.reshape(self.X[1:], (K * NX,), order="C")
        nu = cp.reshape(self.vp_ - self.vn_, (K * NX,), order="C")
        return [nxt == lin + cp.reshape(self.p_c, (K * NX,), order="C") + nu]

    def _boundary(self) -> list[cp.Constraint]:
        """Start from x0; end at rest (v = w = 0, level, hover thrust, zero moment) in the region."""
        N = self.dims.n_nodes
        hover = np.zeros(NU)
        hover[IFZ] = self.cfg.vehicle.hover_thrust_n
        hover_free = hover[self.free] / self.u_scale
        fixed_u = [i for i, f in enumerate(self.free) if f != IS]
        # the start is a state at rest; its input is free (thrust and moments may step)
        cons = [
            self.X[0] == self.p_x0,
            self.U[N - 1, fixed_u] == hover_free[fixed_u],
            self.X[N - 1, IV] == 0,
            self.X[N - 1, IW] == 0,
            self.X[N - 1, IQ_TILT] == 0,
        ]
        p_end = cp.multiply(X_SCALE[IP], self.X[N - 1, IP])
        return cons + [self.p_Rend @ p_end >= self.p_end_lo, self.p_Rend @ p_end <= self.p_end_hi]

    def _interval_rows(
        self, Z: cp.Expression, per_interval: int, name: str
    ) -> tuple[cp.Parameter, cp.Parameter, sp.csr_matrix, cp.Expression]:
        """`per_interval` linear rows over zeta_k on every interval: their Parameters (G, b), the
        map from a row to its interval, and the row values G . zeta."""
        K = self.dims.n_nodes - 1
        p_g = cp.Parameter((K * per_interval, self.dims.nzq), name=f"G_{name}")
        p_b = cp.Parameter(K * per_interval, name=f"b_{name}")
        rep = sp.kron(sp.eye(K), np.ones((per_interval, 1)), format="csr")
        return p_g, p_b, rep, cp.sum(cp.multiply(p_g, rep @ Z), axis=1)

    def _obstacles(self, Z: cp.Expression) -> list[cp.Constraint]:
        """The halfspace rows of every interval, sharing that interval's slack."""
        dims, K = self.dims, self.dims.n_nodes - 1
        if not dims.n_obs:
            return []
        self.p_gobs, self.p_bobs, rep_o, g = self._interval_rows(Z, dims.obs_per_interval, "obs")
        return [g + rep_o @ self.sl[0:K] >= self.p_bobs]

    def _captures(self) -> list[cp.Constraint]:
        """At each capture node: position in its box, speed within eps_vel, the FOV rows (slacked)."""
        n_cap = len(self.dims.cap_nodes)
        if not n_cap:
            return []
        self.p_cap_lo = cp.Parameter((n_cap, 3), name="cap_lo")
        self.p_cap_hi = cp.Parameter((n_cap, 3), name="cap_hi")
        self.p_gfov = cp.Parameter((4 * n_cap, NX), name="G_fov")
        self.p_bfov = cp.Parameter(4 * n_cap, name="b_fov")
        Xc = self.X[list(self.dims.cap_nodes)]
        ev = self.cfg.eps_vel_m_s / math.sqrt(3.0) / X_SCALE[IV.start]
        cons = [Xc[:, IP] >= self.p_cap_lo, Xc[:, IP] <= self.p_cap_hi, Xc[:, IV] <= ev, Xc[:, IV] >= -ev]
        rep_c = sp.kron(sp.eye(n_cap), np.ones((4, 1)), format="csr")
        g = cp.sum(cp.multiply(self.p_gfov, rep_c @ Xc), axis=1)
        sl_fov = self.sl[self._sl_fov : self._sl_fov + 4 * n_cap]
        return cons + [g <= self.p_bfov + sl_fov]

    def _path_limits(self, Z: cp.Expression) -> list[cp.Constraint]:
        """The |v|, |w| rows between the nodes of every interval, sharing that interval's slack."""
        dims, K = self.dims, self.dims.n_nodes - 1
        if not dims.n_path:
            return []
        self.p_gpath, self.p_bpath, rep_p, g = self._interval_rows(Z, dims.path_per_interval, "path")
        o = self._sl_path
        return [g <= self.p_bpath + rep_p @ self.sl[o : o + K]]

    def _keepouts(self, Z: cp.Expression) -> list[cp.Constraint]:
        """One row per other drone's flight on every interval (its nearest point there, linearised
        in position and time), sharing that interval's slack."""
        if not self.dims.keepouts:
            return []
        self.p_gko, self.p_bko, rep_k, g = self._interval_rows(Z, self.dims.keepouts, "keepout")
        return [g + rep_k @ self.sl[self._sl_keepout : self._sl_keepout + self.dims.n_nodes - 1] >= self.p_bko]

    def _objective(self) -> cp.Expression:
        """Time, trust region as ||Z||^2 - 2 <Z_ref, Z>, L1 virtual control and slack."""
        return (
            self.p_wt * self.X[self.dims.n_nodes - 1, IT]
            + cp.sum_squares(self.X)
            + cp.sum_squares(self.U)
            - 2 * cp.sum(cp.multiply(self.p_Xr, self.X))
            - 2 * cp.sum(cp.multiply(self.p_Ur, self.U))
            + self.p_wvc * cp.sum(self.vp_ + self.vn_)
            + self.p_wsl * cp.sum(self.sl)
        )

    def _compile(self) -> None:
        """Give every Parameter a value and canonicalise (once, here: later solves only restuff)."""
        for p in self.problem.parameters():
            p.value = np.zeros(p.shape) if p.shape else 0.0
        self.p_Rend.value = np.eye(3)
        self.p_end_lo.value = -np.ones(3)
        self.p_end_hi.value = np.ones(3)
        self.problem.get_problem_data(cp.PIQP, canon_backend="COO")

    # ---- per phase and per iteration ---------------------------------------------------------
    def set_phase(self, x0: np.ndarray, end: Region, views_W: np.ndarray | None, eps_pos_m: float) -> None:
        """The Parameters fixed over one phase: start state, end region, capture boxes (half size
        eps_pos_m / sqrt 3 about each viewpoint, so the corner is eps_pos_m off)."""
        self.set(self.p_x0, x0 / X_SCALE)
        self.set(self.p_Rend, end.R)
        rc = end.R @ end.center_W
        self.set(self.p_end_lo, end.lo + rc)
        self.set(self.p_end_hi, end.hi + rc)
        if views_W is not None:
            h = eps_pos_m / math.sqrt(3.0)
            self.set(self.p_cap_lo, (views_W - h) / X_SCALE[IP])
            self.set(self.p_cap_hi, (views_W + h) / X_SCALE[IP])

    def update(
        self,
        lin: Linearization,
        X: np.ndarray,
        U: np.ndarray,
        w: PenaltyWeights,
        obstacles: Rows | None = None,
        path: Rows | None = None,
        fov: Rows | None = None,
        keepouts: Rows | None = None,
    ) -> None:
        """The Parameters of one iteration: dynamics linearised about the reference (X, U), that
        reference, the obstacle / path / FOV / keep-out rows and the penalty weights."""
        f, su, sx = self.free, self.u_scale, X_SCALE
        # dynamics rows in scaled variables: row (k, i) of [A Sx, Bm Su, Bp Su] / Sx_i
        G = np.concatenate([lin.A * sx[None, None, :], lin.Bm[:, :, f] * su, lin.Bp[:, :, f] * su], 2)
        self.set(self.p_dyn, (G / sx[None, :, None]).reshape(-1, self.dims.nzq))
        self.set(self.p_c, lin.c / sx)
        cols = self.dims.zeta_cols
        for rows, p_g, p_b in (
            (obstacles, "p_gobs", "p_bobs"),
            (path, "p_gpath", "p_bpath"),
            (keepouts, "p_gko", "p_bko"),
        ):
            if rows is not None:
                self.set(getattr(self, p_g), rows[0][:, cols] * self.zeta_scale)
                self.set(getattr(self, p_b), rows[1])
        if fov is not None:
            self.set(self.p_gfov, fov[0] * sx)
            self.set(self.p_bfov, fov[1])
        self.set(self.p_Xr, X / sx)
        self.set(self.p_Ur, U[:, f] / su)
        self.set(self.p_wt, w.time)
        self.set(self.p_wvc, w.virtual)
        self.set(self.p_wsl, w.slack)

    def step_size(self, X: np.ndarray, U: np.ndarray, X_new: np.ndarray, U_new: np.ndarray) -> float:
        """Largest change from (X, U) to (X_new, U_new) in scaled units, over the inputs it decides."""
        f = self.free
        return float(max(np.max(np.abs((X_new - X) / X_SCALE)), np.max(np.abs((U_new[:, f] - U[:, f]) / self.u_scale))))

    @staticmethod
    def set(param: cp.Parameter, value: np.ndarray | float) -> None:
        """Write a Parameter value without cvxpy's per-assignment validation (which costs more than
        the rest of an iteration's bookkeeping); shape and finiteness are still checked."""
        v = np.asarray(value, dtype=float)
        if v.shape != param.shape:
            raise ValueError(f"{param.name()}: shape {v.shape}, expected {param.shape}")
        if not np.all(np.isfinite(v)):
            raise ValueError(f"{param.name()}: not finite")
        if param.is_nonneg() and np.any(v < 0):
            raise ValueError(f"{param.name()}: must be >= 0")
        param.save_value(v)

    def solve(self) -> QpSolution:
        t0 = time.perf_counter()
        eps = self.cfg.solver_eps
        try:
            self.problem.solve(
                solver=cp.PIQP,
                warm_start=True,
                canon_backend="COO",
                eps_abs=eps,
                eps_rel=eps,
                eps_duality_gap_abs=eps,
                eps_duality_gap_rel=eps,
                max_iter=200,
            )
        except cp.error.SolverError:
            return QpSolution(QpStatus.ERROR, None, None, math.inf, math.inf, time.perf_counter() - t0, 0.0)
        dt = time.perf_counter() - t0
        status = self.problem.status
        piqp_s = 0.0
        stats = self.problem.solver_stats
        if stats is not None and stats.solve_time is not None:
            piqp_s = float(stats.solve_time)
        if status in (cp.INFEASIBLE, cp.INFEASIBLE_INACCURATE, cp.UNBOUNDED, cp.UNBOUNDED_INACCURATE):
            return QpSolution(QpStatus.INFEASIBLE, None, None, math.inf, math.inf, dt, piqp_s)
        if status not in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE) or self.X.value is None:
            return QpSolution(QpStatus.ERROR, None, None, math.inf, math.inf, dt, piqp_s)
        X = self.X.value * X_SCALE
        U = np.zeros((self.dims.n_nodes, NU))
        U[:, self.free] = self.U.value * self.u_scale
        assert self.vp_.value is not None and self.vn_.value is not None  # solved along with X
        vc = float(np.sum(self.vp_.value + self.vn_.value))
        sl = float(np.sum(self.sl.value)) if self.sl.value is not None else 0.0
        st = QpStatus.OPTIMAL if status == cp.OPTIMAL else QpStatus.INACCURATE
        return QpSolution(st, X, U, vc, sl, dt, piqp_s)
