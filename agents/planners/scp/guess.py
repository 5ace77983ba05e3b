"""Initial guesses for a phase: a rest-to-rest trapezoid along a collision-free polyline (pure).

Each leg (a polyline, e.g. an A* path, between two rests) gets a trapezoidal speed profile; the
attitude follows from differential flatness (body z along a - g, heading interpolated), the body
rates and moments from finite differences of the attitude. The guess is close to dynamically
consistent and clear of the boxes, which is what lets SCP converge in few iterations.
"""
from __future__ import annotations

import math

import numpy as np

from agents.planners.scp.config import ScpConfig
from agents.planners.scp.model import IQ, NU, NX
from protocol.geometry import wrap_angle
from agents.trajectory import trapezoid


def quat_from_rot(R: np.ndarray) -> np.ndarray:
    """Quaternions [w, x, y, z] (n, 4) of rotation matrices (n, 3, 3) (Shepperd's method)."""
    R = np.asarray(R, float)
    out = np.empty(R.shape[:-2] + (4,))
    tr = np.trace(R, axis1=-2, axis2=-1)
    for i in np.ndindex(R.shape[:-2]):
        m = R[i]
        cands = np.array([tr[i], m[0, 0], m[1, 1], m[2, 2]])
        k = int(np.argmax(cands))
        if k == 0:
            w = math.sqrt(max(1.0 + tr[i], 0.0)) / 2
            q = [w, (m[2, 1] - m[1, 2]) / (4 * w), (m[0, 2] - m[2, 0]) / (4 * w), (m[1, 0] - m[0, 1]) / (4 * w)]
        elif k == 1:
            x = math.sqrt(max(1.0 + m[0, 0] - m[1, 1] - m[2, 2], 0.0)) / 2
            q = [(m[2, 1] - m[1, 2]) / (4 * x), x, (m[0, 1] + m[1, 0]) / (4 * x), (m[0, 2] + m[2, 0]) / (4 * x)]
        elif k == 2:
            y = math.sqrt(max(1.0 - m[0, 0] + m[1, 1] - m[2, 2], 0.0)) / 2
            q = [(m[0, 2] - m[2, 0]) / (4 * y), (m[0, 1] + m[1, 0]) / (4 * y), y, (m[1, 2] + m[2, 1]) / (4 * y)]
        else:
            z = math.sqrt(max(1.0 - m[0, 0] - m[1, 1] + m[2, 2], 0.0)) / 2
            q = [(m[1, 0] - m[0, 1]) / (4 * z), (m[0, 2] + m[2, 0]) / (4 * z), (m[1, 2] + m[2, 1]) / (4 * z), z]
        out[i] = q
    return out


def _profile(t: np.ndarray, T: float, t_acc: float, v_pk: float, a: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    t = np.clip(t, 0.0, T)
    s_acc = 0.5 * a * t_acc ** 2
    s = np.where(t < t_acc, 0.5 * a * t ** 2,
                 np.where(t <= T - t_acc, s_acc + v_pk * (t - t_acc), 2 * s_acc + v_pk * (T - 2 * t_acc)
                          - 0.5 * a * (T - t) ** 2))
    v = np.where(t < t_acc, a * t, np.where(t <= T - t_acc, v_pk, a * (T - t)))
    acc = np.where(t < t_acc, a, np.where(t <= T - t_acc, 0.0, -a))
    return s, v, acc


def leg_samples(points_W: np.ndarray, n_int: int, v_max: float, a_max: float
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    """Positions, velocities, accelerations at n_int + 1 evenly timed samples of a rest-to-rest
    trapezoid along a polyline, and its duration."""
    pts = np.asarray(points_W, float).reshape(-1, 3)
    seg = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    cum = np.concatenate([[0.0], np.cumsum(seg)])
    L = float(cum[-1])
    T, t_acc, v_pk = trapezoid(L, v_max, a_max)
    if L < 1e-6:
        T, t_acc, v_pk = 1.0, 0.5, 0.0
    t = np.linspace(0.0, T, n_int + 1)
    s, v, acc = _profile(t, T, t_acc, v_pk, a_max if L >= 1e-6 else 0.0)
    k = np.clip(np.searchsorted(cum, s, side="right") - 1, 0, max(len(pts) - 2, 0))
    if len(pts) < 2:
        return np.repeat(pts, n_int + 1, 0), np.zeros((n_int + 1, 3)), np.zeros((n_int + 1, 3)), T
    d = np.diff(pts, axis=0)
    u = d / np.maximum(seg, 1e-12)[:, None]
    frac = (s - cum[k]) / np.maximum(seg[k], 1e-12)
    p = pts[k] + frac[:, None] * d[k]
    return p, u[k] * v[:, None], u[k] * acc[:, None], T


def leg_limits(points_W: np.ndarray, cfg: ScpConfig, speed_frac: float, acc_frac: float) -> tuple[float, float]:
    """Speed and acceleration for a trapezoid along a polyline that the limits allow on every
    segment: the per-axis speed limit along the segment's direction, and the acceleration that
    the thrust limit leaves after gravity, both derated by the given fractions."""
    pts = np.asarray(points_W, float).reshape(-1, 3)
    d = np.diff(pts, axis=0)
    n = np.linalg.norm(d, axis=1)
    d = d[n > 1e-6] / n[n > 1e-6, None]
    if not len(d):
        return cfg.v_max_m_s * speed_frac, 1.0
    v = cfg.v_max_m_s / np.max(np.abs(d), axis=1)
    g = cfg.vehicle.gravity_m_s2
    amax = cfg.thrust_max_n / cfg.vehicle.mass_kg
    ug = -g * d[:, 2]  # u . g_W
    a = ug + np.sqrt(np.maximum(ug ** 2 - g ** 2 + amax ** 2, 0.0))
    a = np.minimum(a, -ug + np.sqrt(np.maximum(ug ** 2 - g ** 2 + amax ** 2, 0.0)))  # braking too
    return float(np.min(v)) * speed_frac, float(np.min(a)) * acc_frac


def build_guess(legs: list[np.ndarray], yaws: list[float], yaw0: float, n_nodes: int, cfg: ScpConfig,
                speed_frac: float = 0.9, acc_frac: float = 0.5) -> tuple[np.ndarray, np.ndarray]:
    """Guess (X (N, 14), U (N, 7)) for legs (each a polyline from rest to rest) with the heading
    turning from `yaw0` to `yaws[i]` over leg i; the legs share the node budget evenly."""
    vp = cfg.vehicle
    n_legs = len(legs)
    per = (n_nodes - 1) // n_legs
    counts = [per] * n_legs
    counts[-1] += (n_nodes - 1) - per * n_legs
    P, V, A, S, YAW = [], [], [], [], []
    yaw_prev = yaw0
    for leg, n_int, yaw_end in zip(legs, counts, yaws):
        v_leg, a_leg = leg_limits(leg, cfg, speed_frac, acc_frac)
        p, v, a, T = leg_samples(leg, n_int, v_leg, a_leg)
        turn = wrap_angle(yaw_end - yaw_prev)
        if len(P):
            p, v, a = p[1:], v[1:], a[1:]
            lam = np.linspace(0, 1, n_int + 1)[1:]
        else:
            lam = np.linspace(0, 1, n_int + 1)
        P.append(p)
        V.append(v)
        A.append(a)
        YAW.append(yaw_prev + turn * (lam - np.sin(2 * math.pi * lam) / (2 * math.pi)))
        # s = dt/dtau for this leg's intervals: T spread over n_int intervals of 1/(N-1)
        S.append(np.full(len(lam), T * (n_nodes - 1) / n_int))
        yaw_prev = yaw_prev + turn
    p, v, a = np.concatenate(P), np.concatenate(V), np.concatenate(A)
    yaw = np.concatenate(YAW)
    s = np.concatenate(S)
    # node between two legs: average dilation
    idx = np.cumsum(counts)[:-1]
    for i in idx:
        s[i] = 0.5 * (s[i] + s[min(i + 1, len(s) - 1)])
    N = n_nodes
    thrust = vp.mass_kg * (a - vp.g_W)
    fz = np.linalg.norm(thrust, axis=1)
    zb = thrust / fz[:, None]
    xc = np.stack([np.cos(yaw), np.sin(yaw), np.zeros(N)], 1)
    yb = np.cross(zb, xc)
    yb /= np.linalg.norm(yb, axis=1, keepdims=True)
    xb = np.cross(yb, zb)
    q = quat_from_rot(np.stack([xb, yb, zb], -1))
    for k in range(1, N):
        if np.dot(q[k], q[k - 1]) < 0:
            q[k] = -q[k]
    dtau = 1.0 / (N - 1)
    t = np.concatenate([[0.0], np.cumsum(dtau * 0.5 * (s[:-1] + s[1:]))])
    # body rates from finite differences of q: w = 2 q* (x) dq/dt
    dq = np.gradient(q, t, axis=0)
    w = 2 * _quat_mul(_quat_conj(q), dq)[:, 1:]
    w[0] = w[-1] = 0.0
    w = np.clip(w, -np.asarray(cfg.omega_max_rad_s), np.asarray(cfg.omega_max_rad_s))
    wdot = np.gradient(w, t, axis=0)
    J = vp.J
    M = wdot * J + np.cross(w, w * J)
    M = np.clip(M, -np.asarray(cfg.torque_max_n_m), np.asarray(cfg.torque_max_n_m))
    M[0] = M[-1] = 0.0
    X = np.zeros((N, NX))
    X[:, 0:3], X[:, 3:6], X[:, IQ], X[:, 10:13], X[:, 13] = p, v, q, w, t
    U = np.zeros((N, NU))
    U[:, 2] = np.clip(fz, cfg.thrust_min_n, cfg.thrust_max_n)
    U[[0, -1], 2] = vp.hover_thrust_n
    U[:, 3:6] = M
    U[:, 6] = s
    return X, U


def _quat_conj(q: np.ndarray) -> np.ndarray:
    return q * np.array([1.0, -1.0, -1.0, -1.0])


def _quat_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    aw, ax, ay, az = np.moveaxis(a, -1, 0)
    bw, bx, by, bz = np.moveaxis(b, -1, 0)
    return np.stack([aw * bw - ax * bx - ay * by - az * bz, aw * bx + ax * bw + ay * bz - az * by,
                     aw * by - ax * bz + ay * bw + az * bx, aw * bz + ax * by - ay * bx + az * bw], -1)
