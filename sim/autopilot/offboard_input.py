"""The OFFBOARD input: the external setpoints as they arrive, and the setpoint to fly from them now.

Pure: no clock, no I/O (the flight modes pass sim times and the physics state `x`). The latest
setpoint is propagated with its own velocity, acceleration and an estimated jerk for up to
`stale_carry_s`, then brought to rest along its velocity at `stale_brake_m_s2` (see
`controller.carry_forward`). Motion (p, v, a) and heading are tracked separately, so a repeated
sample refreshes freshness without restarting the propagation, and a heading rate keeps turning
the heading command (never more than 1 rad ahead of the vehicle).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

from protocol.geometry import wrap_angle, yaw_of_quat
from sim.autopilot.controller import NAN, TrajectorySetpoint, carry_forward, estimate_jerk

if TYPE_CHECKING:
    from sim.autopilot.modes import ModeTimings


class OffboardInput:
    """The setpoint stream of OFFBOARD mode; `timings` is the flight modes' `ModeTimings`."""

    def __init__(self, timings: ModeTimings) -> None:
        self.timings = timings
        self._motion: TrajectorySetpoint | None = None  # origin + p/v/a of the latest distinct sample
        self._yaw_cmd: tuple[float, float, float] | None = None  # (t_origin, yaw_rad, yaw_rate_rad_s or NaN)
        self._yaw_in: tuple | None = None  # the heading fields as last received
        self._rx_t: float | None = None  # arrival time of the newest setpoint message

    @property
    def received(self) -> bool:
        """Whether any setpoint has arrived yet."""
        return self._rx_t is not None

    def age_s(self, t_s: float) -> float:
        return math.inf if self._rx_t is None else t_s - self._rx_t

    def receive(self, t_s: float, sp: TrajectorySetpoint, x) -> None:
        """Record an external setpoint that arrived at `t_s`, the vehicle in state `x`."""
        self._rx_t = t_s
        if self._yaw_cmd is not None and not math.isnan(self._yaw_cmd[2]):
            # A heading rate keeps integrating while setpoints keep coming: re-anchor it here so
            # the propagation horizon counts from the newest message, not from the rate command.
            self._yaw_cmd = (t_s, self._yaw_at(t_s), self._yaw_cmd[2])
        if self._motion is None or not sp.same_motion(self._motion):
            self._motion = self._with_jerk(TrajectorySetpoint(t_s=t_s, p_W=sp.p_W, v_W=sp.v_W, a_W=sp.a_W))
        yaw_in = (sp.yaw_rad, sp.yaw_rate_rad_s)
        yaw_given = not math.isnan(sp.yaw_rad)
        rate_given = not math.isnan(sp.yaw_rate_rad_s)
        if not yaw_given and not rate_given:
            if self._yaw_cmd is None:
                self._yaw_cmd = (t_s, yaw_of_quat(x[6:10]), NAN)
            return  # keep the current heading command
        if self._yaw_in is not None and _same(yaw_in, self._yaw_in) and self._yaw_cmd is not None:
            return  # a repeat: keep its origin
        self._yaw_in = yaw_in
        if yaw_given:
            self._yaw_cmd = (t_s, float(sp.yaw_rad), float(sp.yaw_rate_rad_s))
        else:
            start = self._yaw_at(t_s) if self._yaw_cmd is not None else yaw_of_quat(x[6:10])
            self._yaw_cmd = (t_s, start, float(sp.yaw_rate_rad_s))

    def _with_jerk(self, new: TrajectorySetpoint) -> TrajectorySetpoint:
        """A new distinct sample, with the jerk estimated from the previous one."""
        # A sample at rest (zero velocity and acceleration) means "stop there": no jerk is
        # extrapolated from the step down to zero acceleration, or the hold would drift away.
        if self._motion is None or _at_rest(new):
            return new
        jerk = estimate_jerk(self._motion, new, self.timings.jerk_window_s, self.timings.jerk_max_m_s3)
        # Extrapolate the jerk for 1.5 sample intervals: one late sample is covered, a
        # lost stream soon continues at constant acceleration only.
        return TrajectorySetpoint(
            t_s=new.t_s,
            p_W=new.p_W,
            v_W=new.v_W,
            a_W=new.a_W,
            j_W=jerk,
            j_horizon_s=1.5 * (new.t_s - self._motion.t_s),
        )

    def _yaw_at(self, t_s: float) -> float:
        assert self._yaw_cmd is not None, "offboard is entered only with a setpoint"
        t0, yaw, rate = self._yaw_cmd
        if math.isnan(rate):
            return yaw
        dt = min(max(t_s - t0, 0.0), self.timings.propagation_horizon_s)
        return yaw + rate * dt

    def setpoint(self, t_s: float, x) -> TrajectorySetpoint:
        """What to fly at `t_s` (the vehicle in state `x`)."""
        tm = self.timings
        assert self._motion is not None and self._yaw_cmd is not None, "offboard is entered only with a setpoint"
        sp = carry_forward(self._motion, t_s, tm.stale_carry_s, tm.propagation_horizon_s, tm.stale_brake_m_s2)
        t0, yaw, rate = self._yaw_cmd
        if not math.isnan(rate):
            vehicle_yaw = yaw_of_quat(x[6:10])
            yaw_t = self._yaw_at(t_s)
            err = wrap_angle(yaw_t - vehicle_yaw)
            if abs(err) > 1.0:  # the vehicle cannot keep up: do not wind the heading up
                yaw_t = vehicle_yaw + math.copysign(1.0, err)
                self._yaw_cmd = (t_s, yaw_t, rate)
            yaw = yaw_t
        return TrajectorySetpoint(
            t_s=t_s,
            p_W=sp.p_W,
            v_W=sp.v_W,
            a_W=sp.a_W,
            yaw_rad=yaw,
            yaw_rate_rad_s=0.0 if math.isnan(rate) else rate,
            j_W=sp.j_W,
        )


def _same(a: tuple, b: tuple) -> bool:
    return all(x == y or (math.isnan(x) and math.isnan(y)) for x, y in zip(a, b))


def _at_rest(sp: TrajectorySetpoint) -> bool:
    """Every given velocity and acceleration component is zero (and at least one is given)."""
    given = [c for c in (*sp.v_W, *sp.a_W) if not math.isnan(c)]
    return bool(given) and all(c == 0.0 for c in given)
