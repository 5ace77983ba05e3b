"""Keeping photographers apart with what the GCS tells them (pure).

Drones never talk to each other; while in comm each hears the GCS's traffic report: where the
others were last heard, how fast they moved, and the flight each had planned ahead (if any). Before
a leg a drone checks whether another drone stands in its way (near the straight leg now, or where
it is predicted over the next seconds) and waits if it owes that drone the way: drones yield to
hovering drones (busy photographing, or waiting at home) and to drones with a smaller id; a moving
drone with a larger id yields to us instead.

Prediction: a drone on its planned path (within `plan_match_m` of a point of it) is where the plan
says, as late as it was when last heard, or later by up to the time since (it may have stopped
for someone; it never runs early). A drone off its plan, or without one, keeps its last velocity.
Checks made while flying use only drones heard within `max_age_s`, and take a hovering drone to
stay where it is, plan or not: it may be waiting for us, and if each of two waiting drones
expected the other to set off along its plan, each would wait for the other. The check before
setting off on a flight out of comm (`stale=True`) also uses plans heard before their drones left
comm, hovering or not: out there nobody hears anybody, so that is the last moment to keep two
plans apart.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from protocol.messages import PlannedPath, TrafficEntry


@dataclass(frozen=True, slots=True)
class DeconflictConfig:
    radius_m: float = 3.0  # [m] keep at least this far from another drone's position
    horizon_s: float = 4.0  # [s] how far another drone's motion is projected
    hover_speed_m_s: float = 0.3  # [m/s] slower than this counts as hovering
    max_age_s: float = 3.0  # [s] traffic older than this is ignored
    patience_s: float = 20.0  # [s] wait at most this long before planning round the blocker...
    patience_step_s: float = 3.0  # [s] ...plus this much per drone before us in the team's order
    plan_match_m: float = 3.0  # [m] a drone this near a point of its plan is on it (as late as that point)
    late_step_s: float = 1.0  # [s] between the lateness hypotheses tried for a drone on a plan
    max_late_s: float = 10.0  # [s] at most this much later than when last heard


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


def hovering(o: TrafficEntry, cfg: DeconflictConfig) -> bool:
    return float(np.linalg.norm(o.v_W)) < cfg.hover_speed_m_s


def waiting_for(me: str, other: TrafficEntry, cfg: DeconflictConfig) -> bool:
    """Whether `other` hovers waiting for `me` to pass."""
    return hovering(other, cfg) and me in other.giving_way_to


def goes_first(me: str, waited_for: list[TrafficEntry], cfg: DeconflictConfig = DeconflictConfig()) -> bool:
    """Whether `me`, hovering for the drones `waited_for`, should stop waiting now: each of them
    hovers waiting for us in turn (everyone gives way to a hovering drone, so each waits for the
    other), and we come first in the team's order (the smaller id, as moving drones are given way
    to). The other one goes on waiting, and gives way to us once we move."""
    return bool(waited_for) and all(waiting_for(me, o, cfg) and me < o.drone_id for o in waited_for)


def owes_way(me: str, other: TrafficEntry, cfg: DeconflictConfig) -> bool:
    """Whether `me` must give way to `other`."""
    return hovering(other, cfg) or other.drone_id < me


def blockers(
    me: str,
    a_W: np.ndarray,
    b_W: np.ndarray,
    others: list[TrafficEntry],
    now_s: float,
    cfg: DeconflictConfig = DeconflictConfig(),
    yield_to_all: bool = False,
) -> list[TrafficEntry]:
    """The drones that a leg a -> b would pass too close to and that `me` owes the way (every one
    of them with `yield_to_all`: a fast flight cannot count on the others to stop in time)."""
    out = []
    a, b = np.asarray(a_W, float), np.asarray(b_W, float)
    ts = now_s + np.linspace(0.0, cfg.horizon_s, 9)
    for o in others:
        if o.drone_id == me or now_s - o.t_s > cfg.max_age_s:
            continue
        if not yield_to_all and not owes_way(me, o, cfg):
            continue
        if (
            min(
                point_segment_distance(q, a, b)
                for q in predicted(o, ts, now_s, cfg, hovering_stays=True).reshape(-1, 3)
            )
            < cfg.radius_m
        ):
            out.append(o)
    return out


def conflicts_in_time(
    me: str,
    own_W: np.ndarray,
    dt_s: float,
    others: list[TrafficEntry],
    now_s: float,
    radius_m: float,
    cfg: DeconflictConfig = DeconflictConfig(),
    extra_late_s: float = 0.0,
    stale: bool = False,
) -> list[TrafficEntry]:
    """The drones that come within `radius_m` of us at the same moment over our planned next
    seconds, `own_W[k]` being where we will be k * dt_s from now, each other drone predicted (by
    its plan, or its last velocity: `predicted`). For a flight whose timing is known (SCP): a drone
    ahead going our way is no conflict, and a hovering drone is one exactly when our path passes
    it. Own points given
    as NaN are not checked (e.g. those in comm, when checking only the stretches out of it);
    `extra_late_s` allows drones on a plan to fall further behind it (see `predicted`); `stale`
    also counts plans heard before their drones left comm (`current`)."""
    own = np.asarray(own_W, float).reshape(-1, 3)
    ts = now_s + np.arange(len(own)) * dt_s
    out = []
    for o in others:
        if o.drone_id == me or not (current(o, now_s, cfg) if stale else now_s - o.t_s <= cfg.max_age_s):
            continue
        d = np.linalg.norm(predicted(o, ts, now_s, cfg, extra_late_s, hovering_stays=not stale) - own, axis=-1)
        d = d[np.isfinite(d)]  # own points left out (NaN), or beyond what `o` predicts
        if d.size and float(np.min(d)) < radius_m:
            out.append(o)
    return out


def heard(others: Sequence[TrafficEntry], now_s: float, max_age_s: float) -> list[TrafficEntry]:
    """The other drones of a traffic report worth predicting now: those heard within `max_age_s`,
    and (even from a report heard before we left comm) those on a plan, which predicts them longer."""
    return [e for e in others if now_s - e.t_s <= max_age_s or e.plan.points_W]


def plan_times(plan: PlannedPath) -> np.ndarray:
    return plan.t0_s + plan.dt_s * np.arange(len(plan.points_W))


def plan_at(plan: PlannedPath, t_s: np.ndarray) -> np.ndarray:
    """Where `plan` puts the drone at sim times `t_s` (..., 3): interpolated, at its first point
    before it starts and at rest at its last point after it ends."""
    pts = np.asarray(plan.points_W, float)
    if len(pts) == 1 or plan.dt_s <= 0.0:
        return np.broadcast_to(pts[-1], np.shape(t_s) + (3,)).copy()
    x = np.clip((np.asarray(t_s, float) - plan.t0_s) / plan.dt_s, 0.0, len(pts) - 1.0)
    k = np.minimum(np.floor(x).astype(int), len(pts) - 2)
    f = (x - k)[..., None]
    return pts[k] + f * (pts[k + 1] - pts[k])


def plan_lateness(o: TrafficEntry, cfg: DeconflictConfig = DeconflictConfig()) -> float | None:
    """How late (s, >= 0) `o`'s drone ran on its plan when last heard: the plan point nearest to
    where it was (the latest of those as near, e.g. along a pause), if within `plan_match_m`;
    never early, so no plan point after then counts. None if it was off its plan or has none."""
    if not o.plan.points_W:
        return None
    times = plan_times(o.plan)
    d = np.linalg.norm(np.asarray(o.plan.points_W, float) - np.asarray(o.p_W, float), axis=1)
    d[times > o.t_s + o.plan.dt_s] = np.inf
    if float(np.min(d)) > cfg.plan_match_m:
        return None
    nearest = d <= float(np.min(d)) + 0.1 * cfg.plan_match_m
    return max(0.0, float(o.t_s - np.max(times[nearest])))


def current(o: TrafficEntry, now_s: float, cfg: DeconflictConfig = DeconflictConfig()) -> bool:
    """Whether `o` still predicts where its drone is: a recent report, or a plan it was on that
    it may still be flying (however late it may since have run)."""
    if now_s - o.t_s <= cfg.max_age_s:
        return True
    lateness = plan_lateness(o, cfg)
    return lateness is not None and now_s <= plan_times(o.plan)[-1] + lateness + cfg.max_late_s


def predicted(
    o: TrafficEntry,
    t_s: np.ndarray,
    now_s: float,
    cfg: DeconflictConfig = DeconflictConfig(),
    extra_late_s: float = 0.0,
    hovering_stays: bool = False,
) -> np.ndarray:
    """Where `o`'s drone may be at sim times `t_s`: (hypotheses, len(t_s), 3). On its plan: one row
    per lateness from its lateness when last heard to that plus the time since (at most
    `max_late_s`) plus `extra_late_s`, in `late_step_s` steps; otherwise (or hovering, with
    `hovering_stays`) one row, at its last velocity, up to `horizon_s` from now (NaN beyond: a
    guess that old says nothing)."""
    t_s = np.asarray(t_s, float)
    lateness = None if hovering_stays and hovering(o, cfg) else plan_lateness(o, cfg)
    if lateness is None:
        out = np.asarray(o.p_W, float) + np.outer(t_s - o.t_s, np.asarray(o.v_W, float))
        out[t_s > now_s + cfg.horizon_s + 1e-9] = np.nan
        return out[None]
    spread = min(max(now_s - o.t_s, 0.0), cfg.max_late_s) + extra_late_s
    lates = lateness + np.arange(0.0, spread + 1e-9, cfg.late_step_s)
    if lates[-1] < lateness + spread - 1e-9:
        lates = np.append(lates, lateness + spread)
    return plan_at(o.plan, t_s[None, :] - lates[:, None])
