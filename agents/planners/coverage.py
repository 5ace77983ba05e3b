"""Explorer coverage: a boustrophedon over the structure's outside, split among the explorers (pure).

The structure's footprint (the convex hull of every box corner, seen from above) is offset outward
by `standoff_m`, giving a closed ring that no box can touch. The ring is cut into one arc per
explorer, starting at the point nearest the GCS, so every explorer begins and ends near the GCS
where its reports get through. Each explorer sweeps its arc back and forth at altitude layers from
low to above the structure, the camera turned towards the structure (inward). With an even number
of layers each explorer finishes at the GCS end of its arc. Neighbouring arcs leave a gap of
`arc_gap_m` at each end, so two explorers that start or turn together stay apart.
"""
from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np

from protocol.errors import ConfigError
from protocol.geometry import OrientedBox


@dataclass(frozen=True, slots=True)
class CoverageConfig:
    standoff_m: float = 12.0  # [m] ring distance outside the footprint
    layer_spacing_m: float = 20.0  # [m] at most this much between altitude layers
    lowest_layer_m: float = 8.0  # [m] above the photographers waiting near the GCS (6 m)
    above_top_m: float = 3.0  # [m] the highest layer flies this much above the structure
    ring_step_m: float = 2.0  # [m] spacing of ring points
    arc_step_deg: float = 15.0  # [deg] corner arcs are cut into steps of this size
    arc_gap_m: float = 6.0  # [m] left between neighbouring explorers' arcs, at each end

    def __post_init__(self) -> None:
        if not self.standoff_m > 0:
            raise ConfigError(f"coverage.standoff_m: must be > 0, got {self.standoff_m}")
        if not self.layer_spacing_m > 0:
            raise ConfigError(f"coverage.layer_spacing_m: must be > 0, got {self.layer_spacing_m}")


@dataclass(frozen=True)
class CoverageLayer:
    points_W: np.ndarray  # (k, 3) [m] along the explorer's arc at one altitude
    yaws_rad: np.ndarray  # (k,) [rad] camera heading at each point (towards the structure)


def convex_hull_2d(points: np.ndarray) -> np.ndarray:
    """Counter-clockwise convex hull (Andrew's monotone chain) of 2-D points."""
    pts = sorted(set(map(tuple, np.round(np.asarray(points, float)[:, :2], 9))))
    if len(pts) <= 2:
        return np.array(pts)

    def cross(o, a, b) -> float:
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    lower: list = []
    for p in pts:
        while len(lower) >= 2 and cross(lower[-2], lower[-1], p) <= 0:
            lower.pop()
        lower.append(p)
    upper: list = []
    for p in reversed(pts):
        while len(upper) >= 2 and cross(upper[-2], upper[-1], p) <= 0:
            upper.pop()
        upper.append(p)
    return np.array(lower[:-1] + upper[:-1])


def offset_ring(hull_ccw: np.ndarray, standoff_m: float, step_m: float, arc_step_deg: float
                ) -> tuple[np.ndarray, np.ndarray]:
    """Points (n, 2) of the closed ring `standoff_m` outside a convex polygon, and outward normals."""
    pts, normals = [], []
    n = len(hull_ccw)
    for i in range(n):
        prev, here, nxt = hull_ccw[i - 1], hull_ccw[i], hull_ccw[(i + 1) % n]
        e_in, e_out = here - prev, nxt - here
        n_in = np.array([e_in[1], -e_in[0]]) / np.linalg.norm(e_in)  # outward for a ccw polygon
        n_out = np.array([e_out[1], -e_out[0]]) / np.linalg.norm(e_out)
        a0, a1 = math.atan2(n_in[1], n_in[0]), math.atan2(n_out[1], n_out[0])
        sweep = (a1 - a0) % (2 * math.pi)
        steps = max(1, int(math.ceil(math.degrees(sweep) / arc_step_deg)))
        for k in range(steps + 1):  # the arc round this corner
            a = a0 + sweep * k / steps
            normal = np.array([math.cos(a), math.sin(a)])
            pts.append(here + standoff_m * normal)
            normals.append(normal)
        # the straight stretch along the next edge (its end is the next corner's first arc point)
        length = float(np.linalg.norm(e_out))
        for k in range(1, max(1, int(length // step_m))):
            pts.append(here + e_out * (k * step_m / length) + standoff_m * n_out)
            normals.append(n_out)
    return np.array(pts), np.array(normals)


def layer_altitudes(top_m: float, cfg: CoverageConfig) -> np.ndarray:
    highest = top_m + cfg.above_top_m
    span = max(highest - cfg.lowest_layer_m, 0.0)
    n = max(2, int(math.ceil(span / cfg.layer_spacing_m)) + 1)
    if n % 2:
        n += 1  # an even count ends each sweep at the GCS end of the arc
    return np.linspace(cfg.lowest_layer_m, highest, n)


def coverage_layers(boxes: list[OrientedBox], antenna_W: np.ndarray, starts_W: list[np.ndarray], index: int,
                    cfg: CoverageConfig = CoverageConfig()) -> list[CoverageLayer]:
    """The layers explorer `index` flies, in flight order, given every explorer's start position
    (the same list, in the same order, for every explorer, so they agree without talking)."""
    n_explorers = len(starts_W)
    if not 0 <= index < n_explorers:
        raise ConfigError(f"coverage: explorer index {index} outside 0..{n_explorers - 1}")
    corners = np.vstack([b.corners_W() for b in boxes])
    hull = convex_hull_2d(corners)
    ring, normals = offset_ring(hull, cfg.standoff_m, cfg.ring_step_m, cfg.arc_step_deg)
    # Start the ring at the point nearest the GCS so each arc begins (and ends) near it.
    start = int(np.argmin(np.linalg.norm(ring - np.asarray(antenna_W)[:2], axis=1)))
    ring, normals = np.roll(ring, -start, axis=0), np.roll(normals, -start, axis=0)
    ring, normals = np.vstack([ring, ring[:1]]), np.vstack([normals, normals[:1]])
    cum = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(ring, axis=0), axis=1))])
    # Neighbouring arcs meet where both explorers start (near the GCS) and turn: a gap keeps them apart.
    gap = min(cfg.arc_gap_m, cum[-1] / (4 * n_explorers)) if n_explorers > 1 else 0.0
    arcs = []
    for k in range(n_explorers):
        lo, hi = cum[-1] * k / n_explorers + gap, cum[-1] * (k + 1) / n_explorers - gap
        sel = (cum >= lo - 1e-9) & (cum <= hi + 1e-9)
        arc, arc_n = ring[sel], normals[sel]
        if k % 2 == 1:
            arc, arc_n = arc[::-1], arc_n[::-1]  # odd arcs are swept the other way from the GCS end
        arcs.append((arc, arc_n))
    arc, arc_n = arcs[assign_arcs([np.asarray(p)[:2] for p in starts_W], [a[0] for a, _ in arcs])[index]]
    yaws = np.arctan2(-arc_n[:, 1], -arc_n[:, 0])
    top = float(np.max(corners[:, 2]))
    layers = []
    for k, z in enumerate(layer_altitudes(top, cfg)):
        pts = np.column_stack([arc, np.full(len(arc), z)])
        if k % 2 == 0:
            layers.append(CoverageLayer(pts, yaws))
        else:
            layers.append(CoverageLayer(pts[::-1], yaws[::-1]))
    return layers


def assign_arcs(starts_xy: list[np.ndarray], arc_starts_xy: list[np.ndarray]) -> list[int]:
    """Arc index per explorer, minimising the total flight to the arcs' first points (so two
    explorers do not cross each other on the way there). Exact for up to 7 explorers."""
    n = len(starts_xy)
    cost = np.array([[float(np.linalg.norm(s - a)) for a in arc_starts_xy] for s in starts_xy])
    if n <= 7:
        best = min(itertools.permutations(range(n)), key=lambda perm: sum(cost[i, perm[i]] for i in range(n)))
        return list(best)
    order, free = [], set(range(n))
    for i in range(n):
        j = min(free, key=lambda j: cost[i, j])
        order.append(j)
        free.remove(j)
    return order
