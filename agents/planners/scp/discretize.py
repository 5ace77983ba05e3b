"""First-order-hold discretisation of the time-dilated model over all intervals at once (pure).

Multiple shooting: each interval [tau_k, tau_k+1] is integrated from its own node x_k with the input
interpolated linearly between u_k and u_k+1 (first-order hold). Integrating the sensitivities along
with the state (fixed-step RK4, every interval in one batched numpy call) gives the linearisation

    x_k+1 ~ A_k x_k + Bm_k u_k + Bp_k u_k+1 + c_k,

exact at the reference, plus the state and its sensitivities at intermediate points of each
interval, which the obstacle constraints use to hold between nodes too.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from agents.planners.scp.model import NU, NX, VehicleParams, dynamics, jacobians

NZ = NX + 2 * NU  # [-] size of zeta_k = [x_k, u_k, u_k+1], what interval k depends on


@dataclass(frozen=True)
class Linearization:
    """Discretised dynamics about a reference (X_ref, U_ref) with K = N - 1 intervals."""

    A: np.ndarray  # (K, 14, 14) d x_k+1 / d x_k
    Bm: np.ndarray  # (K, 14, 7) d x_k+1 / d u_k
    Bp: np.ndarray  # (K, 14, 7) d x_k+1 / d u_k+1
    c: np.ndarray  # (K, 14) affine term
    x_end: np.ndarray  # (K, 14) nonlinear propagation of each interval from its node
    x_sub: np.ndarray  # (K, n_sub + 1, 14) the propagated states at every RK4 step
    S_sub: np.ndarray  # (K, n_sub + 1, 14, NZ) d x(tau) / d zeta_k at every RK4 step
    defect: np.ndarray  # (K, 14) nonlinear multiple-shooting defect x_end_k - x_k+1 of the reference


def _rk4_states(X: np.ndarray, U: np.ndarray, vp: VehicleParams, n_sub: int) -> tuple[np.ndarray, np.ndarray]:
    """Nonlinear RK4 of every interval from its node: states and rates at each step, (K, n_sub+1, 14)."""
    h = 1.0 / ((len(X) - 1) * n_sub)
    u0, u1 = U[:-1], U[1:]
    x = X[:-1].copy()
    xs = np.empty((len(X) - 1, n_sub + 1, NX))
    fs = np.empty_like(xs)
    xs[:, 0] = x
    for j in range(n_sub):
        l0, lm, l1 = j / n_sub, (j + 0.5) / n_sub, (j + 1.0) / n_sub
        um = (1 - lm) * u0 + lm * u1
        k1 = dynamics(x, (1 - l0) * u0 + l0 * u1, vp)
        k2 = dynamics(x + 0.5 * h * k1, um, vp)
        k3 = dynamics(x + 0.5 * h * k2, um, vp)
        k4 = dynamics(x + h * k3, (1 - l1) * u0 + l1 * u1, vp)
        fs[:, j] = k1
        x = x + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
        xs[:, j + 1] = x
    fs[:, n_sub] = dynamics(x, u1, vp)
    return xs, fs


def _sensitivities(xs: np.ndarray, fs: np.ndarray, U: np.ndarray, vp: VehicleParams, n_sub: int) -> np.ndarray:
    """RK4 of the variational equation dS/dtau = A S + [0, B (1 - lam), B lam] along the states.

    A and B are evaluated in one batched call at every step end and at every step midpoint (the
    midpoint state from the cubic Hermite interpolant of the RK4 steps).
    """
    K = xs.shape[0]
    h = 1.0 / (K * n_sub)
    x_mid = 0.5 * (xs[:, :-1] + xs[:, 1:]) + (h / 8.0) * (fs[:, :-1] - fs[:, 1:])
    lam_end = np.arange(n_sub + 1) / n_sub
    lam_mid = (np.arange(n_sub) + 0.5) / n_sub
    u0, u1 = U[:-1, None, :], U[1:, None, :]
    u_end = (1 - lam_end[None, :, None]) * u0 + lam_end[None, :, None] * u1
    u_mid = (1 - lam_mid[None, :, None]) * u0 + lam_mid[None, :, None] * u1
    pts_x = np.concatenate([xs, x_mid], 1).reshape(-1, NX)
    pts_u = np.concatenate([u_end, u_mid], 1).reshape(-1, NU)
    _, a, b = jacobians(pts_x, pts_u, vp)
    a = np.ascontiguousarray(a.reshape(K, 2 * n_sub + 1, NX, NX).transpose(1, 0, 2, 3))
    b = np.ascontiguousarray(b.reshape(K, 2 * n_sub + 1, NX, NU).transpose(1, 0, 2, 3))
    S = np.zeros((K, NX, NZ))
    S[:, :, :NX] = np.eye(NX)
    Ss = np.empty((K, n_sub + 1, NX, NZ))
    Ss[:, 0] = S

    def rate(ai: np.ndarray, bi: np.ndarray, lam: float, S_in: np.ndarray) -> np.ndarray:
        k = ai @ S_in
        k[:, :, NX : NX + NU] += bi * (1.0 - lam)
        k[:, :, NX + NU :] += bi * lam
        return k

    for j in range(n_sub):
        im = n_sub + 1 + j
        k1 = rate(a[j], b[j], lam_end[j], S)
        k2 = rate(a[im], b[im], lam_mid[j], S + 0.5 * h * k1)
        k3 = rate(a[im], b[im], lam_mid[j], S + 0.5 * h * k2)
        k4 = rate(a[j + 1], b[j + 1], lam_end[j + 1], S + h * k3)
        S = S + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
        Ss[:, j + 1] = S
    return Ss


def linearize(X: np.ndarray, U: np.ndarray, vp: VehicleParams, n_sub: int) -> Linearization:
    """Linearise the FOH-discretised dynamics about (X (N, 14), U (N, 7))."""
    X = np.asarray(X, float)
    U = np.asarray(U, float)
    xs, fs = _rk4_states(X, U, vp, n_sub)
    Ss = _sensitivities(xs, fs, U, vp, n_sub)
    S_end = Ss[:, -1]
    A, Bm, Bp = S_end[:, :, :NX], S_end[:, :, NX : NX + NU], S_end[:, :, NX + NU :]
    x_end = xs[:, -1]
    c = (
        x_end
        - np.einsum("kij,kj->ki", A, X[:-1])
        - np.einsum("kij,kj->ki", Bm, U[:-1])
        - np.einsum("kij,kj->ki", Bp, U[1:])
    )
    return Linearization(A, Bm, Bp, c, x_end, xs, Ss, x_end - X[1:])


def propagate(X: np.ndarray, U: np.ndarray, vp: VehicleParams, n_sub: int) -> np.ndarray:
    """States (K, n_sub + 1, 14) of each interval integrated from its node (no sensitivities)."""
    return _rk4_states(np.asarray(X, float), np.asarray(U, float), vp, n_sub)[0]
