"""Initial guesses for a phase: a rest-to-rest smooth-trapezoid move along a collision-free polyline (pure).

Each leg (a polyline, e.g. an A* path, between two rests) is corner-cut (Chaikin) and flown with a
smooth trapezoid (sin^2 acceleration ramps up to a cruise) within the speed and thrust limits; the attitude
follows from differential flatness (body z along a - g, tilt capped, heading interpolated), the
body rates from finite differences of the attitude. The guess is near dynamically consistent and
near the boxes' clear space, which is what lets SCP converge in few iterations.
"""

from __future__ import annotations

import math

import numpy as np

from agents.planners.scp.config import ScpConfig
from agents.planners.scp.model import IFZ, IP, IQ, IS, IT, IV, IW, NU, NX, continuous_quaternions
from protocol.geometry import wrap_angle

_MIN_UP_THRUST_G = 0.3  # [g] least upward thrust of the guess's attitude (body z never below level)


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


def _min_jerk(sig: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Minimum-jerk progress 10 s^3 - 15 s^4 + 6 s^5 and its first two derivatives in s."""
    return (
        10 * sig**3 - 15 * sig**4 + 6 * sig**5,
        30 * sig**2 - 60 * sig**3 + 30 * sig**4,
        60 * sig - 180 * sig**2 + 120 * sig**3,
    )


def smooth_polyline(points_W: np.ndarray, passes: int = 2) -> np.ndarray:
    """Chaikin corner cutting (ends kept): a path without kinks, near the original polyline."""
    pts = np.asarray(points_W, float).reshape(-1, 3)
    for _ in range(passes):
        if len(pts) < 3:
            return pts
        a, b = pts[:-1], pts[1:]
        q = 0.75 * a + 0.25 * b
        r = 0.25 * a + 0.75 * b
        mid = np.stack([q, r], 1).reshape(-1, 3)[1:-1]
        pts = np.concatenate([pts[:1], mid, pts[-1:]], 0)
    return pts


def path_length_m(points_W: np.ndarray) -> float:
    """Length [m] of a polyline (0 for a single point)."""
    pts = np.asarray(points_W, float)
    return float(np.sum(np.linalg.norm(np.diff(pts, axis=0), axis=1))) if len(pts) > 1 else 0.0


def leg_limits(points_W: np.ndarray, cfg: ScpConfig, speed_frac: float, acc_frac: float) -> tuple[float, float]:
    """Speed and acceleration a polyline allows on every segment: the per-axis speed limit along
    the segment's direction, and the acceleration that the thrust limit leaves after gravity
    (accelerating and braking), both derated by the given fractions."""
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
    root = np.sqrt(np.maximum(ug**2 - g**2 + amax**2, 0.0))
    a = np.minimum(ug + root, -ug + root)
    return float(np.min(v)) * speed_frac, float(np.min(a)) * acc_frac


def smooth_trapezoid(length_m: float, v_max: float, a_max: float) -> tuple[float, float, float]:
    """(duration, ramp time, peak speed) of a rest-to-rest move whose acceleration ramps as
    a_max sin^2 (so it is continuous, and so is the attitude that flies it) up to a cruise."""
    if length_m <= 1e-9:
        return 0.5, 0.25, 0.0
    v = v_max
    t_r = 2.0 * v / a_max  # mean acceleration over a ramp is a_max / 2
    if v * t_r > length_m:  # no room to cruise
        v = math.sqrt(length_m * a_max / 2.0)
        t_r = 2.0 * v / a_max
    return 2.0 * t_r + (length_m - v * t_r) / v, t_r, v


def _progress(t: np.ndarray, T: float, t_r: float, v: float) -> tuple[np.ndarray, np.ndarray]:
    """Arc length and speed at times t of a smooth trapezoid."""
    t = np.clip(t, 0.0, T)

    def ramp(tau: np.ndarray) -> tuple[np.ndarray, np.ndarray]:  # from rest, sin^2 acceleration
        w = math.pi / t_r
        spd = v * (tau / t_r - np.sin(2 * w * tau) / (2 * math.pi))
        dist = v * (tau**2 / (2 * t_r) + (np.cos(2 * w * tau) - 1) / (4 * math.pi * w))
        return dist, spd

    d_r = v * t_r / 2.0
    L = 2 * d_r + v * (T - 2 * t_r)
    d1, s1 = ramp(np.minimum(t, t_r))
    d3, s3 = ramp(np.minimum(T - t, t_r))
    dist = np.where(t <= t_r, d1, np.where(t >= T - t_r, L - d3, d_r + v * (t - t_r)))
    spd = np.where(t <= t_r, s1, np.where(t >= T - t_r, s3, v))
    return dist, spd


def leg_at(points_W: np.ndarray, t: np.ndarray, T: float, t_r: float, v_pk: float) -> tuple[np.ndarray, np.ndarray]:
    """Positions and velocities along a polyline at times t of a smooth trapezoid (T, t_r, v_pk)
    stretched to last T (velocity along the local segment)."""
    pts = np.asarray(points_W, float).reshape(-1, 3)
    if len(pts) < 2 or v_pk <= 0.0:
        return np.repeat(pts[:1], len(t), 0), np.zeros((len(t), 3))
    seg = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    cum = np.concatenate([[0.0], np.cumsum(seg)])
    s, spd = _progress(t, T, t_r, v_pk)
    s = np.clip(s, 0.0, cum[-1])
    k = np.clip(np.searchsorted(cum, s, side="right") - 1, 0, len(pts) - 2)
    d = np.diff(pts, axis=0)
    u = d / np.maximum(seg, 1e-12)[:, None]
    frac = (s - cum[k]) / np.maximum(seg[k], 1e-12)
    return pts[k] + frac[:, None] * d[k], u[k] * spd[:, None]


def build_guess(
    legs: list[np.ndarray],
    yaws: list[float],
    yaw0: float,
    n_nodes: int,
    cfg: ScpConfig,
    speed_frac: float = 1.0,
    acc_frac: float = 1.3,
    max_tilt_rad: float = 0.8,
) -> tuple[np.ndarray, np.ndarray]:
    """Guess (X (N, 14), U (N, 7)) for legs (each a polyline from rest to rest) with the heading
    turning from `yaw0` to `yaws[i]` over leg i; the legs share the node budget evenly.

    The ramps peak at `acc_frac` of the thrust's acceleration limit, so they average 0.65 of it: a
    guess about as fast as the optimum. Over the benchmark's 42 clusters, a slower guess (peak 0.6,
    cruise 0.9 v_max) took 33 SCP iterations per assignment against 24 and ended 3 % slower, as the
    first steps towards the optimum, taken against a far-off linearisation, went astray; peaks of
    1.6 and more left some phases unconverged."""
    vp = cfg.vehicle
    legs = [smooth_polyline(leg) for leg in legs]
    profiles = []
    for leg in legs:
        v_leg, a_leg = leg_limits(leg, cfg, speed_frac, acc_frac)
        profiles.append(smooth_trapezoid(path_length_m(leg), v_leg, a_leg))
    s, bounds, t = _node_times(n_nodes, [p[0] for p in profiles])
    p, v, yaw = _along_legs(legs, profiles, bounds, t, yaws, yaw0)
    q, w, fz = _flat_attitude(v, t, yaw, cfg, max_tilt_rad)
    X = np.zeros((n_nodes, NX))
    X[:, IP], X[:, IV], X[:, IQ], X[:, IW], X[:, IT] = p, v, q, w, t
    U = np.zeros((n_nodes, NU))
    U[:, IFZ] = np.clip(fz, cfg.thrust_min_n, cfg.thrust_max_n)
    U[[0, -1], IFZ] = vp.hover_thrust_n
    U[:, IS] = s
    return X, U


def _node_times(N: int, durations: list[float]) -> tuple[np.ndarray, list[tuple[int, int]], np.ndarray]:
    """The legs' share of the N nodes (even, the remainder to the last), the dilation per node
    (constant on each leg, averaged at the joints) and the node times it gives:
    (s (N,), node range (first, last) of each leg, t (N,))."""
    n_legs = len(durations)
    per = (N - 1) // n_legs
    counts = [per] * n_legs
    counts[-1] += (N - 1) - per * n_legs
    s = np.empty(N)
    k0 = 0
    bounds = []
    for n_int, T in zip(counts, durations):
        s[k0 : k0 + n_int + 1] = T * (N - 1) / n_int
        bounds.append((k0, k0 + n_int))
        k0 += n_int
    for (a, b), (c, d) in zip(bounds[:-1], bounds[1:]):
        s[b] = 0.5 * (s[b - 1] + s[b + 1])
    dtau = 1.0 / (N - 1)
    t = np.concatenate([[0.0], np.cumsum(dtau * 0.5 * (s[:-1] + s[1:]))])
    return s, bounds, t


def _along_legs(
    legs: list[np.ndarray],
    profiles: list[tuple[float, float, float]],
    bounds: list[tuple[int, int]],
    t: np.ndarray,
    yaws: list[float],
    yaw0: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Positions, velocities (N, 3) and headings (N,) at the node times: each leg flown on its
    smooth trapezoid, the heading turning the short way to the leg's yaw (minimum jerk)."""
    N = len(t)
    p = np.zeros((N, 3))
    v = np.zeros((N, 3))
    yaw = np.zeros(N)
    yaw_prev = yaw0
    for (a, b), leg, yaw_end, (T0, t_r, v_pk) in zip(bounds, legs, yaws, profiles):
        T = t[b] - t[a]  # the FOH node times stretch the leg slightly: follow them
        sig = (t[a : b + 1] - t[a]) / T
        p[a : b + 1], v[a : b + 1] = leg_at(leg, sig * T0, T0, t_r, v_pk)
        v[a : b + 1] *= T0 / T
        turn = wrap_angle(yaw_end - yaw_prev)
        yaw[a : b + 1] = yaw_prev + turn * _min_jerk(sig)[0]
        yaw_prev += turn
    return p, v, yaw


def _flat_attitude(
    v: np.ndarray, t: np.ndarray, yaw: np.ndarray, cfg: ScpConfig, max_tilt_rad: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Attitude (N, 4), body rates (N, 3) and thrust (N,) that fly the velocities v at the node
    times t with the headings yaw, by differential flatness: body z along a - g, tilt capped."""
    vp = cfg.vehicle
    N = len(t)
    acc = np.asarray(np.gradient(v, t, axis=0))  # one axis: one array (asarray: for the type checker)
    acc[0] = acc[-1] = 0.0
    thrust = vp.mass_kg * (acc - vp.g_W)
    # Ramps peaking above the limit ask a steep descent for more than free fall: keep the guess's
    # thrust pointing up (an upside-down node is far outside where the linearisation holds).
    thrust[:, 2] = np.maximum(thrust[:, 2], _MIN_UP_THRUST_G * vp.mass_kg * vp.gravity_m_s2)
    horiz = np.linalg.norm(thrust[:, :2], axis=1)
    cap = thrust[:, 2] * math.tan(max_tilt_rad)
    scale = np.where(horiz > cap, cap / np.maximum(horiz, 1e-9), 1.0)
    thrust[:, :2] *= scale[:, None]
    fz = np.linalg.norm(thrust, axis=1)
    zb = thrust / fz[:, None]
    xc = np.stack([np.cos(yaw), np.sin(yaw), np.zeros(N)], 1)
    yb = np.cross(zb, xc)
    yb /= np.linalg.norm(yb, axis=1, keepdims=True)
    xb = np.cross(yb, zb)
    q = continuous_quaternions(quat_from_rot(np.stack([xb, yb, zb], -1)))
    # body rates from finite differences of q: w = 2 q* (x) dq/dt; moments left at zero
    dq = np.gradient(q, t, axis=0)
    w = 2 * _quat_mul(_quat_conj(q), dq)[:, 1:]
    w[0] = w[-1] = 0.0
    w = np.clip(w, -np.asarray(cfg.omega_max_rad_s), np.asarray(cfg.omega_max_rad_s))
    return q, w, fz


def _quat_conj(q: np.ndarray) -> np.ndarray:
    return q * np.array([1.0, -1.0, -1.0, -1.0])


def _quat_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    aw, ax, ay, az = np.moveaxis(a, -1, 0)
    bw, bx, by, bz = np.moveaxis(b, -1, 0)
    return np.stack(
        [
            aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
        ],
        -1,
    )
