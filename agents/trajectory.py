"""Time-parameterised flight legs: what the agents stream to the autopilot as p, v, a, yaw setpoints.

A `Run` follows a polyline with one trapezoidal speed profile from rest to rest (so it never
stops at the polyline's inner vertices, and only gentle corners belong in one run); a `Hold`
stays at a point. Pure: `sample(t)` returns the setpoint t seconds into the leg.
"""

from __future__ import annotations

import math

import numpy as np

from agents.vehicle.setpoint import Setpoint
from protocol.geometry import wrap_angle
from protocol.messages import PLAN_MAX_POINTS, PlannedPath, vec3

PLAN_STEP_S = 0.25  # [s] between the points of a published plan (interpolation error ~ a dt^2 / 8: cm)


def trapezoid(length_m: float, v_max_m_s: float, a_max_m_s2: float) -> tuple[float, float, float]:
    """(duration, time spent accelerating, peak speed) of a rest-to-rest move along `length_m`."""
    if length_m <= 0.0:
        return 0.0, 0.0, 0.0
    if length_m >= v_max_m_s**2 / a_max_m_s2:
        t_acc = v_max_m_s / a_max_m_s2
        return 2 * t_acc + (length_m - v_max_m_s**2 / a_max_m_s2) / v_max_m_s, t_acc, v_max_m_s
    v_peak = math.sqrt(length_m * a_max_m_s2)
    return 2 * v_peak / a_max_m_s2, v_peak / a_max_m_s2, v_peak


def _profile(t: float, duration: float, t_acc: float, v_peak: float, a: float) -> tuple[float, float, float]:
    """Arc length, speed and tangential acceleration at time t of a trapezoid (at rest after it)."""
    if t >= duration:
        return 2 * (0.5 * a * t_acc * t_acc) + v_peak * (duration - 2 * t_acc), 0.0, 0.0
    t = max(t, 0.0)
    if t < t_acc:
        return 0.5 * a * t * t, a * t, a
    s_acc = 0.5 * a * t_acc * t_acc
    t_dec = duration - t_acc
    if t <= t_dec:
        return s_acc + v_peak * (t - t_acc), v_peak, 0.0
    tau = duration - t
    total = 2 * s_acc + v_peak * (t_dec - t_acc)
    return total - 0.5 * a * tau * tau, a * tau, -a


class Run:
    """Along a polyline, rest to rest, with yaw interpolated along arc length between vertices."""

    def __init__(self, points_W: np.ndarray, yaws_rad: np.ndarray, v_max_m_s: float, a_max_m_s2: float) -> None:
        pts = np.asarray(points_W, float).reshape(-1, 3)
        if len(pts) < 2:
            pts = np.vstack([pts, pts])
        self.points = pts
        seg = np.linalg.norm(np.diff(pts, axis=0), axis=1)
        self.cum = np.concatenate([[0.0], np.cumsum(seg)])
        self.length_m = float(self.cum[-1])
        yaws = np.asarray(yaws_rad, float).reshape(-1)
        if len(yaws) != len(pts):
            yaws = np.full(len(pts), float(yaws[0]))
        unwrapped = [yaws[0]]
        for y in yaws[1:]:
            unwrapped.append(unwrapped[-1] + wrap_angle(y - unwrapped[-1]))
        self.yaws = np.asarray(unwrapped)
        self.a_max = a_max_m_s2
        self.duration_s, self._t_acc, self._v_peak = trapezoid(self.length_m, v_max_m_s, a_max_m_s2)
        if self.length_m <= 1e-9:
            # A pure turn on the spot: give it time at a gentle yaw rate.
            self.duration_s = abs(float(self.yaws[-1] - self.yaws[0])) / 0.8

    @property
    def end_W(self) -> np.ndarray:
        return self.points[-1]

    def sample(self, t: float) -> Setpoint:
        if self.length_m <= 1e-9:
            frac = 1.0 if self.duration_s <= 0 else min(max(t / self.duration_s, 0.0), 1.0)
            rate = (
                0.0
                if self.duration_s <= 0 or t >= self.duration_s
                else float(self.yaws[-1] - self.yaws[0]) / self.duration_s
            )
            yaw = float(self.yaws[0] + frac * (self.yaws[-1] - self.yaws[0]))
            return Setpoint(self.points[0].copy(), np.zeros(3), np.zeros(3), wrap_angle(yaw), rate)
        s, sdot, sddot = _profile(t, self.duration_s, self._t_acc, self._v_peak, self.a_max)
        k = int(np.clip(np.searchsorted(self.cum, s, side="right") - 1, 0, len(self.points) - 2))
        seg_len = self.cum[k + 1] - self.cum[k]
        u = (self.points[k + 1] - self.points[k]) / seg_len if seg_len > 1e-12 else np.zeros(3)
        frac = (s - self.cum[k]) / seg_len if seg_len > 1e-12 else 0.0
        p = self.points[k] + frac * (self.points[k + 1] - self.points[k])
        dyaw_ds = (self.yaws[k + 1] - self.yaws[k]) / seg_len if seg_len > 1e-12 else 0.0
        yaw = self.yaws[k] + frac * (self.yaws[k + 1] - self.yaws[k])
        return Setpoint(p, u * sdot, u * sddot, wrap_angle(float(yaw)), float(dyaw_ds * sdot))


class Hold:
    """Stay at a point with a fixed yaw for `duration_s`."""

    def __init__(self, p_W: np.ndarray, yaw_rad: float, duration_s: float) -> None:
        self.p = np.asarray(p_W, float)
        self.yaw = float(yaw_rad)
        self.duration_s = float(duration_s)

    @property
    def end_W(self) -> np.ndarray:
        return self.p

    def sample(self, t: float) -> Setpoint:
        return Setpoint(self.p.copy(), np.zeros(3), np.zeros(3), self.yaw, 0.0)


class Sampled:
    """A planned trajectory given as time-stamped samples (e.g. the SCP planner's), interpolated."""

    def __init__(
        self,
        t_s: np.ndarray,
        p_W: np.ndarray,
        v_W: np.ndarray,
        a_W: np.ndarray,
        yaw_rad: np.ndarray,
        yaw_rate_rad_s: np.ndarray,
        holds: list[tuple[float, float]] | None = None,
    ) -> None:
        """`holds`: (t_s of the plan, seconds) pauses spliced in: the setpoint stays at that point,
        at rest, for that long (to let the vehicle settle at a capture); later samples move on."""
        self.t = np.asarray(t_s, float) - float(t_s[0])
        self.p, self.v, self.a = (np.asarray(x, float) for x in (p_W, v_W, a_W))
        self.yaw = np.unwrap(np.asarray(yaw_rad, float))
        self.yaw_rate = np.asarray(yaw_rate_rad_s, float)
        self.holds = sorted(holds or [])
        self.duration_s = float(self.t[-1]) + sum(h for _t, h in self.holds)

    def shifted(self, t_plan_s: float) -> float:
        """When a moment of the plan comes, once the holds before it are spliced in."""
        return t_plan_s + sum(h for t, h in self.holds if t < t_plan_s)

    @property
    def end_W(self) -> np.ndarray:
        return self.p[-1]

    def sample(self, t: float) -> Setpoint:
        if t >= self.duration_s:
            return Setpoint(self.p[-1].copy(), np.zeros(3), np.zeros(3), wrap_angle(float(self.yaw[-1])), 0.0)
        offset = 0.0
        for t_hold, hold_s in self.holds:
            if t < t_hold + offset:
                break
            if t < t_hold + offset + hold_s:
                at = self._interpolate(t_hold)
                return Setpoint(at.p_W, np.zeros(3), np.zeros(3), at.yaw_rad, 0.0)
            offset += hold_s
        return self._interpolate(t - offset)

    def _interpolate(self, t: float) -> Setpoint:
        k = int(np.clip(np.searchsorted(self.t, t, side="right") - 1, 0, len(self.t) - 2))
        f = (max(t, 0.0) - self.t[k]) / (self.t[k + 1] - self.t[k])

        def lerp(x: np.ndarray):
            return x[k] + f * (x[k + 1] - x[k])

        return Setpoint(
            lerp(self.p), lerp(self.v), lerp(self.a), wrap_angle(float(lerp(self.yaw))), float(lerp(self.yaw_rate))
        )

    def points_ahead(self, t: float, horizon_s: float, step_s: float = 1.0) -> np.ndarray:
        """Positions from t to t + horizon (for checking the way ahead)."""
        ts = np.arange(t, min(t + horizon_s, self.duration_s) + 1e-9, step_s)
        return np.array([self.sample(x).p_W for x in ts]) if len(ts) else self.p[-1:].copy()


class BrakeAlong:
    """Stop on a planned trajectory's own path: from `t_stop_s` on, the speed along the plan ramps
    down to zero at `decel_m_s2`, so the vehicle stays on the (collision-free) planned path
    instead of braking straight ahead."""

    def __init__(self, plan: Sampled, t_stop_s: float, decel_m_s2: float) -> None:
        self.plan = plan
        self.t0 = t_stop_s
        v_W = plan.sample(t_stop_s).v_W
        assert v_W is not None  # a plan samples as p, v, a
        speed = float(np.linalg.norm(v_W))
        self.ramp_s = max(speed / decel_m_s2, 1e-3)
        self.duration_s = self.ramp_s

    def _tau(self, s: float) -> tuple[float, float]:
        """Plan time reached after s seconds of braking, and the speed scale then."""
        s = min(max(s, 0.0), self.ramp_s)
        return self.t0 + s - s * s / (2.0 * self.ramp_s), 1.0 - s / self.ramp_s

    @property
    def end_W(self) -> np.ndarray:
        p_W = self.plan.sample(self._tau(self.ramp_s)[0]).p_W
        assert p_W is not None  # a plan samples as p, v, a
        return p_W

    def sample(self, t: float) -> Setpoint:
        tau, k = self._tau(t)
        sp = self.plan.sample(tau)
        if t >= self.ramp_s:
            return Setpoint(sp.p_W, np.zeros(3), np.zeros(3), sp.yaw_rad, 0.0)
        assert sp.v_W is not None and sp.a_W is not None and sp.yaw_rate_rad_s is not None  # a plan sample
        return Setpoint(sp.p_W, k * sp.v_W, k * k * sp.a_W - sp.v_W / self.ramp_s, sp.yaw_rad, k * sp.yaw_rate_rad_s)


def planned_path(legs: list, t0_s: float, step_s: float = PLAN_STEP_S) -> PlannedPath:
    """The plan others are told of (protocol.messages.PlannedPath): `legs` (anything with
    `duration_s` and `sample(t)`, e.g. Run, Hold, Sampled) flown one after the other from sim
    time `t0_s`, sampled every `step_s` (coarser if it would not fit in one message)."""
    legs = [leg for leg in legs if leg.duration_s > 0.0] or legs[-1:]
    if not legs:
        return PlannedPath()
    total = sum(leg.duration_s for leg in legs)
    intervals = min(max(1, math.ceil(total / step_s - 1e-9)), PLAN_MAX_POINTS - 1)
    ends = np.cumsum([leg.duration_s for leg in legs])
    points = []
    for t in np.linspace(0.0, total, intervals + 1):
        i = min(int(np.searchsorted(ends, t, side="right")), len(legs) - 1)
        local = min(t - (ends[i] - legs[i].duration_s), legs[i].duration_s)
        points.append(vec3(legs[i].sample(local).p_W))
    return PlannedPath(t0_s=float(t0_s), dt_s=float(total / intervals), points_W=tuple(points))
