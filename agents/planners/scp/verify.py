"""Checks of a solved phase against the nonlinear model and the boxes, in continuous time (pure).

The solution is re-integrated from every node with its first-order-hold inputs at a fine fixed
step (RK4, <= 40 ms); the end of each interval against the next node is the dynamics defect. Between the
integration steps the trajectory is the cubic Hermite interpolant of (p, v), sampled so that
consecutive samples are at most `verify_step_m` apart; python-fcl then tests a sphere of radius
`clearance_m` at every sample against every box (a broad-phase tree of the boxes, built once).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import fcl
import numpy as np

from agents.planners.scp.discretize import propagate
from agents.planners.scp.model import IP, IRATE, IS, IT, IV, NU, NX, VehicleParams, dynamics
from protocol.geometry import OrientedBox


@dataclass(frozen=True)
class Dense:
    """The re-integrated trajectory of one phase at the fine step, in phase time."""

    t_s: np.ndarray  # (M,) [s]
    x: np.ndarray  # (M, 14) states
    xdot_t: np.ndarray  # (M, 13) physical rates d/dt [p, v, q, w]
    u: np.ndarray  # (M, 7) inputs
    defect: np.ndarray  # (K, 14) interval end minus the next node


def reintegrate(X: np.ndarray, U: np.ndarray, vp: VehicleParams, max_step_s: float = 0.04) -> Dense:
    """Integrate every interval from its node with FOH inputs at steps of at most `max_step_s`."""
    dt = np.diff(X[:, IT])
    n = max(2, int(math.ceil(float(np.max(dt)) / max_step_s)))
    xs = propagate(X, U, vp, n)  # (K, n+1, 14)
    lam = np.linspace(0.0, 1.0, n + 1)
    us = (1 - lam)[None, :, None] * U[:-1, None, :] + lam[None, :, None] * U[1:, None, :]
    defect = xs[:, -1] - X[1:]
    # drop each interval's last point (the next interval starts at the node) except the very last
    x = np.concatenate([xs[:, :-1].reshape(-1, NX), xs[-1:, -1]], 0)
    u = np.concatenate([us[:, :-1].reshape(-1, NU), us[-1:, -1]], 0)
    rates = dynamics(x, u, vp)
    s = np.maximum(u[:, IS : IS + 1], 1e-9)
    xdot_t = rates[:, IRATE] / s
    return Dense(x[:, IT].copy(), x, xdot_t, u, defect)


def hermite_positions(dense: Dense, step_m: float) -> np.ndarray:
    """Positions (M', 3) along the trajectory, consecutive ones at most `step_m` apart."""
    p, v, t = dense.x[:, IP], dense.x[:, IV], dense.t_s
    h = np.diff(t)
    chord = np.linalg.norm(np.diff(p, axis=0), axis=1)
    vmax = np.maximum(np.linalg.norm(v[:-1], axis=1), np.linalg.norm(v[1:], axis=1))
    arc = np.maximum(chord, vmax * h) * 1.1  # a bound on the arc length of each step
    counts = np.maximum(1, np.ceil(arc / step_m).astype(int))
    out = [p[:1]]
    seg = np.repeat(np.arange(len(h)), counts)
    frac = np.concatenate([np.arange(1, c + 1) / c for c in counts])
    s = frac
    h00 = 2 * s**3 - 3 * s**2 + 1
    h10 = s**3 - 2 * s**2 + s
    h01 = -2 * s**3 + 3 * s**2
    h11 = s**3 - s**2
    hs = h[seg][:, None]
    pts = (
        h00[:, None] * p[seg] + h10[:, None] * hs * v[seg] + h01[:, None] * p[seg + 1] + h11[:, None] * hs * v[seg + 1]
    )
    out.append(pts)
    return np.concatenate(out, 0)


class CollisionChecker:
    """Sphere-vs-boxes tests with python-fcl; the boxes' broad-phase tree is built once."""

    def __init__(self, boxes: list[OrientedBox], radius_m: float) -> None:
        self.radius_m = radius_m
        self._objs = []
        for b in boxes:
            tf = fcl.Transform(b.R_LW, b.center_W)
            self._objs.append(fcl.CollisionObject(fcl.Box(*(2.0 * b.half_m)), tf))
        self._mgr = fcl.DynamicAABBTreeCollisionManager()
        if self._objs:
            self._mgr.registerObjects(self._objs)
        self._mgr.setup()
        self._sphere = fcl.CollisionObject(fcl.Sphere(radius_m), fcl.Transform())

    def first_hit(self, P_W: np.ndarray) -> int:
        """Index of the first point whose sphere touches a box, or -1 if none does."""
        if not self._objs:
            return -1
        sph, mgr = self._sphere, self._mgr
        cb = fcl.defaultCollisionCallback
        data = fcl.CollisionData()  # reused: its result stays clear until the first contact
        for i, p in enumerate(np.asarray(P_W, float)):
            sph.setTranslation(p)
            mgr.collide(sph, data, cb)
            if data.result.is_collision:
                return i
        return -1


def min_clearance_m(P_W: np.ndarray, boxes: list[OrientedBox]) -> float:
    """Smallest signed distance [m] from the points to any box (numpy, for reporting)."""
    if not boxes:
        return math.inf
    return float(min(np.min(b.signed_distance(P_W)) for b in boxes))
