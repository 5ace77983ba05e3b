"""Vehicle physics: point mass and 6-DoF rigid body. Pure: numpy and math only, no clock, no I/O.

State layout (one flat float64 vector of 13, the same for both models)::

    x = [p_W (3) [m], v_W (3) [m/s], q_BW (4) [-] w,x,y,z body FLU -> world ENU, w_B (3) [rad/s]]

Rigid body (the paper's model, without the time-dilation state)::

    p' = v
    v' = R(q) [0, 0, T]/m - g e3 - (c/m) (v - wind_W)
    q' = 1/2 q * [0, w]
    w' = J^-1 (M_B - w x J w)

integrated with classic RK4 at the caller's fixed step (>= 200 Hz); the quaternion is renormalised
after every step. Ground contact: the world floor is z = 0. The vehicle never sinks below it, and
while it touches it without enough thrust to lift off it is at rest (v = 0, w = 0, level, yaw kept).

Point mass: position, velocity, bounded acceleration and speed. Its attitude is not integrated but
derived from the commanded thrust direction (a_cmd + g e3) and the yaw, so telemetry stays sensible;
w_B is the finite-difference rate of that attitude.

Inner loops run scalar Python floats on purpose: for a 13-element state a numpy call costs more than
the arithmetic it wraps (measured on this 2-core machine: one RK4 step ~10 us scalar vs ~125 us
written with numpy arrays).
Integration functions take a state and return a new state; they never modify their input.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import Enum

import numpy as np

from protocol.errors import ConfigError
from protocol.geometry import quat_from_yaw, yaw_of_quat

GRAVITY_M_S2 = 9.80665  # [m/s^2] standard gravity

STATE_SIZE = 13
P = slice(0, 3)  # position [m] world ENU
V = slice(3, 6)  # velocity [m/s] world ENU
Q = slice(6, 10)  # attitude q_BW [-] scalar first
W = slice(10, 13)  # body rates [rad/s] body FLU

GROUND_Z_M = 0.0  # [m] height of the world floor


class VehicleModel(Enum):
    """Which physics the autopilot embeds."""

    POINT_MASS = "point_mass"
    RIGID_BODY_6DOF = "rigid_body_6dof"


@dataclass(frozen=True, slots=True)
class VehicleParams:
    """Physical vehicle parameters (x500 class by default, as in the benchmark)."""

    mass_kg: float = 2.08  # [kg]
    inertia_kg_m2: tuple[float, float, float] = (0.02, 0.02, 0.04)  # [kg m^2] diag(Jxx, Jyy, Jzz)
    thrust_max_n: float = 2.0 * 2.08 * GRAVITY_M_S2  # [N] collective thrust limit (2 x weight)
    moment_max_n_m: tuple[float, float, float] = (4.0, 4.0, 0.6)  # [N m] per body axis
    rate_max_rad_s: float = 10.0  # [rad/s] body-rate limit the controller respects
    drag_n_s_m: float = 0.0  # [N s/m] linear drag coefficient; 0 = no drag (default)
    accel_max_m_s2: float = 8.0  # [m/s^2] point mass: acceleration limit
    speed_max_m_s: float = 15.0  # [m/s] point mass: speed limit

    def __post_init__(self) -> None:
        if not self.mass_kg > 0.0:
            raise ConfigError(f"vehicle.mass_kg: must be > 0, got {self.mass_kg}")
        if len(self.inertia_kg_m2) != 3 or not all(j > 0.0 for j in self.inertia_kg_m2):
            raise ConfigError(f"vehicle.inertia_kg_m2: three values > 0, got {self.inertia_kg_m2}")
        if not self.thrust_max_n > self.mass_kg * GRAVITY_M_S2:
            raise ConfigError(
                f"vehicle.thrust_max_n: must exceed the weight {self.mass_kg * GRAVITY_M_S2:.2f} N,"
                f" got {self.thrust_max_n}"
            )
        if len(self.moment_max_n_m) != 3 or not all(m > 0.0 for m in self.moment_max_n_m):
            raise ConfigError(f"vehicle.moment_max_n_m: three values > 0, got {self.moment_max_n_m}")
        if not 0.0 < self.rate_max_rad_s <= 50.0:
            raise ConfigError(f"vehicle.rate_max_rad_s: must be in (0, 50], got {self.rate_max_rad_s}")
        if not self.drag_n_s_m >= 0.0:
            raise ConfigError(f"vehicle.drag_n_s_m: must be >= 0, got {self.drag_n_s_m}")
        if not self.accel_max_m_s2 > 0.0:
            raise ConfigError(f"vehicle.accel_max_m_s2: must be > 0, got {self.accel_max_m_s2}")
        if not self.speed_max_m_s > 0.0:
            raise ConfigError(f"vehicle.speed_max_m_s: must be > 0, got {self.speed_max_m_s}")

    @property
    def hover_thrust_n(self) -> float:
        """Thrust that balances gravity [N]."""
        return self.mass_kg * GRAVITY_M_S2


def make_state(p_W=(0.0, 0.0, 0.0), v_W=(0.0, 0.0, 0.0), q_BW=(1.0, 0.0, 0.0, 0.0), w_B=(0.0, 0.0, 0.0)) -> np.ndarray:
    """A state vector from its parts (the quaternion is normalised)."""
    x = np.empty(STATE_SIZE)
    x[P] = p_W
    x[V] = v_W
    q = np.asarray(q_BW, dtype=float)
    x[Q] = q / np.linalg.norm(q)
    x[W] = w_B
    return x


def rotate(q, v) -> tuple[float, float, float]:
    """R(q) v for a unit quaternion q (body -> world)."""
    w, x, y, z = q
    vx, vy, vz = v
    # t = 2 q_vec x v; v' = v + w t + q_vec x t
    tx = 2.0 * (y * vz - z * vy)
    ty = 2.0 * (z * vx - x * vz)
    tz = 2.0 * (x * vy - y * vx)
    return (vx + w * tx + (y * tz - z * ty), vy + w * ty + (z * tx - x * tz), vz + w * tz + (x * ty - y * tx))


def shortest_rotation_vector(q_from, q_to) -> tuple[float, float, float]:
    """2 vec(q_from^-1 q_to), sign-fixed to the short way round: for small rotations the
    rotation vector [rad] (body frame of q_from) that carries q_from into q_to."""
    w0, x0, y0, z0 = q_from
    w1, x1, y1, z1 = q_to
    dw = w0 * w1 + x0 * x1 + y0 * y1 + z0 * z1
    dx = w0 * x1 - x0 * w1 - y0 * z1 + z0 * y1
    dy = w0 * y1 + x0 * z1 - y0 * w1 - z0 * x1
    dz = w0 * z1 - x0 * y1 + y0 * x1 - z0 * w1
    s = 2.0 if dw >= 0.0 else -2.0
    return s * dx, s * dy, s * dz


def body_z(q) -> tuple[float, float, float]:
    """Third column of R(q): the body z (thrust) axis in the world frame."""
    w, x, y, z = q
    return (2.0 * (x * z + w * y), 2.0 * (y * z - w * x), 1.0 - 2.0 * (x * x + y * y))


def _deriv(s, T, Mx, My, Mz, m, Jx, Jy, Jz, c_m, wind):
    """Time derivative of the rigid-body state `s` (a 13-tuple) for constant inputs."""
    vx, vy, vz = s[3], s[4], s[5]
    qw, qx, qy, qz = s[6], s[7], s[8], s[9]
    wx, wy, wz = s[10], s[11], s[12]
    a = T / m
    ax = a * 2.0 * (qx * qz + qw * qy) - c_m * (vx - wind[0])
    ay = a * 2.0 * (qy * qz - qw * qx) - c_m * (vy - wind[1])
    az = a * (1.0 - 2.0 * (qx * qx + qy * qy)) - GRAVITY_M_S2 - c_m * (vz - wind[2])
    dqw = 0.5 * (-qx * wx - qy * wy - qz * wz)
    dqx = 0.5 * (qw * wx + qy * wz - qz * wy)
    dqy = 0.5 * (qw * wy - qx * wz + qz * wx)
    dqz = 0.5 * (qw * wz + qx * wy - qy * wx)
    # w x J w
    hx, hy, hz = Jx * wx, Jy * wy, Jz * wz
    dwx = (Mx - (wy * hz - wz * hy)) / Jx
    dwy = (My - (wz * hx - wx * hz)) / Jy
    dwz = (Mz - (wx * hy - wy * hx)) / Jz
    return (vx, vy, vz, ax, ay, az, dqw, dqx, dqy, dqz, dwx, dwy, dwz)


def _axpy(s, k, h):
    return [si + h * ki for si, ki in zip(s, k)]


def _ground_contact(out: list, thrust_up_n: float, weight_n: float) -> None:
    """Apply the floor to a state list in place (the list is the step's own new state)."""
    if out[2] > GROUND_Z_M:
        return
    out[2] = GROUND_Z_M
    if out[5] < 0.0:
        out[5] = 0.0
    if thrust_up_n <= weight_n:
        # Resting on the floor: no motion, level attitude, yaw kept.
        yaw = yaw_of_quat(out[6:10])
        out[3] = out[4] = out[5] = 0.0
        out[6], out[7], out[8], out[9] = quat_from_yaw(yaw)
        out[10] = out[11] = out[12] = 0.0


def step_rigid_body(
    x: np.ndarray, thrust_n: float, moment_B, dt_s: float, params: VehicleParams, wind_W=(0.0, 0.0, 0.0)
) -> np.ndarray:
    """One RK4 step of the 6-DoF rigid body; returns the new state.

    `thrust_n` is clipped to [0, thrust_max_n] and `moment_B` per axis to moment_max_n_m (the
    actuators cannot do more). Inputs are held constant over the step (zero-order hold).
    """
    s = tuple(x.tolist())
    return np.array(_rk4_list(s, thrust_n, moment_B, dt_s, params, wind_W))


def _rk4_list(s, thrust_n: float, moment_B, dt_s: float, params: VehicleParams, wind_W) -> list:
    """RK4 on a 13-sequence; returns the new state as a list (floor applied, q renormalised)."""
    T = min(max(float(thrust_n), 0.0), params.thrust_max_n)
    mmx, mmy, mmz = params.moment_max_n_m
    Mx = min(max(float(moment_B[0]), -mmx), mmx)
    My = min(max(float(moment_B[1]), -mmy), mmy)
    Mz = min(max(float(moment_B[2]), -mmz), mmz)
    m = params.mass_kg
    Jx, Jy, Jz = params.inertia_kg_m2
    c_m = params.drag_n_s_m / m
    wind = (float(wind_W[0]), float(wind_W[1]), float(wind_W[2]))
    h = dt_s
    k1 = _deriv(s, T, Mx, My, Mz, m, Jx, Jy, Jz, c_m, wind)
    k2 = _deriv(_axpy(s, k1, 0.5 * h), T, Mx, My, Mz, m, Jx, Jy, Jz, c_m, wind)
    k3 = _deriv(_axpy(s, k2, 0.5 * h), T, Mx, My, Mz, m, Jx, Jy, Jz, c_m, wind)
    k4 = _deriv(_axpy(s, k3, h), T, Mx, My, Mz, m, Jx, Jy, Jz, c_m, wind)
    h6 = h / 6.0
    out = [si + h6 * (a + 2.0 * b + 2.0 * c + d) for si, a, b, c, d in zip(s, k1, k2, k3, k4)]
    n = math.sqrt(out[6] * out[6] + out[7] * out[7] + out[8] * out[8] + out[9] * out[9])
    out[6] /= n
    out[7] /= n
    out[8] /= n
    out[9] /= n
    bz = 1.0 - 2.0 * (out[7] * out[7] + out[8] * out[8])
    _ground_contact(out, T * bz, m * GRAVITY_M_S2)
    return out


def attitude_from_accel(a_W, yaw_rad: float) -> tuple[float, float, float, float]:
    """q_BW whose body z is along the specific force a_W + g e3 and whose heading is yaw_rad.

    Geometric construction: b3 = f/|f|, b2 = b3 x b1c / |.|, b1 = b2 x b3 with
    b1c = (cos yaw, sin yaw, 0). Falls back to level when the specific force is ~0 or vertical
    with b1c degenerate.
    """
    fx, fy, fz = float(a_W[0]), float(a_W[1]), float(a_W[2]) + GRAVITY_M_S2
    n = math.sqrt(fx * fx + fy * fy + fz * fz)
    if n < 1e-6:
        return quat_from_yaw(yaw_rad)
    b3 = (fx / n, fy / n, fz / n)
    return _quat_from_b3_yaw(b3, yaw_rad)


def _quat_from_b3_yaw(b3, yaw_rad: float) -> tuple[float, float, float, float]:
    c1 = (math.cos(yaw_rad), math.sin(yaw_rad), 0.0)
    b2 = (b3[1] * c1[2] - b3[2] * c1[1], b3[2] * c1[0] - b3[0] * c1[2], b3[0] * c1[1] - b3[1] * c1[0])
    n2 = math.sqrt(b2[0] ** 2 + b2[1] ** 2 + b2[2] ** 2)
    if n2 < 1e-6:  # thrust axis horizontal along the heading: keep a level body
        return quat_from_yaw(yaw_rad)
    b2 = (b2[0] / n2, b2[1] / n2, b2[2] / n2)
    b1 = (b2[1] * b3[2] - b2[2] * b3[1], b2[2] * b3[0] - b2[0] * b3[2], b2[0] * b3[1] - b2[1] * b3[0])
    return quat_from_rotation(b1, b2, b3)


def quat_from_rotation(c1, c2, c3) -> tuple[float, float, float, float]:
    """Unit quaternion (w >= 0) of the rotation matrix with columns c1, c2, c3 (Shepperd)."""
    r00, r10, r20 = c1
    r01, r11, r21 = c2
    r02, r12, r22 = c3
    tr = r00 + r11 + r22
    if tr > 0.0:
        s = math.sqrt(tr + 1.0) * 2.0
        w, x, y, z = 0.25 * s, (r21 - r12) / s, (r02 - r20) / s, (r10 - r01) / s
    elif r00 > r11 and r00 > r22:
        s = math.sqrt(1.0 + r00 - r11 - r22) * 2.0
        w, x, y, z = (r21 - r12) / s, 0.25 * s, (r01 + r10) / s, (r02 + r20) / s
    elif r11 > r22:
        s = math.sqrt(1.0 + r11 - r00 - r22) * 2.0
        w, x, y, z = (r02 - r20) / s, (r01 + r10) / s, 0.25 * s, (r12 + r21) / s
    else:
        s = math.sqrt(1.0 + r22 - r00 - r11) * 2.0
        w, x, y, z = (r10 - r01) / s, (r02 + r20) / s, (r12 + r21) / s, 0.25 * s
    n = math.sqrt(w * w + x * x + y * y + z * z)
    if w < 0.0:
        n = -n
    return (w / n, x / n, y / n, z / n)


def step_point_mass(
    x: np.ndarray, a_cmd_W, yaw_rad: float, dt_s: float, params: VehicleParams, wind_W=(0.0, 0.0, 0.0)
) -> np.ndarray:
    """One step of the point-mass model; returns the new state.

    The commanded acceleration is clipped to accel_max_m_s2 (and to the thrust limit), drag acts
    on the air-relative velocity, speed is clipped to speed_max_m_s. Exact for constant
    acceleration over the step. Attitude follows the thrust direction and yaw.
    """
    s = x.tolist()
    return np.array(_point_mass_list(s, a_cmd_W, yaw_rad, dt_s, params, wind_W))


def _point_mass_list(s: list, a_cmd_W, yaw_rad: float, dt_s: float, params: VehicleParams, wind_W) -> list:
    ax, ay, az = float(a_cmd_W[0]), float(a_cmd_W[1]), float(a_cmd_W[2])
    amax = params.accel_max_m_s2
    n = math.sqrt(ax * ax + ay * ay + az * az)
    if n > amax:
        ax, ay, az = ax * amax / n, ay * amax / n, az * amax / n
    # The rotors cannot pull down: specific force along world z is at least -g when level.
    az = max(az, -GRAVITY_M_S2)
    c_m = params.drag_n_s_m / params.mass_kg
    vx, vy, vz = s[3], s[4], s[5]
    ax_t = ax - c_m * (vx - float(wind_W[0]))
    ay_t = ay - c_m * (vy - float(wind_W[1]))
    az_t = az - c_m * (vz - float(wind_W[2]))
    h = dt_s
    nvx, nvy, nvz = vx + ax_t * h, vy + ay_t * h, vz + az_t * h
    sp = math.sqrt(nvx * nvx + nvy * nvy + nvz * nvz)
    if sp > params.speed_max_m_s:
        k = params.speed_max_m_s / sp
        nvx, nvy, nvz = nvx * k, nvy * k, nvz * k
    out = [s[0] + 0.5 * (vx + nvx) * h, s[1] + 0.5 * (vy + nvy) * h, s[2] + 0.5 * (vz + nvz) * h, nvx, nvy, nvz]
    q_old = (s[6], s[7], s[8], s[9])
    q_new = attitude_from_accel((ax, ay, az), yaw_rad)
    out.extend(q_new)
    # Body rate that carries q_old into q_new over the step: w = 2 vec(q_old^-1 q_new) / h.
    rx, ry, rz = shortest_rotation_vector(q_old, q_new)
    out.extend((rx / h, ry / h, rz / h))
    thrust_up = params.mass_kg * (az + GRAVITY_M_S2)
    _ground_contact(out, thrust_up, params.mass_kg * GRAVITY_M_S2)
    return out


def at_rest_on_ground(x) -> bool:
    """True when the vehicle sits on the floor without moving (the floor model's rest state)."""
    return float(x[2]) <= GROUND_Z_M + 1e-9 and float(x[3]) == 0.0 and float(x[4]) == 0.0 and float(x[5]) == 0.0


@dataclass(frozen=True, slots=True)
class GustParams:
    """Wind as a mean plus a first-order Gauss-Markov gust per axis. Off by default.

    Wind acts through the linear drag only, so it needs `VehicleParams.drag_n_s_m > 0`.
    """

    mean_W_m_s: tuple[float, float, float] = (0.0, 0.0, 0.0)  # [m/s] world ENU
    sigma_m_s: float = 0.0  # [m/s] stationary standard deviation of each gust axis
    tau_s: float = 2.0  # [s] gust correlation time

    def __post_init__(self) -> None:
        if len(self.mean_W_m_s) != 3:
            raise ConfigError(f"gusts.mean_W_m_s: three values, got {self.mean_W_m_s}")
        if not self.sigma_m_s >= 0.0:
            raise ConfigError(f"gusts.sigma_m_s: must be >= 0, got {self.sigma_m_s}")
        if not self.tau_s > 0.0:
            raise ConfigError(f"gusts.tau_s: must be > 0, got {self.tau_s}")


def step_wind(wind_W, dt_s: float, gusts: GustParams, rng: np.random.Generator) -> np.ndarray:
    """Advance the wind one step (exact discretisation of the Gauss-Markov process)."""
    mean = np.asarray(gusts.mean_W_m_s, dtype=float)
    if gusts.sigma_m_s == 0.0:
        return mean.copy()
    phi = math.exp(-dt_s / gusts.tau_s)
    noise = rng.standard_normal(3) * (gusts.sigma_m_s * math.sqrt(1.0 - phi * phi))
    return mean + phi * (np.asarray(wind_W, dtype=float) - mean) + noise
