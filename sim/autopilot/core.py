"""The autopilot without I/O: modes + controller + physics advanced in fixed sim-time steps.

`AutopilotCore.advance_to(t_s)` runs as many fixed steps as fit before `t_s`; commands act at the
core's current time. The MAVLink server and the in-process tests drive the same object, so what
the tests measure is what the process flies.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from protocol.geometry import quat_from_yaw, wrap_angle
from sim.autopilot import dynamics as dyn
from sim.autopilot.battery import BatteryState, drain
from sim.autopilot.config import AutopilotConfig
from sim.autopilot.controller import AttitudeControl, MotionLimits, PositionControl, TrajectorySetpoint
from sim.autopilot.dynamics import GRAVITY_M_S2, VehicleModel
from sim.autopilot.modes import CommandResult, Demand, DemandKind, FlightModeMachine, LandedState, NavMode
from sim.autopilot.params import ParamStore

_IDLE_THRUST_FRAC = 0.05  # [-] of thrust_max: spinning props on the ground, well below weight


@dataclass(frozen=True, slots=True)
class AutopilotState:
    """Ground truth handed to `on_state`. World ENU, body FLU, quaternion scalar first."""

    t_s: float  # [s] sim time of the sample
    p_W: tuple[float, float, float]  # [m] position
    v_W: tuple[float, float, float]  # [m/s] velocity
    a_W: tuple[float, float, float]  # [m/s^2] acceleration over the last step
    q_BW: tuple[float, float, float, float]  # [-] attitude body -> world, [w, x, y, z]
    w_B: tuple[float, float, float]  # [rad/s] body rates
    armed: bool  # [-]
    mode: NavMode  # [-] flight mode (PX4 main/sub in .value)
    landed: bool  # [-] touchdown detected (on the floor, at rest)
    landed_state: LandedState  # [-] ON_GROUND / IN_AIR / TAKEOFF / LANDING
    thrust_n: float  # [N] collective thrust of the last step
    battery_remaining: float  # [-] charge fraction in [0, 1]


class AutopilotCore:
    """One vehicle: physics state, flight modes, controller, battery; fixed-step, no I/O."""

    def __init__(self, cfg: AutopilotConfig, t0_s: float = 0.0) -> None:
        self.cfg = cfg
        self.dt_s = 1.0 / cfg.physics_rate_hz
        self._t0_s = float(t0_s)
        self._k = 0  # steps taken; t_s = t0 + k dt (no accumulated rounding)
        self.x = dyn.make_state(p_W=cfg.start_W, q_BW=quat_from_yaw(cfg.yaw_rad)).tolist()
        self.params = ParamStore(dict(cfg.params))
        self.modes = FlightModeMachine(self.params, cfg.start_W, t0_s, self.x, cfg.timings)
        self.vehicle = cfg.vehicle
        self.pos_ctl = PositionControl(cfg.gains, cfg.vehicle)
        self.att_ctl = AttitudeControl(cfg.gains, cfg.vehicle)
        self.wind_W = np.asarray(cfg.gusts.mean_W_m_s, dtype=float)
        self._wind = tuple(self.wind_W.tolist())
        self._gusty = cfg.gusts.sigma_m_s > 0.0
        self._rng = np.random.default_rng(cfg.gust_seed)
        self.battery = BatteryState()
        self.thrust_n = 0.0
        self.a_W = (0.0, 0.0, 0.0)
        self._pm_yaw = cfg.yaw_rad
        self._limits_version = -1
        self._limits = MotionLimits()
        self.last_setpoint: TrajectorySetpoint | None = None  # what the controller tracked last step
        self._demand: Demand | None = None  # held between outer-loop ticks; None = recompute next step
        self._acc = (0.0, 0.0, 0.0)

    # ---- time ----------------------------------------------------------------------------
    @property
    def t_s(self) -> float:
        return self._t0_s + self._k * self.dt_s

    def advance_to(self, t_s: float, max_steps: int | None = None) -> int:
        """Step until the next step would pass `t_s`; returns the number of steps taken."""
        n = int(math.floor((t_s - self.t_s) / self.dt_s + 1e-9))
        if n <= 0:
            return 0
        if max_steps is not None:
            n = min(n, max_steps)
        for _ in range(n):
            self.step()
        return n

    # ---- commands (act at the current sim time) -----------------------------------------
    def arm(self) -> tuple[CommandResult, str]:
        self._demand = None
        return self.modes.arm(self.t_s, self.x)

    def disarm(self, force: bool = False) -> tuple[CommandResult, str]:
        self._demand = None
        return self.modes.disarm(self.t_s, self.x, force)

    def takeoff(self, alt_rel_m: float | None = None) -> tuple[CommandResult, str]:
        self._demand = None
        return self.modes.takeoff(self.t_s, self.x, alt_rel_m)

    def land(self) -> tuple[CommandResult, str]:
        self._demand = None
        return self.modes.land(self.t_s, self.x)

    def set_mode(self, main: int, sub: int) -> tuple[CommandResult, str]:
        self._demand = None
        return self.modes.set_mode(self.t_s, self.x, main, sub)

    def offboard_setpoint(self, sp: TrajectorySetpoint) -> None:
        """Record an external setpoint; its t_s is replaced by the core's current time."""
        if sp.t_s != self.t_s:
            sp = TrajectorySetpoint(
                t_s=self.t_s, p_W=sp.p_W, v_W=sp.v_W, a_W=sp.a_W, yaw_rad=sp.yaw_rad, yaw_rate_rad_s=sp.yaw_rate_rad_s
            )
        self.modes.offboard_setpoint(self.t_s, sp, self.x)
        if self.modes.mode is NavMode.OFFBOARD:
            self._demand = None

    # ---- the step ------------------------------------------------------------------------
    def _motion_limits(self) -> MotionLimits:
        if self.params.version != self._limits_version:
            p = self.params
            self._limits = MotionLimits(
                vel_max_xy_m_s=p.get("MPC_XY_VEL_MAX"),
                vel_max_up_m_s=p.get("MPC_Z_VEL_MAX_UP"),
                vel_max_dn_m_s=p.get("MPC_Z_VEL_MAX_DN"),
                tilt_max_rad=math.radians(p.get("MPC_TILTMAX_AIR")),
            )
            self._limits_version = self.params.version
        return self._limits

    def step(self) -> None:
        """One fixed step. Every `outer_loop_divisor`-th step (and right after a command) the
        modes and the position loop run; the attitude loop and the physics run every step."""
        t = self.t_s
        dt = self.dt_s
        x = self.x
        veh = self.vehicle
        div = self.cfg.outer_loop_divisor
        demand = self._demand
        if demand is None or self._k % div == 0:
            demand = self.modes.tick(t, x)
            self._demand = demand
            if demand.kind is DemandKind.TRACK:
                assert demand.setpoint is not None, "a TRACK demand carries its setpoint"
                self.last_setpoint = demand.setpoint
                self._acc = self.pos_ctl.update(x[0:3], x[3:6], demand.setpoint, self._motion_limits(), dt * div)
            else:
                self.pos_ctl.reset()
                self.last_setpoint = None
            self.battery = drain(self.battery, self.thrust_n, veh.hover_thrust_n, dt * div, self.cfg.battery)
        if self._gusty:
            self.wind_W = dyn.step_wind(self.wind_W, dt, self.cfg.gusts, self._rng)
            self._wind = tuple(self.wind_W.tolist())
        v_old = (x[3], x[4], x[5])
        if demand.kind is DemandKind.TRACK:
            sp = demand.setpoint
            assert sp is not None, "a TRACK demand carries its setpoint"
            acc = self._acc
            if self.cfg.model is VehicleModel.RIGID_BODY_6DOF:
                thrust, moment = self.att_ctl.update(
                    (x[6], x[7], x[8], x[9]), (x[10], x[11], x[12]), acc, sp.yaw_rad, sp.yaw_rate_rad_s, sp.j_W
                )
                new = dyn._rk4_list(x, thrust, moment, dt, veh, self._wind)
            else:
                self._pm_yaw = self._point_mass_yaw(sp, dt)
                new = dyn._point_mass_list(x, acc, self._pm_yaw, dt, veh, self._wind)
                thrust = veh.mass_kg * math.sqrt(acc[0] ** 2 + acc[1] ** 2 + (acc[2] + GRAVITY_M_S2) ** 2)
        else:
            thrust = _IDLE_THRUST_FRAC * veh.thrust_max_n if demand.kind is DemandKind.IDLE else 0.0
            if self.cfg.model is VehicleModel.RIGID_BODY_6DOF:
                new = dyn._rk4_list(x, thrust, (0.0, 0.0, 0.0), dt, veh, self._wind)
            else:
                a_idle = (0.0, 0.0, thrust / veh.mass_kg - GRAVITY_M_S2)
                new = dyn._point_mass_list(x, a_idle, self._pm_yaw, dt, veh, self._wind)
        self.x = new
        self.thrust_n = thrust
        self.a_W = ((new[3] - v_old[0]) / dt, (new[4] - v_old[1]) / dt, (new[5] - v_old[2]) / dt)
        self._k += 1

    def _point_mass_yaw(self, sp: TrajectorySetpoint, dt: float) -> float:
        g = self.cfg.gains
        yaw_sp = self._pm_yaw if math.isnan(sp.yaw_rad) else sp.yaw_rad
        ff = 0.0 if math.isnan(sp.yaw_rate_rad_s) else sp.yaw_rate_rad_s
        err = wrap_angle(yaw_sp - self._pm_yaw)
        rate = g.att_p_yaw * err + ff
        rmax = min(g.yaw_rate_max_rad_s, self.vehicle.rate_max_rad_s)
        rate = min(max(rate, -rmax), rmax)
        return self._pm_yaw + rate * dt

    # ---- output --------------------------------------------------------------------------
    def snapshot(self) -> AutopilotState:
        x = self.x
        m = self.modes
        return AutopilotState(
            t_s=self.t_s,
            p_W=(x[0], x[1], x[2]),
            v_W=(x[3], x[4], x[5]),
            a_W=self.a_W,
            q_BW=(x[6], x[7], x[8], x[9]),
            w_B=(x[10], x[11], x[12]),
            armed=m.armed,
            mode=m.mode,
            landed=m.landed,
            landed_state=m.landed_state,
            thrust_n=self.thrust_n,
            battery_remaining=self.battery.remaining(self.cfg.battery),
        )
