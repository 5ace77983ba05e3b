"""Shared pure geometry: rotations, oriented boxes, segment/box slab tests, signed distance.

The one place this math lives; the relay, the world's sensors, the planners and the GCS import it.
Boxes are yawed about world z (every scenario structure is upright), stored with their rotation so a
test is a handful of numpy operations. Quaternions are scalar-first [w, x, y, z], body -> world.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field

import numpy as np

# Segments shorter than this are treated as points by the slab test [m].
_EPS_LEN_M = 1e-9

# A small vector (a point, direction or quaternion) as a tuple, list or numpy array.
FloatVector = Sequence[float] | np.ndarray


def rot_z(yaw_rad: float) -> np.ndarray:
    """Rotation matrix of a yaw about +z (takes local vectors into the parent frame)."""
    c, s = math.cos(yaw_rad), math.sin(yaw_rad)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def quat_to_rot(q: FloatVector) -> np.ndarray:
    """Rotation matrix of a unit quaternion [w, x, y, z] (body -> world for q_BW)."""
    w, x, y, z = q
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def quat_from_yaw(yaw_rad: float) -> tuple[float, float, float, float]:
    """Quaternion [w, x, y, z] of a pure yaw about +z."""
    return (math.cos(yaw_rad / 2), 0.0, 0.0, math.sin(yaw_rad / 2))


def _yaw_terms(w, x, y, z):
    """(sin, cos) up to a common positive factor of the yaw of [w, x, y, z] (scalars or arrays)."""
    return 2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z)


def yaw_of_quat(q):
    """Yaw [rad] in [-pi, pi] (rotation about +z, from +x towards +y) of a quaternion [w, x, y, z].

    The heading of body x projected on the horizontal plane (ZYX Euler yaw), so it holds for a
    tilted attitude too. `q` is one quaternion (returns a float) or an (N, 4) array (returns N).
    """
    if isinstance(q, np.ndarray) and q.ndim > 1:
        return np.arctan2(*_yaw_terms(q[..., 0], q[..., 1], q[..., 2], q[..., 3]))
    w, x, y, z = q
    return math.atan2(*_yaw_terms(float(w), float(x), float(y), float(z)))


def euler_zyx_of_quat(q):
    """(roll, pitch, yaw) [rad] of a unit quaternion [w, x, y, z], ZYX (aerospace) convention:
    floats for one quaternion, arrays for an (N, 4) array.

    Pure math: the frames the quaternion maps between are the caller's (FRD->NED for MAVLink).
    """
    qa = np.asarray(q, dtype=float)
    w, x, y, z = np.moveaxis(qa, -1, 0)
    roll = np.arctan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    pitch = np.arcsin(np.clip(2.0 * (w * y - z * x), -1.0, 1.0))
    if qa.ndim == 1:
        return float(roll), float(pitch), yaw_of_quat(qa)
    return roll, pitch, yaw_of_quat(qa)


def wrap_angle(a_rad: float) -> float:
    """Angle wrapped into (-pi, pi] (pi stays pi, -pi becomes pi)."""
    a = math.fmod(float(a_rad) + math.pi, 2.0 * math.pi)
    if a <= 0.0:
        a += 2.0 * math.pi
    return a - math.pi


@dataclass(frozen=True)
class OrientedBox:
    """A box yawed about world z. `R_LW` takes box-local vectors into the world frame."""

    center_W: np.ndarray  # [m] [frame ENU] centre
    half_m: np.ndarray  # [m] half extents along the box's own x, y, z
    yaw_rad: float = 0.0  # [rad] rotation about world z
    name: str = ""
    R_LW: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "center_W", np.asarray(self.center_W, dtype=float).reshape(3))
        object.__setattr__(self, "half_m", np.asarray(self.half_m, dtype=float).reshape(3))
        object.__setattr__(self, "R_LW", rot_z(self.yaw_rad))

    @staticmethod
    def from_size(center_W: FloatVector, size_m: FloatVector, yaw_rad: float = 0.0, name: str = "") -> OrientedBox:
        return OrientedBox(np.asarray(center_W, float), np.asarray(size_m, float) / 2.0, yaw_rad, name)

    def inflated(self, margin_m: float) -> OrientedBox:
        """The same box grown by `margin_m` on every face."""
        return OrientedBox(self.center_W, self.half_m + margin_m, self.yaw_rad, self.name)

    def to_local(self, p_W: np.ndarray) -> np.ndarray:
        """Points (…, 3) from world into box-local coordinates."""
        return (np.asarray(p_W, float) - self.center_W) @ self.R_LW

    def to_world(self, p_L: np.ndarray) -> np.ndarray:
        return np.asarray(p_L, float) @ self.R_LW.T + self.center_W

    def contains(self, p_W: np.ndarray, margin_m: float = 0.0) -> np.bool_ | np.ndarray:
        """Whether points lie inside the box grown by `margin_m` (boundary counts as inside)."""
        local = np.abs(self.to_local(p_W))
        return np.all(local <= self.half_m + margin_m, axis=-1)

    def signed_distance(self, p_W: np.ndarray) -> float | np.ndarray:
        """Signed distance [m] from points to the surface: > 0 outside, < 0 inside."""
        q = np.abs(self.to_local(p_W)) - self.half_m
        outside = np.linalg.norm(np.maximum(q, 0.0), axis=-1)
        inside = np.minimum(np.max(q, axis=-1), 0.0)
        return outside + inside

    def corners_W(self) -> np.ndarray:
        """The eight corners (8, 3) in the world frame."""
        signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], float)
        return self.to_world(signs * self.half_m)

    def segment_intersects(self, a_W: np.ndarray, b_W: np.ndarray, margin_m: float = 0.0) -> bool:
        """Slab test: whether the closed segment a->b touches the box grown by `margin_m`."""
        a_L = self.to_local(a_W)
        d_L = self.to_local(b_W) - a_L
        half = self.half_m + margin_m
        t_lo, t_hi = 0.0, 1.0
        for k in range(3):
            if abs(d_L[k]) < _EPS_LEN_M:
                if abs(a_L[k]) > half[k]:
                    return False
                continue
            t1 = (-half[k] - a_L[k]) / d_L[k]
            t2 = (half[k] - a_L[k]) / d_L[k]
            if t1 > t2:
                t1, t2 = t2, t1
            t_lo, t_hi = max(t_lo, t1), min(t_hi, t2)
            if t_lo > t_hi:
                return False
        return True

    def segments_intersect(self, a_W: np.ndarray, b_W: np.ndarray, margin_m: float = 0.0) -> np.ndarray:
        """The slab test of `segment_intersects` for many segments at once: a_W, b_W (N, 3) or (3,)
        -> (N,) bool. (The one-segment version stays scalar: the A* planner calls it in its inner loop.)"""
        return np.isfinite(self.segments_entry(a_W, b_W, margin_m))

    def segments_entry(self, a_W: np.ndarray, b_W: np.ndarray, margin_m: float = 0.0) -> np.ndarray:
        """Where each segment a->b first touches the box grown by `margin_m`, as the fraction of
        the way from a (0 for a inside it), inf where it does not: (N,) (a ray cast, e.g. LiDAR)."""
        a_L = np.atleast_2d(self.to_local(a_W))
        d_L = np.atleast_2d(self.to_local(b_W)) - a_L
        a_L, d_L = np.broadcast_arrays(a_L, d_L)
        half = self.half_m + margin_m
        flat = np.abs(d_L) < _EPS_LEN_M
        with np.errstate(divide="ignore", invalid="ignore"):
            t1, t2 = (-half - a_L) / d_L, (half - a_L) / d_L
        t_lo = np.max(np.where(flat, -np.inf, np.minimum(t1, t2)), axis=-1, initial=0.0)
        t_hi = np.min(np.where(flat, np.inf, np.maximum(t1, t2)), axis=-1, initial=1.0)
        hit = (t_lo <= t_hi) & ~np.any(flat & (np.abs(a_L) > half), axis=-1)
        return np.where(hit, t_lo, np.inf)


def segment_crosses_polygon_2d(a: np.ndarray, b: np.ndarray, poly_ccw: np.ndarray) -> bool:
    """Whether the 2-D segment a -> b passes through the inside of a convex ccw polygon (touching
    or running along its boundary does not count); Cyrus-Beck clipping."""
    t0, t1 = 0.0, 1.0
    d = b - a
    for i in range(len(poly_ccw)):
        p, q = poly_ccw[i], poly_ccw[(i + 1) % len(poly_ccw)]
        n = np.array([q[1] - p[1], p[0] - q[0]])  # outward normal of edge p -> q
        num, den = float(np.dot(n, p - a)), float(np.dot(n, d))
        if abs(den) < 1e-12:
            if num <= 1e-9:
                return False  # parallel, and outside this edge or along it
            continue
        t = num / den
        if den < 0:
            t0 = max(t0, t)
        else:
            t1 = min(t1, t)
        if t0 >= t1 - 1e-9:
            return False
    return True


def segment_blocked(a_W: np.ndarray, b_W: np.ndarray, boxes: Iterable[OrientedBox], margin_m: float = 0.0) -> bool:
    """Whether the segment a->b touches any of `boxes` (each grown by `margin_m`)."""
    a = np.asarray(a_W, float)
    b = np.asarray(b_W, float)
    return any(box.segment_intersects(a, b, margin_m) for box in boxes)


def segments_blocked(
    a_W: np.ndarray, b_W: np.ndarray, boxes: Iterable[OrientedBox], margin_m: float = 0.0
) -> np.ndarray:
    """`segment_blocked` for many segments (N, 3) at once -> (N,) bool."""
    a = np.atleast_2d(np.asarray(a_W, float))
    b = np.atleast_2d(np.asarray(b_W, float))
    blocked = np.zeros(max(len(a), len(b)), dtype=bool)
    for box in boxes:
        blocked |= box.segments_intersect(a, b, margin_m)
    return blocked


def min_signed_distance(p_W: np.ndarray, boxes: Sequence[OrientedBox]) -> float:
    """Smallest signed distance [m] from a point to any box (+inf with no boxes)."""
    if not boxes:
        return math.inf
    return float(min(box.signed_distance(p_W) for box in boxes))


@dataclass(frozen=True)
class BoxFace:
    """A face of a box that encloses a point, seen from that point."""

    box_index: int  # [-] index into the box list the face came from
    axis: int  # [-] box-local axis of the face normal (0 x, 1 y, 2 z)
    sign: float  # [-] +1 or -1: which of the two faces on that axis
    depth_m: float  # [m] how far the point lies below this face
    point_W: np.ndarray  # [m] [frame ENU] the point projected onto the face
    normal_W: np.ndarray  # [-] [frame ENU] outward unit normal

    @property
    def is_side(self) -> bool:
        return self.axis != 2


def enclosing_faces(p_W: FloatVector, boxes: Sequence[OrientedBox]) -> list[BoxFace]:
    """Faces of the boxes containing `p_W` that open to free space, nearest first.

    A face is closed when its projection of the point lies inside a box that does not contain the
    point (the sky deck sitting on a tower's top face). Boxes that do contain it are hulls of the
    same piece of structure and close nothing. Empty when the point is inside no box.
    """
    p = np.asarray(p_W, float)
    own = [box.contains(p) for box in boxes]
    others = [box for box, mine in zip(boxes, own) if not mine]
    faces: list[BoxFace] = []
    for index, box in enumerate(boxes):
        if not own[index]:
            continue
        local = box.to_local(p)
        for axis in range(3):
            for sign in (-1.0, 1.0):
                face_L = local.copy()
                face_L[axis] = sign * box.half_m[axis]
                n_L = np.zeros(3)
                n_L[axis] = sign
                point_W = box.to_world(face_L)
                normal_W = box.R_LW @ n_L
                if any(other.contains(point_W + 0.05 * normal_W) for other in others):
                    continue
                depth = float(box.half_m[axis] - sign * local[axis])
                faces.append(BoxFace(index, axis, sign, depth, point_W, normal_W))
    return sorted(faces, key=lambda f: f.depth_m)


def preferred_view_face(p_W: FloatVector, boxes: Sequence[OrientedBox], slack_m: float) -> BoxFace | None:
    """The face to see an enclosed point through: the nearest side face within `slack_m` of the
    nearest open face (cameras look horizontally), else the nearest face. None if not enclosed."""
    faces = enclosing_faces(p_W, boxes)
    if not faces:
        return None
    limit = faces[0].depth_m + slack_m
    sides = [f for f in faces if f.is_side and f.depth_m <= limit]
    return sides[0] if sides else faces[0]


def visible_from(
    p_W: FloatVector,
    normal_W: FloatVector | None,
    viewer_W: FloatVector,
    boxes: Sequence[OrientedBox],
    max_angle_deg: float,
) -> bool:
    """Whether a viewer sees a point of the structure that faces `normal_W`.

    The boxes are conservative hulls (a POI lies 1-8 m inside its box), so the hulls that contain
    the point do not hide it; it is seen from its own side: the viewer stands outside every box,
    within `max_angle_deg` of the point's outward normal, and the segment between them crosses no
    other box. A free-standing point (normal None) only needs the clear segment.
    """
    p = np.asarray(p_W, float)
    v = np.asarray(viewer_W, float)
    if any(box.contains(v) for box in boxes):
        return False
    if normal_W is not None:
        d = v - p
        dist = float(np.linalg.norm(d))
        if dist < _EPS_LEN_M or float(np.dot(d, normal_W)) < dist * math.cos(math.radians(max_angle_deg)):
            return False
    return not segment_blocked(p, v, [box for box in boxes if not box.contains(p)])


def link_open(p_W: np.ndarray, antenna_W: np.ndarray, boxes: Iterable[OrientedBox], d_max_m: float) -> bool:
    """Range and line of sight between a drone and the GCS antenna (the relay's rule; drones use
    it to know where they will be out of comm)."""
    p = np.asarray(p_W, float)
    a = np.asarray(antenna_W, float)
    if float(np.linalg.norm(p - a)) > d_max_m:
        return False
    return not segment_blocked(p, a, boxes)


def _relative_motion(a0_W, a1_W, b0_W, b1_W) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """b's position relative to a at the start, its change over the interval, and that change's
    squared length (…, 3), (…, 3), (…)."""
    r0 = np.asarray(b0_W, float) - np.asarray(a0_W, float)
    dr = np.asarray(b1_W, float) - np.asarray(a1_W, float) - r0
    return r0, dr, np.einsum("...k,...k->...", dr, dr)


def closest_approach(a0_W, a1_W, b0_W, b1_W) -> tuple[np.ndarray, np.ndarray]:
    """Closest approach of two points moving linearly over one interval, a from a0 to a1 while b
    goes from b0 to b1: (tau, distance [m]), tau in [0, 1] the fraction of the interval at which
    they are closest (0 when their distance never changes). Broadcasts over leading axes."""
    r0, dr, dd = _relative_motion(a0_W, a1_W, b0_W, b1_W)
    moving = dd > _EPS_LEN_M**2
    with np.errstate(divide="ignore", invalid="ignore"):
        tau = np.where(moving, np.clip(-np.einsum("...k,...k->...", r0, dr) / dd, 0.0, 1.0), 0.0)
    return tau, np.linalg.norm(r0 + tau[..., None] * dr, axis=-1)


def first_within(a0_W, a1_W, b0_W, b1_W, d_m: float) -> np.ndarray:
    """The first fraction tau in [0, 1] of the interval of `closest_approach` at which the two
    points are within `d_m` of each other (the smaller root of |r0 + tau dr| = d_m; 0 if they start
    closer), NaN where they never come closer than `d_m`. Broadcasts over leading axes."""
    r0, dr, dd = _relative_motion(a0_W, a1_W, b0_W, b1_W)
    _tau, dist = closest_approach(a0_W, a1_W, b0_W, b1_W)
    half_b = np.einsum("...k,...k->...", r0, dr)
    c = np.einsum("...k,...k->...", r0, r0) - d_m * d_m
    with np.errstate(divide="ignore", invalid="ignore"):
        root = (-half_b - np.sqrt(np.maximum(half_b * half_b - dd * c, 0.0))) / dd
    tau = np.where(c < 0.0, 0.0, np.clip(root, 0.0, 1.0))
    return np.where(dist < d_m, tau, np.nan)
