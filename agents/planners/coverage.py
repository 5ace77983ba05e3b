"""Explorer coverage: a wide survey ring round the structure, split among the explorers (pure).

The structure's footprint (the convex hull of every box corner, seen from above) is offset outward
far enough that the explorer's level camera sees each side of the structure whole, ground to top,
from the ring (used to `fov_use` of its vertical half-FOV, within `range_use` of its range): then
one lap finds every POI on the outside and the explorers can report it early. A structure too tall
for one ring within range gets several rings, at the middles of equal height bands, flown back and
forth. The ring is cut into one arc per explorer at the point nearest the GCS and the point
opposite; neighbouring arcs leave a gap of `arc_gap_m` at each end so two explorers turning
together stay apart. Which explorer flies which arc, and which way, is chosen so that the GCS hears
soonest of what they see of the structure (`survey_options`): a report goes out as soon as the
explorer is in comm, so an arc flown from the GCS end reports what its first stretch sees at once.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np

from protocol.camera import MAX_VIEW_ANGLE_DEG, CameraModel, in_fov_many, to_camera
from protocol.errors import ConfigError
from protocol.geometry import OrientedBox, link_open, quat_from_yaw, segment_crosses_polygon_2d, segments_blocked


@dataclass(frozen=True, slots=True)
class CoverageConfig:
    min_altitude_m: float = 8.0  # [m] above the photographers waiting near the GCS (6 m)
    min_standoff_m: float = 12.0  # [m] never nearer the footprint than this
    fov_use: float = 0.9  # [-] of the camera's vertical half-FOV spanned to a band's top and bottom
    range_use: float = 0.8  # [-] of the camera's range, to a band's top and bottom at the hull
    min_rings: int = 1  # [-] at least this many height bands
    band_heights: tuple[float, ...] = (0.4, 0.5)  # [-] ring heights tried, as fractions of a band
    ring_step_m: float = 2.0  # [m] spacing of ring points
    arc_step_deg: float = 15.0  # [deg] corner arcs are cut into steps of this size
    arc_gap_m: float = 6.0  # [m] left between neighbouring explorers' arcs, at each end
    survey_m_s: float = 10.0  # [m/s] along the ring (for choosing arcs)
    transit_m_s: float = 8.0  # [m/s] to the ring and back into comm (for choosing arcs)
    report_range_use: float = 0.8  # [-] of the comm range: where "back in comm" is counted from
    surface_step_m: float = 4.0  # [m] spacing of the surface points the arcs are chosen by
    view_angle_deg: float = MAX_VIEW_ANGLE_DEG  # [deg] a surface is seen this far off its normal
    exact_max_explorers: int = 5  # [-] up to this many, every assignment of arcs is tried

    def __post_init__(self) -> None:
        if not 0 < self.fov_use <= 1 or not 0 < self.range_use <= 1:
            raise ConfigError(f"coverage.fov_use/range_use: must be in (0, 1], got {self.fov_use}/{self.range_use}")
        if not (self.survey_m_s > 0 and self.transit_m_s > 0):
            raise ConfigError("coverage.survey_m_s/transit_m_s: must be > 0")
        if not self.min_standoff_m > 0:
            raise ConfigError(f"coverage.min_standoff_m: must be > 0, got {self.min_standoff_m}")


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


def offset_ring(
    hull_ccw: np.ndarray, standoff_m: float, step_m: float, arc_step_deg: float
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


def survey_rings(top_m: float, tan_half_v: float, range_m: float, cfg: CoverageConfig) -> tuple[np.ndarray, float]:
    """(altitudes, standoff) [m]: the fewest equal height bands, each seen whole from a ring within
    it, whose top and bottom stay within `range_use` of the camera's range at that standoff. Each
    ring flies as low in its band as that allows (`band_heights`, lowest first, never below
    `min_altitude_m`): from below, the camera sees under overhangs (wires, decks)."""
    n = cfg.min_rings
    while True:
        band = top_m / n
        for frac in cfg.band_heights:
            altitudes = np.maximum(cfg.min_altitude_m, (np.arange(n) + frac) * band)
            reach = max(
                float(np.max(altitudes - np.arange(n) * band)), float(np.max((np.arange(n) + 1) * band - altitudes))
            )
            standoff = max(cfg.min_standoff_m, reach / (tan_half_v * cfg.fov_use))
            if math.hypot(standoff, reach) <= cfg.range_use * range_m or n >= 16:
                return altitudes, standoff
        n += 1


def ring_arcs(
    boxes: list[OrientedBox], antenna_W: np.ndarray, n_explorers: int, standoff_m: float, cfg: CoverageConfig
) -> tuple[list[tuple[np.ndarray, np.ndarray]], np.ndarray]:
    """The ring `standoff_m` outside the footprint cut into one arc per explorer, each (points (k, 2),
    outward normals (k, 2)) from its end nearer the GCS; and the footprint's hull."""
    hull = convex_hull_2d(np.vstack([b.corners_W() for b in boxes]))
    ring, normals = offset_ring(hull, standoff_m, cfg.ring_step_m, cfg.arc_step_deg)
    # Start the ring at the point nearest the GCS so the arcs begin (and end) near it.
    start = int(np.argmin(np.linalg.norm(ring - np.asarray(antenna_W)[:2], axis=1)))
    ring, normals = np.roll(ring, -start, axis=0), np.roll(normals, -start, axis=0)
    ring, normals = np.vstack([ring, ring[:1]]), np.vstack([normals, normals[:1]])
    cum = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(ring, axis=0), axis=1))])
    gap = min(cfg.arc_gap_m, cum[-1] / (4 * n_explorers)) if n_explorers > 1 else 0.0
    arcs = []
    for k in range(n_explorers):
        lo, hi = cum[-1] * k / n_explorers + gap, cum[-1] * (k + 1) / n_explorers - gap
        sel = (cum >= lo - 1e-9) & (cum <= hi + 1e-9)
        arc, arc_n = ring[sel], normals[sel]
        if k % 2 == 1:
            arc, arc_n = arc[::-1], arc_n[::-1]  # odd arcs run the other way from the GCS end
        arcs.append((arc, arc_n))
    return arcs, hull


def ground_distance(a: np.ndarray, b: np.ndarray, hull_ccw: np.ndarray) -> float:
    """Flight distance estimate between two points outside the footprint: straight, or round the
    hull (its perimeter the shorter way between the nearest corners) when the line crosses it."""
    a, b = np.asarray(a, float)[:2], np.asarray(b, float)[:2]
    if len(hull_ccw) < 3 or not segment_crosses_polygon_2d(a, b, hull_ccw):
        return float(np.linalg.norm(b - a))
    edges = np.linalg.norm(np.roll(hull_ccw, -1, axis=0) - hull_ccw, axis=1)
    cum = np.concatenate([[0.0], np.cumsum(edges)])
    ia = int(np.argmin(np.linalg.norm(hull_ccw - a, axis=1)))
    ib = int(np.argmin(np.linalg.norm(hull_ccw - b, axis=1)))
    along = abs(cum[ib] - cum[ia])
    return float(np.linalg.norm(hull_ccw[ia] - a) + min(along, cum[-1] - along) + np.linalg.norm(b - hull_ccw[ib]))


def structure_surface(boxes: list[OrientedBox], step_m: float) -> tuple[np.ndarray, np.ndarray]:
    """Points (n, 3) spread `step_m` apart over the open side and top faces of the boxes, just
    outside them, with their outward normals (n, 3): where POIs can show. A face (or the part of
    one) covered by another box, and the bottom faces, are left out."""
    points, normals = [], []
    for box in boxes:
        for axis, sign in ((0, -1.0), (0, 1.0), (1, -1.0), (1, 1.0), (2, 1.0)):
            u, w = [k for k in range(3) if k != axis]
            nu = max(1, int(math.ceil(2 * box.half_m[u] / step_m)))
            nw = max(1, int(math.ceil(2 * box.half_m[w] / step_m)))
            gu = (np.arange(nu) + 0.5) / nu * 2 - 1
            gw = (np.arange(nw) + 0.5) / nw * 2 - 1
            local = np.zeros((nu * nw, 3))
            local[:, u] = np.repeat(gu, nw) * box.half_m[u]
            local[:, w] = np.tile(gw, nu) * box.half_m[w]
            local[:, axis] = sign * (box.half_m[axis] + 0.1)
            n_L = np.zeros(3)
            n_L[axis] = sign
            points.append(box.to_world(local))
            normals.append(np.repeat((box.R_LW @ n_L)[None, :], len(local), axis=0))
    pts, nrm = np.vstack(points), np.vstack(normals)
    open_ = ~np.any([box.contains(pts) for box in boxes], axis=0)
    return pts[open_], nrm[open_]


def first_seen(
    path_W: np.ndarray,
    yaws_rad: np.ndarray,
    surface_W: np.ndarray,
    normals_W: np.ndarray,
    boxes: list[OrientedBox],
    camera: CameraModel,
    max_view_angle_deg: float,
) -> np.ndarray:
    """For each surface point, the index of the first pose along the path (level camera at
    `path_W` facing `yaws_rad`) that sees it: in the camera's view and range, within the view angle
    of its normal, no box in between; len(path) where none does."""
    first = np.full(len(surface_W), len(path_W))
    cos_max = math.cos(math.radians(max_view_angle_deg))
    for j in range(len(path_W) - 1, -1, -1):
        d = path_W[j] - surface_W
        r_S = to_camera(surface_W, path_W[j], np.array(quat_from_yaw(float(yaws_rad[j]))))
        cand = in_fov_many(camera, r_S) & (np.sum(d * normals_W, axis=1) >= np.linalg.norm(d, axis=1) * cos_max)
        idx = np.flatnonzero(cand)
        if len(idx):
            seen = idx[~segments_blocked(surface_W[idx], path_W[j], boxes)]
            first[seen] = j
    return first


Choice = tuple[tuple[int, ...], tuple[int, ...]]  # (arc per explorer, 1 where it flies that arc reversed)


@dataclass(frozen=True)
class SurveyOptions:
    """The ways the explorers can fly the ring, and when the GCS would hear what each sees."""

    laps: int  # [-] rings flown, one per altitude
    flown: dict[tuple[int, int], tuple[np.ndarray, np.ndarray]]  # (arc, reversed) -> points (m, 3), yaws (m,)
    starts_of_arcs: list[np.ndarray]  # (2,) [m] each arc's first point from the GCS end
    # choice -> report time [s] of each surface point some arc sees (empty beyond exact_max_explorers)
    reports: dict[Choice, np.ndarray]

    def cost(self, choice: Choice) -> float:
        """The last report plus the mean one: finds that reach the GCS early put photographers to work early."""
        times = self.reports[choice]
        return float(np.max(times) + np.mean(times)) if len(times) else 0.0


def survey_options(
    boxes: list[OrientedBox],
    antenna_W: np.ndarray,
    starts_W: list[np.ndarray],
    camera: CameraModel,
    comm_range_m: float,
    cfg: CoverageConfig = CoverageConfig(),
) -> SurveyOptions:
    """Every assignment of the ring's arcs to the explorers and way round each is flown, with the
    time [s] from the start at which the GCS hears of each point of the structure's surface
    (`structure_surface`): at the first ring point from which it is seen, if that has the GCS link
    (within `report_range_use` of the comm range, a clear line to the antenna), else at the next
    that has, or after the flight back into comm from the arc's end.

    (The camera is wide and the ring far out: an arc begun in comm already sees much of the
    structure, which the ring's points alone, counted evenly, do not show.)"""
    n = len(starts_W)
    top = float(max(np.max(b.corners_W()[:, 2]) for b in boxes))
    altitudes, standoff = survey_rings(top, camera.tan_half_y, camera.far_m, cfg)
    arcs, hull = ring_arcs(boxes, antenna_W, n, standoff, cfg)
    starts = [np.asarray(p, float)[:2] for p in starts_W]
    antenna = np.asarray(antenna_W, float)
    step_s = cfg.ring_step_m / cfg.survey_m_s
    surface, normals = structure_surface(boxes, cfg.surface_step_m)

    flown: dict[tuple[int, int], tuple[np.ndarray, np.ndarray]] = {}
    for k, (arc, arc_n) in enumerate(arcs):
        for r in (0, 1):
            a, a_n = (arc[::-1], arc_n[::-1]) if r else (arc, arc_n)
            laps = [slice(None, None, -1) if lap % 2 else slice(None) for lap in range(len(altitudes))]
            pts = np.vstack([np.column_stack([a[o], np.full(len(a), z)]) for o, z in zip(laps, altitudes)])
            nrm = np.vstack([a_n[o] for o in laps])
            flown[k, r] = pts, np.arctan2(-nrm[:, 1], -nrm[:, 0])  # the camera faces inward
    options = SurveyOptions(len(altitudes), flown, [arc[0] for arc, _ in arcs], {})
    if n > cfg.exact_max_explorers:
        return options

    # Along each way of flying each arc: the point that first sees each surface point, and the
    # point at which the GCS then hears it (len(path): after the flight back into comm).
    heard_at = {}
    for key, (path, yaws) in flown.items():
        first = first_seen(path, yaws, surface, normals, boxes, camera, cfg.view_angle_deg)
        comm = [link_open(q, antenna, boxes, cfg.report_range_use * comm_range_m) for q in path] + [True]
        next_in = np.empty(len(path) + 1, dtype=int)
        next_in[-1] = len(path)
        for j in range(len(path) - 1, -1, -1):
            next_in[j] = j if comm[j] else next_in[j + 1]
        heard_at[key] = np.where(first < len(path), next_in[np.minimum(first, len(path))], -1)
    seen = np.any([h >= 0 for h in heard_at.values()], axis=0)  # by some arc: the points that count

    def report_times(i: int, k: int, r: int) -> np.ndarray:
        path = flown[k, r][0]
        t0 = ground_distance(starts[i], path[0], hull) / cfg.transit_m_s
        back = max(0.0, ground_distance(path[-1], antenna, hull) - cfg.report_range_use * comm_range_m)
        t_pts = t0 + step_s * np.arange(len(path) + 1.0)
        t_pts[-1] = t_pts[-2] + back / cfg.transit_m_s
        h = heard_at[k, r][seen]
        return np.where(h >= 0, t_pts[h], np.inf)

    each = {(i, k, r): report_times(i, k, r) for i in range(n) for k in range(n) for r in (0, 1)}
    for choice in itertools.product(itertools.permutations(range(n)), itertools.product((0, 1), repeat=n)):
        options.reports[choice] = np.min([each[i, choice[0][i], choice[1][i]] for i in range(n)], axis=0)
    return options


def coverage_layers(
    boxes: list[OrientedBox],
    antenna_W: np.ndarray,
    starts_W: list[np.ndarray],
    index: int,
    camera: CameraModel,
    comm_range_m: float,
    cfg: CoverageConfig = CoverageConfig(),
) -> list[CoverageLayer]:
    """The rings explorer `index` flies, in flight order, given every explorer's start position
    (the same list, in the same order, for every explorer, so they agree without talking): the
    choice of `survey_options` whose reports reach the GCS soonest (`SurveyOptions.cost`)."""
    n = len(starts_W)
    if not 0 <= index < n:
        raise ConfigError(f"coverage: explorer index {index} outside 0..{n - 1}")
    options = survey_options(boxes, antenna_W, starts_W, camera, comm_range_m, cfg)
    if options.reports:
        perm, dirs = min(options.reports, key=options.cost)
    else:  # too many to try every way: nearest arc starts, from the GCS end
        perm = tuple(assign_arcs([np.asarray(p, float)[:2] for p in starts_W], options.starts_of_arcs))
        dirs = (0,) * n
    path, yaws = options.flown[perm[index], dirs[index]]
    return [CoverageLayer(path[ix], yaws[ix]) for ix in np.split(np.arange(len(path)), options.laps)]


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
