"""Solved phases into one timed `ScpPlan`: the captures and their violations from the nodes, the
re-integrated phases concatenated and sampled at `sample_rate_hz` (pure).

Positions are cubic Hermite in (p, v) between the dense steps, velocity, acceleration (from the
model), attitude and body rates linear; the heading comes from the attitude, its rate from the
attitude and the body rates (`model.yaw_rate`).
"""

from __future__ import annotations

import math

import numpy as np

from agents.planners.scp.api import CaptureInstant, ScpPlan
from agents.planners.scp.config import ScpConfig
from agents.planners.scp.loop import ScpStatus, fov_violation
from agents.planners.scp.model import IP, IQ, IT, IV, IW, yaw_rate
from agents.planners.scp.phase import PhaseOutcome
from agents.planners.scp.verify import Dense
from protocol.geometry import yaw_of_quat


def assemble(solved: list[PhaseOutcome], cfg: ScpConfig, status: ScpStatus | None = None, reason: str = "") -> ScpPlan:
    """The plan of the solved phases; its status is `status` if given, else the first failed
    phase's, else CONVERGED. Only a converged plan gets captures and samples."""
    reports = [s.report for s in solved]
    bad = next((r for r in reports if r.status != ScpStatus.CONVERGED), None)
    if status is None:
        status, reason = (bad.status, bad.reason) if bad else (ScpStatus.CONVERGED, "")
    plan = ScpPlan(status, reason, phases=reports)
    if bad is not None or status != ScpStatus.CONVERGED:
        return plan
    _add_captures(plan, solved, cfg)
    plan.min_clearance_m = min(r.min_clearance_m for r in reports)
    _sample(plan, [s.dense for s in solved if s.dense is not None], cfg.sample_rate_hz)
    return plan


def _add_captures(plan: ScpPlan, solved: list[PhaseOutcome], cfg: ScpConfig) -> None:
    """The capture instants in plan time, and how far the capture nodes miss their limits."""
    offset = 0.0
    viol_p = viol_v = viol_f = 0.0
    for s in solved:
        X = s.sol.X
        for c in s.prob.captures:
            x = X[c.node]
            plan.captures.append(CaptureInstant(offset + float(x[IT]), c.poi_id, x[IP].copy(), yaw_of_quat(x[IQ])))
            viol_p = max(viol_p, float(np.linalg.norm(x[IP] - c.view_W)) - cfg.eps_pos_m)
            viol_v = max(viol_v, float(np.linalg.norm(x[IV])) - cfg.eps_vel_m_s)
        viol_f = max(viol_f, fov_violation(s.prob, X, cfg))
        offset += float(X[-1, IT])
    plan.capture_violation_m = max(viol_p, 0.0)
    plan.capture_violation_m_s = max(viol_v, 0.0)
    plan.capture_violation_fov_rad = viol_f


def _sample(plan: ScpPlan, denses: list[Dense], rate_hz: float) -> None:
    """Samples at `rate_hz` of the concatenated phases (Hermite in p and v)."""
    ts, xs, xd = [], [], []
    offset = 0.0
    for i, d in enumerate(denses):
        keep = slice(0, None) if i == 0 else slice(1, None)
        ts.append(d.t_s[keep] + offset)
        xs.append(d.x[keep])
        xd.append(d.xdot_t[keep])
        offset += float(d.t_s[-1])
    t = np.concatenate(ts)
    x = np.concatenate(xs)
    xdot = np.concatenate(xd)
    n = int(math.floor(offset * rate_hz + 1e-9)) + 1
    ts_out = np.arange(n) / rate_hz
    if ts_out[-1] < offset - 1e-9:
        ts_out = np.append(ts_out, offset)
    k = np.clip(np.searchsorted(t, ts_out, side="right") - 1, 0, len(t) - 2)
    h = t[k + 1] - t[k]
    s = np.where(h > 0, (ts_out - t[k]) / np.where(h > 0, h, 1.0), 0.0)[:, None]
    p0, p1, v0, v1 = x[k, IP], x[k + 1, IP], x[k, IV], x[k + 1, IV]
    hh = h[:, None]
    plan.p_W = (
        (2 * s**3 - 3 * s**2 + 1) * p0
        + (s**3 - 2 * s**2 + s) * hh * v0
        + (-2 * s**3 + 3 * s**2) * p1
        + (s**3 - s**2) * hh * v1
    )
    plan.v_W = (1 - s) * v0 + s * v1
    plan.a_W = (1 - s) * xdot[k, IV] + s * xdot[k + 1, IV]
    q = (1 - s) * x[k, IQ] + s * x[k + 1, IQ]
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    w = (1 - s) * x[k, IW] + s * x[k + 1, IW]
    plan.t_s = ts_out
    plan.yaw_rad = yaw_of_quat(q)
    plan.yaw_rate_rad_s = yaw_rate(q, w)
