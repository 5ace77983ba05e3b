"""Keeping photographers apart with what the GCS tells them (pure).

Drones never talk to each other; while in comm each hears the GCS's traffic report: where the
others were last heard and how fast they moved. Before a leg a drone checks whether another drone
stands in its way (near the straight leg now, or along its velocity for a few seconds) and waits if
it owes that drone the way: drones yield to hovering drones (busy photographing, or waiting at
home) and to drones with a smaller id; a moving drone with a larger id yields to us instead.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np

from protocol.messages import TrafficEntry


@dataclass(frozen=True, slots=True)
class DeconflictConfig:
    radius_m: float = 3.0  # [m] keep at least this far from another drone's position
    horizon_s: float = 4.0  # [s] how far another drone's motion is projected
    hover_speed_m_s: float = 0.3  # [m/s] slower than this counts as hovering
    max_age_s: float = 3.0  # [s] traffic older than this is ignored
    patience_s: float = 20.0  # [s] wait at most this long before planning round the blocker...
    patience_step_s: float = 3.0  # [s] ...plus this much per drone before us in the team's order


def point_segment_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
    d = b - a
    L2 = float(np.dot(d, d))
    t = 0.0 if L2 < 1e-12 else min(max(float(np.dot(p - a, d)) / L2, 0.0), 1.0)
    return float(np.linalg.norm(p - (a + t * d)))


def patience_for(me: str, team: Sequence[str], cfg: DeconflictConfig = DeconflictConfig()) -> float:
    """How long `me` waits for the drones in its way before it flies round them or goes on. Two
    drones can each wait for the other (each hovers, and everyone gives way to a hovering drone);
    with equal patience both would go on at the same moment, towards each other. The drone earlier
    in the team's order (the one with the smaller id, which moving drones give way to) runs out of
    patience first and goes on alone; the other, seeing it move, then gives way to it."""
    rank = sorted(team).index(me) if me in team else 0
    return cfg.patience_s + cfg.patience_step_s * rank


def owes_way(me: str, other: TrafficEntry, cfg: DeconflictConfig) -> bool:
    """Whether `me` must give way to `other`."""
    hovering = float(np.linalg.norm(other.v_W)) < cfg.hover_speed_m_s
    return hovering or other.drone_id < me


def blockers(me: str, a_W: np.ndarray, b_W: np.ndarray, others: list[TrafficEntry], now_s: float,
             cfg: DeconflictConfig = DeconflictConfig(), yield_to_all: bool = False) -> list[TrafficEntry]:
    """The drones that a leg a -> b would pass too close to and that `me` owes the way (every one
    of them with `yield_to_all`: a fast flight cannot count on the others to stop in time)."""
    out = []
    for o in others:
        if o.drone_id == me or now_s - o.t_s > cfg.max_age_s:
            continue
        if not yield_to_all and not owes_way(me, o, cfg):
            continue
        p0, v = np.asarray(o.p_W, float), np.asarray(o.v_W, float)
        age = max(now_s - o.t_s, 0.0)
        ts = np.linspace(age, age + cfg.horizon_s, 9)
        if min(point_segment_distance(p0 + v * t, np.asarray(a_W, float), np.asarray(b_W, float))
               for t in ts) < cfg.radius_m:
            out.append(o)
    return out


def conflicts_in_time(me: str, own_W: np.ndarray, dt_s: float, others: list[TrafficEntry], now_s: float,
                      radius_m: float, cfg: DeconflictConfig = DeconflictConfig()) -> list[TrafficEntry]:
    """The drones that come within `radius_m` of us at the same moment over our planned next
    seconds, `own_W[k]` being where we will be k * dt_s from now, each other drone predicted at its
    last reported velocity. For a flight whose timing is known (SCP): a drone ahead going our way
    is no conflict, and a hovering drone is one exactly when our path passes it."""
    own = np.asarray(own_W, float).reshape(-1, 3)
    ts = np.arange(len(own)) * dt_s
    out = []
    for o in others:
        if o.drone_id == me or now_s - o.t_s > cfg.max_age_s:
            continue
        age = max(now_s - o.t_s, 0.0)
        predicted = np.asarray(o.p_W, float) + np.outer(age + ts, np.asarray(o.v_W, float))
        if float(np.min(np.linalg.norm(predicted - own, axis=1))) < radius_m:
            out.append(o)
    return out
