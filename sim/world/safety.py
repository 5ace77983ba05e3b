"""Collision and separation monitoring on every ground-truth state (pure).

A drone is a sphere of `vehicle_radius_m`. A collision is an entry into contact (with a structure
box or another drone); staying in contact is one collision. Nothing between two states is missed,
however far apart they are (a slow world loop, a dropped state): between two consecutive states a
drone is taken to fly the straight segment, which is swept against every box, and two drones are
judged on their closest approach while both move linearly (`sim/world/tracks.py`). A collision is
reported at the time and place of first contact along the segment. Separation statistics cover
drones in the air: the closest approach overall and between photographers.
"""

from __future__ import annotations

import math
from collections import defaultdict
from collections.abc import Iterable
from dataclasses import dataclass, field

import numpy as np

from protocol.geometry import OrientedBox, closest_approach, first_within
from protocol.messages import VehicleState, vec3
from protocol.scenario import role_of
from sim.world.tracks import AT_END, OUT, Track

# A grid pass of the contact search narrows its bracket by this many points [-]; six passes pin
# the first contact to a few millionths of the segment.
_GRID_POINTS = 17
_GRID_PASSES = 6


@dataclass(frozen=True, slots=True)
class CollisionEvent:
    t_s: float  # [s] sim time of first contact
    drone_id: str
    other: str  # a box name or another drone's id
    p_W: tuple[float, float, float]  # [m] [frame ENU] where the drone was at first contact


@dataclass
class SeparationSample:
    t_s: float  # [s] the end of the stretch of time this sample covers
    min_m: float  # closest approach of two airborne drones over that stretch (inf with fewer than two)
    mean_m: float  # mean distance between airborne drones at t_s
    min_photographers_m: float  # closest approach of two airborne photographers over that stretch


@dataclass(frozen=True, slots=True)
class ClosestApproach:
    """The closest two airborne drones came: when (the instant on their linear motion), who, how near."""

    t_s: float  # [s] sim time
    pair: tuple[str, str]  # [-] the two drone ids, sorted
    distance_m: float  # [m] centre to centre


@dataclass
class SafetyMonitor:
    boxes: list[OrientedBox]
    vehicle_radius_m: float = 0.3
    collisions: list[CollisionEvent] = field(default_factory=list)
    min_separation_m: float = math.inf
    min_photographer_separation_m: float = math.inf
    closest: ClosestApproach | None = None  # of any two airborne drones
    closest_photographers: ClosestApproach | None = None  # of two airborne photographers
    samples: list[SeparationSample] = field(default_factory=list)
    _in_contact: set[tuple[str, str]] = field(default_factory=set)
    _tracks: dict[str, Track] = field(default_factory=dict)
    _pairs_done_s: float = -math.inf  # [s] drone pairs are judged up to this sim time

    def __post_init__(self) -> None:
        # A box's bounding sphere: segments farther from its centre than this plus the radius
        # cannot touch it, so the slab test runs on the few that pass (one numpy call per update).
        self._centres_W = np.array([b.center_W for b in self.boxes]).reshape(-1, 3)
        self._bound_m = np.array([float(np.linalg.norm(b.half_m)) for b in self.boxes])

    def forget(self, drone_ids: Iterable[str]) -> None:
        """Drop drones no longer heard: their contacts end and the next state heard starts anew."""
        gone = set(drone_ids) & set(self._tracks)
        for drone_id in gone:
            del self._tracks[drone_id]
        if gone:
            self._in_contact = {c for c in self._in_contact if not gone & set(c)}

    def update(self, states: Iterable[VehicleState]) -> list[CollisionEvent]:
        """Check newly received truth states (any drones, each drone's in time order; a state not
        newer than that drone's last is ignored); returns the collisions they began, by time."""
        segments: dict[str, list[tuple[float, tuple, float, tuple, bool]]] = defaultdict(list)
        for s in states:
            track = self._tracks.setdefault(s.drone_id, Track())
            prev = (track.t_s[-1], track.p_W[-1], track.in_air[-1]) if track.t_s else None
            if not track.add(s):
                continue
            swept = prev is not None and prev[2] and s.in_air
            t0, p0 = (prev[0], prev[1]) if swept and prev is not None else (s.t_s, s.p_W)
            segments[s.drone_id].append((t0, p0, s.t_s, s.p_W, s.in_air))
        new = self._sweep_boxes(segments) + self._sweep_pairs()
        new.sort(key=lambda e: (e.t_s, e.drone_id, e.other))
        self.collisions.extend(new)
        return new

    def _sweep_boxes(self, segments: dict[str, list[tuple[float, tuple, float, tuple, bool]]]) -> list[CollisionEvent]:
        """Each drone's new segments, in order, against every box grown by the vehicle radius."""
        flat = [(d, *seg) for d, segs in segments.items() for seg in segs]
        if not flat or not self.boxes:
            return []
        a = np.array([f[2] for f in flat], float)
        b = np.array([f[4] for f in flat], float)
        _tau, d_m = closest_approach(a[:, None], b[:, None], self._centres_W[None], self._centres_W[None])
        near = d_m < self._bound_m + self.vehicle_radius_m
        new = []
        for i, (drone_id, t0, _p0, t1, _p1, in_air) in enumerate(flat):
            for k, box in enumerate(self.boxes):
                key = (drone_id, box.name)
                contact = _first_contact(box, a[i], b[i], self.vehicle_radius_m) if in_air and near[i, k] else None
                if contact is None:
                    self._in_contact.discard(key)
                    continue
                tau, still_in = contact
                if key not in self._in_contact:
                    new.append(
                        CollisionEvent(t0 + tau * (t1 - t0), drone_id, box.name, vec3(a[i] + tau * (b[i] - a[i])))
                    )
                if still_in:
                    self._in_contact.add(key)
                else:
                    self._in_contact.discard(key)
        return new

    def _sweep_pairs(self) -> list[CollisionEvent]:
        """Every pair of drones over the time both are known, from where the last update stopped to
        the latest instant every drone is known at."""
        ids = sorted(self._tracks)
        if not ids:
            return []
        tracks = [self._tracks[d] for d in ids]
        end_s = min(tr.last_s for tr in tracks)
        start_s = self._pairs_done_s if math.isfinite(self._pairs_done_s) else min(tr.t_s[0] for tr in tracks) - 1.0
        if end_s <= start_s:
            return []
        inner = [t for tr in tracks for t in tr.t_s if start_s < t < end_s]
        times = np.unique(np.array([start_s, end_s, *inner]))
        sampled = [tr.sample(times) for tr in tracks]
        pos = np.stack([s[0] for s in sampled])  # (drones, K+1, 3)
        mode = np.stack([s[1] for s in sampled])  # (drones, K)
        i, j = np.triu_indices(len(ids), 1)
        new = self._judge_pairs([(ids[x], ids[y]) for x, y in zip(i, j)], times, pos[i], pos[j], mode[i], mode[j])
        self._pairs_done_s = end_s
        for tr in tracks:
            tr.keep_from(end_s)
        return new

    def _judge_pairs(
        self,
        names: list[tuple[str, str]],
        times: np.ndarray,
        pa: np.ndarray,
        pb: np.ndarray,
        ma: np.ndarray,
        mb: np.ndarray,
    ) -> list[CollisionEvent]:
        """Contact and separation of drone pairs (P of them) on K intervals: positions (P, K+1, 3) of
        each pair's two drones and how each counts on every interval (P, K)."""
        mode = np.minimum(ma, mb)
        judged = mode != OUT
        at_end = (mode == AT_END)[..., None]
        a1, b1 = pa[:, 1:], pb[:, 1:]
        a0, b0 = np.where(at_end, a1, pa[:, :-1]), np.where(at_end, b1, pb[:, :-1])
        contact_m = 2.0 * self.vehicle_radius_m
        tau_closest, closest_m = closest_approach(a0, a1, b0, b1)
        first = first_within(a0, a1, b0, b1, contact_m)
        end_m = np.linalg.norm(b1 - a1, axis=-1)
        touch = judged & (closest_m < contact_m)
        in_at_end = judged & (end_m < contact_m)
        before = np.array([n in self._in_contact for n in names], dtype=bool).reshape(-1, 1)
        began = touch & ~np.concatenate([before, in_at_end[:, :-1]], axis=1)
        new = []
        for p, k in zip(*np.nonzero(began)):
            tau = float(first[p, k])
            t_s = float(times[k + 1]) if mode[p, k] == AT_END else float(times[k] + tau * (times[k + 1] - times[k]))
            first_id, second_id = names[p]
            new.append(CollisionEvent(t_s, first_id, second_id, vec3(a0[p, k] + tau * (a1[p, k] - a0[p, k]))))
        for p, name in enumerate(names):
            if in_at_end[p, -1]:
                self._in_contact.add(name)
            else:
                self._in_contact.discard(name)
        # the instant of each interval's closest approach (at its end when one drone only arrives)
        t_closest = np.where(mode == AT_END, times[1:], times[:-1] + tau_closest * np.diff(times))
        self._note_separation(names, times, np.where(judged, closest_m, np.inf), t_closest, end_m, judged[:, -1])
        return new

    def _note_separation(
        self,
        names: list[tuple[str, str]],
        times: np.ndarray,
        closest_m: np.ndarray,
        t_closest: np.ndarray,
        end_m: np.ndarray,
        up_at_end: np.ndarray,
    ) -> None:
        """One sample for the stretch just judged: closest approaches (P, K; inf where not judged)
        and their instants (P, K)."""
        photo = np.array([role_of(a) == role_of(b) == "photographer" for a, b in names], dtype=bool)
        overall = _closest_of(names, closest_m, t_closest, np.ones(len(names), bool))
        photographers = _closest_of(names, closest_m, t_closest, photo)
        if overall is not None and overall.distance_m < self.min_separation_m:
            self.min_separation_m, self.closest = overall.distance_m, overall
        if photographers is not None and photographers.distance_m < self.min_photographer_separation_m:
            self.min_photographer_separation_m, self.closest_photographers = photographers.distance_m, photographers
        mean = float(end_m[up_at_end].mean()) if up_at_end.any() else math.inf
        self.samples.append(
            SeparationSample(
                float(times[-1]),
                math.inf if overall is None else overall.distance_m,
                mean,
                math.inf if photographers is None else photographers.distance_m,
            )
        )


def _closest_of(
    names: list[tuple[str, str]], closest_m: np.ndarray, t_closest: np.ndarray, among: np.ndarray
) -> ClosestApproach | None:
    """The closest approach of the pairs `among` (P,) over the stretch; None if none was judged."""
    if not among.any():
        return None
    d = np.where(among[:, None], closest_m, np.inf)
    p, k = np.unravel_index(int(np.argmin(d)), d.shape)
    if not math.isfinite(float(d[p, k])):
        return None
    pair = tuple(sorted(names[p]))
    return ClosestApproach(float(t_closest[p, k]), (pair[0], pair[1]), float(d[p, k]))


def _first_contact(box: OrientedBox, a_W: np.ndarray, b_W: np.ndarray, radius_m: float) -> tuple[float, bool] | None:
    """Where along the segment a -> b a sphere of `radius_m` first touches `box` (its centre's
    signed distance below the radius): (fraction of the segment, whether it still touches at b),
    or None if it never does. The slab test on the box grown by the radius rules out most
    segments; within it the signed distance, convex along a line, gives the exact contact (a
    sphere is rounder than the grown box at its edges and corners)."""
    if not box.segment_intersects(a_W, b_W, radius_m):
        return None
    d_W = b_W - a_W

    def clearance(tau: np.ndarray) -> np.ndarray:
        return np.asarray(box.signed_distance(a_W + tau[:, None] * d_W)) - radius_m

    lo, hi, tau_min = 0.0, 1.0, 0.0
    for _ in range(_GRID_PASSES):  # the minimum: a convex function's lies beside its grid argmin
        grid = np.linspace(lo, hi, _GRID_POINTS)
        k = int(np.argmin(clearance(grid)))
        lo, hi, tau_min = float(grid[max(k - 1, 0)]), float(grid[min(k + 1, _GRID_POINTS - 1)]), float(grid[k])
    ends = clearance(np.array([0.0, tau_min, 1.0]))
    if ends[1] >= 0.0:
        return None
    if ends[0] < 0.0:
        return 0.0, bool(ends[2] < 0.0)
    lo, hi = 0.0, tau_min  # the first crossing: clearance falls monotonically on [0, tau_min]
    for _ in range(_GRID_PASSES):
        grid = np.linspace(lo, hi, _GRID_POINTS)
        k = int(np.argmax(clearance(grid) < 0.0))
        lo, hi = float(grid[max(k - 1, 0)]), float(grid[k])
    return hi, bool(ends[2] < 0.0)
