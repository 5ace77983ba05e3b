"""Cascaded geometric multicopter controller. Pure: numpy/math only, no clock, no I/O.

    setpoint (p, v, a, yaw, yaw rate) --position P--> velocity setpoint --velocity PI + a_ff-->
    desired acceleration --(+ g e3) x m--> desired thrust vector --b3_d, yaw--> desired attitude
    --quaternion error P + yaw-rate ff--> body-rate setpoint --rate P + gyroscopic term--> moments

The structure follows PX4 (mc_pos_control, mc_att_control, mc_rate_control) with the attitude
built geometrically (b3 along the thrust vector, b1 from the heading) as in Lee et al.

Setpoints are per axis: a NaN component is "not given" (a MAVLink type-mask ignore bit).
Between setpoints the caller propagates the last one forward with its velocity and acceleration
(`propagate`), so tracking does not depend on how often setpoints arrive.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from protocol.errors import ConfigError
from protocol.geometry import yaw_of_quat
from sim.autopilot.dynamics import (
    GRAVITY_M_S2,
    VehicleParams,
    _quat_from_b3_yaw,
    body_z,
    rotate,
    shortest_rotation_vector,
)

NAN = float("nan")
NAN3 = (NAN, NAN, NAN)


def _isnan(x: float) -> bool:
    return x != x


@dataclass(frozen=True, slots=True)
class TrajectorySetpoint:
    """The autopilot's setpoint, world frame (ENU), decoded from SET_POSITION_TARGET_LOCAL_NED or
    made by a flight mode; named after PX4's uORB trajectory_setpoint, which carries the same.
    NaN components are not given (the agents' side of MAVLink is agents/vehicle/setpoint.py).

    `yaw_rad` NaN and `yaw_rate_rad_s` NaN together mean "keep the current heading command".
    """

    t_s: float  # [s] sim time at which the values hold (arrival time of the MAVLink message)
    p_W: tuple[float, float, float] = NAN3  # [m] position
    v_W: tuple[float, float, float] = NAN3  # [m/s] velocity
    a_W: tuple[float, float, float] = NAN3  # [m/s^2] acceleration (feed-forward)
    yaw_rad: float = NAN  # [rad] ENU heading (0 = east, counter-clockwise)
    yaw_rate_rad_s: float = NAN  # [rad/s] about world up
    j_W: tuple[float, float, float] = NAN3  # [m/s^3] jerk, estimated by the receiver (not sent)
    j_horizon_s: float = 0.0  # [s] how long the jerk is extrapolated (then a stays constant)

    def same_motion(self, other: TrajectorySetpoint) -> bool:
        """True if p, v and a are identical (NaN equals NaN): a repeat of the same sample."""
        for a, b in ((self.p_W, other.p_W), (self.v_W, other.v_W), (self.a_W, other.a_W)):
            for x, y in zip(a, b):
                if not (x == y or (_isnan(x) and _isnan(y))):
                    return False
        return True


def propagate(sp: TrajectorySetpoint, t_s: float, horizon_s: float) -> TrajectorySetpoint:
    """The setpoint carried forward to `t_s` with its own velocity, acceleration and jerk.

    Per axis where the terms are given, with dt = t_s - sp.t_s clipped to [0, horizon_s]:
    p(t) = p + v dt + a dt^2/2 + j dt^3/6, v(t) = v + a dt + j dt^2/2, a(t) = a + j dt,
    yaw(t) = yaw + yaw_rate dt. The jerk acts only for the first `sp.j_horizon_s`; after that
    the acceleration it reached stays constant (a lost stream must not extrapolate cubically).
    """
    dt = min(max(t_s - sp.t_s, 0.0), horizon_s)
    if dt == 0.0:
        return sp
    p, v, a, j = sp.p_W, sp.v_W, sp.a_W, sp.j_W
    tj = min(dt, sp.j_horizon_s)  # jerk phase
    tc = dt - tj  # constant-acceleration phase after it
    np_ = []
    nv = []
    na = []
    for i in range(3):
        pi, vi, ai, ji = p[i], v[i], a[i], j[i]
        vi0 = 0.0 if _isnan(vi) else vi
        ai0 = 0.0 if _isnan(ai) else ai
        ji0 = 0.0 if _isnan(ji) else ji
        # end of the jerk phase
        a1 = ai0 + ji0 * tj
        v1 = vi0 + ai0 * tj + 0.5 * ji0 * tj * tj
        d1 = vi0 * tj + 0.5 * ai0 * tj * tj + ji0 * tj * tj * tj / 6.0
        np_.append(pi if _isnan(pi) else pi + d1 + v1 * tc + 0.5 * a1 * tc * tc)
        nv.append(vi if _isnan(vi) else v1 - vi0 + vi + a1 * tc)
        na.append(ai if _isnan(ai) else a1)
    yaw = sp.yaw_rad
    if not _isnan(yaw) and not _isnan(sp.yaw_rate_rad_s):
        yaw = yaw + sp.yaw_rate_rad_s * dt
    jerk_left = sp.j_horizon_s - tj
    return TrajectorySetpoint(
        t_s=t_s,
        p_W=(np_[0], np_[1], np_[2]),
        v_W=(nv[0], nv[1], nv[2]),
        a_W=(na[0], na[1], na[2]),
        yaw_rad=yaw,
        yaw_rate_rad_s=sp.yaw_rate_rad_s,
        j_W=j if jerk_left > 0.0 else NAN3,
        j_horizon_s=max(jerk_left, 0.0),
    )


def carry_forward(
    sp: TrajectorySetpoint, t_s: float, carry_s: float, horizon_s: float, brake_m_s2: float
) -> TrajectorySetpoint:
    """The setpoint as tracked `t_s - sp.t_s` after it arrived with no newer one: `propagate`d for
    up to `carry_s` (a late sample, or a sparse stream), then brought to rest along its velocity
    at `brake_m_s2`: a stream that stalls in a manoeuvre (its sender starved of CPU) must not send
    the vehicle on at speed, e.g. through a braking the stream had not begun yet.

    After the carry, with u = |v| there and n = v / u, for e seconds more (up to u / b):
    p = p_c + n (u e - b e^2 / 2), v = n (u - b e), a = -b n; at rest afterwards. Axes without a
    velocity (NaN) are propagated as before."""
    dt = t_s - sp.t_s
    if dt <= carry_s:
        return propagate(sp, t_s, horizon_s)
    c = propagate(sp, sp.t_s + carry_s, horizon_s)
    if any(_isnan(x) for x in c.v_W) or any(_isnan(x) for x in c.p_W):
        return propagate(sp, t_s, horizon_s)
    u = math.sqrt(sum(x * x for x in c.v_W))
    e = min(dt - carry_s, u / brake_m_s2)
    if u < 1e-9:
        return TrajectorySetpoint(
            t_s=t_s,
            p_W=c.p_W,
            v_W=(0.0, 0.0, 0.0),
            a_W=(0.0, 0.0, 0.0),
            yaw_rad=c.yaw_rad,
            yaw_rate_rad_s=c.yaw_rate_rad_s,
        )
    nx, ny, nz = (x / u for x in c.v_W)
    moving = dt - carry_s < u / brake_m_s2
    s = u * e - 0.5 * brake_m_s2 * e * e
    v = u - brake_m_s2 * e
    a_W = (-brake_m_s2 * nx, -brake_m_s2 * ny, -brake_m_s2 * nz) if moving else (0.0, 0.0, 0.0)
    return TrajectorySetpoint(
        t_s=t_s,
        p_W=(c.p_W[0] + nx * s, c.p_W[1] + ny * s, c.p_W[2] + nz * s),
        v_W=(nx * v, ny * v, nz * v),
        a_W=a_W,
        yaw_rad=c.yaw_rad,
        yaw_rate_rad_s=c.yaw_rate_rad_s,
    )


def estimate_jerk(prev: TrajectorySetpoint, new: TrajectorySetpoint, window_s: float, limit_m_s3: float) -> tuple:
    """Backward-difference jerk between two acceleration samples, per axis where both give an
    acceleration and they are at most `window_s` apart; clipped to +-limit_m_s3. NaN elsewhere.
    (The caller extrapolates it for about one sample interval: see TrajectorySetpoint.j_horizon_s.)"""
    dt = new.t_s - prev.t_s
    if not 0.0 < dt <= window_s:
        return NAN3
    out = []
    for a0, a1 in zip(prev.a_W, new.a_W):
        if _isnan(a0) or _isnan(a1):
            out.append(NAN)
        else:
            out.append(min(max((a1 - a0) / dt, -limit_m_s3), limit_m_s3))
    return (out[0], out[1], out[2])


@dataclass(frozen=True, slots=True)
class ControllerGains:
    """Gains and limits of the cascade (PX4 parameter names in comments where they exist)."""

    pos_p_xy: float = 2.0  # [1/s] MPC_XY_P
    pos_p_z: float = 2.0  # [1/s] MPC_Z_P
    vel_p_xy: float = 5.0  # [1/s] MPC_XY_VEL_P_ACC
    vel_p_z: float = 6.0  # [1/s] MPC_Z_VEL_P_ACC
    vel_i_xy: float = 1.0  # [1/s^2] MPC_XY_VEL_I_ACC
    vel_i_z: float = 2.0  # [1/s^2] MPC_Z_VEL_I_ACC
    vel_i_max_m_s2: float = 3.0  # [m/s^2] integrator clamp
    speed_hard_max_m_s: float = 15.0  # [m/s] absolute velocity-setpoint limit
    att_p_rp: float = 12.0  # [1/s] MC_ROLL_P / MC_PITCH_P
    att_p_yaw: float = 4.0  # [1/s] MC_YAW_P
    rate_p_rp: float = 40.0  # [1/s] rate-loop bandwidth roll/pitch (x J = moment gain)
    rate_p_yaw: float = 12.0  # [1/s] rate-loop bandwidth yaw
    yaw_rate_max_rad_s: float = 3.0  # [rad/s] MC_YAWRATE_MAX
    thrust_min_frac: float = 0.05  # [-] of thrust_max, keeps attitude authority in flight

    def __post_init__(self) -> None:
        for name in (
            "pos_p_xy",
            "pos_p_z",
            "vel_p_xy",
            "vel_p_z",
            "att_p_rp",
            "att_p_yaw",
            "rate_p_rp",
            "rate_p_yaw",
            "yaw_rate_max_rad_s",
            "speed_hard_max_m_s",
        ):
            value = getattr(self, name)
            if not (value > 0.0 and math.isfinite(value)):
                raise ConfigError(f"controller.{name}: must be > 0, got {value}")
        for name in ("vel_i_xy", "vel_i_z", "vel_i_max_m_s2"):
            value = getattr(self, name)
            if not (value >= 0.0 and math.isfinite(value)):
                raise ConfigError(f"controller.{name}: must be >= 0, got {value}")
        if not 0.0 <= self.thrust_min_frac < 0.5:
            raise ConfigError(f"controller.thrust_min_frac: must be in [0, 0.5), got {self.thrust_min_frac}")


@dataclass(frozen=True, slots=True)
class MotionLimits:
    """Limits that come from flight parameters (live values, changed through PARAM_SET)."""

    vel_max_xy_m_s: float = 8.0  # [m/s] MPC_XY_VEL_MAX: position-error -> velocity clamp
    vel_max_up_m_s: float = 3.0  # [m/s] MPC_Z_VEL_MAX_UP
    vel_max_dn_m_s: float = 1.5  # [m/s] MPC_Z_VEL_MAX_DN
    tilt_max_rad: float = math.radians(45.0)  # [rad] MPC_TILTMAX_AIR (PX4's default)


@dataclass(slots=True)
class PositionControl:
    """Position P -> velocity PI -> acceleration, with acceleration feed-forward. Holds the
    velocity integrator (the only memory of the outer loop)."""

    gains: ControllerGains
    vehicle: VehicleParams
    integ: list = field(default_factory=lambda: [0.0, 0.0, 0.0])

    def reset(self) -> None:
        self.integ[0] = self.integ[1] = self.integ[2] = 0.0

    def update(self, p, v, sp: TrajectorySetpoint, limits: MotionLimits, dt_s: float) -> tuple:
        """Desired acceleration a_W [m/s^2] (world ENU, gravity not included) for state (p, v)."""
        g = self.gains
        kp = (g.pos_p_xy, g.pos_p_xy, g.pos_p_z)
        corr = [0.0, 0.0, 0.0]
        for i in range(3):
            pi = sp.p_W[i]
            if not _isnan(pi):
                corr[i] = kp[i] * (pi - p[i])
        # The feedback part alone is what the flight-speed parameters limit.
        cxy = math.hypot(corr[0], corr[1])
        if cxy > limits.vel_max_xy_m_s:
            k = limits.vel_max_xy_m_s / cxy
            corr[0] *= k
            corr[1] *= k
        corr[2] = min(max(corr[2], -limits.vel_max_dn_m_s), limits.vel_max_up_m_s)
        vsp = [0.0, 0.0, 0.0]
        for i in range(3):
            vff = sp.v_W[i]
            vsp[i] = corr[i] + (0.0 if _isnan(vff) else vff)
        hard = g.speed_hard_max_m_s
        vxy = math.hypot(vsp[0], vsp[1])
        if vxy > hard:
            vsp[0] *= hard / vxy
            vsp[1] *= hard / vxy
        vsp[2] = min(max(vsp[2], -hard), hard)

        kv = (g.vel_p_xy, g.vel_p_xy, g.vel_p_z)
        ki = (g.vel_i_xy, g.vel_i_xy, g.vel_i_z)
        acc = [0.0, 0.0, 0.0]
        ev = [vsp[i] - v[i] for i in range(3)]
        for i in range(3):
            aff = sp.a_W[i]
            acc[i] = (0.0 if _isnan(aff) else aff) + kv[i] * ev[i] + self.integ[i]

        # Limits: vertical first (thrust range), then tilt, then total thrust.
        m = self.vehicle.mass_kg
        t_max = self.vehicle.thrust_max_n
        az_max = t_max / m - GRAVITY_M_S2
        az_min = -0.8 * GRAVITY_M_S2
        saturated = [False, False, False]
        if acc[2] > az_max:
            acc[2], saturated[2] = az_max, True
        elif acc[2] < az_min:
            acc[2], saturated[2] = az_min, True
        axy_tilt = (acc[2] + GRAVITY_M_S2) * math.tan(limits.tilt_max_rad)
        axy_thrust_sq = (t_max / m) ** 2 - (acc[2] + GRAVITY_M_S2) ** 2
        axy_max = min(axy_tilt, math.sqrt(max(axy_thrust_sq, 0.0)))
        axy = math.hypot(acc[0], acc[1])
        if axy > axy_max:
            k = axy_max / axy
            acc[0] *= k
            acc[1] *= k
            saturated[0] = saturated[1] = True
        # Integrate only where the output is not saturated (anti-windup).
        imax = g.vel_i_max_m_s2
        for i in range(3):
            if not saturated[i]:
                self.integ[i] = min(max(self.integ[i] + ki[i] * ev[i] * dt_s, -imax), imax)
        return (acc[0], acc[1], acc[2])


def _rotate_inv(q, v) -> tuple[float, float, float]:
    """R(q)^T v: a world vector in the body frame."""
    w, x, y, z = q
    return rotate((w, -x, -y, -z), v)


@dataclass(slots=True)
class AttitudeControl:
    """Desired acceleration + heading -> collective thrust [N] and body moments [N m]."""

    gains: ControllerGains
    vehicle: VehicleParams

    def update(self, q, w, acc_W, yaw_sp_rad: float, yaw_rate_ff_rad_s: float, jerk_W=None) -> tuple:
        """Return (thrust_n, (Mx, My, Mz)) for attitude q (body->world) and body rates w.

        `jerk_W` [m/s^3] (optional, NaN = none) feeds forward the body rate that turns the thrust
        axis as fast as the reference acceleration turns: w_ff = b3 x d(b3)/dt.
        """
        g = self.gains
        veh = self.vehicle
        m = veh.mass_kg
        if _isnan(yaw_sp_rad):  # no heading given: keep the current one
            yaw_sp_rad = yaw_of_quat(q)
        if _isnan(yaw_rate_ff_rad_s):
            yaw_rate_ff_rad_s = 0.0
        fx, fy, fz = m * acc_W[0], m * acc_W[1], m * (acc_W[2] + GRAVITY_M_S2)
        fn = math.sqrt(fx * fx + fy * fy + fz * fz)
        if fn < 1e-6:
            b3d = (0.0, 0.0, 1.0)
        else:
            b3d = (fx / fn, fy / fn, fz / fn)
        qd = _quat_from_b3_yaw(b3d, yaw_sp_rad)
        # Thrust: projection of the desired force on the current body z axis.
        bz = body_z(q)
        t_min = g.thrust_min_frac * veh.thrust_max_n
        thrust = min(max(fx * bz[0] + fy * bz[1] + fz * bz[2], t_min), veh.thrust_max_n)

        # Attitude error in the body frame, from q^-1 * q_d (current body -> desired body).
        ex, ey, ez = shortest_rotation_vector(q, qd)
        rsp_x = g.att_p_rp * ex
        rsp_y = g.att_p_rp * ey
        rsp_z = g.att_p_yaw * ez
        if jerk_W is not None and fn > 1e-6:
            jx_, jy_, jz_ = (0.0 if _isnan(c) else m * c for c in jerk_W)
            if jx_ or jy_ or jz_:
                dot = b3d[0] * jx_ + b3d[1] * jy_ + b3d[2] * jz_
                # d(b3)/dt = (f' - b3 (b3 . f')) / |f|; world rate = b3 x d(b3)/dt
                d0 = (jx_ - b3d[0] * dot) / fn
                d1 = (jy_ - b3d[1] * dot) / fn
                d2 = (jz_ - b3d[2] * dot) / fn
                ox = b3d[1] * d2 - b3d[2] * d1
                oy = b3d[2] * d0 - b3d[0] * d2
                oz = b3d[0] * d1 - b3d[1] * d0
                # into the body frame: R(q)^T omega
                bx, by, bz_ = _rotate_inv(q, (ox, oy, oz))
                rsp_x += bx
                rsp_y += by
                rsp_z += bz_
        if yaw_rate_ff_rad_s != 0.0:
            # World up expressed in the body frame: third row of R(q).
            w0, x0, y0, z0 = q
            ux = 2.0 * (x0 * z0 - w0 * y0)
            uy = 2.0 * (y0 * z0 + w0 * x0)
            uz = 1.0 - 2.0 * (x0 * x0 + y0 * y0)
            rsp_x += yaw_rate_ff_rad_s * ux
            rsp_y += yaw_rate_ff_rad_s * uy
            rsp_z += yaw_rate_ff_rad_s * uz
        rmax = veh.rate_max_rad_s
        ymax = min(g.yaw_rate_max_rad_s, rmax)
        rsp_x = min(max(rsp_x, -rmax), rmax)
        rsp_y = min(max(rsp_y, -rmax), rmax)
        rsp_z = min(max(rsp_z, -ymax), ymax)

        jx, jy, jz = veh.inertia_kg_m2
        wx, wy, wz = w
        hx, hy, hz = jx * wx, jy * wy, jz * wz
        mx = jx * g.rate_p_rp * (rsp_x - wx) + (wy * hz - wz * hy)
        my = jy * g.rate_p_rp * (rsp_y - wy) + (wz * hx - wx * hz)
        mz = jz * g.rate_p_yaw * (rsp_z - wz) + (wx * hy - wy * hx)
        mmx, mmy, mmz = veh.moment_max_n_m
        return thrust, (min(max(mx, -mmx), mmx), min(max(my, -mmy), mmy), min(max(mz, -mmz), mmz))
